/* cmd_render.c — `snell render`: scene file in, EXR (and PNG preview) out, progressively. */
#include "commands.h"

#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "adaptive.h"
#include "cmd_util.h"
#include "estimate.h"
#include "progress.h"
#include "render.h"
#include "util.h"

static void render_usage(FILE *f)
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
            "                            to their estimated relative error, in rounds of 1.5x the mean spp\n"
            "                            (--spp is then the mean; the EXR gets each pixel's count in its\n"
            "                            channel spp); the same bits whatever the launches or lanes\n"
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
            "      --no-specialize       build the all-features kernel instead of the scene's own\n"
            "      --lanes N             paths a work-item traces at once in SIMD lanes: 1, 4, 8 or 16\n"
            "                            (default 16 on a CPU device, 8 there with double, 1 on a GPU);\n"
            "                            the image is the same for every N\n"
            "      --stats               print render statistics (non-finite samples, timings)\n"
            "      --samples-per-launch N  fix the samples per launch (default: tuned to ~100 ms)\n"
            "      --kernels DIR         load kernel sources from DIR instead of the built-in copies\n"
            "  -q, --quiet               no progress and no summary\n"
            "  -h, --help                this help\n"
            "\n"
            "Ctrl-C (SIGINT), SIGTERM and SIGHUP finish the pass in flight, write the image so far (its\n"
            "true spp in the header) and exit 128 + the signal's number (130, 143, 129); the same signal\n"
            "again stops at once, leaving no partial file (the output keeps its last snapshot, if any).\n"
            "\n"
            "Under mpirun (Open MPI), every rank renders a disjoint range of the sample indices on its\n"
            "own OpenCL device and rank 0 writes the combined image: --spp is the job's total, split\n"
            "into contiguous blocks; with --seconds alone every rank renders for the time. A rank that\n"
            "fails makes every rank exit non-zero, and no image is written (docs/clusters.md).\n"
            "exit status: 0 ok, 1 bad input, 2 usage, 3 OpenCL or system failure, 130/143/129 stopped by\n"
            "SIGINT/SIGTERM/SIGHUP\n",
            SN_TARGET_MIN_SPP, SN_ADAPTIVE_START_SPP, SN_MAX_IMAGE_SIDE, SN_MAX_DEPTH);
}

void sn_render_output_path(const SnRenderArgs *a, char *out, size_t n)
{
    if (a->output) {
        snprintf(out, n, "%s", a->output);
        return;
    }
    /* the scene's base name with .exr, in the current directory */
    const char *scene = a->scene;
    const char *base = strrchr(scene, '/');
    base = base ? base + 1 : scene;
    const char *dot = strrchr(base, '.');
    size_t len = dot && dot != base ? (size_t)(dot - base) : strlen(base);
    snprintf(out, n, "%.*s.exr", (int)len, base);
}

int sn_check_render_outputs(const SnRenderArgs *a, const char *command, const char *out)
{
    const char *label = a->output ? "-o" : "the default output";
    const SnNamedPath in[] = {{"the scene", a->scene}}, outs[] = {{label, out}, {"--png", a->png}};
    char err[8400];
    if (sn_check_distinct_files(in, 1, outs, 2, err, sizeof err)) {
        fprintf(stderr, "snell %s: %s%s\n", command, err, a->output ? "" : " (choose the output with -o)");
        return SN_EXIT_USAGE;
    }
    if (sn_check_image_ext(command, label, out, "exr", "an OpenEXR image (a PNG preview is --png)")
        || (a->png && sn_check_image_ext(command, "--png", a->png, "png", "a PNG preview")))
        return SN_EXIT_USAGE;
    if (a->exposure_set && !a->png)
        fprintf(stderr, "snell %s: warning: --exposure has no effect without --png\n", command);
    return 0;
}

/* One choice among names: its index, or -1 after a usage message. */
static int option_choice(const char *command, const char *name, const char *value, const char *const *names, int n)
{
    for (int i = 0; i < n; ++i)
        if (strcmp(value, names[i]) == 0) return i;
    fprintf(stderr, "snell %s: --%s: expected %s or %s, got '%s'\n", command, name, names[0], names[1], value);
    return -1;
}

