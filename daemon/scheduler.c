/*
 * Slots and job controls (see scheduler.h). `runs` holds every run object, active or winding
 * down; `waiting` holds jobs in a running state that have no run (left running by a dead
 * daemon, resumed, retried), oldest first; queued jobs wait in the store. The kick timer
 * (0 ms) defers slot filling to its own loop turn.
 */
#include "daemon/scheduler.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct xs_sched {
    xs_daemon_t *d;
    xs_run_t *runs;
    int64_t *waiting;
    size_t n_waiting, cap_waiting;
    uv_timer_t kick;
    bool kick_open, shutting_down;
};

static void on_kick(uv_timer_t *t);

int xs_sched_new(xs_daemon_t *d, xs_sched_t **out)
{
    xs_sched_t *s = calloc(1, sizeof *s);
    if (!s)
        return XS_ENOMEM;
    s->d = d;
    uv_timer_init(d->loop, &s->kick);
    s->kick.data = s;
    s->kick_open = true;
    *out = s;
    return 0;
}

void xs_sched_free(xs_sched_t *s)
{
    if (!s)
        return;
    free(s->waiting);
    free(s);
}

static xs_run_t *find_any(xs_sched_t *s, int64_t id)
{
    for (xs_run_t *r = s->runs; r; r = r->next)
        if (r->id == id)
            return r;
    return NULL;
}

xs_run_t *xs_sched_find(xs_daemon_t *d, int64_t id)
{
    for (xs_run_t *r = d->sched->runs; r; r = r->next)
        if (r->id == id && !r->halted && !r->ended)
            return r;
    return NULL;
}

const xs_run_t *xs_sched_runs(xs_daemon_t *d)
{
    return d->sched ? d->sched->runs : NULL;
}

static void waiting_remove(xs_sched_t *s, int64_t id)
{
    for (size_t i = 0; i < s->n_waiting; i++)
        if (s->waiting[i] == id) {
            memmove(s->waiting + i, s->waiting + i + 1, (s->n_waiting - i - 1) * sizeof(int64_t));
            s->n_waiting--;
            return;
        }
}

static int waiting_add(xs_sched_t *s, int64_t id)
{
    waiting_remove(s, id);
    if (s->n_waiting == s->cap_waiting) {
        size_t cap = s->cap_waiting ? 2 * s->cap_waiting : 16;
        int64_t *w = realloc(s->waiting, cap * sizeof *w);
        if (!w)
            return XS_ENOMEM;
        s->waiting = w;
        s->cap_waiting = cap;
    }
    /* Oldest (smallest id) first. */
    size_t i = s->n_waiting;
    while (i > 0 && s->waiting[i - 1] > id) {
        s->waiting[i] = s->waiting[i - 1];
        i--;
    }
    s->waiting[i] = id;
    s->n_waiting++;
    return 0;
}

void xs_sched_kick(xs_daemon_t *d)
{
    xs_sched_t *s = d->sched;
    if (s->shutting_down || !s->kick_open)
        return;
    uv_timer_start(&s->kick, on_kick, 0, 0);
}

static int active_runs(const xs_sched_t *s)
{
    int n = 0;
    for (const xs_run_t *r = s->runs; r; r = r->next)
        n += !r->halted && !r->ended;
    return n;
}

static void start_job(xs_sched_t *s, int64_t id)
{
    xs_error_t err = {0};
    xs_run_t *r = NULL;
    if (xs_run_start(s->d, id, &r, &err)) {
        char pub[XS_STORE_PUBLIC_ID_MAX];
        xs_store_public_id(id, pub);
        fprintf(stderr, "xsd: cannot start job %s: %s\n", pub, err.message);
        xs_store_job_set_state(s->d->store, id, XS_JOB_FAILED, err.message, NULL);
        xs_jobs_publish_state(s->d, id);
        return;
    }
    r->next = s->runs;
    s->runs = r;
}

