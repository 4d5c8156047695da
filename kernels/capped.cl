/* capped.cl — ray intersection with a capped conical frustum (a cylinder when the slope is 0),
 * shared by cylinder.cl and frustum.cl. The seed's method: the nearest of the two caps (ray-plane,
 * then distance to the axis <= cap radius) and the trunk (a quadratic in t in the axis frame).
 *
 * Float32 robustness, each a known failure of simpler intersectors:
 * - Far origins move along the ray to the primitive's bounding sphere first (small numbers).
 * - Perpendicular parts come from cross products with the axis w, u = f x w and v = d x w,
 *   evaluated with Kahan's fma difference of products: |v| is exact to an ulp even for rays 1e-7
 *   from the axis, where d - (d.w)w would be all rounding noise.
 * - The discriminant is written as |rho v - k dz u|^2 - |u x v|^2 (Lagrange's identity), a
 *   difference of two lengths squared, factored as (A - B)(A + B): no b^2 - ac cancellation.
 * - Roots by the stable pair q/a, c/q; a = |v|^2 - k^2 dz^2 as a factored difference of squares.
 *   A ray parallel to the axis (v = 0, a = 0) yields no finite trunk root; the caps are still hit.
 * - Cap and trunk acceptance overlap by a few ulps of the primitive's size, so a ray through the
 *   rim or the seam hits one of them: no leaks. A cone's apex keeps a cap of that radius, and a
 *   ray from inside that rounding made every test reject leaves through the end plane it crosses
 *   (both found by tests/test_intersect.c: rays through the tip, nearly along a generator).
 * Axis frame: z in [-half_height, half_height] along unit w from the centre m; radius r(z) =
 * mid_radius + slope z, r_from at z = -half_height (the 'from' end) and r_to at z = +half_height. */
#if defined(SN_HAS_CYLINDER) || defined(SN_HAS_FRUSTUM)

/* A capped primitive in each lane: the same one in every lane while the nearest hit is searched,
 * each lane's own winner for its surface. */
typedef struct {
    vec3 m, w;
    lreal half_height, mid_radius, slope, r_from, r_to, bound; /* layout.h SN_CAPPED_*, SN_FRUSTUM_* */
} Capped;

typedef struct {
    lreal shift, tl;
    luint part;  /* 0 trunk, 1 cap at 'from', 2 cap at 'to' */
    lreal side;  /* a trunk hit: the sign of d.n, -1 arriving from outside, +1 from inside */
} CappedRoot;

/* From a record's axis frame (layout.h SN_CAPPED_*, each a lane: the same or each lane's own) and
 * its radii, which cylinder.cl and frustum.cl read each from its own fields. */
inline Capped capped_make(const lreal *f, lreal mid_radius, lreal slope, lreal r_from, lreal r_to, lreal bound)
{
    Capped s;
    s.m = vload_l(f + SN_CAPPED_CENTER);
    s.half_height = f[SN_CAPPED_HALF_HEIGHT];
    s.w = vload_l(f + SN_CAPPED_AXIS);
    s.mid_radius = mid_radius;
    s.slope = slope;
    s.r_from = r_from;
    s.r_to = r_to;
    s.bound = bound;
    return s;
}

