/* session.c — a render session: the command line, the settings in effect, the outputs, the render
 * loop and --stats, shared by the commands (see session.h). */
#include "session.h"

#include <getopt.h>
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#include "adaptive.h"
#include "bvh.h"
#include "display.h"
#include "estimate.h"
#include "progress.h"
#include "util.h"

/* ---- the command line ------------------------------------------------------------------- */

enum {
    R = SN_CMD_RENDER,
    F = SN_CMD_REFERENCE,
    C = SN_CMD_CONVERGE,
    I = SN_CMD_INFO, /* info takes render's options, to show the render they make */
    M = SN_CMD_MERGE,
    P = SN_CMD_COMPARE,
    RENDERS = R | F | C | I,
};

/* Every option a command shares with another, in k_options' order. */
enum {
    OPT_OUTPUT, OPT_PNG, OPT_EXPOSURE, OPT_SPP, OPT_SECONDS, OPT_WIDTH, OPT_HEIGHT, OPT_SEED, OPT_MAX_DEPTH,
    OPT_DEVICE, OPT_SNAPSHOT_EVERY, OPT_PRECISION, OPT_NO_SPECIALIZE, OPT_STATS, OPT_SAMPLES_PER_LAUNCH,
    OPT_KERNELS, OPT_INTEGRATOR, OPT_SAMPLER, OPT_SAMPLE_OFFSET, OPT_LANES, OPT_TARGET_ERROR, OPT_ADAPTIVE, OPT_ACCEL,
    OPT_DISPLAY, OPT_QUIET, OPT_HELP,
    OPT_COUNT
};

/* The option table: which commands take each option, and a number's range (lo < hi). The order
 * is getopt's for abbreviations (--sp is --spp). val: the short option's letter (else 0). */
static const struct {
    const char *name;
    int has_arg, val;
    unsigned commands;
    double lo, hi;
    int integer;
} k_options[OPT_COUNT] = {
    [OPT_OUTPUT] = {"output", required_argument, 'o', R | F | I | M, 0, 0, 0},
    [OPT_PNG] = {"png", required_argument, 0, R | F | I | M, 0, 0, 0},
    [OPT_EXPOSURE] = {"exposure", required_argument, 0, R | F | I | M, -64, 64, 0},
    [OPT_SPP] = {"spp", required_argument, 0, RENDERS, 1, SN_MAX_SPP, 1},
    [OPT_SECONDS] = {"seconds", required_argument, 0, RENDERS, 1e-3, 1e9, 0},
    [OPT_WIDTH] = {"width", required_argument, 0, RENDERS, 1, SN_MAX_IMAGE_SIDE, 1},
    [OPT_HEIGHT] = {"height", required_argument, 0, RENDERS, 1, SN_MAX_IMAGE_SIDE, 1},
    [OPT_SEED] = {"seed", required_argument, 0, RENDERS, 0, (double)UINT32_MAX, 1},
    [OPT_MAX_DEPTH] = {"max-depth", required_argument, 0, RENDERS, 1, SN_MAX_DEPTH, 1},
    [OPT_DEVICE] = {"device", required_argument, 0, RENDERS, 0, 1e6, 1},
    [OPT_SNAPSHOT_EVERY] = {"snapshot-every", required_argument, 0, R | F | I, 0.01, 1e9, 0},
    [OPT_PRECISION] = {"precision", required_argument, 0, RENDERS, 0, 0, 0},
    [OPT_NO_SPECIALIZE] = {"no-specialize", no_argument, 0, RENDERS, 0, 0, 0},
    /* a reference chooses its own samples (no --sample-offset) and prints no statistics */
    [OPT_STATS] = {"stats", optional_argument, 0, R | I, 0, 0, 0},
    [OPT_SAMPLES_PER_LAUNCH] = {"samples-per-launch", required_argument, 0, R | F | I, 1, 1e6, 1},
    [OPT_KERNELS] = {"kernels", required_argument, 0, RENDERS, 0, 0, 0},
    [OPT_INTEGRATOR] = {"integrator", required_argument, 0, RENDERS, 0, 0, 0},
    [OPT_SAMPLER] = {"sampler", required_argument, 0, RENDERS, 0, 0, 0},
    [OPT_SAMPLE_OFFSET] = {"sample-offset", required_argument, 0, R | I, 0, 4294967294.0, 1},
    [OPT_LANES] = {"lanes", required_argument, 0, RENDERS, 1, 16, 1},
    [OPT_TARGET_ERROR] = {"target-error", required_argument, 0, R | I, 1e-12, 1e6, 0},
    [OPT_ADAPTIVE] = {"adaptive", no_argument, 0, R | C | I, 0, 0, 0},
    [OPT_ACCEL] = {"accel", required_argument, 0, RENDERS, 0, 0, 0},
    [OPT_DISPLAY] = {"display-server", required_argument, 0, RENDERS, 0, 0, 0},
    [OPT_QUIET] = {"quiet", no_argument, 'q', RENDERS | M, 0, 0, 0},
    [OPT_HELP] = {"help", no_argument, 'h', RENDERS | M | P, 0, 0, 0},
};

/* One choice among two names: its index, or -1 after a usage message. */
static int option_choice(const char *command, const char *name, const char *value, const char *const names[2])
{
    for (int i = 0; i < 2; ++i)
        if (strcmp(value, names[i]) == 0) return i;
    fprintf(stderr, "snell %s: --%s: expected %s or %s, got '%s'\n", command, name, names[0], names[1], value);
    return -1;
}