static void on_kick(uv_timer_t *t)
{
    xs_sched_t *s = t->data;
    xs_daemon_t *d = s->d;
    if (s->shutting_down || d->draining)
        return;
    int active = active_runs(s);
    while (active < d->cfg->max_jobs) {
        int64_t id = 0;
        for (size_t i = 0; i < s->n_waiting; i++)
            if (!find_any(s, s->waiting[i])) {
                id = s->waiting[i];
                break;
            }
        if (id) {
            waiting_remove(s, id);
        } else {
            xs_error_t err = {0};
            if (xs_store_next_runnable(d->store, &id, &err)) {
                fprintf(stderr, "xsd: scheduler: %s\n", err.message);
                return;
            }
            if (!id || find_any(s, id))
                return; /* nothing queued, or its old run is still winding down */
        }
        start_job(s, id);
        active++;
    }
}

void xs_sched_run_ended(xs_daemon_t *d, xs_run_t *r)
{
    (void)r;
    xs_sched_kick(d);
}

void xs_sched_run_freed(xs_daemon_t *d, xs_run_t *r)
{
    xs_sched_t *s = d->sched;
    for (xs_run_t **p = &s->runs; *p; p = &(*p)->next)
        if (*p == r) {
            *p = r->next;
            break;
        }
    xs_sched_kick(d);
}

typedef struct recover_ctx {
    xs_daemon_t *d;
    int n_queued, n_running, n_paused;
} recover_ctx_t;

static int recover_one(const xs_store_job_t *job, void *arg)
{
    recover_ctx_t *c = arg;
    int st = job->state_id;
    if (st == XS_STORE_JOB_PREPASS || st == XS_STORE_JOB_RENDERING ||
        st == XS_STORE_JOB_STITCHING) {
        size_t n = 0;
        xs_store_tiles_reset_rendering(c->d->store, job->id, &n, NULL);
        if (waiting_add(c->d->sched, job->id))
            return XS_ENOMEM;
        c->n_running++;
        fprintf(stderr, "xsd: resuming job %s (%s; %zu tiles were rendering)\n", job->public_id,
                job->state, n);
    } else if (st == XS_STORE_JOB_QUEUED) {
        c->n_queued++;
    } else if (st == XS_STORE_JOB_PAUSED) {
        c->n_paused++;
    }
    return 0;
}

int xs_sched_recover(xs_daemon_t *d, xs_error_t *err)
{
    recover_ctx_t c = {.d = d};
    int rc = xs_store_unfinished(d->store, recover_one, &c, err);
    if (rc)
        return rc;
    if (c.n_running || c.n_queued || c.n_paused)
        fprintf(stderr, "xsd: recovered %d running, %d queued and %d paused jobs\n", c.n_running,
                c.n_queued, c.n_paused);
    xs_sched_kick(d);
    return 0;
}

/* --- controls --- */

static int get_job(xs_daemon_t *d, int64_t id, xs_store_job_t *j, xs_error_t *err)
{
    int rc = xs_store_job_get(d->store, id, j, err);
    if (rc)
        xs_store_job_clear(j);
    return rc;
}

int xs_sched_cancel(xs_daemon_t *d, int64_t id, xs_error_t *err)
{
    xs_store_job_t j = {0};
    int rc = get_job(d, id, &j, err);
    if (rc)
        return rc;
    if (xs_job_state_final(j.state_id)) {
        rc = xs_error_set(err, XS_ECONFLICT, "state", "job %s is already %s", j.public_id, j.state);
        xs_store_job_clear(&j);
        return rc;
    }
    xs_store_job_clear(&j);
    xs_run_t *r = xs_sched_find(d, id);
    if (r)
        xs_run_halt(r);
    waiting_remove(d->sched, id);
    if ((rc = xs_store_job_set_state(d->store, id, XS_JOB_CANCELLED, NULL, err)))
        return rc;
    xs_jobs_publish_state(d, id);
    xs_sched_kick(d);
    return 0;
}

