/* hit.cl — the record of each lane's nearest hit, and spawning rays from it.
 * Intersections first find only t and which primitive (the loop over primitives stays lean: every
 * lane tests the same primitive, whose fields are the same in every lane); the winner's surface
 * (point, normal, error bound) is computed once afterwards from each lane's own primitive. */

typedef struct {
    lreal t;           /* nearest hit so far */
    luint kind;        /* SN_PRIM_* */
    luint index;       /* index within its type */
    lreal sphere_root; /* a sphere's root from its solve's shifted origin (sphere.cl), for its surface */
} Nearest;

typedef struct {
    vec3 p;     /* hit point */
    vec3 n;     /* unit geometric outward normal */
    lreal err;  /* bound on p's distance from the true surface along n */
} Surf;

inline Surf surf_sel(Surf a, Surf b, lmask m)
{
    Surf s = {vsel(a.p, b.p, m), vsel(a.n, b.n, m), LSEL(a.err, b.err, m)};
    return s;
}

/* Records t as the nearest hit (of primitive `index` of type `kind`) in the lanes where it is a
 * hit (t > 0) nearer than the best so far; a tie keeps the earlier primitive. Returns those lanes. */
inline lmask nearest_update(Nearest *best, lreal t, uint kind, uint index)
{
    lmask m = (t > R(0.0)) & (t < best->t);
    best->t = LSEL(best->t, t, m);
    best->kind = USEL(best->kind, kind, m);
    best->index = USEL(best->index, index, m);
    return m;
}

/* As nearest_update, but a tie goes to the smaller (kind, index), whatever the order of the tests
 * (a BVH packet's order depends on its other lanes: kernels/bvh.cl). kind and index may differ per lane. */
inline lmask nearest_update_ordered(Nearest *best, lreal t, luint kind, luint index)
{
    luint key = (kind << SN_BVH_REF_SHIFT) | index, best_key = (best->kind << SN_BVH_REF_SHIFT) | best->index;
    lmask m = (t > R(0.0)) & ((t < best->t) | ((t == best->t) & I2M(key < best_key)));
    best->t = LSEL(best->t, t, m);
    best->kind = USEL(best->kind, kind, m);
    best->index = USEL(best->index, index, m);
    return m;
}

/* The index of each lane's hit where it is of type `kind`, else 0 (a valid index to load). */
inline luint nearest_index_of(Nearest h, uint kind) { return USEL(0u, h.index, h.kind == kind); }

/* Near a tangent a root's error along the ray tilts the hit point's normal (sphere.cl, capped.cl):
 * below this ratio of the half-chord to the size the side a ray came from is taken from the solve,
 * and the normal's part along d kept at least SN_TANGENT_FLOOR (relative), above the rounding of
 * the dot products that read it. */
#define SN_TANGENT_TELL R(0x1.0p-8)
#define SN_TANGENT_FLOOR (R(32.0) * SN_EPS)

/* Origin for a ray leaving the surface in direction w: pushed off along the normal to w's side by
 * the hit point's error bound (pbrt-v4's OffsetRayOrigin idea), so it cannot re-hit the surface
 * it starts on. */
inline vec3 spawn_origin(Surf s, vec3 w)
{
    lreal off = SN_OFFSET_ULPS * s.err;
    return vmad(s.p, LSEL(-off, off, vdot(w, s.n) >= R(0.0)), s.n);
}
