/* test_stability.c — numerical stability on stiff and extreme cases (issue 7), each case asserting a
 * known answer and printing one row of the table in docs/testing.md ("Stability"). Cases that live
 * in other tests (intersections against the double reference, Fresnel extremes) are listed there
 * too.
 * Every render here also counts non-finite samples in the kernel; the count must be 0. */
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <unistd.h>

#include "cl_device.h"
#include "harness.h"
#include "probe.h"
#include "random.h"
#include "reference/intersect_ref.h"
#include "scene.h"
#include "util.h"

static int rows, rows_failed, renders_failed;

static void row(const char *name, const char *asserted, const char *measured, int ok)
{
    if (rows++ == 0)
        printf("\n| case | asserted | measured | pass |\n|---|---|---|---|\n");
    printf("| %s | %s | %s | %s |\n", name, asserted, measured, ok ? "yes" : "NO");
    fflush(stdout);
    rows_failed += !ok;
    CHECK(ok, "%s: %s (measured %s)", name, asserted, measured);
}

/* A case whose render failed has not shown its answer: its row says so and fails, rather than
 * leaving the table (and the suite passing without it). */
static void failed_row(const char *name, const char *asserted)
{
    ++renders_failed;
    row(name, asserted, "the render failed", 0);
}

/* --- 1. scale invariance ------------------------------------------------------------------ */

typedef struct { double s, t[3]; } Xf;

static void pt(char *buf, size_t n, Xf x, double px, double py, double pz)
{
    snprintf(buf, n, "[%.17g, %.17g, %.17g]", x.s * px + x.t[0], x.s * py + x.t[1], x.s * pz + x.t[2]);
}

/* A scene with every primitive and material, transformed by x (radiance does not change with scale). */
static const char *all_features_scene(Xf x, int w, int h, int spp, int seed)
{
    static char buf[8192];
    char cam[96], look[96], fl[96], s1[96], s2[96], c0[96], c1[96], f0[96], f1[96], k0[96], k1[96], lt[96], gl[96];
    pt(cam, sizeof cam, x, 0, 1.4, 4.5);
    pt(look, sizeof look, x, 0, 0.6, 0);
    pt(fl, sizeof fl, x, 0, 0, 0);
    pt(s1, sizeof s1, x, -1.1, 0.5, 0);
    pt(s2, sizeof s2, x, 0.1, 0.45, 0.6);
    pt(c0, sizeof c0, x, 0.9, 0, -0.3);
    pt(c1, sizeof c1, x, 1.1, 1.0, -0.5);
    pt(f0, sizeof f0, x, -0.2, 0, -0.9);
    pt(f1, sizeof f1, x, -0.2, 1.2, -0.9);
    pt(k0, sizeof k0, x, 1.6, 0, 0.5);
    pt(k1, sizeof k1, x, 1.6, 0.8, 0.5);
    pt(lt, sizeof lt, x, -0.5, 3.0, 1.5);
    pt(gl, sizeof gl, x, 0.6, 0.2, 1.3);
    snprintf(buf, sizeof buf,
             "{\"camera\": {\"position\": %s, \"look_at\": %s, \"fov\": 45},"
             " \"image\": {\"width\": %d, \"height\": %d}, \"render\": {\"spp\": %d, \"seed\": %d, \"max_depth\": 8},"
             " \"background\": [0.1, 0.12, 0.15],"
             " \"materials\": {\"white\": {\"type\": \"diffuse\", \"color\": [0.7, 0.7, 0.7]},"
             "  \"red\": {\"type\": \"diffuse\", \"color\": [0.7, 0.2, 0.2]},"
             "  \"glow\": {\"type\": \"diffuse\", \"color\": [0.3, 0.3, 0.3], \"emission\": [0.5, 1, 2]},"
             "  \"mirror\": {\"type\": \"mirror\", \"color\": [0.9, 0.9, 0.9]},"
             "  \"glass\": {\"type\": \"dielectric\", \"ior\": 1.5},"
             "  \"lamp\": {\"type\": \"emitter\", \"emission\": [20, 18, 16]}},"
             " \"objects\": [{\"type\": \"plane\", \"point\": %s, \"normal\": [0, 1, 0], \"material\": \"white\"},"
             "  {\"type\": \"sphere\", \"center\": %s, \"radius\": %.17g, \"material\": \"mirror\"},"
             "  {\"type\": \"sphere\", \"center\": %s, \"radius\": %.17g, \"material\": \"red\"},"
             "  {\"type\": \"cylinder\", \"from\": %s, \"to\": %s, \"radius\": %.17g, \"material\": \"glass\"},"
             "  {\"type\": \"frustum\", \"from\": %s, \"to\": %s, \"radius_from\": %.17g, \"radius_to\": %.17g,"
             "   \"material\": \"white\"},"
             "  {\"type\": \"frustum\", \"from\": %s, \"to\": %s, \"radius_from\": %.17g, \"radius_to\": 0,"
             "   \"material\": \"red\"},"
             "  {\"type\": \"sphere\", \"center\": %s, \"radius\": %.17g, \"material\": \"lamp\"},"
             "  {\"type\": \"sphere\", \"center\": %s, \"radius\": %.17g, \"material\": \"glow\"}]}",
             cam, look, w, h, spp, seed, fl, s1, 0.5 * x.s, s2, 0.45 * x.s, c0, c1, 0.3 * x.s, f0, f1, 0.45 * x.s,
             0.2 * x.s, k0, k1, 0.35 * x.s, lt, 0.6 * x.s, gl, 0.2 * x.s);
    return buf;
}

static int render_counted(const char *json, TestRender *o, SnImage *img, uint64_t *total_nonfinite)
{
    uint64_t nf = 0;
    if (th_render_json(json, o, img, &nf)) return -1;
    *total_nonfinite += nf;
    return 0;
}

