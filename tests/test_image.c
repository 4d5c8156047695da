/* test_image.c — host/image.c: EXR round trips (bit-exact, every float class, odd sizes,
 * metadata), reading files written by other means (half, tiled, offset data windows, extra or
 * missing channels, via the OpenEXR core API directly), error paths and atomicity, PNG values.
 * Exits 0 on success; prints each failure and exits 1 otherwise. */
#include <dirent.h>
#include <limits.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openexr.h>

#include "harness.h"
#include "image.h"
#include "random.h"

static const char *g_dir;

static void path_in_dir(char *out, size_t cap, const char *name)
{
    snprintf(out, cap, "%s/%s", g_dir, name);
}

static int file_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* A leftover PATH.tmp.<pid> would mean a writer did not clean up. */
static int temp_files_in(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (strstr(e->d_name, ".tmp.")) ++n;
    closedir(d);
    return n;
}

static uint64_t g_rng = 0x9E3779B97F4A7C15ull;
static uint32_t rand_u32(void) { return (uint32_t)(th_xorshift(&g_rng) >> 16); }

static float from_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

/* ---- SnImage ------------------------------------------------------------------------------ */

static void test_alloc(void)
{
    SnImage img;
    CHECK(sn_image_alloc(&img, 0, 4) == -1, "0 width accepted");
    CHECK(sn_image_alloc(&img, 4, -1) == -1, "negative height accepted");
    CHECK(sn_image_alloc(&img, INT_MAX, INT_MAX) == -1, "overflowing size accepted");
    CHECK(img.rgb == NULL && img.width == 0, "failed alloc left a non-empty image");
    CHECK(sn_image_alloc(&img, 3, 2) == 0, "3x2 alloc failed");
    int zero = 1;
    for (int i = 0; i < 18; ++i) zero &= img.rgb[i] == 0.0f;
    CHECK(zero && img.width == 3 && img.height == 2, "alloc not zeroed / wrong size");
    sn_image_free(&img);
    CHECK(img.rgb == NULL && img.width == 0, "free did not reset");
    sn_image_free(&img); /* twice is harmless */
}

/* ---- EXR round trips ---------------------------------------------------------------------- */

/* Every float class appears: both zeros, denormals, extremes, infinities and NaNs with
 * payloads (quiet, signalling, negative); the rest is random bits, or a smooth ramp so the
 * ZIP path compresses (random bits make it store chunks raw). */
static void fill_pattern(SnImage *img, int smooth)
{
    static const uint32_t specials[] = {
        0x00000000u, 0x80000000u, 0x00000001u, 0x807fffffu, 0x00800000u, 0x7f7fffffu,
        0xff7fffffu, 0x7f800000u, 0xff800000u, 0x7fc00000u, 0x7f800001u, 0xffc00001u,
        0x7fffffffu, 0x3f800000u, 0xbf800000u, 0x4b800001u,
    };
    const size_t n = (size_t)img->width * (size_t)img->height * 3;
    for (size_t i = 0; i < n; ++i) {
        if (i < sizeof specials / sizeof specials[0])
            img->rgb[i] = from_bits(specials[i]);
        else if (smooth)
            img->rgb[i] = (float)(i % 97) * 0.125f - 3.0f;
        else
            img->rgb[i] = from_bits(rand_u32());
    }
}

static void test_roundtrip_size(int w, int h, int smooth)
{
    char path[600];
    char err[512] = "";
    path_in_dir(path, sizeof path, "rt.exr");
    SnImage img, back;
    if (sn_image_alloc(&img, w, h) != 0) {
        CHECK(0, "alloc %dx%d", w, h);
        return;
    }
    fill_pattern(&img, smooth);
    int rc = sn_exr_write(path, &img, NULL, err, sizeof err);
    CHECK(rc == 0, "write %dx%d: %s", w, h, err);
    SnImageMeta meta;
    memset(&meta, 0x5a, sizeof meta);
    rc = sn_exr_read(path, &back, &meta, err, sizeof err);
    CHECK(rc == 0, "read %dx%d: %s", w, h, err);
    if (rc == 0) {
        CHECK(back.width == w && back.height == h, "size %dx%d came back %dx%d", w, h, back.width,
              back.height);
        if (back.width == w && back.height == h) {
            size_t n = (size_t)w * (size_t)h * 3, bad = n;
            for (size_t i = 0; i < n && bad == n; ++i)
                if (memcmp(&img.rgb[i], &back.rgb[i], sizeof(float)) != 0) bad = i;
            if (bad != n) {
                uint32_t u0, u1;
                memcpy(&u0, &img.rgb[bad], 4);
                memcpy(&u1, &back.rgb[bad], 4);
                CHECK(0, "%dx%d value %zu: wrote 0x%08x read 0x%08x", w, h, bad, u0, u1);
            }
        }
        CHECK(meta.has_snell == 0 && meta.spp == 0 && meta.version[0] == '\0' && meta.seed == 0,
              "file without snell attributes read as having them");
    }
    CHECK(temp_files_in(g_dir) == 0, "temp file left after writing %dx%d", w, h);
    sn_image_free(&img);
    sn_image_free(&back);
}

