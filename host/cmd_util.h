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

/* Stopping on a signal, one mechanism for every command and for the ranks of an MPI render.
 * sn_catch_signals handles SIGINT (Ctrl-C), SIGTERM (kill, timeout, batch schedulers) and SIGHUP
 * (the terminal went away) alike: the first sets sn_interrupted to its number, so that the command
 * finishes the pass in flight, writes what it has and exits 128 + that number (130, 143, 129), and
 * prints at once "snell: interrupted (SIGINT): NOTE" when `note` is not NULL. The same signal again
 * ends the process at once, by that signal, after removing the temporary file being written
 * (tempfiles.h): the output keeps its previous complete version, if any. Another of the three after
 * the first is only recorded (mpirun follows a Ctrl-C with SIGTERM). A signal the process started
 * with ignored (SIG_IGN: nohup's SIGHUP, SIGINT in a background job of a shell) stays ignored.
 * A rendering command calls it first thing, with a note for its start-up, and changes the note
 * with sn_signal_note once the render is about to start. */
extern volatile sig_atomic_t sn_interrupted;
/* The start-up note of the rendering commands. */
#define SN_STARTUP_NOTE "stopping before the render starts, writing nothing (the same signal again stops at once)"
void sn_catch_signals(const char *note);
/* Puts back the handlers (and SIG_IGN where the process started with it) that a library replaced:
 * PoCL's LLVM installs its own handlers for SIGINT, SIGTERM and SIGHUP (over SIG_IGN too) on its
 * first compile, and under ASan its handler crashed on a SIGTERM. Called after the kernel build and
 * the first launch (which finishes the compile); returns how many were replaced. */
int sn_signals_reassert(void);
/* The note a first signal prints from now on (NULL: none). */
void sn_signal_note(const char *note);
/* For a command with no render to finish (merge, compare, info, devices): the three signals end
 * the process at once, by that signal, after removing the temporary file being written; those
 * ignored at start stay ignored. */
void sn_catch_signals_fatal(void);
/* Whether sig (one of the three) was ignored (SIG_IGN) when the process started. */
int sn_signal_ignored_at_start(int sig);
/* Seconds since `sig` (one of the three) first arrived, or -1 if it has not. */
double sn_seconds_since_signal(int sig);
/* "SIGINT", "SIGTERM", "SIGHUP" or "a signal". */
const char *sn_signal_name(int sig);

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

/* 0 if the file systems of paths[0..n) have room for bytes[i] more bytes each (outputs on the same
 * file system add up; an output being replaced is not counted as freed, since its new version is
 * written before the rename), else -1 and "cannot write PATH: ..." in err. */
int sn_check_free_space(const char *const *paths, const unsigned long long *bytes, int n, char *err, size_t errlen);

/* Whether an executable named `name` is on $PATH. */
int sn_have_program(const char *name);

#endif
