/* tempfiles.h — the temporary files an output is written to before it is renamed into place:
 * PATH.tmp.PID (with a suffix for some writers). The one being written is recorded, so that a
 * signal that ends the process can remove it; a process killed outright (SIGKILL, a crash) leaves
 * its own behind, and the next write of the same PATH removes those of processes that are gone. */
#ifndef SNELL_TEMPFILES_H
#define SNELL_TEMPFILES_H

#include <stddef.h>
#include <sys/stat.h>

/* Builds PATH.tmp.<pid><suffix> (suffix "" or e.g. ".png") into tmp, removes the stale temporary
 * files of PATH, and records tmp as the file in flight. -1 when it does not fit in n bytes. */
int sn_temp_begin(const char *path, const char *suffix, char *tmp, size_t n);
/* The file in flight was renamed into place or removed. */
void sn_temp_end(void);
/* Removes the file in flight, if any; async-signal-safe (for signal handlers). */
void sn_temp_remove_in_flight(void);
/* The file an output PATH names: PATH with its symbolic links followed (each relative one from its
 * own directory, at most 40) to their last target, which need not exist. 0, or -1 with errno. */
int sn_output_target(const char *path, char *out, size_t n);
/* Whether an output's target (sn_output_target of path) may be replaced by a new regular file:
 * 0 when there is none yet, 1 when it is a regular file with one link (its stat in *st), -1 with
 * "cannot write PATH: reason" in err for a directory, a device, a FIFO or a socket (outputs
 * replace only regular files) and a file with more hard links (replacing it would break them). */
int sn_output_replaceable(const char *path, const char *target, struct stat *st, char *err, size_t errlen);
/* Writes PATH atomically: fill(user, tmp, ...) writes the whole file under the temporary name tmp
 * (TARGET.tmp.PID<suffix> beside PATH's target, through its symbolic links; in flight meanwhile),
 * which is then fsynced, given the mode (and, where allowed, the owner) of the file it replaces
 * and renamed over the target; on any failure it is removed and PATH keeps its previous version.
 * What sn_output_replaceable refuses is refused here too. fill returns 0, or -1 with a message in
 * err (naming PATH). 0, or -1 with err ("cannot write PATH: reason"). The writer of every output,
 * the images included (image.c's fill functions write tmp on their own descriptor). */
int sn_atomic_write(const char *path, const char *suffix, int (*fill)(void *user, const char *tmp, char *err,
                    size_t errlen), void *user, char *err, size_t errlen);
/* Removes PATH.tmp.PID, PATH.tmp.PID.png and PATH.tmp.PID.probe (regular files, PID all digits)
 * whose process no longer exists on this machine; nothing else. Returns how many it removed. */
int sn_temp_remove_stale(const char *path);

#endif
