/* metrics.h — error of an image against a reference (`snell compare A.exr B.exr`, B the
 * reference), per channel and pooled, and a false-colour difference image. */
#ifndef SNELL_METRICS_H
#define SNELL_METRICS_H

#include <stddef.h>

#include "image.h"

/* Relative-error epsilon: relmse adds its square to b^2 so a black reference pixel does not
 * divide by zero. */
#define SN_METRICS_REL_EPSILON 0.01

/* Means are over the values compared: a value is compared when it is finite in both images.
 * When none is, rmse/mae/relmse/psnr are NaN, max_abs is 0 and max_x = max_y = -1. */
typedef struct {
    double rmse;    /* sqrt(mean((a-b)^2)) */
    double mae;     /* mean(|a-b|) */
    double relmse;  /* mean((a-b)^2 / (b^2 + SN_METRICS_REL_EPSILON^2)) */
    double max_abs; /* max |a-b| */
    double psnr;    /* 10*log10(peak^2 / MSE), peak = 1.0 (display white); INFINITY when MSE = 0 */
    int max_x, max_y; /* pixel of max_abs (the first in row-major, R-G-B order on ties) */
    /* pixels with a non-finite value: per channel, in that channel; in `overall`, in any channel */
    long nonfinite_a, nonfinite_b;
} SnChannelMetrics;

typedef struct {
    SnChannelMetrics ch[3]; /* R, G, B */
    SnChannelMetrics overall; /* all three channels' values pooled */
    long pixels_compared;     /* pixels whose three channels are all finite in both images */
} SnMetrics;

/* 0 on success; -1 with a one-line message in err (e.g. the two sizes when they differ). */
int sn_metrics_compute(const SnImage *a, const SnImage *b, SnMetrics *out, char *err,
                       size_t errlen);

/* Writes (atomically) an 8-bit PNG of the per-pixel mean over channels of |a-b| through a
 * viridis colour ramp, scaled so the 99th percentile (nearest rank) of the finite differences
 * maps to the top (the maximum if that percentile is 0; all bottom colour if every difference
 * is 0). Pixels with a non-finite value in either image are magenta (255,0,255). */
int sn_metrics_diff_png(const SnImage *a, const SnImage *b, const char *path, char *err,
                        size_t errlen);

#endif
