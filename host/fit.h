/* fit.h — the arithmetic behind `snell converge`: least-squares fits of log(y) against log(x)
 * (error against time or samples: Monte Carlo error falls as x^-1/2) and logarithmically spaced
 * checkpoint schedules. No I/O, no OpenCL. */
#ifndef SNELL_FIT_H
#define SNELL_FIT_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    double slope, intercept; /* log10(y) = intercept + slope * log10(x) */
    double r2;               /* coefficient of determination of the fit in log-log space */
    int n;                   /* points used: those with x > 0 and y > 0, both finite */
} SnLogFit;

/* Fits the points with x > 0 and y > 0 (both finite; the others are skipped). Returns 0, or -1
 * (fit zeroed, n set) when fewer than two usable points or all x equal. r2 is 1 when every
 * used point lies on the line (including when all y are equal). */
int sn_fit_loglog(const double *x, const double *y, size_t count, SnLogFit *fit);

/* Logarithmically spaced integer checkpoints from `first` to `last` (both included, first >= 1,
 * first <= last): first * 10^(k/per_decade) rounded to the nearest integer, duplicates dropped,
 * strictly increasing. Writes at most `cap` values to out (when cap is reached the last value
 * written is `last`) and returns how many were written; 0 on bad arguments. */
size_t sn_log_steps_u64(uint64_t first, uint64_t last, int per_decade, uint64_t *out, size_t cap);

/* The same for real values (times): first * 10^(k/per_decade) while below last, then last.
 * first > 0, first <= last. Returns how many were written (at most cap, the last being `last`). */
size_t sn_log_steps(double first, double last, int per_decade, double *out, size_t cap);

#endif
