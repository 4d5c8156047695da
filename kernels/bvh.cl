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

/* What a traversal costs, summed over a work-item's calls: node visits, visits x the lanes whose
 * rays entered the node's box (the packet's useful share), leaf primitive solves. */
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
            if (keep_root) best->sphere_root = LSEL(best->sphere_root, tl, m);
        }
#endif
#ifdef SN_HAS_CYLINDER
        if (kind == SN_PRIM_CYLINDER) nearest_update_ordered(best, cylinder_solve_at(b.cylinders, i, o, d), SN_PRIM_CYLINDER, i);
#endif
#ifdef SN_HAS_FRUSTUM
        if (kind == SN_PRIM_FRUSTUM) nearest_update_ordered(best, frustum_solve_at(b.frustums, i, o, d), SN_PRIM_FRUSTUM, i);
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
        lmask in = want & bvh_box(nd, o, inv, best->t * SN_BVH_T_SLACK);
        ++cnt->nodes;
        cnt->lanes += LCOUNT(in);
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

#if SN_LANES > 1
/* Each lane's own primitive reference `ref` (lanes of m) into its nearest hit: the leaf test of
 * bvh_nearest_lanes, whose lanes stand in different leaves. The same solves on the same fields
 * (gathered per lane) as bvh_leaf, so the same roots. */
inline void bvh_ref_lanes(Bvh b, luint ref, lint m, vec3 o, vec3 d, Nearest *best, bool keep_root, bool shadow,
                          luint inside)
{
    luint kind = ref >> SN_BVH_REF_SHIFT, i = ref & SN_BVH_REF_INDEX_MASK;
#ifdef SN_HAS_SPHERE
    lint sph = m & (kind == SN_PRIM_SPHERE);
    if (LANY(sph)) {
        luint at = USEL(0u, i, sph) * SN_SPHERE_STRIDE;
        vec3 c = vgather(b.spheres, at + SN_SPHERE_CENTER);
        lreal rad = gather_real(b.spheres, at + SN_SPHERE_RADIUS);
        lreal tl;
        lreal t = LSEL(R(-1.0), sphere_solve(o, d, c, rad, &tl), I2M(sph));
        if (shadow) {
            vec3 f = vsub(o, c);
            lint bit = (i < 32u) & (((inside >> (i & 31u)) & 1u) != 0u);
            lmask skip = I2M(bit) & (vdot(f, f) <= rad * rad * (R(1.0) + R(2.0) * SN_EPS));
            t = LSEL(t, R(-1.0), skip);
        }
        lmask won = nearest_update_ordered(best, t, (luint)SN_PRIM_SPHERE, i);
        if (keep_root) best->sphere_root = LSEL(best->sphere_root, tl, won);
    }
#endif
#ifdef SN_HAS_CYLINDER
    lint cyl = m & (kind == SN_PRIM_CYLINDER);
    if (LANY(cyl)) nearest_update_ordered(best, cylinder_solve_lanes(b.cylinders, i, cyl, o, d), (luint)SN_PRIM_CYLINDER, i);
#endif
#ifdef SN_HAS_FRUSTUM
    lint fru = m & (kind == SN_PRIM_FRUSTUM);
    if (LANY(fru)) nearest_update_ordered(best, frustum_solve_lanes(b.frustums, i, fru, o, d), (luint)SN_PRIM_FRUSTUM, i);
#endif
    (void)kind; (void)i; (void)m; (void)o; (void)d; (void)best; (void)keep_root; (void)shadow; (void)inside;
}

/* The same search as bvh_nearest, each lane traversing on its own (its own node and stack, loads
 * gathered per lane): for incoherent rays, whose packet would visit the union of every lane's
 * nodes with a few lanes entering each. Each step moves every lane one node on; a lane that
 * reaches a leaf waits with it until half the lanes still searching have one (or all do), and
 * then their leaves are solved together (Aila and Laine's while-while order). */
