/*
 * Importance-balanced tiling of one frame (DESIGN.md §2 step 4), called by the daemon after
 * the prepass, once per job, off the loop thread (it reads every pixel of the cost map).
 *
 * The input is a per-pixel cost map (float, row-major, width x height: the modelled CPU time
 * of pixel p, spp(p) times the measured cost of one sample at p plus what else the tile that
 * holds p pays for it, daemon/tiling.h). xs_tiler_split builds a summed-area table of it and cuts
 * the frame by count-allocating recursive bisection: a region that is to become k tiles (the frame:
 * K) is cut in two, across the axis and at the position where the first side (left or top) carries
 * as nearly as possible k1 / k of the region's cost, with k1 = k / 2, and the sides then become k1
 * and k - k1 tiles. No side is asked for more tiles than it holds at the minimum size (floor(w /
 * min) x floor(h / min)); the rest go to the other side. The cut goes across the longer side unless
 * the shorter one shares the cost per tile more evenly by over 2%. For regions of at most 32 tiles
 * the split looks one step ahead: cuts that give the first side up to 6 tiles more or fewer than an
 * even share are tried too, each scored by the worst tile the plain bisection of its sides makes,
 * and one that beats the plain cut by over 1% of the mean is taken. That is what lets a bright area
 * that tiles of the minimum size divide only coarsely get a count that fits its grain.
 * xs_tiler_equal_area is the baseline the benchmark compares against: a uniform grid of
 * about K tiles.
 *
 * For smooth cost, any K gives tiles of about equal cost (tests: sums of Gaussian blobs
 * within 3% of the mean for K = 7, 12, 20; the bright corner within 8% for K = 4 to 24).
 * Where the minimum size stops the splitting of a bright area (a single bright pixel, or K
 * so large that a minimum-size tile of the bright area costs more than the mean) tiles
 * costlier than the mean remain, and others get cheaper to make up the count.
 *
 * Invariants of every result: the tiles partition the frame exactly (each pixel in one
 * tile), no tile is smaller than the minimum size in a dimension unless the frame itself is,
 * each tile's cost is the sum of its pixels' costs, the array is in dispatch order (cost
 * descending, ties by y0 then x0), and equal inputs give bit-identical outputs.
 */
#ifndef XS_DAEMON_TILER_H
#define XS_DAEMON_TILER_H

#include <stddef.h>

#include "proto/error.h"

/* The minimum tile edge DESIGN.md asks for. */
#define XS_TILER_MIN_SIZE 8

/* A tile: the half-open pixel rectangle [x0, x1) x [y0, y1) and the sum of the cost map over
 * it (its area when no map was given). */
typedef struct xs_tile_rect {
    int x0, y0, x1, y1;
    double cost;
} xs_tile_rect_t;

/* Splits a width x height frame into min(k, what the frame holds at the minimum size)
 * importance-balanced tiles and returns them in *tiles_out (heap, free with free()) and
 * their number in *n_out, sorted in dispatch order.
 *
 * cost has width * height entries; negative and NaN entries count as 0, +inf as FLT_MAX.
 * A region whose cost is zero is split by area, so an all-zero map still tiles evenly.
 * min_size <= 0 means XS_TILER_MIN_SIZE. For frames larger than about 2048 x 2048 pixels
 * the summed-area table is built over small square blocks of pixels (2 x 2, 3 x 3, ...) to
 * bound its memory at 32 MiB; cuts then fall on block boundaries, which moves them by at
 * most a block (a few pixels) from the exact balance point, and a tile not at the frame's
 * edge is whole blocks, so the frame may hold a few fewer tiles. Cost is O(width * height +
 * k * (width + height + log k)), the lookahead multiplying the k term by a bounded factor
 * (about 2048 x 2048 pixels: 0.3 s for K = 64, 1.5 s for K = 65536). Errors:
 * XS_EINVALID_FIELD for bad arguments, XS_ENOMEM. */
int xs_tiler_split(const float *cost, int width, int height, int k, int min_size,
                   xs_tile_rect_t **tiles_out, size_t *n_out, xs_error_t *err);

/* The uniform grid with about k tiles of about equal area and near-square shape, within the
 * same minimum-size rule; each tile's cost is summed from cost, or is its area when cost is
 * NULL. Output as for xs_tiler_split. */
int xs_tiler_equal_area(const float *cost, int width, int height, int k, int min_size,
                        xs_tile_rect_t **tiles_out, size_t *n_out, xs_error_t *err);

#endif
