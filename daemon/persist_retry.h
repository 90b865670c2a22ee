/*
 * A job's final state that the store could not record (the state folder's disk is full, an
 * I/O error) is retried every second until it sticks, so that once space comes back the job
 * shows failed (or done) and can be retried, instead of staying "rendering" in the store
 * with no run behind it. Until then the job reads as it was stored; a restart of the daemon
 * would resume it from there, which is also correct.
 *
 * Loop thread only. The retry timers do not keep the loop alive; xs_persist_retry_close
 * (shutdown) stops and frees them.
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

#endif
