/*
 * The batch routes (see batch.h): a submission carried through parse (pool), insert (pool,
 * the insert queue) and answer (loop); the reads of a batch and its jobs go to the pool's
 * read connection (readq.h), the batch object is batch_view.c's.
 */
#include "daemon/batch.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "daemon/batch_view.h"
#include "daemon/jobs.h"
#include "daemon/readq.h"
#include "daemon/reply.h"
#include "daemon/scheduler.h"
#include "daemon/submit.h"
#include "proto/batch.h"

/* The id capture as a batch id; answers the 404 itself. */
static bool parse_batch(xs_conn_t *c, const char *text, int64_t *id)
{
    if (!xs_store_parse_batch_id(text, id))
        return true;
    xs_conn_fail(c, XS_ENOT_FOUND, "id", "no batch %s (ids look like b-000003)", text);
    return false;
}

bool xs_batch_route_get(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, const char *id)
{
    (void)req;
    int64_t bid;
    if (parse_batch(c, id, &bid))
        xs_batch_view_get(d, c, id, bid);
    return false;
}

bool xs_batch_route_list(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req)
{
    long limit = 50;
    for (size_t i = 0; i < req->n_query; i++) {
        const xs_http_kv_t *q = &req->query[i];
        if (strcmp(q->key, "limit")) {
            xs_conn_fail(c, XS_EUNKNOWN_FIELD, q->key, "unknown query parameter (limit)");
            return false;
        }
        char *end;
        errno = 0;
        limit = strtol(q->value, &end, 10);
        if (end == q->value || *end || errno || limit < 1 || limit > 1000) {
            xs_conn_fail(c, XS_EINVALID_FIELD, "limit", "must be an integer in 1..1000, got '%s'",
                         q->value);
            return false;
        }
    }
    xs_batch_view_list(d, c, (int)limit);
    return false;
}

/* ---- cancel, pause, resume, retry and priority of every job ---- */

static const struct {
    const char *verb, *which; /* for "batch %s has no %s job to %s" */
} op_names[] = {
    [XS_BATCH_CANCEL] = {"cancel", "unfinished"},
    [XS_BATCH_PAUSE] = {"pause", "queued, prepass or rendering"},
    [XS_BATCH_RESUME] = {"resume", "paused"},
    [XS_BATCH_RETRY] = {"retry", "failed"},
    [XS_BATCH_PRIORITY] = {"change the priority of", "unfinished"},
};

/* Whether op applies to a job in state st. */
static bool op_applies(xs_batch_op_t op, xs_job_state_t st)
{
    switch (op) {
    case XS_BATCH_PAUSE:
        return st == XS_STORE_JOB_QUEUED || st == XS_STORE_JOB_PREPASS ||
               st == XS_STORE_JOB_RENDERING;
    case XS_BATCH_RESUME:
        return st == XS_STORE_JOB_PAUSED;
    case XS_BATCH_RETRY:
        return st == XS_STORE_JOB_FAILED;
    case XS_BATCH_CANCEL:
    case XS_BATCH_PRIORITY:
        return !xs_job_state_final(st);
    }
    return false;
}

typedef struct ids {
    int64_t *v;
    size_t n, cap;
    xs_batch_op_t op;
} ids_t;

static int collect_matching(const xs_store_job_t *j, void *arg)
{
    ids_t *ids = arg;
    if (!op_applies(ids->op, j->state_id))
        return 0;
    if (ids->n == ids->cap) {
        size_t cap = ids->cap ? ids->cap * 2 : 16;
        int64_t *v = realloc(ids->v, cap * sizeof *v);
        if (!v)
            return XS_ENOMEM;
        ids->v = v;
        ids->cap = cap;
    }
    ids->v[ids->n++] = j->id;
    return 0;
}

/* An operation in progress: a few jobs per loop turn, so a batch of a thousand jobs does not
 * hold the loop for the ~0.4 s their state changes take together. */
#define OPS_PER_TURN 32

/* PATCH {priority}: which of the next chunk of jobs finished since they were collected, as
 * the pool read them (prio_read), slot k for ids.v[ids.n - 1 - k]. */
typedef struct prio_chunk {
    int n;
    uint64_t changes; /* xs_store_state_changes of the loop's connection when queued */
    bool final[OPS_PER_TURN];
    int rc[OPS_PER_TURN];
    xs_error_t err[OPS_PER_TURN];
} prio_chunk_t;

