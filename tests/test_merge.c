/* test_merge.c — merging partial renders without a device: sample-range sets (joins, overlaps,
 * the cap), snell:sampleRanges through an EXR file and back (and malformed ones refused), the
 * spp-weighted sums, and `snell merge` on hand-made images: weights by spp, the union of ranges,
 * refusals of files that are not parts of one render. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "commands.h"
#include "estimate.h"
#include "harness.h"
#include "merge.h"
#include "util.h"

static void test_ranges(void)
{
    static SnSampleRange set[SN_MAX_SAMPLE_RANGES];
    int n = 0;
    SnSampleRange clash;
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){10, 20}, NULL) == 0 && n == 1, "first range");
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){30, 40}, NULL) == 0 && n == 2, "disjoint range");
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){0, 5}, NULL) == 0 && n == 3 && set[0].begin == 0, "before");
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){5, 10}, NULL) == 0 && n == 2 && set[0].end == 20,
          "joins both neighbours: n %d, [%llu, %llu)", n, (unsigned long long)set[0].begin,
          (unsigned long long)set[0].end);
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){20, 25}, NULL) == 0 && n == 2 && set[0].end == 25, "joins left");
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){27, 30}, NULL) == 0 && n == 2 && set[1].begin == 27, "joins right");
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){7, 7}, NULL) == 0 && n == 2, "empty range is a no-op");
    /* every kind of overlap, and the clash reported */
    SnSampleRange bad[] = {{24, 26}, {26, 28}, {0, 1}, {39, 50}, {0, 100}, {12, 13}};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; ++i) {
        clash = (SnSampleRange){0, 0};
        int rc = sn_ranges_add(set, &n, bad[i], &clash);
        CHECK(rc == -1 && clash.end > bad[i].begin && clash.begin < bad[i].end, "overlap %zu: rc %d", i, rc);
    }
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){25, 27}, NULL) == 0 && n == 1 && set[0].begin == 0 &&
              set[0].end == 40, "the gap filled: one range [0, 40), got n %d", n);
    /* the cap */
    n = 0;
    for (int i = 0; i < SN_MAX_SAMPLE_RANGES; ++i)
        CHECK(sn_ranges_add(set, &n, (SnSampleRange){2 * (uint64_t)i, 2 * (uint64_t)i + 1}, NULL) == 0, "fill %d", i);
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){5000, 5001}, NULL) == -2, "past the cap");
    CHECK(sn_ranges_add(set, &n, (SnSampleRange){1, 2}, NULL) == 0 && n == SN_MAX_SAMPLE_RANGES - 1,
          "a join still fits at the cap");

    /* messages name a range by its first and last sample, as --help does (K..K+spp-1) */
    char text[64];
    sn_range_text((SnSampleRange){0, 8}, text, sizeof text);
    CHECK(strcmp(text, "0..7") == 0, "8 samples from 0: %s", text);
    sn_range_text((SnSampleRange){5, 6}, text, sizeof text);
    CHECK(strcmp(text, "5..5") == 0, "one sample: %s", text);
    sn_range_text((SnSampleRange){3, 3}, text, sizeof text);
    CHECK(strcmp(text, "none") == 0, "empty: %s", text);

    /* a header without snell:sampleRanges holds [sample_offset, +spp) */
    SnImageMeta *m = calloc(1, sizeof *m);
    m->spp = 8;
    m->sample_offset = 4;
    CHECK(sn_meta_ranges(m, set) == 1 && set[0].begin == 4 && set[0].end == 12, "derived range");
    CHECK(sn_meta_sample_end(m) == 12, "sample end");
    SnSampleRange two[2] = {{0, 3}, {100, 105}};
    sn_meta_set_ranges(m, two, 2);
    CHECK(m->spp == 8 && m->sample_offset == 0 && m->n_ranges == 2 && sn_meta_sample_end(m) == 105,
          "set ranges: spp %llu", (unsigned long long)m->spp);
    free(m);
}

/* Which setting keeps two headers apart, named in that order: size, max depth, integrator, seed,
 * precision, scene; a reference for converge compares only what changes the expected image. */
