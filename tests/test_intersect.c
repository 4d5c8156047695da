/* test_intersect.c — the kernels' own float32 intersections (sphere.cl, plane.cl, capped.cl, run on
 * the device through the probe kernel) against the independent double-precision reference
 * (host/reference/intersect_ref.c): issue 3.
 *
 * Fairness: the kernel sees every ray and primitive rounded to float, so the reference is given the
 * same float-rounded ray origins, directions and defining values (centre, from/to, radii); what is
 * left is the kernel's own arithmetic and the float packing of host/pack.c. One primitive a scene.
 *
 * 1.2e6 rays per primitive type: random rays and adversarial families (along the float axis, tilted
 * 1e-7 and 1e-6..1e-3 from it, perpendicular, tangent to the trunk or sphere with offsets 0..1e-3,
 * aimed at rims and seams and the cone's apex, from inside, from the surface inwards, a shape 1e4
 * sizes away, everything translated 1e4 sizes, sizes 1e-3 and 1e4; frustums also as a cone and with
 * radii 1e-7 apart). Two tables: hit/miss and topology per family, and accuracy.
 *
 * What is required (bounds from the measurement, docs/testing.md "Intersection accuracy"):
 * - hit/miss disagreements only within EDGE_ULPS ulps of the coordinates' magnitude of a silhouette
 *   or rim edge (reference edge distance), and none at all on rays along or near the axis (they hit
 *   the cap) or from inside;
 * - t and normal: the backward error, the smallest move of the ray (in ulps) whose reference
 *   answers span the kernel's, within BACK_ULPS (more on the rows marked), so ill-conditioned rays
 *   (grazing, along a generator, far away) are judged by what float inputs allow; raw relative t
 *   error and normal angle (p50/p99/max) are printed, and their maxima bounded per row;
 * - normals on another part (cap vs trunk) only where such a move changes the part or reaches a rim;
 * - axis rays' t within AXIS_T_ULPS ulps of the magnitude (the cap is hit, not the trunk's junk root);
 * - no leaks: every entering ray (reference chord > 1e-5 size) exits, from the renderer's spawn origin
 *   to the inside and, for rim rays, from the chord's midpoint both ways; from inside or 1 ulp inside
 *   the surface the far side is found;
 * - no re-intersection: rays spawned from >= 1e6 hit points per type (the probe's second ray, with
 *   the renderer's offset, to the outside) never hit the convex primitive or the plane again;
 * - no NaN anywhere (apex, tangent, axis rays included).
 * Deterministic (fixed seed). `test_intersect SHAPE` runs one shape's rows (debugging). */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cl_device.h"
#include "harness.h"
#include "intersect_ref.h"
#include "probe.h"
#include "random.h"
#include "ref_vec.h"
#include "scene.h"

#define PI 3.14159265358979323846
#define OFFSET_ULPS 32.0 /* SN_OFFSET_ULPS, kernels/real.cl: the spawned ray's offset */
#define CHORD_MIN 1e-5   /* entering rays with a shorter reference chord (x size) are not leak-tested */

/* ---- vectors and random numbers ---------------------------------------------------------- */

typedef RefVec3 V;
static double maxabs(V a) { return fmax(fabs(a.x), fmax(fabs(a.y), fabs(a.z))); }
/* Rounds to float. Through a volatile: GCC 12.2 at -O2 drops the round trip (double)(float)x from
 * SLP-vectorised pairs (two of the three coordinates of vf32(add(o, mul(d, t))) came back
 * unrounded), which would hand the reference different rays from the kernel's. */
static double f32(double x)
{
    volatile float f = (float)x;
    return f;
}
static V vf32(V a) { return vv(f32(a.x), f32(a.y), f32(a.z)); }
static double angle(V a, V b) { return atan2(len(cross(a, b)), dot(a, b)); }

static uint64_t g_rng = 0x5eed0f1e55u;
static double rnd(void) { return th_splitmix(&g_rng); }
static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double urange(double a, double b) { return a + (b - a) * rnd(); }
static V rnd_unit(void)
{
    for (;;) {
        V p = vv(2 * rnd() - 1, 2 * rnd() - 1, 2 * rnd() - 1);
        double l = dot(p, p);
        if (l > 1e-6 && l <= 1) return mul(p, 1 / sqrt(l));
    }
}
static V rnd_ball(double r) { return mul(rnd_unit(), r * cbrt(rnd())); }
/* A unit vector perpendicular to the unit w, uniformly around it. */
static V rnd_perp(V w)
{
    for (;;) {
        V p = rnd_unit();
        V q = sub(p, mul(w, dot(p, w)));
        if (len(q) > 1e-3) return unit(q);
    }
}
/* w rotated by theta towards a random perpendicular direction. */
static V tilt(V w, double theta) { return add(mul(w, cos(theta)), mul(rnd_perp(w), sin(theta))); }

/* ---- primitives -------------------------------------------------------------------------- */

typedef struct {
    const char *name;
    int type;      /* SN_SCENE_* */
    V a, b;        /* sphere centre / plane point / 'from'; plane normal / 'to' (float-rounded) */
    double r0, r1; /* radii (float-rounded); cylinders r0 = r1 */
    /* derived in double from the rounded values */
    V c;           /* centre: sphere centre, plane point, capped midpoint */
    V w, u, v;     /* axis (plane: unit normal) and a frame around it */
    double h, k, size, bound;
} Prim;

static Prim make_prim(const char *name, int type, V a, V b, double r0, double r1, double scale, V shift)
{
    Prim p;
    memset(&p, 0, sizeof p);
    p.name = name;
    p.type = type;
    p.a = vf32(add(mul(a, scale), shift));
    p.b = type == SN_SCENE_PLANE ? vf32(b) : vf32(add(mul(b, scale), shift));
    p.r0 = f32(r0 * scale);
    p.r1 = type == SN_SCENE_CYLINDER ? p.r0 : f32(r1 * scale);
    if (type == SN_SCENE_SPHERE) {
        p.c = p.a;
        p.size = p.bound = p.r0;
        p.w = vv(0, 0, 1);
    } else if (type == SN_SCENE_PLANE) {
        p.c = p.a;
        p.w = unit(p.b);
        p.size = scale;
        p.bound = scale;
    } else {
        V ax = sub(p.b, p.a);
        p.h = len(ax);
        p.w = mul(ax, 1 / p.h);
        p.c = mul(add(p.a, p.b), 0.5);
        p.k = (p.r1 - p.r0) / p.h;
        p.size = fmax(fmax(p.r0, p.r1), p.h);
        p.bound = sqrt(0.25 * p.h * p.h + fmax(p.r0, p.r1) * fmax(p.r0, p.r1));
    }
    V t = fabs(p.w.x) < 0.9 ? vv(1, 0, 0) : vv(0, 1, 0);
    p.u = unit(cross(p.w, t));
    p.v = cross(p.w, p.u);
    return p;
}

static double rad_at(const Prim *p, double z) { return p->r0 + p->k * z; } /* z from 'from' */
static V radial(const Prim *p, double phi) { return add(mul(p->u, cos(phi)), mul(p->v, sin(phi))); }
/* The point at height z (from 'from') and distance rho from the axis, azimuth phi. */
static V frame_pt(const Prim *p, double z, double rho, double phi)
{
    return add(add(p->a, mul(p->w, z)), mul(radial(p, phi), rho));
}
static V trunk_normal(const Prim *p, double phi) { return unit(sub(radial(p, phi), mul(p->w, p->k))); }

