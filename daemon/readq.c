/* The pool's read connection and its queue (readq.h). */
#include "readq.h"

#include <stdlib.h>

struct xs_readq {
    xs_store_t *store;
    xs_read_task_t *head, **tail; /* tail: the last next pointer, NULL when empty */
    bool busy;
};

int xs_readq_open(xs_daemon_t *d, const char *path, xs_error_t *err)
{
    struct xs_readq *q = calloc(1, sizeof *q);
    if (!q)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    int rc = xs_store_open_reader(path, &q->store, err);
    if (rc) {
        free(q);
        return rc;
    }
    d->readq = q;
    return 0;
}

void xs_readq_free(xs_daemon_t *d)
{
    if (!d->readq)
        return;
    xs_store_close(d->readq->store);
    free(d->readq);
    d->readq = NULL;
}

static void next(xs_daemon_t *d);

static void task_work(uv_work_t *w)
{
    xs_read_task_t *t = w->data;
    t->run(t, t->d->readq->store);
}

static void task_after(uv_work_t *w, int status)
{
    xs_read_task_t *t = w->data;
    xs_daemon_t *d = t->d;
    d->readq->busy = false;
    if (!status)
        d->metrics.store_pool_reads_total++;
    t->done(t, status);
    next(d);
}

static void next(xs_daemon_t *d)
{
    struct xs_readq *q = d->readq;
    while (!q->busy && q->head) {
        xs_read_task_t *t = q->head;
        q->head = t->next;
        if (!q->head)
            q->tail = NULL;
        if (d->stopping) {
            t->done(t, UV_ECANCELED);
            continue;
        }
        t->work.data = t;
        int rc = uv_queue_work(d->loop, &t->work, task_work, task_after);
        if (rc) {
            t->done(t, rc);
            continue;
        }
        q->busy = true;
    }
}

void xs_readq_enqueue(xs_daemon_t *d, xs_read_task_t *t)
{
    struct xs_readq *q = d->readq;
    t->d = d;
    t->next = NULL;
    *(q->tail ? q->tail : &q->head) = t;
    q->tail = &t->next;
    next(d);
}