int sn_render_option(const char *command, const char *name, const char *value, SnRenderArgs *a)
{
    static const char *const precisions[] = {"float", "double"}, *const integrators[] = {"path", "nee"};
    double v = 0;
    /* options with a number: name, range, integer */
    static const struct { const char *name; double lo, hi; int integer; } nums[] = {
        {"exposure", -64, 64, 0}, {"spp", 1, SN_MAX_SPP, 1}, {"seconds", 1e-3, 1e9, 0},
        {"width", 1, SN_MAX_IMAGE_SIDE, 1}, {"height", 1, SN_MAX_IMAGE_SIDE, 1}, {"seed", 0, 4294967295.0, 1},
        {"sample-offset", 0, 4294967294.0, 1}, {"max-depth", 1, SN_MAX_DEPTH, 1}, {"device", 0, 1e6, 1},
        {"snapshot-every", 0.01, 1e9, 0}, {"samples-per-launch", 1, 1e6, 1}, {"lanes", 1, 16, 1},
        {"target-error", 1e-12, 1e6, 0}};
    for (size_t i = 0; i < sizeof nums / sizeof *nums; ++i)
        if (strcmp(name, nums[i].name) == 0) {
            if (sn_opt_number(command, name, value, nums[i].lo, nums[i].hi, nums[i].integer, &v)) return SN_EXIT_USAGE;
            break;
        }
    static const char *const paths[][2] = {{"output", "-o"}, {"png", "--png"}, {"kernels", "--kernels"}};
    for (size_t i = 0; i < sizeof paths / sizeof *paths; ++i)
        if (strcmp(name, paths[i][0]) == 0 && sn_opt_path(command, paths[i][1], value)) return SN_EXIT_USAGE;
    if (strcmp(name, "output") == 0) a->output = value;
    else if (strcmp(name, "png") == 0) a->png = value;
    else if (strcmp(name, "kernels") == 0) a->kernels = value;
    else if (strcmp(name, "exposure") == 0) {
        a->exposure = v;
        a->exposure_set = 1;
    }
    else if (strcmp(name, "spp") == 0) a->spp = (uint64_t)v;
    else if (strcmp(name, "seconds") == 0) a->seconds = v;
    else if (strcmp(name, "target-error") == 0) a->target_error = v;
    else if (strcmp(name, "width") == 0) a->width = (int)v;
    else if (strcmp(name, "height") == 0) a->height = (int)v;
    else if (strcmp(name, "seed") == 0) a->seed = (long long)v;
    else if (strcmp(name, "sample-offset") == 0) a->sample_offset = (uint64_t)v;
    else if (strcmp(name, "max-depth") == 0) a->max_depth = (int)v;
    else if (strcmp(name, "device") == 0) a->device = (int)v;
    else if (strcmp(name, "snapshot-every") == 0) a->snapshot_every = v;
    else if (strcmp(name, "samples-per-launch") == 0) a->samples_per_launch = (uint32_t)v;
    else if (strcmp(name, "lanes") == 0) {
        if (v != 1 && v != 4 && v != 8 && v != 16) {
            fprintf(stderr, "snell %s: --lanes: expected 1, 4, 8 or 16, got '%s'\n", command, value);
            return SN_EXIT_USAGE;
        }
        a->lanes = (int)v;
    }
    else if (strcmp(name, "precision") == 0) {
        int k = option_choice(command, name, value, precisions, 2);
        if (k < 0) return SN_EXIT_USAGE;
        a->use_double = k;
    } else if (strcmp(name, "integrator") == 0) {
        int k = option_choice(command, name, value, integrators, 2);
        if (k < 0) return SN_EXIT_USAGE;
        a->integrator = k == 0 ? SN_INTEGRATOR_PATH : SN_INTEGRATOR_NEE;
    } else if (strcmp(name, "no-specialize") == 0) a->no_specialize = 1;
    else if (strcmp(name, "stats") == 0) a->stats = 1;
    else if (strcmp(name, "adaptive") == 0) a->adaptive = 1;
    else if (strcmp(name, "quiet") == 0) a->quiet = 1;
    else return 1;
    return 0;
}

