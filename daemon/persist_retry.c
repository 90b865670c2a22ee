/*
 * Retried final states (see persist_retry.h): a list of stuck jobs, oldest first, and one
 * timer with exponential backoff.
 */
#include "daemon/persist_retry.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "daemon/jobs.h"
#include "daemon/store.h"

#define BASE_MS 1000
#define CAP_MS 30000

typedef struct pending {
    xs_daemon_t *d;
    int64_t id;
    int state;
    char pub[32];
    char *error;
    double since; /* when the state was reached */
    int tries;
    struct pending *next;
} pending_t;

static struct {
    pending_t *head, **tail; /* tail: the last next pointer (NULL: empty) */
    int n;
    uv_timer_t timer;
    bool timer_open;
    uint64_t base_ms, cap_ms, delay_ms; /* delay_ms: the wait of the round scheduled */
    uint64_t attempts;
    char last_error[XS_ERROR_MESSAGE_MAX]; /* the store's, for /v1/health */
} rq;

static uint64_t base_ms(void)
{
    return rq.base_ms ? rq.base_ms : BASE_MS;
}

static uint64_t cap_ms(void)
{
    return rq.cap_ms ? rq.cap_ms : CAP_MS;
}

static void pending_free(pending_t *p)
{
    free(p->error);
    free(p);
}

/* The head of the list went through (or conflicted): drop it. */
static void pop_head(void)
{
    pending_t *p = rq.head;
    rq.head = p->next;
    if (!rq.head)
        rq.tail = NULL;
    rq.n--;
    pending_free(p);
}

static void on_round(uv_timer_t *t);

static void schedule(uint64_t ms)
{
    rq.delay_ms = ms;
    uv_timer_start(&rq.timer, on_round, ms, 0);
}

static void on_round(uv_timer_t *t)
{
    (void)t;
    bool stored = false;
    while (rq.head) {
        pending_t *p = rq.head;
        xs_error_t err = {0};
        p->tries++;
        rq.attempts++;
        int rc =
            xs_store_job_set_state(p->d->store, p->id, (xs_job_state_t)p->state, p->error, &err);
        if (rc && rc != XS_ECONFLICT) {
            snprintf(rq.last_error, sizeof rq.last_error, "%s", err.message);
            break; /* still refused: the rest would be too */
        }
        if (rc)
            fprintf(stderr, "xsd: job %s: not stored as %s after all: %s\n", p->pub,
                    xs_job_state_name(p->state), err.message);
        else
            fprintf(stderr, "xsd: job %s: stored as %s at retry %d\n", p->pub,
                    xs_job_state_name(p->state), p->tries);
        stored = true;
        xs_daemon_t *d = p->d;
        int64_t id = p->id;
        pop_head();
        xs_jobs_publish_state(d, id);
    }
    if (!rq.head) {
        rq.delay_ms = 0;
        rq.last_error[0] = 0;
        return;
    }
    uint64_t next = stored ? base_ms() : rq.delay_ms * 2;
    schedule(next < cap_ms() ? next : cap_ms());
}

void xs_persist_retry_final(xs_daemon_t *d, int64_t id, const char *pub, int state,
                            const char *error)
{
    xs_persist_retry_final_err(d, id, pub, state, error, NULL);
}

static pending_t *find(int64_t id)
{
    for (pending_t *p = rq.head; p; p = p->next)
        if (p->id == id)
            return p;
    return NULL;
}

bool xs_persist_retry_has(int64_t id)
{
    return find(id) != NULL;
}

bool xs_persist_retry_overlay(xs_store_job_t *j)
{
    const pending_t *p = find(j->id);
    if (!p)
        return false;
    j->state = xs_job_state_name(p->state);
    j->state_id = (xs_job_state_t)p->state;
    j->paused_from = NULL;
    j->paused_from_id = -1;
    if (p->error)
        j->error = p->error;
    if (xs_job_state_final(j->state_id) && j->finished <= 0)
        j->finished = p->since;
    return true;
}

void xs_persist_retry_forget(int64_t id)
{
    for (pending_t **pp = &rq.head, *prev = NULL; *pp; prev = *pp, pp = &(*pp)->next) {
        pending_t *p = *pp;
        if (p->id != id)
            continue;
        *pp = p->next;
        if (rq.tail == &p->next)
            rq.tail = prev ? &prev->next : NULL;
        if (!rq.head)
            rq.tail = NULL;
        rq.n--;
        pending_free(p);
        return;
    }
}

int xs_persist_retry_reason(char *buf, size_t n)
{
    if (!rq.n)
        return 0;
    snprintf(buf, n,
             "the store cannot record the state of %d job%s (%s %s first), retried with "
             "backoff: %s",
             rq.n, rq.n == 1 ? "" : "s", rq.head->pub, xs_job_state_name(rq.head->state),
             rq.last_error[0] ? rq.last_error : "its write was refused");
    return rq.n;
}

void xs_persist_retry_final_err(xs_daemon_t *d, int64_t id, const char *pub, int state,
                                const char *error, const char *store_error)
{
    if (d->stopping)
        return; /* the next start resumes the job from the store */
    if (store_error)
        snprintf(rq.last_error, sizeof rq.last_error, "%s", store_error);
    xs_persist_retry_forget(id); /* one pending state per job: the latest */
    pending_t *p = calloc(1, sizeof *p);
    if (!p)
        return;
    p->d = d;
    p->id = id;
    p->state = state;
    snprintf(p->pub, sizeof p->pub, "%s", pub);
    p->error = error ? strdup(error) : NULL;
    p->since = xs_now();
    if (!rq.timer_open) {
        uv_timer_init(d->loop, &rq.timer);
        uv_unref((uv_handle_t *)&rq.timer);
        rq.timer_open = true;
    }
    *(rq.tail ? rq.tail : &rq.head) = p;
    rq.tail = &p->next;
    rq.n++;
    /* A round already scheduled keeps its wait: the store refused a write just now. */
    if (!uv_is_active((uv_handle_t *)&rq.timer))
        schedule(base_ms());
    fprintf(stderr, "xsd: job %s: will keep trying to store it as %s\n", pub,
            xs_job_state_name(state));
}

static void on_timer_closed(uv_handle_t *h)
{
    (void)h;
    rq.timer_open = false;
}

void xs_persist_retry_close(void)
{
    while (rq.head)
        pop_head();
    rq.delay_ms = 0;
    rq.last_error[0] = 0;
    if (rq.timer_open && !uv_is_closing((uv_handle_t *)&rq.timer)) {
        uv_timer_stop(&rq.timer);
        uv_close((uv_handle_t *)&rq.timer, on_timer_closed);
    }
}

void xs_persist_retry_set_timing(uint64_t base, uint64_t cap)
{
    rq.base_ms = base;
    rq.cap_ms = cap;
}

int xs_persist_retry_pending(void)
{
    return rq.n;
}

uint64_t xs_persist_retry_attempts(void)
{
    return rq.attempts;
}

uint64_t xs_persist_retry_delay_ms(void)
{
    return rq.delay_ms;
}
