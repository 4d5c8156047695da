/* probe.cl — a test entry point (built only with -DSN_PROBE) that runs the renderer's own
 * intersection and ray-spawning code on arrays of rays, SN_LANES rays a work-item as the renderer
 * runs its paths, so tests can compare it with an independent double-precision reference. Per ray
 * in: origin, direction, a second direction w; out (SN_PROBE_OUT reals): t (-1: miss), normal, hit
 * point, error bound, then the nearest hit t of a ray spawned from the hit point (with the
 * renderer's offset) along w flipped to the outside of the normal (-1: none), that hit's kind, and
 * the first hit's kind and index.
 * sn_probe_dielectric evaluates single dielectric interactions (Fresnel and Snell). */
#ifdef SN_PROBE
#define SN_PROBE_IN 9
#define SN_PROBE_OUT 12

__kernel void sn_probe(__global const real *rays, __global const real *geom, __global const uint *prim_mat,
                       const uint n_sphere, const uint n_plane, const uint n_cylinder, const uint n_frustum,
                       const uint n, __global real *out)
{
    luint i = (luint)(get_global_id(0) * SN_LANES) + LANE_ID;
    lint valid = i < n;
    if (!LANY(valid)) return;
    i = ISEL(0u, i, valid);
    Scene sc = scene_make(geom, prim_mat, 0, 0u, n_sphere, n_plane, n_cylinder, n_frustum);
    luint r = i * SN_PROBE_IN, o = i * SN_PROBE_OUT;
    vec3 org = vgather(rays, r), d = vgather(rays, r + 3u), w = vgather(rays, r + 6u);
    Nearest h = scene_nearest(sc, org, d);
    lmask hit = I2M(h.kind != SN_PRIM_NONE);
    Surf s = scene_surface(sc, h, org, d);
    vec3 wo = vsel(vneg(w), w, vdot(w, s.n) >= R(0.0));
    Nearest h2 = scene_nearest(sc, spawn_origin(s, wo), wo);
    lmask hit2 = hit & I2M(h2.kind != SN_PRIM_NONE);
    lreal f[SN_PROBE_OUT] = {h.t, s.n.x, s.n.y, s.n.z, s.p.x, s.p.y, s.p.z, s.err, h2.t, TO_LREAL(h2.kind),
                             TO_LREAL(h.kind), TO_LREAL(h.index)};
    for (uint k = 0; k < SN_PROBE_OUT; ++k) {
        lmask set = k == 10 ? UMASK(1) : k >= 8 && k <= 9 ? hit2 : hit;
        scatter_real(out, o + k, LSEL(R(-1.0), f[k], set), valid);
    }
}

#ifdef SN_HAS_DIELECTRIC
/* One dielectric interaction per input (d.xyz, n.xyz, ior): out F, reflected.xyz, refracted.xyz. */
__kernel void sn_probe_dielectric(__global const real *in, const uint n, __global real *out)
{
    luint i = (luint)(get_global_id(0) * SN_LANES) + LANE_ID;
    lint valid = i < n;
    if (!LANY(valid)) return;
    i = ISEL(0u, i, valid) * 7u;
    DielectricEvent e = dielectric_eval(vgather(in, i), vgather(in, i + 3u), gather_real(in, i + 6u));
    lreal f[7] = {e.f, e.reflected.x, e.reflected.y, e.reflected.z, e.refracted.x, e.refracted.y, e.refracted.z};
    for (uint k = 0; k < 7; ++k) scatter_real(out, i + k, f[k], valid);
}
#endif
#endif
