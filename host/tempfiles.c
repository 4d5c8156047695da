/* tempfiles.c — temporary files of outputs: names, the one in flight, stale ones (see tempfiles.h). */
#include "tempfiles.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static char in_flight[8192];
static volatile sig_atomic_t have_in_flight;

int sn_temp_begin(const char *path, const char *suffix, char *tmp, size_t n)
{
    static char cleaned[8192]; /* the output whose directory was last searched: once is enough */
    int len = snprintf(tmp, n, "%s.tmp.%ld%s", path, (long)getpid(), suffix);
    if (len < 0 || (size_t)len >= n || (size_t)len >= sizeof in_flight) return -1;
    if (strcmp(cleaned, path) != 0) {
        sn_temp_remove_stale(path);
        snprintf(cleaned, sizeof cleaned, "%s", path);
    }
    have_in_flight = 0;
    memcpy(in_flight, tmp, (size_t)len + 1);
    have_in_flight = 1;
    return 0;
}

void sn_temp_end(void)
{
    have_in_flight = 0;
}

void sn_temp_remove_in_flight(void)
{
    if (have_in_flight) unlink(in_flight);
}

int sn_atomic_write(const char *path, const char *suffix, int (*fill)(void *user, const char *tmp, char *err,
                    size_t errlen), void *user, char *err, size_t errlen)
{
    char tmp[4200];
    if (sn_temp_begin(path, suffix, tmp, sizeof tmp)) {
        snprintf(err, errlen, "cannot write %s: the path is too long", path);
        return -1;
    }
    int e = 0;
    if (fill(user, tmp, err, errlen) == 0) {
        /* fsync before rename: else a crash soon after can leave the new name on a file whose data
         * never reached the disk */
        int fd = open(tmp, O_RDONLY | O_CLOEXEC);
        if (fd < 0 || fsync(fd) != 0) e = errno;
        if (fd >= 0) close(fd);
        if (e == 0 && rename(tmp, path) != 0) e = errno;
        if (e == 0) {
            sn_temp_end();
            return 0;
        }
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(e));
    }
    unlink(tmp);
    sn_temp_end();
    return -1;
}

/* Whether name is BASE.tmp.DIGITS with one of snell's suffixes; the digits' value in *pid. */
static int stale_name(const char *name, const char *base, long *pid)
{
    size_t bl = strlen(base);
    if (strncmp(name, base, bl) != 0 || strncmp(name + bl, ".tmp.", 5) != 0) return 0;
    const char *d = name + bl + 5, *e = d;
    while (*e >= '0' && *e <= '9') ++e;
    if (e == d || e - d > 9 || (*e && strcmp(e, ".png") != 0 && strcmp(e, ".probe") != 0)) return 0;
    *pid = strtol(d, NULL, 10);
    return *pid > 0;
}

int sn_temp_remove_stale(const char *path)
{
    char dir[8192];
    const char *slash = strrchr(path, '/'), *base = slash ? slash + 1 : path;
    if (!*base) return 0;
    if (slash)
        snprintf(dir, sizeof dir, "%.*s", slash == path ? 1 : (int)(slash - path), path);
    else
        snprintf(dir, sizeof dir, ".");
    DIR *d = opendir(dir);
    if (!d) return 0;
    int removed = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        long pid;
        if (!stale_name(e->d_name, base, &pid) || pid == (long)getpid()) continue;
        /* gone: no such process (EPERM means it exists under another user) */
        if (kill((pid_t)pid, 0) == 0 || errno != ESRCH) continue;
        char full[16384];
        snprintf(full, sizeof full, "%s/%s", dir, e->d_name);
        struct stat st;
        if (lstat(full, &st) == 0 && S_ISREG(st.st_mode) && unlink(full) == 0) ++removed;
    }
    closedir(d);
    return removed;
}
