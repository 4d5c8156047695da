/* cl_device.c — platform/device discovery, context creation and program builds. */
#define _DEFAULT_SOURCE /* MAP_ANONYMOUS */
#include "cl_device.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

#include "kernel_sources.h"
#include "util.h"

const char *sn_cl_error_name(cl_int code)
{
    switch (code) {
    case CL_SUCCESS: return "CL_SUCCESS";
    case CL_DEVICE_NOT_FOUND: return "CL_DEVICE_NOT_FOUND";
    case CL_DEVICE_NOT_AVAILABLE: return "CL_DEVICE_NOT_AVAILABLE";
    case CL_COMPILER_NOT_AVAILABLE: return "CL_COMPILER_NOT_AVAILABLE";
    case CL_MEM_OBJECT_ALLOCATION_FAILURE: return "CL_MEM_OBJECT_ALLOCATION_FAILURE";
    case CL_OUT_OF_RESOURCES: return "CL_OUT_OF_RESOURCES";
    case CL_OUT_OF_HOST_MEMORY: return "CL_OUT_OF_HOST_MEMORY";
    case CL_BUILD_PROGRAM_FAILURE: return "CL_BUILD_PROGRAM_FAILURE";
    case CL_INVALID_VALUE: return "CL_INVALID_VALUE";
    case CL_INVALID_DEVICE: return "CL_INVALID_DEVICE";
    case CL_INVALID_BUFFER_SIZE: return "CL_INVALID_BUFFER_SIZE";
    case CL_INVALID_BUILD_OPTIONS: return "CL_INVALID_BUILD_OPTIONS";
    case CL_INVALID_KERNEL_ARGS: return "CL_INVALID_KERNEL_ARGS";
    case CL_INVALID_WORK_GROUP_SIZE: return "CL_INVALID_WORK_GROUP_SIZE";
    case CL_INVALID_ARG_SIZE: return "CL_INVALID_ARG_SIZE";
    case CL_INVALID_ARG_VALUE: return "CL_INVALID_ARG_VALUE";
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR (no OpenCL ICD installed?)";
    default: return "OpenCL error";
    }
}

/* Every device of every platform, flattened in platform order. */
typedef struct {
    cl_platform_id platform;
    cl_device_id device;
} DevEntry;

static int enumerate(DevEntry **out, int *count, char *err, size_t errlen)
{
    cl_uint np = 0;
    cl_int rc = clGetPlatformIDs(0, NULL, &np);
    if (rc != CL_SUCCESS || np == 0) {
        snprintf(err, errlen, "no OpenCL platform found (%s); install an ICD such as pocl-opencl-icd",
                 rc == CL_SUCCESS ? "0 platforms" : sn_cl_error_name(rc));
        return -1;
    }
    cl_platform_id *plats = calloc(np, sizeof *plats);
    DevEntry *list = NULL;
    int n = 0;
    if (!plats || clGetPlatformIDs(np, plats, NULL) != CL_SUCCESS) {
        free(plats);
        snprintf(err, errlen, "cannot list OpenCL platforms");
        return -1;
    }
    for (cl_uint p = 0; p < np; ++p) {
        cl_uint nd = 0;
        if (clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, 0, NULL, &nd) != CL_SUCCESS || nd == 0) continue;
        cl_device_id *devs = calloc(nd, sizeof *devs);
        DevEntry *grown = realloc(list, (size_t)(n + (int)nd) * sizeof *list);
        if (!devs || !grown) {
            free(devs);
            free(grown ? grown : list);
            free(plats);
            snprintf(err, errlen, "out of memory listing OpenCL devices");
            return -1;
        }
        list = grown;
        clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, nd, devs, NULL);
        for (cl_uint d = 0; d < nd; ++d) list[n++] = (DevEntry){plats[p], devs[d]};
        free(devs);
    }
    free(plats);
    if (n == 0) {
        free(list);
        snprintf(err, errlen, "no OpenCL device found on any platform");
        return -1;
    }
    *out = list;
    *count = n;
    return 0;
}

static void info_str(cl_device_id d, cl_device_info what, char *buf, size_t n)
{
    buf[0] = 0;
    if (clGetDeviceInfo(d, what, n, buf, NULL) != CL_SUCCESS) snprintf(buf, n, "?");
    buf[n - 1] = 0;
}

static int device_has_fp64(cl_device_id d)
{
    cl_device_fp_config cfg = 0;
    if (clGetDeviceInfo(d, CL_DEVICE_DOUBLE_FP_CONFIG, sizeof cfg, &cfg, NULL) != CL_SUCCESS) return 0;
    return cfg != 0;
}

