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
#define SN_ADAPTIVE_START_SPP 24
#endif
/* the uniform start, a pixel: enough for a first variance (16 gave a noisier first plan and one
 * more round: refraction scene 1.21-1.22x at equal time against 1.29-1.41x with 24) */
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

typedef struct SnAdaptive {
    size_t npix;
    int rank, ranks;      /* under MPI, this process's rank of `ranks` (1: one process) */
    uint32_t *own;        /* this process's pixels, row-major: every row, or the rows y = rank (mod ranks) */
    size_t mine;          /* how many */
    uint64_t job_target;  /* samples in all, the spp target times npix (0: no end) */
    uint64_t job_end;     /* samples in all at the end of the round in progress */
    uint64_t round_end;   /* this process's samples at the end of its share of it */
    uint64_t level, level_end; /* while all pixels are alike: their spp, and the uniform start's */
    int rounds;           /* rounds planned so far (0: the uniform start) */
    int uniform;          /* the first round's plan gained too little: uniform from then on */
    int waiting;          /* under MPI: this process's share is done; the job plans the next */
    uint32_t *plan;       /* per pixel, the round's samples */
    uint32_t *list;       /* this process's pixels with samples in the round, row-major */
    size_t listed;        /* how many */
    uint32_t *given;      /* per pixel, the round's samples launched so far */
    uint32_t *add;        /* per pixel, the samples of the launch being made */
    float *segments;      /* per pixel, its path segments so far (the plan's costs) */
    float *cost;          /* per pixel of the round, its segments a sample then: how the launches
                             balance their lanes (no bit depends on it) */
    uint64_t planned;     /* this process's samples of the round */
    uint64_t offered;     /* the sum of the round's launch budgets so far */
    SnImage est;          /* the image a plan is made from */
} SnAdaptive;

/* For renderer r (built with per-pixel counts), a mean spp target (0: none) and, under MPI, this
 * process's rank of `ranks` (else 0 of 1): each rank renders every sample of its own rows, so the
 * job's sums are one process's, bit for bit, and so is every plan. 0 ok, -1 out of memory (err). */
int sn_adaptive_init(SnAdaptive *ad, const SnRenderer *r, uint64_t spp_target, int rank, int ranks, char *err,
                     size_t errlen);
void sn_adaptive_free(SnAdaptive *ad);
/* One launch of about `mean_spp` samples a pixel (fewer at a round's end, which no launch
 * crosses): the uniform start, then each round's plan, each launch giving every pixel of the
 * round the same share of its plan (so that lanes get alike work), the next round planned from
 * the image when one ends. Under MPI a rank whose share is done waits (launches nothing) until
 * the job plans the next round (sn_adaptive_plan_round on rank 0, sn_adaptive_begin_round on
 * every rank). *round_ended (may be NULL): whether this launch ended a round. 0 ok, -1 with err. */
int sn_adaptive_pass(SnAdaptive *ad, SnRenderer *r, uint32_t mean_spp, int *round_ended, char *err, size_t errlen);
/* Whether the spp target is reached (never without one). */
int sn_adaptive_done(const SnAdaptive *ad, const SnRenderer *r);
/* Under MPI: whether this rank waits for the job's next plan. */
int sn_adaptive_waiting(const SnAdaptive *ad);
/* The next round's plan from the whole image (est: means, variances, counts) and its segments:
 * into plan (per pixel), *flat as sn_adaptive_plan says; returns the samples planned (0: the
 * render is at its end), UINT64_MAX with err when out of memory. */
uint64_t sn_adaptive_plan_round(const SnAdaptive *ad, const SnImage *est, const float *segments, uint64_t sample_offset,
                                uint32_t *plan, int *flat, char *err, size_t errlen);
/* Starts the round of that plan (every rank the same plan): this process's pixels of it. */
void sn_adaptive_begin_round(SnAdaptive *ad, const SnRenderer *r, const uint32_t *plan, uint64_t planned, int flat);

#endif
