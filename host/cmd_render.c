/* cmd_render.c — `snell render`: scene file in, EXR (and PNG preview) out, progressively. Under
 * an MPI launcher main.c runs cmd_render_mpi.c instead. */
#include <stdio.h>
#include <string.h>

#include "cmd_util.h"
#include "commands.h"
#include "display.h"
#include "launcher.h"
#include "session.h"
#include "util.h"

/* The render; err keeps the message of a failure (empty for a usage error, printed by the parser),
 * *printed whether --stats was printed. */
static int render(int argc, char **argv, SnRenderArgs *ap, char *err, size_t errlen, int *printed)
{
#ifndef SNELL_WITH_MPI
    char why[512];
    int speak;
    if (sn_mpi_alone(&speak, why, sizeof why)) {
        if (speak) fprintf(stderr, "snell: %s\n", why); /* rank 0 (or unknown) says it, once */
        return SN_EXIT_SYSTEM;
    }
#endif
    /* the handlers first: a signal during start-up (the scene, the device, the kernel build) stops
     * the command with a message, and one the process started ignoring stays ignored */
    sn_catch_signals(SN_STARTUP_NOTE);
    SnRenderArgs a;
    int parsed = sn_parse_command_line(argc, argv, "render", SN_CMD_RENDER, NULL, 0, NULL, NULL, &a, NULL);
    *ap = a;
    if (parsed) return SN_EXIT_USAGE;
    if (a.help) {
        sn_render_usage(stdout);
        return SN_EXIT_OK;
    }
    char out[4096];
    sn_output_path(&a, ".exr", out, sizeof out);
    const SnNamedPath scene[] = {{"the scene", a.scene}};
    if (sn_check_image_outputs("render", scene, 1, &a, out)) return SN_EXIT_USAGE;
    SnSettings settings, *set = &settings;
    if (sn_settings_load(&a, set, err, errlen)) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    const SnScene *s = &set->scene;
    int status = SN_EXIT_OK, have_r = 0;
    SnImage img = {0};
    SnCl cl;
    SnRenderer r;
    SnDisplay *display = NULL;
    if (sn_check_sample_range(&a, s, err, errlen)) {
        fprintf(stderr, "snell render: %s\n", err);
        status = SN_EXIT_USAGE;
        goto done;
    }
    /* what can be known before the render: the outputs can be written and have room, and the host
     * image to write them from is allocated */
    if (sn_outputs_ready(&a, out, s->width, s->height, s->sampler == SN_SAMPLER_SOBOL, &img, &status, err, errlen)) {
        fprintf(stderr, "snell: %s\n", err);
        goto done;
    }
    if ((status = sn_open_display("render", &a, set, &display))) goto done;
    if (sn_interrupted) { /* during start-up: no kernel to build */
        status = SN_EXIT_SIGNAL(sn_interrupted);
        goto done;
    }
    if (sn_open_renderer(&a, set, &cl, &r, err, errlen)) {
        fprintf(stderr, "snell: %s\n", err);
        status = sn_interrupted ? SN_EXIT_SIGNAL(sn_interrupted) : SN_EXIT_SYSTEM;
        goto done;
    }
    have_r = 1;
    r.sample_offset = a.sample_offset;
    char note[8400];
    snprintf(note, sizeof note, "finishing the pass in flight, then writing %s%s%s (the same signal again stops at once)",
             out, a.png ? " and " : "", a.png ? a.png : "");
    sn_signal_note(note);
    SnLoop loop = sn_loop_for(&r, set, &a);
    loop.out = out;
    loop.img = &img;
    loop.display = display;
    SnLoopEnd end;
    /* a failed launch leaves the accumulators unknown: nothing more is written */
    if (sn_render_loop(&loop, &end, err, errlen)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
    } else if (r.spp_done > 0) {
        /* the render is over: a first signal now only waits for the write */
        snprintf(note, sizeof note, "the render is done; finishing the write of %s%s%s (the same signal again stops "
                 "at once, writing nothing)", out, a.png ? " and " : "", a.png ? a.png : "");
        sn_signal_note(note);
        if (sn_write_render(&r, set, &a, out, &img, end.seconds, &end, err, errlen)) {
            fprintf(stderr, "snell: %s\n", err);
            status = SN_EXIT_SYSTEM;
        } else /* the last frame: the image as written */
            sn_display_final(display, &img, sn_renderer_mean_spp(&r));
    }
    sn_display_close(display);
    display = NULL;
    /* a signal after the loop's end (during the write) found the render complete */
    int after = sn_interrupted && end.stop != SN_STOP_SIGNAL;
    SnStats st;
    sn_stats_of(&r, &cl, &end, &st);
    if (status == SN_EXIT_OK && !a.quiet && r.spp_done > 0) {
        double seconds = end.seconds, ms = (double)r.samples_done / (seconds > 0 ? seconds : 1e-9) / 1e6;
        char spp[96];
        snprintf(spp, sizeof spp, "%llu spp", (unsigned long long)r.spp_done);
        if (r.pixel_spp) /* per-pixel counts: their mean, and the largest (the header's spp) */
            snprintf(spp, sizeof spp, "%.1f spp a pixel on average (adaptive, at most %llu)",
                     (double)r.samples_done / ((double)r.width * r.height), (unsigned long long)r.spp_done);
        char est[160] = "";
        if (end.has_est)
            snprintf(est, sizeof est, ", est. RMSE %.4g relMSE %.4g", end.est_rmse, end.est_relmse);
        const char *why = sn_stop_name(end.stop);
        fprintf(stderr, "%s %s at %dx%d in %.2f s (%.2f Msamples/s, kernel build %.2f s%s; stopped by %s) -> "
                "%s%s%s\n", sn_interrupted && !after ? "interrupted after" : "rendered", spp, r.width,
                r.height, seconds, ms, r.build_seconds, est, why ? why : "", out, a.png ? ", " : "", a.png ? a.png : "");
    }
    if (status == SN_EXIT_OK && after)
        fprintf(stderr, "snell: %s came during the write: the render was complete, and so is its image\n",
                sn_signal_name(sn_interrupted));
    if (status == SN_EXIT_OK && end.stop == SN_STOP_INDICES)
        fprintf(stderr, "snell: warning: the adaptive rounds ran out of sample indices below 2^32 - 1 (--sample-offset "
                "%llu) at %.1f spp a pixel on average%s; a smaller --sample-offset leaves them room\n",
                (unsigned long long)a.sample_offset, (double)r.samples_done / ((double)r.width * r.height),
                loop.open_ended ? "" : ", short of the --spp asked");
    if (status == SN_EXIT_OK && sn_interrupted) status = SN_EXIT_SIGNAL(sn_interrupted);
    st.has_exit = 1;
    st.exit_code = status;
    st.error = status == SN_EXIT_SYSTEM ? err : NULL;
    if (a.stats) sn_stats_print(&st, a.stats);
    *printed = a.stats != 0;
    if (st.nonfinite && !a.quiet)
        fprintf(stderr, "snell: warning: %llu non-finite samples were dropped\n", (unsigned long long)st.nonfinite);
done:
    sn_display_close(display);
    if (have_r) {
        sn_renderer_free(&r);
        sn_cl_close(&cl);
    }
    sn_image_free(&img);
    sn_settings_free(set);
    return status;
}

int sn_cmd_render(int argc, char **argv)
{
    SnRenderArgs a;
    memset(&a, 0, sizeof a);
    char err[1024] = "";
    int printed = 0, status = render(argc, argv, &a, err, sizeof err, &printed);
    /* --stats=json: a run that ends before its statistics (a usage error, bad input, no device, a
     * signal during start-up) prints an object with its exit code and error instead */
    int json = a.stats == SN_STATS_JSON;
    for (int i = 1; i < argc && status == SN_EXIT_USAGE; ++i)
        if (strcmp(argv[i], "--stats=json") == 0) json = 1;
    if (json && !printed && status != SN_EXIT_OK) {
        char why[160];
        if (!err[0])
            snprintf(why, sizeof why, "%s", status == SN_EXIT_USAGE ? "usage error (its message is on the line above)"
                     : status > 128 ? "interrupted before the render" : "see the message above");
        sn_stats_print_failure(status, err[0] ? err : why);
    }
    return status;
}
