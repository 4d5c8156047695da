/* probe.h — run the kernels' own intersection code on arrays of rays (kernels/probe.cl), for
 * comparison against the double-precision reference (host/reference/). */
#ifndef SNELL_PROBE_H
#define SNELL_PROBE_H

#include <stddef.h>

#include "cl_device.h"
#include "scene.h"

#define SN_PROBE_IN 9   /* origin.xyz, direction.xyz, second direction.xyz */
#define SN_PROBE_OUT 12 /* t, n.xyz, p.xyz, err, t2, kind2, kind, index (see probe.cl) */

/* Intersects n rays with the scene's objects in the kernel's precision (float, or double with
 * use_double). rays: n * SN_PROBE_IN doubles (rounded to the kernel's precision); out: n *
 * SN_PROBE_OUT doubles. Object kinds: 0 none, 1 sphere, 2 plane, 3 cylinder, 4 frustum. */
int sn_probe_run(SnCl *cl, const SnScene *scene, int use_double, const double *rays, size_t n, double *out,
                 char *err, size_t errlen);

/* The same with extra build options (e.g. -cl-denorms-are-zero). */
int sn_probe_run_opts(SnCl *cl, const SnScene *scene, int use_double, const char *extra, const double *rays, size_t n,
                      double *out, char *err, size_t errlen);

/* Single dielectric interactions in the kernel's precision: in n * 7 doubles (incident d.xyz,
 * outward normal n.xyz, ior), out n * 7 doubles (F, reflected.xyz, refracted.xyz). */
#define SN_PROBE_DIELECTRIC_REALS 7
int sn_probe_dielectric(SnCl *cl, int use_double, const double *in, size_t n, double *out, char *err, size_t errlen);

#endif
