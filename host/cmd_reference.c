/* cmd_reference.c — `snell reference`: a high-spp render (double precision by default) to
 * measure other renders against. Progressive and resumable: when the output already holds a
 * snell render of the same scene, size, depth, seed and precision, the new samples continue its
 * sample range (SnRenderer.sample_offset) and are averaged in with the weights of the two counts. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "commands.h"
#include "display.h"
#include "merge.h"
#include "session.h"
#include "util.h"

static void reference_usage(FILE *f)
{
    fprintf(f,
            "usage: snell reference SCENE.json --spp N [-o REF.exr] [options]\n"
            "\n"
            "Renders a reference image of SCENE.json: many samples, in double precision unless told\n"
            "otherwise, for `snell compare` and `snell converge --reference`. The output (default:\n"
            "the scene's base name with -ref.exr, in the current directory) records spp, seed, the\n"
            "sample range and the precision in its header. If it exists already, rendering resumes:\n"
            "the new samples continue after the file's and are averaged in, so running again\n"
            "with a larger --spp refines the same reference. A file from another scene, size, depth,\n"
            "integrator, seed or precision is refused (exit 1): remove it or choose another -o.\n"
            "\n"
            "options:\n"
            "      --spp N               total samples per pixel of the reference (with the file's own)\n"
            "      --seconds T           add samples for T seconds (with --spp: whichever comes first)\n"
            "  -o, --output PATH         the reference EXR\n"
            "      --precision P         double (default; needs cl_khr_fp64) or float\n"
            "      --width W, --height H image size (1..%d; overrides the scene)\n"
            "      --seed S              random seed (overrides the scene)\n"
            "      --max-depth D         most scattering events per path (overrides the scene)\n"
            "      --device I            OpenCL device index (see `snell devices`; default 0)\n"
            "      --png PATH            also write an sRGB PNG preview\n"
            "      --exposure EV         preview exposure in stops (default 0)\n"
            "      --snapshot-every S    rewrite the output with the image so far every S seconds\n"
            "      --samples-per-launch N  fix the samples per launch (default: tuned to ~100 ms)\n"
            "      --integrator I        path (BSDF sampling only) or nee (next-event estimation with MIS;\n"
            "                            the default wherever the scene has a light to sample)\n"
            "      --no-specialize       build the all-features kernel instead of the scene's own\n"
            "      --lanes N             paths a work-item traces at once (1, 4, 8, 16; default by device)\n"
            "      --kernels DIR         load kernel sources from DIR instead of the built-in copies\n"
            "      --display-server HOST:PORT  stream the reference as it converges to tev (see render --help)\n"
            "  -q, --quiet               no progress and no summary\n"
            "  -h, --help                this help\n"
            "\n"
            "One of --spp and --seconds is needed. Ctrl-C (or SIGTERM, SIGHUP) finishes the pass in\n"
            "flight, writes the reference so far (still resumable) and exits 128 + the signal's number;\n"
            "the same signal again stops at once, leaving the file as it was.\n"
            "exit status: 0 ok, 1 bad input, 2 usage, 3 OpenCL or system failure, 130/143/129 stopped by\n"
            "SIGINT/SIGTERM/SIGHUP\n",
            SN_MAX_IMAGE_SIDE);
}

/* render's options less --stats, --sample-offset and --target-error (a reference chooses its own
 * samples); --spp is the total with the file's own. 0 ok, -1 after a usage message. */
static int parse(int argc, char **argv, SnRenderArgs *a)
{
    if (sn_parse_command_line(argc, argv, "reference", SN_CMD_REFERENCE, NULL, 0, NULL, NULL, a, NULL)) return -1;
    if (!a->help && !a->spp && !(a->seconds > 0)) {
        fprintf(stderr, "snell reference: give the reference's total samples per pixel with --spp N (or a time "
                        "with --seconds T)\n");
        return -1;
    }
    return 0;
}