static void test_roundtrips(void)
{
    test_roundtrip_size(1, 1, 0);
    test_roundtrip_size(7, 3, 0);
    test_roundtrip_size(513, 2, 0);
    test_roundtrip_size(5, 37, 0);   /* three 16-line ZIP chunks, the last partial */
    test_roundtrip_size(64, 40, 1);  /* compressible: chunks stored compressed */
    test_roundtrip_size(33, 16, 1);  /* exactly one chunk */
}

/* 1 if the file's header carries the attribute, 0 if not, -1 if unreadable (core API). */
static int has_attr(const char *path, const char *name)
{
    exr_context_t ctx = NULL;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    if (exr_start_read(&ctx, path, &init) != EXR_ERR_SUCCESS) return -1;
    const exr_attribute_t *a = NULL;
    int found = exr_get_attribute_by_name(ctx, 0, name, &a) == EXR_ERR_SUCCESS && a;
    exr_finish(&ctx);
    return found;
}

static void test_meta(void)
{
    char path[600], err[512] = "";
    path_in_dir(path, sizeof path, "meta.exr");
    SnImage img, back;
    CHECK(sn_image_alloc(&img, 2, 2) == 0, "alloc");
    SnImageMeta m, r;
    memset(&m, 0, sizeof m);
    m.spp = (1ull << 40) + 3;
    m.sample_offset = 123456789012ull;
    m.seed = 0xFFFFFFFFu;
    m.seconds = 12.375;
    snprintf(m.version, sizeof m.version, "0.1.0-test");
    memset(m.scene, 'a', sizeof m.scene - 1); /* a full-width hash */
    m.scene[sizeof m.scene - 1] = '\0';
    m.scene[0] = 'f';
    snprintf(m.precision, sizeof m.precision, "double");
    CHECK(sn_exr_write(path, &img, &m, err, sizeof err) == 0, "write: %s", err);
    CHECK(sn_exr_read(path, &back, &r, err, sizeof err) == 0, "read: %s", err);
    CHECK(r.has_snell == 1, "has_snell not set");
    CHECK(r.spp == m.spp, "spp %llu", (unsigned long long)r.spp);
    CHECK(r.sample_offset == m.sample_offset, "sampleOffset %llu",
          (unsigned long long)r.sample_offset);
    CHECK(r.seed == m.seed, "seed %u", (unsigned)r.seed);
    CHECK(r.seconds == m.seconds, "seconds %g", r.seconds);
    CHECK(strcmp(r.version, m.version) == 0, "version '%s'", r.version);
    CHECK(strcmp(r.scene, m.scene) == 0, "scene '%s'", r.scene);
    CHECK(strcmp(r.precision, m.precision) == 0, "precision '%s'", r.precision);
    sn_image_free(&back);

    /* empty strings are omitted and read back empty; spp 0 still marks a snell file */
    memset(&m, 0, sizeof m);
    m.seed = 7;
    CHECK(sn_exr_write(path, &img, &m, err, sizeof err) == 0, "write: %s", err);
    memset(&r, 0x5a, sizeof r);
    CHECK(sn_exr_read(path, &back, &r, err, sizeof err) == 0, "read: %s", err);
    CHECK(r.has_snell == 1 && r.spp == 0 && r.seed == 7, "has_snell %d spp %llu seed %u",
          r.has_snell, (unsigned long long)r.spp, (unsigned)r.seed);
    CHECK(r.version[0] == '\0' && r.scene[0] == '\0' && r.precision[0] == '\0',
          "absent strings not empty");
    sn_image_free(&back);
    CHECK(has_attr(path, "snell:seed") == 1, "snell:seed not in the header");
    CHECK(has_attr(path, "snell:version") == 0 && has_attr(path, "snell:scene") == 0,
          "empty string attributes were written, not omitted");

    /* meta may be NULL on read */
    CHECK(sn_exr_read(path, &back, NULL, err, sizeof err) == 0, "read with NULL meta: %s", err);
    sn_image_free(&back);
    sn_image_free(&img);
}