int sn_parse_render_args(int argc, char **argv, SnRenderArgs *a, const char *command)
{
    static const struct option opts[] = {
        {"output", required_argument, 0, 'o'}, {"png", required_argument, 0, 0}, {"exposure", required_argument, 0, 0},
        {"spp", required_argument, 0, 0}, {"seconds", required_argument, 0, 0}, {"width", required_argument, 0, 0},
        {"height", required_argument, 0, 0}, {"seed", required_argument, 0, 0}, {"max-depth", required_argument, 0, 0},
        {"device", required_argument, 0, 0}, {"snapshot-every", required_argument, 0, 0},
        {"precision", required_argument, 0, 0}, {"no-specialize", no_argument, 0, 0}, {"stats", no_argument, 0, 0},
        {"samples-per-launch", required_argument, 0, 0}, {"kernels", required_argument, 0, 0},
        {"integrator", required_argument, 0, 0}, {"sample-offset", required_argument, 0, 0},
        {"lanes", required_argument, 0, 0}, {"target-error", required_argument, 0, 0},
        {"adaptive", no_argument, 0, 0},
        {"quiet", no_argument, 0, 'q'}, {"help", no_argument, 0, 'h'}, {0, 0, 0, 0}};
    memset(a, 0, sizeof *a);
    a->seed = -1;
    a->device = 0;
    optind = 1;
    opterr = 0;
    int c, li = -1;
    while ((c = getopt_long(argc, argv, "o:qh", opts, &li)) != -1) {
        int rc;
        switch (c) {
        case 0:
            if ((rc = sn_render_option(command, opts[li].name, optarg, a))) return rc == 1 ? SN_EXIT_USAGE : rc;
            break;
        case 'o':
            if ((rc = sn_render_option(command, "output", optarg, a))) return rc;
            break;
        case 'q': a->quiet = 1; break;
        case 'h': render_usage(stdout); return -1;
        default:
            fprintf(stderr, "snell %s: unknown or incomplete option '%s' (see snell %s --help)\n", command,
                    argv[optind - 1], command);
            return SN_EXIT_USAGE;
        }
    }
    if (optind != argc - 1) {
        fprintf(stderr, "snell %s: expected one scene file (see snell %s --help)\n", command, command);
        return SN_EXIT_USAGE;
    }
    a->scene = argv[optind];
    return 0;
}

void sn_features_for(const SnRenderArgs *a, const SnScene *s, SnFeatures *f)
{
    if (a->no_specialize)
        sn_features_all(f);
    else
        sn_features_of_scene(s, f);
    if (a->integrator == SN_INTEGRATOR_PATH) f->on[SN_FEAT_NEE] = 0;
    f->lanes = a->lanes;
    f->per_pixel_counts = a->adaptive;
}

int sn_load_scene_for(const SnRenderArgs *a, SnScene *s, char *err, size_t errlen)
{
    if (sn_scene_load(a->scene, s, err, errlen)) return -1;
    if (a->width) s->width = a->width;
    if (a->height) s->height = a->height;
    if (a->seed >= 0) s->seed = (uint32_t)a->seed;
    if (a->max_depth) s->max_depth = a->max_depth;
    if (a->spp) s->spp = a->spp;
    return 0;
}

void sn_image_identity(const SnScene *s, const SnFeatures *f, int use_double, SnImageMeta *m)
{
    snprintf(m->scene, sizeof m->scene, "%016llx-%dx%d-d%d", (unsigned long long)s->hash, s->width, s->height,
             s->max_depth);
    m->seed = s->seed;
    snprintf(m->precision, sizeof m->precision, "%s", use_double ? "double" : "float");
    snprintf(m->integrator, sizeof m->integrator, "%s", sn_features_nee_effective(f, s) ? "nee" : "path");
    m->max_depth = (uint32_t)s->max_depth;
}

void sn_image_meta_for(const SnRenderer *r, const SnScene *s, const SnFeatures *f, double seconds, SnImageMeta *m)
{
    memset(m, 0, sizeof *m);
    sn_image_identity(s, f, r->use_double, m);
    m->spp = r->spp_done;
    m->sample_offset = r->sample_offset;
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
    if (meta->spp < 2) with.var = NULL;
    sn_estimate_into_meta(&with, m);
    int rc = sn_exr_write(out, &with, m, err, errlen);
    free(m);
    if (rc) return -1;
    return a->png && sn_png_write(a->png, img, a->exposure, err, errlen) ? -1 : 0;
}

