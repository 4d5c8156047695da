/* cmd_util.c — option numbers, Ctrl-C and output checks for the analysis commands. */
#include "cmd_util.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "util.h"

volatile sig_atomic_t sn_interrupted;

int sn_opt_number(const char *command, const char *name, const char *text, double lo, double hi, int integer,
                  double *out)
{
    /* the syntax a scene file accepts for the same setting: no hex, no 1e2 for an integer */
    double v = sn_json_number_syntax(text, integer) ? strtod(text, NULL) : NAN;
    if (!(v >= lo && v <= hi)) {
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

static void on_sigint(int sig)
{
    (void)sig;
    sn_interrupted = 1;
}

void sn_catch_sigint(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_sigint;
    sa.sa_flags = SA_RESETHAND;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
}

int sn_check_writable(const char *path, char *err, size_t errlen)
{
    struct stat st; /* the probe beside a directory would succeed, and the final rename fail */
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode)) {
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(EISDIR));
        return -1;
    }
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.tmp.%ld.probe", path, (long)getpid());
    int fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd < 0) {
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(errno));
        return -1;
    }
    close(fd);
    unlink(tmp);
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