/* Applies table option `id` with its value (NULL for flags): 0, or -1 after a usage message. */
static int apply_option(const char *command, int id, const char *value, SnRenderArgs *a)
{
    static const char *const precisions[2] = {"float", "double"}, *const integrators[2] = {"path", "nee"},
                             *const accels[2] = {"flat", "bvh"};
    const char *name = k_options[id].name;
    double v = 0;
    if (k_options[id].hi > k_options[id].lo &&
        sn_opt_number(command, name, value, k_options[id].lo, k_options[id].hi, k_options[id].integer, &v))
        return -1;
    int k;
    switch (id) {
    case OPT_OUTPUT:
    case OPT_PNG:
    case OPT_KERNELS:
        if (sn_opt_path(command, id == OPT_OUTPUT ? "-o" : id == OPT_PNG ? "--png" : "--kernels", value)) return -1;
        *(id == OPT_OUTPUT ? &a->output : id == OPT_PNG ? &a->png : &a->kernels) = value;
        break;
    case OPT_EXPOSURE:
        a->exposure = v;
        a->exposure_set = 1;
        break;
    case OPT_SPP: a->spp = (uint64_t)v; break;
    case OPT_SECONDS: a->seconds = v; break;
    case OPT_WIDTH: a->width = (int)v; break;
    case OPT_HEIGHT: a->height = (int)v; break;
    case OPT_SEED: a->seed = (long long)v; break;
    case OPT_MAX_DEPTH: a->max_depth = (int)v; break;
    case OPT_DEVICE: a->device = (int)v; break;
    case OPT_SNAPSHOT_EVERY: a->snapshot_every = v; break;
    case OPT_SAMPLES_PER_LAUNCH: a->samples_per_launch = (uint32_t)v; break;
    case OPT_SAMPLE_OFFSET: a->sample_offset = (uint64_t)v; break;
    case OPT_TARGET_ERROR: a->target_error = v; break;
    case OPT_LANES:
        if (v != 1 && v != 4 && v != 8 && v != 16) {
            fprintf(stderr, "snell %s: --lanes: expected 1, 4, 8 or 16, got '%s'\n", command, value);
            return -1;
        }
        a->lanes = (int)v;
        break;
    case OPT_PRECISION:
        if ((k = option_choice(command, name, value, precisions)) < 0) return -1;
        a->use_double = k;
        break;
    case OPT_ACCEL:
        if (strcmp(value, "auto") == 0) a->accel = SN_ACCEL_AUTO;
        else if ((k = option_choice(command, name, value, accels)) < 0) return -1;
        else a->accel = k == 0 ? SN_ACCEL_FLAT : SN_ACCEL_BVH;
        break;
    case OPT_INTEGRATOR:
        if ((k = option_choice(command, name, value, integrators)) < 0) return -1;
        a->integrator = k == 0 ? SN_INTEGRATOR_PATH : SN_INTEGRATOR_NEE;
        break;
    case OPT_SAMPLER:
        if ((k = option_choice(command, name, value, sn_sampler_names)) < 0) return -1;
        a->sampler = k;
        break;
    case OPT_STATS:
        if (value && strcmp(value, "json") != 0) {
            fprintf(stderr, "snell %s: --stats=%s: expected --stats or --stats=json\n", command, value);
            return -1;
        }
        a->stats = value ? SN_STATS_JSON : SN_STATS_TEXT;
        break;
    case OPT_DISPLAY: {
        char why[160];
        if (sn_display_check_address(value, why, sizeof why)) {
            fprintf(stderr, "snell %s: --display-server: %s\n", command, why);
            return -1;
        }
        a->display = value;
        break;
    }
    case OPT_NO_SPECIALIZE: a->no_specialize = 1; break;
    case OPT_ADAPTIVE: a->adaptive = 1; break;
    case OPT_QUIET: a->quiet = 1; break;
    case OPT_HELP: a->help = 1; break;
    }
    return 0;
}

#define MAX_OWN_OPTIONS 16

int sn_parse_command_line(int argc, char **argv, const char *command, unsigned mask, const SnOwnOption *own, int n_own,
                          SnOwnOptionFn own_fn, void *user, SnRenderArgs *a, int *first)
{
    memset(a, 0, sizeof *a);
    a->seed = -1;
    a->sampler = -1;
    a->device = 0;
    a->use_double = (mask & SN_CMD_REFERENCE) != 0; /* a reference is double unless told */
    /* the command's own options first (getopt returns them as 256 + k), then the table's it takes;
     * id[i]: the table's index of long option i */
    struct option opts[MAX_OWN_OPTIONS + OPT_COUNT + 1];
    int id[MAX_OWN_OPTIONS + OPT_COUNT], n = 0;
    char shorts[8] = "";
    if (n_own > MAX_OWN_OPTIONS) n_own = MAX_OWN_OPTIONS;
    for (int k = 0; k < n_own; ++k) {
        opts[n] = (struct option){own[k].name, own[k].takes_value ? required_argument : no_argument, 0, 256 + k};
        id[n++] = -1;
    }
    for (int t = 0; t < OPT_COUNT; ++t) {
        if (!(k_options[t].commands & mask)) continue;
        opts[n] = (struct option){k_options[t].name, k_options[t].has_arg, 0, k_options[t].val};
        id[n++] = t;
        if (k_options[t].val) {
            size_t len = strlen(shorts);
            shorts[len] = (char)k_options[t].val;
            if (k_options[t].has_arg == required_argument) shorts[++len] = ':';
            shorts[len + 1] = '\0';
        }
    }
    opts[n] = (struct option){0, 0, 0, 0};
    optind = 1;
    opterr = 0;
    int c, li = -1;
    while ((c = getopt_long(argc, argv, shorts, opts, &li)) != -1) {
        int which = -1; /* the table's index */
        if (c == 0)
            which = id[li];
        else if (c >= 256 && c < 256 + n_own) {
            if (own_fn(user, c - 256, optarg)) return -1;
            continue;
        } else
            for (int t = 0; t < OPT_COUNT; ++t)
                if (c != '?' && k_options[t].val == c && (k_options[t].commands & mask)) which = t;
        if (which < 0) {
            fprintf(stderr, "snell %s: unknown or incomplete option '%s' (see snell %s --help)\n", command,
                    argv[optind - 1], command);
            return -1;
        }
        if (apply_option(command, which, optarg, a)) return -1;
        if (a->help) return 0;
    }
    if (first) {
        *first = optind;
        return 0;
    }
    if (optind != argc - 1) {
        fprintf(stderr, "snell %s: expected one scene file (see snell %s --help)\n", command, command);
        return -1;
    }
    a->scene = argv[optind];
    return 0;
}

