/* test_disk_light.c — light sampling covers an emitting cap exactly: a diffuse plane point under a
 * coaxial disc of radius R at height h, emitting L, receives the irradiance E = pi L sin^2(theta)
 * with tan(theta) = R / h (the disc's solid angle, cosine-weighted, in closed form), so it is seen
 * with radiance albedo * L * R^2 / (R^2 + h^2). The disc is the lower cap of a thin emitting
 * cylinder: its trunk and upper cap, sampled too, are hidden from every point under the disc by the
 * lower cap itself, so this also proves that the shadow test rejects points of a light hidden by
 * its own primitive. A narrow camera looks at the axis point only; nee's mean must equal the
 * closed form within 4 standard errors and 0.5%, and its variance be below path tracing's. */
#include <math.h>
#include <stdio.h>

#include "harness.h"

#define R_DISC 1.0
#define H_DISC 4.0
#define L_DISC 17.0
#define ALBEDO 0.5

static const char scene[] =
    "{\"camera\": {\"position\": [0.5, 0.8, 0], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], \"fov\": 1},"
    " \"image\": {\"width\": 32, \"height\": 32}, \"render\": {\"spp\": 256, \"max_depth\": 4},"
    " \"materials\": {\"floor\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5]},"
    "                 \"lamp\": {\"type\": \"emitter\", \"emission\": [17, 17, 17]}},"
    " \"objects\": [{\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 1, 0], \"material\": \"floor\"},"
    "  {\"type\": \"cylinder\", \"from\": [0, 4, 0], \"to\": [0, 4.05, 0], \"radius\": 1, \"material\": \"lamp\"}]}";

/* Irradiance at distance rho from the axis under a disc (R, h) of radiance L: the disc's form
 * factor to a parallel point (Hottel's), E = pi L / 2 (1 - (h^2 + rho^2 - R^2) / sqrt((h^2 + rho^2 +
 * R^2)^2 - 4 rho^2 R^2)); at rho = 0 it is pi L R^2 / (R^2 + h^2). */
static double disc_irradiance(double rho)
{
    double a = H_DISC * H_DISC + rho * rho, r2 = R_DISC * R_DISC;
    return M_PI * L_DISC / 2 * (1 - (a - r2) / sqrt((a + r2) * (a + r2) - 4 * rho * rho * r2));
}

int main(void)
{
    /* the image sees the plane within 0.014 of the axis (fov 1 degree at distance 0.94, 58 degrees
     * from grazing), where the irradiance is the axis value to 1e-4 */
    double want = ALBEDO / M_PI * disc_irradiance(0), edge = ALBEDO / M_PI * disc_irradiance(0.014);
    CHECK(fabs(edge / want - 1) < 1e-4, "the region sees irradiance varying by %.2g", fabs(edge / want - 1));
    TestRender o = TEST_RENDER_DEFAULTS;
    SnImage nee, nee2, pt, pt2;
    int ok = !th_render_json(scene, &o, &nee, NULL);
    o.seed = 7;
    ok = ok && !th_render_json(scene, &o, &nee2, NULL);
    o.path_only = 1;
    ok = ok && !th_render_json(scene, &o, &pt, NULL);
    o.seed = 8;
    ok = ok && !th_render_json(scene, &o, &pt2, NULL);
    REQUIRE(ok, "render failed");
    double mn = th_image_mean(&nee), mp = th_image_mean(&pt);
    double se_n = sqrt(th_mean_variance(&nee, &nee2)), se_p = sqrt(th_mean_variance(&pt, &pt2));
    printf("disc irradiance: closed form %.6f, nee %.6f (se %.2g, %.2f se, rel %.2g), path %.6f (se %.2g, %.2f se)\n",
           want, mn, se_n, (mn - want) / se_n, mn / want - 1, mp, se_p, (mp - want) / se_p);
    CHECK(fabs(mn - want) < 4 * se_n, "nee's mean %.6f is %.2f standard errors from the closed form %.6f", mn,
          (mn - want) / se_n, want);
    CHECK(fabs(mn / want - 1) < 5e-3, "nee's mean %.6f is %.2g off the closed form %.6f", mn, mn / want - 1, want);
    CHECK(fabs(mp - want) < 4 * se_p, "path tracing's mean %.6f is %.2f standard errors from the closed form %.6f",
          mp, (mp - want) / se_p, want);
    CHECK(se_n < 0.5 * se_p, "nee's standard error %.2g is not below half path tracing's %.2g: the cap is not sampled",
          se_n, se_p);
    sn_image_free(&nee);
    sn_image_free(&nee2);
    sn_image_free(&pt);
    sn_image_free(&pt2);
    return th_exit_status();
}
