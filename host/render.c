/* render.c — device buffers and kernel launches for progressive rendering. */
#include "render.h"

#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bvh.h"
#include "estimate.h"
#include "util.h"

size_t sn_renderer_bytes_per_pixel(int use_double)
{
    /* sum and sum of squares, each with its compensation, RGB and a pad (kernels/layout.h) */
    return SN_ACC_STRIDE * (use_double ? sizeof(double) : sizeof(float));
}

static cl_mem make_buffer(SnRenderer *r, cl_mem_flags flags, size_t size, const void *data, const char *what,
                          char *err, size_t errlen)
{
    cl_int rc;
    /* OpenCL has no empty buffers: an empty one (a scene without objects or lights) is 16 bytes, and
     * nothing is copied into it (its host array is smaller; the kernel reads none of it). */
    if (size == 0) data = NULL;
    cl_mem m = clCreateBuffer(r->cl->context, flags | (data ? CL_MEM_COPY_HOST_PTR : 0), size ? size : 16,
                              data ? (void *)data : NULL, &rc);
    if (rc == CL_SUCCESS) r->device_bytes += size ? size : 16;
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "cannot allocate the %s buffer (%zu bytes) on %s: %s", what, size, r->cl->name,
                 sn_cl_error_name(rc));
        return NULL;
    }
    return m;
}

int sn_render_lanes(const SnFeatures *f, int is_cpu, unsigned native_float, int use_double)
{
    if (f->lanes) return f->lanes;
    if (!is_cpu) return 1;
    if (use_double) return 8;
    /* a BVH's packets on 8-wide SIMD: 8 lanes visit fewer nodes than 16 and cost the same a lane
     * (AVX2: lattice of 10^4 1.23x, sphere field 1.05-1.1x; the flat loops keep 16, 0.95x at 8) */
    if (f->on[SN_FEAT_BVH] && native_float == 8) return 8;
    return 16;
}

void sn_render_build_options(const SnFeatures *f, int use_double, int lanes, char *buf, size_t n)
{
    snprintf(buf, n, "-cl-std=CL1.2%s -DSN_LANES=%d%s%s", use_double ? " -DSN_DOUBLE" : "", lanes,
             f->per_pixel_counts ? " -DSN_PER_PIXEL_COUNTS" : "", f->sampler == SN_SAMPLER_SOBOL ? " -DSN_SAMPLER_SOBOL" : "");
    sn_features_options(f, buf, n);
    if (f->extra_options) {
        size_t len = strlen(buf);
        snprintf(buf + len, n > len ? n - len : 0, " %s", f->extra_options);
    }
}

/* sn_render's arguments (kernels/render.cl), in order. */
enum {
    ARG_ACCUM, ARG_GEOM, ARG_PRIM_MAT, ARG_MATERIALS, ARG_CAMERA,
    ARG_N_SPHERE, ARG_N_PLANE, ARG_N_CYLINDER, ARG_N_FRUSTUM, ARG_WIDTH, ARG_HEIGHT,
    ARG_SEED, ARG_SAMPLE_BEGIN, ARG_SAMPLE_COUNT, ARG_MAX_DEPTH, ARG_BACKGROUND,
    ARG_STATS, ARG_LIGHTS, ARG_N_LIGHTS, ARG_BG_PROB, ARG_PRIM_LIGHT, ARG_PIXELS_PER_LANE,
    ARG_N_MATERIALS, ARG_PIXEL_LIST, ARG_N_LISTED, ARG_PIXEL_BEGIN, ARG_PIXEL_COUNT,
    ARG_BVH_NODES, ARG_BVH_REFS,
    ARG_COUNT
};

/* The kernel's buffer arguments: each one's parameter and where the renderer keeps it (set once at
 * init, released at free). A new buffer is one row here, one in the enum and its allocation. */
static const struct {
    int arg;
    size_t at; /* offsetof(SnRenderer, the cl_mem) */
} k_buffers[] = {
    {ARG_ACCUM, offsetof(SnRenderer, accum)},         {ARG_GEOM, offsetof(SnRenderer, geom)},
    {ARG_PRIM_MAT, offsetof(SnRenderer, prim_mat)},   {ARG_MATERIALS, offsetof(SnRenderer, materials)},
    {ARG_CAMERA, offsetof(SnRenderer, camera)},       {ARG_STATS, offsetof(SnRenderer, stats)},
    {ARG_LIGHTS, offsetof(SnRenderer, lights)},       {ARG_PRIM_LIGHT, offsetof(SnRenderer, prim_light)},
    {ARG_PIXEL_LIST, offsetof(SnRenderer, pixel_list)}, {ARG_PIXEL_BEGIN, offsetof(SnRenderer, pixel_begin)},
    {ARG_PIXEL_COUNT, offsetof(SnRenderer, pixel_count)}, {ARG_BVH_NODES, offsetof(SnRenderer, bvh_nodes)},
    {ARG_BVH_REFS, offsetof(SnRenderer, bvh_refs)},
};
#define SN_BUFFER_OF(r, i) ((cl_mem *)((char *)(r) + k_buffers[i].at))

