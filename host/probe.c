/* probe.c — host side of the probe kernels (kernels/probe.cl), for the tests only: the snell binary
 * does not link it (tests/CMakeLists.txt). */
#include "probe.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bvh.h"
#include "feature_set.h"
#include "pack.h"
#include "render.h"

static void *to_real(const double *v, size_t n, int use_double)
{
    void *out = malloc((n ? n : 1) * (use_double ? sizeof(double) : sizeof(float)));
    if (!out) return NULL;
    for (size_t i = 0; i < n; ++i) {
        if (use_double)
            ((double *)out)[i] = v[i];
        else
            ((float *)out)[i] = (float)v[i];
    }
    return out;
}

/* A kernel parameter: a read-only buffer holding `bytes` of host data, or a value of that size. */
typedef struct {
    const void *host;
    size_t bytes;
    int buffer;
} Arg;

/* Runs kernel `name` of the program built with `options` over n items, `lanes` a work-item: its
 * parameters are args[0 .. nargs - 2] in layout.h's order, then the output of out_reals reals, read
 * back into out as doubles. */
#define MAX_ARGS 16
_Static_assert(SN_PROBE_SMP_ARG_OUT == SN_PROBE_SMP_ARGS - 1 && SN_PROBE_SMP_ARGS <= MAX_ARGS,
               "the sampler probe's output is its last parameter");
_Static_assert(SN_PROBE_ARG_OUT == SN_PROBE_ARGS - 1 && SN_PROBE_DIEL_ARG_OUT == SN_PROBE_DIEL_ARGS - 1
                   && SN_PROBE_PIX_ARG_OUT == SN_PROBE_PIX_ARGS - 1 && SN_PROBE_ARGS <= MAX_ARGS
                   && SN_PROBE_DIEL_ARGS <= MAX_ARGS && SN_PROBE_PIX_ARGS <= MAX_ARGS,
               "each probe kernel's output is its last parameter");
static int run(SnCl *cl, const char *options, const char *name, const Arg *args, cl_uint nargs, size_t n, int lanes,
               int use_double, size_t out_reals, double *out, char *err, size_t errlen)
{
    size_t rs = use_double ? sizeof(double) : sizeof(float);
    cl_program prog = NULL;
    cl_kernel k = NULL;
    cl_mem mem[MAX_ARGS] = {NULL};
    cl_uint got = 0;
    int rc = -1;
    void *ro = malloc((out_reals ? out_reals : 1) * rs);
    if (!ro) {
        snprintf(err, errlen, "out of memory for %zu probe outputs", out_reals);
        goto done;
    }
    if (sn_cl_build(cl, NULL, options, &prog, NULL, err, errlen)) goto done;
    cl_int e;
    k = clCreateKernel(prog, name, &e);
    if (e == CL_SUCCESS) e = clGetKernelInfo(k, CL_KERNEL_NUM_ARGS, sizeof got, &got, NULL);
    if (e == CL_SUCCESS && got != nargs) { /* a parameter added on one side only would shift the rest */
        snprintf(err, errlen, "probe: kernel %s has %u parameters, layout.h numbers %u", name, got, nargs);
        goto done;
    }
    for (cl_uint a = 0; a + 1 < nargs && e == CL_SUCCESS; ++a) {
        if (args[a].buffer)
            mem[a] = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, args[a].bytes,
                                    (void *)args[a].host, &e);
        if (e == CL_SUCCESS)
            e = args[a].buffer ? clSetKernelArg(k, a, sizeof mem[a], &mem[a])
                               : clSetKernelArg(k, a, args[a].bytes, args[a].host);
    }
    if (e == CL_SUCCESS) mem[nargs - 1] = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY, (out_reals ? out_reals : 1) * rs,
                                                         NULL, &e);
    if (e == CL_SUCCESS) e = clSetKernelArg(k, nargs - 1, sizeof mem[nargs - 1], &mem[nargs - 1]);
    /* work-groups of 64: PoCL's own choice for a large n (thousands of work-items a group)
     * overflowed its thread stack with the packets' arrays */
    size_t global = ((n + (size_t)lanes - 1) / (size_t)lanes + 63) / 64 * 64, local = 64;
    if (e == CL_SUCCESS && n) e = clEnqueueNDRangeKernel(cl->queue, k, 1, NULL, &global, &local, 0, NULL, NULL);
    if (e == CL_SUCCESS && n)
        e = clEnqueueReadBuffer(cl->queue, mem[nargs - 1], CL_TRUE, 0, out_reals * rs, ro, 0, NULL, NULL);
    if (e != CL_SUCCESS) {
        snprintf(err, errlen, "probe: kernel %s failed: %s", name, sn_cl_error_name(e));
        goto done;
    }
    for (size_t i = 0; i < out_reals; ++i) out[i] = use_double ? ((double *)ro)[i] : (double)((float *)ro)[i];
    rc = 0;
