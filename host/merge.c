/* merge.c — sample ranges, compatibility and sums of partial renders (see merge.h). */
#include "merge.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "estimate.h"

int sn_meta_ranges(const SnImageMeta *m, SnSampleRange *out)
{
    if (m->n_ranges < 0) return -1;
    if (m->n_ranges > 0) {
        memcpy(out, m->ranges, (size_t)m->n_ranges * sizeof *out);
        return m->n_ranges;
    }
    if (m->spp == 0) return 0;
    if (m->sample_offset > UINT64_MAX - m->spp) return -1;
    out[0] = (SnSampleRange){m->sample_offset, m->sample_offset + m->spp};
    return 1;
}

uint64_t sn_meta_sample_end(const SnImageMeta *m)
{
    if (m->n_ranges > 0) return m->ranges[m->n_ranges - 1].end;
    return m->spp ? m->sample_offset + m->spp : 0;
}

int sn_ranges_add(SnSampleRange *set, int *n, SnSampleRange add, SnSampleRange *clash)
{
    if (add.end <= add.begin) return 0;
    int i = 0; /* the first range that ends at or after add.begin */
    while (i < *n && set[i].end < add.begin) ++i;
    for (int j = i; j < *n && set[j].begin < add.end; ++j)
        if (set[j].end > add.begin) { /* shares at least one index */
            if (clash) *clash = set[j];
            return -1;
        }
    /* now set[i] (if any) ends at add.begin (join) or starts at/after add.end */
    int join_left = i < *n && set[i].end == add.begin;
    int right = join_left ? i + 1 : i;
    int join_right = right < *n && set[right].begin == add.end;
    if (join_left && join_right) {
        set[i].end = set[right].end;
        memmove(set + right, set + right + 1, (size_t)(*n - right - 1) * sizeof *set);
        --*n;
    } else if (join_left) {
        set[i].end = add.end;
    } else if (join_right) {
        set[right].begin = add.begin;
    } else {
        if (*n >= SN_MAX_SAMPLE_RANGES) return -2;
        memmove(set + i + 1, set + i, (size_t)(*n - i) * sizeof *set);
        set[i] = add;
        ++*n;
    }
    return 0;
}

void sn_meta_set_ranges(SnImageMeta *m, const SnSampleRange *set, int n)
{
    uint64_t total = 0;
    for (int i = 0; i < n; ++i) total += set[i].end - set[i].begin;
    if (n > 0 && set != m->ranges) memmove(m->ranges, set, (size_t)n * sizeof *set);
    m->n_ranges = n;
    m->spp = total;
    m->sample_offset = n > 0 ? set[0].begin : 0;
}

void sn_range_text(SnSampleRange r, char *buf, size_t n)
{
    if (r.end <= r.begin)
        snprintf(buf, n, "none");
    else
        snprintf(buf, n, "%llu..%llu", (unsigned long long)r.begin, (unsigned long long)(r.end - 1));
}

/* Two recorded strings, "(not recorded)" for an empty one. */
static const char *strings_differ(const char *a, const char *b, char *va, char *vb, size_t n)
{
    if (strcmp(a, b) == 0) return NULL;
    snprintf(va, n, "%s", a[0] ? a : "(not recorded)");
    snprintf(vb, n, "%s", b[0] ? b : "(not recorded)");
    return "";
}

const char *sn_meta_mismatch(int aw, int ah, const SnImageMeta *am, int bw, int bh, const SnImageMeta *bm,
                             int same_expectation, char *va, char *vb, size_t n)
{
    if (aw != bw || ah != bh) {
        snprintf(va, n, "%dx%d", aw, ah);
        snprintf(vb, n, "%dx%d", bw, bh);
        return "size";
    }
    /* an image from before snell:integrator: its scene id hashed the scene file's text */
    if (!am->integrator[0] != !bm->integrator[0]) {
        snprintf(va, n, "%s", am->scene[0] ? am->scene : "(none)");
        snprintf(vb, n, "%s", bm->scene[0] ? bm->scene : "(none)");
        return "scene id (one of them recorded by an older snell, which hashed the scene file's text: render it "
               "again)";
    }
    /* the estimator's settings, one by one (a setting a later issue adds goes here and into
     * SnSettings.id, session.h) */
    if (am->max_depth && bm->max_depth && am->max_depth != bm->max_depth) { /* else in the scene id */
        snprintf(va, n, am->max_depth ? "%u" : "(not recorded)", am->max_depth);
        snprintf(vb, n, bm->max_depth ? "%u" : "(not recorded)", bm->max_depth);
        return "max depth";
    }
    if (!same_expectation && strings_differ(am->integrator, bm->integrator, va, vb, n)) return "integrator";
    if (!same_expectation && am->seed != bm->seed) {
        snprintf(va, n, "%u", am->seed);
        snprintf(vb, n, "%u", bm->seed);
        return "seed";
    }
    if (!same_expectation && strings_differ(am->precision, bm->precision, va, vb, n)) return "precision";
    /* "" is independent: say so rather than "(not recorded)"; either converges to the same image */
    if (!same_expectation && strcmp(am->sampler, bm->sampler) != 0) {
        snprintf(va, n, "%s", am->sampler[0] ? am->sampler : "independent");
        snprintf(vb, n, "%s", bm->sampler[0] ? bm->sampler : "independent");
        return "sampler";
    }
    if (strings_differ(am->scene, bm->scene, va, vb, n)) return "scene (camera, background, objects or materials)";
    return NULL;
}

