/* test_materials.c — mirror and dielectric materials in whole renders, with known answers:
 * furnace tests (a colorless mirror or dielectric under a uniform sky of radiance 1 neither adds
 * nor removes energy), an invisible dielectric of IOR 1, and a caustic under a glass sphere. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"

static const char *furnace(const char *material, const char *object, int max_depth)
{
    static char buf[2048];
    snprintf(buf, sizeof buf,
             "{\"camera\": {\"position\": [0, 0.3, 4], \"look_at\": [0, 0, 0], \"fov\": 40},"
             " \"image\": {\"width\": 40, \"height\": 30}, \"render\": {\"spp\": 64, \"seed\": 5, \"max_depth\": %d},"
             " \"background\": [1, 1, 1], \"materials\": {\"m\": %s}, \"objects\": [%s]}",
             max_depth, material, object);
    return buf;
}

typedef struct {
    double max_dev, max_above, mean_loss;
} FurnaceResult;

static void run_furnace(const char *material, const char *object, int max_depth, FurnaceResult *res)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    SnImage img;
    uint64_t nf;
    REQUIRE(!th_render_json(furnace(material, object, max_depth), &o, &img, &nf), "furnace %s in %s: render failed", material, object);
    CHECK(nf == 0, "furnace %s: %llu non-finite samples", object, (unsigned long long)nf);
    double dev = 0, above = 0, sum = 0;
    long n = (long)img.width * img.height * 3;
    for (long i = 0; i < n; ++i) {
        dev = fmax(dev, fabs(img.rgb[i] - 1.0));
        above = fmax(above, img.rgb[i] - 1.0);
        sum += 1.0 - img.rgb[i];
    }
    res->max_dev = dev;
    res->max_above = above;
    res->mean_loss = sum / n;
    sn_image_free(&img);
}

static const char *const SPHERE = "{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, \"material\": \"m\"}";
static const char *const CYLINDER =
    "{\"type\": \"cylinder\", \"from\": [-0.3, -0.8, -0.2], \"to\": [0.3, 0.8, 0.3], \"radius\": 0.6, \"material\": \"m\"}";
static const char *const FRUSTUM = "{\"type\": \"frustum\", \"from\": [0, -0.9, 0], \"to\": [0.2, 0.9, -0.3], "
                                   "\"radius_from\": 0.8, \"radius_to\": 0.3, \"material\": \"m\"}";
static const char *const CONE = "{\"type\": \"frustum\", \"from\": [0, -0.9, 0], \"to\": [0, 0.9, 0], "
                                "\"radius_from\": 0.8, \"radius_to\": 0, \"material\": \"m\"}";

static void test_furnaces(void)
{
    printf("furnace (background 1, 40x30, 64 spp): max |pixel - 1|, max excess over 1, mean energy lost\n");
    struct {
        const char *name, *material, *object;
        int exact; /* no path can be trapped: every pixel 1 within 1e-5 */
    } cases[] = {
        {"mirror sphere", "{\"type\": \"mirror\"}", SPHERE, 1},
        {"mirror cylinder", "{\"type\": \"mirror\"}", CYLINDER, 1},
        {"mirror frustum", "{\"type\": \"mirror\"}", FRUSTUM, 1},
        {"glass sphere 1.5", "{\"type\": \"dielectric\", \"ior\": 1.5}", SPHERE, 1},
        {"glass cylinder 1.5", "{\"type\": \"dielectric\", \"ior\": 1.5}", CYLINDER, 0},
        {"glass frustum 1.5", "{\"type\": \"dielectric\", \"ior\": 1.5}", FRUSTUM, 0},
        {"glass cone 1.5", "{\"type\": \"dielectric\", \"ior\": 1.5}", CONE, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; ++i) {
        FurnaceResult r16, r256;
        run_furnace(cases[i].material, cases[i].object, 16, &r16);
        run_furnace(cases[i].material, cases[i].object, 256, &r256);
        printf("  %-20s max_depth 16: %.3g, %.3g, %.3g   max_depth 256: %.3g, %.3g, %.3g\n", cases[i].name,
               r16.max_dev, r16.max_above, r16.mean_loss, r256.max_dev, r256.max_above, r256.mean_loss);
        /* energy is never created */
        CHECK(r16.max_above <= 1e-5 && r256.max_above <= 1e-5, "%s: a pixel exceeds 1 by %.3g", cases[i].name,
              fmax(r16.max_above, r256.max_above));
        /* a path that is not trapped ends once the depth limit is out of its reach (grazing rays
         * inside a glass sphere reflect many times, so the exact check uses depth 256) */
        if (cases[i].exact)
            CHECK(r256.max_dev <= 1e-5, "%s: max |pixel - 1| = %.3g > 1e-5", cases[i].name, r256.max_dev);
        else /* light trapped by total internal reflection is lost only to the depth limit */
            CHECK(r256.mean_loss <= r16.mean_loss && r256.mean_loss < 1e-3, "%s: mean loss %.3g at depth 256 "
                  "(%.3g at 16)", cases[i].name, r256.mean_loss, r16.mean_loss);
    }
}

