/* render.cl — the entry kernel: one work-item per pixel, each launch adds `sample_count` samples
 * per pixel to the accumulation buffer. The bounce loop is iterative (PoCL cannot run recursive
 * kernels, and a loop keeps SIMD lanes together) with an explicit throughput `beta`.
 *
 * Accumulation is Neumaier-compensated and strictly sequential per pixel, so the bits of an image
 * depend only on (scene, seed, spp), not on how samples were split into launches. */

#define SN_RR_DEPTH 3u /* Russian roulette starts after this many scattering events */

#define SN_NEE_DIM 0x10000u /* random-number dimensions of light samples: SN_NEE_DIM + depth */

#ifndef SN_HAS_NEE
typedef int Lights; /* unused placeholder: the path integrator samples no lights */
#endif

/* A path in flight: one work-item's state between bounces. */
typedef struct {
    vec3 o, d;    /* the ray to trace next */
    vec3 L, beta; /* radiance so far, throughput */
#ifdef SN_HAS_NEE
    real pdf_bsdf; /* solid-angle pdf of the BSDF sample that led here (0 after a specular bounce or
                      at the camera: emission found then is not also light-sampled, MIS weight 1) */
    vec3 prev_p;
#endif
    int alive;
} Path;

/* One bounce at scattering depth `depth`: trace p's ray, add what it finds, scatter or end. */
inline void path_step(Path *p, uint depth, Scene sc, __global const SnMaterial *mats, Lights lights, RngKey key,
                      uint max_depth, vec3 background, uint *shadow_rays)
{
#ifndef SN_HAS_NEE
    (void)lights;
    (void)shadow_rays;
#endif
    vec3 o = p->o, d = p->d;
    Nearest h = scene_nearest(sc, o, d);
    if (h.kind == SN_PRIM_NONE) {
#ifdef SN_HAS_BACKGROUND
        real w = R(1.0);
#ifdef SN_HAS_NEE
        if (p->pdf_bsdf > R(0.0) && lights.bg_prob > R(0.0))
            w = power_heuristic(p->pdf_bsdf, lights.bg_prob * p->pdf_bsdf); /* both cosine-weighted */
#endif
        p->L = vmad(p->L, w, vmul(p->beta, background));
#endif
        p->alive = 0;
        return;
    }
    Surf s = scene_surface(sc, h, o, d);
    Mat m = material_load(mats, scene_material(sc, h));
#ifdef SN_HAS_EMISSION
    vec3 le = m.emission;
#ifdef SN_HAS_NEE
    if (p->pdf_bsdf > R(0.0) && h.kind == SN_PRIM_SPHERE && lights.sphere_light[h.index] != SN_NO_LIGHT) {
        real pdf_l = sphere_light_pdf(lights, sc.geom, lights.sphere_light[h.index], p->prev_p);
        le = vscale(power_heuristic(p->pdf_bsdf, pdf_l), le);
    }
#endif
    p->L = vadd(p->L, vmul(p->beta, le));
#endif
#ifdef SN_HAS_EMITTER
    if (m.type == SN_MAT_EMITTER) {
        p->alive = 0;
        return;
    }
#endif
    if (depth == max_depth) {
        p->alive = 0;
        return;
    }
    Rand4 u = rng4(key, depth + 1u);
    vec3 wi = d;
    vec3 beta = p->beta;
#ifdef SN_HAS_DIFFUSE
    if (m.type == SN_MAT_DIFFUSE) {
        vec3 nf = vdot(d, s.n) < R(0.0) ? s.n : vneg(s.n); /* two-sided: the side the ray came from */
        vec3 albedo = m.color;
#ifdef SN_HAS_NEE
        p->L = vadd(p->L, vmul(vmul(beta, albedo),
                               nee_sample(sc, mats, lights, s, nf, background, rng4(key, SN_NEE_DIM + depth),
                                          shadow_rays)));
#endif
        wi = diffuse_sample(nf, u.x, u.y);
        beta = vmul(beta, albedo);
#ifdef SN_HAS_NEE
        p->pdf_bsdf = fmax(vdot(wi, nf), R(0.0)) / SN_PI;
        p->prev_p = s.p;
#endif
    }
#endif
#ifdef SN_HAS_MIRROR
    if (m.type == SN_MAT_MIRROR) {
        wi = mirror_reflect(d, s.n);
        beta = vmul(beta, m.color);
#ifdef SN_HAS_NEE
        p->pdf_bsdf = R(0.0);
#endif
    }
#endif
#ifdef SN_HAS_DIELECTRIC
    if (m.type == SN_MAT_DIELECTRIC) {
        wi = dielectric_scatter(d, s.n, m.ior, u.w);
        beta = vmul(beta, m.color);
#ifdef SN_HAS_NEE
        p->pdf_bsdf = R(0.0);
#endif
    }
#endif
    if (depth + 1u >= SN_RR_DEPTH) {
        /* Unbiased roulette: survive with probability max(beta) when it is below 1. */
        real pmax = vmax(beta);
        if (pmax < R(1.0)) {
            if (u.z >= pmax) {
                p->alive = 0;
                return;
            }
            beta = v3(beta.x / pmax, beta.y / pmax, beta.z / pmax);
        }
    }
    p->beta = beta;
    p->o = spawn_origin(s, wi);
    p->d = wi;
}

