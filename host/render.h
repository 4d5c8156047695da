/* render.h — the progressive render loop on one OpenCL device: buffers, launches, read-back.
 * One launch adds `samples` samples per pixel to the device's accumulation buffer; the host reads
 * it back only when an image is wanted. */
#ifndef SNELL_RENDER_H
#define SNELL_RENDER_H

#include <stdint.h>

#include "cl_device.h"
#include "feature_set.h"
#include "image.h"
#include "lights.h"
#include "merge.h"
#include "pack.h"
#include "scene.h"

typedef struct {
    SnCl *cl;
    cl_program program;
    cl_kernel kernel;
    cl_mem accum, geom, prim_mat, materials, camera, stats;
    cl_mem lights, prim_light; /* next-event estimation (NULL without it) */
    cl_mem bvh_nodes, bvh_refs; /* the BVH (16-byte placeholders without it) */
    size_t bvh_nodes_n, bvh_leaves; /* 0 without a BVH */
    int bvh_depth;
    double bvh_sah, bvh_build_seconds;
    int n_lights;
    float bg_prob;
    int width, height;
    int use_double;
    int lanes;          /* paths a work-item traces at once (SN_LANES) */
    size_t local_size;  /* work-items a work-group */
    unsigned pixels_per_lane; /* pixels a lane traces in turn; 0: chosen for the device and image (tests
                                 set it to show it changes no bits) */
    uint32_t seed;
    uint32_t max_depth;
    int sampler;            /* SN_SAMPLER_*: with Sobol' the accumulators' second sums are the odd samples' */
    uint64_t sample_offset; /* first sample index of this render */
    uint64_t spp_done;      /* samples per pixel accumulated so far (per-pixel counts: the largest) */
    /* Per-pixel counts (features->per_pixel_counts): each pixel's samples so far, on the host;
     * the buffers of the launch's per-pixel first sample index and count. NULL otherwise. */
    uint32_t *pixel_spp;
    uint32_t *staging;      /* a launch's list: pixels, first sample indices, counts */
    const float *lane_cost; /* per pixel, what a sample costs (path segments): a per-pixel launch
                               deals its lanes alike work by count x cost; NULL: by count. The
                               caller's (adaptive.c), set before each launch */
    cl_mem pixel_list, pixel_begin, pixel_count;
    /* read-back staging (render.c), allocated at the first read and kept: an adaptive render reads
     * the image every round, and fresh buffers cost their page faults each time */
    unsigned char *readback_raw;
    double *readback_sums, *readback_sq;
    uint64_t samples_done;  /* samples accumulated so far, all pixels together */
    double kernel_seconds;  /* wall time spent in launches */
    double build_seconds;
    size_t device_bytes;    /* every buffer this renderer allocated on the device */
    char options[1024];     /* the program's build options */
} SnRenderer;

/* Paths a work-item traces at once: f->lanes when set, else 16 float or 8 double lanes (one
 * AVX-512 register) on a CPU device, whose compiler does not vectorise across work-items (8 float
 * lanes for a BVH where the device's native float vector is 8 wide: AVX2), and 1 on other
 * devices, whose hardware runs work-items in SIMD already. */
int sn_render_lanes(const SnFeatures *f, int is_cpu, unsigned native_float, int use_double);
/* The program's build options for a feature set, precision and lane count (what `snell info`
 * prints). */
void sn_render_build_options(const SnFeatures *f, int use_double, int lanes, char *buf, size_t n);

/* Builds the program for `features` (and precision), creates buffers and uploads the scene.
 * kernel_dir: load kernels from there instead of the embedded copies (NULL: embedded). */
int sn_renderer_init(SnRenderer *r, SnCl *cl, const SnScene *scene, const SnFeatures *features, int use_double,
                     const char *kernel_dir, char *err, size_t errlen);
