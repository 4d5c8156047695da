/* estimate.c — the image's error from its own samples (see estimate.h).
 *
 * rmse: E[(mean - b)^2] = v, the variance of the pixel's mean, and the sample variance over n is
 * an unbiased estimate of v; so mean(v) over the values estimates the MSE. relMSE needs b^2 in the
 * denominator, and the pixel's own mean is a poor stand-in: it is correlated with v (a firefly
 * raises both, so that pixel looks converged: v/m^2 ~ 1/n whatever the truth) and it is 0 where no
 * sample found light. Where the pixel's mean is trusted — its relative standard error sqrt(v)/m
 * below SN_EST_TRUST (a firefly among n samples gives sqrt(v)/m ~ 1, an empty pixel 0/0) — b is
 * that mean; elsewhere b is the mean of the pixel's 8 neighbours' means (those inside the image),
 * which is independent of the pixel's own samples, so E[v / (bn^2 + e^2)] = E[v] E[1 / (bn^2 +
 * e^2)]: v stays unbiased, and the denominator is off only by the neighbours' noise and the
 * image's variation over 3 pixels (edges: next to a brighter neighbour the estimate is low, next
 * to a darker one high; so the own mean, clamped to [0.7, 1] times the neighbours', is used:
 * SN_EST_NEIGHBOUR_LOW); either mean alone was far off (docs/validation.md, "The estimate against
 * the truth"). Sums are per row and then over rows, as in metrics.c. */
#include "estimate.h"

#include <math.h>
#include <stddef.h>

#include "metrics.h"

/* The relative standard error below which a pixel's own mean is its relMSE's denominator: above
 * it the own mean still moves with v (the samples that raise one raise the other), and dark pixels
 * near glass look converged (docs/validation.md, "Figures behind the code"). */
#define SN_EST_TRUST 0.15

/* An untrusted pixel's denominator: its own mean kept within [SN_EST_NEIGHBOUR_LOW b, b], b its
 * neighbours' mean. A dark pixel beside bright ones (a light's rim, a shadow's edge) has a b above
 * its own limit, and the estimate came out low where the error sits at edges; at most b, so that a
 * firefly raising the own mean cannot lower the estimate, at least 0.7 b, so that an own mean of 0
 * cannot blow it up (docs/validation.md, "Figures behind the code"). */
#define SN_EST_NEIGHBOUR_LOW 0.7

double sn_var_of_mean(double sum, double sq, uint64_t n)
{
    if (n < 2) return 0.0;
    double dn = (double)n, var = (sq - sum * (sum / dn)) / (dn - 1.0);
    return var > 0.0 ? var / dn : 0.0;
}

double sn_var_of_mean_halves(double sum, double odd, uint64_t n, uint64_t n_odd)
{
    if (n_odd == 0 || n_odd >= n) return 0.0;
    double n1 = (double)n_odd, n0 = (double)(n - n_odd), d = (sum - odd) / n0 - odd / n1;
    return d * d * (n0 * n1) / ((double)n * (double)n);
}

uint64_t sn_odd_count(uint64_t first, uint64_t n) { return ((first + n) >> 1) - (first >> 1); }

/* The mean of the 8 neighbours' means of (x, y) in channel c (fewer at the image's border). */
static double neighbour_mean(const SnImage *img, int x, int y, int c)
{
    double s = 0.0;
    int n = 0;
    for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
            int u = x + dx, w = y + dy;
            if ((dx == 0 && dy == 0) || u < 0 || w < 0 || u >= img->width || w >= img->height) continue;
            double m = img->rgb[((size_t)w * (size_t)img->width + (size_t)u) * 3 + (size_t)c];
            if (!isfinite(m)) continue;
            s += m;
            ++n;
        }
    return n ? s / n : NAN;
}

double sn_estimate_limit(const SnImage *img, int x, int y, int c)
{
    size_t i = ((size_t)y * (size_t)img->width + (size_t)x) * 3 + (size_t)c;
    double v = img->var[i], m = img->rgb[i];
    if (v < SN_EST_TRUST * SN_EST_TRUST * m * m) return m;
    double b = neighbour_mean(img, x, y, c); /* not trusted: the neighbours', */
    if (!isfinite(b)) return m;               /* (a 1x1 image has none) */
    return fmin(fmax(m, SN_EST_NEIGHBOUR_LOW * b), b); /* the own mean kept within [0.7 b, b] */
}

int sn_estimate(const SnImage *img, SnEstimate *e)
{
    e->rmse = e->relmse = NAN;
    if (!img || !img->var || !img->rgb) return -1;
    const double eps2 = SN_METRICS_REL_EPSILON * SN_METRICS_REL_EPSILON;
    double sq = 0.0, rel = 0.0;
    long n = 0;
    for (int y = 0; y < img->height; ++y) {
        double row_sq = 0.0, row_rel = 0.0;
        for (int x = 0; x < img->width; ++x)
            for (int c = 0; c < 3; ++c) {
                size_t i = ((size_t)y * (size_t)img->width + (size_t)x) * 3 + (size_t)c;
                double v = img->var[i], m = img->rgb[i];
                if (!isfinite(v) || !isfinite(m)) continue;
                double b = sn_estimate_limit(img, x, y, c);
                row_sq += v;
                row_rel += v / (b * b + eps2);
                ++n;
            }
        sq += row_sq;
        rel += row_rel;
    }
    if (n == 0) return -1;
    e->rmse = sqrt(sq / (double)n);
    e->relmse = rel / (double)n;
    return 0;
}

void sn_estimate_into_meta(const SnImage *img, SnImageMeta *m)
{
    SnEstimate e;
    m->has_est = m->spp >= 2 && sn_estimate(img, &e) == 0;
    m->est_rmse = m->has_est ? e.rmse : 0.0;
    m->est_relmse = m->has_est ? e.relmse : 0.0;
}

uint64_t sn_target_next_check(uint64_t spp)
{
    uint64_t c = SN_TARGET_MIN_SPP;
    while (c <= spp) c = (uint64_t)ceil((double)c * SN_TARGET_CHECK_GROWTH);
    return c;
}