void sn_render_usage(FILE *f)
{
    fprintf(f,
            "usage: snell render SCENE.json [options]\n"
            "\n"
            "Renders SCENE.json progressively on an OpenCL device and writes an OpenEXR image\n"
            "(default: the scene's base name with .exr, in the current directory).\n"
            "\n"
            "options (each overrides the scene file):\n"
            "  -o, --output PATH         EXR output path\n"
            "      --png PATH            also write an sRGB PNG preview\n"
            "      --exposure EV         preview exposure in stops (default 0)\n"
            "      --spp N               samples per pixel\n"
            "      --seconds T           render until T seconds are spent (with --spp: whichever first)\n"
            "      --target-error E      render until the estimated relMSE is <= E (checked from %d spp on,\n"
            "                            each check at 1.0625x the last one's spp); with --spp or\n"
            "                            --seconds: whichever first (alone, the scene's spp is no limit)\n"
            "      --adaptive            after a uniform start of %d spp, give pixels samples in proportion\n"
            "                            to their estimated relative error (planned from each pixel's\n"
            "                            neighbours, so its mean stays unbiased), in rounds of 1.5x the\n"
            "                            mean spp; --spp is then the mean; the EXR gets each pixel's count\n"
            "                            in its channel spp; the same bits whatever the launches or lanes\n"
            "      --width W, --height H image size (1..%d)\n"
            "      --seed S              random seed (0..4294967295)\n"
            "      --sample-offset K     first sample index (default 0): renders samples K..K+spp-1 of the\n"
            "                            seed's streams, so pieces with disjoint ranges can be merged\n"
            "                            with `snell merge`\n"
            "      --max-depth D         most scattering events per path (1..%d)\n"
            "      --device I            OpenCL device index (see `snell devices`; default 0)\n"
            "      --snapshot-every S    rewrite the output with the image so far every S seconds\n"
            "      --precision P         float (default) or double (reference precision; needs fp64)\n"
            "      --integrator I        path (BSDF sampling only) or nee (next-event estimation with MIS;\n"
            "                            the default wherever the scene has a light to sample)\n"
            "      --sampler S           sobol (default: Owen-scrambled Sobol', two independent replicates\n"
            "                            for the error estimate) or independent (every number its own\n"
            "                            hash); overrides render.sampler (reference: independent only)\n"
            "      --no-specialize       build the all-features kernel instead of the scene's own\n"
            "      --accel auto|bvh|flat a BVH over the spheres, cylinders and frustums, or every ray testing\n"
            "                            every primitive (auto: a BVH where spheres + %d x cylinders and\n"
            "                            frustums >= %d; the image is the same either way)\n"
            "      --lanes N             paths a work-item traces at once in SIMD lanes: 1, 4, 8 or 16\n"
            "                            (default 16 on a CPU device, 8 there with double and for a BVH\n"
            "                            on an AVX2 device, 1 on a GPU);\n"
            "                            the image is the same for every N\n"
            "      --stats               print render statistics (non-finite samples, timings, rays, lanes,\n"
            "                            memory); --stats=json: the same as one JSON object on one line\n"
            "      --samples-per-launch N  fix the samples per launch (default: tuned to ~100 ms;\n"
            "                            400 ms with --adaptive)\n"
            "      --kernels DIR         load kernel sources from DIR instead of the built-in copies\n"
            "      --display-server HOST:PORT  stream the image as it converges to a viewer that speaks\n"
            "                            tev's protocol (tev listens on 127.0.0.1:14158), as pbrt-v4\n"
            "                            does: R, G, B, each pixel's relative error and, adaptive, its\n"
            "                            spp, at most every 0.25 s and 1%% of the time, and the image as\n"
            "                            written; an absent or stalled viewer never stops the render\n"
            "  -q, --quiet               no progress and no summary\n"
            "  -h, --help                this help\n"
            "\n"
            "Ctrl-C (SIGINT), SIGTERM and SIGHUP finish the pass in flight, write the image so far (its\n"
            "true spp in the header) and exit 128 + the signal's number (130, 143, 129); the same signal\n"
            "again stops at once, leaving no partial file (the output keeps its last snapshot, if any).\n"
            "\n"
            "Under mpirun (Open MPI), every rank renders a disjoint range of the sample indices on its\n"
            "own OpenCL device and rank 0 writes the combined image: --spp is the job's total, split\n"
            "into contiguous blocks; with --seconds alone every rank renders for the time. With\n"
            "--adaptive each rank renders its own rows and rank 0 plans every round: the image is the\n"
            "one-process one, bit for bit. --target-error: rank 0 estimates the job's image. A rank that\n"
            "fails makes every rank exit non-zero, and no image is written (docs/clusters.md).\n"
            "exit status: 0 ok, 1 bad input, 2 usage, 3 OpenCL or system failure, 130/143/129 stopped by\n"
            "SIGINT/SIGTERM/SIGHUP\n",
            SN_TARGET_MIN_SPP, SN_ADAPTIVE_START_SPP, SN_MAX_IMAGE_SIDE, SN_MAX_DEPTH, SN_BVH_CAPPED_WEIGHT, SN_BVH_MIN_WEIGHT);
}

