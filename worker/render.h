/*
 * The frame and tile loop: pixel -> tile -> frame. Renders a rectangle of the film into an
 * image with R, G, B channels (and an `spp` channel when asked), across threads.
 *
 * Each pixel sums its samples in sample order in double precision and divides once, and each
 * sample draws its random numbers from (seed, x, y, sample index), so the result of a pixel
 * depends on nothing but the scene, its spp and its coordinates: not on the rectangle, the
 * thread count or the order pixels are visited. That is what makes tiles stitch bit-exactly.
 */
#ifndef XS_WORKER_RENDER_H
#define XS_WORKER_RENDER_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/image.h"
#include "worker/integrator.h"
#include "worker/world.h"

typedef struct xs_render_opts {
    int x0, y0, x1, y1;      /* rectangle, half-open, in film pixels */
    int threads;             /* <= 0: number of online CPUs */
    int spp;                 /* samples per pixel when spp_map is NULL */
    const uint16_t *spp_map; /* per pixel over the whole film (width * height), or NULL */
    bool progress;           /* draw a progress bar with ETA on stderr */
    uint32_t stream;         /* random stream: 0 for renders; other uses pick their own */
    /* Optional whole-film means of each pixel's first prefix_n samples (the xs-adaptive
     * pilot): a pixel of spp >= prefix_n starts from prefix_n * mean and traces only samples
     * prefix_n..spp-1. The float means make that a deterministic function of the maps. */
    const float *prefix[3];
    int prefix_n;
    /* Only the camera paths' part: no light tracing (lighttrace.h). Without it a whole-film
     * rectangle also gets the light-tracing shares added (light_paths per camera sample times
     * the frame's samples); a smaller one never has them (tile.h carries them). */
    bool camera_only;
} xs_render_opts_t;

typedef struct xs_render_stats {
    uint64_t samples;
    uint64_t rays;
    uint64_t nonfinite;
    uint64_t bad_rays;
    double seconds;
    int threads;
} xs_render_stats_t;

/*
 * Renders the rectangle into img, which must cover it (its data window) and have channels
 * named "R", "G", "B"; a channel named "spp" is filled with the sample counts and one named
 * "depth" with the pixel-centre primary hit distance (+inf for none) if present. A whole
 * frame includes light tracing unless camera_only (see xs_render_opts_t); img's data window
 * must then be the whole film.
 */
int xs_render(const xs_world_t *w, const xs_render_opts_t *o, xs_image_t *img,
              xs_render_stats_t *stats, xs_error_t *err);

/* Sample i of pixel (x, y): the radiance of one camera path (rng.h says how its random
 * numbers are drawn). */
xs_v3 xs_render_sample(const xs_world_t *w, int x, int y, int i, uint32_t stream,
                       xs_path_stats_t *st);

/* One pixel, all its samples: the mean radiance (used by the loop and by tests). */
xs_v3 xs_render_pixel(const xs_world_t *w, int x, int y, int spp, uint32_t stream,
                      xs_path_stats_t *st);

/* The same, continuing from the sum of samples 0..first-1 (rgb_sum), tracing first..spp-1. */
xs_v3 xs_render_pixel_from(const xs_world_t *w, int x, int y, int first, const double rgb_sum[3],
                           int spp, uint32_t stream, xs_path_stats_t *st);

/* Number of online CPUs (>= 1). */
int xs_cpu_count(void);

#endif
