/* test_compare.c — `snell compare` end to end on small synthetic images whose metrics are
 * worked out by hand below: the table and JSON, non-finite pixels, --threshold and --metric,
 * --diff, size and channel mismatches, unreadable files and usage errors. No OpenCL. */
#include <jansson.h>
#include <math.h>
#include <openexr.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "commands.h"
#include "harness.h"
#include "image.h"

static char out_text[65536], err_text[65536];

static void slurp(const char *path, char *buf, size_t cap)
{
    FILE *f = fopen(path, "r");
    size_t n = f ? fread(buf, 1, cap - 1, f) : 0;
    buf[n] = '\0';
    if (f) fclose(f);
}

/* Runs `snell compare ARGS...` in-process with stdout and stderr captured; returns its exit. */
static int run_compare(int argc, const char **args)
{
    char *argv[16];
    argv[0] = "compare";
    for (int i = 0; i < argc; ++i) argv[i + 1] = (char *)args[i];
    static const char *o, *e;
    if (!o) {
        o = th_path("stdout.txt");
        e = th_path("stderr.txt");
    }
    fflush(stdout);
    fflush(stderr);
    int so = dup(1), se = dup(2);
    if (!freopen(o, "w", stdout) || !freopen(e, "w", stderr)) abort();
    int rc = sn_cmd_compare(argc + 1, argv);
    fflush(stdout);
    fflush(stderr);
    dup2(so, 1);
    dup2(se, 2);
    close(so);
    close(se);
    slurp(o, out_text, sizeof out_text);
    slurp(e, err_text, sizeof err_text);
    return rc;
}

static void write_exr(const char *path, int w, int h, const float *rgb)
{
    SnImage img;
    char err[512];
    REQUIRE(!sn_image_alloc(&img, w, h), "out of memory");
    memcpy(img.rgb, rgb, sizeof(float) * 3 * (size_t)w * (size_t)h);
    SnImageMeta m;
    memset(&m, 0, sizeof m);
    m.spp = 1;
    REQUIRE(!sn_exr_write(path, &img, &m, err, sizeof err), "%s", err);
    sn_image_free(&img);
}

/* A one-channel (Y) scanline EXR, through the OpenEXR core API. */
static int write_y_only(const char *path, int w, int h)
{
    float *plane = calloc((size_t)w * (size_t)h, sizeof *plane);
    exr_context_t ctx = NULL;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    int part = 0, lpc = 1;
    exr_result_t rv = exr_start_write(&ctx, path, EXR_WRITE_FILE_DIRECTLY, &init);
    if (rv == EXR_ERR_SUCCESS) rv = exr_add_part(ctx, NULL, EXR_STORAGE_SCANLINE, &part);
    if (rv == EXR_ERR_SUCCESS) rv = exr_initialize_required_attr_simple(ctx, part, w, h, EXR_COMPRESSION_NONE);
    if (rv == EXR_ERR_SUCCESS) rv = exr_add_channel(ctx, part, "Y", EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1);
    if (rv == EXR_ERR_SUCCESS) rv = exr_write_header(ctx);
    if (rv == EXR_ERR_SUCCESS) rv = exr_get_scanlines_per_chunk(ctx, part, &lpc);
    exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
    int have = 0;
    for (int y = 0; y < h && rv == EXR_ERR_SUCCESS; y += lpc) {
        exr_chunk_info_t ci;
        rv = exr_write_scanline_chunk_info(ctx, part, y, &ci);
        if (rv == EXR_ERR_SUCCESS) rv = have ? exr_encoding_update(ctx, part, &ci, &enc) : exr_encoding_initialize(ctx, part, &ci, &enc);
        if (rv != EXR_ERR_SUCCESS) break;
        int first = !have;
        have = 1;
        enc.channels[0].encode_from_ptr = (const uint8_t *)(plane + (size_t)y * (size_t)w);
        enc.channels[0].user_pixel_stride = 4;
        enc.channels[0].user_line_stride = w * 4;
        enc.channels[0].user_data_type = EXR_PIXEL_FLOAT;
        enc.channels[0].user_bytes_per_element = 4;
        if (first) rv = exr_encoding_choose_default_routines(ctx, part, &enc);
        if (rv == EXR_ERR_SUCCESS) rv = exr_encoding_run(ctx, part, &enc);
    }
    if (have) exr_encoding_destroy(ctx, &enc);
    exr_result_t frv = exr_finish(&ctx);
    free(plane);
    return rv == EXR_ERR_SUCCESS && frv == EXR_ERR_SUCCESS ? 0 : -1;
}

