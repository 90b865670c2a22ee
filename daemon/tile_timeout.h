/*
 * How long one attempt of a tile may run before its worker is taken for hung and killed.
 * farm_local.c asks when it hands a tile to a worker, and logs the answer in the tile's log.
 *
 * A fixed timeout has to fit the costliest tile of the slowest scene, so a worker that hangs
 * on a small tile would hold it for that long (600 s by default). Instead each tile gets
 *
 *     timeout = clamp(factor x 2^(attempt-1) x predicted, floor, ceiling)
 *
 * with predicted = the tile's weight x the job's slowest seconds per unit of weight among
 * its finished tiles (finished in this run, or found on disk when the job was resumed: their
 * EXR headers carry the render time). The weight is the tiler's summed cost (spp times the
 * prepass's cost of one sample, so one unit of it takes about the same time anywhere in the
 * frame), or the tile's area when some tile has no cost. The slowest tile rather than the
 * mean keeps a tile whose cost the prepass underestimated from being killed, the factor
 * (tile-timeout-factor, 4) leaves room for a loaded machine, and each retry of the same tile
 * doubles it, so a wrong guess costs one attempt, not the job. Until a tile of the job has
 * finished there is nothing measured to go on: the ceiling applies (tile-timeout, 600 s).
 * The floor (tile-timeout-floor, 10 s; at most the ceiling) covers the fixed costs of a tile
 * that its render time leaves out: the assignment on the pipe, writing and syncing the EXR.
 *
 * Pure: no I/O, no clock; the same inputs give the same answer.
 */
#ifndef XS_DAEMON_TILE_TIMEOUT_H
#define XS_DAEMON_TILE_TIMEOUT_H

#include <stdbool.h>

#include "daemon/config.h"
#include "daemon/farm.h"

typedef struct xs_tile_timeout {
    double seconds;   /* the timeout */
    double predicted; /* the predicted render seconds; 0 when nothing is measured yet */
    double factor;    /* the factor applied (doubled per retry) */
    bool measured;    /* false: no tile of the job has finished, the ceiling applies */
} xs_tile_timeout_t;

/* The timeout of tile t of tiles[0 .. n) for its attempt number tiles[t].attempts (1 for the
 * first). Finished tiles are those in state done with seconds > 0. */
void xs_tile_timeout(const xs_config_t *cfg, const xs_farm_tile_t *tiles, int n, int t,
                     xs_tile_timeout_t *out);

/* "12.5 s (4 x 3.1 s predicted ...)": the timeout and how it was reached, for the tile log. */
void xs_tile_timeout_describe(const xs_tile_timeout_t *tt, char *buf, size_t n);

#endif
