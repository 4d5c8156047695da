/* progress.h — progress on stderr during long work: a redrawn bar on a terminal, plain lines
 * (every 10% or 10 s) otherwise. */
#ifndef SNELL_PROGRESS_H
#define SNELL_PROGRESS_H

#include <signal.h>
#include <stdint.h>

typedef struct {
    int enabled, tty;
    uint64_t target_spp; /* 0: open-ended (time-limited) */
    double target_seconds;
    double pixels;
    double last_draw;
    int last_decile;
    int drawn;
    int has_est;              /* the estimated error is known: shown beside the spp */
    double est_rmse, est_relmse;
    uint64_t est_spp;         /* the spp it was taken at */
    double est_at;            /* and when (the elapsed seconds of sn_progress_update) */
} SnProgress;

/* 1 while a terminal bar is the last thing on stderr's line (no newline after it): a signal
 * handler printing a line (cmd_util.h) starts a new line first. */
extern volatile sig_atomic_t sn_progress_on_line;

void sn_progress_start(SnProgress *p, int enabled, uint64_t target_spp, double target_seconds, double pixels);
void sn_progress_update(SnProgress *p, uint64_t spp, double elapsed);
void sn_progress_end(SnProgress *p); /* ends the bar's line */
/* The image's estimated error (host/estimate.h), taken at `spp` after `elapsed` seconds, shown from
 * the next update on; once it is older than SN_PROGRESS_FRESH seconds the line says the spp it was
 * taken at ("est. RMSE 0.02 relMSE 0.1 at 64 spp"). The caller passes only estimates it trusts. */
void sn_progress_estimate(SnProgress *p, double rmse, double relmse, uint64_t spp, double elapsed);
#define SN_PROGRESS_FRESH 1.0

#endif
