/* sphere.cl — ray/sphere intersection robust in float32.
 * - Far origins are first moved along the ray to within one radius of the sphere, so that small
 *   distant spheres are solved with small numbers (t is then shifted back).
 * - f = o - c is kept as an exact float-float pair and c = |f|^2 - r^2 is summed error-free, so a
 *   ray starting next to a huge sphere (smallpt's walls of radius 1e5) sees the right sign and size.
 * - The discriminant is r^2 - |f - (f.d)d|^2 (Haines et al., Ray Tracing Gems ch. 7) and the roots
 *   come from the stable pair q, c/q. Directions are unit length. */
/* Sphere i of the buffer: centre and radius, by scalar loads (no real4: see vec3 in real.cl). */
inline vec3 sphere_center(__global const real *g, uint i) { return vload(g + 4 * i); }
inline real sphere_radius(__global const real *g, uint i) { return g[4 * i + 3]; }

#ifdef SN_HAS_SPHERE

typedef struct { real shift, tl; vec3 fh, fl; } SphereRoot;


/* Nearest root t > 0 (in the caller's ray parameter), or -1. Fills r when non-null. */
inline real sphere_solve(vec3 o, vec3 d, vec3 c, real rad, SphereRoot *root)
{
    real shift = fmax(-vdot(vsub(o, c), d) - rad, R(0.0));
    vec3 o2 = vmad(o, shift, d);
    vec3 fl;
    vec3 fh = vtwo_diff(o2, c, &fl);
    real b = vdot(fh, d) + vdot(fl, d);
    vec3 l = vadd(vsub(fh, vscale(b, d)), fl);
    real disc = rad * rad - vdot(l, l);
    if (!(disc >= R(0.0))) return R(-1.0);
    real cc = vnorm2_minus_sq(fh, fl, rad);
    real q = -(b + copysign(sqrt(disc), b));
    real t0 = q, t1 = (q != R(0.0)) ? cc / q : R(0.0);
    real tn = fmin(t0, t1), tf = fmax(t0, t1);
    real tl = (shift + tn > R(0.0)) ? tn : tf;
    if (!(shift + tl > R(0.0))) return R(-1.0);
    if (root) { root->shift = shift; root->tl = tl; root->fh = fh; root->fl = fl; }
    return shift + tl;
}

inline void sphere_nearest(__global const real *g, uint n, vec3 o, vec3 d, Nearest *best)
{
    for (uint i = 0; i < n; ++i) {
        real t = sphere_solve(o, d, sphere_center(g, i), sphere_radius(g, i), 0);
        if (t > R(0.0) && t < best->t) { best->t = t; best->kind = SN_PRIM_SPHERE; best->index = i; }
    }
}

inline Surf sphere_surface(__global const real *g, uint i, vec3 o, vec3 d)
{
    real rad = sphere_radius(g, i);
    SphereRoot r;
    sphere_solve(o, d, sphere_center(g, i), rad, &r);
    Surf out;
    vec3 rel = vadd(vmad(r.fh, r.tl, d), r.fl); /* p - c, from the float-float origin */
    out.n = vnormalize(v3(rel.x / rad, rel.y / rad, rel.z / rad));
    out.p = vmad(vmad(o, r.shift, d), r.tl, d);
    out.err = SN_EPS * (vmax_abs(out.p) + fabs(r.tl));
    return out;
}
#endif
