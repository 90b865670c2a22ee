/*
 * The prepass with its cache (see prepass.h): plan in the thread pool, run the child, store
 * into the cache in the thread pool. Every step checks `stopped` when it returns to the loop.
 */
#include "prepass.h"

#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "../proto/exr.h"
#include "../proto/fsutil.h"
#include "../proto/scene.h"
#include "child.h"

enum plan { PLAN_READY, PLAN_FRESH, PLAN_REUSE };

struct xs_prepass {
    xs_prepass_opts_t o;
    char *dir, *cache;
    xs_prepass_cb cb;
    void *ctx;
    uv_work_t work;
    uv_timer_t timer;
    bool stopped, timed_out;
    xs_child_t *child;
    /* plan results (written by the thread pool, read after it) */
    enum plan plan;
    int rc;
    char error[600];
    char key[64];
    char entry[4200];
    char last_err[400];
    bool cached;
    /* Tracing afresh: the prepasses of the same key wait on this one (see prepass.h). */
    bool leading;
    struct xs_prepass *next_leader; /* in `leaders` */
    struct xs_prepass *waiters;     /* waiting for this one */
    struct xs_prepass *next_waiter;
    struct xs_prepass *leader; /* the one this one waits for, or NULL */
};

/* The prepasses tracing afresh right now, on the loop thread only. Keyed by cache entry
 * path, which holds the cache folder as well as the key. */
static xs_prepass_t *leaders;

static int pilot_spp(const xs_prepass_t *p)
{
    return p->o.min_spp > 2 ? p->o.min_spp : 2;
}

static void hex64(char out[17], uint64_t v)
{
    snprintf(out, 17, "%016" PRIx64, v);
}

/* Does this maps image belong to the scene whose full hash is `full`, with what the mode
 * needs? */
static bool maps_fit(const xs_prepass_t *p, const xs_image_t *m, const char *full)
{
    const xs_image_attr_t *h = xs_image_get_attr(m, "xs.hash_scene");
    if (!h || h->type != XS_ATTR_STRING || strcmp(h->s, full))
        return false;
    if (xs_image_channel(m, "xs.X") < 0 || xs_image_channel(m, "xs.S") < 0)
        return false;
    /* Maps of another cost model would tile by another measure of time: trace afresh. */
    const xs_image_attr_t *cm = xs_image_get_attr(m, "xs.cost_model");
    if (!cm || cm->type != XS_ATTR_INT || cm->i != XS_COST_MODEL)
        return false;
    if (p->o.mode == XS_MODE_XS_ADAPTIVE) {
        const xs_image_attr_t *pa = xs_image_get_attr(m, "xs.pilot_spp");
        if (xs_image_channel(m, "xs.var") < 0 || !pa || pa->type != XS_ATTR_INT ||
            pa->i != pilot_spp(p))
            return false;
    }
    return true;
}

/* Copies src to dst with xs_atomic_* (fsutil.h): readers see all or nothing. 0 or -errno. */
static int copy_atomic(const char *src, const char *dst)
{
    int in = open(src, O_RDONLY | O_CLOEXEC);
    if (in < 0)
        return -errno;
    xs_atomic_t out;
    int rc = xs_atomic_open(&out, dst, 0644, NULL);
    char buf[1 << 16];
    ssize_t n = 0;
    while (!rc && (n = read(in, buf, sizeof buf)) != 0) {
        if (n < 0 && errno != EINTR)
            rc = -errno;
        else if (n > 0)
            rc = xs_atomic_write(&out, buf, (size_t)n, NULL);
    }
    close(in);
    if (rc) {
        xs_atomic_abort(&out);
        return rc;
    }
    return xs_atomic_commit(&out, NULL);
}

