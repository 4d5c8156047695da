/* cmd_devices.c — `snell devices`: the OpenCL platforms and devices, numbered as --device takes them. */
#include <stdio.h>
#include <string.h>

#include "cl_device.h"
#include "commands.h"
#include "util.h"

int sn_cmd_devices(int argc, char **argv)
{
    if (argc > 1 && (strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "--help") == 0)) {
        printf("usage: snell devices\n\nLists OpenCL platforms and devices; the index is what --device takes.\n");
        return SN_EXIT_OK;
    }
    if (argc > 1) {
        fprintf(stderr, "snell devices: unexpected argument '%s'\n", argv[1]);
        return SN_EXIT_USAGE;
    }
    char err[512];
    if (sn_cl_list(stdout, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_SYSTEM;
    }
    return SN_EXIT_OK;
}
