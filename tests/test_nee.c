/* test_nee.c — next-event estimation is unbiased: on every bundled scene, renders with light
 * sampling and with plain path tracing converge to the same image. The difference between a nee
 * render and a path render must be no larger than the noise between two path renders of
 * different seeds (both differences are Monte Carlo noise only when nee is unbiased), and the
 * image means must agree within their standard errors. */
#include <dirent.h>
#include <math.h>
#include <string.h>

#include "harness.h"

static double image_mean(const SnImage *a)
{
    double s = 0;
    long n = (long)a->width * a->height * 3;
    for (long i = 0; i < n; ++i) s += a->rgb[i];
    return s / n;
}

/* Variance of a path render's image mean, from two independent renders: each pixel's variance
 * is estimated by half its squared difference between them. */
static double mean_variance(const SnImage *a, const SnImage *b)
{
    double s = 0;
    long n = (long)a->width * a->height * 3;
    for (long i = 0; i < n; ++i) s += 0.5 * (a->rgb[i] - b->rgb[i]) * (a->rgb[i] - b->rgb[i]);
    return s / ((double)n * n);
}

/* Mean squared difference of 4x4-block means, relative to the reference's block mean: blocks
 * average the noise down so that bias, if any, stands out. */
static double block_relmse(const SnImage *a, const SnImage *b)
{
    int bw = a->width / 4, bh = a->height / 4;
    double s = 0;
    for (int by = 0; by < bh; ++by)
        for (int bx = 0; bx < bw; ++bx)
            for (int k = 0; k < 3; ++k) {
                double va = 0, vb = 0;
                for (int y = 0; y < 4; ++y)
                    for (int x = 0; x < 4; ++x) {
                        size_t i = 3 * (size_t)((by * 4 + y) * a->width + bx * 4 + x) + (size_t)k;
                        va += a->rgb[i];
                        vb += b->rgb[i];
                    }
                va /= 16;
                vb /= 16;
                s += (va - vb) * (va - vb) / (vb * vb + 1e-2);
            }
    return s / (bw * bh * 3);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_nee SCENES_DIR\n");
        return 2;
    }
    DIR *d = opendir(argv[1]);
    if (!d) return 1;
    struct dirent *e;
    printf("%-18s %12s %12s %12s %12s %10s\n", "scene (32x24)", "mean nee", "mean path", "rel|nee-path|",
           "nee-path/floor", "z of means");
    int count = 0;
    while ((e = readdir(d))) {
        size_t len = strlen(e->d_name);
        if (len < 6 || strcmp(e->d_name + len - 5, ".json") != 0) continue;
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", argv[1], e->d_name);
        TestRender o = TEST_RENDER_DEFAULTS;
        o.width = 32;
        o.height = 24;
        o.spp = 1024;
        SnImage nee, pt, pt2;
        int ok = !th_render_file(path, &o, &nee, NULL);
        o.path_only = 1;
        o.seed = 101;
        ok = ok && !th_render_file(path, &o, &pt, NULL);
        o.seed = 202;
        ok = ok && !th_render_file(path, &o, &pt2, NULL);
        if (!ok) {
            CHECK(0, "%s: render failed", e->d_name);
            continue;
        }
        double mn = image_mean(&nee), mp = image_mean(&pt);
        double diff = block_relmse(&nee, &pt), floor = block_relmse(&pt2, &pt);
        /* the nee mean's variance is at most the path mean's: 2x the path variance bounds both */
        double z = fabs(mn - mp) / sqrt(2 * mean_variance(&pt, &pt2) + 1e-300);
        printf("%-18s %12.6g %12.6g %12.3g %12.3f %10.2f\n", e->d_name, mn, mp, fabs(mn / mp - 1), diff / floor, z);
        /* nee's own noise is at most the path tracer's, so an unbiased nee stays under the floor
         * of two independent path renders (with margin for the noise in that floor itself) */
        CHECK(diff < 1.5 * floor, "%s: nee differs from path by %.3g, the path noise floor is %.3g", e->d_name, diff,
              floor);
        CHECK(z < 4, "%s: image means differ by %.2f standard errors (nee %.6g, path %.6g)", e->d_name, z, mn,
              mp);
        sn_image_free(&nee);
        sn_image_free(&pt);
        sn_image_free(&pt2);
        ++count;
    }
    closedir(d);
    CHECK(count >= 2, "found only %d scenes", count);
    return th_failures ? 1 : 0;
}
