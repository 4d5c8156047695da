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

/* Fields of each lane's light li (layout.h: SnLight is four 32-bit words). */
#define SN_LIGHT_WORDS 4u
inline luint light_sphere(Lights lt, luint li)
{
    return table_uint((__global const uint *)lt.lights, SN_LIGHT_WORDS, lt.n, li);
}
inline lreal light_prob(Lights lt, luint li)
{
    lreal p;
    table_float((__global const float *)lt.lights + 1, SN_LIGHT_WORDS, lt.n, li, &p, 1);
    return p;
}
/* Centre and radius of each lane's sphere sp. */
inline vec3 sphere_at(Scene sc, luint sp, lreal *radius)
{
    lreal f[SN_SPHERE_STRIDE];
    table_real(sc.geom, SN_SPHERE_STRIDE, sc.n_sphere, sp, f, SN_SPHERE_STRIDE);
    *radius = f[3];
    return v3(f[0], f[1], f[2]);
}

inline lreal power_heuristic(lreal pa, lreal pb)
{
    lreal r = pb / pa;
    return LSEL(R(0.0), R(1.0) / (R(1.0) + r * r), pa > R(0.0));
}

/* 1 - cos(theta_max) of the cone a sphere (centre c, radius r) subtends from p, or 0 when p is
 * inside it, written as s / (1 + sqrt(1 - s)) with s = sin^2(theta_max): 1 - sqrt(1 - s) would
 * cancel for small cones. */
inline lreal sphere_cone(vec3 p, vec3 c, lreal r)
{
    vec3 dc = vsub(c, p);
    lreal d2 = vdot(dc, dc), r2 = r * r;
    lreal sin2 = r2 / d2;
    return LSEL(R(0.0), sin2 / (R(1.0) + sqrt(fmax(R(1.0) - sin2, R(0.0)))), d2 > r2);
}

/* Solid-angle pdf of sampling each lane's sphere light li from p (0 when p is inside it). */
inline lreal sphere_light_pdf(Lights lt, Scene sc, luint li, vec3 p)
{
    lreal r;
    vec3 c = sphere_at(sc, light_sphere(lt, li), &r);
    lreal omc = sphere_cone(p, c, r);
    return LSEL(R(0.0), light_prob(lt, li) / (SN_TWO_PI * omc), omc > R(0.0));
}

/* Each lane's light: the one whose cdf interval holds x, that is the number of lights before the
 * last with cdf <= x (the cdf is nondecreasing). The cdf is the same for every lane, so this is a
 * loop of compares; with the sphere count built in its length is constant (lights are spheres). */
inline luint light_pick(Lights lt, lreal x)
{
    luint li = 0u;
#ifdef SN_N_SPHERE
    for (uint k = 0; k + 1 < SN_N_SPHERE; ++k)
        if (k + 1 < lt.n) li += LCOUNT(x >= (real)lt.lights[k].cdf);
#else
    for (uint k = 0; k + 1 < lt.n; ++k) li += LCOUNT(x >= (real)lt.lights[k].cdf);
#endif
    return li;
}

/* The MIS-weighted light contribution at a diffuse vertex s (normal nf on the incident side) in
 * the lanes of `want`, to be multiplied by the throughput and the albedo: Le * (cos/pi) * w / pdf;
 * 0 in other lanes. */
inline vec3 nee_sample(Scene sc, Lights lt, Surf s, vec3 nf, vec3 background, Rand4 u, lmask want,
                       luint *shadow_rays)
{
    lmask bg = u.x < lt.bg_prob;
    lmask ok = want & (bg | UMASK(lt.n != 0u));
    vec3 wl = v3s(R(0.0));
    lreal pdf_l = R(0.0);
    luint target = SN_NO_LIGHT; /* the sphere the shadow ray must reach; SN_NO_LIGHT: nothing */
    if (LANY(ok & bg)) {
        wl = diffuse_sample(nf, u.y, u.z);
        pdf_l = lt.bg_prob * fmax(vdot(wl, nf), R(0.0)) * SN_INV_PI;
    }
    lmask lit = ok & !bg;
    if (LANY(lit)) {
        luint li = ISEL(0u, light_pick(lt, u.x), M2I(lit));
        luint sp = light_sphere(lt, li);
        lreal r;
        vec3 c = sphere_at(sc, sp, &r);
        lreal omc = sphere_cone(s.p, c, r);
        lit = lit & (omc != R(0.0));
        ok = ok & (bg | lit);
        lreal omct = u.y * omc; /* 1 - cos(theta), sampled uniformly in the cone's solid angle */
        lreal cos_t = R(1.0) - omct, sin_t = sqrt(fmax(omct * (R(2.0) - omct), R(0.0)));
        lreal sphi, cphi;
        sincos_turn(u.z, &sphi, &cphi);
        vec3 wc = vnormalize(vsub(c, s.p)), t, b;
        onb(wc, &t, &b);
        wl = vsel(wl, vnormalize(vadd(vadd(vscale(sin_t * cphi, t), vscale(sin_t * sphi, b)), vscale(cos_t, wc))), lit);
        pdf_l = LSEL(pdf_l, light_prob(lt, li) / (SN_TWO_PI * omc), lit);
        target = USEL(target, sp, lit);
    }
    lreal cosv = vdot(wl, nf);
    ok = ok & (cosv > R(0.0)) & (pdf_l > R(0.0));
    if (!LANY(ok)) return v3s(R(0.0));
    *shadow_rays += LCOUNT(ok);
    /* The light is seen when it is the nearest hit. (An any-hit test against the light's t, with an
     * interval pre-test per sphere, measured 5% slower on the SmallptGPU scene with the scalar
     * kernel, and per-packet culling 0.92x with this one: see docs/performance.md.) */
    Nearest h = scene_nearest(sc, spawn_origin(s, wl), wl);
    lint to_light = target != SN_NO_LIGHT;
    lint seen = (to_light & (h.kind == SN_PRIM_SPHERE) & (h.index == target)) | (!to_light & (h.kind == SN_PRIM_NONE));
    ok = ok & I2M(seen);
    if (!LANY(ok)) return v3s(R(0.0));
    vec3 le = background;
    lit = lit & ok;
    if (LANY(lit))
        le = vsel(le, material_load(sc, table_uint(sc.prim_mat, 1u, sc.n_sphere, ISEL(0u, target, M2I(lit)))).emission, lit);
    lreal pdf_b = cosv * SN_INV_PI;
    return vsel(v3s(R(0.0)), vscale(pdf_b * power_heuristic(pdf_l, pdf_b) / pdf_l, le), ok);
}
#endif
