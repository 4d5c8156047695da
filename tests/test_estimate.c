/* test_estimate.c — the error an image states for itself (host/estimate.h) against its true error:
 * for each bundled scene, a converged reference (many samples, another seed) and renders at 16,
 * 64 and 256 spp; the estimated RMSE and relMSE over the true ones, which are sn_metrics_compute's
 * (what `snell compare` prints) less the reference's own variance (its variance layer says how
 * much of the measured error is the reference's), pooled over 2 seeds (4 under sobol) at 48x36. Prints the table of
 * docs/validation.md. SNELL_EST_REF_SPP overrides the reference's 4096 spp. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "estimate.h"
#include "harness.h"
#include "metrics.h"
#include "scene.h"

#define W 48
#define H 36
/* seeds pooled: 2, and 4 under sobol, whose per-pixel variance is the square of one difference (two
 * replicates: one degree of freedom) and whose error sits in fewer pixels (edges), so that one
 * image's figures scatter more: cylinders at 64 spp, relMSE est/true 0.91 over seeds 1-2, 0.83
 * over 1-4 */
static int seeds = 2;
/* relMSE's lowest est/true from 64 spp on: 0.85, and under sobol the 0.8 (cylinders at 64
 * spp: 0.83; a true denominator, the reference's, gave 0.90-0.93 there; the rest is the neighbours') */
static double rel_low = 0.85;

/* SN_TEST_SAMPLER=sobol: the renders under test (not the reference) use the sobol sampler */
static int test_sampler = -1;

static int render(const char *path, uint64_t spp, long long seed, SnImage *img)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    o.sampler = seed == 1000 ? SN_SAMPLER_INDEPENDENT : test_sampler;
    o.width = W;
    o.height = H;
    o.spp = spp;
    o.seed = seed;
    o.variance = 1;
    return th_render_file(path, &o, img, NULL);
}

/* mean(v) and mean(v / (b^2 + e^2)) of the reference's variance (b its own mean): what the
 * reference adds to a measured MSE and relMSE. */
static void ref_noise(const SnImage *ref, double *mse, double *rel)
{
    double s = 0, r = 0, e2 = SN_METRICS_REL_EPSILON * SN_METRICS_REL_EPSILON;
    size_t n = (size_t)ref->width * ref->height * 3;
    for (size_t i = 0; i < n; ++i) {
        s += ref->var[i];
        r += ref->var[i] / ((double)ref->rgb[i] * ref->rgb[i] + e2);
    }
    *mse = s / n;
    *rel = r / n;
}

/* The naive relMSE estimate, mean(v / (m^2 + e^2)) over the pixel's own mean (for the table). */
static double naive_rel(const SnImage *img)
{
    double r = 0, e2 = SN_METRICS_REL_EPSILON * SN_METRICS_REL_EPSILON;
    size_t n = (size_t)img->width * img->height * 3;
    for (size_t i = 0; i < n; ++i) r += img->var[i] / ((double)img->rgb[i] * img->rgb[i] + e2);
    return r / n;
}

static const uint64_t k_spp[] = {16, 64, 256};

static void check_scene(const char *path, const char *name, void *user)
{
    uint64_t ref_spp = *(const uint64_t *)user;
    SnImage ref;
    REQUIRE(!render(path, ref_spp, 1000, &ref), "%s: reference render failed", name);
    double ref_mse, ref_rel;
    ref_noise(&ref, &ref_mse, &ref_rel);
    for (size_t k = 0; k < sizeof k_spp / sizeof *k_spp; ++k) {
        double t_mse = 0, t_rel = 0, e_mse = 0, e_rel = 0, n_rel = 0;
        for (int seed = 1; seed <= seeds; ++seed) {
            SnImage img;
            REQUIRE(!render(path, k_spp[k], seed, &img), "%s: %llu spp: render failed", name,
                    (unsigned long long)k_spp[k]);
            SnMetrics m;
            SnEstimate e;
            char err[256] = "";
            REQUIRE(sn_metrics_compute(&img, &ref, &m, err, sizeof err) == 0 && sn_estimate(&img, &e) == 0,
                    "%s: %llu spp: metrics or estimate failed: %s", name, (unsigned long long)k_spp[k], err);
            t_mse += m.overall.rmse * m.overall.rmse - ref_mse;
            t_rel += m.overall.relmse - ref_rel;
            e_mse += e.rmse * e.rmse;
            e_rel += e.relmse;
            n_rel += naive_rel(&img);
            sn_image_free(&img);
        }
        double r_rmse = sqrt(e_mse / t_mse), r_rel = e_rel / t_rel;
        printf("| %-24s | %4llu | %.3g | %.3g | %.2f | %.3g | %.3g | %.2f | %.2f |\n", name,
               (unsigned long long)k_spp[k], sqrt(t_mse / seeds), sqrt(e_mse / seeds), r_rmse, t_rel / seeds,
               e_rel / seeds, r_rel, n_rel / t_rel);
        fflush(stdout);
        /* RMSE everywhere; relMSE from 64 spp on within [0.85, 1.25] (0.92-1.15 measured; showcase
         * at 256 spp was 0.78 when means of relative error up to 1/4 were trusted), and at 16 spp
         * not low (it overestimates there: dark pixels beside bright ones, whose neighbours' mean
         * is their denominator) */
        CHECK(r_rmse >= 0.8 && r_rmse <= 1.25, "%s: %llu spp: estimated RMSE / true RMSE = %.3f, not in [0.8, 1.25]",
              name, (unsigned long long)k_spp[k], r_rmse);
        if (k_spp[k] >= 64)
            CHECK(r_rel >= rel_low && r_rel <= 1.25, "%s: %llu spp: estimated relMSE / true = %.3f, not in [%.2f, 1.25]",
                  name, (unsigned long long)k_spp[k], r_rel, rel_low);
        else
            CHECK(r_rel >= 0.75 && r_rel <= 2.5, "%s: %llu spp: estimated relMSE / true = %.3f, not in [0.75, 2.5]",
                  name, (unsigned long long)k_spp[k], r_rel);
    }
    sn_image_free(&ref);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_estimate SCENES_DIR [BENCH_SCENES_DIR]\n");
        return 2;
    }
    const char *smp = getenv("SN_TEST_SAMPLER");
    if (smp && strcmp(smp, "sobol") == 0) {
        test_sampler = SN_SAMPLER_SOBOL;
        seeds = 4;
        rel_low = 0.8;
    }
    uint64_t ref_spp = getenv("SNELL_EST_REF_SPP") ? strtoull(getenv("SNELL_EST_REF_SPP"), NULL, 10) : 4096;
    printf("| scene | spp | true RMSE | est. RMSE | est/true | true relMSE | est. relMSE | est/true | naive/true |\n");
    printf("|---|---|---|---|---|---|---|---|---|\n");
    int count = 0;
    for (int dir = 1; dir < argc && dir < 3; ++dir) count += th_for_each_scene(argv[dir], check_scene, &ref_spp);
    CHECK(count >= 7, "found only %d scenes", count);
    return th_exit_status();
}
