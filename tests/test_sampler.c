/* test_sampler.c — kernels/sampler.cl against independent references, through the kernel's own
 * code (probe.cl's sn_probe_sampler):
 *  - independent is pcg4d (a C copy of rng.cl's, 24-bit values) bit for bit;
 *  - sobol: in each replicate (the even and the odd sample indices) the first 2^m points, and an
 *    aligned block of 2^m further on (past index 2^21 too), are stratified in each of the four
 *    coordinates and a (0,m,2)-net in coordinates 0-1, m = 1..10, for several pixels, seeds and
 *    dimension sets; the two replicates, pixels and dimension sets are scrambled apart (no two
 *    alike), and coordinate 0 of one set is uncorrelated with that of the next (the padding);
 *  - the renders' bits under sobol do not depend on lanes, pixels a lane or launches, and disjoint
 *    sample ranges add up to one render's sums (the sample index is the global one). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "probe.h"

enum { M_MAX = 10, N_MAX = 1 << (M_MAX + 1) };

static void pcg4d(uint32_t v[4])
{
    for (int i = 0; i < 4; ++i) v[i] = v[i] * 1664525u + 1013904223u;
    v[0] += v[1] * v[3]; v[1] += v[2] * v[0]; v[2] += v[0] * v[1]; v[3] += v[1] * v[2];
    for (int i = 0; i < 4; ++i) v[i] ^= v[i] >> 16;
    v[0] += v[1] * v[3]; v[1] += v[2] * v[0]; v[2] += v[0] * v[1]; v[3] += v[1] * v[2];
}

static void check_independent(SnCl *cl)
{
    static uint32_t out[4 * 256];
    char err[512];
    const uint32_t pixels[] = {0, 7, 123456}, dims[] = {0, 3, 0x10000u + 2};
    for (size_t p = 0; p < 3; ++p)
        for (size_t d = 0; d < 3; ++d) {
            REQUIRE(!sn_probe_sampler(cl, 0, pixels[p], 42, dims[d], 1000, 256, 256, out, err, sizeof err), "%s", err);
            size_t diff = 0;
            for (uint32_t i = 0; i < 256; ++i) {
                uint32_t v[4] = {pixels[p], 1000 + i, 42, dims[d]};
                pcg4d(v);
                for (int c = 0; c < 4; ++c) diff += out[4 * i + c] != v[c] >> 8;
            }
            CHECK(diff == 0, "independent: pixel %u dim %u: %zu of 1024 values differ from pcg4d", pixels[p], dims[d],
                  diff);
        }
}

/* Points `first`, first + 2, ... (one replicate) of n = 2^m: stratified in each coordinate and a
 * (0,m,2)-net in 0-1. Returns the number of failed properties. */
static int net_failures(const uint32_t *out, size_t n, int m)
{
    static unsigned char seen[1 << M_MAX];
    int bad = 0;
    for (int c = 0; c < 4; ++c) {
        memset(seen, 0, n);
        for (size_t i = 0; i < n; ++i) seen[out[8 * i + c] >> (24 - m)] = 1;
        size_t cells = 0;
        for (size_t k = 0; k < n; ++k) cells += seen[k];
        bad += cells != n;
    }
    for (int a = 0; a <= m; ++a) {
        memset(seen, 0, n);
        for (size_t i = 0; i < n; ++i) {
            uint32_t x = a ? out[8 * i] >> (24 - a) : 0, y = m - a ? out[8 * i + 1] >> (24 - (m - a)) : 0;
            seen[(x << (m - a)) | y] = 1;
        }
        size_t cells = 0;
        for (size_t k = 0; k < n; ++k) cells += seen[k];
        bad += cells != n;
    }
    return bad;
}

