/* test_fresnel.c — the kernel's dielectric interaction (dielectric.cl, run on the device through
 * the probe kernel) against an independent double-precision reference written with angles:
 * Snell's law sin(t) = eta sin(i), and Fresnel's sine/tangent forms
 *   Rs = sin^2(i - t) / sin^2(i + t),  Rp = tan^2(i - t) / tan^2(i + t),
 * where the kernel uses the cosine forms. Checks normal and grazing incidence, the critical angle
 * +-1 ulp, R + T = 1, no NaN, for n in {1e-3, 0.5, 1, 1.0001, 1.33, 1.5, 2.4, 100}. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cl_device.h"
#include "harness.h"
#include "probe.h"

static const double iors[] = {1e-3, 0.5, 1.0, 1.0001, 1.33, 1.5, 2.4, 100.0};
#define N_IOR (sizeof iors / sizeof *iors)
#define N_ANGLES 2001
#define DR SN_PROBE_DIELECTRIC_REALS /* reals an interaction, in and out (layout.h SN_PROBE_DIEL_*) */

typedef struct {
    double f, ts_tp; /* reflectance; Rs+Ts and Rp+Tp deviations from 1, max */
    double refl[3], refr[3];
    int tir;
    double theta_i, theta_c; /* incidence angle, critical angle (or NaN) */
} Ref;

/* The reference for d (normalised here, in long double) at outward normal n. */
static Ref reference(const double d_in[3], const double n[3], double ior)
{
    Ref r;
    long double len = sqrtl((long double)d_in[0] * d_in[0] + (long double)d_in[1] * d_in[1] +
                            (long double)d_in[2] * d_in[2]);
    long double d[3], dn = 0;
    for (int k = 0; k < 3; ++k) {
        d[k] = d_in[k] / len;
        dn += d[k] * n[k];
    }
    int entering = dn < 0;
    long double n1 = entering ? 1.0L : ior, n2 = entering ? ior : 1.0L;
    long double nf[3], e[3], el = 0;
    for (int k = 0; k < 3; ++k) {
        nf[k] = entering ? n[k] : -n[k];
        e[k] = d[k] - dn * n[k];
        el += e[k] * e[k];
    }
    el = sqrtl(el);
    long double ti = atan2l(el, fabsl(dn)); /* incidence angle, accurate near 0 and 90 degrees */
    r.theta_i = (double)ti;
    r.theta_c = n1 > n2 ? (double)asinl(n2 / n1) : NAN;
    for (int k = 0; k < 3; ++k) e[k] = el > 0 ? e[k] / el : 0;
    for (int k = 0; k < 3; ++k) r.refl[k] = (double)(sinl(ti) * e[k] + cosl(ti) * nf[k]);
    r.ts_tp = 0;
    long double st = n1 / n2 * sinl(ti);
    if (n1 != n2 && st >= 1) {
        r.tir = 1;
        r.f = 1;
        for (int k = 0; k < 3; ++k) r.refr[k] = NAN;
        return r;
    }
    r.tir = 0;
    long double tt = n1 == n2 ? ti : asinl(st); /* Snell's law; exact when the indices match */
    for (int k = 0; k < 3; ++k) r.refr[k] = (double)(sinl(tt) * e[k] - cosl(tt) * nf[k]);
    if (ti == 0) {
        long double q = (n1 - n2) / (n1 + n2);
        r.f = (double)(q * q);
        r.ts_tp = (double)fabsl(q * q + 4 * n1 * n2 / ((n1 + n2) * (n1 + n2)) - 1);
        return r;
    }
    if (ti >= M_PI / 2) {
        r.f = 1;
        return r;
    }
    if (n1 == n2) {
        r.f = 0;
        return r;
    }
    long double rs = sinl(ti - tt) / sinl(ti + tt), rp = tanl(ti - tt) / tanl(ti + tt);
    /* transmission from the amplitude transmission coefficients, independently of rs and rp */
    long double tsa = 2 * sinl(tt) * cosl(ti) / sinl(ti + tt);
    long double tpa = 2 * sinl(tt) * cosl(ti) / (sinl(ti + tt) * cosl(ti - tt));
    long double geom = (n2 * cosl(tt)) / (n1 * cosl(ti));
    long double Ts = geom * tsa * tsa, Tp = geom * tpa * tpa;
    r.ts_tp = (double)fmaxl(fabsl(rs * rs + Ts - 1), fabsl(rp * rp + Tp - 1));
    r.f = (double)(0.5L * (rs * rs + rp * rp));
    return r;
}

