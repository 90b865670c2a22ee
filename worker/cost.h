/*
 * What a sample costs, measured: the prepass's cost pilot (called by xs_prepass_run) traces
 * the first camera sample of one pixel in every 2 x 2 block with the real integrator (stream
 * 0, sample 0: the very path the render's sample 0 takes there) and a fixed batch of light
 * paths, counts the
 * work they do with the work meter (workmeter.h), and turns the counts into modelled CPU
 * nanoseconds with fixed weights (xs_cost_sample_ns). Counting, not timing, keeps the map a
 * function of the scene alone: the same job gives the same tiles on every run, on any number
 * of threads.
 *
 * What the maps get:
 *   channel xs.cost           ns of one camera sample at that pixel (its block's)
 *   xs.cost_model             XS_COST_MODEL (proto/xsmap.h; maps without it predate this model)
 *   xs.cost_pixel_ns          ns a tile pays per pixel whatever its spp (the depth AOV's
 *                             primary ray, the pixel's set-up and its share of the EXR)
 *   xs.cost_light_path_ns     ns of one light path (0 without light tracing)
 *   xs.cost_light_share_ns    ns of one light share beyond its paths (its full-film image)
 *   xs.light_rate, xs.light_min_paths
 *                             the frame's light paths for S camera samples: n = rate * S,
 *                             but at least min(S, min_paths) and 1 (lighttrace.h's
 *                             xs_lt_paths, which tests/unit/test_cost.c checks it against)
 * so the farm's tiler can weigh a tile as sum over its pixels of spp * xs.cost +
 * xs.cost_pixel_ns, plus, for each light share whose anchor it holds, the share's paths
 * times xs.cost_light_path_ns and xs.cost_light_share_ns (daemon/tiling.h).
 *
 * With terms, the raw mean counts go beside them (channels xs.cost.isect, xs.cost.occl,
 * xs.cost.dda, xs.cost.density_ns per camera sample; attributes xs.cost.lt_isect, ...,
 * per light path, and xs.cost.ray_lights), which is what the weights were fitted on
 * (tests/bench/cost_fit.py).
 */
#ifndef XS_WORKER_COST_H
#define XS_WORKER_COST_H

#include <stdbool.h>

#include "../proto/image.h"
#include "../proto/xsmap.h"
#include "world.h"

/* Mean work of one camera sample or one light path. */
typedef struct xs_cost_terms {
    double isect;      /* closest-hit rays */
    double occl;       /* shadow rays */
    double dda;        /* majorant cells walked */
    double density_ns; /* density lookups, at density.h's modelled cost */
    double ray_lights; /* lights each ray segment in a medium weighs for equiangular sampling
                          (the scene's light count, 0 without it or for light paths) */
} xs_cost_terms_t;

/* The model: modelled CPU ns of a camera sample, of a light path, with those terms. */
double xs_cost_sample_ns(const xs_cost_terms_t *t);
double xs_cost_light_path_ns(const xs_cost_terms_t *t);

/* The per-pixel cost of a tile beyond its samples, in ns. */
double xs_cost_pixel_ns(void);

/* What tracing a light share costs beyond its paths, in ns: its full-film image. */
double xs_cost_light_share_ns(int width, int height);

/*
 * Runs the cost pilot on `threads` threads (<= 0: all CPUs) and writes the channel and
 * attributes above into maps (a full-frame image; channels are added when missing). The
 * result is bit-identical for any thread count. Must not run while other threads of the
 * process that count work exit (workmeter.h: xs_work_exited).
 */
int xs_cost_measure(const xs_world_t *w, xs_image_t *maps, int threads, bool terms,
                    xs_error_t *err);

#endif