int sn_cl_list(FILE *out, char *err, size_t errlen)
{
    DevEntry *list;
    int n;
    if (enumerate(&list, &n, err, errlen)) return -1;
    cl_platform_id last = NULL;
    for (int i = 0; i < n; ++i) {
        char buf[256], ver[128], drv[128], type[16] = "other";
        if (list[i].platform != last) {
            last = list[i].platform;
            if (clGetPlatformInfo(last, CL_PLATFORM_NAME, sizeof buf, buf, NULL) != CL_SUCCESS) strcpy(buf, "?");
            fprintf(out, "platform: %s\n", buf);
        }
        cl_device_type t = 0;
        cl_uint cu = 0;
        cl_ulong mem = 0;
        clGetDeviceInfo(list[i].device, CL_DEVICE_TYPE, sizeof t, &t, NULL);
        clGetDeviceInfo(list[i].device, CL_DEVICE_MAX_COMPUTE_UNITS, sizeof cu, &cu, NULL);
        clGetDeviceInfo(list[i].device, CL_DEVICE_GLOBAL_MEM_SIZE, sizeof mem, &mem, NULL);
        if (t & CL_DEVICE_TYPE_GPU) strcpy(type, "GPU");
        else if (t & CL_DEVICE_TYPE_CPU) strcpy(type, "CPU");
        else if (t & CL_DEVICE_TYPE_ACCELERATOR) strcpy(type, "accelerator");
        info_str(list[i].device, CL_DEVICE_NAME, buf, sizeof buf);
        info_str(list[i].device, CL_DEVICE_VERSION, ver, sizeof ver);
        info_str(list[i].device, CL_DRIVER_VERSION, drv, sizeof drv);
        fprintf(out, "  [%d] %s (%s, %u compute units, %.1f GiB, %s, driver %s, fp64 %s)\n", i, buf, type, cu,
                (double)mem / (1024.0 * 1024.0 * 1024.0), ver, drv, device_has_fp64(list[i].device) ? "yes" : "no");
    }
    free(list);
    return 0;
}

int sn_cl_open(int index, SnCl *cl, char *err, size_t errlen)
{
    memset(cl, 0, sizeof *cl);
    DevEntry *list;
    int n;
    if (enumerate(&list, &n, err, errlen)) return -1;
    if (index < 0 || index >= n) {
        snprintf(err, errlen, "no OpenCL device %d (there %s %d: see `snell devices`)", index,
                 n == 1 ? "is" : "are", n);
        free(list);
        return -1;
    }
    cl->platform = list[index].platform;
    cl->device = list[index].device;
    free(list);
    info_str(cl->device, CL_DEVICE_NAME, cl->name, sizeof cl->name);
    cl->has_fp64 = device_has_fp64(cl->device);
    cl_device_type type = 0;
    cl_ulong global = 0, max_alloc = 0;
    clGetDeviceInfo(cl->device, CL_DEVICE_TYPE, sizeof type, &type, NULL);
    clGetDeviceInfo(cl->device, CL_DEVICE_GLOBAL_MEM_SIZE, sizeof global, &global, NULL);
    clGetDeviceInfo(cl->device, CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof max_alloc, &max_alloc, NULL);
    cl->is_cpu = (type & CL_DEVICE_TYPE_CPU) != 0;
    cl_uint width = 0;
    clGetDeviceInfo(cl->device, CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT, sizeof width, &width, NULL);
    cl->native_float = width;
    cl->global_mem = global;
    cl->max_alloc = max_alloc;
    cl_uint cu = 1;
    clGetDeviceInfo(cl->device, CL_DEVICE_MAX_COMPUTE_UNITS, sizeof cu, &cu, NULL);
    cl->compute_units = cu ? cu : 1;
    cl_int rc;
    cl_context_properties props[] = {CL_CONTEXT_PLATFORM, (cl_context_properties)cl->platform, 0};
    cl->context = clCreateContext(props, 1, &cl->device, NULL, NULL, &rc);
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "cannot create an OpenCL context on %s: %s", cl->name, sn_cl_error_name(rc));
        return -1;
    }
    cl->queue = clCreateCommandQueue(cl->context, cl->device, 0, &rc);
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "cannot create an OpenCL queue on %s: %s", cl->name, sn_cl_error_name(rc));
        clReleaseContext(cl->context);
        cl->context = NULL;
        return -1;
    }
    return 0;
}

