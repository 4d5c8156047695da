/* test_adaptive_plan.c — adaptive sampling's plan (host/adaptive.c) on synthetic images, no device:
 * a round's samples add up to its budget exactly; they go where the per-sample relative error is
 * larger, in proportion to it (the allocation that minimises relMSE), and fewer where samples
 * cost more, after the pixels that have more than their share are left out; a pixel's count is planned from its neighbours, never its
 * own samples (so its mean stays unbiased); a black image is split evenly; dark pixels among
 * noisy ones are not starved; the same image gives the same plan; an evenly noisy image gets a
 * uniform plan; and the ideal gain is mean(r^2)/mean(r)^2. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "adaptive.h"
#include "check.h"

#define W 32
#define H 16

/* An image of mean m everywhere, spp n, per-sample variance s2 (its variance of the mean s2/n). */
static void make(SnImage *img, double m, double s2, uint32_t n)
{
    CHECK(sn_image_alloc(img, W, H) == 0 && sn_image_alloc_var(img) == 0 && sn_image_alloc_spp(img) == 0, "alloc");
    for (size_t p = 0; p < (size_t)W * H; ++p) {
        for (int c = 0; c < 3; ++c) {
            img->rgb[3 * p + (size_t)c] = (float)m;
            img->var[3 * p + (size_t)c] = (float)(s2 / n);
        }
        img->spp[p] = n;
    }
}

static void set_pixel(SnImage *img, int x, int y, double m, double s2)
{
    size_t p = (size_t)y * W + (size_t)x;
    for (int c = 0; c < 3; ++c) {
        img->rgb[3 * p + (size_t)c] = (float)m;
        img->var[3 * p + (size_t)c] = (float)(s2 / img->spp[p]);
    }
}

static uint64_t total(const uint32_t *a)
{
    uint64_t t = 0;
    for (size_t p = 0; p < (size_t)W * H; ++p) t += a[p];
    return t;
}