/* Issue 14: the variance layer (variance.R/G/B) and snell:estRMSE/estRelMSE round-trip exactly; an
 * image without the layer reads back without it (and without estimates). */
static void test_variance_layer(void)
{
    char path[600], err[512] = "";
    path_in_dir(path, sizeof path, "var.exr");
    SnImage img, back;
    CHECK(sn_image_alloc(&img, 5, 3) == 0 && sn_image_alloc_var(&img) == 0, "alloc");
    for (int i = 0; i < 5 * 3 * 3; ++i) {
        img.rgb[i] = 0.25f * (float)i;
        img.var[i] = 1e-3f * (float)(i * i) + 1e-9f;
    }
    SnImageMeta m, r;
    memset(&m, 0, sizeof m);
    m.spp = 16;
    m.has_est = 1;
    m.est_rmse = 0.0123456789;
    m.est_relmse = 4.5e-5;
    CHECK(sn_exr_write(path, &img, &m, err, sizeof err) == 0, "write: %s", err);
    CHECK(sn_exr_read(path, &back, &r, err, sizeof err) == 0, "read: %s", err);
    CHECK(back.var != NULL, "no variance layer read back");
    if (back.var && back.rgb) {
        CHECK(memcmp(back.rgb, img.rgb, 5 * 3 * 3 * sizeof(float)) == 0, "RGB changed");
        CHECK(memcmp(back.var, img.var, 5 * 3 * 3 * sizeof(float)) == 0, "variance changed");
    }
    CHECK(r.has_est && r.est_rmse == m.est_rmse && r.est_relmse == m.est_relmse, "estimates %d %g %g", r.has_est,
          r.est_rmse, r.est_relmse);
    sn_image_free(&back);
    free(img.var);
    img.var = NULL;
    m.has_est = 0;
    CHECK(sn_exr_write(path, &img, &m, err, sizeof err) == 0, "write without the layer: %s", err);
    CHECK(sn_exr_read(path, &back, &r, err, sizeof err) == 0, "read: %s", err);
    CHECK(back.var == NULL && !r.has_est, "a layer or estimates appeared");
    sn_image_free(&back);
    sn_image_free(&img);
}

static void test_overwrite(void)
{
    char path[600], err[512] = "";
    path_in_dir(path, sizeof path, "over.exr");
    SnImage a, b, back;
    CHECK(sn_image_alloc(&a, 4, 4) == 0 && sn_image_alloc(&b, 3, 5) == 0, "alloc");
    b.rgb[0] = 42.0f;
    CHECK(sn_exr_write(path, &a, NULL, err, sizeof err) == 0, "first write: %s", err);
    CHECK(sn_exr_write(path, &b, NULL, err, sizeof err) == 0, "overwrite: %s", err);
    CHECK(sn_exr_read(path, &back, NULL, err, sizeof err) == 0, "read: %s", err);
    CHECK(back.width == 3 && back.height == 5 && back.rgb && back.rgb[0] == 42.0f,
          "overwrite did not replace the file");
    CHECK(temp_files_in(g_dir) == 0, "temp file left after overwrite");
    sn_image_free(&a);
    sn_image_free(&b);
    sn_image_free(&back);
}

/* ---- reading foreign files ---------------------------------------------------------------- */

/* Writes a fixture with the core API directly: planar channel buffers of each channel's own
 * type (uint16_t half bits or float), scanline or tiled (4x4), data window at (ox, oy). */
typedef struct {
    const char *name;
    exr_pixel_type_t type;
    const void *plane; /* w*h values, row-major */
} FixtureChan;

