/* cylinder.cl — capped cylinders (capped.cl with slope 0). Buffer: m.xyz, hh, w.xyz, radius. */
#ifdef SN_HAS_CYLINDER

inline Capped cylinder_load(__global const real *g, uint i)
{
    real4 a = vload4(2 * i, g), b = vload4(2 * i + 1, g);
    Capped s;
    s.m = a.xyz;
    s.hh = a.w;
    s.w = b.xyz;
    s.rm = s.ra = s.rb = b.w;
    s.k = R(0.0);
    s.bound = sqrt(s.hh * s.hh + s.rm * s.rm) * R(1.001);
    return s;
}

inline void cylinder_nearest(__global const real *g, uint n, real3 o, real3 d, Nearest *best)
{
    for (uint i = 0; i < n; ++i) {
        real t = capped_solve(cylinder_load(g, i), o, d, 0);
        if (t > R(0.0) && t < best->t) { best->t = t; best->kind = SN_PRIM_CYLINDER; best->index = i; }
    }
}

inline Surface cylinder_surface(__global const real *g, uint i, real3 o, real3 d, real t)
{
    (void)t;
    return capped_surface(cylinder_load(g, i), o, d);
}
#endif
