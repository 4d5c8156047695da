/* test_reference.c — checks the double-precision reference intersections (host/reference) against
 * analytic answers, against each other (frustum with equal radii vs cylinder), against an
 * independent point-in-solid test along random rays, and checks the edge distances against
 * brute-force perturbation. Standalone: exits 0 when everything passes, 1 with messages otherwise.
 *
 * Build: gcc -std=c11 -O2 -Wall -Wextra -Werror -Ihost/reference -Itests host/reference/intersect_ref.c \
 *            tests/check.c tests/test_reference.c -lm -o /tmp/t_ref && /tmp/t_ref */
#include "intersect_ref.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <time.h>

#include "check.h"
#include "random.h"
#include "ref_vec.h"

#define PI 3.14159265358979323846

#ifndef EDGE_BF_RAYS
#define EDGE_BF_RAYS 600 /* rays whose edge distance is checked by brute force */
#endif

/* ---- vectors, random numbers, rigid transforms ------------------------------------------ */

static int finite3(RefVec3 a) { return isfinite(a.x) && isfinite(a.y) && isfinite(a.z); }

static uint64_t g_rng = 0x9e3779b97f4a7c15u;
static double rnd(void) { return th_splitmix(&g_rng); }
static double rnd_in(double lo, double hi) { return lo + (hi - lo) * rnd(); }
static double rnd_log(double lo, double hi) { return lo * pow(hi / lo, rnd()); }
static RefVec3 rnd_unit(void)
{
    double z = rnd_in(-1.0, 1.0), ph = rnd_in(0.0, 2.0 * PI), s = sqrt(1.0 - z * z);
    return vv(s * cos(ph), s * sin(ph), z);
}
/* Two unit vectors completing n (independent of the library's basis construction). */
static void perp_basis(RefVec3 n, RefVec3 *a, RefVec3 *b)
{
    RefVec3 h = fabs(n.x) < 0.6 ? vv(1, 0, 0) : vv(0, 1, 0);
    *a = unit(cross(n, h));
    *b = cross(n, *a);
}

/* world = s * M local + T; directions and normals transform by M. */
typedef struct {
    double m[3][3];
    RefVec3 t;
    double s;
} Xf;

static Xf xf_identity(void)
{
    Xf x = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {0, 0, 0}, 1.0};
    return x;
}

static Xf xf_random(void)
{
    /* Uniform random rotation from a uniform unit quaternion (Shoemake, Graphics Gems III). */
    double u1 = rnd(), u2 = rnd_in(0, 2 * PI), u3 = rnd_in(0, 2 * PI);
    double a = sqrt(1 - u1) * sin(u2), b = sqrt(1 - u1) * cos(u2);
    double c = sqrt(u1) * sin(u3), w = sqrt(u1) * cos(u3);
    Xf x;
    x.m[0][0] = 1 - 2 * (b * b + c * c);
    x.m[0][1] = 2 * (a * b - c * w);
    x.m[0][2] = 2 * (a * c + b * w);
    x.m[1][0] = 2 * (a * b + c * w);
    x.m[1][1] = 1 - 2 * (a * a + c * c);
    x.m[1][2] = 2 * (b * c - a * w);
    x.m[2][0] = 2 * (a * c - b * w);
    x.m[2][1] = 2 * (b * c + a * w);
    x.m[2][2] = 1 - 2 * (a * a + b * b);
    x.s = rnd_log(0.01, 100.0);
    x.t = mul(vv(rnd_in(-50, 50), rnd_in(-50, 50), rnd_in(-50, 50)), x.s);
    return x;
}

static RefVec3 xv(const Xf *x, RefVec3 v)
{
    return vv(x->m[0][0] * v.x + x->m[0][1] * v.y + x->m[0][2] * v.z,
             x->m[1][0] * v.x + x->m[1][1] * v.y + x->m[1][2] * v.z,
             x->m[2][0] * v.x + x->m[2][1] * v.y + x->m[2][2] * v.z);
}
static RefVec3 xp(const Xf *x, RefVec3 p) { return add(mul(xv(x, p), x->s), x->t); }

static int close_rel(double a, double b, double tol)
{
    return fabs(a - b) <= tol * fmax(fabs(a), fabs(b));
}
static int vclose(RefVec3 a, RefVec3 b, double tol) { return len(sub(a, b)) <= tol; }
static int is_unit(RefVec3 n) { return finite3(n) && fabs(len(n) - 1.0) < 1e-12; }

/* ---- a primitive under test ------------------------------------------------------------- */

enum { P_SPHERE, P_CYL, P_FRUSTUM };

typedef struct {
    int kind;
    RefVec3 a, b; /* sphere: centre; cylinder/frustum: from, to */
    double r0, r1;
} Prim;

static Prim prim_xf(Prim p, const Xf *x)
{
    p.a = xp(x, p.a);
    p.b = xp(x, p.b);
    p.r0 *= x->s;
    p.r1 *= x->s;
    return p;
}

static RefHit prim_hit(const Prim *p, RefVec3 o, RefVec3 d, double tmin)
{
    switch (p->kind) {
    case P_SPHERE: return ref_sphere(o, d, tmin, p->a, p->r0);
    case P_CYL: return ref_cylinder(o, d, tmin, p->a, p->b, p->r0);
    default: return ref_frustum(o, d, tmin, p->a, p->b, p->r0, p->r1);
    }
}

static double prim_edge(const Prim *p, RefVec3 o, RefVec3 d)
{
    switch (p->kind) {
    case P_SPHERE: return ref_edge_distance_sphere(o, d, p->a, p->r0);
    case P_CYL: return ref_edge_distance_cylinder(o, d, p->a, p->b, p->r0);
    default: return ref_edge_distance_frustum(o, d, p->a, p->b, p->r0, p->r1);
    }
}

static double prim_rim(const Prim *p, RefVec3 o, RefVec3 d, double tmin)
{
    switch (p->kind) {
    case P_SPHERE: return INFINITY;
    case P_CYL: return ref_rim_distance_cylinder(o, d, tmin, p->a, p->b, p->r0);
    default: return ref_rim_distance_frustum(o, d, tmin, p->a, p->b, p->r0, p->r1);
    }
}

static double prim_size(const Prim *p)
{
    if (p->kind == P_SPHERE)
        return p->r0;
    return fmax(fmax(p->r0, p->kind == P_CYL ? p->r0 : p->r1), len(sub(p->b, p->a)));
}

static double prim_r1(const Prim *p) { return p->kind == P_CYL ? p->r0 : p->r1; }

/* Independent geometry: where p is relative to the axis (projection, not an orthonormal frame),
 * and an inside test with a lower bound on the distance to the surface. */
typedef struct {
    double z, rho, rz, h;
} AxisPos;

