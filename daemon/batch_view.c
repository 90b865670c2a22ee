/*
 * The batch object and its answers (batch_view.h): one read task per answer, its run in the
 * pool (store reads, cJSON, printing), its done on the loop (write the body, free).
 *
 * A batch's numbers come from two aggregate queries (xs_store_batch_summary), so listing
 * batches costs the same whatever their size; only GET of one batch lists its jobs.
 *
 * The batch's state, from its jobs' states: done when every job is done; failed when every
 * job is final and one failed; cancelled when every job is final, none failed and one was
 * cancelled; running while a job is in prepass, rendering or stitching, or when some are
 * queued and others already ran; paused when every unfinished job is paused; else queued.
 */
#include "daemon/batch_view.h"

#include <cjson/cJSON.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "daemon/jobs.h"
#include "daemon/readq.h"
#include "daemon/reply.h"
#include "daemon/scheduler.h"

/* ---- the live fields, taken on the loop ---- */

typedef struct live_run {
    int64_t id;
    xs_job_live_t live;
} live_run_t;

typedef struct live_set {
    live_run_t *v;
    size_t n;
} live_set_t;

/* Every active run's live fields (the runs xs_sched_find would answer). */
static int live_take(xs_daemon_t *d, live_set_t *out)
{
    *out = (live_set_t){0};
    size_t n = 0;
    for (const xs_run_t *r = xs_sched_runs(d); r; r = r->next)
        n++;
    if (!n)
        return 0;
    if (!(out->v = calloc(n, sizeof *out->v)))
        return XS_ENOMEM;
    double now = xs_now();
    for (const xs_run_t *r = xs_sched_runs(d); r; r = r->next) {
        if (xs_sched_find(d, r->id) != r)
            continue;
        out->v[out->n].id = r->id;
        xs_job_live(r, now, &out->v[out->n].live);
        out->n++;
    }
    return 0;
}

static const xs_job_live_t *live_find(const live_set_t *s, int64_t id)
{
    for (size_t i = 0; i < s->n; i++)
        if (s->v[i].id == id)
            return &s->v[i].live;
    return NULL;
}

/* ---- the batch object, in the pool ---- */

typedef struct jobs_ctx {
    const live_set_t *live;
    cJSON *arr;
} jobs_ctx_t;

static int add_job_json(const xs_store_job_t *j, void *arg)
{
    jobs_ctx_t *a = arg;
    cJSON *o = xs_job_json_live(j, live_find(a->live, j->id), NULL);
    if (!o)
        return XS_ENOMEM;
    cJSON_AddItemToArray(a->arr, o);
    return 0;
}

static const char *batch_state(const xs_store_batch_summary_t *a)
{
    int64_t done = a->counts[XS_STORE_JOB_DONE], failed = a->counts[XS_STORE_JOB_FAILED];
    int64_t cancelled = a->counts[XS_STORE_JOB_CANCELLED];
    int64_t queued = a->counts[XS_STORE_JOB_QUEUED], paused = a->counts[XS_STORE_JOB_PAUSED];
    int64_t running = a->counts[XS_STORE_JOB_PREPASS] + a->counts[XS_STORE_JOB_RENDERING] +
                      a->counts[XS_STORE_JOB_STITCHING];
    if (done + failed + cancelled == a->n)
        return done == a->n ? "done" : failed ? "failed" : "cancelled";
    if (running)
        return "running";
    if (paused && !queued)
        return "paused";
    return a->started > 0 || a->finished > 0 ? "running" : "queued";
}

static void add_time(cJSON *o, const char *key, double t)
{
    if (t > 0)
        cJSON_AddNumberToObject(o, key, t);
    else
        cJSON_AddNullToObject(o, key);
}

/* The batch object of docs/API.md; live (not NULL) adds every job object. */
static int batch_json(xs_store_t *st, const xs_store_batch_t *b, const live_set_t *live,
                      cJSON **out, xs_error_t *err)
{
    *out = NULL;
    xs_store_batch_summary_t a;
    int rc = xs_store_batch_summary(st, b->id, &a, err);
    if (rc)
        return rc;
    cJSON *o = cJSON_CreateObject(), *jobs = NULL;
    if (!o || (live && !(jobs = cJSON_CreateArray()))) {
        cJSON_Delete(o);
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    }
    if (live) {
        jobs_ctx_t ctx = {live, jobs};
        if ((rc = xs_store_batch_jobs(st, b->id, add_job_json, &ctx, err))) {
            cJSON_Delete(o);
            cJSON_Delete(jobs);
            return err->code ? rc : xs_error_set(err, rc, NULL, "out of memory");
        }
    }
    const char *state = batch_state(&a);
    cJSON_AddStringToObject(o, "id", b->public_id);
    cJSON_AddStringToObject(o, "name", b->name);
    cJSON_AddStringToObject(o, "state", state);
    cJSON_AddNumberToObject(o, "progress", a.n ? a.progress_sum / (double)a.n : 0);
    cJSON *counts = cJSON_AddObjectToObject(o, "counts");
    cJSON_AddNumberToObject(counts, "total", (double)a.n);
    for (int s = 0; s < XS_STORE_JOB_N_STATES; s++)
        cJSON_AddNumberToObject(counts, xs_job_state_name(s), (double)a.counts[s]);
    cJSON *tiles = cJSON_AddObjectToObject(o, "tiles");
    cJSON_AddNumberToObject(tiles, "total", (double)a.tiles_total);
    cJSON_AddNumberToObject(tiles, "done", (double)a.tiles_done);
    cJSON *samples = cJSON_AddObjectToObject(o, "samples");
    cJSON_AddNumberToObject(samples, "total", (double)a.samples_total);
    cJSON_AddNumberToObject(samples, "done", (double)a.samples_done);
    add_time(o, "created", b->created);
    add_time(o, "started", a.started);
    add_time(o, "finished", xs_job_state_final(xs_job_state_parse(state)) ? a.finished : 0);
    if (jobs)
        cJSON_AddItemToObject(o, "jobs", jobs);
    *out = o;
    return 0;
}

