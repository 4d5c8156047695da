/* test_bvh.c — the BVH changes nothing but speed: every bundled scene, and large generated scenes
 * (a random field of spheres with exact duplicates and a stack of coincident ones, a lattice of
 * spheres joined by cylinders, a tree of frustums and cones with sphere joints, many small lights
 * among them), renders to the same bits (per-pixel sums and sums of squares) through the BVH as
 * through the flat loops, at 1 and 16 lanes in float and at 8 lanes in double (the bundled scenes
 * in the all-features program, the generated ones in their own, and the per-lane traversal too). The generated
 * scenes cover what the bundled ones cannot: ties between primitives found in another order,
 * shadow rays that leave the traversal early, light choice by binary search (over 16 lights). */
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "random.h"

typedef struct {
    char *s;
    size_t len, cap;
} Buf;

static void put(Buf *b, const char *fmt, ...)
{
    va_list ap;
    for (;;) {
        va_start(ap, fmt);
        int n = vsnprintf(b->s + b->len, b->cap - b->len, fmt, ap);
        va_end(ap);
        REQUIRE(n >= 0, "vsnprintf failed");
        if ((size_t)n < b->cap - b->len) {
            b->len += (size_t)n;
            return;
        }
        b->cap = 2 * b->cap + (size_t)n + 1;
        b->s = realloc(b->s, b->cap);
        REQUIRE(b->s, "out of memory");
    }
}

static void header(Buf *b, const char *camera)
{
    b->cap = 1 << 16;
    b->len = 0;
    b->s = malloc(b->cap);
    REQUIRE(b->s, "out of memory");
    b->s[0] = 0;
    put(b,
        "{\"camera\": %s, \"image\": {\"width\": 40, \"height\": 30}, \"render\": {\"spp\": 4, \"max_depth\": 6, \"seed\": 7},\n"
        " \"background\": [0.2, 0.22, 0.25],\n"
        " \"materials\": {\"white\": {\"type\": \"diffuse\", \"color\": [0.7, 0.7, 0.7]},\n"
        "  \"red\": {\"type\": \"diffuse\", \"color\": [0.7, 0.2, 0.2]},\n"
        "  \"glass\": {\"type\": \"dielectric\", \"color\": [1, 1, 1], \"ior\": 1.5},\n"
        "  \"mirror\": {\"type\": \"mirror\", \"color\": [0.9, 0.9, 0.9]},\n"
        "  \"lamp\": {\"type\": \"emitter\", \"emission\": [8, 7, 6]},\n"
        "  \"glow\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5], \"emission\": [2, 2, 3]}},\n"
        " \"objects\": [\n  {\"type\": \"plane\", \"point\": [0, 0, 0], \"normal\": [0, 1, 0], \"material\": \"white\"}",
        camera);
}

static const char *const mats[4] = {"white", "red", "glass", "mirror"};

static void sphere(Buf *b, double x, double y, double z, double r, const char *m)
{
    put(b, ",\n  {\"type\": \"sphere\", \"center\": [%.9g, %.9g, %.9g], \"radius\": %.9g, \"material\": \"%s\"}", x, y, z, r,
        m);
}

static void capped(Buf *b, const double a[3], const double c[3], double ra, double rb, const char *m)
{
    if (ra == rb)
        put(b, ",\n  {\"type\": \"cylinder\", \"from\": [%.9g, %.9g, %.9g], \"to\": [%.9g, %.9g, %.9g], \"radius\": %.9g, "
               "\"material\": \"%s\"}",
            a[0], a[1], a[2], c[0], c[1], c[2], ra, m);
    else
        put(b, ",\n  {\"type\": \"frustum\", \"from\": [%.9g, %.9g, %.9g], \"to\": [%.9g, %.9g, %.9g], \"radius_from\": %.9g, "
               "\"radius_to\": %.9g, \"material\": \"%s\"}",
            a[0], a[1], a[2], c[0], c[1], c[2], ra, rb, m);
}

/* A random field of ~2000 spheres: every 7th duplicated exactly, a stack of 40 coincident ones (one
 * centroid: the builder's equal-centres split), 24 small glowing ones and a lamp above. */
static char *field(void)
{
    Buf b;
    header(&b, "{\"position\": [0, 9, 26], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], \"fov\": 45}");
    uint64_t rng = 12345u;
    for (int i = 0; i < 2000; ++i) {
        double x = -20 + 40 * th_splitmix(&rng), z = -20 + 40 * th_splitmix(&rng), r = 0.15 + 0.35 * th_splitmix(&rng);
        const char *m = i % 83 == 0 ? "glow" : mats[i % 4];
        sphere(&b, x, r, z, r, m);
        if (i % 7 == 0) sphere(&b, x, r, z, r, mats[(i + 1) % 4]);
    }
    for (int i = 0; i < 40; ++i) sphere(&b, 2, 1, 3, 1, mats[i % 4]);
    sphere(&b, 0, 14, 4, 3, "lamp");
    put(&b, "\n]}\n");
    return b.s;
}

/* Atoms and bonds: an 8x8x8 lattice of spheres, each joined to its neighbours by cylinders. */
static char *lattice(void)
{
    Buf b;
    header(&b, "{\"position\": [11, 9, 13], \"look_at\": [3.5, 3.5, 3.5], \"up\": [0, 1, 0], \"fov\": 50}");
    for (int i = 0; i < 8; ++i)
        for (int j = 0; j < 8; ++j)
            for (int k = 0; k < 8; ++k) {
                double p[3] = {i, j + 0.5, k};
                sphere(&b, p[0], p[1], p[2], 0.22, (i + j + k) % 5 == 0 ? "glow" : mats[(i + 2 * j + 3 * k) % 4]);
                for (int a = 0; a < 3; ++a) {
                    double q[3] = {p[0], p[1], p[2]};
                    q[a] += 1;
                    if ((a == 0 && i == 7) || (a == 1 && j == 7) || (a == 2 && k == 7)) continue;
                    capped(&b, p, q, 0.07, 0.07, "white");
                }
            }
    sphere(&b, 3.5, 14, 3.5, 2, "lamp");
    put(&b, "\n]}\n");
    return b.s;
}

