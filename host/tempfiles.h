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
/* Removes PATH.tmp.PID, PATH.tmp.PID.png and PATH.tmp.PID.probe (regular files, PID all digits)
 * whose process no longer exists on this machine; nothing else. Returns how many it removed. */
int sn_temp_remove_stale(const char *path);

#endif
