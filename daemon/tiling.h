/*
 * The tiling step of a job (DESIGN.md §2 step 4), in the thread pool: read the prepass maps,
 * derive each pixel's spp exactly as the worker will (proto/xsmap.h; for xs-adaptive the
 * allocation over the maps' pilot variance xs.var), weigh it by the cost of one sample there
 * (the maps' xs.cost channel; 1 for gold, which has no maps), and cut the frame with the
 * importance-balanced tiler into K = 4 x workers tiles of at least 8 x 8 pixels.
 *
 * jobs.c calls it once per job, when the job first enters rendering; the tiles it returns are
 * stored and never recomputed, so a restarted daemon renders the same rectangles. The job's
 * tiles folder is emptied first: no file from an earlier tiling can pass as a tile of this
 * one. Invariant: the callback runs exactly once, on the loop thread, with tiles in dispatch
 * order (costliest first) that partition the frame, and per-tile sample counts that add up to
 * the frame's total.
 */
#ifndef XS_DAEMON_TILING_H
#define XS_DAEMON_TILING_H

#include <stdint.h>
#include <uv.h>

#include "proto/xsmap.h"
#include "daemon/tiler.h"

typedef struct xs_tiling_opts {
    const char *job_dir; /* copied */
    xs_sampling_t sampling;
    int width, height;
    int k;
} xs_tiling_opts_t;

/* rc 0: n tiles (heap arrays the callee owns: free() both) and the frame's sample total. */
typedef void (*xs_tiling_cb)(void *ctx, int rc, const char *error, xs_tile_rect_t *tiles,
                             int64_t *samples, size_t n, int64_t samples_total);

int xs_tiling_start(uv_loop_t *loop, const xs_tiling_opts_t *opts, xs_tiling_cb cb, void *ctx);

#endif
