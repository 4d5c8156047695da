/* session.h — a render session: what the commands that render share, so that no command file
 * needs another. The command line (one option table, each option marked with the commands that
 * take it), the settings in effect and the identity they give the image, the output path rule, the
 * checks before a render, the pass planner and the render loop with its pass hook (one process,
 * a reference and an MPI rank all run it), the image files and the --stats report.
 *
 * Fallible functions return 0, or -1 with a one-line message: in err, or already printed for the
 * usage checks (which print "snell COMMAND: ..."; other messages print as "snell: ..."). */
#ifndef SNELL_SESSION_H
#define SNELL_SESSION_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "cmd_util.h"
#include "render.h"
#include "scene.h"

/* ---- the command line ------------------------------------------------------------------- */

/* The commands, each a bit of an option's mask in the table (session.c). */
enum {
    SN_CMD_RENDER = 1 << 0,
    SN_CMD_REFERENCE = 1 << 1,
    SN_CMD_CONVERGE = 1 << 2,
    SN_CMD_INFO = 1 << 3,
    SN_CMD_MERGE = 1 << 4,
    SN_CMD_COMPARE = 1 << 5,
};

enum { SN_INTEGRATOR_AUTO, SN_INTEGRATOR_PATH, SN_INTEGRATOR_NEE };
enum { SN_ACCEL_AUTO, SN_ACCEL_FLAT, SN_ACCEL_BVH }; /* --accel */
enum { SN_STATS_OFF, SN_STATS_TEXT, SN_STATS_JSON }; /* --stats, --stats=json */

typedef struct {
    const char *scene, *output, *png, *kernels;
    double exposure, seconds, snapshot_every;
    int exposure_set;  /* --exposure was given (it only changes the --png preview) */
    uint64_t spp;      /* 0: the scene's */
    int width, height; /* 0: the scene's */
    long long seed;    /* -1: the scene's */
    int max_depth;     /* 0: the scene's */
    int device;
    int use_double, no_specialize, quiet;
    int stats;                   /* SN_STATS_* */
    uint32_t samples_per_launch; /* 0: tuned */
    int integrator;              /* SN_INTEGRATOR_* */
    int sampler;                 /* --sampler: SN_SAMPLER_* (-1: the scene's render.sampler) */
    uint64_t sample_offset;      /* --sample-offset: the first sample index (default 0) */
    int lanes;                   /* --lanes: SN_LANES (0: by device) */
    int accel;                   /* --accel: SN_ACCEL_* */
    double target_error;         /* --target-error: stop at this estimated relMSE (0: none) */
    int adaptive;                /* --adaptive: per-pixel sample counts by estimated error */
    const char *display;         /* --display-server HOST:PORT: stream the image to a viewer (NULL: none) */
    int help;                    /* -h, --help was given: print the command's help, nothing else */
} SnRenderArgs;

/* A command's own option beside the table's (converge's --csv, compare's --json): its long name
 * and whether it takes a value. */
typedef struct {
    const char *name;
    int takes_value;
} SnOwnOption;
/* Applies own option `which` (its index) with its value (NULL for flags): 0, or -1 after a usage
 * message. */
typedef int (*SnOwnOptionFn)(void *user, int which, const char *value);

/* Parses argv for `command` (its name in messages, and its SN_CMD_* bit): the table's options
 * for that command, then its own (own may be NULL). The defaults: the scene's settings, device 0,
 * and for reference double precision. With first NULL exactly one argument must follow, the
 * scene (a->scene); else *first is the index of the first argument, for the command to check.
 * 0 ok (a->help when --help came first, the rest unparsed), -1 after a usage message (exit 2). */
int sn_parse_command_line(int argc, char **argv, const char *command, unsigned mask, const SnOwnOption *own, int n_own,
                          SnOwnOptionFn own_fn, void *user, SnRenderArgs *a, int *first);

/* `snell render --help` (render's two files print it: one process, and a rank of an MPI job). */
void sn_render_usage(FILE *f);

/* ---- the settings in effect ------------------------------------------------------------- */

/* What a render takes effect with: the scene with the command line's overrides, the kernel
 * features (the scene's own, or all with --no-specialize, less next-event estimation with
 * --integrator path) and the identity of the image they make. */
typedef struct {
    SnScene scene;
    SnFeatures features;
    int use_double;
    /* What identifies the image in its header, and what `snell merge`, a resumed reference and the
     * ranks of an MPI job compare: the scene's hash, size and max depth, the seed, the precision
     * and the integrator as it takes effect; spp, sample ranges and seconds zero. Not what leaves
     * the image's bits alone (samples per launch, specialisation, lanes, MPI ranks). */
    SnImageMeta id;
} SnSettings;

