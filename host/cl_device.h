/* cl_device.h — OpenCL platforms and devices, and building the kernel program on one. */
#ifndef SNELL_CL_DEVICE_H
#define SNELL_CL_DEVICE_H

#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#include <CL/cl.h>
#include <stdio.h>

typedef struct {
    cl_platform_id platform;
    cl_device_id device;
    cl_context context;
    cl_command_queue queue;
    char name[256];
    int has_fp64;
    int is_cpu;                        /* a CPU device: its buffers are this process's memory, and packets
                                          of paths in SIMD lanes pay there (render.c) */
    unsigned native_float;             /* CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT: 8 on AVX2, 16 on AVX-512 */
    unsigned compute_units;
    unsigned long long global_mem;     /* CL_DEVICE_GLOBAL_MEM_SIZE */
    unsigned long long max_alloc;      /* CL_DEVICE_MAX_MEM_ALLOC_SIZE: the largest buffer */
} SnCl;

/* Prints every platform and device with its index for --device; 0 ok, -1 with err. */
int sn_cl_list(FILE *out, char *err, size_t errlen);
/* Opens device `index` (in sn_cl_list's numbering) with a context and an in-order queue. */
int sn_cl_open(int index, SnCl *cl, char *err, size_t errlen);
void sn_cl_close(SnCl *cl);

/* Whether buffers of `total` bytes, the largest of them `largest`, can be had on the device: its
 * global memory and largest allocation, and on a CPU device the memory this process may still map
 * (ulimit -v, or more than RAM and swap can back). The OpenCL API reports a failed allocation no
 * earlier than the buffer's first use, and PoCL's CPU device does not report it at all: it aborts
 * (an assertion), which no caller can catch; so this is asked first. -1 with err when they cannot. */
int sn_cl_check_memory(const SnCl *cl, unsigned long long total, unsigned long long largest, char *err, size_t errlen);

/* Builds the kernel program from the embedded sources, or from kernel_dir when non-NULL, with the
 * given options. On a compiler error the build log goes to stderr. *seconds gets the build time. */
int sn_cl_build(SnCl *cl, const char *kernel_dir, const char *options, cl_program *out, double *seconds,
                char *err, size_t errlen);

/* The full program text (sources concatenated as built); caller frees. NULL with err on failure. */
char *sn_cl_program_text(const char *kernel_dir, size_t *len, char *err, size_t errlen);

const char *sn_cl_error_name(cl_int code);

#endif