/* Work-items a work-group, within the kernel's limit, and smaller for small images so that every
 * thread gets groups: on a CPU device, where a work-item is a packet of paths, 4 (fewer, larger
 * work-items give each lane more pixels; docs/performance.md, "Figures behind the code"); elsewhere
 * 64 (one path a work-item, warps and wavefronts of 32 or 64). */
#define SN_LOCAL_SIZE_CPU 4
#define SN_LOCAL_SIZE 64

static size_t local_size_for(const SnRenderer *r, size_t items)
{
    size_t local = r->local_size;
    while (local > 1 && items < 8 * local) local /= 2;
    return local;
}

int sn_renderer_init(SnRenderer *r, SnCl *cl, const SnScene *s, const SnFeatures *f, int use_double,
                     const char *kernel_dir, char *err, size_t errlen)
{
    memset(r, 0, sizeof *r);
    r->cl = cl;
    r->width = s->width;
    r->height = s->height;
    r->use_double = use_double;
    r->seed = s->seed;
    r->max_depth = (uint32_t)s->max_depth;
    r->sampler = f->sampler;
    if (use_double && !cl->has_fp64) {
        snprintf(err, errlen, "device %s has no double precision (cl_khr_fp64); use --precision float", cl->name);
        return -1;
    }
    r->lanes = sn_render_lanes(f, cl->is_cpu, cl->native_float, use_double);
    sn_render_build_options(f, use_double, r->lanes, r->options, sizeof r->options);
    SnPacked p;
    if (sn_pack(s, use_double, &p, err, errlen)) {
        sn_renderer_free(r);
        return -1;
    }
    double cam[SN_CAM_SIZE];
    size_t cam_bytes = sn_pack_camera_bytes(&p, cam);
    size_t npix = (size_t)r->width * (size_t)r->height;
    size_t acc_bytes = npix * sn_renderer_bytes_per_pixel(use_double);
    cl_uint stats[SN_STAT_COUNT] = {0};
    /* ask before allocating, and before the build: a failed allocation surfaces only at first use, or
     * aborts inside PoCL, and a build past a memory limit aborts inside LLVM */
    unsigned long long scene_bytes = (unsigned long long)p.geom_reals * p.real_size + p.n_prims * sizeof(sn_uint) +
                                     (unsigned long long)p.n_materials * sizeof(SnMaterial) + cam_bytes + sizeof stats;
    if (sn_cl_check_memory(cl, acc_bytes + scene_bytes, acc_bytes, err, errlen)) {
        sn_pack_free(&p);
        sn_renderer_free(r);
        return -1;
    }
    if (sn_cl_build(cl, kernel_dir, r->options, &r->program, &r->build_seconds, err, errlen)) {
        sn_pack_free(&p);
        return -1;
    }
    cl_int rc;
    r->kernel = clCreateKernel(r->program, "sn_render", &rc);
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "cannot create kernel sn_render: %s", sn_cl_error_name(rc));
        sn_pack_free(&p);
        sn_renderer_free(r);
        return -1;
    }
    size_t wg_max = SN_LOCAL_SIZE;
    if (clGetKernelWorkGroupInfo(r->kernel, cl->device, CL_KERNEL_WORK_GROUP_SIZE, sizeof wg_max, &wg_max, NULL)
        != CL_SUCCESS)
        wg_max = 1;
    size_t want = cl->is_cpu ? SN_LOCAL_SIZE_CPU : SN_LOCAL_SIZE;
    r->local_size = wg_max < want ? (wg_max ? wg_max : 1) : want;
    int bad = !(r->accum = make_buffer(r, CL_MEM_READ_WRITE, acc_bytes, NULL, "accumulation", err, errlen))
              || !(r->geom = make_buffer(r, CL_MEM_READ_ONLY, p.geom_reals * p.real_size, p.geom, "geometry", err, errlen))
              || !(r->prim_mat = make_buffer(r, CL_MEM_READ_ONLY, p.n_prims * sizeof(sn_uint), p.prim_mat, "material index",
                                             err, errlen))
              || !(r->materials = make_buffer(r, CL_MEM_READ_ONLY, (size_t)p.n_materials * sizeof(SnMaterial),
                                              p.materials, "material", err, errlen))
              || !(r->camera = make_buffer(r, CL_MEM_READ_ONLY, cam_bytes, cam, "camera", err, errlen))
              || !(r->stats = make_buffer(r, CL_MEM_READ_WRITE, sizeof stats, stats, "statistics", err, errlen));
    if (!bad && f->on[SN_FEAT_NEE]) {
        SnLightSet ls;
        if (sn_lights_build(s, &ls)) {
            snprintf(err, errlen, "out of memory building the light list");
            bad = 1;
        } else {
            r->n_lights = ls.n;
            r->bg_prob = ls.bg_prob;
            bad = !(r->lights = make_buffer(r, CL_MEM_READ_ONLY, (size_t)ls.n * sizeof(SnLight), ls.lights, "light", err,
                                            errlen))
                  || !(r->prim_light = make_buffer(r, CL_MEM_READ_ONLY, (size_t)ls.n_prim * sizeof(sn_uint),
                                                   ls.prim_light, "primitive light", err, errlen));
            sn_lights_free(&ls);
        }
    }
    if (!bad) { /* the BVH (else unread, the smallest buffers) */
        SnBvh bvh;
        memset(&bvh, 0, sizeof bvh);
        if (f->on[SN_FEAT_BVH] && sn_bvh_build(&p, &bvh, err, errlen)) bad = 1;
        if (!bad) {
            r->bvh_nodes_n = bvh.n_nodes;
            r->bvh_depth = bvh.depth;
            r->bvh_leaves = bvh.leaves;
            r->bvh_sah = bvh.sah_cost;
            r->bvh_build_seconds = bvh.build_seconds;
            bad = !(r->bvh_nodes = make_buffer(r, CL_MEM_READ_ONLY, bvh.n_nodes * sizeof(SnBvhNode), bvh.nodes, "BVH node",
                                               err, errlen))
                  || !(r->bvh_refs = make_buffer(r, CL_MEM_READ_ONLY, bvh.n_nodes ? bvh.n_refs * sizeof(sn_uint) : 0,
                                                 bvh.refs, "BVH reference", err, errlen));
        }
        sn_bvh_free(&bvh);
    }
    if (!bad) { /* per-pixel counts: written before each launch (else unread, the smallest buffers) */
        size_t count_bytes = f->per_pixel_counts ? npix * sizeof(cl_uint) : 0;
        bad = !(r->pixel_list = make_buffer(r, CL_MEM_READ_ONLY, count_bytes, NULL, "pixel list", err, errlen))
              || !(r->pixel_begin = make_buffer(r, CL_MEM_READ_ONLY, count_bytes, NULL, "per-pixel sample", err, errlen))
              || !(r->pixel_count = make_buffer(r, CL_MEM_READ_ONLY, count_bytes, NULL, "per-pixel count", err, errlen));
        if (!bad && f->per_pixel_counts) {
            r->pixel_spp = calloc(npix, sizeof *r->pixel_spp);
            r->staging = malloc(3 * npix * sizeof *r->staging);
            if (!r->pixel_spp || !r->staging) {
                snprintf(err, errlen, "out of memory for the per-pixel sample counts");
                bad = 1;
            }
        }
    }
    if (!bad) {
        /* Zero the accumulators on the device: no host-side staging of a full-size buffer. */
        const cl_uint zero = 0;
        bad = clEnqueueFillBuffer(cl->queue, r->accum, &zero, sizeof zero, 0, acc_bytes, 0, NULL, NULL) != CL_SUCCESS
              || clFinish(cl->queue) != CL_SUCCESS;
        if (bad) snprintf(err, errlen, "cannot clear the accumulation buffers on %s", cl->name);
    }
    cl_uint n_materials = (cl_uint)p.n_materials;
    cl_uint args[] = {p.n_sphere, p.n_plane, p.n_cylinder, p.n_frustum, (cl_uint)r->width, (cl_uint)r->height};
    sn_pack_free(&p);
    if (bad) {
        sn_renderer_free(r);
        return -1;
    }
    cl_float4 bg = {{(float)s->background[0], (float)s->background[1], (float)s->background[2], 0.0f}};
    rc = CL_SUCCESS;
    for (size_t i = 0; i < sizeof k_buffers / sizeof *k_buffers; ++i)
        rc |= clSetKernelArg(r->kernel, (cl_uint)k_buffers[i].arg, sizeof(cl_mem), SN_BUFFER_OF(r, i));
    for (cl_uint i = 0; i < sizeof args / sizeof *args; ++i)
        rc |= clSetKernelArg(r->kernel, ARG_N_SPHERE + i, sizeof(cl_uint), &args[i]);
    cl_uint seed = r->seed;
    rc |= clSetKernelArg(r->kernel, ARG_SEED, sizeof(cl_uint), &seed);
    cl_uint none = 0; /* per launch (unread with per-pixel counts) */
    rc |= clSetKernelArg(r->kernel, ARG_SAMPLE_BEGIN, sizeof(cl_uint), &none);
    rc |= clSetKernelArg(r->kernel, ARG_SAMPLE_COUNT, sizeof(cl_uint), &none);
    rc |= clSetKernelArg(r->kernel, ARG_MAX_DEPTH, sizeof(cl_uint), &r->max_depth);
    rc |= clSetKernelArg(r->kernel, ARG_BACKGROUND, sizeof(cl_float4), &bg);
    cl_uint n_lights = (cl_uint)r->n_lights;
    rc |= clSetKernelArg(r->kernel, ARG_N_LIGHTS, sizeof(cl_uint), &n_lights);
    rc |= clSetKernelArg(r->kernel, ARG_BG_PROB, sizeof(cl_float), &r->bg_prob);
    rc |= clSetKernelArg(r->kernel, ARG_N_MATERIALS, sizeof(cl_uint), &n_materials);
    rc |= clSetKernelArg(r->kernel, ARG_N_LISTED, sizeof(cl_uint), &none);
    cl_uint n_args = 0; /* the enum above against the kernel's own list */
    if (clGetKernelInfo(r->kernel, CL_KERNEL_NUM_ARGS, sizeof n_args, &n_args, NULL) != CL_SUCCESS || n_args != ARG_COUNT)
        rc |= CL_INVALID_KERNEL_ARGS;
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "cannot set the kernel's arguments");
        sn_renderer_free(r);
        return -1;
    }
    return 0;
}

