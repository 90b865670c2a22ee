/*
 * A job's final state that the store could not record (the state folder's disk is full, an
 * I/O error) is retried until it sticks, so that once space comes back the job shows failed
 * (or done) and can be retried, instead of staying "rendering" in the store with no run
 * behind it. Until then the job reads as it was stored; a restart of the daemon would resume
 * it from there, which is also correct.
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

#include <stdint.h>

#include "daemon.h"

/* Keeps trying to store job id (public id pub) as state (a store state number) with error. */
void xs_persist_retry_final(xs_daemon_t *d, int64_t id, const char *pub, int state,
                            const char *error);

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