/* Signed distance of x inside the (reference, double) solid; negative outside. */
static double depth(const Prim *p, V x)
{
    if (p->type == SN_SCENE_SPHERE) return p->r0 - len(sub(x, p->c));
    if (p->type == SN_SCENE_PLANE) return -dot(sub(x, p->c), p->w);
    V q = sub(x, p->a);
    double z = dot(q, p->w), rho = len(sub(q, mul(p->w, z)));
    double dt = (rad_at(p, z) - rho) / sqrt(1 + p->k * p->k);
    return fmin(fmin(z, p->h - z), dt);
}

static RefHit ref_miss_hit(void)
{
    RefHit h;
    memset(&h, 0, sizeof h);
    h.t = INFINITY;
    h.part = -1;
    return h;
}

static RefHit ref_hit(const Prim *p, V o, V d, double tmin)
{
    switch (p->type) {
    case SN_SCENE_SPHERE: return ref_sphere(o, d, tmin, p->c, p->r0);
    case SN_SCENE_PLANE: return ref_plane(o, d, tmin, p->a, p->b);
    case SN_SCENE_CYLINDER: return ref_cylinder(o, d, tmin, p->a, p->b, p->r0);
    default: return ref_frustum(o, d, tmin, p->a, p->b, p->r0, p->r1);
    }
}

/* Relative distance to a silhouette or rim edge (the reference's definition). Planes have no
 * edge: their hit/miss can only flip with the ray's angle to the plane or the origin's side, so
 * the smaller of the sine of that angle and the origin's distance relative to |o| stands in. */
static double edge_dist(const Prim *p, V o, V d)
{
    switch (p->type) {
    case SN_SCENE_SPHERE: return ref_edge_distance_sphere(o, d, p->c, p->r0);
    case SN_SCENE_PLANE:
        return fmin(fabs(dot(unit(d), p->w)), fabs(dot(sub(o, p->c), p->w)) / fmax(1.0, maxabs(o)));
    case SN_SCENE_CYLINDER: return ref_edge_distance_cylinder(o, d, p->a, p->b, p->r0);
    default: return ref_edge_distance_frustum(o, d, p->a, p->b, p->r0, p->r1);
    }
}

static double rim_dist(const Prim *p, V o, V d)
{
    if (p->type == SN_SCENE_CYLINDER) return ref_rim_distance_cylinder(o, d, 0, p->a, p->b, p->r0);
    if (p->type == SN_SCENE_FRUSTUM) return ref_rim_distance_frustum(o, d, 0, p->a, p->b, p->r0, p->r1);
    return INFINITY;
}

static void probe(SnCl *cl, const Prim *p, const double *rays, size_t n, double *out)
{
    SnSceneMaterial mat;
    memset(&mat, 0, sizeof mat);
    mat.name = (char *)"m";
    mat.type = SN_SCENE_DIFFUSE;
    mat.color[0] = mat.color[1] = mat.color[2] = 0.5;
    mat.ior = 1;
    SnSceneObject obj;
    memset(&obj, 0, sizeof obj);
    obj.type = p->type;
    obj.a[0] = p->a.x, obj.a[1] = p->a.y, obj.a[2] = p->a.z;
    obj.b[0] = p->b.x, obj.b[1] = p->b.y, obj.b[2] = p->b.z;
    obj.r0 = p->r0;
    obj.r1 = p->r1;
    SnScene s;
    memset(&s, 0, sizeof s);
    s.position[2] = 1;
    s.up[1] = 1;
    s.fov = 40;
    s.width = s.height = 1;
    s.spp = 1;
    s.max_depth = 1;
    s.materials = &mat;
    s.n_materials = 1;
    s.objects = &obj;
    s.n_objects = 1;
    char err[1024];
    REQUIRE(!sn_probe_run(cl, &s, 0, rays, n, out, err, sizeof err), "%s", err);
}

/* ---- ray families ------------------------------------------------------------------------ */

enum {
    F_RANDOM,    /* origins around the shape, aimed into its bounding ball */
    F_FAR,       /* origins near the world origin, the shape 1e4 sizes away */
    F_AXIS,      /* exactly along the (kernel's float) axis, from outside and inside, within 0.9 r */
    F_TILT7,     /* tilted 1e-7 from the axis, same origins */
    F_TILT,      /* tilted 1e-6 .. 1e-3 */
    F_PERP,      /* perpendicular to the axis */
    F_TANGENT,   /* tangent to the trunk (sphere), offset along the normal by 0, +-1e-7 .. 1e-3 */
    F_RIM,       /* aimed at rim circles (the seams of cap and trunk) and apex, +- 0 .. 1e-3 */
    F_INSIDE,    /* from inside (depth > 1e-4 size), random directions */
    F_SURFACE,   /* from a float point on or just inside the surface, into the inside */
    F_RADIAL,    /* sphere: at the centre; plane: along the normal */
    F_GRAZE,     /* plane: at angle 1e-3 .. 1e-7 to it (param) */
    F_COUNT
};
static const char *const family_names[F_COUNT] = {"random", "far away", "axis", "tilt 1e-7", "tilt 1e-6..-3",
                                                  "perpendicular", "tangent", "rim/seam", "inside", "surface",
                                                  "radial", "graze"};

typedef struct {
    V o, d;
    int must;   /* expected to hit (and find the far side, when from inside/surface) */
    int axis;   /* no hit/miss disagreement allowed at all */
    int rim;    /* chord midpoints are leak-tested too */
} Gen;

/* A random outside origin at distance dist from the target's neighbourhood, aimed at the target. */
static void aim(Gen *g, V target, double dist)
{
    g->d = rnd_unit();
    g->o = sub(target, mul(g->d, dist));
}

static V inside_point(const Prim *p, double margin)
{
    for (;;) {
        V x;
        if (p->type == SN_SCENE_SPHERE)
            x = add(p->c, rnd_ball(p->r0));
        else {
            double z = urange(0, p->h), rm = fmax(p->r0, p->r1);
            x = frame_pt(p, z, rm * sqrt(rnd()), 2 * PI * rnd());
        }
        if (depth(p, x) > margin) return x;
    }
}

