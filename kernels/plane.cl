/* plane.cl — ray/plane intersection. The hit point is projected back onto the plane, so its error
 * is set by |p| and the plane's offset, not by how far the ray travelled.
 * Record: layout.h SN_PLANE_*. */
#ifdef SN_HAS_PLANE

/* ordered (a constant): ties by (kind, index) whatever was tested before (bvh.cl) */
inline void plane_nearest(__global const real *g, uint n, vec3 o, vec3 d, Nearest *best, bool ordered)
{
    for (uint i = 0; i < n; ++i) {
        vec3 pn = vload_u(g + SN_PLANE_STRIDE * i + SN_PLANE_NORMAL);
        lreal dn = vdot(pn, d);
        lreal t = (g[SN_PLANE_STRIDE * i + SN_PLANE_OFFSET] - vdot(pn, o)) / dn;
        t = LSEL(R(-1.0), t, dn != R(0.0));
#ifdef SN_HAS_BVH
        if (ordered) {
            nearest_update_ordered(best, t, SN_PRIM_PLANE, i);
            continue;
        }
#endif
        (void)ordered;
        nearest_update(best, t, SN_PRIM_PLANE, i);
    }
}

inline Surf plane_surface(__global const real *g, uint n, luint i, vec3 o, vec3 d, lreal t)
{
    lreal f[SN_PLANE_STRIDE];
    table_real(g, SN_PLANE_STRIDE, n, i, f, SN_PLANE_STRIDE);
    vec3 pn = vload_l(f + SN_PLANE_NORMAL);
    lreal pd = f[SN_PLANE_OFFSET];
    Surf out;
    vec3 p = vmad(o, t, d);
    out.p = vsub(p, vscale(vdot(pn, p) - pd, pn));
    out.n = pn;
    out.err = SN_EPS * fmax(vmax_abs(out.p), fabs(pd));
    return out;
}
#endif