done:
    for (int a = 0; a < MAX_ARGS; ++a)
        if (mem[a]) clReleaseMemObject(mem[a]);
    if (k) clReleaseKernel(k);
    if (prog) clReleaseProgram(prog);
    free(ro);
    return rc;
}

int sn_probe_run(SnCl *cl, const SnScene *s, int use_double, const double *rays, size_t n, double *out, char *err,
                 size_t errlen)
{
    return sn_probe_run_opts(cl, s, use_double, "", rays, n, out, err, errlen);
}

int sn_probe_run_opts(SnCl *cl, const SnScene *s, int use_double, const char *extra, const double *rays, size_t n,
                      double *out, char *err, size_t errlen)
{
    SnFeatures f;
    sn_features_of_scene(s, &f);
    /* SN_TEST_ACCEL=bvh|flat: the tests' way to run every probe through either form */
    const char *accel = getenv("SN_TEST_ACCEL");
    if (accel && strcmp(accel, "bvh") == 0) f.on[SN_FEAT_BVH] = 1;
    if (accel && strcmp(accel, "flat") == 0) f.on[SN_FEAT_BVH] = 0;
    char options[1024];
    /* the renderer's lane count for this device: rays run in packets as paths do */
    int lanes = sn_render_lanes(&f, cl->is_cpu, cl->native_float, use_double);
    snprintf(options, sizeof options, "-cl-std=CL1.2 -DSN_PROBE -DSN_LANES=%d%s %s", lanes, use_double ? " -DSN_DOUBLE" : "",
             extra);
    sn_features_options(&f, options, sizeof options);
    size_t rs = use_double ? sizeof(double) : sizeof(float);
    void *rr = to_real(rays, n * SN_PROBE_IN, use_double);
    if (!rr) {
        snprintf(err, errlen, "out of memory for %zu probe rays", n);
        return -1;
    }
    SnPacked p;
    if (sn_pack(s, use_double, &p, err, errlen)) {
        free(rr);
        return -1;
    }
    SnBvh bvh;
    memset(&bvh, 0, sizeof bvh);
    if (f.on[SN_FEAT_BVH] && sn_bvh_build(&p, &bvh, err, errlen)) {
        sn_pack_free(&p);
        free(rr);
        return -1;
    }
    static const sn_uint placeholder[8];
    cl_uint nn = (cl_uint)n;
    Arg args[SN_PROBE_ARGS] = {
        [SN_PROBE_ARG_RAYS] = {rr, (n ? n : 1) * SN_PROBE_IN * rs, 1},
        [SN_PROBE_ARG_GEOM] = {p.geom, (p.geom_reals ? p.geom_reals : 1) * rs, 1},
        [SN_PROBE_ARG_PRIM_MAT] = {p.prim_mat, (p.n_prims ? p.n_prims : 1) * sizeof(sn_uint), 1},
        [SN_PROBE_ARG_N_SPHERE] = {&p.n_sphere, sizeof(cl_uint), 0},
        [SN_PROBE_ARG_N_PLANE] = {&p.n_plane, sizeof(cl_uint), 0},
        [SN_PROBE_ARG_N_CYLINDER] = {&p.n_cylinder, sizeof(cl_uint), 0},
        [SN_PROBE_ARG_N_FRUSTUM] = {&p.n_frustum, sizeof(cl_uint), 0},
        [SN_PROBE_ARG_BVH_NODES] = {bvh.nodes ? (const void *)bvh.nodes : placeholder,
                                    bvh.nodes ? bvh.n_nodes * sizeof(SnBvhNode) : sizeof placeholder, 1},
        [SN_PROBE_ARG_BVH_REFS] = {bvh.refs ? (const void *)bvh.refs : placeholder,
                                   bvh.refs ? bvh.n_refs * sizeof(sn_uint) : sizeof placeholder, 1},
        [SN_PROBE_ARG_N] = {&nn, sizeof nn, 0},
    };
    int rc = run(cl, options, "sn_probe", args, SN_PROBE_ARGS, n, lanes, use_double, n * SN_PROBE_OUT, out, err, errlen);
    sn_bvh_free(&bvh);
    sn_pack_free(&p);
    free(rr);
    return rc;
}

