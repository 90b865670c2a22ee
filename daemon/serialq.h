/*
 * A first-in, first-out queue of work for the libuv thread pool whose tasks run one at a time,
 * in the order queued. The daemon's pool-side store connections (submit.c's insert connection,
 * readq.c's read-only one) must never be used by two threads at once, and inserts must commit
 * in submission order; each has one of these.
 *
 * A task's run executes in the pool; its done runs on the loop thread afterwards, with the
 * status of uv_after_work (0, or UV_ECANCELED), or, without run having been called, with
 * UV_ECANCELED when *stopping was already set when the task's turn came, or with the error of
 * uv_queue_work. The task is the caller's memory until done; done may free it and may push
 * more tasks.
 */
#ifndef XS_DAEMON_SERIALQ_H
#define XS_DAEMON_SERIALQ_H

#include <stdbool.h>
#include <uv.h>

typedef struct xs_serialq_task {
    uv_work_t work;
    struct xs_serialq_task *next;
    struct xs_serialq *q; /* set by push */
    void (*run)(struct xs_serialq_task *t);
    void (*done)(struct xs_serialq_task *t, int status);
} xs_serialq_task_t;

typedef struct xs_serialq {
    uv_loop_t *loop;
    const bool *stopping;
    xs_serialq_task_t *head, **tail; /* tail: the last next pointer, NULL when empty */
    bool busy;
} xs_serialq_t;

/* An empty queue on loop; stopping is read before each task starts. */
void xs_serialq_init(xs_serialq_t *q, uv_loop_t *loop, const bool *stopping);

/* Appends t (O(1)) and starts it when the task before it is done. */
void xs_serialq_push(xs_serialq_t *q, xs_serialq_task_t *t);

#endif
