/* scene.cl — each lane's nearest hit over every primitive type the program was built with. Each
 * type's block exists only when its SN_HAS_* feature is defined (see host/feature_set.c). */

typedef struct {
    __global const real *geom;    /* layout.h: spheres, planes, cylinders, frustums */
    __global const uint *prim_mat; /* material index per primitive, same order */
    __global const SnMaterial *mats;
    uint n_sphere, n_plane, n_cylinder, n_frustum, n_material;
#ifdef SN_HAS_BVH
    Bvh bvh;         /* over the spheres, cylinders and frustums; the planes stay a flat list */
    BvhCount *count; /* the work-item's traversal counts */
#endif
} Scene;

/* Where kind's records begin in the geometry buffer (reals): the same map, in strides. */
inline uint scene_base(Scene sc, uint kind)
{
    uint b = 0;
    if (kind > SN_PRIM_SPHERE) b += sc.n_sphere * SN_SPHERE_STRIDE;
    if (kind > SN_PRIM_PLANE) b += sc.n_plane * SN_PLANE_STRIDE;
    if (kind > SN_PRIM_CYLINDER) b += sc.n_cylinder * SN_CYLINDER_STRIDE;
    return b;
}

/* The scene with the counts the program was built with (-DSN_N_SPHERE=9, ... from
 * host/feature_set.c for small counts): constants, so the loops over primitives unroll. The host
 * passes the same counts as arguments; the all-features program uses those. */
inline Scene scene_make(__global const real *geom, __global const uint *prim_mat, __global const SnMaterial *mats,
                        uint n_material, uint n_sphere, uint n_plane, uint n_cylinder, uint n_frustum,
                        __global const SnBvhNode *nodes, __global const uint *refs, void *count)
{
#ifdef SN_N_SPHERE
    n_sphere = SN_N_SPHERE;
#endif
#ifdef SN_N_PLANE
    n_plane = SN_N_PLANE;
#endif
#ifdef SN_N_CYLINDER
    n_cylinder = SN_N_CYLINDER;
#endif
#ifdef SN_N_FRUSTUM
    n_frustum = SN_N_FRUSTUM;
#endif
    Scene sc;
    sc.geom = geom;
    sc.prim_mat = prim_mat;
    sc.mats = mats;
    sc.n_sphere = n_sphere;
    sc.n_plane = n_plane;
    sc.n_cylinder = n_cylinder;
    sc.n_frustum = n_frustum;
    sc.n_material = n_material;
#ifdef SN_HAS_BVH
    sc.bvh.nodes = nodes;
    sc.bvh.refs = refs;
    sc.bvh.spheres = geom;
    sc.bvh.cylinders = geom + scene_base(sc, SN_PRIM_CYLINDER);
    sc.bvh.frustums = geom + scene_base(sc, SN_PRIM_FRUSTUM);
    sc.count = (BvhCount *)count;
#else
    (void)nodes; (void)refs; (void)count;
#endif
    return sc;
}

/* The packed-index map (host/pack.h, SnPackMap): primitive i of kind k is entry
 * scene_first(sc, k) + i of the per-primitive arrays (materials, lights). */
inline uint scene_first(Scene sc, uint kind)
{
    uint b = 0;
    if (kind > SN_PRIM_SPHERE) b += sc.n_sphere;
    if (kind > SN_PRIM_PLANE) b += sc.n_plane;
    if (kind > SN_PRIM_CYLINDER) b += sc.n_cylinder;
    return b;
}

/* The same for primitive `index` of type `kind` in every lane. */
inline uint scene_prim_index_of(Scene sc, uint kind, uint index) { return scene_first(sc, kind) + index; }

/* Each lane's entry for its hit h (scene_first of each lane's kind, by selects). */
inline luint scene_prim_index(Scene sc, Nearest h)
{
    luint b = h.index;
    b += USEL(0u, sc.n_sphere, h.kind > SN_PRIM_SPHERE);
    b += USEL(0u, sc.n_plane, h.kind > SN_PRIM_PLANE);
    b += USEL(0u, sc.n_cylinder, h.kind > SN_PRIM_CYLINDER);
    return b;
}

/* No hit yet. */
inline Nearest nearest_none(void)
{
    Nearest best;
    best.t = SN_REAL_MAX;
    best.kind = SN_PRIM_NONE;
    best.index = 0u;
    best.sphere_root = R(0.0);
    return best;
}

/* The nearest hits among the primitives other than spheres, into best. */
inline void scene_nearest_besides_spheres(Scene sc, vec3 o, vec3 d, Nearest *best)
{
#ifdef SN_HAS_PLANE
    plane_nearest(sc.geom + scene_base(sc, SN_PRIM_PLANE), sc.n_plane, o, d, best, false);
#endif
#ifdef SN_HAS_CYLINDER
    cylinder_nearest(sc.geom + scene_base(sc, SN_PRIM_CYLINDER), sc.n_cylinder, o, d, best);
#endif
#ifdef SN_HAS_FRUSTUM
    frustum_nearest(sc.geom + scene_base(sc, SN_PRIM_FRUSTUM), sc.n_frustum, o, d, best);
#endif
    (void)sc; (void)o; (void)d; (void)best;
}

