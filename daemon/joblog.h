/*
 * Job logs on disk, written and read without blocking the loop: each tile's worker output in
 * STATE/jobs/<id>/logs/tile-NNNN.log (headed "== tile N (attempt A) ==" per attempt), the
 * prepass's in logs/prepass.log and a worker's output outside any tile in logs/workers.log.
 *
 * farm_local.c and prepass.c append; routes.c reads for GET /v1/jobs/{id}/log; events.c gets a
 * tap of every append for `?follow=1`. Invariant: operations run one at a time in the order
 * they were queued (appends through uv_fs_* calls, reads in the thread pool), so a read sees
 * exactly the appends queued before it and none queued after it. That is what lets a log
 * follower read the file and then receive, through the tap, precisely the rest.
 */
#ifndef XS_DAEMON_JOBLOG_H
#define XS_DAEMON_JOBLOG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <uv.h>

/* The tile number of logs/prepass.log and logs/workers.log in taps and reads. */
#define XS_JOBLOG_PREPASS (-2)
#define XS_JOBLOG_WORKERS (-3)
/* Read every log of the job (tiles in order, then prepass and workers). */
#define XS_JOBLOG_ALL (-1)

/* Bytes one read returns at most (the tail is kept, with a note). */
#define XS_JOBLOG_READ_MAX ((size_t)32 << 20)

typedef struct xs_joblog xs_joblog_t;

/* Called for each append as it is queued. */
typedef void (*xs_joblog_tap_cb)(void *ctx, int64_t job, int tile, const char *data, size_t len);

/* rc 0: text (malloc'd, owned by the callee, NUL-terminated, may be empty) of len bytes. */
typedef void (*xs_joblog_read_cb)(void *arg, int rc, char *text, size_t len);

int xs_joblog_new(uv_loop_t *loop, xs_joblog_tap_cb tap, void *tap_ctx, xs_joblog_t **out);

/* Queues an append to job_dir's log of tile (or XS_JOBLOG_PREPASS / _WORKERS). Data is copied.
 * Failures are reported on stderr; logs never stop a job. */
void xs_joblog_append(xs_joblog_t *jl, int64_t job, const char *job_dir, int tile, const char *data,
                      size_t len);

/* printf flavour of append. */
void xs_joblog_printf(xs_joblog_t *jl, int64_t job, const char *job_dir, int tile, const char *fmt,
                      ...) __attribute__((format(printf, 5, 6)));

/* Queues a read of one tile's log, or of XS_JOBLOG_ALL. */
void xs_joblog_read(xs_joblog_t *jl, const char *job_dir, int tile, xs_joblog_read_cb cb,
                    void *arg);

/* Starts the shutdown: the tap is dropped and reads queued later fail, but jl stays valid and
 * appends are still written (a stopping worker's last lines reach its tile log), because
 * farms and prepasses may append until their processes are gone. NULL is fine. */
void xs_joblog_close(xs_joblog_t *jl);

/* Frees jl once its queued operations are done. Call it when nothing can append any more
 * (after the loop has run dry). NULL is fine. */
void xs_joblog_free(xs_joblog_t *jl);

#endif
