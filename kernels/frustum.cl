/* frustum.cl — capped conical frustums and cones (capped.cl). Buffer: m.xyz, hh, w.xyz, rm,
 * k, r_from, r_to, bounding radius. */
#ifdef SN_HAS_FRUSTUM

inline Capped frustum_load(__global const real *g, uint i)
{
    real4 a = vload4(3 * i, g), b = vload4(3 * i + 1, g), c = vload4(3 * i + 2, g);
    Capped s;
    s.m = a.xyz;
    s.hh = a.w;
    s.w = b.xyz;
    s.rm = b.w;
    s.k = c.x;
    s.ra = c.y;
    s.rb = c.z;
    s.bound = c.w;
    return s;
}

inline void frustum_nearest(__global const real *g, uint n, real3 o, real3 d, Nearest *best)
{
    for (uint i = 0; i < n; ++i) {
        real t = capped_solve(frustum_load(g, i), o, d, 0);
        if (t > R(0.0) && t < best->t) { best->t = t; best->kind = SN_PRIM_FRUSTUM; best->index = i; }
    }
}

inline Surface frustum_surface(__global const real *g, uint i, real3 o, real3 d, real t)
{
    (void)t;
    return capped_surface(frustum_load(g, i), o, d);
}
#endif
