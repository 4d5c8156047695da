/* display.c — the live view over tev's IPC protocol (see display.h). The render thread and the
 * sender share the frame buffer under one mutex: FREE (the render thread may fill it), READY (filled,
 * for the sender), SENDING (the sender reads it). The sender owns the socket and the record of what
 * the viewer holds (the names of its images of ours, a hash of each tile's channel). */
#define _GNU_SOURCE /* syscall(SYS_gettid): the sender's own priority */
#include "display.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netdb.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include "estimate.h"
#include "metrics.h"
#include "progress.h"
#include "util.h"

enum { MSG_CLOSE_IMAGE = 2, MSG_UPDATE_IMAGE = 3, MSG_CREATE_IMAGE = 4 };
enum { FREE, READY, SENDING };
enum { CH_R, CH_G, CH_B, CH_ERR, CH_SPP, CH_MAX };
static const char *const k_channels[CH_MAX] = {"R", "G", "B", "relative error", "spp"};

#define NAME_MAX_LEN 320
#define POLL_MS 50

struct SnDisplay {
    char addr[300], label[256];
    struct addrinfo *ai;
    int width, height, nch, verbosity, tiles_x, tiles_y;
    SnDisplayRead read;
    void *read_user;
    pthread_t thread;
    pthread_mutex_t mu;
    pthread_cond_t cv;
    /* shared, under mu */
    int state, quit, connected;
    int final_pending; /* the last frame: 1 waiting for the sender, 2 sent, 3 not sent */
    int stalled;        /* the last frame gave up on a viewer that took no bytes */
    int ever_connected; /* else the notice that none is there says it all */
    SnImage frame;
    double frame_spp;
    const SnImage *final_img;
    double final_spp;
    double cost;      /* the last frame's read-back and the sender's CPU time for it */
    double extra_cost; /* sn_display_add_cost's, for the next frame */
    long frames;       /* handed to the sender so far */
    double render_cost, sender_cpu; /* in all: the render thread's time for frames, the sender's CPU */
    double last_read; /* when the render thread last filled the frame */
    char notice[400];
    /* the sender's own */
    int fd;
    double last_try, last_progress;
    int announced_down; /* a notice said the viewer is not there */
    char cur[NAME_MAX_LEN], shown[NAME_MAX_LEN]; /* the image being filled, the last complete one */
    uint64_t *hash;                               /* per tile and channel: what cur holds */
    unsigned char *known;                         /* hash is valid (else the viewer holds zeros) */
    unsigned char *msg;
    float *tile;
};

/* ---- the address --------------------------------------------------------------------------- */

/* Splits addr into host and port: 0, or -1 with err. */
static int split_address(const char *addr, char *host, size_t hostlen, char *port, size_t portlen, char *err,
                         size_t errlen)
{
    const char *colon = strrchr(addr, ':');
    const char *h = addr;
    size_t hl = colon ? (size_t)(colon - addr) : 0;
    if (colon && addr[0] == '[') { /* [v6]:port */
        const char *close = strchr(addr, ']');
        if (!close || close + 1 != colon) colon = NULL;
        h = addr + 1;
        hl = close ? (size_t)(close - h) : 0;
    }
    if (!colon || hl == 0 || hl >= hostlen) {
        snprintf(err, errlen, "expected HOST:PORT (such as localhost:14158), got '%s'", addr);
        return -1;
    }
    const char *p = colon + 1;
    char *end = NULL;
    errno = 0;
    long v = *p >= '0' && *p <= '9' ? strtol(p, &end, 10) : -1;
    if (errno || !end || *end || v < 1 || v > 65535 || strlen(p) >= portlen) {
        snprintf(err, errlen, "expected a port 1..65535 after the colon, got '%s'", p);
        return -1;
    }
    memcpy(host, h, hl);
    host[hl] = '\0';
    snprintf(port, portlen, "%ld", v);
    return 0;
}

int sn_display_check_address(const char *addr, char *err, size_t errlen)
{
    char host[256], port[16];
    return split_address(addr, host, sizeof host, port, sizeof port, err, errlen);
}

