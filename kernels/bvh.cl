/* bvh.cl — the nearest hit through the bounding volume hierarchy (host/bvh.c, layout.h SnBvhNode).
 *
 * A packet traversal: the lanes of a work-item share one stack and visit a node when any lane's
 * ray enters its box before that lane's nearest hit so far, nearer child first by the sign of the
 * packet's summed direction on the node's split axis. A leaf's primitives are solved in every lane
 * with the flat loops' own solves (sphere.cl, capped.cl), their fields the same in every lane. At
 * one lane (a GPU) this is the usual single-ray traversal.
 *
 * The same bits as the flat loops: the nearest hit is the minimum of the same per-primitive roots,
 * ties broken by (kind, index) as the flat loops' order breaks them (nearest_update_ordered); a
 * box test never rejects a lane whose ray reaches a primitive inside nearer than its best so far
 * (padded boxes, host/bvh.c; the exit distance scaled up for the slab test's rounding, as pbrt-v4's
 * Bounds3::IntersectP does, and the best so far by more than the solves' own rounding). */
#ifdef SN_HAS_BVH

typedef struct {
    __global const SnBvhNode *nodes;
    __global const uint *refs;
    __global const real *spheres, *cylinders, *frustums; /* each kind's records (layout.h) */
} Bvh;

/* What a traversal costs, summed over a work-item's calls: node visits, visits x the lanes that
 * wanted them, leaf primitive solves. */
typedef struct {
    uint nodes, prims;
    luint lanes;
} BvhCount;

/* A hit nearer than this over the best so far still enters a box: the slab distances and the
 * solves round differently (a few epsilons each) */
#define SN_BVH_T_SLACK (R(1.0) + R(64.0) * SN_EPS)
#define SN_BVH_TFAR_SCALE (R(1.0) + R(8.0) * SN_EPS)

/* Whether each lane's ray (origin o, reciprocal direction inv) enters the box within (0, tmax].
 * A NaN slab distance (an origin on a slab's plane, the direction parallel to it) constrains
 * nothing, as in pbrt-v4: the compares below are false for it. */
inline lmask bvh_box(__global const SnBvhNode *nd, vec3 o, vec3 inv, lreal tmax)
{
    lreal lo = R(0.0), hi = tmax;
#define SN_SLAB(C, K)                                                                                    \
    {                                                                                                    \
        lreal a = ((real)nd->lo[K] - o.C) * inv.C, b = ((real)nd->hi[K] - o.C) * inv.C;                   \
        lmask sw = a > b;                                                                                \
        lreal tn = LSEL(a, b, sw), tf = LSEL(b, a, sw) * SN_BVH_TFAR_SCALE;                              \
        lo = LSEL(lo, tn, tn > lo);                                                                      \
        hi = LSEL(hi, tf, tf < hi);                                                                      \
    }
    SN_SLAB(x, 0)
    SN_SLAB(y, 1)
    SN_SLAB(z, 2)
#undef SN_SLAB
    return lo <= hi;
}

/* The sum of a real's lanes. */
inline real lsum_r(lreal v)
{
#if SN_LANES == 1
    return v;
#else
#if SN_LANES == 16
    SN_PASTE(SN_REAL_T, 8) a = v.lo + v.hi;
    SN_PASTE(SN_REAL_T, 4) b = a.lo + a.hi;
#elif SN_LANES == 8
    SN_PASTE(SN_REAL_T, 4) b = v.lo + v.hi;
#else
    SN_PASTE(SN_REAL_T, 4) b = v;
#endif
    SN_PASTE(SN_REAL_T, 2) c = b.lo + b.hi;
    return c.x + c.y;
#endif
}

/* The primitives of one leaf into each lane's nearest hit. With `shadow` (a constant), sphere i
 * (i < 32) is left out in a lane where bit i of `inside` is set and the ray starts inside or on it
 * (sphere.cl's sphere_solve_unless: it cannot hide the lane's light). */
