/*
 * The tiling step of a job (DESIGN.md §2 step 4), in the thread pool: read the prepass maps,
 * derive each pixel's spp exactly as the worker will (proto/xsmap.h; for xs-adaptive the
 * allocation over the maps' pilot variance xs.var), weigh it by the measured cost of one
 * sample there and add the light-tracing work the tiles holding the shares' anchors will do
 * (xs_tiling_cost; spp alone for gold, which has no maps), and cut the frame with the
 * importance-balanced tiler into K = 4 x workers tiles of at least 8 x 8 pixels: tiles of
 * about equal CPU time.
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

#include "daemon/tiler.h"
#include "proto/image.h"
#include "proto/xsmap.h"

typedef struct xs_tiling_opts {
    const char *job_dir; /* copied */
    xs_sampling_t sampling;
    int width, height;
    int k;
} xs_tiling_opts_t;

/* What a cost map was made of (xs_tiling_cost). */
typedef struct xs_tiling_cost_info {
    int model;            /* the maps' xs.cost_model; 0: legacy maps, spp x xs.cost */
    uint64_t samples;     /* the frame's camera samples */
    uint64_t light_paths; /* its light paths (0: no light tracing) */
    double light_ns;      /* their modelled cost, all shares */
} xs_tiling_cost_info_t;

/*
 * The per-pixel cost the tiler balances, in modelled CPU ns (worker/cost.h), into cost
 * (width x height): cost(p) = spp(p) x xs.cost(p) + xs.cost_pixel_ns, and the anchor pixel of
 * each light-tracing share (proto/lightsum.h) also carries that share's paths times
 * xs.cost_light_path_ns plus xs.cost_light_share_ns, since the tile holding it traces them.
 * prefix_n > 0 (xs-adaptive): a pixel of spp >= prefix_n traces only spp - prefix_n samples,
 * continuing from the pilot's (worker/render.h), and is weighed so; the light paths still
 * follow the frame's spp. maps NULL (gold: no prepass): spp alone; maps without
 * xs.cost_model (made before the model): spp x xs.cost, or spp. info may be NULL.
 */
void xs_tiling_cost(const xs_image_t *maps, const uint16_t *spp, int prefix_n, int width,
                    int height, float *cost, xs_tiling_cost_info_t *info);

/* The frame's light paths for this many camera samples at the maps' xs.light_rate and
 * xs.light_min_paths (worker/lighttrace.h's xs_lt_paths); 0 when the rate is 0. */
uint64_t xs_tiling_light_paths(double rate, double min_paths, uint64_t samples);

/* rc 0: n tiles (heap arrays the callee owns: free() both) and the frame's sample total. */
typedef void (*xs_tiling_cb)(void *ctx, int rc, const char *error, xs_tile_rect_t *tiles,
                             int64_t *samples, size_t n, int64_t samples_total);

int xs_tiling_start(uv_loop_t *loop, const xs_tiling_opts_t *opts, xs_tiling_cb cb, void *ctx);

#endif
