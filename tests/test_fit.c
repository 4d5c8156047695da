/* test_fit.c — the log-log least squares and the logarithmic checkpoint schedules behind
 * `snell converge` (host/fit.c), on inputs with known answers. No OpenCL. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#include "check.h"
#include "fit.h"


static void test_fit(void)
{
    /* an exact power law: y = 3 x^-1/2 -> slope -0.5, intercept log10 3, r^2 1 */
    double x[8], y[8];
    for (int i = 0; i < 8; ++i) {
        x[i] = pow(2.0, i);
        y[i] = 3.0 / sqrt(x[i]);
    }
    SnLogFit f;
    CHECK(sn_fit_loglog(x, y, 8, &f) == 0, "exact fit failed");
    CHECK(fabs(f.slope + 0.5) < 1e-12 && fabs(f.intercept - log10(3.0)) < 1e-12 && fabs(f.r2 - 1) < 1e-12 && f.n == 8,
          "exact: slope %.15g intercept %.15g r2 %.15g n %d", f.slope, f.intercept, f.r2, f.n);

    /* hand-computed: log10 x = 0, 1, 2; log10 y = 0, -1, -1 -> slope -0.5, intercept -1/6,
     * residuals 1/6, -1/3, 1/6: SS_res = 1/6, SS_tot = 2/3, r^2 = 0.75 */
    double x3[3] = {1, 10, 100}, y3[3] = {1, 0.1, 0.1};
    CHECK(sn_fit_loglog(x3, y3, 3, &f) == 0, "3-point fit failed");
    CHECK(fabs(f.slope + 0.5) < 1e-12 && fabs(f.intercept + 1.0 / 6) < 1e-12 && fabs(f.r2 - 0.75) < 1e-12,
          "3-point: slope %.15g intercept %.15g r2 %.15g", f.slope, f.intercept, f.r2);

    /* points that cannot be on a log-log plot are skipped */
    double xs[6] = {1, 0, 10, -1, 100, NAN}, ys[6] = {1, 5, 0.1, 5, 0.1, 1};
    CHECK(sn_fit_loglog(xs, ys, 6, &f) == 0 && f.n == 3 && fabs(f.slope + 0.5) < 1e-12, "skips: n %d slope %g",
          f.n, f.slope);
    double ys2[3] = {1, 0, INFINITY};
    CHECK(sn_fit_loglog(x3, ys2, 3, &f) == -1 && f.n == 1, "one usable point: n %d", f.n);
    double same[3] = {5, 5, 5};
    CHECK(sn_fit_loglog(same, y3, 3, &f) == -1, "all x equal must fail");
    double flat[3] = {2, 2, 2};
    CHECK(sn_fit_loglog(x3, flat, 3, &f) == 0 && f.slope == 0 && f.r2 == 1, "flat: slope %g r2 %g", f.slope, f.r2);
}

static void test_steps(void)
{
    uint64_t s[64];
    size_t n = sn_log_steps_u64(1, 100, 6, s, 64);
    /* 10^(k/6) rounded: 1, (1.47 -> 1, dropped), 2.15, 3.16, 4.64, 6.81, 10, 14.7, 21.5, 31.6, 46.4, 68.1, 100 */
    const uint64_t want[] = {1, 2, 3, 5, 7, 10, 15, 22, 32, 46, 68, 100};
    CHECK(n == sizeof want / sizeof *want, "1..100 per 6: %zu steps", n);
    for (size_t i = 0; i < n && i < sizeof want / sizeof *want; ++i)
        CHECK(s[i] == want[i], "step %zu: %llu, want %llu", i, (unsigned long long)s[i], (unsigned long long)want[i]);
    n = sn_log_steps_u64(1, 256, 6, s, 64);
    CHECK(n > 2 && s[n - 1] == 256 && s[n - 2] == 215, "1..256 ends 215, 256: %zu steps, last %llu", n,
          (unsigned long long)s[n - 1]);
    for (size_t i = 1; i < n; ++i) CHECK(s[i] > s[i - 1], "not increasing at %zu", i);
    CHECK(sn_log_steps_u64(5, 5, 6, s, 64) == 1 && s[0] == 5, "single step");
    n = sn_log_steps_u64(1, 1000000, 8, s, 10);
    CHECK(n == 10 && s[9] == 1000000 && s[8] < s[9], "capped: %zu steps, last %llu", n, (unsigned long long)s[n - 1]);
    CHECK(sn_log_steps_u64(0, 10, 6, s, 64) == 0 && sn_log_steps_u64(10, 5, 6, s, 64) == 0
              && sn_log_steps_u64(1, 10, 0, s, 64) == 0,
          "bad arguments accepted");

    double t[64];
    n = sn_log_steps(0.01, 1.0, 4, t, 64);
    CHECK(n == 9, "0.01..1 per 4: %zu steps", n);
    for (size_t i = 0; i < n; ++i)
        CHECK(fabs(t[i] - 0.01 * pow(10, i / 4.0)) < 1e-12, "time step %zu: %g", i, t[i]);
    n = sn_log_steps(0.003, 2.0, 6, t, 64);
    CHECK(n > 2 && t[n - 1] == 2.0 && t[n - 2] < 2.0 && t[0] == 0.003, "0.003..2: %zu, last %g", n, t[n - 1]);
    CHECK(sn_log_steps(0, 1, 6, t, 64) == 0 && sn_log_steps(1, 0.5, 6, t, 64) == 0, "bad time arguments accepted");
}

int main(void)
{
    test_fit();
    test_steps();
    return th_exit_status();
}
