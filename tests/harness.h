/* harness.h — test helpers: render a scene given as JSON text through the same library the snell
 * binary uses, and compare images. Tests read like specifications on top of these. */
#ifndef SNELL_TEST_HARNESS_H
#define SNELL_TEST_HARNESS_H

#include <stdint.h>
#include <stdio.h>

#include "check.h"
#include "cl_device.h"
#include "image.h"

typedef struct {
    uint64_t spp;                /* 0: the scene's */
    uint32_t samples_per_launch; /* 0: one launch of all samples */
    int use_double;
    int all_features;            /* build the all-features kernel */
    long long seed;              /* -1: the scene's */
    int width, height;           /* 0: the scene's */
    const char *kernel_options;  /* extra build options, or NULL */
    int path_only;               /* plain path tracing: no next-event estimation */
    int lanes;                   /* paths a work-item traces at once (0: by device) */
    unsigned pixels_per_lane;    /* 0: the renderer's choice */
    double **sums;               /* when set: gets the raw per-pixel sums (3 a pixel; caller frees) */
    uint64_t *segments, *slots;  /* when set: path segments traced and lane slots used */
    double **squares;            /* when set: the raw per-pixel sums of squares (likewise) */
    int variance;                /* img gets its variance plane (img->var) */
    int accel;                   /* 0: the scene's choice; 1: flat loops; 2: the BVH */
    int sampler;                 /* SN_SAMPLER_*; -1: independent, whatever the scene says (the
                                    statistics and references these tests calibrate assume it) */
    uint64_t sample_offset;      /* the first sample index */
} TestRender;

#define TEST_RENDER_DEFAULTS {0, 0, 0, 0, -1, 0, 0, NULL, 0, 0, 0, NULL, NULL, NULL, NULL, 0, 0, -1, 0}

/* OpenCL device 0, opened once for every render of the test (REQUIRE). */
SnCl *th_cl(void);

/* Renders the scene JSON (or the scene file at path, with th_render_file). Returns 0 and fills img
 * (caller frees) and *nonfinite; on failure prints why and returns -1. */
int th_render_json(const char *json, const TestRender *opt, SnImage *img, uint64_t *nonfinite);
int th_render_file(const char *path, const TestRender *opt, SnImage *img, uint64_t *nonfinite);
/* Set by a test's self-check: every render fails (as a broken kernel or device would), to prove
 * that a failed render fails its case rather than making it disappear. */
extern int th_fail_renders;

/* Writes text to a fresh temporary file; returns its path (one of 16 static buffers, in turn). */
const char *th_temp_file(const char *text);
/* A fresh directory for the test's files, $TMPDIR/snell-NAME-XXXXXX (/tmp without TMPDIR), made
 * once (REQUIRE); th_path(file) names a file in it (one of 32 static buffers, in turn);
 * th_remove_temp_dir removes it and everything in it. */
const char *th_temp_dir(const char *name);
const char *th_path(const char *file);
void th_remove_temp_dir(void);

/* Calls fn(path, file name, user) for every *.json in dir, in the order of their names; returns
 * how many. A dir that cannot be read fails the test (REQUIRE). */
int th_for_each_scene(const char *dir, void (*fn)(const char *path, const char *name, void *user), void *user);

/* Decodes the PNG at path to 8-bit RGB (caller frees *rgb): 0, or -1 with *rgb NULL. */
int th_png_read(const char *path, int *w, int *h, uint8_t **rgb);

int th_images_identical(const SnImage *a, const SnImage *b);
long th_count_nonfinite(const SnImage *img);
/* The mean of every pixel value (R, G and B). */
double th_image_mean(const SnImage *img);
/* Variance of that mean from two independent renders: each pixel's variance estimated by half its
 * squared difference between them. */
double th_mean_variance(const SnImage *a, const SnImage *b);
/* relMSE of a against b: the mean of (a - b)^2 / (b^2 + 1e-4) over every pixel value (snell
 * compare's, without its exclusion of non-finite values). */
double th_relmse(const SnImage *a, const SnImage *b);

#endif
