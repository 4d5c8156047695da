/* layout.h — the one declaration of every buffer layout shared by the host (C) and the kernels
 * (OpenCL C). The host includes it; the kernel program is this file followed by the .cl files.
 *
 * Geometry lives in one flat buffer of `real` (float, or double with SN_DOUBLE), primitives grouped
 * by type in the order sphere, plane, cylinder, frustum, each a fixed stride of reals; a parallel
 * uint buffer holds each primitive's material index in the same order. Absent types take no space
 * and, with scene specialisation, no code. Every field has a name here, and both compilers check
 * the sizes and offsets at the end of this file. */
#ifndef SNELL_LAYOUT_H
#define SNELL_LAYOUT_H

#ifdef __OPENCL_VERSION__
typedef float4 sn_float4;
typedef float sn_float;
typedef uint sn_uint;
#define SN_OFFSETOF(type, field) __builtin_offsetof(type, field)
#else
#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#include <CL/cl_platform.h>
#include <stddef.h>
typedef cl_float4 sn_float4;
typedef cl_float sn_float;
typedef cl_uint sn_uint;
#define SN_OFFSETOF(type, field) offsetof(type, field)
#endif

/* Each primitive's record in the geometry buffer: the offset of each field in reals from the
 * record's start (three reals for a vector), and the record's length (its stride). */
#define SN_SPHERE_CENTER 0
#define SN_SPHERE_RADIUS 3
#define SN_SPHERE_STRIDE 4
#define SN_PLANE_NORMAL 0 /* unit */
#define SN_PLANE_OFFSET 3 /* d = normal . point */
#define SN_PLANE_STRIDE 4
/* Cylinders and frustums begin with the same axis frame (capped.cl): the axis's midpoint, half
 * its length, and its unit direction (from 'from' to 'to'). */
#define SN_CAPPED_CENTER 0
#define SN_CAPPED_HALF_HEIGHT 3
#define SN_CAPPED_AXIS 4
#define SN_CYLINDER_RADIUS 7
#define SN_CYLINDER_STRIDE 8
#define SN_FRUSTUM_MID_RADIUS 7 /* the radius halfway along the axis */
#define SN_FRUSTUM_SLOPE 8      /* dr/dz */
#define SN_FRUSTUM_R_FROM 9
#define SN_FRUSTUM_R_TO 10
#define SN_FRUSTUM_BOUND 11 /* bounding radius about the centre */
#define SN_FRUSTUM_STRIDE 12

/* Camera buffer (reals): position, forward, right, up (the contract's f, r, u), tan(fov/2)*aspect,
 * tan(fov/2). Computed on the host in double. */
#define SN_CAM_POS 0
#define SN_CAM_F 3
#define SN_CAM_R 6
#define SN_CAM_U 9
#define SN_CAM_TX 12
#define SN_CAM_TY 13
#define SN_CAM_SIZE 16

/* The accumulation buffer (reals): per pixel the sum of its samples, that sum's compensation
 * (Neumaier), the sum of the samples' squares and its compensation, each R, G, B and a pad: one
 * 64-byte cache line a pixel in float. With per-pixel counts (adaptive sampling) the sum's pad
 * counts the pixel's path segments, adaptive sampling's measure of a sample's cost. */
#define SN_ACC_SUM 0
#define SN_ACC_SEGMENTS 3
#define SN_ACC_COMP 4
#define SN_ACC_SQ 8
#define SN_ACC_SQ_COMP 12
#define SN_ACC_STRIDE 16

/* Material types (SnMaterial.type). */
#define SN_MAT_DIFFUSE 0u
#define SN_MAT_MIRROR 1u
#define SN_MAT_DIELECTRIC 2u
#define SN_MAT_EMITTER 3u

typedef struct {
    sn_float4 color;    /* rgb albedo / mirror / dielectric tint; w unused */
    sn_float4 emission; /* rgb radiance emitted from either side; w unused */
    sn_float ior;       /* dielectric index of refraction (outside medium: 1) */
    sn_uint type;       /* SN_MAT_* */
    sn_uint pad0, pad1;
} SnMaterial;           /* 48 bytes */
/* The kernel reads material i's field F as 32-bit word i * SN_MAT_WORDS + SN_MAT_F (checked against
 * the struct at the end of this file). */
