/* test_render.c — end-to-end properties of the renderer with known answers:
 * white furnace, emitter coverage, determinism across launch splits, seeds, finite bundled scenes. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "ref_vec.h"

/* --- a double-precision camera and sphere, from the scene contract, to know which pixels are
 * covered --- */
typedef RefVec3 V3;

typedef struct { V3 pos, f, r, u; double t, aspect; int w, h; } Cam;

static Cam make_cam(V3 pos, V3 look, double fov, int w, int h)
{
    Cam c;
    c.pos = pos;
    c.f = unit(sub(look, pos));
    c.r = unit(cross(c.f, vv(0, 1, 0)));
    c.u = cross(c.r, c.f);
    c.t = tan(fov * M_PI / 360.0);
    c.aspect = (double)w / h;
    c.w = w;
    c.h = h;
    return c;
}

static V3 cam_dir(const Cam *c, double x, double y)
{
    double sx = 2 * x / c->w - 1, sy = 1 - 2 * y / c->h;
    return unit(add(add(c->f, mul(c->r, sx * c->t * c->aspect)), mul(c->u, sy * c->t)));
}

static int ray_hits_sphere(V3 o, V3 d, V3 center, double r)
{
    V3 f = sub(o, center);
    double b = dot(f, d);
    V3 l = sub(f, mul(d, b));
    return r * r - dot(l, l) >= 0 && (b < 0 || dot(f, f) < r * r);
}

/* Fraction of the pixel (px, py) covered by the sphere, on an n x n grid of sub-pixel rays. */
static double coverage(const Cam *c, int px, int py, V3 center, double r, int n)
{
    int hits = 0;
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
            hits += ray_hits_sphere(c->pos, cam_dir(c, px + (i + 0.5) / n, py + (j + 0.5) / n), center, r);
    return (double)hits / (n * n);
}

static const char *furnace_scene(double color)
{
    static char buf[1024];
    snprintf(buf, sizeof buf,
             "{\"camera\": {\"position\": [0, 0, 4], \"look_at\": [0, 0, 0], \"fov\": 40},"
             " \"image\": {\"width\": 48, \"height\": 36}, \"render\": {\"spp\": 16, \"seed\": 3},"
             " \"background\": [1, 1, 1],"
             " \"materials\": {\"m\": {\"type\": \"diffuse\", \"color\": [%.17g, %.17g, %.17g]}},"
             " \"objects\": [{\"type\": \"sphere\", \"center\": [0.2, -0.1, 0], \"radius\": 1, \"material\": \"m\"}]}",
             color, color, color);
    return buf;
}

/* A white diffuse sphere under a uniform white sky reflects exactly the sky: every pixel 1. */
static void test_white_furnace(void)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    SnImage img;
    uint64_t nf;
    REQUIRE(!th_render_json(furnace_scene(1.0), &o, &img, &nf), "white furnace render failed");
    double worst = 0;
    for (int i = 0; i < img.width * img.height * 3; ++i) worst = fmax(worst, fabs(img.rgb[i] - 1.0));
    CHECK(worst <= 1e-5, "white furnace: max |pixel - 1| = %.3g > 1e-5", worst);
    CHECK(nf == 0, "white furnace: %llu non-finite samples", (unsigned long long)nf);
    printf("white furnace: max |pixel - 1| = %.3g\n", worst);
    sn_image_free(&img);
}

/* Albedo 0.5: a convex diffuser's bounce always escapes, so covered pixels are exactly 0.5 and
 * uncovered ones exactly 1. */
static void test_half_furnace(void)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    SnImage img;
    uint64_t nf;
    REQUIRE(!th_render_json(furnace_scene(0.5), &o, &img, &nf), "half furnace render failed");
    Cam c = make_cam(vv(0, 0, 4), vv(0, 0, 0), 40, img.width, img.height);
    int inside = 0, outside = 0;
    double worst_in = 0, worst_out = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            double cov = coverage(&c, x, y, vv(0.2, -0.1, 0), 1.0, 8);
            for (int k = 0; k < 3; ++k) {
                double v = img.rgb[3 * (y * img.width + x) + k];
                if (cov == 1.0) worst_in = fmax(worst_in, fabs(v - 0.5));
                if (cov == 0.0) worst_out = fmax(worst_out, fabs(v - 1.0));
            }
            inside += cov == 1.0;
            outside += cov == 0.0;
        }
    CHECK(inside > 100 && outside > 100, "half furnace: too few pixels classified (%d in, %d out)", inside, outside);
    CHECK(worst_in <= 1e-6, "half furnace: covered pixels differ from 0.5 by %.3g", worst_in);
    CHECK(worst_out <= 1e-6, "half furnace: background pixels differ from 1 by %.3g", worst_out);
    printf("half furnace: %d covered pixels max |v - 0.5| = %.3g, %d open pixels max |v - 1| = %.3g\n", inside,
           worst_in, outside, worst_out);
    sn_image_free(&img);
}

