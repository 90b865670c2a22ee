/* The pool's read connection and its queue (readq.h). */
#include "daemon/readq.h"

#include <stdlib.h>

struct xs_readq {
    xs_store_t *store;
    xs_serialq_t q;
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
    xs_serialq_init(&q->q, d->loop, &d->stopping);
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

static void read_run(xs_serialq_task_t *base)
{
    xs_read_task_t *t = (xs_read_task_t *)base;
    t->run(t, t->d->readq->store);
}

static void read_done(xs_serialq_task_t *base, int status)
{
    xs_read_task_t *t = (xs_read_task_t *)base;
    if (!status)
        t->d->metrics.store_pool_reads_total++;
    t->done(t, status);
}

void xs_readq_enqueue(xs_daemon_t *d, xs_read_task_t *t)
{
    t->d = d;
    t->base.run = read_run;
    t->base.done = read_done;
    xs_serialq_push(&d->readq->q, &t->base);
}
