/*
 * One job's run: the state machine that carries a job from queued through prepass, tiling,
 * rendering and stitching to done or failed, persisting every step in the store and
 * publishing it as events.
 *
 * The scheduler (scheduler.c) starts a run when the job gets a slot and halts it for cancel,
 * pause and shutdown; the run reports back when it ends by itself (done, failed) and when its
 * last async operation has finished (only then is it freed). Starting is idempotent over
 * what is on disk and in the store, which is what makes recovery after kill -9 and resume
 * after pause the same code path: a missing job folder is rebuilt from the stored job, maps
 * already made are kept, stored tiles are kept, and stored tiles whose files are sound are
 * done (never rendered again) while done tiles whose files are unsound are queued again.
 *
 * Invariants: a run never acts on a result once halted (its callbacks only count down), the
 * store's tile states follow the farm's (the farm's in-memory table is written through on
 * every change), and the run is freed only when no process, thread-pool task or farm of it
 * is left.
 */
#ifndef XS_DAEMON_JOBS_H
#define XS_DAEMON_JOBS_H

#include <cjson/cJSON.h>
#include <stdbool.h>
#include <stdint.h>

#include "daemon/daemon.h"
#include "daemon/farm.h"
#include "daemon/prepass.h"
#include "proto/error.h"
#include "proto/job.h"
#include "proto/xsmap.h"

typedef enum xs_run_phase {
    XS_RUN_PREPARING, /* job folder checked or rebuilt */
    XS_RUN_PREPASS,
    XS_RUN_TILING,
    XS_RUN_CHECKING, /* tiles on disk validated */
    XS_RUN_RENDERING,
    XS_RUN_STITCHING,
    XS_RUN_ENDED,
} xs_run_phase_t;

typedef struct xs_run {
    struct xs_run *next; /* the scheduler's list */
    xs_daemon_t *d;
    int64_t id;
    char pub[XS_STORE_PUBLIC_ID_MAX];
    char *dir;
    xs_sampling_t sampling;
    int width, height;
    xs_run_phase_t phase;
    int pending; /* async operations outstanding */
    bool halted; /* stopped from outside: results are ignored */
    bool ended;  /* reached done or failed by itself */
    xs_prepass_t *prepass;
    xs_farm_t *farm;
    xs_farm_tile_t *tiles;
    int n_tiles;
    int64_t samples_done, samples_total;
    double t_render;           /* when rendering (re)started, for the rate */
    int64_t samples_at_render; /* samples_done then */
    double wall_render;        /* seconds spent rendering in this run */
} xs_run_t;

/* Starts a run for a job in queued, prepass, rendering or stitching (queued moves on). */
int xs_run_start(xs_daemon_t *d, int64_t id, xs_run_t **out, xs_error_t *err);

/* Stops everything the run does (workers killed at once, their tiles queued again). The
 * store's job state is the caller's to set. */
void xs_run_halt(xs_run_t *r);

/* Live worker processes of the run. */
int xs_run_workers(const xs_run_t *r);

/* The daemon drains (daemon.h): the run's farm hands out no more tiles; a run that reaches
 * rendering later starts no farm at all. Steps in flight (prepass, tiling, tile checks,
 * stitching, attempts under way) go on. */
void xs_run_drain(xs_run_t *r);

/* Does the run still have work under way that a drain waits for? False once it is halted or
 * ended, or rendering with no attempt under way. */
bool xs_run_busy(const xs_run_t *r);

/* The API's job object for j; run (may be NULL) adds the live fields; event, when not NULL,
 * is put first as "event" (the form of /events lines). */
cJSON *xs_job_json(const xs_store_job_t *j, const xs_run_t *run, const char *event);

/* The live fields of a job object, taken from its run on the loop thread (run NULL: none), so
 * that the object itself can be built later in the thread pool with xs_job_json_live. */
typedef struct xs_job_live {
    double samples_per_second; /* 0 unless rendering */
    int workers;
} xs_job_live_t;
void xs_job_live(const xs_run_t *run, double now, xs_job_live_t *out);
/* xs_job_json from a snapshot (live NULL: no run); thread-pool safe. */
cJSON *xs_job_json_live(const xs_store_job_t *j, const xs_job_live_t *live, const char *event);

/* Publishes the job's current state to its event subscribers (reads the store). */
void xs_jobs_publish_state(xs_daemon_t *d, int64_t id);

/* The job limits the config implies. */
void xs_jobs_limits(const xs_config_t *cfg, xs_job_limits_t *lim);

/* Thread-pool safe: creates the job folder (with logs/ and tiles/) and writes scene.json,
 * render.json and job.json atomically. */
int xs_jobs_write_folder(const char *dir, const xs_job_t *job, const char *job_json,
                         xs_error_t *err);

#endif
