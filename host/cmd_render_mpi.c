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
 * Agreement: every rank runs the render loop of session.h, and after each pass its hook adds up
 * over the ranks (a non-blocking allreduce, waited for with short sleeps so a waiting rank leaves
 * its core to the OpenCL threads) how many failed, were interrupted, ran out of time or still have
 * samples to do, and their spp; all ranks stop after the same pass (a rank done early waits in
 * the loop). Set-up and the final combination end in a status check: rank 0 reports the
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

#include "adaptive.h"
#include "commands.h"
#include "display.h"
#include "estimate.h"
#include "merge.h"
#include "session.h"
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
 * message). 0 ok (a->help: print nothing more), else the exit status. */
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
    int rc = sn_parse_command_line(argc, argv, "render", SN_CMD_RENDER, NULL, 0, NULL, NULL, a, NULL) ? SN_EXIT_USAGE
                                                                                                     : 0;
    if (rc == 0 && a->help) sn_render_usage(stdout);
    if (rc == 0 && !a->help) {
        char out[4096];
        sn_output_path(a, ".exr", out, sizeof out);
        const SnNamedPath scene[] = {{"the scene", a->scene}};
        if (sn_check_image_outputs("render", scene, 1, a, out)) rc = SN_EXIT_USAGE;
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

/* What each rank sends rank 0 besides its sums: its samples and its --stats figures. */
enum { G_FIRST, G_SPP, G_NONFINITE, G_KERNEL_US, G_SEGMENTS, G_SHADOW, G_SLOTS, G_RSS, G_COUNT };

typedef struct {
    const Job *job;
    SnRenderer *r;
    SnAdaptive *ad;        /* --adaptive: this rank's rounds (each rank renders its own rows) */
    double *strip;         /* 3 * STRIP_PIXELS doubles: this rank's sums of one strip */
    SnSums sums;           /* rank 0: the job's sums */
    SnImage img;           /* rank 0: their mean, written (allocated at set-up) */
    uint64_t *all;         /* rank 0: G_COUNT figures of every rank */
    SnSampleRange *ranges; /* rank 0: their union */
    int n_ranges;
    SnStats stats;         /* rank 0: the job's figures, counts summed over the ranks */
} Combine;

/* With --adaptive: every rank's per-pixel counts into c->sums.n on rank 0 (each pixel is one
 * rank's, the others add 0), and c->sums.spp the largest. 0, or the exit status with msg. */
static int reduce_counts(Combine *c, char *msg, size_t msglen)
{
    const Job *job = c->job;
    SnRenderer *r = c->r;
    size_t npix = (size_t)r->width * (size_t)r->height;
    if (job->rank == 0 && sn_sums_count_per_pixel(&c->sums)) {
        snprintf(msg, msglen, "out of memory for the per-pixel counts");
        return SN_EXIT_SYSTEM;
    }
    uint64_t *strip = (uint64_t *)c->strip; /* 3 doubles a pixel of room: a count a pixel fits */
    for (size_t first = 0; first < npix; first += STRIP_PIXELS) {
        size_t n = npix - first < STRIP_PIXELS ? npix - first : STRIP_PIXELS;
        for (size_t i = 0; i < n; ++i) strip[i] = r->pixel_spp[first + i];
        MPI_Request req;
        if (MPI_Ireduce(strip, job->rank == 0 ? c->sums.n + first : NULL, (int)n, MPI_UINT64_T, MPI_SUM, 0,
                        MPI_COMM_WORLD, &req) != MPI_SUCCESS)
            abandon(job, "adding up the ranks' sample counts");
        wait_for(job, &req, "adding up the ranks' sample counts");
    }
    if (job->rank == 0) {
        c->sums.spp = 0;
        for (size_t p = 0; p < npix; ++p)
            if (c->sums.n[p] > c->sums.spp) c->sums.spp = c->sums.n[p];
    }
    return 0;
}

/* Adds every rank's sums and sums of squares into c->sums on rank 0 and gathers the ranks' sample
 * ranges and figures; every rank calls it. Returns the agreed status (0: rank 0 has the whole
 * job's samples). */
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
    if (c->ad) { /* the counts (every rank takes part, a failed one too) */
        char why[700] = "";
        int rc = reduce_counts(c, why, sizeof why);
        if (!code && rc) {
            code = rc;
            snprintf(msg, sizeof msg, "%s", why);
        }
    }
    uint64_t nonfinite = 0, segments = 0, shadow = 0, slots = 0;
    if (!code && sn_renderer_nonfinite(r, &nonfinite, msg, sizeof msg)) code = SN_EXIT_SYSTEM;
    char ignored[256]; /* the statistics' counters: 0 when unread, as in a one-process render */
    if (sn_renderer_rays(r, &segments, &shadow, ignored, sizeof ignored)) segments = shadow = 0;
    if (sn_renderer_lane_slots(r, &slots, ignored, sizeof ignored)) slots = 0;
    uint64_t mine[G_COUNT] = {r->sample_offset, r->spp_done, nonfinite, (uint64_t)(r->kernel_seconds * 1e6), segments,
                              shadow, slots, (uint64_t)sn_peak_rss_bytes()};
    MPI_Request req;
    if (MPI_Igather(mine, G_COUNT, MPI_UINT64_T, c->all, G_COUNT, MPI_UINT64_T, 0, MPI_COMM_WORLD, &req) != MPI_SUCCESS)
        abandon(job, "collecting the ranks' sample ranges");
    wait_for(job, &req, "collecting the ranks' sample ranges");
    if (job->rank == 0) {
        SnStats *st = &c->stats;
        c->n_ranges = 0;
        uint64_t largest = c->sums.spp; /* adaptive: the largest count (reduce_counts) */
        c->sums.spp = 0;
        c->sums.n_odd = 0;
        st->nonfinite = st->segments = st->shadow = st->lane_slots = 0;
        st->peak_rss_bytes = 0;
        uint64_t kernel_us = 0;
        for (int i = 0; i < job->size && !code; ++i) {
            const uint64_t *ri = c->all + G_COUNT * i;
            SnSampleRange add = {ri[G_FIRST], ri[G_FIRST] + ri[G_SPP]};
            if (c->ad) { /* every rank's pixels from the same first sample: one range, the largest count's */
                c->n_ranges = 1;
                c->ranges[0] = (SnSampleRange){ri[G_FIRST], ri[G_FIRST] + largest};
            } else if (sn_ranges_add(c->ranges, &c->n_ranges, add, NULL)) { /* disjoint by construction */
                char text[64];
                sn_range_text(add, text, sizeof text);
                snprintf(msg, sizeof msg, "the ranks' sample ranges overlap (rank %d: samples %s)", i, text);
                code = SN_EXIT_SYSTEM;
            }
            c->sums.spp += ri[G_SPP];
            if (c->sums.sobol) { /* the odd indices of each rank's range (adaptive: every pixel's from one) */
                c->sums.n_odd += sn_odd_count(ri[G_FIRST], ri[G_SPP]);
                c->sums.odd_first = ri[G_FIRST];
            }
            st->nonfinite += ri[G_NONFINITE];
            kernel_us += ri[G_KERNEL_US];
            st->segments += ri[G_SEGMENTS];
            st->shadow += ri[G_SHADOW];
            st->lane_slots += ri[G_SLOTS];
            if ((double)ri[G_RSS] > st->peak_rss_bytes) st->peak_rss_bytes = (double)ri[G_RSS];
        }
        if (c->ad) c->sums.spp = largest;
        st->spp = c->sums.spp;
        st->samples = c->sums.spp * (uint64_t)c->sums.width * (uint64_t)c->sums.height;
        if (c->ad && !code) { /* pixel samples in all */
            st->samples = 0;
            for (size_t p = 0; p < npix; ++p) st->samples += c->sums.n[p];
        }
        st->kernel_seconds = (double)kernel_us * 1e-6;
    }
    return agree(job, code, msg, 0);
}