inline void bvh_nearest_lanes(Bvh b, vec3 o, vec3 d, lmask want, Nearest *best, bool keep_root, bool shadow,
                              luint inside, BvhCount *cnt)
{
    luint target_kind = best->kind, target = best->index;
    vec3 inv = v3(R(1.0) / (d.x + R(0.0)), R(1.0) / (d.y + R(0.0)), R(1.0) / (d.z + R(0.0)));
    lint neg_x = M2I(d.x < R(0.0)), neg_y = M2I(d.y < R(0.0)), neg_z = M2I(d.z < R(0.0));
    uint stack[SN_BVH_STACK * SN_LANES]; /* lane k's entry j at j * SN_LANES + k */
    luint sp = 0u, node = 0u, leaf_first = 0u, leaf_count = 0u;
    lint live = M2I(want); /* still searching */
    __global const float *nf = (__global const float *)b.nodes;
    __global const uint *nu = (__global const uint *)b.nodes;
    while (LANY(live)) {
        lint walk = live & (leaf_count == 0u);
        if (LANY(walk)) {
            luint at = USEL(0u, node, walk) * 8u; /* SnBvhNode: 8 words */
            vec3 lo = v3(gather_float(nf, at), gather_float(nf, at + 1u), gather_float(nf, at + 2u));
            vec3 hi = v3(gather_float(nf, at + 4u), gather_float(nf, at + 5u), gather_float(nf, at + 6u));
            luint link = gather_uint(nu, at + 3u), ca = gather_uint(nu, at + 7u);
            /* bvh_box's slab test, each lane its own box */
            lreal tlo = R(0.0), thi = best->t * SN_BVH_T_SLACK;
#define SN_SLAB(C)                                                                                       \
    {                                                                                                    \
        lreal a = (lo.C - o.C) * inv.C, c = (hi.C - o.C) * inv.C;                                          \
        lmask sw = a > c;                                                                                \
        lreal tn = LSEL(a, c, sw), tf = LSEL(c, a, sw) * SN_BVH_TFAR_SCALE;                              \
        tlo = LSEL(tlo, tn, tn > tlo);                                                                   \
        thi = LSEL(thi, tf, tf < thi);                                                                   \
    }
            SN_SLAB(x)
            SN_SLAB(y)
            SN_SLAB(z)
#undef SN_SLAB
            lint in = walk & M2I(tlo <= thi);
            ++cnt->nodes; /* a step of the lanes walking */
            cnt->lanes += LCOUNT(in);
            luint count = ca >> 2, axis = ca & 3u;
            lint inner = in & (count == 0u), leaf = in & (count != 0u);
            /* inner: on to the nearer child by the lane's own direction, the other pushed */
            lint neg = select(select(neg_z, neg_y, axis == 1u), neg_x, axis == 0u);
            luint first = node + 1u, second = link;
            luint far = USEL(second, first, neg), near = USEL(first, second, neg);
#define SN_PUSH_LANE(S)                                                                                  \
    if ((inner)S) stack[(sp)S * SN_LANES + (LANE_ID)S] = (far)S;
            SN_FOR_LANES(SN_PUSH_LANE)
#undef SN_PUSH_LANE
            sp += USEL(0u, 1u, inner);
            node = USEL(node, near, inner);
            leaf_first = USEL(leaf_first, link, leaf);
            leaf_count = USEL(leaf_count, count, leaf);
            /* a leaf taken or a box missed: the next node from the stack, or done */
            lint pop = walk & !inner;
            lint done = pop & (sp == 0u);
            live = live & !(done & (leaf_count == 0u));
            lint take = pop & (sp != 0u);
            sp -= USEL(0u, 1u, take);
#define SN_POP_LANE(S)                                                                                   \
    if ((take)S) (node)S = stack[(sp)S * SN_LANES + (LANE_ID)S];
            SN_FOR_LANES(SN_POP_LANE)
#undef SN_POP_LANE
            /* a lane whose stack ran out with a leaf in hand searches no more after it */
            leaf_count = USEL(leaf_count, leaf_count | 0x80000000u, done & (leaf_count != 0u));
        }
        lint pending = live & (leaf_count != 0u);
        uint n_pending = lsum_u(LCOUNT(pending)), n_walking = lsum_u(LCOUNT(live & (leaf_count == 0u)));
        if (n_pending == 0u || (n_walking != 0u && 2u * n_pending < n_pending + n_walking)) continue;
        luint cnt_l = leaf_count & 0x7fffffffu;
        for (uint k = 0; LANY(pending & (k < cnt_l)); ++k) {
            lint m = pending & (k < cnt_l);
            cnt->prims += lsum_u(LCOUNT(m));
            bvh_ref_lanes(b, gather_uint(b.refs, USEL(0u, leaf_first + k, m)), m, o, d, best, keep_root, shadow, inside);
        }
        live = live & !(pending & ((leaf_count & 0x80000000u) != 0u));
        leaf_count = USEL(leaf_count, 0u, pending);
        if (shadow) live = live & ((best->kind == target_kind) & (best->index == target));
    }
}
#endif

/* The traversal rays take: the packet's (at one lane, a GPU's, the single-ray traversal). The
 * per-lane one (-DSN_BVH_LANES) is slower on a CPU, its node and leaf loads gathered per lane
 * (docs/performance.md, "Scale"). */
#if SN_LANES > 1 && defined(SN_BVH_LANES)
#define bvh_search bvh_nearest_lanes
#else
#define bvh_search bvh_nearest
#endif
#endif