static AxisPos axis_pos(const Prim *p, RefVec3 q)
{
    AxisPos ap;
    RefVec3 ax = sub(p->b, p->a);
    ap.h = len(ax);
    RefVec3 w = mul(ax, 1.0 / ap.h), rel = sub(q, p->a);
    ap.z = dot(rel, w);
    ap.rho = len(sub(rel, mul(w, ap.z)));
    ap.rz = p->r0 + (prim_r1(p) - p->r0) * ap.z / ap.h;
    return ap;
}

/* Signed: < 0 inside. |value| is at most the distance to the surface (max of the distances to the
 * bounding planes and to the cone's generator line in the meridian plane). */
static double signed_dist(const Prim *p, RefVec3 q)
{
    if (p->kind == P_SPHERE)
        return len(sub(q, p->a)) - p->r0;
    AxisPos ap = axis_pos(p, q);
    double k = (prim_r1(p) - p->r0) / ap.h;
    double side = (ap.rho - ap.rz) / sqrt(1.0 + k * k);
    return fmax(fmax(-ap.z, ap.z - ap.h), side);
}

/* ---- sphere ----------------------------------------------------------------------------- */

static void test_sphere(void)
{
    for (int it = 0; it < 200; it++) {
        /* Centre within a few radii of the world origin, so that the inputs themselves are
         * exact enough for the tolerances below. */
        double r = rnd_log(1e-3, 1e3);
        RefVec3 c = mul(vv(rnd_in(-3, 3), rnd_in(-3, 3), rnd_in(-3, 3)), r);
        RefVec3 dh = rnd_unit();
        double dm = rnd_log(0.01, 100.0);
        RefVec3 d = mul(dh, dm);
        double dist = r * rnd_log(1.001, 1e6);

        /* Head-on from outside: t = (dist - r)/|d|, normal -d^. */
        RefVec3 o = sub(c, mul(dh, dist));
        RefHit h = ref_sphere(o, d, 0.0, c, r);
        CHECK(h.hit && close_rel(h.t, (dist - r) / dm, 1e-12) && h.part == 0,
              "sphere head-on t=%.17g want %.17g", h.t, (dist - r) / dm);
        CHECK(is_unit(h.n) && vclose(h.n, mul(dh, -1.0), 1e-6), "sphere head-on normal");

        /* From the centre: t = r/|d|, outward normal = d^. */
        h = ref_sphere(c, d, 0.0, c, r);
        CHECK(h.hit && close_rel(h.t, r / dm, 1e-12), "sphere from centre t=%.17g", h.t);
        CHECK(vclose(h.n, dh, 1e-9), "sphere from centre normal");

        /* From inside, off centre: far root of the quadratic. */
        RefVec3 e1, e2;
        perp_basis(dh, &e1, &e2);
        double b = r * rnd_in(0.0, 0.999);
        double zz = sqrt((r - b) * (r + b)) * rnd_in(-0.9, 0.9);
        o = add(c, add(mul(e1, b), mul(dh, zz)));
        double want = (sqrt((r - b) * (r + b)) - zz) / dm;
        h = ref_sphere(o, d, 0.0, c, r);
        CHECK(h.hit && close_rel(h.t, want, 1e-10), "sphere inside t=%.17g want %.17g", h.t, want);

        /* Off-axis from outside at offset b: t = (dist - sqrt(r^2 - b^2))/|d|. */
        b = r * rnd_in(0.0, 0.999);
        o = add(sub(c, mul(dh, dist)), mul(e2, b));
        want = (dist - sqrt((r - b) * (r + b))) / dm;
        h = ref_sphere(o, d, 0.0, c, r);
        CHECK(h.hit && close_rel(h.t, want, 1e-10), "sphere offset t=%.17g want %.17g", h.t, want);
        CHECK(close_rel(ref_edge_distance_sphere(o, d, c, r), (r - b) / r, 1e-6),
              "sphere edge distance (hit)");

        /* Near-tangent: just inside hits, just outside misses. */
        o = add(sub(c, mul(dh, 10 * r)), mul(e1, r * (1 - 1e-9)));
        h = ref_sphere(o, d, 0.0, c, r);
        CHECK(h.hit && close_rel(h.t, (10 * r - r * sqrt(2e-9)) / dm, 1e-9), "sphere near tangent");
        o = add(sub(c, mul(dh, 10 * r)), mul(e1, r * (1 + 1e-9)));
        CHECK(!ref_sphere(o, d, 0.0, c, r).hit, "sphere near-tangent miss");
        CHECK(close_rel(ref_edge_distance_sphere(o, d, c, r), 1e-9, 1e-5), "sphere edge (miss)");

        /* Behind the origin: miss; with tmin past the near root: the far root. */
        o = add(c, mul(dh, dist));
        h = ref_sphere(o, d, 0.0, c, r);
        CHECK(!h.hit && h.part == -1 && isinf(h.t), "sphere behind");
        CHECK(isinf(ref_edge_distance_sphere(o, d, c, r)), "sphere behind edge distance");
        o = sub(c, mul(dh, dist));
        h = ref_sphere(o, d, (dist - r) / dm * (1 + 1e-9), c, r);
        CHECK(h.hit && close_rel(h.t, (dist + r) / dm, 1e-12), "sphere tmin -> far root");
    }
}

/* ---- plane ------------------------------------------------------------------------------ */

static void test_plane(void)
{
    for (int it = 0; it < 200; it++) {
        RefVec3 nh = rnd_unit(), p = vv(rnd_in(-100, 100), rnd_in(-100, 100), rnd_in(-100, 100));
        RefVec3 n = mul(nh, rnd_log(0.01, 100.0));
        double dist = rnd_log(1e-3, 1e3), dm = rnd_log(0.01, 100);
        RefVec3 e1, e2;
        perp_basis(nh, &e1, &e2);
        RefVec3 o = add(add(p, mul(nh, dist)), mul(e1, rnd_in(-100, 100)));
        /* Oblique ray towards the plane at cos = c: t = dist/(c |d|). */
        double c = rnd_in(0.05, 1.0);
        RefVec3 d = mul(add(mul(nh, -c), mul(e2, sqrt(1 - c * c))), dm);
        RefHit h = ref_plane(o, d, 0.0, p, n);
        CHECK(h.hit && close_rel(h.t, dist / (c * dm), 1e-10) && h.part == 0, "plane t=%.17g", h.t);
        CHECK(vclose(h.n, nh, 1e-12), "plane normal is the given one, normalised");
        /* From the other side: same normal reported (two-sided), t the same. */
        RefVec3 o2 = sub(o, mul(nh, 2 * dist));
        h = ref_plane(o2, mul(d, -1.0), 0.0, p, n);
        CHECK(h.hit && vclose(h.n, nh, 1e-12), "plane from behind keeps the given normal");
        CHECK(!ref_plane(o, mul(d, -1.0), 0.0, p, n).hit, "plane behind the ray");
        CHECK(!ref_plane(o, vv(0, 0, 0), 0.0, p, n).hit, "zero direction");
    }
    /* Exactly parallel: d.n == 0. */
    CHECK(!ref_plane(vv(0, 1, 0), vv(1, 0, 0), 0.0, vv(0, 0, 0), vv(0, 2, 0)).hit, "plane parallel");
    CHECK(!ref_plane(vv(0, 0, 0), vv(1, 0, 0), 0.0, vv(0, 0, 0), vv(0, 2, 0)).hit, "in the plane");
}