/* Pixels each lane traces in turn: on a CPU device as many as leave 16 work-groups a compute unit
 * (up to 64), so that the idle tail of a packet, whose lanes finish their paths at different steps,
 * is short next to each lane's work (docs/performance.md, "Figures behind the code"); 1 elsewhere (a
 * GPU wants every work-item it can get). */
#define SN_GROUPS_PER_UNIT 16
#define SN_PIXELS_PER_LANE_MAX 64
static cl_uint pixels_per_lane(const SnRenderer *r, size_t npix)
{
    if (r->pixels_per_lane) return r->pixels_per_lane;
    if (!r->cl->is_cpu) return 1;
    size_t p = npix / ((size_t)r->lanes * r->local_size * SN_GROUPS_PER_UNIT * r->cl->compute_units);
    return p < 1 ? 1 : p > SN_PIXELS_PER_LANE_MAX ? SN_PIXELS_PER_LANE_MAX : (cl_uint)p;
}

/* Entries a work-item traces in a launch over `items`: lane k of work-item g takes entries
 * g per_item + slot lanes + k, slot = 0 .. ppl - 1 (render.cl). */
static size_t packet_entries(const SnRenderer *r, size_t items)
{
    return (size_t)r->lanes * pixels_per_lane(r, items);
}

/* A load's place in a descending order by about 1/8 octave (below 32 exactly): 255 for the
 * largest, so that 256 buckets sort a packet's entries in one pass. */