/* ---- the socket ---------------------------------------------------------------------------- */

static void set_notice(SnDisplay *d, const char *text)
{
    pthread_mutex_lock(&d->mu);
    snprintf(d->notice, sizeof d->notice, "%s", text);
    pthread_mutex_unlock(&d->mu);
}

/* Teardown or the last frame waits: a connection attempt or a stalled send gives up. */
static int hurried(SnDisplay *d)
{
    pthread_mutex_lock(&d->mu);
    int q = d->quit || d->final_pending == 1;
    pthread_mutex_unlock(&d->mu);
    return q;
}

static void disconnect(SnDisplay *d, const char *why)
{
    if (d->fd < 0) return;
    close(d->fd);
    d->fd = -1;
    d->cur[0] = d->shown[0] = '\0';
    pthread_mutex_lock(&d->mu);
    d->connected = 0;
    pthread_cond_broadcast(&d->cv); /* teardown may wait on it */
    pthread_mutex_unlock(&d->mu);
    if (why) {
        char text[400];
        snprintf(text, sizeof text, "display server %s: %s; the render goes on (reconnecting every %.0f s)", d->addr,
                 why, SN_DISPLAY_RETRY);
        set_notice(d, text);
        d->announced_down = 1;
    }
}

/* One connection attempt to each address in turn, non-blocking, each given up after 1 s (or at
 * teardown): 0 connected, -1 not (a notice on the first failure). */
static int try_connect(SnDisplay *d)
{
    d->last_try = sn_now();
    int last_err = 0;
    for (struct addrinfo *p = d->ai; p && d->fd < 0; p = p->ai_next) {
        int fd = socket(p->ai_family, p->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, p->ai_protocol);
        if (fd < 0) {
            last_err = errno;
            continue;
        }
        int rc = connect(fd, p->ai_addr, p->ai_addrlen);
        if (rc < 0 && errno == EINPROGRESS) {
            double t0 = sn_now();
            rc = -1;
            errno = ETIMEDOUT;
            while (sn_now() - t0 < 1.0 && !hurried(d)) {
                struct pollfd pf = {fd, POLLOUT, 0};
                int n = poll(&pf, 1, POLL_MS);
                if (n > 0) {
                    int e = 0;
                    socklen_t el = sizeof e;
                    getsockopt(fd, SOL_SOCKET, SO_ERROR, &e, &el);
                    rc = e ? -1 : 0;
                    errno = e;
                    break;
                }
            }
        }
        if (rc == 0)
            d->fd = fd;
        else {
            last_err = errno;
            close(fd);
        }
    }
    if (d->fd >= 0) {
        d->cur[0] = d->shown[0] = '\0';
        d->last_progress = sn_now();
        pthread_mutex_lock(&d->mu);
        d->connected = d->ever_connected = 1;
        pthread_mutex_unlock(&d->mu);
        if (d->announced_down) {
            char text[400];
            snprintf(text, sizeof text, "display server %s: connected", d->addr);
            set_notice(d, text);
            d->announced_down = 0;
        }
        sn_announce("display connected");
        return 0;
    }
    if (!d->announced_down) {
        char text[400];
        snprintf(text, sizeof text, "display server %s: %s; the render goes on (retrying every %.0f s)", d->addr,
                 strerror(last_err ? last_err : ECONNREFUSED), SN_DISPLAY_RETRY);
        set_notice(d, text);
        d->announced_down = 1;
    }
    return -1;
}

/* Whether a frame being sent should give way: the last frame is waiting (only between messages). */
enum { SENT, LOST, YIELD };

/* Writes one whole message (its length patched in): SENT, or LOST (disconnected: the viewer went
 * away, or at teardown took no byte for SN_DISPLAY_FINAL_STALL s). */
