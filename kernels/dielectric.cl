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
inline lreal fresnel_dielectric(lreal cos_i, lreal sin2_i, lreal eta, lreal *cos_t)
{
    lreal cos2_t = LSEL(R(1.0) - (eta * eta) * sin2_i, (R(1.0) - eta) * (R(1.0) + eta) + (eta * eta) * (cos_i * cos_i),
                        cos_i * cos_i < sin2_i);
    lmask tir = !(cos2_t > R(0.0));
    lreal ct = sqrt(fmax(cos2_t, R(0.0)));
    *cos_t = LSEL(ct, R(0.0), tir);
    lreal rs = (eta * cos_i - ct) / (eta * cos_i + ct);
    lreal rp = (cos_i - eta * ct) / (cos_i + eta * ct);
    lreal f = R(0.5) * (rs * rs + rp * rp);
    /* 0/0 only at cos_i = cos_t = 0: grazing, F = 1 */
    return LSEL(R(1.0), fmin(f, R(1.0)), (f == f) & !tir);
}

/* Both outcomes of meeting the boundary: reflectance and the two directions. */
typedef struct {
    lreal f;
    vec3 reflected, refracted; /* refracted is meaningless when f == 1 (total internal reflection) */
} DielectricEvent;

/* The tangential part of d comes from nf x (d x nf) with an accurate inner cross product, so it
 * keeps its relative precision near normal incidence, where eta times it sets the refracted ray. */
inline DielectricEvent dielectric_eval(vec3 d, vec3 n, lreal ior)
{
    lreal dn = vdot(d, n);
    lmask entering = dn < R(0.0);
    vec3 nf = vsel(vneg(n), n, entering);           /* normal on the incident side */
    lreal eta = LSEL(ior, R(1.0) / ior, entering);  /* n_incident / n_transmitted */
    lreal cos_i = fmin(fabs(dn), R(1.0));
    vec3 c = vcross_accurate(d, nf);
    lreal sin2_i = fmin(vdot(c, c), R(1.0));
    vec3 dt = vcross(nf, c); /* d - (d.nf) nf */
    lreal cos_t;
    DielectricEvent e;
    e.f = fresnel_dielectric(cos_i, sin2_i, eta, &cos_t);
    e.reflected = vnormalize(vmad(dt, cos_i, nf));
    e.refracted = vnormalize(vsub(vscale(eta, dt), vscale(cos_t, nf)));
    return e;
}

/* Reflect with probability F, else refract (u uniform in [0,1)). */
inline vec3 dielectric_scatter(vec3 d, vec3 n, lreal ior, lreal u)
{
    DielectricEvent e = dielectric_eval(d, n, ior);
    return vsel(e.refracted, e.reflected, u < e.f);
}
#endif