/* ---- analytic cylinder / frustum cases (local frame: axis +z, from the origin) ----------- */

typedef struct {
    int hit;
    double t;
    RefVec3 n;
    int part;
} Expect;

static Expect ex_hit(double t, RefVec3 n, int part)
{
    Expect e = {1, t, n, part};
    return e;
}
static Expect ex_miss(void)
{
    Expect e = {0, 0, {0, 0, 0}, -1};
    return e;
}

/* Runs a local-frame case through transform x with direction multiplier dm. */
static void expect_case(const char *what, const Xf *x, double dm, const Prim *lp, RefVec3 o,
                        RefVec3 d, Expect e, double tol)
{
    Prim p = prim_xf(*lp, x);
    RefVec3 ow = xp(x, o), dw = mul(xv(x, d), dm);
    RefHit h = prim_hit(&p, ow, dw, 0.0);
    if (!e.hit) {
        CHECK(!h.hit, "%s: expected a miss, got t=%.17g part %d", what, h.t, h.part);
        return;
    }
    double tw = e.t * x->s / dm;
    CHECK(h.hit, "%s: expected a hit", what);
    if (!h.hit)
        return;
    /* Besides the relative tolerance, allow for the rounding of the world-space inputs
     * themselves (a few ulps of the coordinates' magnitude, converted to units of t). */
    double input_err = 1e-15 * (len(ow) + len(p.a) + len(p.b)) / len(dw);
    CHECK(fabs(h.t - tw) <= tol * tw + input_err, "%s: t=%.17g want %.17g (rel %.3g)", what, h.t,
          tw, fabs(h.t - tw) / tw);
    CHECK(h.part == e.part, "%s: part %d want %d", what, h.part, e.part);
    CHECK(is_unit(h.n) && vclose(h.n, xv(x, e.n), 1e-9), "%s: normal (%g %g %g) want (%g %g %g)",
          what, h.n.x, h.n.y, h.n.z, xv(x, e.n).x, xv(x, e.n).y, xv(x, e.n).z);
}

