/*
 * The numbers behind GET /metrics, and their Prometheus text exposition (format 0.0.4).
 *
 * The farm and the server bump counters here as things happen (a tile done, a worker
 * restarted, a request answered); gauges that the store already knows (jobs by state, the
 * queue length) are passed in when the page is rendered, so they can never disagree with
 * GET /v1/jobs. Everything runs on the loop thread; no locks.
 *
 * Invariant: counters only grow during a daemon's life (they restart from 0 with the
 * process, as Prometheus expects of counters), and every series rendered carries a HELP and
 * a TYPE line before its samples.
 */
#ifndef XS_DAEMON_METRICS_H
#define XS_DAEMON_METRICS_H

#include <stdint.h>

#include "daemon/store.h"
#include "proto/buf.h"

#define XS_METRICS_MAX_SERIES 256
#define XS_METRICS_N_BUCKETS 12
#define XS_METRICS_RATE_SLOTS 10 /* one-second slots for samples per second */

typedef struct xs_metrics {
    uint64_t tiles_rendered_total;
    uint64_t tiles_failed_total;
    uint64_t worker_restarts_total;
    uint64_t samples_rendered_total;
    uint64_t jobs_submitted_total;
    uint64_t batches_submitted_total;
    uint64_t prepass_depth_traced_total; /* prepass runs that intersected the geometry */
    uint64_t prepass_depth_reused_total; /* prepass runs on a cached depth buffer */
    uint64_t prepass_cached_total;       /* maps taken whole from the folder or the cache */
    uint64_t store_pool_reads_total;     /* reads done on the pool's read connection (readq.c) */
    struct {
        const char *route; /* static string */
        int status;
        uint64_t count;
    } requests[XS_METRICS_MAX_SERIES];
    int n_requests;
    uint64_t buckets[XS_METRICS_N_BUCKETS]; /* cumulative counts are built when rendering */
    uint64_t duration_count;
    double duration_sum;
    /* Samples per second over the last XS_METRICS_RATE_SLOTS seconds. */
    uint64_t rate_samples[XS_METRICS_RATE_SLOTS];
    int64_t rate_second[XS_METRICS_RATE_SLOTS];
} xs_metrics_t;

/* What the renderer needs besides the counters. */
typedef struct xs_metrics_gauges {
    int64_t jobs[XS_STORE_JOB_N_STATES];
    int workers;     /* live worker processes */
    int connections; /* open HTTP connections */
    double uptime;   /* seconds */
    uint64_t loop_lag_turns;
} xs_metrics_gauges_t;

void xs_metrics_init(xs_metrics_t *m);

/* One answered request. */
void xs_metrics_observe_request(xs_metrics_t *m, const char *route, int status, double seconds);

/* Samples finished at wall-clock time now (seconds). */
void xs_metrics_add_samples(xs_metrics_t *m, uint64_t samples, double now);

/* Samples per second over the last few seconds. */
double xs_metrics_samples_per_second(const xs_metrics_t *m, double now);

/* Appends the exposition text. */
int xs_metrics_render(const xs_metrics_t *m, const xs_metrics_gauges_t *g, double now,
                      xs_buf_t *out);

#endif