static int write_fixture(const char *path, int w, int h, int ox, int oy, int tiled,
                         exr_compression_t comp, const FixtureChan *chans, int nch)
{
    exr_context_t ctx = NULL;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    int part = 0;
    exr_result_t rv = exr_start_write(&ctx, path, EXR_WRITE_FILE_DIRECTLY, &init);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_add_part(ctx, NULL, tiled ? EXR_STORAGE_TILED : EXR_STORAGE_SCANLINE, &part);
    if (rv == EXR_ERR_SUCCESS) rv = exr_initialize_required_attr_simple(ctx, part, w, h, comp);
    exr_attr_box2i_t dw;
    dw.min.x = ox;
    dw.min.y = oy;
    dw.max.x = ox + w - 1;
    dw.max.y = oy + h - 1;
    if (rv == EXR_ERR_SUCCESS) rv = exr_set_data_window(ctx, part, &dw);
    if (rv == EXR_ERR_SUCCESS && tiled)
        rv = exr_set_tile_descriptor(ctx, part, 4, 4, EXR_TILE_ONE_LEVEL, EXR_TILE_ROUND_DOWN);
    for (int c = 0; c < nch && rv == EXR_ERR_SUCCESS; ++c)
        rv = exr_add_channel(ctx, part, chans[c].name, chans[c].type, EXR_PERCEPTUALLY_LOGARITHMIC,
                             1, 1);
    if (rv == EXR_ERR_SUCCESS) rv = exr_write_header(ctx);

    exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
    int have = 0, nx = tiled ? (w + 3) / 4 : 1, ny = 0, lpc = 1;
    if (rv == EXR_ERR_SUCCESS && !tiled) rv = exr_get_scanlines_per_chunk(ctx, part, &lpc);
    ny = tiled ? (h + 3) / 4 : (h + lpc - 1) / lpc;
    for (int ty = 0; ty < ny && rv == EXR_ERR_SUCCESS; ++ty)
        for (int tx = 0; tx < nx && rv == EXR_ERR_SUCCESS; ++tx) {
            exr_chunk_info_t ci;
            int px = 0, py = 0;
            if (tiled) {
                rv = exr_write_tile_chunk_info(ctx, part, tx, ty, 0, 0, &ci);
                px = tx * 4;
                py = ty * 4;
            } else {
                rv = exr_write_scanline_chunk_info(ctx, part, oy + ty * lpc, &ci);
                py = ci.start_y - oy;
            }
            if (rv == EXR_ERR_SUCCESS)
                rv = have ? exr_encoding_update(ctx, part, &ci, &enc)
                          : exr_encoding_initialize(ctx, part, &ci, &enc);
            if (rv != EXR_ERR_SUCCESS) break;
            int first = !have;
            have = 1;
            for (int c = 0; c < enc.channel_count; ++c) {
                const FixtureChan *fc = NULL;
                for (int k = 0; k < nch; ++k)
                    if (strcmp(chans[k].name, enc.channels[c].channel_name) == 0) fc = &chans[k];
                if (!fc) return -1;
                int bpe = fc->type == EXR_PIXEL_HALF ? 2 : 4;
                const size_t at = ((size_t)py * (size_t)w + (size_t)px) * (size_t)bpe;
                enc.channels[c].encode_from_ptr = (const uint8_t *)fc->plane + at;
                enc.channels[c].user_pixel_stride = bpe;
                enc.channels[c].user_line_stride = w * bpe;
                enc.channels[c].user_data_type = (uint16_t)fc->type;
                enc.channels[c].user_bytes_per_element = (int16_t)bpe;
            }
            if (first) rv = exr_encoding_choose_default_routines(ctx, part, &enc);
            if (rv == EXR_ERR_SUCCESS) rv = exr_encoding_run(ctx, part, &enc);
        }
    if (have) exr_encoding_destroy(ctx, &enc);
    exr_result_t frv = exr_finish(&ctx);
    return (rv == EXR_ERR_SUCCESS && frv == EXR_ERR_SUCCESS) ? 0 : -1;
}

/* Half bit patterns and the floats they are exactly. */
static const uint16_t k_half_bits[] = {0x0000, 0x3c00, 0xc000, 0x3800, 0x7c00,
                                       0xfc00, 0x0001, 0x7bff, 0x3555, 0x7e00};
static const float k_half_vals[] = {0.0f,      1.0f,          -2.0f,   0.5f, INFINITY,
                                    -INFINITY, 5.9604645e-08f, 65504.0f, 0.333251953125f, NAN};
#define N_HALF ((int)(sizeof k_half_bits / sizeof k_half_bits[0]))

static int half_index(int x, int y, int c) { return (x + 3 * y + 4 * c) % N_HALF; }

static int same_value(float got, float want)
{
    return isnan(want) ? isnan(got) : got == want;
}

