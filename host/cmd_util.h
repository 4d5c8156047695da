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

/* Usage checks of a path option, each printing "snell COMMAND: ..." and returning -1 (exit 2):
 * an empty path; a file name whose extension names another image format than `ext` (`what`: what
 * the option writes, for the message), e.g. -o out.png for an EXR. */
int sn_opt_path(const char *command, const char *option, const char *path);
int sn_check_image_ext(const char *command, const char *option, const char *path, const char *ext, const char *what);

/* A file a command reads or writes, with the words that name it in messages ("-o", "the scene"). */
typedef struct {
    const char *label, *path; /* path NULL: not given, skipped */
} SnNamedPath;

/* Whether two paths name the same file: by device and inode when both exist, by resolved path
 * (symbolic links, "." and ".." in the directories) when neither does. */
int sn_same_file(const char *a, const char *b);
/* -1 with "LABEL PATH is the same file as LABEL PATH: ..." in err when an output is one of the
 * inputs, or two outputs are the same file (a usage error: nothing has been read or written). */
int sn_check_distinct_files(const SnNamedPath *inputs, int n_in, const SnNamedPath *outputs, int n_out, char *err,
                            size_t errlen);

/* 0 if PATH can be created (tested with a temporary file beside it), else -1 and
 * "cannot write PATH: reason" in err. */
int sn_check_writable(const char *path, char *err, size_t errlen);

/* Whether an executable named `name` is on $PATH. */
int sn_have_program(const char *name);

#endif
