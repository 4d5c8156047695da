/* main.c — the snell command line: subcommand dispatch (render as an MPI rank when a launcher
 * started the process), --help and --version. */
#include <stdio.h>
#include <string.h>

#include "commands.h"
#include "launcher.h"
#include "util.h"

static void usage(FILE *f)
{
    fprintf(f,
            "snell %s — a progressive path tracer running as OpenCL kernels\n"
            "\n"
            "usage: snell COMMAND [options]\n"
            "\n"
            "commands:\n"
            "  render SCENE.json    render a scene to OpenEXR (and a PNG preview)\n"
            "  reference SCENE.json render a high-spp (double precision) reference, resumably\n"
            "  compare A.exr B.exr  error of image A against reference B (RMSE, relMSE, PSNR, ...)\n"
            "  converge SCENE.json  error against rendering time, against a reference: CSV, fit, plot\n"
            "  merge A.exr B.exr -o OUT.exr  combine partial renders (disjoint sample ranges), by spp\n"
            "  devices              list OpenCL platforms and devices\n"
            "  info SCENE.json      scene summary, kernel features and build options\n"
            "\n"
            "  snell COMMAND --help  help for one command\n"
            "  snell --version       print the version\n"
            "  mpirun -np N snell render SCENE.json ...  render one image on N ranks (Open MPI)\n"
            "\n"
            "exit status: 0 ok, 1 bad input, 2 usage, 3 OpenCL or system failure, 128 + N stopped by\n"
            "signal N, the work so far written (130 SIGINT, 143 SIGTERM, 129 SIGHUP)\n",
            SNELL_VERSION);
}

int main(int argc, char **argv)
{
    static const struct {
        const char *name;
        int (*run)(int, char **);
    } commands[] = {{"render", sn_cmd_render}, {"devices", sn_cmd_devices}, {"info", sn_cmd_info},
                    {"reference", sn_cmd_reference}, {"compare", sn_cmd_compare},
                    {"converge", sn_cmd_converge}, {"merge", sn_cmd_merge}};
    if (argc < 2) {
        usage(stderr);
        return SN_EXIT_USAGE;
    }
    if (strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "help") == 0) {
        usage(stdout);
        return SN_EXIT_OK;
    }
    if (strcmp(argv[1], "--version") == 0 || strcmp(argv[1], "-V") == 0) {
        printf("snell %s\n", SNELL_VERSION);
        return SN_EXIT_OK;
    }
#ifdef SNELL_WITH_MPI
    int job_size, job_rank;
    if (strcmp(argv[1], "render") == 0 && sn_mpi_launched(&job_size, &job_rank))
        return sn_cmd_render_mpi(argc - 1, argv + 1);
#endif
    for (size_t i = 0; i < sizeof commands / sizeof *commands; ++i)
        if (strcmp(argv[1], commands[i].name) == 0) return commands[i].run(argc - 1, argv + 1);
    fprintf(stderr, "snell: unknown command '%s' (see snell --help)\n", argv[1]);
    return SN_EXIT_USAGE;
}