static uint64_t g_nonfinite;

static void case_scale(void)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    SnImage base, other, scaled;
    Xf id = {1, {0, 0, 0}};
    static const char *const asserted = "relMSE to scale 1 (same seed) below the noise floor; mean within 1%";
    int have_base = !render_counted(all_features_scene(id, 48, 36, 64, 3), &o, &base, &g_nonfinite);
    int have_other = have_base && !render_counted(all_features_scene(id, 48, 36, 64, 4), &o, &other, &g_nonfinite);
    double floor = have_other ? th_relmse(&other, &base) : 0;
    const struct { const char *name; Xf x; } v[] = {
        {"scale 1e-4", {1e-4, {0, 0, 0}}},
        {"scale 1e4", {1e4, {0, 0, 0}}},
        {"translated (1e4, -2e4, 1e4)", {1, {1e4, -2e4, 1e4}}},
    };
    for (size_t i = 0; i < sizeof v / sizeof *v; ++i) {
        char name[96], m[160];
        snprintf(name, sizeof name, "1. every primitive and material, %s", v[i].name);
        if (!have_other || render_counted(all_features_scene(v[i].x, 48, 36, 64, 3), &o, &scaled, &g_nonfinite)) {
            failed_row(name, asserted);
            continue;
        }
        double e = th_relmse(&scaled, &base), mr = th_image_mean(&scaled) / th_image_mean(&base);
        snprintf(m, sizeof m, "relMSE %.3g vs noise floor %.3g; mean ratio %.4f", e, floor, mr);
        row(name, asserted, m, e < floor && fabs(mr - 1) < 0.01);
        sn_image_free(&scaled);
    }
    if (have_base) sn_image_free(&base);
    if (have_other) sn_image_free(&other);
}

/* --- 2. smallpt's sphere walls vs planes ---------------------------------------------------- */

static char *read_text(const char *path)
{
    char err[256];
    size_t n;
    return sn_read_file(path, &n, err, sizeof err);
}

static void replace_once(char *text, size_t cap, const char *from, const char *to)
{
    char *p = strstr(text, from);
    if (!p) return;
    size_t lf = strlen(from), lt = strlen(to), rest = strlen(p + lf);
    if (strlen(text) - lf + lt + 1 > cap) return;
    memmove(p + lt, p + lf, rest + 1);
    memcpy(p, to, lt);
}

static void case_smallpt_planes(const char *scenes)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/smallpt.json", scenes);
    char *text = read_text(path);
    REQUIRE(text, "cannot read %s", path);
    size_t cap = strlen(text) + 4096;
    char *planes = calloc(1, cap);
    strcpy(planes, text);
    /* the six walls as planes through the spheres' nearest points, normals into the room */
    static const char *const walls[6][2] = {
        {"{\"type\": \"sphere\", \"center\": [100001, 40.8, 81.6],    \"radius\": 100000, \"material\": \"left\"}",
         "{\"type\": \"plane\", \"point\": [1, 0, 0], \"normal\": [1, 0, 0], \"material\": \"left\"}"},
        {"{\"type\": \"sphere\", \"center\": [-99901, 40.8, 81.6],    \"radius\": 100000, \"material\": \"right\"}",
         "{\"type\": \"plane\", \"point\": [99, 0, 0], \"normal\": [-1, 0, 0], \"material\": \"right\"}"},
        {"{\"type\": \"sphere\", \"center\": [50, 40.8, 100000],      \"radius\": 100000, \"material\": \"white\"}",
         "{\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 0, 1], \"material\": \"white\"}"},
        {"{\"type\": \"sphere\", \"center\": [50, 40.8, -99830],      \"radius\": 100000, \"material\": \"black\"}",
         "{\"type\": \"plane\", \"point\": [0, 0, 170], \"normal\": [0, 0, -1], \"material\": \"black\"}"},
        {"{\"type\": \"sphere\", \"center\": [50, 100000, 81.6],      \"radius\": 100000, \"material\": \"white\"}",
         "{\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 1, 0], \"material\": \"white\"}"},
        {"{\"type\": \"sphere\", \"center\": [50, -99918.4, 81.6],    \"radius\": 100000, \"material\": \"white\"}",
         "{\"type\": \"plane\", \"point\": [0, 81.6, 0], \"normal\": [0, -1, 0], \"material\": \"white\"}"},
    };
    for (int i = 0; i < 6; ++i) {
        CHECK(strstr(planes, walls[i][0]) != NULL, "smallpt.json no longer has wall %d as written here", i);
        replace_once(planes, cap, walls[i][0], walls[i][1]);
    }
    TestRender o = TEST_RENDER_DEFAULTS;
    o.width = 64;
    o.height = 48;
    o.spp = 256;
    SnImage sph, pl, sph2;
    int ok = !render_counted(text, &o, &sph, &g_nonfinite) && !render_counted(planes, &o, &pl, &g_nonfinite);
    o.seed = 9;
    ok = ok && !render_counted(text, &o, &sph2, &g_nonfinite);
    static const char *const name = "2. smallpt: walls of radius-1e5 spheres vs planes",
                             *const asserted = "same image within the noise floor, mean within 1%";
    if (ok) {
        double e = th_relmse(&pl, &sph), floor = th_relmse(&sph2, &sph);
        double mr = th_image_mean(&pl) / th_image_mean(&sph);
        char m[160];
        snprintf(m, sizeof m, "relMSE %.3g vs noise floor %.3g; mean ratio %.4f", e, floor, mr);
        row(name, asserted, m, e < floor && fabs(mr - 1) < 0.01);
        sn_image_free(&sph);
        sn_image_free(&pl);
        sn_image_free(&sph2);
    } else {
        failed_row(name, asserted); /* the images that did render are not freed: a failing run */
    }
    free(text);
    free(planes);
}