#define SN_MAT_WORDS 12u
#define SN_MAT_COLOR 0u    /* three words */
#define SN_MAT_EMISSION 4u /* three words */
#define SN_MAT_IOR 8u
#define SN_MAT_TYPE 9u

/* Primitive kinds (Nearest.kind in hit.cl, SnLight.kind). */
#define SN_PRIM_NONE 0u
#define SN_PRIM_SPHERE 1u
#define SN_PRIM_PLANE 2u
#define SN_PRIM_CYLINDER 3u
#define SN_PRIM_FRUSTUM 4u

/* A light that next-event estimation samples: an emissive sphere, cylinder or frustum (cones
 * included), chosen with probability `prob` (by power: pi x emission luminance x area; the
 * background, when it is sampled, has the rest). Lights are listed in the order of their
 * cumulative probability `cdf` (inclusive). A sphere is sampled by the solid angle of its cone; a
 * capped primitive uniformly by area over its trunk and caps, so `area` is its whole surface and
 * the caps are chosen with probabilities `p_from` and `p_to` (their share of it). Every field is a
 * 32-bit word: the kernel reads field F of light i as word i * SN_LIGHT_WORDS + SN_LIGHT_F. */
typedef struct {
    sn_uint kind;    /* SN_PRIM_SPHERE, SN_PRIM_CYLINDER or SN_PRIM_FRUSTUM */
    sn_uint index;   /* index among the primitives of its kind */
    sn_float prob;
    sn_float cdf;
    sn_float area;   /* capped: trunk + caps */
    sn_float p_from; /* capped: probability of the cap at 'from' (area share), likewise 'to' */
    sn_float p_to;
    sn_uint inside;  /* bit j: the light lies inside sphere j (j < 32), which cannot hide it from a
                        point inside or on that sphere (host/lights.c, kernels/sphere.cl) */
} SnLight;           /* 32 bytes */
#define SN_LIGHT_WORDS 8u
#define SN_LIGHT_KIND 0u
#define SN_LIGHT_INDEX 1u
#define SN_LIGHT_PROB 2u
#define SN_LIGHT_CDF 3u
#define SN_LIGHT_AREA 4u
#define SN_LIGHT_P_FROM 5u
#define SN_LIGHT_P_TO 6u
#define SN_LIGHT_INSIDE 7u
#define SN_NO_LIGHT 0xffffffffu

/* The bounding volume hierarchy over the bounded primitives (spheres, cylinders, frustums; planes
 * stay a flat list beside it), built on the host (host/bvh.c) and flattened depth-first: a node's
 * first child is the next node, its second child node `link`. A leaf lists `count` primitive
 * references from `link` on, each SN_BVH_REF(kind, index). Bounds are floats in either precision,
 * padded and rounded outward, so a box never culls a primitive the exact solve would hit. */
typedef struct {
    sn_float lo[3];
    sn_uint link;       /* interior: the second child's node; leaf: its first reference */
    sn_float hi[3];
    sn_uint count_axis; /* leaf: count << 2 (count >= 1); interior: its split axis (0..2) */
} SnBvhNode;            /* 32 bytes */
#define SN_BVH_REF_SHIFT 28u
#define SN_BVH_REF(kind, index) (((kind) << SN_BVH_REF_SHIFT) | (index))
#define SN_BVH_REF_INDEX_MASK ((1u << SN_BVH_REF_SHIFT) - 1u)
/* A traversal's stack holds at most one entry a level: the builder keeps every leaf within this
 * depth (host/bvh.c), so the stack never overflows. */
#define SN_BVH_STACK 64
#define SN_BVH_MAX_DEPTH (SN_BVH_STACK - 1)

/* Counters the kernel increments (atomically) in the stats buffer. */
#define SN_STAT_NONFINITE 0 /* samples whose radiance was NaN or Inf (dropped, and reported) */
#define SN_STAT_SEGMENTS 2    /* path segments traced (rays from the camera or a scattering event):
                                 64 bits, low word then high word */
