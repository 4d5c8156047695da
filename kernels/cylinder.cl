/* cylinder.cl — capped cylinders (capped.cl with slope 0). Record: layout.h SN_CAPPED_*, SN_CYLINDER_*. */
#ifdef SN_HAS_CYLINDER

/* From the record's fields, each a lane (the same or each lane's own). */
inline Capped cylinder_from(const lreal *f)
{
    Capped s;
    s.m = vload_l(f + SN_CAPPED_CENTER);
    s.hh = f[SN_CAPPED_HALF_HEIGHT];
    s.w = vload_l(f + SN_CAPPED_AXIS);
    s.rm = s.ra = s.rb = f[SN_CYLINDER_RADIUS];
    s.k = R(0.0);
    s.bound = sqrt(s.hh * s.hh + s.rm * s.rm) * R(1.001);
    return s;
}

inline void cylinder_nearest(__global const real *g, uint n, vec3 o, vec3 d, Nearest *best)
{
    for (uint i = 0; i < n; ++i) {
        lreal f[SN_CYLINDER_STRIDE];
        for (int k = 0; k < SN_CYLINDER_STRIDE; ++k) f[k] = (lreal)g[SN_CYLINDER_STRIDE * i + k];
        nearest_update(best, capped_solve(cylinder_from(f), o, d, 0), SN_PRIM_CYLINDER, i);
    }
}

inline Surf cylinder_surface(__global const real *g, uint n, luint i, vec3 o, vec3 d)
{
    lreal f[SN_CYLINDER_STRIDE];
    table_real(g, SN_CYLINDER_STRIDE, n, i, f, SN_CYLINDER_STRIDE);
    return capped_surface(cylinder_from(f), o, d);
}
#endif