static void check_sobol(SnCl *cl)
{
    static uint32_t out[4 * N_MAX], other[4 * N_MAX], three[3 * 4 * N_MAX];
    char err[512];
    const uint32_t bases[] = {0, 99999}, seeds[] = {0, 7}, dims[] = {0, 1, 5, 0x10000u};
    const uint32_t begins[] = {0, 2u * 4096u, (1u << 21) + 2u * 1024u}; /* aligned blocks of each replicate */
    setvbuf(stdout, NULL, _IOLBF, 0);
    for (size_t p = 0; p < 2; ++p) /* three pixels from each base */
        for (size_t s = 0; s < 2; ++s)
            for (size_t d = 0; d < 4; ++d)
                for (size_t b = 0; b < 3; ++b) {
                    REQUIRE(!sn_probe_sampler(cl, 1, bases[p], seeds[s], dims[d], begins[b], N_MAX, 3 * N_MAX, three,
                                              err, sizeof err), "%s", err);
                    for (int px = 0; px < 3; ++px) {
                        const uint32_t *o = three + 4 * N_MAX * px;
                        for (int rep = 0; rep < 2; ++rep)
                            for (int m = 1; m <= M_MAX; ++m) {
                                int bad = net_failures(o + 4 * rep, (size_t)1 << m, m);
                                CHECK(bad == 0, "sobol: pixel %u seed %u set %u replicate %d from %u: %d of %d "
                                      "stratifications fail at 2^%d points", bases[p] + px, seeds[s], dims[d], rep,
                                      begins[b] + (uint32_t)rep, bad, m + 5, m);
                            }
                        size_t same = 0; /* the replicates are scrambled apart */
                        for (size_t i = 0; i < N_MAX / 2; ++i) same += o[8 * i] == o[8 * i + 4];
                        CHECK(same < N_MAX / 16, "sobol: replicates alike in %zu of %d points", same, N_MAX / 2);
                    }
                }
    printf("sobol: every replicate's first 2^m points and aligned blocks: stratified, (0,m,2)-nets, m <= %d\n", M_MAX);
    /* pixels and sets apart; coordinate 0 of set 1 against set 2 over the first 64 points of 512
     * pixels: the correlation of a random pairing, |r| ~ 1/sqrt(n) */
    REQUIRE(!sn_probe_sampler(cl, 1, 5, 0, 1, 0, N_MAX, N_MAX, out, err, sizeof err), "%s", err);
    REQUIRE(!sn_probe_sampler(cl, 1, 6, 0, 1, 0, N_MAX, N_MAX, other, err, sizeof err), "%s", err);
    size_t same = 0;
    for (size_t i = 0; i < 4 * N_MAX; ++i) same += out[i] == other[i];
    CHECK(same < N_MAX / 8, "sobol: pixels 5 and 6 alike in %zu values", same);
    double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    int n = 0;
    static uint32_t a[4 * 512 * 64], b[4 * 512 * 64];
    REQUIRE(!sn_probe_sampler(cl, 1, 0, 3, 1, 0, 64, 512 * 64, a, err, sizeof err), "%s", err);
    REQUIRE(!sn_probe_sampler(cl, 1, 0, 3, 2, 0, 64, 512 * 64, b, err, sizeof err), "%s", err);
    double mean_abs = 0; /* and each pixel's own correlation over its 64 points */
    for (int px = 0; px < 512; ++px) {
        double qx = 0, qy = 0, qxx = 0, qyy = 0, qxy = 0;
        for (int i = 0; i < 64; ++i) {
            double x = a[4 * (64 * px + i)] * 0x1p-24, y = b[4 * (64 * px + i)] * 0x1p-24;
            sx += x; sy += y; sxx += x * x; syy += y * y; sxy += x * y;
            qx += x; qy += y; qxx += x * x; qyy += y * y; qxy += x * y;
            ++n;
        }
        mean_abs += fabs((qxy / 64 - qx / 64 * qy / 64) / sqrt((qxx / 64 - qx * qx / 4096) * (qyy / 64 - qy * qy / 4096)));
    }
    mean_abs /= 512;
    printf("sobol: coordinate 0 of sets 1 and 2 over 64 points a pixel: mean |r| a pixel %.3f (random pairs: "
           "%.3f)\n", mean_abs, sqrt(2.0 / (M_PI * 63)));
    CHECK(mean_abs < 2 * sqrt(2.0 / (M_PI * 63)), "sobol: sets 1 and 2 correlated within pixels: mean |r| %.3f", mean_abs);
    double cov = sxy / n - sx / n * sy / n, r = cov / sqrt((sxx / n - sx / n * sx / n) * (syy / n - sy / n * sy / n));
    printf("sobol: correlation of coordinate 0 between sets 1 and 2: %.4f (n = %d)\n", r, n);
    CHECK(fabs(r) < 5.0 / sqrt((double)n), "sobol: sets 1 and 2 correlated: r = %.4f", r);
}