static int send_message(SnDisplay *d, unsigned char *m, size_t len)
{
    uint32_t n = (uint32_t)len;
    m[0] = (unsigned char)n;
    m[1] = (unsigned char)(n >> 8);
    m[2] = (unsigned char)(n >> 16);
    m[3] = (unsigned char)(n >> 24);
    size_t off = 0;
    while (off < len) {
        if (d->fd < 0) return LOST;
        ssize_t k = send(d->fd, m + off, len - off, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (k > 0) {
            off += (size_t)k;
            d->last_progress = sn_now();
            continue;
        }
        if (k < 0 && errno == EINTR) continue;
        if (k < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            /* teardown gives up at once; the last frame after SN_DISPLAY_FINAL_STALL s without a byte */
            pthread_mutex_lock(&d->mu);
            int give_up = d->quit || (d->final_pending == 1 && sn_now() - d->last_progress >= SN_DISPLAY_FINAL_STALL);
            d->stalled |= give_up && !d->quit;
            pthread_mutex_unlock(&d->mu);
            if (give_up) {
                disconnect(d, NULL);
                return LOST;
            }
            struct pollfd pf = {d->fd, POLLOUT, 0};
            poll(&pf, 1, POLL_MS);
            continue;
        }
        char why[200];
        snprintf(why, sizeof why, "the connection was lost (%s)", k == 0 ? "closed" : strerror(errno));
        disconnect(d, why);
        return LOST;
    }
    return SENT;
}

static unsigned char *put_string(unsigned char *p, const char *s)
{
    size_t n = strlen(s) + 1;
    memcpy(p, s, n);
    return p + n;
}

static unsigned char *put_i32(unsigned char *p, int32_t v)
{
    uint32_t u = (uint32_t)v;
    for (int i = 0; i < 4; ++i) p[i] = (unsigned char)(u >> (8 * i));
    return p + 4;
}

static int send_create(SnDisplay *d, const char *name, int grab)
{
    unsigned char *p = d->msg + 4;
    *p++ = MSG_CREATE_IMAGE;
    *p++ = (unsigned char)grab;
    p = put_string(p, name);
    p = put_i32(p, d->width);
    p = put_i32(p, d->height);
    p = put_i32(p, d->nch);
    for (int c = 0; c < d->nch; ++c) p = put_string(p, k_channels[c]);
    return send_message(d, d->msg, (size_t)(p - d->msg));
}

static int send_close(SnDisplay *d, const char *name)
{
    unsigned char *p = d->msg + 4;
    *p++ = MSG_CLOSE_IMAGE;
    p = put_string(p, name);
    return send_message(d, d->msg, (size_t)(p - d->msg));
}

/* ---- frames -------------------------------------------------------------------------------- */

static uint64_t hash_floats(const float *v, size_t n)
{
    uint64_t h = 0x9e3779b97f4a7c15ull ^ n;
    for (size_t i = 0; i < n; ++i) {
        uint32_t u;
        memcpy(&u, &v[i], 4);
        h ^= u;
        h *= 0xff51afd7ed558ccdull;
        h ^= h >> 29;
    }
    return h;
}

/* Pixel (x, y)'s relative error: the square root of its relMSE term (estimate.h), over its channels. */
static float relative_error(const SnImage *img, int x, int y)
{
    if (!img->var) return 0.0f;
    const double eps2 = SN_METRICS_REL_EPSILON * SN_METRICS_REL_EPSILON;
    size_t i = ((size_t)y * (size_t)img->width + (size_t)x) * 3;
    double rel = 0;
    for (int k = 0; k < 3; ++k) {
        double v = img->var[i + (size_t)k], b = sn_estimate_limit(img, x, y, k);
        rel += v / (b * b + eps2);
    }
    return (float)sqrt(rel / 3.0);
}

/* The tile at (x0, y0), w x h, of img: each channel's values into d->tile (SN_DISPLAY_TILE^2 floats a
 * channel); nonzero[c]: channel c has a value whose bits are not all zero. */
static void fill_tile(SnDisplay *d, const SnImage *img, int x0, int y0, int w, int h, int nonzero[CH_MAX])
{
    const size_t plane = SN_DISPLAY_TILE * SN_DISPLAY_TILE;
    uint32_t any[CH_MAX] = {0};
    for (int y = 0; y < h; ++y) {
        size_t row = (size_t)(y0 + y) * (size_t)img->width + (size_t)x0;
        for (int x = 0; x < w; ++x) {
            size_t o = (size_t)y * (size_t)w + (size_t)x;
            float v[CH_MAX];
            memcpy(v, &img->rgb[(row + (size_t)x) * 3], 3 * sizeof(float));
            v[CH_ERR] = relative_error(img, x0 + x, y0 + y);
            v[CH_SPP] = img->spp ? (float)img->spp[row + (size_t)x] : 0.0f;
            for (int c = 0; c < d->nch; ++c) {
                uint32_t u;
                memcpy(&u, &v[c], 4);
                any[c] |= u;
                d->tile[(size_t)c * plane + o] = v[c];
            }
        }
    }
    for (int c = 0; c < CH_MAX; ++c) nonzero[c] = any[c] != 0;
}

/* Sends img as the frame named after spp: SENT, LOST or YIELD (give way to the last frame). */
static int send_frame(SnDisplay *d, const SnImage *img, double spp, int final)
{
    char name[NAME_MAX_LEN];
    pthread_mutex_lock(&d->mu);
    if (d->nch > CH_SPP)
        snprintf(name, sizeof name, "%s %.1f spp mean", d->label, spp);
    else
        snprintf(name, sizeof name, "%s %.0f spp", d->label, spp);
    pthread_mutex_unlock(&d->mu);
    int fresh = strcmp(name, d->cur) != 0, ntiles = d->tiles_x * d->tiles_y;
    if (fresh) {
        if (d->cur[0] && strcmp(d->cur, d->shown) != 0 && send_close(d, d->cur) != SENT) return LOST;
        d->cur[0] = '\0';
        if (send_create(d, name, d->shown[0] == '\0') != SENT) return LOST;
        snprintf(d->cur, sizeof d->cur, "%s", name);
        memset(d->known, 0, (size_t)ntiles * (size_t)d->nch);
    }
    /* an image not yet shown takes the view once it is whole (also one begun by an earlier frame
     * that gave way to the final one, of the same name) */
    int grab = d->shown[0] && strcmp(d->shown, name) != 0;
    for (int t = 0; t < ntiles; ++t) {
        if (!final) {
            pthread_mutex_lock(&d->mu);
            int give_way = d->final_pending == 1 || d->quit;
            pthread_mutex_unlock(&d->mu);
            if (give_way) return YIELD;
        }
        int x0 = (t % d->tiles_x) * SN_DISPLAY_TILE, y0 = (t / d->tiles_x) * SN_DISPLAY_TILE;
        int w = d->width - x0 < SN_DISPLAY_TILE ? d->width - x0 : SN_DISPLAY_TILE;
        int h = d->height - y0 < SN_DISPLAY_TILE ? d->height - y0 : SN_DISPLAY_TILE;
        int nonzero[CH_MAX];
        fill_tile(d, img, x0, y0, w, h, nonzero);
        for (int c = 0; c < d->nch; ++c) {
            const float *values = d->tile + (size_t)c * SN_DISPLAY_TILE * SN_DISPLAY_TILE;
            size_t k = (size_t)t * (size_t)d->nch + (size_t)c, n = (size_t)w * (size_t)h;
            uint64_t hv = hash_floats(values, n);
            int last = grab && t == ntiles - 1 && c == d->nch - 1;
            int same = d->known[k] ? d->hash[k] == hv : !nonzero[c]; /* a fresh image holds zeros */
            d->hash[k] = hv;
            d->known[k] = 1;
            if (same && !last) continue;
            unsigned char *p = d->msg + 4;
            *p++ = MSG_UPDATE_IMAGE;
            *p++ = (unsigned char)last;
            p = put_string(p, name);
            p = put_string(p, k_channels[c]);
            p = put_i32(p, x0);
            p = put_i32(p, y0);
            p = put_i32(p, w);
            p = put_i32(p, h);
            memcpy(p, values, n * sizeof(float)); /* little-endian floats, as the host's (x86, ARM) */
            p += n * sizeof(float);
            if (send_message(d, d->msg, (size_t)(p - d->msg)) != SENT) return LOST;
        }
    }
    if (d->shown[0] && strcmp(d->shown, d->cur) != 0 && send_close(d, d->shown) != SENT) return LOST;
    snprintf(d->shown, sizeof d->shown, "%s", d->cur);
    return SENT;
}

static double thread_cpu(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void *sender(void *arg)
{
    SnDisplay *d = arg;
    /* below the render's threads: the view takes what CPU they leave (Linux: a thread's own nice) */
    int niced = setpriority(PRIO_PROCESS, (id_t)syscall(SYS_gettid), 19) == 0;
    pthread_mutex_lock(&d->mu);
    for (;;) {
        if (d->final_pending == 1 && d->fd >= 0) { /* the last frame, from the caller's image */
            const SnImage *img = d->final_img;
            double spp = d->final_spp;
            if (d->state == READY) d->state = FREE; /* an intermediate one never sent: dropped */
            pthread_mutex_unlock(&d->mu);
            double c0 = thread_cpu();
            int rc = send_frame(d, img, spp, 1);
            d->sender_cpu += thread_cpu() - c0;
            pthread_mutex_lock(&d->mu);
            d->final_pending = rc == SENT ? 2 : 3;
            pthread_cond_broadcast(&d->cv);
            continue;
        }
        if (d->quit) break;
        if (d->fd < 0) {
            double wait = d->last_try + SN_DISPLAY_RETRY - sn_now();
            if (wait <= 0) {
                pthread_mutex_unlock(&d->mu);
                try_connect(d);
                pthread_mutex_lock(&d->mu);
                continue;
            }
            struct timespec ts;
            clock_gettime(CLOCK_REALTIME, &ts);
            double until = (double)ts.tv_sec + 1e-9 * ts.tv_nsec + (wait < 0.1 ? wait : 0.1);
            ts.tv_sec = (time_t)until;
            ts.tv_nsec = (long)((until - (double)ts.tv_sec) * 1e9);
            pthread_cond_timedwait(&d->cv, &d->mu, &ts);
            continue;
        }
        if (d->state == READY) {
            d->state = SENDING;
            double spp = d->frame_spp;
            pthread_mutex_unlock(&d->mu);
            double c0 = thread_cpu();
            send_frame(d, &d->frame, spp, 0);
            double used = thread_cpu() - c0;
            pthread_mutex_lock(&d->mu);
            /* at nice 19 the scheduler keeps the sender to ~1.5% of a core the render's threads want
             * (CFS weights 15 : 1024): its CPU is not the render's; else it counts in full */
            if (!niced) d->cost += used;
            d->sender_cpu += used;
            d->state = FREE;
            continue;
        }
        /* a viewer that closed between frames is noticed here, not by a frame read back for it (the
         * sender alone changes d->fd; tev sends nothing, so a byte to peek is an end of file) */
        char byte;
        if (recv(d->fd, &byte, 1, MSG_PEEK | MSG_DONTWAIT) == 0) {
            pthread_mutex_unlock(&d->mu);
            disconnect(d, "the connection was lost (closed)");
            pthread_mutex_lock(&d->mu);
            continue;
        }
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        ts.tv_nsec += POLL_MS * 1000000L;
        if (ts.tv_nsec >= 1000000000L) {
            ts.tv_sec += 1;
            ts.tv_nsec -= 1000000000L;
        }
        pthread_cond_timedwait(&d->cv, &d->mu, &ts);
    }
    pthread_mutex_unlock(&d->mu);
    return NULL;
}

/* ---- the render thread's side -------------------------------------------------------------- */

int sn_display_open(SnDisplay **out, const char *addr, const char *label, int width, int height, int adaptive,
                    int verbosity, char *err, size_t errlen)
{
    *out = NULL;
    char host[256], port[16];
    if (split_address(addr, host, sizeof host, port, sizeof port, err, errlen)) return -1;
    struct addrinfo hints, *ai = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    int g = getaddrinfo(host, port, &hints, &ai);
    if (g) {
        snprintf(err, errlen, "--display-server %s: cannot resolve '%s': %s", addr, host, gai_strerror(g));
        return -1;
    }
    SnDisplay *d = calloc(1, sizeof *d);
    int tx = (width + SN_DISPLAY_TILE - 1) / SN_DISPLAY_TILE, ty = (height + SN_DISPLAY_TILE - 1) / SN_DISPLAY_TILE;
    int nch = adaptive ? CH_MAX : CH_SPP;
    if (d) {
        d->ai = ai;
        d->fd = -1;
        d->last_try = -1e9;
        d->hash = malloc((size_t)tx * (size_t)ty * (size_t)nch * sizeof *d->hash);
        d->known = calloc((size_t)tx * (size_t)ty * (size_t)nch, 1);
        d->msg = malloc(SN_DISPLAY_TILE * SN_DISPLAY_TILE * sizeof(float) + 2 * NAME_MAX_LEN + 64);
        d->tile = malloc((size_t)nch * SN_DISPLAY_TILE * SN_DISPLAY_TILE * sizeof(float));
    }
    if (!d || !d->hash || !d->known || !d->msg || !d->tile || sn_image_alloc(&d->frame, width, height) ||
        sn_image_alloc_var(&d->frame) || (adaptive && sn_image_alloc_spp(&d->frame))) {
        snprintf(err, errlen, "out of memory: the display's %dx%d frame needs %.1f MiB", width, height,
                 (double)width * height * (24 + (adaptive ? 4 : 0)) / 1048576.0);
        goto fail;
    }
    snprintf(d->addr, sizeof d->addr, "%s", addr);
    snprintf(d->label, sizeof d->label, "%s", label);
    d->width = width;
    d->height = height;
    d->tiles_x = tx;
    d->tiles_y = ty;
    d->nch = nch;
    d->verbosity = verbosity;
    d->last_read = -1;
    pthread_mutex_init(&d->mu, NULL);
    pthread_cond_init(&d->cv, NULL);
    /* the signals stay the render thread's: the sender starts with all of them blocked */
    sigset_t all, old;
    sigfillset(&all);
    pthread_sigmask(SIG_SETMASK, &all, &old);
    int rc = pthread_create(&d->thread, NULL, sender, d);
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    if (rc) {
        snprintf(err, errlen, "cannot start the display's thread: %s", strerror(rc));
        pthread_mutex_destroy(&d->mu);
        pthread_cond_destroy(&d->cv);
        goto fail;
    }
    *out = d;
    return 0;
fail:
    if (d) {
        sn_image_free(&d->frame);
        free(d->hash);
        free(d->known);
        free(d->msg);
        free(d->tile);
        free(d);
    }
    freeaddrinfo(ai);
    return -2;
}

void sn_display_set_reader(SnDisplay *d, SnDisplayRead read, void *user)
{
    if (!d) return;
    d->read = read;
    d->read_user = user;
}

/* Prints the sender's notice, if any (a new line first when the progress bar holds the line). */
static void print_notice(SnDisplay *d)
{
    char text[400];
    pthread_mutex_lock(&d->mu);
    snprintf(text, sizeof text, "%s", d->notice);
    d->notice[0] = '\0';
    pthread_mutex_unlock(&d->mu);
    if (!text[0] || d->verbosity < 1) return;
    if (sn_progress_on_line) {
        fputc('\n', stderr);
        sn_progress_on_line = 0;
    }
    fprintf(stderr, "snell: %s\n", text);
}

int sn_display_due(SnDisplay *d)
{
    if (!d) return 0;
    double now = sn_now();
    pthread_mutex_lock(&d->mu);
    if (d->last_read < 0) d->last_read = now; /* the first call: the render's start */
    /* before any frame, the cost guessed from the size */
    double cost = d->frames ? d->cost : SN_DISPLAY_GUESS_PER_PIXEL * d->width * d->height;
    int due = d->connected && d->state == FREE && !d->quit && now - d->last_read >= SN_DISPLAY_EVERY &&
              now - d->last_read >= cost / SN_DISPLAY_SHARE;
    pthread_mutex_unlock(&d->mu);
    return due;
}

void sn_display_add_cost(SnDisplay *d, double seconds)
{
    if (!d) return;
    pthread_mutex_lock(&d->mu);
    d->extra_cost += seconds;
    pthread_mutex_unlock(&d->mu);
}

/* Copies the planes img has (rgb, var, spp) into the frame; zeros for a variance it has not. */
static void copy_frame(SnDisplay *d, const SnImage *img)
{
    size_t n = (size_t)d->width * (size_t)d->height;
    memcpy(d->frame.rgb, img->rgb, 3 * n * sizeof(float));
    if (img->var)
        memcpy(d->frame.var, img->var, 3 * n * sizeof(float));
    else
        memset(d->frame.var, 0, 3 * n * sizeof(float));
    if (d->frame.spp && img->spp) memcpy(d->frame.spp, img->spp, n * sizeof(uint32_t));
}

void sn_display_pass(SnDisplay *d, SnRenderer *r, const SnImage *fresh)
{
    if (!d) return;
    print_notice(d);
    if (!sn_display_due(d)) return;
    double t0 = sn_now(), spp = sn_renderer_mean_spp(r);
    char err[512];
    int ok = 1;
    if (d->read)
        ok = d->read(d->read_user, r, &d->frame, &spp) == 0;
    else if (fresh && (fresh->spp || !d->frame.spp)) /* the loop's own read of this pass: a copy */
        copy_frame(d, fresh);
    else
        ok = sn_renderer_read(r, &d->frame, err, sizeof err) == 0;
    double now = sn_now();
    pthread_mutex_lock(&d->mu);
    d->last_read = now;
    d->cost = now - t0 + d->extra_cost; /* the sender adds its CPU time for this frame */
    d->render_cost += d->cost;
    d->extra_cost = 0;
    if (ok) {
        d->frames++;
        d->frame_spp = spp;
        d->state = READY;
        pthread_cond_broadcast(&d->cv);
    }
    pthread_mutex_unlock(&d->mu);
}

void sn_display_final(SnDisplay *d, const SnImage *img, double spp)
{
    if (!d) return;
    pthread_mutex_lock(&d->mu);
    d->final_img = img;
    d->final_spp = spp;
    d->final_pending = 1;
    d->stalled = 0;
    pthread_cond_broadcast(&d->cv);
    /* while the sender has it (it gives up on a viewer that takes no bytes) */
    while (d->final_pending == 1 && d->connected) pthread_cond_wait(&d->cv, &d->mu);
    int sent = d->final_pending == 2, stalled = d->stalled, ever = d->ever_connected;
    d->final_pending = 0;
    d->final_img = NULL;
    pthread_mutex_unlock(&d->mu);
    print_notice(d);
    if (!sent && ever && d->verbosity >= 1)
        fprintf(stderr, "snell: display server %s: the last frame was not sent (%s%.0f s)\n", d->addr,
                stalled ? "the viewer took no bytes for " : "no viewer connected; retried every ",
                stalled ? SN_DISPLAY_FINAL_STALL : SN_DISPLAY_RETRY);
}

void sn_display_set_label(SnDisplay *d, const char *label)
{
    if (!d) return;
    pthread_mutex_lock(&d->mu);
    snprintf(d->label, sizeof d->label, "%s", label);
    pthread_mutex_unlock(&d->mu);
}

void sn_display_close(SnDisplay *d)
{
    if (!d) return;
    pthread_mutex_lock(&d->mu);
    d->quit = 1;
    pthread_cond_broadcast(&d->cv);
    pthread_mutex_unlock(&d->mu);
    pthread_join(d->thread, NULL);
    if (d->verbosity >= 2) /* --stats: what the view cost */
        fprintf(stderr, "display: %ld frame%s before the last to %s; %.3f s of the render thread's time, %.3f s of "
                "the sender's CPU\n", d->frames, d->frames == 1 ? "" : "s", d->addr, d->render_cost, d->sender_cpu);
    if (d->fd >= 0) close(d->fd);
    pthread_mutex_destroy(&d->mu);
    pthread_cond_destroy(&d->cv);
    sn_image_free(&d->frame);
    freeaddrinfo(d->ai);
    free(d->hash);
    free(d->known);
    free(d->msg);
    free(d->tile);
    free(d);
}