/* Rank 0: the combined image to the EXR (and PNG): 0, or -1 with msg. */
static int write_combined(Combine *c, const SnSettings *set, const SnRenderArgs *a, const char *out, double seconds,
                          char *msg, size_t msglen)
{
    SnImage *img = &c->img;
    sn_sums_mean(&c->sums, img);
    SnImageMeta *meta = malloc(sizeof *meta);
    int rc = -1;
    if (!meta)
        snprintf(msg, msglen, "out of memory");
    else {
        sn_image_meta_for(c->r, set, seconds, meta);
        sn_meta_set_ranges(meta, c->ranges, c->n_ranges);
        rc = sn_write_image_files(img, meta, a, out, msg, msglen);
    }
    free(meta);
    return rc;
}

/* ---- adaptive sampling's rounds ------------------------------------------------------------ */

/* The job's next round, when every rank has done its share of the last: the ranks' sums, counts
 * and segments to rank 0 (each pixel is one rank's: the sums are one process's, bit for bit),
 * which plans as one process would; the plan to every rank, which starts its rows' share.
 * Every rank calls it. Returns the agreed status. */
static int plan_job(Combine *c, double target_error, int *reached)
{
    const Job *job = c->job;
    SnRenderer *r = c->r;
    SnAdaptive *ad = c->ad;
    char msg[700] = "";
    int code = combine(c); /* sums, squares and counts to rank 0 */
    if (code) return code;
    size_t npix = (size_t)r->width * (size_t)r->height;
    if (sn_renderer_read_segments(r, ad->segments, msg, sizeof msg)) {
        code = SN_EXIT_SYSTEM;
        memset(ad->segments, 0, npix * sizeof *ad->segments);
    }
    MPI_Request req;
    if (MPI_Ireduce(job->rank == 0 ? MPI_IN_PLACE : ad->segments, ad->segments, (int)npix, MPI_FLOAT, MPI_SUM, 0,
                    MPI_COMM_WORLD, &req) != MPI_SUCCESS)
        abandon(job, "adding up the ranks' segment counts");
    wait_for(job, &req, "adding up the ranks' segment counts");
    uint64_t head[3] = {0, 0, 0}; /* planned, flat, at the target error */
    if (job->rank == 0 && !code) {
        sn_sums_mean(&c->sums, &ad->est);
        SnEstimate e;
        uint64_t samples = 0;
        for (size_t p = 0; p < npix; ++p) samples += ad->est.spp[p];
        head[2] = target_error > 0 && samples >= SN_TARGET_MIN_SPP * npix && sn_estimate(&ad->est, &e) == 0 &&
                  e.relmse <= target_error;
        int flat = 0;
        head[0] =
            sn_adaptive_plan_round(ad, &ad->est, ad->segments, r->sample_offset, ad->plan, &flat, msg, sizeof msg);
        head[1] = (uint64_t)flat;
        if (head[0] == UINT64_MAX) code = SN_EXIT_SYSTEM;
    }
    if ((code = agree(job, code, msg, 0))) return code;
    if (MPI_Ibcast(head, 3, MPI_UINT64_T, 0, MPI_COMM_WORLD, &req) != MPI_SUCCESS) abandon(job, "sharing the plan");
    wait_for(job, &req, "sharing the plan");
    if (MPI_Ibcast(ad->plan, (int)npix, MPI_UINT32_T, 0, MPI_COMM_WORLD, &req) != MPI_SUCCESS)
        abandon(job, "sharing the plan");
    wait_for(job, &req, "sharing the plan");
    sn_adaptive_begin_round(ad, r, ad->plan, head[0], (int)head[1]);
    *reached = head[2] != 0;
    return 0;
}