/* An emitter in a black world renders emission x the pixel's coverage. */
static void test_emitter_coverage(void)
{
    const char *scene =
        "{\"camera\": {\"position\": [0, 0, 5], \"look_at\": [0, 0, 0], \"fov\": 30},"
        " \"image\": {\"width\": 40, \"height\": 30}, \"render\": {\"spp\": 256, \"seed\": 9},"
        " \"materials\": {\"e\": {\"type\": \"emitter\", \"emission\": [2, 3, 4]}},"
        " \"objects\": [{\"type\": \"sphere\", \"center\": [0.1, 0.05, 0], \"radius\": 0.8, \"material\": \"e\"}]}";
    const double em[3] = {2, 3, 4};
    TestRender o = TEST_RENDER_DEFAULTS;
    SnImage img;
    uint64_t nf;
    REQUIRE(!th_render_json(scene, &o, &img, &nf), "emitter render failed");
    Cam c = make_cam(vv(0, 0, 5), vv(0, 0, 0), 30, img.width, img.height);
    double total = 0, expect_total = 0, worst_full = 0, worst_edge_sigma = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            double cov = coverage(&c, x, y, vv(0.1, 0.05, 0), 0.8, 32);
            for (int k = 0; k < 3; ++k) {
                double v = img.rgb[3 * (y * img.width + x) + k] / em[k];
                total += v;
                expect_total += cov;
                if (cov == 0.0 || cov == 1.0)
                    worst_full = fmax(worst_full, fabs(v - cov));
                else {
                    /* binomial noise of 256 samples, plus the 32x32 grid's own resolution */
                    double sigma = sqrt(cov * (1 - cov) / 256.0) + 1.0 / 64;
                    worst_edge_sigma = fmax(worst_edge_sigma, fabs(v - cov) / sigma);
                }
            }
        }
    CHECK(worst_full <= 1e-6, "emitter: fully covered or empty pixels off by %.3g", worst_full);
    CHECK(worst_edge_sigma <= 5, "emitter: an edge pixel is %.2f sigma from its coverage", worst_edge_sigma);
    CHECK(fabs(total / expect_total - 1) < 0.01, "emitter: total %.6g vs expected %.6g", total, expect_total);
    printf("emitter coverage: interior/exterior max error %.3g, edge max %.2f sigma, total ratio %.5f\n", worst_full,
           worst_edge_sigma, total / expect_total);
    sn_image_free(&img);
}

/* Same seed, same spp: the same bits however the samples are split into launches. */
static void test_determinism(const char *scene_path)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    o.width = 40;
    o.height = 30;
    o.spp = 12;
    SnImage one, split1, split5, other;
    int ok = !th_render_file(scene_path, &o, &one, NULL);
    o.samples_per_launch = 1;
    ok = ok && !th_render_file(scene_path, &o, &split1, NULL);
    o.samples_per_launch = 5;
    ok = ok && !th_render_file(scene_path, &o, &split5, NULL);
    o.samples_per_launch = 0;
    o.seed = 12345;
    ok = ok && !th_render_file(scene_path, &o, &other, NULL);
    REQUIRE(ok, "determinism renders failed");
    CHECK(th_images_identical(&one, &split1), "1 launch of 12 spp != 12 launches of 1 spp");
    CHECK(th_images_identical(&one, &split5), "1 launch of 12 spp != launches of 5+5+2 spp");
    long differ = 0, n = (long)one.width * one.height * 3;
    for (long i = 0; i < n; ++i) differ += one.rgb[i] != other.rgb[i];
    CHECK(differ > n / 2, "a different seed changed only %ld of %ld values", differ, n);
    printf("determinism: identical bits for 1x12, 12x1, 5+5+2 launches; seed change alters %ld/%ld values\n", differ,
           n);
    sn_image_free(&one);
    sn_image_free(&split1);
    sn_image_free(&split5);
    sn_image_free(&other);
}

/* Every bundled scene renders without a single non-finite sample. */
static void scene_finite(const char *path, const char *name, void *user)
{
    (void)user;
    TestRender o = TEST_RENDER_DEFAULTS;
    o.width = 64;
    o.height = 48;
    o.spp = 8;
    SnImage img;
    uint64_t nf;
    REQUIRE(!th_render_file(path, &o, &img, &nf), "%s: render failed", path);
    long bad = th_count_nonfinite(&img);
    CHECK(nf == 0 && bad == 0, "%s: %llu non-finite samples, %ld non-finite pixel values", path,
          (unsigned long long)nf, bad);
    printf("finite: %s (%d x %d, 8 spp): %llu non-finite samples, %ld non-finite pixel values\n", name, img.width,
           img.height, (unsigned long long)nf, bad);
    sn_image_free(&img);
}

static void test_bundled_scenes_finite(const char *dir)
{
    int count = th_for_each_scene(dir, scene_finite, NULL);
    CHECK(count >= 2, "found only %d bundled scenes in %s", count, dir);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_render SCENES_DIR\n");
        return 2;
    }
    char cornell[1024];
    snprintf(cornell, sizeof cornell, "%s/cornell.json", argv[1]);
    test_white_furnace();
    test_half_furnace();
    test_emitter_coverage();
    test_determinism(cornell);
    test_bundled_scenes_finite(argv[1]);
    return th_exit_status();
}