static void plan_work(uv_work_t *w)
{
    xs_prepass_t *p = w->data;
    char path[4200];
    snprintf(path, sizeof path, "%s/scene.json", p->dir);
    xs_scene_t *scene = NULL;
    xs_error_t err = {0};
    if ((p->rc = xs_scene_load_file(path, p->o.cfg->scene_root, &scene, &err))) {
        snprintf(p->error, sizeof p->error, "prepass: %s", err.message);
        return;
    }
    char g[17], c[17], l[17], full[17];
    hex64(g, xs_scene_hash_geometry(scene));
    hex64(c, xs_scene_hash_camera(scene));
    hex64(l, xs_scene_hash_lights(scene));
    hex64(full, xs_scene_hash(scene));
    xs_scene_free(scene);
    snprintf(p->key, sizeof p->key, "%s%s%s", g, c, l);
    snprintf(p->entry, sizeof p->entry, "%s/%s.exr", p->cache, p->key);

    xs_image_t *m = NULL;
    snprintf(path, sizeof path, "%s/maps.exr", p->dir);
    if (!access(path, F_OK) && !xs_exr_read(path, &m, &err) && maps_fit(p, m, full)) {
        xs_image_free(m);
        p->plan = PLAN_READY;
        p->cached = true;
        return;
    }
    xs_image_free(m);
    m = NULL;
    xs_error_clear(&err);
    if (access(p->entry, F_OK)) {
        p->plan = PLAN_FRESH;
        return;
    }
    if (xs_exr_read(p->entry, &m, &err)) {
        /* A damaged cache entry is only a missed chance: run afresh and replace it. */
        fprintf(stderr, "xsd: ignoring the cache entry %s: %s\n", p->entry, err.message);
        unlink(p->entry);
        p->plan = PLAN_FRESH;
        return;
    }
    bool exact = maps_fit(p, m, full);
    xs_image_free(m);
    if (exact && !copy_atomic(p->entry, path)) {
        p->plan = PLAN_READY;
        p->cached = true;
        return;
    }
    p->plan = PLAN_REUSE;
}

static void finish(xs_prepass_t *p, int rc, const char *error);

static void on_timer_closed(uv_handle_t *h)
{
    xs_prepass_t *p = h->data;
    int rc = p->stopped && !p->rc ? UV_ECANCELED : p->rc;
    char error[sizeof p->error];
    snprintf(error, sizeof error, "%s", p->error);
    xs_prepass_cb cb = p->cb;
    void *ctx = p->ctx;
    bool cached = p->cached;
    free(p->dir);
    free(p->cache);
    free(p);
    cb(ctx, rc, rc ? error : NULL, cached);
}

static void plan_work(uv_work_t *w);
static void plan_after(uv_work_t *w, int status);

/* A leader is done (whatever the outcome): its waiters plan again; the first of them to
 * find no cache entry leads the next attempt. */
static void release_waiters(xs_prepass_t *p)
{
    if (!p->leading)
        return;
    p->leading = false;
    for (xs_prepass_t **l = &leaders; *l; l = &(*l)->next_leader)
        if (*l == p) {
            *l = p->next_leader;
            break;
        }
    xs_prepass_t *w = p->waiters;
    p->waiters = NULL;
    while (w) {
        xs_prepass_t *next = w->next_waiter;
        w->leader = NULL;
        w->next_waiter = NULL;
        int rc = uv_queue_work(w->o.loop, &w->work, plan_work, plan_after);
        if (rc)
            finish(w, rc, "prepass: cannot queue the plan");
        w = next;
    }
}

static void finish(xs_prepass_t *p, int rc, const char *error)
{
    release_waiters(p);
    if (rc && !p->rc) {
        p->rc = rc;
        if (error && error != p->error)
            snprintf(p->error, sizeof p->error, "%.590s", error);
    }
    uv_close((uv_handle_t *)&p->timer, on_timer_closed);
}

static void store_work(uv_work_t *w)
{
    xs_prepass_t *p = w->data;
    char path[4200];
    snprintf(path, sizeof path, "%s/maps.exr", p->dir);
    mkdir(p->cache, 0755);
    int rc = copy_atomic(path, p->entry);
    if (rc)
        fprintf(stderr, "xsd: cannot store %s in the prepass cache: %s\n", p->entry, strerror(-rc));
}

