/*
 * Rendering one rectangle of a job into its output image: the code `xsworker render` and the
 * farm's `xsworker serve` share, so a tile from the farm and a --tile render are the same bits.
 *
 * A tile context holds what every tile of a job needs and is computed once per process: the
 * world, the sampling settings, the prepass maps (not for gold) and the whole film's spp and
 * XS maps derived from them (proto/xsmap.h). A tile image has channels R, G, B, spp, depth,
 * plus xs.X, xs.S, xs.XS outside gold mode, and the header attributes of the render.
 */
#ifndef XS_WORKER_TILE_H
#define XS_WORKER_TILE_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/image.h"
#include "proto/xsmap.h"
#include "worker/lighttrace.h"
#include "worker/render.h"
#include "worker/world.h"

typedef struct xs_tile_ctx {
    const xs_world_t *world; /* borrowed */
    xs_sampling_t sampling;
    xs_image_t *maps; /* owned; NULL for gold */
    uint16_t *spp;    /* whole film */
    float *XS;        /* whole film */
    int threads;
    uint64_t lt_paths; /* light paths of the frame (lighttrace.h), 0 without light tracing */
} xs_tile_ctx_t;

/*
 * Sets up a context. maps: prepass maps to take ownership of (checked against the scene), or
 * NULL: gold needs none; other modes then run the prepass here (and, for xs-adaptive, the
 * pilot pass, which needs the whole frame: whole_frame false makes that an error instead).
 */
int xs_tile_ctx_init(xs_tile_ctx_t *ctx, const xs_world_t *world, const xs_sampling_t *s,
                     xs_image_t *maps, bool whole_frame, int threads, xs_error_t *err);
void xs_tile_ctx_close(xs_tile_ctx_t *ctx);

/* Renders [x0,x1)x[y0,y1) into a new image with the channels and attributes above, and
 * traces the light-tracing shares whose anchors it holds (lighttrace.h). A whole frame comes
 * out complete, its shares added (proto/lightsum.h), and shares[] all NULL; a smaller tile
 * comes out with the camera's part only, and shares[s] is the share s it carries (the
 * caller writes it and frees it) or NULL. shares may be NULL for a whole frame only. */
int xs_tile_render(const xs_tile_ctx_t *ctx, int x0, int y0, int x1, int y1, bool progress,
                   xs_image_t **out, xs_image_t *shares[XS_LT_SHARES], xs_render_stats_t *stats,
                   xs_error_t *err);

/* Writes the shares (NULL entries skipped) next to tile_path (xs_lightsum_share_path), each as EXR
 * plus its checksum (proto/tilesum.h); the caller writes the tile itself afterwards, so a tile on
 * disk always has its shares. */
int xs_tile_write_shares(const char *tile_path, xs_image_t *const shares[XS_LT_SHARES],
                         xs_error_t *err);

#endif
