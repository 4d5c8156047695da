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

inline real3 trace_path(Scene sc, __global const SnMaterial *mats, Lights lights, real3 o, real3 d, RngKey key,
                        uint max_depth, real3 background)
{
    real3 L = (real3)(R(0.0));
    real3 beta = (real3)(R(1.0));
#ifdef SN_HAS_NEE
    /* Solid-angle pdf of the BSDF sample that led here (0 after a specular bounce or at the
     * camera: emission found then is not also light-sampled, so its MIS weight is 1). */
    real pdf_bsdf = R(0.0);
    real3 prev_p = o;
#else
    (void)lights;
#endif
    for (uint depth = 0;;) {
        Nearest h = scene_nearest(sc, o, d);
        if (h.kind == SN_PRIM_NONE) {
#ifdef SN_HAS_BACKGROUND
            real w = R(1.0);
#ifdef SN_HAS_NEE
            if (pdf_bsdf > R(0.0) && lights.bg_prob > R(0.0))
                w = power_heuristic(pdf_bsdf, lights.bg_prob * pdf_bsdf); /* both cosine-weighted */
#endif
            L += (beta * background) * w;
#endif
            break;
        }
        Surface s = scene_surface(sc, h, o, d);
        SnMaterial m = mats[scene_material(sc, h)];
#ifdef SN_HAS_EMISSION
        real3 le = material_emission(m);
#ifdef SN_HAS_NEE
        if (pdf_bsdf > R(0.0) && h.kind == SN_PRIM_SPHERE && lights.sphere_light[h.index] != SN_NO_LIGHT) {
            real pdf_l = sphere_light_pdf(lights, sc.geom, lights.sphere_light[h.index], prev_p);
            le *= power_heuristic(pdf_bsdf, pdf_l);
        }
#endif
        L += beta * le;
#endif
#ifdef SN_HAS_EMITTER
        if (m.type == SN_MAT_EMITTER) break;
#endif
        if (depth == max_depth) break;
        real4 u = rng4(key, depth + 1u);
        real3 wi = d;
#ifdef SN_HAS_DIFFUSE
        if (m.type == SN_MAT_DIFFUSE) {
            real3 nf = dot(d, s.n) < R(0.0) ? s.n : -s.n; /* two-sided: the side the ray came from */
            real3 albedo = convert_real3(m.color.xyz);
#ifdef SN_HAS_NEE
            L += (beta * albedo) * nee_sample(sc, mats, lights, s, nf, background, rng4(key, SN_NEE_DIM + depth));
#endif
            wi = diffuse_sample(nf, u.x, u.y);
            beta *= albedo;
#ifdef SN_HAS_NEE
            pdf_bsdf = fmax(dot(wi, nf), R(0.0)) / SN_PI;
            prev_p = s.p;
#endif
        }
#endif
#ifdef SN_HAS_MIRROR
        if (m.type == SN_MAT_MIRROR) {
            wi = mirror_reflect(d, s.n);
            beta *= convert_real3(m.color.xyz);
#ifdef SN_HAS_NEE
            pdf_bsdf = R(0.0);
#endif
        }
#endif
#ifdef SN_HAS_DIELECTRIC
        if (m.type == SN_MAT_DIELECTRIC) {
            wi = dielectric_scatter(d, s.n, (real)m.ior, u.w);
            beta *= convert_real3(m.color.xyz);
#ifdef SN_HAS_NEE
            pdf_bsdf = R(0.0);
#endif
        }
#endif
        ++depth;
        if (depth >= SN_RR_DEPTH) {
            /* Unbiased roulette: survive with probability max(beta) when it is below 1. */
            real pmax = max3(beta);
            if (pmax < R(1.0)) {
                if (u.z >= pmax) break;
                beta /= pmax;
            }
        }
        o = spawn_origin(s, wi);
        d = wi;
    }
    return L;
}

/* Neumaier's compensated sum, componentwise: (sum, comp) += x. */
inline void compensated_add(real4 *sum, real4 *comp, real4 x)
{
    real4 t = *sum + x;
    real4 big = select(x, *sum, isgreaterequal(fabs(*sum), fabs(x)));
    real4 small = select(*sum, x, isgreaterequal(fabs(*sum), fabs(x)));
    *comp += (big - t) + small;
    *sum = t;
}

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
    if (gid >= width * height) return;
    uint px = gid % width, py = gid / width;
    Scene sc = {geom, prim_mat, n_sphere, n_plane, n_cylinder, n_frustum};
#ifdef SN_HAS_NEE
    Lights lights = {light_list, sphere_light, n_lights, (real)bg_prob};
#else
    Lights lights = 0;
    (void)light_list; (void)n_lights; (void)bg_prob; (void)sphere_light;
#endif
    real3 background = convert_real3(background_f.xyz);
    real3 origin = load3(cam + SN_CAM_POS);
    real4 sum = accum[gid], c = comp[gid];
    uint nonfinite = 0;
    for (uint i = 0; i < sample_count; ++i) {
        RngKey key = {gid, sample_begin + i, seed};
        real4 j = rng4(key, 0u);
        real3 d = camera_direction(cam, px, py, j.x, j.y, width, height);
        real3 L = trace_path(sc, mats, lights, origin, d, key, max_depth, background);
        if (!all(isfinite(L))) {
            ++nonfinite;
            L = (real3)(R(0.0));
        }
        compensated_add(&sum, &c, (real4)(L, R(0.0)));
    }
    accum[gid] = sum;
    comp[gid] = c;
    if (nonfinite) atomic_add(&stats[SN_STAT_NONFINITE], nonfinite);
}
