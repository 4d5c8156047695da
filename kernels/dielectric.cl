/* dielectric.cl — a smooth dielectric boundary against an outside medium of IOR 1: Snell's law for
 * the refracted direction, the exact unpolarised Fresnel reflectance F = (Rs + Rp)/2 (not Schlick),
 * reflection chosen with probability F, so a colorless dielectric conserves energy exactly.
 * Entering or leaving is decided by the sign of d.n with the geometric outward normal n. */
#ifdef SN_HAS_DIELECTRIC

/* Fresnel reflectance for relative index eta = n_incident / n_transmitted and cos_i in [0,1].
 * Writes cos_t (0 under total internal reflection, where F = 1). Written so that at the critical
 * angle F reaches 1 continuously: rs and rp both tend to 1 as cos_t -> 0. */
inline real fresnel_dielectric(real cos_i, real eta, real *cos_t)
{
    real sin2_i = fmax(R(0.0), (R(1.0) - cos_i) * (R(1.0) + cos_i));
    real sin2_t = eta * eta * sin2_i;
    if (sin2_t >= R(1.0)) {
        *cos_t = R(0.0);
        return R(1.0);
    }
    real ct = sqrt((R(1.0) - sin2_t));
    *cos_t = ct;
    real rs = (eta * cos_i - ct) / (eta * cos_i + ct);
    real rp = (cos_i - eta * ct) / (cos_i + eta * ct);
    real f = R(0.5) * (rs * rs + rp * rp);
    return f == f ? fmin(f, R(1.0)) : R(1.0); /* 0/0 only at cos_i = cos_t = 0: grazing, F = 1 */
}

/* New direction for incident unit d at outward unit normal n, choosing by u in [0,1). */
inline real3 dielectric_scatter(real3 d, real3 n, real ior, real u)
{
    real dn = dot(d, n);
    int entering = dn < R(0.0);
    real3 nf = entering ? n : -n;                  /* normal on the incident side */
    real eta = entering ? R(1.0) / ior : ior;      /* n_incident / n_transmitted */
    real cos_i = clamp(entering ? -dn : dn, R(0.0), R(1.0));
    real cos_t;
    real f = fresnel_dielectric(cos_i, eta, &cos_t);
    if (u < f) return normalize(d + (R(2.0) * cos_i) * nf);
    return normalize(eta * d + (eta * cos_i - cos_t) * nf);
}
#endif
