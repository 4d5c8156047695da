/* cmd_render.c — `snell render`: scene file in, EXR (and PNG preview) out, progressively. Under
 * an MPI launcher main.c runs cmd_render_mpi.c instead. */
#include <stdio.h>

#include "cmd_util.h"
#include "commands.h"
#include "launcher.h"
#include "session.h"
#include "util.h"

int sn_cmd_render(int argc, char **argv)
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
    if (sn_parse_command_line(argc, argv, "render", SN_CMD_RENDER, NULL, 0, NULL, NULL, &a, NULL)) return SN_EXIT_USAGE;
    if (a.help) {
        sn_render_usage(stdout);
        return SN_EXIT_OK;
    }
    char err[1024], out[4096];
    sn_output_path(&a, ".exr", out, sizeof out);
    const SnNamedPath scene[] = {{"the scene", a.scene}};
    if (sn_check_image_outputs("render", scene, 1, &a, out)) return SN_EXIT_USAGE;
    SnSettings settings, *set = &settings;
    if (sn_settings_load(&a, set, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    const SnScene *s = &set->scene;
    int status = SN_EXIT_OK, have_r = 0;
    SnImage img = {0};
    SnCl cl;
    SnRenderer r;
    if (sn_check_sample_range(&a, s, err, sizeof err)) {
        fprintf(stderr, "snell render: %s\n", err);
        status = SN_EXIT_USAGE;
        goto done;
    }
    /* what can be known before the render: the outputs can be written and have room, and the host
     * image to write them from is allocated */
    if (sn_outputs_ready(&a, out, s->width, s->height, &img, &status, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        goto done;
    }
    if (sn_interrupted) { /* during start-up: no kernel to build */
        status = SN_EXIT_SIGNAL(sn_interrupted);
        goto done;
    }
    if (sn_open_renderer(&a, set, &cl, &r, err, sizeof err)) {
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
    SnLoopEnd end;
    /* a failed launch leaves the accumulators unknown: nothing more is written */
    if (sn_render_loop(&loop, &end, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
    } else if (r.spp_done > 0 && sn_write_render(&r, set, &a, out, &img, end.seconds, &end, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_SYSTEM;
    }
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
                "%s%s%s\n", sn_interrupted ? "interrupted after" : "rendered", spp, r.width,
                r.height, seconds, ms, r.build_seconds, est, why ? why : "", out, a.png ? ", " : "", a.png ? a.png : "");
    }
    if (a.stats) sn_stats_print(&st, a.stats);
    if (st.nonfinite && !a.quiet)
        fprintf(stderr, "snell: warning: %llu non-finite samples were dropped\n", (unsigned long long)st.nonfinite);
    if (status == SN_EXIT_OK && sn_interrupted) status = SN_EXIT_SIGNAL(sn_interrupted);
done:
    if (have_r) {
        sn_renderer_free(&r);
        sn_cl_close(&cl);
    }
    sn_image_free(&img);
    sn_settings_free(set);
    return status;
}