/* R, G, B in half (planes built from k_half_bits), plus an extra A channel the reader skips. */
static void test_half_fixture(int tiled, exr_compression_t comp, int ox, int oy)
{
    enum { W = 10, H = 7 };
    static uint16_t planes[4][W * H];
    for (int c = 0; c < 4; ++c)
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) planes[c][y * W + x] = k_half_bits[half_index(x, y, c)];
    const FixtureChan chans[4] = {{"R", EXR_PIXEL_HALF, planes[0]},
                                  {"G", EXR_PIXEL_HALF, planes[1]},
                                  {"B", EXR_PIXEL_HALF, planes[2]},
                                  {"A", EXR_PIXEL_HALF, planes[3]}};
    char path[600], err[512] = "";
    path_in_dir(path, sizeof path, "half.exr");
    REQUIRE(write_fixture(path, W, H, ox, oy, tiled, comp, chans, 4) == 0,
            "could not write half fixture (tiled %d comp %d)", tiled, (int)comp);
    SnImage img;
    int rc = sn_exr_read(path, &img, NULL, err, sizeof err);
    CHECK(rc == 0, "half fixture (tiled %d comp %d): %s", tiled, (int)comp, err);
    if (rc != 0) return;
    CHECK(img.width == W && img.height == H, "half fixture size %dx%d", img.width, img.height);
    int bad = 0;
    for (int y = 0; y < H && !bad; ++y)
        for (int x = 0; x < W && !bad; ++x)
            for (int c = 0; c < 3 && !bad; ++c) {
                float got = img.rgb[((size_t)y * W + x) * 3 + c];
                float want = k_half_vals[half_index(x, y, c)];
                if (!same_value(got, want)) {
                    CHECK(0, "half fixture (tiled %d) pixel %d,%d ch %d: got %g want %g", tiled, x,
                          y, c, got, want);
                    bad = 1;
                }
            }
    sn_image_free(&img);
}

/* Float RGB, tiled, with a partial last tile column and row. */
static void test_float_tiled_fixture(void)
{
    enum { W = 9, H = 6 };
    static float planes[3][W * H];
    for (int c = 0; c < 3; ++c)
        for (int i = 0; i < W * H; ++i) planes[c][i] = (float)(i * 3 + c) * 0.25f - 1.0f;
    const FixtureChan chans[3] = {{"B", EXR_PIXEL_FLOAT, planes[2]},
                                  {"G", EXR_PIXEL_FLOAT, planes[1]},
                                  {"R", EXR_PIXEL_FLOAT, planes[0]}};
    char path[600], err[512] = "";
    path_in_dir(path, sizeof path, "tiled.exr");
    REQUIRE(write_fixture(path, W, H, 2, 3, 1, EXR_COMPRESSION_ZIP, chans, 3) == 0,
            "could not write float tiled fixture");
    SnImage img;
    int rc = sn_exr_read(path, &img, NULL, err, sizeof err);
    CHECK(rc == 0, "float tiled fixture: %s", err);
    if (rc != 0) return;
    int bad = 0;
    for (int i = 0; i < W * H && !bad; ++i)
        for (int c = 0; c < 3 && !bad; ++c)
            if (img.rgb[(size_t)i * 3 + c] != planes[c][i]) {
                CHECK(0, "tiled value %d ch %d: got %g want %g", i, c, img.rgb[(size_t)i * 3 + c],
                      planes[c][i]);
                bad = 1;
            }
    sn_image_free(&img);
}

static void test_missing_channels(void)
{
    static float plane[4 * 2];
    char path[600], err[512] = "";
    path_in_dir(path, sizeof path, "y.exr");
    const FixtureChan y_only[1] = {{"Y", EXR_PIXEL_FLOAT, plane}};
    SnImage img = {1, 1, NULL, NULL, NULL, NULL};
    REQUIRE(write_fixture(path, 4, 2, 0, 0, 0, EXR_COMPRESSION_NONE, y_only, 1) == 0, "could not write Y fixture");
    CHECK(sn_exr_read(path, &img, NULL, err, sizeof err) == -1, "Y-only file read");
    CHECK(strstr(err, path) && strstr(err, "missing channels R G B") && strstr(err, "Y"), "message: %s", err);
    CHECK(img.rgb == NULL && img.width == 0, "failed read left an image");

    const FixtureChan rg[2] = {{"R", EXR_PIXEL_FLOAT, plane}, {"G", EXR_PIXEL_FLOAT, plane}};
    REQUIRE(write_fixture(path, 4, 2, 0, 0, 0, EXR_COMPRESSION_NONE, rg, 2) == 0, "could not write RG fixture");
    CHECK(sn_exr_read(path, &img, NULL, err, sizeof err) == -1, "R,G file read");
    CHECK(strstr(err, "missing channel B"), "message: %s", err);
}

/* ---- error paths -------------------------------------------------------------------------- */