static void test_cylinder_analytic(void)
{
    const double H = 2.0, r = 1.0;
    Prim cyl = {P_CYL, {0, 0, 0}, {0, 0, H}, r, r};
    Prim fr = {P_FRUSTUM, {0, 0, 0}, {0, 0, H}, r, r};
    for (int it = 0; it < 400; it++) {
        Xf x = it < 20 ? xf_identity() : xf_random();
        double dm = it < 10 ? 1.0 : rnd_log(0.01, 100);
        for (int pi = 0; pi < 2; pi++) {
            const Prim *p = pi ? &fr : &cyl;
            static const double offs[] = {0.0, 0.5, 0.999999};
            for (int oi = 0; oi < 3; oi++) {
                double ph = rnd_in(0, 2 * PI), off = offs[oi] * r, L = rnd_log(1e-3, 1e3);
                double ox = off * cos(ph), oy = off * sin(ph);
                /* Along the axis: caps at the exact t, normal -axis at 'from', +axis at 'to'. */
                expect_case("axis from below", &x, dm, p, vv(ox, oy, -L), vv(0, 0, 1),
                            ex_hit(L, vv(0, 0, -1), 1), 1e-12);
                expect_case("axis from above", &x, dm, p, vv(ox, oy, H + L), vv(0, 0, -1),
                            ex_hit(L, vv(0, 0, 1), 2), 1e-12);
                /* Tilted 1e-7 from the axis (keep the cap hit inside the rim). */
                double eps = 1e-7, be = rnd_in(0, 2 * PI);
                double Lt = fmin(L, 5.0);
                RefVec3 dt = vv(sin(eps) * cos(be), sin(eps) * sin(be), cos(eps));
                expect_case("tilted 1e-7 from below", &x, dm, p, vv(ox, oy, -Lt), dt,
                            ex_hit(Lt / cos(eps), vv(0, 0, -1), 1), 1e-12);
                expect_case("tilted 1e-7 from above", &x, dm, p, vv(ox, oy, H + Lt),
                            vv(dt.x, dt.y, -dt.z), ex_hit(Lt / cos(eps), vv(0, 0, 1), 2), 1e-12);
                /* From inside along (and near) the axis: exit through the far cap. */
                double z0 = rnd_in(0.01, H - 0.01);
                expect_case("inside, up the axis", &x, dm, p, vv(ox, oy, z0), vv(0, 0, 1),
                            ex_hit(H - z0, vv(0, 0, 1), 2), 1e-12);
                expect_case("inside, down the axis", &x, dm, p, vv(ox, oy, z0), vv(0, 0, -1),
                            ex_hit(z0, vv(0, 0, -1), 1), 1e-12);
                expect_case("inside, tilted 1e-7", &x, dm, p, vv(ox, oy, z0), dt,
                            ex_hit((H - z0) / cos(eps), vv(0, 0, 1), 2), 1e-12);
            }
            /* Perpendicular rays: the trunk at t = D - sqrt(r^2 - b^2). */
            double b = r * rnd_in(-0.999, 0.999), z0 = rnd_in(0.01, H - 0.01);
            double D = rnd_log(1.01, 1e3), s = sqrt((r - b) * (r + b));
            expect_case("perpendicular", &x, dm, p, vv(-D, b, z0), vv(1, 0, 0),
                        ex_hit(D - s, vv(-s / r, b / r, 0), 0), 1e-10);
            /* ... from inside: exit at x = +sqrt(r^2 - b^2). */
            double x0 = rnd_in(-0.99, 0.99) * s;
            expect_case("perpendicular from inside", &x, dm, p, vv(x0, b, z0), vv(1, 0, 0),
                        ex_hit(s - x0, vv(s / r, b / r, 0), 0), 1e-10);
            /* From inside in an oblique direction through the trunk. */
            expect_case("from the axis outwards", &x, dm, p, vv(0, 0, 1), unit(vv(1, 1, 0.5)),
                        ex_hit(1.5 / sqrt(2.0), unit(vv(1, 1, 0)), 0), 1e-12);
            /* Near-tangent: 1e-9 inside the silhouette hits, 1e-9 outside misses. */
            double bt = r * (1 - 1e-9), st = sqrt((r - bt) * (r + bt));
            expect_case("near tangent (inside)", &x, dm, p, vv(-5, bt, z0), vv(1, 0, 0),
                        ex_hit(5 - st, vv(-st / r, bt / r, 0), 0), 1e-10);
            expect_case("near tangent (outside)", &x, dm, p, vv(-5, r * (1 + 1e-9), z0), vv(1, 0, 0),
                        ex_miss(), 0);
            /* Beyond the ends of the trunk: miss. */
            expect_case("above the top", &x, dm, p, vv(-5, 0, H * 1.001), vv(1, 0, 0), ex_miss(), 0);
            expect_case("below the base", &x, dm, p, vv(-5, 0, -0.001), vv(1, 0, 0), ex_miss(), 0);
            expect_case("parallel outside", &x, dm, p, vv(1.001 * r, 0, -5), vv(0, 0, 1), ex_miss(), 0);
            expect_case("pointing away", &x, dm, p, vv(-5, 0, 1), vv(-1, 0, 0), ex_miss(), 0);
        }
    }

    /* tmin past the entry: the exit on the far side (trunk), or through the far cap. */
    for (int it = 0; it < 200; it++) {
        Prim p = it & 1 ? fr : cyl;
        double b = r * rnd_in(-0.99, 0.99), z0 = rnd_in(0.01, H - 0.01), s = sqrt((r - b) * (r + b));
        RefHit h = prim_hit(&p, vv(-5, b, z0), vv(1, 0, 0), 5 - s + 1e-9);
        CHECK(h.hit && fabs(h.t - (5 + s)) < 1e-12 && h.part == 0 &&
                  vclose(h.n, vv(s / r, b / r, 0), 1e-12),
              "tmin past the entry: t=%.17g part %d", h.t, h.part);
        h = prim_hit(&p, vv(0.5 * b, 0, -1), vv(0, 0, 1), 1 + 1e-9);
        CHECK(h.hit && fabs(h.t - (1 + H)) < 1e-12 && h.part == 2, "tmin past the base cap");
    }

    /* Exactly tangent, exact arithmetic (identity frame): either a miss or a touch at t = 5. */
    for (int pi = 0; pi < 2; pi++) {
        Prim *p = pi ? &fr : &cyl;
        RefHit h = prim_hit(p, vv(-5, r, 1), vv(1, 0, 0), 0.0);
        CHECK(!h.hit || (fabs(h.t - 5) < 1e-12 && h.part == 0 && vclose(h.n, vv(0, 1, 0), 1e-12)),
              "exact tangent: t=%.17g", h.t);
        /* Rays through the rim, exact: in the cap plane (trunk at the rim, t = 4, normal -x) ... */
        h = prim_hit(p, vv(-5, 0, 0), vv(1, 0, 0), 0.0);
        CHECK(h.hit && h.t == 4.0 && h.part == 0 && vclose(h.n, vv(-1, 0, 0), 1e-15),
              "ray in the cap plane enters through the rim: t=%.17g part %d", h.t, h.part);
        h = prim_hit(p, vv(-5, 0, H), vv(1, 0, 0), 0.0);
        CHECK(h.hit && h.t == 4.0 && h.part == 0, "ray in the top cap plane");
        /* ... and obliquely into the solid through the top rim point (r, 0, H): t = 2. */
        h = prim_hit(p, vv(r + 2, 0, H + 2), vv(-1, 0, -1), 0.0);
        CHECK(h.hit && fabs(h.t - 2) < 1e-15 && (h.part == 0 || h.part == 2),
              "oblique through the rim: t=%.17g part %d", h.t, h.part);
        CHECK(h.part != 0 || vclose(h.n, vv(1, 0, 0), 1e-15), "rim normal (trunk)");
        CHECK(h.part != 2 || vclose(h.n, vv(0, 0, 1), 1e-15), "rim normal (cap)");
    }

    /* Rays exactly parallel to an arbitrary axis (d = to - from as computed), offsets < r. */
    for (int it = 0; it < 2000; it++) {
        Xf x = xf_random();
        Prim p = prim_xf(it & 1 ? fr : cyl, &x);
        RefVec3 ax = sub(p.b, p.a), w = unit(ax), e1, e2;
        perp_basis(w, &e1, &e2);
        double off = p.r0 * (it % 3 == 0 ? 0.0 : rnd_in(0.0, 1.0 - 1e-6)), ph = rnd_in(0, 2 * PI);
        RefVec3 offv = add(mul(e1, off * cos(ph)), mul(e2, off * sin(ph)));
        int down = (it >> 1) & 1;
        RefVec3 d = down ? mul(ax, -1.0) : ax;
        RefVec3 o = sub(add(down ? p.b : p.a, offv), mul(d, 3.0));
        RefHit h = prim_hit(&p, o, d, 0.0);
        CHECK(h.hit && close_rel(h.t, 3.0, 1e-12) && h.part == (down ? 2 : 1),
              "exactly parallel to the axis: hit %d t=%.17g part %d", h.hit, h.t, h.part);
        CHECK(h.hit && vclose(h.n, down ? w : mul(w, -1.0), 1e-12), "parallel: normal +-axis");
        /* Start inside instead: exit through the far cap at t = 1 - 1/4 = 0.75 (units of h). */
        o = add(add(down ? p.b : p.a, offv), mul(d, 0.25));
        h = prim_hit(&p, o, d, 0.0);
        CHECK(h.hit && close_rel(h.t, 0.75, 1e-12) && h.part == (down ? 1 : 2),
              "parallel from inside: hit %d t=%.17g part %d", h.hit, h.t, h.part);
    }
}

