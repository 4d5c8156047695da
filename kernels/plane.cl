/* plane.cl — ray/plane intersection. The hit point is projected back onto the plane, so its error
 * is set by |p| and the plane's offset, not by how far the ray travelled. */
#ifdef SN_HAS_PLANE

inline void plane_nearest(__global const real *g, uint n, real3 o, real3 d, Nearest *best)
{
    for (uint i = 0; i < n; ++i) {
        real4 pl = vload4(i, g);
        real dn = dot(pl.xyz, d);
        real t = (pl.w - dot(pl.xyz, o)) / dn;
        if (dn != R(0.0) && t > R(0.0) && t < best->t) {
            best->t = t; best->kind = SN_PRIM_PLANE; best->index = i;
        }
    }
}

inline Surface plane_surface(__global const real *g, uint i, real3 o, real3 d, real t)
{
    real4 pl = vload4(i, g);
    Surface out;
    real3 p = o + t * d;
    out.p = p - (dot(pl.xyz, p) - pl.w) * pl.xyz;
    out.n = pl.xyz;
    out.err = SN_EPS * fmax(max_abs3(out.p), fabs(pl.w));
    return out;
}
#endif
