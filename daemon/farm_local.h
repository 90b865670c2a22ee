/*
 * The local farm backend (farm.h): W `xsworker serve` processes for one job on this machine,
 * fed tile assignments as JSON lines over their stdin pipes (worker/cli_serve.c has the
 * protocol).
 *
 * jobs.c creates a farm when a job enters rendering and hands it the job's tile table; the
 * farm dispatches queued tiles lowest index first (the tiler's order, costliest first) to
 * whichever worker is idle and reports every outcome through callbacks, which persist it.
 *
 * Invariants. A tile is assigned to at most one worker at a time. A worker that dies, hangs
 * past its tile's own timeout (tile_timeout.h: from the job's measured speed, logged with the
 * tile), reports an error or never becomes ready loses its tile, which goes
 * back to queued until it has failed tile_attempts times; then the job fails with that last
 * error. A dead worker is replaced while tiles remain. Workers that die before their first
 * ready line tile_attempts times in a row fail the job too (a broken worker binary must not
 * respawn forever). Stopping kills every worker at once (SIGKILL) and returns its tile to
 * queued without counting an attempt. Draining (xs_farm_drain) hands out no more tiles and
 * closes the stdin of every worker without one, so only the attempts under way go on. Each worker's
 * stderr goes to the log of the tile it is working on, switching at the worker's own "tile N
 * attempt A:" line, so output written just before a tile ended is never misfiled under the next
 * one.
 */
#ifndef XS_DAEMON_FARM_LOCAL_H
#define XS_DAEMON_FARM_LOCAL_H

#include "daemon/farm.h"

/* The local backend (`backend = local`, the default), reached through farm.h. */
extern const xs_farm_ops_t xs_farm_local_ops;

#endif
