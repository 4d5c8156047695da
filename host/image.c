/* image.c — SnImage storage and its files: OpenEXR through the OpenEXR C core API (openexr.h),
 * 8-bit sRGB PNG previews through libpng. Every writer writes PATH.tmp.<pid>, fsyncs it and
 * renames it over PATH, deleting the temp file on any failure (and, through tempfiles.h, on a
 * signal that ends the process), so PATH only ever names a complete file. EXR output: scanline, channels B,G,R (the format sorts them) as 32-bit float,
 * ZIP compression (16 lines per chunk, lossless), data window 0..w-1 x 0..h-1, INCREASING_Y. */
#include "image.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <stddef.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openexr.h>
#include <png.h>

#include "tempfiles.h"
#include "util.h"

/* ---- errors ------------------------------------------------------------------------------ */

static void set_err(char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void set_err(char *err, size_t errlen, const char *fmt, ...)
{
    if (!err || errlen == 0) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
    /* the contract is one line: a library message with a newline must not break it */
    for (char *p = err; *p; ++p)
        if (*p == '\n' || *p == '\r') *p = ' ';
}

/* ---- SnImage ----------------------------------------------------------------------------- */

int sn_image_alloc(SnImage *img, int width, int height)
{
    if (!img) return -1;
    img->width = img->height = 0;
    img->rgb = img->var = img->odd = NULL;
    img->spp = NULL;
    if (width <= 0 || height <= 0) return -1;
    size_t pixels = (size_t)width;
    if (pixels > SIZE_MAX / (size_t)height) return -1;
    pixels *= (size_t)height;
    if (pixels > SIZE_MAX / (3 * sizeof(float))) return -1;
    float *rgb = calloc(pixels * 3, sizeof(float));
    if (!rgb) return -1;
    img->width = width;
    img->height = height;
    img->rgb = rgb;
    return 0;
}

void sn_image_free(SnImage *img)
{
    if (!img) return;
    free(img->rgb);
    free(img->var);
    free(img->spp);
    free(img->odd);
    img->rgb = img->var = img->odd = NULL;
    img->spp = NULL;
    img->width = img->height = 0;
}

int sn_image_alloc_var(SnImage *img)
{
    if (!img || !img->rgb) return -1;
    if (!img->var) img->var = calloc((size_t)img->width * (size_t)img->height * 3, sizeof(float));
    return img->var ? 0 : -1;
}

int sn_image_alloc_odd(SnImage *img)
{
    if (!img || !img->rgb) return -1;
    if (!img->odd) img->odd = calloc((size_t)img->width * (size_t)img->height * 3, sizeof(float));
    return img->odd ? 0 : -1;
}

int sn_image_alloc_spp(SnImage *img)
{
    if (!img || !img->rgb) return -1;
    if (!img->spp) img->spp = calloc((size_t)img->width * (size_t)img->height, sizeof(uint32_t));
    return img->spp ? 0 : -1;
}

/* Both codecs address a row as width*12 bytes in an int32, so that bounds the width. */
static int image_is_valid(const SnImage *img)
{
    return img && img->rgb && img->width > 0 && img->height > 0 &&
           img->width <= INT32_MAX / (int)(3 * sizeof(float)) &&
           (size_t)img->width <= SIZE_MAX / (size_t)img->height / (3 * sizeof(float));
}

/* ---- atomic files ------------------------------------------------------------------------ */

/* Every file is written by tempfiles.h's sn_atomic_write: PATH.tmp.PID (removed by a fatal signal
 * and by the next write of PATH once its process is dead), fsync, rename; the fill functions
 * below write the temporary file through a descriptor of their own. */
static int open_temp(const char *tmp, const char *path, char *err, size_t errlen)
{
    int fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
    if (fd < 0) set_err(err, errlen, "cannot write %s: %s", path, strerror(errno));
    return fd;
}

/* ---- OpenEXR plumbing -------------------------------------------------------------------- */

/* Our own stream callbacks (pread/pwrite on a descriptor we opened) so an I/O failure is
 * reported as the errno that caused it rather than a generic library code. */
typedef struct {
    int fd;
    int io_errno;  /* first failing read/write */
    char msg[256]; /* first message the library reported */
} ExrIo;

/* The library calls the error handler while holding its context mutex (write contexts), so
 * the handler must not call back into it (exr_get_user_data would deadlock); it finds its
 * ExrIo through this thread-local instead. Errors are delivered on the erring thread. */
static _Thread_local ExrIo *tls_exr_io;

static void exr_error_cb(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
    (void)ctxt;
    (void)code;
    ExrIo *io = tls_exr_io;
    if (io && io->msg[0] == '\0' && msg) snprintf(io->msg, sizeof io->msg, "%s", msg);
}

static int64_t exr_read_cb(exr_const_context_t ctxt, void *userdata, void *buffer, uint64_t sz,
                           uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    (void)ctxt;
    (void)error_cb;
    ExrIo *io = userdata;
    uint64_t done = 0;
    while (done < sz) {
        ssize_t n = pread(io->fd, (unsigned char *)buffer + done, (size_t)(sz - done),
                          (off_t)(offset + done));
        if (n < 0) {
            if (errno == EINTR) continue;
            if (io->io_errno == 0) io->io_errno = errno;
            return -1;
        }
        if (n == 0) break; /* end of file: the library judges the short count */
        done += (uint64_t)n;
    }
    return (int64_t)done;
}

static int64_t exr_size_cb(exr_const_context_t ctxt, void *userdata)
{
    (void)ctxt;
    struct stat st;
    if (fstat(((ExrIo *)userdata)->fd, &st) != 0) return -1;
    return (int64_t)st.st_size;
}

static int64_t exr_write_cb(exr_const_context_t ctxt, void *userdata, const void *buffer,
                            uint64_t sz, uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    (void)ctxt;
    (void)error_cb;
    ExrIo *io = userdata;
    uint64_t done = 0;
    while (done < sz) {
        ssize_t n = pwrite(io->fd, (const unsigned char *)buffer + done, (size_t)(sz - done),
                           (off_t)(offset + done));
        if (n < 0) {
            if (errno == EINTR) continue;
            if (io->io_errno == 0) io->io_errno = errno;
            return -1;
        }
        done += (uint64_t)n;
    }
    return (int64_t)done;
}

/* The best one-line reason for a failed library call. */
static const char *exr_reason(const ExrIo *io, exr_result_t rv)
{
    if (io->io_errno != 0) return strerror(io->io_errno);
    if (io->msg[0] != '\0') return io->msg;
    return exr_get_default_error_message(rv);
}

/* Interleaved SnImage offset of an EXR channel, -1 for one we do not carry: 0..2 for R, G, B in
 * img->rgb, 3..5 for variance.R, variance.G, variance.B in img->var, SN_SPP_CHANNEL for spp in
 * img->spp, SN_ODD_CHANNEL + 0..2 for odd.R, odd.G, odd.B in img->odd. */
#define SN_SPP_CHANNEL 6
#define SN_ODD_CHANNEL 7
static int rgb_of(const char *c) /* "R", "G", "B": 0..2, else -1 */
{
    return c[0] && !c[1] ? (c[0] == 'R' ? 0 : c[0] == 'G' ? 1 : c[0] == 'B' ? 2 : -1) : -1;
}
static int rgb_index(const char *name)
{
    if (!name) return -1;
    if (strcmp(name, "spp") == 0) return SN_SPP_CHANNEL;
    if (strncmp(name, "variance.", 9) == 0) {
        int k = rgb_of(name + 9);
        return k < 0 ? -1 : 3 + k;
    }
    if (strncmp(name, "odd.", 4) == 0) {
        int k = rgb_of(name + 4);
        return k < 0 ? -1 : SN_ODD_CHANNEL + k;
    }
    return rgb_of(name);
}
static int is_var(int k) { return k >= 3 && k < SN_SPP_CHANNEL; }
static int is_odd(int k) { return k >= SN_ODD_CHANNEL; }
static int comp_of(int k) { return is_odd(k) ? k - SN_ODD_CHANNEL : k % 3; } /* R, G, B: 0, 1, 2 */
/* The float plane channel k lives in (k is not SN_SPP_CHANNEL). */
static float *plane_of(const SnImage *img, int k)
{
    return k < 3 ? img->rgb : is_var(k) ? img->var : img->odd;
}

/* ---- EXR write --------------------------------------------------------------------------- */

unsigned long long sn_exr_size_bound(int width, int height, int with_spp, int with_odd)
{
    /* pixels (RGB, the variance layer and sobol's odd layer) as 32-bit floats, with zlib's worst-case growth (0.1% and a few bytes per chunk of 16
     * lines), plus the offset table and chunk headers; the header with every attribute (up to
     * 1024 sample ranges of 44 characters) within 64 KiB */
    unsigned long long raw = (unsigned long long)width * (unsigned long long)height * (24 + (with_spp ? 4 : 0) + (with_odd ? 12 : 0)); /* RGB, variance(, spp)(, odd) */
    unsigned long long chunks = ((unsigned long long)height + 15) / 16;
    return raw + raw / 1000 + chunks * 64 + 65536;
}

unsigned long long sn_png_size_bound(int width, int height)
{
    /* 8-bit RGB rows with their filter bytes, deflate's stored-block worst case, IDAT framing */
    unsigned long long raw = ((unsigned long long)width * 3 + 1) * (unsigned long long)height;
    return raw + raw / 1000 + 65536;
}

static exr_result_t set_string_attr(exr_context_t ctx, int part, const char *name, const char *s,
                                    size_t cap)
{
    char buf[128];
    size_t n = strnlen(s, cap);
    if (n == 0) return EXR_ERR_SUCCESS; /* empty strings are omitted */
    if (n >= sizeof buf) n = sizeof buf - 1;
    memcpy(buf, s, n);
    buf[n] = '\0';
    return exr_attr_set_string(ctx, part, name, buf);
}

static exr_result_t set_meta_attrs(exr_context_t ctx, int part, const SnImageMeta *m)
{
    /* Counts are doubles: exact to 2^53, and EXR has no 64-bit integer attribute. */
    exr_result_t rv = exr_attr_set_double(ctx, part, "snell:spp", (double)m->spp);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_attr_set_double(ctx, part, "snell:sampleOffset", (double)m->sample_offset);
    if (rv == EXR_ERR_SUCCESS) /* double, not int: a uint32 seed does not fit an int32 */
        rv = exr_attr_set_double(ctx, part, "snell:seed", (double)m->seed);
    if (rv == EXR_ERR_SUCCESS) rv = exr_attr_set_double(ctx, part, "snell:seconds", m->seconds);
    if (rv == EXR_ERR_SUCCESS)
        rv = set_string_attr(ctx, part, "snell:version", m->version, sizeof m->version);
    if (rv == EXR_ERR_SUCCESS)
        rv = set_string_attr(ctx, part, "snell:scene", m->scene, sizeof m->scene);
    if (rv == EXR_ERR_SUCCESS)
        rv = set_string_attr(ctx, part, "snell:precision", m->precision, sizeof m->precision);
    if (rv == EXR_ERR_SUCCESS)
        rv = set_string_attr(ctx, part, "snell:integrator", m->integrator, sizeof m->integrator);
    if (rv == EXR_ERR_SUCCESS && m->sampler[0])
        rv = set_string_attr(ctx, part, "snell:sampler", m->sampler, sizeof m->sampler);
    if (rv == EXR_ERR_SUCCESS && m->max_depth > 0)
        rv = exr_attr_set_double(ctx, part, "snell:maxDepth", (double)m->max_depth);
    if (rv == EXR_ERR_SUCCESS && m->has_est)
        rv = exr_attr_set_double(ctx, part, "snell:estRMSE", m->est_rmse);
    if (rv == EXR_ERR_SUCCESS && m->has_est)
        rv = exr_attr_set_double(ctx, part, "snell:estRelMSE", m->est_relmse);
    if (rv == EXR_ERR_SUCCESS && m->n_ranges > 0) {
        /* "BEGIN+COUNT BEGIN+COUNT ...": each at most 20 + 1 + 20 digits and a separator */
        int n = m->n_ranges < SN_MAX_SAMPLE_RANGES ? m->n_ranges : SN_MAX_SAMPLE_RANGES;
        size_t cap = (size_t)n * 44 + 1, len = 0;
        char *text = malloc(cap);
        if (!text) return EXR_ERR_OUT_OF_MEMORY;
        text[0] = '\0';
        for (int i = 0; i < n; ++i)
            len += (size_t)snprintf(text + len, cap - len, "%s%llu+%llu", i ? " " : "",
                                    (unsigned long long)m->ranges[i].begin,
                                    (unsigned long long)(m->ranges[i].end - m->ranges[i].begin));
        rv = exr_attr_set_string(ctx, part, "snell:sampleRanges", text);
        free(text);
    }
    return rv;
}

/* OpenEXR up to 3.4.7 (Debian ships 3.1.5) stores zlib output as the chunk when it is exactly as
 * long as the packed pixels, and every reader then takes it for raw pixels (upstream issue #2306,
 * fixed by PR #2307): a render came back with one 16-line chunk of garbage. This wraps the
 * library's compressor and stores that chunk raw instead, which readers decode correctly. */
typedef struct {
    exr_result_t (*compress)(exr_encode_pipeline_t *);
} ZipGuard;

static exr_result_t guarded_compress(exr_encode_pipeline_t *enc)
{
    const ZipGuard *g = enc->encoding_user_data;
    exr_result_t rv = g->compress(enc);
    if (rv == EXR_ERR_SUCCESS && enc->compressed_bytes == enc->packed_bytes && enc->compressed_buffer &&
        enc->compressed_buffer != enc->packed_buffer)
        memcpy(enc->compressed_buffer, enc->packed_buffer, enc->packed_bytes);
    return rv;
}

/* One pipeline per chunk, set up afresh: simple, and no buffer sized for an earlier chunk. ZIP
 * compression is most of a write's time (zlib, ~30 MB/s a core: a 4096x4096 image with its
 * variance layer is 400 MB of floats), so the chunks are encoded in batches on up to
 * SN_EXR_THREADS threads (one a core): each packs and compresses its chunks into their pipelines'
 * buffers, and this thread then writes the batch in order, as the format's increasing-y line order
 * requires. The file is the same bytes for any thread count. */
#define SN_EXR_THREADS 8
#define SN_EXR_BATCH 8 /* chunks per thread and batch: 16 lines each, ~12 MB a batch at 4096 wide */

typedef struct {
    exr_encode_pipeline_t enc;
    ZipGuard guard;
    exr_result_t rv;
    int ready; /* initialised (enc to destroy) */
} ExrChunk;

/* Sets up chunk c's pipeline for the lines from y: the image's planes as its channels. */
static exr_result_t chunk_setup(exr_context_t ctx, int part, const SnImage *img, int y, ExrChunk *c)
{
    const int32_t row_bytes = img->width * (int32_t)(3 * sizeof(float));
    exr_chunk_info_t ci;
    exr_encode_pipeline_t *enc = &c->enc;
    *enc = (exr_encode_pipeline_t)EXR_ENCODE_PIPELINE_INITIALIZER;
    exr_result_t rv = exr_write_scanline_chunk_info(ctx, part, y, &ci);
    if (rv != EXR_ERR_SUCCESS) return rv;
    rv = exr_encoding_initialize(ctx, part, &ci, enc);
    if (rv != EXR_ERR_SUCCESS) return rv;
    c->ready = 1;
    for (int ch_i = 0; ch_i < enc->channel_count; ++ch_i) {
        exr_coding_channel_info_t *ch = &enc->channels[ch_i];
        int k = rgb_index(ch->channel_name);
        if (k < 0 || (k == SN_SPP_CHANNEL && !img->spp) || (is_var(k) && !img->var) || (is_odd(k) && !img->odd))
            return EXR_ERR_INVALID_ARGUMENT; /* cannot happen: we declared R,G,B (variance, spp, odd) */
        if (k == SN_SPP_CHANNEL) {
            ch->encode_from_ptr = (const uint8_t *)(img->spp + (size_t)ci.start_y * (size_t)img->width);
            ch->user_pixel_stride = (int32_t)sizeof(uint32_t);
            ch->user_line_stride = img->width * (int32_t)sizeof(uint32_t);
            ch->user_data_type = EXR_PIXEL_UINT;
            ch->user_bytes_per_element = (int16_t)sizeof(uint32_t);
            continue;
        }
        const float *plane = plane_of(img, k);
        ch->encode_from_ptr = (const uint8_t *)(plane + ((size_t)ci.start_y * (size_t)img->width) * 3 + comp_of(k));
        ch->user_pixel_stride = (int32_t)(3 * sizeof(float));
        ch->user_line_stride = row_bytes;
        ch->user_data_type = EXR_PIXEL_FLOAT;
        ch->user_bytes_per_element = (int16_t)sizeof(float);
    }
    rv = exr_encoding_choose_default_routines(ctx, part, enc);
    if (rv != EXR_ERR_SUCCESS) return rv;
    c->guard.compress = enc->compress_fn;
    if (enc->compress_fn) {
        enc->encoding_user_data = &c->guard;
        enc->compress_fn = guarded_compress;
    }
    return EXR_ERR_SUCCESS;
}

typedef struct {
    exr_context_t ctx;
    int part;
    ExrChunk *chunks;
    int n, stride, first; /* this worker's chunks: first, first + stride, ... below n */
} ExrWorker;

/* Packs and compresses a chunk, as exr_encoding_run does before its write: that function holds the
 * write context's lock throughout and refuses a chunk before the last one is written, so the
 * workers call the pipeline's steps themselves (the context's allocator: no lock). */
static exr_result_t pack_and_compress(exr_encode_pipeline_t *enc)
{
    size_t bytes = (size_t)enc->chunk.unpacked_size;
    enc->packed_buffer = malloc(bytes ? bytes : 1); /* freed by exr_encoding_destroy (free) */
    if (!enc->packed_buffer) return EXR_ERR_OUT_OF_MEMORY;
    enc->packed_alloc_size = bytes;
    exr_result_t rv = enc->convert_and_pack_fn ? enc->convert_and_pack_fn(enc) : EXR_ERR_INVALID_ARGUMENT;
    if (rv != EXR_ERR_SUCCESS) return rv;
    if (enc->compress_fn) return enc->compress_fn(enc);
    enc->compressed_buffer = enc->packed_buffer; /* uncompressed: not owned twice */
    enc->compressed_bytes = enc->packed_bytes;
    enc->compressed_alloc_size = 0;
    return EXR_ERR_SUCCESS;
}

static void *encode_worker(void *arg)
{
    ExrWorker *w = arg;
    for (int i = w->first; i < w->n; i += w->stride) w->chunks[i].rv = pack_and_compress(&w->chunks[i].enc);
    return NULL;
}

static int exr_threads(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    const char *env = getenv("SNELL_EXR_THREADS"); /* for measuring the writer (docs/performance.md) */
    if (env && atoi(env) > 0) n = atoi(env);
    return n < 1 ? 1 : n > SN_EXR_THREADS ? SN_EXR_THREADS : (int)n;
}

static exr_result_t encode_scanlines(exr_context_t ctx, int part, const SnImage *img)
{
    int32_t lines_per_chunk = 0;
    exr_result_t rv = exr_get_scanlines_per_chunk(ctx, part, &lines_per_chunk);
    if (rv != EXR_ERR_SUCCESS) return rv;
    if (lines_per_chunk <= 0) return EXR_ERR_INVALID_ARGUMENT;
    int threads = exr_threads(), batch = threads * SN_EXR_BATCH;
    ExrChunk *chunks = calloc((size_t)batch, sizeof *chunks);
    if (!chunks) return EXR_ERR_OUT_OF_MEMORY;
    for (int y0 = 0; y0 < img->height && rv == EXR_ERR_SUCCESS; y0 += batch * lines_per_chunk) {
        int n = 0;
        for (int y = y0; y < img->height && n < batch && rv == EXR_ERR_SUCCESS; y += lines_per_chunk) {
            memset(&chunks[n], 0, sizeof chunks[n]);
            rv = chunk_setup(ctx, part, img, y, &chunks[n++]);
        }
        if (rv == EXR_ERR_SUCCESS) { /* pack and compress: the batch's chunks across the threads */
            ExrWorker w[SN_EXR_THREADS];
            pthread_t tid[SN_EXR_THREADS];
            int started[SN_EXR_THREADS] = {0}, nt = threads < n ? threads : n;
            for (int t = 0; t < nt; ++t) {
                w[t] = (ExrWorker){ctx, part, chunks, n, nt, t};
                started[t] = t > 0 && pthread_create(&tid[t], NULL, encode_worker, &w[t]) == 0;
            }
            encode_worker(&w[0]);
            for (int t = 1; t < nt; ++t) {
                if (started[t])
                    pthread_join(tid[t], NULL);
                else
                    encode_worker(&w[t]); /* no thread: this one does its share */
            }
        }
        for (int i = 0; i < n; ++i) { /* in order: the format's line order */
            ExrChunk *c = &chunks[i];
            if (rv == EXR_ERR_SUCCESS) rv = c->rv;
            if (rv == EXR_ERR_SUCCESS)
                rv = exr_write_scanline_chunk(ctx, part, c->enc.chunk.start_y, c->enc.compressed_buffer,
                                              c->enc.compressed_bytes);
            if (c->ready) {
                exr_result_t drv = exr_encoding_destroy(ctx, &c->enc);
                if (rv == EXR_ERR_SUCCESS) rv = drv;
            }
        }
    }
    free(chunks);
    return rv;
}

static exr_result_t exr_write_stream(ExrIo *io, const char *name, const SnImage *img,
                                     const SnImageMeta *meta)
{
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = exr_error_cb;
    init.user_data = io;
    init.write_fn = exr_write_cb;

    exr_context_t ctx = NULL;
    int part = 0;
    exr_result_t rv = exr_start_write(&ctx, name, EXR_WRITE_FILE_DIRECTLY, &init);
    if (rv == EXR_ERR_SUCCESS) rv = exr_add_part(ctx, NULL, EXR_STORAGE_SCANLINE, &part);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_initialize_required_attr_simple(ctx, part, img->width, img->height,
                                                 EXR_COMPRESSION_ZIP);
    static const char *const names[3] = {"R", "G", "B"};
    for (int c = 0; c < 3 && rv == EXR_ERR_SUCCESS; ++c)
        rv = exr_add_channel(ctx, part, names[c], EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LOGARITHMIC,
                             1, 1);
    static const char *const var_names[3] = {"variance.R", "variance.G", "variance.B"};
    for (int c = 0; c < 3 && rv == EXR_ERR_SUCCESS && img->var; ++c)
        rv = exr_add_channel(ctx, part, var_names[c], EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LINEAR, 1, 1);
    static const char *const odd_names[3] = {"odd.R", "odd.G", "odd.B"};
    for (int c = 0; c < 3 && rv == EXR_ERR_SUCCESS && img->var && img->odd; ++c)
        rv = exr_add_channel(ctx, part, odd_names[c], EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LINEAR, 1, 1);
    if (rv == EXR_ERR_SUCCESS && img->spp)
        rv = exr_add_channel(ctx, part, "spp", EXR_PIXEL_UINT, EXR_PERCEPTUALLY_LINEAR, 1, 1);
    if (rv == EXR_ERR_SUCCESS && meta) rv = set_meta_attrs(ctx, part, meta);
    if (rv == EXR_ERR_SUCCESS) rv = exr_write_header(ctx);
    if (rv == EXR_ERR_SUCCESS) rv = encode_scanlines(ctx, part, img);
    if (ctx) {
        exr_result_t frv = exr_finish(&ctx);
        if (rv == EXR_ERR_SUCCESS) rv = frv;
    }
    return rv;
}

typedef struct {
    const char *path;
    const SnImage *img;
    const SnImageMeta *meta;
} ExrOut;

/* The EXR into tmp (sn_atomic_write's fill). */
static int fill_exr(void *user, const char *tmp, char *err, size_t errlen)
{
    const ExrOut *o = user;
    int fd = open_temp(tmp, o->path, err, errlen);
    if (fd < 0) return -1;
    ExrIo io = {.fd = fd};
    ExrIo *saved = tls_exr_io;
    tls_exr_io = &io;
    exr_result_t rv = exr_write_stream(&io, tmp, o->img, o->meta);
    tls_exr_io = saved;
    int e = close(fd) != 0 ? errno : 0;
    if (rv != EXR_ERR_SUCCESS || e) {
        set_err(err, errlen, "cannot write %s: %s", o->path, rv != EXR_ERR_SUCCESS ? exr_reason(&io, rv) : strerror(e));
        return -1;
    }
    return 0;
}

int sn_exr_write(const char *path, const SnImage *img, const SnImageMeta *meta, char *err,
                 size_t errlen)
{
    if (!path || !path[0]) {
        set_err(err, errlen, "cannot write EXR: no path given");
        return -1;
    }
    if (!image_is_valid(img)) {
        set_err(err, errlen, "cannot write %s: invalid image", path);
        return -1;
    }
    ExrOut o = {path, img, meta};
    return sn_atomic_write(path, "", fill_exr, &o, err, errlen);
}

/* ---- EXR read ---------------------------------------------------------------------------- */

/* Decodes one chunk whose top-left pixel is (x0, y0) in the image, with a pipeline of its own
 * (see encode_scanlines: reusing one across chunks corrupts them in OpenEXR 3.1). */
static exr_result_t decode_chunk(exr_const_context_t ctx, const exr_chunk_info_t *ci, int x0, int y0,
                                 SnImage *img)
{
    if (x0 < 0 || y0 < 0 || ci->width < 0 || ci->height < 0 || x0 > img->width - ci->width ||
        y0 > img->height - ci->height)
        return EXR_ERR_CORRUPT_CHUNK; /* a chunk outside the data window */
    exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
    exr_result_t rv = exr_decoding_initialize(ctx, 0, ci, &dec);
    if (rv != EXR_ERR_SUCCESS) return rv;
    for (int c = 0; c < dec.channel_count; ++c) {
        exr_coding_channel_info_t *ch = &dec.channels[c];
        int k = rgb_index(ch->channel_name);
        if ((is_var(k) && !img->var) || (k == SN_SPP_CHANNEL && !img->spp) || (is_odd(k) && !img->odd)) k = -1;
        if (k == SN_SPP_CHANNEL && ch->height != 0) {
            ch->decode_to_ptr = (uint8_t *)(img->spp + (size_t)y0 * (size_t)img->width + (size_t)x0);
            ch->user_pixel_stride = (int32_t)sizeof(uint32_t);
            ch->user_line_stride = img->width * (int32_t)sizeof(uint32_t);
            ch->user_data_type = EXR_PIXEL_UINT;
            ch->user_bytes_per_element = (int16_t)sizeof(uint32_t);
            continue;
        }
        if (k < 0 || ch->height == 0) { /* NULL: the library skips this channel */
            ch->decode_to_ptr = NULL;
            ch->user_pixel_stride = 0;
            ch->user_line_stride = 0;
            continue;
        }
        ch->decode_to_ptr = (uint8_t *)(plane_of(img, k) + ((size_t)y0 * (size_t)img->width + (size_t)x0) * 3 +
                                        comp_of(k));
        ch->user_pixel_stride = (int32_t)(3 * sizeof(float));
        ch->user_line_stride = img->width * (int32_t)(3 * sizeof(float));
        ch->user_data_type = EXR_PIXEL_FLOAT; /* half converts to float */
        ch->user_bytes_per_element = (int16_t)sizeof(float);
    }
    rv = exr_decoding_choose_default_routines(ctx, 0, &dec);
    if (rv == EXR_ERR_SUCCESS) rv = exr_decoding_run(ctx, 0, &dec);
    exr_result_t drv = exr_decoding_destroy(ctx, &dec);
    return rv == EXR_ERR_SUCCESS ? drv : rv;
}

static exr_result_t decode_pixels(exr_const_context_t ctx, exr_storage_t storage,
                                  const exr_attr_box2i_t *dw, SnImage *img)
{
    exr_chunk_info_t ci;
    exr_result_t rv;

    if (storage == EXR_STORAGE_SCANLINE) {
        int32_t lines_per_chunk = 0;
        rv = exr_get_scanlines_per_chunk(ctx, 0, &lines_per_chunk);
        if (rv == EXR_ERR_SUCCESS && lines_per_chunk <= 0) rv = EXR_ERR_INVALID_ATTR;
        for (int64_t y = dw->min.y; rv == EXR_ERR_SUCCESS && y <= dw->max.y; y += lines_per_chunk) {
            rv = exr_read_scanline_chunk_info(ctx, 0, (int)y, &ci);
            if (rv == EXR_ERR_SUCCESS)
                rv = decode_chunk(ctx, &ci, ci.start_x - dw->min.x, ci.start_y - dw->min.y, img);
        }
    } else {
        /* Tiled: level (0,0) is the full-resolution image for every level mode. */
        int32_t tile_w = 0, tile_h = 0, level_w = 0, level_h = 0;
        rv = exr_get_tile_sizes(ctx, 0, 0, 0, &tile_w, &tile_h);
        if (rv == EXR_ERR_SUCCESS) rv = exr_get_level_sizes(ctx, 0, 0, 0, &level_w, &level_h);
        if (rv == EXR_ERR_SUCCESS && (tile_w <= 0 || tile_h <= 0)) rv = EXR_ERR_INVALID_ATTR;
        const int ok = rv == EXR_ERR_SUCCESS;
        const int tiles_x = ok ? (int)((level_w + (int64_t)tile_w - 1) / tile_w) : 0;
        const int tiles_y = ok ? (int)((level_h + (int64_t)tile_h - 1) / tile_h) : 0;
        for (int ty = 0; rv == EXR_ERR_SUCCESS && ty < tiles_y; ++ty)
            for (int tx = 0; rv == EXR_ERR_SUCCESS && tx < tiles_x; ++tx) {
                rv = exr_read_tile_chunk_info(ctx, 0, tx, ty, 0, 0, &ci);
                if (rv == EXR_ERR_SUCCESS)
                    rv = decode_chunk(ctx, &ci, tx * tile_w, ty * tile_h, img);
            }
    }
    return rv;
}

/* A numeric attribute of any scalar type, so files from other writers still read. */
static int get_number_attr(exr_const_context_t ctx, const char *name, double *out)
{
    const exr_attribute_t *a = NULL;
    if (exr_get_attribute_by_name(ctx, 0, name, &a) != EXR_ERR_SUCCESS || !a) return 0;
    switch (a->type) {
    case EXR_ATTR_DOUBLE: *out = a->d; return 1;
    case EXR_ATTR_FLOAT: *out = a->f; return 1;
    case EXR_ATTR_INT: *out = a->i; return 1;
    default: return 0;
    }
}

static void get_string_attr(exr_const_context_t ctx, const char *name, char *dst, size_t cap)
{
    const exr_attribute_t *a = NULL;
    dst[0] = '\0';
    if (exr_get_attribute_by_name(ctx, 0, name, &a) != EXR_ERR_SUCCESS || !a) return;
    if (a->type != EXR_ATTR_STRING || !a->string || !a->string->str || a->string->length <= 0)
        return;
    size_t n = (size_t)a->string->length;
    if (n >= cap) n = cap - 1;
    memcpy(dst, a->string->str, n);
    dst[n] = '\0';
}

static uint64_t to_u64(double d)
{
    return (d >= 0.0 && d < 18446744073709551616.0) ? (uint64_t)d : 0; /* NaN fails both */
}

/* snell:sampleRanges: "BEGIN+COUNT ..." ascending and disjoint, counts > 0 summing to spp;
 * adjacent ranges are joined. Sets n_ranges to 0 when absent, -1 when malformed. */
static void read_ranges(exr_const_context_t ctx, SnImageMeta *m)
{
    const exr_attribute_t *a = NULL;
    m->n_ranges = 0;
    if (exr_get_attribute_by_name(ctx, 0, "snell:sampleRanges", &a) != EXR_ERR_SUCCESS || !a) return;
    m->n_ranges = -1;
    if (a->type != EXR_ATTR_STRING || !a->string || !a->string->str || a->string->length <= 0) return;
    char *text = malloc((size_t)a->string->length + 1);
    if (!text) return;
    memcpy(text, a->string->str, (size_t)a->string->length);
    text[a->string->length] = '\0';
    int n = 0, ok = 1;
    uint64_t total = 0;
    const char *p = text;
    while (ok && *p) {
        char *end;
        if (*p < '0' || *p > '9') { ok = 0; break; }
        errno = 0;
        unsigned long long b = strtoull(p, &end, 10);
        if (errno || *end != '+' || end[1] < '0' || end[1] > '9') { ok = 0; break; }
        unsigned long long c = strtoull(end + 1, &end, 10);
        if (errno || c == 0 || b > UINT64_MAX - c || c > UINT64_MAX - total || (*end && *end != ' ')) {
            ok = 0;
            break;
        }
        if (n > 0 && b < m->ranges[n - 1].end) { ok = 0; break; } /* unsorted or overlapping */
        if (n > 0 && b == m->ranges[n - 1].end)
            m->ranges[n - 1].end = b + c;
        else if (n < SN_MAX_SAMPLE_RANGES)
            m->ranges[n++] = (SnSampleRange){b, b + c};
        else { ok = 0; break; }
        total += c;
        p = *end ? end + 1 : end;
    }
    free(text);
    if (ok && n > 0 && total == m->spp) m->n_ranges = n;
}

static void read_meta(exr_const_context_t ctx, SnImageMeta *m)
{
    double d;
    if (get_number_attr(ctx, "snell:spp", &d)) {
        m->has_snell = 1;
        m->spp = to_u64(d);
    }
    if (get_number_attr(ctx, "snell:sampleOffset", &d)) m->sample_offset = to_u64(d);
    if (get_number_attr(ctx, "snell:seed", &d))
        m->seed = (d >= 0.0 && d <= (double)UINT32_MAX) ? (uint32_t)d : 0;
    if (get_number_attr(ctx, "snell:seconds", &d)) m->seconds = d;
    get_string_attr(ctx, "snell:version", m->version, sizeof m->version);
    get_string_attr(ctx, "snell:scene", m->scene, sizeof m->scene);
    get_string_attr(ctx, "snell:precision", m->precision, sizeof m->precision);
    get_string_attr(ctx, "snell:integrator", m->integrator, sizeof m->integrator);
    get_string_attr(ctx, "snell:sampler", m->sampler, sizeof m->sampler);
    double e2;
    if (get_number_attr(ctx, "snell:estRMSE", &d) && get_number_attr(ctx, "snell:estRelMSE", &e2)) {
        m->has_est = 1;
        m->est_rmse = d;
        m->est_relmse = e2;
    }
    if (get_number_attr(ctx, "snell:maxDepth", &d)) m->max_depth = (d >= 1.0 && d <= (double)UINT32_MAX) ? (uint32_t)d : 0;
    read_ranges(ctx, m);
}

/* Checks the R, G, B channels exist unsubsampled; on failure writes why. */
static int check_channels(const exr_attr_chlist_t *chl, char *why, size_t whylen)
{
    int found[3] = {0, 0, 0};
    for (int i = 0; i < chl->num_channels; ++i) {
        const exr_attr_chlist_entry_t *e = &chl->entries[i];
        int k = (e->name.length == 1) ? rgb_index(e->name.str) : -1;
        if (k < 0 || k >= 3) continue;
        if (e->x_sampling != 1 || e->y_sampling != 1) {
            snprintf(why, whylen, "channel %s is subsampled (%d x %d), which is not supported",
                     e->name.str, (int)e->x_sampling, (int)e->y_sampling);
            return -1;
        }
        found[k] = 1;
    }
    if (found[0] && found[1] && found[2]) return 0;

    /* name what is missing and what the file has, so a layered or Y-only file is obvious */
    size_t n = (size_t)snprintf(why, whylen, "missing channel%s",
                                (found[0] + found[1] + found[2] < 2) ? "s" : "");
    static const char *const rgb[3] = {"R", "G", "B"};
    for (int k = 0; k < 3; ++k)
        if (!found[k] && n < whylen) n += (size_t)snprintf(why + n, whylen - n, " %s", rgb[k]);
    if (n < whylen) n += (size_t)snprintf(why + n, whylen - n, " (file has:");
    for (int i = 0; i < chl->num_channels && n < whylen; ++i)
        n += (size_t)snprintf(why + n, whylen - n, "%s %.*s", i ? "," : "",
                              (int)chl->entries[i].name.length, chl->entries[i].name.str);
    if (chl->num_channels == 0 && n < whylen) n += (size_t)snprintf(why + n, whylen - n, " none");
    if (n < whylen) snprintf(why + n, whylen - n, ")");
    return -1;
}

/* Reads part 0 of an open file into img/meta; on failure writes why. */
static int exr_read_context(exr_context_t ctx, const ExrIo *io, SnImage *img, SnImageMeta *meta,
                            char *why, size_t whylen)
{
    exr_storage_t storage;
    exr_attr_box2i_t dw;
    const exr_attr_chlist_t *chl = NULL;
    exr_result_t rv = exr_get_storage(ctx, 0, &storage);
    if (rv == EXR_ERR_SUCCESS && storage != EXR_STORAGE_SCANLINE && storage != EXR_STORAGE_TILED) {
        snprintf(why, whylen, "deep images are not supported");
        return -1;
    }
    if (rv == EXR_ERR_SUCCESS) rv = exr_get_data_window(ctx, 0, &dw);
    if (rv == EXR_ERR_SUCCESS) rv = exr_get_channels(ctx, 0, &chl);
    if (rv != EXR_ERR_SUCCESS || !chl) {
        snprintf(why, whylen, "%s", exr_reason(io, rv));
        return -1;
    }
    if (check_channels(chl, why, whylen) != 0) return -1;

    const int64_t w = (int64_t)dw.max.x - dw.min.x + 1, h = (int64_t)dw.max.y - dw.min.y + 1;
    if (w <= 0 || h <= 0 || w > INT32_MAX / (int64_t)(3 * sizeof(float)) || h > INT_MAX) {
        snprintf(why, whylen, "unsupported data window (%lld x %lld)", (long long)w, (long long)h);
        return -1;
    }
    if (sn_image_alloc(img, (int)w, (int)h) != 0) {
        snprintf(why, whylen, "out of memory for %lld x %lld pixels", (long long)w, (long long)h);
        return -1;
    }
    int var_found = 0, odd_found = 0, spp_found = 0; /* a layer: all three channels, unsubsampled */
    for (int i = 0; i < chl->num_channels; ++i) {
        const exr_attr_chlist_entry_t *e = &chl->entries[i];
        int k = rgb_index(e->name.str);
        var_found += is_var(k) && e->x_sampling == 1 && e->y_sampling == 1;
        odd_found += is_odd(k) && e->x_sampling == 1 && e->y_sampling == 1;
        spp_found |= k == SN_SPP_CHANNEL;
        if (k == SN_SPP_CHANNEL && (e->pixel_type != EXR_PIXEL_UINT || e->x_sampling != 1 || e->y_sampling != 1)) {
            snprintf(why, whylen, "channel spp (samples per pixel) is not an unsubsampled 32-bit uint channel");
            sn_image_free(img);
            return -1;
        }
    }
    if (spp_found && sn_image_alloc_spp(img) != 0) {
        snprintf(why, whylen, "out of memory for %lld x %lld pixels", (long long)w, (long long)h);
        sn_image_free(img);
        return -1;
    }
    if (var_found == 3 && sn_image_alloc_var(img) != 0) {
        snprintf(why, whylen, "out of memory for %lld x %lld pixels", (long long)w, (long long)h);
        sn_image_free(img);
        return -1;
    }
    if (var_found == 3 && odd_found == 3 && sn_image_alloc_odd(img) != 0) { /* odd without variance: unused */
        snprintf(why, whylen, "out of memory for %lld x %lld pixels", (long long)w, (long long)h);
        sn_image_free(img);
        return -1;
    }
    rv = decode_pixels(ctx, storage, &dw, img);
    if (rv != EXR_ERR_SUCCESS) {
        snprintf(why, whylen, "%s", exr_reason(io, rv));
        sn_image_free(img);
        return -1;
    }
    if (meta) read_meta(ctx, meta);
    return 0;
}

int sn_exr_read(const char *path, SnImage *img, SnImageMeta *meta, char *err, size_t errlen)
{
    if (img) {
        img->width = img->height = 0;
        img->rgb = img->var = img->odd = NULL;
        img->spp = NULL;
    }
    if (meta) memset(meta, 0, sizeof *meta);
    if (!path || !path[0] || !img) {
        set_err(err, errlen, "cannot read EXR: %s", img ? "no path given" : "no image given");
        return -1;
    }

    int fd = open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK); /* a FIFO must not block the open */
    if (fd < 0) {
        set_err(err, errlen, "cannot read %s: %s", path, strerror(errno));
        return -1;
    }
    struct stat st;
    if (fstat(fd, &st) != 0) {
        set_err(err, errlen, "cannot read %s: %s", path, strerror(errno));
        close(fd);
        return -1;
    }
    if (!S_ISREG(st.st_mode)) {
        if (S_ISDIR(st.st_mode))
            set_err(err, errlen, "cannot read %s: %s", path, strerror(EISDIR));
        else
            set_err(err, errlen, "cannot read %s: is %s, not a regular file", path, sn_file_kind(st.st_mode));
        close(fd);
        return -1;
    }
    /* Check the magic number ourselves: "not an OpenEXR file" beats a header-parse error. */
    static const unsigned char magic[4] = {0x76, 0x2f, 0x31, 0x01};
    unsigned char head[4];
    ssize_t got;
    do got = pread(fd, head, sizeof head, 0);
    while (got < 0 && errno == EINTR);
    if (got < 0) {
        set_err(err, errlen, "cannot read %s: %s", path, strerror(errno));
        close(fd);
        return -1;
    }
    if (got != (ssize_t)sizeof head || memcmp(head, magic, sizeof magic) != 0) {
        set_err(err, errlen, "cannot read %s: not an OpenEXR file", path);
        close(fd);
        return -1;
    }

    ExrIo io = {.fd = fd};
    ExrIo *saved = tls_exr_io;
    tls_exr_io = &io;

    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = exr_error_cb;
    init.user_data = &io;
    init.read_fn = exr_read_cb;
    init.size_fn = exr_size_cb;

    char why[256] = "";
    exr_context_t ctx = NULL;
    int rc = -1;
    exr_result_t rv = exr_start_read(&ctx, path, &init);
    if (rv != EXR_ERR_SUCCESS)
        snprintf(why, sizeof why, "%s", exr_reason(&io, rv));
    else
        rc = exr_read_context(ctx, &io, img, meta, why, sizeof why);
    if (ctx) exr_finish(&ctx);
    tls_exr_io = saved;
    close(fd);

    if (rc != 0) {
        set_err(err, errlen, "cannot read %s: %s", path, why);
        if (meta) memset(meta, 0, sizeof *meta);
        return -1;
    }
    return 0;
}