typedef struct op_req {
    xs_read_task_t task; /* first: reading the batch and its jobs in the pool (readq.h); for
                            a priority also each chunk's job states */
    uv_idle_t idle;      /* then one step per loop iteration (a 0 ms timer re-armed from its
                            own callback runs again in the same iteration) */
    xs_daemon_t *d;
    xs_conn_t *conn;
    char text[XS_STORE_PUBLIC_ID_MAX]; /* the batch id as parsed */
    xs_store_batch_t b;
    ids_t ids; /* the matching jobs, taken from the last one back */
    int priority;
    prio_chunk_t chunk;
    int64_t changed;
    int rc;
    xs_error_t err;
} op_req_t;

static void op_free(op_req_t *q)
{
    xs_conn_unref(q->conn);
    free(q->ids.v);
    xs_store_batch_clear(&q->b);
    free(q);
}

static void op_closed(uv_handle_t *h)
{
    op_free(h->data);
}

static int op_one(op_req_t *q, int64_t id, xs_error_t *e)
{
    switch (q->ids.op) {
    case XS_BATCH_CANCEL:
        return xs_sched_cancel(q->d, id, e);
    case XS_BATCH_PAUSE:
        return xs_sched_pause(q->d, id, e);
    case XS_BATCH_RESUME:
        return xs_sched_resume(q->d, id, e);
    case XS_BATCH_RETRY:
        return xs_sched_retry(q->d, id, e);
    case XS_BATCH_PRIORITY: {
        /* A job that finished since it was collected keeps its priority. */
        xs_store_job_t j = {0};
        int rc = xs_store_job_get(q->d->store, id, &j, e);
        bool final = !rc && xs_job_state_final(j.state_id);
        xs_store_job_clear(&j);
        if (rc)
            return rc;
        if (final)
            return xs_error_set(e, XS_ECONFLICT, "state", "finished meanwhile");
        return xs_sched_set_priority(q->d, id, q->priority, e);
    }
    }
    return xs_error_set(e, XS_EINTERNAL, NULL, "unknown batch operation");
}

/* One job's outcome: counted when changed, said on stderr unless it changed state meanwhile
 * (XS_ECONFLICT: nothing to do). */
static void op_count(op_req_t *q, int rc, const xs_error_t *e)
{
    if (!rc)
        q->changed++;
    else if (e->code != XS_ECONFLICT)
        fprintf(stderr, "xsd: %s batch %s: %s\n", op_names[q->ids.op].verb, q->b.public_id,
                e->message);
}

static void op_stopped(op_req_t *q)
{
    xs_conn_fail(q->conn, XS_ESHUTTING_DOWN, NULL,
                 "the daemon is shutting down; %s stopped after %lld jobs of batch %s",
                 op_names[q->ids.op].verb, (long long)q->changed, q->b.public_id);
}

static void op_step(uv_idle_t *h)
{
    op_req_t *q = h->data;
    xs_daemon_t *d = q->d;
    if (d->stopping) {
        op_stopped(q);
    } else {
        /* From the end: the queued jobs go first, so the slots that the running ones free
         * (cancel, pause) are not given to jobs of this batch. */
        for (int k = 0; k < OPS_PER_TURN && q->ids.n > 0; k++) {
            int64_t id = q->ids.v[--q->ids.n];
            xs_error_t e = {0};
            op_count(q, op_one(q, id, &e), &e);
        }
        if (q->ids.n > 0)
            return; /* the idle handle calls again next iteration */
        /* Without the job list: the summary says what became of them. It is read in the
         * pool, after every change above was committed. */
        xs_batch_view_answer(d, q->conn, &q->b, q->changed);
    }
    uv_idle_stop(&q->idle);
    uv_close((uv_handle_t *)&q->idle, op_closed);
}

/* ---- PATCH {priority}: the jobs' states read in the pool, a chunk at a time ---- */

static void prio_next(op_req_t *q);

/* In the pool: the state of each job of the chunk, as of the last commit. */
static void prio_read(xs_read_task_t *t, xs_store_t *st)
{
    op_req_t *q = (op_req_t *)t;
    prio_chunk_t *c = &q->chunk;
    for (int k = 0; k < c->n; k++) {
        xs_store_job_t j = {0};
        c->err[k] = (xs_error_t){0};
        c->rc[k] = xs_store_job_get(st, q->ids.v[q->ids.n - 1 - k], &j, &c->err[k]);
        c->final[k] = !c->rc[k] && xs_job_state_final(j.state_id);
        xs_store_job_clear(&j);
    }
}

