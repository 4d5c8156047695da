/* lights.h — the lights next-event estimation samples (kernels/nee.cl): emissive spheres chosen by
 * power, and the background when it is not black. */
#ifndef SNELL_LIGHTS_H
#define SNELL_LIGHTS_H

#include "../kernels/layout.h"
#include "scene.h"

typedef struct {
    SnLight *lights;       /* emissive spheres, cumulative probabilities in order */
    int n;
    float bg_prob;         /* probability of sampling the background instead */
    sn_uint *sphere_light; /* per sphere (pack order): light index or SN_NO_LIGHT */
    int n_sphere;
} SnLightSet;

/* 0 ok, -1 out of memory. A scene with nothing to sample gets n = 0 and bg_prob = 0. */
int sn_lights_build(const SnScene *scene, SnLightSet *out);
void sn_lights_free(SnLightSet *ls);

#endif