static unsigned load_bucket(uint32_t c)
{
    if (c < 32) return 255u - c;
    unsigned hb = 31u - (unsigned)__builtin_clz(c); /* 5..31 */
    return 255u - (32u + (hb - 5u) * 8u + ((c >> (hb - 3u)) & 7u));
}

/* Lays out each work-item's entries of a per-pixel list so that its lanes carry alike work. An
 * entry's load is its count times its pixel's cost a sample (r->lane_cost: path segments; NULL:
 * the count alone). The entries are sorted by load (to 1/8 octave), largest first, and each slot
 * of 16 (the kernel gives lane k entry slot * 16 + k) goes to the lanes least loaded so far, the
 * largest entry to the least loaded lane: each lane's last items are small, and long paths
 * (glass) do not pile up in one lane. In row-major order a lane's pixels are every 16th of the
 * packet's, and an edge of a region given many samples put 2 such pixels in some lanes and 3 in
 * others, which left lanes idle (docs/performance.md, "Figures behind the code"). A pixel's
 * samples stay with one lane and in order, so the bits do not change; the packet's pixels stay
 * its own (neighbours, a row or two). */
#define SN_MAX_LANES 16
#define SN_MAX_PACKET_ENTRIES (SN_MAX_LANES * SN_PIXELS_PER_LANE_MAX)
/* An entry's load: its count, times its pixel's cost a sample when known (in eighths) */
static uint32_t entry_load(const SnRenderer *r, uint32_t pixel, uint32_t count)
{
    if (!r->lane_cost) return count;
    double k = (double)count * (double)r->lane_cost[pixel] * 8.0;
    return k < 1.0 ? 1u : k > 2147483647.0 ? 2147483647u : (uint32_t)k;
}

