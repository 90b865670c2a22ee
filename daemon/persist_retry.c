/*
 * Retried final states (see persist_retry.h): one timer per job, in a list so that shutdown
 * can close them.
 */
#include "persist_retry.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "jobs.h"
#include "store.h"

#define RETRY_MS 1000

typedef struct pending {
    uv_timer_t timer;
    xs_daemon_t *d;
    int64_t id;
    int state;
    char pub[32];
    char *error;
    int tries;
    struct pending *next;
} pending_t;

static pending_t *pendings;

static void unlink_pending(pending_t *p)
{
    for (pending_t **pp = &pendings; *pp; pp = &(*pp)->next)
        if (*pp == p) {
            *pp = p->next;
            return;
        }
}

static void on_closed(uv_handle_t *h)
{
    pending_t *p = h->data;
    free(p->error);
    free(p);
}

static void on_retry(uv_timer_t *t)
{
    pending_t *p = t->data;
    xs_error_t err = {0};
    p->tries++;
    int rc = xs_store_job_set_state(p->d->store, p->id, xs_store_job_state_name(p->state),
                                    p->error, &err);
    if (rc && rc != XS_ECONFLICT)
        return; /* still no room: the timer repeats */
    if (rc)
        fprintf(stderr, "xsd: job %s: not stored as %s after all: %s\n", p->pub,
                xs_store_job_state_name(p->state), err.message);
    else
        fprintf(stderr, "xsd: job %s: stored as %s at retry %d\n", p->pub,
                xs_store_job_state_name(p->state), p->tries);
    xs_jobs_publish_state(p->d, p->id);
    uv_timer_stop(t);
    unlink_pending(p);
    uv_close((uv_handle_t *)t, on_closed);
}

void xs_persist_retry_final(xs_daemon_t *d, int64_t id, const char *pub, int state,
                            const char *error)
{
    pending_t *p = calloc(1, sizeof *p);
    if (!p)
        return;
    p->d = d;
    p->id = id;
    p->state = state;
    snprintf(p->pub, sizeof p->pub, "%s", pub);
    p->error = error ? strdup(error) : NULL;
    uv_timer_init(d->loop, &p->timer);
    p->timer.data = p;
    uv_unref((uv_handle_t *)&p->timer);
    uv_timer_start(&p->timer, on_retry, RETRY_MS, RETRY_MS);
    p->next = pendings;
    pendings = p;
    fprintf(stderr, "xsd: job %s: will keep trying to store it as %s\n", pub,
            xs_store_job_state_name(state));
}

void xs_persist_retry_close(void)
{
    while (pendings) {
        pending_t *p = pendings;
        pendings = p->next;
        uv_timer_stop(&p->timer);
        uv_close((uv_handle_t *)&p->timer, on_closed);
    }
}