static const char *room(const char *extra)
{
    static char buf[4096];
    snprintf(buf, sizeof buf,
             "{\"camera\": {\"position\": [0, 1, 3.4], \"look_at\": [0, 0.8, 0], \"fov\": 45},"
             " \"image\": {\"width\": 32, \"height\": 24}, \"render\": {\"spp\": 256, \"seed\": 1},"
             " \"background\": [0.2, 0.25, 0.3],"
             " \"materials\": {\"w\": {\"type\": \"diffuse\", \"color\": [0.7, 0.7, 0.7]},"
             "   \"r\": {\"type\": \"diffuse\", \"color\": [0.7, 0.2, 0.2]},"
             "   \"l\": {\"type\": \"emitter\", \"emission\": [6, 6, 6]},"
             "   \"g\": {\"type\": \"dielectric\", \"ior\": 1}},"
             " \"objects\": [{\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 1, 0], \"material\": \"w\"},"
             "   {\"type\": \"plane\", \"point\": [0, 0, -1.5], \"normal\": [0, 0, 1], \"material\": \"r\"},"
             "   {\"type\": \"sphere\", \"center\": [0.5, 2.5, 0], \"radius\": 0.7, \"material\": \"l\"}%s]}",
             extra);
    return buf;
}

/* A dielectric of IOR 1 is no boundary at all: the image equals the scene without it within the
 * Monte Carlo noise (measured as the difference between two seeds of the empty scene). */
static void test_ior1_invisible(void)
{
    const char *glass = ", {\"type\": \"sphere\", \"center\": [-0.3, 0.6, 0.2], \"radius\": 0.5, \"material\": \"g\"}"
                        ", {\"type\": \"cylinder\", \"from\": [0.4, 0, 0.3], \"to\": [0.6, 0.9, 0], \"radius\": 0.25,"
                        " \"material\": \"g\"}";
    /* Plain path tracing: with light sampling, the glass (like any dielectric) blocks shadow rays
     * and lights the scene behind it only through BSDF paths: the same image in expectation, but
     * noisier, so the noise-floor comparison is made without it; the means are checked with it. */
    TestRender o = TEST_RENDER_DEFAULTS;
    o.path_only = 1;
    SnImage with, without, without2, with_nee, without_nee;
    int ok = !th_render_json(room(glass), &o, &with, NULL) && !th_render_json(room(""), &o, &without, NULL);
    o.seed = 77;
    ok = ok && !th_render_json(room(""), &o, &without2, NULL);
    o.path_only = 0;
    ok = ok && !th_render_json(room(glass), &o, &with_nee, NULL) && !th_render_json(room(""), &o, &without_nee, NULL);
    REQUIRE(ok, "IOR 1 renders failed");
    double floor = th_relmse(&without2, &without), diff = th_relmse(&with, &without);
    double mw = 0, mo = 0, mwn = 0, mon = 0;
    for (long i = 0; i < (long)with.width * with.height * 3; ++i) {
        mw += with.rgb[i];
        mo += without.rgb[i];
        mwn += with_nee.rgb[i];
        mon += without_nee.rgb[i];
    }
    printf("IOR 1 invisible: relMSE(with, without) = %.4g, noise floor (two seeds) = %.4g, mean ratio %.5f "
           "(with light sampling: %.5f)\n", diff, floor, mw / mo, mwn / mon);
    CHECK(diff < 1.5 * floor, "IOR 1 objects are visible: relMSE %.4g vs noise floor %.4g", diff, floor);
    CHECK(fabs(mw / mo - 1) < 0.01, "IOR 1 objects change the mean by %.4f", mw / mo - 1);
    CHECK(fabs(mwn / mon - 1) < 0.01, "IOR 1 objects change the mean by %.4f with light sampling", mwn / mon - 1);
    sn_image_free(&with_nee);
    sn_image_free(&without_nee);
    sn_image_free(&with);
    sn_image_free(&without);
    sn_image_free(&without2);
}