static int near(double got, double want)
{
    return fabs(got - want) <= 1e-6 * fabs(want) + 1e-9;
}

static double num(json_t *o, const char *key)
{
    json_t *v = json_object_get(o, key);
    return json_is_number(v) ? json_number_value(v) : NAN;
}

#define CHECK_NUM(obj, key, want, what)                                                               \
    CHECK(near(num(obj, key), want), "%s: %s = %.9g, want %.9g", what, key, num(obj, key), (double)(want))

/* A = [(1, 0.5, 0), (0.25, 0.25, 0.25)], B = [(0.5, 0.5, 0.5), (0.25, 0.75, 0.25)], 2x1.
 * Differences a-b: pixel 0: 0.5, 0, -0.5; pixel 1: 0, -0.5, 0.
 *  overall: MSE = 3 * 0.25 / 6 = 0.125, RMSE = sqrt(0.125) = 0.35355339; MAE = 1.5 / 6 = 0.25;
 *   relMSE = (0.25/(0.25+1e-4) [R0] + 0.25/(0.25+1e-4) [B0] + 0.25/(0.5625+1e-4) [G1]) / 6
 *          = (0.99960016 + 0.99960016 + 0.44436544) / 6 = 0.40726096;
 *   max |a-b| = 0.5, first in row-major R,G,B order at (0,0); PSNR = 10 log10(1/0.125) = 9.0308999.
 *  R: RMSE sqrt(0.25/2) = 0.35355339, MAE 0.25, relMSE 0.99960016/2 = 0.49980008, max at (0,0);
 *  G: RMSE 0.35355339, MAE 0.25, relMSE 0.44436544/2 = 0.22218272, max 0.5 at (1,0);
 *  B: as R. */
static const float k_a[6] = {1.0f, 0.5f, 0.0f, 0.25f, 0.25f, 0.25f};
static const float k_b[6] = {0.5f, 0.5f, 0.5f, 0.25f, 0.75f, 0.25f};