static void generate(const Prim *p, int fam, double param, Gen *g)
{
    memset(g, 0, sizeof *g);
    double s = p->size, B = p->bound;
    switch (fam) {
    case F_RANDOM:
        if (p->type == SN_SCENE_PLANE) {
            g->o = add(p->c, rnd_ball(10 * s));
            g->d = rnd_unit();
        } else {
            aim(g, add(p->c, rnd_ball(1.3 * B)), 4 * B);
        }
        break;
    case F_FAR: /* p is far from the world origin; origins are near it */
        g->o = rnd_ball(2 * s);
        if (p->type == SN_SCENE_PLANE)
            g->d = rnd_unit();
        else
            g->d = unit(sub(add(p->c, rnd_ball(1.3 * B)), g->o));
        break;
    case F_AXIS:
    case F_TILT7:
    case F_TILT: {
        double th = fam == F_AXIS ? 0 : fam == F_TILT7 ? 1e-7 : pow(10, urange(-6, -3));
        int up = rnd() < 0.5; /* travelling towards 'to' (from below 'from') or towards 'from' */
        V wk = vf32(p->w);    /* the kernel's axis (pack.c rounds the unit axis to float) */
        V dir = up ? wk : mul(wk, -1);
        if (th > 0) dir = tilt(dir, th);
        double rc = up ? p->r0 : p->r1; /* the cap the ray meets first */
        if (rc == 0) rc = fmax(p->r0, p->r1); /* cone: from the apex end it meets the trunk */
        double phi = 2 * PI * rnd(), rho = rnd() < 0.05 ? 0 : 0.9 * rc * sqrt(rnd());
        if (rnd() < 0.5) {      /* from outside, 0.5 .. 2 sizes beyond the cap */
            double z = up ? -urange(0.5, 2) * s : p->h + urange(0.5, 2) * s;
            g->o = frame_pt(p, z, rho, phi);
        } else {                /* from inside: out through the other cap */
            double z = urange(0.05, 0.95) * p->h, rz = rad_at(p, z);
            double re = up ? p->r1 : p->r0; /* the cap it leaves by */
            g->o = frame_pt(p, z, fmin(rho, 0.9 * fmin(rz, re > 0 ? re : rz)), phi);
        }
        g->d = dir;
        g->axis = 1;
        g->must = 1;
        break;
    }
    case F_PERP: {
        V e = rnd_perp(p->w), f = cross(p->w, e);
        double z = urange(-0.1, 1.1) * p->h, q = urange(-1.1, 1.1) * fmax(p->r0, p->r1);
        g->d = e;
        g->o = add(add(add(p->a, mul(p->w, z)), mul(f, q)), mul(e, -2 * B));
        break;
    }
    case F_TANGENT: {
        static const double offs[] = {0, 1e-7, -1e-7, 1e-6, -1e-6, 1e-5, -1e-5, 1e-3, -1e-3};
        double off = offs[(int)(rnd() * 9)] * s;
        V x, n, t;
        if (p->type == SN_SCENE_SPHERE) {
            n = rnd_unit();
            x = add(p->c, mul(n, p->r0));
            t = rnd_perp(n);
        } else {
            double z = urange(0, p->h), phi = 2 * PI * rnd(), al = urange(-PI / 2, PI / 2);
            x = frame_pt(p, z, rad_at(p, z), phi);
            n = trunk_normal(p, phi);
            V circ = cross(p->w, radial(p, phi)), gen = unit(add(p->w, mul(radial(p, phi), p->k)));
            t = add(mul(circ, cos(al)), mul(gen, sin(al)));
        }
        g->d = t;
        g->o = add(sub(x, mul(t, 3 * B)), mul(n, off));
        break;
    }
    case F_RIM: {
        static const double offs[] = {0, 1e-7, 1e-6, 1e-5, 1e-3};
        int end = rnd() < 0.5;
        double r = end ? p->r1 : p->r0;
        V x = frame_pt(p, end ? p->h : 0, r, 2 * PI * rnd());
        x = add(x, mul(rnd_unit(), offs[(int)(rnd() * 5)] * s));
        aim(g, x, 3 * B);
        g->rim = 1;
        break;
    }
    case F_INSIDE:
        g->o = inside_point(p, 1e-4 * s);
        g->d = rnd_unit();
        g->must = 1;
        break;
    case F_SURFACE: {
        V x, n;
        if (p->type == SN_SCENE_SPHERE) {
            n = rnd_unit();
            x = add(p->c, mul(n, p->r0));
        } else {
            double capa[2] = {PI * p->r0 * p->r0, PI * p->r1 * p->r1};
            double side = PI * (p->r0 + p->r1) * p->h, tot = capa[0] + capa[1] + side, pick = rnd() * tot;
            double phi = 2 * PI * rnd();
            if (pick < side) {
                double z = urange(0, p->h);
                x = frame_pt(p, z, rad_at(p, z), phi);
                n = trunk_normal(p, phi);
            } else {
                int end = pick >= side + capa[0];
                double r = end ? p->r1 : p->r0;
                x = frame_pt(p, end ? p->h : 0, r * sqrt(rnd()), phi);
                n = end ? p->w : mul(p->w, -1);
            }
        }
        /* the float point nearest the surface that the reference counts as on or inside it */
        V xf = vf32(x);
        double want = param * FLT_EPSILON * fmax(maxabs(xf), maxabs(p->c) + p->bound);
        for (double lam = 1e-9; depth(p, xf) < want; lam *= 2) xf = vf32(add(x, mul(sub(p->c, x), lam)));
        g->o = xf;
        do g->d = rnd_unit();
        while (dot(g->d, n) > -1e-3);
        g->must = 1;
        break;
    }
    case F_RADIAL:
        if (p->type == SN_SCENE_PLANE) {
            g->d = rnd() < 0.5 ? p->w : mul(p->w, -1);
            g->o = add(add(p->c, mul(g->d, -urange(0.1, 10) * s)), mul(rnd_perp(p->w), urange(0, 10) * s));
        } else {
            aim(g, p->c, urange(2, 10) * B);
        }
        g->axis = 1;
        g->must = 1;
        break;
    case F_GRAZE: { /* plane: origin 0.1 .. 10 away, at angle param towards it */
        double side = rnd() < 0.5 ? 1 : -1, dist = urange(0.1, 10) * s;
        V e = rnd_perp(p->w);
        g->o = add(add(p->c, mul(p->w, side * dist)), mul(rnd_perp(p->w), urange(0, 10) * s));
        g->d = add(mul(e, cos(param)), mul(p->w, -side * sin(param)));
        g->must = 1;
        break;
    }
    }
    g->o = vf32(g->o);
    g->d = vf32(unit(g->d));
}

/* ---- comparison of one ray ---------------------------------------------------------------- */

/* The coordinates' magnitude a ray works at: float rounding of its inputs and of the packed
 * primitive is a few ulps of this. */
static double magnitude(const Prim *p, V o) { return fmax(maxabs(o), maxabs(p->c) + p->bound); }

/* How much the reference's own answer moves when the ray moves by `ulps` ulps: the origin shifted
 * across the ray by ulps * eps * magnitude (four ways) and along it by as much (t moves by exactly
 * that), the direction turned by ulps * eps (four ways). changes: some moved ray misses or hits
 * another part (the ray is that close to an edge or a rim); a moved ray that misses widens dt to the
 * reference chord (plane: to infinity). */
typedef struct {
    double dt, dn;
    int changes;
} Sens;