/* Loads the scene and applies the overrides: -1 with err when the scene does not load. */
int sn_settings_load(const SnRenderArgs *a, SnSettings *set, char *err, size_t errlen);
void sn_settings_free(SnSettings *set);
/* The identity in words: "scene HASH-WxH-dD, integrator nee, seed 0, float". */
void sn_identity_text(const SnImageMeta *id, char *buf, size_t n);

/* ---- outputs ---------------------------------------------------------------------------- */

/* The file name in a path: what follows its last '/'. */
const char *sn_file_name(const char *path);
/* The EXR a command writes: -o, or the scene's base name (its file name less the extension) with
 * `suffix` (".exr"; reference "-ref.exr"), in the current directory. */
void sn_output_path(const SnRenderArgs *a, const char *suffix, char *out, size_t n);
/* Usage checks of a command's image outputs (out: the EXR, as it will be written, and --png)
 * before any work: neither is an input or the other, each named for its format; a warning for
 * --exposure without --png. 0, or -1 after the message. */
int sn_check_image_outputs(const char *command, const SnNamedPath *inputs, int n_in, const SnRenderArgs *a,
                           const char *out);
/* -1 with err when --sample-offset plus the spp would pass sample index 2^32 - 1. */
int sn_check_sample_range(const SnRenderArgs *a, const SnScene *s, char *err, size_t errlen);
/* Before a render, what can be known about writing its image: out and --png can be created (else
 * *code SN_EXIT_INPUT), their file systems have room for the largest files they can become and
 * img (when not NULL) is allocated at width x height with its variance plane, and with
 * --adaptive its sample counts, and with sobol (the effective sampler) its odd samples' means (else
 * *code SN_EXIT_SYSTEM). 0, or -1 with err and *code. */
int sn_outputs_ready(const SnRenderArgs *a, const char *out, int width, int height, int sobol, SnImage *img, int *code,
                     char *err, size_t errlen);
/* The header of the image a renderer holds: the identity, its spp, sample range and seconds. */
void sn_image_meta_for(const SnRenderer *r, const SnSettings *set, double seconds, SnImageMeta *m);
/* Writes the EXR (and the PNG preview with --png); with img->var and spp >= 2, the variance layer
 * and the header's estimates (computed here from img). */
int sn_write_image_files(const SnImage *img, const SnImageMeta *meta, const SnRenderArgs *a, const char *out, char *err,
                         size_t errlen);

/* --display-server for a render of set at its size (d NULL without the option): SN_EXIT_OK, or
 * after a one-line "snell COMMAND: ..." message the exit status: SN_EXIT_USAGE for an address that
 * does not resolve, SN_EXIT_SYSTEM when the frame or the sender cannot be had. */
struct SnDisplay;
int sn_open_display(const char *command, const SnRenderArgs *a, const SnSettings *set, struct SnDisplay **d);

/* Opens --device and builds the renderer for set there (with --kernels): 0, or -1 with err and
 * nothing left open. */
int sn_open_renderer(const SnRenderArgs *a, const SnSettings *set, SnCl *cl, SnRenderer *r, char *err, size_t errlen);

/* ---- the render loop -------------------------------------------------------------------- */

struct SnAdaptive; /* adaptive.h */

/* Why a render loop stopped (SN_STOP_HOOK: for a reason of the hook's own, a reference's failed
 * snapshot); SN_GO_ON: it has not. */
enum { SN_GO_ON = -1, SN_STOP_SPP, SN_STOP_TIME, SN_STOP_TARGET, SN_STOP_SIGNAL, SN_STOP_HOOK, SN_STOP_FAILED,
       SN_STOP_INDICES };
/* SN_STOP_INDICES: an adaptive render (one process) ran out of sample indices below 2^32 - 1 (a
 * large --sample-offset) before its mean spp reached the target, or, open-ended, at all. */

/* Called after each pass, and after each check that found this process done (stop: why it
 * would stop, else SN_GO_ON). Returns why the loop stops, or SN_GO_ON to go on: a process whose
 * own work is done then renders nothing and asks again (an MPI rank waits so for the others).
 * *shown (left alone: this process's spp) is the spp the progress bar shows. */
typedef int (*SnPassHook)(void *user, SnRenderer *r, double elapsed, int stop, uint64_t *shown);

/* A render loop: sn_loop_for's defaults, which a command may change before the run. */
typedef struct {
    SnRenderer *r;
    const SnSettings *set;
    const SnRenderArgs *a;  /* --seconds, --target-error, --snapshot-every, --samples-per-launch */
    int open_ended;         /* no spp target: the time or the target error stops it */
    uint64_t target;        /* else the spp this process renders (an MPI rank may have none) */
    const char *out;        /* --snapshot-every rewrites it (NULL: no snapshots, or the hook's) */
    SnImage *img;           /* at the render's size: for snapshots, and with img->var the estimates */
    int progress;           /* show progress */
    uint64_t progress_target; /* the spp it counts to (0: by time) */
    SnPassHook hook;        /* NULL: stop when this process would */
    void *user;
    struct SnAdaptive *adaptive; /* with per-pixel counts: the caller's (an MPI rank's, whose
                                    hook plans the rounds); NULL: the loop's own */
    struct SnDisplay *display;   /* --display-server: a frame after each pass when due (NULL: none) */
} SnLoop;

