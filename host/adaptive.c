/* adaptive.c — adaptive sampling's plan (see adaptive.h).
 *
 * The image's relMSE is mean_i(q_i / n_i) with q_i pixel i's per-sample relative variance (its
 * channels' sample variance over b^2 + 0.01^2, b the limit, averaged over R, G, B: `snell
 * compare`'s relmse) and n_i its samples; for a fixed total, n_i proportional to sqrt(q_i)
 * minimises it (Lagrange), a gain of mean(q)/mean(sqrt q)^2 over uniform sampling. For a fixed
 * time, with c_i the cost of a sample of pixel i, n_i proportional to sqrt(q_i / c_i) does; the
 * cost is the pixel's path segments a sample (the kernel counts them beside its sums), which
 * misses what a packet's divergence adds (docs/validation.md, "Adaptive sampling").
 *
 * Unbiased: pixel i's weight is estimated from its 8 neighbours' samples, never its own. A count
 * chosen from a pixel's own samples biases its mean: a pixel that met a firefly early gets many
 * more samples, which dilute it, one that has not met it yet gets few (docs/validation.md,
 * "Adaptive sampling", measures the bias). Since each pixel's random numbers are its own streams,
 * a count that depends only on other pixels' samples is independent of the pixel's samples, and
 * its mean stays unbiased (only the plan's image-wide sums and the rounding's carry, +-1 sample,
 * see the pixel at all). The neighbours' q use their own means in the denominator (estimate.c's
 * robust limit would look at pixel i again); caustics, glass and penumbrae are larger than a
 * pixel, so the neighbourhood tells the pixel's noise well; its cost likewise.
 *
 * Then, because a few samples make a poor estimate of a variance, the weight sqrt(q / c) is kept
 * within [SN_ADAPTIVE_FLOOR, SN_ADAPTIVE_CEIL] times its mean, so no region starves (its estimate
 * would never be corrected) and none takes the whole round. Each pixel's target is its share of
 * all samples after the round; the round gives each pixel its shortfall, scaled to the round's
 * budget (pixels already past their share get none), and rounds the shares by carrying the
 * remainder along the row-major order, so they add up to the budget exactly. Everything is
 * sequential double arithmetic: the same sums give the same plan. */
#include "adaptive.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "estimate.h"
#include "metrics.h"

/* The weights' bounds, times their mean: the floor so that no region starves, the cap where the
 * gain at equal time was largest (docs/validation.md, "Figures behind the code"). */
#define SN_ADAPTIVE_FLOOR 0.1
#define SN_ADAPTIVE_CEIL 4.0
/* A plan whose weights would gain less than this (mean(w^2)/mean(w)^2) is made uniform: adapting
 * has a cost of its own, above all in the packet kernel, where the pixels given more samples
 * (edges, corners) make packets of unlike paths, which a small gain does not repay; the bound lies
 * between the gains of evenly and unevenly noisy scenes (docs/validation.md, "Figures behind the
 * code"). */
#define SN_ADAPTIVE_MIN_GAIN 1.25

/* Pixel (x, y)'s per-sample relative variance, averaged over its channels, over b^2 + 0.01^2:
 * b its own mean (own: the plan), or estimate.c's robust limit (the ideal gain's figure). */
static double rel_variance(const SnImage *img, int x, int y, uint64_t n, int own)
{
    const double eps2 = SN_METRICS_REL_EPSILON * SN_METRICS_REL_EPSILON;
    size_t p = (size_t)y * (size_t)img->width + (size_t)x;
    double q = 0.0;
    for (int c = 0; c < 3; ++c) {
        double v = img->var[3 * p + (size_t)c], b = own ? img->rgb[3 * p + (size_t)c] : sn_estimate_limit(img, x, y, c);
        if (isfinite(v) && isfinite(b)) q += v * (double)n / (b * b + eps2);
    }
    return q / 3.0;
}