static Sens sensitivity(const Prim *p, V o, V d, RefHit r, double ulps)
{
    V t = fabs(d.x) < 0.9 ? vv(1, 0, 0) : vv(0, 1, 0);
    V e1 = unit(cross(d, t)), e2 = unit(cross(d, e1));
    double dl = ulps * FLT_EPSILON * magnitude(p, o), da = ulps * FLT_EPSILON;
    Sens s = {dl, 0, 0};
    for (int i = 0; i < 8; ++i) {
        V e = mul(i & 1 ? e2 : e1, i & 2 ? -1 : 1);
        V oo = i < 4 ? add(o, mul(e, dl)) : o, dd = i < 4 ? d : add(d, mul(e, da));
        RefHit h = ref_hit(p, oo, dd, 0);
        if (!h.hit) {
            RefHit ex = p->type == SN_SCENE_PLANE ? ref_miss_hit() : ref_hit(p, o, d, r.t);
            s.dt = fmax(s.dt, ex.hit ? ex.t - r.t + dl : INFINITY);
            s.changes = 1;
            continue;
        }
        s.changes |= h.part != r.part;
        s.dt = fmax(s.dt, fabs(h.t - r.t) + dl);
        s.dn = fmax(s.dn, angle(h.n, r.n));
    }
    return s;
}

/* ---- one case: a primitive, a family, n rays --------------------------------------------- */

/* Bounds, set from the measurement (docs/testing.md, "Intersection accuracy"); see main() for the
 * table. */
#define EDGE_ULPS 64.0   /* hit/miss disagreements only within 64 eps * magnitude of an edge */
#define AXIS_T_ULPS 16.0 /* axis rays hitting a cap: |t - t_ref| within 16 eps * magnitude */
#define SELF_ULPS 8.0    /* origins on the surface: a self-hit must be within 8 ulps of the origin */
#define BACK_ULPS 32.0   /* backward error of t and normal, default bound (per row: CaseDef.back) */
#define MAX_BACK 4096.0  /* the largest backward error searched */
#define N_FLOOR 5e-7     /* normals closer than this (rad) need no explanation (float normalisation) */

typedef struct {
    size_t n, ref_hits, k_hits, nan;
    size_t dis_kmiss, dis_khit; /* kernel missed a reference hit / hit a reference miss */
    double dis_edge, dis_ulps;  /* largest edge distance among them: / size, / (eps * magnitude) */
    size_t flips;               /* both hit, the kernel's normal on another part (cap, trunk) */
    double flip_rim;            /* their largest reference rim distance / size */
    size_t both;                /* rays compared for t and n (first and inner rays) */
    double t50, t99, tmax, tulps, n50, n99, nmax;
    double cap_tulps;           /* axis rows: the largest |t - t_ref| / (eps * magnitude) of cap hits */
    double b50, b99, bmax;      /* backward error (ulps) */
    size_t inner, leaks, self, must_fail, bad, reint_tested, reint;
    double self_ulps;           /* largest distance of a self-hit from its origin, ulps of magnitude */
    double seconds;
} Stats;

typedef struct {
    const char *shape, *placement, *family;
    int fam, axis_row;
    double param; /* family parameter (graze angle; surface depth in ulps) */
    size_t n;
    double t_bound, n_bound; /* largest raw relative t error and normal angle (per family) */
    double back;             /* largest backward error, ulps */
} Case;

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void percentiles(double *v, size_t n, double *p50, double *p99, double *pmax)
{
    if (!n) {
        *p50 = *p99 = *pmax = 0;
        return;
    }
    qsort(v, n, sizeof *v, cmp_double);
    *p50 = v[n / 2];
    *p99 = v[(size_t)(0.99 * (double)(n - 1))];
    *pmax = v[n - 1];
}

/* A probe ray, and fields of the probe's answer k (layout.h SN_PROBE_*). */
static void put3(double *r, V v) { r[0] = v.x; r[1] = v.y; r[2] = v.z; }
static void put_ray(double *r, V o, V d, V w)
{
    put3(r + SN_PROBE_IN_ORIGIN, o);
    put3(r + SN_PROBE_IN_DIR, d);
    put3(r + SN_PROBE_IN_W, w);
}
static V at3(const double *k) { return vv(k[0], k[1], k[2]); }
static int k_hit(const double *k) { return k[SN_PROBE_KIND] != SN_PRIM_NONE; }

static int example_budget; /* failing rays printed in full (hex floats), per row */

static void print_ray(const char *why, const Prim *p, const Case *c, V o, V d, const double *k, RefHit r)
{
    if (example_budget-- <= 0) return;
    fprintf(stderr, "  %s: %s %s %s: o = (%a, %a, %a) d = (%a, %a, %a)\n    kernel t %.9g n (%.6g %.6g %.6g)"
            "  reference hit %d t %.17g part %d n (%.6g %.6g %.6g)\n",
            why, p->name, c->placement, c->family, o.x, o.y, o.z, d.x, d.y, d.z, k_hit(k) ? k[SN_PROBE_T] : -1.0,
            k[SN_PROBE_NORMAL], k[SN_PROBE_NORMAL + 1], k[SN_PROBE_NORMAL + 2], r.hit, r.t, r.part, r.n.x, r.n.y, r.n.z);
}

typedef struct {
    double *terr, *nerr, *back;
    size_t nt, nn, nb;
} Errors;

/* Distance (/ size) from a point to the nearer rim circle or apex of a capped primitive. */
static double point_rim_dist(const Prim *p, V x)
{
    V q = sub(x, p->a);
    double z = dot(q, p->w), rho = len(sub(q, mul(p->w, z)));
    return fmin(hypot(rho - p->r0, z), hypot(rho - p->r1, z - p->h)) / p->size;
}

/* Backward error of a hit, in ulps: the smallest K (a power of two) such that the reference's
 * answers for the ray moved by K ulps (sensitivity()) span the kernel's t and normal. A normal on
 * another part (a flip), and any normal within K ulps of a rim or a cone's apex (where it has no
 * meaning), need a moved ray that changes part or a hit point that close to the rim. 0: t within
 * an ulp of the magnitude and the normal within N_FLOOR; INFINITY: beyond MAX_BACK. */
static double backward_ulps(const Prim *p, V o, V d, RefHit r, const double *k, int flip)
{
    V kn = at3(k + SN_PROBE_NORMAL), kp = at3(k + SN_PROBE_POINT);
    double mag = magnitude(p, o), dt = fabs(k[SN_PROBE_T] - r.t), ne = angle(kn, r.n);
    if (!flip && dt <= FLT_EPSILON * mag && ne <= N_FLOOR) return 0;
    int capped = p->type == SN_SCENE_CYLINDER || p->type == SN_SCENE_FRUSTUM;
    double rim_r = capped ? rim_dist(p, o, d) : INFINITY, rim_k = capped ? point_rim_dist(p, kp) : INFINITY;
    for (double u = 1; u <= MAX_BACK; u *= 2) {
        Sens s = sensitivity(p, o, d, r, u);
        double near = u * FLT_EPSILON * mag / p->size;
        int at_rim = fmin(rim_r, rim_k) <= near;
        int n_ok = flip ? s.changes || at_rim : at_rim || ne <= s.dn + N_FLOOR;
        if (dt <= s.dt && n_ok) return u;
    }
    return INFINITY;
}

/* The part of a capped primitive the kernel's normal belongs to: its caps' normals are exactly -w
 * and +w (the float axis), its trunk's make the angle atan(k) with the cap plane (none of the shapes
 * here is near flat). */
static int kernel_part(const Prim *p, V kn)
{
    double c = dot(kn, p->w);
    return c < -0.999 ? 1 : c > 0.999 ? 2 : 0;
}