/* A glass sphere above a diffuse floor focuses the light above it into a caustic: the floor right
 * under the sphere is brighter than at the sphere's shadow edge. A low camera sees under it. */
static void test_caustic(void)
{
    const char *scene =
        "{\"camera\": {\"position\": [0, 0.3, 5], \"look_at\": [0, 0.1, 0], \"fov\": 30},"
        " \"image\": {\"width\": 64, \"height\": 24}, \"render\": {\"spp\": 1024, \"seed\": 2, \"max_depth\": 8},"
        " \"materials\": {\"floor\": {\"type\": \"diffuse\", \"color\": [0.8, 0.8, 0.8]},"
        "   \"glass\": {\"type\": \"dielectric\", \"ior\": 1.5},"
        "   \"light\": {\"type\": \"emitter\", \"emission\": [40, 40, 40]}},"
        " \"objects\": [{\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 1, 0], \"material\": \"floor\"},"
        "   {\"type\": \"sphere\", \"center\": [0, 1.55, 0], \"radius\": 1, \"material\": \"glass\"},"
        "   {\"type\": \"sphere\", \"center\": [0, 8, 0], \"radius\": 1, \"material\": \"light\"}]}";
    TestRender o = TEST_RENDER_DEFAULTS;
    SnImage img;
    REQUIRE(!th_render_json(scene, &o, &img, NULL), "caustic render failed");
    /* Pixel columns looking at floor points (x, 0, 0): find the floor row under the sphere by the
     * camera model, then average a few pixels around x = 0 (caustic) and around x = +-0.85 (the
     * shadow's edge region, where refraction bends light away). */
    double ang_floor = atan2(0.3, 5.0) - atan2(0.3 - 0.1, 5.0); /* below the view centre */
    double t = tan(15.0 * M_PI / 180.0);
    int row = (int)(img.height * 0.5 * (1 + tan(ang_floor) / t));
    double centre = 0, edge = 0;
    int nc = 0, ne = 0;
    for (int x = 0; x < img.width; ++x) {
        double sx = (2.0 * (x + 0.5) / img.width - 1) * t * img.width / img.height;
        double wx = sx * 5.0; /* world x on the plane through the sphere's axis */
        double v = img.rgb[3 * (row * img.width + x)];
        if (fabs(wx) < 0.12) centre += v, ++nc;
        if (fabs(fabs(wx) - 0.85) < 0.08) edge += v, ++ne;
    }
    centre /= nc ? nc : 1;
    edge /= ne ? ne : 1;
    printf("caustic: floor under the glass sphere %.4g, at the shadow edge %.4g (ratio %.2f; row %d)\n", centre, edge,
           centre / edge, row);
    CHECK(nc > 0 && ne > 0, "caustic: no pixels classified");
    CHECK(centre > 1.5 * edge, "caustic: floor under the sphere (%.4g) not brighter than the shadow edge (%.4g)", centre,
          edge);
    sn_image_free(&img);
}

int main(void)
{
    test_furnaces();
    test_ior1_invisible();
    test_caustic();
    return th_exit_status();
}
