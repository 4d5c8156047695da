/* util.h — small host helpers: clocks, whole-file reads, exit codes, tiny vectors. */
#ifndef SNELL_UTIL_H
#define SNELL_UTIL_H

#include <stddef.h>

/* Exit codes (README: "Exit codes and signals"). */
#define SN_EXIT_OK 0
#define SN_EXIT_INPUT 1
#define SN_EXIT_USAGE 2
#define SN_EXIT_SYSTEM 3
#define SN_EXIT_SIGNAL(sig) (128 + (sig)) /* stopped by a signal, the image so far written: 130 for SIGINT */

#ifndef SNELL_VERSION
#define SNELL_VERSION "0.0.0"
#endif

double sn_now(void); /* monotonic seconds */
/* Whole file, NUL-terminated; NULL with "cannot read PATH: reason" in err. */
char *sn_read_file(const char *path, size_t *size, char *err, size_t errlen);
/* v times a power of two (exact: the direction is unchanged) bringing its largest component into
 * [0.5, 1) when every component is below 2^-300, where squares and cross products underflow;
 * any other vector is copied unchanged. */
void sn_vec3_unsubnormal(const double v[3], double out[3]);

/* With SNELL_READY_FILE set, appends the line `stage` to that file (created if need be): a sign
 * for scripts and tests to wait for instead of a sleep. The stages: "signals" (a rendering
 * command's handlers are in place, first thing), "render" (the first pass is about to be
 * launched), "write PATH" (an output's temporary file beside PATH is about to be written). */
void sn_announce(const char *stage);

/* Where a message must go while stderr is captured (a signal handler's line): the descriptor of
 * the process's stderr, 2 or its copy meanwhile. */
extern volatile int sn_stderr_fd;
/* Catching what a library writes to fd 2 (PoCL's compiler), to show it only when needed. */
typedef struct {
    int saved, file;
} SnCapture;
/* Sends fd 2 to an unnamed temporary file: 0, or -1 (nothing changed) when it cannot. */
int sn_capture_stderr(SnCapture *c);
/* Restores fd 2 and, with show, copies to it what was caught; the file is closed. */
void sn_capture_end(SnCapture *c, int show);

/* "a FIFO", "a character device", ... for a file that is not regular (st_mode from stat). */
const char *sn_file_kind(unsigned mode);
/* v in the fewest significant digits that read back as v (-0.1, not -0.10000000000000001). */
void sn_fmt_real(char *buf, size_t n, double v);
/* Whether text is a number as JSON writes one (what a scene file accepts): -?(0|[1-9][0-9]*), an
 * optional fraction .[0-9]+ and exponent [eE][+-]?[0-9]+. No hex, no inf or nan, no sign '+', no
 * spaces. An integer setting takes any such number whose value is integral (64, 64.0, 6.4e1), in a
 * scene file as on the command line. */
int sn_json_number_syntax(const char *text);

#endif