/* ---- the settings in effect ------------------------------------------------------------- */

int sn_settings_load(const SnRenderArgs *a, SnSettings *set, char *err, size_t errlen)
{
    memset(set, 0, sizeof *set);
    SnScene *s = &set->scene;
    if (sn_scene_load(a->scene, s, err, errlen)) return -1;
    if (a->width) s->width = a->width;
    if (a->height) s->height = a->height;
    if (a->seed >= 0) s->seed = (uint32_t)a->seed;
    if (a->max_depth) s->max_depth = a->max_depth;
    if (a->spp) s->spp = a->spp;
    if (a->sampler >= 0) s->sampler = a->sampler;
    SnFeatures *f = &set->features;
    if (a->no_specialize)
        sn_features_all(f);
    else
        sn_features_of_scene(s, f);
    if (a->integrator == SN_INTEGRATOR_PATH) f->on[SN_FEAT_NEE] = 0;
    if (a->accel != SN_ACCEL_AUTO) f->on[SN_FEAT_BVH] = a->accel == SN_ACCEL_BVH;
    f->lanes = a->lanes;
    f->per_pixel_counts = a->adaptive;
    f->sampler = s->sampler;
    set->use_double = a->use_double;
    SnImageMeta *m = &set->id;
    snprintf(m->scene, sizeof m->scene, "%016llx-%dx%d-d%d", (unsigned long long)s->hash, s->width, s->height,
             s->max_depth);
    m->seed = s->seed;
    snprintf(m->precision, sizeof m->precision, "%s", a->use_double ? "double" : "float");
    snprintf(m->integrator, sizeof m->integrator, "%s", sn_features_nee_effective(f, s) ? "nee" : "path");
    m->max_depth = (uint32_t)s->max_depth;
    /* independent records nothing: its images are those of the snell before the sampler */
    snprintf(m->sampler, sizeof m->sampler, "%s", s->sampler == SN_SAMPLER_SOBOL ? "sobol" : "");
    return 0;
}

void sn_settings_free(SnSettings *set)
{
    sn_scene_free(&set->scene);
}

void sn_identity_text(const SnImageMeta *id, char *buf, size_t n)
{
    snprintf(buf, n, "scene %s, integrator %s, seed %u, %s%s%s", id->scene, id->integrator, id->seed, id->precision,
             id->sampler[0] ? ", sampler " : "", id->sampler);
}

/* ---- outputs ---------------------------------------------------------------------------- */

const char *sn_file_name(const char *path)
{
    const char *slash = strrchr(path, '/');
    return slash ? slash + 1 : path;
}

void sn_output_path(const SnRenderArgs *a, const char *suffix, char *out, size_t n)
{
    if (a->output) {
        snprintf(out, n, "%s", a->output);
        return;
    }
    const char *base = sn_file_name(a->scene), *dot = strrchr(base, '.');
    size_t len = dot && dot != base ? (size_t)(dot - base) : strlen(base);
    snprintf(out, n, "%.*s%s", (int)len, base, suffix);
}

int sn_check_image_outputs(const char *command, const SnNamedPath *inputs, int n_in, const SnRenderArgs *a,
                           const char *out)
{
    const char *label = a->output ? "-o" : "the default output";
    const SnNamedPath outs[] = {{label, out}, {"--png", a->png}};
    char err[8400];
    if (sn_check_distinct_files(inputs, n_in, outs, 2, err, sizeof err)) {
        fprintf(stderr, "snell %s: %s%s\n", command, err, a->output ? "" : " (choose the output with -o)");
        return -1;
    }
    if (sn_check_image_ext(command, label, out, "exr", "an OpenEXR image (a PNG preview is --png)")
        || (a->png && sn_check_image_ext(command, "--png", a->png, "png", "a PNG preview")))
        return -1;
    if (a->exposure_set && !a->png)
        fprintf(stderr, "snell %s: warning: --exposure has no effect without --png\n", command);
    return 0;
}

int sn_check_sample_range(const SnRenderArgs *a, const SnScene *s, char *err, size_t errlen)
{
    uint64_t spp = a->seconds > 0 && !a->spp ? 1 : s->spp;
    if (a->sample_offset + spp > SN_LAST_SAMPLE_INDEX) {
        snprintf(err, errlen, "--sample-offset %llu with %llu spp would pass sample index 2^32 - 1",
                 (unsigned long long)a->sample_offset, (unsigned long long)spp);
        return -1;
    }
    return 0;
}

int sn_outputs_ready(const SnRenderArgs *a, const char *out, int width, int height, int sobol, SnImage *img, int *code,
                     char *err, size_t errlen)
{
    *code = SN_EXIT_INPUT;
    if (sn_check_writable(out, err, errlen) || (a->png && sn_check_writable(a->png, err, errlen))) return -1;
    *code = SN_EXIT_SYSTEM;
    const char *paths[2] = {out, a->png};
    const unsigned long long bytes[2] = {sn_exr_size_bound(width, height, a->adaptive, sobol),
                                         sn_png_size_bound(width, height)};
    if (sn_check_free_space(paths, bytes, 2, err, errlen)) return -1;
    /* the variance layer beside, an adaptive render's counts, and sobol's odd samples' means */
    if (img && (sn_image_alloc(img, width, height) || sn_image_alloc_var(img) ||
                (a->adaptive && sn_image_alloc_spp(img)) || (sobol && sn_image_alloc_odd(img)))) {
        sn_image_free(img);
        snprintf(err, errlen, "out of memory: the %dx%d image needs %.1f MiB of host memory", width, height,
                 (double)width * height *
                     ((sobol ? 9 : 6) * sizeof(float) + (a->adaptive ? sizeof(uint32_t) : 0)) / 1048576.0);
        return -1;
    }
    *code = SN_EXIT_OK;
    return 0;
}

