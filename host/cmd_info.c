/* cmd_info.c — `snell info`: what a scene contains, the kernel features it needs, the exact
 * build options, and what specialisation leaves out. */
#include <stdio.h>
#include <string.h>

#include "bvh.h"
#include "commands.h"
#include "session.h"
#include "util.h"

static void info_usage(FILE *f)
{
    fprintf(f, "usage: snell info SCENE.json [--precision float|double] [--no-specialize]\n"
               "\n"
               "Prints the scene summary (objects and materials by type), the kernel feature set derived\n"
               "from it, the exact OpenCL build options, and the features left out of the kernel.\n"
               "Render options (--width, --spp, ...) are accepted and shown as the render would use them.\n");
}

int sn_cmd_info(int argc, char **argv)
{
    for (int i = 1; i < argc; ++i)
        if (strcmp(argv[i], "-h") == 0 || strcmp(argv[i], "--help") == 0) {
            info_usage(stdout);
            return SN_EXIT_OK;
        }
    SnRenderArgs a;
    if (sn_parse_command_line(argc, argv, "info", SN_CMD_INFO, NULL, 0, NULL, NULL, &a, NULL)) return SN_EXIT_USAGE;
    SnSettings set;
    char err[1024];
    if (sn_settings_load(&a, &set, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    const SnScene *s = &set.scene;
    const SnFeatures *f = &set.features;
    int objs[SN_SCENE_OBJ_TYPES] = {0}, mats[SN_SCENE_MAT_TYPES] = {0};
    for (int i = 0; i < s->n_objects; ++i) ++objs[s->objects[i].type];
    for (int i = 0; i < s->n_materials; ++i) ++mats[s->materials[i].type];
    printf("scene: %s\n", a.scene);
    printf("image: %dx%d, %llu spp, max_depth %d, seed %u, background [%g, %g, %g]\n", s->width, s->height,
           (unsigned long long)s->spp, s->max_depth, s->seed, s->background[0], s->background[1], s->background[2]);
    printf("objects: %d (", s->n_objects);
    for (int t = 0; t < SN_SCENE_OBJ_TYPES; ++t) printf("%s%d %s", t ? ", " : "", objs[t], sn_scene_object_names[t]);
    printf(")\nmaterials: %d (", s->n_materials);
    for (int t = 0; t < SN_SCENE_MAT_TYPES; ++t) printf("%s%d %s", t ? ", " : "", mats[t], sn_scene_material_names[t]);
    printf(")\n");
    int bounded = objs[SN_SCENE_SPHERE] + objs[SN_SCENE_CYLINDER] + objs[SN_SCENE_FRUSTUM];
    if (f->on[SN_FEAT_BVH])
        printf("intersection: a BVH over the %d spheres, cylinders and frustums (planes: a flat list of %d)\n", bounded,
               objs[SN_SCENE_PLANE]);
    else
        printf("intersection: flat, every ray tests each of the %d primitives (a BVH where spheres + %d x capped >= %d, "
               "or --accel bvh)\n", s->n_objects, SN_BVH_CAPPED_WEIGHT, SN_BVH_MIN_WEIGHT);
    printf("features:");
    for (int i = 0; i < SN_FEAT_COUNT; ++i)
        if (f->on[i]) printf(" %s", sn_feature_info[i].name);
    char options[1024];
    /* as built for a CPU device (PoCL); a GPU gets -DSN_LANES=1 unless --lanes says */
    sn_render_build_options(f, a.use_double, sn_render_lanes(f, 1, 16, a.use_double), options, sizeof options);
    printf("\nbuild options: %s%s\n", options,
           f->lanes ? ""
           : f->on[SN_FEAT_BVH] && !a.use_double ? " (on an AVX-512 CPU device; AVX2: -DSN_LANES=8; other devices: -DSN_LANES=1)"
                                                 : " (on a CPU device; other devices: -DSN_LANES=1)");
    printf("left out:");
    int none = 1;
    for (int i = 0; i < SN_FEAT_COUNT; ++i)
        if (!f->on[i]) {
            printf(" %s", sn_feature_info[i].name);
            none = 0;
        }
    printf("%s\n", none ? " nothing (all-features kernel)" : "");
    sn_settings_free(&set);
    return SN_EXIT_OK;
}
