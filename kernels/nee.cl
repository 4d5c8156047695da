/* nee.cl — next-event estimation: at each diffuse vertex, sample one light (an emissive sphere, by
 * the solid angle of its visible cap; an emissive cylinder or frustum, uniformly by area over its
 * trunk and caps; or the uniform background, cosine-weighted), cast a shadow ray, and weight by the
 * power heuristic against BSDF sampling (Veach 1997; pbrt-v4's PathIntegrator), so that large
 * lights and the background stay as good as with BSDF sampling alone. Emission is two-sided
 * (docs/scene-format.md), so a light point counts from either side of its surface. Emissive planes
 * are found by BSDF sampling only (their MIS weight is then 1). */
#ifdef SN_HAS_NEE

typedef struct {
    __global const SnLight *lights;
    __global const uint *prim_light; /* per primitive in pack order (light_of_hit): its light, or SN_NO_LIGHT */
    uint n;
    real bg_prob;
} Lights;

/* Fields of each lane's light li (layout.h's word numbers). */
inline luint light_uint(Lights lt, luint li, uint field)
{
    return table_uint((__global const uint *)lt.lights + field, SN_LIGHT_WORDS, lt.n, li);
}
inline lreal light_prob(Lights lt, luint li)
{
    lreal p;
    table_float((__global const float *)lt.lights + SN_LIGHT_PROB, SN_LIGHT_WORDS, lt.n, li, &p, 1);
    return p;
}
/* Centre and radius of each lane's sphere sp. */
inline vec3 sphere_at(Scene sc, luint sp, lreal *radius)
{
    lreal f[SN_SPHERE_STRIDE];
    table_real(sc.geom, SN_SPHERE_STRIDE, sc.n_sphere, sp, f, SN_SPHERE_STRIDE);
    *radius = f[SN_SPHERE_RADIUS];
    return vload_l(f + SN_SPHERE_CENTER);
}

/* The same for lights, whose sphere is every lane's when the scene has one light: then one load
 * serves all lanes instead of a lookup over the spheres (bit for bit the same values). */
inline vec3 light_sphere_at(Scene sc, Lights lt, luint sp, lreal *radius)
{
    if (lt.n == 1u) {
        __global const real *g = sc.geom + SN_SPHERE_STRIDE * lt.lights[0].index;
        *radius = (lreal)g[SN_SPHERE_RADIUS];
        return vload_u(g + SN_SPHERE_CENTER);
    }
    return sphere_at(sc, sp, radius);
}

/* The emission of the primitive each lane's shadow ray reached (h: its light's); with one light,
 * that light's material read once instead of two lookups a lane. */
