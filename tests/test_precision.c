/* test_precision.c SCENES_DIR — float against double on every bundled scene. With the same seed
 * and sample range the two precisions follow the same random numbers, so their difference is
 * float32 error alone, no Monte Carlo noise. Two kinds of pixel appear:
 *  - paths that agree: the float image is the double one up to rounding, a relative difference
 *    |f-d|/(|d|+0.01) of about 1e-7 (measured: no such pixel of any bundled scene reaches 1e-6);
 *  - paths that diverged: somewhere a float decision (hit or miss, which surface is nearer where
 *    two meet, reflect or refract) went the other way, and the pixel's mean changes by a whole
 *    sample's contribution over the spp: 1e-3 relative or (much) more.
 * A pixel counts as diverged above DIVERGED_REL = 1e-5: ten times the rounding level, far below
 * a diverged sample's effect (the measured histogram has nothing between 1e-6 and 1e-4).
 *
 * relMSE over the whole image is dominated by the diverged pixels: one float path that reaches
 * the light where the double one does not, on a black pixel, alone adds (0.75^2/0.01^2)/9216 ~ 0.6
 * (smallpt: its ceiling is a sphere of radius 1e5 that the light sphere cuts, so float hit points
 * there are ~1e-2 off and 16 of 3072 pixels diverge; whole-image relMSE 3.4). So the test bounds
 * the two effects separately and prints both:
 *  - relMSE over the pixels whose paths agree <= AGREE_RELMSE_BOUND (1e-12, i.e. every value within
 *    ~1e-6 relative; measured <= 1.5e-15 on every bundled scene: float32 rounding, no bias);
 *  - diverged pixels <= DIVERGED_MAX_FRACTION of the image (2%; measured at most 0.52%, smallpt).
 * Plus: no non-finite pixel or sample in either, and the double build really ran (some pixel
 * differs). 64x48 pixels, 16 spp, each scene's own seed. */
#include <dirent.h>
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
#define DIVERGED_REL 1e-5
#define AGREE_RELMSE_BOUND 1e-12
#define DIVERGED_MAX_FRACTION 0.02

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: test_precision SCENES_DIR\n");
        return 2;
    }
    SnCl cl;
    char err[512];
    if (sn_cl_open(0, &cl, err, sizeof err)) {
        fprintf(stderr, "test_precision: %s\n", err);
        return 3;
    }
    int fp64 = cl.has_fp64;
    sn_cl_close(&cl);
    if (!fp64) {
        printf("SKIP: the OpenCL device has no cl_khr_fp64\n");
        return 77;
    }
    DIR *d = opendir(argv[1]);
    if (!d) {
        fprintf(stderr, "test_precision: cannot open %s\n", argv[1]);
        return 1;
    }
    char *names[256];
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) && n < 256) {
        size_t len = strlen(e->d_name);
        if (len > 5 && strcmp(e->d_name + len - 5, ".json") == 0) names[n++] = strdup(e->d_name);
    }
    closedir(d);
    qsort(names, (size_t)n, sizeof *names, cmp_str);
    CHECK(n > 0, "no scenes in %s", argv[1]);

    printf("float vs double, %dx%d, %d spp, same seed; diverged: max over channels of |f-d|/(|d|+0.01) > %g\n",
           WIDTH, HEIGHT, SPP, DIVERGED_REL);
    printf("%-18s %10s %10s %10s %16s %14s %12s\n", "scene", "relMSE", "RMSE", "max |f-d|", "diverged pixels",
           "relMSE agree", "max rel agree");
    for (int i = 0; i < n; ++i) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", argv[1], names[i]);
        TestRender opt;
        memset(&opt, 0, sizeof opt); /* zero: every option at its default */
        opt.seed = -1;
        opt.width = WIDTH;
        opt.height = HEIGHT;
        opt.spp = SPP;
        SnImage f, dbl;
        uint64_t nf_f = 0, nf_d = 0;
        if (th_render_file(path, &opt, &f, &nf_f)) {
            CHECK(0, "%s: float render failed", names[i]);
            continue;
        }
        opt.use_double = 1;
        if (th_render_file(path, &opt, &dbl, &nf_d)) {
            CHECK(0, "%s: double render failed", names[i]);
            sn_image_free(&f);
            continue;
        }
        SnMetrics m;
        CHECK(sn_metrics_compute(&f, &dbl, &m, err, sizeof err) == 0, "%s: %s", names[i], err);
        long diverged = 0, differ = 0, agree_n = 0;
        double agree_max = 0, agree_rel = 0;
        for (long p = 0; p < (long)WIDTH * HEIGHT; ++p) {
            double worst = 0, rel2 = 0;
            for (int c = 0; c < 3; ++c) {
                double a = f.rgb[3 * p + c], b = dbl.rgb[3 * p + c];
                double rel = fabs(a - b) / (fabs(b) + 0.01);
                if (rel > worst) worst = rel;
                rel2 += (a - b) * (a - b) / (b * b + SN_METRICS_REL_EPSILON * SN_METRICS_REL_EPSILON);
            }
            differ += worst > 0;
            if (worst > DIVERGED_REL) {
                ++diverged;
            } else {
                agree_rel += rel2;
                agree_n += 3;
                if (worst > agree_max) agree_max = worst;
            }
        }
        agree_rel = agree_n ? agree_rel / (double)agree_n : 0;
        printf("%-18s %10.3g %10.3g %10.3g %8ld (%5.2f%%) %14.3g %12.2g\n", names[i], m.overall.relmse,
               m.overall.rmse, m.overall.max_abs, diverged, 100.0 * diverged / (WIDTH * HEIGHT), agree_rel,
               agree_max);
        CHECK(m.overall.nonfinite_a == 0 && m.overall.nonfinite_b == 0, "%s: non-finite pixels (float %ld, double %ld)",
              names[i], m.overall.nonfinite_a, m.overall.nonfinite_b);
        CHECK(nf_f == 0 && nf_d == 0, "%s: non-finite samples dropped (float %llu, double %llu)", names[i],
              (unsigned long long)nf_f, (unsigned long long)nf_d);
        CHECK(agree_rel <= AGREE_RELMSE_BOUND, "%s: relMSE(float, double) over agreeing paths %g above the bound %g",
              names[i], agree_rel, AGREE_RELMSE_BOUND);
        CHECK(diverged <= DIVERGED_MAX_FRACTION * WIDTH * HEIGHT, "%s: %ld pixels diverged, more than %g%%", names[i],
              diverged, 100 * DIVERGED_MAX_FRACTION);
        CHECK(differ > 0, "%s: float and double images are identical: did the double build run?", names[i]);
        sn_image_free(&f);
        sn_image_free(&dbl);
        free(names[i]);
    }
    if (th_failures) fprintf(stderr, "%d failures\n", th_failures);
    return th_failures ? 1 : 0;
}
