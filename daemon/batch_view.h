/*
 * The batch object of docs/API.md, built and printed in the thread pool on the read
 * connection (readq.h), and the answers made of it: GET /v1/batches/{id} (with every job's
 * object), GET /v1/batches (the summaries) and the answer that ends a batch operation (the
 * summary and "changed"). The loop thread only queues the read and, in the task's done,
 * writes the finished body.
 *
 * A job object has live fields (samples_per_second, workers) that only the loop thread can
 * read from the job's run: each answer takes a snapshot of every active run when it is
 * queued (a few runs, one per slot) and the pool looks the jobs up in it. Everything else
 * comes from the store, as it was at the last commit before the read began.
 */
#ifndef XS_DAEMON_BATCH_VIEW_H
#define XS_DAEMON_BATCH_VIEW_H

#include <stdint.h>

#include "daemon/daemon.h"
#include "daemon/server.h"
#include "daemon/store.h"

/* Each answers c later (it holds its own reference to c) or at once on failure. */

/* GET /v1/batches/{id}: text is the id as the client wrote it, id its parsed value. */
void xs_batch_view_get(xs_daemon_t *d, xs_conn_t *c, const char *text, int64_t id);

/* GET /v1/batches?limit=N (newest first). */
void xs_batch_view_list(xs_daemon_t *d, xs_conn_t *c, int limit);

/* The end of a batch operation: b's object without jobs, and "changed". b is copied. */
void xs_batch_view_answer(xs_daemon_t *d, xs_conn_t *c, const xs_store_batch_t *b, int64_t changed);

#endif