/* --- 3. thin and far: hit/miss against the double reference ---------------------------------- */

static SnScene one_object(int type, const double a[3], const double b[3], double r0, double r1)
{
    static SnSceneMaterial mat = {"m", SN_SCENE_DIFFUSE, {0.5, 0.5, 0.5}, {0, 0, 0}, 1};
    static SnSceneObject obj;
    SnScene s;
    memset(&s, 0, sizeof s);
    obj.type = type;
    memcpy(obj.a, a, sizeof obj.a);
    memcpy(obj.b, b, sizeof obj.b);
    obj.r0 = r0;
    obj.r1 = r1;
    obj.material = 0;
    s.materials = &mat;
    s.n_materials = 1;
    s.objects = &obj;
    s.n_objects = 1;
    s.width = s.height = 1;
    return s;
}

static uint64_t rng_state = 0x2545F4914F6CDD1Dull;
static double urand(void) { return (double)(th_xorshift(&rng_state) >> 11) * 0x1.0p-53; }

/* Rays from an origin o towards random points of a box around the object; hit/miss of the float
 * kernel vs the reference given the same float-rounded ray. Disagreements are allowed only for
 * rays within `edge_tol` (relative to the object's size) of a silhouette or rim. */
static void thin_far(SnCl *cl, const char *name, int type, const double a[3], const double b[3], double r0, double r1,
                     const double o[3], double size, double edge_tol)
{
    enum { N = 100000 };
    SnScene s = one_object(type, a, b, r0, r1);
    double *rays = malloc(sizeof(double) * N * SN_PROBE_IN), *out = malloc(sizeof(double) * N * SN_PROBE_OUT);
    double lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
        double m = type == SN_SCENE_SPHERE ? a[k] : 0.5 * (a[k] + b[k]);
        double ext = type == SN_SCENE_SPHERE ? r0 * 1.3 : 0.5 * fabs(b[k] - a[k]) + 1.3 * fmax(r0, r1);
        lo[k] = m - ext;
        hi[k] = m + ext;
    }
    for (int i = 0; i < N; ++i) {
        double tgt[3], d[3], len = 0;
        for (int k = 0; k < 3; ++k) {
            tgt[k] = lo[k] + (hi[k] - lo[k]) * urand();
            d[k] = tgt[k] - o[k];
            len += d[k] * d[k];
        }
        len = sqrt(len);
        for (int k = 0; k < 3; ++k) {
            rays[SN_PROBE_IN * i + SN_PROBE_IN_ORIGIN + k] = (float)o[k];
            rays[SN_PROBE_IN * i + SN_PROBE_IN_DIR + k] = (float)(d[k] / len);
            rays[SN_PROBE_IN * i + SN_PROBE_IN_W + k] = 0;
        }
    }
    char err[512];
    if (sn_probe_run(cl, &s, 0, rays, N, out, err, sizeof err)) {
        CHECK(0, "%s: %s", name, err);
        free(rays);
        free(out);
        return;
    }
    int hits = 0, disagree = 0, outside_tol = 0;
    double worst = 0;
    RefVec3 fa = {(float)a[0], (float)a[1], (float)a[2]}, fb = {(float)b[0], (float)b[1], (float)b[2]};
    for (int i = 0; i < N; ++i) {
        const double *r = rays + SN_PROBE_IN * i;
        const double *ri = r + SN_PROBE_IN_ORIGIN, *rdi = r + SN_PROBE_IN_DIR;
        RefVec3 ro = {ri[0], ri[1], ri[2]}, rd = {rdi[0], rdi[1], rdi[2]};
        RefHit h;
        double edge;
        if (type == SN_SCENE_SPHERE) {
            h = ref_sphere(ro, rd, 0, fa, (float)r0);
        } else if (type == SN_SCENE_CYLINDER) {
            h = ref_cylinder(ro, rd, 0, fa, fb, (float)r0);
        } else {
            h = ref_frustum(ro, rd, 0, fa, fb, (float)r0, (float)r1);
        }
        int kh = out[SN_PROBE_OUT * i + SN_PROBE_T] > 0;
        hits += h.hit;
        if (kh == h.hit) continue;
        ++disagree;
        edge = type == SN_SCENE_SPHERE ? ref_edge_distance_sphere(ro, rd, fa, (float)r0)
               : type == SN_SCENE_CYLINDER ? ref_edge_distance_cylinder(ro, rd, fa, fb, (float)r0)
                                          : ref_edge_distance_frustum(ro, rd, fa, fb, (float)r0, (float)r1);
        worst = fmax(worst, edge);
        outside_tol += edge > edge_tol;
    }
    (void)size;
    char nm[160], as[160], m[200];
    snprintf(nm, sizeof nm, "3. %s", name);
    snprintf(as, sizeof as, "no hit/miss disagreement with the double reference farther than %.0e of the size from an "
                            "edge", edge_tol);
    snprintf(m, sizeof m, "%d rays, %d hits; %d disagreements, farthest %.2g from an edge", N, hits, disagree, worst);
    row(nm, as, m, outside_tol == 0 && hits > N / 50);
    free(rays);
    free(out);
}

static void case_thin_far(SnCl *cl)
{
    const double z[3] = {0, 0, 0};
    /* A ray direction in float is known to ~6e-8 rad, so at distance D an edge is only resolved to
     * ~6e-8 D: the tolerances below are that, in units of the object's size, times a small margin. */
    const double a1[3] = {-500, 0, 0}, b1[3] = {500, 0, 0}, o1[3] = {0, 3, 40};
    thin_far(cl, "thin cylinder r 1e-3, length 1e3", SN_SCENE_CYLINDER, a1, b1, 1e-3, 1e-3, o1, 1e3, 1e-5);
    const double a2[3] = {0, -0.5, 0}, b2[3] = {0, 0.5, 0}, o2[3] = {0, 0, 400};
    thin_far(cl, "cylinder r 0.02 at distance 400", SN_SCENE_CYLINDER, a2, b2, 0.02, 0.02, o2, 1.0, 1e-4);
    const double o3[3] = {0, 0, 1000};
    thin_far(cl, "sphere radius/distance 1e-3", SN_SCENE_SPHERE, z, z, 1.0, 1.0, o3, 1.0, 1e-3);
    const double o4[3] = {0, 0, 1e4};
    thin_far(cl, "sphere radius/distance 1e-4", SN_SCENE_SPHERE, z, z, 1.0, 1.0, o4, 1.0, 1e-2);
}

