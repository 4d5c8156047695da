/* probe.cl — a test entry point (built only with -DSN_PROBE) that runs the renderer's own
 * intersection and ray-spawning code on arrays of rays, SN_LANES rays a work-item as the renderer
 * runs its paths, so tests can compare it with an independent double-precision reference. Per ray
 * (layout.h SN_PROBE_*): in an origin, a direction and a second direction w; out the nearest hit
 * (t, normal, point, error bound, kind, index) and the nearest hit of a ray spawned from the hit
 * point (with the renderer's offset) along w flipped to the outside of the normal.
 * sn_probe_dielectric evaluates single dielectric interactions (Fresnel and Snell). Parameters in
 * the order of layout.h's SN_PROBE_ARG_* and SN_PROBE_DIEL_ARG_*. */
#ifdef SN_PROBE

__kernel void sn_probe(__global const real *rays, __global const real *geom, __global const uint *prim_mat,
                       const uint n_sphere, const uint n_plane, const uint n_cylinder, const uint n_frustum,
                       __global const SnBvhNode *bvh_nodes, __global const uint *bvh_refs, const uint n,
                       __global real *out)
{
    luint i = (luint)(get_global_id(0) * SN_LANES) + LANE_ID;
    lint valid = i < n;
    if (!LANY(valid)) return;
    i = USEL(0u, i, valid);
#ifdef SN_HAS_BVH
    BvhCount count = {0u, 0u, (luint)0u};
    Scene sc = scene_make(geom, prim_mat, 0, 0u, n_sphere, n_plane, n_cylinder, n_frustum, bvh_nodes, bvh_refs, &count);
#else
    Scene sc = scene_make(geom, prim_mat, 0, 0u, n_sphere, n_plane, n_cylinder, n_frustum, bvh_nodes, bvh_refs, 0);
#endif
    luint r = i * SN_PROBE_IN, o = i * SN_PROBE_OUT;
    vec3 org = vgather(rays, r + SN_PROBE_IN_ORIGIN), d = vgather(rays, r + SN_PROBE_IN_DIR);
    vec3 w = vgather(rays, r + SN_PROBE_IN_W);
    Nearest h = scene_nearest(sc, org, d, I2M(valid));
    lmask hit = I2M(h.kind != SN_PRIM_NONE);
    Surf s = scene_surface(sc, h, org, d);
    vec3 wo = vsel(vneg(w), w, vdot(w, s.n) >= R(0.0));
    Nearest h2 = scene_nearest(sc, spawn_origin(s, wo), wo, I2M(valid) & hit);
    lmask hit2 = hit & I2M(h2.kind != SN_PRIM_NONE);
    lreal f[SN_PROBE_OUT];
    f[SN_PROBE_T] = h.t;
    vstore_l(s.n, f + SN_PROBE_NORMAL);
    vstore_l(s.p, f + SN_PROBE_POINT);
    f[SN_PROBE_ERR] = s.err;
    f[SN_PROBE_T2] = h2.t;
    f[SN_PROBE_KIND2] = TO_LREAL(h2.kind);
    f[SN_PROBE_KIND] = TO_LREAL(h.kind);
    f[SN_PROBE_INDEX] = TO_LREAL(h.index);
    for (uint k = 0; k < SN_PROBE_OUT; ++k) {
        lmask set = k == SN_PROBE_KIND ? UMASK(1) : k == SN_PROBE_T2 || k == SN_PROBE_KIND2 ? hit2 : hit;
        scatter_real(out, o + k, LSEL(R(-1.0), f[k], set), valid);
    }
}

/* Each pixel index's column and row in an image `width` wide (camera.cl's pixel_xy): out x, y. */
__kernel void sn_probe_pixel(__global const uint *pix, const uint width, const uint n, __global real *out)
{
    luint i = (luint)(get_global_id(0) * SN_LANES) + LANE_ID;
    lint valid = i < n;
    if (!LANY(valid)) return;
    i = USEL(0u, i, valid);
    luint px, py;
    pixel_xy(gather_uint(pix, i), width, &px, &py);
    scatter_real(out, 2u * i, TO_LREAL(px), valid);
    scatter_real(out, 2u * i + 1u, TO_LREAL(py), valid);
}

/* sampler.cl's sample4 (the sampler the program is built with) for dimension set dim of pixels
 * pixel, pixel + 1, ..., samples begin .. begin + per_pixel - 1 each, n in all: out 4 a sample,
 * times 2^24. */
__kernel void sn_probe_sampler(const uint pixel, const uint seed, const uint dim, const uint begin,
                               const uint per_pixel, const uint n, __global real *out)
{
    luint i = (luint)(get_global_id(0) * SN_LANES) + LANE_ID;
    lint valid = i < n;
    if (!LANY(valid)) return;
    i = USEL(0u, i, valid);
    RngKey key = {(luint)pixel + i / per_pixel, (luint)begin + i % per_pixel, seed};
    Rand4 u = sample4(key, (luint)dim);
    scatter_real(out, 4u * i, u.x * R(0x1.0p24), valid);
    scatter_real(out, 4u * i + 1u, u.y * R(0x1.0p24), valid);
    scatter_real(out, 4u * i + 2u, u.z * R(0x1.0p24), valid);
    scatter_real(out, 4u * i + 3u, u.w * R(0x1.0p24), valid);
}

#ifdef SN_HAS_DIELECTRIC
/* One dielectric interaction per input (d.xyz, n.xyz, ior): out F, reflected.xyz, refracted.xyz. */
__kernel void sn_probe_dielectric(__global const real *in, const uint n, __global real *out)
{
    luint i = (luint)(get_global_id(0) * SN_LANES) + LANE_ID;
    lint valid = i < n;
    if (!LANY(valid)) return;
    i = USEL(0u, i, valid) * SN_PROBE_DIELECTRIC_REALS;
    DielectricEvent e = dielectric_eval(vgather(in, i + SN_PROBE_DIEL_D), vgather(in, i + SN_PROBE_DIEL_N),
                                        gather_real(in, i + SN_PROBE_DIEL_IOR));
    lreal f[SN_PROBE_DIELECTRIC_REALS];
    f[SN_PROBE_DIEL_F] = e.f;
    vstore_l(e.reflected, f + SN_PROBE_DIEL_REFLECTED);
    vstore_l(e.refracted, f + SN_PROBE_DIEL_REFRACTED);
    for (uint k = 0; k < SN_PROBE_DIELECTRIC_REALS; ++k) scatter_real(out, i + k, f[k], valid);
}
#endif
#endif