/* The mean over pixel (x, y)'s 8 neighbours (fewer at the border, none in a 1x1 image: 0) of v. */
static double neighbours_mean(const double *v, int w, int h, int x, int y)
{
    double s = 0.0;
    int k = 0;
    for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
            int u = x + dx, t = y + dy;
            if ((dx == 0 && dy == 0) || u < 0 || t < 0 || u >= w || t >= h) continue; /* not its own */
            s += v[(size_t)t * (size_t)w + (size_t)u];
            ++k;
        }
    return k ? s / k : 0.0;
}

int sn_adaptive_plan(const SnImage *img, const float *segments, uint64_t budget, uint32_t *add, int *uniform)
{
    int w = img->width, h = img->height;
    size_t npix = (size_t)w * (size_t)h;
    double *q = malloc(npix * sizeof *q), *c = malloc(npix * sizeof *c), *qn = malloc(npix * sizeof *qn),
           *cn = malloc(npix * sizeof *cn), *wt = malloc(npix * sizeof *wt);
    if (!q || !c || !qn || !cn || !wt) {
        free(q);
        free(c);
        free(qn);
        free(cn);
        free(wt);
        return -1;
    }
    uint64_t have = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            size_t p = (size_t)y * (size_t)w + (size_t)x;
            q[p] = rel_variance(img, x, y, img->spp[p], 1);
            c[p] = segments && img->spp[p] ? (double)segments[p] / (double)img->spp[p] : 1.0;
            have += img->spp[p];
        }
    /* each pixel's weight sqrt(q / c) from its neighbours' q and c (cost: segments a sample) */
    double sum_w = 0.0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            size_t p = (size_t)y * (size_t)w + (size_t)x;
            qn[p] = neighbours_mean(q, w, h, x, y);
            cn[p] = fmax(neighbours_mean(c, w, h, x, y), 1.0); /* a sample is at least one segment */
            wt[p] = sqrt(qn[p] / cn[p]);
            sum_w += wt[p];
        }
    double mean_w = sum_w / (double)npix;
    double lo = SN_ADAPTIVE_FLOOR * mean_w, hi = SN_ADAPTIVE_CEIL * mean_w;
    sum_w = 0.0;
    for (size_t p = 0; p < npix; ++p) {
        /* no noise measured anywhere (a black image): every pixel alike */
        wt[p] = mean_w > 0.0 ? fmin(fmax(wt[p], lo), hi) : 1.0;
        sum_w += wt[p];
    }
    /* The gain at equal time this plan would give were its estimates right: counts n_i in
     * proportion to w_i against uniform, sum(q) sum(c) / (sum(q / w) sum(w c)) (= mean(q) /
     * mean(sqrt q)^2 for w = sqrt(q), c = 1); too small to pay for itself: uniform. */
    double sq = 0.0, sc = 0.0, sqw = 0.0, swc = 0.0;
    for (size_t p = 0; p < npix; ++p) {
        sq += qn[p];
        sc += cn[p];
        sqw += qn[p] / wt[p];
        swc += wt[p] * cn[p];
    }
    int flat = !(sq * sc >= SN_ADAPTIVE_MIN_GAIN * sqw * swc) || mean_w <= 0.0;
    if (flat) {
        for (size_t p = 0; p < npix; ++p) wt[p] = 1.0;
        sum_w = (double)npix;
    }
    if (uniform) *uniform = flat;
    free(c);
    free(qn);
    free(cn);
    double after = (double)(have + budget), need_total = 0.0;
    for (size_t p = 0; p < npix; ++p) { /* q now holds each pixel's shortfall */
        double need = after * wt[p] / sum_w - (double)img->spp[p];
        q[p] = need > 0.0 ? need : 0.0;
        need_total += q[p];
    }
    /* the shortfalls add up to at least the budget (the targets add up to have + budget) */
    double scale = need_total > 0.0 ? (double)budget / need_total : 0.0, carried = 0.0;
    uint64_t given = 0;
    for (size_t p = 0; p < npix; ++p) {
        carried += q[p] * scale;
        uint64_t upto = p + 1 == npix ? budget : (uint64_t)llround(carried);
        if (upto > budget) upto = budget;
        if (upto < given) upto = given;
        uint64_t a = upto - given;
        add[p] = a > UINT32_MAX ? UINT32_MAX : (uint32_t)a;
        given += add[p];
    }
    free(q);
    free(wt);
    return 0;
}

