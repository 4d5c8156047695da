/* test_precision.c SCENES_DIR — float against double on every bundled scene, with each
 * integrator (plain path tracing, and next-event estimation where the scene has a light for it).
 * With the same seed and sample range the two precisions follow the same random numbers, so their
 * difference is float32 error alone, no Monte Carlo noise. 64x48 pixels, 16 spp, the scene's seed.
 *
 * Per pixel, rel = max over channels of |f-d| / (|d| + 0.01). Two kinds of pixel appear:
 *  - paths that agree: f is d up to rounding. With plain path tracing a sample is a product of
 *    albedos and an emission (cosine sampling cancels the cosines), so rel stays below 1e-6 (the
 *    measured histogram of every bundled scene is empty between 1e-6 and 1e-4). Next-event
 *    estimation computes more per sample (cone pdfs, MIS weights, shadow rays that graze the
 *    light's silhouette), and its float error spreads wider: a continuum centred near 1e-6 whose
 *    tail reaches 3e-3 on scenes with no diverged paths (cornell).
 *  - paths that diverged: a float decision (hit or miss, which surface is nearer where two meet,
 *    reflect or refract) went the other way, and the pixel's mean changes by a sample's whole
 *    contribution over the spp: 1e-3 relative or (much) more.
 * So a pixel counts as diverged above DIVERGED_REL: 1e-5 for path tracing (ten times its rounding
 * level), 1e-2 for NEE (above its measured float-error tail; there the split is less clean, and a
 * few of the pixels counted may be the tail rather than a diverged path).
 *
 * relMSE over the whole image is dominated by the diverged pixels: one float path that reaches the
 * light where the double one does not, on a black pixel, alone adds (0.75^2/0.01^2)/9216 ~ 0.6
 * (smallpt, whose walls are spheres of radius 1e5 cut by the light sphere: whole-image relMSE 3.4
 * with path tracing). So the test bounds the two effects separately and prints both:
 *  - relMSE over the pixels whose paths agree <= agree_relmse (path: 1e-12, measured <= 1.5e-15;
 *    NEE: 1e-6, measured <= 5.6e-8, smallpt; i.e. an rms relative error of 1e-6 and 1e-3);
 *  - diverged pixels <= 5% of the image (measured: path <= 0.52%, NEE <= 1.40%, both smallpt).
 * Plus: no non-finite pixel or sample in either image, and the double build really ran (some
 * pixel differs). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cl_device.h"
#include "harness.h"
#include "metrics.h"

#define WIDTH 64
#define HEIGHT 48
#define SPP 16
#define DIVERGED_MAX_FRACTION 0.05

static const struct {
    const char *name;
    int path_only;
    double diverged_rel, agree_relmse;
} k_integrators[2] = {{"path", 1, 1e-5, 1e-12}, {"nee", 0, 1e-2, 1e-6}};

static void check_pair(const char *name, int k, const SnImage *f, const SnImage *dbl, uint64_t nf_f, uint64_t nf_d)
{
    char err[512];
    SnMetrics m;
    REQUIRE(sn_metrics_compute(f, dbl, &m, err, sizeof err) == 0, "%s: %s", name, err);
    const double diverged_rel = k_integrators[k].diverged_rel;
    long diverged = 0, differ = 0, agree_n = 0;
    double agree_max = 0, agree_rel = 0;
    for (long p = 0; p < (long)WIDTH * HEIGHT; ++p) {
        double worst = 0, rel2 = 0;
        for (int c = 0; c < 3; ++c) {
            double a = f->rgb[3 * p + c], b = dbl->rgb[3 * p + c];
            double rel = fabs(a - b) / (fabs(b) + 0.01);
            if (rel > worst) worst = rel;
            rel2 += (a - b) * (a - b) / (b * b + SN_METRICS_REL_EPSILON * SN_METRICS_REL_EPSILON);
        }
        differ += worst > 0;
        if (worst > diverged_rel) {
            ++diverged;
        } else {
            agree_rel += rel2;
            agree_n += 3;
            if (worst > agree_max) agree_max = worst;
        }
    }
    agree_rel = agree_n ? agree_rel / (double)agree_n : 0;
    printf("%-18s %-5s %10.3g %10.3g %10.3g %8ld (%5.2f%%) %13.3g %12.2g\n", name, k_integrators[k].name,
           m.overall.relmse, m.overall.rmse, m.overall.max_abs, diverged, 100.0 * diverged / (WIDTH * HEIGHT),
           agree_rel, agree_max);
    const char *in = k_integrators[k].name;
    CHECK(m.overall.nonfinite_a == 0 && m.overall.nonfinite_b == 0, "%s (%s): non-finite pixels (float %ld, double %ld)",
          name, in, m.overall.nonfinite_a, m.overall.nonfinite_b);
    CHECK(nf_f == 0 && nf_d == 0, "%s (%s): non-finite samples dropped (float %llu, double %llu)", name, in,
          (unsigned long long)nf_f, (unsigned long long)nf_d);
    CHECK(agree_rel <= k_integrators[k].agree_relmse,
          "%s (%s): relMSE(float, double) over agreeing paths %g above the bound %g", name, in, agree_rel,
          k_integrators[k].agree_relmse);
    CHECK(diverged <= DIVERGED_MAX_FRACTION * WIDTH * HEIGHT, "%s (%s): %ld pixels diverged, more than %g%%", name,
          in, diverged, 100 * DIVERGED_MAX_FRACTION);
    CHECK(differ > 0, "%s (%s): float and double images are identical: did the double build run?", name, in);
}

static void check_scene(const char *path, const char *name, void *user)
{
    (void)user;
    for (int k = 0; k < 2; ++k) {
        TestRender opt = TEST_RENDER_DEFAULTS;
        opt.width = WIDTH;
        opt.height = HEIGHT;
        opt.spp = SPP;
        opt.path_only = k_integrators[k].path_only;
        SnImage f, dbl;
        uint64_t nf_f = 0, nf_d = 0;
        REQUIRE(!th_render_file(path, &opt, &f, &nf_f), "%s: float render failed", name);
        opt.use_double = 1;
        REQUIRE(!th_render_file(path, &opt, &dbl, &nf_d), "%s: double render failed", name);
        check_pair(name, k, &f, &dbl, nf_f, nf_d);
        sn_image_free(&f);
        sn_image_free(&dbl);
    }
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: test_precision SCENES_DIR\n");
        return 2;
    }
    if (!th_cl()->has_fp64) {
        printf("SKIP: the OpenCL device has no cl_khr_fp64\n");
        return 77;
    }
    printf("float vs double, %dx%d, %d spp, same seed; rel = max over channels of |f-d|/(|d|+0.01); "
           "diverged: rel > 1e-5 (path), 1e-2 (nee)\n", WIDTH, HEIGHT, SPP);
    printf("%-18s %-5s %10s %10s %10s %16s %13s %12s\n", "scene", "integ", "relMSE", "RMSE", "max |f-d|",
           "diverged pixels", "relMSE agree", "max rel agree");
    int n = th_for_each_scene(argv[1], check_scene, NULL);
    CHECK(n > 0, "no scenes in %s", argv[1]);
    return th_exit_status();
}
