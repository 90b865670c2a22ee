/*
 * Composing a frame from its camera image and its light-tracing shares (worker/lighttrace.h):
 * the one place both the worker (a whole frame) and the daemon's stitcher (tiles, then the
 * shares the tiles traced) do it, so the two give the same bits.
 *
 * A share is a full-film image with channels R, G, B and the attribute xs.light_share. Share s
 * is carried by the tile whose rectangle holds its anchor pixel; the tiles of a job partition
 * the frame, so each share has exactly one.
 */
#ifndef XS_PROTO_LIGHTSUM_H
#define XS_PROTO_LIGHTSUM_H

#include <stdbool.h>
#include <stddef.h>

#include "proto/image.h"

#define XS_LIGHTSUM_SHARES 4

/* The anchor pixel of share s (0 <= s < XS_LIGHTSUM_SHARES) of a width x height film: on the
 * middle row, at (2s + 1) / 8 of the width. */
void xs_lightsum_anchor(int width, int height, int share, int *x, int *y);

/* True if the rectangle [x0, x1) x [y0, y1) holds share s's anchor. */
bool xs_lightsum_carries(int width, int height, int share, int x0, int y0, int x1, int y1);

/* Where the share s a tile carries is written: the tile's path with its ".exr" replaced by
 * ".light-S.exr" (tiles/tile-0003.exr -> tiles/tile-0003.light-1.exr). -1 if it does not fit. */
int xs_lightsum_share_path(char *buf, size_t n, const char *tile_path, int share);

/* Checks that img is share `share` of a width x height film: full display and data window,
 * channels R, G, B, xs.light_share = share. */
int xs_lightsum_check(const xs_image_t *img, int width, int height, int share, xs_error_t *err);

/* Adds shares[0], ..., shares[n-1] to the frame's R, G, B, per pixel in double and in that
 * order, rounding once to float: frame = (float)((double)frame + s0 + s1 + ...). The frame's
 * data window must be the whole film, and each share must pass xs_lightsum_check for its
 * index. NULL shares are skipped (a frame without light tracing has none). */
int xs_lightsum_add(xs_image_t *frame, xs_image_t *const *shares, int n, xs_error_t *err);

#endif
