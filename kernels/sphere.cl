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

/* With up to 16 spheres baked in (-DSN_N_SPHERE=n), one ray meets all of them at once, a sphere a
 * SIMD lane: the spheres' centres and radii as 16-wide vectors (loaded once per work-item), the
 * solve written branch-free over them. Every lane does exactly what sphere_solve does for its
 * sphere: the same operations through the same helpers (so the compiler contracts the same
 * products into fma), so hits are the scalar loop's to the bit, ties going to the lower index. */
#ifdef SN_SPHERE_SIMD
#ifdef SN_DOUBLE
typedef double16 realv;
typedef long16 maskv;
#else
typedef float16 realv;
typedef int16 maskv;
#endif
typedef struct { realv x, y, z; } vec3v;
typedef struct { vec3v c; realv r; } SphereSet;

inline vec3v vv3(realv x, realv y, realv z) { vec3v v = {x, y, z}; return v; }
inline vec3v vvs(vec3 a) { return vv3((realv)(a.x), (realv)(a.y), (realv)(a.z)); }
inline vec3v vvadd(vec3v a, vec3v b) { return vv3(a.x + b.x, a.y + b.y, a.z + b.z); }
inline vec3v vvsub(vec3v a, vec3v b) { return vv3(a.x - b.x, a.y - b.y, a.z - b.z); }
inline vec3v vvscale(realv s, vec3v a) { return vv3(s * a.x, s * a.y, s * a.z); }
inline vec3v vvmad(vec3v a, realv s, vec3v b) { return vv3(a.x + s * b.x, a.y + s * b.y, a.z + s * b.z); }
inline realv vvdot(vec3v a, vec3v b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

inline realv two_sum_v(realv a, realv b, realv *e)
{
    realv s = a + b;
    realv bb = s - a;
    *e = (a - (s - bb)) + (b - bb);
    return s;
}

inline vec3v vvtwo_diff(vec3v a, vec3v b, vec3v *lo)
{
    realv ex, ey, ez;
    vec3v s = vv3(two_sum_v(a.x, -b.x, &ex), two_sum_v(a.y, -b.y, &ey), two_sum_v(a.z, -b.z, &ez));
    *lo = vv3(ex, ey, ez);
    return s;
}

inline realv vvnorm2_minus_sq(vec3v h, vec3v l, realv r)
{
    realv px = h.x * h.x, py = h.y * h.y, pz = h.z * h.z, pr = r * r;
    realv ex = fma(h.x, h.x, -px), ey = fma(h.y, h.y, -py), ez = fma(h.z, h.z, -pz);
    realv er = fma(r, r, -pr);
    realv e1, e2, e3;
    realv s = two_sum_v(px, py, &e1);
    s = two_sum_v(s, pz, &e2);
    s = two_sum_v(s, -pr, &e3);
    return s + (((e1 + e2) + (e3 + ex)) + ((ey + ez) - er) + R(2.0) * vvdot(h, l));
}

inline SphereSet sphere_set_load(__global const real *g)
{
    real cx[16], cy[16], cz[16], r[16];
    for (uint i = 0; i < 16; ++i) {
        uint k = i < SN_N_SPHERE ? i : 0;
        cx[i] = g[4 * k];
        cy[i] = g[4 * k + 1];
        cz[i] = g[4 * k + 2];
        r[i] = g[4 * k + 3];
    }
    SphereSet ss = {{vload16(0, cx), vload16(0, cy), vload16(0, cz)}, vload16(0, r)};
    return ss;
}

/* sphere_solve for every lane: shift + tl where it returns that, and the mask of those lanes */
inline realv sphere_solve_v(vec3 os, vec3 ds, SphereSet ss, maskv *hit, realv *shift_out, realv *tl_out,
                            vec3v *fh_out, vec3v *fl_out)
{
    vec3v o = vvs(os), d = vvs(ds), c = ss.c;
    realv rad = ss.r;
    realv shift = fmax(-vvdot(vvsub(o, c), d) - rad, R(0.0));
    vec3v o2 = vvmad(o, shift, d);
    vec3v fl;
    vec3v fh = vvtwo_diff(o2, c, &fl);
    realv b = vvdot(fh, d) + vvdot(fl, d);
    vec3v l = vvadd(vvsub(fh, vvscale(b, d)), fl);
    realv disc = rad * rad - vvdot(l, l);
    maskv ok = disc >= R(0.0);
    realv cc = vvnorm2_minus_sq(fh, fl, rad);
    realv q = -(b + copysign(sqrt(disc), b));
    realv t0 = q, t1 = select((realv)(R(0.0)), cc / q, q != R(0.0));
    realv tn = fmin(t0, t1), tf = fmax(t0, t1);
    realv tl = select(tf, tn, shift + tn > R(0.0));
    ok = ok & (shift + tl > R(0.0));
    *hit = ok;
    *shift_out = shift;
    *tl_out = tl;
    *fh_out = fh;
    *fl_out = fl;
    return shift + tl;
}

inline void sphere_nearest_v(SphereSet ss, vec3 o, vec3 d, Nearest *best)
{
    maskv hit;
    realv shift, tl;
    vec3v fh, fl;
    realv t = sphere_solve_v(o, d, ss, &hit, &shift, &tl, &fh, &fl);
#ifdef SN_DOUBLE
    maskv lane = (maskv)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
#else
    maskv lane = (maskv)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
#endif
    hit = hit & (lane < SN_N_SPHERE) & (t > R(0.0)) & (t < best->t);
    realv tv = select((realv)(INFINITY), t, hit);
    /* the smallest t, then the lowest lane holding it */
    realv m16 = tv;
    real m = fmin(fmin(fmin(fmin(m16.s0, m16.s1), fmin(m16.s2, m16.s3)), fmin(fmin(m16.s4, m16.s5), fmin(m16.s6, m16.s7))),
                  fmin(fmin(fmin(m16.s8, m16.s9), fmin(m16.sa, m16.sb)), fmin(fmin(m16.sc, m16.sd), fmin(m16.se, m16.sf))));
    if (!(m < best->t)) return;
    maskv at = select((maskv)(16), lane, hit & (tv == m));
    maskv a8 = at;
    long i = min(min(min(min((long)a8.s0, (long)a8.s1), min((long)a8.s2, (long)a8.s3)),
                     min(min((long)a8.s4, (long)a8.s5), min((long)a8.s6, (long)a8.s7))),
                 min(min(min((long)a8.s8, (long)a8.s9), min((long)a8.sa, (long)a8.sb)),
                     min(min((long)a8.sc, (long)a8.sd), min((long)a8.se, (long)a8.sf))));
    best->t = m;
    best->kind = SN_PRIM_SPHERE;
    best->index = (uint)i;
    /* lane i of the solve, for sphere_surface_root (the values sphere_solve would recompute) */
    real a[8][16];
    vstore16(shift, 0, a[0]);
    vstore16(tl, 0, a[1]);
    vstore16(fh.x, 0, a[2]);
    vstore16(fh.y, 0, a[3]);
    vstore16(fh.z, 0, a[4]);
    vstore16(fl.x, 0, a[5]);
    vstore16(fl.y, 0, a[6]);
    vstore16(fl.z, 0, a[7]);
    best->root.shift = a[0][i];
    best->root.tl = a[1][i];
    best->root.fh = v3(a[2][i], a[3][i], a[4][i]);
    best->root.fl = v3(a[5][i], a[6][i], a[7][i]);
}
#endif

inline Surf sphere_surface_root(real rad, SphereRoot r, vec3 o, vec3 d)
{
    Surf out;
    vec3 rel = vadd(vmad(r.fh, r.tl, d), r.fl); /* p - c, from the float-float origin */
    out.n = vnormalize(v3(rel.x / rad, rel.y / rad, rel.z / rad));
    out.p = vmad(vmad(o, r.shift, d), r.tl, d);
    out.err = SN_EPS * (vmax_abs(out.p) + fabs(r.tl));
    return out;
}

inline Surf sphere_surface(__global const real *g, uint i, vec3 o, vec3 d)
{
    real rad = sphere_radius(g, i);
    SphereRoot r;
    sphere_solve(o, d, sphere_center(g, i), rad, &r);
    return sphere_surface_root(rad, r, o, d);
}
#endif
