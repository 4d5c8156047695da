/* test_fp64.c — a device without double precision, asked for --precision double.
 *
 * PoCL's CPU device has cl_khr_fp64, so the case cannot be met for real on the CI machine; the
 * check lives in sn_renderer_init (host/render.c), which reads the device's capability from
 * SnCl.has_fp64 (sn_cl_open fills it from CL_DEVICE_DOUBLE_FP_CONFIG). Here the real device is
 * opened and its has_fp64 cleared: a double render must then fail before any build or buffer with
 * a one-line message that says why and what to do (the commands print it and exit 3, "OpenCL or
 * system failure"), and a float render must still work. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "cl_device.h"
#include "feature_set.h"
#include "render.h"
#include "scene.h"


int main(void)
{
    static const char scene[] =
        "{\"camera\": {\"position\": [0, 0, 4], \"look_at\": [0, 0, 0], \"fov\": 40},"
        " \"image\": {\"width\": 8, \"height\": 6}, \"render\": {\"spp\": 1},"
        " \"materials\": {\"m\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5]}},"
        " \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, \"material\": \"m\"}]}";
    char err[1024];
    SnScene s;
    REQUIRE(!sn_scene_load_buffer("fp64.json", scene, strlen(scene), &s, err, sizeof err), "%s", err);
    SnCl cl;
    REQUIRE(!sn_cl_open(0, &cl, err, sizeof err), "%s", err);
    printf("device %s: fp64 %s; testing as if it had none\n", cl.name, cl.has_fp64 ? "yes" : "no");
    cl.has_fp64 = 0;
    SnFeatures f;
    sn_features_of_scene(&s, &f);

    SnRenderer r;
    err[0] = 0;
    int rc = sn_renderer_init(&r, &cl, &s, &f, 1, NULL, err, sizeof err);
    CHECK(rc == -1, "a double render on a device without fp64 was accepted");
    CHECK(strstr(err, "has no double precision (cl_khr_fp64)") && strstr(err, "use --precision float"),
          "message: '%s'", err);
    CHECK(strchr(err, '\n') == NULL && strlen(err) < sizeof err - 1, "not one line: '%s'", err);
    CHECK(r.program == NULL && r.kernel == NULL && r.accum == NULL, "it built or allocated before failing");
    printf("double: %s\n", err);
    sn_renderer_free(&r);

    rc = sn_renderer_init(&r, &cl, &s, &f, 0, NULL, err, sizeof err);
    CHECK(rc == 0, "a float render failed without fp64: %s", err);
    if (rc == 0) {
        CHECK(sn_renderer_pass(&r, 1, err, sizeof err) == 0, "float pass: %s", err);
        sn_renderer_free(&r);
    }
    sn_cl_close(&cl);
    sn_scene_free(&s);
    return th_exit_status();
}