/* Frustum analytic cases, including cones. */
static void test_frustum_analytic(void)
{
    for (int it = 0; it < 300; it++) {
        Xf x = it < 5 ? xf_identity() : xf_random();
        double dm = it < 5 ? 1.0 : rnd_log(0.01, 100);
        /* Perpendicular ray at height z0: trunk at t = D - r(z0), normal tilted by the slope. */
        double r0 = rnd_in(0.1, 3), r1 = rnd_in(0.0, 3), H = rnd_in(0.1, 5);
        if (it % 4 == 0)
            r1 = 0.0;
        Prim p = {P_FRUSTUM, {0, 0, 0}, {0, 0, H}, r0, r1};
        double k = (r1 - r0) / H, z0 = H * rnd_in(0.01, 0.99), rz = r0 + k * z0, D = rnd_log(5, 1e3);
        expect_case("frustum perpendicular", &x, dm, &p, vv(-D, 0, z0), vv(1, 0, 0),
                    ex_hit(D - rz, unit(vv(-1, 0, -k)), 0), 1e-10);
        expect_case("frustum perpendicular, inside", &x, dm, &p, vv(0, 0, z0), vv(0, 1, 0),
                    ex_hit(rz, unit(vv(0, 1, -k)), 0), 1e-10);
        expect_case("frustum base cap", &x, dm, &p, vv(0.5 * r0, 0, -1), vv(0, 0, 1),
                    ex_hit(1, vv(0, 0, -1), 1), 1e-12);
        if (r1 > 0)
            expect_case("frustum top cap", &x, dm, &p, vv(0, 0.5 * r1, H + 1), vv(0, 0, -1),
                        ex_hit(1, vv(0, 0, 1), 2), 1e-12);
    }

    /* Cone, apex at 'to' (r1 = 0), 45 degrees: from (0,0,0) r=1 to (0,0,1). */
    Prim cone = {P_FRUSTUM, {0, 0, 0}, {0, 0, 1}, 1.0, 0.0};
    Prim cone_rev = {P_FRUSTUM, {0, 0, 0}, {0, 0, 1}, 0.0, 1.0}; /* apex at 'from' */
    {
        Xf id = xf_identity();
        /* Down the axis onto the apex: t = 2, trunk, normal +axis (away from the base). */
        expect_case("cone apex from above", &id, 1, &cone, vv(0, 0, 3), vv(0, 0, -1),
                    ex_hit(2, vv(0, 0, 1), 0), 0);
        expect_case("cone apex from inside", &id, 1, &cone, vv(0, 0, 0.5), vv(0, 0, 1),
                    ex_hit(0.5, vv(0, 0, 1), 0), 0);
        expect_case("cone (apex at from) apex from below", &id, 1, &cone_rev, vv(0, 0, -2),
                    vv(0, 0, 1), ex_hit(2, vv(0, 0, -1), 0), 0);
        /* Grazing the apex sideways in the apex plane: touches at t = 2 or misses; no NaN. */
        RefHit h = prim_hit(&cone, vv(-2, 0, 1), vv(1, 0, 0), 0.0);
        CHECK(!h.hit || (fabs(h.t - 2) < 1e-15 && h.part == 0 && is_unit(h.n)), "apex graze");
        /* The mirrored nappe beyond the apex is not part of the solid. */
        expect_case("mirrored nappe", &id, 1, &cone, vv(-5, 0, 1.5), vv(1, 0, 0), ex_miss(), 0);
        expect_case("mirrored nappe, steep", &id, 1, &cone, vv(-5, 0, 6.5), vv(1, 0, -1), ex_miss(), 0);
        expect_case("mirrored nappe (apex at from)", &id, 1, &cone_rev, vv(-5, 0, -0.5), vv(1, 0, 0),
                    ex_miss(), 0);
        /* Parallel to a generator (a == 0, the linear case): from inside, exit through the
         * opposite side at t = 0.65 with normal (-1,0,1)/sqrt2; from outside, the base cap. */
        expect_case("parallel to a generator, inside", &id, 1, &cone, vv(0.4, 0, 0.1), vv(-1, 0, 1),
                    ex_hit(0.65, unit(vv(-1, 0, 1)), 0), 1e-15);
        expect_case("parallel to a generator, outside", &id, 1, &cone, vv(1.5, 0, -1), vv(-1, 0, 1),
                    ex_hit(1, vv(0, 0, -1), 1), 1e-15);
        expect_case("parallel to a generator, outside the cone", &id, 1, &cone, vv(2.5, 0, -1),
                    vv(-1, 0, 1), ex_miss(), 0);
    }
    int slipped = 0;
    for (int it = 0; it < 300; it++) {
        Xf x = xf_random();
        double dm = rnd_log(0.01, 100);
        expect_case("parallel to a generator (rotated), inside", &x, dm, &cone, vv(0.4, 0, 0.1),
                    vv(-1, 0, 1), ex_hit(0.65, unit(vv(-1, 0, 1)), 0), 1e-10);
        expect_case("parallel to a generator (rotated), outside", &x, dm, &cone, vv(1.5, 0, -1),
                    vv(-1, 0, 1), ex_hit(1, vv(0, 0, -1), 1), 1e-12);
        expect_case("mirrored nappe (rotated)", &x, dm, &cone, vv(-5, 0, 1.5), vv(1, 0, 0),
                    ex_miss(), 0);
        /* Down the axis onto the apex in a rotated frame: the apex at t = 2 with the normal
         * +axis. (Were rounding to let it slip past the single apex point, the ray would go on
         * inside to the base, t = 3; tolerated once in a while, counted below.) */
        Prim pc = prim_xf(cone, &x);
        RefHit h = prim_hit(&pc, xp(&x, vv(0, 0, 3)), mul(xv(&x, vv(0, 0, -1)), dm), 0.0);
        double tw2 = 2 * x.s / dm, tw3 = 3 * x.s / dm;
        int at_apex = h.hit && h.part == 0 && close_rel(h.t, tw2, 1e-7);
        CHECK(at_apex || (h.hit && h.part == 1 && close_rel(h.t, tw3, 1e-12)),
              "rotated apex: part %d t=%.17g", h.part, h.t);
        CHECK(!at_apex || vclose(h.n, xv(&x, vv(0, 0, 1)), 1e-6), "rotated apex normal");
        slipped += !at_apex;
    }
    CHECK(slipped <= 3, "%d of 300 rays down a cone's axis slipped past the apex", slipped);
    /* Random rays near and through cone apexes: never NaN, never a cap at the apex end. */
    for (int it = 0; it < 20000; it++) {
        Xf x = xf_random();
        int rev = it & 1;
        Prim p = prim_xf(rev ? cone_rev : cone, &x);
        RefVec3 apex = rev ? p.a : p.b;
        RefVec3 target = add(apex, mul(rnd_unit(), x.s * rnd_log(1e-12, 1e-1)));
        RefVec3 o = add(target, mul(rnd_unit(), x.s * rnd_log(1e-3, 10)));
        if (it % 5 == 0)
            o = add(apex, mul(rnd_unit(), x.s * rnd_log(1e-15, 1e-6))); /* from (at) the apex */
        RefVec3 d = mul(sub(target, o), rnd_log(0.01, 100));
        if (it % 5 == 0)
            d = rnd_unit();
        RefHit h = prim_hit(&p, o, d, 0.0);
        CHECK(!h.hit || (isfinite(h.t) && is_unit(h.n)), "apex: NaN/non-unit (t=%g)", h.t);
        CHECK(!h.hit || h.part != (rev ? 1 : 2), "apex: a cap was reported at the apex end");
    }
}

/* ---- cylinder vs frustum(r, r) ---------------------------------------------------------- */