typedef struct {
    const SnSettings *set;
    const SnRenderArgs *a;
    const char *out;
    const SnImage *prev; /* NULL: a fresh reference */
    const SnImageMeta *prev_meta;
    double last_snap;
    int write_failed;
    char err[1024];
    SnImage *img; /* the image written, and the sums behind it: allocated before the render */
    SnSums *sums;
    SnImage written; /* img as last written (without its variance where it has none), and its spp */
    double written_spp;
} RefCtx;

/* prev (prev_meta->spp samples) and the renderer's new samples into x->sums: 0, or -1 with err. */
static int merge_samples(RefCtx *x, SnRenderer *r, char *err, size_t errlen)
{
    sn_sums_clear(x->sums);
    if (sn_renderer_add_to_sums(r, x->sums, err, errlen)) return -1;
    if (x->prev && sn_sums_add_mean(x->sums, x->prev, x->prev_meta->spp)) {
        snprintf(err, errlen, "out of memory adding %s's samples", x->out);
        return -1;
    }
    return 0;
}

/* --display-server's frames: the reference so far, the file's samples with the new ones. */
static int display_read(void *user, SnRenderer *r, SnImage *into, double *spp)
{
    RefCtx *x = user;
    char err[512];
    if (merge_samples(x, r, err, sizeof err)) return -1;
    if (!x->sums->has_sq) memset(into->var, 0, (size_t)into->width * into->height * 3 * sizeof(float));
    sn_sums_mean(x->sums, into);
    *spp = (double)x->sums->spp;
    return 0;
}

/* Writes prev merged with the renderer's new samples: the sums of both over the total count
 * (merge.h), the header's sample ranges the union of both. */
static int write_reference(RefCtx *x, SnRenderer *r, double seconds, char *err, size_t errlen)
{
    SnSums *sums = x->sums;
    SnImageMeta meta;
    sn_image_meta_for(r, x->set, seconds, &meta);
    int rc = merge_samples(x, r, err, errlen);
    if (rc) return -1;
    if (x->prev) {
        SnSampleRange mine = {r->sample_offset, r->sample_offset + r->spp_done};
        int n = sn_meta_ranges(x->prev_meta, meta.ranges);
        /* the new samples start after the file's last one: they cannot overlap */
        if (n < 0 || sn_ranges_add(meta.ranges, &n, mine, NULL)) {
            snprintf(err, errlen, "%s: cannot record its sample ranges", x->out);
            rc = -1;
        } else
            sn_meta_set_ranges(&meta, meta.ranges, n);
        meta.seconds = x->prev_meta->seconds + seconds;
    }
    if (!rc) sn_sums_mean(sums, x->img);
    SnImage *img = &x->written; /* the variance layer and the estimate only when every part has squares */
    *img = *x->img;
    if (!sums->has_sq) img->var = NULL;
    x->written_spp = (double)sums->spp;
    if (!rc) rc = sn_write_image_files(img, &meta, x->a, x->out, err, errlen);
    return rc ? -1 : 0;
}

/* The loop's hook: snapshots merged with the file's samples (the loop's own would lose them). */
static int on_pass(void *user, SnRenderer *r, double elapsed, int stop, uint64_t *shown)
{
    RefCtx *x = user;
    (void)shown;
    if (stop != SN_GO_ON) return stop;
    if (x->a->snapshot_every > 0 && sn_now() - x->last_snap >= x->a->snapshot_every) {
        if (write_reference(x, r, elapsed, x->err, sizeof x->err)) {
            x->write_failed = 1;
            return SN_STOP_HOOK;
        }
        x->last_snap = sn_now();
    }
    return SN_GO_ON;
}

