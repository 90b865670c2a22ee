/*
 * The daemon as a whole: the one context every part of xsd reaches through, and its life from
 * start to a clean exit. main.c calls xs_daemon_run with a loaded config; everything else
 * gets the xs_daemon_t * from its caller.
 *
 * Start: open the state folder and the store, recover unfinished jobs, start listening, run
 * the loop. SIGTERM or SIGINT: stop accepting (new requests get 503, the listeners close),
 * stop every running job's workers and prepass at once (SIGKILL: their tiles stay queued in
 * the store, and the job is resumed, keeping finished tiles, by the next xsd on this state
 * folder), end every stream, let queued log writes and thread-pool tasks finish, close every
 * handle, close the store and return 0. Nothing is freed while a callback may still use it:
 * the loop runs until its last handle has closed.
 *
 * Drain (drain-seconds N > 0): the first SIGTERM or SIGINT stops at once only when nothing is
 * under way; otherwise xsd drains first. New work is refused (POST /v1/jobs and /v1/batches
 * answer 503 with Retry-After), no job starts and no tile is handed out, while the attempts
 * under way (and a prepass, tiling or stitching in flight) run to their end and are stored as
 * usual; every other request is still served and /v1/health says "draining". When nothing is
 * under way any more, or after N seconds, the shutdown above follows (what still runs at the
 * deadline is killed, as without a drain, and resumed by the next start). A second signal
 * during the drain gives it up and shuts down at once.
 */
#ifndef XS_DAEMON_DAEMON_H
#define XS_DAEMON_DAEMON_H

#include <stdbool.h>
#include <stdint.h>
#include <uv.h>

#include "daemon/config.h"
#include "daemon/events.h"
#include "daemon/joblog.h"
#include "daemon/looplag.h"
#include "daemon/metrics.h"
#include "daemon/serialq.h"
#include "daemon/server.h"
#include "daemon/store.h"

typedef struct xs_sched xs_sched_t;

typedef struct xs_daemon {
    uv_loop_t *loop;
    const xs_config_t *cfg;
    xs_store_t *store;        /* the loop thread's connection */
    xs_store_t *store_insert; /* the thread pool's, for job inserts (submit.c) */
    struct xs_readq *readq;   /* the thread pool's read-only connection (readq.h) */
    xs_serialq_t insertq;     /* submit.c: work for store_insert, one at a time, in order */
    xs_server_t *server;
    xs_joblog_t *log;
    xs_events_t *events;
    xs_sched_t *sched;
    xs_metrics_t metrics;
    xs_looplag_t lag;
    uv_signal_t sig_term, sig_int;
    bool signals_open;
    char *jobs_dir;  /* STATE/jobs */
    char *cache_dir; /* STATE/cache */
    double t_start;
    bool stopping;
    bool draining;         /* see Drain above */
    double drain_deadline; /* xs_now() at which the drain gives up */
    uv_timer_t drain_timer;
    bool drain_timer_open;
    int submits_in_flight;
} xs_daemon_t;

/* Runs the daemon until SIGTERM/SIGINT; returns the process exit code. */
int xs_daemon_run(const xs_config_t *cfg);

/* Begins the shutdown described above (also what the signals call). */
void xs_daemon_shutdown(xs_daemon_t *d);

/* Begins the drain described above (a second call, or drain-seconds 0, shuts down). */
void xs_daemon_drain(xs_daemon_t *d);

/* Seconds left before the drain's deadline, 0 when not draining. */
double xs_daemon_drain_left(const xs_daemon_t *d);

/* Wall-clock seconds since the epoch. */
double xs_now(void);

/* STATE/jobs/<public id> into buf. */
void xs_daemon_job_dir(const xs_daemon_t *d, int64_t id, char *buf, size_t n);

#endif
