/* layout.h — the one declaration of every buffer layout shared by the host (C) and the kernels
 * (OpenCL C). The host includes it; the kernel program is this file followed by the .cl files.
 *
 * Geometry lives in one flat buffer of `real` (float, or double with SN_DOUBLE), primitives grouped
 * by type in the order sphere, plane, cylinder, frustum, each a fixed stride of reals; a parallel
 * uint buffer holds each primitive's material index in the same order. Absent types take no space
 * and, with scene specialisation, no code. */
#ifndef SNELL_LAYOUT_H
#define SNELL_LAYOUT_H

#ifdef __OPENCL_VERSION__
typedef float4 sn_float4;
typedef float sn_float;
typedef uint sn_uint;
#else
#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#include <CL/cl_platform.h>
typedef cl_float4 sn_float4;
typedef cl_float sn_float;
typedef cl_uint sn_uint;
#endif

/* Reals per primitive in the geometry buffer. */
#define SN_SPHERE_STRIDE 4   /* center.xyz, radius */
#define SN_PLANE_STRIDE 4    /* unit normal.xyz, offset d = normal . point */
#define SN_CYLINDER_STRIDE 8 /* centre.xyz, half height, unit axis.xyz, radius */
#define SN_FRUSTUM_STRIDE 12 /* centre.xyz, half height, unit axis.xyz, mid radius,
                                slope dr/dz, radius_from, radius_to, bounding radius */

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
 * 64-byte cache line a pixel in float. */
#define SN_ACC_SUM 0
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
/* The kernel reads material i's field F as 32-bit word i * SN_MAT_WORDS + SN_MAT_F (host/pack.c
 * checks these against the struct). */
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
    sn_uint pad;
} SnLight;           /* 32 bytes */
#define SN_LIGHT_WORDS 8u
#define SN_LIGHT_KIND 0u
#define SN_LIGHT_INDEX 1u
#define SN_LIGHT_PROB 2u
#define SN_LIGHT_CDF 3u
#define SN_LIGHT_AREA 4u
#define SN_LIGHT_P_FROM 5u
#define SN_LIGHT_P_TO 6u
#define SN_NO_LIGHT 0xffffffffu

/* Counters the kernel increments (atomically) in the stats buffer. */
#define SN_STAT_NONFINITE 0 /* samples whose radiance was NaN or Inf (dropped, and reported) */
#define SN_STAT_SEGMENTS 2    /* path segments traced (rays from the camera or a scattering event):
                                 64 bits, low word then high word */
#define SN_STAT_SHADOW_RAYS 4 /* shadow rays of next-event estimation (64 bits, likewise) */
#define SN_STAT_LANE_SLOTS 6  /* lane slots of bounce steps: steps x lanes; segments over slots is the
                                 share of lanes that did useful work (64 bits, likewise) */
#define SN_STAT_COUNT 8

#endif
