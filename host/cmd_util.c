/* cmd_util.c — option numbers, Ctrl-C and output checks for the analysis commands. */
#include "cmd_util.h"

#include <errno.h>
#include <ctype.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <time.h>
#include <unistd.h>

#include "progress.h"
#include "tempfiles.h"
#include "util.h"

volatile sig_atomic_t sn_interrupted;

int sn_opt_number(const char *command, const char *name, const char *text, double lo, double hi, int integer,
                  double *out)
{
    /* the syntax a scene file accepts for the same setting: no hex, no '+', no inf */
    double v = sn_json_number_syntax(text) ? strtod(text, NULL) : NAN;
    if (!(v >= lo && v <= hi) || (integer && v != floor(v))) {
        char l[32], h[32];
        if (integer) {
            snprintf(l, sizeof l, "%.0f", lo);
            snprintf(h, sizeof h, "%.0f", hi);
        } else {
            sn_fmt_real(l, sizeof l, lo);
            sn_fmt_real(h, sizeof h, hi);
        }
        fprintf(stderr, "snell %s: --%s: expected %s in %s..%s, got '%s'\n", command, name,
                integer ? "an integer" : "a number", l, h, text);
        return -1;
    }
    *out = v;
    return 0;
}

/* ---- signals ------------------------------------------------------------------------------ */

static const int k_signals[3] = {SIGINT, SIGTERM, SIGHUP};
static struct timespec signal_at[3];
static volatile sig_atomic_t signal_seen[3];
/* the note the handler prints: two buffers, note_which the one in effect (sn_signal_note fills
 * the other, then switches), so a handler never reads a half-written note */
static char note_lines[2][4400];
static size_t note_lens[2];
static volatile sig_atomic_t note_which;
static volatile sig_atomic_t fatal_mode;
/* what the process started with: a signal ignored then stays ignored (nohup, background jobs) */
static int start_read, ignored_at_start[3];

const char *sn_signal_name(int sig)
{
    return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : sig == SIGHUP ? "SIGHUP" : "a signal";
}

static void say(const char *s)
{
    ssize_t rc = write(sn_stderr_fd, s, strlen(s)); /* async-signal-safe; nothing to do if it fails */
    (void)rc;
}

static void on_signal(int sig)
{
    int k = sig == SIGINT ? 0 : sig == SIGTERM ? 1 : 2;
    if (fatal_mode || (signal_seen[k] && sn_interrupted)) {
        /* a command without a render to finish, or the same signal again: stop now, leaving no
         * temporary file */
        sn_temp_remove_in_flight();
        signal(sig, SIG_DFL);
        raise(sig); /* delivered when the handler returns */
        return;
    }
    clock_gettime(CLOCK_MONOTONIC, &signal_at[k]); /* async-signal-safe */
    signal_seen[k] = 1;
    if (sn_interrupted) return;
    sn_interrupted = sig;
    int w = note_which;
    if (!note_lens[w]) return;
    if (sn_progress_on_line) {
        say("\n");
        sn_progress_on_line = 0;
    }
    say("snell: interrupted (");
    say(sn_signal_name(sig));
    say("): ");
    ssize_t rc = write(sn_stderr_fd, note_lines[w], note_lens[w]);
    (void)rc;
}

int sn_signal_ignored_at_start(int sig)
{
    if (!start_read) {
        for (int k = 0; k < 3; ++k) {
            struct sigaction old;
            ignored_at_start[k] = sigaction(k_signals[k], NULL, &old) == 0 && old.sa_handler == SIG_IGN;
        }
        start_read = 1;
    }
    for (int k = 0; k < 3; ++k)
        if (k_signals[k] == sig) return ignored_at_start[k];
    return 0;
}

/* on_signal for each signal not ignored at start, the three blocked while it runs */
static void set_handlers(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    for (int k = 0; k < 3; ++k) sigaddset(&sa.sa_mask, k_signals[k]);
    for (int k = 0; k < 3; ++k)
        if (!ignored_at_start[k]) sigaction(k_signals[k], &sa, NULL);
}

static void install(int fatal)
{
    sn_signal_ignored_at_start(SIGINT); /* read before the first handler replaces them */
    fatal_mode = fatal;
    for (int k = 0; k < 3; ++k) signal_seen[k] = 0;
    set_handlers();
}

