/* launcher.h — whether an MPI launcher (mpirun, srun, prterun) started this process, from the
 * environment it sets, before (or without) any MPI library. */
#ifndef SNELL_LAUNCHER_H
#define SNELL_LAUNCHER_H

#include <stddef.h>

/* Whether a launcher started this process; *size: the job size if the environment says (else
 * 0), *rank: this process's rank if it says (else -1). */
int sn_mpi_launched(int *size, int *rank);
/* For a build without MPI: 0 when this process may render on its own (no launcher, or a job of
 * one rank); else -1 with the reason in err, and *speak 1 on rank 0 (or an unknown rank), which
 * prints it, 0 on the others. A job whose size the environment does not give (PMIx) cannot be
 * known to be one. */
int sn_mpi_alone(int *speak, char *err, size_t errlen);

#endif
