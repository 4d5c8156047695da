/* tempfiles.h — the temporary files an output is written to before it is renamed into place:
 * PATH.tmp.PID (with a suffix for some writers). The one being written is recorded, so that a
 * signal that ends the process can remove it; a process killed outright (SIGKILL, a crash) leaves
 * its own behind, and the next write of the same PATH removes those of processes that are gone. */
#ifndef SNELL_TEMPFILES_H
#define SNELL_TEMPFILES_H

#include <stddef.h>

/* Builds PATH.tmp.<pid><suffix> (suffix "" or e.g. ".png") into tmp, removes the stale temporary
 * files of PATH, and records tmp as the file in flight. -1 when it does not fit in n bytes. */
int sn_temp_begin(const char *path, const char *suffix, char *tmp, size_t n);
/* The file in flight was renamed into place or removed. */
void sn_temp_end(void);
/* Removes the file in flight, if any; async-signal-safe (for signal handlers). */
void sn_temp_remove_in_flight(void);
/* Writes PATH atomically: fill(user, tmp, ...) writes the whole file under the temporary name tmp
 * (PATH.tmp.PID<suffix>, in flight meanwhile), which is then fsynced and renamed over PATH; on any
 * failure it is removed and PATH keeps its previous version. fill returns 0, or -1 with a message
 * in err (naming PATH). 0, or -1 with err ("cannot write PATH: reason"). The writer of every
 * output but the images, whose writers (image.c) do the same on their own descriptor. */
int sn_atomic_write(const char *path, const char *suffix, int (*fill)(void *user, const char *tmp, char *err,
                    size_t errlen), void *user, char *err, size_t errlen);
/* Removes PATH.tmp.PID, PATH.tmp.PID.png and PATH.tmp.PID.probe (regular files, PID all digits)
 * whose process no longer exists on this machine; nothing else. Returns how many it removed. */
int sn_temp_remove_stale(const char *path);

#endif
