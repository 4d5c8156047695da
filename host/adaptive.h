/* adaptive.h — adaptive sampling (`snell render --adaptive`): after a uniform start, rounds give
 * each pixel a share of the samples in proportion to its estimated per-sample relative error,
 * the allocation that minimises the image's relMSE (adaptive.c says why and how).
 *
 * Determinism: the rounds end at fixed totals of samples (the start at SN_ADAPTIVE_START_SPP a
 * pixel, each next round's mean spp SN_ADAPTIVE_GROWTH times the last's, the last cut at the spp
 * target), each round's plan is a function of the sums at its start, and a pixel's samples are
 * traced in order whatever launches carry them; so the image's bits depend on (scene, seed,
 * settings, spp) only, not on samples per launch, lanes or work-group size. */
#ifndef SNELL_ADAPTIVE_H
#define SNELL_ADAPTIVE_H

#include <stddef.h>
#include <stdint.h>

#include "image.h"
#include "render.h"

#ifndef SN_ADAPTIVE_START_SPP
#define SN_ADAPTIVE_START_SPP 16
#endif
/* the uniform start, a pixel: enough for a first variance */
#define SN_ADAPTIVE_GROWTH 1.5   /* each round's mean spp over the last's */

/* The plan of one round for an image of means, variances and counts (img->var and img->spp set)
 * and each pixel's path segments so far (`segments`, NULL: every sample costs alike): `budget`
 * more samples in all, to add[i] for pixel i (they sum to budget). Pure and deterministic; the
 * weights, their bounds and smoothing are in adaptive.c. *uniform (may be NULL): 1 when the
 * weights would gain too little to adapt, and the plan evens the pixels' counts. 0 ok, -1 out of
 * memory. */
int sn_adaptive_plan(const SnImage *img, const float *segments, uint64_t budget, uint32_t *add, int *uniform);

/* The ideal gain of an allocation by r_i over uniform sampling in relMSE, mean(r^2)/mean(r)^2,
 * from an image's per-sample relative variances (its variance of the mean times its counts over
 * its limit squared, as the plan weighs them); for figures. */
double sn_adaptive_ideal_gain(const SnImage *img, uint64_t spp);

typedef struct {
    size_t npix;
    uint64_t target;     /* samples to trace in all (the spp target times npix), 0: no end */
    uint64_t round_end;  /* total samples at the end of the round in progress */
    int rounds;          /* rounds planned so far (0: the uniform start) */
    int uniform;         /* the first round's plan gained too little: uniform from then on */
    uint32_t *plan;      /* per pixel, the round's samples */
    uint32_t *list;      /* the round's pixels (with samples in it), row-major */
    size_t listed;       /* those with samples in the round */
    uint32_t *given;     /* per pixel, the round's samples launched so far */
    uint32_t *add;       /* per pixel, the samples of the launch being made */
    float *segments;     /* per pixel, its path segments so far (the plan's costs) */
    uint64_t planned;    /* the round's samples in all */
    uint64_t offered;    /* the sum of the round's launch budgets so far */
    SnImage est;         /* the image a plan is made from */
} SnAdaptive;

/* For renderer r (built with per-pixel counts) and a mean spp target (0: none). 0 ok, -1 out of
 * memory (err set). */
int sn_adaptive_init(SnAdaptive *ad, const SnRenderer *r, uint64_t spp_target, char *err, size_t errlen);
void sn_adaptive_free(SnAdaptive *ad);
/* One launch of about `mean_spp` samples a pixel (fewer at a round's end, which no launch
 * crosses): the uniform start, then each round's plan, each launch giving every pixel of the
 * round the same share of its plan (so that lanes get alike work), the next round planned from
 * the image when one ends. *round_ended (may be NULL): whether this launch ended a round. 0 ok,
 * -1 with err. */
int sn_adaptive_pass(SnAdaptive *ad, SnRenderer *r, uint32_t mean_spp, int *round_ended, char *err, size_t errlen);
/* Whether the spp target is reached (never without one). */
int sn_adaptive_done(const SnAdaptive *ad, const SnRenderer *r);

#endif
