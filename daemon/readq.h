/*
 * Store reads in the thread pool: a third SQLite connection to the daemon's database, opened
 * read-only (xs_store_open_reader), and a queue of read tasks that run on it one at a time
 * (a connection must not be used by two threads at once). WAL mode lets these reads run while
 * the loop thread's connection writes; each read sees the last commit made before it began.
 * batch.c and batch_view.c answer the batch routes this way, whose reads grow with the
 * batch (a thousand job rows cost the loop up to 0.15 s).
 *
 * A task's run executes in the pool with the read connection; its done runs on the loop
 * thread afterwards, status 0, or UV_ECANCELED (run never called) when the daemon was
 * stopping before the task's turn came (the queue is a serialq.h queue). Tasks in the pool when the
 * daemon stops run to their end: the loop keeps running until their done has been called, and the
 * connection is closed only after the loop (xs_readq_free). done answers its HTTP request through a
 * connection it holds a reference to (xs_conn_ref), so an answer to a connection closed meanwhile
 * is dropped, never written to freed memory.
 */
#ifndef XS_DAEMON_READQ_H
#define XS_DAEMON_READQ_H

#include <uv.h>

#include "daemon/daemon.h"
#include "daemon/serialq.h"

typedef struct xs_read_task {
    xs_serialq_task_t base; /* first: the queue (serialq.h) links these */
    xs_daemon_t *d;
    void (*run)(struct xs_read_task *t, xs_store_t *store);
    void (*done)(struct xs_read_task *t, int status);
} xs_read_task_t;

/* Opens the read connection on the database at path into d->readq. */
int xs_readq_open(xs_daemon_t *d, const char *path, xs_error_t *err);

/* Queues t (O(1)); it starts when the connection is free. */
void xs_readq_enqueue(xs_daemon_t *d, xs_read_task_t *t);

/* After the loop has ended: closes the connection and frees the queue. NULL is fine. */
void xs_readq_free(xs_daemon_t *d);

#endif
