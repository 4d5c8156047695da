/* fake_tev.c — a small viewer that speaks tev's IPC protocol, for the --display-server tests.
 *
 *   fake_tev PORTFILE view OUT.exr [PORT]  reassemble the stream of one connection; when the
 *                                          renderer closes it, the image left open must equal
 *                                          OUT.exr (R, G, B bit for bit, spp), every tile of it
 *                                          must have arrived (or be zero), the name must say the
 *                                          EXR's spp; exit 0 when all holds (OUT.exr "-": no
 *                                          EXR, one image left open)
 *   fake_tev PORTFILE die N [PORT]         read N messages, then close and exit 0
 *   fake_tev PORTFILE never [PORT]         accept, never read (until killed, at most 300 s)
 *
 * It listens on 127.0.0.1 (PORT, or one the system picks) and writes the port to PORTFILE (the
 * test's ready signal); it gives up (exit 2) when no renderer connects within 120 s. */
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "image.h"

#define MAX_IMAGES 8
#define MAX_CH 8

typedef struct {
    char name[512];
    int w, h, nch;
    char ch[MAX_CH][64];
    float *data[MAX_CH];
    unsigned char *got[MAX_CH]; /* per pixel: an update covered it */
    int live;
} Image;

static Image images[MAX_IMAGES];
static long n_create, n_update, n_close;

static int die(const char *msg)
{
    fprintf(stderr, "fake_tev: %s\n", msg);
    exit(1);
}

static Image *find(const char *name)
{
    for (int i = 0; i < MAX_IMAGES; ++i)
        if (images[i].live && strcmp(images[i].name, name) == 0) return &images[i];
    return NULL;
}

/* With FAKE_TEV_FRAMES=DIR, an image as the viewer held it when it was closed (or at the end): its
 * R, G, B as DIR/NNN.png and its relative error (x4, clamped, grey) as DIR/NNN-error.png, NNN in
 * order (what docs/display.png was made from). */
static void dump(const Image *im)
{
    static int n;
    const char *dir = getenv("FAKE_TEV_FRAMES");
    if (!dir || !*dir || im->nch < 4) return;
    SnImage img = {0};
    if (sn_image_alloc(&img, im->w, im->h)) return;
    size_t npix = (size_t)im->w * im->h;
    for (int pass = 0; pass < 2; ++pass) {
        for (size_t k = 0; k < npix; ++k)
            for (int c = 0; c < 3; ++c) {
                float e = im->data[3][k] * 4.0f;
                img.rgb[k * 3 + c] = pass ? (e > 1 ? 1 : e) : im->data[c][k];
            }
        char path[4200], err[512];
        snprintf(path, sizeof path, "%s/%03d%s.png", dir, n, pass ? "-error" : "");
        if (sn_png_write(path, &img, 0, err, sizeof err)) fprintf(stderr, "fake_tev: %s\n", err);
    }
    printf("fake_tev: frame %03d: %s\n", n++, im->name);
    sn_image_free(&img);
}

static void drop(Image *im)
{
    for (int c = 0; c < im->nch; ++c) {
        free(im->data[c]);
        free(im->got[c]);
    }
    memset(im, 0, sizeof *im);
}

/* Reads a NUL-terminated string at *p within end. */
static const char *get_string(const unsigned char **p, const unsigned char *end)
{
    const unsigned char *s = *p;
    while (*p < end && **p) ++*p;
    if (*p >= end) die("a string runs past its message");
    ++*p;
    return (const char *)s;
}

static int32_t get_i32(const unsigned char **p, const unsigned char *end)
{
    if (end - *p < 4) die("an int32 runs past its message");
    uint32_t u = (uint32_t)(*p)[0] | (uint32_t)(*p)[1] << 8 | (uint32_t)(*p)[2] << 16 | (uint32_t)(*p)[3] << 24;
    *p += 4;
    return (int32_t)u;
}