/* The image so far into img (allocated at the render's size) and out to the files; its estimate
 * into end (when not NULL). */
static int write_outputs(SnRenderer *r, const SnScene *s, const SnFeatures *f, const SnRenderArgs *a, const char *out,
                         SnImage *img, double seconds, SnLoopEnd *end, char *err, size_t errlen)
{
    SnImageMeta meta;
    sn_image_meta_for(r, s, f, seconds, &meta);
    int rc = sn_renderer_read(r, img, err, errlen) || sn_write_image_files(img, &meta, a, out, err, errlen);
    SnEstimate e;
    if (!rc && end && img->var && r->spp_done >= 2 && sn_estimate(img, &e) == 0) {
        end->has_est = 1;
        end->est_rmse = e.rmse;
        end->est_relmse = e.relmse;
    }
    return rc ? -1 : 0;
}

int sn_render_outputs_ready(const SnRenderArgs *a, const char *out, int width, int height, SnImage *img, char *err,
                            size_t errlen)
{
    if (sn_check_writable(out, err, errlen) || (a->png && sn_check_writable(a->png, err, errlen))) return SN_EXIT_INPUT;
    const char *paths[2] = {out, a->png};
    const unsigned long long bytes[2] = {sn_exr_size_bound(width, height, a->adaptive), sn_png_size_bound(width, height)};
    if (sn_check_free_space(paths, bytes, 2, err, errlen)) return SN_EXIT_SYSTEM;
    if (img && sn_image_alloc(img, width, height)) {
        snprintf(err, errlen, "out of memory: the %dx%d image needs %.1f MiB of host memory", width, height,
                 (double)width * height * 6 * sizeof(float) / 1048576.0);
        return SN_EXIT_SYSTEM;
    }
    if (img && sn_image_alloc_var(img)) { /* the variance layer beside the image */
        sn_image_free(img);
        snprintf(err, errlen, "out of memory: the %dx%d image needs %.1f MiB of host memory", width, height,
                 (double)width * height * 6 * sizeof(float) / 1048576.0);
        return SN_EXIT_SYSTEM;
    }
    return 0;
}

/* Samples for the next launch: aim at ~0.1 s per launch from the measured time per sample, grow
 * at most 2x at a time, and stop at the spp target or the time limit. */
