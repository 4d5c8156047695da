/* bvh.c — a binned-SAH bounding volume hierarchy (pbrt-v4's BVHAggregate: 12 buckets on the axis of
 * the widest centroid spread, leaves of at most 4), flattened depth-first into 32-byte nodes.
 *
 * Boxes come from the packed geometry (the numbers the kernel solves with): a sphere's centre ± r,
 * a capped primitive's two end discs, each r sqrt(1 - w_k^2) wide along axis k. Each is padded by
 * 256 float epsilons of its size and position, more than the solvers' rim tolerance (16 epsilons
 * of the bounding radius, kernels/capped.cl) and their hit points' error, and rounded outward to
 * float: a box never culls a primitive the kernel's solve would hit.
 *
 * Depth is bounded by SN_BVH_MAX_DEPTH (the kernels' stack): past SN_BVH_MEDIAN_DEPTH the split is
 * the object median, which halves the count each level, so 2^24 primitives end within bound. */
#include "bvh.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util.h"

#define SN_BVH_MEDIAN_DEPTH (SN_BVH_MAX_DEPTH - 26)

typedef struct {
    float lo[3], hi[3];
} Box;

typedef struct {
    Box *box;       /* per primitive reference */
    float *centre;  /* 3 per reference */
    sn_uint *ref;
    SnBvhNode *nodes;
    size_t n_nodes, cap_nodes;
    int depth;
    size_t leaves;
    double sah; /* sum of area x cost, over the root's area at the end */
} Builder;

static void box_empty(Box *b)
{
    for (int k = 0; k < 3; ++k) {
        b->lo[k] = FLT_MAX;
        b->hi[k] = -FLT_MAX;
    }
}

static void box_grow(Box *b, const Box *o)
{
    for (int k = 0; k < 3; ++k) {
        if (o->lo[k] < b->lo[k]) b->lo[k] = o->lo[k];
        if (o->hi[k] > b->hi[k]) b->hi[k] = o->hi[k];
    }
}

static double box_area(const Box *b)
{
    double e[3];
    for (int k = 0; k < 3; ++k) e[k] = b->hi[k] > b->lo[k] ? (double)b->hi[k] - b->lo[k] : 0.0;
    return 2.0 * (e[0] * e[1] + e[1] * e[2] + e[2] * e[0]);
}

static float round_down(double x)
{
    float f = (float)x;
    return (double)f > x ? nextafterf(f, -FLT_MAX) : f;
}

static float round_up(double x)
{
    float f = (float)x;
    return (double)f < x ? nextafterf(f, FLT_MAX) : f;
}

static double geom_at(const SnPacked *p, size_t i)
{
    return p->use_double ? ((const double *)p->geom)[i] : (double)((const float *)p->geom)[i];
}

/* The padded, outward-rounded box of a primitive whose exact box is [lo, hi]. */
static void box_set(Box *b, const double lo[3], const double hi[3])
{
    double size = 0, pos = 0;
    for (int k = 0; k < 3; ++k) {
        size = fmax(size, hi[k] - lo[k]);
        pos = fmax(pos, fmax(fabs(lo[k]), fabs(hi[k])));
    }
    double pad = 256.0 * FLT_EPSILON * (size + pos);
    for (int k = 0; k < 3; ++k) {
        b->lo[k] = round_down(lo[k] - pad);
        b->hi[k] = round_up(hi[k] + pad);
    }
}

static void sphere_box(const SnPacked *p, size_t g, Box *b)
{
    double lo[3], hi[3], r = geom_at(p, g + SN_SPHERE_RADIUS);
    for (int k = 0; k < 3; ++k) {
        double c = geom_at(p, g + SN_SPHERE_CENTER + k);
        lo[k] = c - r;
        hi[k] = c + r;
    }
    box_set(b, lo, hi);
}

/* A capped primitive: its end discs (radius ra at 'from' = m - hh w, rb at 'to' = m + hh w). */
static void capped_box(const SnPacked *p, size_t g, double ra, double rb, Box *b)
{
    double lo[3], hi[3], hh = geom_at(p, g + SN_CAPPED_HALF_HEIGHT), w[3], w2 = 0;
    for (int k = 0; k < 3; ++k) {
        w[k] = geom_at(p, g + SN_CAPPED_AXIS + k);
        w2 += w[k] * w[k];
    }
    for (int k = 0; k < 3; ++k) {
        double m = geom_at(p, g + SN_CAPPED_CENTER + k), e = sqrt(fmax(0.0, 1.0 - w[k] * w[k] / w2));
        double a = m - hh * w[k], c = m + hh * w[k];
        lo[k] = fmin(a - ra * e, c - rb * e);
        hi[k] = fmax(a + ra * e, c + rb * e);
    }
    box_set(b, lo, hi);
}

static size_t alloc_node(Builder *B)
{
    return B->n_nodes++; /* cap_nodes >= 2n - 1: a binary tree of n leaves at most */
}