/* How much the reference F moves when the incidence angle moves by delta radians. Called with
 * delta = 4 ulps of the angle itself: a kernel evaluates sin^2 and cos from the direction with
 * relative errors of an ulp or two, and no arithmetic in that precision can do better where F is
 * steep (the critical angle, and Brewster's angle next to it for extreme indices). */
static double f_sensitivity(const double d[3], const double n[3], double ior, double delta)
{
    double lo[3], hi[3];
    /* rotate d about the y axis (the sweep's plane is x-z) by +-delta */
    double c = cos(delta), s = sin(delta);
    lo[0] = c * d[0] - s * d[2]; lo[1] = d[1]; lo[2] = s * d[0] + c * d[2];
    hi[0] = c * d[0] + s * d[2]; hi[1] = d[1]; hi[2] = -s * d[0] + c * d[2];
    return 0.5 * fabs(reference(hi, n, ior).f - reference(lo, n, ior).f);
}

static double angle_between(const double a[3], const double b[3])
{
    double c[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    double s = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]), co = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    return atan2(s, co);
}

/* Incident directions at angle theta to -n (entering) or to +n (leaving), n = (0, 0, 1). */
static void direction(double theta, int leaving, double d[3])
{
    d[0] = sin(theta);
    d[1] = 0;
    d[2] = leaving ? cos(theta) : -cos(theta);
}

static void run_probe(SnCl *cl, int use_double, double *in, size_t n, double *out)
{
    char err[512];
    REQUIRE(!sn_probe_dielectric(cl, use_double, in, n, out, err, sizeof err), "%s", err);
}

