/* harness.c — render scenes for tests through the renderer library (no subprocess). */
#include "harness.h"

#include <dirent.h>
#include <ftw.h>
#include <math.h>
#include <png.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cl_device.h"
#include "feature_set.h"
#include "render.h"
#include "scene.h"

const char *th_temp_file(const char *text)
{
    static char paths[16][256];
    static int next;
    char *path = paths[next++ % 16];
    snprintf(path, 256, "/tmp/snell-test-%ld-XXXXXX", (long)getpid());
    int fd = mkstemp(path);
    if (fd < 0) return NULL;
    size_t n = strlen(text);
    if (write(fd, text, n) != (ssize_t)n) {
        close(fd);
        return NULL;
    }
    close(fd);
    return path;
}

SnCl *th_cl(void)
{
    static SnCl cl;
    static int opened;
    if (!opened) {
        char err[512];
        REQUIRE(sn_cl_open(0, &cl, err, sizeof err) == 0, "%s", err);
        opened = 1;
    }
    return &cl;
}

static char temp_dir[512];

const char *th_temp_dir(const char *name)
{
    if (!temp_dir[0]) {
        const char *base = getenv("TMPDIR");
        snprintf(temp_dir, sizeof temp_dir, "%s/snell-%s-XXXXXX", base && *base ? base : "/tmp", name);
        REQUIRE(mkdtemp(temp_dir), "cannot make a directory %s", temp_dir);
    }
    return temp_dir;
}

const char *th_path(const char *file)
{
    static char paths[32][1024];
    static int next;
    char *p = paths[next++ % 32];
    snprintf(p, sizeof paths[0], "%s/%s", temp_dir, file);
    return p;
}

static int remove_entry(const char *path, const struct stat *st, int flag, struct FTW *ftw)
{
    (void)st, (void)flag, (void)ftw;
    return remove(path);
}

void th_remove_temp_dir(void)
{
    if (temp_dir[0] && nftw(temp_dir, remove_entry, 16, FTW_DEPTH | FTW_PHYS) != 0)
        fprintf(stderr, "harness: cannot remove %s\n", temp_dir);
    temp_dir[0] = 0;
}

int th_fail_renders;

int th_render_file(const char *path, const TestRender *opt, SnImage *img, uint64_t *nonfinite)
{
    char err[1024];
    if (th_fail_renders) {
        fprintf(stderr, "harness: render failed (injected by the self-check)\n");
        return -1;
    }
    SnScene s;
    if (sn_scene_load(path, &s, err, sizeof err)) {
        fprintf(stderr, "harness: %s\n", err);
        return -1;
    }
    if (opt->spp) s.spp = opt->spp;
    if (opt->seed >= 0) s.seed = (uint32_t)opt->seed;
    if (opt->width) s.width = opt->width;
    if (opt->height) s.height = opt->height;
    SnFeatures f;
    if (opt->all_features)
        sn_features_all(&f);
    else
        sn_features_of_scene(&s, &f);
    if (opt->path_only) f.on[SN_FEAT_NEE] = 0;
    /* SN_TEST_ACCEL=bvh|flat runs a whole test through either form (host/probe.c reads it too) */
    const char *accel = getenv("SN_TEST_ACCEL");
    if (accel && strcmp(accel, "bvh") == 0) f.on[SN_FEAT_BVH] = 1;
    if (accel && strcmp(accel, "flat") == 0) f.on[SN_FEAT_BVH] = 0;
    if (opt->accel) f.on[SN_FEAT_BVH] = opt->accel == 2;
    f.extra_options = opt->kernel_options;
    f.lanes = opt->lanes;
    f.sampler = opt->sampler >= 0 ? opt->sampler : SN_SAMPLER_INDEPENDENT;
    SnRenderer r;
    if (sn_renderer_init(&r, th_cl(), &s, &f, opt->use_double, NULL, err, sizeof err)) {
        fprintf(stderr, "harness: %s\n", err);
        sn_scene_free(&s);
        return -1;
    }
    r.pixels_per_lane = opt->pixels_per_lane;
    r.sample_offset = opt->sample_offset;
    uint64_t left = s.spp;
    int rc = 0;
    while (left && !rc) {
        uint32_t n = opt->samples_per_launch ? opt->samples_per_launch : (uint32_t)left;
        if (n > left) n = (uint32_t)left;
        rc = sn_renderer_pass(&r, n, err, sizeof err);
        left -= n;
    }
    if (!rc) rc = sn_image_alloc(img, s.width, s.height);
    if (!rc && opt->variance) rc = sn_image_alloc_var(img);
    if (!rc) rc = sn_renderer_read(&r, img, err, sizeof err);
    uint64_t nf = 0;
    if (!rc) rc = sn_renderer_nonfinite(&r, &nf, err, sizeof err);
    if (nonfinite) *nonfinite = nf;
    size_t npix = (size_t)s.width * (size_t)s.height;
    if (!rc && opt->sums) {
        *opt->sums = malloc(npix * 3 * sizeof **opt->sums);
        rc = *opt->sums ? sn_renderer_read_sums(&r, 0, npix, *opt->sums, err, sizeof err) : -1;
    }
    if (!rc && opt->squares) {
        *opt->squares = malloc(npix * 3 * sizeof **opt->squares);
        rc = *opt->squares ? sn_renderer_read_moments(&r, 0, npix, NULL, *opt->squares, err, sizeof err) : -1;
    }
    uint64_t segments = 0, shadow = 0, slots = 0;
    if (!rc && (opt->segments || opt->slots))
        rc = sn_renderer_rays(&r, &segments, &shadow, err, sizeof err) || sn_renderer_lane_slots(&r, &slots, err, sizeof err);
    if (opt->segments) *opt->segments = segments;
    if (opt->slots) *opt->slots = slots;
    if (rc) fprintf(stderr, "harness: %s\n", err);
    sn_renderer_free(&r);
    sn_scene_free(&s);
    return rc ? -1 : 0;
}