/* Nearest hit t > 0 (caller's ray parameter) or -1 in each lane; fills *root when non-null. */
inline lreal capped_solve(Capped s, vec3 o, vec3 d, CappedRoot *root)
{
    lreal shift = fmax(-vdot(vsub(o, s.m), d) - s.bound, R(0.0));
    vec3 o2 = vmad(o, shift, d);
    vec3 f = vsub(o2, s.m);
    vec3 l = vsub(f, vscale(vdot(f, d), d));
    lmask in_bound = !(vdot(l, l) > s.bound * s.bound); /* else it misses the bounding sphere */
    lreal tol = R(16.0) * SN_EPS * s.bound;              /* cap/trunk overlap at the rim */
    lreal fz = vdot(f, s.w), dz = vdot(d, s.w);
    vec3 u = vcross_accurate(f, s.w), v = vcross_accurate(d, s.w);
    lreal best = SN_REAL_MAX;
    luint part = 3u;

    /* trunk: a t^2 + 2 b t + c = 0 */
    lreal rho = s.mid_radius + s.slope * fz; /* radius at the origin's height */
    lreal kdz = s.slope * dz;
    lreal vl = vlength(v), ul2 = vdot(u, u), ul = sqrt(ul2);
    lreal a = (vl - fabs(kdz)) * (vl + fabs(kdz));
    lreal b = vdot(u, v) - kdz * rho;
    lreal gl = vlength(vsub(vscale(rho, v), vscale(kdz, u))), xl = vlength(vcross_accurate(u, v));
    lreal c = (ul - rho) * (ul + rho);
    /* Two forms of b^2 - ac; the one with the smaller propagated rounding of its inputs is used.
     * Lagrange's, a difference of two lengths squared, where b^2 and ac are large and cancel; b^2 - ac
     * itself (one fma) where a is small: for a ray nearly along a cone's generator gl and xl agree to
     * their last few bits and the Lagrange form is all rounding (a chord of 0.8 sizes went missing). */
    lreal scale = fabs(rho) * vl + fabs(kdz) * ul + ul * vl; /* of b, sqrt(ac) and the roots' chord */
    lreal e_lagrange = (gl + xl) * scale;
    lreal e_direct = fabs(b) * (ul * vl + fabs(kdz * rho)) + fabs(a) * (ul2 + rho * rho) + fabs(c) * (vl * vl + kdz * kdz);
    lreal disc = LSEL((gl - xl) * (gl + xl), diff_of_products(b, b, a, c), e_direct < e_lagrange);
    lmask real_roots = disc >= R(0.0);
    lreal q = -(b + copysign(sqrt(fmax(disc, R(0.0))), b));
    lreal t1 = q / a, t2 = c / q;
    lmask m = real_roots & (shift + t1 > R(0.0)) & (t1 < best) & (fabs(fz + t1 * dz) <= s.half_height + tol);
    best = LSEL(best, t1, m);
    part = USEL(part, 0u, m);
    /* The side a trunk hit is reached from, for its normal (capped_surface): d.n has the sign of
     * d/dt of the quadric, 2(a t + b) = -+2 sqrt(disc) sign(b) at t1 and t2, so the root taken says
     * it where the roots are told apart; near a tangent (the roots within 2^-8 of the quadric's
     * scale) the origin's side of the quadric, c's sign, says it. */
    lreal sb = copysign(R(1.0), b), side = -sb;
    m = real_roots & (shift + t2 > R(0.0)) & (t2 < best) & (fabs(fz + t2 * dz) <= s.half_height + tol);
    best = LSEL(best, t2, m);
    part = USEL(part, 0u, m);
    side = LSEL(side, sb, m);
    lmask near_tangent = sqrt(fmax(disc, R(0.0))) <= SN_TANGENT_TELL * scale;
    side = LSEL(side, LSEL(R(1.0), R(-1.0), c > R(0.0)), near_tangent);
    /* A cone's quadric has two nappes and its radius changes sign at the apex: there the rules
     * above failed intersect_vs_reference (rays along the axis re-hit): no side, the hit point's
     * normal as before */
    side = LSEL(side, R(0.0), I2M(s.slope != R(0.0)));

    /* caps: planes z = -half_height and z = +half_height, hit within their radius plus tol. A cone's apex, an end of
     * radius 0, keeps a cap of radius tol: the trunk roots of a ray through the tip can land just
     * past it (beyond half_height + tol), and the ray would be missed or hit on the far side. */
    lmask crosses = dz != R(0.0);
    lreal tb = (-s.half_height - fz) / dz, tt = (s.half_height - fz) / dz;
    vec3 pb = vmad(u, tb, v), pt = vmad(u, tt, v);
    lreal rb2 = (s.r_from + tol) * (s.r_from + tol), rt2 = (s.r_to + tol) * (s.r_to + tol);
    m = crosses & (shift + tb > R(0.0)) & (tb < best) & (vdot(pb, pb) <= rb2);
    best = LSEL(best, tb, m);
    part = USEL(part, 1u, m);
    m = crosses & (shift + tt > R(0.0)) & (tt < best) & (vdot(pt, pt) <= rt2);
    best = LSEL(best, tt, m);
    part = USEL(part, 2u, m);
    /* From inside (c < 0 and |fz| < half_height, in this solver's own view) a ray must leave. Where rounding
     * rejected every candidate, it leaves through the end plane it crosses first. (A ray leaving
     * near a cone's apex along a generator: its trunk roots, c/q with small q, land past the tip.) */
    m = I2M(part == 3u) & (c < R(0.0)) & (fabs(fz) < s.half_height) & crosses;
    best = LSEL(best, (copysign(s.half_height, dz) - fz) / dz, m);
    part = USEL(part, USEL(1u, 2u, dz > R(0.0)), m);
    lmask hit = in_bound & I2M(part != 3u);
    if (root) { root->shift = shift; root->tl = best; root->part = part; root->side = side; }
    return LSEL(R(-1.0), shift + best, hit);
}

