/*
 * Local workers for one job (see farm_local.h). Each worker is a child (child.c) plus a timer
 * that bounds how long it may take to become ready or to finish its tile. The farm struct
 * owns one more timer, used only to close asynchronously: the farm is freed, and `closed`
 * called, from that timer's close callback once every worker struct is gone.
 */
#include "daemon/farm_local.h"

#include <cjson/cJSON.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "daemon/child.h"
#include "daemon/store.h"
#include "daemon/tile_timeout.h"
#include "proto/buf.h"

typedef struct worker {
    struct worker *next;
    struct local_farm *farm;
    xs_child_t *child;
    uv_timer_t timer;
    int pid;
    int tile;     /* assigned tile, -1 when idle */
    int log_tile; /* where its stderr goes */
    bool ready, exited, released;
    double timeout; /* seconds the current tile was given */
    char last_err[512];
    char kill_reason[256];
} worker_t;

typedef struct local_farm {
    xs_farm_t base; /* first: farm.h's handle */
    xs_farm_opts_t o;
    char *dir;
    xs_farm_cbs_t cbs;
    void *ctx;
    worker_t *workers;
    int n_live;  /* processes not yet exited */
    int n_alloc; /* worker structs not yet freed */
    int startup_failures;
    bool stopping, released, closing, all_done_sent;
    bool draining; /* no more tiles are handed out (xs_farm_drain) */
    uv_timer_t defer;
} local_farm_t;

static void dispatch(local_farm_t *f);
static void local_stop(local_farm_t *f);

static void farm_on_closed(uv_handle_t *h)
{
    local_farm_t *f = h->data;
    void (*cb)(void *) = f->cbs.closed;
    void *ctx = f->ctx;
    free(f->dir);
    free(f);
    if (cb)
        cb(ctx);
}

static void farm_maybe_close(local_farm_t *f)
{
    if (f->closing || f->n_alloc || !(f->stopping || f->released))
        return;
    f->closing = true;
    uv_close((uv_handle_t *)&f->defer, farm_on_closed);
}

static void worker_on_timer_closed(uv_handle_t *h)
{
    worker_t *w = h->data;
    local_farm_t *f = w->farm;
    for (worker_t **p = &f->workers; *p; p = &(*p)->next)
        if (*p == w) {
            *p = w->next;
            break;
        }
    free(w);
    f->n_alloc--;
    farm_maybe_close(f);
}

static void wlog(worker_t *w, int tile, const char *data, size_t len)
{
    local_farm_t *f = w->farm;
    xs_joblog_append(f->o.log, f->o.job_id, f->dir, tile < 0 ? XS_JOBLOG_WORKERS : tile, data, len);
}

