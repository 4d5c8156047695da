/* test_metrics.c — host/metrics.c against values worked by hand on tiny images: per-channel and
 * pooled error, non-finite exclusion and counting, size mismatch, and the diff PNG's colours.
 * Exits 0 on success; prints each failure and exits 1 otherwise. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "harness.h"
#include "metrics.h"

static int near(double got, double want)
{
    if (isinf(want)) return got == want;
    return fabs(got - want) <= 1e-12 * fmax(1.0, fabs(want));
}

#define CHECK_NEAR(got, want)                                                                  \
    CHECK(near((got), (want)), "%s = %.17g, want %.17g", #got, (double)(got), (double)(want))

static SnImage make(int w, int h, const float *v)
{
    SnImage img;
    REQUIRE(sn_image_alloc(&img, w, h) == 0, "out of memory");
    memcpy(img.rgb, v, sizeof(float) * (size_t)w * (size_t)h * 3);
    return img;
}

/* Two pixels, a against reference b:
 *   a (1, 0.5, 0) (0.25, 0, 2)      b (0.5, 0.5, 0) (0.25, 1, 1)
 *   R: d = 0.5, 0   sum d^2 = 0.25  sum |d| = 0.5  rel = 0.25/(0.25+1e-4)
 *   G: d = 0, -1    sum d^2 = 1     sum |d| = 1    rel = 1/(1+1e-4)
 *   B: d = 0, 1     sum d^2 = 1     sum |d| = 1    rel = 1/(1+1e-4)
 * each channel's means over 2 values, the pooled ones over 6. */
static void test_hand_values(void)
{
    const float va[] = {1.0f, 0.5f, 0.0f, 0.25f, 0.0f, 2.0f};
    const float vb[] = {0.5f, 0.5f, 0.0f, 0.25f, 1.0f, 1.0f};
    SnImage a = make(2, 1, va), b = make(2, 1, vb);
    SnMetrics m;
    char err[256] = "";
    CHECK(sn_metrics_compute(&a, &b, &m, err, sizeof err) == 0, "compute: %s", err);

    const double rel_r = 0.25 / 0.2501, rel_1 = 1.0 / 1.0001;
    CHECK_NEAR(m.ch[0].rmse, sqrt(0.125));
    CHECK_NEAR(m.ch[0].mae, 0.25);
    CHECK_NEAR(m.ch[0].relmse, rel_r / 2.0);
    CHECK_NEAR(m.ch[0].max_abs, 0.5);
    CHECK(m.ch[0].max_x == 0 && m.ch[0].max_y == 0, "R max at %d,%d", m.ch[0].max_x, m.ch[0].max_y);
    CHECK_NEAR(m.ch[0].psnr, 10.0 * log10(8.0));

    for (int c = 1; c < 3; ++c) {
        CHECK_NEAR(m.ch[c].rmse, sqrt(0.5));
        CHECK_NEAR(m.ch[c].mae, 0.5);
        CHECK_NEAR(m.ch[c].relmse, rel_1 / 2.0);
        CHECK_NEAR(m.ch[c].max_abs, 1.0);
        CHECK(m.ch[c].max_x == 1 && m.ch[c].max_y == 0, "ch %d max at %d,%d", c, m.ch[c].max_x,
              m.ch[c].max_y);
        CHECK_NEAR(m.ch[c].psnr, 10.0 * log10(2.0));
        CHECK(m.ch[c].nonfinite_a == 0 && m.ch[c].nonfinite_b == 0, "ch %d non-finite counts", c);
    }
    CHECK_NEAR(m.overall.rmse, sqrt(2.25 / 6.0));
    CHECK_NEAR(m.overall.mae, 2.5 / 6.0);
    CHECK_NEAR(m.overall.relmse, (rel_r + 2.0 * rel_1) / 6.0);
    CHECK_NEAR(m.overall.max_abs, 1.0);
    CHECK(m.overall.max_x == 1 && m.overall.max_y == 0, "overall max at %d,%d", m.overall.max_x,
          m.overall.max_y);
    CHECK_NEAR(m.overall.psnr, 10.0 * log10(6.0 / 2.25));
    CHECK(m.pixels_compared == 2, "pixels_compared %ld", m.pixels_compared);
    CHECK(m.overall.nonfinite_a == 0 && m.overall.nonfinite_b == 0, "overall non-finite counts");

    /* the max's position is a row/column, not a flat index: put it on row 1 of a 1x2 image */
    SnImage c = make(1, 2, va), d = make(1, 2, vb);
    CHECK(sn_metrics_compute(&c, &d, &m, err, sizeof err) == 0, "compute: %s", err);
    CHECK(m.ch[1].max_x == 0 && m.ch[1].max_y == 1, "1x2 G max at %d,%d", m.ch[1].max_x,
          m.ch[1].max_y);

    /* identical images: zero error, PSNR +inf */
    CHECK(sn_metrics_compute(&a, &a, &m, err, sizeof err) == 0, "compute: %s", err);
    CHECK(m.overall.rmse == 0.0 && m.overall.mae == 0.0 && m.overall.relmse == 0.0,
          "identical images have error");
    CHECK(isinf(m.overall.psnr) && m.overall.psnr > 0, "identical PSNR %g", m.overall.psnr);
    CHECK(isinf(m.ch[2].psnr) && m.ch[2].psnr > 0, "identical B PSNR %g", m.ch[2].psnr);
    CHECK(m.overall.max_x == 0 && m.overall.max_y == 0, "identical max at %d,%d", m.overall.max_x,
          m.overall.max_y);

    sn_image_free(&a);
    sn_image_free(&b);
    sn_image_free(&c);
    sn_image_free(&d);
}

