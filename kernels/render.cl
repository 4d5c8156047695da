/* render.cl — the entry kernel. One work-item traces a packet of SN_LANES paths; each launch adds
 * `sample_count` samples to every pixel's accumulator (with SN_PER_PIXEL_COUNTS, adaptive
 * sampling: each listed pixel its own count, from its own first sample). A work-item owns SN_LANES x
 * `pixels_per_lane` consecutive pixels (row-major), lane k the k-th of every SN_LANES, and each
 * lane traces its pixels' samples one path after another: the bounce loop runs until no lane has
 * work left, and a lane whose path ended starts its next sample at once (path regeneration), so
 * lanes stay busy while long paths finish elsewhere in the packet (more paths a lane, a smaller
 * idle tail). A pixel's samples are traced in order by one lane, and each sample's random numbers
 * depend only on (seed, pixel, sample), so the sums are those of the scalar kernel whatever the
 * lane count and pixels per lane.
 *
 * Accumulation (each pixel's sum and sum of squares, RGB) is Neumaier-compensated and strictly
 * sequential per pixel, so the bits of an image and of its variance depend only on (scene, seed,
 * spp), not on how samples were split into launches. */

#define SN_RR_DEPTH 3u /* Russian roulette starts after this many scattering events */

#ifndef SN_HAS_NEE
typedef int Lights; /* unused placeholder: the path integrator samples no lights */
#endif

/* The paths in flight, one a lane: their state between bounces. */
typedef struct {
    vec3 o, d;    /* the ray to trace next */
    vec3 L, beta; /* radiance so far, throughput */
#ifdef SN_HAS_NEE
    lreal pdf_bsdf; /* solid-angle pdf of the BSDF sample that led here (0 after a specular bounce or
                       at the camera: emission found then is not also light-sampled, MIS weight 1) */
    vec3 prev_p;
#endif
    luint depth;  /* scattering events so far */
    luint sample; /* the lane's sample within this launch */
} Path;

/* Starts each lane of m on its pixel's sample key.sample: the camera ray, nothing gathered yet. */
inline void path_start(Path *p, lmask m, __global const real *cam, luint px, luint py, RngKey key, uint width,
                       uint height)
{
    Rand4 j = sample4(key, 0u);
    vec3 origin = vload_u(cam + SN_CAM_POS);
    p->o = vsel(p->o, origin, m);
    p->d = vsel(p->d, camera_direction(cam, px, py, j.x, j.y, width, height), m);
    p->L = vsel(p->L, v3s(R(0.0)), m);
    p->beta = vsel(p->beta, v3s(R(1.0)), m);
#ifdef SN_HAS_NEE
    p->pdf_bsdf = LSEL(p->pdf_bsdf, R(0.0), m);
    p->prev_p = vsel(p->prev_p, origin, m);
#endif
    p->depth = USEL(p->depth, 0u, m);
}

/* One bounce of the lanes in `alive`: trace each one's ray, add what it finds, scatter or end.
 * Returns the lanes still alive (the others' L is final). */