void sn_image_meta_for(const SnRenderer *r, const SnSettings *set, double seconds, SnImageMeta *m)
{
    *m = set->id;
    m->spp = r->spp_done;
    m->sample_offset = r->sample_offset;
    m->n_ranges = 0;
    if (r->spp_done > 0) {
        m->n_ranges = 1;
        m->ranges[0] = (SnSampleRange){r->sample_offset, r->sample_offset + r->spp_done};
    }
    m->seconds = seconds;
    snprintf(m->version, sizeof m->version, "%s", SNELL_VERSION);
}

int sn_write_image_files(const SnImage *img, const SnImageMeta *meta, const SnRenderArgs *a, const char *out, char *err,
                         size_t errlen)
{
    SnImageMeta *m = malloc(sizeof *m);
    if (!m) {
        snprintf(err, errlen, "cannot write %s: out of memory", out);
        return -1;
    }
    *m = *meta;
    SnImage with = *img; /* one sample a pixel has no variance: no layer */
    if (meta->spp < 2) with.var = with.odd = NULL;
    sn_estimate_into_meta(&with, m);
    int rc = sn_exr_write(out, &with, m, err, errlen);
    free(m);
    if (rc) return -1;
    return a->png && sn_png_write(a->png, img, a->exposure, err, errlen) ? -1 : 0;
}

int sn_write_render(SnRenderer *r, const SnSettings *set, const SnRenderArgs *a, const char *out, SnImage *img,
                    double seconds, SnLoopEnd *end, char *err, size_t errlen)
{
    SnImageMeta *meta = malloc(sizeof *meta);
    if (!meta) {
        snprintf(err, errlen, "cannot write %s: out of memory", out);
        return -1;
    }
    sn_image_meta_for(r, set, seconds, meta);
    int rc = sn_renderer_read(r, img, err, errlen) || sn_write_image_files(img, meta, a, out, err, errlen);
    free(meta);
    SnEstimate e;
    if (!rc && end && img->var && r->spp_done >= 2 && sn_estimate(img, &e) == 0) {
        end->has_est = 1;
        end->est_rmse = e.rmse;
        end->est_relmse = e.relmse;
    }
    return rc ? -1 : 0;
}

int sn_open_display(const char *command, const SnRenderArgs *a, const SnSettings *set, SnDisplay **d)
{
    *d = NULL;
    if (!a->display) return 0;
    char err[600];
    int rc = sn_display_open(d, a->display, sn_file_name(a->scene), set->scene.width, set->scene.height, a->adaptive,
                             a->quiet ? 0 : a->stats ? 2 : 1, err, sizeof err);
    if (rc) fprintf(stderr, "snell %s: %s\n", command, err);
    return rc == 0 ? SN_EXIT_OK : rc == -1 ? SN_EXIT_USAGE : SN_EXIT_SYSTEM;
}

int sn_open_renderer(const SnRenderArgs *a, const SnSettings *set, SnCl *cl, SnRenderer *r, char *err, size_t errlen)
{
    if (sn_cl_open(a->device, cl, err, errlen)) return -1;
    int rc = sn_renderer_init(r, cl, &set->scene, &set->features, set->use_double, a->kernels, err, errlen);
    sn_signals_reassert(); /* the compiler's own handlers out again */
    if (rc) {
        sn_cl_close(cl);
        return -1;
    }
    return 0;
}

/* ---- the render loop -------------------------------------------------------------------- */

SnLoop sn_loop_for(SnRenderer *r, const SnSettings *set, const SnRenderArgs *a)
{
    int open_ended = (a->seconds > 0 || a->target_error > 0) && !a->spp;
    uint64_t target = open_ended ? 0 : set->scene.spp;
    return (SnLoop){r, set, a, open_ended, target, NULL, NULL, !a->quiet, target, NULL, NULL, NULL, NULL};
}

/* A launch's work: short, for the progress bar and a prompt stop on a signal; an adaptive
 * render's longer, about one launch a round, since each of its launches balances the round's whole
 * list of pixels anew (render.c) and ends in a tail where the last, heaviest work-groups run alone
 * (docs/performance.md, "Figures behind the code"). */
#define SN_LAUNCH_SECONDS 0.1
#define SN_ADAPTIVE_LAUNCH_SECONDS 0.4

uint32_t sn_next_samples(const SnRenderer *r, uint64_t target, double limit, double elapsed, double per_sample,
                         uint32_t fixed)
{
    uint64_t done = sn_renderer_spp(r); /* per-pixel counts: the mean */
    double launch = r->pixel_spp ? SN_ADAPTIVE_LAUNCH_SECONDS : SN_LAUNCH_SECONDS;
    double n = fixed ? fixed : (per_sample > 0 ? launch / per_sample : 1);
    if (!fixed && n > 2.0 * (double)done + 1) n = 2.0 * (double)done + 1;
    if (limit > 0 && per_sample > 0 && !fixed) {
        double left = (limit - elapsed) / per_sample;
        if (n > left) n = left;
    }
    if (target && done < target && n > (double)(target - done)) n = (double)(target - done);
    if (n < 1) n = 1;
    if (n > 65536) n = 65536;
    return (uint32_t)n;
}