uint32_t sn_next_samples(const SnRenderer *r, uint64_t target, double limit, double elapsed, double per_sample,
                             uint32_t fixed)
{
    uint64_t done = sn_renderer_spp(r);
    double n = fixed ? fixed : (per_sample > 0 ? 0.1 / per_sample : 1);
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

/* The estimate is shown at most every 0.5 s, and at most 2% of the time: each costs a read-back
 * of the sums and a pass over the image (~30 ms at 640x480 on 2 cores). */
#define SN_ESTIMATE_EVERY 0.5
#define SN_ESTIMATE_SHARE 0.02

int sn_render_loop(SnRenderer *r, const SnScene *s, const SnFeatures *f, const SnRenderArgs *a, const char *out,
                   SnImage *img, double *seconds, SnPassHook hook, void *user, SnLoopEnd *end, char *err,
                   size_t errlen)
{
    int open_ended = (a->seconds > 0 || a->target_error > 0) && !a->spp;
    uint64_t target = open_ended ? 0 : s->spp;
    SnLoopEnd mine = {SN_STOP_SPP, 0, 0, 0};
    if (!end) end = &mine;
    *end = mine;
    int estimating = img && img->var;
    SnAdaptive ad, *adaptive = NULL;
    if (r->pixel_spp) { /* adaptive sampling: rounds of per-pixel counts */
        if (sn_adaptive_init(&ad, r, target, err, errlen)) return -1;
        adaptive = &ad;
    }
    /* the target's checks: at fixed spp, or at the end of each adaptive round */
    uint64_t next_check = a->target_error > 0 && estimating && !adaptive ? sn_target_next_check(r->spp_done) : 0;
    SnProgress prog;
    sn_progress_start(&prog, !a->quiet, target, a->seconds, (double)r->width * r->height);
    double t0 = sn_now(), last_snap = t0, last_est = t0, est_cost = 0, per_sample = 0;
    int status = 0;
    for (;;) {
        if (sn_interrupted) {
            end->stop = SN_STOP_SIGNAL;
            break;
        }
        double elapsed = sn_now() - t0;
        if (target && (adaptive ? sn_adaptive_done(adaptive, r) : r->spp_done >= target)) {
            end->stop = SN_STOP_SPP;
            break;
        }
        if (a->seconds > 0 && elapsed >= a->seconds) {
            end->stop = SN_STOP_TIME;
            break;
        }
        uint32_t n = sn_next_samples(r, target, a->seconds, elapsed, per_sample, a->samples_per_launch);
        if (next_check && n > next_check - r->spp_done) n = (uint32_t)(next_check - r->spp_done);
        double p0 = sn_now();
        uint64_t before = r->samples_done;
        int round_ended = 0;
        if (adaptive ? sn_adaptive_pass(adaptive, r, n, &round_ended, err, errlen)
                     : sn_renderer_pass(r, n, err, errlen)) {
            status = -1;
            end->stop = SN_STOP_FAILED;
            break;
        }
        double dt = sn_now() - p0;
        double traced = (double)(r->samples_done - before) / ((double)r->width * r->height);
        per_sample = traced > 0 ? dt / traced : per_sample;
        SnEstimate e;
        int failed = 0, have = 0;
        if ((next_check && r->spp_done == next_check) || (adaptive && round_ended && a->target_error > 0 && estimating)) {
            /* the target's check, at a fixed spp */
            have = loop_estimate(r, img, &e, &failed, err, errlen) == 0;
            if (next_check) next_check = sn_target_next_check(r->spp_done);
        } else if (estimating && (!a->quiet || a->stats) && sn_now() - last_est >= SN_ESTIMATE_EVERY &&
                   sn_now() - last_est >= est_cost / SN_ESTIMATE_SHARE) {
            double e0 = sn_now();
            have = loop_estimate(r, img, &e, &failed, err, errlen) == 0;
            est_cost = sn_now() - e0;
        }
        if (failed) {
            status = -1;
            end->stop = SN_STOP_FAILED;
            break;
        }
        if (have) {
            last_est = sn_now();
            end->has_est = 1;
            end->est_rmse = e.rmse;
            end->est_relmse = e.relmse;
            sn_progress_estimate(&prog, e.rmse, e.relmse);
        }
        elapsed = sn_now() - t0;
        if (!sn_interrupted) sn_progress_update(&prog, sn_renderer_spp(r), elapsed); /* the summary has the rest */
        if (have && a->target_error > 0 && sn_renderer_spp(r) >= SN_TARGET_MIN_SPP && e.relmse <= a->target_error) {
            end->stop = SN_STOP_TARGET;
            break;
        }
        if (hook && hook(user, r, elapsed)) {
            end->stop = SN_STOP_HOOK;
            break;
        }
        if (a->snapshot_every > 0 && out && sn_now() - last_snap >= a->snapshot_every) {
            if (write_outputs(r, s, f, a, out, img, elapsed, NULL, err, errlen)) {
                status = -1;
                end->stop = SN_STOP_FAILED;
                break;
            }
            last_snap = sn_now();
        }
    }
    sn_progress_end(&prog);
    *seconds = sn_now() - t0;
    if (adaptive) sn_adaptive_free(adaptive);
    return status;
}

/* The first of the variables that is set, as an integer (-1: none set). */
static int env_int(const char *const *names, const char **which)
{
    for (; *names; ++names) {
        const char *v = getenv(*names);
        if (v && *v) {
            if (which) *which = *names;
            return atoi(v);
        }
    }
    return -1;
}

int sn_mpi_launched(int *size, int *rank)
{
    /* Open MPI's mpirun sets OMPI_COMM_WORLD_*; PMI launchers (MPICH's hydra, srun) PMI_RANK and
     * PMI_SIZE; PMIx ones (prterun, srun --mpi=pmix) PMIX_RANK, and the job size only through
     * the PMIx server (Slurm also says SLURM_STEP_NUM_TASKS). */
    static const char *const sizes[] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_STEP_NUM_TASKS", NULL};
    static const char *const ranks[] = {"OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK", NULL};
    static const char *const launched[] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "PMI_RANK", NULL};
    int n = env_int(sizes, NULL), r = env_int(ranks, NULL);
    *size = n > 0 ? n : 0;
    *rank = r;
    return env_int(launched, NULL) >= 0;
}

