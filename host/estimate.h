/* estimate.h — the error of an image estimated from its own samples, without a reference: each
 * pixel's variance of the mean from the sums of its samples and of their squares, and from those
 * the image's RMSE and relMSE, defined as `snell compare` defines them against a reference
 * (host/metrics.h), so that the estimate and the truth can be compared. */
#ifndef SNELL_ESTIMATE_H
#define SNELL_ESTIMATE_H

#include <stdint.h>

#include "image.h"

/* The estimated variance of the mean of n samples whose sum is `sum` and sum of squares `sq`:
 * the unbiased sample variance (sq - sum^2/n) / (n - 1), over n; 0 when n < 2 or when rounding
 * makes it negative. */
double sn_var_of_mean(double sum, double sq, uint64_t n);
/* Sobol' samples (kernels/sampler.cl): the estimated variance of the mean of n samples whose
 * odd-indexed ones (n_odd of them, the second of two independent scrambles) sum to `odd` and all
 * of them to `sum`, from the two replicates' means m0, m1: (m0 - m1)^2 n0 n1 / n^2, which for
 * independent replicates has the expectation of the mean's variance whatever their points'
 * correlation within (for n0 = n1 exactly; 0 when either is empty). */
double sn_var_of_mean_halves(double sum, double odd, uint64_t n, uint64_t n_odd);
/* The odd sample indices in [first, first + n). */
uint64_t sn_odd_count(uint64_t first, uint64_t n);

typedef struct {
    double rmse;   /* sqrt(mean(v)): the expected rmse of the image against its converged limit */
    double relmse; /* mean(v / (b^2 + SN_METRICS_REL_EPSILON^2)), b a robust estimate of the limit */
} SnEstimate;

/* The robust estimate b of the limit of pixel (x, y)'s channel c that the relMSE estimate divides
 * by (img with its variance plane): the pixel's own mean where it is trusted, else its
 * neighbours' (estimate.c). */
double sn_estimate_limit(const SnImage *img, int x, int y, int c);

/* The estimate of an image with its variance plane (img->var): 0, or -1 when it has none or no
 * finite value. See estimate.c for the relMSE's denominator. */
int sn_estimate(const SnImage *img, SnEstimate *e);

/* Sets m->has_est and the estimates from img (with m->spp >= 2 and img->var); else has_est 0. */
void sn_estimate_into_meta(const SnImage *img, SnImageMeta *m);

/* The samples per pixel a render to a target error (--target-error) takes at least before the
 * estimate can stop it, so that pixels with a few lucky samples do not stop it early, and the
 * growth between the spp at which the estimate is checked (each the last times this, rounded up):
 * the checks fall at the same spp whatever the launches, so the stop is deterministic, and
 * overshoot at most this factor in samples. */
#define SN_TARGET_MIN_SPP 16
#define SN_TARGET_CHECK_GROWTH 1.0625
/* The first spp of the check sequence SN_TARGET_MIN_SPP, x1.0625 rounded up, ... above spp. */
uint64_t sn_target_next_check(uint64_t spp);

#endif
