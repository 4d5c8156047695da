/* test_specialize.c — scene-specialised kernels change nothing but speed: for every bundled scene
 * the specialised and the all-features kernels give the same image bits for the same seed and spp. */
#include <string.h>

#include "harness.h"

static void check_scene(const char *path, const char *name, void *user)
{
    (void)user;
    TestRender o = TEST_RENDER_DEFAULTS;
    o.width = 48;
    o.height = 36;
    o.spp = 4;
    SnImage spec, all;
    int ok = !th_render_file(path, &o, &spec, NULL);
    o.all_features = 1;
    ok = ok && !th_render_file(path, &o, &all, NULL);
    REQUIRE(ok, "%s: render failed", name);
    int same = th_images_identical(&spec, &all);
    CHECK(same, "%s: specialised and all-features kernels differ", name);
    printf("%-24s specialised == all-features: %s\n", name, same ? "identical bits" : "DIFFERENT");
    sn_image_free(&spec);
    sn_image_free(&all);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_specialize SCENES_DIR\n");
        return 2;
    }
    int count = th_for_each_scene(argv[1], check_scene, NULL);
    CHECK(count >= 2, "found only %d scenes", count);
    return th_exit_status();
}