/* Three pixels: a's R is NaN at pixel 0, b's G is +inf at pixel 1, pixel 2 is clean.
 *   R compares pixels 1, 2: d = 0, 1      G compares 0, 2: d = 0, 1     B compares all: 0, 0, 1
 * so R and G have MSE 1/2, B 1/3, pooled 3/7; only pixel 2 is compared in full. */
static void test_nonfinite(void)
{
    const float va[] = {NAN, 1.0f, 1.0f, 1.0f, 1.0f, 1.0f, 2.0f, 2.0f, 2.0f};
    const float vb[] = {1.0f, 1.0f, 1.0f, 1.0f, INFINITY, 1.0f, 1.0f, 1.0f, 1.0f};
    SnImage a = make(3, 1, va), b = make(3, 1, vb);
    SnMetrics m;
    char err[256] = "";
    CHECK(sn_metrics_compute(&a, &b, &m, err, sizeof err) == 0, "compute: %s", err);
    CHECK_NEAR(m.ch[0].rmse, sqrt(0.5));
    CHECK_NEAR(m.ch[1].rmse, sqrt(0.5));
    CHECK_NEAR(m.ch[2].rmse, sqrt(1.0 / 3.0));
    CHECK_NEAR(m.ch[0].mae, 0.5);
    CHECK_NEAR(m.overall.rmse, sqrt(3.0 / 7.0));
    CHECK_NEAR(m.overall.mae, 3.0 / 7.0);
    CHECK(m.ch[0].nonfinite_a == 1 && m.ch[0].nonfinite_b == 0, "R counts %ld %ld",
          m.ch[0].nonfinite_a, m.ch[0].nonfinite_b);
    CHECK(m.ch[1].nonfinite_a == 0 && m.ch[1].nonfinite_b == 1, "G counts %ld %ld",
          m.ch[1].nonfinite_a, m.ch[1].nonfinite_b);
    CHECK(m.ch[2].nonfinite_a == 0 && m.ch[2].nonfinite_b == 0, "B counts");
    CHECK(m.overall.nonfinite_a == 1 && m.overall.nonfinite_b == 1, "overall counts %ld %ld",
          m.overall.nonfinite_a, m.overall.nonfinite_b);
    CHECK(m.pixels_compared == 1, "pixels_compared %ld", m.pixels_compared);
    CHECK(isfinite(m.overall.relmse) && isfinite(m.overall.psnr), "non-finite leaked into sums");

    /* a pixel non-finite in every channel of both images counts once per image */
    const float vc[] = {NAN, -INFINITY, NAN};
    SnImage c = make(1, 1, vc);
    CHECK(sn_metrics_compute(&c, &c, &m, err, sizeof err) == 0, "compute: %s", err);
    CHECK(m.overall.nonfinite_a == 1 && m.overall.nonfinite_b == 1, "all-bad counts %ld %ld",
          m.overall.nonfinite_a, m.overall.nonfinite_b);
    CHECK(isnan(m.overall.rmse) && isnan(m.overall.psnr) && isnan(m.ch[0].mae),
          "nothing compared should give NaN, got rmse %g", m.overall.rmse);
    CHECK(m.overall.max_x == -1 && m.overall.max_y == -1 && m.overall.max_abs == 0.0,
          "nothing compared: max at %d,%d", m.overall.max_x, m.overall.max_y);
    CHECK(m.pixels_compared == 0, "pixels_compared %ld", m.pixels_compared);

    sn_image_free(&a);
    sn_image_free(&b);
    sn_image_free(&c);
}

