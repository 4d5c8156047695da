/* cmd_render_mpi.c — `snell render` as one rank of an MPI job: `mpirun -np N snell render ...`.
 *
 * Every rank loads the scene, opens its own OpenCL device and renders its own disjoint range of
 * the sample indices of the same counter-based random streams; rank 0 adds up the ranks' raw
 * per-pixel sums (MPI_Reduce, in strips) and writes the image, which is therefore the image one
 * process renders with the same seed and total spp, up to the order of the float additions.
 *
 * Sample ranges (K = --sample-offset, default 0):
 *   --spp S: contiguous blocks; rank r renders floor(S/N) samples (one more for the first S mod N
 *            ranks) from K + r*floor(S/N) + min(r, S mod N), so together they render K..K+S-1.
 *   --seconds T alone: rank r starts at K + r*B, B = floor((2^32 - 1 - K) / N), and renders for the
 *            time; any count fits in its block, and the header's snell:sampleRanges lists the
 *            N ranges (not one contiguous range; `snell merge` takes that).
 *
 * Agreement: after each pass the ranks add up (a non-blocking allreduce, waited for with short
 * sleeps so a waiting rank leaves its core to the OpenCL threads) how many failed, were
 * interrupted, ran out of time or still have samples to do, and their spp; all ranks stop after
 * the same pass. Set-up and the final combination end in a status check: rank 0 reports the
 * first failed rank's message and every rank exits with the same non-zero status, no image.
 *
 * Signals: on Ctrl-C, Open MPI's mpirun sends every rank SIGCONT, SIGTERM after its
 * odls_base_sigkill_timeout (1 s by default) and SIGKILL after as long again. SIGINT, SIGTERM and
 * SIGHUP (cmd_util.h, as without MPI) finish the pass in flight; then the image so far is combined
 * and written (exit 128 + the signal: 143 for mpirun's SIGTERM). When
 * a rank dies, mpirun sends the others the same sequence, but their collectives can no longer
 * complete: a rank that got SIGTERM and has waited half the kill timeout gives up at once — rank 0
 * saying so — and writes nothing. An image is written only when every rank's sums have arrived. */
#include <mpi.h>

#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "cmd_util.h"
#include "commands.h"
#include "estimate.h"
#include "merge.h"
#include "progress.h"
#include "render.h"
#include "util.h"

typedef struct {
    int rank, size;
    char host[64];
} Job;

/* ---- signals ----------------------------------------------------------------------------- */

/* The signals are cmd_util.h's, as in a one-process render: SIGINT, SIGTERM and SIGHUP finish the
 * pass in flight (every rank stops after the same pass), rank 0 writes the image so far, and the
 * ranks exit 128 + the signal most ranks got. */

/* Seconds a rank waits for the others after SIGTERM before it takes the job for dead: half the
 * time mpirun gives processes between SIGTERM and SIGKILL. */
static double term_grace(void)
{
    const char *t = getenv("OMPI_MCA_odls_base_sigkill_timeout");
    double s = t ? atof(t) : 1.0;
    return 0.5 * (s > 0 ? s : 1.0);
}

/* The job is being torn down (or MPI failed): no image, exit 3 now, without MPI_Finalize (which
 * would wait for the dead). */
static void abandon(const Job *job, const char *while_doing)
{
    if (job->rank == 0) {
        fprintf(stderr, "snell: rank 0 of %d: %s while %s (a rank failed or was killed); no image written\n",
                job->size, sn_seconds_since_signal(SIGTERM) >= 0 ? "the MPI job is being terminated" : "MPI failed",
                while_doing);
        fflush(stderr);
    }
    _exit(SN_EXIT_SYSTEM);
}

/* Completes a non-blocking collective, testing it every 0.2 ms. */
static void wait_for(const Job *job, MPI_Request *req, const char *while_doing)
{
    const double grace = term_grace();
    for (;;) {
        int done = 0;
        if (MPI_Test(req, &done, MPI_STATUS_IGNORE) != MPI_SUCCESS) abandon(job, while_doing);
        if (done) return;
        if (sn_seconds_since_signal(SIGTERM) > grace) abandon(job, while_doing);
        struct timespec ts = {0, 200000};
        nanosleep(&ts, NULL);
    }
}

