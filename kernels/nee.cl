/* nee.cl — next-event estimation: at each diffuse vertex, sample one light (an emissive sphere, by
 * the solid angle of its visible cap, or the uniform background, cosine-weighted), cast a shadow
 * ray, and weight by the power heuristic against BSDF sampling (Veach 1997; pbrt-v4's PathIntegrator),
 * so that large lights and the background stay as good as with BSDF sampling alone.
 * Emitters of other shapes are found by BSDF sampling only (their MIS weight is then 1). */
#ifdef SN_HAS_NEE

typedef struct {
    __global const SnLight *lights;
    __global const uint *sphere_light; /* per sphere: its light index, or SN_NO_LIGHT */
    uint n;
    real bg_prob;
} Lights;

inline real power_heuristic(real pa, real pb)
{
    real r = pb / pa;
    return pa > R(0.0) ? R(1.0) / (R(1.0) + r * r) : R(0.0);
}

/* 1 - cos(theta_max) of the cone a sphere (centre c, radius r) subtends from p, or 0 when p is
 * inside it, written as s / (1 + sqrt(1 - s)) with s = sin^2(theta_max): 1 - sqrt(1 - s) would
 * cancel for small cones. */
inline real sphere_cone(vec3 p, vec3 c, real r)
{
    vec3 dc = vsub(c, p);
    real d2 = vdot(dc, dc), r2 = r * r;
    if (!(d2 > r2)) return R(0.0);
    real sin2 = r2 / d2;
    return sin2 / (R(1.0) + sqrt(R(1.0) - sin2));
}

/* Solid-angle pdf of sampling sphere light `li` from p (0 when p is inside it). */
inline real sphere_light_pdf(Lights lt, __global const real *spheres, uint li, vec3 p)
{
    uint sp = lt.lights[li].sphere;
    real omc = sphere_cone(p, sphere_center(spheres, sp), sphere_radius(spheres, sp));
    return omc > R(0.0) ? (real)lt.lights[li].prob / (SN_TWO_PI * omc) : R(0.0);
}

/* The light whose cdf interval holds x: the number of lights before the last with cdf <= x (the
 * cdf is nondecreasing, so that is where a linear search stops). With the sphere count built in,
 * a loop of constant length (lights are spheres), so it unrolls. */
inline uint light_pick(Lights lt, real x)
{
    uint li = 0;
#ifdef SN_N_SPHERE
    for (uint k = 0; k + 1 < SN_N_SPHERE; ++k)
        li += (k + 1 < lt.n && x >= (real)lt.lights[k < lt.n ? k : 0].cdf) ? 1u : 0u;
#else
    while (li + 1 < lt.n && x >= (real)lt.lights[li].cdf) ++li;
#endif
    return li;
}

/* The MIS-weighted light contribution at a diffuse vertex s (normal nf on the incident side), to
 * be multiplied by the throughput and the albedo: Le * (cos/pi) * w / pdf. */
inline vec3 nee_sample(Scene sc, __global const SnMaterial *mats, Lights lt, Surf s, vec3 nf, vec3 background,
                       Rand4 u, uint *shadow_rays)
{
    vec3 wl;
    real pdf_l;
    uint target = SN_NO_LIGHT;
    if (u.x >= lt.bg_prob && lt.n == 0) return v3s(R(0.0));
    if (u.x < lt.bg_prob) {
        wl = diffuse_sample(nf, u.y, u.z);
        pdf_l = lt.bg_prob * fmax(vdot(wl, nf), R(0.0)) / SN_PI;
    } else {
        uint li = light_pick(lt, u.x);
        uint sp = lt.lights[li].sphere;
        vec3 c = sphere_center(sc.geom, sp);
        real omc = sphere_cone(s.p, c, sphere_radius(sc.geom, sp));
        if (omc == R(0.0)) return v3s(R(0.0));
        real omct = u.y * omc; /* 1 - cos(theta), sampled uniformly in the cone's solid angle */
        real cos_t = R(1.0) - omct, sin_t = sqrt(fmax(R(0.0), omct * (R(2.0) - omct)));
        real sphi, cphi;
        sincos_turn(u.z, &sphi, &cphi);
        vec3 wc = vnormalize(vsub(c, s.p)), t, b;
        onb(wc, &t, &b);
        wl = vnormalize(vadd(vadd(vscale(sin_t * cphi, t), vscale(sin_t * sphi, b)), vscale(cos_t, wc)));
        pdf_l = (real)lt.lights[li].prob / (SN_TWO_PI * omc);
        target = sp;
    }
    real cosv = vdot(wl, nf);
    if (!(cosv > R(0.0)) || !(pdf_l > R(0.0))) return v3s(R(0.0));
    ++*shadow_rays;
    /* The light is seen when it is the nearest hit. (An any-hit test against the light's t, with an
     * interval pre-test per sphere, measured 5% slower on the SmallptGPU scene: see
     * docs/performance.md.) */
    Nearest h = scene_nearest(sc, spawn_origin(s, wl), wl);
    if (target == SN_NO_LIGHT ? h.kind != SN_PRIM_NONE : (h.kind != SN_PRIM_SPHERE || h.index != target))
        return v3s(R(0.0));
    vec3 le = target == SN_NO_LIGHT ? background : material_load(mats, sc.prim_mat[target]).emission;
    real pdf_b = cosv / SN_PI;
    return vscale(pdf_b * power_heuristic(pdf_l, pdf_b) / pdf_l, le);
}
#endif