static void test_size_mismatch(void)
{
    const float v[6] = {0};
    SnImage a = make(2, 1, v), b = make(1, 2, v);
    SnMetrics m;
    char err[256] = "";
    CHECK(sn_metrics_compute(&a, &b, &m, err, sizeof err) == -1, "mismatched sizes compared");
    CHECK(strstr(err, "2x1") && strstr(err, "1x2") && !strchr(err, '\n'), "message: %s", err);
    err[0] = '\0';
    CHECK(sn_metrics_diff_png(&a, &b, "/nonexistent/never.png", err, sizeof err) == -1,
          "mismatched diff written");
    CHECK(strstr(err, "2x1") && strstr(err, "1x2"), "diff message: %s", err);
    SnImage empty = {0};
    CHECK(sn_metrics_compute(&a, &empty, &m, err, sizeof err) == -1, "empty image compared");
    sn_image_free(&a);
    sn_image_free(&b);
}

/* ---- diff PNG ----------------------------------------------------------------------------- */

static int is_rgb(const unsigned char *p, int r, int g, int b)
{
    return p[0] == r && p[1] == g && p[2] == b;
}

static void test_diff_png(const char *dir)
{
    char path[600], err[256] = "";
    snprintf(path, sizeof path, "%s/diff.png", dir);

    /* four pixels: no difference, half the top difference, the top one, a NaN. With three
     * finite differences the 99th percentile (nearest rank) is the largest. */
    const float va[] = {1, 1, 1, 1.25f, 1.25f, 1.25f, 1.5f, 1.5f, 1.5f, NAN, 1, 1};
    const float vb[] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
    SnImage a = make(4, 1, va), b = make(4, 1, vb);
    CHECK(sn_metrics_diff_png(&a, &b, path, err, sizeof err) == 0, "diff: %s", err);
    int w = 0, h = 0;
    uint8_t *px = NULL;
    REQUIRE(th_png_read(path, &w, &h, &px) == 0 && w == 4 && h == 1, "diff decode %dx%d", w, h);
    CHECK(is_rgb(px + 0, 68, 1, 84), "zero diff colour %d,%d,%d", px[0], px[1], px[2]);
    CHECK(is_rgb(px + 3, 33, 144, 140), "mid diff colour %d,%d,%d", px[3], px[4], px[5]);
    CHECK(is_rgb(px + 6, 253, 231, 37), "top diff colour %d,%d,%d", px[6], px[7], px[8]);
    CHECK(is_rgb(px + 9, 255, 0, 255), "non-finite colour %d,%d,%d", px[9], px[10], px[11]);
    free(px);
    sn_image_free(&a);
    sn_image_free(&b);

    /* the scale is the 99th percentile, not the max: one outlier of 10 among 98 of 0.1 and a 0
     * leaves 0.1 at the top of the ramp (scaled by the max it would sit near the bottom) */
    SnImage c, d;
    REQUIRE(sn_image_alloc(&c, 100, 1) == 0 && sn_image_alloc(&d, 100, 1) == 0, "out of memory");
    for (int i = 0; i < 100; ++i)
        for (int k = 0; k < 3; ++k) c.rgb[i * 3 + k] = i == 0 ? 0.0f : i == 99 ? 10.0f : 0.1f;
    CHECK(sn_metrics_diff_png(&c, &d, path, err, sizeof err) == 0, "diff: %s", err);
    REQUIRE(th_png_read(path, &w, &h, &px) == 0 && w == 100, "decode");
    CHECK(is_rgb(px + 0, 68, 1, 84), "zero colour %d,%d,%d", px[0], px[1], px[2]);
    CHECK(is_rgb(px + 150, 253, 231, 37), "p99 colour %d,%d,%d", px[150], px[151], px[152]);
    CHECK(is_rgb(px + 297, 253, 231, 37), "outlier colour %d,%d,%d", px[297], px[298], px[299]);
    free(px);

    /* identical images: everything the bottom colour, no division by zero */
    CHECK(sn_metrics_diff_png(&d, &d, path, err, sizeof err) == 0, "diff: %s", err);
    REQUIRE(th_png_read(path, &w, &h, &px) == 0 && w == 100, "decode");
    CHECK(is_rgb(px + 99 * 3, 68, 1, 84), "identical colour");
    free(px);
    sn_image_free(&c);
    sn_image_free(&d);

    snprintf(path, sizeof path, "%s/missing-dir/diff.png", dir);
    SnImage e = make(4, 1, vb);
    CHECK(sn_metrics_diff_png(&e, &e, path, err, sizeof err) == -1, "diff into missing dir");
    CHECK(strstr(err, path) && strstr(err, "No such file or directory"), "message: %s", err);
    sn_image_free(&e);
}

int main(void)
{
    const char *dir = th_temp_dir("metrics");

    test_hand_values();
    test_nonfinite();
    test_size_mismatch();
    test_diff_png(dir);

    char path[600];
    snprintf(path, sizeof path, "%s/diff.png", dir);
    unlink(path);
    CHECK(rmdir(dir) == 0, "%s not empty (temp file left?)", dir);
    return th_exit_status();
}
