/* diffuse.cl — the Lambertian material: two-sided, cosine-weighted sampling, so the estimator's
 * weight is exactly the albedo (cos/pi over pdf cos/pi). */
#ifdef SN_HAS_DIFFUSE

/* Orthonormal basis around unit n: Duff et al., "Building an Orthonormal Basis, Revisited",
 * JCGT 6(1), 2017 (branch-free, no precision loss near n.z = -1). */
inline void onb(vec3 n, vec3 *t, vec3 *b)
{
    real s = copysign(R(1.0), n.z);
    real a = R(-1.0) / (s + n.z);
    real bb = n.x * n.y * a;
    *t = v3(R(1.0) + s * n.x * n.x * a, s * bb, -s * n.x);
    *b = v3(bb, s + n.y * n.y * a, -n.y);
}

/* Cosine-weighted direction about n (Malley's method). */
inline vec3 diffuse_sample(vec3 n, real u1, real u2)
{
    vec3 t, b;
    onb(n, &t, &b);
    real r = sqrt(u1);
    real sp, cp;
    sincos_turn(u2, &sp, &cp);
    real z = sqrt(fmax(R(0.0), R(1.0) - u1));
    return vnormalize(vadd(vadd(vscale(r * cp, t), vscale(r * sp, b)), vscale(z, n)));
}
#endif
