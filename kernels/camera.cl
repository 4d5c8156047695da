/* camera.cl — primary rays by the contract's pinhole convention (docs/scene-format.md: camera). */

inline vec3 camera_direction(__global const real *cam, luint px, luint py, lreal jx, lreal jy, uint width, uint height)
{
    lreal sx = R(2.0) * (TO_LREAL(px) + jx) / (real)width - R(1.0);
    lreal sy = R(1.0) - R(2.0) * (TO_LREAL(py) + jy) / (real)height;
    vec3 d = vadd(vadd(vload_u(cam + SN_CAM_F), vscale(sx * cam[SN_CAM_TX], vload_u(cam + SN_CAM_R))),
                  vscale(sy * cam[SN_CAM_TY], vload_u(cam + SN_CAM_U)));
    return vnormalize(d);
}
