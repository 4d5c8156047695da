/* util.c — small host helpers. */
#include "util.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

double sn_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

char *sn_read_file(const char *path, size_t *size, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "cannot read %s: %s", path, strerror(errno));
        return NULL;
    }
    size_t cap = 4096, n = 0;
    char *buf = malloc(cap);
    while (buf) {
        if (n + 1 >= cap) {
            char *grown = realloc(buf, cap * 2);
            if (!grown) {
                free(buf);
                buf = NULL;
                break;
            }
            buf = grown;
            cap *= 2;
        }
        size_t got = fread(buf + n, 1, cap - n - 1, f);
        n += got;
        if (got == 0) break;
    }
    int bad = ferror(f);
    fclose(f);
    if (!buf || bad) {
        free(buf);
        snprintf(err, errlen, "cannot read %s: %s", path, buf ? "read error" : "out of memory");
        return NULL;
    }
    buf[n] = 0;
    if (size) *size = n;
    return buf;
}

void sn_vec3_unsubnormal(const double v[3], double out[3])
{
    double m = fmax(fabs(v[0]), fmax(fabs(v[1]), fabs(v[2])));
    int e = 0;
    if (m > 0 && m < 0x1p-300) frexp(m, &e);
    for (int i = 0; i < 3; ++i) out[i] = ldexp(v[i], -e);
}

void sn_fmt_real(char *buf, size_t n, double v)
{
    int digits = 1;
    while (digits < 17) {
        snprintf(buf, n, "%.*g", digits, v);
        if (strtod(buf, NULL) == v) break;
        ++digits;
    }
    /* whole numbers below 1e15 in full (100, not 1e+02) */
    double a = fabs(v);
    if (a >= 1 && a < 1e15) {
        int whole = (int)floor(log10(a)) + 1;
        if (whole > digits) digits = whole;
    }
    snprintf(buf, n, "%.*g", digits, v);
}

static const char *digits_end(const char *p)
{
    while (*p >= '0' && *p <= '9') ++p;
    return p;
}

int sn_json_number_syntax(const char *text)
{
    const char *p = text;
    if (*p == '-') ++p;
    if (*p == '0')
        ++p;
    else if (*p >= '1' && *p <= '9')
        p = digits_end(p);
    else
        return 0;
    if (*p == '.') {
        const char *q = digits_end(p + 1);
        if (q == p + 1) return 0;
        p = q;
    }
    if (*p == 'e' || *p == 'E') {
        ++p;
        if (*p == '+' || *p == '-') ++p;
        const char *q = digits_end(p);
        if (q == p) return 0;
        p = q;
    }
    return *p == '\0';
}

const char *sn_file_kind(unsigned mode)
{
    if (S_ISDIR(mode)) return "a directory";
    if (S_ISFIFO(mode)) return "a FIFO";
    if (S_ISCHR(mode)) return "a character device";
    if (S_ISBLK(mode)) return "a block device";
    if (S_ISSOCK(mode)) return "a socket";
    return "an unknown kind of file";
}

void sn_announce(const char *stage)
{
    const char *path = getenv("SNELL_READY_FILE");
    if (!path || !*path) return;
    int fd = open(path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (fd < 0) return;
    char line[4400];
    int n = snprintf(line, sizeof line, "%s\n", stage);
    if (n > 0 && (size_t)n < sizeof line) {
        ssize_t rc = write(fd, line, (size_t)n); /* one write: whole lines, even from several ranks */
        (void)rc;
    }
    close(fd);
}

volatile int sn_stderr_fd = 2;

int sn_capture_stderr(SnCapture *c)
{
    fflush(stderr);
    FILE *f = tmpfile();
    if (!f) return -1;
    c->file = dup(fileno(f));
    fclose(f);
    c->saved = c->file >= 0 ? fcntl(2, F_DUPFD_CLOEXEC, 3) : -1;
    if (c->saved < 0 || dup2(c->file, 2) < 0) {
        if (c->saved >= 0) close(c->saved);
        if (c->file >= 0) close(c->file);
        return -1;
    }
    sn_stderr_fd = c->saved;
    return 0;
}

void sn_capture_end(SnCapture *c, int show)
{
    fflush(stderr);
    dup2(c->saved, 2);
    sn_stderr_fd = 2;
    close(c->saved);
    if (show && lseek(c->file, 0, SEEK_SET) == 0) {
        char buf[8192];
        ssize_t n;
        while ((n = read(c->file, buf, sizeof buf)) > 0)
            if (write(2, buf, (size_t)n) != n) break;
    }
    close(c->file);
}