/* ---- the answers ---- */

typedef enum view_kind { VIEW_GET, VIEW_LIST, VIEW_ANSWER } view_kind_t;

typedef struct view {
    xs_read_task_t task; /* first: the read queue links these */
    xs_conn_t *conn;
    view_kind_t kind;
    char text[64];      /* VIEW_GET: the id as written */
    xs_store_batch_t b; /* VIEW_GET: read in the pool; VIEW_ANSWER: given */
    int limit;          /* VIEW_LIST */
    int64_t changed;    /* VIEW_ANSWER */
    live_set_t live;    /* VIEW_GET */
    char *body;
    size_t len;
    int rc;
    xs_error_t err;
} view_t;

static cJSON *run_get(view_t *v, xs_store_t *st)
{
    int64_t id = v->b.id;
    xs_error_t e = {0};
    int rc = xs_store_batch_get(st, id, &v->b, &e);
    if (rc == XS_ENOT_FOUND) {
        v->rc = xs_error_set(&v->err, XS_ENOT_FOUND, "id", "no batch %s", v->text);
        return NULL;
    }
    if (rc) {
        v->rc = rc;
        v->err = e;
        return NULL;
    }
    cJSON *o = NULL;
    v->rc = batch_json(st, &v->b, &v->live, &o, &v->err);
    return o;
}

static cJSON *run_list(view_t *v, xs_store_t *st)
{
    cJSON *o = cJSON_CreateObject(), *arr = o ? cJSON_AddArrayToObject(o, "batches") : NULL;
    xs_store_batch_t *bs = NULL;
    size_t n = 0;
    v->rc = arr ? xs_store_batch_list(st, v->limit, &bs, &n, &v->err)
                : xs_error_set(&v->err, XS_ENOMEM, NULL, "out of memory");
    for (size_t i = 0; !v->rc && i < n; i++) {
        cJSON *b = NULL;
        if (!(v->rc = batch_json(st, &bs[i], NULL, &b, &v->err)))
            cJSON_AddItemToArray(arr, b);
    }
    xs_store_batches_free(bs, n);
    return o;
}

static void view_run(xs_read_task_t *t, xs_store_t *st)
{
    view_t *v = (view_t *)t;
    cJSON *o = NULL;
    switch (v->kind) {
    case VIEW_GET:
        o = run_get(v, st);
        break;
    case VIEW_LIST:
        o = run_list(v, st);
        break;
    case VIEW_ANSWER:
        if (!(v->rc = batch_json(st, &v->b, NULL, &o, &v->err)))
            cJSON_AddNumberToObject(o, "changed", (double)v->changed);
        break;
    }
    if (v->rc) {
        cJSON_Delete(o);
        return;
    }
    if (!(v->body = xs_reply_json_text(o, &v->len)))
        v->rc = xs_error_set(&v->err, XS_ENOMEM, NULL, "out of memory");
}

static void view_free(view_t *v)
{
    xs_conn_unref(v->conn);
    xs_store_batch_clear(&v->b);
    free(v->live.v);
    free(v->body);
    free(v);
}

static void view_done(xs_read_task_t *t, int status)
{
    view_t *v = (view_t *)t;
    if (status == UV_ECANCELED && v->task.d->stopping)
        xs_conn_fail(v->conn, XS_ESHUTTING_DOWN, NULL, "the daemon is shutting down");
    else if (status)
        xs_conn_fail(v->conn, XS_EINTERNAL, NULL, "the batch read was cancelled");
    else if (v->rc)
        xs_conn_respond_error(v->conn, &v->err);
    else
        xs_conn_respond(v->conn, 200, "application/json", v->body, v->len, NULL);
    view_free(v);
}

static view_t *view_new(xs_conn_t *c, view_kind_t kind)
{
    view_t *v = calloc(1, sizeof *v);
    if (!v) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return NULL;
    }
    v->kind = kind;
    v->conn = c;
    xs_conn_ref(c);
    v->task.run = view_run;
    v->task.done = view_done;
    return v;
}

void xs_batch_view_get(xs_daemon_t *d, xs_conn_t *c, const char *text, int64_t id)
{
    view_t *v = view_new(c, VIEW_GET);
    if (!v)
        return;
    snprintf(v->text, sizeof v->text, "%s", text);
    v->b.id = id;
    if (live_take(d, &v->live)) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        view_free(v);
        return;
    }
    xs_readq_enqueue(d, &v->task);
}

void xs_batch_view_list(xs_daemon_t *d, xs_conn_t *c, int limit)
{
    view_t *v = view_new(c, VIEW_LIST);
    if (!v)
        return;
    v->limit = limit;
    xs_readq_enqueue(d, &v->task);
}

void xs_batch_view_answer(xs_daemon_t *d, xs_conn_t *c, const xs_store_batch_t *b, int64_t changed)
{
    view_t *v = view_new(c, VIEW_ANSWER);
    if (!v)
        return;
    v->b = *b;
    v->changed = changed;
    if (!(v->b.name = strdup(b->name ? b->name : ""))) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        view_free(v);
        return;
    }
    xs_readq_enqueue(d, &v->task);
}
