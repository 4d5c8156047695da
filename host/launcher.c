/* launcher.c — MPI launchers seen from the environment (see launcher.h). */
#include "launcher.h"

#include <stdio.h>
#include <stdlib.h>

/* The first of the variables that is set, as an integer (-1: none set). */
static int env_int(const char *const *names, const char **which)
{
    for (; *names; ++names) {
        const char *v = getenv(*names);
        if (v && *v) {
            if (which) *which = *names;
            return atoi(v);
        }
    }
    return -1;
}

/* Open MPI's mpirun sets OMPI_COMM_WORLD_*; PMI launchers (MPICH's hydra, srun) PMI_RANK and
 * PMI_SIZE; PMIx ones (prterun, srun --mpi=pmix) PMIX_RANK, and the job size only through the
 * PMIx server (Slurm also says SLURM_STEP_NUM_TASKS). */
static const char *const k_ranks[] = {"OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK", NULL};

int sn_mpi_launched(int *size, int *rank)
{
    static const char *const sizes[] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_STEP_NUM_TASKS", NULL};
    static const char *const launched[] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "PMI_RANK", NULL};
    int n = env_int(sizes, NULL), r = env_int(k_ranks, NULL);
    *size = n > 0 ? n : 0;
    *rank = r;
    return env_int(launched, NULL) >= 0;
}

int sn_mpi_alone(int *speak, char *err, size_t errlen)
{
    int size, rank;
    *speak = 0;
    if (!sn_mpi_launched(&size, &rank) || size == 1) return 0;
    const char *var = "a launcher variable";
    env_int(k_ranks, &var);
    if (size > 1)
        snprintf(err, errlen, "started as one of %d MPI ranks, but this snell was built without MPI: every rank would "
                 "render and write the same file (rebuild with libopenmpi-dev installed and -DSNELL_WITH_MPI=ON)", size);
    else /* a PMIx launcher says the size only to an MPI library: it cannot be known to be 1 */
        snprintf(err, errlen, "started by an MPI launcher (%s) that does not say the job's size, and this snell was "
                 "built without MPI: each rank would render and write the same file (rebuild with libopenmpi-dev "
                 "installed and -DSNELL_WITH_MPI=ON, or run snell without the launcher)", var);
    *speak = rank <= 0;
    return -1;
}
