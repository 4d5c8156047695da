/* intersect_ref.c — the double-precision yardstick for snell's ray/primitive intersections.
 *
 * Written from the geometry, not from the OpenCL kernels. Cylinders and frustums follow the seed
 * document ("New Primatives"): the ray is moved into the primitive's axis frame (axis = z, 'from'
 * at the origin, the body in 0 <= z <= h), the two flat caps are ray/plane tests with a radius
 * check, and the trunk x^2 + y^2 = r(z)^2 is a quadratic in t. Spheres use the Ray Tracing Gems
 * formulation (Haines et al. 2019, ch. 7). Every quadratic a t^2 + 2 b' t + c = 0 is solved in the
 * cancellation-free form q = -(b' + sign(b') sqrt(disc)), roots q/a and c/q (Numerical Recipes
 * §5.6), and the discriminant b'^2 - ac is never formed by that subtraction: Lagrange's identity
 * rewrites it as a signed sum of squared 2x2 determinants, so a distant origin does not cancel it
 * away (RTG ch. 7 makes the same point for the sphere).
 *
 * The rim tests (0 <= z <= h on the trunk, distance <= radius on a cap) carry a slack of a few
 * ulps of the coordinates' magnitude (rim_slack below) so that the closed surface is watertight:
 * with exact comparisons a ray aimed exactly at a rim slips between cap and trunk about once in
 * 250 tries. The price, a solid larger by ~1e-15 of the coordinates' magnitude at its rims and
 * apex, is far below float32 resolution, and such rays have edge distances of that order.
 *
 * The edge distances are exact (up to a numerical minimisation's tolerance), not heuristics: see
 * the comment above ref_edge_distance_sphere. */
#include "intersect_ref.h"

#include <float.h>
#include <math.h>
#include <stddef.h>

#include "ref_vec.h"

#define REF_PI 3.14159265358979323846

/* ---- small vector helpers --------------------------------------------------------------- */

static RefVec3 v_normalize(RefVec3 a)
{
    double l = len(a);
    return l > 0.0 ? mul(a, 1.0 / l) : a;
}

static RefHit ref_miss(void)
{
    RefHit h;
    h.hit = 0;
    h.t = INFINITY;
    h.n = vv(0.0, 0.0, 0.0);
    h.part = -1;
    return h;
}

/* Orthonormal b1, b2 completing the unit vector n. Duff et al., "Building an Orthonormal Basis,
 * Revisited", JCGT 6(1), 2017: branch-free and accurate for every n, including n near -z where
 * Frisvad's original formula loses all precision. */
