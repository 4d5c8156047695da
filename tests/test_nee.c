/* test_nee.c — next-event estimation is unbiased: on every bundled scene, renders with light
 * sampling and with plain path tracing converge to the same image. The difference between a nee
 * render and a path render must be no larger than the noise between two path renders of
 * different seeds (both differences are Monte Carlo noise only when nee is unbiased), and the
 * image means must agree within their standard errors.
 * A second nee render of another seed measures nee's own noise, for the standard error of the
 * difference of the means. With --gain G (tests/data/nee-shapes: scenes lit only by an emissive
 * cylinder, frustum, cone or cap-heavy disc) nee's variance must also be at most 1/G of path
 * tracing's, which it is only when those lights are sampled. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"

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

static void check_scene(const char *path, const char *name, void *user)
{
    double gain = *(const double *)user;
    TestRender o = TEST_RENDER_DEFAULTS;
    o.width = 32;
    o.height = 24;
    o.spp = 1024;
    SnImage nee, nee2, pt, pt2;
    int ok = !th_render_file(path, &o, &nee, NULL);
    o.seed = 303;
    ok = ok && !th_render_file(path, &o, &nee2, NULL);
    o.path_only = 1;
    o.seed = 101;
    ok = ok && !th_render_file(path, &o, &pt, NULL);
    o.seed = 202;
    ok = ok && !th_render_file(path, &o, &pt2, NULL);
    REQUIRE(ok, "%s: render failed", name);
    double mn = th_image_mean(&nee), mp = th_image_mean(&pt);
    double diff = block_relmse(&nee, &pt), floor = block_relmse(&pt2, &pt);
    double var_path = th_mean_variance(&pt, &pt2);
    double var_nee = th_mean_variance(&nee, &nee2);
    double z = fabs(mn - mp) / sqrt(var_nee + var_path + 1e-300);
    printf("%-20s %12.6g %12.6g %12.3g %12.3f %10.2f", name, mn, mp, fabs(mn / mp - 1), diff / floor, z);
    printf(" %10.3g %10.3g %10.1f", sqrt(var_nee), sqrt(var_path), var_path / var_nee);
    printf("\n");
    /* nee's own noise is at most the path tracer's, so an unbiased nee stays under the floor
     * of two independent path renders (with margin for the noise in that floor itself) */
    CHECK(diff < 1.5 * floor, "%s: nee differs from path by %.3g, the path noise floor is %.3g", name, diff, floor);
    CHECK(z < 4, "%s: image means differ by %.2f standard errors (nee %.6g, path %.6g)", name, z, mn, mp);
    if (gain > 0)
        CHECK(var_path >= gain * var_nee, "%s: nee's variance is 1/%.2f of path tracing's, not 1/%g or less", name,
              var_path / var_nee, gain);
    sn_image_free(&nee);
    sn_image_free(&nee2);
    sn_image_free(&pt);
    sn_image_free(&pt2);
}

int main(int argc, char **argv)
{
    double gain = 0;
    if (argc == 4 && strcmp(argv[2], "--gain") == 0) gain = atof(argv[3]);
    if (argc < 2 || (argc != 2 && !(gain > 0))) {
        fprintf(stderr, "usage: test_nee SCENES_DIR [--gain G]\n");
        return 2;
    }
    printf("%-20s %12s %12s %12s %12s %10s", "scene (32x24)", "mean nee", "mean path", "rel|nee-path|",
           "nee-path/floor", "z of means");
    printf(" %10s %10s %10s", "se nee", "se path", "var gain");
    printf("\n");
    int count = th_for_each_scene(argv[1], check_scene, &gain);
    CHECK(count >= 2, "found only %d scenes", count);
    return th_exit_status();
}
