/* scene.cl — the nearest hit over every primitive type the program was built with. Each type's
 * block exists only when its SN_HAS_* feature is defined (see host/feature_set.c). */

typedef struct {
    __global const real *geom;    /* layout.h: spheres, planes, cylinders, frustums */
    __global const uint *prim_mat; /* material index per primitive, same order */
    uint n_sphere, n_plane, n_cylinder, n_frustum;
#ifdef SN_SPHERE_SIMD
    SphereSet spheres; /* sphere.cl: the spheres as SIMD lanes */
#endif
} Scene;

/* The scene with the counts the program was built with (-DSN_N_SPHERE=9, ... from
 * host/feature_set.c for small counts): constants, so the loops over primitives unroll. The host
 * passes the same counts as arguments; the all-features program uses those. */
inline Scene scene_make(__global const real *geom, __global const uint *prim_mat, uint n_sphere, uint n_plane,
                        uint n_cylinder, uint n_frustum)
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
    Scene sc = {geom, prim_mat, n_sphere, n_plane, n_cylinder, n_frustum};
#ifdef SN_SPHERE_SIMD
    sc.spheres = sphere_set_load(geom);
#endif
    return sc;
}

inline uint scene_base(Scene sc, uint kind)
{
    uint b = 0;
    if (kind > SN_PRIM_SPHERE) b += sc.n_sphere * SN_SPHERE_STRIDE;
    if (kind > SN_PRIM_PLANE) b += sc.n_plane * SN_PLANE_STRIDE;
    if (kind > SN_PRIM_CYLINDER) b += sc.n_cylinder * SN_CYLINDER_STRIDE;
    return b;
}

inline uint scene_prim_offset(Scene sc, uint kind)
{
    uint b = 0;
    if (kind > SN_PRIM_SPHERE) b += sc.n_sphere;
    if (kind > SN_PRIM_PLANE) b += sc.n_plane;
    if (kind > SN_PRIM_CYLINDER) b += sc.n_cylinder;
    return b;
}

inline Nearest scene_nearest(Scene sc, vec3 o, vec3 d)
{
    Nearest best;
    best.t = SN_REAL_MAX;
    best.kind = SN_PRIM_NONE;
    best.index = 0;
#ifdef SN_HAS_SPHERE
#ifdef SN_SPHERE_SIMD
    sphere_nearest_v(sc.spheres, o, d, &best);
#else
    sphere_nearest(sc.geom, sc.n_sphere, o, d, &best);
#endif
#endif
#ifdef SN_HAS_PLANE
    plane_nearest(sc.geom + scene_base(sc, SN_PRIM_PLANE), sc.n_plane, o, d, &best);
#endif
#ifdef SN_HAS_CYLINDER
    cylinder_nearest(sc.geom + scene_base(sc, SN_PRIM_CYLINDER), sc.n_cylinder, to_real3(o), to_real3(d), &best);
#endif
#ifdef SN_HAS_FRUSTUM
    frustum_nearest(sc.geom + scene_base(sc, SN_PRIM_FRUSTUM), sc.n_frustum, to_real3(o), to_real3(d), &best);
#endif
    return best;
}

inline Surf scene_surface(Scene sc, Nearest h, vec3 o, vec3 d)
{
    __global const real *g = sc.geom + scene_base(sc, h.kind);
#ifdef SN_HAS_SPHERE
#ifdef SN_SPHERE_SIMD
    if (h.kind == SN_PRIM_SPHERE) return sphere_surface_root(sphere_radius(g, h.index), h.root, o, d);
#else
    if (h.kind == SN_PRIM_SPHERE) return sphere_surface(g, h.index, o, d);
#endif
#endif
#ifdef SN_HAS_CYLINDER
    if (h.kind == SN_PRIM_CYLINDER) return surf_from(cylinder_surface(g, h.index, to_real3(o), to_real3(d), h.t));
#endif
#ifdef SN_HAS_FRUSTUM
    if (h.kind == SN_PRIM_FRUSTUM) return surf_from(frustum_surface(g, h.index, to_real3(o), to_real3(d), h.t));
#endif
#ifdef SN_HAS_PLANE
    return plane_surface(g, h.index, o, d, h.t);
#else
    Surf none = {o, d, R(0.0)};
    return none;
#endif
}

inline uint scene_material(Scene sc, Nearest h)
{
    return sc.prim_mat[scene_prim_offset(sc, h.kind) + h.index];
}

/* A material's fields by scalar loads (layout.h: color, emission, ior, type); a struct copy would
 * load float4 vectors (see vec3 in real.cl). */
typedef struct {
    vec3 color, emission;
    real ior;
    uint type;
} Mat;

inline Mat material_load(__global const SnMaterial *mats, uint i)
{
    __global const float *f = (__global const float *)(mats + i);
    Mat m;
    m.color = v3((real)f[0], (real)f[1], (real)f[2]);
    m.emission = v3((real)f[4], (real)f[5], (real)f[6]);
    m.ior = (real)f[8];
    m.type = ((__global const uint *)f)[9];
    return m;
}