int xs_sched_pause(xs_daemon_t *d, int64_t id, xs_error_t *err)
{
    xs_store_job_t j = {0};
    int rc = get_job(d, id, &j, err);
    if (rc)
        return rc;
    int st = j.state_id;
    if (st != XS_STORE_JOB_QUEUED && st != XS_STORE_JOB_PREPASS && st != XS_STORE_JOB_RENDERING) {
        rc = xs_error_set(err, XS_ECONFLICT, "state",
                          "job %s is %s; only queued, prepass and rendering jobs can be paused",
                          j.public_id, j.state);
        xs_store_job_clear(&j);
        return rc;
    }
    xs_store_job_clear(&j);
    if ((rc = xs_store_job_set_state(d->store, id, XS_JOB_PAUSED, NULL, err)))
        return rc;
    xs_run_t *r = xs_sched_find(d, id);
    if (r)
        xs_run_halt(r);
    waiting_remove(d->sched, id);
    xs_jobs_publish_state(d, id);
    xs_sched_kick(d);
    return 0;
}

int xs_sched_resume(xs_daemon_t *d, int64_t id, xs_error_t *err)
{
    xs_store_job_t j = {0};
    int rc = get_job(d, id, &j, err);
    if (rc)
        return rc;
    if (j.state_id != XS_JOB_PAUSED) {
        rc = xs_error_set(err, XS_ECONFLICT, "state", "job %s is %s, not paused", j.public_id,
                          j.state);
        xs_store_job_clear(&j);
        return rc;
    }
    xs_job_state_t target = XS_JOB_QUEUED;
    if (j.paused_from_id >= 0)
        target = (xs_job_state_t)j.paused_from_id;
    xs_store_job_clear(&j);
    if ((rc = xs_store_job_set_state(d->store, id, target, NULL, err)))
        return rc;
    if (target != XS_JOB_QUEUED)
        waiting_add(d->sched, id);
    xs_jobs_publish_state(d, id);
    xs_sched_kick(d);
    return 0;
}

int xs_sched_retry(xs_daemon_t *d, int64_t id, xs_error_t *err)
{
    xs_store_job_t j = {0};
    int rc = get_job(d, id, &j, err);
    if (rc)
        return rc;
    if (j.state_id != XS_JOB_FAILED) {
        rc = xs_error_set(err, XS_ECONFLICT, "state",
                          "job %s is %s; only a failed job can be retried", j.public_id, j.state);
        xs_store_job_clear(&j);
        return rc;
    }
    int64_t n_tiles = j.tiles_total;
    xs_store_job_clear(&j);
    size_t n = 0;
    if ((rc = xs_store_tiles_retry_failed(d->store, id, &n, err)))
        return rc;
    xs_job_state_t target = n_tiles ? XS_JOB_RENDERING : XS_JOB_QUEUED;
    if ((rc = xs_store_job_set_state(d->store, id, target, NULL, err)))
        return rc;
    if (n_tiles)
        waiting_add(d->sched, id);
    xs_jobs_publish_state(d, id);
    xs_sched_kick(d);
    return 0;
}

int xs_sched_set_priority(xs_daemon_t *d, int64_t id, int priority, xs_error_t *err)
{
    int rc = xs_store_job_set_priority(d->store, id, priority, err);
    if (rc)
        return rc;
    xs_jobs_publish_state(d, id);
    xs_sched_kick(d);
    return 0;
}

void xs_sched_drain(xs_daemon_t *d)
{
    for (xs_run_t *r = d->sched ? d->sched->runs : NULL; r; r = r->next)
        xs_run_drain(r);
}

int xs_sched_busy(xs_daemon_t *d)
{
    int n = 0;
    for (xs_run_t *r = d->sched ? d->sched->runs : NULL; r; r = r->next)
        n += xs_run_busy(r);
    return n;
}

void xs_sched_shutdown(xs_daemon_t *d)
{
    xs_sched_t *s = d->sched;
    if (!s || s->shutting_down)
        return;
    s->shutting_down = true;
    for (xs_run_t *r = s->runs, *next; r; r = next) {
        next = r->next;
        xs_run_halt(r); /* may free r and unlink it */
    }
    if (s->kick_open) {
        s->kick_open = false;
        uv_close((uv_handle_t *)&s->kick, NULL);
    }
}

int xs_sched_workers(xs_daemon_t *d)
{
    int n = 0;
    for (xs_run_t *r = d->sched->runs; r; r = r->next)
        n += xs_run_workers(r);
    return n;
}