static void test_mismatch(void)
{
    SnImageMeta *a = calloc(1, sizeof *a), *b = calloc(1, sizeof *b);
    snprintf(a->scene, sizeof a->scene, "0123456789abcdef-4x3-d16");
    snprintf(a->precision, sizeof a->precision, "float");
    snprintf(a->integrator, sizeof a->integrator, "nee");
    a->max_depth = 16;
    a->seed = 7;
    char va[128], vb[128];
    const char *w;
    *b = *a;
    CHECK(sn_meta_mismatch(4, 3, a, 4, 3, b, 0, va, vb, sizeof va) == NULL, "equal headers differ");
    snprintf(b->integrator, sizeof b->integrator, "path");
    w = sn_meta_mismatch(4, 3, b, 4, 3, a, 0, va, vb, sizeof va);
    CHECK(w && strcmp(w, "integrator") == 0 && strcmp(va, "path") == 0 && strcmp(vb, "nee") == 0,
          "integrator: %s %s %s", w ? w : "NULL", va, vb);
    CHECK(sn_meta_mismatch(4, 3, b, 4, 3, a, 1, va, vb, sizeof va) == NULL, "same expectation: integrator ignored");
    *b = *a;
    b->max_depth = 5;
    snprintf(b->scene, sizeof b->scene, "0123456789abcdef-4x3-d5");
    w = sn_meta_mismatch(4, 3, b, 4, 3, a, 1, va, vb, sizeof va);
    CHECK(w && strcmp(w, "max depth") == 0 && strcmp(va, "5") == 0 && strcmp(vb, "16") == 0, "max depth: %s",
          w ? w : "NULL");
    *b = *a;
    b->seed = 8;
    snprintf(b->precision, sizeof b->precision, "double");
    w = sn_meta_mismatch(4, 3, b, 4, 3, a, 0, va, vb, sizeof va);
    CHECK(w && strcmp(w, "seed") == 0, "seed first: %s", w ? w : "NULL");
    CHECK(sn_meta_mismatch(4, 3, b, 4, 3, a, 1, va, vb, sizeof va) == NULL, "same expectation: seed, precision ignored");
    *b = *a;
    b->scene[0] = 'f';
    w = sn_meta_mismatch(4, 3, b, 4, 3, a, 1, va, vb, sizeof va);
    CHECK(w && strncmp(w, "scene (", 7) == 0, "scene: %s", w ? w : "NULL");
    /* an image from before snell:integrator: its identity was another hash */
    *b = *a;
    b->integrator[0] = '\0';
    b->max_depth = 0;
    w = sn_meta_mismatch(4, 3, b, 4, 3, a, 1, va, vb, sizeof va);
    CHECK(w && strstr(w, "older snell"), "an older header: %s", w ? w : "NULL");
    free(a);
    free(b);
}

static void fill(SnImage *img, float v)
{
    for (size_t i = 0; i < (size_t)img->width * img->height * 3; ++i) img->rgb[i] = v + 0.001f * (float)(i % 7);
}

/* Writes a w x h image of constant-ish value v with a header for the ranges. */
static void write_part(const char *name, int w, int h, float v, const SnSampleRange *r, int n, uint32_t seed,
                       const char *scene, const char *precision)
{
    SnImage img;
    SnImageMeta *m = calloc(1, sizeof *m);
    char err[512];
    CHECK(sn_image_alloc(&img, w, h) == 0 && m, "alloc");
    fill(&img, v);
    snprintf(m->scene, sizeof m->scene, "%s", scene);
    snprintf(m->precision, sizeof m->precision, "%s", precision);
    snprintf(m->version, sizeof m->version, "test");
    m->seed = seed;
    m->seconds = 1.5;
    sn_meta_set_ranges(m, r, n);
    CHECK(sn_exr_write(th_path(name), &img, m, err, sizeof err) == 0, "write %s: %s", name, err);
    sn_image_free(&img);
    free(m);
}

static int merge(const char *out, const char *a, const char *b, const char *c)
{
    char *argv[8];
    int argc = 0;
    argv[argc++] = "merge";
    argv[argc++] = "-q";
    argv[argc++] = "-o";
    argv[argc++] = (char *)th_path(out);
    argv[argc++] = (char *)th_path(a);
    if (b) argv[argc++] = (char *)th_path(b);
    if (c) argv[argc++] = (char *)th_path(c);
    argv[argc] = NULL;
    return sn_cmd_merge(argc, argv);
}