static void balance_lanes(const SnRenderer *r, uint32_t *pixels, uint32_t *begins, uint32_t *counts, size_t m)
{
    size_t lanes = (size_t)r->lanes, per = packet_entries(r, m);
    if (lanes < 2 || lanes > SN_MAX_LANES || per > SN_MAX_PACKET_ENTRIES) return;
    uint16_t order[SN_MAX_PACKET_ENTRIES];
    uint8_t key[SN_MAX_PACKET_ENTRIES];
    uint32_t load_of[SN_MAX_PACKET_ENTRIES];
    uint32_t tp[SN_MAX_PACKET_ENTRIES], tb[SN_MAX_PACKET_ENTRIES], tc[SN_MAX_PACKET_ENTRIES];
    size_t start[257];
    for (size_t b0 = 0; b0 < m; b0 += per) {
        size_t nb = m - b0 < per ? m - b0 : per, alike = 1;
        for (size_t e = 1; e < nb && alike; ++e) alike = counts[b0 + e] == counts[b0];
        if (alike) continue; /* a uniform pass: nothing to balance */
        memset(start, 0, sizeof start); /* a stable counting sort by bucket */
        for (size_t e = 0; e < nb; ++e) {
            load_of[e] = entry_load(r, pixels[b0 + e], counts[b0 + e]);
            key[e] = (uint8_t)load_bucket(load_of[e]);
            start[key[e] + 1]++;
        }
        for (size_t k = 1; k <= 256; ++k) start[k] += start[k - 1];
        for (size_t e = 0; e < nb; ++e) order[start[key[e]]++] = (uint16_t)e;
        /* slot by slot, the slot's entries (largest first) to the lanes least loaded so far */
        double load[SN_MAX_LANES] = {0};
        for (size_t s0 = 0; s0 < nb; s0 += lanes) {
            size_t in = nb - s0 < lanes ? nb - s0 : lanes; /* a short last slot: lanes 0 .. in - 1 */
            unsigned rank[SN_MAX_LANES];
            for (size_t k = 0; k < in; ++k) {
                size_t j = k;
                for (; j > 0 && load[rank[j - 1]] > load[k]; --j) rank[j] = rank[j - 1];
                rank[j] = (unsigned)k;
            }
            for (size_t j = 0; j < in; ++j) {
                size_t e = order[s0 + j], k = rank[j], pos = s0 + k;
                tp[pos] = pixels[b0 + e];
                tb[pos] = begins[b0 + e];
                tc[pos] = counts[b0 + e];
                load[k] += load_of[e];
            }
        }
        memcpy(pixels + b0, tp, nb * sizeof *tp);
        memcpy(begins + b0, tb, nb * sizeof *tb);
        memcpy(counts + b0, tc, nb * sizeof *tc);
    }
}

/* The work-group size of every launch: the whole image's, also for a per-pixel list of fewer
 * entries. PoCL compiles the kernel anew for each work-group size, at its first launch: the
 * warm-up's single packet and an adaptive round's short lists each cost a ~1.5 s compile in the
 * middle of a render (`snell converge --compare-adaptive` timed one into its first pass). */
static size_t launch_local(const SnRenderer *r)
{
    size_t img = (size_t)r->width * (size_t)r->height, per = packet_entries(r, img);
    return local_size_for(r, (img + per - 1) / per);
}

/* One launch over `items` pixels (or list entries) with the sample arguments set (uniform, or the
 * per-pixel buffers written). */
static int launch(SnRenderer *r, cl_int rc, size_t items, char *err, size_t errlen)
{
    size_t npix = items;
    cl_uint ppl = pixels_per_lane(r, npix);
    size_t per_item = packet_entries(r, npix);
    size_t packets = (npix + per_item - 1) / per_item, local = launch_local(r);
    if (rc == CL_SUCCESS) rc = clSetKernelArg(r->kernel, ARG_PIXELS_PER_LANE, sizeof ppl, &ppl);
    size_t global = (packets + local - 1) / local * local;
    double t0 = sn_now();
    if (rc == CL_SUCCESS)
        rc = clEnqueueNDRangeKernel(r->cl->queue, r->kernel, 1, NULL, &global, &local, 0, NULL, NULL);
    if (rc == CL_SUCCESS) rc = clFinish(r->cl->queue);
    r->kernel_seconds += sn_now() - t0;
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "render launch failed on %s: %s", r->cl->name, sn_cl_error_name(rc));
        return -1;
    }
    return 0;
}

/* A launch with per-pixel counts: add[i] samples to pixel i, or `uniform` to every pixel when add
 * is NULL; the pixels in the order of `list` (n entries; NULL: every pixel in row-major order).
 * The device gets, per pixel given samples, the pixel, its first sample index and its count:
 * pixels given none are left out of its list, so every entry it reads has work. */
static int pass_per_pixel(SnRenderer *r, const uint32_t *add, uint32_t uniform, const uint32_t *list, size_t n,
                          char *err, size_t errlen)
{
    size_t npix = (size_t)r->width * (size_t)r->height, m = 0;
    uint64_t total = 0;
    uint32_t *pixels = r->staging, *begins = r->staging + npix, *counts = r->staging + 2 * npix;
    if (!list) n = npix;
    for (size_t e = 0; e < n; ++e) {
        uint32_t p = list ? list[e] : (uint32_t)e, k = add ? add[p] : uniform;
        if (k == 0) continue;
        if (r->sample_offset + r->pixel_spp[p] + k > SN_LAST_SAMPLE_INDEX) {
            snprintf(err, errlen, "sample index would pass 2^32 - 1");
            return -1;
        }
        pixels[m] = p;
        begins[m] = (uint32_t)(r->sample_offset + r->pixel_spp[p]);
        counts[m++] = k;
        total += k;
    }
    balance_lanes(r, pixels, begins, counts, m);
    /* m = 0: nothing to trace, one idle packet (PoCL finishes its build at a first launch) */
    size_t bytes = m * sizeof(cl_uint);
    cl_uint listed = (cl_uint)m;
    cl_int rc = CL_SUCCESS;
    if (m) {
        rc |= clEnqueueWriteBuffer(r->cl->queue, r->pixel_list, CL_FALSE, 0, bytes, pixels, 0, NULL, NULL);
        rc |= clEnqueueWriteBuffer(r->cl->queue, r->pixel_begin, CL_FALSE, 0, bytes, begins, 0, NULL, NULL);
        rc |= clEnqueueWriteBuffer(r->cl->queue, r->pixel_count, CL_FALSE, 0, bytes, counts, 0, NULL, NULL);
    }
    rc |= clSetKernelArg(r->kernel, ARG_N_LISTED, sizeof listed, &listed);
    if (launch(r, rc, m ? m : 1, err, errlen)) return -1; /* its clFinish also ends the writes */
    for (size_t e = 0; e < m; ++e) {
        uint32_t c = r->pixel_spp[pixels[e]] += counts[e];
        if (c > r->spp_done) r->spp_done = c; /* counts only grow: the largest so far */
    }
    r->samples_done += total;
    return 0;
}