/* t and normal of a ray both hit: raw errors (flips left out of the normal's), backward error. */
static void compare_hit(const Prim *p, const Case *c, V o, V d, const double *k, RefHit r, Stats *st, Errors *e)
{
    V kn = at3(k + SN_PROBE_NORMAL);
    double dt = fabs(k[SN_PROBE_T] - r.t), ne = angle(kn, r.n);
    int flip = (p->type == SN_SCENE_CYLINDER || p->type == SN_SCENE_FRUSTUM) && kernel_part(p, kn) != r.part;
    double back = backward_ulps(p, o, d, r, k, flip);
    st->both++;
    e->terr[e->nt++] = dt / r.t;
    e->back[e->nb++] = back;
    st->tulps = fmax(st->tulps, dt / (FLT_EPSILON * magnitude(p, o)));
    if (c->axis_row && r.part > 0) st->cap_tulps = fmax(st->cap_tulps, dt / (FLT_EPSILON * magnitude(p, o)));
    if (back > c->back) {
        st->bad++;
        print_ray(flip ? "normal on another part, away from rims" : "t or normal beyond the backward bound", p, c, o,
                  d, k, r);
    }
    if (flip) {
        st->flips++;
        st->flip_rim = fmax(st->flip_rim, rim_dist(p, o, d));
        return;
    }
    e->nerr[e->nn++] = ne;
}

static int nonfinite(const double *k)
{
    for (int j = SN_PROBE_T; j <= SN_PROBE_ERR; ++j) /* the first hit's t, normal, point and error */
        if (isnan(k[j]) || (k_hit(k) && !isfinite(k[j]))) return 1;
    return 0;
}

static void run_case(SnCl *cl, const Prim *p, const Case *c, Stats *st)
{
    double t0 = now();
    size_t n = c->n;
    memset(st, 0, sizeof *st);
    st->n = n;
    example_budget = 4;
    /* first rays, then inner rays (leak test): at most three per first ray */
    double *rays = malloc(n * SN_PROBE_IN * sizeof *rays), *out = malloc(n * SN_PROBE_OUT * sizeof *out);
    double *rays2 = malloc(3 * n * SN_PROBE_IN * sizeof *rays2), *out2 = malloc(3 * n * SN_PROBE_OUT * sizeof *out2);
    Gen *gen = malloc(n * sizeof *gen);
    Errors e = {malloc(4 * n * sizeof(double)), malloc(4 * n * sizeof(double)), malloc(4 * n * sizeof(double)), 0, 0, 0};
    REQUIRE(rays && out && gen && rays2 && out2 && e.terr && e.nerr && e.back, "out of memory");
    for (size_t i = 0; i < n; ++i) {
        generate(p, c->fam, c->param, &gen[i]);
        put_ray(rays + i * SN_PROBE_IN, gen[i].o, gen[i].d, vf32(rnd_unit()));
    }
    probe(cl, p, rays, n, out);
    size_t n2 = 0;
    for (size_t i = 0; i < n; ++i) {
        const double *k = out + i * SN_PROBE_OUT;
        V o = gen[i].o, d = gen[i].d;
        int khit = k_hit(k);
        RefHit r = ref_hit(p, o, d, 0);
        if (nonfinite(k)) {
            st->nan++;
            print_ray("non-finite output", p, c, o, d, k, r);
        }
        st->ref_hits += r.hit;
        st->k_hits += khit;
        if (khit) {
            st->reint_tested++;
            if (k[SN_PROBE_T2] > 0) {
                st->reint++;
                print_ray("re-intersection", p, c, o, d, k, r);
            }
        }
        if (khit != r.hit) {
            double ed = edge_dist(p, o, d), eu = ed * p->size / (FLT_EPSILON * magnitude(p, o));
            if (khit)
                st->dis_khit++;
            else
                st->dis_kmiss++;
            st->dis_edge = fmax(st->dis_edge, ed);
            st->dis_ulps = fmax(st->dis_ulps, eu);
            if (gen[i].axis || gen[i].must) {
                st->must_fail++;
                print_ray("disagreement on an axis ray or from inside", p, c, o, d, k, r);
            } else if (eu > EDGE_ULPS) {
                st->bad++;
                print_ray("disagreement away from an edge", p, c, o, d, k, r);
            }
            continue;
        }
        if (!r.hit) continue;
        V kn = at3(k + SN_PROBE_NORMAL), kp = at3(k + SN_PROBE_POINT);
        int inside = depth(p, o) >= 0;
        /* from inside or the surface: the far side, not a self-hit next to the origin */
        if (gen[i].must && inside && k[SN_PROBE_T] < 0.5 * r.t) {
            /* An origin on the reference surface can be outside the kernel's (its packed float
             * primitive and arithmetic are off by an ulp): an entry right at the origin. */
            double mag = magnitude(p, o);
            double su = k[SN_PROBE_T] * fabs(dot(kn, d)) / (FLT_EPSILON * mag);
            if (c->fam == F_SURFACE && c->param < 1 && dot(kn, d) < 0 && su <= SELF_ULPS) {
                st->self++;
                st->self_ulps = fmax(st->self_ulps, su);
            } else {
                st->must_fail++;
                print_ray("from inside: not the far side", p, c, o, d, k, r);
            }
            continue;
        }
        compare_hit(p, c, o, d, k, r, st, &e);
        if (p->type == SN_SCENE_PLANE || inside || dot(d, kn) >= 0) continue;
        /* an entering ray must leave: from the renderer's spawn origin to the inside of the kernel's
         * entry point, and (rim rays) from the chord's midpoint both ways */
        RefHit ex = ref_hit(p, o, d, r.t);
        if (!ex.hit || ex.t - r.t < CHORD_MIN * p->size) continue;
        double mag = magnitude(p, kp);
        V start = vf32(sub(kp, mul(kn, OFFSET_ULPS * k[SN_PROBE_ERR])));
        if (depth(p, start) > 8 * FLT_EPSILON * mag) put_ray(rays2 + n2++ * SN_PROBE_IN, start, d, d);
        if (gen[i].rim) {
            V mid = vf32(add(o, mul(d, 0.5 * (r.t + ex.t))));
            if (depth(p, mid) > 8 * FLT_EPSILON * mag) {
                put_ray(rays2 + n2++ * SN_PROBE_IN, mid, d, d);
                put_ray(rays2 + n2++ * SN_PROBE_IN, mid, mul(d, -1), d);
            }
        }
    }
    if (n2) probe(cl, p, rays2, n2, out2);
    st->inner = n2;
    for (size_t j = 0; j < n2; ++j) {
        const double *k = out2 + j * SN_PROBE_OUT, *r2 = rays2 + j * SN_PROBE_IN;
        V o = at3(r2 + SN_PROBE_IN_ORIGIN), d = at3(r2 + SN_PROBE_IN_DIR);
        RefHit r = ref_hit(p, o, d, 0);
        if (nonfinite(k)) {
            st->nan++;
            print_ray("non-finite output (inner ray)", p, c, o, d, k, r);
        }
        if (!k_hit(k) || !r.hit) {
            st->leaks += !k_hit(k);
            print_ray("leak: an inner ray misses", p, c, o, d, k, r);
            continue;
        }
        compare_hit(p, c, o, d, k, r, st, &e);
    }
    percentiles(e.terr, e.nt, &st->t50, &st->t99, &st->tmax);
    percentiles(e.nerr, e.nn, &st->n50, &st->n99, &st->nmax);
    percentiles(e.back, e.nb, &st->b50, &st->b99, &st->bmax);
    free(rays), free(out), free(gen), free(rays2), free(out2), free(e.terr), free(e.nerr), free(e.back);
    st->seconds = now() - t0;
}

