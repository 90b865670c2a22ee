/*
 * A job's farm: the processes that render its queued tiles, on this machine (farm_local.c) or
 * as Slurm array tasks (farm_slurm.c), chosen by the `backend` setting. jobs.c sees only this
 * interface: it creates a farm when a job enters rendering, hands it the job's tile table and
 * persists every outcome the farm reports through the callbacks.
 *
 * Invariants every backend keeps. A tile is rendered by at most one attempt at a time. An
 * attempt that fails goes back to queued until the tile has failed tile_attempts times; then
 * tile_failed is called with final set and the job must fail. Stopping ends every attempt at
 * once (their tiles go back to queued without counting an attempt); `closed` follows, once,
 * when nothing of the farm runs any more, and the farm is freed then. No callback but `closed`
 * is called after xs_farm_stop. Tile logs go to the job's joblog, headed
 * "== tile N (attempt A) ==" per attempt.
 */
#ifndef XS_DAEMON_FARM_H
#define XS_DAEMON_FARM_H

#include <stdbool.h>
#include <stdint.h>
#include <uv.h>

#include "daemon/config.h"
#include "daemon/joblog.h"

/* One tile as the farm sees it; the array belongs to the job. */
typedef struct xs_farm_tile {
    int x0, y0, x1, y1;
    double cost;
    int state; /* XS_STORE_TILE_* */
    int attempts;
    int64_t samples;
    double seconds;
    int stored_state; /* the state the store has; the farm never touches it */
} xs_farm_tile_t;

typedef struct xs_farm xs_farm_t;

typedef struct xs_farm_cbs {
    /* A tile was handed to worker pid (0 when not a local process; its attempts already
     * incremented). */
    void (*tile_started)(void *ctx, int tile, int pid);
    /* A tile's EXR is on disk. */
    void (*tile_done)(void *ctx, int tile, int64_t samples, double seconds);
    /* An attempt failed; the tile is queued again (final false) or the job must fail (final
     * true: the farm then stops itself). */
    void (*tile_failed)(void *ctx, int tile, const char *error, bool final);
    /* A worker died or was killed for hanging (not when the farm stopped it). */
    void (*worker_restarted)(void *ctx, int pid, const char *why);
    /* The farm cannot run at all (workers keep dying before they are ready, the batch system
     * refuses the job): the job must fail (the farm stops itself). */
    void (*broken)(void *ctx, const char *error);
    /* Every tile is done; the workers are being let go. */
    void (*all_done)(void *ctx);
    /* Nothing of the farm runs any more after xs_farm_stop or all_done: the farm is freed. */
    void (*closed)(void *ctx);
} xs_farm_cbs_t;

typedef struct xs_farm_opts {
    uv_loop_t *loop;
    const xs_config_t *cfg;
    xs_joblog_t *log;
    int64_t job_id;
    const char *job_public_id; /* copied where kept */
    const char *job_dir;       /* copied */
    int workers;
    int width, height;     /* the frame */
    bool gold;             /* gold mode: tiles have no xs.* channels */
    xs_farm_tile_t *tiles; /* borrowed for the farm's life */
    int n_tiles;
} xs_farm_opts_t;

/* What each backend implements; a backend's farm struct starts with an xs_farm_t. */
typedef struct xs_farm_ops {
    const char *name;
    int (*start)(const xs_farm_opts_t *opts, const xs_farm_cbs_t *cbs, void *ctx, xs_farm_t **out);
    void (*stop)(xs_farm_t *f);
    int (*workers)(const xs_farm_t *f);
    /* Optional (NULL: the backend cannot drain, and a drain does not wait for it). */
    void (*drain)(xs_farm_t *f);
    int (*busy)(const xs_farm_t *f);
} xs_farm_ops_t;

struct xs_farm {
    const xs_farm_ops_t *ops;
};

/* Starts the farm of opts->cfg->backend. If no tile is queued, all_done and closed follow
 * from the loop. Returns 0 or a negative libuv code (nothing started, no callback then). */
int xs_farm_start(const xs_farm_opts_t *opts, const xs_farm_cbs_t *cbs, void *ctx, xs_farm_t **out);

/* Ends every attempt; tiles being rendered go back to queued. closed follows. NULL is fine. */
void xs_farm_stop(xs_farm_t *f);

/* Worker processes (local) or array tasks (Slurm) running now. */
int xs_farm_workers(const xs_farm_t *f);

/* The daemon drains before it stops (daemon.h): the farm hands out no more tiles and lets its
 * idle workers go, while the attempts under way run to their end and report as usual. When
 * the last tile is done all_done follows as always. Local backend only; a no-op for the
 * others. NULL is fine. */
void xs_farm_drain(xs_farm_t *f);

/* Attempts under way now that a drain waits for (0 for backends that cannot drain). */
int xs_farm_busy(const xs_farm_t *f);

#endif