/* A branching tree: frustum branches ending in cones, sphere joints. */
static void branch(Buf *b, const double a[3], const double dir[3], double len, double r, int depth, uint64_t *rng)
{
    double c[3];
    for (int k = 0; k < 3; ++k) c[k] = a[k] + len * dir[k];
    capped(b, a, c, r, depth == 0 ? 0.0 : 0.7 * r, depth == 0 ? "glow" : mats[depth % 4]);
    if (depth == 0) return;
    sphere(b, c[0], c[1], c[2], 0.7 * r, "white");
    for (int n = 0; n < 3; ++n) {
        double d[3] = {dir[0] + th_splitmix(rng) - 0.5, dir[1] + 0.3, dir[2] + th_splitmix(rng) - 0.5};
        double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        for (int k = 0; k < 3; ++k) d[k] /= l;
        branch(b, c, d, 0.75 * len, 0.7 * r, depth - 1, rng);
    }
}

static char *tree(void)
{
    Buf b;
    header(&b, "{\"position\": [0, 4, 14], \"look_at\": [0, 3.5, 0], \"up\": [0, 1, 0], \"fov\": 50}");
    uint64_t rng = 777u;
    double a[3] = {0, 0, 0}, up[3] = {0, 1, 0};
    branch(&b, a, up, 2.5, 0.4, 6, &rng); /* 3^0 + ... + 3^6 = 1093 branches */
    sphere(&b, 0, 16, 6, 3, "lamp");
    put(&b, "\n]}\n");
    return b.s;
}

typedef struct {
    int lanes, use_double;
    const char *options; /* extra build options */
} Variant;

/* -DSN_BVH_LANES: the per-lane traversal, measured and kept as the alternative (bvh.cl) */
static const Variant k_variants[] = {{1, 0, NULL}, {16, 0, NULL}, {8, 1, NULL}, {16, 0, "-DSN_BVH_LANES"}};

/* Renders the scene (a file, or JSON text) flat and through the BVH in each variant and requires
 * the same sums and squares. */
static void check(const char *name, const char *path, const char *json, int with_double, int all_features)
{
    for (size_t v = 0; v < sizeof k_variants / sizeof *k_variants; ++v) {
        const Variant *var = &k_variants[v];
        if ((var->use_double || var->options) && !with_double) continue;
        double *sums[2] = {NULL, NULL}, *sq[2] = {NULL, NULL};
        int w = 0, h = 0;
        for (int a = 0; a < 2; ++a) {
            TestRender o = TEST_RENDER_DEFAULTS;
            o.width = 40;
            o.height = 30;
            o.spp = 4;
            o.lanes = var->lanes;
            o.use_double = var->use_double;
            o.accel = a + 1;
            o.all_features = all_features;
            o.kernel_options = var->options;
            o.sums = &sums[a];
            o.squares = &sq[a];
            SnImage img;
            int rc = path ? th_render_file(path, &o, &img, NULL) : th_render_json(json, &o, &img, NULL);
            REQUIRE(!rc, "%s: render (%s, %d lanes) failed", name, a ? "bvh" : "flat", var->lanes);
            w = img.width;
            h = img.height;
            sn_image_free(&img);
        }
        size_t n = (size_t)w * (size_t)h * 3, diff = 0;
        double sum = 0;
        for (size_t i = 0; i < n; ++i) {
            diff += memcmp(&sums[0][i], &sums[1][i], sizeof(double)) != 0 || memcmp(&sq[0][i], &sq[1][i], sizeof(double)) != 0;
            sum += sums[0][i];
        }
        CHECK(diff == 0, "%s (%d lanes, %s): %zu of %zu values differ between the flat loops and the BVH", name,
              var->lanes, var->use_double ? "double" : "float", diff, n);
        CHECK(sum > 0, "%s: a black image proves nothing", name);
        printf("%-22s %2d lanes %-6s%s flat == bvh: %s (mean %.4g)\n", name, var->lanes, var->use_double ? "double" : "float",
               var->options ? " (per-lane traversal)" : "", diff ? "DIFFERENT" : "identical bits", sum / (double)n / 4);
        for (int a = 0; a < 2; ++a) {
            free(sums[a]);
            free(sq[a]);
        }
    }
}

static void check_file(const char *path, const char *name, void *user)
{
    (void)user;
    /* one all-features program for every bundled scene (a compile each would dominate the test;
     * test_specialize shows the scene's own program has its bits) */
    check(name, path, NULL, strcmp(name, "cornell.json") == 0, 1);
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: test_bvh SCENES_DIR BENCH_SCENES_DIR\n");
        return 2;
    }
    int count = th_for_each_scene(argv[1], check_file, NULL) + th_for_each_scene(argv[2], check_file, NULL);
    CHECK(count >= 8, "found only %d scenes", count);
    char *(*gen[3])(void) = {field, lattice, tree};
    const char *names[3] = {"field (2300 spheres)", "lattice (2368)", "tree (2186)"};
    for (int i = 0; i < 3; ++i) {
        char *json = gen[i]();
        check(names[i], NULL, json, i == 0, 0); /* double and per-lane: the field (ties, lights) */
        free(json);
    }
    return th_exit_status();
}