int th_render_json(const char *json, const TestRender *opt, SnImage *img, uint64_t *nonfinite)
{
    const char *path = th_temp_file(json);
    if (!path) {
        fprintf(stderr, "harness: cannot write a temporary scene\n");
        return -1;
    }
    int rc = th_render_file(path, opt, img, nonfinite);
    unlink(path);
    return rc;
}

static int by_name(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

int th_for_each_scene(const char *dir, void (*fn)(const char *path, const char *name, void *user), void *user)
{
    enum { MAX_SCENES = 256 };
    char *names[MAX_SCENES];
    int n = 0;
    DIR *d = opendir(dir);
    REQUIRE(d, "cannot open the scene directory %s", dir);
    struct dirent *e;
    while ((e = readdir(d))) {
        size_t len = strlen(e->d_name);
        if (len < 6 || strcmp(e->d_name + len - 5, ".json") != 0) continue;
        REQUIRE(n < MAX_SCENES && (names[n] = strdup(e->d_name)), "%s: more than %d scenes, or out of memory", dir, MAX_SCENES);
        ++n;
    }
    closedir(d);
    qsort(names, (size_t)n, sizeof *names, by_name);
    for (int i = 0; i < n; ++i) {
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        fn(path, names[i], user);
        free(names[i]);
    }
    return n;
}

int th_png_read(const char *path, int *w, int *h, uint8_t **rgb)
{
    png_image im;
    memset(&im, 0, sizeof im);
    im.version = PNG_IMAGE_VERSION;
    *rgb = NULL;
    if (!png_image_begin_read_from_file(&im, path)) return -1;
    im.format = PNG_FORMAT_RGB;
    *rgb = malloc(PNG_IMAGE_SIZE(im));
    if (!*rgb || !png_image_finish_read(&im, NULL, *rgb, 0, NULL)) {
        png_image_free(&im);
        free(*rgb);
        *rgb = NULL;
        return -1;
    }
    *w = (int)im.width;
    *h = (int)im.height;
    return 0;
}

int th_images_identical(const SnImage *a, const SnImage *b)
{
    if (a->width != b->width || a->height != b->height) return 0;
    return memcmp(a->rgb, b->rgb, (size_t)a->width * (size_t)a->height * 3 * sizeof(float)) == 0;
}

double th_image_mean(const SnImage *a)
{
    double s = 0;
    long n = (long)a->width * a->height * 3;
    for (long i = 0; i < n; ++i) s += a->rgb[i];
    return s / n;
}

double th_relmse(const SnImage *a, const SnImage *b)
{
    double s = 0;
    long n = (long)a->width * a->height * 3;
    for (long i = 0; i < n; ++i) {
        double d = a->rgb[i] - b->rgb[i];
        s += d * d / (b->rgb[i] * b->rgb[i] + 1e-4);
    }
    return s / n;
}

double th_mean_variance(const SnImage *a, const SnImage *b)
{
    double s = 0;
    long n = (long)a->width * a->height * 3;
    for (long i = 0; i < n; ++i) s += 0.5 * (a->rgb[i] - b->rgb[i]) * (a->rgb[i] - b->rgb[i]);
    return s / ((double)n * n);
}

long th_count_nonfinite(const SnImage *img)
{
    long n = 0;
    for (size_t i = 0; i < (size_t)img->width * (size_t)img->height * 3; ++i) n += !isfinite(img->rgb[i]);
    return n;
}
