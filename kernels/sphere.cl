/* sphere.cl — ray/sphere intersection robust in float32.
 * - Far origins are first moved along the ray to within one radius of the sphere, so that small
 *   distant spheres are solved with small numbers (t is then shifted back).
 * - f = o - c is kept as an exact float-float pair and c = |f|^2 - r^2 is summed error-free, so a
 *   ray starting next to a huge sphere (smallpt's walls of radius 1e5) sees the right sign and size.
 * - The discriminant is r^2 - |f - (f.d)d|^2 (Haines et al., Ray Tracing Gems ch. 7) and the roots
 *   come from the stable pair q, c/q. Directions are unit length.
 * Record: layout.h SN_SPHERE_*. */
#ifdef SN_HAS_SPHERE

/* X(0) .. X(15): a loop over a baked-in count unrolled by hand (host/feature_set.h bakes at most
 * SN_FIXED_COUNT_MAX = 16) */
#define SN_FOR_16(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11) X(12) X(13) X(14) X(15)

/* The re-centring shift of the ray and o + shift d - c as a float-float pair (fh, fl): the start
 * of a solve, shared with the surface so that both see the same numbers. */
inline lreal sphere_recentre(vec3 o, vec3 d, vec3 c, lreal rad, vec3 *fh, vec3 *fl)
{
    lreal ahead = -vdot(vsub(o, c), d) - rad;
    lreal shift = LSEL(R(0.0), ahead, ahead > R(0.0));
    *fh = vtwo_diff(vmad(o, shift, d), c, fl);
    return shift;
}

/* The ray's closest approach from the recentred origin (fh, fl): returns b = f.d, with *l = f - b d,
 * the centre's perpendicular offset, whose length against the radius gives the discriminant. */
inline lreal sphere_closest(vec3 fh, vec3 fl, vec3 d, vec3 *l)
{
    lreal b = vdot(fh, d) + vdot(fl, d);
    *l = vadd(vsub(fh, vscale(b, d)), fl);
    return b;
}

/* Nearest root t > 0 (in the caller's ray parameter) in each lane, or -1; its root after the
 * shift into *tl when tl is non-null. */
inline lreal sphere_solve(vec3 o, vec3 d, vec3 c, lreal rad, lreal *tl_out)
{
    vec3 fh, fl;
    lreal shift = sphere_recentre(o, d, c, rad, &fh, &fl);
    vec3 l;
    lreal b = sphere_closest(fh, fl, d, &l);
    lreal disc = rad * rad - vdot(l, l);
    lmask ok = disc >= R(0.0);
    lreal cc = vnorm2_minus_sq(fh, fl, rad);
    lreal q = -(b + copysign(sqrt(disc), b)); /* NaN where disc < 0: those lanes are not ok */
    lreal t0 = q, t1 = LSEL(R(0.0), cc / q, q != R(0.0));
    /* min and max by one compare and two blends (fmin/fmax also handle NaN, which needs more) */
    lmask lt = t0 < t1;
    lreal tn = LSEL(t1, t0, lt), tf = LSEL(t0, t1, lt);
    lreal tl = LSEL(tf, tn, shift + tn > R(0.0));
    ok = ok & (shift + tl > R(0.0));
    if (tl_out) *tl_out = tl;
    return LSEL(R(-1.0), shift + tl, ok);
}

/* Sphere i into each lane's nearest hit; with keep_root (a constant) its root after the shift
 * too, from which sphere_surface rebuilds the hit without solving again. */
inline void sphere_solve_into(__global const real *g, uint i, vec3 o, vec3 d, Nearest *best, bool keep_root)
{
    lreal tl;
    lreal t = sphere_solve(o, d, vload_u(g + SN_SPHERE_STRIDE * i + SN_SPHERE_CENTER),
                           (lreal)g[SN_SPHERE_STRIDE * i + SN_SPHERE_RADIUS], &tl);
    lmask m = nearest_update(best, t, SN_PRIM_SPHERE, i);
    if (keep_root) best->sphere_root = LSEL(best->sphere_root, tl, m);
}

inline void sphere_nearest(__global const real *g, uint n, vec3 o, vec3 d, Nearest *best, bool keep_root)
{
#if defined(SN_N_SPHERE) && SN_N_SPHERE <= 16 /* host/feature_set.h: SN_FIXED_COUNT_MAX */
    /* the count baked in: unrolled by hand, so that the long sqrt-divide chains of several
     * spheres' solves overlap (LLVM keeps the loop rolled, and PoCL's front end refuses a
     * #pragma unroll; docs/performance.md, "Levers measured") */
#define SN_SPHERE_AT(i) if (i < n) sphere_solve_into(g, i, o, d, best, keep_root);
    SN_FOR_16(SN_SPHERE_AT)
#undef SN_SPHERE_AT
#else
    for (uint i = 0; i < n; ++i) sphere_solve_into(g, i, o, d, best, keep_root);
#endif
}