static void write_bytes(const char *path, const void *data, size_t n)
{
    FILE *f = fopen(path, "wb");
    REQUIRE(f, "cannot write %s", path);
    if (n) fwrite(data, 1, n, f);
    fclose(f);
}

static void test_read_errors(void)
{
    char path[600], err[512] = "";
    SnImage img;
    SnImageMeta meta;

    path_in_dir(path, sizeof path, "does-not-exist.exr");
    CHECK(sn_exr_read(path, &img, &meta, err, sizeof err) == -1, "missing file read");
    CHECK(strstr(err, path) && strstr(err, "No such file or directory"), "message: %s", err);

    path_in_dir(path, sizeof path, "text.exr");
    write_bytes(path, "hello, not an image\n", 20);
    CHECK(sn_exr_read(path, &img, &meta, err, sizeof err) == -1, "text file read");
    CHECK(strstr(err, path) && strstr(err, "not an OpenEXR file"), "message: %s", err);
    CHECK(img.rgb == NULL && meta.has_snell == 0, "failed read left data");

    path_in_dir(path, sizeof path, "empty.exr");
    write_bytes(path, "", 0);
    CHECK(sn_exr_read(path, &img, &meta, err, sizeof err) == -1, "empty file read");
    CHECK(strstr(err, "not an OpenEXR file"), "message: %s", err);

    CHECK(sn_exr_read(g_dir, &img, &meta, err, sizeof err) == -1, "directory read");
    CHECK(strstr(err, g_dir) != NULL, "message: %s", err);

    /* a truncated EXR: the magic is right, the data is not all there */
    SnImage big;
    CHECK(sn_image_alloc(&big, 64, 64) == 0, "alloc");
    fill_pattern(&big, 0);
    path_in_dir(path, sizeof path, "trunc.exr");
    CHECK(sn_exr_write(path, &big, NULL, err, sizeof err) == 0, "write: %s", err);
    struct stat st;
    if (stat(path, &st) == 0) {
        CHECK(truncate(path, st.st_size / 2) == 0, "truncate");
        int rc = sn_exr_read(path, &img, &meta, err, sizeof err);
        CHECK(rc == -1, "truncated file read as a %dx%d image", img.width, img.height);
        CHECK(rc == 0 || (strstr(err, path) && !strchr(err, '\n')), "message: %s", err);
        sn_image_free(&img);
        CHECK(truncate(path, 40) == 0, "truncate");
        rc = sn_exr_read(path, &img, &meta, err, sizeof err);
        CHECK(rc == -1, "header-truncated file read");
        sn_image_free(&img);
    }
    sn_image_free(&big);
}

static void test_write_errors(void)
{
    char path[600], tmp[700], err[512] = "";
    SnImage img;
    CHECK(sn_image_alloc(&img, 3, 3) == 0, "alloc");

    path_in_dir(path, sizeof path, "no-such-dir/x.exr");
    CHECK(sn_exr_write(path, &img, NULL, err, sizeof err) == -1, "write into missing dir");
    CHECK(strstr(err, path) && strstr(err, "No such file or directory") && !strchr(err, '\n'),
          "message: %s", err);
    CHECK(!file_exists(path), "file appeared");
    CHECK(sn_png_write(path, &img, 0.0, err, sizeof err) == -1, "png into missing dir");
    CHECK(strstr(err, path) && strstr(err, "No such file or directory"), "message: %s", err);

    /* the rename fails (the final name is a directory): the temp file must go */
    path_in_dir(path, sizeof path, "a-directory.exr");
    mkdir(path, 0777);
    snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid());
    CHECK(sn_exr_write(path, &img, NULL, err, sizeof err) == -1, "write over a directory");
    CHECK(strstr(err, path) != NULL, "message: %s", err);
    CHECK(!file_exists(tmp), "temp file left after a failed rename");
    CHECK(sn_png_write(path, &img, 0.0, err, sizeof err) == -1, "png over a directory");
    CHECK(!file_exists(tmp), "png temp file left after a failed rename");
    rmdir(path);

    /* an existing file survives a failed write intact */
    path_in_dir(path, sizeof path, "keep.exr");
    img.rgb[0] = 7.0f;
    CHECK(sn_exr_write(path, &img, NULL, err, sizeof err) == 0, "write: %s", err);
    SnImage bad = {3, 3, NULL, NULL, NULL, NULL};
    CHECK(sn_exr_write(path, &bad, NULL, err, sizeof err) == -1, "NULL pixels accepted");
    CHECK(strstr(err, path) != NULL, "message: %s", err);
    SnImage back;
    CHECK(sn_exr_read(path, &back, NULL, err, sizeof err) == 0 && back.rgb[0] == 7.0f,
          "earlier file damaged: %s", err);
    sn_image_free(&back);

    CHECK(temp_files_in(g_dir) == 0, "temp files left");
    sn_image_free(&img);
}