/* --target-error without adaptive sampling: the job's image so far to rank 0, whose estimate
 * says for every rank whether it is at the target. Every rank calls it. Returns the agreed status. */
static int check_target(Combine *c, double target_error, int *reached)
{
    const Job *job = c->job;
    int code = combine(c);
    if (code) return code;
    uint64_t at = 0;
    if (job->rank == 0) {
        SnEstimate e;
        sn_sums_mean(&c->sums, &c->img);
        at = c->sums.spp >= SN_TARGET_MIN_SPP && sn_estimate(&c->img, &e) == 0 && e.relmse <= target_error;
    }
    MPI_Request req;
    if (MPI_Ibcast(&at, 1, MPI_UINT64_T, 0, MPI_COMM_WORLD, &req) != MPI_SUCCESS) abandon(job, "sharing the estimate");
    wait_for(job, &req, "sharing the estimate");
    *reached = at != 0;
    return 0;
}

/* ---- the rank's render ------------------------------------------------------------------- */

/* The render loop's hook on every rank: after each of its passes (or, once its own samples are
 * done, in their stead) the ranks add up how many failed, were interrupted, ran out of time or
 * still have samples to do, and their spp; all stop after the same pass. Snapshots are rank 0's
 * clock, combined by all. */
typedef struct {
    const Job *job;
    Combine *c;
    const SnSettings *set;
    const SnRenderArgs *a;
    const char *out;
    uint64_t mine;     /* this rank's samples */
    double last_snap;
    int write_failed;  /* rank 0: a snapshot could not be written (msg) */
    int status;        /* a snapshot's combination failed: the agreed status */
    int interrupted;   /* the signal most ranks got */
    uint64_t job_spp;  /* the ranks' spp, summed */
    uint64_t next_check; /* --target-error without --adaptive: the job's spp of the next check */
    char *msg;
    size_t msglen;
    SnDisplay *display; /* rank 0: --display-server (NULL: none, and on the other ranks) */
} RankLoop;

