/*
 * Job submission (see submit.h), one struct carried through the steps. Inserts queue up in
 * d->insertq (with batch inserts, batch.c) and run one at a time on d->store_insert, the
 * store connection that only the thread pool uses.
 */
#include "daemon/submit.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "daemon/jobs.h"
#include "daemon/scheduler.h"
#include "proto/job.h"

typedef struct xs_submission {
    xs_insert_task_t task; /* first: the insert queue links these */
    uv_work_t work;
    xs_daemon_t *d;
    const char *body;
    size_t len;
    xs_submit_cb cb;
    void *ctx;
    char *scene_root;
    xs_job_limits_t lim;
    xs_job_t *job;
    char *job_json;
    char dir[4200];
    int rc;
    xs_error_t err;
    int64_t id;
} sub_t;

static void finish(sub_t *s)
{
    s->d->submits_in_flight--;
    s->cb(s->ctx, s->rc, &s->err, s->id);
    xs_job_free(s->job);
    free(s->job_json);
    free(s->scene_root);
    free(s);
}

static void parse_work(uv_work_t *w)
{
    sub_t *s = w->data;
    s->rc = xs_job_parse(s->body, s->len, &s->lim, s->scene_root, &s->job, &s->err);
    if (!s->rc)
        s->rc = xs_job_to_json(s->job, &s->job_json, &s->err);
}

void xs_submit_store_row(const xs_job_t *job, const char *job_json, xs_store_job_t *row)
{
    *row = (xs_store_job_t){
        .name = job->name,
        .priority = job->priority,
        .mode = xs_mode_name(job->render.mode),
        .max_spp = job->render.max_spp,
        .min_spp = job->render.min_spp,
        .wx = job->render.weights[0],
        .ws = job->render.weights[1],
        .op = xs_op_name(job->render.op),
        .width = job->film.width,
        .height = job->film.height,
        .job_json = job_json,
        .samples_total = job->render.mode == XS_MODE_GOLD
                             ? (int64_t)job->film.width * job->film.height * job->render.max_spp
                             : 0,
    };
}

static void insert_run(xs_insert_task_t *t)
{
    sub_t *s = (sub_t *)t;
    xs_daemon_t *d = s->d;
    xs_store_job_t in;
    xs_submit_store_row(s->job, s->job_json, &in);
    s->rc = xs_store_job_insert(d->store_insert, &in, d->cfg->max_queue, &s->id, &s->err);
    if (!s->rc) {
        /* The job is committed; its folder is written here too, in the same pool task. */
        xs_daemon_job_dir(d, s->id, s->dir, sizeof s->dir);
        xs_error_t err = {0};
        if (xs_jobs_write_folder(s->dir, s->job, s->job_json, &err))
            fprintf(stderr, "xsd: %s (the folder is rebuilt when the job starts)\n", err.message);
    }
}

static void insert_done(xs_insert_task_t *t, int status)
{
    sub_t *s = (sub_t *)t;
    xs_daemon_t *d = s->d;
    s->rc = xs_submit_insert_outcome(d, status, s->rc, &s->err);
    if (!s->rc) {
        d->metrics.jobs_submitted_total++;
        xs_sched_kick(d);
    }
    finish(s);
}

bool xs_submit_queue_insert(xs_daemon_t *d, int status, int *rc, xs_error_t *err,
                            xs_insert_task_t *t, void (*run)(xs_insert_task_t *),
                            void (*done)(xs_insert_task_t *, int))
{
    if (status && !*rc)
        *rc = xs_error_set(err, XS_EINTERNAL, NULL, "the submission was cancelled");
    if (!*rc && d->stopping)
        *rc = xs_error_set(err, XS_ESHUTTING_DOWN, NULL, "the daemon is shutting down");
    if (*rc)
        return false;
    t->run = run;
    t->done = done;
    xs_serialq_push(&d->insertq, t);
    return true;
}

int xs_submit_insert_outcome(const xs_daemon_t *d, int status, int rc, xs_error_t *err)
{
    if (status == UV_ECANCELED && !rc && d->stopping)
        rc = xs_error_set(err, XS_ESHUTTING_DOWN, NULL, "the daemon is shutting down");
    else if (status && !rc)
        rc = xs_error_set(err, XS_EINTERNAL, NULL, "the submission was cancelled");
    return rc;
}

static void parse_after(uv_work_t *w, int status)
{
    sub_t *s = w->data;
    /* Nothing of s may be written once the insert is queued: it runs in the pool. */
    if (!xs_submit_queue_insert(s->d, status, &s->rc, &s->err, &s->task, insert_run, insert_done))
        finish(s);
}

int xs_submit_start(xs_daemon_t *d, const char *body, size_t len, xs_submit_cb cb, void *ctx)
{
    sub_t *s = calloc(1, sizeof *s);
    if (!s || !(s->scene_root = strdup(d->cfg->scene_root))) {
        free(s);
        return XS_ENOMEM;
    }
    s->d = d;
    s->body = body;
    s->len = len;
    s->cb = cb;
    s->ctx = ctx;
    xs_jobs_limits(d->cfg, &s->lim);
    s->work.data = s;
    int rc = uv_queue_work(d->loop, &s->work, parse_work, parse_after);
    if (rc) {
        free(s->scene_root);
        free(s);
        return rc;
    }
    d->submits_in_flight++;
    return 0;
}
