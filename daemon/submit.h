/*
 * Accepting a job (POST /v1/jobs): validate it, store it, lay out its folder, all without
 * blocking the loop. routes.c calls it with the request body.
 *
 * Steps: (1) in the thread pool, xs_job_parse with the daemon's limits and scene root (it
 * reads a scene_path file and checks asset files), then the canonical job JSON; (2) in the
 * thread pool again, on the daemon's second store connection (store_insert, used by no other
 * code and by one task at a time), xs_store_job_insert, which commits with fsync and counts
 * the queue limit in the same transaction, then STATE/jobs/<id>/ with scene.json, render.json
 * and job.json. The fsync never runs on the loop thread. Invariant: the callback reports
 * success only after the insert committed, so every 201 names a job that survives kill -9; the
 * folder failing is logged, not fatal, since a run rebuilds it from the stored job.
 */
#ifndef XS_DAEMON_SUBMIT_H
#define XS_DAEMON_SUBMIT_H

#include <stddef.h>
#include <stdint.h>

#include "daemon/daemon.h"
#include "daemon/serialq.h"
#include "proto/job.h"

/* rc 0: the job's id; else err says what was wrong. */
typedef void (*xs_submit_cb)(void *ctx, int rc, const xs_error_t *err, int64_t id);

/* body is borrowed until the callback. */
int xs_submit_start(xs_daemon_t *d, const char *body, size_t len, xs_submit_cb cb, void *ctx);

/* Work on d->store_insert (a job insert, a batch insert): tasks of d->insertq (serialq.h) run
 * one at a time, in the order queued. run executes in the thread pool; done on the loop thread
 * afterwards, with status UV_ECANCELED (and run never called) when the daemon was stopping. */
typedef xs_serialq_task_t xs_insert_task_t;

/* After a parse in the pool (status from uv_after_work, *rc and err from the parse): when the
 * parse failed, its work item was cancelled or the daemon is stopping, sets *rc and err to the
 * error to answer with and returns false; else appends t (O(1), run and done as above) to the
 * insert queue and returns true. The caller must not write t's struct after true. */
bool xs_submit_queue_insert(xs_daemon_t *d, int status, int *rc, xs_error_t *err,
                            xs_insert_task_t *t, void (*run)(xs_insert_task_t *),
                            void (*done)(xs_insert_task_t *, int));

/* In an insert task's done: the error to answer with (the insert's rc and err, the daemon
 * stopping before its turn, or a cancelled work item), or 0 when the insert committed. */
int xs_submit_insert_outcome(const xs_daemon_t *d, int status, int rc, xs_error_t *err);

/* The store row of a validated job (strings borrowed from job and job_json). */
void xs_submit_store_row(const xs_job_t *job, const char *job_json, xs_store_job_t *row);

#endif