/* --display-server's frames on rank 0: the job's image, combined. */
static int display_read(void *user, SnRenderer *r, SnImage *into, double *spp)
{
    const Combine *c = user;
    sn_sums_mean(&c->sums, into);
    *spp = c->ad ? (double)c->stats.samples / ((double)r->width * r->height) : (double)c->sums.spp;
    return 0;
}

static int rank_pass(void *user, SnRenderer *r, double elapsed, int stop, uint64_t *shown)
{
    RankLoop *x = user;
    const Job *job = x->job;
    const SnRenderArgs *a = x->a;
    int snap = job->rank == 0 && a->snapshot_every > 0 && sn_now() - x->last_snap >= a->snapshot_every;
    /* failed, SIGINT, SIGTERM, SIGHUP, out of time, samples left, spp (adaptive: samples), snapshot
     * due, waiting for the next adaptive round */
    SnAdaptive *ad = x->c->ad;
    uint64_t v[10] = {(uint64_t)(stop == SN_STOP_FAILED || x->write_failed), (uint64_t)(sn_interrupted == SIGINT),
                      (uint64_t)(sn_interrupted == SIGTERM), (uint64_t)(sn_interrupted == SIGHUP),
                      (uint64_t)(a->seconds > 0 && elapsed >= a->seconds),
                      (uint64_t)(ad ? !sn_adaptive_done(ad, r) : r->spp_done < x->mine),
                      ad ? r->samples_done : r->spp_done, (uint64_t)snap, (uint64_t)(ad && sn_adaptive_waiting(ad)),
                      (uint64_t)sn_display_due(x->display)}; /* and rank 0's display wants a frame */
    sum_u64(job, v, 10, "exchanging the ranks' progress");
    x->job_spp = v[6];
    *shown = ad ? v[6] / ((uint64_t)r->width * (uint64_t)r->height) : v[6];
    if (v[0] || v[1] || v[2] || v[3] || v[4] || v[5] == 0) {
        /* every rank exits with the signal most ranks got (ties: SIGINT, SIGTERM, SIGHUP) */
        if (v[0]) return SN_STOP_FAILED;
        if (v[1] || v[2] || v[3]) {
            x->interrupted = v[1] >= v[2] && v[1] >= v[3] ? SIGINT : v[2] >= v[3] ? SIGTERM : SIGHUP;
            return SN_STOP_SIGNAL;
        }
        return v[4] ? SN_STOP_TIME : SN_STOP_SPP;
    }
    int reached = 0;
    if (v[8] == (uint64_t)job->size) { /* every rank at the round's end: the job plans (and checks) */
        if ((x->status = plan_job(x->c, a->target_error, &reached))) return SN_STOP_FAILED;
        if (reached) return SN_STOP_TARGET;
    }
    if (!ad && a->target_error > 0 && v[6] >= x->next_check) { /* the first pass at or past a check */
        if ((x->status = check_target(x->c, a->target_error, &reached))) return SN_STOP_FAILED;
        x->next_check = sn_target_next_check(v[6]);
        if (reached) return SN_STOP_TARGET;
    }
    if (v[7]) { /* a snapshot: the image so far, combined; a failed write stops the job */
        if ((x->status = combine(x->c))) return SN_STOP_FAILED;
        if (job->rank == 0 && v[6] && write_combined(x->c, x->set, a, x->out, elapsed, x->msg, x->msglen))
            x->write_failed = 1;
        x->last_snap = sn_now();
    }
    if (v[9]) { /* a frame for rank 0's display: the job's image (a snapshot's, or combined now) */
        double t0 = sn_now();
        if (!v[7] && (x->status = combine(x->c))) return SN_STOP_FAILED;
        sn_display_add_cost(x->display, sn_now() - t0);
        sn_display_pass(x->display, r, NULL);
    }
    return SN_GO_ON;
}