/* ---- the cases --------------------------------------------------------------------------- */

typedef struct {
    const char *name;
    int type;
    V a, b;
    double r0, r1;
} Shape;

enum { SH_SPHERE, SH_PLANE, SH_CYLINDER, SH_FRUSTUM, SH_CONE, SH_NEARCYL, SH_COUNT };
static const Shape shapes[SH_COUNT] = {
    {"sphere", SN_SCENE_SPHERE, {0.1, -0.2, 0.3}, {0, 0, 0}, 0.9, 0},
    {"plane", SN_SCENE_PLANE, {0.1, 0.2, -0.3}, {0.2, 0.9, -0.3}, 0, 0},
    {"cylinder", SN_SCENE_CYLINDER, {0.3, -0.8, -0.2}, {-0.1, 0.9, 0.4}, 0.6, 0.6},
    {"frustum", SN_SCENE_FRUSTUM, {0.2, -0.9, 0.1}, {-0.2, 0.8, -0.3}, 0.8, 0.3},
    {"cone", SN_SCENE_FRUSTUM, {-0.1, -0.7, 0.2}, {0.3, 0.9, -0.1}, 0.7, 0},
    /* |r0 - r1| = 1 ulp of 0.7f = 6e-8 = 8.5e-8 r */
    {"near-cyl", SN_SCENE_FRUSTUM, {0.2, -0.6, -0.3}, {-0.3, 0.7, 0.2}, 0.7, 0.7000000477},
};

enum { P_UNIT, P_SMALL, P_LARGE, P_FAR, P_COUNT };
static const char *const placement_names[P_COUNT] = {"unit", "x1e-3", "x1e4", "1e4 away"};

/* The shape scaled about the world origin, or moved 1e4 sizes from it. */
static Prim place(int shape, int placement)
{
    const Shape *s = &shapes[shape];
    double scale = placement == P_SMALL ? 1e-3 : placement == P_LARGE ? 1e4 : 1;
    V shift = placement == P_FAR ? mul(unit(vv(0.6, -0.48, 0.64)), 1e4 * 1.7) : vv(0, 0, 0);
    return make_prim(s->name, s->type, s->a, s->b, s->r0, s->r1, scale, shift);
}

typedef struct {
    int shape, placement, fam;
    double param;
    size_t n;
    double t_bound, n_bound, back; /* 0: BACK_ULPS */
} CaseDef;

#define U INFINITY
static const CaseDef cases[] = {
    {SH_SPHERE, P_UNIT, F_RANDOM, 0, 300000, 0.01, 0.0001, 0},
    {SH_SPHERE, P_UNIT, F_RADIAL, 0, 100000, 1e-06, 1e-06, 0},
    {SH_SPHERE, P_UNIT, F_TANGENT, 0, 200000, 0.1, 0.01, 0},
    {SH_SPHERE, P_UNIT, F_INSIDE, 0, 100000, 0.001, 1e-05, 0},
    {SH_SPHERE, P_UNIT, F_SURFACE, 0, 50000, 0.1, 0.001, 0},
    {SH_SPHERE, P_UNIT, F_SURFACE, 1, 50000, 0.1, 0.001, 0},
    {SH_SPHERE, P_FAR, F_FAR, 0, 100000, 1e-05, 0.1, 0},
    {SH_SPHERE, P_FAR, F_RANDOM, 0, 100000, 0.1, 0.1, 0},
    {SH_SPHERE, P_SMALL, F_RANDOM, 0, 100000, 0.01, 0.0001, 0},
    {SH_SPHERE, P_LARGE, F_RANDOM, 0, 100000, 0.01, 0.0001, 0},

    {SH_PLANE, P_UNIT, F_RANDOM, 0, 400000, 0.1, 1e-07, 0},
    {SH_PLANE, P_UNIT, F_RADIAL, 0, 200000, 0.0001, 1e-07, 0},
    {SH_PLANE, P_UNIT, F_GRAZE, 1e-3, 100000, 0.001, 1e-07, 0},
    {SH_PLANE, P_UNIT, F_GRAZE, 1e-5, 100000, 0.1, 1e-07, 0},
    {SH_PLANE, P_UNIT, F_GRAZE, 1e-7, 100000, U, 1e-07, 0},
    {SH_PLANE, P_FAR, F_FAR, 0, 150000, 0.01, 1e-07, 0},
    {SH_PLANE, P_FAR, F_RANDOM, 0, 150000, U, 1e-07, 0},

    {SH_CYLINDER, P_UNIT, F_RANDOM, 0, 250000, 0.01, 0.001, 0},
    {SH_CYLINDER, P_UNIT, F_AXIS, 0, 100000, 1e-05, 1e-07, 0},
    {SH_CYLINDER, P_UNIT, F_TILT7, 0, 100000, 1e-05, 1e-07, 0},
    {SH_CYLINDER, P_UNIT, F_TILT, 0, 100000, 1e-05, 1e-07, 0},
    {SH_CYLINDER, P_UNIT, F_PERP, 0, 100000, 0.01, 0.001, 0},
    {SH_CYLINDER, P_UNIT, F_TANGENT, 0, 150000, U, 0.01, 0},
    {SH_CYLINDER, P_UNIT, F_RIM, 0, 150000, U, 0.01, 0},
    {SH_CYLINDER, P_UNIT, F_INSIDE, 0, 60000, 0.001, 1e-05, 0},
    {SH_CYLINDER, P_UNIT, F_SURFACE, 0, 30000, 0.1, 0.001, 0},
    {SH_CYLINDER, P_UNIT, F_SURFACE, 1, 30000, 0.1, 0.001, 0},
    {SH_CYLINDER, P_FAR, F_FAR, 0, 50000, U, U, 0},
    {SH_CYLINDER, P_FAR, F_RANDOM, 0, 50000, U, U, 0},
    {SH_CYLINDER, P_SMALL, F_RANDOM, 0, 50000, 0.001, 0.0001, 0},
    {SH_CYLINDER, P_LARGE, F_RANDOM, 0, 50000, 0.01, 0.0001, 0},

    {SH_FRUSTUM, P_UNIT, F_RANDOM, 0, 150000, 0.01, 0.0001, 0},
    {SH_FRUSTUM, P_UNIT, F_AXIS, 0, 50000, 1e-05, 1e-06, 0},
    {SH_FRUSTUM, P_UNIT, F_TILT7, 0, 50000, 1e-05, 1e-06, 0},
    {SH_FRUSTUM, P_UNIT, F_TILT, 0, 50000, 1e-05, 1e-06, 0},
    {SH_FRUSTUM, P_UNIT, F_PERP, 0, 50000, 0.001, 0.0001, 0},
    {SH_FRUSTUM, P_UNIT, F_TANGENT, 0, 80000, U, 0.01, 0},
    {SH_FRUSTUM, P_UNIT, F_RIM, 0, 80000, U, 0.01, 0},
    {SH_FRUSTUM, P_UNIT, F_INSIDE, 0, 30000, 0.01, 1e-05, 0},
    {SH_FRUSTUM, P_UNIT, F_SURFACE, 0, 15000, 0.1, 0.001, 0},
    {SH_FRUSTUM, P_UNIT, F_SURFACE, 1, 15000, 0.1, 0.001, 0},
    {SH_FRUSTUM, P_FAR, F_FAR, 0, 30000, U, 0.1, 0},
    {SH_FRUSTUM, P_FAR, F_RANDOM, 0, 30000, U, U, 0},
    {SH_FRUSTUM, P_SMALL, F_RANDOM, 0, 30000, 0.01, 0.0001, 0},
    {SH_FRUSTUM, P_LARGE, F_RANDOM, 0, 30000, 0.01, 0.0001, 0},
    {SH_CONE, P_UNIT, F_RANDOM, 0, 60000, 0.01, 0.0001, 0},
    {SH_CONE, P_UNIT, F_AXIS, 0, 30000, 0.0001, U, 0},
    {SH_CONE, P_UNIT, F_TILT7, 0, 20000, 0.0001, U, 0},
    {SH_CONE, P_UNIT, F_TILT, 0, 20000, 0.0001, U, 0},
    {SH_CONE, P_UNIT, F_PERP, 0, 20000, 0.001, 0.001, 0},
    {SH_CONE, P_UNIT, F_TANGENT, 0, 40000, U, U, 512},
    {SH_CONE, P_UNIT, F_RIM, 0, 60000, U, U, 256},
    {SH_CONE, P_UNIT, F_INSIDE, 0, 20000, 0.01, 0.0001, 0},
    {SH_CONE, P_UNIT, F_SURFACE, 0, 10000, U, 0.01, 0},
    {SH_CONE, P_UNIT, F_SURFACE, 1, 10000, U, 0.001, 0},
    {SH_NEARCYL, P_UNIT, F_RANDOM, 0, 60000, 0.01, 0.0001, 0},
    {SH_NEARCYL, P_UNIT, F_AXIS, 0, 20000, 1e-05, 1e-07, 0},
    {SH_NEARCYL, P_UNIT, F_TILT7, 0, 20000, 1e-05, 1e-07, 0},
    {SH_NEARCYL, P_UNIT, F_TILT, 0, 20000, 1e-05, 1e-07, 0},
    {SH_NEARCYL, P_UNIT, F_PERP, 0, 20000, 0.001, 0.0001, 0},
    {SH_NEARCYL, P_UNIT, F_TANGENT, 0, 40000, U, 0.01, 0},
    {SH_NEARCYL, P_UNIT, F_RIM, 0, 40000, U, 0.001, 0},
    {SH_NEARCYL, P_UNIT, F_INSIDE, 0, 20000, 0.01, 1e-05, 0},
    {SH_NEARCYL, P_UNIT, F_SURFACE, 0, 10000, 0.1, 0.001, 0},
    {SH_NEARCYL, P_UNIT, F_SURFACE, 1, 10000, 0.1, 0.001, 0},
};
#undef U
#define N_CASES (sizeof cases / sizeof *cases)

