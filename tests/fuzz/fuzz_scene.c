/* fuzz_scene.c — libFuzzer target for the scene loader (host/scene.c) and what consumes a loaded
 * scene: feature derivation (feature_set.c), packing in float and double (pack.c) and the light
 * list (lights.c). Built with clang -fsanitize=fuzzer,address,undefined (tests/CMakeLists.txt);
 * replay.c runs the same function on saved inputs in the ordinary build.
 *
 * Any input must either fail with a one-line message that names the file, or load a scene that
 * keeps every promise scene.h makes (finite, in range, resolved material indices) and packs into
 * buffers with no infinity or NaN for the kernel. A broken promise aborts: a finding. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "feature_set.h"
#include "lights.h"
#include "pack.h"
#include "scene.h"

#define NAME "fuzz.json"

static void broken(const char *what, const char *detail)
{
    fprintf(stderr, "fuzz_scene: broken promise: %s (%s)\n", what, detail ? detail : "");
    abort();
}

#define PROMISE(cond, detail)                  \
    do {                                       \
        if (!(cond)) broken(#cond, (detail));  \
    } while (0)

/* One line of valid UTF-8 without control characters, naming the file. */
static void check_message(const char *err, size_t errlen)
{
    size_t n = strnlen(err, errlen);
    PROMISE(n > 0 && n < errlen, "message empty or unterminated");
    PROMISE(strncmp(err, NAME, strlen(NAME)) == 0 && (err[strlen(NAME)] == ':'), err);
    for (const unsigned char *p = (const unsigned char *)err; *p;) {
        PROMISE(*p >= 0x20 && *p != 0x7f, err);
        size_t len = *p < 0x80 ? 1 : (*p & 0xe0) == 0xc0 ? 2 : (*p & 0xf0) == 0xe0 ? 3 : (*p & 0xf8) == 0xf0 ? 4 : 0;
        PROMISE(len > 0, err);
        for (size_t i = 1; i < len; ++i) PROMISE((p[i] & 0xc0) == 0x80, err);
        p += len;
    }
}

static int finite3(const double v[3], double bound)
{
    for (int i = 0; i < 3; ++i)
        if (!isfinite(v[i]) || fabs(v[i]) > bound) return 0;
    return 1;
}

static int nonneg3(const double v[3]) { return finite3(v, SN_MAX_MAGNITUDE) && v[0] >= 0 && v[1] >= 0 && v[2] >= 0; }

static void check_scene(const SnScene *s)
{
    char msg[256];
    PROMISE(s->width >= 1 && s->width <= SN_MAX_IMAGE_SIDE && s->height >= 1 && s->height <= SN_MAX_IMAGE_SIDE, "");
    PROMISE(s->spp >= 1 && (double)s->spp <= SN_MAX_SPP, "");
    PROMISE(s->max_depth >= 1 && s->max_depth <= SN_MAX_DEPTH, "");
    PROMISE(s->fov > 0 && s->fov < 180, "");
    PROMISE(finite3(s->position, SN_MAX_MAGNITUDE) && finite3(s->look_at, SN_MAX_MAGNITUDE)
                && finite3(s->up, SN_MAX_MAGNITUDE),
            "camera");
    PROMISE(sn_scene_check_camera(s, msg, sizeof msg) == 0, msg);
    PROMISE(nonneg3(s->background), "background");
    PROMISE(s->n_materials >= 0 && s->n_materials <= SN_MAX_MATERIALS, "");
    PROMISE(s->n_objects >= 0 && s->n_objects <= SN_MAX_OBJECTS, "");
    PROMISE(s->n_objects == 0 || s->n_materials > 0, "");
    for (int i = 0; i < s->n_materials; ++i) {
        const SnSceneMaterial *m = &s->materials[i];
        PROMISE(m->name != NULL, "");
        PROMISE(m->type >= 0 && m->type < SN_SCENE_MAT_TYPES, "");
        PROMISE(nonneg3(m->color) && nonneg3(m->emission), m->name);
        PROMISE(isfinite(m->ior) && m->ior > 0, m->name);
        for (int j = 0; j < i; ++j) PROMISE(strcmp(m->name, s->materials[j].name) != 0, "duplicate material name");
    }
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        PROMISE(o->type >= 0 && o->type < SN_SCENE_OBJ_TYPES, "");
        PROMISE(o->material >= 0 && o->material < s->n_materials, "material index");
        PROMISE(finite3(o->a, SN_MAX_MAGNITUDE), "");
        PROMISE(isfinite(o->r0) && isfinite(o->r1) && o->r0 >= 0 && o->r1 >= 0, "radii");
        if (o->type == SN_SCENE_SPHERE || o->type == SN_SCENE_CYLINDER) PROMISE(o->r0 > 0 && o->r0 == o->r1, "");
        if (o->type == SN_SCENE_FRUSTUM) PROMISE(o->r0 > 0 || o->r1 > 0, "");
        if (o->type != SN_SCENE_SPHERE) PROMISE(finite3(o->b, SN_MAX_MAGNITUDE), "");
        if (o->type == SN_SCENE_PLANE) PROMISE(o->b[0] != 0 || o->b[1] != 0 || o->b[2] != 0, "");
    }
}

/* Every real the kernel would read is finite, in the precision it reads it in, and so is its
 * square in float (docs/scene-format.md: "Limits"; the intersection code squares coordinates and
 * slopes). */
