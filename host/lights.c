/* lights.c — light selection probabilities for next-event estimation.
 * A sphere emitting radiance Le (Lambertian) has power pi * Le * 4 pi r^2; the uniform background
 * is given the power it delivers into the scene's bounding sphere, pi * Lb * 4 pi R^2. Choosing by
 * luminance-weighted power is only a proposal: any positive probabilities keep the estimate
 * unbiased (the MIS weights use the same numbers). */
#include "lights.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static double luminance(const double c[3]) { return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]; }

/* Radius of a sphere bounding every finite object (planes are unbounded and left out). */
static double scene_radius(const SnScene *s)
{
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    int any = 0;
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        if (o->type == SN_SCENE_PLANE) continue;
        double r = o->r0 > o->r1 ? o->r0 : o->r1;
        const double *pts[2] = {o->a, o->type == SN_SCENE_SPHERE ? o->a : o->b};
        for (int p = 0; p < 2; ++p)
            for (int k = 0; k < 3; ++k) {
                lo[k] = fmin(lo[k], pts[p][k] - r);
                hi[k] = fmax(hi[k], pts[p][k] + r);
            }
        any = 1;
    }
    if (!any) return 1.0;
    double d2 = 0;
    for (int k = 0; k < 3; ++k) d2 += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    return 0.5 * sqrt(d2);
}

int sn_lights_build(const SnScene *s, SnLightSet *ls)
{
    memset(ls, 0, sizeof *ls);
    int n_sphere = 0, n_light = 0, diffuse = 0;
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        const SnSceneMaterial *m = &s->materials[o->material];
        diffuse |= m->type == SN_SCENE_DIFFUSE;
        if (o->type != SN_SCENE_SPHERE) continue;
        ++n_sphere;
        n_light += luminance(m->emission) > 0;
    }
    ls->n_sphere = n_sphere;
    ls->lights = calloc(n_light ? (size_t)n_light : 1, sizeof *ls->lights);
    ls->sphere_light = calloc(n_sphere ? (size_t)n_sphere : 1, sizeof *ls->sphere_light);
    double *power = calloc(n_light ? (size_t)n_light : 1, sizeof *power);
    if (!ls->lights || !ls->sphere_light || !power) {
        free(power);
        sn_lights_free(ls);
        return -1;
    }
    double total = 0;
    int k = 0, si = 0;
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        if (o->type != SN_SCENE_SPHERE) continue;
        double lum = luminance(s->materials[o->material].emission);
        ls->sphere_light[si] = SN_NO_LIGHT;
        if (lum > 0 && diffuse) {
            power[k] = M_PI * lum * 4 * M_PI * o->r0 * o->r0;
            total += power[k];
            ls->lights[k].sphere = (sn_uint)si;
            ls->sphere_light[si] = (sn_uint)k;
            ++k;
        }
        ++si;
    }
    double bg = 0;
    if (diffuse && luminance(s->background) > 0) {
        double r = scene_radius(s);
        bg = M_PI * luminance(s->background) * 4 * M_PI * r * r;
    }
    total += bg;
    ls->n = k;
    if (total > 0) {
        double cdf = 0;
        ls->bg_prob = (float)(bg / total);
        cdf = ls->bg_prob;
        for (int i = 0; i < k; ++i) {
            ls->lights[i].prob = (float)(power[i] / total);
            cdf += ls->lights[i].prob;
            ls->lights[i].cdf = (float)cdf;
        }
        if (k) ls->lights[k - 1].cdf = 1.0f; /* no gap from rounding at the top */
    }
    free(power);
    return 0;
}

void sn_lights_free(SnLightSet *ls)
{
    free(ls->lights);
    free(ls->sphere_light);
    memset(ls, 0, sizeof *ls);
}