static void sum_u64(const Job *job, uint64_t *v, int n, const char *while_doing)
{
    MPI_Request req;
    if (MPI_Iallreduce(MPI_IN_PLACE, v, n, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD, &req) != MPI_SUCCESS)
        abandon(job, while_doing);
    wait_for(job, &req, while_doing);
}

/* ---- status checks ----------------------------------------------------------------------- */

typedef struct {
    int code;
    char host[64];
    char msg[700];
} Report;

/* Every rank's exit code for a stage (0: fine) → the largest, on every rank. When one is not 0,
 * rank 0 prints the first failed rank's message (unless it is rank 0's own and rank0_printed). */
static int agree(const Job *job, int code, const char *msg, int rank0_printed)
{
    int worst = code;
    MPI_Request req;
    if (MPI_Iallreduce(MPI_IN_PLACE, &worst, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD, &req) != MPI_SUCCESS)
        abandon(job, "checking the ranks' status");
    wait_for(job, &req, "checking the ranks' status");
    if (!worst) return 0;
    Report mine;
    memset(&mine, 0, sizeof mine);
    mine.code = code;
    snprintf(mine.host, sizeof mine.host, "%s", job->host);
    snprintf(mine.msg, sizeof mine.msg, "%s", code ? msg : "");
    Report *all = NULL;
    if (job->rank == 0 && !(all = malloc((size_t)job->size * sizeof *all))) {
        fprintf(stderr, "snell: out of memory collecting the ranks' errors\n");
        fflush(stderr);
        _exit(SN_EXIT_SYSTEM);
    }
    if (MPI_Igather(&mine, (int)sizeof mine, MPI_BYTE, all, (int)sizeof mine, MPI_BYTE, 0, MPI_COMM_WORLD, &req) !=
        MPI_SUCCESS)
        abandon(job, "collecting the ranks' errors");
    wait_for(job, &req, "collecting the ranks' errors");
    if (job->rank == 0) {
        int first = -1, failed = 0;
        for (int i = 0; i < job->size; ++i)
            if (all[i].code) {
                if (first < 0) first = i;
                ++failed;
            }
        char more[96] = "";
        if (failed > 1) snprintf(more, sizeof more, " (%d of %d ranks failed)", failed, job->size);
        if (first == 0 && !rank0_printed)
            fprintf(stderr, "snell: %s%s\n", all[0].msg, more);
        else if (first > 0)
            fprintf(stderr, "snell: rank %d of %d (%s): %s%s\n", first, job->size, all[first].host, all[first].msg,
                    more);
        free(all);
    }
    return worst;
}

/* ---- set-up ------------------------------------------------------------------------------ */

/* One OpenCL device per rank: PoCL's CPU device gets cores / (ranks on this node) threads, so
 * the ranks of a node do not oversubscribe its cores; a value the user set wins. */
static long limit_opencl_threads(void)
{
    int local_size = 1;
    MPI_Comm local;
    if (MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &local) == MPI_SUCCESS) {
        MPI_Comm_size(local, &local_size);
        MPI_Comm_free(&local);
    }
    long cores = sysconf(_SC_NPROCESSORS_ONLN), per = cores / (local_size > 0 ? local_size : 1);
    if (per < 1) per = 1;
    char v[32];
    snprintf(v, sizeof v, "%ld", per);
    setenv("POCL_MAX_PTHREAD_COUNT", v, 0); /* PoCL 3 (Debian 12) */
    setenv("POCL_CPU_MAX_CU_NUM", v, 0);    /* its name from PoCL 4 on */
    const char *set = getenv("POCL_MAX_PTHREAD_COUNT");
    return set ? atol(set) : per;
}

/* Parses and checks the command line; ranks other than 0 stay silent (the same line gives the same
 * message). */