static void test_header_ranges(void)
{
    SnSampleRange r[3] = {{0, 5}, {2147483648ull, 2147483700ull}, {4000000000ull, 4000000001ull}};
    write_part("ranges.exr", 3, 2, 0.5f, r, 3, 7, "s1", "float");
    SnImage img;
    SnImageMeta *m = calloc(1, sizeof *m);
    char err[512];
    CHECK(sn_exr_read(th_path("ranges.exr"), &img, m, err, sizeof err) == 0, "read: %s", err);
    CHECK(m->n_ranges == 3 && m->spp == 5 + 52 + 1 && m->sample_offset == 0, "read back: n %d spp %llu",
          m->n_ranges, (unsigned long long)m->spp);
    for (int i = 0; i < 3 && m->n_ranges == 3; ++i)
        CHECK(m->ranges[i].begin == r[i].begin && m->ranges[i].end == r[i].end, "range %d", i);
    sn_image_free(&img);

    /* malformed: written valid, then the attribute's text patched in place (the header is not
     * compressed) to a same-length string that is garbage, does not add up to spp or overlaps */
    SnSampleRange two[2] = {{0, 5}, {10, 63}}; /* "0+5 10+53", spp 58 */
    const char *bad[] = {"0+5 10+54", "0+50 40+8", "10+53 0+5", "0+5 10+5x", "0+5  10+5", "0+5+10+53", "0x5 10+53"};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; ++i) {
        write_part("bad.exr", 3, 2, 0.5f, two, 2, 7, "s1", "float");
        size_t size = 0;
        char *bytes = sn_read_file(th_path("bad.exr"), &size, err, sizeof err);
        char *at = NULL;
        for (size_t k = 0; bytes && k + 9 <= size; ++k)
            if (memcmp(bytes + k, "0+5 10+53", 9) == 0) at = bytes + k;
        CHECK(at != NULL, "attribute text not found in the file");
        if (at) {
            memcpy(at, bad[i], 9);
            FILE *f = fopen(th_path("bad.exr"), "wb");
            CHECK(f && fwrite(bytes, 1, size, f) == size && fclose(f) == 0, "rewrite");
            CHECK(sn_exr_read(th_path("bad.exr"), &img, m, err, sizeof err) == 0, "read '%s': %s", bad[i], err);
            CHECK(m->n_ranges == -1, "'%s' accepted: %d ranges", bad[i], m->n_ranges);
            sn_image_free(&img);
            char *argv[] = {"merge", "-q", "-o", (char *)th_path("badout.exr"), (char *)th_path("bad.exr"), NULL};
            CHECK(sn_cmd_merge(5, argv) == 1, "merge took a malformed header '%s'", bad[i]);
        }
        free(bytes);
    }
    free(m);
}

static int file_exists(const char *name) { return access(th_path(name), F_OK) == 0; }

