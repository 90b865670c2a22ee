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
 */
#ifndef XS_DAEMON_DAEMON_H
#define XS_DAEMON_DAEMON_H

#include <stdbool.h>
#include <stdint.h>
#include <uv.h>

#include "config.h"
#include "events.h"
#include "joblog.h"
#include "looplag.h"
#include "metrics.h"
#include "serialq.h"
#include "server.h"
#include "store.h"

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
    int submits_in_flight;
} xs_daemon_t;

/* Runs the daemon until SIGTERM/SIGINT; returns the process exit code. */
int xs_daemon_run(const xs_config_t *cfg);

/* Begins the shutdown described above (also what the signals call). */
void xs_daemon_shutdown(xs_daemon_t *d);

/* Wall-clock seconds since the epoch. */
double xs_now(void);

/* STATE/jobs/<public id> into buf. */
void xs_daemon_job_dir(const xs_daemon_t *d, int64_t id, char *buf, size_t n);

#endif
