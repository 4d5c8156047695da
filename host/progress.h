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
} SnProgress;

/* 1 while a terminal bar is the last thing on stderr's line (no newline after it): a signal
 * handler printing a line (cmd_util.h) starts a new line first. */
extern volatile sig_atomic_t sn_progress_on_line;

void sn_progress_start(SnProgress *p, int enabled, uint64_t target_spp, double target_seconds, double pixels);
void sn_progress_update(SnProgress *p, uint64_t spp, double elapsed);
void sn_progress_end(SnProgress *p); /* ends the bar's line */
/* The image's estimated error (host/estimate.h), shown from the next update on. */
void sn_progress_estimate(SnProgress *p, double rmse, double relmse);

#endif
