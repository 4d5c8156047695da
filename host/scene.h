/* scene.h — a validated scene (scene-format-v1, docs/scene-format.md), in double precision.
 * Everything here has passed validation: finite, in range, with resolved material indices. */
#ifndef SNELL_SCENE_H
#define SNELL_SCENE_H

#include <stddef.h>
#include <stdint.h>

enum { SN_SCENE_DIFFUSE, SN_SCENE_MIRROR, SN_SCENE_DIELECTRIC, SN_SCENE_EMITTER, SN_SCENE_MAT_TYPES };
enum { SN_SCENE_SPHERE, SN_SCENE_PLANE, SN_SCENE_CYLINDER, SN_SCENE_FRUSTUM, SN_SCENE_OBJ_TYPES };

/* Implementation limits, beyond the contract's own rules (docs/scene-format.md: "Limits"). */
#define SN_MAX_IMAGE_SIDE 16384
/* Sample indices are 32-bit: the last is 2^32 - 1, and no pixel has more samples. */
#define SN_LAST_SAMPLE_INDEX 0xffffffffull
#define SN_MAX_SPP ((double)SN_LAST_SAMPLE_INDEX)
#define SN_MAX_DEPTH 65536
/* Objects: 2^24 (issue 25's scale). Through a JSON file the file and parser bounds below are met
 * first, at about 2 million objects (SN_MAX_JSON_MOBJECTS): jansson holds the whole tree. */
#define SN_MAX_OBJECTS (1 << 24)
#define SN_MAX_MATERIALS 65536
#define SN_MAX_MAGNITUDE 1e15    /* |coordinate|, color, emission: squares stay finite in float */
/* A scene file: 2 million objects one a line as tools/gen_scene writes them (spheres ~98 bytes,
 * frustums ~126) fit; a 10^6-object file is 89-126 MB. */
#define SN_MAX_SCENE_BYTES ((size_t)256 << 20)
/* The JSON parser's memory while a scene loads: jansson takes ~1250 bytes an object for a sphere,
 * ~1570 for a cylinder or frustum (measured at 10^6), so 2 million objects of any type fit. */
#define SN_MAX_PARSE_BYTES ((size_t)3 << 30)
#define SN_MAX_JSON_MOBJECTS 2 /* millions of objects a JSON scene may have within those bounds */

typedef struct {
    char *name;
    int type; /* SN_SCENE_DIFFUSE ... */
    double color[3];
    double emission[3];
    double ior;
} SnSceneMaterial;

typedef struct {
    int type;       /* SN_SCENE_SPHERE ... */
    double a[3];    /* sphere center, plane point, cylinder/frustum 'from' */
    double b[3];    /* plane normal (as given), cylinder/frustum 'to' */
    double r0, r1;  /* sphere radius; cylinder radius (r0 = r1); frustum radius_from, radius_to */
    int material;   /* index into materials */
} SnSceneObject;

/* render.sampler, and --sampler: where a sample's random numbers come from (kernels/sampler.cl). */
enum { SN_SAMPLER_INDEPENDENT, SN_SAMPLER_SOBOL };
extern const char *const sn_sampler_names[2]; /* "independent", "sobol" */

typedef struct {
    double position[3], look_at[3], up[3], fov;
    int width, height;
    uint64_t spp;
    int max_depth;
    uint32_t seed;
    int sampler; /* render.sampler: SN_SAMPLER_* (snell's, beyond the contract) */
    double background[3];
    SnSceneMaterial *materials;
    int n_materials;
    SnSceneObject *objects;
    int n_objects;
    uint64_t hash; /* of the camera, background, objects and their materials as loaded (not the image
                      and render blocks, which the command line overrides): the scene in image headers */
} SnScene;

/* Loads and validates PATH. On failure returns -1 with a one-line message in err (valid UTF-8, no
 * control characters): "PATH:LINE:COL: ..." for JSON syntax, "PATH: json.path: ..." for meaning,
 * "PATH: ..." for the file itself. Memory is bounded whatever the input: the file by
 * SN_MAX_SCENE_BYTES, the parser by SN_MAX_PARSE_BYTES. Not thread-safe: jansson's allocator is
 * swapped for a budgeted one during the call. */
int sn_scene_load(const char *path, SnScene *scene, char *err, size_t errlen);
/* The same from text in memory (len bytes, no terminator needed); name stands for the file in
 * messages. A leading UTF-8 byte order mark is ignored. */
int sn_scene_load_buffer(const char *name, const char *text, size_t len, SnScene *scene, char *err,
                         size_t errlen);
void sn_scene_free(SnScene *scene);

/* Checks a camera, e.g. after command-line overrides; -1 with a message if unusable. */
int sn_scene_check_camera(const SnScene *scene, char *err, size_t errlen);

extern const char *const sn_scene_material_names[SN_SCENE_MAT_TYPES];
extern const char *const sn_scene_object_names[SN_SCENE_OBJ_TYPES];

#endif