/* Checks an existing output can be resumed: 0, or -1 after saying why not. */
static int check_resumable(const char *out, const SnImage *img, const SnImageMeta *have, const SnImageMeta *want,
                           const SnScene *s)
{
    if (!have->has_snell) {
        fprintf(stderr, "snell: %s exists but is not a snell render (no snell:spp in its header); "
                        "remove it or choose another -o\n", out);
        return -1;
    }
    char was[128], now[128];
    const char *what = sn_meta_mismatch(img->width, img->height, have, s->width, s->height, want, 0, was, now,
                                        sizeof was);
    if (!what && have->n_ranges < 0) {
        fprintf(stderr, "snell: %s has a malformed snell:sampleRanges header; remove it or choose "
                        "another -o\n", out);
        return -1;
    }
    if (what) {
        fprintf(stderr, "snell: cannot resume %s: its %s is %s, this render's is %s; remove it or "
                        "choose another -o\n", out, what, was, now);
        return -1;
    }
    if (img->spp) { /* a reference has every pixel's samples alike: its spp, and the next after them */
        fprintf(stderr, "snell reference: cannot resume %s: it is an adaptive render (its pixels have their own "
                        "sample counts); remove it or choose another -o\n", out);
        return SN_EXIT_INPUT;
    }
    return 0;
}

