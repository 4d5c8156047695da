/* feature_set.c — derive a scene's feature set and the build options that select its kernel code. */
#include "feature_set.h"

#include <stdio.h>
#include <string.h>

#include "bvh.h"

const SnFeatureInfo sn_feature_info[SN_FEAT_COUNT] = {
    [SN_FEAT_SPHERE] = {"sphere", "SN_HAS_SPHERE"},
    [SN_FEAT_PLANE] = {"plane", "SN_HAS_PLANE"},
    [SN_FEAT_CYLINDER] = {"cylinder", "SN_HAS_CYLINDER"},
    [SN_FEAT_FRUSTUM] = {"frustum", "SN_HAS_FRUSTUM"},
    [SN_FEAT_DIFFUSE] = {"diffuse", "SN_HAS_DIFFUSE"},
    [SN_FEAT_MIRROR] = {"mirror", "SN_HAS_MIRROR"},
    [SN_FEAT_DIELECTRIC] = {"dielectric", "SN_HAS_DIELECTRIC"},
    [SN_FEAT_EMITTER] = {"emitter", "SN_HAS_EMITTER"},
    [SN_FEAT_EMISSION] = {"emission", "SN_HAS_EMISSION"},
    [SN_FEAT_BACKGROUND] = {"background", "SN_HAS_BACKGROUND"},
    [SN_FEAT_NEE] = {"nee", "SN_HAS_NEE"},
    [SN_FEAT_BVH] = {"bvh", "SN_HAS_BVH"},
};

static const SnFeature object_feature[SN_SCENE_OBJ_TYPES] = {
    [SN_SCENE_SPHERE] = SN_FEAT_SPHERE,
    [SN_SCENE_PLANE] = SN_FEAT_PLANE,
    [SN_SCENE_CYLINDER] = SN_FEAT_CYLINDER,
    [SN_SCENE_FRUSTUM] = SN_FEAT_FRUSTUM,
};

static const SnFeature material_feature[SN_SCENE_MAT_TYPES] = {
    [SN_SCENE_DIFFUSE] = SN_FEAT_DIFFUSE,
    [SN_SCENE_MIRROR] = SN_FEAT_MIRROR,
    [SN_SCENE_DIELECTRIC] = SN_FEAT_DIELECTRIC,
    [SN_SCENE_EMITTER] = SN_FEAT_EMITTER,
};

void sn_features_of_scene(const SnScene *s, SnFeatures *f)
{
    memset(f, 0, sizeof *f);
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        const SnSceneMaterial *m = &s->materials[o->material];
        f->on[object_feature[o->type]] = 1;
        ++f->count[o->type];
        f->on[material_feature[m->type]] = 1;
        if (m->emission[0] > 0 || m->emission[1] > 0 || m->emission[2] > 0) f->on[SN_FEAT_EMISSION] = 1;
    }
    if (s->background[0] > 0 || s->background[1] > 0 || s->background[2] > 0) f->on[SN_FEAT_BACKGROUND] = 1;
    /* light sampling pays where a diffuse surface can see a sampleable light: an emissive sphere,
     * cylinder or frustum, or the background (host/lights.c; planes are not sampled) */
    int prim_light = 0;
    for (int i = 0; i < s->n_objects; ++i) {
        const double *e = s->materials[s->objects[i].material].emission;
        if (s->objects[i].type != SN_SCENE_PLANE && (e[0] > 0 || e[1] > 0 || e[2] > 0)) prim_light = 1;
    }
    f->on[SN_FEAT_NEE] = f->on[SN_FEAT_DIFFUSE] && (prim_light || f->on[SN_FEAT_BACKGROUND]);
    f->on[SN_FEAT_BVH] = f->count[SN_SCENE_SPHERE] + SN_BVH_CAPPED_WEIGHT * (f->count[SN_SCENE_CYLINDER] + f->count[SN_SCENE_FRUSTUM])
                         >= SN_BVH_MIN_WEIGHT;
    for (int t = 0; t < SN_SCENE_OBJ_TYPES; ++t)
        if (f->count[t] > SN_FIXED_COUNT_MAX) f->count[t] = -1;
}

void sn_features_all(SnFeatures *f)
{
    memset(f, 0, sizeof *f);
    for (int i = 0; i < SN_FEAT_COUNT; ++i) f->on[i] = 1;
    for (int t = 0; t < SN_SCENE_OBJ_TYPES; ++t) f->count[t] = -1;
}

int sn_features_nee_effective(const SnFeatures *f, const SnScene *s)
{
    SnFeatures own;
    sn_features_of_scene(s, &own);
    return f->on[SN_FEAT_NEE] && own.on[SN_FEAT_NEE];
}

void sn_features_options(const SnFeatures *f, char *buf, size_t n)
{
    for (int i = 0; i < SN_FEAT_COUNT; ++i) {
        if (!f->on[i]) continue;
        size_t len = strlen(buf);
        snprintf(buf + len, n > len ? n - len : 0, " -D%s", sn_feature_info[i].define);
    }
    static const char *const count_define[SN_SCENE_OBJ_TYPES] = {
        [SN_SCENE_SPHERE] = "SN_N_SPHERE",
        [SN_SCENE_PLANE] = "SN_N_PLANE",
        [SN_SCENE_CYLINDER] = "SN_N_CYLINDER",
        [SN_SCENE_FRUSTUM] = "SN_N_FRUSTUM",
    };
    for (int t = 0; t < SN_SCENE_OBJ_TYPES; ++t) {
        if (f->count[t] <= 0 || !f->on[object_feature[t]]) continue;
        size_t len = strlen(buf);
        snprintf(buf + len, n > len ? n - len : 0, " -D%s=%d", count_define[t], f->count[t]);
    }
}
