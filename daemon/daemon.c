/*
 * The daemon's life (see daemon.h): set-up in dependency order, the loop, and a shutdown that
 * closes things in the reverse order while the loop keeps running their callbacks.
 */
#include "daemon/daemon.h"

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/time.h>

#include "daemon/isolation.h"
#include "daemon/persist_retry.h"
#include "daemon/readq.h"
#include "daemon/routes.h"
#include "daemon/scheduler.h"

double xs_now(void)
{
    struct timeval tv;
    gettimeofday(&tv, NULL);
    return (double)tv.tv_sec + (double)tv.tv_usec / 1e6;
}

void xs_daemon_job_dir(const xs_daemon_t *d, int64_t id, char *buf, size_t n)
{
    char pub[XS_STORE_PUBLIC_ID_MAX];
    xs_store_public_id(id, pub);
    snprintf(buf, n, "%s/%s", d->jobs_dir, pub);
}

static int mkdir_p(const char *path, mode_t mode)
{
    char buf[4096];
    snprintf(buf, sizeof buf, "%s", path);
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = 0;
        if (mkdir(buf, 0755) && errno != EEXIST)
            return -errno;
        *p = '/';
    }
    if (mkdir(buf, mode) && errno != EEXIST)
        return -errno;
    return 0;
}

static void on_signal(uv_signal_t *h, int signum)
{
    xs_daemon_t *d = h->data;
    fprintf(stderr, "xsd: %s received\n", strsignal(signum));
    xs_daemon_drain(d);
}

static void drain_timer_closed(uv_handle_t *h)
{
    xs_daemon_t *d = h->data;
    d->drain_timer_open = false;
}

/* Every 100 ms while draining: is everything under way finished, or the time up? */
static void on_drain_tick(uv_timer_t *t)
{
    xs_daemon_t *d = t->data;
    int busy = xs_sched_busy(d);
    if (!busy) {
        fprintf(stderr, "xsd: drained: nothing is under way any more\n");
        xs_daemon_shutdown(d);
    } else if (xs_now() >= d->drain_deadline) {
        fprintf(stderr,
                "xsd: the drain's %g s are up with %d jobs still working: their tiles are "
                "stopped and resumed by the next start\n",
                d->cfg->drain_seconds, busy);
        xs_daemon_shutdown(d);
    }
}

double xs_daemon_drain_left(const xs_daemon_t *d)
{
    if (!d->draining || d->stopping)
        return 0;
    double left = d->drain_deadline - xs_now();
    return left > 0 ? left : 0;
}

void xs_daemon_drain(xs_daemon_t *d)
{
    if (d->stopping)
        return;
    if (d->draining) {
        fprintf(stderr, "xsd: a second signal: the drain is given up\n");
        xs_daemon_shutdown(d);
        return;
    }
    int busy = xs_sched_busy(d);
    if (d->cfg->drain_seconds <= 0 || !busy) {
        xs_daemon_shutdown(d);
        return;
    }
    d->draining = true;
    d->drain_deadline = xs_now() + d->cfg->drain_seconds;
    fprintf(stderr,
            "xsd: draining: new jobs are refused, no tile is handed out, and the %d jobs at "
            "work may finish what they are doing within %g s (signal again to stop at once)\n",
            busy, d->cfg->drain_seconds);
    xs_sched_drain(d);
    uv_timer_init(d->loop, &d->drain_timer);
    d->drain_timer.data = d;
    d->drain_timer_open = true;
    uv_timer_start(&d->drain_timer, on_drain_tick, 100, 100);
}

void xs_daemon_shutdown(xs_daemon_t *d)
{
    if (d->stopping)
        return;
    d->stopping = true;
    if (d->drain_timer_open && !uv_is_closing((uv_handle_t *)&d->drain_timer))
        uv_close((uv_handle_t *)&d->drain_timer, drain_timer_closed);
    xs_persist_retry_close();
    fprintf(stderr, "xsd: shutting down: listeners closed, workers stopped (their tiles are "
                    "resumed by the next start)\n");
    xs_server_stop_listening(d->server);
    xs_sched_shutdown(d);
    xs_events_free(d->events);
    d->events = NULL;
    xs_server_close(d->server);
    d->server = NULL;
    xs_joblog_close(d->log); /* freed after the loop: workers may still be writing */
    xs_looplag_close(&d->lag);
    if (d->signals_open) {
        d->signals_open = false;
        uv_close((uv_handle_t *)&d->sig_term, NULL);
        uv_close((uv_handle_t *)&d->sig_int, NULL);
    }
}