static void test_hand_computed(void)
{
    const char *a = th_path("a.exr"), *b = th_path("b.exr");
    write_exr(a, 2, 1, k_a);
    write_exr(b, 2, 1, k_b);
    const char *args[] = {"--json", a, b};
    int rc = run_compare(3, args);
    CHECK(rc == 0, "compare --json: exit %d (%s)", rc, err_text);
    json_error_t je;
    json_t *o = json_loads(out_text, 0, &je);
    REQUIRE(o != NULL, "compare --json is not JSON: %s\n%s", je.text, out_text);
    const char *keys[] = {"rmse", "mae", "relmse", "max_abs", "psnr", "nonfinite_a", "nonfinite_b"};
    for (size_t i = 0; i < sizeof keys / sizeof *keys; ++i)
        CHECK(json_object_get(o, keys[i]) != NULL, "JSON lacks %s", keys[i]);
    CHECK_NUM(o, "rmse", 0.35355339059327373, "overall");
    CHECK_NUM(o, "mae", 0.25, "overall");
    CHECK_NUM(o, "relmse", (0.25 / 0.2501 * 2 + 0.25 / 0.5626) / 6, "overall");
    CHECK_NUM(o, "max_abs", 0.5, "overall");
    CHECK_NUM(o, "max_x", 0, "overall");
    CHECK_NUM(o, "max_y", 0, "overall");
    CHECK_NUM(o, "psnr", 10 * log10(8.0), "overall");
    CHECK_NUM(o, "nonfinite_a", 0, "overall");
    CHECK_NUM(o, "nonfinite_b", 0, "overall");
    CHECK_NUM(o, "pixels_compared", 2, "overall");
    json_t *ch = json_object_get(o, "channels");
    json_t *r = json_object_get(ch, "R"), *g = json_object_get(ch, "G"), *bl = json_object_get(ch, "B");
    CHECK(r && g && bl, "JSON lacks channels R, G, B");
    if (r && g && bl) {
        CHECK_NUM(r, "rmse", sqrt(0.125), "R");
        CHECK_NUM(r, "mae", 0.25, "R");
        CHECK_NUM(r, "relmse", 0.25 / 0.2501 / 2, "R");
        CHECK_NUM(g, "relmse", 0.25 / 0.5626 / 2, "G");
        CHECK_NUM(g, "max_x", 1, "G");
        CHECK_NUM(bl, "relmse", 0.25 / 0.2501 / 2, "B");
        CHECK_NUM(bl, "max_x", 0, "B");
        CHECK_NUM(bl, "psnr", 10 * log10(8.0), "B");
    }
    json_decref(o);

    /* the table: one row per channel and overall, with the same numbers */
    const char *args2[] = {a, b};
    rc = run_compare(2, args2);
    CHECK(rc == 0, "compare: exit %d (%s)", rc, err_text);
    CHECK(strstr(out_text, "overall") && strstr(out_text, "0.353553") && strstr(out_text, "0.407261")
              && strstr(out_text, "9.03") && strstr(out_text, "relmse") && strstr(out_text, "nonfinite A"),
          "table:\n%s", out_text);

    /* --threshold with each metric: exit 1 exactly when the metric is above X */
    struct { const char *metric, *x; int want; } t[] = {
        {"rmse", "0.35", 1}, {"rmse", "0.36", 0}, {"mae", "0.25", 0}, {"mae", "0.2499", 1},
        {"relmse", "0.4", 1}, {"relmse", "0.41", 0}, {"max_abs", "0.5", 0}, {"max_abs", "0.49", 1}};
    for (size_t i = 0; i < sizeof t / sizeof *t; ++i) {
        const char *args3[] = {"--metric", t[i].metric, "--threshold", t[i].x, a, b};
        rc = run_compare(6, args3);
        CHECK(rc == t[i].want, "--metric %s --threshold %s: exit %d, want %d (%s)", t[i].metric, t[i].x, rc,
              t[i].want, err_text);
        if (t[i].want)
            CHECK(strstr(err_text, "exceeds the threshold") && strchr(err_text, '\n') == strrchr(err_text, '\n'),
                  "threshold message: %s", err_text);
    }
    const char *args4[] = {"--threshold", "0.35", a, b}; /* default metric: rmse */
    CHECK(run_compare(4, args4) == 1, "default metric is not rmse");

    /* identical images: all zero, PSNR infinite (null in JSON) */
    const char *args5[] = {"--json", "--threshold", "0", a, a};
    rc = run_compare(5, args5);
    CHECK(rc == 0, "A vs A --threshold 0: exit %d", rc);
    o = json_loads(out_text, 0, &je);
    CHECK(o && num(o, "rmse") == 0 && json_is_null(json_object_get(o, "psnr")), "A vs A: %s", out_text);
    json_decref(o);

    /* --diff writes a PNG */
    const char *png = th_path("diff.png");
    const char *args6[] = {"--diff", png, a, b};
    rc = run_compare(4, args6);
    unsigned char magic[8] = {0};
    FILE *f = fopen(png, "rb");
    if (f) {
        if (fread(magic, 1, 8, f) != 8) magic[0] = 0;
        fclose(f);
    }
    CHECK(rc == 0 && memcmp(magic, "\x89PNG\r\n\x1a\n", 8) == 0, "--diff: exit %d, no PNG at %s", rc, png);
}