static void test_merge_command(void)
{
    SnSampleRange a[1] = {{0, 4}}, b[1] = {{4, 16}}, c[2] = {{16, 20}, {100, 104}};
    write_part("a.exr", 4, 3, 1.0f, a, 1, 7, "s1", "float");
    write_part("b.exr", 4, 3, 2.0f, b, 1, 7, "s1", "float");
    write_part("c.exr", 4, 3, 4.0f, c, 2, 7, "s1", "float");
    CHECK(merge("abc.exr", "c.exr", "a.exr", "b.exr") == 0, "merge a b c");
    SnImage img;
    SnImageMeta *m = calloc(1, sizeof *m);
    char err[512];
    CHECK(sn_exr_read(th_path("abc.exr"), &img, m, err, sizeof err) == 0, "read merged: %s", err);
    CHECK(m->spp == 24 && m->n_ranges == 2 && m->ranges[0].begin == 0 && m->ranges[0].end == 20 &&
              m->ranges[1].begin == 100 && m->ranges[1].end == 104 && m->seed == 7 && strcmp(m->scene, "s1") == 0,
          "merged header: spp %llu, %d ranges", (unsigned long long)m->spp, m->n_ranges);
    CHECK(m->seconds == 4.5, "seconds add up: %g", m->seconds);
    double worst = 0;
    for (size_t i = 0; i < 12 * 3; ++i) {
        double d = 0.001 * (double)(i % 7);
        double want = ((1.0 + d) * 4 + (2.0 + d) * 12 + (4.0 + d) * 8) / 24;
        double e = img.rgb[i] - want;
        if (e < 0) e = -e;
        if (e > worst) worst = e;
    }
    CHECK(worst < 1e-6, "weighted by spp: max error %g", worst);
    sn_image_free(&img);
    /* merged images merge again */
    SnSampleRange d[1] = {{20, 100}};
    write_part("d.exr", 4, 3, 0.0f, d, 1, 7, "s1", "float");
    CHECK(merge("all.exr", "abc.exr", "d.exr", NULL) == 0, "merge again");
    CHECK(sn_exr_read(th_path("all.exr"), &img, m, err, sizeof err) == 0 && m->n_ranges == 1 && m->spp == 104 &&
              m->ranges[0].end == 104, "one contiguous range 0..104: %d ranges", m->n_ranges);
    sn_image_free(&img);

    /* refusals: exit 1 and nothing written */
    SnSampleRange o[1] = {{3, 5}}, far[1] = {{200, 201}};
    write_part("overlap.exr", 4, 3, 1.0f, o, 1, 7, "s1", "float");
    write_part("size.exr", 3, 4, 1.0f, far, 1, 7, "s1", "float");
    write_part("scene.exr", 4, 3, 1.0f, far, 1, 7, "s2", "float");
    write_part("seed.exr", 4, 3, 1.0f, far, 1, 8, "s1", "float");
    write_part("precision.exr", 4, 3, 1.0f, far, 1, 7, "s1", "double");
    const char *refused[] = {"overlap.exr", "size.exr", "scene.exr", "seed.exr", "precision.exr", "missing.exr"};
    for (size_t i = 0; i < sizeof refused / sizeof *refused; ++i) {
        int rc = merge("refused.exr", "a.exr", refused[i], NULL);
        CHECK(rc == 1 && !file_exists("refused.exr"), "%s: exit %d, expected 1 and no output", refused[i], rc);
    }
    CHECK(merge("refused.exr", "a.exr", "a.exr", NULL) == 1, "a file with itself overlaps");
    SnImage plain;
    CHECK(sn_image_alloc(&plain, 4, 3) == 0, "alloc");
    CHECK(sn_exr_write(th_path("plain.exr"), &plain, NULL, err, sizeof err) == 0, "write plain");
    sn_image_free(&plain);
    CHECK(merge("refused.exr", "plain.exr", "a.exr", NULL) == 1, "not a snell render");
    CHECK(!file_exists("refused.exr"), "a refusal wrote the output");

    /* a file from before snell:sampleRanges: its range is [sampleOffset, +spp) */
    SnImageMeta *old = calloc(1, sizeof *old);
    SnImage oldimg;
    CHECK(old && sn_image_alloc(&oldimg, 4, 3) == 0, "alloc");
    fill(&oldimg, 3.0f);
    snprintf(old->scene, sizeof old->scene, "s1");
    snprintf(old->precision, sizeof old->precision, "float");
    old->seed = 7;
    old->spp = 80;
    old->sample_offset = 20; /* 20..100: the gap between abc.exr's ranges */
    CHECK(sn_exr_write(th_path("legacy.exr"), &oldimg, old, err, sizeof err) == 0, "write legacy: %s", err);
    sn_image_free(&oldimg);
    CHECK(sn_exr_read(th_path("legacy.exr"), &img, m, err, sizeof err) == 0 && m->n_ranges == 0, "legacy header");
    sn_image_free(&img);
    CHECK(merge("legacy-merged.exr", "abc.exr", "legacy.exr", NULL) == 0, "merge with a legacy file");
    CHECK(sn_exr_read(th_path("legacy-merged.exr"), &img, m, err, sizeof err) == 0 && m->n_ranges == 1 &&
              m->spp == 104 && m->ranges[0].begin == 0 && m->ranges[0].end == 104,
          "legacy range joined: %d ranges, spp %llu", m->n_ranges, (unsigned long long)m->spp);
    sn_image_free(&img);
    old->sample_offset = 2; /* 2..82 overlaps 0..20 */
    CHECK(sn_image_alloc(&oldimg, 4, 3) == 0, "alloc");
    CHECK(sn_exr_write(th_path("legacy2.exr"), &oldimg, old, err, sizeof err) == 0, "write legacy2: %s", err);
    sn_image_free(&oldimg);
    CHECK(merge("refused.exr", "abc.exr", "legacy2.exr", NULL) == 1, "a legacy file's overlap");
    free(old);
    free(m);
}

/* Issue 27: sobol parts (an adaptive one, each pixel a prefix of its range, and a uniform one at
 * an odd offset) merged from their means, variances and odd samples' means (float, as files hold
 * them) give the variance of the mean the two replicates of all the samples give, computed here
 * from the samples themselves (to 1e-4: the replicates' difference is rebuilt from float means);
 * and the file's odd layer survives a write and a read. */