/* The image's estimated error now (into img, with its variance plane): 0, or -1 when there is none
 * (fewer than 2 spp) or the read failed (err set, *failed 1). */
static int loop_estimate(SnRenderer *r, SnImage *img, SnEstimate *e, int *failed, char *err, size_t errlen)
{
    if (!img || !img->var || r->spp_done < 2) return -1;
    if (sn_renderer_read(r, img, err, errlen)) {
        *failed = 1;
        return -1;
    }
    return sn_estimate(img, e);
}

/* The estimate the progress line shows: from SN_TARGET_MIN_SPP on (below it a few lucky samples
 * make it look converged: the spp from which it is trusted to stop a render), taken every 0.5 s
 * but at most 5% of the time: each costs a read-back of the sums and a pass over the image (~30 ms
 * at 640x480 on 2 cores: every 0.6 s; ~1 s at 4096x4096: every 20 s). One older than a second is
 * shown with the spp it was taken at (progress.h). */
#define SN_ESTIMATE_EVERY 0.5
#define SN_ESTIMATE_SHARE 0.05

/* One function with one pass a turn: (1) this process's own stop, (2) the pass and what it
 * learns (time per sample, the estimate, the target error), (3) the hook's word, (4) progress
 * and snapshots. A per-pixel sample count (adaptive sampling) would plan and launch in (2). */
int sn_render_loop(const SnLoop *l, SnLoopEnd *end, char *err, size_t errlen)
{
    SnRenderer *r = l->r;
    const SnRenderArgs *a = l->a;
    *end = (SnLoopEnd){SN_STOP_SPP, 0, 0, 0, 0};
    int estimating = l->img && l->img->var;
    SnAdaptive ad, *adaptive = l->adaptive; /* an MPI rank's, planned by the job */
    if (r->pixel_spp && !adaptive) { /* adaptive sampling: rounds of per-pixel counts, the target a mean */
        if (sn_adaptive_init(&ad, r, l->open_ended ? 0 : l->target, 0, 1, err, errlen)) return -1;
        adaptive = &ad;
    }
    /* the target's checks: at fixed spp, or at the end of each adaptive round */
    uint64_t next_check = a->target_error > 0 && estimating && !adaptive ? sn_target_next_check(r->spp_done) : 0;
    SnProgress prog;
    sn_progress_start(&prog, l->progress, l->progress_target, a->seconds, (double)r->width * r->height);
    double t0 = sn_now(), last_snap = t0, last_est = t0, est_cost = 0, per_sample = 0;
    int status = 0, announced = 0;
    for (;;) {
        /* (1) this process's own stop */
        double elapsed = sn_now() - t0;
        int stop = SN_GO_ON, passed = 0;
        if (sn_interrupted)
            stop = SN_STOP_SIGNAL;
        else if (adaptive ? sn_adaptive_done(adaptive, r) : !l->open_ended && r->spp_done >= l->target)
            /* adaptive and open-ended: done only when no sample index is left; short of the
             * target's samples: a pixel's next ones would have passed the last index */
            stop = adaptive == &ad && (l->open_ended || r->samples_done < l->target * (uint64_t)r->width * r->height)
                       ? SN_STOP_INDICES
                       : SN_STOP_SPP;
        else if (a->seconds > 0 && elapsed >= a->seconds)
            stop = SN_STOP_TIME;
        /* (2) a pass */
        SnEstimate e;
        int have = 0;
        if (stop == SN_GO_ON) {
            uint32_t n = sn_next_samples(r, l->open_ended ? 0 : l->target, a->seconds, elapsed, per_sample,
                                         a->samples_per_launch);
            if (next_check && n > next_check - r->spp_done) n = (uint32_t)(next_check - r->spp_done);
            if (!announced) {
                sn_announce("render");
                announced = 1;
            }
            double p0 = sn_now();
            uint64_t before = r->samples_done;
            int round_ended = 0;
            int failed = (adaptive ? sn_adaptive_pass(adaptive, r, n, &round_ended, err, errlen)
                                   : sn_renderer_pass(r, n, err, errlen)) != 0;
            if (announced == 1) { /* the first launch finished the compile: its handlers out again */
                sn_signals_reassert();
                announced = 2;
            }
            passed = 1;
            double traced = (double)(r->samples_done - before) / ((double)r->width * r->height); /* a pixel */
            if (!failed && traced > 0) per_sample = (sn_now() - p0) / traced;
            int check = next_check ? r->spp_done == next_check : adaptive && round_ended && a->target_error > 0;
            if (!failed && check && estimating) { /* the target's check: at a fixed spp, or a round's end */
                have = loop_estimate(r, l->img, &e, &failed, err, errlen) == 0;
                if (next_check) next_check = sn_target_next_check(r->spp_done);
            } else if (!failed && estimating && (!a->quiet || a->stats) && sn_renderer_spp(r) >= SN_TARGET_MIN_SPP &&
                       sn_now() - last_est >= SN_ESTIMATE_EVERY && sn_now() - last_est >= est_cost / SN_ESTIMATE_SHARE) {
                double e0 = sn_now();
                have = loop_estimate(r, l->img, &e, &failed, err, errlen) == 0;
                est_cost = sn_now() - e0;
            }
            if (failed) {
                status = -1;
                stop = SN_STOP_FAILED;
                passed = 0;
            }
            if (have) {
                last_est = sn_now();
                end->has_est = 1;
                end->est_rmse = e.rmse;
                end->est_relmse = e.relmse;
                if (sn_renderer_spp(r) >= SN_TARGET_MIN_SPP)
                    sn_progress_estimate(&prog, e.rmse, e.relmse, sn_renderer_spp(r), sn_now() - t0);
            }
            if (have && a->target_error > 0 && sn_renderer_spp(r) >= SN_TARGET_MIN_SPP && e.relmse <= a->target_error)
                stop = SN_STOP_TARGET;
        }
        /* (3) the hook: the job's word under MPI, a reference's snapshots */
        elapsed = sn_now() - t0;
        uint64_t shown = sn_renderer_spp(r);
        int show = passed;
        if (l->hook) {
            uint64_t given = UINT64_MAX;
            stop = l->hook(l->user, r, elapsed, stop, &given);
            if (given != UINT64_MAX) {
                shown = given;
                show = 1;
            }
        }
        /* (4) progress (the summary has the rest after a signal), snapshots */
        if (show && !sn_interrupted) sn_progress_update(&prog, shown, elapsed);
        if (passed && stop == SN_GO_ON) sn_display_pass(l->display, r, have ? l->img : NULL);
        if (stop != SN_GO_ON) {
            end->stop = stop;
            break;
        }
        if (a->snapshot_every > 0 && l->out && sn_now() - last_snap >= a->snapshot_every) {
            if (sn_write_render(r, l->set, a, l->out, l->img, elapsed, NULL, err, errlen)) {
                status = -1;
                end->stop = SN_STOP_FAILED;
                break;
            }
            last_snap = sn_now();
        }
    }
    sn_progress_end(&prog);
    end->seconds = sn_now() - t0;
    if (adaptive && adaptive != l->adaptive) sn_adaptive_free(adaptive);
    return status;
}