int sn_mpi_alone(char *err, size_t errlen)
{
    int size, rank;
    if (!sn_mpi_launched(&size, &rank) || size == 1) return 0;
    static const char *const ranks[] = {"OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK", NULL};
    const char *var = "a launcher variable";
    env_int(ranks, &var);
    if (size > 1)
        snprintf(err, errlen, "started as one of %d MPI ranks, but this snell was built without MPI: every rank would "
                 "render and write the same file (rebuild with libopenmpi-dev installed and -DSNELL_WITH_MPI=ON)", size);
    else /* a PMIx launcher says the size only to an MPI library: it cannot be known to be 1 */
        snprintf(err, errlen, "started by an MPI launcher (%s) that does not say the job's size, and this snell was "
                 "built without MPI: each rank would render and write the same file (rebuild with libopenmpi-dev "
                 "installed and -DSNELL_WITH_MPI=ON, or run snell without the launcher)", var);
    return rank <= 0 ? -1 : -2;
}

int sn_check_sample_range(const SnRenderArgs *a, const SnScene *s, char *err, size_t errlen)
{
    uint64_t spp = a->seconds > 0 && !a->spp ? 1 : s->spp;
    if (a->sample_offset + spp > 0xffffffffull) {
        snprintf(err, errlen, "--sample-offset %llu with %llu spp would pass sample index 2^32 - 1",
                 (unsigned long long)a->sample_offset, (unsigned long long)spp);
        return -1;
    }
    return 0;
}

