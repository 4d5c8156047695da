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
 * Axis frame: z in [-hh, hh] along unit w from the centre m; radius r(z) = rm + k z, ra at z = -hh
 * (the 'from' end) and rb at z = +hh. */
#if defined(SN_HAS_CYLINDER) || defined(SN_HAS_FRUSTUM)

typedef struct {
    real3 m, w;
    real hh, rm, k, ra, rb, bound;
} Capped;

typedef struct {
    real shift, tl;
    uint part; /* 0 trunk, 1 cap at 'from', 2 cap at 'to' */
} CappedRoot;

/* Nearest hit t > 0 (caller's ray parameter) or -1; fills *root when non-null. */
inline real capped_solve(Capped s, real3 o, real3 d, CappedRoot *root)
{
    real shift = fmax(-dot(o - s.m, d) - s.bound, R(0.0));
    real3 o2 = o + shift * d;
    real3 f = o2 - s.m;
    real3 l = f - dot(f, d) * d;
    if (dot(l, l) > s.bound * s.bound) return R(-1.0); /* misses the bounding sphere */
    real tol = R(16.0) * SN_EPS * s.bound;             /* cap/trunk overlap at the rim */
    real fz = dot(f, s.w), dz = dot(d, s.w);
    real3 u = cross_accurate(f, s.w), v = cross_accurate(d, s.w);
    real best = SN_REAL_MAX;
    uint part = 3u;

    /* trunk: a t^2 + 2 b t + c = 0 */
    real rho = s.rm + s.k * fz; /* radius at the origin's height */
    real kdz = s.k * dz;
    real vl = length(v), ul2 = dot(u, u), ul = sqrt(ul2);
    real a = (vl - fabs(kdz)) * (vl + fabs(kdz));
    real b = dot(u, v) - kdz * rho;
    real gl = length(rho * v - kdz * u), xl = length(cross_accurate(u, v));
    real c = (ul - rho) * (ul + rho);
    /* Two forms of b^2 - ac; the one with the smaller propagated rounding of its inputs is used.
     * Lagrange's, a difference of two lengths squared, where b^2 and ac are large and cancel; b^2 - ac
     * itself (one fma) where a is small: for a ray nearly along a cone's generator gl and xl agree to
     * their last few bits and the Lagrange form is all rounding (a chord of 0.8 sizes went missing). */
    real e_lagrange = (gl + xl) * (fabs(rho) * vl + fabs(kdz) * ul + ul * vl);
    real e_direct = fabs(b) * (ul * vl + fabs(kdz * rho)) + fabs(a) * (ul2 + rho * rho) + fabs(c) * (vl * vl + kdz * kdz);
    real disc = e_direct < e_lagrange ? diff_of_products(b, b, a, c) : (gl - xl) * (gl + xl);
    if (disc >= R(0.0)) {
        real q = -(b + copysign(sqrt(disc), b));
        real t1 = q / a, t2 = c / q;
        if (shift + t1 > R(0.0) && t1 < best && fabs(fz + t1 * dz) <= s.hh + tol) { best = t1; part = 0u; }
        if (shift + t2 > R(0.0) && t2 < best && fabs(fz + t2 * dz) <= s.hh + tol) { best = t2; part = 0u; }
    }

    /* caps: planes z = -hh and z = +hh, hit within their radius plus tol. A cone's apex, an end of
     * radius 0, keeps a cap of radius tol: the trunk roots of a ray through the tip can land just
     * past it (beyond hh + tol), and the ray would be missed or hit on the far side. */
    if (dz != R(0.0)) {
        real tb = (-s.hh - fz) / dz, tt = (s.hh - fz) / dz;
        real3 pb = u + tb * v, pt = u + tt * v;
        real rb2 = (s.ra + tol) * (s.ra + tol), rt2 = (s.rb + tol) * (s.rb + tol);
        if (shift + tb > R(0.0) && tb < best && dot(pb, pb) <= rb2) { best = tb; part = 1u; }
        if (shift + tt > R(0.0) && tt < best && dot(pt, pt) <= rt2) { best = tt; part = 2u; }
    }
    /* From inside (c < 0 and |fz| < hh, in this solver's own view) a ray must leave. Where rounding
     * rejected every candidate, it leaves through the end plane it crosses first. (A ray leaving
     * near a cone's apex along a generator: its trunk roots, c/q with small q, land past the tip.) */
    if (part == 3u && c < R(0.0) && fabs(fz) < s.hh && dz != R(0.0)) {
        best = (copysign(s.hh, dz) - fz) / dz;
        part = dz > R(0.0) ? 2u : 1u;
    }
    if (part == 3u) return R(-1.0);
    if (root) { root->shift = shift; root->tl = best; root->part = part; }
    return shift + best;
}

inline Surface capped_surface(Capped s, real3 o, real3 d)
{
    CappedRoot r;
    capped_solve(s, o, d, &r);
    Surface out;
    real3 o2 = o + r.shift * d;
    out.p = o2 + r.tl * d;
    out.err = SN_EPS * (max_abs3(out.p) + s.bound + fabs(r.tl));
    if (r.part == 1u) {
        out.n = -s.w;
    } else if (r.part == 2u) {
        out.n = s.w;
    } else {
        real3 f = o2 - s.m;
        real3 pw = cross_accurate(f, s.w) + r.tl * cross_accurate(d, s.w); /* p x w */
        real3 radial = cross(s.w, pw);                                      /* p's part off the axis */
        real rl = length(radial);
        if (rl > R(0.0))
            out.n = normalize(radial / rl - s.k * s.w);
        else /* the apex of a cone: the axis, pointing out of the tip */
            out.n = s.rb == R(0.0) ? s.w : -s.w;
    }
    return out;
}
#endif