/* ---- --stats ---------------------------------------------------------------------------- */

const char *sn_stop_name(int stop)
{
    static const char *const names[] = {"spp", "time", "target error", "signal"};
    if (stop == SN_STOP_INDICES) return "sample index limit";
    return stop >= 0 && stop < (int)(sizeof names / sizeof *names) ? names[stop] : NULL;
}

double sn_peak_rss_bytes(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_maxrss * 1024.0; /* kilobytes on Linux */
}

void sn_stats_of(SnRenderer *r, const SnCl *cl, const SnLoopEnd *end, SnStats *st)
{
    char err[512];
    memset(st, 0, sizeof *st);
    st->spp = r->spp_done;
    st->samples = r->samples_done;
    st->width = r->width;
    st->height = r->height;
    st->lanes = r->lanes;
    st->seconds = end->seconds;
    st->kernel_seconds = r->kernel_seconds;
    st->build_seconds = r->build_seconds;
    st->device = cl->name;
    st->options = r->options;
    st->stop = sn_stop_name(end->stop);
    if (sn_renderer_nonfinite(r, &st->nonfinite, err, sizeof err)) st->nonfinite = 0;
    if (sn_renderer_rays(r, &st->segments, &st->shadow, err, sizeof err)) st->segments = st->shadow = 0;
    if (sn_renderer_lane_slots(r, &st->lane_slots, err, sizeof err)) st->lane_slots = 0;
    st->bvh = r->bvh_nodes_n > 0;
    st->bvh_nodes = r->bvh_nodes_n;
    st->bvh_leaves = r->bvh_leaves;
    st->bvh_depth = r->bvh_depth;
    st->bvh_sah = r->bvh_sah;
    st->bvh_build_seconds = r->bvh_build_seconds;
    if (sn_renderer_traversal(r, &st->node_visits, &st->node_lanes, &st->prim_tests, err, sizeof err))
        st->node_visits = st->node_lanes = st->prim_tests = 0;
    st->has_est = end->has_est;
    st->est_rmse = end->est_rmse;
    st->est_relmse = end->est_relmse;
    st->device_bytes = r->device_bytes;
    st->bytes_per_pixel = sn_renderer_bytes_per_pixel(r->use_double);
    st->peak_rss_bytes = sn_peak_rss_bytes();
    st->ranks = 1;
}

static json_t *number_or_null(int known, double v)
{
    return known ? json_real(v) : json_null();
}