static void handle(const unsigned char *m, size_t len)
{
    const unsigned char *p = m + 5, *end = m + len;
    int type = m[4];
    if (type == 4) { /* CreateImage: grab, name, width, height, channels, their names */
        ++n_create;
        if (p >= end) die("short CreateImage");
        ++p;
        const char *name = get_string(&p, end);
        Image *im = find(name);
        if (im) drop(im); /* tev replaces an image of the same name */
        for (int i = 0; i < MAX_IMAGES && !im; ++i)
            if (!images[i].live) im = &images[i];
        if (!im) die("more than 8 images open at once (the renderer does not close its old ones)");
        snprintf(im->name, sizeof im->name, "%s", name);
        im->w = get_i32(&p, end);
        im->h = get_i32(&p, end);
        im->nch = get_i32(&p, end);
        if (im->w < 1 || im->h < 1 || im->w > 8192 || im->h > 8192 || im->nch < 1 || im->nch > MAX_CH)
            die("CreateImage with a bad size or channel count");
        for (int c = 0; c < im->nch; ++c) {
            snprintf(im->ch[c], sizeof im->ch[c], "%s", get_string(&p, end));
            im->data[c] = calloc((size_t)im->w * im->h, sizeof(float));
            im->got[c] = calloc((size_t)im->w * im->h, 1);
            if (!im->data[c] || !im->got[c]) die("out of memory");
        }
        if (p != end) die("CreateImage longer than its fields");
        im->live = 1;
    } else if (type == 3) { /* UpdateImage: grab, name, channel, x, y, w, h, floats */
        ++n_update;
        if (p >= end) die("short UpdateImage");
        ++p;
        const char *name = get_string(&p, end), *ch = get_string(&p, end);
        Image *im = find(name);
        if (!im) die("UpdateImage of an image never created");
        int c = 0;
        while (c < im->nch && strcmp(im->ch[c], ch) != 0) ++c;
        if (c == im->nch) die("UpdateImage of a channel the image does not have");
        int x = get_i32(&p, end), y = get_i32(&p, end), w = get_i32(&p, end), h = get_i32(&p, end);
        if (x < 0 || y < 0 || w < 1 || h < 1 || x + w > im->w || y + h > im->h || w > 128 || h > 128)
            die("UpdateImage outside its image or larger than a 128x128 tile");
        if ((size_t)(end - p) != (size_t)w * h * sizeof(float)) die("UpdateImage's pixels do not fill its message");
        for (int j = 0; j < h; ++j)
            for (int i = 0; i < w; ++i) {
                size_t k = (size_t)(y + j) * im->w + (size_t)(x + i);
                memcpy(&im->data[c][k], p + ((size_t)j * w + i) * 4, 4);
                im->got[c][k] = 1;
            }
    } else if (type == 2) { /* CloseImage: name */
        ++n_close;
        const char *name = get_string(&p, end);
        Image *im = find(name);
        if (!im) die("CloseImage of an image not open");
        dump(im);
        drop(im);
    } else
        die("a message of a type pbrt-v4 does not send");
}

/* The image left open against the EXR: 0 when it equals. */
static int verify(const char *exr)
{
    Image *im = NULL;
    int open = 0;
    for (int i = 0; i < MAX_IMAGES; ++i)
        if (images[i].live) {
            im = &images[i];
            ++open;
        }
    if (open != 1) {
        fprintf(stderr, "fake_tev: %d images open at the end, expected 1\n", open);
        return 1;
    }
    dump(im);
    if (strcmp(exr, "-") == 0) { /* no image to hold it against: the stream's shape alone */
        printf("fake_tev: %ld CreateImage, %ld UpdateImage, %ld CloseImage; last image '%s' (%dx%d, %d channels)\n",
               n_create, n_update, n_close, im->name, im->w, im->h, im->nch);
        return 0;
    }
    SnImage img = {0};
    SnImageMeta *meta = calloc(1, sizeof *meta);
    char err[512];
    if (!meta || sn_exr_read(exr, &img, meta, err, sizeof err)) {
        fprintf(stderr, "fake_tev: %s\n", meta ? err : "out of memory");
        return 1;
    }
    int bad = 0;
    if (im->w != img.width || im->h != img.height) {
        fprintf(stderr, "fake_tev: the image is %dx%d, the EXR %dx%d\n", im->w, im->h, img.width, img.height);
        return 1;
    }
    const char *want[5] = {"R", "G", "B", "relative error", "spp"};
    int nch = img.spp ? 5 : 4;
    if (im->nch != nch) bad = fprintf(stderr, "fake_tev: %d channels, expected %d\n", im->nch, nch);
    for (int c = 0; c < nch && c < im->nch; ++c)
        if (strcmp(im->ch[c], want[c]) != 0) bad = fprintf(stderr, "fake_tev: channel %d is '%s'\n", c, im->ch[c]);
    char suffix[64];
    if (img.spp)
        snprintf(suffix, sizeof suffix, " spp mean");
    else
        snprintf(suffix, sizeof suffix, " %llu spp", (unsigned long long)meta->spp);
    size_t ln = strlen(im->name), ls = strlen(suffix);
    if (ln < ls || strcmp(im->name + ln - ls, suffix) != 0)
        bad = fprintf(stderr, "fake_tev: the image's name '%s' does not end with '%s'\n", im->name, suffix);
    size_t npix = (size_t)img.width * img.height, differ = 0, missing = 0;
    for (size_t k = 0; k < npix && !bad; ++k) {
        for (int c = 0; c < 3; ++c) {
            uint32_t a, b;
            memcpy(&a, &im->data[c][k], 4);
            memcpy(&b, &img.rgb[k * 3 + c], 4);
            differ += a != b;
            missing += !im->got[c][k] && b != 0;
        }
        float e = im->data[3][k];
        if (!(e >= 0) || !isfinite(e)) ++differ;
        if (img.spp && im->data[4][k] != (float)img.spp[k]) ++differ;
    }
    if (differ) bad = fprintf(stderr, "fake_tev: %zu values differ from %s\n", differ, exr);
    if (missing) bad = fprintf(stderr, "fake_tev: %zu nonzero values never arrived\n", missing);
    printf("fake_tev: %ld CreateImage, %ld UpdateImage, %ld CloseImage; last image '%s' %s %s\n", n_create, n_update,
           n_close, im->name, bad ? "differs from" : "equals", exr);
    sn_image_free(&img);
    free(meta);
    return bad ? 1 : 0;
}