static int parse_args(const Job *job, int argc, char **argv, SnRenderArgs *a)
{
    int saved[2] = {-1, -1};
    if (job->rank != 0) {
        fflush(stdout);
        fflush(stderr);
        int null = open("/dev/null", O_WRONLY);
        for (int fd = 1; fd <= 2 && null >= 0; ++fd) {
            saved[fd - 1] = dup(fd);
            dup2(null, fd);
        }
        if (null >= 0) close(null);
    }
    int rc = sn_parse_render_args(argc, argv, a, "render");
    if (rc == 0 && a->target_error > 0) { /* the ranks would each need the job's estimate after each check */
        fprintf(stderr, "snell render: --target-error is not supported under mpirun (yet): give --spp or --seconds\n");
        rc = SN_EXIT_USAGE;
    }
    if (rc == 0) {
        char out[4096];
        sn_render_output_path(a, out, sizeof out);
        rc = sn_check_render_outputs(a, "render", out);
    }
    if (job->rank != 0) {
        fflush(stdout);
        fflush(stderr);
        for (int fd = 1; fd <= 2; ++fd)
            if (saved[fd - 1] >= 0) {
                dup2(saved[fd - 1], fd);
                close(saved[fd - 1]);
            }
    }
    return rc;
}

/* ---- combining the ranks' samples -------------------------------------------------------- */

#define STRIP_PIXELS ((size_t)1 << 18)

typedef struct {
    const Job *job;
    SnRenderer *r;
    double *strip;         /* 3 * STRIP_PIXELS doubles: this rank's sums of one strip */
    SnSums sums;           /* rank 0: the job's sums */
    SnImage img;           /* rank 0: their mean, written (allocated at set-up) */
    uint64_t *all;         /* rank 0: (first sample, spp, non-finite, kernel µs) of every rank */
    SnSampleRange *ranges; /* rank 0: their union */
    int n_ranges;
    uint64_t nonfinite;    /* rank 0: the job's non-finite samples */
    uint64_t kernel_us;    /* rank 0: the ranks' time in launches, microseconds */
} Combine;

/* Adds every rank's sums and sums of squares into c->sums on rank 0 and gathers the ranks' sample ranges; every rank
 * calls it. Returns the agreed status (0: rank 0 has the whole job's samples). */
static int combine(Combine *c)
{
    const Job *job = c->job;
    SnRenderer *r = c->r;
    char msg[700] = "";
    int code = 0;
    size_t npix = (size_t)r->width * (size_t)r->height;
    for (size_t first = 0; first < npix; first += STRIP_PIXELS) {
        size_t n = npix - first < STRIP_PIXELS ? npix - first : STRIP_PIXELS;
        for (int squares = 0; squares < 2; ++squares) { /* the sums, then the sums of squares */
            if (!code && sn_renderer_read_moments(r, first, n, squares ? NULL : c->strip, squares ? c->strip : NULL, msg,
                                                  sizeof msg))
                code = SN_EXIT_SYSTEM;
            if (code) memset(c->strip, 0, n * 3 * sizeof *c->strip);
            double *to = job->rank == 0 ? (squares ? c->sums.sq : c->sums.sum) + 3 * first : NULL;
            MPI_Request req;
            if (MPI_Ireduce(c->strip, to, (int)(3 * n), MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD, &req) != MPI_SUCCESS)
                abandon(job, "adding up the ranks' images");
            wait_for(job, &req, "adding up the ranks' images");
        }
    }
    uint64_t nonfinite = 0;
    if (!code && sn_renderer_nonfinite(r, &nonfinite, msg, sizeof msg)) code = SN_EXIT_SYSTEM;
    uint64_t mine[4] = {r->sample_offset, r->spp_done, nonfinite, (uint64_t)(r->kernel_seconds * 1e6)};
    MPI_Request req;
    if (MPI_Igather(mine, 4, MPI_UINT64_T, c->all, 4, MPI_UINT64_T, 0, MPI_COMM_WORLD, &req) != MPI_SUCCESS)
        abandon(job, "collecting the ranks' sample ranges");
    wait_for(job, &req, "collecting the ranks' sample ranges");
    if (job->rank == 0) {
        c->n_ranges = 0;
        c->sums.spp = 0;
        c->nonfinite = 0;
        c->kernel_us = 0;
        for (int i = 0; i < job->size && !code; ++i) {
            const uint64_t *ri = c->all + 4 * i;
            SnSampleRange add = {ri[0], ri[0] + ri[1]};
            if (sn_ranges_add(c->ranges, &c->n_ranges, add, NULL)) { /* disjoint by construction */
                char text[64];
                sn_range_text(add, text, sizeof text);
                snprintf(msg, sizeof msg, "the ranks' sample ranges overlap (rank %d: samples %s)", i, text);
                code = SN_EXIT_SYSTEM;
            }
            c->sums.spp += ri[1];
            c->nonfinite += ri[2];
            c->kernel_us += ri[3];
        }
    }
    return agree(job, code, msg, 0);
}