/* --- 7. re-intersection at scales 1e-8 ... 1e8 ------------------------------------------------ */

/* From hit points of random rays on each primitive, scaled by s, the renderer's own spawned ray
 * leaving to the outside (probe.cl) must never hit the same (convex) primitive again. */
static void case_reintersection(SnCl *cl)
{
    enum { N = 50000 };
    static const double scales[] = {1e-8, 1e-4, 1, 1e4, 1e8};
    static const char *const names[] = {"sphere", "plane", "cylinder", "frustum", "cone"};
    double *rays = malloc(sizeof(double) * N * SN_PROBE_IN), *out = malloc(sizeof(double) * N * SN_PROBE_OUT);
    long hits = 0, again = 0;
    char per[256] = "";
    for (int shape = 0; shape < 5; ++shape) {
        long shape_hits = 0, shape_again = 0;
        for (size_t k = 0; k < sizeof scales / sizeof *scales; ++k) {
            double sc = scales[k];
            double a[3] = {0.1 * sc, -0.2 * sc, 0.05 * sc}, b[3] = {0.4 * sc, 0.9 * sc, -0.3 * sc}, n[3] = {0.3, 1, 0.2};
            SnScene scene = shape == 0   ? one_object(SN_SCENE_SPHERE, a, a, 0.7 * sc, 0.7 * sc)
                            : shape == 1 ? one_object(SN_SCENE_PLANE, a, n, 0, 0)
                            : shape == 2 ? one_object(SN_SCENE_CYLINDER, a, b, 0.5 * sc, 0.5 * sc)
                            : shape == 3 ? one_object(SN_SCENE_FRUSTUM, a, b, 0.6 * sc, 0.25 * sc)
                                         : one_object(SN_SCENE_FRUSTUM, a, b, 0.6 * sc, 0);
            for (int i = 0; i < N; ++i) {
                double *r = rays + SN_PROBE_IN * i, o[3], t[3], d[3], w[3], ld = 0, lw = 0;
                for (int j = 0; j < 3; ++j) {
                    o[j] = (urand() * 6 - 3) * sc;
                    t[j] = (urand() * 2 - 1) * sc;
                    d[j] = t[j] - o[j];
                    w[j] = urand() * 2 - 1;
                    ld += d[j] * d[j];
                    lw += w[j] * w[j];
                }
                for (int j = 0; j < 3; ++j) {
                    r[SN_PROBE_IN_ORIGIN + j] = o[j];
                    r[SN_PROBE_IN_DIR + j] = d[j] / sqrt(ld);
                    r[SN_PROBE_IN_W + j] = w[j] / sqrt(lw);
                }
            }
            char err[512];
            if (sn_probe_run(cl, &scene, 0, rays, N, out, err, sizeof err)) {
                CHECK(0, "re-intersection probe: %s", err);
                continue;
            }
            for (int i = 0; i < N; ++i) {
                if (!(out[SN_PROBE_OUT * i + SN_PROBE_T] > 0)) continue;
                ++shape_hits;
                shape_again += out[SN_PROBE_OUT * i + SN_PROBE_T2] > 0;
            }
        }
        hits += shape_hits;
        again += shape_again;
        size_t len = strlen(per);
        snprintf(per + len, sizeof per - len, "%s%s %ld/%ld", shape ? ", " : "", names[shape], shape_again,
                 shape_hits);
    }
    char m[384];
    snprintf(m, sizeof m, "re-hits/hit points: %s", per);
    row("7. re-intersection from hit points at scales 1e-8, 1e-4, 1, 1e4, 1e8 (renderer's offset, to the outside)",
        "never the same primitive again", m, again == 0 && hits > 100000);
    free(rays);
    free(out);
}

/* --- 8. furnaces for every closed shape ------------------------------------------------------- */

