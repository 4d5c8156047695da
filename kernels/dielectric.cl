/* dielectric.cl — a smooth dielectric boundary against an outside medium of IOR 1: Snell's law for
 * the refracted direction, the exact unpolarised Fresnel reflectance F = (Rs + Rp)/2 (not Schlick),
 * reflection chosen with probability F, so a colorless dielectric conserves energy exactly.
 * Entering or leaving is decided by the sign of d.n with the geometric outward normal n. */
#ifdef SN_HAS_DIELECTRIC

/* Fresnel reflectance for relative index eta = n_incident / n_transmitted, given cos_i and sin_i^2
 * of the incidence angle (each from the computation that is accurate for it: a dot product and a
 * cross product). Writes cos_t (0 under total internal reflection, where F = 1).
 * cos_t^2 = 1 - eta^2 sin_i^2 is evaluated as (1 - eta)(1 + eta) + eta^2 cos_i^2 beyond 45 degrees,
 * where that form does not cancel: near grazing incidence, and exactly for eta = 1 (F = 0). At the
 * critical angle F reaches 1 continuously (rs and rp both tend to 1 as cos_t -> 0). */
inline real fresnel_dielectric(real cos_i, real sin2_i, real eta, real *cos_t)
{
    real cos2_t = cos_i * cos_i < sin2_i ? (R(1.0) - eta) * (R(1.0) + eta) + (eta * eta) * (cos_i * cos_i)
                                         : R(1.0) - (eta * eta) * sin2_i;
    if (!(cos2_t > R(0.0))) {
        *cos_t = R(0.0);
        return R(1.0);
    }
    real ct = sqrt(cos2_t);
    *cos_t = ct;
    real rs = (eta * cos_i - ct) / (eta * cos_i + ct);
    real rp = (cos_i - eta * ct) / (cos_i + eta * ct);
    real f = R(0.5) * (rs * rs + rp * rp);
    return f == f ? fmin(f, R(1.0)) : R(1.0); /* 0/0 only at cos_i = cos_t = 0: grazing, F = 1 */
}

/* Both outcomes of meeting the boundary: reflectance and the two directions. */
typedef struct {
    real f;
    vec3 reflected, refracted; /* refracted is meaningless when f == 1 (total internal reflection) */
} DielectricEvent;

/* The tangential part of d comes from nf x (d x nf) with an accurate inner cross product, so it
 * keeps its relative precision near normal incidence, where eta times it sets the refracted ray. */
inline DielectricEvent dielectric_eval(vec3 d, vec3 n, real ior)
{
    real dn = vdot(d, n);
    int entering = dn < R(0.0);
    vec3 nf = entering ? n : vneg(n);         /* normal on the incident side */
    real eta = entering ? R(1.0) / ior : ior; /* n_incident / n_transmitted */
    real cos_i = fmin(fabs(dn), R(1.0));
    vec3 c = vcross_accurate(d, nf);
    real sin2_i = fmin(vdot(c, c), R(1.0));
    vec3 dt = vcross(nf, c); /* d - (d.nf) nf */
    real cos_t;
    DielectricEvent e;
    e.f = fresnel_dielectric(cos_i, sin2_i, eta, &cos_t);
    e.reflected = vnormalize(vmad(dt, cos_i, nf));
    e.refracted = vnormalize(vsub(vscale(eta, dt), vscale(cos_t, nf)));
    return e;
}

/* Reflect with probability F, else refract (u uniform in [0,1)). */
inline vec3 dielectric_scatter(vec3 d, vec3 n, real ior, real u)
{
    DielectricEvent e = dielectric_eval(d, n, ior);
    return u < e.f ? e.reflected : e.refracted;
}
#endif