double sn_adaptive_ideal_gain(const SnImage *img, uint64_t spp)
{
    double sq = 0.0, s = 0.0;
    size_t npix = (size_t)img->width * (size_t)img->height;
    for (int y = 0; y < img->height; ++y)
        for (int x = 0; x < img->width; ++x) {
            size_t p = (size_t)y * (size_t)img->width + (size_t)x;
            double q = rel_variance(img, x, y, img->spp ? img->spp[p] : spp, 0);
            sq += q;
            s += sqrt(q);
        }
    double mean_r = s / (double)npix;
    return mean_r > 0.0 ? (sq / (double)npix) / (mean_r * mean_r) : 1.0;
}

int sn_adaptive_init(SnAdaptive *ad, const SnRenderer *r, uint64_t spp_target, int rank, int ranks, char *err,
                     size_t errlen)
{
    memset(ad, 0, sizeof *ad);
    ad->npix = (size_t)r->width * (size_t)r->height;
    ad->rank = rank;
    ad->ranks = ranks > 1 ? ranks : 1;
    ad->plan = malloc(ad->npix * sizeof *ad->plan);
    ad->list = malloc(ad->npix * sizeof *ad->list);
    ad->own = malloc(ad->npix * sizeof *ad->own + 1);
    ad->given = malloc(ad->npix * sizeof *ad->given);
    ad->add = malloc(ad->npix * sizeof *ad->add);
    ad->segments = malloc(ad->npix * sizeof *ad->segments);
    ad->cost = malloc(ad->npix * sizeof *ad->cost);
    int bad = !ad->plan || !ad->list || !ad->own || !ad->given || !ad->add || !ad->segments || !ad->cost ||
              sn_image_alloc(&ad->est, r->width, r->height) || sn_image_alloc_var(&ad->est) ||
              sn_image_alloc_spp(&ad->est);
    if (bad) {
        sn_adaptive_free(ad);
        snprintf(err, errlen, "out of memory for adaptive sampling's plan (%dx%d)", r->width, r->height);
        return -1;
    }
    /* this process's pixels: every row, or under MPI the rows y = rank (mod ranks) */
    for (size_t p = 0; p < ad->npix; ++p)
        if ((p / (size_t)r->width) % (size_t)ad->ranks == (size_t)ad->rank) ad->own[ad->mine++] = (uint32_t)p;
    ad->job_target = spp_target * ad->npix;
    /* the uniform start: SN_ADAPTIVE_START_SPP a pixel, or the whole target when it is less */
    uint64_t start = SN_ADAPTIVE_START_SPP;
    if (spp_target && spp_target < start) start = spp_target;
    ad->level_end = start;
    ad->job_end = start * ad->npix;
    ad->round_end = start * ad->mine;
    return 0;
}

void sn_adaptive_free(SnAdaptive *ad)
{
    free(ad->plan);
    free(ad->list);
    free(ad->own);
    free(ad->given);
    free(ad->add);
    free(ad->segments);
    free(ad->cost);
    sn_image_free(&ad->est);
    memset(ad, 0, sizeof *ad);
}

int sn_adaptive_done(const SnAdaptive *ad, const SnRenderer *r)
{
    return ad->job_target && ad->job_end >= ad->job_target && ad->rounds > 0 && r->samples_done >= ad->round_end;
}

int sn_adaptive_waiting(const SnAdaptive *ad) { return ad->waiting; }

/* The next round's end, in samples of the whole image: the mean spp times the growth. */
static uint64_t job_next(const SnAdaptive *ad)
{
    uint64_t mean_spp = ad->job_end / ad->npix;
    uint64_t next = (uint64_t)ceil((double)mean_spp * SN_ADAPTIVE_GROWTH) * ad->npix;
    return ad->job_target && next > ad->job_target ? ad->job_target : next;
}