/* On the loop: the chunk's priorities. Job states change only through the loop's connection,
 * so while its count of state changes has not moved the states the pool read still hold and
 * the answer is the one a read on the loop would give; when it has (a job changed state during
 * the read, which is rare), this chunk is checked on the loop instead, job by job. */
static void prio_read_done(xs_read_task_t *t, int status)
{
    op_req_t *q = (op_req_t *)t;
    xs_daemon_t *d = q->d;
    prio_chunk_t *c = &q->chunk;
    if (status || d->stopping) {
        if (status == UV_ECANCELED || d->stopping)
            op_stopped(q);
        else
            xs_conn_fail(q->conn, XS_EINTERNAL, NULL, "the batch read was cancelled");
        op_free(q);
        return;
    }
    bool fresh = xs_store_state_changes(d->store) == c->changes;
    for (int k = 0; k < c->n; k++) {
        int64_t id = q->ids.v[--q->ids.n];
        xs_error_t e = {0};
        int rc;
        if (!fresh)
            rc = op_one(q, id, &e);
        else if (c->rc[k]) {
            rc = c->rc[k];
            e = c->err[k];
        } else if (c->final[k])
            rc = xs_error_set(&e, XS_ECONFLICT, "state", "finished meanwhile");
        else
            rc = xs_sched_set_priority(d, id, q->priority, &e);
        op_count(q, rc, &e);
    }
    prio_next(q);
}

/* Queues the next chunk's read, or answers once every job had its turn. */
static void prio_next(op_req_t *q)
{
    if (q->ids.n == 0) {
        xs_batch_view_answer(q->d, q->conn, &q->b, q->changed);
        op_free(q);
        return;
    }
    q->chunk.n = q->ids.n < OPS_PER_TURN ? (int)q->ids.n : OPS_PER_TURN;
    q->chunk.changes = xs_store_state_changes(q->d->store);
    q->task.run = prio_read;
    q->task.done = prio_read_done;
    xs_readq_enqueue(q->d, &q->task);
}

/* In the pool: the batch and its jobs the operation applies to. */
static void op_read(xs_read_task_t *t, xs_store_t *st)
{
    op_req_t *q = (op_req_t *)t;
    xs_error_t e = {0};
    q->rc = xs_store_batch_get(st, q->b.id, &q->b, &e);
    if (q->rc == XS_ENOT_FOUND) {
        q->rc = xs_error_set(&q->err, XS_ENOT_FOUND, "id", "no batch %s", q->text);
        return;
    }
    if (q->rc) {
        q->err = e;
        return;
    }
    q->rc = xs_store_batch_jobs(st, q->b.id, collect_matching, &q->ids, &q->err);
    if (q->rc && !q->err.code)
        xs_error_set(&q->err, q->rc, NULL, "out of memory");
}

static void op_read_done(xs_read_task_t *t, int status)
{
    op_req_t *q = (op_req_t *)t;
    xs_daemon_t *d = q->d;
    xs_batch_op_t op = q->ids.op;
    if (status == UV_ECANCELED && d->stopping)
        xs_conn_fail(q->conn, XS_ESHUTTING_DOWN, NULL, "the daemon is shutting down");
    else if (status)
        xs_conn_fail(q->conn, XS_EINTERNAL, NULL, "the batch read was cancelled");
    else if (q->rc)
        xs_conn_respond_error(q->conn, &q->err);
    else if (q->ids.n == 0)
        xs_conn_fail(q->conn, XS_ECONFLICT, "state", "batch %s has no %s job to %s", q->text,
                     op_names[op].which, op_names[op].verb);
    if (status || q->rc || q->ids.n == 0) {
        op_free(q);
        return;
    }
    if (op == XS_BATCH_PRIORITY) {
        prio_next(q);
        return;
    }
    uv_idle_init(d->loop, &q->idle);
    q->idle.data = q;
    uv_idle_start(&q->idle, op_step);
}

bool xs_batch_route_op(xs_daemon_t *d, xs_conn_t *c, const char *id, xs_batch_op_t op, int priority)
{
    int64_t bid;
    if (!parse_batch(c, id, &bid))
        return false;
    op_req_t *q = calloc(1, sizeof *q);
    if (!q) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    q->d = d;
    q->conn = c;
    xs_conn_ref(c);
    snprintf(q->text, sizeof q->text, "%s", id);
    q->b.id = bid;
    q->ids.op = op;
    q->priority = priority;
    q->task.run = op_read;
    q->task.done = op_read_done;
    xs_readq_enqueue(d, &q->task);
    return false;
}

/* ---- submit ---- */