/* Adds `samples` samples per pixel (one launch, waited for). */
int sn_renderer_pass(SnRenderer *r, uint32_t samples, char *err, size_t errlen);
/* With per-pixel counts: adds add[i] samples to pixel i (row-major; one launch, waited for), each
 * pixel's next ones in its own sequence, so a pixel's sums depend only on its total count. The
 * pixels are traced in the order of list (n entries; NULL: all, row-major), pixels not in it get
 * none: pixels of alike counts next to each other keep the lanes of a packet equally busy. */
int sn_renderer_pass_counts(SnRenderer *r, const uint32_t *add, const uint32_t *list, size_t n, char *err,
                            size_t errlen);
/* The mean of the samples so far (zeros before any). img must be allocated at the render size;
 * when img->var is allocated too, it gets each pixel's variance of the mean (sn_var_of_mean);
 * when img->spp is, each pixel's count. */
int sn_renderer_read(SnRenderer *r, SnImage *img, char *err, size_t errlen);
/* As sn_renderer_read, and each pixel's path segments into `segments` (width*height floats) in the
 * same read-back (a renderer with per-pixel counts: adaptive sampling's plan). */
int sn_renderer_read_costed(SnRenderer *r, SnImage *img, float *segments, char *err, size_t errlen);
/* The raw sums of the samples so far (not the mean) for pixels [first, first + count) in
 * row-major order: out gets 3*count doubles, R, G, B, each the device's sum plus its
 * compensation term. Combining renders adds these; the mean is their total over the spp. */
int sn_renderer_read_sums(SnRenderer *r, size_t first, size_t count, double *out, char *err, size_t errlen);
/* Each pixel's path segments so far (a renderer with per-pixel counts: adaptive sampling's cost
 * of a sample; exact to 2^24 a pixel), width*height floats. 0 ok, -1 with err. */
int sn_renderer_read_segments(SnRenderer *r, float *out, char *err, size_t errlen);
/* As sn_renderer_read_sums, and the sums of the samples' squares into `squares` (3*count
 * doubles, likewise); either output may be NULL. */
int sn_renderer_read_moments(SnRenderer *r, size_t first, size_t count, double *sums, double *squares, char *err,
                             size_t errlen);
/* Adds the sums and sums of squares of every pixel to s (of the render's size), spp_done to
 * s->spp, and with per-pixel counts each pixel's to s->n. */
int sn_renderer_add_to_sums(SnRenderer *r, SnSums *s, char *err, size_t errlen);
/* Samples per pixel so far: every pixel's, or with per-pixel counts their mean, rounded down. */
static inline uint64_t sn_renderer_spp(const SnRenderer *r)
{
    return r->pixel_spp ? r->samples_done / ((uint64_t)r->width * (uint64_t)r->height) : r->spp_done;
}
/* The same unrounded: what a frame's and the summary's "spp" say. */
static inline double sn_renderer_mean_spp(const SnRenderer *r)
{
    return r->pixel_spp ? (double)r->samples_done / ((double)r->width * (double)r->height) : (double)r->spp_done;
}
/* Non-finite samples the kernel counted (and dropped) so far. */
int sn_renderer_nonfinite(SnRenderer *r, uint64_t *count, char *err, size_t errlen);
/* Rays the kernel traced so far: path segments (camera rays and rays leaving scattering events)
 * and shadow rays of next-event estimation. */
int sn_renderer_rays(SnRenderer *r, uint64_t *segments, uint64_t *shadow, char *err, size_t errlen);
/* BVH traversal so far: node visits by packets, visits x the lanes whose rays entered, leaf primitive
 * solves (all 0 without a BVH). */
int sn_renderer_traversal(SnRenderer *r, uint64_t *nodes, uint64_t *node_lanes, uint64_t *prims, char *err,
                          size_t errlen);
/* Lane slots of the bounce loop so far (steps times lanes): segments / slots is the share of lanes
 * that did useful work. */
int sn_renderer_lane_slots(SnRenderer *r, uint64_t *slots, char *err, size_t errlen);
void sn_renderer_free(SnRenderer *r);

/* Bytes the renderer keeps on the device per pixel. */
size_t sn_renderer_bytes_per_pixel(int use_double);

#endif