static void random_ray_near(const Prim *p, RefVec3 *o, RefVec3 *d, double *tmin)
{
    double S = prim_size(p);
    RefVec3 mid = mul(add(p->a, p->b), 0.5);
    double reach = 0.5 * len(sub(p->b, p->a)) + fmax(p->r0, prim_r1(p));
    *tmin = 0.0;
    int kind = (int)(rnd() * 4);
    RefVec3 target = add(mid, mul(rnd_unit(), reach * rnd()));
    if (kind == 0 || kind == 3) { /* from outside, at a point in the bounding sphere */
        do
            *o = add(mid, mul(rnd_unit(), reach * rnd_log(1.01, 100)));
        while (signed_dist(p, *o) <= 0);
        *d = sub(target, *o);
        if (kind == 3)
            *d = rnd_unit();
    } else if (kind == 1) { /* from inside */
        do
            *o = add(mid, mul(rnd_unit(), reach * rnd()));
        while (signed_dist(p, *o) >= -1e-6 * S);
        *d = rnd_unit();
    } else { /* from (nearly) the surface, as a secondary ray: a hit of an outside ray */
        RefVec3 oo;
        RefHit h;
        do {
            oo = add(mid, mul(rnd_unit(), reach * 3));
            h = prim_hit(p, oo, sub(target, oo), 0.0);
            target = add(mid, mul(rnd_unit(), reach * rnd()));
        } while (!h.hit);
        *o = add(oo, mul(sub(target, oo), h.t)); /* target was redrawn after the hit: fine */
        *d = rnd_unit();
        *tmin = 1e-9 * S;
    }
    *d = mul(*d, rnd_log(0.01, 100) / len(*d));
    *tmin /= len(*d);
}

static Prim random_prim(int kind)
{
    Prim p;
    p.kind = kind;
    double sc = rnd_log(0.01, 100);
    p.a = mul(vv(rnd_in(-50, 50), rnd_in(-50, 50), rnd_in(-50, 50)), sc);
    p.b = add(p.a, mul(rnd_unit(), sc * rnd_log(0.01, 10)));
    p.r0 = sc * rnd_log(0.01, 5);
    p.r1 = sc * rnd_log(0.01, 5);
    if (kind == P_CYL)
        p.r1 = p.r0;
    if (kind == P_FRUSTUM) {
        double u = rnd();
        if (u < 0.2)
            p.r1 = 0.0;
        else if (u < 0.4)
            p.r0 = 0.0;
        else if (u < 0.5)
            p.r1 = p.r0;
    }
    if (kind == P_SPHERE)
        p.b = p.a;
    return p;
}

static void test_frustum_equals_cylinder(void)
{
    int n_hits = 0, n_excused = 0;
    for (int it = 0; it < 50000; it++) {
        Prim c = random_prim(P_CYL), f = c;
        f.kind = P_FRUSTUM;
        RefVec3 o, d;
        double tmin;
        random_ray_near(&c, &o, &d, &tmin);
        RefHit hc = prim_hit(&c, o, d, tmin), hf = prim_hit(&f, o, d, tmin);
        int agree = hc.hit == hf.hit;
        if (agree && hc.hit) {
            double tscale = (len(sub(o, c.a)) + prim_size(&c)) / len(d);
            agree = fabs(hc.t - hf.t) <= 1e-12 * tscale && hc.part == hf.part &&
                    vclose(hc.n, hf.n, 1e-10);
        }
        n_hits += hc.hit;
        if (!agree) {
            /* Only a ray within rounding of a silhouette or a rim may differ. */
            double ed = prim_edge(&c, o, d), rd = prim_rim(&c, o, d, tmin);
            double rdf = prim_rim(&f, o, d, tmin);
            int excused = ed < 1e-12 || rd < 1e-12 || rdf < 1e-12;
            n_excused += excused;
            CHECK(excused, "cylinder vs frustum(r,r): hit %d/%d t %.17g/%.17g part %d/%d ed %g",
                  hc.hit, hf.hit, hc.t, hf.t, hc.part, hf.part, ed);
        }
    }
    CHECK(n_hits > 10000, "too few hits in the cylinder/frustum comparison (%d)", n_hits);
    CHECK(n_excused < 10, "too many near-edge disagreements (%d)", n_excused);
}

/* ---- random consistency against an independent inside test ------------------------------ */

static void check_hit_geometry(const Prim *p, RefVec3 o, RefVec3 d, RefHit h, double S)
{
    RefVec3 q = add(o, mul(d, h.t));
    double tol = 1e-9 * S;
    CHECK(isfinite(h.t) && is_unit(h.n) && h.part >= 0 && h.part <= 2, "bad hit record");
    if (p->kind == P_SPHERE) {
        CHECK(fabs(len(sub(q, p->a)) - p->r0) <= tol, "sphere hit point off the surface");
        CHECK(vclose(h.n, unit(sub(q, p->a)), 1e-9), "sphere normal");
        return;
    }
    AxisPos ap = axis_pos(p, q);
    RefVec3 w = unit(sub(p->b, p->a));
    if (h.part == 0) {
        CHECK(fabs(ap.rho - ap.rz) <= tol && ap.z >= -tol && ap.z <= ap.h + tol,
              "trunk hit off the surface: rho-r(z) = %g S, z/h = %g", (ap.rho - ap.rz) / S,
              ap.z / ap.h);
        if (ap.rho > 1e-3 * S) { /* independent normal: gradient of rho - r(z) */
            double k = (prim_r1(p) - p->r0) / ap.h;
            RefVec3 radial = unit(sub(sub(q, p->a), mul(w, ap.z)));
            RefVec3 n = unit(sub(radial, mul(w, k)));
            CHECK(vclose(h.n, n, 1e-8), "trunk normal off by %g", len(sub(h.n, n)));
        }
    } else {
        double rc = h.part == 1 ? p->r0 : prim_r1(p);
        double zc = h.part == 1 ? 0.0 : ap.h;
        CHECK(rc > 0, "cap reported at a zero-radius end");
        CHECK(fabs(ap.z - zc) <= tol && ap.rho <= rc + tol, "cap hit off the disc: dz %g, rho/r %g",
              (ap.z - zc) / S, ap.rho / rc);
        CHECK(vclose(h.n, h.part == 1 ? mul(w, -1.0) : w, 1e-12), "cap normal");
    }
}

