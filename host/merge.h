/* merge.h — combining partial renders of one scene: the sample ranges they cover and the
 * per-pixel sums of their samples. Used wherever renders are combined: `snell merge`, a resumed
 * `snell reference`, and the ranks of an MPI render. A pixel of a combined image is the sum of
 * every part's samples divided by the total count, i.e. the parts' means weighted by their spp. */
#ifndef SNELL_MERGE_H
#define SNELL_MERGE_H

#include <stddef.h>
#include <stdint.h>

#include "image.h"

/* ---- sample ranges ---------------------------------------------------------------------- */

/* The ranges an image's header says it holds: m->ranges, or [sample_offset, +spp) for a file
 * without snell:sampleRanges (none when spp is 0). Returns the count, -1 when malformed. */
int sn_meta_ranges(const SnImageMeta *m, SnSampleRange *out);
/* The first sample index after every sample in the image (0 when it has none). */
uint64_t sn_meta_sample_end(const SnImageMeta *m);
/* Adds [add.begin, add.end) to the sorted, disjoint set (*n ranges), joining neighbours.
 * 0 ok; -1 when it overlaps a range already there (copied to *clash if non-NULL); -2 when the
 * set would need more than SN_MAX_SAMPLE_RANGES ranges. An empty range is a no-op. */
int sn_ranges_add(SnSampleRange *set, int *n, SnSampleRange add, SnSampleRange *clash);
/* Sets m->ranges (and n_ranges, sample_offset = the first index, spp = the total). */
void sn_meta_set_ranges(SnImageMeta *m, const SnSampleRange *set, int n);
/* "FIRST..LAST" for messages, both included (samples 0..7 are 8 samples), the convention of every
 * message and help text (K..K+spp-1); "none" for an empty range. The header says BEGIN+COUNT. */
void sn_range_text(SnSampleRange r, char *buf, size_t n);

/* ---- compatibility ---------------------------------------------------------------------- */

/* What keeps two snell renders (size aw x ah with header am, bw x bh with bm) from being
 * combined: NULL when nothing does; else the setting that differs — "size", "max depth",
 * "integrator", "seed", "precision" or "scene (camera, background, objects or materials)", or the
 * scene id when one image is from before snell:integrator (another identity) — with
 * the two values written to va and vb (n bytes each). With `same_expectation` only what changes
 * the image the samples converge to is compared (size, max depth, scene: a reference for
 * `snell converge` may have another seed, precision, integrator or sampler). */
const char *sn_meta_mismatch(int aw, int ah, const SnImageMeta *am, int bw, int bh, const SnImageMeta *bm,
                             int same_expectation, char *va, char *vb, size_t n);

/* ---- sums of samples -------------------------------------------------------------------- */

typedef struct {
    int width, height;
    double *sum;  /* width*height*3: per pixel and channel, the sum of every sample added */
    double *sq;   /* likewise, the sum of the samples' squares */
    int has_sq;   /* 0 once a part without its squares (no variance layer) was added */
    uint64_t spp; /* samples per pixel added: the header's (with per-pixel counts, the sum of the
                     parts' snell:spp, each the largest count of its part) */
    uint64_t *n;  /* NULL while every part had spp samples in each pixel; else width*height: each
                     pixel's samples (a part with an spp channel, from adaptive sampling, was added) */
    int sobol;    /* sq holds the odd-indexed samples' sums (kernels/render.cl acc_add), not squares */
    uint64_t n_odd;     /* sobol, every pixel alike: the odd sample indices among the spp added */
    uint64_t odd_first; /* sobol, per-pixel counts: every pixel's samples are [odd_first, + n) */
    uint64_t *n_odd_px; /* NULL, or width*height: sobol parts merged with per-pixel counts, each
                           pixel's odd sample indices (then n_odd and odd_first are not used) */
} SnSums;

int sn_sums_init(SnSums *s, int width, int height); /* zeros; 0 ok, -1 out of memory */
void sn_sums_free(SnSums *s);
void sn_sums_clear(SnSums *s); /* back to no samples (zeros, has_sq 1) */
/* Adds an image of means over spp samples (same size): sum += mean * spp, and with the image's
 * variance of the mean v (mean->var) the squares it implies, sq += spp (spp - 1) v + spp mean^2
 * (the sample variance's definition solved for the sum of squares). An image without mean->var
 * (an older file, or one of 1 spp, which has no variance) leaves has_sq 0: no estimate. */
/* With mean->spp (per-pixel counts) each pixel's own count is its spp. 0 ok, -1 out of memory. */
int sn_sums_add_mean(SnSums *s, const SnImage *mean, uint64_t spp);
/* Adds a sobol part (s->sobol set): its means and, from its odd samples' means (mean->odd), their
 * sums; the odd counts come from its nr sample ranges, or with per-pixel counts (mean->spp) from
 * the one range each pixel's samples are a prefix of. A part without mean->odd and mean->var, or
 * with counts over several ranges, leaves has_sq 0: no estimate. 0 ok, -1 out of memory. */
int sn_sums_add_sobol(SnSums *s, const SnImage *mean, uint64_t spp, const SnSampleRange *ranges, int nr);
/* The samples pixel i holds. */
uint64_t sn_sums_count(const SnSums *s, size_t pixel);
/* Keeps each pixel's count from now on (s->n, every pixel s->spp so far), for the first part with
 * counts of its own. 0 ok, -1 out of memory. */
int sn_sums_count_per_pixel(SnSums *s);
/* The mean of the samples added (zeros when none): img must be allocated at the size; when
 * img->var is allocated and the squares are known, the variance of each pixel's mean (and under
 * sobol, with img->odd allocated, the odd samples' means); when img->spp is allocated, each
 * pixel's count (which must fit 32 bits: sample indices do). */
void sn_sums_mean(const SnSums *s, SnImage *img);

#endif