/* A write that fails part-way through the stream (as on a full disk): RLIMIT_FSIZE makes
 * writes past 2000 bytes fail with EFBIG. Neither the final name nor the temp file may stay. */
static void test_write_fails_midway(void)
{
    char path[600], png[600], err[512] = "";
    path_in_dir(path, sizeof path, "too-big.exr");
    path_in_dir(png, sizeof png, "too-big.png");
    SnImage img;
    REQUIRE(sn_image_alloc(&img, 64, 64) == 0, "out of memory");
    fill_pattern(&img, 0); /* random bits: ~49 KB, stored raw */
    static uint8_t noise[64 * 64 * 3];
    for (size_t i = 0; i < sizeof noise; ++i) noise[i] = (uint8_t)rand_u32(); /* incompressible */

    struct rlimit old;
    REQUIRE(getrlimit(RLIMIT_FSIZE, &old) == 0, "getrlimit");
    struct rlimit small = old;
    small.rlim_cur = 2000;
    void (*old_handler)(int) = signal(SIGXFSZ, SIG_IGN); /* EFBIG instead of a signal */
    if (setrlimit(RLIMIT_FSIZE, &small) != 0) {
        signal(SIGXFSZ, old_handler);
        return;
    }
    int exr_rc = sn_exr_write(path, &img, NULL, err, sizeof err);
    char exr_err[512];
    snprintf(exr_err, sizeof exr_err, "%s", err);
    int png_rc = sn_png_write_rgb8(png, 64, 64, noise, err, sizeof err);
    setrlimit(RLIMIT_FSIZE, &old);
    signal(SIGXFSZ, old_handler);

    CHECK(exr_rc == -1, "EXR write past the size limit succeeded");
    CHECK(strstr(exr_err, path) && strstr(exr_err, "File too large"), "message: %s", exr_err);
    CHECK(png_rc == -1, "PNG write past the size limit succeeded");
    CHECK(strstr(err, png) && strstr(err, "File too large"), "message: %s", err);
    CHECK(!file_exists(path) && !file_exists(png), "partial file under the final name");
    CHECK(temp_files_in(g_dir) == 0, "temp file left after a failed write");
    sn_image_free(&img);
}

/* ---- PNG ---------------------------------------------------------------------------------- */

