/*
 * Live streams to clients: subscribers of GET /v1/jobs/{id}/events (one JSON object per line,
 * chunked, ended after the job's final state) and followers of GET /v1/jobs/{id}/log?follow=1
 * (the log so far, then every append as it is queued, ended when the job is final).
 *
 * routes.c subscribes connections; jobs.c publishes state and tile events; joblog.c's tap
 * feeds the log followers. Invariants: a stream never outlives its connection (the server's
 * on_close removes it) nor the daemon (xs_events_free ends every stream); a log follower gets
 * the file contents first and the appends queued after its read, in order, with nothing lost
 * or repeated (joblog.h explains why that holds).
 */
#ifndef XS_DAEMON_EVENTS_H
#define XS_DAEMON_EVENTS_H

#include <stdbool.h>
#include <stdint.h>

#include "daemon/joblog.h"
#include "daemon/server.h"

typedef struct xs_events xs_events_t;

int xs_events_new(xs_events_t **out);

/* Ends every stream and frees e. NULL is fine. */
void xs_events_free(xs_events_t *e);

/* The job_id of a stream of every job's events (GET /v1/events): it never ends by itself. */
#define XS_EVENTS_ALL INT64_C(0)

/* Answers c with an event stream for job_id (or XS_EVENTS_ALL); first_line (a JSON object, no
 * newline) is sent at once; with final set the stream ends right after it. */
int xs_events_subscribe(xs_events_t *e, xs_conn_t *c, int64_t job_id, const char *first_line,
                        bool final);

/* Sends line (a JSON object, no newline) to the job's subscribers; final ends their streams
 * and the job's log followers. */
void xs_events_publish(xs_events_t *e, int64_t job_id, const char *line, bool final);

/* Answers c with the job's log (tile, or XS_JOBLOG_ALL) and then its appends until the job
 * is final (at once when final is set, after the contents). */
int xs_events_follow_log(xs_events_t *e, xs_joblog_t *jl, xs_conn_t *c, int64_t job_id,
                         const char *job_dir, int tile, bool final);

/* The joblog tap (ctx is the xs_events_t). */
void xs_events_log_tap(void *ctx, int64_t job, int tile, const char *data, size_t len);

/* Streams open. */
int xs_events_count(const xs_events_t *e);

#endif
