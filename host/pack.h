/* pack.h — a validated scene flattened into the buffers the kernel reads (kernels/layout.h). */
#ifndef SNELL_PACK_H
#define SNELL_PACK_H

#include <stddef.h>

#include "../kernels/layout.h"
#include "scene.h"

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
} SnPacked;

/* Packs the scene (after command-line overrides). -1 with a message on failure (out of memory). */
int sn_pack(const SnScene *scene, int use_double, SnPacked *out, char *err, size_t errlen);
/* Writes the camera block in the packed precision into out (SN_CAM_SIZE reals); returns bytes. */
size_t sn_pack_camera_bytes(const SnPacked *p, void *out);
void sn_pack_free(SnPacked *p);

#endif