#define SN_STAT_SHADOW_RAYS 4 /* shadow rays of next-event estimation (64 bits, likewise) */
#define SN_STAT_LANE_SLOTS 6  /* lane slots of bounce steps: steps x lanes; segments over slots is the
                                 share of lanes that did useful work (64 bits, likewise) */
#define SN_STAT_NODES 8       /* BVH nodes visited by packets (64 bits, likewise) */
#define SN_STAT_NODE_LANES 10 /* the same, times the lanes whose rays enter the box (64 bits, likewise) */
#define SN_STAT_PRIM_TESTS 12 /* primitive solves in BVH leaves (64 bits, likewise) */
#define SN_STAT_COUNT 14

/* The test probes (kernels/probe.cl, built with -DSN_PROBE; host/probe.c). sn_probe reads
 * SN_PROBE_IN reals a ray and writes SN_PROBE_OUT reals a ray (-1 where there is no hit). */
#define SN_PROBE_IN_ORIGIN 0
#define SN_PROBE_IN_DIR 3
#define SN_PROBE_IN_W 6 /* the second ray's direction, flipped to the outside of the normal */
#define SN_PROBE_IN 9
#define SN_PROBE_T 0 /* -1: a miss */
#define SN_PROBE_NORMAL 1
#define SN_PROBE_POINT 4
#define SN_PROBE_ERR 7   /* the hit point's error bound */
#define SN_PROBE_T2 8    /* the second ray's nearest hit, spawned with the renderer's offset */
#define SN_PROBE_KIND2 9 /* its SN_PRIM_* */
#define SN_PROBE_KIND 10 /* the first hit's SN_PRIM_* (SN_PRIM_NONE on a miss) */
#define SN_PROBE_INDEX 11
#define SN_PROBE_OUT 12
/* sn_probe_dielectric: one interaction per input; the output has the same length. */
#define SN_PROBE_DIEL_D 0   /* in: incident direction */
#define SN_PROBE_DIEL_N 3   /* in: outward normal */
#define SN_PROBE_DIEL_IOR 6 /* in */
#define SN_PROBE_DIEL_F 0   /* out: Fresnel reflectance */
#define SN_PROBE_DIEL_REFLECTED 1
#define SN_PROBE_DIEL_REFRACTED 4
#define SN_PROBE_DIELECTRIC_REALS 7
/* The probe kernels' parameters, in order (host/probe.c checks the count). */
enum {
    SN_PROBE_ARG_RAYS,
    SN_PROBE_ARG_GEOM,
    SN_PROBE_ARG_PRIM_MAT,
    SN_PROBE_ARG_N_SPHERE,
    SN_PROBE_ARG_N_PLANE,
    SN_PROBE_ARG_N_CYLINDER,
    SN_PROBE_ARG_N_FRUSTUM,
    SN_PROBE_ARG_BVH_NODES, /* a BVH when the program is built with one (a placeholder else) */
    SN_PROBE_ARG_BVH_REFS,
    SN_PROBE_ARG_N,
    SN_PROBE_ARG_OUT,
    SN_PROBE_ARGS
};
enum { SN_PROBE_DIEL_ARG_IN, SN_PROBE_DIEL_ARG_N, SN_PROBE_DIEL_ARG_OUT, SN_PROBE_DIEL_ARGS };
/* sn_probe_pixel: pixel indices in, per index its column and row out (as reals) */
enum { SN_PROBE_PIX_ARG_IN, SN_PROBE_PIX_ARG_WIDTH, SN_PROBE_PIX_ARG_N, SN_PROBE_PIX_ARG_OUT, SN_PROBE_PIX_ARGS };
/* sn_probe_sampler: dimension set `dim` of pixels pixel, pixel + 1, ..., each its samples begin ..
 * begin + per_pixel - 1 (of seed), n in all; out four uniforms a sample as reals, times 2^24
 * (exact: 24-bit values) */
enum {
    SN_PROBE_SMP_ARG_PIXEL, SN_PROBE_SMP_ARG_SEED, SN_PROBE_SMP_ARG_DIM, SN_PROBE_SMP_ARG_BEGIN,
    SN_PROBE_SMP_ARG_PER_PIXEL, SN_PROBE_SMP_ARG_N, SN_PROBE_SMP_ARG_OUT, SN_PROBE_SMP_ARGS
};