/* ---- the command: start, set-up, render, image ------------------------------------------- */

/* One rank of the job: what it parsed and loaded, its renderer, the combination and its render
 * loop's hook. The steps below either return an exit status and leave the message in msg, for
 * agree() to report, or are collectives every rank takes part in. */
typedef struct {
    Job job;
    long threads; /* OpenCL threads a rank (limit_opencl_threads) */
    SnRenderArgs a;
    char out[4096], msg[700];
    SnSettings set;
    int have_scene, have_r;
    SnCl cl;
    SnRenderer r;
    SnAdaptive ad;
    Combine c;
    RankLoop x;
    SnLoopEnd end;
} Rank;

/* MPI, this rank's place in the job, its OpenCL threads and the signal handlers: 0, or the exit
 * status when MPI does not start. */
static int start_rank(Rank *k, int *argc, char ***argv)
{
    if (MPI_Init(argc, argv) != MPI_SUCCESS) {
        fprintf(stderr, "snell: cannot initialise MPI\n");
        return SN_EXIT_SYSTEM;
    }
    Job *job = &k->job;
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
    MPI_Comm_rank(MPI_COMM_WORLD, &job->rank);
    MPI_Comm_size(MPI_COMM_WORLD, &job->size);
    if (gethostname(job->host, sizeof job->host)) snprintf(job->host, sizeof job->host, "?");
    job->host[sizeof job->host - 1] = '\0';
    k->threads = limit_opencl_threads();
    /* the handlers before the set-up: a signal during it stops the job (the loop's first agreement) */
    sn_catch_signals(job->rank == 0 ? SN_STARTUP_NOTE : NULL);
    return 0;
}

/* The command line on every rank: 0 to go on; else the agreed exit status, or *help when --help on
 * any rank ends the job (rank 0 printed it). */
static int agree_command_line(Rank *k, int argc, char **argv, int *help)
{
    int rc = parse_args(&k->job, argc, argv, &k->a);
    uint64_t asked = rc == 0 && k->a.help;
    sum_u64(&k->job, &asked, 1, "parsing the command line");
    *help = asked != 0;
    return agree(&k->job, rc, "its command line is not valid (see snell render --help)", rc > 0);
}

/* The scene and the checks of what the job can render: its sample range, the ranks an image can
 * record, and on rank 0 (which writes) the outputs and the host image. 0, or the code with msg. */