static void wlogf(worker_t *w, int tile, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void wlogf(worker_t *w, int tile, const char *fmt, ...)
{
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (n > 0)
        wlog(w, tile, buf, (size_t)n < sizeof buf ? (size_t)n : sizeof buf - 1);
}

static void on_timeout(uv_timer_t *t)
{
    worker_t *w = t->data;
    if (w->exited)
        return;
    const xs_config_t *cfg = w->farm->o.cfg;
    if (w->tile >= 0)
        snprintf(w->kill_reason, sizeof w->kill_reason,
                 "tile %d did not finish within the tile timeout of %.3g s", w->tile, w->timeout);
    else
        snprintf(w->kill_reason, sizeof w->kill_reason,
                 "the worker did not become ready within %g s", cfg->worker_start_timeout);
    xs_child_kill(w->child, SIGKILL);
}

/* An attempt of tile t failed with msg. */
static void fail_tile(local_farm_t *f, int t, const char *msg)
{
    xs_farm_tile_t *tile = &f->o.tiles[t];
    bool final = tile->attempts >= f->o.cfg->tile_attempts;
    tile->state = final ? XS_STORE_TILE_FAILED : XS_STORE_TILE_QUEUED;
    if (f->cbs.tile_failed)
        f->cbs.tile_failed(f->ctx, t, msg, final);
    if (final)
        local_stop(f);
}

static void assign(local_farm_t *f, worker_t *w, int t)
{
    xs_farm_tile_t *tile = &f->o.tiles[t];
    tile->attempts++;
    tile->state = XS_STORE_TILE_RENDERING;
    w->tile = t;
    w->log_tile = t;
    xs_tile_timeout_t tt;
    xs_tile_timeout(f->o.cfg, f->o.tiles, f->o.n_tiles, t, &tt);
    w->timeout = tt.seconds;
    char why[300];
    xs_tile_timeout_describe(&tt, why, sizeof why);
    wlogf(w, t,
          "== tile %d (attempt %d) ==\nxsd: worker pid %d, rect [%d,%d)x[%d,%d), timeout %s\n", t,
          tile->attempts, w->pid, tile->x0, tile->x1, tile->y0, tile->y1, why);
    char line[256];
    int n = snprintf(line, sizeof line, "{\"tile\":%d,\"rect\":[%d,%d,%d,%d],\"attempt\":%d}\n", t,
                     tile->x0, tile->y0, tile->x1, tile->y1, tile->attempts);
    uv_timer_start(&w->timer, on_timeout, (uint64_t)ceil(tt.seconds * 1000), 0);
    if (f->cbs.tile_started)
        f->cbs.tile_started(f->ctx, t, w->pid);
    if (xs_child_write(w->child, line, (size_t)n)) {
        snprintf(w->kill_reason, sizeof w->kill_reason, "could not send tile %d to the worker", t);
        xs_child_kill(w->child, SIGKILL);
    }
}

static void on_stdout(xs_child_t *c, void *arg, const char *line, size_t len)
{
    (void)c;
    (void)len;
    worker_t *w = arg;
    local_farm_t *f = w->farm;
    cJSON *j = cJSON_Parse(line);
    const cJSON *ev = j ? cJSON_GetObjectItemCaseSensitive(j, "event") : NULL;
    if (!cJSON_IsString(ev)) {
        wlogf(w, w->log_tile, "xsd: unexpected worker output: %.300s\n", line);
        cJSON_Delete(j);
        return;
    }
    const cJSON *jt = cJSON_GetObjectItemCaseSensitive(j, "tile");
    int t = cJSON_IsNumber(jt) ? (int)jt->valuedouble : -1;
    if (!strcmp(ev->valuestring, "ready")) {
        w->ready = true;
        f->startup_failures = 0;
        uv_timer_stop(&w->timer);
        dispatch(f);
    } else if (!strcmp(ev->valuestring, "done") && t >= 0 && t == w->tile) {
        const cJSON *js = cJSON_GetObjectItemCaseSensitive(j, "samples");
        const cJSON *jsec = cJSON_GetObjectItemCaseSensitive(j, "seconds");
        xs_farm_tile_t *tile = &f->o.tiles[t];
        tile->state = XS_STORE_TILE_DONE;
        tile->samples = cJSON_IsNumber(js) ? (int64_t)js->valuedouble : 0;
        tile->seconds = cJSON_IsNumber(jsec) ? jsec->valuedouble : 0;
        w->tile = -1;
        uv_timer_stop(&w->timer);
        if (f->cbs.tile_done)
            f->cbs.tile_done(f->ctx, t, tile->samples, tile->seconds);
        dispatch(f);
    } else if (!strcmp(ev->valuestring, "error") && t >= 0 && t == w->tile) {
        const cJSON *jm = cJSON_GetObjectItemCaseSensitive(j, "message");
        char msg[700];
        snprintf(msg, sizeof msg, "tile %d: %s", t,
                 cJSON_IsString(jm) ? jm->valuestring : "the worker reported an error");
        w->tile = -1;
        uv_timer_stop(&w->timer);
        wlogf(w, t, "xsd: %s\n", msg);
        fail_tile(f, t, msg);
        dispatch(f);
    } else {
        wlogf(w, w->log_tile, "xsd: ignored worker event: %.300s\n", line);
    }
    cJSON_Delete(j);
}

static void on_stderr(xs_child_t *c, void *arg, const char *line, size_t len)
{
    (void)c;
    worker_t *w = arg;
    /* The worker announces each tile on stderr ("xsworker[P]: tile N attempt A: ..."); from
     * that line on, its output belongs to tile N. */
    const char *m = strstr(line, "]: tile ");
    int t, a;
    if (m && sscanf(m, "]: tile %d attempt %d:", &t, &a) == 2 && t >= 0 && t < w->farm->o.n_tiles)
        w->log_tile = t;
    if (len) {
        snprintf(w->last_err, sizeof w->last_err, "%.*s", (int)len, line);
    }
    xs_buf_t b = XS_BUF_INIT;
    if (!xs_buf_append(&b, line, len) && !xs_buf_append(&b, "\n", 1))
        wlog(w, w->log_tile, b.data, b.len);
    xs_buf_free(&b);
}

static void describe_exit(char *buf, size_t n, int64_t status, int sig)
{
    if (sig)
        snprintf(buf, n, "was killed by signal %d (%s)", sig, strsignal(sig));
    else
        snprintf(buf, n, "exited with status %lld", (long long)status);
}

static void on_exit_child(xs_child_t *c, void *arg, int64_t status, int sig)
{
    (void)c;
    worker_t *w = arg;
    local_farm_t *f = w->farm;
    w->exited = true;
    w->child = NULL;
    f->n_live--;
    uv_timer_stop(&w->timer);
    if (!(f->stopping || w->released)) {
        char how[160], why[1400];
        describe_exit(how, sizeof how, status, sig);
        if (w->kill_reason[0])
            snprintf(why, sizeof why, "%s (the worker was killed)", w->kill_reason);
        else if (w->tile >= 0)
            snprintf(why, sizeof why, "worker %d %s while rendering tile %d%s%s", w->pid, how,
                     w->tile, w->last_err[0] ? ": " : "", w->last_err);
        else
            snprintf(why, sizeof why, "worker %d %s before it was ready%s%s", w->pid, how,
                     w->last_err[0] ? ": " : "", w->last_err);
        wlogf(w, w->tile >= 0 ? w->tile : w->log_tile, "xsd: %s\n", why);
        fprintf(stderr, "xsd: job %lld: %s\n", (long long)f->o.job_id, why);
        if (f->cbs.worker_restarted)
            f->cbs.worker_restarted(f->ctx, w->pid, why);
        if (w->tile >= 0) {
            int t = w->tile;
            w->tile = -1;
            fail_tile(f, t, why);
        } else if (!w->ready && ++f->startup_failures >= f->o.cfg->tile_attempts) {
            if (f->cbs.broken)
                f->cbs.broken(f->ctx, why);
            local_stop(f);
        }
    }
    uv_close((uv_handle_t *)&w->timer, worker_on_timer_closed);
    dispatch(f);
}

static int spawn_worker(local_farm_t *f)
{
    worker_t *w = calloc(1, sizeof *w);
    if (!w)
        return UV_ENOMEM;
    w->farm = f;
    w->tile = w->log_tile = -1;
    const xs_config_t *cfg = f->o.cfg;
    char *args[] = {cfg->worker_path, "serve",     "--job", f->dir, "--scene-root",
                    cfg->scene_root,  "--threads", "1",     NULL};
    xs_child_cbs_t cbs = {.on_stdout = on_stdout, .on_stderr = on_stderr, .on_exit = on_exit_child};
    int rc = xs_child_spawn(f->o.loop, cfg->worker_path, args, true, &cbs, w, &w->child);
    if (rc) {
        free(w);
        return rc;
    }
    w->pid = xs_child_pid(w->child);
    xs_child_renice(w->child, cfg->worker_nice);
    uv_timer_init(f->o.loop, &w->timer);
    w->timer.data = w;
    w->next = f->workers;
    f->workers = w;
    f->n_live++;
    f->n_alloc++;
    uv_timer_start(&w->timer, on_timeout, (uint64_t)(cfg->worker_start_timeout * 1000), 0);
    return 0;
}

/* Draining: workers without a tile are let go (stdin closed: they exit by themselves), so
 * that only the attempts under way keep running. */
static void release_idle(local_farm_t *f)
{
    for (worker_t *w = f->workers; w; w = w->next)
        if (!w->exited && !w->released && w->tile < 0) {
            w->released = true;
            uv_timer_stop(&w->timer);
            xs_child_close_stdin(w->child);
        }
}

static void dispatch(local_farm_t *f)
{
    if (f->stopping || f->released)
        return;
    int queued = 0, rendering = 0;
    for (int i = 0; i < f->o.n_tiles; i++) {
        if (f->o.tiles[i].state == XS_STORE_TILE_QUEUED)
            queued++;
        else if (f->o.tiles[i].state == XS_STORE_TILE_RENDERING)
            rendering++;
    }
    if (f->draining && queued) {
        release_idle(f);
        return;
    }
    int next = 0;
    for (worker_t *w = f->workers; w && queued; w = w->next) {
        if (w->exited || !w->ready || w->tile >= 0)
            continue;
        while (next < f->o.n_tiles && f->o.tiles[next].state != XS_STORE_TILE_QUEUED)
            next++;
        if (next >= f->o.n_tiles)
            break;
        assign(f, w, next);
        if (f->stopping)
            return;
        queued--;
        rendering++;
    }
    if (!queued && !rendering) {
        f->released = true;
        for (worker_t *w = f->workers; w; w = w->next) {
            w->released = true;
            if (!w->exited)
                xs_child_close_stdin(w->child);
        }
        if (!f->all_done_sent) {
            f->all_done_sent = true;
            if (f->cbs.all_done)
                f->cbs.all_done(f->ctx);
        }
        farm_maybe_close(f);
        return;
    }
    /* Enough processes for the work left: idle ready workers take tiles above; workers
     * still starting count as capacity. */
    int want = f->o.workers < queued + rendering ? f->o.workers : queued + rendering;
    while (f->n_live < want) {
        int rc = spawn_worker(f);
        if (rc) {
            char msg[300];
            snprintf(msg, sizeof msg, "cannot start the worker %s: %s", f->o.cfg->worker_path,
                     uv_strerror(rc));
            fprintf(stderr, "xsd: job %lld: %s\n", (long long)f->o.job_id, msg);
            if (f->cbs.broken)
                f->cbs.broken(f->ctx, msg);
            local_stop(f);
            return;
        }
    }
}

static int local_start(const xs_farm_opts_t *opts, const xs_farm_cbs_t *cbs, void *ctx,
                       xs_farm_t **out)
{
    *out = NULL;
    local_farm_t *f = calloc(1, sizeof *f);
    if (!f)
        return UV_ENOMEM;
    f->base.ops = &xs_farm_local_ops;
    f->o = *opts;
    f->cbs = *cbs;
    f->ctx = ctx;
    if (!(f->dir = strdup(opts->job_dir))) {
        free(f);
        return UV_ENOMEM;
    }
    f->o.job_dir = f->dir;
    if (f->o.workers < 1)
        f->o.workers = 1;
    uv_timer_init(f->o.loop, &f->defer);
    f->defer.data = f;
    *out = &f->base;
    dispatch(f);
    return 0;
}

static void local_stop(local_farm_t *f)
{
    if (!f || f->stopping)
        return;
    f->stopping = true;
    for (worker_t *w = f->workers; w; w = w->next) {
        if (w->tile >= 0) {
            xs_farm_tile_t *tile = &f->o.tiles[w->tile];
            if (tile->state == XS_STORE_TILE_RENDERING) {
                tile->state = XS_STORE_TILE_QUEUED;
                if (tile->attempts > 0)
                    tile->attempts--;
            }
            w->tile = -1;
        }
        if (!w->exited)
            xs_child_kill(w->child, SIGKILL);
    }
    farm_maybe_close(f);
}

static void local_stop_op(xs_farm_t *f)
{
    local_stop((local_farm_t *)f);
}

static int local_workers(const xs_farm_t *f)
{
    return f ? ((const local_farm_t *)f)->n_live : 0;
}

static void local_drain(xs_farm_t *base)
{
    local_farm_t *f = (local_farm_t *)base;
    if (f->draining || f->stopping || f->released)
        return;
    f->draining = true;
    int busy = 0;
    for (worker_t *w = f->workers; w; w = w->next)
        busy += !w->exited && w->tile >= 0;
    xs_joblog_printf(f->o.log, f->o.job_id, f->dir, XS_JOBLOG_WORKERS,
                     "xsd: draining: no more tiles are handed out; %d under way may finish\n",
                     busy);
    dispatch(f);
}

static int local_busy(const xs_farm_t *base)
{
    const local_farm_t *f = (const local_farm_t *)base;
    int n = 0;
    for (const worker_t *w = f->workers; w; w = w->next)
        n += !w->exited && w->tile >= 0;
    return n;
}

const xs_farm_ops_t xs_farm_local_ops = {.name = "local",
                                         .start = local_start,
                                         .stop = local_stop_op,
                                         .workers = local_workers,
                                         .drain = local_drain,
                                         .busy = local_busy};