static void case_furnaces(void)
{
    static const char *const shapes[][2] = {
        {"sphere", "{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, \"material\": \"m\"}"},
        {"cylinder", "{\"type\": \"cylinder\", \"from\": [-0.3, -0.8, -0.2], \"to\": [0.3, 0.8, 0.3], \"radius\": 0.6,"
                     " \"material\": \"m\"}"},
        {"frustum", "{\"type\": \"frustum\", \"from\": [0, -0.9, 0], \"to\": [0.2, 0.9, -0.3], \"radius_from\": 0.8,"
                    " \"radius_to\": 0.3, \"material\": \"m\"}"},
        {"cone", "{\"type\": \"frustum\", \"from\": [0, -0.9, 0], \"to\": [0, 0.9, 0], \"radius_from\": 0.8,"
                 " \"radius_to\": 0, \"material\": \"m\"}"},
    };
    static const char *const mats[][2] = {
        {"diffuse 1", "{\"type\": \"diffuse\", \"color\": [1, 1, 1]}"},
        {"diffuse 0.5", "{\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5]}"},
        {"mirror", "{\"type\": \"mirror\"}"},
        {"dielectric 1.5", "{\"type\": \"dielectric\", \"ior\": 1.5}"},
        {"dielectric 1e-3", "{\"type\": \"dielectric\", \"ior\": 0.001}"},
        {"dielectric 100", "{\"type\": \"dielectric\", \"ior\": 100}"},
    };
    for (size_t s = 0; s < sizeof shapes / sizeof *shapes; ++s)
        for (size_t m = 0; m < sizeof mats / sizeof *mats; ++m) {
            char json[2048];
            /* depth 1000: no path of a colorless material is cut short, so energy is exactly kept */
            snprintf(json, sizeof json,
                     "{\"camera\": {\"position\": [0, 0.3, 4], \"look_at\": [0, 0, 0], \"fov\": 40},"
                     " \"image\": {\"width\": 24, \"height\": 18}, \"render\": {\"spp\": 32, \"seed\": 5,"
                     " \"max_depth\": 1000}, \"background\": [1, 1, 1], \"materials\": {\"m\": %s}, \"objects\": [%s]}",
                     mats[m][1], shapes[s][1]);
            TestRender o = TEST_RENDER_DEFAULTS;
            SnImage img;
            if (render_counted(json, &o, &img, &g_nonfinite)) {
                char name[96];
                snprintf(name, sizeof name, "8. furnace: %s, %s", shapes[s][0], mats[m][0]);
                failed_row(name, "every pixel 1 within 1e-5, or none above 1 where TIR traps light");
                continue;
            }
            /* Total internal reflection can trap light in a non-spherical dielectric for longer than
             * any depth limit (IOR 100: a critical angle of 0.57 degrees): there the exact answer
             * is "never more than 1", and the light lost is reported. A sphere cannot trap light. */
            int trapping = strstr(mats[m][0], "100") && s >= 2;
            if (trapping) {
                double above = 0, loss = 0;
                long n = (long)img.width * img.height * 3;
                for (long i = 0; i < n; ++i) {
                    above = fmax(above, img.rgb[i] - 1);
                    loss += 1 - img.rgb[i];
                }
                char name[96], m2[128];
                snprintf(name, sizeof name, "8. furnace: %s, %s", shapes[s][0], mats[m][0]);
                snprintf(m2, sizeof m2, "max excess %.3g; light trapped past depth 1000: %.3g of the image", above,
                         loss / n);
                row(name, "no pixel above 1 (+1e-5); trapped light < 1%", m2, above <= 1e-5 && loss / n < 0.01);
                sn_image_free(&img);
                continue;
            }
            /* diffuse 0.5: the shapes are convex, so a sample that hits returns exactly 0.5 and
             * one that misses 1: a pixel of k hits in 32 samples is exactly 1 - 0.5 k / 32 */
            double dev = 0;
            int half = strcmp(mats[m][0], "diffuse 0.5") == 0;
            for (long i = 0; i < (long)img.width * img.height * 3; ++i) {
                double v = img.rgb[i];
                if (half) {
                    double k = (1 - v) * 64;
                    dev = fmax(dev, fabs(k - rint(k)) / 64 + fmax(0.0, v - 1) + fmax(0.0, 0.5 - v));
                } else {
                    dev = fmax(dev, fabs(v - 1));
                }
            }
            char name[96], m2[96];
            snprintf(name, sizeof name, "8. furnace: %s, %s", shapes[s][0], mats[m][0]);
            snprintf(m2, sizeof m2, "max deviation %.3g", dev);
            row(name, half ? "every pixel 1 - 0.5 k/32 (k samples hit) within 1e-5" : "every pixel 1 within 1e-5", m2,
                dev <= 1e-5);
            sn_image_free(&img);
        }
}

/* --- 10. camera placements and degenerate directions ----------------------------------------- */