typedef struct bsub {
    xs_insert_task_t task; /* first: the insert queue links these */
    uv_work_t work;
    xs_daemon_t *d;
    xs_conn_t *conn;
    xs_http_request_t *req;
    char *scene_root;
    xs_job_limits_t jlim;
    xs_batch_limits_t blim;
    xs_batch_t *batch;
    int64_t batch_id, *ids;
    int rc;
    xs_error_t err;
} bsub_t;

static void bsub_finish(bsub_t *s)
{
    xs_daemon_t *d = s->d;
    d->submits_in_flight--;
    if (s->rc) {
        xs_conn_respond_error(s->conn, &s->err);
    } else {
        char pub[XS_STORE_PUBLIC_ID_MAX], loc[96];
        xs_store_batch_public_id(s->batch_id, pub);
        snprintf(loc, sizeof loc, "Location: /v1/batches/%s\r\n", pub);
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "id", pub);
        cJSON_AddStringToObject(o, "name", s->batch->name);
        cJSON_AddStringToObject(o, "state", "queued");
        cJSON *arr = cJSON_AddArrayToObject(o, "jobs");
        for (size_t i = 0; i < s->batch->n; i++) {
            char jpub[XS_STORE_PUBLIC_ID_MAX];
            xs_store_public_id(s->ids[i], jpub);
            cJSON_AddItemToArray(arr, cJSON_CreateString(jpub));
        }
        xs_reply_json_extra(s->conn, 201, o, loc);
    }
    xs_conn_unref(s->conn);
    xs_http_request_free(s->req);
    xs_batch_free(s->batch);
    free(s->ids);
    free(s->scene_root);
    free(s);
}

static void insert_run(xs_insert_task_t *t)
{
    bsub_t *s = (bsub_t *)t;
    xs_daemon_t *d = s->d;
    size_t n = s->batch->n;
    xs_store_job_t *rows = calloc(n, sizeof *rows);
    if (!rows || !(s->ids = calloc(n, sizeof *s->ids))) {
        free(rows);
        s->rc = xs_error_set(&s->err, XS_ENOMEM, NULL, "out of memory");
        return;
    }
    for (size_t i = 0; i < n; i++)
        xs_submit_store_row(s->batch->jobs[i].job, s->batch->jobs[i].job_json, &rows[i]);
    s->rc = xs_store_batch_insert(d->store_insert, s->batch->name, rows, n, d->cfg->max_queue,
                                  &s->batch_id, s->ids, &s->err);
    free(rows);
    /* The job folders are not written here: each run lays out its folder from the stored job
     * when it starts (jobs.c, prepare), and three fsynced files per job made a 1000-job batch
     * wait 9 s for its 201 instead of 0.2 s. */
}

static void insert_done(xs_insert_task_t *t, int status)
{
    bsub_t *s = (bsub_t *)t;
    xs_daemon_t *d = s->d;
    s->rc = xs_submit_insert_outcome(d, status, s->rc, &s->err);
    if (!s->rc) {
        d->metrics.jobs_submitted_total += s->batch->n;
        d->metrics.batches_submitted_total++;
        xs_sched_kick(d);
    }
    bsub_finish(s);
}

static void parse_work(uv_work_t *w)
{
    bsub_t *s = w->data;
    s->rc = xs_batch_parse(s->req->body, s->req->body_len, &s->blim, &s->jlim, s->scene_root,
                           &s->batch, &s->err);
}

static void parse_after(uv_work_t *w, int status)
{
    bsub_t *s = w->data;
    /* Nothing of s may be written once the insert is queued: it runs in the pool. */
    if (!xs_submit_queue_insert(s->d, status, &s->rc, &s->err, &s->task, insert_run, insert_done))
        bsub_finish(s);
}

bool xs_batch_route_submit(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req)
{
    bsub_t *s = calloc(1, sizeof *s);
    if (!s || !(s->scene_root = strdup(d->cfg->scene_root))) {
        free(s);
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    s->d = d;
    s->conn = c;
    s->req = req;
    xs_jobs_limits(d->cfg, &s->jlim);
    s->blim.max_jobs = d->cfg->max_batch_jobs;
    s->work.data = s;
    if (uv_queue_work(d->loop, &s->work, parse_work, parse_after)) {
        free(s->scene_root);
        free(s);
        xs_conn_fail(c, XS_EINTERNAL, NULL, "cannot accept the batch now");
        return false;
    }
    d->submits_in_flight++;
    xs_conn_ref(c);
    return true;
}
