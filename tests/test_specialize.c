/* test_specialize.c — scene-specialised kernels change nothing but speed: for every bundled scene
 * the specialised and the all-features kernels give the same image bits for the same seed and spp. */
#include <dirent.h>
#include <string.h>

#include "harness.h"

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_specialize SCENES_DIR\n");
        return 2;
    }
    DIR *d = opendir(argv[1]);
    if (!d) {
        fprintf(stderr, "cannot open %s\n", argv[1]);
        return 1;
    }
    struct dirent *e;
    int count = 0;
    while ((e = readdir(d))) {
        size_t len = strlen(e->d_name);
        if (len < 6 || strcmp(e->d_name + len - 5, ".json") != 0) continue;
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", argv[1], e->d_name);
        TestRender o = TEST_RENDER_DEFAULTS;
        o.width = 48;
        o.height = 36;
        o.spp = 4;
        SnImage spec, all;
        int ok = !th_render_file(path, &o, &spec, NULL);
        o.all_features = 1;
        ok = ok && !th_render_file(path, &o, &all, NULL);
        if (!ok) {
            CHECK(0, "%s: render failed", e->d_name);
            continue;
        }
        int same = th_images_identical(&spec, &all);
        CHECK(same, "%s: specialised and all-features kernels differ", e->d_name);
        printf("%-24s specialised == all-features: %s\n", e->d_name, same ? "identical bits" : "DIFFERENT");
        sn_image_free(&spec);
        sn_image_free(&all);
        ++count;
    }
    closedir(d);
    CHECK(count >= 2, "found only %d scenes", count);
    return th_failures ? 1 : 0;
}