uint64_t sn_adaptive_plan_round(const SnAdaptive *ad, const SnImage *est, const float *segments, uint64_t sample_offset,
                                uint32_t *plan, int *flat, char *err, size_t errlen)
{
    uint64_t next = job_next(ad), done = 0;
    for (size_t i = 0; i < ad->npix; ++i) done += est->spp[i];
    *flat = 0;
    if (next <= done) return 0;
    if (sn_adaptive_plan(est, segments, next - done, plan, flat)) {
        snprintf(err, errlen, "out of memory planning adaptive sampling");
        return UINT64_MAX;
    }
    /* no pixel past the last sample index (a large --sample-offset): what does not fit is left
     * out, and a round with nothing left ends the render as if at its target */
    uint64_t planned = 0;
    for (size_t i = 0; i < ad->npix; ++i) {
        uint64_t room = SN_LAST_SAMPLE_INDEX - sample_offset - est->spp[i];
        if (plan[i] > room) plan[i] = (uint32_t)room;
        planned += plan[i];
    }
    return planned;
}

void sn_adaptive_begin_round(SnAdaptive *ad, const SnRenderer *r, const uint32_t *plan, uint64_t planned, int flat)
{
    ad->waiting = 0;
    if (planned == 0) { /* nothing left to give: the render is at its end */
        ad->job_target = ad->job_end; /* (never 0: the uniform start is in it) */
        ad->round_end = r->samples_done;
        return;
    }
    uint64_t next = job_next(ad);
    if (flat && ad->rounds == 1) { /* the first plan: the pixels are alike, and stay so */
        ad->uniform = 1;
        ad->job_end = next; /* the round it would have been: the next target check */
        ad->round_end = UINT64_MAX; /* done at the target only */
        return;
    }
    /* this process's pixels of the round in row-major order: neighbours share a packet, whose
     * rays then stay coherent (sorting them by count scattered the packets' pixels, and was slower) */
    size_t listed = 0;
    uint64_t mine = 0;
    for (size_t e = 0; e < ad->mine; ++e) {
        uint32_t i = ad->own[e];
        if (!plan[i]) continue;
        ad->plan[i] = plan[i];
        ad->cost[i] = r->pixel_spp[i] ? ad->segments[i] / (float)r->pixel_spp[i] : 1.0f;
        ad->list[listed++] = i;
        ad->given[i] = 0;
        mine += plan[i];
    }
    ad->listed = listed;
    ad->planned = mine;
    ad->offered = 0;
    ad->round_end = r->samples_done + mine;
    ad->job_end += planned;
    ad->rounds++;
}

/* Plans the round after the one that just ended from this process's image (one process: every
 * pixel is its own). 0 ok, -1 with err. */
static int plan_round(SnAdaptive *ad, SnRenderer *r, char *err, size_t errlen)
{
    if (job_next(ad) <= ad->job_end) { /* at the target */
        sn_adaptive_begin_round(ad, r, ad->plan, 0, 0);
        return 0;
    }
    int flat = 0;
    if (sn_renderer_read_costed(r, &ad->est, ad->segments, err, errlen)) return -1;
    uint64_t planned =
        sn_adaptive_plan_round(ad, &ad->est, ad->segments, r->sample_offset, ad->plan, &flat, err, errlen);
    if (planned == UINT64_MAX) return -1;
    sn_adaptive_begin_round(ad, r, ad->plan, planned, flat);
    return 0;
}

/* Gives each of this process's pixels n more samples (all alike): one process, every pixel. */
static int pass_level(SnAdaptive *ad, SnRenderer *r, uint32_t n, char *err, size_t errlen)
{
    if (ad->ranks == 1) return sn_renderer_pass(r, n, err, errlen);
    for (size_t e = 0; e < ad->mine; ++e) ad->add[ad->own[e]] = n;
    return sn_renderer_pass_counts(r, ad->add, ad->own, n ? ad->mine : 0, err, errlen);
}

