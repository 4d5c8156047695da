/* scene.cl — the nearest hit over every primitive type the program was built with. Each type's
 * block exists only when its SN_HAS_* feature is defined (see host/feature_set.c). */

typedef struct {
    __global const real *geom;    /* layout.h: spheres, planes, cylinders, frustums */
    __global const uint *prim_mat; /* material index per primitive, same order */
    uint n_sphere, n_plane, n_cylinder, n_frustum;
} Scene;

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

inline Nearest scene_nearest(Scene sc, real3 o, real3 d)
{
    Nearest best;
    best.t = SN_REAL_MAX;
    best.kind = SN_PRIM_NONE;
    best.index = 0;
#ifdef SN_HAS_SPHERE
    sphere_nearest(sc.geom, sc.n_sphere, o, d, &best);
#endif
#ifdef SN_HAS_PLANE
    plane_nearest(sc.geom + scene_base(sc, SN_PRIM_PLANE), sc.n_plane, o, d, &best);
#endif
#ifdef SN_HAS_CYLINDER
    cylinder_nearest(sc.geom + scene_base(sc, SN_PRIM_CYLINDER), sc.n_cylinder, o, d, &best);
#endif
#ifdef SN_HAS_FRUSTUM
    frustum_nearest(sc.geom + scene_base(sc, SN_PRIM_FRUSTUM), sc.n_frustum, o, d, &best);
#endif
    return best;
}

inline Surface scene_surface(Scene sc, Nearest h, real3 o, real3 d)
{
    __global const real *g = sc.geom + scene_base(sc, h.kind);
#ifdef SN_HAS_SPHERE
    if (h.kind == SN_PRIM_SPHERE) return sphere_surface(g, h.index, o, d);
#endif
#ifdef SN_HAS_CYLINDER
    if (h.kind == SN_PRIM_CYLINDER) return cylinder_surface(g, h.index, o, d, h.t);
#endif
#ifdef SN_HAS_FRUSTUM
    if (h.kind == SN_PRIM_FRUSTUM) return frustum_surface(g, h.index, o, d, h.t);
#endif
#ifdef SN_HAS_PLANE
    return plane_surface(g, h.index, o, d, h.t);
#else
    Surface none = {o, d, R(0.0)};
    return none;
#endif
}

inline uint scene_material(Scene sc, Nearest h)
{
    return sc.prim_mat[scene_prim_offset(sc, h.kind) + h.index];
}

inline real3 material_emission(SnMaterial m) { return convert_real3(m.emission.xyz); }
