/* hit.cl — the record of a ray's nearest hit, and spawning rays from it.
 * Intersections first find only t and which primitive (the loop over primitives stays lean);
 * the winner's surface (point, normal, error bound) is computed once afterwards. */

#define SN_PRIM_NONE 0u
#define SN_PRIM_SPHERE 1u
#define SN_PRIM_PLANE 2u
#define SN_PRIM_CYLINDER 3u
#define SN_PRIM_FRUSTUM 4u

/* sphere.cl's SIMD solve: for 8 to 16 spheres baked in. With fewer, 16 lanes mostly idle cost
 * more than the scalar loop (tools/bench, specialised vs all-features: 0.6-0.8x on the bundled
 * scenes of 1 to 4 spheres, 1.7x on smallpt's 9). */
#if defined(SN_HAS_SPHERE) && defined(SN_N_SPHERE) && SN_N_SPHERE <= 16 && SN_N_SPHERE >= 8
#define SN_SPHERE_SIMD
#endif

/* A sphere solve's state: the re-centring shift, the root tl after it, and o + shift d - c as a
 * float-float pair. */
typedef struct { real shift, tl; vec3 fh, fl; } SphereRoot;

typedef struct {
    real t;     /* nearest hit so far */
    uint kind;  /* SN_PRIM_* */
    uint index; /* index within its type */
#ifdef SN_SPHERE_SIMD
    SphereRoot root; /* the winning sphere's solve (kind SN_PRIM_SPHERE), for its surface */
#endif
} Nearest;

typedef struct {
    vec3 p;    /* hit point */
    vec3 n;    /* unit geometric outward normal */
    real err;  /* bound on p's distance from the true surface along n */
} Surf;

/* The same in real3, as capped.cl computes it (scene_surface converts). */
typedef struct {
    real3 p, n;
    real err;
} Surface;

inline Surf surf_from(Surface s)
{
    Surf o = {from_real3(s.p), from_real3(s.n), s.err};
    return o;
}

/* Origin for a ray leaving the surface in direction w: pushed off along the normal to w's side by
 * the hit point's error bound (pbrt-v4's OffsetRayOrigin idea), so it cannot re-hit the surface
 * it starts on. */
inline vec3 spawn_origin(Surf s, vec3 w)
{
    real off = SN_OFFSET_ULPS * s.err;
    return vmad(s.p, vdot(w, s.n) >= R(0.0) ? off : -off, s.n);
}
