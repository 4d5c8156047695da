/* image.h — in-memory RGB float images and their files: OpenEXR (the output) and PNG (preview).
 * Every writer is atomic: it writes PATH.tmp.<pid> and renames it over PATH, so a crash or a
 * full disk never leaves a truncated file under the final name. */
#ifndef SNELL_IMAGE_H
#define SNELL_IMAGE_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    int width, height;
    float *rgb; /* width*height*3 floats, row 0 at the top, linear radiance */
    float *var; /* NULL, or width*height*3 floats likewise: the estimated variance of each pixel's
                   mean (the EXR's variance.R, variance.G, variance.B) */
    uint32_t *spp; /* NULL (every pixel has the header's snell:spp samples), or width*height counts:
                      each pixel's own samples, from adaptive sampling (the EXR's 32-bit uint
                      channel `spp`) */
    float *odd; /* NULL, or width*height*3 floats: under the sobol sampler, the mean of each pixel's
                   odd-indexed samples (the EXR's odd.R, odd.G, odd.B; written only beside the
                   variance layer), which lets parts merge with their error estimate */
} SnImage;

/* A run of sample indices [begin, end) of the counter-based random streams. */
typedef struct {
    uint64_t begin, end;
} SnSampleRange;

/* The most disjoint sample ranges one image records (an MPI job of that many ranks). */
#define SN_MAX_SAMPLE_RANGES 1024

/* Header attributes snell writes into (and reads back from) its EXR files. */
typedef struct {
    uint64_t spp;           /* samples per pixel in this image (snell:spp) */
    uint64_t sample_offset; /* first sample index rendered (snell:sampleOffset) */
    uint32_t seed;          /* render.seed (snell:seed) */
    double seconds;         /* rendering wall time (snell:seconds) */
    char version[32];       /* renderer version (snell:version) */
    char scene[64];         /* the scene's hash, size and max depth: "HASH-WxH-dD" (snell:scene) */
    char precision[8];      /* "float" or "double" (snell:precision) */
    /* The estimator's settings, each its own attribute so that a refusal can name the one that
     * differs (with size, seed, precision and the scene above: the image's identity). */
    char integrator[8];     /* "path" or "nee", as it took effect (snell:integrator; "" if not recorded) */
    char sampler[12];       /* "sobol" (snell:sampler), or "" for independent samples: not recorded */
    uint32_t max_depth;     /* render.max_depth as rendered (snell:maxDepth; 0 if not recorded) */
    int has_snell;          /* on read: 1 if the file carried snell:spp */
    /* The image's estimated error (snell:estRMSE, snell:estRelMSE), each defined as `snell compare`
     * defines rmse and relmse against a reference (host/estimate.h); has_est 0: not recorded. */
    int has_est;
    double est_rmse, est_relmse;
    /* The sample indices in the image (snell:sampleRanges), sorted and disjoint, adjacent ones
     * joined; their lengths sum to spp. 0 ranges: not recorded (written without the attribute;
     * read from a file without it, the image holds [sample_offset, sample_offset + spp)).
     * -1 on read: the attribute is malformed or does not add up to spp. */
    int n_ranges;
    SnSampleRange ranges[SN_MAX_SAMPLE_RANGES];
} SnImageMeta;

int sn_image_alloc(SnImage *img, int width, int height); /* 0 ok, -1 out of memory */
void sn_image_free(SnImage *img); /* and its variance plane, if any */
int sn_image_alloc_var(SnImage *img); /* the (zeroed) variance plane of an allocated image; 0 ok */
int sn_image_alloc_spp(SnImage *img); /* the (zeroed) sample-count plane of an allocated image; 0 ok */
int sn_image_alloc_odd(SnImage *img); /* the (zeroed) odd-samples plane of an allocated image; 0 ok */

/* Upper bounds of the files the writers below make for a width x height image, header and
 * compression's worst case included: what an output needs on disk. */
unsigned long long sn_exr_size_bound(int width, int height, int with_spp, int with_odd); /* the spp channel, the odd layer too */
unsigned long long sn_png_size_bound(int width, int height);

/* All return 0 on success; on failure -1 with a one-line message (naming the path) in err.
 * sn_exr_write writes the variance layer when img->var is set, the spp channel when img->spp is,
 * and the estimates when finite; sn_exr_read fills img->var when the file has the three variance
 * channels and img->spp when it has a uint channel spp (else NULL). */
int sn_exr_write(const char *path, const SnImage *img, const SnImageMeta *meta, char *err, size_t errlen);
int sn_exr_read(const char *path, SnImage *img, SnImageMeta *meta, char *err, size_t errlen);
/* sRGB-encoded 8-bit PNG, radiance scaled by 2^exposure_ev and clamped to [0,1]. */
int sn_png_write(const char *path, const SnImage *img, double exposure_ev, char *err, size_t errlen);
/* 8-bit RGB that is already display-encoded (width*height*3 bytes, row 0 at the top), written
 * as a PNG tagged sRGB; the writer behind sn_png_write, shared with the false-colour diff. */
int sn_png_write_rgb8(const char *path, int width, int height, const uint8_t *rgb, char *err,
                      size_t errlen);

#endif