static double sample_value(size_t p, uint64_t k) { return 0.3 + 0.1 * (double)p + 0.05 * (double)((k * 7919u) % 13u); }
static void sobol_part(SnImage *img, const uint32_t *counts, uint64_t spp, uint64_t first)
{
    for (size_t p = 0; p < (size_t)img->width * (size_t)img->height; ++p) {
        uint64_t n = counts ? counts[p] : spp, n1 = sn_odd_count(first, n);
        double sum = 0.0, odd = 0.0;
        for (uint64_t k = first; k < first + n; ++k) {
            sum += sample_value(p, k);
            if (k & 1u) odd += sample_value(p, k);
        }
        for (int c = 0; c < 3; ++c) {
            img->rgb[3 * p + c] = (float)(sum / (double)n);
            img->var[3 * p + c] = (float)sn_var_of_mean_halves(sum, odd, n, n1);
            img->odd[3 * p + c] = (float)(odd / (double)n1);
        }
        if (counts) img->spp[p] = (uint32_t)n;
    }
}

static void test_sobol_sums(void)
{
    enum { W = 3, H = 2 };
    uint32_t counts[W * H] = {4, 9, 16, 5, 7, 12};
    SnImage a, b, out, back;
    CHECK(sn_image_alloc(&a, W, H) == 0 && sn_image_alloc_var(&a) == 0 && sn_image_alloc_odd(&a) == 0 &&
              sn_image_alloc_spp(&a) == 0 && sn_image_alloc(&b, W, H) == 0 && sn_image_alloc_var(&b) == 0 &&
              sn_image_alloc_odd(&b) == 0 && sn_image_alloc(&out, W, H) == 0 && sn_image_alloc_var(&out) == 0 &&
              sn_image_alloc_odd(&out) == 0,
          "alloc");
    sobol_part(&a, counts, 16, 0);
    sobol_part(&b, NULL, 11, 101);
    char err[256];
    CHECK(sn_exr_write(th_path("sobol.exr"), &a, NULL, err, sizeof err) == 0, "write: %s", err);
    CHECK(sn_exr_read(th_path("sobol.exr"), &back, NULL, err, sizeof err) == 0 && back.odd && back.var && back.spp &&
              memcmp(back.odd, a.odd, sizeof(float) * 3 * W * H) == 0,
          "the odd layer through a file: %s", err);
    sn_image_free(&back);
    SnSums s;
    SnSampleRange ra = {0, 16}, rb = {101, 112};
    CHECK(sn_sums_init(&s, W, H) == 0, "sums");
    CHECK(sn_sums_add_sobol(&s, &b, 11, &rb, 1) == 0 && sn_sums_add_sobol(&s, &a, 16, &ra, 1) == 0 && s.has_sq,
          "add the parts");
    sn_sums_mean(&s, &out);
    for (size_t p = 0; p < W * H; ++p) {
        double sum = 0.0, odd = 0.0;
        uint64_t n = counts[p] + 11, n1 = sn_odd_count(0, counts[p]) + sn_odd_count(101, 11);
        for (uint64_t k = 0; k < counts[p]; ++k) {
            sum += sample_value(p, k);
            if (k & 1u) odd += sample_value(p, k);
        }
        for (uint64_t k = 101; k < 112; ++k) {
            sum += sample_value(p, k);
            if (k & 1u) odd += sample_value(p, k);
        }
        double v = sn_var_of_mean_halves(sum, odd, n, n1);
        CHECK(fabs(out.rgb[3 * p] - sum / (double)n) < 1e-6 && fabs(out.var[3 * p] - v) <= 1e-4 * v + 1e-12 &&
                  fabs(out.odd[3 * p] - odd / (double)n1) < 1e-6,
              "pixel %zu: mean %g (%g), variance %g (%g)", p, out.rgb[3 * p], sum / (double)n, out.var[3 * p], v);
    }
    /* without the odd layer, no estimate */
    free(b.odd);
    b.odd = NULL;
    sn_sums_clear(&s);
    CHECK(sn_sums_add_sobol(&s, &b, 11, &rb, 1) == 0 && !s.has_sq, "a sobol part without odd.R/G/B: no estimate");
    sn_sums_free(&s);
    sn_image_free(&a);
    sn_image_free(&b);
    sn_image_free(&out);
}

int main(void)
{
    th_temp_dir("merge");
    test_ranges();
    test_mismatch();
    test_header_ranges();
    test_merge_command();
    test_sobol_sums();
    th_remove_temp_dir();
    return th_exit_status();
}
