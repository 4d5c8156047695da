/* progress.c — progress display for renders. */
#include "progress.h"

#include <stdio.h>
#include <unistd.h>

volatile sig_atomic_t sn_progress_on_line;

void sn_progress_start(SnProgress *p, int enabled, uint64_t target_spp, double target_seconds, double pixels)
{
    p->enabled = enabled;
    p->tty = isatty(2);
    p->target_spp = target_spp;
    p->target_seconds = target_seconds;
    p->pixels = pixels;
    p->last_draw = -1e9;
    p->last_decile = 0;
    p->drawn = 0;
    p->has_est = 0;
}

void sn_progress_estimate(SnProgress *p, double rmse, double relmse, uint64_t spp, double elapsed)
{
    p->has_est = 1;
    p->est_rmse = rmse;
    p->est_relmse = relmse;
    p->est_spp = spp;
    p->est_at = elapsed;
}

static void format_time(double s, char *buf, size_t n)
{
    if (s < 0 || s != s) snprintf(buf, n, "?");
    else if (s < 60) snprintf(buf, n, "%.1fs", s);
    else if (s < 3600) snprintf(buf, n, "%dm%02ds", (int)(s / 60), (int)s % 60);
    else snprintf(buf, n, "%dh%02dm", (int)(s / 3600), (int)(s / 60) % 60);
}

void sn_progress_update(SnProgress *p, uint64_t spp, double elapsed)
{
    if (!p->enabled) return;
    double frac = 0;
    if (p->target_spp) frac = (double)spp / (double)p->target_spp;
    if (p->target_seconds > 0 && elapsed / p->target_seconds > frac) frac = elapsed / p->target_seconds;
    if (frac > 1) frac = 1;
    int decile = (int)(frac * 10);
    int due = p->tty ? elapsed - p->last_draw >= 0.1 : (decile > p->last_decile || elapsed - p->last_draw >= 10);
    if (!due && frac < 1) return;
    if (!p->tty && frac >= 1 && p->last_decile >= 10) return;
    p->last_draw = elapsed;
    p->last_decile = decile;
    double rate = elapsed > 0 ? p->pixels * (double)spp / elapsed / 1e6 : 0;
    char el[16], eta[16], tgt[32], est[96] = "";
    if (p->has_est && (elapsed - p->est_at <= SN_PROGRESS_FRESH || p->est_spp == spp))
        snprintf(est, sizeof est, "  est. RMSE %.3g relMSE %.3g", p->est_rmse, p->est_relmse);
    else if (p->has_est) /* an older estimate says when it was taken */
        snprintf(est, sizeof est, "  est. RMSE %.3g relMSE %.3g at %llu spp", p->est_rmse, p->est_relmse,
                 (unsigned long long)p->est_spp);
    format_time(elapsed, el, sizeof el);
    format_time(frac > 0 ? elapsed * (1 - frac) / frac : -1, eta, sizeof eta);
    if (p->target_spp)
        snprintf(tgt, sizeof tgt, "/%llu", (unsigned long long)p->target_spp);
    else
        tgt[0] = 0;
    if (p->tty) {
        char bar[31];
        int fill = (int)(frac * 30);
        for (int i = 0; i < 30; ++i) bar[i] = i < fill ? '#' : '.';
        bar[30] = 0;
        fprintf(stderr, "\r[%s] %3d%%  %llu%s spp%s  %.2f Msamples/s  elapsed %s  ETA %s\033[K", bar,
                (int)(frac * 100), (unsigned long long)spp, tgt, est, rate, el, eta);
        fflush(stderr);
        sn_progress_on_line = 1;
    } else {
        fprintf(stderr, "progress: %3d%%  %llu%s spp%s  %.2f Msamples/s  elapsed %s  ETA %s\n", (int)(frac * 100),
                (unsigned long long)spp, tgt, est, rate, el, eta);
    }
    p->drawn = 1;
    fflush(stderr);
}

void sn_progress_end(SnProgress *p)
{
    if (p->enabled && p->tty && p->drawn && sn_progress_on_line) fputc('\n', stderr);
    sn_progress_on_line = 0;
    p->drawn = 0;
}
