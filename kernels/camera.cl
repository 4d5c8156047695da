/* camera.cl — primary rays by the contract's pinhole convention (scene-format-v1: camera). */

inline vec3 camera_direction(__global const real *cam, uint px, uint py, real jx, real jy, uint width, uint height)
{
    real sx = R(2.0) * ((real)px + jx) / (real)width - R(1.0);
    real sy = R(1.0) - R(2.0) * ((real)py + jy) / (real)height;
    vec3 d = vadd(vadd(vload(cam + SN_CAM_F), vscale(sx * cam[SN_CAM_TX], vload(cam + SN_CAM_R))),
                  vscale(sy * cam[SN_CAM_TY], vload(cam + SN_CAM_U)));
    return vnormalize(d);
}