static int square_finite(double v) { return isfinite(v) && isfinite((float)v * (float)v); }

static void check_pack(const SnScene *s, int use_double)
{
    SnPacked p;
    char err[256];
    if (sn_pack(s, use_double, &p, err, sizeof err)) broken("sn_pack failed", err);
    PROMISE(p.n_prims == (size_t)s->n_objects, "");
    PROMISE(p.n_sphere + p.n_plane + p.n_cylinder + p.n_frustum == (sn_uint)s->n_objects, "");
    char where[64];
    for (size_t i = 0; i < p.geom_reals; ++i) {
        double v = use_double ? ((const double *)p.geom)[i] : (double)((const float *)p.geom)[i];
        snprintf(where, sizeof where, "geometry real %zu of %zu, %s", i, p.geom_reals, use_double ? "double" : "float");
        PROMISE(square_finite(v), where);
    }
    for (size_t i = 0; i < p.n_prims; ++i) PROMISE(p.prim_mat[i] < (sn_uint)s->n_materials, "packed material index");
    for (int i = 0; i < p.n_materials; ++i) {
        const SnMaterial *m = &p.materials[i];
        for (int j = 0; j < 3; ++j) PROMISE(isfinite(m->color.s[j]) && isfinite(m->emission.s[j]), "packed material");
        PROMISE(m->ior > 0 && square_finite(m->ior) && square_finite(1.0f / m->ior), "packed ior");
    }
    double cam[SN_CAM_SIZE];
    sn_pack_camera_bytes(&p, cam);
    for (int i = 0; i < SN_CAM_SIZE; ++i) {
        double v = use_double ? cam[i] : (double)((const float *)cam)[i];
        snprintf(where, sizeof where, "camera real %d, %s", i, use_double ? "double" : "float");
        PROMISE(isfinite(v), where);
    }
    sn_pack_free(&p);
}

static void check_lights(const SnScene *s)
{
    SnLightSet ls;
    if (sn_lights_build(s, &ls)) broken("sn_lights_build failed", "");
    PROMISE(isfinite(ls.bg_prob) && ls.bg_prob >= 0 && ls.bg_prob <= 1, "background probability");
    float last = ls.bg_prob;
    for (int i = 0; i < ls.n; ++i) {
        PROMISE(isfinite(ls.lights[i].prob) && ls.lights[i].prob >= 0 && ls.lights[i].prob <= 1, "light probability");
        PROMISE(isfinite(ls.lights[i].cdf) && ls.lights[i].cdf >= last && ls.lights[i].cdf <= 1, "light cdf");
        const SnLight *l = &ls.lights[i];
        int of_kind = 0;
        for (int o = 0; o < s->n_objects; ++o)
            of_kind += (l->kind == SN_PRIM_SPHERE && s->objects[o].type == SN_SCENE_SPHERE)
                       || (l->kind == SN_PRIM_CYLINDER && s->objects[o].type == SN_SCENE_CYLINDER)
                       || (l->kind == SN_PRIM_FRUSTUM && s->objects[o].type == SN_SCENE_FRUSTUM);
        PROMISE((int)l->index < of_kind, "light primitive");
        PROMISE(isfinite(l->area) && l->area >= 0, "light area");
        PROMISE(l->p_from >= 0 && l->p_to >= 0 && l->p_from + l->p_to <= 1.0f + 1e-6f, "light cap shares");
        last = l->cdf;
    }
    /* the light map is over every primitive in pack order (host/pack.h), a plane never a light */
    PROMISE(ls.n_prim == s->n_objects, "primitive light count");
    SnPackMap map;
    sn_pack_map(s, &map, NULL);
    for (int i = 0; i < ls.n_prim; ++i) {
        PROMISE(ls.prim_light[i] == SN_NO_LIGHT || (int)ls.prim_light[i] < ls.n, "");
        int plane = (size_t)i >= map.first[SN_PRIM_PLANE] && (size_t)i < map.first[SN_PRIM_PLANE + 1];
        PROMISE(!plane || ls.prim_light[i] == SN_NO_LIGHT, "a plane is never a light");
    }
    sn_lights_free(&ls);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    SnScene s;
    char err[1024];
    memset(err, 'x', sizeof err); /* an unset message must not pass for one */
    if (sn_scene_load_buffer(NAME, (const char *)data, size, &s, err, sizeof err)) {
        check_message(err, sizeof err);
        return 0;
    }
    check_scene(&s);
    SnFeatures f, all;
    sn_features_of_scene(&s, &f);
    sn_features_all(&all);
    for (int i = 0; i < SN_FEAT_COUNT; ++i) PROMISE(!f.on[i] || all.on[i], "feature outside the all-features set");
    char options[1024] = "";
    sn_features_options(&f, options, sizeof options);
    PROMISE(strlen(options) < sizeof options - 1, "build options truncated");
    check_pack(&s, 0);
    check_pack(&s, 1);
    check_lights(&s);
    /* The same text loads to the same scene (the hash identifies it in image headers). */
    SnScene again;
    PROMISE(sn_scene_load_buffer(NAME, (const char *)data, size, &again, err, sizeof err) == 0, err);
    PROMISE(again.hash == s.hash && again.n_objects == s.n_objects && again.n_materials == s.n_materials, "");
    sn_scene_free(&again);
    sn_scene_free(&s);
    return 0;
}