/* Re-intersection only (kernel, no reference): rays aimed at random points inside the solid, and
 * from inside; every hit spawns the probe's second ray to the outside. */
static void reint_batch(SnCl *cl, const Prim *p, size_t n, size_t *tested, size_t *hits)
{
    double *rays = malloc(n * SN_PROBE_IN * sizeof *rays), *out = malloc(n * SN_PROBE_OUT * sizeof *out);
    REQUIRE(rays && out, "out of memory");
    for (size_t i = 0; i < n; ++i) {
        V o, d;
        if (p->type == SN_SCENE_PLANE) {
            o = add(p->c, rnd_ball(10 * p->size));
            d = rnd_unit();
        } else if (rnd() < 0.7) {
            V x = inside_point(p, 0);
            d = rnd_unit();
            o = sub(x, mul(d, 4 * p->bound));
        } else {
            o = inside_point(p, 0);
            d = rnd_unit();
        }
        put_ray(rays + i * SN_PROBE_IN, vf32(o), vf32(d), vf32(rnd_unit()));
    }
    probe(cl, p, rays, n, out);
    int shown = 0;
    for (size_t i = 0; i < n; ++i) {
        const double *k = out + i * SN_PROBE_OUT;
        if (!k_hit(k)) continue;
        ++*tested;
        if (k[SN_PROBE_T2] > 0) {
            ++*hits;
            const double *r = rays + i * SN_PROBE_IN;
            if (shown++ < 4)
                fprintf(stderr, "  re-intersection: %s: o = (%a, %a, %a) d = (%a, %a, %a) w = (%a, %a, %a): t %.9g, "
                        "again at %.9g\n", p->name, r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], k[SN_PROBE_T], k[SN_PROBE_T2]);
        }
    }
    free(rays);
    free(out);
}

static void family_label(const CaseDef *cd, char *buf, size_t n)
{
    if (cd->fam == F_GRAZE)
        snprintf(buf, n, "graze %.0e", cd->param);
    else if (cd->fam == F_SURFACE)
        snprintf(buf, n, cd->param < 1 ? "on surface" : "surface+%gulp", cd->param);
    else
        snprintf(buf, n, "%s", family_names[cd->fam]);
}