int sn_sums_init(SnSums *s, int width, int height)
{
    s->width = width;
    s->height = height;
    s->spp = 0;
    s->sum = s->sq = NULL;
    s->n = s->n_odd_px = NULL;
    s->has_sq = 1;
    s->sobol = 0;
    s->n_odd = s->odd_first = 0;
    if (width <= 0 || height <= 0) return -1;
    s->sum = calloc((size_t)width * (size_t)height * 3, sizeof *s->sum);
    s->sq = calloc((size_t)width * (size_t)height * 3, sizeof *s->sq);
    if (s->sum && s->sq) return 0;
    sn_sums_free(s);
    return -1;
}

void sn_sums_free(SnSums *s)
{
    free(s->sum);
    free(s->sq);
    free(s->n);
    free(s->n_odd_px);
    s->sum = s->sq = NULL;
    s->n = s->n_odd_px = NULL;
}

void sn_sums_clear(SnSums *s)
{
    size_t count = (size_t)s->width * (size_t)s->height * 3;
    memset(s->sum, 0, count * sizeof *s->sum);
    memset(s->sq, 0, count * sizeof *s->sq);
    free(s->n);
    free(s->n_odd_px);
    s->n = s->n_odd_px = NULL;
    s->spp = 0;
    s->has_sq = 1;
    s->n_odd = 0;
}

uint64_t sn_sums_count(const SnSums *s, size_t pixel) { return s->n ? s->n[pixel] : s->spp; }

int sn_sums_count_per_pixel(SnSums *s)
{
    if (s->n) return 0;
    size_t npix = (size_t)s->width * (size_t)s->height;
    if (!(s->n = malloc(npix * sizeof *s->n + 1))) return -1;
    for (size_t p = 0; p < npix; ++p) s->n[p] = s->spp; /* every pixel had s->spp so far */
    return 0;
}

int sn_sums_add_mean(SnSums *s, const SnImage *mean, uint64_t spp)
{
    size_t npix = (size_t)s->width * (size_t)s->height;
    if (mean->spp && sn_sums_count_per_pixel(s)) return -1;
    if (!mean->var || spp < 2) s->has_sq = 0;
    for (size_t p = 0; p < npix; ++p) {
        uint64_t n = mean->spp ? mean->spp[p] : spp;
        double w = (double)n;
        for (size_t i = 3 * p; i < 3 * p + 3; ++i) {
            s->sum[i] += (double)mean->rgb[i] * w;
            /* a pixel of one sample has no variance: its square is its mean's */
            double m = mean->rgb[i], v = n >= 2 && mean->var ? mean->var[i] : 0.0;
            if (s->has_sq) s->sq[i] += w * (w - 1.0) * v + w * m * m;
        }
        if (s->n) s->n[p] += n;
    }
    s->spp += spp;
    return 0;
}

/* Pixel p's odd sample indices, a sobol image's second replicate. */
static uint64_t odd_count(const SnSums *s, size_t p, uint64_t n)
{
    return s->n_odd_px ? s->n_odd_px[p] : s->n ? sn_odd_count(s->odd_first, n) : s->n_odd;
}

int sn_sums_add_sobol(SnSums *s, const SnImage *mean, uint64_t spp, const SnSampleRange *ranges, int nr)
{
    size_t npix = (size_t)s->width * (size_t)s->height;
    s->sobol = 1;
    if (!mean->odd || !mean->var || (mean->spp && nr != 1)) s->has_sq = 0;
    uint64_t odd = 0; /* a uniform part's odd indices, every pixel's */
    for (int k = 0; k < nr; ++k) odd += sn_odd_count(ranges[k].begin, ranges[k].end - ranges[k].begin);
    if (mean->spp && !s->n_odd_px) { /* the first part with counts of its own: every pixel's odd count */
        uint64_t *n_odd = malloc(npix * sizeof *n_odd + 1);
        if (!n_odd) return -1;
        for (size_t p = 0; p < npix; ++p) n_odd[p] = odd_count(s, p, sn_sums_count(s, p));
        s->n_odd_px = n_odd;
    }
    if (mean->spp && sn_sums_count_per_pixel(s)) return -1;
    for (size_t p = 0; p < npix; ++p) {
        uint64_t n = mean->spp ? mean->spp[p] : spp, n1 = mean->spp ? sn_odd_count(ranges[0].begin, n) : odd;
        for (size_t i = 3 * p; i < 3 * p + 3; ++i) {
            s->sum[i] += (double)mean->rgb[i] * (double)n;
            if (s->has_sq) s->sq[i] += (double)mean->odd[i] * (double)n1;
        }
        if (s->n) s->n[p] += n;
        if (s->n_odd_px) s->n_odd_px[p] += n1;
    }
    s->spp += spp;
    s->n_odd += odd;
    return 0;
}

void sn_sums_mean(const SnSums *s, SnImage *img)
{
    size_t npix = (size_t)s->width * (size_t)s->height;
    for (size_t p = 0; p < npix; ++p) {
        uint64_t n = sn_sums_count(s, p), n1 = s->sobol ? odd_count(s, p, n) : 0;
        double inv = n ? 1.0 / (double)n : 0.0;
        for (size_t i = 3 * p; i < 3 * p + 3; ++i) {
            img->rgb[i] = (float)(s->sum[i] * inv);
            if (img->var && s->has_sq)
                img->var[i] = (float)(s->sobol ? sn_var_of_mean_halves(s->sum[i], s->sq[i], n, n1)
                                               : sn_var_of_mean(s->sum[i], s->sq[i], n));
            if (img->odd && img->var && s->has_sq && s->sobol) img->odd[i] = n1 ? (float)(s->sq[i] / (double)n1) : 0.0f;
        }
        if (img->spp) img->spp[p] = (uint32_t)n;
    }
}