int sn_renderer_pass(SnRenderer *r, uint32_t samples, char *err, size_t errlen)
{
    if (r->pixel_spp) return pass_per_pixel(r, NULL, samples, NULL, 0, err, errlen);
    uint64_t begin = r->sample_offset + r->spp_done;
    if (begin + samples > SN_LAST_SAMPLE_INDEX) {
        snprintf(err, errlen, "sample index would pass 2^32 - 1");
        return -1;
    }
    cl_uint b = (cl_uint)begin, n = samples;
    cl_int rc = clSetKernelArg(r->kernel, ARG_SAMPLE_BEGIN, sizeof b, &b);
    rc |= clSetKernelArg(r->kernel, ARG_SAMPLE_COUNT, sizeof n, &n);
    if (launch(r, rc, (size_t)r->width * (size_t)r->height, err, errlen)) return -1;
    r->spp_done += samples;
    r->samples_done += (uint64_t)samples * (uint64_t)r->width * (uint64_t)r->height;
    return 0;
}

int sn_renderer_pass_counts(SnRenderer *r, const uint32_t *add, const uint32_t *list, size_t n, char *err,
                            size_t errlen)
{
    if (!r->pixel_spp) {
        snprintf(err, errlen, "per-pixel sample counts need a renderer built for them");
        return -1;
    }
    return pass_per_pixel(r, add, 0, list, n, err, errlen);
}

/* Reads the accumulators back in strips of at most SN_READ_STRIP pixels, so host memory for an
 * image stays the image itself plus a bounded staging buffer (an 8192x8192 double render would
 * otherwise stage 4 GiB; a strip stages 28 MiB in float, 44 MiB in double). */
#define SN_READ_STRIP ((size_t)1 << 18)

/* The image's largest strip, in pixels. */
static size_t strip_pixels(const SnRenderer *r)
{
    size_t npix = (size_t)r->width * (size_t)r->height;
    return npix < SN_READ_STRIP ? npix : SN_READ_STRIP;
}

/* The staging of a strip, allocated once, at the first read, for the largest strip: the device's
 * words (NULL when out of memory), and the per-pixel sums and squares, 3 doubles a pixel each
 * (-1 when out of memory). */
static unsigned char *staging_raw(SnRenderer *r)
{
    size_t rs = r->use_double ? sizeof(double) : sizeof(float);
    if (!r->readback_raw) r->readback_raw = malloc(strip_pixels(r) * SN_ACC_STRIDE * rs + 1);
    return r->readback_raw;
}

static int staging_moments(SnRenderer *r, int squares)
{
    size_t bytes = strip_pixels(r) * 3 * sizeof(double) + 1;
    if (!r->readback_sums) r->readback_sums = malloc(bytes);
    if (squares && !r->readback_sq) r->readback_sq = malloc(bytes);
    return r->readback_sums && (!squares || r->readback_sq) ? 0 : -1;
}

/* Per pixel of [first, first + count) the sums and, when asked, the sums of squares (each the
 * device's value plus its compensation), 3 doubles a pixel each. */