int sn_probe_pixel(SnCl *cl, int use_double, const uint32_t *pix, size_t n, uint32_t width, double *out, char *err,
                   size_t errlen)
{
    char options[256];
    SnFeatures auto_lanes = {0};
    int lanes = sn_render_lanes(&auto_lanes, cl->is_cpu, cl->native_float, use_double);
    snprintf(options, sizeof options, "-cl-std=CL1.2 -DSN_PROBE -DSN_LANES=%d%s", lanes,
             use_double ? " -DSN_DOUBLE" : "");
    cl_uint nn = (cl_uint)n, w = width;
    Arg args[SN_PROBE_PIX_ARGS] = {
        [SN_PROBE_PIX_ARG_IN] = {pix, (n ? n : 1) * sizeof(uint32_t), 1},
        [SN_PROBE_PIX_ARG_WIDTH] = {&w, sizeof w, 0},
        [SN_PROBE_PIX_ARG_N] = {&nn, sizeof nn, 0},
    };
    return run(cl, options, "sn_probe_pixel", args, SN_PROBE_PIX_ARGS, n, lanes, use_double, 2 * n, out, err, errlen);
}

int sn_probe_dielectric(SnCl *cl, int use_double, const double *in, size_t n, double *out, char *err, size_t errlen)
{
    char options[256];
    SnFeatures auto_lanes = {0};
    int lanes = sn_render_lanes(&auto_lanes, cl->is_cpu, cl->native_float, use_double);
    snprintf(options, sizeof options, "-cl-std=CL1.2 -DSN_PROBE -DSN_HAS_DIELECTRIC -DSN_LANES=%d%s", lanes,
             use_double ? " -DSN_DOUBLE" : "");
    size_t reals = n * SN_PROBE_DIELECTRIC_REALS;
    void *ri = to_real(in, reals, use_double);
    if (!ri) {
        snprintf(err, errlen, "out of memory for %zu probe inputs", n);
        return -1;
    }
    cl_uint nn = (cl_uint)n;
    Arg args[SN_PROBE_DIEL_ARGS] = {
        [SN_PROBE_DIEL_ARG_IN] = {ri, (reals ? reals : 1) * (use_double ? sizeof(double) : sizeof(float)), 1},
        [SN_PROBE_DIEL_ARG_N] = {&nn, sizeof nn, 0},
    };
    int rc = run(cl, options, "sn_probe_dielectric", args, SN_PROBE_DIEL_ARGS, n, lanes, use_double, reals, out, err,
                 errlen);
    free(ri);
    return rc;
}

int sn_probe_sampler(SnCl *cl, int sobol, uint32_t pixel, uint32_t seed, uint32_t dim, uint32_t begin,
                     uint32_t per_pixel, size_t n, uint32_t *out, char *err, size_t errlen)
{
    char options[256];
    SnFeatures auto_lanes = {0};
    int lanes = sn_render_lanes(&auto_lanes, cl->is_cpu, cl->native_float, 0);
    snprintf(options, sizeof options, "-cl-std=CL1.2 -DSN_PROBE -DSN_LANES=%d%s", lanes,
             sobol ? " -DSN_SAMPLER_SOBOL" : "");
    cl_uint nn = (cl_uint)n;
    Arg args[SN_PROBE_SMP_ARGS] = {
        [SN_PROBE_SMP_ARG_PIXEL] = {&pixel, sizeof pixel, 0}, [SN_PROBE_SMP_ARG_SEED] = {&seed, sizeof seed, 0},
        [SN_PROBE_SMP_ARG_DIM] = {&dim, sizeof dim, 0},       [SN_PROBE_SMP_ARG_BEGIN] = {&begin, sizeof begin, 0},
        [SN_PROBE_SMP_ARG_PER_PIXEL] = {&per_pixel, sizeof per_pixel, 0}, [SN_PROBE_SMP_ARG_N] = {&nn, sizeof nn, 0},
    };
    double *d = malloc((n ? 4 * n : 1) * sizeof *d);
    if (!d) {
        snprintf(err, errlen, "out of memory for %zu probe outputs", 4 * n);
        return -1;
    }
    int rc = run(cl, options, "sn_probe_sampler", args, SN_PROBE_SMP_ARGS, n, lanes, 0, 4 * n, d, err, errlen);
    for (size_t i = 0; rc == 0 && i < 4 * n; ++i) out[i] = (uint32_t)d[i];
    free(d);
    return rc;
}