/* What a loop ends with: why it stopped, its seconds and its last estimate (has_est 0: none). */
typedef struct {
    int stop;
    double seconds;
    int has_est;
    double est_rmse, est_relmse;
} SnLoopEnd;

/* The loop of a one-process render of set: the scene's spp (none when --seconds or --target-error
 * is given without --spp), progress unless --quiet, no output, image or hook. */
SnLoop sn_loop_for(SnRenderer *r, const SnSettings *set, const SnRenderArgs *a);
/* Samples for the next launch: ~0.1 s (per-pixel counts: ~0.4 s) from the measured time per sample
 * (1 before any), growing at most 2x a launch, never past the spp target (0: none) or the time
 * limit (0: none); `fixed` (--samples-per-launch, 0: tuned) replaces the tuning, the target still
 * caps it. At most 65536. */
uint32_t sn_next_samples(const SnRenderer *r, uint64_t target, double limit, double elapsed, double per_sample,
                         uint32_t fixed);
/* Runs passes until the spp target, the time limit, the target error, a signal or the hook says
 * stop; with per-pixel counts (--adaptive) in adaptive.h's rounds, the target the mean spp. With
 * l->img->var it estimates the image's error: at most every 0.5 s for the progress bar, and with
 * --target-error at the fixed spp of sn_target_next_check (launches are cut to end there) or at
 * the end of each adaptive round. end gets why it stopped, the seconds and the last estimate. -1 with err when a launch,
 * read-back or snapshot failed (the accumulators are then unknown: write nothing more). */
int sn_render_loop(const SnLoop *l, SnLoopEnd *end, char *err, size_t errlen);
/* The image so far into img (allocated at the render's size), and to out (and --png); with end,
 * its estimate into end. */
int sn_write_render(SnRenderer *r, const SnSettings *set, const SnRenderArgs *a, const char *out, SnImage *img,
                    double seconds, SnLoopEnd *end, char *err, size_t errlen);

/* ---- --stats ---------------------------------------------------------------------------- */

/* What --stats reports, one process or a whole MPI job (counts summed over its ranks). */
typedef struct {
    uint64_t spp, nonfinite, segments, shadow, lane_slots; /* spp: per-pixel counts, the largest */
    uint64_t samples;                                     /* pixel samples in all */
    int width, height, lanes;
    double seconds, kernel_seconds, build_seconds; /* kernel: summed over the ranks */
    const char *device, *options, *stop;             /* stop: "spp", "time", ... (NULL: not known) */
    int has_est;
    double est_rmse, est_relmse;
    size_t device_bytes, bytes_per_pixel; /* a rank's device memory */
    double peak_rss_bytes;                /* the largest rank's peak host RSS */
    int ranks;                            /* 1: one process */
    long threads_per_rank;                /* OpenCL threads a rank (0: not set) */
    int bvh;                              /* rays traverse a BVH (else every ray tests every primitive) */
    size_t bvh_nodes, bvh_leaves;
    int bvh_depth;
    double bvh_sah, bvh_build_seconds;
    uint64_t node_visits, node_lanes, prim_tests; /* traversal: packet visits, x lanes entering them, leaf solves */
    int has_exit, exit_code;              /* the command's exit status (has_exit 0: not reported) */
    const char *error;                    /* with it, the failure's message (NULL: none) */
} SnStats;

/* The figures of a one-process render that ran on r (rays and lanes read from the device; a
 * failed read counts 0) and ended with end. */
void sn_stats_of(SnRenderer *r, const SnCl *cl, const SnLoopEnd *end, SnStats *st);
/* This process's peak resident set, in bytes. */
double sn_peak_rss_bytes(void);
/* "spp", "time", "target error", "signal", "sample index limit" (NULL for the others). */
const char *sn_stop_name(int stop);
/* Prints --stats to stderr: SN_STATS_TEXT as lines, SN_STATS_JSON as one JSON object on one line
 * (the same figures, in seconds, bytes and counts). */
void sn_stats_print(const SnStats *st, int format);
/* --stats=json of a run that failed or stopped before its statistics: {"exit_code": N, "error":
 * MESSAGE, "stopped_by": null}, one line on stderr. */
void sn_stats_print_failure(int exit_code, const char *error);

#endif