static void store_after(uv_work_t *w, int status)
{
    (void)status;
    xs_prepass_t *p = w->data;
    finish(p, 0, NULL);
}

static void on_out(xs_child_t *c, void *arg, const char *line, size_t len)
{
    (void)c;
    xs_prepass_t *p = arg;
    if (len)
        snprintf(p->last_err, sizeof p->last_err, "%.*s", (int)len, line);
    char buf[70000];
    int n = snprintf(buf, sizeof buf, "%.*s\n", (int)len, line);
    xs_joblog_append(p->o.log, p->o.job_id, p->dir, XS_JOBLOG_PREPASS, buf,
                     (size_t)n < sizeof buf ? (size_t)n : sizeof buf - 1);
}

static void on_timeout(uv_timer_t *t)
{
    xs_prepass_t *p = t->data;
    if (p->child) {
        p->timed_out = true;
        xs_child_kill(p->child, SIGKILL);
    }
}

static void on_exit_child(xs_child_t *c, void *arg, int64_t status, int sig)
{
    (void)c;
    xs_prepass_t *p = arg;
    p->child = NULL;
    uv_timer_stop(&p->timer);
    if (p->stopped) {
        finish(p, UV_ECANCELED, NULL);
        return;
    }
    if (status || sig) {
        char msg[900];
        if (p->timed_out)
            snprintf(msg, sizeof msg, "prepass: did not finish within %g s",
                     p->o.cfg->prepass_timeout);
        else if (sig)
            snprintf(msg, sizeof msg, "prepass: the worker was killed by signal %d%s%s", sig,
                     p->last_err[0] ? ": " : "", p->last_err);
        else
            snprintf(msg, sizeof msg, "prepass: the worker exited with status %lld%s%s",
                     (long long)status, p->last_err[0] ? ": " : "", p->last_err);
        xs_joblog_printf(p->o.log, p->o.job_id, p->dir, XS_JOBLOG_PREPASS, "xsd: %s\n", msg);
        finish(p, XS_EINTERNAL, msg);
        return;
    }
    xs_joblog_printf(p->o.log, p->o.job_id, p->dir, XS_JOBLOG_PREPASS,
                     "xsd: prepass done in %.3f s\n", xs_child_age(c));
    uv_queue_work(p->o.loop, &p->work, store_work, store_after);
}