inline void bvh_leaf(Bvh b, uint first, uint count, vec3 o, vec3 d, Nearest *best, bool keep_root, bool shadow,
                     luint inside)
{
    for (uint r = first; r < first + count; ++r) {
        uint ref = b.refs[r], kind = ref >> SN_BVH_REF_SHIFT, i = ref & SN_BVH_REF_INDEX_MASK;
#ifdef SN_HAS_SPHERE
        if (kind == SN_PRIM_SPHERE) {
            vec3 c = vload_u(b.spheres + SN_SPHERE_STRIDE * i + SN_SPHERE_CENTER);
            lreal rad = (lreal)b.spheres[SN_SPHERE_STRIDE * i + SN_SPHERE_RADIUS];
            lreal tl;
            lreal t = sphere_solve(o, d, c, rad, &tl);
            if (shadow && i < 32u) {
                vec3 f = vsub(o, c);
                lmask skip = I2M((inside & (1u << i)) != 0u) & (vdot(f, f) <= rad * rad * (R(1.0) + R(2.0) * SN_EPS));
                t = LSEL(t, R(-1.0), skip);
            }
            lmask m = nearest_update_ordered(best, t, SN_PRIM_SPHERE, i);
            if (keep_root) best->tl = LSEL(best->tl, tl, m);
        }
#endif
#ifdef SN_HAS_CYLINDER
        if (kind == SN_PRIM_CYLINDER) {
            lreal f[SN_CYLINDER_STRIDE];
            for (int k = 0; k < SN_CYLINDER_STRIDE; ++k) f[k] = (lreal)b.cylinders[SN_CYLINDER_STRIDE * i + k];
            nearest_update_ordered(best, capped_solve(cylinder_from(f), o, d, 0), SN_PRIM_CYLINDER, i);
        }
#endif
#ifdef SN_HAS_FRUSTUM
        if (kind == SN_PRIM_FRUSTUM) {
            lreal f[SN_FRUSTUM_STRIDE];
            for (int k = 0; k < SN_FRUSTUM_STRIDE; ++k) f[k] = (lreal)b.frustums[SN_FRUSTUM_STRIDE * i + k];
            nearest_update_ordered(best, capped_solve(frustum_from(f), o, d, 0), SN_PRIM_FRUSTUM, i);
        }
#endif
    }
    (void)o; (void)d; (void)keep_root; (void)shadow; (void)inside; (void)best;
}

/* Each lane of `want`'s nearest hit through the hierarchy, into best (which may hold a hit
 * already). With `shadow` (a constant): the lanes look for anything that beats the hit best holds
 * on entry (the shadow ray's light, or nothing for the background) and leave the traversal as
 * soon as something does; the spheres that cannot hide a lane's light are left out (bvh_leaf). */
inline void bvh_nearest(Bvh b, vec3 o, vec3 d, lmask want, Nearest *best, bool keep_root, bool shadow, luint inside,
                        BvhCount *cnt)
{
    if (!LANY(want)) return;
    luint target_kind = best->kind, target = best->index;
    /* -0 made +0 first: 1/-0 = -inf would turn an origin on a slab's plane into a miss */
    vec3 inv = v3(R(1.0) / (d.x + R(0.0)), R(1.0) / (d.y + R(0.0)), R(1.0) / (d.z + R(0.0)));
    uint dir_neg = (lsum_r(LSEL(R(0.0), d.x, want)) < R(0.0) ? 1u : 0u)
                   | (lsum_r(LSEL(R(0.0), d.y, want)) < R(0.0) ? 2u : 0u)
                   | (lsum_r(LSEL(R(0.0), d.z, want)) < R(0.0) ? 4u : 0u);
    uint stack[SN_BVH_STACK];
    uint sp = 0, node = 0;
    for (;;) {
        __global const SnBvhNode *nd = b.nodes + node;
        ++cnt->nodes;
        cnt->lanes += LCOUNT(want);
        lmask in = want & bvh_box(nd, o, inv, best->t * SN_BVH_T_SLACK);
        if (LANY(in)) {
            uint ca = nd->count_axis, count = ca >> 2;
            if (count) {
                cnt->prims += count;
                bvh_leaf(b, nd->link, count, o, d, best, keep_root, shadow, inside);
                if (shadow) {
                    want = want & I2M((best->kind == target_kind) & (best->index == target));
                    if (!LANY(want)) break;
                }
            } else {
                uint near = node + 1u, far = nd->link;
                if ((dir_neg >> ca) & 1u) { uint t = near; near = far; far = t; }
                stack[sp++] = far; /* sp <= depth < SN_BVH_STACK (host/bvh.c) */
                node = near;
                continue;
            }
        }
        if (sp == 0u) break;
        node = stack[--sp];
    }
}
#endif