inline lmask path_step(Path *p, lmask alive, Scene sc, Lights lights, RngKey key, uint max_depth, vec3 background,
                       luint *shadow_rays)
{
#ifndef SN_HAS_NEE
    (void)lights;
    (void)shadow_rays;
#endif
    vec3 o = p->o, d = p->d;
    Nearest h = scene_nearest(sc, o, d, alive);
    lmask miss = alive & I2M(h.kind == SN_PRIM_NONE);
#ifdef SN_HAS_BACKGROUND
    if (LANY(miss)) {
        lreal w = R(1.0);
#ifdef SN_HAS_NEE
        if (lights.bg_prob > R(0.0)) /* both cosine-weighted */
            w = LSEL(w, power_heuristic(p->pdf_bsdf, lights.bg_prob * p->pdf_bsdf), p->pdf_bsdf > R(0.0));
#endif
        p->L = vsel(p->L, vmad(p->L, w, vmul(p->beta, background)), miss);
    }
#endif
    alive = alive & !miss;
    if (!LANY(alive)) return alive;
    Surf s = scene_surface(sc, h, o, d);
    Mat m = material_load(sc, scene_material(sc, h));
    (void)m; /* a program with no material (the probes') reads none of it */
#ifdef SN_HAS_EMISSION
    vec3 le = m.emission;
#ifdef SN_HAS_NEE
    lmask mis = alive & (p->pdf_bsdf > R(0.0)) & (vmax(le) > R(0.0));
    if (LANY(mis)) { /* an emitter found by BSDF sampling: weighed against sampling it as a light */
        luint li = light_of_hit(lights, sc, h);
        mis = mis & I2M(li != SN_NO_LIGHT);
        if (LANY(mis)) { /* then light 0 exists: the index of lanes without a light */
            lreal pdf_l = light_pdf(lights, sc, USEL(0u, li, mis), p->prev_p, s.p, s.n);
            le = vsel(le, vscale(power_heuristic(p->pdf_bsdf, pdf_l), le), mis);
        }
    }
#endif
    p->L = vsel(p->L, vadd(p->L, vmul(p->beta, le)), alive);
#endif
#ifdef SN_HAS_EMITTER
    alive = alive & I2M(m.type != SN_MAT_EMITTER);
#endif
    alive = alive & I2M(p->depth != max_depth);
    if (!LANY(alive)) return alive;
    Rand4 u = sample4(key, p->depth + 1u);
    vec3 wi = d;
    vec3 beta = p->beta;
    lmask is;
#ifdef SN_HAS_DIFFUSE
    is = alive & I2M(m.type == SN_MAT_DIFFUSE);
    if (LANY(is)) {
        vec3 nf = vsel(vneg(s.n), s.n, vdot(d, s.n) < R(0.0)); /* two-sided: the side the ray came from */
        vec3 albedo = m.color;
#ifdef SN_HAS_NEE
        vec3 direct = nee_sample(sc, lights, s, nf, background, sample4_light(key, p->depth), is,
                                 shadow_rays);
        p->L = vsel(p->L, vadd(p->L, vmul(vmul(beta, albedo), direct)), is);
#endif
        wi = vsel(wi, diffuse_sample(nf, u.x, u.y), is);
        beta = vsel(beta, vmul(beta, albedo), is);
#ifdef SN_HAS_NEE
        p->pdf_bsdf = LSEL(p->pdf_bsdf, fmax(vdot(wi, nf), R(0.0)) * SN_INV_PI, is);
        p->prev_p = vsel(p->prev_p, s.p, is);
#endif
    }
#endif
#ifdef SN_HAS_MIRROR
    is = alive & I2M(m.type == SN_MAT_MIRROR);
    if (LANY(is)) {
        wi = vsel(wi, mirror_reflect(d, s.n), is);
        beta = vsel(beta, vmul(beta, m.color), is);
#ifdef SN_HAS_NEE
        p->pdf_bsdf = LSEL(p->pdf_bsdf, R(0.0), is);
#endif
    }
#endif
#ifdef SN_HAS_DIELECTRIC
    is = alive & I2M(m.type == SN_MAT_DIELECTRIC);
    if (LANY(is)) {
        wi = vsel(wi, dielectric_scatter(d, s.n, m.ior, u.w), is);
        beta = vsel(beta, vmul(beta, m.color), is);
#ifdef SN_HAS_NEE
        p->pdf_bsdf = LSEL(p->pdf_bsdf, R(0.0), is);
#endif
    }
#endif
    (void)is;
    /* Unbiased roulette: survive with probability max(beta) when it is below 1. */
    lreal pmax = vmax(beta);
    lmask rr = alive & I2M(p->depth + 1u >= SN_RR_DEPTH) & (pmax < R(1.0));
    alive = alive & !(rr & (u.z >= pmax));
    beta = vsel(beta, vscale(R(1.0) / pmax, beta), rr);
    p->beta = vsel(p->beta, beta, alive);
    p->o = vsel(p->o, spawn_origin(s, wi), alive);
    p->d = vsel(p->d, wi, alive);
    p->depth += LCOUNT(alive);
    return alive;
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

/* Neumaier's compensated sum of one component: (sum, comp) += x, for x >= 0 and sum >= 0 (radiance:
 * the loader admits no negative colour or emission, and non-finite samples are zeroed), so the
 * larger of the two needs no fabs. A lane that adds nothing adds x = +0, which leaves both exactly
 * as they are (sum is never -0): no masks. */
inline void compensated_add(lreal *sum, lreal *comp, lreal x)
{
    lreal s = *sum;
    lreal t = s + x;
    lmask sum_big = s >= x;
    lreal big = LSEL(x, s, sum_big), small = LSEL(s, x, sum_big);
    *comp += (big - t) + small;
    *sum = t;
}

/* A lane's pixel accumulators (layout.h SN_ACC_*): the sum of its samples and of their squares,
 * each RGB with its compensation; with per-pixel counts also its path segments. */
typedef struct {
    vec3 sum, comp, sq, sq_comp;
#ifdef SN_PER_PIXEL_COUNTS
    lreal segments;
#endif
} Acc;

/* Each lane's pixel accumulators at real `at` of accum (a line a pixel in float). */
inline Acc acc_load(__global const real *accum, luint at)
{
    Acc a;
    a.sum = vgather(accum, at + SN_ACC_SUM);
    a.comp = vgather(accum, at + SN_ACC_COMP);
    a.sq = vgather(accum, at + SN_ACC_SQ);
    a.sq_comp = vgather(accum, at + SN_ACC_SQ_COMP);
#ifdef SN_PER_PIXEL_COUNTS
    a.segments = gather_real(accum, at + SN_ACC_SEGMENTS);
#endif
    return a;
}

inline Acc acc_sel(Acc a, Acc b, lmask m)
{
    a.sum = vsel(a.sum, b.sum, m);
    a.comp = vsel(a.comp, b.comp, m);
    a.sq = vsel(a.sq, b.sq, m);
    a.sq_comp = vsel(a.sq_comp, b.sq_comp, m);
#ifdef SN_PER_PIXEL_COUNTS
    a.segments = LSEL(a.segments, b.segments, m);
#endif
    return a;
}

/* A sample's radiance L into each lane's sums (+0 leaves a lane's as they are). The second sum,
 * for the pixel's variance: independent samples, the sum of squares; Sobol' (sampler.cl), the sum
 * of the odd-indexed samples (`odd`: the lanes whose sample index is odd), the second of the two
 * independent replicates, whose mean against the even ones' tells the error (host/estimate.c). */
inline void acc_add(Acc *a, vec3 L, lmask odd)
{
    compensated_add(&a->sum.x, &a->comp.x, L.x);
    compensated_add(&a->sum.y, &a->comp.y, L.y);
    compensated_add(&a->sum.z, &a->comp.z, L.z);
#ifdef SN_SAMPLER_SOBOL
    vec3 q = vsel(v3s(R(0.0)), L, odd);
#else
    (void)odd;
    vec3 q = vmul(L, L); /* the squares, for the pixel's variance */
#endif
    compensated_add(&a->sq.x, &a->sq_comp.x, q.x);
    compensated_add(&a->sq.y, &a->sq_comp.y, q.y);
    compensated_add(&a->sq.z, &a->sq_comp.z, q.z);
}

#pragma clang attribute pop /* real.cl: the helpers end here */

__kernel void sn_render(__global real *accum, /* per pixel SN_ACC_STRIDE reals: sum, its compensation, sum
                                                 of squares, its compensation, each RGB at SN_ACC_* */
                        __global const real *geom, __global const uint *prim_mat,
                        __global const SnMaterial *mats, __global const real *cam,
                        const uint n_sphere, const uint n_plane, const uint n_cylinder,
                        const uint n_frustum, const uint width, const uint height,
                        const uint seed, const uint sample_begin, const uint sample_count,
                        const uint max_depth, const float4 background_f,
                        __global uint *stats, __global const SnLight *light_list, const uint n_lights,
                        const float bg_prob, __global const uint *prim_light, const uint pixels_per_lane,
                        const uint n_materials, __global const uint *pixel_list, const uint n_listed,
                        __global const uint *pixel_begin, __global const uint *pixel_count,
                        __global const SnBvhNode *bvh_nodes, __global const uint *bvh_refs)
{
    /* A lane's items: its pixels, or with per-pixel counts (adaptive sampling) the entries of the
     * host's list, each a pixel, its first sample index and its count this launch, in the host's
     * order (row-major: neighbours share a packet). */
#ifdef SN_PER_PIXEL_COUNTS
    uint n_items = n_listed;
    (void)sample_begin; (void)sample_count;
#else
    uint n_items = width * height;
    (void)pixel_list; (void)n_listed; (void)pixel_begin; (void)pixel_count;
#endif
    luint first = (luint)(get_global_id(0) * SN_LANES * pixels_per_lane) + LANE_ID;
    luint slot = 0u; /* which of the lane's items: first + slot * SN_LANES */
    luint item = first;
    lint valid = first < n_items; /* lanes past the last item idle along */
    if (!LANY(valid)) return;
#ifdef SN_PER_PIXEL_COUNTS
    /* item's pixel, first sample and count into the lanes of m */
#define SN_LOAD_ITEM(m)                                                                                  \
    do {                                                                                                 \
        luint i_ = USEL(0u, item, m);                                                                    \
        pix = USEL(pix, gather_uint(pixel_list, i_), m);                                                 \
        begin = USEL(begin, gather_uint(pixel_begin, i_), m);                                            \
        count = USEL(count, gather_uint(pixel_count, i_), m);                                            \
    } while (0)
    luint pix = 0u, begin = 0u, count = 0u;
    SN_LOAD_ITEM(valid); /* every listed pixel has samples: the host lists no other */
#else
    luint pix = USEL(0u, first, valid), begin = sample_begin, count = sample_count;
#endif
    luint px, py;
    pixel_xy(pix, width, &px, &py);
#ifdef SN_HAS_BVH
    BvhCount bvh_count = {0u, 0u, (luint)0u};
#define SN_BVH_COUNT &bvh_count
#else
#define SN_BVH_COUNT 0
#endif
    Scene sc = scene_make(geom, prim_mat, mats, n_materials, n_sphere, n_plane, n_cylinder, n_frustum, bvh_nodes,
                          bvh_refs, SN_BVH_COUNT);
#undef SN_BVH_COUNT
#ifdef SN_HAS_NEE
    Lights lights = {light_list, prim_light, n_lights, (real)bg_prob};
#else
    Lights lights = 0;
    (void)light_list; (void)n_lights; (void)bg_prob; (void)prim_light;
#endif
    vec3 background = v3s(R(0.0));
    background.x = (real)background_f.x; background.y = (real)background_f.y; background.z = (real)background_f.z;
    /* one pixel's accumulators share a cache line (float; two in double), read when a lane moves to
     * the pixel and written when it leaves: a launch touches one line a pixel, not four */
    luint at = SN_ACC_STRIDE * pix;
    Acc acc = acc_load(accum, at);
    luint nonfinite = 0u, segments = 0u, shadow_rays = 0u;
    uint steps = 0;
    Path p;
    p.o = p.d = p.L = p.beta = v3s(R(0.0));
#ifdef SN_HAS_NEE
    p.pdf_bsdf = R(0.0);
    p.prev_p = p.o;
#endif
    p.depth = p.sample = 0u;
    RngKey key = {pix, begin, seed};
    lmask active = I2M(valid & (count > 0u));
    path_start(&p, active, cam, px, py, key, width, height);
    while (LANY(active)) {
        ++steps;
        segments += LCOUNT(active);
#ifdef SN_PER_PIXEL_COUNTS
        acc.segments += LSEL(R(0.0), R(1.0), active);
#endif
        lmask alive = path_step(&p, active, sc, lights, key, max_depth, background, &shadow_rays);
        lmask ended = active & !alive;
        if (!LANY(ended)) continue;
        vec3 L = p.L;
        lmask bad = ended & !(isfinite(L.x) & isfinite(L.y) & isfinite(L.z));
        nonfinite += LCOUNT(bad);
        L = vsel(v3s(R(0.0)), L, ended & !bad); /* what each lane adds: +0 unless its path ended */
        acc_add(&acc, L, I2M((key.sample & 1u) != 0u));
        p.sample += LCOUNT(ended);
        lint done = M2I(ended) & (p.sample == count); /* the pixel has its samples: on to the next */
        if (LANY(done)) {
            /* each finished lane's 12 accumulators under one branch: a branch a lane and value (the
             * lanes that finish are random) mispredicted often enough to cost ~20% at 1 spp a launch */
#define SN_STORE_LANE(S)                                                                                 \
    if ((done)S) {                                                                                       \
        __global real *q_ = accum + (at)S;                                                               \
        q_[SN_ACC_SUM] = acc.sum.x S; q_[SN_ACC_SUM + 1] = acc.sum.y S; q_[SN_ACC_SUM + 2] = acc.sum.z S;    \
        q_[SN_ACC_COMP] = acc.comp.x S; q_[SN_ACC_COMP + 1] = acc.comp.y S; q_[SN_ACC_COMP + 2] = acc.comp.z S; \
        q_[SN_ACC_SQ] = acc.sq.x S; q_[SN_ACC_SQ + 1] = acc.sq.y S; q_[SN_ACC_SQ + 2] = acc.sq.z S;          \
        q_[SN_ACC_SQ_COMP] = acc.sq_comp.x S; q_[SN_ACC_SQ_COMP + 1] = acc.sq_comp.y S;                   \
        q_[SN_ACC_SQ_COMP + 2] = acc.sq_comp.z S;                                                        \
        SN_STORE_SEGMENTS(S)                                                                             \
    }
#ifdef SN_PER_PIXEL_COUNTS
#define SN_STORE_SEGMENTS(S) q_[SN_ACC_SEGMENTS] = acc.segments S;
#else
#define SN_STORE_SEGMENTS(S)
#endif
            SN_FOR_LANES(SN_STORE_LANE)
#undef SN_STORE_SEGMENTS
#undef SN_STORE_LANE
            slot += USEL(0u, 1u, done);
            item = first + slot * SN_LANES;
            lint more = done & (slot < pixels_per_lane) & (item < n_items);
            valid = (valid & !done) | more;
#ifdef SN_PER_PIXEL_COUNTS
            SN_LOAD_ITEM(more);
#else
            pix = USEL(pix, item, more);
#endif
            pixel_xy(pix, width, &px, &py);
            key.pixel = pix;
            at = SN_ACC_STRIDE * pix;
            p.sample = USEL(p.sample, 0u, done);
            acc = acc_sel(acc, acc_load(accum, at), I2M(more));
        }
        lmask next = ended & I2M(valid & (p.sample < count));
        active = (active & !ended) | next;
        key.sample = begin + p.sample;
        if (LANY(next)) path_start(&p, next, cam, px, py, key, width, height);
    }
    uint nf = lsum_u(nonfinite);
    if (nf) atomic_add(&stats[SN_STAT_NONFINITE], nf);
    stat_add64(stats + SN_STAT_SEGMENTS, lsum_u(segments));
    stat_add64(stats + SN_STAT_SHADOW_RAYS, lsum_u(shadow_rays));
    stat_add64(stats + SN_STAT_LANE_SLOTS, steps * SN_LANES);
#ifdef SN_HAS_BVH
    stat_add64(stats + SN_STAT_NODES, bvh_count.nodes);
    stat_add64(stats + SN_STAT_NODE_LANES, lsum_u(bvh_count.lanes));
    stat_add64(stats + SN_STAT_PRIM_TESTS, bvh_count.prims);
#endif
}