static void make_leaf(Builder *B, size_t node, const Box *bounds, size_t begin, size_t n, int depth)
{
    SnBvhNode *nd = &B->nodes[node];
    for (int k = 0; k < 3; ++k) {
        nd->lo[k] = bounds->lo[k];
        nd->hi[k] = bounds->hi[k];
    }
    nd->link = (sn_uint)begin;
    nd->count_axis = (sn_uint)(n << 2);
    if (depth > B->depth) B->depth = depth;
    ++B->leaves;
    B->sah += box_area(bounds) * (double)n;
}

static void swap_refs(Builder *B, size_t i, size_t j)
{
    Box tb = B->box[i];
    B->box[i] = B->box[j];
    B->box[j] = tb;
    for (int k = 0; k < 3; ++k) {
        float t = B->centre[3 * i + k];
        B->centre[3 * i + k] = B->centre[3 * j + k];
        B->centre[3 * j + k] = t;
    }
    sn_uint r = B->ref[i];
    B->ref[i] = B->ref[j];
    B->ref[j] = r;
}

/* Reorders [begin, end) so that the first `mid - begin` have the smallest centres on axis
 * (quickselect: linear on average). */
static void select_median(Builder *B, size_t begin, size_t end, size_t mid, int axis)
{
    while (end - begin > 1) {
        float pivot = B->centre[3 * (begin + (end - 1 - begin) / 2) + axis]; /* not the last: both parts non-empty */
        size_t i = begin, j = end - 1;
        for (;;) {
            while (B->centre[3 * i + axis] < pivot) ++i;
            while (B->centre[3 * j + axis] > pivot) --j;
            if (i >= j) break;
            swap_refs(B, i, j);
            ++i;
            --j;
        }
        size_t split = j + 1; /* [begin, split) <= pivot <= [split, end) */
        if (mid < split) end = split;
        else begin = split;
    }
}

/* Builds the subtree of references [begin, end) at node `node`, depth `depth`. */
static void build(Builder *B, size_t node, size_t begin, size_t end, int depth)
{
    size_t n = end - begin;
    Box bounds, cb;
    box_empty(&bounds);
    box_empty(&cb);
    for (size_t i = begin; i < end; ++i) {
        box_grow(&bounds, &B->box[i]);
        Box c;
        for (int k = 0; k < 3; ++k) c.lo[k] = c.hi[k] = B->centre[3 * i + k];
        box_grow(&cb, &c);
    }
    if (n == 1 || (n <= SN_BVH_LEAF_MAX && depth >= SN_BVH_MEDIAN_DEPTH) || depth >= SN_BVH_MAX_DEPTH) {
        make_leaf(B, node, &bounds, begin, n, depth);
        return;
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k)
        if ((double)cb.hi[k] - cb.lo[k] > (double)cb.hi[axis] - cb.lo[axis]) axis = k;
    double extent = (double)cb.hi[axis] - cb.lo[axis];
    size_t mid = begin + n / 2;
    if (extent > 0 && depth < SN_BVH_MEDIAN_DEPTH) {
        size_t count[SN_BVH_BUCKETS] = {0};
        Box bb[SN_BVH_BUCKETS];
        for (int i = 0; i < SN_BVH_BUCKETS; ++i) box_empty(&bb[i]);
        double scale = SN_BVH_BUCKETS / extent;
        for (size_t i = begin; i < end; ++i) {
            int b = (int)((B->centre[3 * i + axis] - (double)cb.lo[axis]) * scale);
            if (b >= SN_BVH_BUCKETS) b = SN_BVH_BUCKETS - 1;
            ++count[b];
            box_grow(&bb[b], &B->box[i]);
        }
        /* costs of splitting after bucket i, from a sweep each way */
        double below_area[SN_BVH_BUCKETS - 1], cost[SN_BVH_BUCKETS - 1];
        size_t below_count[SN_BVH_BUCKETS - 1];
        Box acc;
        box_empty(&acc);
        size_t cnt = 0;
        for (int i = 0; i < SN_BVH_BUCKETS - 1; ++i) {
            box_grow(&acc, &bb[i]);
            cnt += count[i];
            below_area[i] = box_area(&acc);
            below_count[i] = cnt;
        }
        box_empty(&acc);
        cnt = 0;
        for (int i = SN_BVH_BUCKETS - 1; i >= 1; --i) {
            box_grow(&acc, &bb[i]);
            cnt += count[i];
            cost[i - 1] = (double)below_count[i - 1] * below_area[i - 1] + (double)cnt * box_area(&acc);
        }
        int best = -1;
        double best_cost = INFINITY;
        for (int i = 0; i < SN_BVH_BUCKETS - 1; ++i)
            if (below_count[i] > 0 && below_count[i] < n && cost[i] < best_cost) {
                best_cost = cost[i];
                best = i;
            }
        double area = box_area(&bounds);
        double split_cost = SN_BVH_TRAVERSAL_COST + (area > 0 ? best_cost / area : (double)n);
        if (best < 0 || (n <= SN_BVH_LEAF_MAX && split_cost >= (double)n)) {
            if (n <= SN_BVH_LEAF_MAX) {
                make_leaf(B, node, &bounds, begin, n, depth);
                return;
            }
            select_median(B, begin, end, mid, axis); /* every centre in one bucket's rounding */
        } else {
            size_t i = begin, j = end;
            while (i < j) { /* bucket <= best to the front */
                int b = (int)((B->centre[3 * i + axis] - (double)cb.lo[axis]) * scale);
                if (b >= SN_BVH_BUCKETS) b = SN_BVH_BUCKETS - 1;
                if (b <= best) ++i;
                else swap_refs(B, i, --j);
            }
            mid = i;
            if (mid == begin || mid == end) { /* cannot happen with the counts above; kept safe */
                mid = begin + n / 2;
                select_median(B, begin, end, mid, axis);
            }
        }
    } else if (extent > 0) {
        select_median(B, begin, end, mid, axis);
    } /* else every centre equal: any halving */
    SnBvhNode *nd = &B->nodes[node];
    for (int k = 0; k < 3; ++k) {
        nd->lo[k] = bounds.lo[k];
        nd->hi[k] = bounds.hi[k];
    }
    nd->count_axis = (sn_uint)axis;
    B->sah += SN_BVH_TRAVERSAL_COST * box_area(&bounds);
    size_t left = alloc_node(B);
    build(B, left, begin, mid, depth + 1);
    size_t right = alloc_node(B);
    B->nodes[node].link = (sn_uint)right;
    build(B, right, mid, end, depth + 1);
}