int main(int argc, char **argv)
{
    const char *only = argc > 1 ? argv[1] : NULL; /* debugging: run one shape's rows, e.g. "cone" */
    SnCl *cl = th_cl();
    double start = now();
    static Stats stats[N_CASES];
    static char fams[N_CASES][32];
    int ran[N_CASES] = {0};
    size_t rays_of[SN_SCENE_OBJ_TYPES] = {0}, reint_t[SN_SCENE_OBJ_TYPES] = {0}, reint_n[SN_SCENE_OBJ_TYPES] = {0};
    printf("Float kernel vs double reference on float-rounded rays and primitives, one primitive per scene.\n"
           "Hit/miss and topology. hits: the reference's; miss/extra: the kernel misses a reference hit / hits a\n"
           "reference miss; edge: their largest reference edge distance / size, e-ulps: the same in eps *\n"
           "magnitude (the coordinates' magnitude, max(|o|, |centre| + bound)); flips: both hit, the kernel's\n"
           "normal on another part (cap, trunk, apex), rim: their largest reference rim distance / size;\n"
           "inner: rays from inside tested for the exit of entering rays (spawn origin, chord midpoints), leak:\n"
           "those missing it; self: origins on the surface the kernel sees just outside (an entry within %g\n"
           "ulps); must: axis rays disagreeing, far side not found from inside; bad: rays beyond the bounds;\n"
           "reint: spawned rays hitting the primitive again.\n\n",
           SELF_ULPS);
    printf("%-8s %-8s %-13s %7s %7s %5s %5s %8s %6s %5s %8s %3s %6s %4s %4s %4s %3s %5s %5s\n", "shape", "place",
           "family", "rays", "hits", "miss", "extra", "edge", "e-ulps", "flips", "rim", "NaN", "inner", "leak", "self",
           "must", "bad", "reint", "sec");
    for (size_t ci = 0; ci < N_CASES; ++ci) {
        const CaseDef *cd = &cases[ci];
        Prim p = place(cd->shape, cd->placement);
        if (only && strcmp(only, p.name)) continue;
        family_label(cd, fams[ci], sizeof fams[ci]);
        int axis_row = cd->fam == F_AXIS || cd->fam == F_TILT7 || cd->fam == F_TILT || cd->fam == F_RADIAL;
        Case c = {p.name, placement_names[cd->placement], fams[ci], cd->fam, axis_row, cd->param, cd->n,
                  cd->t_bound, cd->n_bound, cd->back > 0 ? cd->back : BACK_ULPS};
        Stats *s = &stats[ci];
        run_case(cl, &p, &c, s);
        ran[ci] = 1;
        printf("%-8s %-8s %-13s %7zu %7zu %5zu %5zu %8.2g %6.3g %5zu %8.2g %3zu %6zu %4zu %4zu %4zu %3zu %5zu %5.2f\n",
               p.name, c.placement, c.family, s->n, s->ref_hits, s->dis_kmiss, s->dis_khit, s->dis_edge, s->dis_ulps,
               s->flips, s->flip_rim, s->nan, s->inner, s->leaks, s->self, s->must_fail, s->bad, s->reint, s->seconds);
        fflush(stdout);
        rays_of[p.type] += s->n;
        reint_t[p.type] += s->reint_tested;
        reint_n[p.type] += s->reint;
        const char *row = p.name, *pl = c.placement, *fm = c.family;
        CHECK(s->nan == 0, "%s %s %s: %zu rays with non-finite output", row, pl, fm, s->nan);
        CHECK(s->leaks == 0, "%s %s %s: %zu leaks", row, pl, fm, s->leaks);
        CHECK(s->must_fail == 0, "%s %s %s: %zu axis rays or rays from inside failed", row, pl, fm, s->must_fail);
        CHECK(s->bad == 0, "%s %s %s: %zu rays beyond the bounds", row, pl, fm, s->bad);
        CHECK(s->reint == 0, "%s %s %s: %zu re-intersections", row, pl, fm, s->reint);
        CHECK(s->tmax <= c.t_bound, "%s %s %s: relative t error %.3g (bound %.3g)", row, pl, fm, s->tmax, c.t_bound);
        CHECK(s->nmax <= c.n_bound, "%s %s %s: normal angle error %.3g (bound %.3g)", row, pl, fm, s->nmax, c.n_bound);
        CHECK(s->cap_tulps <= AXIS_T_ULPS, "%s %s %s: caps hit along the axis at %.3g ulps from t_ref (bound %g)", row,
              pl, fm, s->cap_tulps, AXIS_T_ULPS);
    }
    printf("\nOrigins on the surface (the float point nearest the reference surface at or inside it), rays\n"
           "inwards: the far side found from all of them 1 ulp inside; exactly on it, the kernel sees some just\n"
           "outside (its packed float primitive is off the reference's by up to half an ulp) and reports an\n"
           "entry at the origin:\n");
    for (size_t ci = 0; ci < N_CASES; ++ci)
        if (ran[ci] && cases[ci].fam == F_SURFACE && cases[ci].param < 1)
            printf("  %-8s %zu of %zu seen outside, the entry at most %.2g ulps of the magnitude from the origin\n",
                   shapes[cases[ci].shape].name, stats[ci].self, stats[ci].n, stats[ci].self_ulps);
    printf("\nRays along and near the axis hitting a cap: |t - t_ref| at most, in ulps of the magnitude:\n");
    for (size_t ci = 0; ci < N_CASES; ++ci)
        if (ran[ci] && (cases[ci].fam == F_AXIS || cases[ci].fam == F_TILT7 || cases[ci].fam == F_TILT))
            printf("  %-8s %-13s %.3g\n", shapes[cases[ci].shape].name, fams[ci], stats[ci].cap_tulps);
    printf("\nAccuracy over rays both hit (first rays and inner rays). t: |t - t_ref| / t_ref; t-ulps: the\n"
           "largest |t - t_ref| / (eps * magnitude); n: angle between the normals (rad), flips left out;\n"
           "back: backward error in ulps, the smallest move of the ray (origin by K eps * magnitude, direction\n"
           "by K eps) whose reference answers span the kernel's t and normal (0: within an ulp).\n\n");
    printf("%-8s %-8s %-13s %7s %8s %8s %8s %8s %8s %8s %8s %6s %6s %6s\n", "shape", "place", "family", "both",
           "t p50", "t p99", "t max", "t-ulps", "n p50", "n p99", "n max", "bk p50", "bk p99", "bk max");
    for (size_t ci = 0; ci < N_CASES; ++ci) {
        if (!ran[ci]) continue;
        const Stats *s = &stats[ci];
        printf("%-8s %-8s %-13s %7zu %8.2g %8.2g %8.2g %8.3g %8.2g %8.2g %8.2g %6g %6g %6g\n",
               shapes[cases[ci].shape].name, placement_names[cases[ci].placement], fams[ci], s->both, s->t50, s->t99,
               s->tmax, s->tulps, s->n50, s->n99, s->nmax, s->b50, s->b99, s->bmax);
    }
    if (!only) {
        printf("\nRe-intersection from hit points (the rows above, plus batches aimed into the solid at scales 1, "
               "1e-3, 1e4 and 1e4 sizes from the origin):\n");
        static const int batch_shapes[] = {SH_SPHERE, SH_PLANE, SH_CYLINDER, SH_FRUSTUM, SH_CONE};
        for (size_t b = 0; b < sizeof batch_shapes / sizeof *batch_shapes; ++b)
            for (int pl = 0; pl < P_COUNT; ++pl) {
                Prim p = place(batch_shapes[b], pl);
                size_t n = batch_shapes[b] == SH_FRUSTUM ? 150000 : batch_shapes[b] == SH_CONE ? 100000 : 250000;
                reint_batch(cl, &p, n, &reint_t[p.type], &reint_n[p.type]);
            }
        for (int t = 0; t < SN_SCENE_OBJ_TYPES; ++t) {
            printf("  %-9s %8zu rays compared, %8zu hit points, %zu re-intersections\n", sn_scene_object_names[t],
                   rays_of[t], reint_t[t], reint_n[t]);
            CHECK(rays_of[t] >= 1000000, "%s: only %zu rays compared", sn_scene_object_names[t], rays_of[t]);
            CHECK(reint_t[t] >= 1000000, "%s: only %zu hit points for re-intersection", sn_scene_object_names[t],
                  reint_t[t]);
            CHECK(reint_n[t] == 0, "%s: %zu re-intersections", sn_scene_object_names[t], reint_n[t]);
        }
    }
    printf("\nbounds: hit/miss disagreements within %g eps * magnitude of an edge (none on axis rays or from\n"
           "inside); backward error of t and normal within %g ulps (rows marked in the source: more); normals\n"
           "on another part only where a move of that size changes part or reaches a rim; caps hit along the\n"
           "axis within %g eps * magnitude; per row, raw t and n maxima below bounds in the source; no NaN, no leak, no\n"
           "re-intersection. wall time %.1f s\n",
           EDGE_ULPS, BACK_ULPS, AXIS_T_ULPS, now() - start);
    return th_exit_status();
}