int sn_signals_reassert(void)
{
    if (!start_read) return 0; /* never installed */
    int replaced = 0;
    for (int k = 0; k < 3; ++k) {
        struct sigaction old;
        if (sigaction(k_signals[k], NULL, &old) != 0) continue;
        if (ignored_at_start[k] ? old.sa_handler != SIG_IGN : old.sa_handler != on_signal) {
            ++replaced;
            if (ignored_at_start[k]) {
                struct sigaction ign;
                memset(&ign, 0, sizeof ign);
                ign.sa_handler = SIG_IGN;
                sigemptyset(&ign.sa_mask);
                sigaction(k_signals[k], &ign, NULL);
            }
        }
    }
    if (replaced) set_handlers(); /* the handlers again, signal_seen and the mode kept */
    return replaced;
}

void sn_signal_note(const char *note)
{
    int w = !note_which;
    note_lens[w] = 0;
    if (note) {
        snprintf(note_lines[w], sizeof note_lines[w], "%s\n", note);
        note_lens[w] = strlen(note_lines[w]);
    }
    note_which = w;
}

void sn_catch_signals(const char *note)
{
    sn_signal_note(note);
    install(0);
    sn_announce("signals");
}

void sn_catch_signals_fatal(void)
{
    sn_signal_note(NULL);
    install(1);
}

double sn_seconds_since_signal(int sig)
{
    int k = sig == SIGINT ? 0 : sig == SIGTERM ? 1 : sig == SIGHUP ? 2 : -1;
    if (k < 0 || !signal_seen[k]) return -1;
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)(now.tv_sec - signal_at[k].tv_sec) + 1e-9 * (double)(now.tv_nsec - signal_at[k].tv_nsec);
}

int sn_opt_path(const char *command, const char *option, const char *path)
{
    if (path && *path) return 0;
    fprintf(stderr, "snell %s: %s: expected a path, got an empty string\n", command, option);
    return -1;
}

int sn_check_image_ext(const char *command, const char *option, const char *path, const char *ext, const char *what)
{
    static const char *const images[] = {"exr", "png", "jpg", "jpeg", "tif", "tiff", "hdr", "bmp", "ppm", "pfm",
                                         "webp", "gif"};
    const char *base = strrchr(path, '/'), *dot = strrchr(base ? base + 1 : path, '.');
    if (!dot || !dot[1]) return 0;
    char lower[8];
    size_t n = 0;
    for (; n < sizeof lower - 1 && dot[1 + n]; ++n) lower[n] = (char)tolower((unsigned char)dot[1 + n]);
    if (dot[1 + n]) return 0; /* longer than any image extension */
    lower[n] = '\0';
    if (strcmp(lower, ext) == 0) return 0;
    for (size_t i = 0; i < sizeof images / sizeof *images; ++i)
        if (strcmp(lower, images[i]) == 0) {
            fprintf(stderr, "snell %s: %s %s: %s writes %s; give it a .%s name\n", command, option, path, option,
                    what, ext);
            return -1;
        }
    return 0;
}

/* PATH made absolute, its directory resolved (realpath) as far as it exists, "." and ".." of the
 * rest removed by hand: two spellings of a file that does not exist yet come out the same. */
static void resolve_path(const char *path, char *out, size_t n)
{
    char dir[PATH_MAX], abs[2 * PATH_MAX + 2];
    if (path[0] == '/' || !getcwd(dir, sizeof dir))
        snprintf(abs, sizeof abs, "%s", path);
    else
        snprintf(abs, sizeof abs, "%s/%s", dir, path);
    /* normalise: split on '/', drop "" and ".", pop on ".." */
    char *parts[1024], *save = NULL;
    int k = 0;
    for (char *t = strtok_r(abs, "/", &save); t && k < 1024; t = strtok_r(NULL, "/", &save)) {
        if (strcmp(t, ".") == 0) continue;
        if (strcmp(t, "..") == 0) {
            if (k) --k;
            continue;
        }
        parts[k++] = t;
    }
    /* the longest prefix that exists, resolved; the rest appended */
    size_t o = 0;
    out[0] = '\0';
    int resolved = 0;
    for (int cut = k; cut >= 0 && !resolved; --cut) {
        char prefix[2 * PATH_MAX + 2] = "", real[PATH_MAX];
        size_t len = 0;
        for (int i = 0; i < cut; ++i) len += (size_t)snprintf(prefix + len, sizeof prefix - len, "/%s", parts[i]);
        if (!realpath(cut ? prefix : "/", real)) continue;
        o = (size_t)snprintf(out, n, "%s", strcmp(real, "/") == 0 ? "" : real);
        for (int i = cut; i < k && o < n; ++i) o += (size_t)snprintf(out + o, n - o, "/%s", parts[i]);
        resolved = 1;
    }
    if (!resolved || !out[0]) snprintf(out, n, "/");
}