/* Sweep of incidence angles for each ior, both sides; returns the worst figures. */
static void sweep(SnCl *cl, int use_double, double tol_f, double tol_dir)
{
    const char *prec = use_double ? "double" : "float";
    printf("\n%s kernel vs long-double reference (%d angles x entering/leaving per ior). |dF|: error beyond the\n"
           "reference's own change over +-4 ulps of the angle (near-critical band |theta - theta_c| < 1e-3\n"
           "apart); refl err: radians; refr/cond: radians over the angle's condition number eta cos_i/cos_t\n",
           prec, N_ANGLES);
    printf("%9s %12s %12s %11s %11s %11s %11s %9s %6s\n", "ior", "F(0) kernel", "F(0) exact", "max|dF|",
           "max|dF|crit", "refl err", "refr/cond", "R+T-1", "NaN");
    const double nrm[3] = {0, 0, 1};
    for (size_t m = 0; m < N_IOR; ++m) {
        double ior = iors[m];
        size_t n = 2 * N_ANGLES;
        double *in = calloc(n * DR, sizeof *in), *out = calloc(n * DR, sizeof *out);
        Ref *ref = calloc(n, sizeof *ref);
        REQUIRE(in && out && ref, "out of memory");
        for (size_t i = 0; i < n; ++i) {
            int leaving = (int)(i / N_ANGLES);
            double theta = (M_PI / 2) * (double)(i % N_ANGLES) / (N_ANGLES - 1);
            double d[3];
            direction(theta, leaving, d);
            if (i % N_ANGLES == N_ANGLES - 1) d[2] = 0; /* exactly grazing */
            /* the kernel sees the ray rounded to its precision; so does the reference */
            for (int k = 0; k < 3; ++k) {
                in[DR * i + SN_PROBE_DIEL_D + k] = use_double ? d[k] : (double)(float)d[k];
                in[DR * i + SN_PROBE_DIEL_N + k] = nrm[k];
            }
            in[DR * i + SN_PROBE_DIEL_IOR] = use_double ? ior : (double)(float)ior;
            ref[i] = reference(in + DR * i + SN_PROBE_DIEL_D, nrm, in[DR * i + SN_PROBE_DIEL_IOR]);
        }
        run_probe(cl, use_double, in, n, out);
        /* Errors are measured in excess of what the input's rounding alone causes: for F, the
         * reference's own change over +-4 ulps of the angle; for the refracted ray, the
         * angle's amplification d(theta_t)/d(theta_i) = eta cos_i / cos_t. */
        double ulp = use_double ? DBL_EPSILON : FLT_EPSILON;
        double max_df = 0, max_df_crit = 0, max_refl = 0, max_refr = 0, max_rt = 0;
        int nan = 0;
        for (size_t i = 0; i < n; ++i) {
            const double *o = out + DR * i, *a = in + DR * i;
            for (int k = 0; k < DR; ++k) nan += !isfinite(o[k]);
            double df = fabs(o[SN_PROBE_DIEL_F] - ref[i].f)
                        - f_sensitivity(a + SN_PROBE_DIEL_D, nrm, a[SN_PROBE_DIEL_IOR], 4 * ulp * ref[i].theta_i);
            int crit = isfinite(ref[i].theta_c) && fabs(ref[i].theta_i - ref[i].theta_c) < 1e-3;
            if (crit)
                max_df_crit = fmax(max_df_crit, df);
            else
                max_df = fmax(max_df, df);
            CHECK(o[SN_PROBE_DIEL_F] >= 0 && o[SN_PROBE_DIEL_F] <= 1, "ior %g: F = %g outside [0,1]", ior,
                  o[SN_PROBE_DIEL_F]);
            max_refl = fmax(max_refl, angle_between(o + SN_PROBE_DIEL_REFLECTED, ref[i].refl));
            if (!ref[i].tir && ref[i].theta_i < M_PI / 2) {
                int leaving_i = i >= N_ANGLES;
                double eta = leaving_i ? a[SN_PROBE_DIEL_IOR] : 1.0 / a[SN_PROBE_DIEL_IOR];
                double ct = cos(asin(fmin(1.0, eta * sin(ref[i].theta_i))));
                double cond = fmax(1.0, eta * cos(ref[i].theta_i) / fmax(ct, 1e-300));
                max_refr = fmax(max_refr, angle_between(o + SN_PROBE_DIEL_REFRACTED, ref[i].refr) / cond);
            }
            if (ref[i].tir)
                CHECK(o[SN_PROBE_DIEL_F] == 1.0 || crit, "ior %g theta %.9g: total internal reflection but F = %.9g",
                      ior, ref[i].theta_i, o[SN_PROBE_DIEL_F]);
            max_rt = fmax(max_rt, ref[i].ts_tp);
        }
        /* normal incidence from outside: ((n-1)/(n+1))^2 */
        double q = (ior - 1) / (ior + 1);
        double f0 = out[SN_PROBE_DIEL_F], f_grazing = out[DR * (N_ANGLES - 1) + SN_PROBE_DIEL_F];
        printf("%9g %12.7g %12.7g %11.3g %11.3g %11.3g %11.3g %9.2g %6d\n", ior, f0, q * q, max_df, max_df_crit,
               max_refl, max_refr, max_rt, nan);
        CHECK(nan == 0, "ior %g: %d non-finite outputs", ior, nan);
        CHECK(fabs(f0 - q * q) <= tol_f, "ior %g: F(0) = %.9g, expected %.9g", ior, f0, q * q);
        CHECK(max_df <= tol_f, "ior %g: max |F - F_ref| = %.3g > %.3g", ior, max_df, tol_f);
        CHECK(max_refl <= tol_dir, "ior %g: reflected direction off by %.3g rad", ior, max_refl);
        CHECK(max_refr <= tol_dir, "ior %g: refracted direction off by %.3g rad", ior, max_refr);
        CHECK(max_rt <= 1e-9, "ior %g: reference R + T deviates from 1 by %.3g", ior, max_rt);
        /* grazing incidence: F -> 1 */
        CHECK(f_grazing == 1.0, "ior %g: F at grazing incidence = %.9g, expected 1", ior, f_grazing);
        free(in);
        free(out);
        free(ref);
    }
}