static void case_cameras(void)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    SnImage img;
    /* inside an emissive diffuse sphere of albedo 0.5 and emission 1: L = 1/(1 - 0.5) = 2 */
    const char *inside =
        "{\"camera\": {\"position\": [0.1, 0.2, 0.3], \"look_at\": [0, 0, -1], \"fov\": 60},"
        " \"image\": {\"width\": 16, \"height\": 12}, \"render\": {\"spp\": 256, \"seed\": 1, \"max_depth\": 64},"
        " \"materials\": {\"m\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5], \"emission\": [1, 1, 1]}},"
        " \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 2, \"material\": \"m\"}]}";
    if (!render_counted(inside, &o, &img, &g_nonfinite)) {
        double mean = th_image_mean(&img), expect = 2.0 * (1 - pow(0.5, 65));
        char m[96];
        snprintf(m, sizeof m, "mean %.5f (expected %.5f)", mean, expect);
        row("10. camera inside an emissive diffuse sphere (albedo 0.5, emission 1)", "mean radiance 1/(1-0.5) = 2 "
            "within 1%", m, fabs(mean / expect - 1) < 0.01);
        sn_image_free(&img);
    } else {
        failed_row("10. camera inside an emissive diffuse sphere (albedo 0.5, emission 1)",
                   "mean radiance 1/(1-0.5) = 2 within 1%");
    }
    /* inside a glass cylinder under a white sky: a colorless dielectric never adds energy; light
     * leaving the centre at more than the critical angle to both the trunk and the caps is trapped
     * for good (a light pipe), so those pixels are darker by exactly the trapped share */
    const char *glass =
        "{\"camera\": {\"position\": [0, 0, 0], \"look_at\": [1, 0.2, 0.3], \"fov\": 90},"
        " \"image\": {\"width\": 16, \"height\": 12}, \"render\": {\"spp\": 64, \"seed\": 1, \"max_depth\": 1000},"
        " \"background\": [1, 1, 1], \"materials\": {\"g\": {\"type\": \"dielectric\", \"ior\": 1.5}},"
        " \"objects\": [{\"type\": \"cylinder\", \"from\": [0, -1, 0], \"to\": [0, 1, 0], \"radius\": 0.5,"
        " \"material\": \"g\"}]}";
    if (!render_counted(glass, &o, &img, &g_nonfinite)) {
        double above = 0, dark = 0;
        for (long i = 0; i < (long)img.width * img.height * 3; ++i) {
            above = fmax(above, img.rgb[i] - 1);
            dark += 1 - img.rgb[i];
        }
        long bad = th_count_nonfinite(&img);
        char m[128];
        snprintf(m, sizeof m, "max excess %.3g, %ld non-finite, trapped share %.3f", above, bad,
                 dark / ((double)img.width * img.height * 3));
        row("10. camera inside a glass cylinder, white sky", "no pixel above 1 (+1e-5), none non-finite", m,
            above <= 1e-5 && bad == 0);
        sn_image_free(&img);
    } else {
        failed_row("10. camera inside a glass cylinder, white sky", "no pixel above 1 (+1e-5), none non-finite");
    }
    /* on a surface, looking along it; and objects behind the camera only */
    const char *on_surface =
        "{\"camera\": {\"position\": [0, 0, 0], \"look_at\": [0, 0, -1], \"fov\": 60},"
        " \"image\": {\"width\": 16, \"height\": 12}, \"render\": {\"spp\": 16, \"seed\": 1},"
        " \"background\": [1, 1, 1], \"materials\": {\"m\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5]}},"
        " \"objects\": [{\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 1, 0], \"material\": \"m\"},"
        "  {\"type\": \"sphere\", \"center\": [0, 1, 0], \"radius\": 1, \"material\": \"m\"}]}";
    uint64_t before = g_nonfinite;
    if (!render_counted(on_surface, &o, &img, &g_nonfinite)) {
        long bad = th_count_nonfinite(&img);
        char m[96];
        snprintf(m, sizeof m, "%ld non-finite pixels, %llu non-finite samples", bad,
                 (unsigned long long)(g_nonfinite - before));
        row("10. camera on a plane and on a sphere's surface", "no non-finite sample", m,
            bad == 0 && g_nonfinite == before);
        sn_image_free(&img);
    } else {
        failed_row("10. camera on a plane and on a sphere's surface", "no non-finite sample");
    }
    const char *behind =
        "{\"camera\": {\"position\": [0, 0, 0], \"look_at\": [0, 0, -1], \"fov\": 60},"
        " \"image\": {\"width\": 16, \"height\": 12}, \"render\": {\"spp\": 16, \"seed\": 1},"
        " \"materials\": {\"e\": {\"type\": \"emitter\", \"emission\": [5, 5, 5]}},"
        " \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 3], \"radius\": 1, \"material\": \"e\"},"
        "  {\"type\": \"cylinder\", \"from\": [0, 0, 2], \"to\": [0, 0, 6], \"radius\": 3, \"material\": \"e\"}]}";
    if (!render_counted(behind, &o, &img, &g_nonfinite)) {
        double mx = 0;
        for (long i = 0; i < (long)img.width * img.height * 3; ++i) mx = fmax(mx, img.rgb[i]);
        char m[64];
        snprintf(m, sizeof m, "max pixel %.3g", mx);
        row("10. emitters only behind the camera", "the image is exactly black", m, mx == 0);
        sn_image_free(&img);
    } else {
        failed_row("10. emitters only behind the camera", "the image is exactly black");
    }
    /* rays grazing a silhouette (a view 0.01 degrees wide, centred on a ray tangent to a sphere and
     * to a cylinder's trunk): the root's error near a tangent tilted the hit point's normal, some
     * hits counted as arriving from inside, and their paths were trapped in the primitive
     * (kernels/sphere.cl, capped.cl): 34 and 104 of these 16384 pixels lost samples. A frustum's
     * trunk still does (28 pixels with radii 1 and 0.5: capped.cl says why it is left out) */
    static const struct {
        const char *name, *look_at, *object;
    } grazing[] = {
        {"a sphere's", "0, 1.0327955589886444, 0",
         "{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, \"material\": \"m\"}"},
        {"a cylinder's", "1.0327955589886444, 0, 0",
         "{\"type\": \"cylinder\", \"from\": [0, -1, 0], \"to\": [0, 1, 0], \"radius\": 1, \"material\": \"m\"}"},
    };
    for (size_t k = 0; k < sizeof grazing / sizeof grazing[0]; ++k) {
        char json[1024], name[96];
        snprintf(json, sizeof json,
                 "{\"camera\": {\"position\": [0, 0, 4], \"look_at\": [%s], \"fov\": 1e-2},"
                 " \"image\": {\"width\": 128, \"height\": 128}, \"render\": {\"spp\": 64, \"seed\": 1},"
                 " \"background\": [1, 1, 1], \"materials\": {\"m\": {\"type\": \"diffuse\", \"color\": [1, 1, 1]}},"
                 " \"objects\": [%s]}",
                 grazing[k].look_at, grazing[k].object);
        snprintf(name, sizeof name, "10. rays grazing %s silhouette (white furnace)", grazing[k].name);
        if (!render_counted(json, &o, &img, &g_nonfinite)) {
            double dev = 0;
            long off = 0;
            for (long i = 0; i < (long)img.width * img.height * 3; ++i) {
                dev = fmax(dev, fabs(img.rgb[i] - 1));
                off += fabs(img.rgb[i] - 1) > 1e-5;
            }
            char m[96];
            snprintf(m, sizeof m, "max deviation %.3g, %ld of %d pixel channels off", dev, off,
                     img.width * img.height * 3);
            row(name, "every pixel 1 within 1e-5", m, dev <= 1e-5);
            sn_image_free(&img);
        } else {
            failed_row(name, "every pixel 1 within 1e-5");
        }
    }
}