#ifdef SN_HAS_NEE
/* A shadow ray's search of the spheres: as sphere_nearest, but in each lane sphere i is left out
 * when bit i of the lane's `inside` is set (its light lies inside sphere i: host/lights.c) and
 * the ray starts inside or on sphere i (|o - c|^2 <= r^2 (1 + 2 eps), within the rounding of
 * a point on it), since it cannot then hide the light; its solve is skipped when that holds in
 * every lane of `want`. A lane's result does not depend on the others'. */
inline void sphere_solve_unless(__global const real *g, uint i, vec3 o, vec3 d, luint inside, lmask want,
                                Nearest *best)
{
    vec3 c = vload_u(g + SN_SPHERE_STRIDE * i + SN_SPHERE_CENTER);
    lreal rad = (lreal)g[SN_SPHERE_STRIDE * i + SN_SPHERE_RADIUS];
    vec3 f = vsub(o, c);
    lmask skip = I2M((inside & (1u << i)) != 0u) & (vdot(f, f) <= rad * rad * (R(1.0) + R(2.0) * SN_EPS));
    if (!LANY(want & !skip)) return;
    nearest_update(best, LSEL(sphere_solve(o, d, c, rad, 0), R(-1.0), skip), SN_PRIM_SPHERE, i);
}

inline void sphere_nearest_shadow(__global const real *g, uint n, vec3 o, vec3 d, luint inside, lmask want,
                                  Nearest *best)
{
    if (!LANY(want & I2M(inside != 0u))) {
        sphere_nearest(g, n, o, d, best, false);
        return;
    }
#if defined(SN_N_SPHERE) && SN_N_SPHERE <= 16
#define SN_SPHERE_AT(i) if (i < n) sphere_solve_unless(g, i, o, d, inside, want, best);
    SN_FOR_16(SN_SPHERE_AT)
#undef SN_SPHERE_AT
#else
    for (uint i = 0; i < n; ++i) {
        if (i < 32u) sphere_solve_unless(g, i, o, d, inside, want, best);
        else sphere_solve_into(g, i, o, d, best, false);
    }
#endif
}
#endif

/* The surface of each lane's sphere i, its hit found by sphere_nearest with its root tl kept:
 * the solve's start again, not the whole solve.
 * Near a tangent the root carries an error of ~sqrt(eps) r along the ray, so the normal of the hit
 * point tilts by as much and d.n could take the wrong sign: a ray grazing from outside counted as
 * arriving from inside, and its path was trapped in the sphere (about one sample in 3e7 at a
 * silhouette). Where the half-chord is that short, the normal is l + s d instead: l the closest
 * approach's offset from the centre (accurate), s the half-chord signed by the origin's side (exact)
 * and kept above the rounding of d.l, so the sign of d.n is the side the ray came from. Elsewhere
 * the hit point's normal is the more accurate (on smallpt's walls of radius 1e5 the half-chord is a
 * difference of squares of 1e5). */
inline Surf sphere_surface(__global const real *g, uint n, luint i, lreal tl, vec3 o, vec3 d)
{
    lreal f[SN_SPHERE_STRIDE];
    table_real(g, SN_SPHERE_STRIDE, n, i, f, SN_SPHERE_STRIDE);
    lreal rad = f[SN_SPHERE_RADIUS];
    vec3 fh, fl;
    lreal shift = sphere_recentre(o, d, vload_l(f + SN_SPHERE_CENTER), rad, &fh, &fl);
    Surf out;
    vec3 rel = vadd(vmad(fh, tl, d), fl); /* p - c, from the float-float origin */
    vec3 l;
    sphere_closest(fh, fl, d, &l);
    lreal chord = sqrt(fmax(rad * rad - vdot(l, l), R(0.0)));
    lmask grazing = chord <= SN_TANGENT_TELL * rad;
    if (LANY(grazing)) {
        /* shifted, the origin was ahead of the sphere: outside; else the exact sign of |f|^2 - r^2 */
        lmask outside = (shift > R(0.0)) | (vnorm2_minus_sq(fh, fl, rad) > R(0.0));
        lreal s = fmax(chord, SN_TANGENT_FLOOR * rad);
        rel = vsel(rel, vmad(l, LSEL(s, -s, outside), d), grazing);
    }
    out.n = vnormalize(vscale(R(1.0) / rad, rel)); /* scaled to about unit length first: no underflow */
    out.p = vmad(vmad(o, shift, d), tl, d);
    out.err = SN_EPS * (vmax_abs(out.p) + fabs(tl));
    return out;
}
#endif
