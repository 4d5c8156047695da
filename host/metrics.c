/* metrics.c — image error metrics against a reference and the false-colour difference PNG.
 * Sums are in double, first per row and then over rows, so rounding error grows with
 * width + height rather than with the pixel count. */
#include "metrics.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

typedef struct {
    double sq, abs, rel; /* running sums */
    long n;              /* values summed */
    double max_abs;
    int max_x, max_y;
} Sums;

static int check_pair(const SnImage *a, const SnImage *b, char *err, size_t errlen)
{
    if (!a || !b || !a->rgb || !b->rgb || a->width <= 0 || a->height <= 0 || b->width <= 0 ||
        b->height <= 0) {
        if (err && errlen) snprintf(err, errlen, "cannot compare: an image is empty");
        return -1;
    }
    if (a->width != b->width || a->height != b->height) {
        if (err && errlen)
            snprintf(err, errlen, "image sizes differ: %dx%d vs %dx%d (reference)", a->width,
                     a->height, b->width, b->height);
        return -1;
    }
    return 0;
}

static void note_max(Sums *s, double d, int x, int y)
{
    if (d > s->max_abs || s->max_x < 0) {
        s->max_abs = d;
        s->max_x = x;
        s->max_y = y;
    }
}

static void finish(SnChannelMetrics *m, const Sums *s)
{
    m->max_abs = s->max_abs;
    m->max_x = s->max_x;
    m->max_y = s->max_y;
    if (s->n == 0) {
        m->rmse = m->mae = m->relmse = m->psnr = NAN;
        return;
    }
    const double n = (double)s->n, mse = s->sq / n;
    m->rmse = sqrt(mse);
    m->mae = s->abs / n;
    m->relmse = s->rel / n;
    m->psnr = mse > 0.0 ? 10.0 * log10(1.0 / mse) : INFINITY; /* peak = 1.0 */
}

int sn_metrics_compute(const SnImage *a, const SnImage *b, SnMetrics *out, char *err, size_t errlen)
{
    if (!out) {
        if (err && errlen) snprintf(err, errlen, "cannot compare: no output given");
        return -1;
    }
    if (check_pair(a, b, err, errlen) != 0) return -1;

    const double eps2 = SN_METRICS_REL_EPSILON * SN_METRICS_REL_EPSILON;
    Sums ch[3], all = {0, 0, 0, 0, 0.0, -1, -1};
    long nf_a[3] = {0, 0, 0}, nf_b[3] = {0, 0, 0}, any_a = 0, any_b = 0, full = 0;
    for (int c = 0; c < 3; ++c) ch[c] = all;

    const int w = a->width, h = a->height;
    for (int y = 0; y < h; ++y) {
        double row_sq[3] = {0, 0, 0}, row_abs[3] = {0, 0, 0}, row_rel[3] = {0, 0, 0};
        for (int x = 0; x < w; ++x) {
            const size_t i = ((size_t)y * (size_t)w + (size_t)x) * 3;
            int bad_a = 0, bad_b = 0;
            for (int c = 0; c < 3; ++c) {
                const double va = a->rgb[i + (size_t)c], vb = b->rgb[i + (size_t)c];
                const int fa = isfinite(va), fb = isfinite(vb);
                nf_a[c] += !fa;
                nf_b[c] += !fb;
                bad_a |= !fa;
                bad_b |= !fb;
                if (!fa || !fb) continue;
                /* double: a - b of two finite floats cannot overflow here */
                const double d = va - vb, ad = fabs(d);
                row_sq[c] += d * d;
                row_abs[c] += ad;
                row_rel[c] += d * d / (vb * vb + eps2);
                ch[c].n++;
                note_max(&ch[c], ad, x, y);
                note_max(&all, ad, x, y);
            }
            any_a += bad_a;
            any_b += bad_b;
            full += !bad_a && !bad_b;
        }
        for (int c = 0; c < 3; ++c) {
            ch[c].sq += row_sq[c];
            ch[c].abs += row_abs[c];
            ch[c].rel += row_rel[c];
        }
    }

    for (int c = 0; c < 3; ++c) {
        all.sq += ch[c].sq;
        all.abs += ch[c].abs;
        all.rel += ch[c].rel;
        all.n += ch[c].n;
        finish(&out->ch[c], &ch[c]);
        out->ch[c].nonfinite_a = nf_a[c];
        out->ch[c].nonfinite_b = nf_b[c];
    }
    finish(&out->overall, &all);
    out->overall.nonfinite_a = any_a;
    out->overall.nonfinite_b = any_b;
    out->pixels_compared = full;
    return 0;
}