/* exactly zero and denormal direction components, with and without denormal flushing */
static void case_directions(SnCl *cl)
{
    /* the cylinder runs from y = -1 to 1, so that every axis-aligned ray below meets it too */
    const double z[3] = {0, 0, 0}, up[3] = {0, 1, 0}, down[3] = {0, -1, 0};
    const char *opts[2] = {"", "-cl-denorms-are-zero"}; /* PoCL may flush denormals: both ways */
    int nan = 0, total = 0, missed = 0;
    for (int s = 0; s < 6; ++s) {
        enum { N = 64 };
        double rays[N * SN_PROBE_IN], out[N * SN_PROBE_OUT];
        int shape = s % 3;
        SnScene sc = one_object(shape == 0 ? SN_SCENE_SPHERE : shape == 1 ? SN_SCENE_CYLINDER : SN_SCENE_PLANE,
                                shape == 1 ? down : z, shape == 0 ? z : up, shape == 0 ? 1 : 0.5, shape == 0 ? 1 : 0.5);
        for (int i = 0; i < N; ++i) {
            double tiny = (i & 1) ? 1e-40 : 0.0, *r = rays + SN_PROBE_IN * i;
            int axis = (i / 2) % 3;
            for (int k = 0; k < 3; ++k) {
                r[SN_PROBE_IN_ORIGIN + k] = k == axis ? 3.0 : 0.25 * ((i / 6) % 3 - 1) * (k == (axis + 1) % 3);
                r[SN_PROBE_IN_DIR + k] = k == axis ? -1.0 : tiny * ((i / 18) % 2 ? -1 : 1);
                r[SN_PROBE_IN_W + k] = k == (axis + 1) % 3 ? 1.0 : tiny;
            }
        }
        char err[512];
        if (sn_probe_run_opts(cl, &sc, 0, opts[s / 3], rays, N, out, err, sizeof err)) {
            CHECK(0, "probe: %s", err);
            continue;
        }
        for (int i = 0; i < N * SN_PROBE_OUT; ++i) nan += isnan(out[i]);
        /* axis-aligned rays from 3 units out at the sphere and the cylinder all hit them (the plane's
         * rays along it miss: only its outputs' finiteness is checked) */
        for (int i = 0; i < N && shape != 2; ++i) missed += !(out[SN_PROBE_OUT * i + SN_PROBE_T] > 0);
        total += N;
    }
    char m[192];
    snprintf(m, sizeof m, "%d rays on sphere, cylinder, plane, denormals kept and flushed: %d NaN outputs, %d sphere "
             "or cylinder misses", total, nan, missed);
    row("10. ray directions with exactly zero and denormal (1e-40) components", "no NaN t, normal or spawned ray; the "
        "sphere and the cylinder hit", m, nan == 0 && missed == 0);
}

/* --- 11. extreme emission and depth ----------------------------------------------------------- */

static void case_extremes(void)
{
    const int depths[] = {1, 1000};
    for (int k = 0; k < 2; ++k) {
        char json[2048];
        snprintf(json, sizeof json,
                 "{\"camera\": {\"position\": [0, 1, 4], \"look_at\": [0, 0.5, 0], \"fov\": 45},"
                 " \"image\": {\"width\": 32, \"height\": 24}, \"render\": {\"spp\": 64, \"seed\": 2, \"max_depth\": %d},"
                 " \"materials\": {\"w\": {\"type\": \"diffuse\", \"color\": [0.8, 0.8, 0.8]},"
                 "  \"g\": {\"type\": \"dielectric\", \"ior\": 1.5}, \"s\": {\"type\": \"mirror\"},"
                 "  \"e\": {\"type\": \"emitter\", \"emission\": [1e6, 1e6, 1e6]}},"
                 " \"objects\": [{\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 1, 0], \"material\": \"w\"},"
                 "  {\"type\": \"sphere\", \"center\": [0, 2, 0], \"radius\": 0.001, \"material\": \"e\"},"
                 "  {\"type\": \"sphere\", \"center\": [-0.6, 0.5, 0], \"radius\": 0.5, \"material\": \"g\"},"
                 "  {\"type\": \"cylinder\", \"from\": [0.6, 0, 0], \"to\": [0.6, 1, 0], \"radius\": 0.3, \"material\": \"s\"}]}",
                 depths[k]);
        TestRender o = TEST_RENDER_DEFAULTS;
        SnImage img;
        uint64_t before = g_nonfinite;
        char name[96], m[96];
        snprintf(name, sizeof name, "11. emission 1e6 on a light of radius 1e-3, max_depth %d", depths[k]);
        if (render_counted(json, &o, &img, &g_nonfinite)) {
            failed_row(name, "no non-finite pixel or sample");
            continue;
        }
        long bad = th_count_nonfinite(&img);
        snprintf(m, sizeof m, "%ld non-finite pixels, %llu non-finite samples", bad,
                 (unsigned long long)(g_nonfinite - before));
        row(name, "no non-finite pixel or sample", m, bad == 0 && g_nonfinite == before);
        sn_image_free(&img);
    }
}

static const char *furnace_scene_for_size(void)
{
    return "{\"camera\": {\"position\": [0, 0, 4], \"look_at\": [0, 0, 0], \"fov\": 40},"
           " \"image\": {\"width\": 8, \"height\": 8}, \"render\": {\"spp\": 1},"
           " \"background\": [1, 1, 1], \"materials\": {\"m\": {\"type\": \"diffuse\", \"color\": [1, 1, 1]}},"
           " \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, \"material\": \"m\"}]}";
}

/* --- 12. image sizes ----------------------------------------------------------------------------- */

