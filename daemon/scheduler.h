/*
 * Which job runs: the scheduler gives each of --max-jobs slots (default 1, so one job at a
 * time has all --workers) to the best waiting job, highest priority first and first submitted
 * first within a priority (the store's next_runnable order). Jobs that were running when the
 * daemon stopped, and paused jobs resumed, wait ahead of queued ones, since they were started
 * before. Cancel, pause, resume, retry and priority changes come through here, from routes.c.
 *
 * Invariants: at most max_jobs runs are active; a job has at most one run object at a time
 * (a job halted a moment ago is restarted only after its old run has been freed), and slot
 * changes are acted on in a deferred "kick", never in the middle of a run's callback.
 */
#ifndef XS_DAEMON_SCHEDULER_H
#define XS_DAEMON_SCHEDULER_H

#include <stdint.h>

#include "daemon/daemon.h"
#include "daemon/jobs.h"

int xs_sched_new(xs_daemon_t *d, xs_sched_t **out);

/* Frees the scheduler; every run must have been freed. */
void xs_sched_free(xs_sched_t *s);

/* Startup: jobs left running by the last daemon get their rendering tiles queued again and
 * wait for a slot in the order they were submitted. */
int xs_sched_recover(xs_daemon_t *d, xs_error_t *err);

/* Fills free slots (deferred to the next loop turn). */
void xs_sched_kick(xs_daemon_t *d);

/* The job's active run, or NULL. */
xs_run_t *xs_sched_find(xs_daemon_t *d, int64_t id);

/* Every run object (linked by next), halted and ended ones too; loop thread only. */
const xs_run_t *xs_sched_runs(xs_daemon_t *d);

/* From jobs.c: the run reached done or failed; its slot is free. */
void xs_sched_run_ended(xs_daemon_t *d, xs_run_t *r);
/* From jobs.c: the run is about to be freed; forget it. */
void xs_sched_run_freed(xs_daemon_t *d, xs_run_t *r);

/* Job controls; each returns 0 or a code with err set (XS_ENOT_FOUND, XS_ECONFLICT). */
int xs_sched_cancel(xs_daemon_t *d, int64_t id, xs_error_t *err);
int xs_sched_pause(xs_daemon_t *d, int64_t id, xs_error_t *err);
int xs_sched_resume(xs_daemon_t *d, int64_t id, xs_error_t *err);
int xs_sched_retry(xs_daemon_t *d, int64_t id, xs_error_t *err);
int xs_sched_set_priority(xs_daemon_t *d, int64_t id, int priority, xs_error_t *err);

/* Drain (daemon.h): no new run starts; every run drains (xs_run_drain). */
void xs_sched_drain(xs_daemon_t *d);

/* Runs with work under way that a drain waits for (xs_run_busy). */
int xs_sched_busy(xs_daemon_t *d);

/* Shutdown: halts every run; no new run starts. */
void xs_sched_shutdown(xs_daemon_t *d);

/* Live worker processes over all runs. */
int xs_sched_workers(xs_daemon_t *d);

#endif
