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

#include "util.h"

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

int sn_output_target(const char *path, char *out, size_t n)
{
    char cur[4200], link[4200];
    if (snprintf(cur, sizeof cur, "%s", path) >= (int)sizeof cur) {
        errno = ENAMETOOLONG;
        return -1;
    }
    for (int hops = 0;; ++hops) {
        struct stat st;
        if (lstat(cur, &st) != 0 || !S_ISLNK(st.st_mode)) break; /* the target, or nothing there yet */
        if (hops == 40) {
            errno = ELOOP;
            return -1;
        }
        ssize_t len = readlink(cur, link, sizeof link - 1);
        if (len < 0) return -1;
        link[len] = '\0';
        const char *slash = strrchr(cur, '/');
        char next[8500];
        if (link[0] == '/' || !slash) /* absolute, or relative to the link's directory: "." */
            snprintf(next, sizeof next, "%s", link);
        else
            snprintf(next, sizeof next, "%.*s/%s", (int)(slash - cur), cur, link);
        if (strlen(next) >= sizeof cur) {
            errno = ENAMETOOLONG;
            return -1;
        }
        memcpy(cur, next, strlen(next) + 1);
    }
    if (strlen(cur) >= n) {
        errno = ENAMETOOLONG;
        return -1;
    }
    memcpy(out, cur, strlen(cur) + 1);
    return 0;
}

int sn_output_replaceable(const char *path, const char *target, struct stat *st, char *err, size_t errlen)
{
    if (stat(target, st) != 0) {
        if (errno == ENOENT) return 0; /* a new file (a dangling link: its target is created) */
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(errno));
        return -1;
    }
    if (S_ISDIR(st->st_mode)) {
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(EISDIR));
        return -1;
    }
    if (!S_ISREG(st->st_mode)) {
        snprintf(err, errlen, "cannot write %s: it is %s, not a regular file (outputs replace only regular files)",
                 path, sn_file_kind(st->st_mode));
        return -1;
    }
    if (st->st_nlink > 1) {
        snprintf(err, errlen, "cannot write %s: it has %lu hard links, which replacing it would break (remove it "
                 "or choose another path)", path, (unsigned long)st->st_nlink);
        return -1;
    }
    return 1;
}

int sn_atomic_write(const char *path, const char *suffix, int (*fill)(void *user, const char *tmp, char *err,
                    size_t errlen), void *user, char *err, size_t errlen)
{
    char target[4200], tmp[4400];
    struct stat st;
    if (sn_output_target(path, target, sizeof target) != 0) {
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(errno));
        return -1;
    }
    int exists = sn_output_replaceable(path, target, &st, err, errlen);
    if (exists < 0) return -1;
    if (sn_temp_begin(target, suffix, tmp, sizeof tmp)) {
        snprintf(err, errlen, "cannot write %s: the path is too long", path);
        return -1;
    }
    char stage[4400];
    snprintf(stage, sizeof stage, "write %s", path);
    sn_announce(stage);
    int e = 0;
    if (fill(user, tmp, err, errlen) == 0) {
        /* fsync before rename: else a crash soon after can leave the new name on a file whose data
         * never reached the disk; the file replaced keeps its mode (and, where allowed, owner) */
        int fd = open(tmp, O_RDONLY | O_CLOEXEC);
        if (fd < 0 || fsync(fd) != 0) e = errno;
        if (e == 0 && exists) {
            if (fchmod(fd, st.st_mode & 07777) != 0) e = errno;
            if (fchown(fd, st.st_uid, st.st_gid) != 0) { /* another owner: only root may keep it */
            }
        }
        if (fd >= 0) close(fd);
        if (e == 0 && rename(tmp, target) != 0) e = errno;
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
