/* probe.cl — a test entry point (built only with -DSN_PROBE) that runs the renderer's own
 * intersection and ray-spawning code on arrays of rays, so tests can compare it with an
 * independent double-precision reference. Per ray in: origin, direction, a second direction w;
 * out (SN_PROBE_OUT reals): t (-1: miss), normal, hit point, error bound, then the nearest hit t
 * of a ray spawned from the hit point (with the renderer's offset) along w flipped to the outside
 * of the normal (-1: none), that hit's kind, and the first hit's kind and index.
 * sn_probe_dielectric evaluates single dielectric interactions (Fresnel and Snell). */
#ifdef SN_PROBE
#define SN_PROBE_IN 9
#define SN_PROBE_OUT 12

__kernel void sn_probe(__global const real *rays, __global const real *geom, __global const uint *prim_mat,
                       const uint n_sphere, const uint n_plane, const uint n_cylinder, const uint n_frustum,
                       const uint n, __global real *out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    Scene sc = scene_make(geom, prim_mat, n_sphere, n_plane, n_cylinder, n_frustum);
    __global const real *r = rays + (size_t)i * SN_PROBE_IN;
    __global real *o = out + (size_t)i * SN_PROBE_OUT;
    vec3 org = vload(r), d = vload(r + 3), w = vload(r + 6);
    Nearest h = scene_nearest(sc, org, d);
    for (int k = 0; k < SN_PROBE_OUT; ++k) o[k] = R(-1.0);
    o[10] = (real)h.kind;
    if (h.kind == SN_PRIM_NONE) return;
    Surf s = scene_surface(sc, h, org, d);
    o[0] = h.t;
    o[1] = s.n.x; o[2] = s.n.y; o[3] = s.n.z;
    o[4] = s.p.x; o[5] = s.p.y; o[6] = s.p.z;
    o[7] = s.err;
    o[11] = (real)h.index;
    vec3 wo = vdot(w, s.n) >= R(0.0) ? w : vneg(w);
    vec3 start = spawn_origin(s, wo);
    Nearest h2 = scene_nearest(sc, start, wo);
    if (h2.kind != SN_PRIM_NONE) {
        o[8] = h2.t;
        o[9] = (real)h2.kind;
    }
}

#ifdef SN_HAS_DIELECTRIC
/* One dielectric interaction per input (d.xyz, n.xyz, ior): out F, reflected.xyz, refracted.xyz. */
__kernel void sn_probe_dielectric(__global const real *in, const uint n, __global real *out)
{
    uint i = get_global_id(0);
    if (i >= n) return;
    __global const real *a = in + (size_t)i * 7;
    DielectricEvent e = dielectric_eval(vload(a), vload(a + 3), a[6]);
    __global real *o = out + (size_t)i * 7;
    o[0] = e.f;
    o[1] = e.reflected.x; o[2] = e.reflected.y; o[3] = e.reflected.z;
    o[4] = e.refracted.x; o[5] = e.refracted.y; o[6] = e.refracted.z;
}
#endif
#endif