int main(void)
{
    uint32_t add[W * H], again[W * H];
    const uint64_t npix = W * H;

    /* two halves: the left's per-sample relative variance 100x the right's, so its weight sqrt(q)
     * is 10x; after 16 spp and a budget of 16 more a pixel, the right's share (2 x 32 x 1/11 =
     * 5.8 spp) is below what it has: every sample goes left, 32 a pixel */
    SnImage img;
    make(&img, 1.0, 0.01, 16);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W / 2; ++x) set_pixel(&img, x, y, 1.0, 1.0);
    CHECK(sn_adaptive_plan(&img, NULL, 16 * npix, add, NULL) == 0, "plan");
    CHECK(total(add) == 16 * npix, "halves: %llu samples planned for a budget of %llu", (unsigned long long)total(add),
          (unsigned long long)(16 * npix));
    int far_ok = 1, near_ok = 1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            uint32_t a = add[y * W + x];
            if (x < W / 2 - 1) far_ok &= a >= 31 && a <= 33; /* off the border of the halves */
            if (x > W / 2) near_ok &= a == 0;
        }
    CHECK(far_ok, "the noisy half should get 32 a pixel (pixel 0: %u)", add[0]);
    CHECK(near_ok, "the quiet half should get none (pixel W-1: %u)", add[W - 1]);

    /* proportional: a budget large enough that both halves are short, targets 10:1 */
    CHECK(sn_adaptive_plan(&img, NULL, 400 * npix, add, NULL) == 0, "plan");
    {
        /* after = 416 a pixel; the left's target 2 x 416 x 10/11 = 756.4, the right's 75.6 */
        double left = add[H / 2 * W + 2] + 16.0, right = add[H / 2 * W + W - 3] + 16.0;
        CHECK(fabs(left / right - 10.0) < 0.1, "targets %.1f : %.1f, want 10 : 1", left, right);
        CHECK(total(add) == 400 * npix, "the budget exactly");
    }
    memcpy(again, add, sizeof add);
    CHECK(sn_adaptive_plan(&img, NULL, 400 * npix, add, NULL) == 0 && memcmp(again, add, sizeof add) == 0,
          "the same image gave another plan");
    sn_image_free(&img);

    /* a black image: no noise anywhere, every pixel alike */
    make(&img, 0.0, 0.0, 16);
    CHECK(sn_adaptive_plan(&img, NULL, 8 * npix, add, NULL) == 0, "plan");
    int even = 1;
    for (size_t p = 0; p < npix; ++p) even &= add[p] == 8;
    CHECK(even, "black image: pixel 0 got %u, want 8", add[0]);

    /* one noisy pixel among quiet ones: its 8 neighbours, whose weights see it, get the samples; a
     * far pixel gets the floor's share, not nothing; the pixel itself is planned from its
     * neighbours alone, so it gets what a quiet pixel gets */
    sn_image_free(&img);
    make(&img, 1.0, 0.0001, 16);
    set_pixel(&img, 10, 8, 1.0, 10.0);
    CHECK(sn_adaptive_plan(&img, NULL, 64 * npix, add, NULL) == 0, "plan");
    uint32_t hot = add[8 * W + 10], next = add[9 * W + 11], far = add[2 * W + 25];
    CHECK(far > 0 && next > 4 * far, "the noisy pixel's neighbour: %u, a far pixel: %u", next, far);
    CHECK(hot + 1 >= far && hot <= far + 1, "the noisy pixel itself: %u, a far pixel: %u", hot, far);
    CHECK(total(add) == 64 * npix, "the budget exactly");

    /* unbiased: a pixel's count does not depend on its own samples (only the rounding's carry,
     * +-1, sees them): change pixel (5, 5)'s mean and variance wildly, its count stays */
    sn_image_free(&img);
    make(&img, 0.3, 0.02, 16);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) set_pixel(&img, x, y, 0.1 + 0.05 * ((x * 7 + y * 3) % 11),
                      0.001 * (1 + (x * y) % 13) * (x < W / 2 ? 30 : 1)); /* uneven: a plan that adapts */
    CHECK(sn_adaptive_plan(&img, NULL, 40 * npix, add, NULL) == 0, "plan");
    set_pixel(&img, 5, 5, 9.0, 300.0);
    CHECK(sn_adaptive_plan(&img, NULL, 40 * npix, again, NULL) == 0, "plan");
    long d = (long)add[5 * W + 5] - (long)again[5 * W + 5];
    CHECK(labs(d) <= 1, "pixel (5, 5)'s count followed its own samples: %u -> %u", add[5 * W + 5], again[5 * W + 5]);
    CHECK(again[5 * W + 6] > add[5 * W + 6], "its neighbour's count did not follow them: %u -> %u", add[5 * W + 6],
          again[5 * W + 6]);

    /* a dark pixel (mean 0, no variance: no sample found the light) among noisy ones is not
     * starved: its neighbourhood's noise is its estimate */
    sn_image_free(&img);
    make(&img, 0.5, 0.05, 16);
    for (int y = 0; y < H; ++y)
        for (int x = W / 2; x < W; ++x) set_pixel(&img, x, y, 0.5, 0.0005);
    set_pixel(&img, 5, 5, 0.0, 0.0);
    CHECK(sn_adaptive_plan(&img, NULL, 16 * npix, add, NULL) == 0, "plan");
    CHECK(add[5 * W + 5] >= add[5 * W + 3] / 2, "dark pixel %u vs its noisy row %u", add[5 * W + 5], add[5 * W + 3]);

    /* evenly noisy: halves whose per-sample variances differ by 1.2x would gain 1.002 by a plan
     * in proportion; below SN_ADAPTIVE_MIN_GAIN the plan is uniform and says so, and the 10:1
     * halves above are not */
    sn_image_free(&img);
    make(&img, 1.0, 0.01, 16);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W / 2; ++x) set_pixel(&img, x, y, 1.0, 0.012);
    int flat = 0;
    CHECK(sn_adaptive_plan(&img, NULL, 8 * npix, add, &flat) == 0, "plan");
    even = 1;
    for (size_t p = 0; p < npix; ++p) even &= add[p] == 8;
    CHECK(flat && even, "evenly noisy: uniform %d, pixel 0 got %u, want 8", flat, add[0]);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W / 2; ++x) set_pixel(&img, x, y, 1.0, 1.0);
    CHECK(sn_adaptive_plan(&img, NULL, 8 * npix, add, &flat) == 0 && !flat, "10:1 halves: a uniform plan");

    /* cost: alike noise, but the left half's samples take 16 path segments each and the right's 1;
     * the weights sqrt(q / c) put 1/4 of the right's count on the left (the allocation that
     * minimises relMSE at equal time), gaining 1.36 at equal time: not flat */
    sn_image_free(&img);
    make(&img, 1.0, 1.0, 16);
    float seg[W * H];
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) seg[y * W + x] = (x < W / 2 ? 16.0f : 1.0f) * 16.0f;
    CHECK(sn_adaptive_plan(&img, seg, 400 * npix, add, &flat) == 0 && !flat, "costly half: a uniform plan");
    {
        double left = add[H / 2 * W + 2] + 16.0, right = add[H / 2 * W + W - 3] + 16.0;
        CHECK(fabs(left / right - 0.25) < 0.01, "targets %.1f : %.1f, want 1 : 4", left, right);
        CHECK(total(add) == 400 * npix, "the budget exactly");
    }

    /* the ideal gain: half the pixels with r = 1, half r = 3: mean(r^2) / mean(r)^2 = 5 / 4 */
    sn_image_free(&img);
    make(&img, 1.0, 1.0, 16);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W / 2; ++x) set_pixel(&img, x, y, 1.0, 9.0);
    double g = sn_adaptive_ideal_gain(&img, 16);
    /* b^2 + 0.01^2 in the denominators: 1.0001 for both, so the ratio is exact */
    CHECK(fabs(g - 1.25) < 1e-6, "ideal gain %.6f, want 1.25", g);
    sn_image_free(&img);
    return th_exit_status();
}
