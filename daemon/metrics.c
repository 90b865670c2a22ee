/*
 * Counters and the Prometheus text page (see metrics.h). The request-duration histogram has
 * fixed buckets from 0.5 ms to 10 s; the page writes them cumulatively, as the format wants,
 * with the +Inf bucket equal to the count.
 */
#include "daemon/metrics.h"

#include <math.h>
#include <string.h>

static const double bucket_bounds[XS_METRICS_N_BUCKETS] = {
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 10.0};

void xs_metrics_init(xs_metrics_t *m)
{
    memset(m, 0, sizeof *m);
    for (int i = 0; i < XS_METRICS_RATE_SLOTS; i++)
        m->rate_second[i] = -1;
}

void xs_metrics_observe_request(xs_metrics_t *m, const char *route, int status, double seconds)
{
    int i;
    for (i = 0; i < m->n_requests; i++)
        if (m->requests[i].status == status && !strcmp(m->requests[i].route, route))
            break;
    if (i == m->n_requests && m->n_requests < XS_METRICS_MAX_SERIES) {
        m->requests[i].route = route;
        m->requests[i].status = status;
        m->requests[i].count = 0;
        m->n_requests++;
    }
    if (i < m->n_requests)
        m->requests[i].count++;
    for (int b = 0; b < XS_METRICS_N_BUCKETS; b++)
        if (seconds <= bucket_bounds[b]) {
            m->buckets[b]++;
            break;
        }
    m->duration_count++;
    m->duration_sum += seconds;
}

void xs_metrics_add_samples(xs_metrics_t *m, uint64_t samples, double now)
{
    m->samples_rendered_total += samples;
    int64_t sec = (int64_t)floor(now);
    int slot = (int)(sec % XS_METRICS_RATE_SLOTS);
    if (m->rate_second[slot] != sec) {
        m->rate_second[slot] = sec;
        m->rate_samples[slot] = 0;
    }
    m->rate_samples[slot] += samples;
}

double xs_metrics_samples_per_second(const xs_metrics_t *m, double now)
{
    int64_t sec = (int64_t)floor(now);
    uint64_t sum = 0;
    for (int i = 0; i < XS_METRICS_RATE_SLOTS; i++)
        if (m->rate_second[i] >= 0 && sec - m->rate_second[i] < XS_METRICS_RATE_SLOTS)
            sum += m->rate_samples[i];
    return (double)sum / XS_METRICS_RATE_SLOTS;
}

static int family(xs_buf_t *out, const char *name, const char *type, const char *help)
{
    return xs_buf_printf(out, "# HELP %s %s\n# TYPE %s %s\n", name, help, name, type);
}

