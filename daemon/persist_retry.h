/*
 * A job's final state that the store could not record (the state folder's disk is full, an
 * I/O error) is retried until it sticks, so that once space comes back the job shows failed
 * (or done) and can be retried, instead of staying "rendering" in the store with no run
 * behind it. Until then the API tells the truth from memory: the read paths lay the states
 * not yet stored over what the store says (xs_persist_retry_overlay: GET /v1/jobs/{id}, the
 * list, the events, the job controls), and /v1/health says "degraded" with the store's last
 * error (xs_persist_retry_reason). A restart of the daemon meanwhile forgets the overlay and
 * resumes the job from the store, which is also correct.
 *
 * One timer serves every stuck job. Each round tries the jobs oldest first and stops at the
 * first write the store still refuses (the others would be refused the same way, and each
 * refused write is a transaction on the loop thread), then waits twice as long as before:
 * 1 s, 2 s, 4 s ... up to 30 s. A round in which a write went through resets the wait to 1 s.
 *
 * Loop thread only. The timer does not keep the loop alive; xs_persist_retry_close
 * (shutdown) stops it and frees every pending retry.
 */
#ifndef XS_DAEMON_PERSIST_RETRY_H
#define XS_DAEMON_PERSIST_RETRY_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "daemon/daemon.h"
#include "daemon/store.h"

/* Keeps trying to store job id (public id pub) as state (a store state number) with error. */
void xs_persist_retry_final(xs_daemon_t *d, int64_t id, const char *pub, int state,
                            const char *error);

/* The same, with the store's error message for the write that was refused (NULL: none). */
void xs_persist_retry_final_err(xs_daemon_t *d, int64_t id, const char *pub, int state,
                                const char *error, const char *store_error);

/* When job j (as read from the store) has a state not stored yet: j's state, error and
 * finished become that state's (the strings borrowed from the retry, valid until the next
 * loop turn) and true is returned; otherwise j is left alone. */
bool xs_persist_retry_overlay(xs_store_job_t *j);

/* Does job id have a state not stored yet? */
bool xs_persist_retry_has(int64_t id);

/* Drops job id's pending state (the job was changed since, e.g. cancelled). */
void xs_persist_retry_forget(int64_t id);

/* The jobs whose state is not stored yet (0: the store is keeping up) and, when there are
 * some, a sentence for /v1/health into buf: how many, and the store's last error. */
int xs_persist_retry_reason(char *buf, size_t n);

/* Stops every pending retry (the next start resumes those jobs from the store). */
void xs_persist_retry_close(void);

/* For tests: the first and the longest wait (defaults 1000 and 30000 ms; 0 restores one);
 * the jobs waiting, store writes tried so far, and the wait before the next round (0: none
 * is scheduled). */
void xs_persist_retry_set_timing(uint64_t base_ms, uint64_t cap_ms);
int xs_persist_retry_pending(void);
uint64_t xs_persist_retry_attempts(void);
uint64_t xs_persist_retry_delay_ms(void);

#endif
