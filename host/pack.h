/* pack.h — a validated scene flattened into the buffers the kernel reads (kernels/layout.h). */
#ifndef SNELL_PACK_H
#define SNELL_PACK_H

#include <stddef.h>

#include "../kernels/layout.h"
#include "scene.h"

/* The packed-index map, the one place the pack order is decided: primitives grouped by kind in
 * SN_PRIM_* order (sphere, plane, cylinder, frustum), each kind in scene order. Primitive i of kind
 * k is entry first[k] + i of every per-primitive array (materials, lights), and its record begins
 * at real geom_first[k] + i * stride(k); first[SN_PRIM_KINDS] is the count of all. The kernels
 * derive the same map from the counts (kernels/scene.cl, scene_first). */
#define SN_PRIM_KINDS (SN_PRIM_FRUSTUM + 1)
typedef struct {
    size_t count[SN_PRIM_KINDS], first[SN_PRIM_KINDS + 1], geom_first[SN_PRIM_KINDS + 1];
} SnPackMap;

/* The map of a scene's objects; with `slot`, each object's entry in pack order (n_objects). */
void sn_pack_map(const SnScene *scene, SnPackMap *map, size_t *slot);
/* The SN_PRIM_* kind of a scene object type. */
sn_uint sn_pack_kind(int object_type);

typedef struct {
    int use_double;    /* reals are doubles (reference precision) rather than floats */
    size_t real_size;  /* sizeof(float) or sizeof(double) */
    void *geom;        /* spheres, planes, cylinders, frustums (layout.h strides) */
    size_t geom_reals;
    sn_uint *prim_mat; /* material index per primitive, same order */
    size_t n_prims;
    SnMaterial *materials;
    int n_materials;
    double cam[SN_CAM_SIZE]; /* in double; cam_bytes() converts */
    sn_uint n_sphere, n_plane, n_cylinder, n_frustum;
    SnPackMap map;
} SnPacked;

/* Packs the scene (after command-line overrides). -1 with a message on failure (out of memory). */
int sn_pack(const SnScene *scene, int use_double, SnPacked *out, char *err, size_t errlen);
/* Writes the camera block in the packed precision into out (SN_CAM_SIZE reals); returns bytes. */
size_t sn_pack_camera_bytes(const SnPacked *p, void *out);
void sn_pack_free(SnPacked *p);

#endif