static void plan_after(uv_work_t *w, int status)
{
    xs_prepass_t *p = w->data;
    if (p->stopped || status) {
        finish(p, UV_ECANCELED, NULL);
        return;
    }
    if (p->rc) {
        finish(p, p->rc, p->error);
        return;
    }
    if (p->plan == PLAN_READY) {
        xs_joblog_printf(p->o.log, p->o.job_id, p->dir, XS_JOBLOG_PREPASS,
                         "xsd: prepass maps reused (cache key %s)\n", p->key);
        if (p->o.metrics)
            p->o.metrics->prepass_cached_total++;
        finish(p, 0, NULL);
        return;
    }
    if (p->plan == PLAN_FRESH) {
        xs_prepass_t *l = leaders;
        while (l && strcmp(l->entry, p->entry))
            l = l->next_leader;
        if (l) {
            /* Wait rather than trace the same geometry twice at once. */
            p->leader = l;
            p->next_waiter = l->waiters;
            l->waiters = p;
            xs_joblog_printf(p->o.log, p->o.job_id, p->dir, XS_JOBLOG_PREPASS,
                             "xsd: waiting for job %lld's prepass of the same geometry, camera "
                             "and lights (cache key %s)\n",
                             (long long)l->o.job_id, p->key);
            return;
        }
        p->leading = true;
        p->next_leader = leaders;
        leaders = p;
    }
    const xs_config_t *cfg = p->o.cfg;
    char scene[4200], maps[4200], threads[16], pilot[16];
    snprintf(scene, sizeof scene, "%s/scene.json", p->dir);
    snprintf(maps, sizeof maps, "%s/maps.exr", p->dir);
    snprintf(threads, sizeof threads, "%d", cfg->workers);
    snprintf(pilot, sizeof pilot, "%d", pilot_spp(p));
    char *args[20];
    int n = 0;
    args[n++] = cfg->worker_path;
    args[n++] = "prepass";
    args[n++] = scene;
    args[n++] = "-o";
    args[n++] = maps;
    args[n++] = "--threads";
    args[n++] = threads;
    args[n++] = "--quiet";
    args[n++] = "--scene-root"; /* asset paths in scene.json are absolute, inside the root */
    args[n++] = (char *)cfg->scene_root;
    if (p->plan == PLAN_REUSE) {
        args[n++] = "--reuse-depth";
        args[n++] = p->entry;
    }
    if (p->o.mode == XS_MODE_XS_ADAPTIVE) {
        args[n++] = "--pilot-spp";
        args[n++] = pilot;
    }
    args[n] = NULL;
    xs_joblog_printf(
        p->o.log, p->o.job_id, p->dir, XS_JOBLOG_PREPASS, "== prepass ==\nxsd: %s (cache key %s)\n",
        p->plan == PLAN_REUSE ? "reusing the cached depth buffer" : "computing the maps", p->key);
    xs_child_cbs_t cbs = {.on_stdout = on_out, .on_stderr = on_out, .on_exit = on_exit_child};
    int rc = xs_child_spawn(p->o.loop, cfg->worker_path, args, false, &cbs, p, &p->child);
    if (rc) {
        char msg[600];
        snprintf(msg, sizeof msg, "prepass: cannot start %s: %s", cfg->worker_path,
                 uv_strerror(rc));
        finish(p, rc, msg);
        return;
    }
    if (p->o.metrics) {
        if (p->plan == PLAN_REUSE)
            p->o.metrics->prepass_depth_reused_total++;
        else
            p->o.metrics->prepass_depth_traced_total++;
    }
    xs_child_renice(p->child, cfg->worker_nice);
    uv_timer_start(&p->timer, on_timeout, (uint64_t)(cfg->prepass_timeout * 1000), 0);
}

int xs_prepass_start(const xs_prepass_opts_t *opts, xs_prepass_cb cb, void *ctx, xs_prepass_t **out)
{
    *out = NULL;
    xs_prepass_t *p = calloc(1, sizeof *p);
    if (!p)
        return UV_ENOMEM;
    p->o = *opts;
    p->cb = cb;
    p->ctx = ctx;
    p->dir = strdup(opts->job_dir);
    p->cache = strdup(opts->cache_dir);
    if (!p->dir || !p->cache) {
        free(p->dir);
        free(p->cache);
        free(p);
        return UV_ENOMEM;
    }
    p->o.job_dir = p->dir;
    p->o.cache_dir = p->cache;
    p->work.data = p;
    int rc = uv_queue_work(opts->loop, &p->work, plan_work, plan_after);
    if (rc) {
        free(p->dir);
        free(p->cache);
        free(p);
        return rc;
    }
    uv_timer_init(opts->loop, &p->timer);
    p->timer.data = p;
    *out = p;
    return 0;
}

void xs_prepass_stop(xs_prepass_t *p)
{
    if (!p || p->stopped)
        return;
    p->stopped = true;
    if (p->child)
        xs_child_kill(p->child, SIGKILL);
    if (p->leader) {
        /* Waiting: nothing runs for it; leave the leader's list and end now. */
        for (xs_prepass_t **w = &p->leader->waiters; *w; w = &(*w)->next_waiter)
            if (*w == p) {
                *w = p->next_waiter;
                break;
            }
        p->leader = NULL;
        finish(p, UV_ECANCELED, NULL);
    }
}
