/* fit.c — log-log least squares and logarithmic checkpoint schedules. */
#include "fit.h"

#include <math.h>
#include <string.h>

int sn_fit_loglog(const double *x, const double *y, size_t count, SnLogFit *fit)
{
    memset(fit, 0, sizeof *fit);
    /* two passes (means, then centred sums): stable even when log x spans a narrow range */
    double mx = 0, my = 0;
    int n = 0;
    for (size_t i = 0; i < count; ++i) {
        if (!(isfinite(x[i]) && isfinite(y[i]) && x[i] > 0 && y[i] > 0)) continue;
        mx += log10(x[i]);
        my += log10(y[i]);
        ++n;
    }
    fit->n = n;
    if (n < 2) return -1;
    mx /= n;
    my /= n;
    double sxx = 0, sxy = 0, syy = 0;
    for (size_t i = 0; i < count; ++i) {
        if (!(isfinite(x[i]) && isfinite(y[i]) && x[i] > 0 && y[i] > 0)) continue;
        double dx = log10(x[i]) - mx, dy = log10(y[i]) - my;
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if (!(sxx > 0)) return -1;
    fit->slope = sxy / sxx;
    fit->intercept = my - fit->slope * mx;
    /* r^2 = 1 - SS_res / SS_tot, with SS_res = syy - slope * sxy for a least-squares line */
    double ss_res = syy - fit->slope * sxy;
    if (ss_res < 0) ss_res = 0;
    fit->r2 = syy > 0 ? 1.0 - ss_res / syy : 1.0;
    return 0;
}

size_t sn_log_steps_u64(uint64_t first, uint64_t last, int per_decade, uint64_t *out, size_t cap)
{
    if (first < 1 || first > last || per_decade < 1 || cap == 0) return 0;
    size_t n = 0;
    out[n++] = first;
    for (int k = 1; n < cap; ++k) {
        double v = (double)first * pow(10.0, (double)k / per_decade);
        if (!(v < (double)last)) break;
        uint64_t u = (uint64_t)llround(v);
        if (u > out[n - 1] && u < last) out[n++] = u;
    }
    if (out[n - 1] != last) {
        if (n == cap) --n; /* make room: the schedule always ends at `last` */
        if (n == 0 || out[n - 1] != last) out[n++] = last;
    }
    return n;
}

size_t sn_log_steps(double first, double last, int per_decade, double *out, size_t cap)
{
    if (!(first > 0) || !(first <= last) || !isfinite(last) || per_decade < 1 || cap == 0) return 0;
    size_t n = 0;
    out[n++] = first;
    for (int k = 1; n < cap; ++k) {
        double v = first * pow(10.0, (double)k / per_decade);
        if (!(v < last * (1 - 1e-9))) break;
        out[n++] = v;
    }
    if (out[n - 1] < last) {
        if (n == cap) --n;
        if (n == 0 || out[n - 1] < last) out[n++] = last;
    }
    return n;
}
