/* feature_set.h — what a scene needs from the kernel. The program is built with one -D option per
 * feature present, and code for absent features is removed by the preprocessor: this is the only
 * way primitives, materials and integrator paths reach the kernel. */
#ifndef SNELL_FEATURE_SET_H
#define SNELL_FEATURE_SET_H

#include <stddef.h>

#include "scene.h"

typedef enum {
    SN_FEAT_SPHERE,
    SN_FEAT_PLANE,
    SN_FEAT_CYLINDER,
    SN_FEAT_FRUSTUM,
    SN_FEAT_DIFFUSE,
    SN_FEAT_MIRROR,
    SN_FEAT_DIELECTRIC,
    SN_FEAT_EMITTER,  /* the emitter material (paths end on it) */
    SN_FEAT_EMISSION, /* some material emits */
    SN_FEAT_BACKGROUND, /* the background is not black */
    SN_FEAT_NEE,        /* next-event estimation: lights to sample and diffuse surfaces to light */
    SN_FEAT_BVH,        /* rays traverse a BVH over the bounded primitives instead of testing each */
    SN_FEAT_COUNT
} SnFeature;

/* Primitive counts up to this are baked into the program (-DSN_N_SPHERE=9, ...): the loops over
 * primitives get constant trip counts, which the compiler may unroll; larger counts stay kernel
 * arguments only. */
#define SN_FIXED_COUNT_MAX 16

typedef struct {
    unsigned char on[SN_FEAT_COUNT];
    int count[SN_SCENE_OBJ_TYPES]; /* objects of each type baked in, or -1: a kernel argument */
    int lanes; /* paths a work-item traces at once (SN_LANES: 1, 4, 8, 16); 0: chosen by the device */
    int per_pixel_counts; /* adaptive sampling: each pixel takes its own count of samples a launch
                             (SN_PER_PIXEL_COUNTS); else every pixel the same */
    int sampler; /* SN_SAMPLER_* (scene.h): SN_SAMPLER_SOBOL builds -DSN_SAMPLER_SOBOL */
    const char *extra_options; /* more build options (the tests' variants), or NULL */
} SnFeatures;

/* Every feature the scene format has is in the kernel: a scene the loader accepts renders, so
 * there is nothing to check between loading and building. */
typedef struct {
    const char *name;   /* as shown by `snell info` */
    const char *define; /* the build option's macro */
} SnFeatureInfo;

extern const SnFeatureInfo sn_feature_info[SN_FEAT_COUNT];

/* Features a scene uses (only materials referenced by objects count). */
void sn_features_of_scene(const SnScene *scene, SnFeatures *out);
/* Every feature and no baked-in counts, for --no-specialize. */
void sn_features_all(SnFeatures *out);
/* Whether next-event estimation takes effect in a render with features f: built in, and the scene
 * has a diffuse surface and a light to sample (otherwise the kernel's NEE code adds nothing and
 * changes no bit). What the image header records as its integrator. */
int sn_features_nee_effective(const SnFeatures *f, const SnScene *scene);
/* Appends " -DSN_HAS_X" for each feature on, and " -DSN_N_X=n" for each baked-in count, to buf. */
void sn_features_options(const SnFeatures *f, char *buf, size_t n);

#endif
