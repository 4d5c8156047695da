/* probe.h — run the kernels' own intersection code on arrays of rays (kernels/probe.cl), for
 * comparison against the double-precision reference (host/reference/). */
#ifndef SNELL_PROBE_H
#define SNELL_PROBE_H

#include <stddef.h>
#include <stdint.h>

#include "../kernels/layout.h" /* SN_PROBE_IN, SN_PROBE_OUT and their fields */
#include "cl_device.h"
#include "scene.h"

/* Intersects n rays with the scene's objects in the kernel's precision (float, or double with
 * use_double). rays: n * SN_PROBE_IN doubles (rounded to the kernel's precision); out: n *
 * SN_PROBE_OUT doubles (layout.h SN_PROBE_*; kinds are SN_PRIM_*). */
int sn_probe_run(SnCl *cl, const SnScene *scene, int use_double, const double *rays, size_t n, double *out,
                 char *err, size_t errlen);

/* The same with extra build options (e.g. -cl-denorms-are-zero). */
int sn_probe_run_opts(SnCl *cl, const SnScene *scene, int use_double, const char *extra, const double *rays, size_t n,
                      double *out, char *err, size_t errlen);

/* Single dielectric interactions in the kernel's precision: in and out n * SN_PROBE_DIELECTRIC_REALS
 * doubles (layout.h SN_PROBE_DIEL_*). */
/* camera.cl's pixel_xy on n pixel indices of an image `width` wide, at the device's lane width:
 * out[2i], out[2i + 1] the column and row of pix[i] (exact as reals below 2^24). */
int sn_probe_pixel(SnCl *cl, int use_double, const uint32_t *pix, size_t n, uint32_t width, double *out, char *err,
                   size_t errlen);
int sn_probe_dielectric(SnCl *cl, int use_double, const double *in, size_t n, double *out, char *err, size_t errlen);
/* kernels/sampler.cl's sample4 (sobol: -DSN_SAMPLER_SOBOL, else independent) for dimension set dim
 * of pixels pixel, pixel + 1, ..., samples begin .. begin + per_pixel - 1 each, n in all:
 * out[4i + c] coordinate c of item i (pixel + i / per_pixel, sample begin + i % per_pixel) as a
 * 24-bit integer (the uniform times 2^24), float build. 0, or -1 with err. */
int sn_probe_sampler(SnCl *cl, int sobol, uint32_t pixel, uint32_t seed, uint32_t dim, uint32_t begin,
                     uint32_t per_pixel, size_t n, uint32_t *out, char *err, size_t errlen);

#endif