int sn_same_file(const char *a, const char *b)
{
    struct stat sa, sb;
    int ea = stat(a, &sa) == 0, eb = stat(b, &sb) == 0;
    if (ea && eb) return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
    if (ea || eb) return 0;
    char ra[2 * PATH_MAX + 2], rb[2 * PATH_MAX + 2];
    resolve_path(a, ra, sizeof ra);
    resolve_path(b, rb, sizeof rb);
    return strcmp(ra, rb) == 0;
}

int sn_check_distinct_files(const SnNamedPath *inputs, int n_in, const SnNamedPath *outputs, int n_out, char *err,
                            size_t errlen)
{
    for (int i = 0; i < n_out; ++i) {
        const SnNamedPath *o = &outputs[i];
        if (!o->path) continue;
        for (int j = 0; j < n_in; ++j)
            if (inputs[j].path && sn_same_file(o->path, inputs[j].path)) {
                snprintf(err, errlen, "%s %s is the same file as %s %s: an output must not overwrite an input",
                         o->label, o->path, inputs[j].label, inputs[j].path);
                return -1;
            }
        for (int j = 0; j < i; ++j)
            if (outputs[j].path && sn_same_file(o->path, outputs[j].path)) {
                snprintf(err, errlen, "%s %s is the same file as %s %s: give each output its own path", o->label,
                         o->path, outputs[j].label, outputs[j].path);
                return -1;
            }
    }
    return 0;
}

int sn_check_writable(const char *path, char *err, size_t errlen)
{
    /* the target through symbolic links; only a regular file (with no other hard link) is replaced */
    char target[4200], tmp[4400];
    struct stat st;
    if (sn_output_target(path, target, sizeof target) != 0) {
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(errno));
        return -1;
    }
    if (sn_output_replaceable(path, target, &st, err, errlen) < 0) return -1;
    if (sn_temp_begin(target, ".probe", tmp, sizeof tmp)) {
        snprintf(err, errlen, "cannot write %s: the path is too long", path);
        return -1;
    }
    int fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd < 0) {
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(errno));
        sn_temp_end();
        return -1;
    }
    close(fd);
    unlink(tmp);
    sn_temp_end();
    return 0;
}

/* The directory an output will be created in (its target's, through symbolic links), for statvfs. */
static void dir_of(const char *output, char *dir, size_t n)
{
    char path[4200];
    if (sn_output_target(output, path, sizeof path) != 0) snprintf(path, sizeof path, "%s", output);
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(dir, n, ".");
    else
        snprintf(dir, n, "%.*s", slash == path ? 1 : (int)(slash - path), path);
}

int sn_check_free_space(const char *const *paths, const unsigned long long *bytes, int n, char *err, size_t errlen)
{
    for (int i = 0; i < n; ++i) {
        if (!paths[i]) continue;
        char dir[4200];
        struct stat di;
        struct statvfs vf;
        dir_of(paths[i], dir, sizeof dir);
        if (stat(dir, &di) != 0 || statvfs(dir, &vf) != 0) continue; /* sn_check_writable reports it */
        /* root may write into the blocks reserved for it */
        unsigned long long avail = (unsigned long long)(geteuid() == 0 ? vf.f_bfree : vf.f_bavail) * vf.f_frsize;
        unsigned long long need = 0;
        int first = 1;
        for (int j = 0; j < n; ++j) {
            char dj[4200];
            struct stat sj;
            if (!paths[j]) continue;
            dir_of(paths[j], dj, sizeof dj);
            if (stat(dj, &sj) != 0 || sj.st_dev != di.st_dev) continue;
            if (j < i) first = 0; /* this file system was checked with an earlier path */
            need += bytes[j];
        }
        if (first && need > avail) {
            snprintf(err, errlen, "cannot write %s: its file system has %.1f MiB free, and the image%s needs up to "
                     "%.1f MiB", paths[i], (double)avail / 1048576.0, need > bytes[i] ? " with its preview" : "",
                     (double)need / 1048576.0);
            return -1;
        }
    }
    return 0;
}

int sn_have_program(const char *name)
{
    const char *path = getenv("PATH");
    if (!path || !*path) return 0;
    while (*path) {
        const char *colon = strchr(path, ':');
        size_t len = colon ? (size_t)(colon - path) : strlen(path);
        char buf[4096];
        if (len == 0)
            snprintf(buf, sizeof buf, "./%s", name);
        else
            snprintf(buf, sizeof buf, "%.*s/%s", (int)len, path, name);
        if (access(buf, X_OK) == 0) return 1;
        path += len;
        if (*path == ':') ++path;
    }
    return 0;
}