inline vec3 light_emission(Scene sc, Lights lt, Nearest h)
{
    if (lt.n == 1u) {
        uint prim = scene_prim_index_of(sc, lt.lights[0].kind, lt.lights[0].index);
        __global const float *m = (__global const float *)sc.mats + SN_MAT_WORDS * sc.prim_mat[prim];
        return v3((lreal)(real)m[SN_MAT_EMISSION], (lreal)(real)m[SN_MAT_EMISSION + 1], (lreal)(real)m[SN_MAT_EMISSION + 2]);
    }
    return material_load(sc, scene_material(sc, h)).emission;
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

#if defined(SN_HAS_CYLINDER) || defined(SN_HAS_FRUSTUM)
inline Capped capped_sel(Capped a, Capped b, lmask m)
{
    Capped c;
    c.m = vsel(a.m, b.m, m);
    c.w = vsel(a.w, b.w, m);
    c.half_height = LSEL(a.half_height, b.half_height, m);
    c.mid_radius = LSEL(a.mid_radius, b.mid_radius, m);
    c.slope = LSEL(a.slope, b.slope, m);
    c.r_from = LSEL(a.r_from, b.r_from, m);
    c.r_to = LSEL(a.r_to, b.r_to, m);
    c.bound = LSEL(a.bound, b.bound, m);
    return c;
}

/* Each lane's capped primitive `index` of its kind (SN_PRIM_CYLINDER or SN_PRIM_FRUSTUM); lanes of
 * `want` only need be right. */
inline Capped capped_at(Scene sc, luint kind, luint index, lmask want)
{
    Capped c = {v3s(R(0.0)), v3s(R(0.0)), R(0.0), R(0.0), R(0.0), R(0.0), R(0.0), R(0.0)};
#ifdef SN_HAS_CYLINDER
    lint cy = M2I(want) & (kind == SN_PRIM_CYLINDER);
    if (LANY(cy))
        c = capped_sel(c, cylinder_load(sc.geom + scene_base(sc, SN_PRIM_CYLINDER), sc.n_cylinder, USEL(0u, index, cy)),
                       I2M(cy));
#endif
#ifdef SN_HAS_FRUSTUM
    lint fr = M2I(want) & (kind == SN_PRIM_FRUSTUM);
    if (LANY(fr))
        c = capped_sel(c, frustum_load(sc.geom + scene_base(sc, SN_PRIM_FRUSTUM), sc.n_frustum, USEL(0u, index, fr)),
                       I2M(fr));
#endif
    return c;
}

/* A point uniform in area on each lane's capped primitive c and its outward normal: the cap at
 * 'from' when u0 < p_from, the cap at 'to' when u0 < p_from + p_to (their area shares), else the
 * trunk; (u1, u2) place it. On a disc of radius R the radius is R sqrt(u1). On the trunk the area
 * element is r(z) dz times the (constant) slant factor, so with (ra, rb, hh) = c's (r_from, r_to,
 * half_height) and the radius r = ra + (rb - ra) t linear in t = (z + hh) / 2hh, the cdf of t
 * inverts to r^2 = ra^2 + u1 (rb^2 - ra^2), and t = (r - ra) / (rb - ra) is written
 * u1 (ra + rb) / (ra + r): no 0/0 for a cylinder (ra = rb). */
inline vec3 capped_sample(Capped c, lreal p_from, lreal p_to, lreal u0, lreal u1, lreal u2, vec3 *n)
{
    lmask from = u0 < p_from, to = !from & (u0 < p_from + p_to), cap = from | to;
    lreal rt = sqrt(fmax(c.r_from * c.r_from + u1 * (c.r_to - c.r_from) * (c.r_to + c.r_from), R(0.0)));
    lreal den = c.r_from + rt;
    lreal t = LSEL(R(0.0), u1 * (c.r_from + c.r_to) / den, den > R(0.0)); /* den 0: a cone's apex */
    lreal z = LSEL(c.half_height * (R(2.0) * t - R(1.0)), LSEL(c.half_height, -c.half_height, from), cap);
    lreal rad = LSEL(rt, LSEL(c.r_to, c.r_from, from) * sqrt(u1), cap);
    lreal sphi, cphi;
    sincos_turn(u2, &sphi, &cphi);
    vec3 tu, tv;
    onb(c.w, &tu, &tv);
    vec3 radial = vadd(vscale(cphi, tu), vscale(sphi, tv));
    *n = vsel(vnormalize(vsub(radial, vscale(c.slope, c.w))), vsel(c.w, vneg(c.w), from), cap);
    return vadd(c.m, vadd(vscale(z, c.w), vscale(rad, radial)));
}

/* A light point q (on an area-sampled light) counts when the shadow ray's nearest hit is its
 * primitive no nearer than q less this share of the primitive's bounding radius (plus rounding of
 * the distance): a point on the far side of a trunk, or a trunk point behind a cap, is hidden by
 * the primitive itself, as a BSDF path would find it, while the computed hit at q itself
 * (float-rounded, from an offset origin) must pass. Only chords shorter than this (rays within
 * ~1e-7 of the primitive's projected area, at its silhouette) are judged differently. */
#define SN_LIGHT_REACH_TOL R(1e-3)
#endif

/* Each lane's light where its hit is a sampled light, else SN_NO_LIGHT (planes, and primitives
 * that emit nothing, have SN_NO_LIGHT in the map, which is over every primitive in pack order). */
inline luint light_of_hit(Lights lt, Scene sc, Nearest h)
{
    lint hit = h.kind != SN_PRIM_NONE;
    return USEL(SN_NO_LIGHT, table_uint(lt.prim_light, 1u, scene_prim_count(sc), USEL(0u, scene_prim_index(sc, h), hit)), hit);
}

/* Solid-angle pdf of sampling each lane's light li from p for a point q (normal nq) where the ray
 * from p first meets it: a sphere by its cone (0 when p is inside it), a capped light by area:
 * prob * |q - p|^2 / (area * |cos|), two-sided. */
inline lreal light_pdf(Lights lt, Scene sc, luint li, vec3 p, vec3 q, vec3 nq)
{
    luint kind = light_uint(lt, li, SN_LIGHT_KIND), index = light_uint(lt, li, SN_LIGHT_INDEX);
    lreal prob = light_prob(lt, li), pdf = R(0.0);
    lint sph = kind == SN_PRIM_SPHERE;
#ifdef SN_HAS_SPHERE
    if (LANY(sph)) {
        lreal r;
        vec3 c = light_sphere_at(sc, lt, USEL(0u, index, sph), &r);
        lreal omc = sphere_cone(p, c, r);
        pdf = LSEL(pdf, prob / (SN_TWO_PI * omc), I2M(sph) & (omc > R(0.0)));
    }
#endif
#if defined(SN_HAS_CYLINDER) || defined(SN_HAS_FRUSTUM)
    if (LANY(!sph)) {
        lreal area;
        table_float((__global const float *)lt.lights + SN_LIGHT_AREA, SN_LIGHT_WORDS, lt.n, li, &area, 1);
        vec3 dq = vsub(q, p);
        lreal d2 = vdot(dq, dq), cosl = fabs(vdot(dq, nq)) / sqrt(d2);
        pdf = LSEL(pdf, prob * d2 / (area * cosl), I2M(!sph) & (cosl > R(0.0)));
    }
#endif
    (void)sc; (void)index; (void)sph; (void)p; (void)q; (void)nq;
    return pdf;
}

/* Each lane's light: the one whose cdf interval holds x, that is the number of lights before the
 * last with cdf <= x (the cdf is nondecreasing). The cdf is the same for every lane, so this is a
 * loop of compares; with the counts of the sampleable kinds built in its length is constant. */
#if (defined(SN_N_SPHERE) || !defined(SN_HAS_SPHERE)) && (defined(SN_N_CYLINDER) || !defined(SN_HAS_CYLINDER)) \
    && (defined(SN_N_FRUSTUM) || !defined(SN_HAS_FRUSTUM))
#ifndef SN_N_SPHERE
#define SN_N_SPHERE_OR_0 0
#else
#define SN_N_SPHERE_OR_0 SN_N_SPHERE
#endif
#ifndef SN_N_CYLINDER
#define SN_N_CYLINDER_OR_0 0
#else
#define SN_N_CYLINDER_OR_0 SN_N_CYLINDER
#endif
#ifndef SN_N_FRUSTUM
#define SN_N_FRUSTUM_OR_0 0
#else
#define SN_N_FRUSTUM_OR_0 SN_N_FRUSTUM
#endif
#define SN_N_LIGHT_MAX (SN_N_SPHERE_OR_0 + SN_N_CYLINDER_OR_0 + SN_N_FRUSTUM_OR_0)
#endif
inline luint light_pick(Lights lt, lreal x)
{
    luint li = 0u;
#if !defined(SN_N_LIGHT_MAX) || SN_N_LIGHT_MAX > SN_TABLE_BLEND_MAX
    if (lt.n > SN_TABLE_BLEND_MAX) {
        /* many lights: each lane's count by binary search over the nondecreasing cdf (the same
         * count as the loop below), ceil(log2 n) steps of one gather each */
        luint lo = 0u, hi = lt.n - 1u; /* the count lies in [lo, hi] */
        __global const float *cdf = (__global const float *)lt.lights + SN_LIGHT_CDF;
        for (uint span = lt.n - 1u; span > 0u; span >>= 1) {
            luint mid = (lo + hi) >> 1;
            lint live = lo < hi;
            lint up = live & M2I(x >= gather_float(cdf, mid * SN_LIGHT_WORDS));
            lo = USEL(lo, mid + 1u, up);
            hi = USEL(hi, mid, live & !up);
        }
        return lo;
    }
#endif
#ifdef SN_N_LIGHT_MAX
    for (uint k = 0; k + 1 < SN_N_LIGHT_MAX; ++k)
        if (k + 1 < lt.n) li += LCOUNT(x >= (real)lt.lights[k].cdf);
#else
    for (uint k = 0; k + 1 < lt.n; ++k) li += LCOUNT(x >= (real)lt.lights[k].cdf);
#endif
    return li;
}

#ifdef SN_HAS_BVH
/* A shadow ray's search through the hierarchy, with the nearest hit that nee_sample judges the
 * same in every lane of `want` as scene_nearest_shadow's: each lane's light (target_kind, target)
 * is solved first, then the planes and the hierarchy look only for something that beats it (a
 * lane leaves as soon as something does, or at once where its light is missed or nearer than
 * `reach`); a background sample (target_kind SN_PRIM_NONE) for anything at all. */
inline Nearest shadow_nearest_bvh(Scene sc, vec3 o, vec3 d, luint inside, lmask want, luint target_kind, luint target,
                                  lreal reach)
{
    Nearest h = nearest_none();
    lreal t = R(-1.0);
#ifdef SN_HAS_SPHERE
    lmask sph = want & I2M(target_kind == SN_PRIM_SPHERE);
    if (LANY(sph)) {
        lreal r;
        vec3 c = sphere_at(sc, USEL(0u, target, sph), &r);
        t = LSEL(t, sphere_solve(o, d, c, r, 0), sph);
    }
#endif
#if defined(SN_HAS_CYLINDER) || defined(SN_HAS_FRUSTUM)
    lmask cap = want & I2M((target_kind == SN_PRIM_CYLINDER) | (target_kind == SN_PRIM_FRUSTUM));
    if (LANY(cap)) t = LSEL(t, capped_solve(capped_at(sc, target_kind, target, cap), o, d, 0), cap);
#endif
    lint to_light = target_kind != SN_PRIM_NONE;
    nearest_update_ordered(&h, LSEL(R(-1.0), t, I2M(to_light)), target_kind, target);
    want = want & I2M(!to_light | ((h.kind == target_kind) & (h.index == target))) & (I2M(!to_light) | (h.t >= reach));
#ifdef SN_HAS_PLANE
    if (LANY(want)) {
        plane_nearest(sc.geom + scene_base(sc, SN_PRIM_PLANE), sc.n_plane, o, d, &h, true);
        want = want & I2M((h.kind == target_kind) & (h.index == USEL(0u, target, to_light)));
    }
#endif
    bvh_search(sc.bvh, o, d, want, &h, false, true, inside, sc.count);
    (void)inside;
    return h;
}
#endif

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
    /* the primitive the shadow ray must reach (kind SN_PRIM_NONE: nothing), and for an
     * area-sampled light the least distance its hit may have */
    luint target_kind = SN_PRIM_NONE, target = 0u, inside = 0u;
    lreal reach = R(0.0);
    if (LANY(ok & bg)) {
        wl = diffuse_sample(nf, u.y, u.z);
        pdf_l = lt.bg_prob * fmax(vdot(wl, nf), R(0.0)) * SN_INV_PI;
    }
    lmask lit = ok & !bg;
    if (LANY(lit)) {
        luint li = USEL(0u, light_pick(lt, u.x), lit);
        luint kind = light_uint(lt, li, SN_LIGHT_KIND), index = light_uint(lt, li, SN_LIGHT_INDEX);
        lreal prob = light_prob(lt, li);
        lmask sph = lit & I2M(kind == SN_PRIM_SPHERE);
#ifdef SN_HAS_SPHERE
        if (LANY(sph)) {
            lreal r;
            vec3 c = light_sphere_at(sc, lt, USEL(0u, index, sph), &r);
            lreal omc = sphere_cone(s.p, c, r);
            sph = sph & (omc != R(0.0));
            lreal omct = u.y * omc; /* 1 - cos(theta), sampled uniformly in the cone's solid angle */
            lreal cos_t = R(1.0) - omct, sin_t = sqrt(fmax(omct * (R(2.0) - omct), R(0.0)));
            lreal sphi, cphi;
            sincos_turn(u.z, &sphi, &cphi);
            vec3 wc = vnormalize(vsub(c, s.p)), t, b;
            onb(wc, &t, &b);
            wl = vsel(wl, vnormalize(vadd(vadd(vscale(sin_t * cphi, t), vscale(sin_t * sphi, b)), vscale(cos_t, wc))), sph);
            pdf_l = LSEL(pdf_l, prob / (SN_TWO_PI * omc), sph);
        }
#endif
#if defined(SN_HAS_CYLINDER) || defined(SN_HAS_FRUSTUM)
        lmask cap = lit & I2M(kind != SN_PRIM_SPHERE);
        if (LANY(cap)) {
            lreal g[3]; /* area, p_from, p_to: consecutive words (layout.h) */
            table_float((__global const float *)lt.lights + SN_LIGHT_AREA, SN_LIGHT_WORDS, lt.n, li, g, 3);
            Capped c = capped_at(sc, kind, index, cap);
            vec3 nq, q = capped_sample(c, g[SN_LIGHT_P_FROM - SN_LIGHT_AREA], g[SN_LIGHT_P_TO - SN_LIGHT_AREA], u.w, u.y,
                                       u.z, &nq);
            vec3 dq = vsub(q, s.p);
            lreal d2 = vdot(dq, dq), dist = sqrt(d2);
            vec3 w = vnormalize(dq);
            lreal cosl = fabs(vdot(w, nq));
            cap = cap & (cosl > R(0.0)) & (d2 > R(0.0));
            wl = vsel(wl, w, cap);
            pdf_l = LSEL(pdf_l, prob * d2 / (g[0] * cosl), cap);
            reach = LSEL(reach, dist * (R(1.0) - R(64.0) * SN_EPS) - SN_LIGHT_REACH_TOL * c.bound, cap);
        }
        lit = sph | cap;
#else
        lit = sph;
#endif
        ok = ok & (bg | lit);
        target_kind = USEL(target_kind, kind, lit);
        target = USEL(target, index, lit);
        inside = USEL(inside, light_uint(lt, li, SN_LIGHT_INSIDE), lit);
    }
    lreal cosv = vdot(wl, nf);
    ok = ok & (cosv > R(0.0)) & (pdf_l > R(0.0));
    if (!LANY(ok)) return v3s(R(0.0));
    *shadow_rays += LCOUNT(ok);
    /* The light is seen when it is the nearest hit (an any-hit test and per-packet culling were
     * slower: docs/performance.md, "Levers measured"). An area sample must be that hit itself, not
     * a nearer point of its own primitive (SN_LIGHT_REACH_TOL). Spheres around the light leave the
     * search where the ray starts inside them (sphere.cl), since a ray cannot leave a convex
     * sphere on the way (docs/performance.md, "Levers measured"). */
    vec3 so = spawn_origin(s, wl);
    lint to_light = target_kind != SN_PRIM_NONE;
#ifdef SN_HAS_BVH
    Nearest h = shadow_nearest_bvh(sc, so, wl, inside, ok, target_kind, target, reach);
#else
    Nearest h = scene_nearest_shadow(sc, so, wl, inside, ok);
#endif
    lint seen = (to_light & (h.kind == target_kind) & (h.index == target) & M2I(h.t >= reach))
                | (!to_light & (h.kind == SN_PRIM_NONE));
    ok = ok & I2M(seen);
    if (!LANY(ok)) return v3s(R(0.0));
    vec3 le = background;
    lit = lit & ok;
    if (LANY(lit)) le = vsel(le, light_emission(sc, lt, h), lit);
    lreal pdf_b = cosv * SN_INV_PI;
    return vsel(v3s(R(0.0)), vscale(pdf_b * power_heuristic(pdf_l, pdf_b) / pdf_l, le), ok);
}
#endif