static void test_random_consistency(void)
{
    int n_hit = 0, n_miss = 0, n_excused = 0, n_rays = 0;
    for (int it = 0; it < 60000; it++) {
        Prim p = random_prim(it % 3 == 0 ? P_SPHERE : it % 3 == 1 ? P_CYL : P_FRUSTUM);
        double S = prim_size(&p);
        RefVec3 o, d;
        double tmin;
        random_ray_near(&p, &o, &d, &tmin);
        RefHit h = prim_hit(&p, o, d, tmin);
        n_rays++;
        double dl = len(d), tol = 1e-9 * S;
        if (h.hit) {
            n_hit++;
            check_hit_geometry(&p, o, d, h, S);
        } else {
            n_miss++;
            CHECK(h.part == -1 && isinf(h.t), "miss record");
        }
        /* No crossing skipped: sample (tmin, t_hit) (or far past the primitive on a miss); away
         * from the surface the inside status must not change. */
        double tend = h.hit ? h.t : (len(sub(o, p.a)) + 3 * S + len(sub(p.b, p.a))) / dl;
        int status = -1, bad = 0;
        for (int i = 0; i < 256 && !bad; i++) {
            double t = tmin + (tend - tmin) * (i + 0.5) / 256;
            double sd = signed_dist(&p, add(o, mul(d, t)));
            if (fabs(sd) < tol)
                continue;
            int s = sd < 0;
            if (status < 0)
                status = s;
            else if (s != status)
                bad = 1;
        }
        if (!h.hit && signed_dist(&p, o) < -tol)
            bad = 2; /* a ray from inside a closed solid must leave it */
        /* And the status does change across the hit (unless the ray grazes). */
        if (h.hit && !bad) {
            double sb = signed_dist(&p, add(o, mul(d, h.t - 1e-6 * S / dl)));
            double sa = signed_dist(&p, add(o, mul(d, h.t + 1e-6 * S / dl)));
            if (fabs(sb) > 1e-9 * S && fabs(sa) > 1e-9 * S && (sb < 0) == (sa < 0))
                bad = 3;
        }
        if (bad) {
            double ed = prim_edge(&p, o, d), rd = prim_rim(&p, o, d, tmin);
            int excused = ed < 1e-5 || rd < 1e-5;
            n_excused += excused;
            CHECK(excused, "consistency (%d) kind %d hit %d t %.17g part %d ed %g rim %g", bad,
                  p.kind, h.hit, h.t, h.part, ed, rd);
        }
    }
    CHECK(n_hit > 20000 && n_miss > 5000, "unbalanced random rays: %d hits, %d misses", n_hit,
          n_miss);
    CHECK(n_excused < n_rays / 500, "too many grazing rays excused (%d)", n_excused);
}

/* Rays aimed exactly at random rim points, entering the solid: they must hit at the rim's t
 * (rounding must not let them slip between cap and trunk). */
static void test_rim_watertight(void)
{
    int holes = 0;
    for (int it = 0; it < 100000; it++) {
        Prim p = random_prim(it & 1 ? P_CYL : P_FRUSTUM);
        RefVec3 ax = sub(p.b, p.a), w = unit(ax), e1, e2;
        perp_basis(w, &e1, &e2);
        int top = (it >> 1) & 1;
        double rc = top ? prim_r1(&p) : p.r0;
        if (!(rc > 0))
            continue;
        double ph = rnd_in(0, 2 * PI);
        RefVec3 radial = add(mul(e1, cos(ph)), mul(e2, sin(ph)));
        RefVec3 rim = add(top ? p.b : p.a, mul(radial, rc));
        /* Direction into the solid: towards a random interior point of the axis segment. */
        RefVec3 inner = add(p.a, mul(ax, rnd_in(0.1, 0.9)));
        RefVec3 d = unit(sub(inner, rim));
        double back = prim_size(&p) * rnd_log(0.01, 1000);
        RefVec3 o = sub(rim, mul(d, back));
        if (signed_dist(&p, o) <= 0)
            continue;
        RefHit h = prim_hit(&p, o, d, 0.0);
        if (!h.hit || fabs(h.t - back) > 1e-9 * prim_size(&p))
            holes++;
    }
    CHECK(holes == 0, "%d rays through a rim slipped between cap and trunk", holes);
}

/* ---- edge distances against brute force ------------------------------------------------- */

/* ed must be the distance (in units of S) to the nearest hit/miss flip under perpendicular
 * translation: no flip strictly inside 0.99 ed, some flip within 1.01 ed. */
static void check_edge_bruteforce(const Prim *p, RefVec3 o, RefVec3 d, double ed, int *checked)
{
    double S = prim_size(p);
    RefVec3 e1, e2;
    perp_basis(unit(d), &e1, &e2);
    int s0 = prim_hit(p, o, d, 0.0).hit;
    if (isinf(ed)) {
        CHECK(!s0, "edge distance infinite for a hit");
        for (int i = 0; i < 64; i++) {
            double th = 2 * PI * i / 64, rr = S * rnd_log(1e-6, 10);
            RefVec3 oo = add(o, add(mul(e1, rr * cos(th)), mul(e2, rr * sin(th))));
            CHECK(!prim_hit(p, oo, d, 0.0).hit, "edge distance infinite but a translate hits");
        }
        return;
    }
    CHECK(ed >= 0 && isfinite(ed), "edge distance %g", ed);
    double D = ed * S;
    if (!(ed > 1e-8 && ed < 5)) /* too close for brute force to resolve, or far away */
        return;
    (*checked)++;
    if (!s0) {
        /* A miss: every point of the solid ahead of the origin's plane projects into C, so none
         * may project closer than ed (sample generators, caps and the sphere's surface). */
        RefVec3 dh = unit(d), w, u1, u2;
        w = p->kind == P_SPHERE ? vv(0, 0, 1) : unit(sub(p->b, p->a));
        perp_basis(w, &u1, &u2);
        double nearest = INFINITY;
        for (int i = 0; i < 128; i++) {
            double ph = 2 * PI * i / 128;
            RefVec3 rad = add(mul(u1, cos(ph)), mul(u2, sin(ph)));
            for (int j = 0; j <= 32; j++) {
                double s = j / 32.0;
                RefVec3 q;
                if (p->kind == P_SPHERE) {
                    double el = PI * s;
                    q = add(p->a, mul(add(mul(rad, sin(el)), mul(w, cos(el))), p->r0));
                    RefVec3 rel = sub(q, o);
                    if (dot(rel, dh) > 0)
                        nearest = fmin(nearest, len(sub(rel, mul(dh, dot(rel, dh)))));
                    continue;
                }
                RefVec3 qs[3];
                qs[0] = add(add(p->a, mul(rad, p->r0)), mul(sub(add(p->b, mul(rad, prim_r1(p))),
                                                                 add(p->a, mul(rad, p->r0))), s));
                qs[1] = add(p->a, mul(rad, p->r0 * s));
                qs[2] = add(p->b, mul(rad, prim_r1(p) * s));
                for (int k = 0; k < 3; k++) {
                    RefVec3 rel = sub(qs[k], o);
                    if (dot(rel, dh) > 0)
                        nearest = fmin(nearest, len(sub(rel, mul(dh, dot(rel, dh)))));
                }
            }
        }
        CHECK(nearest >= D * (1 - 1e-9) - 1e-12 * S,
              "kind %d: a point of the solid projects at %.6g ed (ed = %g)", p->kind, nearest / D, ed);
    }
    static const double fr[] = {0.25, 0.5, 0.75, 0.9, 0.99};
    for (int j = 0; j < 5; j++)
        for (int i = 0; i < 96; i++) {
            double th = 2 * PI * (i + 0.37 * j) / 96;
            RefVec3 oo = add(o, add(mul(e1, fr[j] * D * cos(th)), mul(e2, fr[j] * D * sin(th))));
            if (prim_hit(p, oo, d, 0.0).hit != s0) {
                CHECK(0, "kind %d: status flips at %.3g ed (ed = %g)", p->kind, fr[j], ed);
                return;
            }
        }
    /* Thin cones project to slivers and wedges that a circle just beyond ed meets over a tiny
     * angle, or (a sliver smaller than 0.01 ed) not at all: search coarsely first, then finely
     * and at radii closer to ed. */
    int found = 0;
    static const double beyond[] = {1.01, 1.001, 1.0001};
    for (int n = 1440; n <= (1 << 18) && !found; n *= 182) {
        for (int j = 0; j < (n == 1440 ? 1 : 3) && !found; j++) {
            for (int i = 0; i < n && !found; i++) {
                double th = 2 * PI * i / n, rr = beyond[j] * D;
                RefVec3 oo = add(o, add(mul(e1, rr * cos(th)), mul(e2, rr * sin(th))));
                found = prim_hit(p, oo, d, 0.0).hit != s0;
            }
        }
    }
    CHECK(found, "kind %d hit %d: no status flip within 1.01 ed (ed = %g)", p->kind, s0, ed);
}