/* A 64-bit counter as two uints (low, high) in the stats buffer: the low word's wrap-around is
 * seen by exactly one adder (atomic_add returns the old value), which carries into the high word.
 * One add per work-item and launch, so counting costs nothing measurable. */
inline void stat_add64(__global uint *c, uint n)
{
    if (n == 0) return;
    uint old = atomic_add(&c[0], n);
    if (old + n < old) atomic_inc(&c[1]);
}

/* Neumaier's compensated sum of one component: (sum, comp) += x. */
inline void compensated_add(real *sum, real *comp, real x)
{
    real t = *sum + x;
    int sum_big = fabs(*sum) >= fabs(x);
    real big = sum_big ? *sum : x, small = sum_big ? x : *sum;
    *comp += (big - t) + small;
    *sum = t;
}

#pragma clang attribute pop /* real.cl: the helpers end here */

__kernel void sn_render(__global real4 *accum, __global real4 *comp,
                        __global const real *geom, __global const uint *prim_mat,
                        __global const SnMaterial *mats, __global const real *cam,
                        const uint n_sphere, const uint n_plane, const uint n_cylinder,
                        const uint n_frustum, const uint width, const uint height,
                        const uint seed, const uint sample_begin, const uint sample_count,
                        const uint max_depth, const float4 background_f,
                        __global uint *stats, __global const SnLight *light_list, const uint n_lights,
                        const float bg_prob, __global const uint *sphere_light)
{
    uint gid = get_global_id(0);
    int valid = gid < width * height;
    uint pix = valid ? gid : 0u; /* items past the image's end idle along */
    uint px = pix % width, py = pix / width;
    Scene sc = scene_make(geom, prim_mat, n_sphere, n_plane, n_cylinder, n_frustum);
#ifdef SN_HAS_NEE
    Lights lights = {light_list, sphere_light, n_lights, (real)bg_prob};
#else
    Lights lights = 0;
    (void)light_list; (void)n_lights; (void)bg_prob; (void)sphere_light;
#endif
    vec3 background = v3((real)background_f.x, (real)background_f.y, (real)background_f.z);
    vec3 origin = vload(cam + SN_CAM_POS);
    __global real *acc = (__global real *)accum + 4 * (size_t)pix, *cmp = (__global real *)comp + 4 * (size_t)pix;
    real sr = acc[0], sg = acc[1], sb = acc[2], cr = cmp[0], cg = cmp[1], cb = cmp[2];
    uint nonfinite = 0, segments = 0, shadow_rays = 0;
    for (uint i = 0; i < sample_count; ++i) {
        RngKey key = {pix, sample_begin + i, seed};
        Rand4 j = rng4(key, 0u);
        Path p;
        p.o = origin;
        p.d = camera_direction(cam, px, py, j.x, j.y, width, height);
        p.L = v3s(R(0.0));
        p.beta = v3s(R(1.0));
#ifdef SN_HAS_NEE
        p.pdf_bsdf = R(0.0);
        p.prev_p = origin;
#endif
        p.alive = valid;
        for (uint depth = 0; depth <= max_depth; ++depth) {
            if (!p.alive) break;
            if (p.alive) {
                ++segments;
                path_step(&p, depth, sc, mats, lights, key, max_depth, background, &shadow_rays);
            }
        }
        vec3 L = p.L;
        if (!(isfinite(L.x) && isfinite(L.y) && isfinite(L.z))) {
            ++nonfinite;
            L = v3s(R(0.0));
        }
        compensated_add(&sr, &cr, L.x);
        compensated_add(&sg, &cg, L.y);
        compensated_add(&sb, &cb, L.z);
    }
    if (!valid) return;
    acc[0] = sr; acc[1] = sg; acc[2] = sb;
    cmp[0] = cr; cmp[1] = cg; cmp[2] = cb;
    if (nonfinite) atomic_add(&stats[SN_STAT_NONFINITE], nonfinite);
    stat_add64(stats + SN_STAT_SEGMENTS, segments);
    stat_add64(stats + SN_STAT_SHADOW_RAYS, shadow_rays);
}