/* One render's raw sums and second sums (under sobol the odd samples' sums). */
static int render(const char *path, int lanes, unsigned ppl, uint32_t spl, uint32_t spp, uint64_t offset,
                  double **sums, double **sq)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    o.width = 40;
    o.height = 30;
    o.spp = spp;
    o.lanes = lanes;
    o.pixels_per_lane = ppl;
    o.samples_per_launch = spl;
    o.sampler = SN_SAMPLER_SOBOL;
    o.sample_offset = offset;
    o.sums = sums;
    o.squares = sq;
    SnImage img;
    if (th_render_file(path, &o, &img, NULL)) return -1;
    sn_image_free(&img);
    return 0;
}

static void check_bits(const char *path, const char *name, void *user)
{
    (void)user;
    static const int variants[][3] = {{1, 0, 0}, {4, 0, 0}, {8, 0, 0}, {16, 0, 0}, {16, 3, 4}, {16, 1, 1}, {8, 5, 5}};
    size_t n = 40 * 30 * 3;
    double *ref = NULL, *ref_sq = NULL;
    for (size_t v = 0; v < sizeof variants / sizeof *variants; ++v) {
        double *s = NULL, *q = NULL;
        REQUIRE(!render(path, variants[v][0], (unsigned)variants[v][1], (uint32_t)variants[v][2], 6, 0, &s, &q),
                "%s: sobol render failed", name);
        if (!ref) {
            ref = s;
            ref_sq = q;
            continue;
        }
        size_t diff = 0;
        for (size_t k = 0; k < n; ++k)
            diff += memcmp(&s[k], &ref[k], sizeof(double)) != 0 || memcmp(&q[k], &ref_sq[k], sizeof(double)) != 0;
        CHECK(diff == 0, "%s: sobol, %d lanes, %d pixels a lane, %d samples a launch: %zu of %zu sums differ from "
              "1 lane", name, variants[v][0], variants[v][1], variants[v][2], diff, n);
        free(s);
        free(q);
    }
    /* samples 0..2 and 3..5 rendered apart add up to 0..5 (to the rounding of two compensated sums) */
    double *a = NULL, *aq = NULL, *b = NULL, *bq = NULL;
    REQUIRE(!render(path, 0, 0, 0, 3, 0, &a, &aq) && !render(path, 0, 0, 0, 3, 3, &b, &bq), "%s: pieces", name);
    double worst = 0;
    for (size_t k = 0; k < n; ++k) {
        double e = fabs(a[k] + b[k] - ref[k]) + fabs(aq[k] + bq[k] - ref_sq[k]);
        double scale = fabs(ref[k]) + 1e-3;
        if (e / scale > worst) worst = e / scale;
    }
    printf("%-26s sobol: identical bits for every lane count and launch split; pieces add up to %.1e\n", name, worst);
    CHECK(worst < 1e-5, "%s: sobol: samples 0..2 + 3..5 differ from 0..5 by %.3g (relative)", name, worst);
    free(a); free(aq); free(b); free(bq);
    free(ref);
    free(ref_sq);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_sampler SCENES_DIR\n");
        return 2;
    }
    SnCl *cl = th_cl();
    check_independent(cl);
    check_sobol(cl);
    int count = th_for_each_scene(argv[1], check_bits, NULL);
    CHECK(count >= 7, "found only %d scenes", count);
    return th_exit_status();
}