static int load_scene(Rank *k)
{
    if (sn_settings_load(&k->a, &k->set, k->msg, sizeof k->msg)) return SN_EXIT_INPUT;
    k->have_scene = 1;
    const SnScene *s = &k->set.scene;
    if (sn_check_sample_range(&k->a, s, k->msg, sizeof k->msg)) return SN_EXIT_USAGE;
    if (k->job.size > SN_MAX_SAMPLE_RANGES) {
        snprintf(k->msg, sizeof k->msg, "at most %d ranks can render one image (an image records at most that many "
                                        "sample ranges), got %d", SN_MAX_SAMPLE_RANGES, k->job.size);
        return SN_EXIT_USAGE;
    }
    int code = 0;
    if (k->job.rank == 0) sn_outputs_ready(&k->a, k->out, s->width, s->height, s->sampler == SN_SAMPLER_SOBOL, &k->c.img, &code, k->msg, sizeof k->msg);
    if (!code && k->job.rank == 0 && k->a.display) {
        int rc = sn_display_open(&k->x.display, k->a.display, sn_file_name(k->a.scene), s->width, s->height,
                                 k->a.adaptive, k->a.quiet ? 0 : k->a.stats ? 2 : 1, k->msg, sizeof k->msg);
        code = rc == 0 ? 0 : rc == -1 ? SN_EXIT_USAGE : SN_EXIT_SYSTEM;
    }
    sn_display_set_reader(k->x.display, display_read, &k->c);
    return code;
}

/* Every rank must render the same image: rank 0's identity against each rank's own (a collective;
 * code: this rank's so far, which it returns, or a mismatch's). */
static int check_same_image(Rank *k, int code)
{
    char id[192] = "", id0[192];
    if (!code) sn_identity_text(&k->set.id, id, sizeof id);
    memcpy(id0, id, sizeof id);
    MPI_Request req;
    if (MPI_Ibcast(id0, (int)sizeof id0, MPI_CHAR, 0, MPI_COMM_WORLD, &req) != MPI_SUCCESS)
        abandon(&k->job, "sharing the scene's identity");
    wait_for(&k->job, &req, "sharing the scene's identity");
    if (!code && id0[0] && strcmp(id, id0) != 0) {
        snprintf(k->msg, sizeof k->msg, "%s renders another image than rank 0 (%s; rank 0: %s): every rank must read "
                                        "the same scene with the same options", k->a.scene, id, id0);
        code = SN_EXIT_INPUT;
    }
    return code;
}

/* This rank's device and renderer, the combination's buffers and, with --adaptive, its rounds
 * (each rank renders every sample of its own rows; the job plans). 0, or the code with msg. */
static int open_rank_renderer(Rank *k)
{
    const SnScene *s = &k->set.scene;
    Combine *c = &k->c;
    if (sn_open_renderer(&k->a, &k->set, &k->cl, &k->r, k->msg, sizeof k->msg)) return SN_EXIT_SYSTEM;
    k->have_r = 1;
    size_t npix = (size_t)s->width * (size_t)s->height;
    c->strip = malloc((npix < STRIP_PIXELS ? npix : STRIP_PIXELS) * 3 * sizeof *c->strip);
    int ok = c->strip != NULL;
    if (k->job.rank == 0) {
        c->all = malloc((size_t)k->job.size * G_COUNT * sizeof *c->all);
        c->ranges = malloc(SN_MAX_SAMPLE_RANGES * sizeof *c->ranges);
        ok = ok && c->all && c->ranges && !sn_sums_init(&c->sums, s->width, s->height);
        c->sums.sobol = s->sampler == SN_SAMPLER_SOBOL; /* the second sums add up across ranks as well */
    }
    if (!ok) {
        snprintf(k->msg, sizeof k->msg, "out of memory for a %dx%d image", s->width, s->height);
        return SN_EXIT_SYSTEM;
    }
    if (k->a.adaptive) {
        if (sn_adaptive_init(&k->ad, &k->r, (k->a.seconds > 0 || k->a.target_error > 0) && !k->a.spp ? 0 : s->spp,
                             k->job.rank, k->job.size, k->msg, sizeof k->msg))
            return SN_EXIT_SYSTEM;
        k->c.ad = &k->ad;
    }
    return 0;
}

