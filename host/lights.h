/* lights.h — the lights next-event estimation samples (kernels/nee.cl): emissive spheres,
 * cylinders and frustums (cones included) chosen by power, and the background when it is not
 * black. Planes, unbounded, are found by BSDF sampling only. */
#ifndef SNELL_LIGHTS_H
#define SNELL_LIGHTS_H

#include "../kernels/layout.h"
#include "scene.h"

typedef struct {
    SnLight *lights;     /* emissive primitives, cumulative probabilities in order */
    int n;
    float bg_prob;       /* probability of sampling the background instead */
    sn_uint *prim_light; /* per primitive in pack order (host/pack.h's map): its light index or
                            SN_NO_LIGHT (planes are never sampled) */
    int n_prim;
} SnLightSet;

/* 0 ok, -1 out of memory. A scene with nothing to sample gets n = 0 and bg_prob = 0. */
int sn_lights_build(const SnScene *scene, SnLightSet *out);
void sn_lights_free(SnLightSet *ls);

/* Surface areas of an object: its trunk (or the whole sphere) and its caps at 'from' and 'to'
 * (0 for spheres and planes). */
void sn_object_areas(const SnSceneObject *o, double *trunk, double *cap_from, double *cap_to);

#endif
