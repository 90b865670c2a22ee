/* The thread pool's one-at-a-time task queue (serialq.h). */
#include "daemon/serialq.h"

#include <stddef.h>

static void start_next(xs_serialq_t *q);

static void task_work(uv_work_t *w)
{
    xs_serialq_task_t *t = w->data;
    t->run(t);
}

static void task_after(uv_work_t *w, int status)
{
    xs_serialq_task_t *t = w->data;
    xs_serialq_t *q = t->q;
    q->busy = false;
    t->done(t, status); /* may free t */
    start_next(q);
}

static void start_next(xs_serialq_t *q)
{
    while (!q->busy && q->head) {
        xs_serialq_task_t *t = q->head;
        q->head = t->next;
        if (!q->head)
            q->tail = NULL;
        if (*q->stopping) {
            t->done(t, UV_ECANCELED);
            continue;
        }
        t->work.data = t;
        int rc = uv_queue_work(q->loop, &t->work, task_work, task_after);
        if (rc) {
            t->done(t, rc);
            continue;
        }
        q->busy = true;
    }
}

void xs_serialq_init(xs_serialq_t *q, uv_loop_t *loop, const bool *stopping)
{
    *q = (xs_serialq_t){.loop = loop, .stopping = stopping};
}

void xs_serialq_push(xs_serialq_t *q, xs_serialq_task_t *t)
{
    t->q = q;
    t->next = NULL;
    *(q->tail ? q->tail : &q->head) = t;
    q->tail = &t->next;
    start_next(q);
}
