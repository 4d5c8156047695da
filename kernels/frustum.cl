/* frustum.cl — capped conical frustums and cones (capped.cl). Buffer: m.xyz, hh, w.xyz, rm,
 * k, r_from, r_to, bounding radius. */
#ifdef SN_HAS_FRUSTUM

/* From the record's fields f[0..11], each a lane (the same or each lane's own). */
inline Capped frustum_from(const lreal *f)
{
    Capped s;
    s.m = v3(f[0], f[1], f[2]);
    s.hh = f[3];
    s.w = v3(f[4], f[5], f[6]);
    s.rm = f[7];
    s.k = f[8];
    s.ra = f[9];
    s.rb = f[10];
    s.bound = f[11];
    return s;
}

inline void frustum_nearest(__global const real *g, uint n, vec3 o, vec3 d, Nearest *best)
{
    for (uint i = 0; i < n; ++i) {
        lreal f[SN_FRUSTUM_STRIDE];
        for (int k = 0; k < SN_FRUSTUM_STRIDE; ++k) f[k] = (lreal)g[SN_FRUSTUM_STRIDE * i + k];
        nearest_update(best, capped_solve(frustum_from(f), o, d, 0), SN_PRIM_FRUSTUM, i);
    }
}

inline Surf frustum_surface(__global const real *g, uint n, luint i, vec3 o, vec3 d)
{
    lreal f[SN_FRUSTUM_STRIDE];
    table_real(g, SN_FRUSTUM_STRIDE, n, i, f, SN_FRUSTUM_STRIDE);
    return capped_surface(frustum_from(f), o, d);
}
#endif
