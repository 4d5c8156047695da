/* plane.cl — ray/plane intersection. The hit point is projected back onto the plane, so its error
 * is set by |p| and the plane's offset, not by how far the ray travelled. */
#ifdef SN_HAS_PLANE

inline void plane_nearest(__global const real *g, uint n, vec3 o, vec3 d, Nearest *best)
{
    for (uint i = 0; i < n; ++i) {
        vec3 pn = vload(g + 4 * i);
        real dn = vdot(pn, d);
        real t = (g[4 * i + 3] - vdot(pn, o)) / dn;
        if (dn != R(0.0) && t > R(0.0) && t < best->t) {
            best->t = t; best->kind = SN_PRIM_PLANE; best->index = i;
        }
    }
}

inline Surf plane_surface(__global const real *g, uint i, vec3 o, vec3 d, real t)
{
    vec3 pn = vload(g + 4 * i);
    real pd = g[4 * i + 3];
    Surf out;
    vec3 p = vmad(o, t, d);
    out.p = vsub(p, vscale(vdot(pn, p) - pd, pn));
    out.n = pn;
    out.err = SN_EPS * fmax(vmax_abs(out.p), fabs(pd));
    return out;
}
#endif