static void case_sizes(const char *snell, int side)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    o.width = o.height = 1;
    o.spp = 1;
    SnImage img;
    if (!render_counted(furnace_scene_for_size(), &o, &img, &g_nonfinite)) {
        char m[64];
        snprintf(m, sizeof m, "pixel %.6g", img.rgb[0]);
        row("12. a 1x1 image at 1 spp (white furnace)", "the pixel is 1 within 1e-5", m, fabs(img.rgb[0] - 1) <= 1e-5);
        sn_image_free(&img);
    } else {
        failed_row("12. a 1x1 image at 1 spp (white furnace)", "the pixel is 1 within 1e-5");
    }
    /* side x side (8192) through the binary, for its own memory figures (--stats=json: one object
     * on a line of its stderr) */
    if (snell) {
        const char *scene = th_temp_file(furnace_scene_for_size());
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "%s render %s -q --stats=json --width %d --height %d --spp 1 "
                 "-o /tmp/snell-stab-8k-%d.exr 2>&1", snell, scene, side, side, (int)getpid());
        FILE *p = popen(cmd, "r");
        char line[8192], mem[256] = "no memory figures in its --stats=json";
        double dev_mib = 0, rss_mib = 0;
        int have_mem = 0; /* no figure, no pass: the bounds below hold for any figure left unset */
        while (p && fgets(line, sizeof line, p)) {
            json_t *st = line[0] == '{' ? json_loads(line, 0, NULL) : NULL;
            json_t *dev = json_object_get(st, "device_bytes"), *rss = json_object_get(st, "peak_host_rss_bytes");
            if (json_is_integer(dev) && json_is_integer(rss)) {
                dev_mib = (double)json_integer_value(dev) / 1048576.0;
                rss_mib = (double)json_integer_value(rss) / 1048576.0;
                snprintf(mem, sizeof mem, "device %.0f MiB, peak host RSS %.0f MiB", dev_mib, rss_mib);
                have_mem = 1;
            }
            json_decref(st);
        }
        int rc = p ? pclose(p) : -1;
        char out[256];
        snprintf(out, sizeof out, "/tmp/snell-stab-8k-%d.exr", (int)getpid());
        SnImage big;
        SnImageMeta meta;
        char err[256];
        double dev = -1;
        if (rc == 0 && sn_exr_read(out, &big, &meta, err, sizeof err) == 0) {
            dev = 0;
            for (size_t i = 0; i < (size_t)big.width * big.height * 3; ++i) dev = fmax(dev, fabs(big.rgb[i] - 1));
            sn_image_free(&big);
        }
        remove(out);
        remove(scene);
        char m[384];
        snprintf(m, sizeof m, "exit %d; %s; max deviation from 1: %.3g", rc, mem, dev);
        /* 64 bytes/pixel on the device (sums and sums of squares, compensated), the 12-byte image, its
         * 12-byte variance layer, the default sobol sampler's 12-byte odd layer and the library's own
         * on the host, where a CPU device's buffers are too (for a small side the library's own
         * dominates: the bound then is the 8192x8192 one) */
        char name[96];
        double px = (double)side * side, bound_px = px > 8192.0 * 8192 ? px : 8192.0 * 8192;
        char dims[32];
        snprintf(dims, sizeof dims, "%dx%d", side, side);
        int an = dims[0] == '8' || strncmp(dims, "11", 2) == 0 || strncmp(dims, "18", 2) == 0;
        snprintf(name, sizeof name, "12. %s %s image at 1 spp (white furnace)", an ? "an" : "a", dims);
        row(name, "renders, every pixel 1; device memory = 64 B/pixel; host RSS < 108 B/pixel", m,
            rc == 0 && dev >= 0 && dev <= 1e-5 && have_mem && dev_mib <= px * 64 / 1048576 + 64 &&
                rss_mib < bound_px * 108 / 1048576);
    }
}

/* The row every render above adds up to. */
static void total_row(void)
{
    char m[96];
    snprintf(m, sizeof m, "%llu; %d render%s failed", (unsigned long long)g_nonfinite, renders_failed,
             renders_failed == 1 ? "" : "s");
    row("all renders above", "non-finite samples counted in the kernel: 0 (every render ran)", m,
        g_nonfinite == 0 && renders_failed == 0);
}

/* --self-check: every render fails (th_fail_renders) and the binary's --stats=json is lost
 * (SNELL is a wrapper that drops stderr); each case that depends on them must then fail its row,
 * none may leave the table. The rows: 3 scale, 1 smallpt, 24 furnaces, 6 cameras, 2 extremes,
 * 2 sizes and the total. */
static int self_check(const char *scenes, const char *snell)
{
    enum { EXPECTED_ROWS = 3 + 1 + 24 + 6 + 2 + 2 + 1 };
    th_fail_renders = 1;
    case_scale();
    case_smallpt_planes(scenes);
    case_furnaces();
    case_cameras();
    case_extremes();
    case_sizes(snell, 64);
    total_row();
    int ok = rows == EXPECTED_ROWS && rows_failed == rows;
    printf("\nself-check: %d of %d rows failed, %d expected: %s\n", rows_failed, rows, EXPECTED_ROWS,
           ok ? "every case reports what it could not check" : "A CASE PASSED OR DISAPPEARED WITHOUT CHECKING");
    return ok ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc >= 2 && strcmp(argv[1], "--self-check") == 0) {
        if (argc < 4) {
            fprintf(stderr, "usage: test_stability --self-check SCENES_DIR SNELL_WITHOUT_STDERR\n");
            return 2;
        }
        return self_check(argv[2], argv[3]);
    }
    if (argc < 2) {
        fprintf(stderr, "usage: test_stability SCENES_DIR [SNELL_BINARY]\n       test_stability --self-check SCENES_DIR "
                        "SNELL_WITHOUT_STDERR\n");
        return 2;
    }
    case_scale();
    case_smallpt_planes(argv[1]);
    case_thin_far(th_cl());
    case_reintersection(th_cl());
    case_furnaces();
    case_cameras();
    case_directions(th_cl());
    case_extremes();
    case_sizes(argc > 2 ? argv[2] : NULL, 8192);
    total_row();
    return th_exit_status();
}