int sn_cl_check_memory(const SnCl *cl, unsigned long long total, unsigned long long largest, char *err, size_t errlen)
{
    const double mib = 1048576.0;
    if (cl->max_alloc && largest > cl->max_alloc) {
        snprintf(err, errlen, "the image's buffers need %.1f MiB each on %s, more than its largest allocation "
                 "(%.1f MiB); render a smaller image", largest / mib, cl->name, cl->max_alloc / mib);
        return -1;
    }
    if (cl->global_mem && total > cl->global_mem) {
        snprintf(err, errlen, "the render needs %.1f MiB of device memory on %s, which has %.1f MiB; render a smaller "
                 "image", total / mib, cl->name, cl->global_mem / mib);
        return -1;
    }
    if (cl->is_cpu && total > 0) {
        /* map (and unmap, untouched) as much as the buffers will take: refused past ulimit -v, or
         * past what RAM and swap can back under the kernel's overcommit heuristic */
        void *p = mmap(NULL, (size_t)total, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        if (p == MAP_FAILED) {
            snprintf(err, errlen, "out of memory: the render needs %.1f MiB of device memory on %s (a CPU device: this "
                     "process's memory), more than it may allocate now (%s; a limit such as ulimit -v?)", total / mib,
                     cl->name, strerror(errno));
            return -1;
        }
        munmap(p, (size_t)total);
    }
    return 0;
}

void sn_cl_close(SnCl *cl)
{
    if (cl->queue) clReleaseCommandQueue(cl->queue);
    if (cl->context) clReleaseContext(cl->context);
    memset(cl, 0, sizeof *cl);
}

char *sn_cl_program_text(const char *kernel_dir, size_t *len, char *err, size_t errlen)
{
    size_t cap = 1024, n = 0;
    char *text = malloc(cap);
    if (!text) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    for (int i = 0; i < sn_kernel_source_count; ++i) {
        const SnKernelSource *ks = &sn_kernel_sources[i];
        char *disk = NULL;
        const char *body = (const char *)ks->text;
        size_t size = ks->size;
        if (kernel_dir) {
            char path[4096];
            snprintf(path, sizeof path, "%s/%s", kernel_dir, ks->name);
            disk = sn_read_file(path, &size, err, errlen);
            if (!disk) {
                free(text);
                return NULL;
            }
            body = disk;
        }
        char line[512];
        int ll = snprintf(line, sizeof line, "#line 1 \"%s\"\n", ks->name);
        size_t need = n + (size_t)ll + size + 2;
        if (need > cap) {
            while (cap < need) cap *= 2;
            char *grown = realloc(text, cap);
            if (!grown) {
                free(disk);
                free(text);
                snprintf(err, errlen, "out of memory");
                return NULL;
            }
            text = grown;
        }
        memcpy(text + n, line, (size_t)ll);
        n += (size_t)ll;
        memcpy(text + n, body, size);
        n += size;
        text[n++] = '\n';
        free(disk);
    }
    text[n] = 0;
    *len = n;
    return text;
}

int sn_cl_build(SnCl *cl, const char *kernel_dir, const char *options, cl_program *out, double *seconds,
                char *err, size_t errlen)
{
    size_t len;
    char *text = sn_cl_program_text(kernel_dir, &len, err, errlen);
    if (!text) return -1;
    double t0 = sn_now();
    cl_int rc;
    const char *src = text;
    cl_program prog = clCreateProgramWithSource(cl->context, 1, &src, &len, &rc);
    free(text);
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "cannot create the kernel program: %s", sn_cl_error_name(rc));
        return -1;
    }
    /* PoCL's compiler writes its diagnostics ("345 warnings generated.") to the process's stderr:
     * caught in a temporary file and shown only when the build fails (all of it with POCL_DEBUG) */
    SnCapture cap;
    int capturing = !getenv("POCL_DEBUG") && sn_capture_stderr(&cap) == 0;
    rc = clBuildProgram(prog, 1, &cl->device, options, NULL, NULL);
    if (capturing) sn_capture_end(&cap, rc != CL_SUCCESS);
    if (seconds) *seconds = sn_now() - t0;
    if (rc != CL_SUCCESS) {
        size_t loglen = 0;
        clGetProgramBuildInfo(prog, cl->device, CL_PROGRAM_BUILD_LOG, 0, NULL, &loglen);
        char *log = malloc(loglen + 1);
        if (log && clGetProgramBuildInfo(prog, cl->device, CL_PROGRAM_BUILD_LOG, loglen, log, NULL) == CL_SUCCESS) {
            log[loglen] = 0;
            fprintf(stderr, "%s\n", log);
        }
        free(log);
        clReleaseProgram(prog);
        snprintf(err, errlen, "the kernel program failed to build on %s (%s; build log above; options:%s)",
                 cl->name, sn_cl_error_name(rc), options);
        return -1;
    }
    *out = prog;
    return 0;
}
