/* lights.c — the lights of next-event estimation and their selection probabilities.
 * An emitter of radiance Le (the same from either side, Lambertian) and surface area A is given the
 * power pi * Le * A, Le its luminance: a sphere 4 pi r^2, a capped primitive its trunk (cylinder
 * 2 pi r len, frustum pi (r0 + r1) slant) plus its caps pi r0^2 and pi r1^2 (a closed surface is
 * seen from outside on one side only, so its inside is not counted). The uniform background is
 * given the power it delivers into the scene's bounding sphere, pi * Lb * 4 pi R^2. Choosing by
 * luminance-weighted power is only a proposal: any positive probabilities keep the estimate
 * unbiased (the MIS weights use the same numbers). A capped light's caps and trunk are chosen by
 * area, so that its points are uniform in area (kernels/nee.cl). */
#include "lights.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "pack.h"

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

void sn_object_areas(const SnSceneObject *o, double *trunk, double *cap_from, double *cap_to)
{
    *trunk = *cap_from = *cap_to = 0;
    if (o->type == SN_SCENE_SPHERE) *trunk = 4 * M_PI * o->r0 * o->r0;
    if (o->type != SN_SCENE_CYLINDER && o->type != SN_SCENE_FRUSTUM) return;
    double r1 = o->type == SN_SCENE_CYLINDER ? o->r0 : o->r1, len2 = 0;
    for (int k = 0; k < 3; ++k) len2 += (o->b[k] - o->a[k]) * (o->b[k] - o->a[k]);
    *trunk = M_PI * (o->r0 + r1) * sqrt(len2 + (r1 - o->r0) * (r1 - o->r0));
    *cap_from = M_PI * o->r0 * o->r0;
    *cap_to = M_PI * r1 * r1;
}

/* A sphere bounding object o: centre c, radius (returned). */
static double bounding_sphere(const SnSceneObject *o, double c[3])
{
    if (o->type == SN_SCENE_SPHERE) {
        memcpy(c, o->a, 3 * sizeof *c);
        return o->r0;
    }
    double r1 = o->type == SN_SCENE_CYLINDER ? o->r0 : o->r1, r = o->r0 > r1 ? o->r0 : r1, h2 = 0;
    for (int k = 0; k < 3; ++k) {
        c[k] = 0.5 * (o->a[k] + o->b[k]);
        h2 += 0.25 * (o->b[k] - o->a[k]) * (o->b[k] - o->a[k]);
    }
    return sqrt(h2 + r * r);
}

/* Bit j for each of the first 32 spheres that hold light object o strictly inside, with a margin
 * of 1e-6 of the sphere's radius for the kernel's float copies of both. A segment from a point
 * inside or on a sphere to a point inside it stays inside it (a ball is convex), so such a sphere
 * cannot hide the light from a point inside or on it: the shadow search leaves it out there
 * (SmallptGPU's box is inside its six radius-1e4 wall spheres, as is its light). */
static sn_uint spheres_around(const SnSceneObject *const first32[32], int n32, const SnSceneObject *o)
{
    double c[3], r = bounding_sphere(o, c);
    sn_uint mask = 0;
    for (int j = 0; j < n32; ++j) {
        const SnSceneObject *w = first32[j];
        double d2 = 0;
        for (int k = 0; k < 3; ++k) d2 += (c[k] - w->a[k]) * (c[k] - w->a[k]);
        if (w != o && sqrt(d2) + r < w->r0 * (1 - 1e-6)) mask |= (sn_uint)1 << j;
    }
    return mask;
}

int sn_lights_build(const SnScene *s, SnLightSet *ls)
{
    memset(ls, 0, sizeof *ls);
    int n_light = 0, diffuse = 0;
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        diffuse |= s->materials[o->material].type == SN_SCENE_DIFFUSE;
        n_light += o->type != SN_SCENE_PLANE && luminance(s->materials[o->material].emission) > 0;
    }
    /* the map is over every primitive in pack order (host/pack.c), as the materials' is */
    SnPackMap map;
    size_t *slot = malloc((s->n_objects ? (size_t)s->n_objects : 1) * sizeof *slot);
    if (slot) sn_pack_map(s, &map, slot);
    ls->n_prim = s->n_objects;
    ls->lights = calloc(n_light ? (size_t)n_light : 1, sizeof *ls->lights);
    ls->prim_light = malloc((ls->n_prim ? (size_t)ls->n_prim : 1) * sizeof *ls->prim_light);
    double *power = calloc(n_light ? (size_t)n_light : 1, sizeof *power);
    if (!slot || !ls->lights || !ls->prim_light || !power) {
        free(slot);
        free(power);
        sn_lights_free(ls);
        return -1;
    }
    /* the first 32 spheres, once: a light's mask is then 32 tests, not a scan of the objects */
    const SnSceneObject *first32[32];
    int n32 = 0;
    for (int i = 0; i < s->n_objects && n32 < 32; ++i)
        if (s->objects[i].type == SN_SCENE_SPHERE) first32[n32++] = &s->objects[i];
    double total = 0;
    int k = 0;
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        size_t prim = slot[i];
        sn_uint kind = sn_pack_kind(o->type);
        ls->prim_light[prim] = SN_NO_LIGHT;
        if (o->type == SN_SCENE_PLANE) continue;
        double lum = luminance(s->materials[o->material].emission), trunk, cap_from, cap_to;
        if (!(lum > 0 && diffuse)) continue;
        sn_object_areas(o, &trunk, &cap_from, &cap_to);
        double area = trunk + cap_from + cap_to;
        /* an emitter too small for a float area (a sphere of radius 1e-300: r^2 is 0) cannot be
         * sampled (its pdf would be 1/0, its cap shares 0/0) and sends no power anyway: BSDF paths
         * find it, as they find every emitter */
        if (!(area >= (double)FLT_MIN && (float)area <= FLT_MAX)) continue;
        power[k] = M_PI * lum * area;
        total += power[k];
        ls->lights[k].kind = kind;
        ls->lights[k].index = (sn_uint)(prim - map.first[kind]);
        ls->lights[k].area = (float)area;
        ls->lights[k].p_from = (float)(cap_from / area);
        ls->lights[k].p_to = (float)(cap_to / area);
        ls->lights[k].inside = spheres_around(first32, n32, o);
        ls->prim_light[prim] = (sn_uint)k;
        ++k;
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
    free(slot);
    return 0;
}

void sn_lights_free(SnLightSet *ls)
{
    free(ls->lights);
    free(ls->prim_light);
    memset(ls, 0, sizeof *ls);
}
