/* bvh.h — the bounding volume hierarchy over a packed scene's bounded primitives (spheres,
 * cylinders, frustums), in the node layout the kernels traverse (kernels/layout.h SnBvhNode). */
#ifndef SNELL_BVH_H
#define SNELL_BVH_H

#include <stddef.h>

#include "pack.h"

/* Leaves hold at most this many primitives (more only where the depth bound forces it). */
#define SN_BVH_LEAF_MAX 4
/* Binned SAH: buckets a split is chosen among (pbrt-v4's BVHAggregate), and the cost of a node
 * visit relative to one primitive solve. */
#define SN_BVH_BUCKETS 12
#define SN_BVH_TRAVERSAL_COST 0.5

typedef struct {
    SnBvhNode *nodes; /* depth-first; node 0 the root */
    size_t n_nodes;
    sn_uint *refs;    /* the leaves' primitive references, SN_BVH_REF(kind, index) */
    size_t n_refs;
    int depth;        /* deepest leaf (the root is depth 0); <= SN_BVH_MAX_DEPTH */
    size_t leaves;
    double sah_cost;  /* expected cost of a ray, in primitive solves (traversal at SN_BVH_TRAVERSAL_COST) */
    double build_seconds;
} SnBvh;

/* The scene's own kernel traverses a BVH where spheres + SN_BVH_CAPPED_WEIGHT x (cylinders +
 * frustums) >= SN_BVH_MIN_WEIGHT: below, the flat loops (unrolled with baked counts) were faster,
 * measured on an AVX2 CPU (docs/performance.md: a capped solve costs ~4 sphere solves, and the
 * bundled sphere scenes of 9 and fewer, whose walls' boxes hold everything, stay flat). */
#define SN_BVH_MIN_WEIGHT 16
#define SN_BVH_CAPPED_WEIGHT 4

/* Builds the hierarchy over p's spheres, cylinders and frustums. An empty scene gets one empty
 * leaf. 0, or -1 with err (out of memory). */
int sn_bvh_build(const SnPacked *p, SnBvh *out, char *err, size_t errlen);
void sn_bvh_free(SnBvh *b);

#endif
