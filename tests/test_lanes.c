/* test_lanes.c — the packet kernel changes nothing but speed: for every bundled scene the image's
 * bits (the raw per-pixel sums, and the sums of squares behind its variance) are the same whether a work-item traces 1, 4, 8 or 16 paths at
 * once, whatever the pixels each lane traces in turn and however the samples are split into
 * launches; in double precision for 1 and 8 lanes. Lane slots prove each width really ran: with one
 * lane every slot is a path segment, with more some slots idle and their count is a multiple of the
 * width. Also: the packets' pixel column and row (camera.cl's pixel_xy, a float quotient and a
 * correction) are pix % width and pix / width exactly, up to images of 2^28 pixels. */
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "probe.h"
#include "random.h"

typedef struct {
    int lanes, use_double;
    unsigned pixels_per_lane;
    uint32_t samples_per_launch;
} Variant;

static int render(const char *path, const Variant *v, double **sums, double **squares, uint64_t *segments,
                  uint64_t *slots)
{
    TestRender o = TEST_RENDER_DEFAULTS;
    o.width = 40; /* 1200 pixels: the last packet of 16 is partly past the image */
    o.height = 30;
    o.spp = 6;
    o.use_double = v->use_double;
    o.lanes = v->lanes;
    o.pixels_per_lane = v->pixels_per_lane;
    o.samples_per_launch = v->samples_per_launch;
    o.sums = sums;
    o.squares = squares;
    o.segments = segments;
    o.slots = slots;
    SnImage img;
    if (th_render_file(path, &o, &img, NULL)) return -1;
    sn_image_free(&img);
    return 0;
}

static void check_scene(const char *path, const char *name, int with_double)
{
    static const Variant variants[] = {
        {1, 0, 0, 0}, {4, 0, 0, 0}, {8, 0, 0, 0}, {16, 0, 0, 0},
        {16, 0, 3, 4}, /* 3 pixels a lane, launches of 4 + 2 samples */
        {16, 0, 1, 1}, /* one pixel a lane, one sample a launch */
        {1, 1, 0, 0}, {8, 1, 0, 0}, {8, 1, 5, 5},
    };
    size_t nv = sizeof variants / sizeof *variants;
    double *ref[2] = {NULL, NULL}, *ref_sq[2] = {NULL, NULL};
    size_t n = 40 * 30 * 3;
    for (size_t i = 0; i < nv; ++i) {
        const Variant *v = &variants[i];
        if (v->use_double && !with_double) continue;
        double *sums = NULL, *squares = NULL;
        uint64_t segments = 0, slots = 0;
        REQUIRE(!render(path, v, &sums, &squares, &segments, &slots), "%s: render with %d lanes (%s) failed", name,
                v->lanes, v->use_double ? "double" : "float");
        if (v->lanes == 1)
            CHECK(slots == segments, "%s: 1 lane: %llu slots for %llu segments", name, (unsigned long long)slots,
                  (unsigned long long)segments);
        else
            CHECK(slots > segments && slots % (uint64_t)v->lanes == 0,
                  "%s: %d lanes: %llu slots for %llu segments (not a %d-lane kernel)", name, v->lanes,
                  (unsigned long long)slots, (unsigned long long)segments, v->lanes);
        double **r = &ref[v->use_double];
        if (!*r) {
            *r = sums;
            ref_sq[v->use_double] = squares;
            size_t nonzero = 0; /* the squares are there: a scene's image is not all black */
            for (size_t k = 0; k < n; ++k) nonzero += squares[k] > 0.0;
            CHECK(nonzero > 0, "%s: no sum of squares is non-zero", name);
            continue;
        }
        size_t diff = 0, diff_sq = 0;
        for (size_t k = 0; k < n; ++k) diff += memcmp(&sums[k], &(*r)[k], sizeof(double)) != 0;
        for (size_t k = 0; k < n; ++k) diff_sq += memcmp(&squares[k], &ref_sq[v->use_double][k], sizeof(double)) != 0;
        CHECK(diff_sq == 0, "%s: %s, %d lanes, %u pixels a lane, %u samples a launch: %zu of %zu sums of squares "
              "differ from 1 lane", name, v->use_double ? "double" : "float", v->lanes, v->pixels_per_lane,
              v->samples_per_launch, diff_sq, n);
        CHECK(diff == 0, "%s: %s, %d lanes, %u pixels a lane, %u samples a launch: %zu of %zu sums differ from 1 lane",
              name, v->use_double ? "double" : "float", v->lanes, v->pixels_per_lane, v->samples_per_launch, diff, n);
        printf("%-26s %-6s %2d lanes, %u pixels/lane, %u samples/launch: %s (occupancy %.1f%%)\n", name,
               v->use_double ? "double" : "float", v->lanes, v->pixels_per_lane, v->samples_per_launch,
               diff || diff_sq ? "DIFFERENT" : "identical bits", 100.0 * (double)segments / (double)(slots ? slots : 1));
        free(sums);
        free(squares);
    }
    for (int k = 0; k < 2; ++k) {
        free(ref[k]);
        free(ref_sq[k]);
    }
}

