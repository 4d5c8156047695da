/* pack.c — flatten a scene into kernel buffers. Geometry is derived in double (unit normals,
 * plane offsets, camera basis) and rounded once to the kernel's precision. */
#include "pack.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util.h"

static void put(SnPacked *p, size_t i, double v)
{
    if (p->use_double)
        ((double *)p->geom)[i] = v;
    else
        ((float *)p->geom)[i] = (float)v;
}

static void normalize3(const double v[3], double out[3])
{
    double w[3];
    sn_vec3_unsubnormal(v, w); /* a valid tiny vector's squares would underflow to a zero length */
    double l = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    for (int i = 0; i < 3; ++i) out[i] = w[i] / l;
}

static void cross3(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* The contract's camera: f = normalize(look_at - position), r = normalize(f x up), u = r x f. */
static void pack_camera(const SnScene *s, double cam[SN_CAM_SIZE])
{
    double f[3], r[3], u[3], d[3], fr[3], up[3];
    for (int i = 0; i < 3; ++i) d[i] = s->look_at[i] - s->position[i];
    normalize3(d, f);
    sn_vec3_unsubnormal(s->up, up); /* as sn_scene_check_camera sees it: f x up must not underflow */
    cross3(f, up, fr);
    normalize3(fr, r);
    cross3(r, f, u);
    memset(cam, 0, SN_CAM_SIZE * sizeof(double));
    for (int i = 0; i < 3; ++i) {
        cam[SN_CAM_POS + i] = s->position[i];
        cam[SN_CAM_F + i] = f[i];
        cam[SN_CAM_R + i] = r[i];
        cam[SN_CAM_U + i] = u[i];
    }
    double t = tan(s->fov * (3.14159265358979323846 / 360.0));
    cam[SN_CAM_TY] = t;
    cam[SN_CAM_TX] = t * (double)s->width / (double)s->height;
}

static const size_t k_stride[SN_PRIM_KINDS] = {
    [SN_PRIM_SPHERE] = SN_SPHERE_STRIDE, [SN_PRIM_PLANE] = SN_PLANE_STRIDE,
    [SN_PRIM_CYLINDER] = SN_CYLINDER_STRIDE, [SN_PRIM_FRUSTUM] = SN_FRUSTUM_STRIDE};

sn_uint sn_pack_kind(int type)
{
    static const sn_uint kind[SN_SCENE_OBJ_TYPES] = {
        [SN_SCENE_SPHERE] = SN_PRIM_SPHERE, [SN_SCENE_PLANE] = SN_PRIM_PLANE,
        [SN_SCENE_CYLINDER] = SN_PRIM_CYLINDER, [SN_SCENE_FRUSTUM] = SN_PRIM_FRUSTUM};
    return kind[type];
}

void sn_pack_map(const SnScene *s, SnPackMap *m, size_t *slot)
{
    memset(m, 0, sizeof *m);
    for (int i = 0; i < s->n_objects; ++i) ++m->count[sn_pack_kind(s->objects[i].type)];
    for (size_t k = 1; k <= SN_PRIM_KINDS; ++k) {
        size_t prev = k - 1;
        m->first[k] = m->first[prev] + (prev ? m->count[prev] : 0);
        m->geom_first[k] = m->geom_first[prev] + (prev ? m->count[prev] * k_stride[prev] : 0);
    }
    if (!slot) return;
    size_t next[SN_PRIM_KINDS] = {0};
    for (int i = 0; i < s->n_objects; ++i) {
        sn_uint k = sn_pack_kind(s->objects[i].type);
        slot[i] = m->first[k] + next[k]++;
    }
}

int sn_pack(const SnScene *s, int use_double, SnPacked *p, char *err, size_t errlen)
{
    memset(p, 0, sizeof *p);
    p->use_double = use_double;
    p->real_size = use_double ? sizeof(double) : sizeof(float);
    SnPackMap *map = &p->map;
    sn_pack_map(s, map, NULL);
    size_t reals = map->geom_first[SN_PRIM_KINDS], prims = map->first[SN_PRIM_KINDS];
    p->geom_reals = reals;
    p->n_prims = prims;
    p->geom = calloc(reals ? reals : 1, p->real_size);
    p->prim_mat = calloc(prims ? prims : 1, sizeof *p->prim_mat);
    p->materials = calloc(s->n_materials ? (size_t)s->n_materials : 1, sizeof *p->materials);
    if (!p->geom || !p->prim_mat || !p->materials) {
        sn_pack_free(p);
        snprintf(err, errlen, "out of memory packing the scene");
        return -1;
    }
    size_t next[SN_PRIM_KINDS] = {0};
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        sn_uint kind = sn_pack_kind(o->type);
        size_t k = next[kind]++;
        size_t g = map->geom_first[kind] + k * k_stride[kind];
        p->prim_mat[map->first[kind] + k] = (sn_uint)o->material;
        double n[3];
        switch (o->type) {
        case SN_SCENE_SPHERE:
            for (int j = 0; j < 3; ++j) put(p, g + SN_SPHERE_CENTER + j, o->a[j]);
            put(p, g + SN_SPHERE_RADIUS, o->r0);
            break;
        case SN_SCENE_PLANE:
            normalize3(o->b, n);
            for (int j = 0; j < 3; ++j) put(p, g + SN_PLANE_NORMAL + j, n[j]);
            put(p, g + SN_PLANE_OFFSET, n[0] * o->a[0] + n[1] * o->a[1] + n[2] * o->a[2]);
            break;
        default: { /* cylinder, frustum: the axis frame, derived in double (layout.h) */
            double axis[3], len = 0;
            for (int j = 0; j < 3; ++j) {
                axis[j] = o->b[j] - o->a[j];
                len += axis[j] * axis[j];
            }
            len = sqrt(len);
            for (int j = 0; j < 3; ++j) {
                put(p, g + SN_CAPPED_CENTER + j, 0.5 * (o->a[j] + o->b[j]));
                put(p, g + SN_CAPPED_AXIS + j, axis[j] / len);
            }
            put(p, g + SN_CAPPED_HALF_HEIGHT, 0.5 * len);
            if (o->type == SN_SCENE_CYLINDER) {
                put(p, g + SN_CYLINDER_RADIUS, o->r0);
            } else {
                double rmax = o->r0 > o->r1 ? o->r0 : o->r1;
                put(p, g + SN_FRUSTUM_MID_RADIUS, 0.5 * (o->r0 + o->r1));
                put(p, g + SN_FRUSTUM_SLOPE, (o->r1 - o->r0) / len);
                put(p, g + SN_FRUSTUM_R_FROM, o->r0);
                put(p, g + SN_FRUSTUM_R_TO, o->r1);
                put(p, g + SN_FRUSTUM_BOUND, sqrt(0.25 * len * len + rmax * rmax) * 1.001);
            }
            break;
        }
        }
    }
    p->n_sphere = (sn_uint)map->count[SN_PRIM_SPHERE];
    p->n_plane = (sn_uint)map->count[SN_PRIM_PLANE];
    p->n_cylinder = (sn_uint)map->count[SN_PRIM_CYLINDER];
    p->n_frustum = (sn_uint)map->count[SN_PRIM_FRUSTUM];
    p->n_materials = s->n_materials;
    for (int i = 0; i < s->n_materials; ++i) {
        const SnSceneMaterial *m = &s->materials[i];
        SnMaterial *k = &p->materials[i];
        static const sn_uint type[SN_SCENE_MAT_TYPES] = {SN_MAT_DIFFUSE, SN_MAT_MIRROR, SN_MAT_DIELECTRIC,
                                                         SN_MAT_EMITTER};
        for (int j = 0; j < 3; ++j) {
            k->color.s[j] = (float)m->color[j];
            k->emission.s[j] = (float)m->emission[j];
        }
        k->ior = (float)m->ior;
        k->type = type[m->type];
    }
    pack_camera(s, p->cam);
    return 0;
}

size_t sn_pack_camera_bytes(const SnPacked *p, void *out)
{
    for (int i = 0; i < SN_CAM_SIZE; ++i) {
        if (p->use_double)
            ((double *)out)[i] = p->cam[i];
        else
            ((float *)out)[i] = (float)p->cam[i];
    }
    return SN_CAM_SIZE * p->real_size;
}

void sn_pack_free(SnPacked *p)
{
    free(p->geom);
    free(p->prim_mat);
    free(p->materials);
    memset(p, 0, sizeof *p);
}