int xs_daemon_run(const xs_config_t *cfg)
{
    xs_daemon_t dd = {0}, *d = &dd;
    uv_loop_t loop;
    xs_error_t err = {0};
    int rc, exit_code = 1;
    char path[4200];
    signal(SIGPIPE, SIG_IGN);
    if ((rc = uv_loop_init(&loop))) {
        fprintf(stderr, "xsd: cannot start the event loop: %s\n", uv_strerror(rc));
        return 1;
    }
    uv_loop_configure(&loop, UV_METRICS_IDLE_TIME);
    d->loop = &loop;
    xs_serialq_init(&d->insertq, &loop, &d->stopping);
    d->cfg = cfg;
    d->t_start = xs_now();
    xs_metrics_init(&d->metrics);

    /* Slurm tasks on other machines read and write the job folders: they live on the shared
     * slurm-dir when one is set. */
    bool shared = cfg->slurm_dir && !strcmp(cfg->backend, "slurm");
    snprintf(path, sizeof path, "%s/jobs", shared ? cfg->slurm_dir : cfg->state_dir);
    d->jobs_dir = strdup(path);
    snprintf(path, sizeof path, "%s/cache", cfg->state_dir);
    d->cache_dir = strdup(path);
    if (!d->jobs_dir || !d->cache_dir)
        goto out;
    if ((rc = mkdir_p(cfg->state_dir, 0700)) || (rc = mkdir_p(d->jobs_dir, 0755)) ||
        (rc = mkdir_p(d->cache_dir, 0755))) {
        fprintf(stderr, "xsd: --state: cannot create %s: %s\n", cfg->state_dir, strerror(-rc));
        goto out;
    }
    if ((rc = xs_isolation_prepare_state(cfg->state_dir, d->jobs_dir))) {
        fprintf(stderr, "xsd: --worker-user: cannot open %s to the workers: %s\n", cfg->state_dir,
                strerror(-rc));
        goto out;
    }
    if (xs_isolation_check_reach(cfg, cfg->state_dir, d->jobs_dir, &err)) {
        fprintf(stderr, "xsd: %s\n", err.message);
        goto out;
    }
    snprintf(path, sizeof path, "%s/xsd.db", cfg->state_dir);
    if (xs_store_open(path, &d->store, &err) || xs_store_open(path, &d->store_insert, &err) ||
        xs_readq_open(d, path, &err)) {
        fprintf(stderr, "xsd: --state: %s\n", err.message);
        goto out;
    }
    if (xs_events_new(&d->events) || xs_joblog_new(&loop, xs_events_log_tap, d->events, &d->log) ||
        xs_sched_new(d, &d->sched)) {
        fprintf(stderr, "xsd: out of memory\n");
        goto out;
    }
    if (xs_looplag_start(&d->lag, &loop, cfg->lag_ms))
        fprintf(stderr, "xsd: the loop-lag check could not start\n");
    /* Signals are watched before the socket exists: a SIGTERM from whoever saw it appear (a
     * service manager, a test) then waits for the loop and stops the daemon cleanly, instead of
     * killing it with the default action while it is still recovering its queue. */
    uv_signal_init(&loop, &d->sig_term);
    uv_signal_init(&loop, &d->sig_int);
    d->sig_term.data = d->sig_int.data = d;
    uv_signal_start(&d->sig_term, on_signal, SIGTERM);
    uv_signal_start(&d->sig_int, on_signal, SIGINT);
    d->signals_open = true;
    if (xs_server_start(&loop, cfg, xs_routes_dispatch, xs_routes_observe, d, &d->server, &err)) {
        fprintf(stderr, "xsd: %s\n", err.message);
        xs_looplag_close(&d->lag);
        goto out_loop;
    }
    if (xs_sched_recover(d, &err)) {
        fprintf(stderr, "xsd: recovery failed: %s\n", err.message);
        xs_daemon_shutdown(d);
        goto out_loop;
    }
    if (!cfg->quiet) {
        fprintf(stderr, "xsd: listening");
        if (cfg->socket_path)
            fprintf(stderr, " on unix:%s", cfg->socket_path);
        if (cfg->listen)
            fprintf(stderr, "%s tcp %s:%d%s", cfg->socket_path ? " and" : " on", cfg->listen_host,
                    xs_server_tcp_port(d->server),
                    cfg->token ? " (bearer token required)" : " (no token: loopback only)");
        fprintf(stderr, "; state %s; %d workers per job (%s); scene root %s", cfg->state_dir,
                cfg->workers, cfg->worker_path, cfg->scene_root);
        if (!strcmp(cfg->backend, "slurm"))
            fprintf(stderr, "; backend slurm, job folders in %s", d->jobs_dir);
        fputc('\n', stderr);
    }
    exit_code = 0;
out_loop:
    if (exit_code) {
        /* Start-up failed after the loop had handles: close them and let them finish. */
        xs_sched_shutdown(d);
        xs_events_free(d->events);
        d->events = NULL;
        xs_server_close(d->server);
        d->server = NULL;
        xs_joblog_close(d->log);
        if (d->signals_open) {
            d->signals_open = false;
            uv_close((uv_handle_t *)&d->sig_term, NULL);
            uv_close((uv_handle_t *)&d->sig_int, NULL);
        }
    }
    uv_run(&loop, UV_RUN_DEFAULT);
    if (!exit_code)
        fprintf(stderr, "xsd: stopped\n");
out:
    xs_events_free(d->events);
    xs_joblog_close(d->log);
    if (d->sched) {
        xs_sched_shutdown(d);
        uv_run(&loop, UV_RUN_DEFAULT);
    }
    xs_joblog_free(d->log);
    d->log = NULL;
    uv_run(&loop, UV_RUN_DEFAULT); /* nothing left but the log's own last writes, if any */
    xs_sched_free(d->sched);
    xs_readq_free(d);
    xs_store_close(d->store_insert);
    xs_store_close(d->store);
    if (uv_loop_close(&loop) == UV_EBUSY)
        fprintf(stderr, "xsd: warning: handles still open at exit\n");
    free(d->jobs_dir);
    free(d->cache_dir);
    return exit_code;
}