/* pixel_xy against integer division: every index of the first rows and at each row's end, and
 * random ones up to the largest image (16384 x 16384, or 2^28 pixels for narrow ones), for widths
 * where the float quotient is exact, inexact, and far off (width 1, indices near 2^24 and 2^28);
 * rows below 2^24 so that the float read-back is exact. */
static void check_pixel_xy(SnCl *cl, int use_double)
{
    static const uint32_t widths[] = {1, 2, 3, 7, 16, 63, 64, 97, 333, 640, 1920, 4097, 16383, 16384};
    enum { N = 4096 };
    uint32_t *pix = malloc(N * sizeof *pix);
    double *out = malloc(2 * N * sizeof *out);
    uint64_t rng = 0x5eed;
    char err[512];
    REQUIRE(pix && out, "out of memory");
    for (size_t k = 0; k < sizeof widths / sizeof *widths; ++k) {
        uint32_t w = widths[k];
        uint64_t npix = w >= 16 ? (uint64_t)w * 16384u : (1u << 24) - 1u; /* rows below 2^24 */
        if (npix > (1u << 28)) npix = 1u << 28;
        size_t n = 0;
        for (uint32_t p = 0; p < 3 * w + 5 && n < 1024; ++p) pix[n++] = p;
        for (uint32_t y = 1; y < 64 && n + 2 < 2048; ++y) { /* around each row's first pixel */
            pix[n++] = y * w - 1;
            pix[n++] = y * w;
        }
        pix[n++] = (uint32_t)(npix - 1);
        pix[n++] = (uint32_t)(npix - w);
        while (n < N) pix[n++] = (uint32_t)(th_splitmix(&rng) * (double)npix);
        REQUIRE(!sn_probe_pixel(cl, use_double, pix, n, w, out, err, sizeof err), "%s", err);
        size_t bad = 0;
        for (size_t i = 0; i < n; ++i)
            if (out[2 * i] != (double)(pix[i] % w) || out[2 * i + 1] != (double)(pix[i] / w)) {
                if (!bad)
                    fprintf(stderr, "  pixel %u of width %u: (%.0f, %.0f), expected (%u, %u)\n", pix[i], w, out[2 * i],
                            out[2 * i + 1], pix[i] % w, pix[i] / w);
                ++bad;
            }
        CHECK(bad == 0, "pixel_xy (%s): %zu of %zu indices wrong at width %u", use_double ? "double" : "float", bad, n,
              w);
    }
    free(pix);
    free(out);
}

static void scene(const char *path, const char *name, void *user)
{
    (void)user;
    check_scene(path, name, 1);
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: test_lanes SCENES_DIR BENCH_SCENES_DIR\n");
        return 2;
    }
    SnCl *cl = th_cl();
    check_pixel_xy(cl, 0);
    if (cl->has_fp64) check_pixel_xy(cl, 1);
    int count = th_for_each_scene(argv[1], scene, NULL) + th_for_each_scene(argv[2], scene, NULL);
    CHECK(count >= 9, "found only %d scenes", count);
    return th_exit_status();
}