int xs_metrics_render(const xs_metrics_t *m, const xs_metrics_gauges_t *g, double now,
                      xs_buf_t *out)
{
    int rc = 0;
    rc |= family(out, "xsfarm_jobs", "gauge", "Jobs in the store by state.");
    for (int s = 0; s < XS_STORE_JOB_N_STATES; s++)
        rc |= xs_buf_printf(out, "xsfarm_jobs{state=\"%s\"} %lld\n", xs_job_state_name(s),
                            (long long)g->jobs[s]);
    rc |= family(out, "xsfarm_queue_length", "gauge", "Jobs waiting to start (state queued).");
    rc |= xs_buf_printf(out, "xsfarm_queue_length %lld\n", (long long)g->jobs[XS_STORE_JOB_QUEUED]);
    rc |= family(out, "xsfarm_tiles_rendered_total", "counter",
                 "Tiles workers finished since the daemon started.");
    rc |= xs_buf_printf(out, "xsfarm_tiles_rendered_total %llu\n",
                        (unsigned long long)m->tiles_rendered_total);
    rc |= family(out, "xsfarm_tile_failures_total", "counter",
                 "Tile attempts that failed (worker error, crash or timeout).");
    rc |= xs_buf_printf(out, "xsfarm_tile_failures_total %llu\n",
                        (unsigned long long)m->tiles_failed_total);
    rc |= family(out, "xsfarm_worker_restarts_total", "counter",
                 "Worker processes that died or were killed and replaced.");
    rc |= xs_buf_printf(out, "xsfarm_worker_restarts_total %llu\n",
                        (unsigned long long)m->worker_restarts_total);
    rc |= family(out, "xsfarm_samples_rendered_total", "counter", "Samples in finished tiles.");
    rc |= xs_buf_printf(out, "xsfarm_samples_rendered_total %llu\n",
                        (unsigned long long)m->samples_rendered_total);
    rc |= family(out, "xsfarm_samples_per_second", "gauge",
                 "Samples per second over the last 10 seconds.");
    rc |= xs_buf_printf(out, "xsfarm_samples_per_second %.3f\n",
                        xs_metrics_samples_per_second(m, now));
    rc |= family(out, "xsfarm_jobs_submitted_total", "counter", "Jobs accepted (201).");
    rc |= xs_buf_printf(out, "xsfarm_jobs_submitted_total %llu\n",
                        (unsigned long long)m->jobs_submitted_total);
    rc |= family(out, "xsfarm_batches_submitted_total", "counter", "Batches accepted (201).");
    rc |= xs_buf_printf(out, "xsfarm_batches_submitted_total %llu\n",
                        (unsigned long long)m->batches_submitted_total);
    rc |= family(out, "xsfarm_prepass_depth_traced_total", "counter",
                 "Prepass runs that intersected the geometry (depth buffer and snapshot).");
    rc |= xs_buf_printf(out, "xsfarm_prepass_depth_traced_total %llu\n",
                        (unsigned long long)m->prepass_depth_traced_total);
    rc |= family(out, "xsfarm_prepass_depth_reused_total", "counter",
                 "Prepass runs that reused a cached depth buffer (only the media changed).");
    rc |= xs_buf_printf(out, "xsfarm_prepass_depth_reused_total %llu\n",
                        (unsigned long long)m->prepass_depth_reused_total);
    rc |= family(out, "xsfarm_prepass_cached_total", "counter",
                 "Prepasses answered whole from the job folder or the cache (nothing ran).");
    rc |= xs_buf_printf(out, "xsfarm_prepass_cached_total %llu\n",
                        (unsigned long long)m->prepass_cached_total);
    rc |= family(out, "xsfarm_store_pool_reads_total", "counter",
                 "Store reads done in the thread pool on the read connection (batch answers).");
    rc |= xs_buf_printf(out, "xsfarm_store_pool_reads_total %llu\n",
                        (unsigned long long)m->store_pool_reads_total);
    rc |= family(out, "xsfarm_workers", "gauge", "Live worker processes.");
    rc |= xs_buf_printf(out, "xsfarm_workers %d\n", g->workers);
    rc |= family(out, "xsfarm_http_connections", "gauge", "Open HTTP connections.");
    rc |= xs_buf_printf(out, "xsfarm_http_connections %d\n", g->connections);
    rc |= family(out, "xsfarm_loop_lag_turns_total", "counter",
                 "Event-loop turns that ran callbacks longer than the lag limit.");
    rc |= xs_buf_printf(out, "xsfarm_loop_lag_turns_total %llu\n",
                        (unsigned long long)g->loop_lag_turns);
    rc |= family(out, "xsfarm_uptime_seconds", "gauge", "Seconds since the daemon started.");
    rc |= xs_buf_printf(out, "xsfarm_uptime_seconds %.3f\n", g->uptime);
    rc |= family(out, "xsfarm_http_requests_total", "counter",
                 "HTTP requests answered, by route pattern and status.");
    for (int i = 0; i < m->n_requests; i++)
        rc |= xs_buf_printf(out, "xsfarm_http_requests_total{route=\"%s\",status=\"%d\"} %llu\n",
                            m->requests[i].route, m->requests[i].status,
                            (unsigned long long)m->requests[i].count);
    rc |= family(out, "xsfarm_http_request_duration_seconds", "histogram",
                 "Time from a complete request to its answer being queued.");
    uint64_t cum = 0;
    for (int b = 0; b < XS_METRICS_N_BUCKETS; b++) {
        cum += m->buckets[b];
        rc |= xs_buf_printf(out, "xsfarm_http_request_duration_seconds_bucket{le=\"%g\"} %llu\n",
                            bucket_bounds[b], (unsigned long long)cum);
    }
    rc |= xs_buf_printf(out, "xsfarm_http_request_duration_seconds_bucket{le=\"+Inf\"} %llu\n",
                        (unsigned long long)m->duration_count);
    rc |= xs_buf_printf(out, "xsfarm_http_request_duration_seconds_sum %.6f\n", m->duration_sum);
    rc |= xs_buf_printf(out, "xsfarm_http_request_duration_seconds_count %llu\n",
                        (unsigned long long)m->duration_count);
    return rc ? XS_ENOMEM : 0;
}