int sn_cmd_reference(int argc, char **argv)
{
    sn_catch_signals(SN_STARTUP_NOTE); /* first: a signal during start-up stops it with a message */
    SnRenderArgs a;
    if (parse(argc, argv, &a)) return SN_EXIT_USAGE;
    if (a.help) {
        reference_usage(stdout);
        return SN_EXIT_OK;
    }
    uint64_t target = a.spp; /* the total, with the file's own samples */
    char err[1024], out[4096];
    sn_output_path(&a, "-ref.exr", out, sizeof out);
    const SnNamedPath scene[] = {{"the scene", a.scene}};
    if (sn_check_image_outputs("reference", scene, 1, &a, out)) return SN_EXIT_USAGE;
    if (a.sampler == SN_SAMPLER_SOBOL) { /* its resumption merges moments, which sobol's are not (issue 27) */
        fprintf(stderr, "snell reference: --sampler sobol: a reference renders independent samples\n");
        return SN_EXIT_USAGE;
    }
    a.sampler = SN_SAMPLER_INDEPENDENT; /* whatever the scene's render.sampler says */
    SnSettings set; /* and the identity this render's header will have, to match an existing file against */
    if (sn_settings_load(&a, &set, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    const SnScene *s = &set.scene;
    SnImageMeta prev_meta;
    memset(&prev_meta, 0, sizeof prev_meta);
    SnImage prev = {0}, img = {0};
    SnSums sums = {0};
    int have_prev = 0, status = SN_EXIT_OK;
    SnDisplay *display = NULL;
    if (access(out, F_OK) == 0) {
        if (sn_exr_read(out, &prev, &prev_meta, err, sizeof err)) {
            fprintf(stderr, "snell: %s (remove it to start over)\n", err);
            sn_settings_free(&set);
            return SN_EXIT_INPUT;
        }
        if (check_resumable(out, &prev, &prev_meta, &set.id, s)) {
            status = SN_EXIT_INPUT;
            goto done_scene;
        }
        have_prev = 1;
        if (target && prev_meta.spp >= target) {
            if (!a.quiet)
                fprintf(stderr, "snell: %s already has %llu spp (--spp %llu); nothing to do\n", out,
                        (unsigned long long)prev_meta.spp, (unsigned long long)target);
            goto done_scene;
        }
    }
    uint64_t first = have_prev ? sn_meta_sample_end(&prev_meta) : 0;
    if (first + (target ? target - (have_prev ? prev_meta.spp : 0) : 1) > SN_LAST_SAMPLE_INDEX) {
        fprintf(stderr, "snell: %s: the sample indices would pass 2^32 - 1\n", out);
        status = SN_EXIT_INPUT;
        goto done_scene;
    }
    /* what can be known before the render: the outputs can be written and have room, and the host
     * memory to write them from is allocated */
    if (sn_outputs_ready(&a, out, s->width, s->height, 0, &img, &status, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        goto done_scene;
    }
    if (sn_sums_init(&sums, s->width, s->height)) {
        fprintf(stderr, "snell: out of memory: the %dx%d image's sums need %.1f MiB of host memory\n",
                s->width, s->height, (double)s->width * s->height * 6 * sizeof(double) / 1048576.0);
        status = SN_EXIT_SYSTEM;
        goto done_scene;
    }
    SnCl cl;
    SnRenderer r;
    if ((status = sn_open_display("reference", &a, &set, &display))) goto done_scene;
    if (sn_interrupted) { /* during start-up: no kernel to build */
        status = SN_EXIT_SIGNAL(sn_interrupted);
        goto done_scene;
    }
    if (sn_open_renderer(&a, &set, &cl, &r, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = sn_interrupted ? SN_EXIT_SIGNAL(sn_interrupted) : SN_EXIT_SYSTEM;
        goto done_scene;
    }
    r.sample_offset = first;
    RefCtx x = {&set, &a, out, have_prev ? &prev : NULL, &prev_meta, sn_now(), 0, "", &img, &sums, {0}, 0};
    if (have_prev) /* a resumed file's frames hold its samples too; a fresh one's are the renderer's */
        sn_display_set_reader(display, display_read, &x);
    char note[4400];
    snprintf(note, sizeof note, "finishing the pass in flight, then writing %s, still resumable (the same signal again "
             "stops at once)", out);
    sn_signal_note(note);
    /* the loop renders the samples still missing, or for the time alone; snapshots by the hook */
    SnLoop loop = sn_loop_for(&r, &set, &a);
    loop.open_ended = !target;
    loop.target = loop.progress_target = target ? target - (have_prev ? prev_meta.spp : 0) : 0;
    loop.hook = on_pass;
    loop.user = &x;
    loop.display = display;
    SnLoopEnd end;
    /* a failed launch leaves the accumulators unknown, a failed snapshot was reported: no more writes */
    if (sn_render_loop(&loop, &end, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
    } else if (x.write_failed) {
        fprintf(stderr, "snell: %s\n", x.err);
        status = SN_EXIT_SYSTEM;
    } else if (r.spp_done > 0 && write_reference(&x, &r, end.seconds, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
    } else if (r.spp_done > 0) /* the last frame: the reference as written */
        sn_display_final(display, &x.written, x.written_spp);
    sn_display_close(display);
    display = NULL;
    if (status == SN_EXIT_OK && !a.quiet && r.spp_done > 0) {
        uint64_t total = r.spp_done + (have_prev ? prev_meta.spp : 0);
        double seconds = end.seconds, ms = (double)r.width * r.height * (double)r.spp_done / (seconds > 0 ? seconds : 1e-9) / 1e6;
        char added[96] = "";
        if (have_prev)
            snprintf(added, sizeof added, " (added %llu to %llu)", (unsigned long long)r.spp_done,
                     (unsigned long long)prev_meta.spp);
        fprintf(stderr, "%s %llu spp%s at %dx%d, %s, %s, seed %u, in %.2f s (%.2f Msamples/s) -> %s\n",
                sn_interrupted ? "reference interrupted at" : "reference", (unsigned long long)total, added,
                r.width, r.height, set.id.precision, set.id.integrator, r.seed, seconds, ms, out);
    }
    uint64_t nonfinite = 0;
    if (!sn_renderer_nonfinite(&r, &nonfinite, err, sizeof err) && nonfinite && !a.quiet)
        fprintf(stderr, "snell: warning: %llu non-finite samples were dropped\n", (unsigned long long)nonfinite);
    sn_renderer_free(&r);
    sn_cl_close(&cl);
    if (status == SN_EXIT_OK && sn_interrupted) status = SN_EXIT_SIGNAL(sn_interrupted);
done_scene:
    sn_display_close(display);
    sn_sums_free(&sums);
    sn_image_free(&img);
    sn_image_free(&prev);
    sn_settings_free(&set);
    return status;
}