static void onb(RefVec3 n, RefVec3 *b1, RefVec3 *b2)
{
    double sign = copysign(1.0, n.z);
    double a = -1.0 / (sign + n.z);
    double b = n.x * n.y * a;
    *b1 = vv(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    *b2 = vv(b, sign + n.y * n.y * a, -n.y);
}

/* ---- quadratic -------------------------------------------------------------------------- */

/* Real roots of a t^2 + 2 bh t + c = 0, where disc = bh^2 - a c is supplied by the caller in a
 * cancellation-free form. Stable form (Numerical Recipes §5.6): q = -(bh + sign(bh) sqrt(disc)),
 * t = q/a and t = c/q, so neither root is a difference of nearly equal numbers. a == 0 (ray
 * parallel to the cylinder axis, or to a cone generator) degenerates to the linear root -c/(2 bh);
 * an infinite or NaN root (a tiny but non-zero) is left for the caller to reject. Returns the
 * number of roots written to t[]. */
static int solve_quadratic(double a, double bh, double c, double disc, double t[2])
{
    if (a == 0.0) {
        if (bh == 0.0)
            return 0; /* the ray never crosses (or lies in) the surface: no isolated root */
        t[0] = -c / (2.0 * bh);
        return 1;
    }
    if (!(disc >= 0.0)) /* also rejects NaN */
        return 0;
    double q = -(bh + copysign(sqrt(disc), bh));
    if (q == 0.0) { /* bh == 0 and disc == 0: double root at -bh/a = 0 */
        t[0] = 0.0;
        return 1;
    }
    t[0] = q / a;
    t[1] = c / q;
    return 2;
}

/* ---- axis frame ------------------------------------------------------------------------- */

typedef struct {
    RefVec3 base;    /* 'from' */
    RefVec3 u, v, w; /* orthonormal, w = (to - from)/h */
    double h;        /* |to - from| */
} AxisFrame;

static int axis_frame(RefVec3 from, RefVec3 to, AxisFrame *f)
{
    RefVec3 ax = sub(to, from);
    double h = len(ax);
    if (!(h > 0.0) || !isfinite(h))
        return 0;
    f->base = from;
    f->h = h;
    f->w = mul(ax, 1.0 / h);
    onb(f->w, &f->u, &f->v);
    return 1;
}

static RefVec3 frame_point(const AxisFrame *f, RefVec3 p)
{
    RefVec3 q = sub(p, f->base);
    return vv(dot(q, f->u), dot(q, f->v), dot(q, f->w));
}

static RefVec3 frame_dir(const AxisFrame *f, RefVec3 d)
{
    return vv(dot(d, f->u), dot(d, f->v), dot(d, f->w));
}

static RefVec3 frame_to_world(const AxisFrame *f, RefVec3 n)
{
    return add(add(mul(f->u, n.x), mul(f->v, n.y)), mul(f->w, n.z));
}

#ifndef REF_RIM_SLACK
#define REF_RIM_SLACK 16.0
#endif

/* Tolerance of the rim tests (trunk: 0 <= z <= h, cap: distance <= radius). Where the trunk and a
 * cap meet, both tests are decided by quantities carrying a few rounding errors of the
 * coordinates' magnitude; with exact comparisons a ray entering exactly through a rim then slips
 * between the two pieces about once in 250 tries and reports the far side. Widening both tests by
 * REF_RIM_SLACK ulps of that magnitude makes the pieces overlap instead: the solid is watertight,
 * and the price is that a ray passing outside a rim by less than ~1e-15 of the coordinates'
 * magnitude counts as touching it (its edge distance says so). */
static double rim_slack(RefVec3 lo, RefVec3 ld, double t, double extent)
{
    return REF_RIM_SLACK * DBL_EPSILON * (len(lo) + fabs(t) * len(ld) + extent);
}

/* Nearest candidate so far, in the axis frame. */
typedef struct {
    double t;
    int part;
    RefVec3 n; /* frame coordinates */
} Nearest;

static void consider(Nearest *best, double t, double tmin, int part, RefVec3 n)
{
    if (t > tmin && t < best->t && isfinite(t)) {
        best->t = t;
        best->part = part;
        best->n = n;
    }
}

/* The two flat caps, z = 0 (radius r0, part 1, outward normal -z) and z = h (radius r1, part 2,
 * +z): a ray/plane test, then "distance from the cap centre <= radius" (seed document). An end
 * of radius 0 (a cone apex) has no cap. A ray parallel to the cap planes (dz == 0) cannot cross
 * them; if it lies in one it only touches the solid along the cap, and its entry through the rim
 * is reported by the trunk. */
static void frame_caps(RefVec3 o, RefVec3 d, double tmin, double h, double r0, double r1,
                       Nearest *best)
{
    if (d.z == 0.0)
        return;
    for (int end = 0; end < 2; end++) {
        double rc = end ? r1 : r0;
        if (!(rc > 0.0))
            continue;
        double t = ((end ? h : 0.0) - o.z) / d.z;
        if (!(t > tmin) || !(t < best->t))
            continue;
        double x = o.x + t * d.x, y = o.y + t * d.y;
        if (hypot(x, y) <= rc + rim_slack(o, d, t, rc))
            consider(best, t, tmin, end + 1, vv(0.0, 0.0, end ? 1.0 : -1.0));
    }
}

static RefHit finish(const AxisFrame *f, const Nearest *best)
{
    if (!(best->part >= 0))
        return ref_miss();
    RefHit h;
    h.hit = 1;
    h.t = best->t;
    h.n = v_normalize(frame_to_world(f, best->n));
    h.part = best->part;
    return h;
}

/* ---- primitives ------------------------------------------------------------------------- */

RefHit ref_sphere(RefVec3 o, RefVec3 d, double tmin, RefVec3 center, double radius)
{
    double a = dot(d, d);
    if (!(radius > 0.0) || !(a > 0.0) || !isfinite(a))
        return ref_miss();
    /* Haines et al., Ray Tracing Gems ch. 7: with f = o - c and d^ = d/|d|, the discriminant
     * b'^2 - ac equals a (r^2 - |f - (f.d^)d^|^2); the perpendicular offset is computed directly,
     * so no large |f|^2 terms cancel for distant origins. Both differences of squares are
     * factored, (r - l)(r + l), to keep their relative accuracy near tangency / the surface. */
    RefVec3 f = sub(o, center);
    double bh = dot(f, d);
    RefVec3 dh = mul(d, 1.0 / sqrt(a));
    double lp = len(sub(f, mul(dh, dot(f, dh))));
    double disc = a * ((radius - lp) * (radius + lp));
    double lf = len(f);
    double c = (lf - radius) * (lf + radius);
    double roots[2];
    int nr = solve_quadratic(a, bh, c, disc, roots);
    double best = INFINITY;
    for (int i = 0; i < nr; i++)
        if (roots[i] > tmin && roots[i] < best && isfinite(roots[i]))
            best = roots[i];
    if (!isfinite(best))
        return ref_miss();
    RefHit h;
    h.hit = 1;
    h.t = best;
    h.n = v_normalize(add(f, mul(d, best))); /* hit point relative to the centre */
    h.part = 0;
    return h;
}

RefHit ref_plane(RefVec3 o, RefVec3 d, double tmin, RefVec3 point, RefVec3 normal)
{
    double nl = len(normal);
    double denom = dot(d, normal);
    if (!(nl > 0.0) || denom == 0.0)
        return ref_miss();
    double t = dot(sub(point, o), normal) / denom;
    if (!(t > tmin) || !isfinite(t))
        return ref_miss();
    RefHit h;
    h.hit = 1;
    h.t = t;
    h.n = mul(normal, 1.0 / nl); /* two-sided surface: report the given normal */
    h.part = 0;
    return h;
}

RefHit ref_cylinder(RefVec3 o, RefVec3 d, double tmin, RefVec3 from, RefVec3 to, double radius)
{
    AxisFrame f;
    if (!(radius > 0.0) || !axis_frame(from, to, &f))
        return ref_miss();
    RefVec3 lo = frame_point(&f, o), ld = frame_dir(&f, d);
    Nearest best = {INFINITY, -1, {0.0, 0.0, 0.0}};

    /* Trunk: |(lo + t ld)_xy|^2 = r^2, i.e. a = |ld_xy|^2, b' = lo_xy.ld_xy, c = |lo_xy|^2 - r^2.
     * Lagrange's identity: b'^2 - ac = a r^2 - (lo_xy x ld_xy)^2, the 2D cross product being
     * |ld_xy| times the distance from the axis to the ray's projected line. */
    double a = ld.x * ld.x + ld.y * ld.y;
    double bh = lo.x * ld.x + lo.y * ld.y;
    double rho_o = hypot(lo.x, lo.y);
    double c = (rho_o - radius) * (rho_o + radius);
    double cross = fabs(lo.x * ld.y - lo.y * ld.x);
    double sar = sqrt(a) * radius;
    double disc = (sar - cross) * (sar + cross);
    double roots[2];
    int nr = solve_quadratic(a, bh, c, disc, roots);
    for (int i = 0; i < nr; i++) {
        double t = roots[i];
        if (!(t > tmin) || !isfinite(t))
            continue;
        double z = lo.z + t * ld.z;
        double zs = rim_slack(lo, ld, t, f.h);
        if (!(z >= -zs && z <= f.h + zs))
            continue;
        double x = lo.x + t * ld.x, y = lo.y + t * ld.y;
        double rho = hypot(x, y); /* ~ radius > 0 on the trunk */
        RefVec3 n = rho > 0.0 ? vv(x / rho, y / rho, 0.0) : vv(1.0, 0.0, 0.0);
        consider(&best, t, tmin, 0, n);
    }
    frame_caps(lo, ld, tmin, f.h, radius, radius, &best);
    return finish(&f, &best);
}

RefHit ref_frustum(RefVec3 o, RefVec3 d, double tmin, RefVec3 from, RefVec3 to, double r_from,
                   double r_to)
{
    AxisFrame f;
    if (!(r_from >= 0.0) || !(r_to >= 0.0) || !(r_from > 0.0 || r_to > 0.0) ||
        !isfinite(r_from) || !isfinite(r_to) || !axis_frame(from, to, &f))
        return ref_miss();
    RefVec3 lo = frame_point(&f, o), ld = frame_dir(&f, d);
    Nearest best = {INFINITY, -1, {0.0, 0.0, 0.0}};
    double h = f.h;
    double k = (r_to - r_from) / h; /* slope dr/dz */

    /* Trunk: x^2 + y^2 = r(z)^2 with r(z) = r0 + k z, z = lo.z + t ld.z. Writing R = r(lo.z) (the
     * signed radius of the infinite double cone at the origin's height) and kd = k ld.z, with
     * P = (lo.x, lo.y, R), D = (ld.x, ld.y, kd) and the form <X,Y> = X1Y1 + X2Y2 - X3Y3:
     *   a = <D,D>,  b' = <P,D>,  c = <P,P>,
     * and Lagrange's identity for a diagonal form gives
     *   b'^2 - ac = (lo.x kd - R ld.x)^2 + (lo.y kd - R ld.y)^2 - (lo.x ld.y - lo.y ld.x)^2.
     * a < 0 (ray steeper than the generators) is legitimate: the roots then lie on both nappes of
     * the double cone, and the mirrored nappe (beyond the apex) is removed by 0 <= z <= h, where
     * r(z) >= 0. a == 0 (ray parallel to a generator) gives the single linear root. */
    double R = r_from + k * lo.z;
    double kd = k * ld.z;
    double rho_d = hypot(ld.x, ld.y);
    double a = (rho_d - fabs(kd)) * (rho_d + fabs(kd));
    double bh = lo.x * ld.x + lo.y * ld.y - R * kd;
    double rho_o = hypot(lo.x, lo.y);
    double c = (rho_o - fabs(R)) * (rho_o + fabs(R));
    double m12 = hypot(lo.x * kd - R * ld.x, lo.y * kd - R * ld.y);
    double m3 = fabs(lo.x * ld.y - lo.y * ld.x);
    double disc = (m12 - m3) * (m12 + m3);
    double roots[2];
    int nr = solve_quadratic(a, bh, c, disc, roots);
    double nk = 1.0 / sqrt(1.0 + k * k);
    for (int i = 0; i < nr; i++) {
        double t = roots[i];
        if (!(t > tmin) || !isfinite(t))
            continue;
        double z = lo.z + t * ld.z;
        double zs = rim_slack(lo, ld, t, h);
        if (!(z >= -zs && z <= h + zs))
            continue;
        double s = z / h;
        /* Reject the mirrored nappe: r(z) < 0 lies beyond an apex. For z in [0, h] the convex
         * combination below is >= 0 exactly; the check bites in the rounding slack beyond an
         * apex, where it admits only roots within the slack of the apex point itself (so a ray
         * through the apex does not slip past it, as at a rim). */
        double rz = r_from * (1.0 - s) + r_to * s;
        if (!(rz >= -fabs(k) * zs))
            continue;
        double x = lo.x + t * ld.x, y = lo.y + t * ld.y;
        double rho = hypot(x, y);
        RefVec3 n;
        if (rho > zs) {
            /* Gradient of rho - r(z): (x/rho, y/rho, -k), outward and tilted by the slope. */
            n = vv(x / rho * nk, y / rho * nk, -k * nk);
        } else {
            /* At an apex (to within the rounding slack) the surface has no tangent plane and
             * the radial direction is noise: report the axis direction pointing away from the
             * base (the mean of the normals around the apex), never NaN. */
            n = vv(0.0, 0.0, z > 0.5 * h ? 1.0 : -1.0);
        }
        consider(&best, t, tmin, 0, n);
    }
    frame_caps(lo, ld, tmin, h, r_from, r_to, &best);
    return finish(&f, &best);
}

/* ---- edge distances ----------------------------------------------------------------------
 *
 * Definition used throughout: the smallest distance by which the ray must be translated
 * perpendicular to its direction for its hit/miss status (hit with t > 0) to change, divided by
 * the primitive's size (sphere: r; cylinder/frustum: max(r_from, r_to, |to - from|)). When no
 * perpendicular translation can change the status (the whole primitive lies at or behind the
 * plane through the origin perpendicular to d) the result is +INFINITY.
 *
 * A perpendicular translation leaves the origin's coordinate along d unchanged, so the half-line
 * hits the convex solid K iff the translation vector lies in C = proj(K ∩ {x : (x-o).d >= 0}),
 * the projection along d onto the plane through o perpendicular to d. C is convex, so with h_C its
 * support function in that plane, min over unit e of h_C(e) is +(distance from o to the boundary
 * of C) when o is inside C (a hit) and -(distance from o to C) when outside (a miss): the answer
 * is |min_e h_C(e)|. For a sphere that is closed-form; for cylinders and frustums h_C is closed
 * form too (clipped_support) and the minimisation over e is a one-dimensional search, exact up
 * to its tolerance (~1e-13 of the size) rather than a heuristic: about 550 support evaluations,
 * ~10 microseconds per ray. */

double ref_edge_distance_sphere(RefVec3 o, RefVec3 d, RefVec3 center, double radius)
{
    double dl = len(d);
    if (!(radius > 0.0) || !(dl > 0.0))
        return INFINITY;
    RefVec3 dh = mul(d, 1.0 / dl);
    RefVec3 f = sub(o, center);
    double p = dot(f, dh);                        /* origin's coordinate along d, centre at 0 */
    double rho = len(sub(f, mul(dh, p)));   /* perpendicular offset: the variable moved */
    double flip;
    if (p < 0.0) {
        /* Centre ahead: hit iff rho <= r (an inside origin has rho < r as well). */
        flip = fabs(rho - radius);
    } else if (p < radius) {
        /* Centre beside/behind: only the cap ahead of the origin's plane counts, whose outline
         * is the circle of radius s = sqrt(r^2 - p^2); |rho - s| = |rho^2 + p^2 - r^2|/(rho + s). */
        double s = sqrt((radius - p) * (radius + p));
        double lf = len(f);
        flip = fabs((lf - radius) * (lf + radius)) / (rho + s);
    } else {
        return INFINITY; /* the whole sphere is at or behind the origin's plane */
    }
    return flip / radius;
}

typedef struct {
    RefVec3 c[2]; /* rim centres relative to the ray origin */
    double r[2];
    RefVec3 w;    /* unit axis */
} SolidFrustum;

/* h_K(u) = max_{x in K} u.x for K = conv(disc 0 ∪ disc 1): the support of a convex hull is the
 * maximum of the supports, and a disc's is c.u + r |u - (u.w)w|. *arg gets a maximiser. */
static double solid_support(const SolidFrustum *k, RefVec3 u, RefVec3 *arg)
{
    RefVec3 up = sub(u, mul(k->w, dot(u, k->w)));
    double lup = len(up);
    double best = -INFINITY;
    for (int i = 0; i < 2; i++) {
        double s = dot(k->c[i], u) + k->r[i] * lup;
        if (s > best) {
            best = s;
            if (arg)
                *arg = lup > 0.0 ? add(k->c[i], mul(up, k->r[i] / lup)) : k->c[i];
        }
    }
    return best;
}

typedef double (*scalar_fn)(void *ctx, double x);

/* Golden-section search for the minimum of a unimodal f on [lo, hi]; returns the smallest value
 * seen (endpoints excluded; callers compare those themselves). */
static double golden_min(scalar_fn fn, void *ctx, double lo, double hi, int iters)
{
    const double g = 0.61803398874989484820; /* (sqrt 5 - 1)/2 */
    double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
    double f1 = fn(ctx, x1), f2 = fn(ctx, x2);
    double best = f1 < f2 ? f1 : f2;
    for (int i = 0; i < iters; i++) {
        if (f1 <= f2) {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = fn(ctx, x1);
            if (f1 < best)
                best = f1;
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = fn(ctx, x2);
            if (f2 < best)
                best = f2;
        }
    }
    return best;
}

typedef struct {
    const SolidFrustum *k;
    RefVec3 dh, e1, e2; /* unit ray direction and an orthonormal basis of its normal plane */
    int clipped;        /* part of K lies behind the origin's plane */
} FlipCtx;

/* Candidate points for the minimisation in clipped_support: the real roots of
 * a x^2 + 2 bh x + c = 0 or, when rounding leaves a (double) root's discriminant slightly
 * negative, the vertex -bh/a (an extra candidate only costs an evaluation, a lost one could cost
 * the minimum). */
static int candidate_roots(double a, double bh, double c, double x[2])
{
    if (a == 0.0) {
        if (bh == 0.0)
            return 0;
        x[0] = -c / (2.0 * bh);
        return 1;
    }
    double disc = bh * bh - a * c;
    if (!(disc > 0.0)) {
        x[0] = -bh / a;
        return 1;
    }
    double q = -(bh + copysign(sqrt(disc), bh));
    x[0] = q / a;
    x[1] = q != 0.0 ? c / q : x[0];
    return 2;
}

/* Support of C = proj(K ∩ {x.dh >= 0}) in the direction e ⊥ dh. Where a maximiser of e over K
 * already lies ahead of the origin's plane it is h_K(e). Otherwise, by Lagrange duality (Slater's
 * condition holds because part of K lies strictly ahead of the plane),
 *   h_C(e) = min_{λ >= 0} φ(λ),  φ(λ) = h_K(e + λ dh) = max_i g_i(λ),
 *   g_i(λ) = α_i + β_i λ + r_i sqrt(Q(λ)),  α_i = c_i.e, β_i = c_i.dh,
 *   Q(λ) = |e⊥ + λ dh⊥|^2 = A + 2Bλ + Cλ^2   (⊥: the component normal to the axis).
 * φ is convex and made of the two smooth pieces g_0, g_1, so its minimiser is λ = 0, a
 * stationary point of one piece, or a crossing g_0 = g_1, and each of those is a root of a
 * quadratic in λ (the square root is shared, because both discs have the same axis):
 *   g_i' = 0      =>  C κ λ^2 + 2 B κ λ + (r_i^2 B^2 - β_i^2 A) = 0,   κ = r_i^2 C - β_i^2,
 *   g_0 = g_1     =>  (δr^2 C - δβ^2) λ^2 + 2 (δr^2 B - δα δβ) λ + (δr^2 A - δα^2) = 0,
 * with δ the differences of disc 0 and disc 1. Squaring adds spurious roots, which is harmless:
 * φ is evaluated at every candidate and at none is it below the minimum. */
static double clipped_support(const FlipCtx *c, RefVec3 e)
{
    RefVec3 arg;
    double h0 = solid_support(c->k, e, &arg);
    if (!c->clipped || dot(arg, c->dh) >= 0.0)
        return h0;
    const SolidFrustum *k = c->k;
    RefVec3 ep = sub(e, mul(k->w, dot(e, k->w)));
    RefVec3 dp = sub(c->dh, mul(k->w, dot(c->dh, k->w)));
    double A = dot(ep, ep), B = dot(ep, dp), C = dot(dp, dp);
    double al[2], be[2];
    for (int i = 0; i < 2; i++) {
        al[i] = dot(k->c[i], e);
        be[i] = dot(k->c[i], c->dh);
    }
    double cand[6];
    int nc = 0;
    for (int i = 0; i < 2; i++) {
        double r2 = k->r[i] * k->r[i], kap = r2 * C - be[i] * be[i];
        nc += candidate_roots(C * kap, B * kap, r2 * B * B - be[i] * be[i] * A, cand + nc);
    }
    double dr = k->r[0] - k->r[1], da = al[0] - al[1], db = be[0] - be[1];
    nc += candidate_roots(dr * dr * C - db * db, dr * dr * B - da * db, dr * dr * A - da * da,
                          cand + nc);
    double best = h0; /* λ = 0 */
    for (int j = 0; j < nc; j++) {
        double lam = cand[j];
        if (!(lam > 0.0) || !isfinite(lam))
            continue;
        double sq = len(add(ep, mul(dp, lam)));
        double g0 = al[0] + be[0] * lam + k->r[0] * sq;
        double g1 = al[1] + be[1] * lam + k->r[1] * sq;
        double phi = g0 > g1 ? g0 : g1;
        if (phi < best)
            best = phi;
    }
    return best;
}

static double theta_fn(void *vctx, double th)
{
    const FlipCtx *c = vctx;
    RefVec3 e = add(mul(c->e1, cos(th)), mul(c->e2, sin(th)));
    return clipped_support(c, e);
}

#define FLIP_SAMPLES 64
#define FLIP_REFINE 8

/* |min over unit e ⊥ d of h_C(e)|: the distance from the origin to the boundary of C. h_C(θ) can
 * have several local minima (one per flat side or corner of C), so it is sampled at 64 angles and
 * every sampled local minimum (the best 8) is refined by golden-section search over its two
 * neighbouring intervals. */
static double solid_flip_distance(const SolidFrustum *k, RefVec3 d)
{
    double dl = len(d);
    if (!(dl > 0.0) || !isfinite(dl))
        return INFINITY;
    FlipCtx c;
    c.k = k;
    c.dh = mul(d, 1.0 / dl);
    if (!(solid_support(k, c.dh, NULL) > 0.0))
        return INFINITY; /* nothing of K lies ahead of the origin's plane */
    c.clipped = solid_support(k, mul(c.dh, -1.0), NULL) > 0.0;
    onb(c.dh, &c.e1, &c.e2);

    double hv[FLIP_SAMPLES];
    const double step = 2.0 * REF_PI / FLIP_SAMPLES;
    double m = INFINITY;
    for (int i = 0; i < FLIP_SAMPLES; i++) {
        hv[i] = theta_fn(&c, i * step);
        if (hv[i] < m)
            m = hv[i];
    }
    /* Pick the sampled local minima, smallest first. */
    int used[FLIP_SAMPLES] = {0};
    for (int r = 0; r < FLIP_REFINE; r++) {
        int bi = -1;
        for (int i = 0; i < FLIP_SAMPLES; i++) {
            double prev = hv[(i + FLIP_SAMPLES - 1) % FLIP_SAMPLES];
            double next = hv[(i + 1) % FLIP_SAMPLES];
            if (!used[i] && hv[i] <= prev && hv[i] <= next && (bi < 0 || hv[i] < hv[bi]))
                bi = i;
        }
        if (bi < 0)
            break;
        used[bi] = 1;
        double v = golden_min(theta_fn, &c, (bi - 1) * step, (bi + 1) * step, 60);
        if (v < m)
            m = v;
    }
    return fabs(m);
}

double ref_edge_distance_frustum(RefVec3 o, RefVec3 d, RefVec3 from, RefVec3 to, double r_from,
                                 double r_to)
{
    AxisFrame f;
    if (!(r_from >= 0.0) || !(r_to >= 0.0) || !(r_from > 0.0 || r_to > 0.0) ||
        !isfinite(r_from) || !isfinite(r_to) || !axis_frame(from, to, &f))
        return INFINITY; /* not a primitive: never hit */
    SolidFrustum k;
    k.c[0] = sub(from, o);
    k.c[1] = sub(to, o);
    k.r[0] = r_from;
    k.r[1] = r_to;
    k.w = f.w;
    double size = fmax(fmax(r_from, r_to), f.h);
    return solid_flip_distance(&k, d) / size;
}

double ref_edge_distance_cylinder(RefVec3 o, RefVec3 d, RefVec3 from, RefVec3 to, double radius)
{
    if (!(radius > 0.0))
        return INFINITY;
    return ref_edge_distance_frustum(o, d, from, to, radius, radius);
}

/* ---- rim distances ---------------------------------------------------------------------- */

/* Distance from the hit point to the nearer rim circle (or apex), in the point's meridian plane:
 * hypot(rho - rc, z - zc), which for rc = 0 is the distance to the apex. */
static double rim_distance(RefHit hit, RefVec3 o, RefVec3 d, RefVec3 from, RefVec3 to,
                           double r_from, double r_to)
{
    AxisFrame f;
    if (!hit.hit || !axis_frame(from, to, &f))
        return INFINITY;
    RefVec3 p = frame_point(&f, add(o, mul(d, hit.t)));
    double rho = hypot(p.x, p.y);
    double d0 = hypot(rho - r_from, p.z);
    double d1 = hypot(rho - r_to, p.z - f.h);
    return fmin(d0, d1) / fmax(fmax(r_from, r_to), f.h);
}

double ref_rim_distance_frustum(RefVec3 o, RefVec3 d, double tmin, RefVec3 from, RefVec3 to,
                                double r_from, double r_to)
{
    RefHit hit = ref_frustum(o, d, tmin, from, to, r_from, r_to);
    return rim_distance(hit, o, d, from, to, r_from, r_to);
}

double ref_rim_distance_cylinder(RefVec3 o, RefVec3 d, double tmin, RefVec3 from, RefVec3 to,
                                 double radius)
{
    RefHit hit = ref_cylinder(o, d, tmin, from, to, radius);
    return rim_distance(hit, o, d, from, to, radius, radius);
}