/* The set-up on every rank (scene, ranges, output, device), each taking part in every step, ended
 * by the status check. Returns the agreed status. */
static int set_up_rank(Rank *k)
{
    sn_output_path(&k->a, ".exr", k->out, sizeof k->out);
    int code = load_scene(k);
    code = check_same_image(k, code);
    if (!code) code = open_rank_renderer(k);
    return agree(&k->job, code, k->msg, 0);
}

/* This rank's sample indices (the ranges of the header comment): the samples it renders into
 * x->mine and the first into r->sample_offset. total: the job's spp (0: open-ended). */
static void assign_samples(Rank *k, uint64_t total)
{
    uint64_t n = (uint64_t)k->job.size, rank = (uint64_t)k->job.rank, first = k->a.sample_offset;
    if (k->c.ad) { /* every rank from the first sample index, each its own pixels */
        k->x.mine = 0;
        k->r.sample_offset = first;
    } else if (total) {
        uint64_t q = total / n, rem = total % n;
        k->x.mine = q + (rank < rem);
        k->r.sample_offset = first + rank * q + (rank < rem ? rank : rem);
    } else {
        uint64_t block = (SN_LAST_SAMPLE_INDEX - first) / n;
        k->x.mine = block;
        k->r.sample_offset = first + rank * block;
    }
}

/* This rank's samples, by the render loop with the ranks' agreement as its hook. Returns the
 * agreed status. */
static int render_rank(Rank *k)
{
    const SnRenderArgs *a = &k->a;
    uint64_t total = (a->seconds > 0 || a->target_error > 0) && !a->spp ? 0 : k->set.scene.spp; /* 0: open-ended */
    assign_samples(k, total);
    char note[8400];
    snprintf(note, sizeof note, "finishing the pass in flight on every rank, then writing %s%s%s (the same signal "
             "again stops at once)", k->out, a->png ? " and " : "", a->png ? a->png : "");
    sn_signal_note(k->job.rank == 0 ? note : NULL);
    SnLoop loop = sn_loop_for(&k->r, &k->set, a);
    loop.open_ended = 0; /* with --seconds alone every rank's block of sample indices is its target */
    loop.target = k->c.ad ? total : k->x.mine; /* adaptive: the mean spp, the rounds' own end */
    loop.adaptive = k->c.ad;
    loop.progress = k->job.rank == 0 && !a->quiet;
    loop.progress_target = total;
    loop.hook = rank_pass;
    loop.user = &k->x;
    k->x.last_snap = sn_now();
    k->x.next_check = sn_target_next_check(0);
    int failed = sn_render_loop(&loop, &k->end, k->msg, sizeof k->msg) != 0 || k->x.write_failed;
    int status = k->x.status;
    if (!status) status = agree(&k->job, failed ? SN_EXIT_SYSTEM : 0, k->msg, 0);
    return status;
}