int main(int argc, char **argv)
{
    if (argc < 3) die("usage: fake_tev PORTFILE view OUT.exr [PORT] | die N [PORT] | never [PORT]");
    const char *portfile = argv[1], *mode = argv[2];
    int view = strcmp(mode, "view") == 0, dying = strcmp(mode, "die") == 0, never = strcmp(mode, "never") == 0;
    if (!view && !dying && !never) die("unknown mode");
    int ai = view || dying ? 4 : 3;
    long limit = dying && argc > 3 ? atol(argv[3]) : 0;
    int port = argc > ai ? atoi(argv[ai]) : 0;
    int ls = socket(AF_INET, SOCK_STREAM, 0), one = 1;
    setsockopt(ls, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    int small = 4096; /* never: the kernel's receive buffer no larger than it must be (else 32 MiB) */
    if (never) setsockopt(ls, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    struct sockaddr_in sa;
    memset(&sa, 0, sizeof sa);
    sa.sin_family = AF_INET;
    sa.sin_port = htons((uint16_t)port);
    sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t sl = sizeof sa;
    if (ls < 0 || bind(ls, (struct sockaddr *)&sa, sizeof sa) || listen(ls, 4) ||
        getsockname(ls, (struct sockaddr *)&sa, &sl))
        die(strerror(errno));
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.tmp", portfile);
    FILE *f = fopen(tmp, "w");
    if (!f) die("cannot write the port file");
    fprintf(f, "%d\n", ntohs(sa.sin_port));
    fclose(f);
    rename(tmp, portfile);
    struct pollfd pf = {ls, POLLIN, 0};
    if (poll(&pf, 1, 120000) != 1) {
        fprintf(stderr, "fake_tev: no connection in 120 s\n");
        return 2;
    }
    int fd = accept(ls, NULL, NULL);
    if (fd < 0) die(strerror(errno));
    close(ls);
    if (never) { /* never read: the renderer's sends fill the buffers and stall; the test kills it */
        for (int i = 0; i < 300; ++i) sleep(1);
        return 0;
    }
    size_t cap = 1 << 20, have = 0;
    unsigned char *buf = malloc(cap);
    long messages = 0;
    for (;;) {
        if (have == cap) {
            cap *= 2;
            buf = realloc(buf, cap);
        }
        if (!buf) die("out of memory");
        ssize_t k = recv(fd, buf + have, cap - have, 0);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) break;
        have += (size_t)k;
        size_t off = 0;
        while (have - off >= 4) {
            uint32_t len = (uint32_t)buf[off] | (uint32_t)buf[off + 1] << 8 | (uint32_t)buf[off + 2] << 16 |
                           (uint32_t)buf[off + 3] << 24;
            if (len < 5 || len > (64u << 20)) die("a message length out of range");
            if (have - off < len) {
                if (len > cap) {
                    cap = len * 2;
                    memmove(buf, buf + off, have - off);
                    have -= off;
                    off = 0;
                    buf = realloc(buf, cap);
                    if (!buf) die("out of memory");
                }
                break;
            }
            handle(buf + off, len);
            off += len;
            if (dying && ++messages >= limit) {
                close(fd);
                free(buf);
                for (int i = 0; i < MAX_IMAGES; ++i)
                    if (images[i].live) drop(&images[i]);
                return 0;
            }
        }
        memmove(buf, buf + off, have - off);
        have -= off;
    }
    free(buf);
    if (have) die("the stream ended inside a message");
    if (dying) return 0;
    int rc = verify(argv[3]);
    for (int i = 0; i < MAX_IMAGES; ++i)
        if (images[i].live) drop(&images[i]);
    fflush(stdout);
    return rc;
}
