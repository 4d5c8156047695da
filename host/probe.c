/* probe.c — host side of the intersection probe kernel. */
#include "probe.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

/* n inputs, `lanes` a work-item, in work-groups of 64: an explicit size, as PoCL's own choice for a
 * large n (thousands of work-items a group) overflowed its thread stack with the packets' arrays */
static cl_int launch(SnCl *cl, cl_kernel k, size_t n, int lanes)
{
    size_t global = ((n + (size_t)lanes - 1) / (size_t)lanes + 63) / 64 * 64, local = 64;
    return clEnqueueNDRangeKernel(cl->queue, k, 1, NULL, &global, &local, 0, NULL, NULL);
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
    char options[1024];
    /* the renderer's lane count for this device: rays run in packets as paths do */
    int lanes = sn_render_lanes(&f, cl->is_cpu, use_double);
    snprintf(options, sizeof options, "-cl-std=CL1.2 -DSN_PROBE -DSN_LANES=%d%s %s", lanes, use_double ? " -DSN_DOUBLE" : "",
             extra);
    sn_features_options(&f, options, sizeof options);
    cl_program prog = NULL;
    cl_kernel k = NULL;
    cl_mem mr = NULL, mg = NULL, mm = NULL, mo = NULL;
    SnPacked p;
    int packed = 0, rc = -1;
    size_t rs = use_double ? sizeof(double) : sizeof(float);
    void *rr = to_real(rays, n * SN_PROBE_IN, use_double), *ro = malloc((n ? n : 1) * SN_PROBE_OUT * rs);
    if (!rr || !ro) {
        snprintf(err, errlen, "out of memory for %zu probe rays", n);
        goto done;
    }
    if (sn_cl_build(cl, NULL, options, &prog, NULL, err, errlen)) goto done;
    if (sn_pack(s, use_double, &p, err, errlen)) goto done;
    packed = 1;
    cl_int e;
    k = clCreateKernel(prog, "sn_probe", &e);
    if (e == CL_SUCCESS)
        mr = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (n ? n : 1) * SN_PROBE_IN * rs, rr,
                            &e);
    if (e == CL_SUCCESS)
        mg = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, (p.geom_reals ? p.geom_reals : 1) * rs,
                            p.geom, &e);
    if (e == CL_SUCCESS)
        mm = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                            (p.n_prims ? p.n_prims : 1) * sizeof(sn_uint), p.prim_mat, &e);
    if (e == CL_SUCCESS) mo = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY, (n ? n : 1) * SN_PROBE_OUT * rs, NULL, &e);
    if (e != CL_SUCCESS) {
        snprintf(err, errlen, "probe: cannot create buffers: %s", sn_cl_error_name(e));
        goto done;
    }
    cl_uint nn = (cl_uint)n, a = 0;
    e = clSetKernelArg(k, a++, sizeof mr, &mr);
    e |= clSetKernelArg(k, a++, sizeof mg, &mg);
    e |= clSetKernelArg(k, a++, sizeof mm, &mm);
    e |= clSetKernelArg(k, a++, sizeof(cl_uint), &p.n_sphere);
    e |= clSetKernelArg(k, a++, sizeof(cl_uint), &p.n_plane);
    e |= clSetKernelArg(k, a++, sizeof(cl_uint), &p.n_cylinder);
    e |= clSetKernelArg(k, a++, sizeof(cl_uint), &p.n_frustum);
    e |= clSetKernelArg(k, a++, sizeof(cl_uint), &nn);
    e |= clSetKernelArg(k, a++, sizeof mo, &mo);
    if (e == CL_SUCCESS && n) e = launch(cl, k, n, lanes);
    if (e == CL_SUCCESS && n) e = clEnqueueReadBuffer(cl->queue, mo, CL_TRUE, 0, n * SN_PROBE_OUT * rs, ro, 0, NULL, NULL);
    if (e != CL_SUCCESS) {
        snprintf(err, errlen, "probe: launch failed: %s", sn_cl_error_name(e));
        goto done;
    }
    for (size_t i = 0; i < n * SN_PROBE_OUT; ++i) out[i] = use_double ? ((double *)ro)[i] : (double)((float *)ro)[i];
    rc = 0;
done:
    if (mr) clReleaseMemObject(mr);
    if (mg) clReleaseMemObject(mg);
    if (mm) clReleaseMemObject(mm);
    if (mo) clReleaseMemObject(mo);
    if (k) clReleaseKernel(k);
    if (prog) clReleaseProgram(prog);
    if (packed) sn_pack_free(&p);
    free(rr);
    free(ro);
    return rc;
}

int sn_probe_dielectric(SnCl *cl, int use_double, const double *in, size_t n, double *out, char *err, size_t errlen)
{
    char options[256];
    SnFeatures auto_lanes = {0};
    int lanes = sn_render_lanes(&auto_lanes, cl->is_cpu, use_double);
    snprintf(options, sizeof options, "-cl-std=CL1.2 -DSN_PROBE -DSN_HAS_DIELECTRIC -DSN_LANES=%d%s", lanes,
             use_double ? " -DSN_DOUBLE" : "");
    size_t rs = use_double ? sizeof(double) : sizeof(float), bytes = (n ? n : 1) * SN_PROBE_DIELECTRIC_REALS * rs;
    cl_program prog = NULL;
    cl_kernel k = NULL;
    cl_mem mi = NULL, mo = NULL;
    int rc = -1;
    void *ri = to_real(in, n * SN_PROBE_DIELECTRIC_REALS, use_double), *ro = malloc(bytes);
    if (!ri || !ro) {
        snprintf(err, errlen, "out of memory for %zu probe inputs", n);
        goto done;
    }
    if (sn_cl_build(cl, NULL, options, &prog, NULL, err, errlen)) goto done;
    cl_int e;
    k = clCreateKernel(prog, "sn_probe_dielectric", &e);
    if (e == CL_SUCCESS) mi = clCreateBuffer(cl->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, bytes, ri, &e);
    if (e == CL_SUCCESS) mo = clCreateBuffer(cl->context, CL_MEM_WRITE_ONLY, bytes, NULL, &e);
    cl_uint nn = (cl_uint)n;
    if (e == CL_SUCCESS) e = clSetKernelArg(k, 0, sizeof mi, &mi);
    if (e == CL_SUCCESS) e = clSetKernelArg(k, 1, sizeof nn, &nn);
    if (e == CL_SUCCESS) e = clSetKernelArg(k, 2, sizeof mo, &mo);
    if (e == CL_SUCCESS && n) e = launch(cl, k, n, lanes);
    if (e == CL_SUCCESS && n) e = clEnqueueReadBuffer(cl->queue, mo, CL_TRUE, 0, n * SN_PROBE_DIELECTRIC_REALS * rs, ro, 0, NULL, NULL);
    if (e != CL_SUCCESS) {
        snprintf(err, errlen, "dielectric probe failed: %s", sn_cl_error_name(e));
        goto done;
    }
    for (size_t i = 0; i < n * SN_PROBE_DIELECTRIC_REALS; ++i)
        out[i] = use_double ? ((double *)ro)[i] : (double)((float *)ro)[i];
    rc = 0;
done:
    if (mi) clReleaseMemObject(mi);
    if (mo) clReleaseMemObject(mo);
    if (k) clReleaseKernel(k);
    if (prog) clReleaseProgram(prog);
    free(ri);
    free(ro);
    return rc;
}