static cl_int read_acc(SnRenderer *r, size_t first, size_t count, double *sums, double *squares, float *segments)
{
    size_t rs = r->use_double ? sizeof(double) : sizeof(float);
    size_t strip = count < SN_READ_STRIP ? count : SN_READ_STRIP;
    unsigned char *buf = staging_raw(r);
    cl_int rc = buf ? CL_SUCCESS : CL_OUT_OF_HOST_MEMORY;
    for (size_t done = 0; done < count && rc == CL_SUCCESS; done += strip) {
        size_t n = count - done < strip ? count - done : strip;
        rc = clEnqueueReadBuffer(r->cl->queue, r->accum, CL_TRUE, (first + done) * SN_ACC_STRIDE * rs,
                                 n * SN_ACC_STRIDE * rs, buf, 0, NULL, NULL);
        for (size_t i = 0; rc == CL_SUCCESS && segments && i < n; ++i)
            segments[done + i] = r->use_double ? (float)((const double *)buf)[SN_ACC_STRIDE * i + SN_ACC_SEGMENTS]
                                               : ((const float *)buf)[SN_ACC_STRIDE * i + SN_ACC_SEGMENTS];
        for (size_t i = 0; rc == CL_SUCCESS && (sums || squares) && i < n; ++i)
            for (int c = 0; c < 3; ++c) {
                size_t k = SN_ACC_STRIDE * i + (size_t)c, o = 3 * (done + i) + (size_t)c;
                const double *d = (const double *)buf;
                const float *f = (const float *)buf;
                if (sums)
                    sums[o] = r->use_double ? d[k + SN_ACC_SUM] + d[k + SN_ACC_COMP]
                                            : (double)f[k + SN_ACC_SUM] + (double)f[k + SN_ACC_COMP];
                if (squares)
                    squares[o] = r->use_double ? d[k + SN_ACC_SQ] + d[k + SN_ACC_SQ_COMP]
                                               : (double)f[k + SN_ACC_SQ] + (double)f[k + SN_ACC_SQ_COMP];
            }
    }
    return rc;
}

/* read_acc, its failure worded into err: 0 or -1. */
static int read_acc_or_say(SnRenderer *r, size_t first, size_t count, double *sums, double *squares, float *segments,
                           char *err, size_t errlen)
{
    cl_int rc = read_acc(r, first, count, sums, squares, segments);
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "cannot read the image back from %s: %s", r->cl->name, sn_cl_error_name(rc));
        return -1;
    }
    return 0;
}

/* -1 with err unless r keeps per-pixel counts (and with them each pixel's segments). */
static int need_per_pixel(const SnRenderer *r, char *err, size_t errlen)
{
    if (r->pixel_spp) return 0;
    snprintf(err, errlen, "per-pixel segment counts need a renderer built for per-pixel counts");
    return -1;
}

int sn_renderer_read_moments(SnRenderer *r, size_t first, size_t count, double *sums, double *squares, char *err,
                             size_t errlen)
{
    return read_acc_or_say(r, first, count, sums, squares, NULL, err, errlen);
}

int sn_renderer_read_segments(SnRenderer *r, float *out, char *err, size_t errlen)
{
    if (need_per_pixel(r, err, errlen)) return -1;
    return read_acc_or_say(r, 0, (size_t)r->width * (size_t)r->height, NULL, NULL, out, err, errlen);
}

int sn_renderer_read_sums(SnRenderer *r, size_t first, size_t count, double *out, char *err, size_t errlen)
{
    return sn_renderer_read_moments(r, first, count, out, NULL, err, errlen);
}

/* Calls fn on the sums (and, with `squares`, the sums of squares) of each strip of pixels in turn
 * (a bounded staging buffer). */
static int for_each_strip(SnRenderer *r, int squares, float *segments,
                          void (*fn)(void *user, size_t first, size_t n, const double *sums, const double *sq),
                          void *user, char *err, size_t errlen)
{
    size_t npix = (size_t)r->width * (size_t)r->height, strip = strip_pixels(r);
    if (staging_moments(r, squares)) {
        snprintf(err, errlen, "out of memory reading the image back");
        return -1;
    }
    double *sums = r->readback_sums, *sq = squares ? r->readback_sq : NULL;
    int rc = 0;
    for (size_t first = 0; first < npix && rc == 0; first += strip) {
        size_t n = npix - first < strip ? npix - first : strip;
        rc = read_acc_or_say(r, first, n, sums, sq, segments ? segments + first : NULL, err, errlen);
        if (rc == 0) fn(user, first, n, sums, sq);
    }
    return rc;
}

typedef struct {
    float *rgb, *var, *odd;   /* odd: sobol's odd-indexed samples' means (NULL: not wanted) */
    uint32_t *spp_out;        /* the image's counts (NULL: not wanted) */
    uint64_t spp;             /* every pixel's count, or: */
    const uint32_t *pixel_spp; /* each pixel's (NULL: uniform) */
    int sobol;                /* sq holds the odd samples' sums (kernels/render.cl acc_add) */
    uint64_t first;           /* the first sample index (every pixel's) */
} MeanOut;

static void strip_to_mean(void *user, size_t first, size_t n, const double *sums, const double *sq)
{
    MeanOut *m = user;
    for (size_t i = 0; i < n; ++i) {
        uint64_t spp = m->pixel_spp ? m->pixel_spp[first + i] : m->spp;
        double inv = spp ? 1.0 / (double)spp : 0.0;
        uint64_t n_odd = sn_odd_count(m->first, spp);
        for (size_t k = 3 * i; k < 3 * i + 3; ++k) {
            m->rgb[3 * first + k] = (float)(sums[k] * inv);
            if (m->var)
                m->var[3 * first + k] = (float)(m->sobol ? sn_var_of_mean_halves(sums[k], sq[k], spp, n_odd)
                                                         : sn_var_of_mean(sums[k], sq[k], spp));
            if (m->var && m->odd && m->sobol) m->odd[3 * first + k] = n_odd ? (float)(sq[k] / (double)n_odd) : 0.0f;
        }
        if (m->spp_out) m->spp_out[first + i] = (uint32_t)spp;
    }
}