/* A launch of nothing (at the target, or waiting for the job's plan). */
static int pass_idle(SnAdaptive *ad, SnRenderer *r, char *err, size_t errlen)
{
    return sn_renderer_pass_counts(r, ad->add, ad->own, 0, err, errlen);
}

int sn_adaptive_pass(SnAdaptive *ad, SnRenderer *r, uint32_t mean_spp, int *round_ended, char *err, size_t errlen)
{
    if (round_ended) *round_ended = 0;
    r->lane_cost = ad->rounds > 0 && !ad->uniform ? ad->cost : NULL;
    if (mean_spp == 0 || sn_adaptive_done(ad, r) || ad->waiting) return pass_idle(ad, r, err, errlen);
    if (ad->rounds == 0 || ad->uniform) { /* the uniform start, or after a flat first plan: all alike */
        uint64_t end = ad->rounds == 0 ? ad->level_end : ad->job_target ? ad->job_target / ad->npix : UINT64_MAX;
        uint64_t left = end - ad->level;
        uint32_t n = left < mean_spp ? (uint32_t)left : mean_spp;
        if (pass_level(ad, r, n, err, errlen)) return -1;
        ad->level += n;
        if (ad->rounds == 0) {
            if (ad->level >= ad->level_end) {
                ad->rounds = 1; /* the next pass plans the first adaptive round */
                ad->waiting = ad->ranks > 1; /* under MPI with the job's image, when every rank is here */
                if (round_ended) *round_ended = 1;
            }
            return 0;
        }
        if (ad->level * ad->npix >= ad->job_end) { /* the rounds it would have had time the checks */
            if (round_ended) *round_ended = 1;
            while (ad->job_end <= ad->level * ad->npix && (!ad->job_target || ad->job_end < ad->job_target))
                ad->job_end = job_next(ad);
        }
        if (ad->job_target && ad->level >= ad->job_target / ad->npix) { /* at the target */
            ad->job_end = ad->job_target;
            ad->round_end = r->samples_done;
        }
        return 0;
    }
    if (r->samples_done >= ad->round_end) {
        if (ad->ranks > 1) { /* the job plans the next round when every rank is here */
            ad->waiting = 1;
            return pass_idle(ad, r, err, errlen);
        }
        if (plan_round(ad, r, err, errlen)) return -1;
        if (ad->uniform) return sn_adaptive_pass(ad, r, mean_spp, round_ended, err, errlen);
        if (r->samples_done >= ad->round_end) return pass_idle(ad, r, err, errlen); /* at the target */
    }
    /* Each launch brings every pixel of the round to floor(plan x min(1, B / planned)) of its
     * plan, B the sum of the round's launch budgets so far: a launch is every pixel of the round
     * with a share of its samples, so that its packets' lanes get alike work (render.c lays them
     * out). Launches of whole plans, a few pixels each, gave some lanes 2 pixels of a noisy
     * region and others 3, and left lanes idle (docs/validation.md, "Adaptive sampling"). A launch
     * whose shares all round to nothing is skipped; the last gives what is left. */
    uint64_t budget = (uint64_t)mean_spp * ad->mine, total = 0;
    while (total == 0) {
        uint64_t cum = ad->offered += budget; /* launches' budgets vary: their sum grows */
        int last = cum >= ad->planned;
        for (size_t e = 0; e < ad->listed; ++e) {
            uint32_t i = ad->list[e], p = ad->plan[i];
            uint32_t want = last ? p : (uint32_t)floor((double)p * ((double)cum / (double)ad->planned));
            if (want > p) want = p;
            ad->add[i] = want - ad->given[i];
            ad->given[i] = want;
            total += ad->add[i];
        }
    }
    if (sn_renderer_pass_counts(r, ad->add, ad->list, ad->listed, err, errlen)) return -1;
    if (r->samples_done >= ad->round_end && round_ended) *round_ended = 1;
    return 0;
}
