/*
 * Tile EXRs into images, in the thread pool: the final stitch of a job (DESIGN.md §2 step 6),
 * the check of tiles already on disk when a job resumes, and previews of the tiles done so
 * far.
 *
 * jobs.c calls xs_stitch_check when a job with stored tiles (re)enters rendering and
 * xs_stitch_run when every tile is done; routes.c calls xs_stitch_preview for
 * GET /v1/jobs/{id}/preview.png. A tile file is sound when it reads as an EXR whose display
 * window is the frame, whose data window is exactly the tile's rectangle, and whose channels
 * are the full set of the mode (R, G, B, spp, depth, and xs.X, xs.S, xs.XS outside gold).
 *
 * Invariants: the stitcher never writes result.exr unless every tile is sound; it reports the
 * unsound ones instead, for re-rendering. The result has the tiles' channels, their header
 * attributes (xs.samples, xs.render_seconds and xs.nonfinite_samples summed) plus xs.job_id,
 * and is written atomically (proto/exr.h), followed by preview.png. Each call's callback runs
 * exactly once on the loop thread.
 */
#ifndef XS_DAEMON_STITCH_H
#define XS_DAEMON_STITCH_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <uv.h>

typedef struct xs_stitch_tile {
    int x0, y0, x1, y1;
    bool use; /* check / stitch / preview this tile */
} xs_stitch_tile_t;

typedef struct xs_stitch_opts {
    const char *job_dir;
    const char *job_public_id;
    int width, height;
    bool gold;
    const xs_stitch_tile_t *tiles; /* copied */
    size_t n;
    double wall_seconds; /* the rendering phase's wall time, for the result's header */
} xs_stitch_opts_t;

/* check: sound[i] for each used tile, with the samples and seconds its header records. */
typedef void (*xs_stitch_check_cb)(void *ctx, const bool *sound, const int64_t *samples,
                                   const double *seconds, size_t n);
int xs_stitch_check(uv_loop_t *loop, const xs_stitch_opts_t *opts, xs_stitch_check_cb cb,
                    void *ctx);

/* run: rc 0 and the result written, or bad (n_bad tile indices) when tiles are unsound, or
 * rc < 0 with an error for anything else. */
typedef void (*xs_stitch_run_cb)(void *ctx, int rc, const char *error, const int *bad,
                                 size_t n_bad);
int xs_stitch_run(uv_loop_t *loop, const xs_stitch_opts_t *opts, xs_stitch_run_cb cb, void *ctx);

/* preview: a PNG of the used tiles (black elsewhere), or with final set of result.exr; the
 * bytes (malloc'd, the callee frees them) or rc < 0. */
typedef void (*xs_stitch_preview_cb)(void *ctx, int rc, const char *error, char *png, size_t len);
int xs_stitch_preview(uv_loop_t *loop, const xs_stitch_opts_t *opts, bool final, double exposure,
                      xs_stitch_preview_cb cb, void *ctx);

#endif