/* Non-finite values are counted per image and left out of the means. A gets NaN at pixel 1's G,
 * B gets +inf at pixel 0's B; compared: R0 (0.5), G0 (0), R1 (0), B1 (0):
 * MSE 0.25/4, RMSE 0.25, MAE 0.125, relMSE 0.99960016/4 = 0.24990004. */
static void test_nonfinite(void)
{
    float a[6], b[6];
    memcpy(a, k_a, sizeof a);
    memcpy(b, k_b, sizeof b);
    a[4] = NAN;
    b[2] = INFINITY;
    const char *pa = th_path("na.exr"), *pb = th_path("nb.exr");
    write_exr(pa, 2, 1, a);
    write_exr(pb, 2, 1, b);
    const char *args[] = {"--json", pa, pb};
    int rc = run_compare(3, args);
    CHECK(rc == 0, "non-finite compare: exit %d (%s)", rc, err_text);
    json_error_t je;
    json_t *o = json_loads(out_text, 0, &je);
    CHECK(o != NULL, "not JSON: %s", out_text);
    if (o) {
        CHECK_NUM(o, "rmse", 0.25, "non-finite");
        CHECK_NUM(o, "mae", 0.125, "non-finite");
        CHECK_NUM(o, "relmse", 0.25 / 0.2501 / 4, "non-finite");
        CHECK_NUM(o, "nonfinite_a", 1, "non-finite");
        CHECK_NUM(o, "nonfinite_b", 1, "non-finite");
        CHECK_NUM(o, "pixels_compared", 0, "non-finite");
        json_t *ch = json_object_get(o, "channels");
        CHECK_NUM(json_object_get(ch, "G"), "nonfinite_a", 1, "G");
        CHECK_NUM(json_object_get(ch, "G"), "nonfinite_b", 0, "G");
        CHECK_NUM(json_object_get(ch, "B"), "nonfinite_b", 1, "B");
        CHECK_NUM(json_object_get(ch, "R"), "nonfinite_a", 0, "R");
        json_decref(o);
    }
    /* a threshold check fails on non-finite pixels in A even when the metric is within it */
    const char *args2[] = {"--threshold", "10", pa, pb};
    rc = run_compare(4, args2);
    CHECK(rc == 1 && strstr(err_text, "non-finite"), "non-finite A under --threshold: exit %d (%s)", rc, err_text);
    /* ... and both the table and the error give that reason, not "rmse 0.25 exceeds 10" */
    CHECK(strstr(out_text, "threshold: 1 non-finite pixel in A: the check fails (rmse 0.25 is within the threshold 10)")
              && !strstr(out_text, "exceeds"),
          "non-finite A: the table's threshold line: %s", out_text);
    CHECK(strstr(err_text, "1 non-finite pixel in A: the check fails") && !strstr(err_text, "exceeds")
              && strchr(err_text, '\n') == strrchr(err_text, '\n'),
          "non-finite A: the message: %s", err_text);
    const char *args2b[] = {"--threshold", "0.1", pa, pb}; /* above it too: both reasons */
    rc = run_compare(4, args2b);
    CHECK(rc == 1 && strstr(err_text, "rmse 0.25 exceeds the threshold 0.1, and 1 non-finite pixel in A"),
          "non-finite A above the threshold: exit %d (%s)", rc, err_text);
    const char *args3[] = {"--threshold", "10", pb, pa}; /* B's non-finite values do not fail it */
    rc = run_compare(4, args3);
    CHECK(rc == 1, "swapped: A = nb.exr also has a non-finite pixel: exit %d", rc);

    /* nothing comparable: every value of A non-finite -> metrics null, threshold fails */
    float all_nan[6] = {NAN, NAN, NAN, NAN, NAN, NAN};
    const char *pn = th_path("nan.exr");
    write_exr(pn, 2, 1, all_nan);
    const char *args4[] = {"--json", pn, pb};
    rc = run_compare(3, args4);
    o = json_loads(out_text, 0, &je);
    CHECK(rc == 0 && o && json_is_null(json_object_get(o, "rmse")) && num(o, "nonfinite_a") == 2,
          "all-NaN A: exit %d: %s", rc, out_text);
    json_decref(o);
    const char *args5[] = {"--threshold", "1", pn, pb};
    rc = run_compare(4, args5);
    CHECK(rc == 1 && strstr(err_text, "rmse cannot be computed (no value is finite in both images), and 2 non-finite "
                                      "pixels in A: the check fails") && !strstr(err_text, "exceeds"),
          "all-NaN A under --threshold: exit %d (%s)", rc, err_text);
}

