/* sphere.cl — ray/sphere intersection robust in float32.
 * - Far origins are first moved along the ray to within one radius of the sphere, so that small
 *   distant spheres are solved with small numbers (t is then shifted back).
 * - f = o - c is kept as an exact float-float pair and c = |f|^2 - r^2 is summed error-free, so a
 *   ray starting next to a huge sphere (smallpt's walls of radius 1e5) sees the right sign and size.
 * - The discriminant is r^2 - |f - (f.d)d|^2 (Haines et al., Ray Tracing Gems ch. 7) and the roots
 *   come from the stable pair q, c/q. Directions are unit length. */
#ifdef SN_HAS_SPHERE

typedef struct { real shift, tl; real3 fh, fl; } SphereRoot;

/* Nearest root t > 0 (in the caller's ray parameter), or -1. Fills r when non-null. */
inline real sphere_solve(real3 o, real3 d, real4 sph, SphereRoot *root)
{
    real3 c = sph.xyz;
    real rad = sph.w;
    real shift = fmax(-dot(o - c, d) - rad, R(0.0));
    real3 o2 = o + shift * d;
    real3 fl;
    real3 fh = two_diff3(o2, c, &fl);
    real b = dot(fh, d) + dot(fl, d);
    real3 l = (fh - b * d) + fl;
    real disc = rad * rad - dot(l, l);
    if (!(disc >= R(0.0))) return R(-1.0);
    real cc = norm2_minus_sq(fh, fl, rad);
    real q = -(b + copysign(sqrt(disc), b));
    real t0 = q, t1 = (q != R(0.0)) ? cc / q : R(0.0);
    real tn = fmin(t0, t1), tf = fmax(t0, t1);
    real tl = (shift + tn > R(0.0)) ? tn : tf;
    if (!(shift + tl > R(0.0))) return R(-1.0);
    if (root) { root->shift = shift; root->tl = tl; root->fh = fh; root->fl = fl; }
    return shift + tl;
}

inline void sphere_nearest(__global const real *g, uint n, real3 o, real3 d, Nearest *best)
{
    for (uint i = 0; i < n; ++i) {
        real4 s = vload4(i, g);
        real t = sphere_solve(o, d, s, 0);
        if (t > R(0.0) && t < best->t) { best->t = t; best->kind = SN_PRIM_SPHERE; best->index = i; }
    }
}

inline Surface sphere_surface(__global const real *g, uint i, real3 o, real3 d)
{
    real4 s = vload4(i, g);
    SphereRoot r;
    sphere_solve(o, d, s, &r);
    Surface out;
    real3 rel = (r.fh + r.tl * d) + r.fl; /* p - c, from the float-float origin */
    out.n = rel / s.w;
    out.n = normalize(out.n);
    out.p = (o + r.shift * d) + r.tl * d;
    out.err = SN_EPS * (max_abs3(out.p) + fabs(r.tl));
    return out;
}
#endif
