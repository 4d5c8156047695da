/* camera.cl — primary rays by the contract's pinhole convention (docs/scene-format.md: camera),
 * and each lane's pixel column and row. */

inline vec3 camera_direction(__global const real *cam, luint px, luint py, lreal jx, lreal jy, uint width, uint height)
{
    lreal sx = R(2.0) * (TO_LREAL(px) + jx) / (real)width - R(1.0);
    lreal sy = R(1.0) - R(2.0) * (TO_LREAL(py) + jy) / (real)height;
    vec3 d = vadd(vadd(vload_u(cam + SN_CAM_F), vscale(sx * cam[SN_CAM_TX], vload_u(cam + SN_CAM_R))),
                  vscale(sy * cam[SN_CAM_TY], vload_u(cam + SN_CAM_U)));
    return vnormalize(d);
}

/* Each lane's pixel column and row, exactly, without a division a lane (a vector's integer
 * division is 16 scalar ones, ~4% of the kernel): a float quotient, which is within 48 / width + 1
 * of the true one for images of at most 2^28 pixels, then corrected (once or twice for widths of
 * 64 and more). */
inline void pixel_xy(luint pix, uint width, luint *px, luint *py)
{
#if SN_LANES == 1
    *px = pix % width;
    *py = pix / width;
#else
    lint w = (lint)(int)width;
    lint q = TO_LINT(SN_PASTE(convert_float, SN_LANES)(pix) * (1.0f / (float)width));
    lint r = TO_LINT(pix) - q * w;
    for (lint lo = r < 0; LANY(I2M(lo)); lo = r < 0) { q += lo; r -= lo * w; } /* true is -1 */
    for (lint hi = r >= w; LANY(I2M(hi)); hi = r >= w) { q -= hi; r += hi * w; }
    *px = SN_PASTE(convert_uint, SN_LANES)(r);
    *py = SN_PASTE(convert_uint, SN_LANES)(q);
#endif
}