void sn_stats_print(const SnStats *st, int format)
{
    double ks = st->kernel_seconds > 0 ? st->kernel_seconds : 1e-9;
    double rays = (double)st->segments / ks, all_rays = (double)(st->segments + st->shadow) / ks;
    double occupancy = st->lane_slots ? (double)st->segments / (double)st->lane_slots : 0.0;
    if (format == SN_STATS_JSON) {
        json_t *o = json_object();
        double px = (double)st->width * st->height;
        json_object_set_new(o, "spp", json_integer((json_int_t)st->spp));
        json_object_set_new(o, "width", json_integer(st->width));
        json_object_set_new(o, "height", json_integer(st->height));
        json_object_set_new(o, "seconds", json_real(st->seconds));
        json_object_set_new(o, "mean_spp", json_real((double)st->samples / px));
        json_object_set_new(o, "samples_per_s", json_real((double)st->samples / (st->seconds > 0 ? st->seconds : 1e-9)));
        json_object_set_new(o, "stopped_by", st->stop ? json_string(st->stop) : json_null());
        if (st->has_exit) {
            json_object_set_new(o, "exit_code", json_integer(st->exit_code));
            json_object_set_new(o, "error", st->error && st->error[0] ? json_string(st->error) : json_null());
        }
        json_object_set_new(o, "nonfinite", json_integer((json_int_t)st->nonfinite));
        json_object_set_new(o, "kernel_seconds", json_real(st->kernel_seconds));
        json_object_set_new(o, "build_seconds", json_real(st->build_seconds));
        json_object_set_new(o, "device", json_string(st->device ? st->device : ""));
        json_object_set_new(o, "options", json_string(st->options ? st->options : ""));
        json_object_set_new(o, "path_segments", json_integer((json_int_t)st->segments));
        json_object_set_new(o, "shadow_rays", json_integer((json_int_t)st->shadow));
        json_object_set_new(o, "rays_per_s", json_real(rays));
        json_object_set_new(o, "rays_with_shadow_per_s", json_real(all_rays));
        json_object_set_new(o, "lanes", json_integer(st->lanes));
        json_object_set_new(o, "lane_slots", json_integer((json_int_t)st->lane_slots));
        json_object_set_new(o, "lane_occupancy", json_real(occupancy));
        json_object_set_new(o, "est_rmse", number_or_null(st->has_est, st->est_rmse));
        json_object_set_new(o, "est_relmse", number_or_null(st->has_est, st->est_relmse));
        json_object_set_new(o, "device_bytes", json_integer((json_int_t)st->device_bytes));
        json_object_set_new(o, "bytes_per_pixel", json_integer((json_int_t)st->bytes_per_pixel));
        json_object_set_new(o, "peak_host_rss_bytes", json_integer((json_int_t)st->peak_rss_bytes));
        json_object_set_new(o, "ranks", json_integer(st->ranks));
        json_object_set_new(o, "opencl_threads_per_rank",
                            st->threads_per_rank > 0 ? json_integer(st->threads_per_rank) : json_null());
        json_object_set_new(o, "accel", json_string(st->bvh ? "bvh" : "flat"));
        json_object_set_new(o, "bvh_nodes", json_integer((json_int_t)st->bvh_nodes));
        json_object_set_new(o, "bvh_leaves", json_integer((json_int_t)st->bvh_leaves));
        json_object_set_new(o, "bvh_depth", json_integer(st->bvh_depth));
        json_object_set_new(o, "bvh_sah_cost", json_real(st->bvh_sah));
        json_object_set_new(o, "bvh_build_seconds", json_real(st->bvh_build_seconds));
        json_object_set_new(o, "node_visits", json_integer((json_int_t)st->node_visits));
        json_object_set_new(o, "node_visit_lanes", json_integer((json_int_t)st->node_lanes));
        json_object_set_new(o, "bvh_prim_tests", json_integer((json_int_t)st->prim_tests));
        char *text = json_dumps(o, JSON_COMPACT | JSON_PRESERVE_ORDER);
        json_decref(o);
        if (text) fprintf(stderr, "%s\n", text);
        free(text);
        return;
    }
    fprintf(stderr, "stats: spp %llu, non-finite samples %llu, kernel %.3f s of %.3f s, build %.3f s, device %s, "
            "options:%s\n", (unsigned long long)st->spp, (unsigned long long)st->nonfinite, st->kernel_seconds,
            st->seconds, st->build_seconds, st->device, st->options);
    fprintf(stderr, "rays: %llu path segments, %llu shadow rays; %.3f Mrays/s of kernel time (%.3f with shadow rays)\n",
            (unsigned long long)st->segments, (unsigned long long)st->shadow, rays / 1e6, all_rays / 1e6);
    fprintf(stderr, "lanes: %d wide, %llu slots, occupancy %.1f%%\n", st->lanes, (unsigned long long)st->lane_slots,
            st->lane_slots ? 100.0 * (double)st->segments / (double)st->lane_slots : 0.0);
    if (st->bvh) {
        double traced = (double)(st->segments + st->shadow);
        fprintf(stderr, "bvh: %zu nodes, %zu leaves, depth %d, SAH cost %.1f, built in %.3f s; %llu node visits (%.1f a "
                "ray), %.1f%% of the lanes entering each, %.1f primitive solves a ray\n", st->bvh_nodes, st->bvh_leaves,
                st->bvh_depth, st->bvh_sah, st->bvh_build_seconds, (unsigned long long)st->node_visits,
                traced > 0 ? (double)st->node_visits / traced * st->lanes : 0.0,
                st->node_visits ? 100.0 * (double)st->node_lanes / ((double)st->node_visits * st->lanes) : 0.0,
                traced > 0 ? (double)st->prim_tests / traced * st->lanes : 0.0);
    }
    if (st->has_est)
        fprintf(stderr, "estimate: RMSE %.6g, relMSE %.6g (sample variance of each pixel's mean; relMSE over "
                "the neighbours' mean)\n", st->est_rmse, st->est_relmse);
    fprintf(stderr, "memory: device %.1f MiB (%zu bytes/pixel for the image), peak host RSS %.1f MiB\n",
            (double)st->device_bytes / 1048576.0, st->bytes_per_pixel, st->peak_rss_bytes / 1048576.0);
    if (st->ranks > 1 || st->threads_per_rank > 0)
        fprintf(stderr, "mpi: %d rank%s, %ld OpenCL threads per rank (kernel time, rays and lane slots summed over the "
                "ranks; device memory a rank's, host RSS the largest rank's)\n", st->ranks, st->ranks == 1 ? "" : "s",
                st->threads_per_rank);
}

void sn_stats_print_failure(int exit_code, const char *error)
{
    json_t *o = json_object();
    json_object_set_new(o, "exit_code", json_integer(exit_code));
    json_object_set_new(o, "error", json_string(error));
    json_object_set_new(o, "stopped_by", json_null());
    char *text = json_dumps(o, JSON_COMPACT | JSON_PRESERVE_ORDER);
    json_decref(o);
    if (text) fprintf(stderr, "%s\n", text);
    free(text);
}