/* Rank 0: the combined image to the EXR (and PNG). */
static int write_combined(Combine *c, const SnScene *s, const SnFeatures *f, const SnRenderArgs *a, const char *out,
                          double seconds, char *msg, size_t msglen)
{
    SnImage *img = &c->img;
    sn_sums_mean(&c->sums, img);
    SnImageMeta *meta = malloc(sizeof *meta);
    int rc = SN_EXIT_SYSTEM;
    if (!meta)
        snprintf(msg, msglen, "out of memory");
    else {
        sn_image_meta_for(c->r, s, f, seconds, meta);
        sn_meta_set_ranges(meta, c->ranges, c->n_ranges);
        rc = sn_write_image_files(img, meta, a, out, msg, msglen) ? SN_EXIT_SYSTEM : SN_EXIT_OK;
    }
    free(meta);
    return rc;
}

/* ---- the rank's render ------------------------------------------------------------------- */

int sn_render_mpi(int argc, char **argv)
{
    if (MPI_Init(&argc, &argv) != MPI_SUCCESS) {
        fprintf(stderr, "snell: cannot initialise MPI\n");
        return SN_EXIT_SYSTEM;
    }
    Job job;
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
    MPI_Comm_rank(MPI_COMM_WORLD, &job.rank);
    MPI_Comm_size(MPI_COMM_WORLD, &job.size);
    if (gethostname(job.host, sizeof job.host)) snprintf(job.host, sizeof job.host, "?");
    job.host[sizeof job.host - 1] = '\0';
    long threads = limit_opencl_threads();

    /* The command line: --help on any rank ends the job (rank 0 printed it); a usage error too. */
    SnRenderArgs a;
    int rc = parse_args(&job, argc, argv, &a);
    uint64_t help = rc < 0;
    sum_u64(&job, &help, 1, "parsing the command line");
    int status = agree(&job, rc > 0 ? rc : 0, "its command line is not valid (see snell render --help)", rc > 0);
    if (status || help) {
        MPI_Finalize();
        return status;
    }

    /* Set-up: scene, ranges, output, device; every rank takes part in every step. */
    char msg[700] = "", out[4096];
    int code = 0, have_scene = 0, have_cl = 0, have_r = 0;
    sn_render_output_path(&a, out, sizeof out);
    SnScene s;
    SnCl cl;
    SnRenderer r;
    SnFeatures f;
    Combine c;
    memset(&c, 0, sizeof c);
    memset(&r, 0, sizeof r);
    c.job = &job;
    c.r = &r;
    if (sn_load_scene_for(&a, &s, msg, sizeof msg))
        code = SN_EXIT_INPUT;
    else
        have_scene = 1;
    if (!code && sn_check_sample_range(&a, &s, msg, sizeof msg)) code = SN_EXIT_USAGE;
    if (!code && job.size > SN_MAX_SAMPLE_RANGES) {
        snprintf(msg, sizeof msg, "at most %d ranks can render one image (an image records at most that many "
                                  "sample ranges), got %d", SN_MAX_SAMPLE_RANGES, job.size);
        code = SN_EXIT_USAGE;
    }
    /* rank 0 writes: its outputs can be created and have room, its host image is allocated */
    if (!code && job.rank == 0) code = sn_render_outputs_ready(&a, out, s.width, s.height, &c.img, msg, sizeof msg);
    /* Every rank must render the same scene: rank 0's identity against each rank's own. */
    char id[192] = "", id0[192];
    if (!code) {
        sn_features_for(&a, &s, &f);
        SnImageMeta *m = calloc(1, sizeof *m);
        if (m) {
            sn_image_identity(&s, &f, a.use_double, m);
            snprintf(id, sizeof id, "scene %s, integrator %s, seed %u, %s", m->scene, m->integrator, m->seed,
                     m->precision);
            free(m);
        }
    }
    memcpy(id0, id, sizeof id);
    MPI_Request req;
    if (MPI_Ibcast(id0, (int)sizeof id0, MPI_CHAR, 0, MPI_COMM_WORLD, &req) != MPI_SUCCESS)
        abandon(&job, "sharing the scene's identity");
    wait_for(&job, &req, "sharing the scene's identity");
    if (!code && id0[0] && strcmp(id, id0) != 0) {
        snprintf(msg, sizeof msg, "%s renders another image than rank 0 (%s; rank 0: %s): every rank must read the "
                                  "same scene with the same options", a.scene, id, id0);
        code = SN_EXIT_INPUT;
    }
    if (!code) {
        if (sn_cl_open(a.device, &cl, msg, sizeof msg))
            code = SN_EXIT_SYSTEM;
        else
            have_cl = 1;
        if (have_cl && sn_renderer_init(&r, &cl, &s, &f, a.use_double, a.kernels, msg, sizeof msg))
            code = SN_EXIT_SYSTEM;
        else if (have_cl)
            have_r = 1;
    }
    if (!code) {
        size_t npix = (size_t)s.width * (size_t)s.height;
        c.strip = malloc((npix < STRIP_PIXELS ? npix : STRIP_PIXELS) * 3 * sizeof *c.strip);
        int ok = c.strip != NULL;
        if (job.rank == 0) {
            c.all = malloc((size_t)job.size * 4 * sizeof *c.all);
            c.ranges = malloc(SN_MAX_SAMPLE_RANGES * sizeof *c.ranges);
            ok = ok && c.all && c.ranges && !sn_sums_init(&c.sums, s.width, s.height);
        }
        if (!ok) {
            snprintf(msg, sizeof msg, "out of memory for a %dx%d image", s.width, s.height);
            code = SN_EXIT_SYSTEM;
        }
    }
    status = agree(&job, code, msg, 0);

    /* This rank's samples. */
    uint64_t total = 0, mine = 0, pixels_spp = 0;
    int interrupted = 0;
    double seconds = 0;
    if (!status) {
        total = a.seconds > 0 && !a.spp ? 0 : s.spp;
        uint64_t n = (uint64_t)job.size, rank = (uint64_t)job.rank;
        if (total) {
            uint64_t q = total / n, rem = total % n;
            mine = q + (rank < rem);
            r.sample_offset = a.sample_offset + rank * q + (rank < rem ? rank : rem);
        } else {
            uint64_t block = (0xffffffffull - a.sample_offset) / n;
            mine = block;
            r.sample_offset = a.sample_offset + rank * block;
        }

        char note[8400];
        snprintf(note, sizeof note, "finishing the pass in flight on every rank, then writing %s%s%s (the same signal "
                 "again stops at once)", out, a.png ? " and " : "", a.png ? a.png : "");
        sn_catch_signals(job.rank == 0 ? note : NULL);
        SnProgress prog;
        sn_progress_start(&prog, job.rank == 0 && !a.quiet, total, a.seconds, (double)r.width * r.height);
        double t0 = sn_now(), last_snap = t0, per_sample = 0;
        int failed = 0;
        for (;;) {
            double elapsed = sn_now() - t0;
            if (!failed && !sn_interrupted && r.spp_done < mine && !(a.seconds > 0 && elapsed >= a.seconds)) {
                uint32_t k = sn_next_samples(&r, mine, a.seconds, elapsed, per_sample, a.samples_per_launch);
                double p0 = sn_now();
                if (sn_renderer_pass(&r, k, msg, sizeof msg))
                    failed = 1;
                else
                    per_sample = (sn_now() - p0) / k;
            }
            elapsed = sn_now() - t0;
            int snap = job.rank == 0 && a.snapshot_every > 0 && sn_now() - last_snap >= a.snapshot_every;
            /* failed, SIGINT, SIGTERM, SIGHUP, out of time, samples left, spp, snapshot due */
            uint64_t v[8] = {(uint64_t)failed, (uint64_t)(sn_interrupted == SIGINT), (uint64_t)(sn_interrupted == SIGTERM),
                             (uint64_t)(sn_interrupted == SIGHUP), (uint64_t)(a.seconds > 0 && elapsed >= a.seconds),
                             (uint64_t)(r.spp_done < mine), r.spp_done, (uint64_t)snap};
            sum_u64(&job, v, 8, "exchanging the ranks' progress");
            if (!sn_interrupted) sn_progress_update(&prog, v[6], elapsed);
            pixels_spp = v[6];
            if (v[0] || v[1] || v[2] || v[3] || v[4] || v[5] == 0) {
                /* every rank exits with the signal most ranks got (ties: SIGINT, SIGTERM, SIGHUP) */
                if (v[0] == 0 && (v[1] || v[2] || v[3]))
                    interrupted = v[1] >= v[2] && v[1] >= v[3] ? SIGINT : v[2] >= v[3] ? SIGTERM : SIGHUP;
                break;
            }
            if (v[7]) { /* a snapshot: the image so far, combined; a failed write stops the job */
                if ((status = combine(&c))) break;
                if (job.rank == 0 && pixels_spp && write_combined(&c, &s, &f, &a, out, elapsed, msg, sizeof msg))
                    failed = 1;
                last_snap = sn_now();
            }
        }
        sn_progress_end(&prog);
        seconds = sn_now() - t0;
        if (!status) status = agree(&job, failed ? SN_EXIT_SYSTEM : 0, msg, 0);
    }

    /* The image: every rank's sums to rank 0, which writes it. The other ranks do not wait for the
     * write (after Ctrl-C, mpirun's kill timeout runs): a failed write is rank 0's exit status,
     * which mpirun reports as the job's. */
    if (!status && pixels_spp > 0) {
        status = combine(&c);
        if (!status && job.rank == 0 && (status = write_combined(&c, &s, &f, &a, out, seconds, msg, sizeof msg)))
            fprintf(stderr, "snell: %s\n", msg);
        double kernel = (double)c.kernel_us * 1e-6;
        if (!status && job.rank == 0) {
            uint64_t spp = c.sums.spp;
            if (!a.quiet) {
                double ms = (double)r.width * r.height * (double)spp / (seconds > 0 ? seconds : 1e-9) / 1e6;
                SnEstimate e;
                char est[128] = "";
                if (spp >= 2 && sn_estimate(&c.img, &e) == 0)
                    snprintf(est, sizeof est, ", est. RMSE %.4g relMSE %.4g", e.rmse, e.relmse);
                fprintf(stderr, "%s %llu spp at %dx%d on %d rank%s in %.2f s (%.2f Msamples/s, kernel build %.2f s%s) "
                                "-> %s%s%s\n",
                        interrupted ? "interrupted after" : "rendered", (unsigned long long)spp, r.width, r.height,
                        job.size, job.size == 1 ? "" : "s", seconds, ms, r.build_seconds, est, out, a.png ? ", " : "",
                        a.png ? a.png : "");
                if (c.n_ranges > 1)
                    fprintf(stderr, "sample ranges: %d disjoint ranges (snell:sampleRanges in the header)\n",
                            c.n_ranges);
            }
            if (a.stats)
                fprintf(stderr,
                        "stats: %d rank%s, spp %llu, non-finite samples %llu, kernel %.3f s (all ranks) of %.3f s, "
                        "build %.3f s, device %s, %ld OpenCL threads per rank, options:%s\n",
                        job.size, job.size == 1 ? "" : "s", (unsigned long long)spp, (unsigned long long)c.nonfinite,
                        kernel, seconds, r.build_seconds, cl.name, threads, r.options);
            if (c.nonfinite && !a.quiet)
                fprintf(stderr, "snell: warning: %llu non-finite samples were dropped\n",
                        (unsigned long long)c.nonfinite);
        }
    }
    if (have_r) sn_renderer_free(&r);
    if (have_cl) sn_cl_close(&cl);
    if (have_scene) sn_scene_free(&s);
    free(c.strip);
    free(c.all);
    free(c.ranges);
    sn_sums_free(&c.sums);
    sn_image_free(&c.img);
    MPI_Finalize();
    if (status == SN_EXIT_OK && interrupted) status = SN_EXIT_SIGNAL(interrupted);
    return status;
}
