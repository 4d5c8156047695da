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

/* 1 - cos(theta_max) of the cone a sphere subtends from p, or 0 when p is inside it, written as
 * s / (1 + sqrt(1 - s)) with s = sin^2(theta_max): 1 - sqrt(1 - s) would cancel for small cones. */
inline real sphere_cone(real3 p, real4 sph)
{
    real3 dc = sph.xyz - p;
    real d2 = dot(dc, dc), r2 = sph.w * sph.w;
    if (!(d2 > r2)) return R(0.0);
    real sin2 = r2 / d2;
    return sin2 / (R(1.0) + sqrt(R(1.0) - sin2));
}

/* Solid-angle pdf of sampling sphere light `li` from p (0 when p is inside it). */
inline real sphere_light_pdf(Lights lt, __global const real *spheres, uint li, real3 p)
{
    SnLight l = lt.lights[li];
    real omc = sphere_cone(p, vload4(l.sphere, spheres));
    return omc > R(0.0) ? (real)l.prob / (SN_TWO_PI * omc) : R(0.0);
}

/* The MIS-weighted light contribution at a diffuse vertex s (normal nf on the incident side), to
 * be multiplied by the throughput and the albedo: Le * (cos/pi) * w / pdf. */
inline real3 nee_sample(Scene sc, __global const SnMaterial *mats, Lights lt, Surface s, real3 nf, real3 background,
                        real4 u)
{
    real3 wl;
    real pdf_l;
    uint target = SN_NO_LIGHT;
    if (u.x >= lt.bg_prob && lt.n == 0) return (real3)(R(0.0));
    if (u.x < lt.bg_prob) {
        wl = diffuse_sample(nf, u.y, u.z);
        pdf_l = lt.bg_prob * fmax(dot(wl, nf), R(0.0)) / SN_PI;
    } else {
        uint li = 0;
        real x = u.x;
        while (li + 1 < lt.n && x >= (real)lt.lights[li].cdf) ++li;
        SnLight l = lt.lights[li];
        real4 sph = vload4(l.sphere, sc.geom);
        real omc = sphere_cone(s.p, sph);
        if (omc == R(0.0)) return (real3)(R(0.0));
        real omct = u.y * omc; /* 1 - cos(theta), sampled uniformly in the cone's solid angle */
        real cos_t = R(1.0) - omct, sin_t = sqrt(fmax(R(0.0), omct * (R(2.0) - omct)));
        real phi = SN_TWO_PI * u.z;
        real3 wc = normalize(sph.xyz - s.p), t, b;
        onb(wc, &t, &b);
        wl = normalize((sin_t * cos(phi)) * t + (sin_t * sin(phi)) * b + cos_t * wc);
        pdf_l = (real)l.prob / (SN_TWO_PI * omc);
        target = l.sphere;
    }
    real cosv = dot(wl, nf);
    if (!(cosv > R(0.0)) || !(pdf_l > R(0.0))) return (real3)(R(0.0));
    Nearest h = scene_nearest(sc, spawn_origin(s, wl), wl);
    real3 le;
    if (target == SN_NO_LIGHT) {
        if (h.kind != SN_PRIM_NONE) return (real3)(R(0.0));
        le = background;
    } else {
        if (h.kind != SN_PRIM_SPHERE || h.index != target) return (real3)(R(0.0));
        le = material_emission(mats[scene_material(sc, h)]);
    }
    real pdf_b = cosv / SN_PI;
    return le * (pdf_b * power_heuristic(pdf_l, pdf_b) / pdf_l);
}
#endif
