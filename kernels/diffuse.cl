/* diffuse.cl — the Lambertian material: two-sided, cosine-weighted sampling, so the estimator's
 * weight is exactly the albedo (cos/pi over pdf cos/pi). */
#ifdef SN_HAS_DIFFUSE

/* Orthonormal basis around unit n: Duff et al., "Building an Orthonormal Basis, Revisited",
 * JCGT 6(1), 2017 (branch-free, no precision loss near n.z = -1). */
inline void onb(vec3 n, vec3 *t, vec3 *b)
{
    lreal s = copysign((lreal)R(1.0), n.z);
    lreal a = R(-1.0) / (s + n.z);
    lreal bb = n.x * n.y * a;
    *t = v3(R(1.0) + s * n.x * n.x * a, s * bb, -s * n.x);
    *b = v3(bb, s + n.y * n.y * a, -n.y);
}

/* Cosine-weighted direction about n (Malley's method). */
inline vec3 diffuse_sample(vec3 n, lreal u1, lreal u2)
{
    vec3 t, b;
    onb(n, &t, &b);
    lreal r = sqrt(u1);
    lreal sp, cp;
    sincos_turn(u2, &sp, &cp);
    lreal z = sqrt(fmax(R(1.0) - u1, R(0.0)));
    return vnormalize(vadd(vadd(vscale(r * cp, t), vscale(r * sp, b)), vscale(z, n)));
}
#endif