/* ---- difference image -------------------------------------------------------------------- */

/* viridis at 9 evenly spaced stops (matplotlib's), perceptually uniform and colour-blind safe */
static const uint8_t k_viridis[9][3] = {
    {68, 1, 84},    {71, 45, 123},  {59, 82, 139},  {44, 114, 142}, {33, 144, 140},
    {39, 173, 129}, {93, 200, 99},  {170, 220, 50}, {253, 231, 37},
};

static void colormap(double t, uint8_t out[3])
{
    if (!(t > 0.0)) t = 0.0;
    if (t > 1.0) t = 1.0;
    const double s = t * 8.0;
    int k = (int)s;
    if (k > 7) k = 7;
    const double f = s - k;
    for (int c = 0; c < 3; ++c)
        out[c] = (uint8_t)(k_viridis[k][c] + f * (k_viridis[k + 1][c] - k_viridis[k][c]) + 0.5);
}

static int cmp_double(const void *p, const void *q)
{
    const double x = *(const double *)p, y = *(const double *)q;
    return (x > y) - (x < y);
}

int sn_metrics_diff_png(const SnImage *a, const SnImage *b, const char *path, char *err,
                        size_t errlen)
{
    if (check_pair(a, b, err, errlen) != 0) return -1;
    const size_t n = (size_t)a->width * (size_t)a->height;
    double *diff = malloc(n * sizeof *diff), *sorted = malloc(n * sizeof *sorted);
    uint8_t *rgb = malloc(n * 3);
    if (!diff || !sorted || !rgb) {
        if (err && errlen)
            snprintf(err, errlen, "cannot write %s: out of memory", path ? path : "");
        free(diff);
        free(sorted);
        free(rgb);
        return -1;
    }

    size_t finite = 0;
    for (size_t i = 0; i < n; ++i) {
        const float *pa = a->rgb + i * 3, *pb = b->rgb + i * 3;
        double sum = 0.0;
        int ok = 1;
        for (int c = 0; c < 3; ++c) {
            ok &= isfinite(pa[c]) && isfinite(pb[c]);
            sum += fabs((double)pa[c] - (double)pb[c]);
        }
        diff[i] = ok ? sum / 3.0 : NAN; /* NaN marks the magenta pixels */
        if (ok) sorted[finite++] = diff[i];
    }

    double top = 0.0;
    if (finite > 0) {
        qsort(sorted, finite, sizeof *sorted, cmp_double);
        size_t rank = (size_t)ceil(0.99 * (double)finite); /* nearest-rank percentile */
        if (rank < 1) rank = 1;
        top = sorted[rank - 1];
        if (!(top > 0.0)) top = sorted[finite - 1]; /* sparse differences: scale to the max */
    }
    for (size_t i = 0; i < n; ++i) {
        uint8_t *px = rgb + i * 3;
        if (isnan(diff[i])) {
            px[0] = 255;
            px[1] = 0;
            px[2] = 255;
        } else {
            colormap(top > 0.0 ? diff[i] / top : 0.0, px);
        }
    }
    int rc = sn_png_write_rgb8(path, a->width, a->height, rgb, err, errlen);
    free(diff);
    free(sorted);
    free(rgb);
    return rc;
}