/* The image into img and, when segments is non-null, each pixel's path segments. */
static int read_image(SnRenderer *r, SnImage *img, float *segments, char *err, size_t errlen)
{
    MeanOut m = {img->rgb, img->var, img->odd, img->spp, r->spp_done, r->pixel_spp, r->sampler == SN_SAMPLER_SOBOL,
                 r->sample_offset};
    return for_each_strip(r, img->var != NULL, segments, strip_to_mean, &m, err, errlen);
}

int sn_renderer_read(SnRenderer *r, SnImage *img, char *err, size_t errlen)
{
    return read_image(r, img, NULL, err, errlen);
}

int sn_renderer_read_costed(SnRenderer *r, SnImage *img, float *segments, char *err, size_t errlen)
{
    if (need_per_pixel(r, err, errlen)) return -1;
    return read_image(r, img, segments, err, errlen);
}

static void strip_to_sums(void *user, size_t first, size_t n, const double *sums, const double *sq)
{
    SnSums *s = user;
    double *to = s->sum + 3 * first, *tq = s->sq + 3 * first;
    for (size_t k = 0; k < 3 * n; ++k) {
        to[k] += sums[k];
        tq[k] += sq[k];
    }
}

int sn_renderer_add_to_sums(SnRenderer *r, SnSums *s, char *err, size_t errlen)
{
    size_t npix = (size_t)r->width * (size_t)r->height;
    if (r->pixel_spp && sn_sums_count_per_pixel(s)) {
        snprintf(err, errlen, "out of memory for the per-pixel sample counts");
        return -1;
    }
    if (for_each_strip(r, 1, NULL, strip_to_sums, s, err, errlen)) return -1;
    if (s->n)
        for (size_t p = 0; p < npix; ++p) s->n[p] += r->pixel_spp ? r->pixel_spp[p] : r->spp_done;
    s->spp += r->spp_done;
    return 0;
}

static int read_stats(SnRenderer *r, cl_uint stats[SN_STAT_COUNT], char *err, size_t errlen)
{
    cl_int rc = clEnqueueReadBuffer(r->cl->queue, r->stats, CL_TRUE, 0, SN_STAT_COUNT * sizeof *stats, stats, 0, NULL,
                                    NULL);
    if (rc != CL_SUCCESS) {
        snprintf(err, errlen, "cannot read statistics from %s: %s", r->cl->name, sn_cl_error_name(rc));
        return -1;
    }
    return 0;
}

static uint64_t stat64(const cl_uint *stats, int at) { return (uint64_t)stats[at] | (uint64_t)stats[at + 1] << 32; }

int sn_renderer_nonfinite(SnRenderer *r, uint64_t *count, char *err, size_t errlen)
{
    cl_uint stats[SN_STAT_COUNT];
    if (read_stats(r, stats, err, errlen)) return -1;
    *count = stats[SN_STAT_NONFINITE];
    return 0;
}

int sn_renderer_rays(SnRenderer *r, uint64_t *segments, uint64_t *shadow, char *err, size_t errlen)
{
    cl_uint stats[SN_STAT_COUNT];
    if (read_stats(r, stats, err, errlen)) return -1;
    *segments = stat64(stats, SN_STAT_SEGMENTS);
    *shadow = stat64(stats, SN_STAT_SHADOW_RAYS);
    return 0;
}

int sn_renderer_traversal(SnRenderer *r, uint64_t *nodes, uint64_t *node_lanes, uint64_t *prims, char *err,
                          size_t errlen)
{
    cl_uint stats[SN_STAT_COUNT];
    if (read_stats(r, stats, err, errlen)) return -1;
    *nodes = stat64(stats, SN_STAT_NODES);
    *node_lanes = stat64(stats, SN_STAT_NODE_LANES);
    *prims = stat64(stats, SN_STAT_PRIM_TESTS);
    return 0;
}

int sn_renderer_lane_slots(SnRenderer *r, uint64_t *slots, char *err, size_t errlen)
{
    cl_uint stats[SN_STAT_COUNT];
    if (read_stats(r, stats, err, errlen)) return -1;
    *slots = stat64(stats, SN_STAT_LANE_SLOTS);
    return 0;
}

void sn_renderer_free(SnRenderer *r)
{
    free(r->pixel_spp);
    free(r->staging);
    free(r->readback_raw);
    free(r->readback_sums);
    free(r->readback_sq);
    for (size_t i = 0; i < sizeof k_buffers / sizeof *k_buffers; ++i)
        if (*SN_BUFFER_OF(r, i)) clReleaseMemObject(*SN_BUFFER_OF(r, i));
    if (r->kernel) clReleaseKernel(r->kernel);
    if (r->program) clReleaseProgram(r->program);
    SnCl *cl = r->cl;
    memset(r, 0, sizeof *r);
    r->cl = cl;
}