static void test_errors(void)
{
    const char *a = th_path("a.exr"), *tall = th_path("tall.exr"), *y = th_path("y.exr");
    float px[6] = {0};
    write_exr(tall, 1, 2, px);
    const char *args[] = {a, tall};
    int rc = run_compare(2, args);
    CHECK(rc == 1 && strstr(err_text, "sizes differ") && strstr(err_text, "2x1") && strstr(err_text, "1x2")
              && strstr(err_text, a) && strstr(err_text, tall) && strchr(err_text, '\n') == strrchr(err_text, '\n'),
          "size mismatch: exit %d: %s", rc, err_text);
    CHECK(out_text[0] == '\0', "size mismatch printed a table: %s", out_text);

    if (write_y_only(y, 2, 1) == 0) {
        const char *args2[] = {a, y};
        rc = run_compare(2, args2);
        CHECK(rc == 1 && strstr(err_text, y) && strstr(err_text, "missing channels R G B"),
              "Y-only B: exit %d: %s", rc, err_text);
    } else {
        CHECK(0, "could not write the Y-only fixture");
    }
    const char *missing = th_path("missing.exr");
    const char *args3[] = {missing, a};
    rc = run_compare(2, args3);
    CHECK(rc == 1 && strstr(err_text, missing), "missing file: exit %d: %s", rc, err_text);
    const char *txt = th_path("stdout.txt"); /* exists, not an EXR */
    const char *args4[] = {a, txt};
    rc = run_compare(2, args4);
    CHECK(rc == 1 && strstr(err_text, "not an OpenEXR file"), "text file: exit %d: %s", rc, err_text);

    const char *usage[][3] = {{a, NULL, NULL}, {"--bogus", a, a}, {"--threshold", "x", a},
                              {"--metric", "psnr", a}, {a, a, a}};
    int nargs[] = {1, 3, 3, 3, 3};
    for (int i = 0; i < 5; ++i) {
        const char *args5[5] = {usage[i][0], usage[i][1], usage[i][2], a, a};
        int n = nargs[i] + (i == 2 || i == 3 ? 2 : 0);
        rc = run_compare(n, args5);
        CHECK(rc == 2, "usage case %d: exit %d, want 2 (%s)", i, rc, err_text);
    }
    /* --metric chooses what --threshold tests: alone it changes nothing, and a warning says so */
    const char *metric_only[] = {"--metric", "mae", a, a};
    rc = run_compare(4, metric_only);
    CHECK(rc == 0 && strstr(err_text, "warning: --metric has no effect without --threshold"),
          "--metric without --threshold: exit %d: %s", rc, err_text);
    const char *help[] = {"--help"};
    rc = run_compare(1, help);
    CHECK(rc == 0 && strstr(out_text, "usage: snell compare"), "--help: exit %d", rc);
}

int main(void)
{
    th_temp_dir("compare");
    test_hand_computed();
    test_nonfinite();
    test_errors();
    th_remove_temp_dir();
    return th_exit_status();
}
