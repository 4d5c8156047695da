/* cmd_util.h — small pieces the analysis commands (compare, reference, converge) share: number
 * options, Ctrl-C, output checks. */
#ifndef SNELL_CMD_UTIL_H
#define SNELL_CMD_UTIL_H

#include <signal.h>
#include <stddef.h>

/* Parses a number option for `snell COMMAND`; prints a usage error and returns -1 when it is
 * not a number (an integer if `integer`) in [lo, hi]. */
int sn_opt_number(const char *command, const char *name, const char *text, double lo, double hi, int integer,
                  double *out);

/* Installs a SIGINT handler that sets sn_interrupted; the first Ctrl-C asks the command to stop
 * after the pass in flight, a second one kills (SA_RESETHAND). */
extern volatile sig_atomic_t sn_interrupted;
void sn_catch_sigint(void);

/* 0 if PATH can be created (tested with a temporary file beside it), else -1 and
 * "cannot write PATH: reason" in err. */
int sn_check_writable(const char *path, char *err, size_t errlen);

/* Whether an executable named `name` is on $PATH. */
int sn_have_program(const char *name);

#endif