/* Each lane's nearest hit; lanes outside `want` need not be right. */
inline Nearest scene_nearest(Scene sc, vec3 o, vec3 d, lmask want)
{
    Nearest best = nearest_none();
#ifdef SN_HAS_BVH
#ifdef SN_HAS_PLANE
    plane_nearest(sc.geom + scene_base(sc, SN_PRIM_PLANE), sc.n_plane, o, d, &best, true);
#endif
    bvh_search(sc.bvh, o, d, want, &best, true, false, 0u, sc.count);
    return best;
#endif
    (void)want;
#ifdef SN_HAS_SPHERE
    sphere_nearest(sc.geom, sc.n_sphere, o, d, &best, true);
#endif
    scene_nearest_besides_spheres(sc, o, d, &best);
    return best;
}

#ifdef SN_HAS_NEE
/* A shadow ray's nearest hit: as scene_nearest, the spheres that cannot hide each lane's light
 * (bits of `inside`, sphere.cl) left out; lanes outside `want` need not be right. */
inline Nearest scene_nearest_shadow(Scene sc, vec3 o, vec3 d, luint inside, lmask want)
{
    Nearest best = nearest_none();
#ifdef SN_HAS_SPHERE
    sphere_nearest_shadow(sc.geom, sc.n_sphere, o, d, inside, want, &best);
#else
    (void)inside; (void)want;
#endif
    scene_nearest_besides_spheres(sc, o, d, &best);
    return best;
}
#endif

/* Each lane's surface at its hit, for the types some lane hit (a type no lane hit costs nothing);
 * lanes that hit nothing get their ray back and error 0. */
inline Surf scene_surface(Scene sc, Nearest h, vec3 o, vec3 d)
{
    Surf s = {o, d, (lreal)R(0.0)};
    lmask is;
#ifdef SN_HAS_SPHERE
    is = I2M(h.kind == SN_PRIM_SPHERE);
    if (LANY(is))
        s = surf_sel(s, sphere_surface(sc.geom, sc.n_sphere, nearest_index_of(h, SN_PRIM_SPHERE), h.sphere_root, o, d),
                     is);
#endif
#ifdef SN_HAS_PLANE
    is = I2M(h.kind == SN_PRIM_PLANE);
    if (LANY(is))
        s = surf_sel(s, plane_surface(sc.geom + scene_base(sc, SN_PRIM_PLANE), sc.n_plane, nearest_index_of(h, SN_PRIM_PLANE), o, d,
                                      h.t), is);
#endif
#ifdef SN_HAS_CYLINDER
    is = I2M(h.kind == SN_PRIM_CYLINDER);
    if (LANY(is))
        s = surf_sel(s, cylinder_surface(sc.geom + scene_base(sc, SN_PRIM_CYLINDER), sc.n_cylinder,
                                         nearest_index_of(h, SN_PRIM_CYLINDER), o, d), is);
#endif
#ifdef SN_HAS_FRUSTUM
    is = I2M(h.kind == SN_PRIM_FRUSTUM);
    if (LANY(is))
        s = surf_sel(s, frustum_surface(sc.geom + scene_base(sc, SN_PRIM_FRUSTUM), sc.n_frustum,
                                        nearest_index_of(h, SN_PRIM_FRUSTUM), o, d), is);
#endif
    (void)is;
    return s;
}

inline uint scene_prim_count(Scene sc) { return sc.n_sphere + sc.n_plane + sc.n_cylinder + sc.n_frustum; }

/* Each lane's material index (a lane that hit nothing gets the first primitive's). */
inline luint scene_material(Scene sc, Nearest h)
{
    return table_uint(sc.prim_mat, 1u, scene_prim_count(sc), USEL(0u, scene_prim_index(sc, h), h.kind != SN_PRIM_NONE));
}

/* A material's fields (layout.h: color, emission, ior, type), each lane its own. */
typedef struct {
    vec3 color, emission;
    lreal ior;
    luint type;
} Mat;

inline Mat material_load(Scene sc, luint i)
{
    __global const float *f = (__global const float *)sc.mats;
    lreal v[SN_MAT_IOR + 1];
    table_float(f, SN_MAT_WORDS, sc.n_material, i, v, SN_MAT_IOR + 1);
    Mat m;
    m.color = v3(v[SN_MAT_COLOR], v[SN_MAT_COLOR + 1], v[SN_MAT_COLOR + 2]);
    m.emission = v3(v[SN_MAT_EMISSION], v[SN_MAT_EMISSION + 1], v[SN_MAT_EMISSION + 2]);
    m.ior = v[SN_MAT_IOR];
    m.type = table_uint((__global const uint *)f + SN_MAT_TYPE, SN_MAT_WORDS, sc.n_material, i);
    return m;
}