inline Surf capped_surface(Capped s, vec3 o, vec3 d)
{
    CappedRoot r;
    capped_solve(s, o, d, &r);
    Surf out;
    vec3 o2 = vmad(o, r.shift, d);
    out.p = vmad(o2, r.tl, d);
    out.err = SN_EPS * (vmax_abs(out.p) + s.bound + fabs(r.tl));
    vec3 f = vsub(o2, s.m);
    vec3 pw = vmad(vcross_accurate(f, s.w), r.tl, vcross_accurate(d, s.w)); /* p x w */
    vec3 radial = vcross(s.w, pw);                                          /* p's part off the axis */
    lreal rl = vlength(radial);
    vec3 trunk = vnormalize(vsub(v3(radial.x / rl, radial.y / rl, radial.z / rl), vscale(s.slope, s.w)));
    /* Near a tangent the hit point's normal can give d.n the wrong sign (the root's error along the
     * ray tilts it), and a grazing ray from outside counted as arriving from inside was trapped in
     * the primitive. Where d.n disagrees with the side the solve found (a cylinder's only), its part
     * along d is set to that side, as large as it was. */
    lreal dn = vdot(d, trunk);
    lmask wrong = (r.side != R(0.0)) & !(dn * r.side > SN_TANGENT_FLOOR);
    trunk = vsel(trunk, vnormalize(vmad(trunk, r.side * fmax(fabs(dn), SN_TANGENT_FLOOR) - dn, d)), wrong);
    /* the apex of a cone: the axis, pointing out of the tip */
    trunk = vsel(trunk, vsel(vneg(s.w), s.w, s.r_to == R(0.0)), !(rl > R(0.0)));
    out.n = vsel(vsel(trunk, s.w, I2M(r.part == 2u)), vneg(s.w), I2M(r.part == 1u));
    return out;
}

/* What cylinder.cl and frustum.cl each need from their NAME_from (a record's fields to a Capped):
 * NAME_nearest, the nearest hit over n records at g (every lane the same record at a time);
 * NAME_load, each lane's record i; NAME_surface, each lane's surface on its record i; NAME_solve_at
 * and NAME_solve_lanes, one record's or each lane's own record's root. */
#define SN_CAPPED_KIND(NAME, STRIDE, KIND)                                                              \
    inline Capped NAME##_load(__global const real *g, uint n, luint i)                                 \
    {                                                                                                  \
        lreal f[STRIDE];                                                                               \
        table_real(g, STRIDE, n, i, f, STRIDE);                                                        \
        return NAME##_from(f);                                                                         \
    }                                                                                                  \
    inline Surf NAME##_surface(__global const real *g, uint n, luint i, vec3 o, vec3 d)                \
    {                                                                                                  \
        return capped_surface(NAME##_load(g, n, i), o, d);                                             \
    }                                                                                                  \
    /* record i (the same in every lane) solved: a BVH leaf's test (bvh.cl) */                         \
    inline lreal NAME##_solve_at(__global const real *g, uint i, vec3 o, vec3 d)                       \
    {                                                                                                  \
        lreal f[STRIDE];                                                                               \
        for (int k = 0; k < STRIDE; ++k) f[k] = (lreal)g[STRIDE * i + k];                              \
        return capped_solve(NAME##_from(f), o, d, 0);                                                  \
    }                                                                                                  \
    inline void NAME##_nearest(__global const real *g, uint n, vec3 o, vec3 d, Nearest *best)          \
    {                                                                                                  \
        for (uint i = 0; i < n; ++i) nearest_update(best, NAME##_solve_at(g, i, o, d), KIND, i);       \
    }                                                                                                  \
    /* each lane's record i solved in the lanes of m, -1 elsewhere (the per-lane traversal's) */       \
    inline lreal NAME##_solve_lanes(__global const real *g, luint i, lint m, vec3 o, vec3 d)           \
    {                                                                                                  \
        luint at = USEL(0u, i, m) * STRIDE;                                                            \
        lreal f[STRIDE];                                                                               \
        for (uint k = 0; k < STRIDE; ++k) f[k] = gather_real(g, at + k);                               \
        return LSEL(R(-1.0), capped_solve(NAME##_from(f), o, d, 0), I2M(m));                           \
    }
#endif
