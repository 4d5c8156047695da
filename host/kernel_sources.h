/* kernel_sources.h — the kernel program's files, embedded at build time (cmake/embed_kernels.cmake)
 * in the order they are concatenated. */
#ifndef SNELL_KERNEL_SOURCES_H
#define SNELL_KERNEL_SOURCES_H

#include <stddef.h>

typedef struct {
    const char *name;
    const unsigned char *text;
    size_t size;
} SnKernelSource;

extern const SnKernelSource sn_kernel_sources[];
extern const int sn_kernel_source_count;

#endif