/* Rank 0, after the write: the job's --stats figures, the summary line and the warnings. */
static void report_job(Rank *k)
{
    const SnRenderArgs *a = &k->a;
    const SnRenderer *r = &k->r;
    const Combine *c = &k->c;
    SnStats *st = &k->c.stats;
    SnEstimate e;
    st->has_est = c->sums.spp >= 2 && sn_estimate(&c->img, &e) == 0;
    st->est_rmse = st->has_est ? e.rmse : 0;
    st->est_relmse = st->has_est ? e.relmse : 0;
    st->width = r->width;
    st->height = r->height;
    st->lanes = r->lanes;
    st->seconds = k->end.seconds;
    st->build_seconds = r->build_seconds;
    st->device = k->cl.name;
    st->options = r->options;
    st->stop = sn_stop_name(k->end.stop);
    st->device_bytes = r->device_bytes;
    st->bytes_per_pixel = sn_renderer_bytes_per_pixel(r->use_double);
    st->ranks = k->job.size;
    st->threads_per_rank = k->threads;
    if (!a->quiet) {
        double seconds = k->end.seconds, ms = (double)st->samples / (seconds > 0 ? seconds : 1e-9) / 1e6;
        char est[128] = "", spp[96];
        if (st->has_est) snprintf(est, sizeof est, ", est. RMSE %.4g relMSE %.4g", st->est_rmse, st->est_relmse);
        if (c->ad)
            snprintf(spp, sizeof spp, "%.1f spp a pixel on average (adaptive, at most %llu)",
                     (double)st->samples / ((double)r->width * r->height), (unsigned long long)st->spp);
        else
            snprintf(spp, sizeof spp, "%llu spp", (unsigned long long)st->spp);
        fprintf(stderr, "%s %s at %dx%d on %d rank%s in %.2f s (%.2f Msamples/s, kernel build %.2f s%s%s) "
                        "-> %s%s%s\n",
                k->x.interrupted ? "interrupted after" : "rendered", spp, r->width, r->height, k->job.size,
                k->job.size == 1 ? "" : "s", seconds, ms, r->build_seconds, est,
                k->end.stop == SN_STOP_TARGET ? "; stopped by target error" : "", k->out, a->png ? ", " : "",
                a->png ? a->png : "");
        if (c->n_ranges > 1)
            fprintf(stderr, "sample ranges: %d disjoint ranges (snell:sampleRanges in the header)\n", c->n_ranges);
    }
    if (a->stats) sn_stats_print(st, a->stats);
    if (st->nonfinite && !a->quiet)
        fprintf(stderr, "snell: warning: %llu non-finite samples were dropped\n", (unsigned long long)st->nonfinite);
}

/* The image: every rank's sums to rank 0, which writes it and reports. The other ranks do not wait
 * for the write (after Ctrl-C, mpirun's kill timeout runs): a failed write is rank 0's exit status,
 * which mpirun reports as the job's. */
static int write_job_image(Rank *k)
{
    int status = combine(&k->c);
    if (!status && k->job.rank == 0 &&
        write_combined(&k->c, &k->set, &k->a, k->out, k->end.seconds, k->msg, sizeof k->msg)) {
        fprintf(stderr, "snell: %s\n", k->msg);
        status = SN_EXIT_SYSTEM;
    }
    if (!status && k->job.rank == 0) { /* the last frame: the image as written */
        const Combine *c = &k->c;
        sn_display_final(k->x.display, &c->img, c->ad ? (double)c->stats.samples / ((double)k->r.width * k->r.height)
                                                      : (double)c->sums.spp);
        report_job(k);
    }
    return status;
}

static void close_rank(Rank *k)
{
    sn_display_close(k->x.display);
    if (k->c.ad) sn_adaptive_free(k->c.ad);
    if (k->have_r) {
        sn_renderer_free(&k->r);
        sn_cl_close(&k->cl);
    }
    if (k->have_scene) sn_settings_free(&k->set);
    free(k->c.strip);
    free(k->c.all);
    free(k->c.ranges);
    sn_sums_free(&k->c.sums);
    sn_image_free(&k->c.img);
}

int sn_cmd_render_mpi(int argc, char **argv)
{
    Rank rank, *k = &rank;
    memset(k, 0, sizeof *k);
    int status = start_rank(k, &argc, &argv), help = 0;
    if (status) return status;
    status = agree_command_line(k, argc, argv, &help);
    if (status || help) {
        MPI_Finalize();
        return status;
    }
    k->c.job = &k->job;
    k->c.r = &k->r;
    k->x = (RankLoop){&k->job, &k->c, &k->set, &k->a, k->out, 0, 0, 0, 0, 0, 0, 0, k->msg, sizeof k->msg, NULL};
    k->end = (SnLoopEnd){SN_STOP_FAILED, 0, 0, 0, 0};
    status = set_up_rank(k);
    if (!status) status = render_rank(k);
    if (!status && k->x.job_spp > 0) status = write_job_image(k);
    close_rank(k);
    MPI_Finalize();
    if (status == SN_EXIT_OK && k->x.interrupted) status = SN_EXIT_SIGNAL(k->x.interrupted);
    return status;
}