/* ---- PNG --------------------------------------------------------------------------------- */

typedef struct {
    int fd;
    int io_errno;
    char msg[160];
} PngSink;

static void png_sink_error(png_structp png, png_const_charp msg)
{
    PngSink *s = png_get_error_ptr(png);
    if (s && s->msg[0] == '\0') snprintf(s->msg, sizeof s->msg, "%s", msg ? msg : "libpng error");
    png_longjmp(png, 1);
}

static void png_sink_warning(png_structp png, png_const_charp msg)
{
    (void)png; /* libpng warnings are not failures; keep them off stderr */
    (void)msg;
}

static void png_sink_write(png_structp png, png_bytep data, size_t len)
{
    PngSink *s = png_get_io_ptr(png);
    while (len > 0) {
        ssize_t n = write(s->fd, data, len);
        if (n < 0) {
            if (errno == EINTR) continue;
            s->io_errno = errno;
            png_error(png, "write failed");
        }
        data += n;
        len -= (size_t)n;
    }
}

static void png_sink_flush(png_structp png)
{
    (void)png; /* unbuffered: nothing to flush; sn_atomic_write fsyncs */
}

/* Kept separate from its caller so nothing else is live across the setjmp. */
static int png_encode(PngSink *sink, int width, int height, const uint8_t *rgb)
{
    png_structp png =
        png_create_write_struct(PNG_LIBPNG_VER_STRING, sink, png_sink_error, png_sink_warning);
    if (!png) return -1;
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, NULL);
        return -1;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return -1;
    }
    png_set_write_fn(png, sink, png_sink_write, png_sink_flush);
    png_set_IHDR(png, info, (png_uint_32)width, (png_uint_32)height, 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_sRGB(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(png, info);
    const size_t row_bytes = (size_t)width * 3;
    for (int y = 0; y < height; ++y) png_write_row(png, rgb + (size_t)y * row_bytes);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    return 0;
}

typedef struct {
    const char *path;
    int width, height;
    const uint8_t *rgb;
} PngOut;

/* The PNG into tmp (sn_atomic_write's fill). */
static int fill_png(void *user, const char *tmp, char *err, size_t errlen)
{
    const PngOut *o = user;
    PngSink sink = {.fd = open_temp(tmp, o->path, err, errlen)};
    if (sink.fd < 0) return -1;
    int bad = png_encode(&sink, o->width, o->height, o->rgb) != 0;
    int e = close(sink.fd) != 0 ? errno : 0;
    if (bad || e) {
        const char *why = !bad ? strerror(e) : sink.io_errno ? strerror(sink.io_errno) : sink.msg[0] ? sink.msg
                                                                                                      : "out of memory";
        set_err(err, errlen, "cannot write %s: %s", o->path, why);
        return -1;
    }
    return 0;
}

int sn_png_write_rgb8(const char *path, int width, int height, const uint8_t *rgb, char *err,
                      size_t errlen)
{
    if (!path || !path[0]) {
        set_err(err, errlen, "cannot write PNG: no path given");
        return -1;
    }
    if (!rgb || width <= 0 || height <= 0 || width > INT_MAX / 3) {
        set_err(err, errlen, "cannot write %s: invalid image", path);
        return -1;
    }
    PngOut o = {path, width, height, rgb};
    return sn_atomic_write(path, "", fill_png, &o, err, errlen);
}

/* The exact IEC 61966-2-1 piecewise OETF; NaN and anything <= 0 give 0, >= 1 gives 255. */
static uint8_t srgb_encode8(double v)
{
    if (!(v > 0.0)) return 0;
    if (v >= 1.0) return 255;
    double s = v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
    return (uint8_t)(s * 255.0 + 0.5);
}

int sn_png_write(const char *path, const SnImage *img, double exposure_ev, char *err,
                 size_t errlen)
{
    if (!path || !path[0]) {
        set_err(err, errlen, "cannot write PNG: no path given");
        return -1;
    }
    if (!image_is_valid(img)) {
        set_err(err, errlen, "cannot write %s: invalid image", path);
        return -1;
    }
    const size_t n = (size_t)img->width * (size_t)img->height * 3;
    uint8_t *rgb = malloc(n);
    if (!rgb) {
        set_err(err, errlen, "cannot write %s: out of memory", path);
        return -1;
    }
    const double scale = exp2(exposure_ev);
    for (size_t i = 0; i < n; ++i) rgb[i] = srgb_encode8((double)img->rgb[i] * scale);
    int rc = sn_png_write_rgb8(path, img->width, img->height, rgb, err, errlen);
    free(rgb);
    return rc;
}
