/*
 * Batches in the daemon: the routes under /v1/batches (docs/API.md "Batches"). routes.c
 * dispatches to them; the batch format and its expansion are proto/batch.h's.
 *
 * POST /v1/batches expands and validates the document in the thread pool (every job, with
 * the daemon's limits and scene root; max-batch-jobs bounds the expansion), then stores the
 * batch and all its jobs in one transaction on the insert connection, in the same queue as
 * single jobs (submit.h); the queue bound counts the whole batch (429, nothing stored). Only
 * then does it answer 201, so a batch that was answered is whole in the store, and one that
 * was refused left nothing behind. Each job's folder is laid out when the job starts.
 *
 * A batch's state and progress are read from its jobs on each request (the store keeps no
 * copy that could disagree): GET lists them in batch order, read and printed in the thread
 * pool on the read connection (batch_view.h), never on the loop thread. DELETE reads the
 * batch's jobs there too, then cancels each unfinished job as DELETE /v1/jobs/{id} would, a
 * few per loop turn (the loop stays responsive), and answers when the last one is.
 * POST .../pause, .../resume, .../retry and PATCH {"priority": P} go the same way over the
 * jobs they apply to (pausable, paused, failed, unfinished), answering the batch object with
 * "changed", the number of jobs changed; 409 when no job of the batch applies.
 */
#ifndef XS_DAEMON_BATCH_H
#define XS_DAEMON_BATCH_H

#include <stdbool.h>

#include "daemon/daemon.h"
#include "daemon/server.h"
#include "proto/http.h"
#include "proto/vocab.h"

/* Each returns true when it kept req for an asynchronous answer (and frees it then). */
bool xs_batch_route_submit(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req);
bool xs_batch_route_list(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req);
bool xs_batch_route_get(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, const char *id);

/* What DELETE, POST .../pause, .../resume, .../retry and PATCH {"priority": P} do to each job
 * of the batch they apply to: xs_batch_op_t, proto/vocab.h. */

/* op over the jobs of batch id; priority only for XS_BATCH_PRIORITY, whose body routes.c has
 * already checked. */
bool xs_batch_route_op(xs_daemon_t *d, xs_conn_t *c, const char *id, xs_batch_op_t op,
                       int priority);

#endif