static void test_edge_distance(void)
{
    /* Analytic: cylinder r = 1, h = 2 (size 2) seen along its axis and side-on. */
    RefVec3 from = vv(0, 0, 0), to = vv(0, 0, 2);
    double e = ref_edge_distance_cylinder(vv(0.3, 0, -5), vv(0, 0, 1), from, to, 1.0);
    CHECK(close_rel(e, 0.7 / 2, 1e-9), "edge: along the axis, inside %.17g", e);
    e = ref_edge_distance_cylinder(vv(1.25, 0, -5), vv(0, 0, 1), from, to, 1.0);
    CHECK(close_rel(e, 0.25 / 2, 1e-9), "edge: along the axis, outside %.17g", e);
    e = ref_edge_distance_cylinder(vv(-5, 0.9, 1.5), vv(1, 0, 0), from, to, 1.0);
    CHECK(close_rel(e, 0.1 / 2, 1e-9), "edge: side-on, near the silhouette %.17g", e);
    e = ref_edge_distance_cylinder(vv(-5, 0.2, 1.9), vv(1, 0, 0), from, to, 1.0);
    CHECK(close_rel(e, 0.1 / 2, 1e-9), "edge: side-on, near the top rim %.17g", e);
    e = ref_edge_distance_cylinder(vv(-5, 1.5, 1.0), vv(1, 0, 0), from, to, 1.0);
    CHECK(close_rel(e, 0.5 / 2, 1e-9), "edge: side-on, miss %.17g", e);
    e = ref_edge_distance_cylinder(vv(-5, 1.5, 2.5), vv(1, 0, 0), from, to, 1.0);
    CHECK(close_rel(e, sqrt(0.5) / 2, 1e-9), "edge: side-on, off the corner %.17g", e);
    e = ref_edge_distance_cylinder(vv(0, 0, 1), vv(1, 0, 0), from, to, 1.0);
    CHECK(close_rel(e, 1.0 / 2, 1e-9), "edge: from the centre outwards %.17g", e);
    e = ref_edge_distance_cylinder(vv(3, 0, 1), vv(1, 0, 0), from, to, 1.0);
    CHECK(isinf(e), "edge: nothing ahead of the origin's plane");

    int checked = 0;
    double t0 = (double)clock();
    for (int it = 0; it < EDGE_BF_RAYS; it++) {
        Prim p = random_prim(it % 3 == 0 ? P_SPHERE : it % 3 == 1 ? P_CYL : P_FRUSTUM);
        RefVec3 o, d;
        double tmin;
        if (it % 2 == 0) {
            random_ray_near(&p, &o, &d, &tmin);
        } else {
            /* Aim at a rim point (or a point on the sphere), then nudge the ray sideways. */
            double S = prim_size(&p);
            RefVec3 w = p.kind == P_SPHERE ? rnd_unit() : unit(sub(p.b, p.a)), e1, e2;
            perp_basis(w, &e1, &e2);
            double ph = rnd_in(0, 2 * PI);
            int top = rnd() < 0.5 && prim_r1(&p) > 0;
            RefVec3 c = top ? p.b : p.a;
            double rc = top ? prim_r1(&p) : p.r0;
            RefVec3 target = add(c, mul(add(mul(e1, cos(ph)), mul(e2, sin(ph))), rc));
            d = rnd_unit();
            RefVec3 f1, f2;
            perp_basis(d, &f1, &f2);
            double nud = S * rnd_log(1e-6, 1e-1), ps = rnd_in(0, 2 * PI);
            o = sub(add(target, add(mul(f1, nud * cos(ps)), mul(f2, nud * sin(ps)))),
                    mul(d, S * rnd_log(0.5, 100)));
        }
        double ed = prim_edge(&p, o, d);
        check_edge_bruteforce(&p, o, d, ed, &checked);
    }
    double secs = ((double)clock() - t0) / CLOCKS_PER_SEC;
    CHECK(checked > EDGE_BF_RAYS / 2, "too few edge distances brute-forced (%d)", checked);

    /* Cost on ~10^4 rays (cylinders/frustums, mixed origins). */
    t0 = (double)clock();
    double sink = 0;
    for (int it = 0; it < 10000; it++) {
        Prim p = random_prim(it & 1 ? P_CYL : P_FRUSTUM);
        RefVec3 o, d;
        double tmin;
        random_ray_near(&p, &o, &d, &tmin);
        sink += prim_edge(&p, o, d) < 1e-3;
    }
    double secs2 = ((double)clock() - t0) / CLOCKS_PER_SEC;
    printf("edge distance: %d brute-force checks (%.2f s incl. brute force); 10^4 calls %.3f s "
           "(%.0f near-edge)\n",
           checked, secs, secs2, sink);
}

int main(void)
{
    th_print_limit = 40;
    test_sphere();
    test_plane();
    test_cylinder_analytic();
    test_frustum_analytic();
    test_frustum_equals_cylinder();
    test_rim_watertight();
    test_random_consistency();
    test_edge_distance();
    return th_exit_status();
}