static void check_png(const char *name, const float *in, const uint8_t *want, int n, double ev)
{
    char path[600], err[512] = "";
    path_in_dir(path, sizeof path, name);
    SnImage img;
    REQUIRE(sn_image_alloc(&img, n, 1) == 0, "out of memory");
    for (int i = 0; i < n; ++i) { /* R carries the value; G 0, and B 1 after exposure */
        img.rgb[i * 3 + 0] = in[i];
        img.rgb[i * 3 + 1] = 0.0f;
        img.rgb[i * 3 + 2] = (float)pow(2.0, -ev);
    }
    CHECK(sn_png_write(path, &img, ev, err, sizeof err) == 0, "png write: %s", err);
    sn_image_free(&img);

    unsigned char sig[8] = {0};
    FILE *f = fopen(path, "rb");
    if (f) {
        CHECK(fread(sig, 1, 8, f) == 8, "short png");
        fclose(f);
    }
    static const unsigned char png_sig[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    CHECK(memcmp(sig, png_sig, 8) == 0, "%s: no PNG signature", name);

    int w = 0, h = 0;
    uint8_t *rgb = NULL;
    REQUIRE(th_png_read(path, &w, &h, &rgb) == 0, "%s: libpng cannot decode it", name);
    CHECK(w == n && h == 1, "%s: decoded size %dx%d", name, w, h);
    for (int i = 0; i < n && i < w; ++i) {
        CHECK(rgb[i * 3] == want[i], "%s: input %.9g at %+g EV gave %d, want %d", name,
              (double)in[i], ev, rgb[i * 3], want[i]);
        CHECK(rgb[i * 3 + 1] == 0 && rgb[i * 3 + 2] == 255, "%s: G/B %d %d", name, rgb[i * 3 + 1],
              rgb[i * 3 + 2]);
    }
    free(rgb);
}

static void test_png(void)
{
    /* 0.5 -> 1.055*0.5^(1/2.4)-0.055 = 0.73536 -> 187.52 -> 188; 0.18 -> 0.46138 -> 117.65 -> 118;
     * 0.0031308 (the knee) -> 0.040450 -> 10.31 -> 10; 0.001 (linear part) -> 0.01292 -> 3.29 -> 3;
     * 0.214 -> 0.49996 -> 127.49 -> 127 (just under a half); values past 1, NaN, negatives and
     * infinities clamp. */
    const float in[] = {0.0f,  1.0f,  0.5f,  0.0031308f, 0.18f,     0.001f,
                        0.214f, 2.0f, -1.0f, NAN,        INFINITY, -INFINITY};
    const uint8_t want[] = {0, 255, 188, 10, 118, 3, 127, 255, 0, 0, 255, 0};
    check_png("values.png", in, want, (int)(sizeof in / sizeof in[0]), 0.0);

    /* +1 EV doubles: 0.25 -> 0.5, 0.09 -> 0.18, 0.5 -> 1 */
    const float in2[] = {0.25f, 0.09f, 0.5f, 0.0f};
    const uint8_t want2[] = {188, 118, 255, 0};
    check_png("exposure.png", in2, want2, 4, 1.0);

    /* -2 EV quarters: 2 -> 0.5 */
    const float in3[] = {2.0f, 4.0f};
    const uint8_t want3[] = {188, 255};
    check_png("exposure-neg.png", in3, want3, 2, -2.0);

    /* shared 8-bit writer: bytes go through untouched */
    char path[600], err[512] = "";
    path_in_dir(path, sizeof path, "raw.png");
    const uint8_t raw[2 * 2 * 3] = {1, 2, 3, 4, 5, 6, 250, 251, 252, 0, 128, 255};
    CHECK(sn_png_write_rgb8(path, 2, 2, raw, err, sizeof err) == 0, "rgb8 write: %s", err);
    int w = 0, h = 0;
    uint8_t *got = NULL;
    REQUIRE(th_png_read(path, &w, &h, &got) == 0 && w == 2 && h == 2, "rgb8 decode");
    CHECK(memcmp(got, raw, sizeof raw) == 0, "rgb8 bytes changed (row order?)");
    free(got);
    CHECK(temp_files_in(g_dir) == 0, "png temp files left");
}

/* ---- driver ------------------------------------------------------------------------------- */

/* A 64x16 chunk (from a real render) whose zlib output is exactly as long as its packed pixels:
 * OpenEXR <= 3.4.7 would store the zlib bytes where readers expect raw ones (upstream #2306). */
static void test_zip_equal_size_chunk(const char *fixture)
{
    SnImage img, back;
    char path[600], err[512] = "";
    REQUIRE(sn_image_alloc(&img, 64, 16) == 0, "out of memory");
    FILE *f = fopen(fixture, "rb");
    size_t got = f ? fread(img.rgb, sizeof(float), 64 * 16 * 3, f) : 0;
    if (f) fclose(f);
    REQUIRE(got == 64 * 16 * 3, "cannot read the fixture %s", fixture);
    path_in_dir(path, sizeof path, "zip_equal.exr");
    int rc = sn_exr_write(path, &img, NULL, err, sizeof err);
    CHECK(rc == 0, "write: %s", err);
    if (rc == 0 && sn_exr_read(path, &back, NULL, err, sizeof err) == 0) {
        size_t bad = 0;
        for (size_t i = 0; i < 64 * 16 * 3; ++i) bad += memcmp(&img.rgb[i], &back.rgb[i], sizeof(float)) != 0;
        CHECK(bad == 0, "zlib-equal-size chunk: %zu of %d values came back different", bad, 64 * 16 * 3);
        sn_image_free(&back);
    } else {
        CHECK(0, "read back: %s", err);
    }
    sn_image_free(&img);
}

int main(int argc, char **argv)
{
    g_dir = th_temp_dir("image");

    test_alloc();
    test_roundtrips();
    test_meta();
    test_variance_layer();
    test_overwrite();
    test_half_fixture(0, EXR_COMPRESSION_NONE, -3, 5);
    test_half_fixture(0, EXR_COMPRESSION_PIZ, 0, 0);
    test_half_fixture(1, EXR_COMPRESSION_ZIP, 7, -2);
    test_float_tiled_fixture();
    test_missing_channels();
    test_read_errors();
    test_write_errors();
    test_write_fails_midway();
    test_png();
    if (argc > 1) test_zip_equal_size_chunk(argv[1]);

    th_remove_temp_dir();
    return th_exit_status();
}
