/* display.h — a live view of a render in a viewer that speaks tev's IPC protocol
 * (`--display-server HOST:PORT`, as pbrt-v4 streams its film to tev).
 *
 * Over one TCP connection, each message a little-endian uint32 length (itself included), a type
 * byte and a payload, as pbrt-v4's src/pbrt/util/display.cpp writes them: CreateImage (4) once an
 * image, then UpdateImage (3) for each 128x128 tile and channel whose contents the viewer does not
 * hold yet, and CloseImage (2). The channels are R, G, B of the mean, `relative error` (each
 * pixel's estimated relative standard error, from the variance layer: estimate.h's relMSE term of
 * the pixel, its square root) and, for adaptive renders, `spp` (each pixel's count). The image's
 * name says the scene and the spp ("cornell.json 64 spp"); as tev keys images by name, a frame at
 * new spp is a new image, filled before the one it replaces is closed.
 *
 * The viewer never costs the render: a thread of its own (at nice 19) converts and sends, with
 * non-blocking sends (MSG_NOSIGNAL), from the display's one frame buffer; the render thread fills
 * that buffer only when the sender has finished with it (a frame that would wait is dropped: none
 * is queued), only while a viewer is connected, at most every SN_DISPLAY_EVERY seconds and at
 * most SN_DISPLAY_SHARE of the render's time: the time since the last frame is at least that
 * frame's cost over the share (the first frame's guessed from the size), the cost being the
 * render thread's read-back or copy (and the sender's CPU time where it could not lower its
 * priority). A viewer that stops reading holds the buffer, so no more frames are read at all.
 * The last frame (the image as written) is never dropped: sn_display_final waits for it while the
 * viewer takes bytes and gives up after SN_DISPLAY_FINAL_STALL seconds in which it took none. A
 * viewer that is absent or goes away stops nothing: the thread reconnects every SN_DISPLAY_RETRY
 * seconds, each new connection starting with a new image.
 *
 * Memory: the frame buffer, 24 bytes a pixel (rgb and variance floats; 28 with per-pixel counts:
 * 384 MiB at 4096x4096), a tile of each channel and one message (~0.4 MiB) and 9 bytes per tile and
 * channel (hash, known). */
#ifndef SNELL_DISPLAY_H
#define SNELL_DISPLAY_H

#include <stddef.h>

#include "image.h"
#include "render.h"

#define SN_DISPLAY_EVERY 0.25      /* seconds between frames, at least */
#define SN_DISPLAY_SHARE 0.01      /* of the render's time a frame may cost, at most */
#define SN_DISPLAY_RETRY 2.0       /* seconds between connection attempts */
#define SN_DISPLAY_FINAL_STALL 1.0 /* seconds the last frame waits for a viewer that takes no bytes */
#define SN_DISPLAY_TILE 128
/* The first frame's cost before one is measured, a pixel: a read-back measured 45 ms at 640x480
 * (150 ns a pixel) on the project's 2 loaded cores; the first frame waits for cost / share. */
#define SN_DISPLAY_GUESS_PER_PIXEL 50e-9

typedef struct SnDisplay SnDisplay;

/* HOST:PORT's form (a host, a colon, a port 1..65535; [v6-address]:PORT too): 0, or -1 with err. */
int sn_display_check_address(const char *addr, char *err, size_t errlen);

/* Resolves addr (-1 with err when it cannot: a usage error, before the work), allocates the frame
 * for a width x height render (with per-pixel counts when adaptive) and starts the sender (-2 with
 * err when out of memory or without a thread: a system failure), which connects on its own. label names the image (the scene's
 * file name); verbosity 0: nothing printed, 1: the notices, 2: and at sn_display_close a line of
 * what the frames cost (--stats). */
int sn_display_open(SnDisplay **out, const char *addr, const char *label, int width, int height, int adaptive,
                    int verbosity, char *err, size_t errlen);

/* Where the image of a frame comes from when it is not the renderer's own samples (a resumed
 * reference merges its file's, an MPI job adds up its ranks'): fills into (allocated at the render
 * size, with var, and spp when adaptive) and *spp (the spp the name shows): 0, or -1 to skip the
 * frame. NULL: sn_renderer_read and the renderer's spp (the mean with per-pixel counts). */
typedef int (*SnDisplayRead)(void *user, SnRenderer *r, SnImage *into, double *spp);
void sn_display_set_reader(SnDisplay *d, SnDisplayRead read, void *user);

/* 1 when a frame is wanted now (connected, the sender idle, the rates above allow it; d NULL: 0). */
int sn_display_due(SnDisplay *d);
/* Seconds the next frame's image cost before the reader (an MPI job's combination): counted in
 * the share the frames take. */
void sn_display_add_cost(SnDisplay *d, double seconds);
/* One call after each pass (d NULL: nothing): prints a pending notice and, when a frame is due,
 * puts the image into the frame buffer and hands it to the sender: the reader's, else a copy of
 * fresh (the image the loop read back in this pass, for its estimate; NULL: none), else a read. */
void sn_display_pass(SnDisplay *d, SnRenderer *r, const SnImage *fresh);
/* The last frame: img as it was written, spp as its name says. Returns once it is sent, or the
 * viewer took no bytes for SN_DISPLAY_FINAL_STALL s, or none is connected (a notice says so);
 * the display then goes on (converge's next run). d NULL: nothing. */
void sn_display_final(SnDisplay *d, const SnImage *img, double spp);
/* The name's label from now on (converge's runs). */
void sn_display_set_label(SnDisplay *d, const char *label);
/* Teardown: stops the sender (an intermediate frame in flight is given up), frees d (NULL: nothing). */
void sn_display_close(SnDisplay *d);

#endif