/* The critical angle +-1 ulp of the incident direction: F = 1 exactly on the TIR side, no jump
 * (continuity with the reference) on the other. */
static void critical_angle(SnCl *cl)
{
    printf("\ncritical angle, float kernel, incident direction stepped by single ulps of its tangential part\n");
    printf("%9s %5s %16s %14s %14s\n", "ior", "ulps", "theta - theta_c", "F kernel", "F reference");
    const double nrm[3] = {0, 0, 1};
    for (size_t m = 0; m < N_IOR; ++m) {
        double ior = iors[m];
        if (ior == 1.0) continue;
        int leaving = ior > 1; /* TIR happens going from the denser medium */
        double n1 = leaving ? ior : 1.0, n2 = leaving ? 1.0 : ior;
        double sc = n2 / n1;
        float s0 = (float)sc;
        double in[DR * 9], out[DR * 9];
        Ref ref[9];
        for (int k = -4; k <= 4; ++k) {
            float s = s0;
            for (int j = 0; j < abs(k); ++j) s = nextafterf(s, k > 0 ? 2.0f : -2.0f);
            double c = sqrt(1.0 - (double)s * s);
            double *a = in + DR * (k + 4);
            a[SN_PROBE_DIEL_D] = s;
            a[SN_PROBE_DIEL_D + 1] = 0;
            a[SN_PROBE_DIEL_D + 2] = (double)(float)(leaving ? c : -c);
            for (int j = 0; j < 3; ++j) a[SN_PROBE_DIEL_N + j] = nrm[j];
            a[SN_PROBE_DIEL_IOR] = (double)(float)ior;
            ref[k + 4] = reference(a + SN_PROBE_DIEL_D, nrm, a[SN_PROBE_DIEL_IOR]);
        }
        run_probe(cl, 0, in, 9, out);
        for (int k = -4; k <= 4; ++k) {
            const Ref *r = &ref[k + 4];
            const double *a = in + DR * (k + 4);
            double f = out[DR * (k + 4) + SN_PROBE_DIEL_F];
            if (abs(k) <= 1)
                printf("%9g %5d %16.3g %14.9f %14.9f\n", ior, k, r->theta_i - r->theta_c, f, r->f);
            CHECK(isfinite(f) && f >= 0 && f <= 1, "ior %g, %d ulps: F = %g", ior, k, f);
            /* F rises like 1 - C sqrt(theta_c - theta) below the critical angle; one ulp of the
             * direction moves the kernel's view of the angle by about as much as the step itself */
            double sens = f_sensitivity(a + SN_PROBE_DIEL_D, nrm, a[SN_PROBE_DIEL_IOR], 4 * FLT_EPSILON * r->theta_i);
            CHECK(fabs(f - r->f) <= sens + 1e-6, "ior %g, %d ulps from critical: F = %.9g vs reference %.9g (+-%.3g)",
                  ior, k, f, r->f, sens);
        }
        /* well past the critical angle F = 1 exactly, just before it F < 1 */
        double f_before = out[SN_PROBE_DIEL_F], f_beyond = out[DR * 8 + SN_PROBE_DIEL_F];
        CHECK(f_beyond == 1.0, "ior %g: 4 ulps beyond the critical angle F = %.9g, expected exactly 1", ior, f_beyond);
        CHECK(f_before < 1.0, "ior %g: 4 ulps before the critical angle F = %.9g, expected < 1", ior, f_before);
    }
}

int main(void)
{
    SnCl *cl = th_cl();
    sweep(cl, 0, 1e-6, 1e-6);
    if (cl->has_fp64) sweep(cl, 1, 1e-14, 1e-14);
    critical_angle(cl);
    return th_exit_status();
}
