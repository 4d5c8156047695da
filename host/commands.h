/* commands.h — the snell subcommands and what they share (option parsing, the render loop). */
#ifndef SNELL_COMMANDS_H
#define SNELL_COMMANDS_H

#include <stdint.h>

#include "render.h"
#include "scene.h"

typedef struct {
    const char *scene, *output, *png, *kernels;
    double exposure, seconds, snapshot_every;
    int exposure_set;  /* --exposure was given (it only changes the --png preview) */
    uint64_t spp;      /* 0: the scene's */
    int width, height; /* 0: the scene's */
    long long seed;    /* -1: the scene's */
    int max_depth;     /* 0: the scene's */
    int device;
    int use_double, no_specialize, stats, quiet;
    uint32_t samples_per_launch; /* 0: tuned */
    int integrator;              /* SN_INTEGRATOR_* */
    uint64_t sample_offset;      /* --sample-offset: the first sample index (default 0) */
    int lanes;                   /* --lanes: SN_LANES (0: by device) */
    double target_error;         /* --target-error: stop at this estimated relMSE (0: none) */
    int adaptive;                /* --adaptive: per-pixel sample counts by estimated error */
} SnRenderArgs;

/* Why a render loop stopped. */
enum { SN_STOP_SPP, SN_STOP_TIME, SN_STOP_TARGET, SN_STOP_SIGNAL, SN_STOP_HOOK, SN_STOP_FAILED };

/* What a render loop ends with: why it stopped and the last estimate it made (has_est 0: none). */
typedef struct {
    int stop;
    int has_est;
    double est_rmse, est_relmse;
} SnLoopEnd;

enum { SN_INTEGRATOR_AUTO, SN_INTEGRATOR_PATH, SN_INTEGRATOR_NEE };

/* Called after each pass with the seconds elapsed; non-zero stops the loop. */
typedef int (*SnPassHook)(void *user, SnRenderer *r, double elapsed);

/* Applies one of the render options shared by render, reference and converge, by its long name
 * (value NULL for flags): 0 applied, 1 not such an option, SN_EXIT_USAGE after a usage message
 * for a bad value. Each command lists the options it accepts in its own getopt table. */
int sn_render_option(const char *command, const char *name, const char *value, SnRenderArgs *a);
/* 0 ok, -1 after printing --help, else an exit code (usage error already printed). */
int sn_parse_render_args(int argc, char **argv, SnRenderArgs *a, const char *command);
/* The kernel features for a render: the scene's own (or all with --no-specialize), less
 * next-event estimation when --integrator path asks for plain path tracing. */
void sn_features_for(const SnRenderArgs *a, const SnScene *s, SnFeatures *f);
/* Loads the scene and applies the command-line overrides. */
int sn_load_scene_for(const SnRenderArgs *a, SnScene *s, char *err, size_t errlen);
/* What identifies a render's image in its header (and what `snell merge`, a resumed reference and
 * the ranks of an MPI job compare): the scene's hash, size and max depth, the seed, the precision
 * and the integrator as it takes effect. Not what leaves the image's bits alone (samples per
 * launch, kernel specialisation, work-group size, the number of MPI ranks). */
void sn_image_identity(const SnScene *s, const SnFeatures *f, int use_double, SnImageMeta *m);
/* The header of the image a renderer holds: its identity, spp, sample range and seconds. */
void sn_image_meta_for(const SnRenderer *r, const SnScene *s, const SnFeatures *f, double seconds, SnImageMeta *m);
/* Runs passes until the spp target, the time limit, the target error, a signal or the hook says
 * stop; with out (and img, allocated at the render's size) writes --snapshot-every snapshots there.
 * With img->var allocated it estimates the image's error: at most every 0.5 s for the progress
 * bar, and with --target-error at the fixed spp of sn_target_next_check (launches are cut to
 * end there). end (NULL: not wanted) gets why it stopped and the last estimate. */
int sn_render_loop(SnRenderer *r, const SnScene *s, const SnFeatures *f, const SnRenderArgs *a, const char *out,
                   SnImage *img, double *seconds, SnPassHook hook, void *user, SnLoopEnd *end, char *err,
                   size_t errlen);
/* Before a render, what can be known about writing its image: out and --png can be created (else
 * SN_EXIT_INPUT), their file systems have room for the largest files they can become and img (when
 * not NULL) is allocated at width x height on the host (else SN_EXIT_SYSTEM); err says why. */
int sn_render_outputs_ready(const SnRenderArgs *a, const char *out, int width, int height, SnImage *img, char *err,
                            size_t errlen);

/* The EXR path of a render: -o, or the scene's base name with .exr in the current directory. */
void sn_render_output_path(const SnRenderArgs *a, char *out, size_t n);
/* Usage checks of a render's outputs (out: the EXR, as the command will write it), before any
 * work: formats by extension, no output the scene itself or the other output; a warning for
 * --exposure without --png. 0 ok, else SN_EXIT_USAGE after the message. */
int sn_check_render_outputs(const SnRenderArgs *a, const char *command, const char *out);
/* -1 with err when --sample-offset plus the spp would pass sample index 2^32 - 1. */
int sn_check_sample_range(const SnRenderArgs *a, const SnScene *s, char *err, size_t errlen);
/* Writes the EXR (and the PNG preview with --png); with img->var and spp >= 2, the variance layer
 * and the header's estimates (computed here from img). */
int sn_write_image_files(const SnImage *img, const SnImageMeta *meta, const SnRenderArgs *a, const char *out, char *err,
                         size_t errlen);
/* Samples for the next launch: ~0.1 s from the measured time per sample, growing at most 2x a
 * launch, never past the spp target (0: none) or the time limit (0: none). */
uint32_t sn_next_samples(const SnRenderer *r, uint64_t target, double limit, double elapsed, double per_sample,
                         uint32_t fixed);
/* Whether an MPI launcher (mpirun, srun, prterun) started this process; *size: the job size if the
 * environment says (else 0), *rank: this process's rank if it says (else -1). */
int sn_mpi_launched(int *size, int *rank);
/* For a build without MPI: 0 when this process may render on its own (no launcher, or a job of
 * one rank); else the reason in err and -1 on rank 0 (or an unknown rank: it prints it) or -2 on
 * the others. A job whose size the environment does not give (PMIx) cannot be known to be one. */
int sn_mpi_alone(char *err, size_t errlen);

int sn_cmd_render(int argc, char **argv);
/* `snell render` as one rank of an MPI job (cmd_render_mpi.c; only with SNELL_WITH_MPI). */
int sn_render_mpi(int argc, char **argv);
int sn_cmd_merge(int argc, char **argv);
int sn_cmd_devices(int argc, char **argv);
int sn_cmd_compare(int argc, char **argv);
int sn_cmd_reference(int argc, char **argv);
int sn_cmd_converge(int argc, char **argv);
int sn_cmd_info(int argc, char **argv);

#endif