int sn_cmd_render(int argc, char **argv)
{
#ifdef SNELL_WITH_MPI
    int job_size, job_rank;
    if (sn_mpi_launched(&job_size, &job_rank)) return sn_render_mpi(argc, argv);
#else
    char why[512];
    int alone = sn_mpi_alone(why, sizeof why);
    if (alone) {
        if (alone == -1) fprintf(stderr, "snell: %s\n", why); /* rank 0 (or unknown) says it, once */
        return SN_EXIT_SYSTEM;
    }
#endif
    SnRenderArgs a;
    int rc = sn_parse_render_args(argc, argv, &a, "render");
    if (rc) return rc < 0 ? SN_EXIT_OK : rc;
    char err[1024], out[4096];
    sn_render_output_path(&a, out, sizeof out);
    if ((rc = sn_check_render_outputs(&a, "render", out))) return rc;
    SnScene s;
    if (sn_load_scene_for(&a, &s, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    int status = SN_EXIT_OK, have_cl = 0, have_r = 0;
    SnImage img = {0};
    SnFeatures f;
    SnCl cl;
    SnRenderer r;
    if (sn_check_sample_range(&a, &s, err, sizeof err)) {
        fprintf(stderr, "snell render: %s\n", err);
        status = SN_EXIT_USAGE;
        goto done;
    }
    /* what can be known before the render: the outputs can be written and have room, and the host
     * image to write them from is allocated */
    if ((status = sn_render_outputs_ready(&a, out, s.width, s.height, &img, err, sizeof err))) {
        fprintf(stderr, "snell: %s\n", err);
        goto done;
    }
    if (a.adaptive && sn_image_alloc_spp(&img)) {
        fprintf(stderr, "snell: out of memory: the %dx%d image's sample counts\n", s.width, s.height);
        status = SN_EXIT_SYSTEM;
        goto done;
    }
    sn_features_for(&a, &s, &f);
    if (sn_cl_open(a.device, &cl, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
        goto done;
    }
    have_cl = 1;
    if (sn_renderer_init(&r, &cl, &s, &f, a.use_double, a.kernels, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
        goto done;
    }
    have_r = 1;
    r.sample_offset = a.sample_offset;
    char note[8400];
    snprintf(note, sizeof note, "finishing the pass in flight, then writing %s%s%s (the same signal again stops at once)",
             out, a.png ? " and " : "", a.png ? a.png : "");
    sn_catch_signals(note);
    double seconds = 0;
    /* a failed launch leaves the accumulators unknown: nothing more is written */
    SnLoopEnd end;
    if (sn_render_loop(&r, &s, &f, &a, out, &img, &seconds, NULL, NULL, &end, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
    } else if (r.spp_done > 0 && write_outputs(&r, &s, &f, &a, out, &img, seconds, &end, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
    }
    uint64_t nonfinite = 0;
    if (sn_renderer_nonfinite(&r, &nonfinite, err, sizeof err)) nonfinite = 0;
    if (status == SN_EXIT_OK && !a.quiet && r.spp_done > 0) {
        double ms = (double)r.samples_done / (seconds > 0 ? seconds : 1e-9) / 1e6;
        char spp[96];
        snprintf(spp, sizeof spp, "%llu spp", (unsigned long long)r.spp_done);
        if (r.pixel_spp)
            snprintf(spp, sizeof spp, "%.1f spp a pixel on average (adaptive, at most %llu)",
                     (double)r.samples_done / ((double)r.width * r.height), (unsigned long long)r.spp_done);
        static const char *const why[] = {"spp", "time", "target error", "signal", "", ""};
        char est[160] = "";
        if (end.has_est)
            snprintf(est, sizeof est, ", est. RMSE %.4g relMSE %.4g", end.est_rmse, end.est_relmse);
        fprintf(stderr, "%s %s at %dx%d in %.2f s (%.2f Msamples/s, kernel build %.2f s%s; stopped by %s) -> "
                "%s%s%s\n", sn_interrupted ? "interrupted after" : "rendered", spp, r.width,
                r.height, seconds, ms, r.build_seconds, est, why[end.stop], out, a.png ? ", " : "", a.png ? a.png : "");
    }
    if (a.stats) {
        struct rusage ru;
        getrusage(RUSAGE_SELF, &ru);
        fprintf(stderr,
                "stats: spp %llu, non-finite samples %llu, kernel %.3f s of %.3f s, build %.3f s, device %s, "
                "options:%s\n",
                (unsigned long long)r.spp_done, (unsigned long long)nonfinite, r.kernel_seconds, seconds,
                r.build_seconds, cl.name, r.options);
        uint64_t segments = 0, shadow = 0;
        if (sn_renderer_rays(&r, &segments, &shadow, err, sizeof err)) segments = shadow = 0;
        double ks = r.kernel_seconds > 0 ? r.kernel_seconds : 1e-9;
        fprintf(stderr, "rays: %llu path segments, %llu shadow rays; %.3f Mrays/s of kernel time (%.3f with shadow rays)\n",
                (unsigned long long)segments, (unsigned long long)shadow, (double)segments / ks / 1e6,
                (double)(segments + shadow) / ks / 1e6);
        uint64_t slots = 0;
        if (sn_renderer_lane_slots(&r, &slots, err, sizeof err)) slots = 0;
        fprintf(stderr, "lanes: %d wide, %llu slots, occupancy %.1f%%\n", r.lanes, (unsigned long long)slots,
                slots ? 100.0 * (double)segments / (double)slots : 0.0);
        if (end.has_est)
            fprintf(stderr, "estimate: RMSE %.6g, relMSE %.6g (sample variance of each pixel's mean; relMSE over "
                    "the neighbours' mean)\n", end.est_rmse, end.est_relmse);
        fprintf(stderr, "memory: device %.1f MiB (%zu bytes/pixel for the image), peak host RSS %.1f MiB\n",
                (double)r.device_bytes / 1048576.0, sn_renderer_bytes_per_pixel(r.use_double),
                (double)ru.ru_maxrss / 1024.0);
    }
    if (nonfinite && !a.quiet)
        fprintf(stderr, "snell: warning: %llu non-finite samples were dropped\n", (unsigned long long)nonfinite);
    if (status == SN_EXIT_OK && sn_interrupted) status = SN_EXIT_SIGNAL(sn_interrupted);
done:
    if (have_r) sn_renderer_free(&r);
    if (have_cl) sn_cl_close(&cl);
    sn_image_free(&img);
    sn_scene_free(&s);
    return status;
}
