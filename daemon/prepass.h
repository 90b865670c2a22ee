/*
 * A job's XS-map prepass, run as a child process (`xsworker prepass`), never in the daemon,
 * with a cache so that a scene seen before costs nothing and a scene whose medium changed
 * costs only the X-map.
 *
 * jobs.c starts it when a job enters the prepass state (not for gold). Steps: (1) in the
 * thread pool, keep DIR/maps.exr if it already belongs to this scene; else look up
 * STATE/cache/<key>.exr, key = the scene's geometry, camera (with film) and lights hashes
 * (proto/scene.h); an entry made for this exact scene (its xs.hash_scene, its cost model
 * XS_COST_MODEL, and for xs-adaptive its pilot variance with the same pilot spp) is copied as
 * the job's maps. (2) Otherwise spawn `xsworker prepass DIR/scene.json -o DIR/maps.exr
 * --threads W` (W = the job's workers: the prepass has the job's cores, and its maps are the
 * same bits on any number of them), with `--reuse-depth ENTRY` when an entry exists (same
 * geometry and camera: only the medium differs, or the entry predates the cost model, so the
 * depth buffer and snapshot are reused) and `--pilot-spp max(min_spp, 2)` for xs-adaptive; its
 * output goes to logs/prepass.log. (3) In the thread pool, copy the new maps into the cache
 * (atomically).
 *
 * Prepasses of the same cache key never trace the geometry twice at once: one that would run
 * afresh while another of its key is running afresh (the frames of a medium sweep, started
 * together when max-jobs > 1) waits for that one to finish, then plans again and finds its
 * depth buffer in the cache. Counted in /metrics: xsfarm_prepass_depth_traced_total (runs
 * that intersected the geometry), _reused_total (runs on a cached depth buffer) and
 * xsfarm_prepass_cached_total (maps taken whole from the job folder or the cache).
 *
 * Invariant: the callback runs exactly once, after every process and thread-pool task of the
 * prepass has finished, with 0 (DIR/maps.exr is complete and made for this scene), a
 * negative code and a message, or UV_ECANCELED after xs_prepass_stop.
 */
#ifndef XS_DAEMON_PREPASS_H
#define XS_DAEMON_PREPASS_H

#include <stdint.h>
#include <uv.h>

#include "daemon/config.h"
#include "daemon/joblog.h"
#include "daemon/metrics.h"
#include "proto/xsmap.h"

typedef struct xs_prepass xs_prepass_t;

/* cached: the maps came from the job folder or the cache without running anything. */
typedef void (*xs_prepass_cb)(void *ctx, int rc, const char *error, bool cached);

typedef struct xs_prepass_opts {
    uv_loop_t *loop;
    const xs_config_t *cfg;
    xs_joblog_t *log;
    int64_t job_id;
    const char *job_dir;   /* copied */
    const char *cache_dir; /* copied */
    xs_mode_t mode;
    int min_spp, max_spp;
    xs_metrics_t *metrics; /* may be NULL; counters bumped on the loop thread */
} xs_prepass_opts_t;

int xs_prepass_start(const xs_prepass_opts_t *opts, xs_prepass_cb cb, void *ctx,
                     xs_prepass_t **out);

/* Kills the child if one runs; the callback follows with UV_ECANCELED. */
void xs_prepass_stop(xs_prepass_t *p);

#endif