int sn_bvh_build(const SnPacked *p, SnBvh *out, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    double t0 = sn_now();
    size_t n = (size_t)p->n_sphere + p->n_cylinder + p->n_frustum;
    Builder B;
    memset(&B, 0, sizeof B);
    size_t nn = n ? n : 1;
    B.box = malloc(nn * sizeof *B.box);
    B.centre = malloc(3 * nn * sizeof *B.centre);
    B.ref = malloc(nn * sizeof *B.ref);
    B.cap_nodes = 2 * nn;
    B.nodes = calloc(B.cap_nodes, sizeof *B.nodes);
    if (!B.box || !B.centre || !B.ref || !B.nodes) {
        free(B.box);
        free(B.centre);
        free(B.ref);
        free(B.nodes);
        snprintf(err, errlen, "out of memory building the BVH over %zu primitives", n);
        return -1;
    }
    size_t k = 0;
    size_t cyl_base = p->map.geom_first[SN_PRIM_CYLINDER], fru_base = p->map.geom_first[SN_PRIM_FRUSTUM];
    for (sn_uint i = 0; i < p->n_sphere; ++i, ++k) {
        sphere_box(p, (size_t)i * SN_SPHERE_STRIDE, &B.box[k]);
        B.ref[k] = SN_BVH_REF(SN_PRIM_SPHERE, i);
    }
    for (sn_uint i = 0; i < p->n_cylinder; ++i, ++k) {
        size_t g = cyl_base + (size_t)i * SN_CYLINDER_STRIDE;
        double r = geom_at(p, g + SN_CYLINDER_RADIUS);
        capped_box(p, g, r, r, &B.box[k]);
        B.ref[k] = SN_BVH_REF(SN_PRIM_CYLINDER, i);
    }
    for (sn_uint i = 0; i < p->n_frustum; ++i, ++k) {
        size_t g = fru_base + (size_t)i * SN_FRUSTUM_STRIDE;
        capped_box(p, g, geom_at(p, g + SN_FRUSTUM_R_FROM), geom_at(p, g + SN_FRUSTUM_R_TO), &B.box[k]);
        B.ref[k] = SN_BVH_REF(SN_PRIM_FRUSTUM, i);
    }
    for (size_t i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) B.centre[3 * i + a] = 0.5f * B.box[i].lo[a] + 0.5f * B.box[i].hi[a];
    size_t root = alloc_node(&B);
    if (n) {
        build(&B, root, 0, n, 0);
    } else {
        Box e;
        box_empty(&e); /* lo > hi: no ray enters it */
        make_leaf(&B, root, &e, 0, 0, 0);
        B.nodes[root].count_axis = 1u << 2; /* one reference, never reached */
        B.ref[0] = SN_BVH_REF(SN_PRIM_SPHERE, 0u);
    }
    double root_area = box_area(&(Box){{B.nodes[0].lo[0], B.nodes[0].lo[1], B.nodes[0].lo[2]},
                                       {B.nodes[0].hi[0], B.nodes[0].hi[1], B.nodes[0].hi[2]}});
    free(B.box);
    free(B.centre);
    SnBvhNode *shrunk = realloc(B.nodes, B.n_nodes * sizeof *B.nodes);
    out->nodes = shrunk ? shrunk : B.nodes;
    out->n_nodes = B.n_nodes;
    out->refs = B.ref;
    out->n_refs = nn;
    out->depth = B.depth;
    out->leaves = B.leaves;
    out->sah_cost = root_area > 0 ? B.sah / root_area : 0.0;
    out->build_seconds = sn_now() - t0;
    return 0;
}

void sn_bvh_free(SnBvh *b)
{
    free(b->nodes);
    free(b->refs);
    memset(b, 0, sizeof *b);
}
