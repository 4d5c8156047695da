/* frustum.cl — capped conical frustums and cones (capped.cl). Record: layout.h SN_CAPPED_*,
 * SN_FRUSTUM_*. */
#ifdef SN_HAS_FRUSTUM

/* From the record's fields, each a lane (the same or each lane's own). */
inline Capped frustum_from(const lreal *f)
{
    Capped s;
    s.m = vload_l(f + SN_CAPPED_CENTER);
    s.hh = f[SN_CAPPED_HALF_HEIGHT];
    s.w = vload_l(f + SN_CAPPED_AXIS);
    s.rm = f[SN_FRUSTUM_MID_RADIUS];
    s.k = f[SN_FRUSTUM_SLOPE];
    s.ra = f[SN_FRUSTUM_R_FROM];
    s.rb = f[SN_FRUSTUM_R_TO];
    s.bound = f[SN_FRUSTUM_BOUND];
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