/* Checked by both compilers, the host's and the device's: each record's fields fit its stride, and
 * the structs are laid out as their word numbers say. One condition each (OpenCL C's clang warns
 * of && between constants). A device compiler that is not clang may lack C11's _Static_assert in
 * OpenCL C (a C99 dialect): there the host's checks stand alone. */
#if defined(__OPENCL_VERSION__) && !defined(__clang__)
#define SN_LAYOUT_CHECK(cond)
#else
#define SN_LAYOUT_CHECK(cond) _Static_assert(cond, #cond);
#endif
SN_LAYOUT_CHECK(SN_SPHERE_RADIUS + 1 == SN_SPHERE_STRIDE)
SN_LAYOUT_CHECK(SN_PLANE_OFFSET + 1 == SN_PLANE_STRIDE)
SN_LAYOUT_CHECK(SN_CAPPED_AXIS + 3 == SN_CYLINDER_RADIUS)
SN_LAYOUT_CHECK(SN_CYLINDER_RADIUS + 1 == SN_CYLINDER_STRIDE)
SN_LAYOUT_CHECK(SN_CAPPED_AXIS + 3 == SN_FRUSTUM_MID_RADIUS)
SN_LAYOUT_CHECK(SN_FRUSTUM_BOUND + 1 == SN_FRUSTUM_STRIDE)
SN_LAYOUT_CHECK(SN_CAM_TY < SN_CAM_SIZE)
SN_LAYOUT_CHECK(SN_ACC_SQ_COMP + 3 <= SN_ACC_STRIDE)
SN_LAYOUT_CHECK(SN_ACC_SUM + 3 == SN_ACC_SEGMENTS && SN_ACC_SEGMENTS < SN_ACC_COMP)
SN_LAYOUT_CHECK(SN_STAT_PRIM_TESTS + 2 == SN_STAT_COUNT)
SN_LAYOUT_CHECK(sizeof(SnBvhNode) == 32)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnBvhNode, hi) == 16)
SN_LAYOUT_CHECK(sizeof(SnMaterial) == 4 * SN_MAT_WORDS)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnMaterial, color) == 4 * SN_MAT_COLOR)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnMaterial, emission) == 4 * SN_MAT_EMISSION)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnMaterial, ior) == 4 * SN_MAT_IOR)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnMaterial, type) == 4 * SN_MAT_TYPE)
SN_LAYOUT_CHECK(sizeof(SnLight) == 4 * SN_LIGHT_WORDS)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnLight, kind) == 4 * SN_LIGHT_KIND)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnLight, index) == 4 * SN_LIGHT_INDEX)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnLight, prob) == 4 * SN_LIGHT_PROB)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnLight, cdf) == 4 * SN_LIGHT_CDF)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnLight, area) == 4 * SN_LIGHT_AREA)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnLight, p_from) == 4 * SN_LIGHT_P_FROM) /* nee.cl reads area, p_from, p_to */
SN_LAYOUT_CHECK(SN_OFFSETOF(SnLight, p_to) == 4 * SN_LIGHT_P_TO)     /* as three consecutive words */
SN_LAYOUT_CHECK(SN_LIGHT_P_FROM == SN_LIGHT_AREA + 1)
SN_LAYOUT_CHECK(SN_LIGHT_P_TO == SN_LIGHT_AREA + 2)
SN_LAYOUT_CHECK(SN_OFFSETOF(SnLight, inside) == 4 * SN_LIGHT_INSIDE)
SN_LAYOUT_CHECK(SN_PROBE_IN_W + 3 == SN_PROBE_IN)
SN_LAYOUT_CHECK(SN_PROBE_INDEX + 1 == SN_PROBE_OUT)
SN_LAYOUT_CHECK(SN_PROBE_DIEL_IOR + 1 == SN_PROBE_DIELECTRIC_REALS)
SN_LAYOUT_CHECK(SN_PROBE_DIEL_REFRACTED + 3 == SN_PROBE_DIELECTRIC_REALS)

#endif
