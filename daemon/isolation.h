/*
 * Isolation of the processes xsd starts (workers and prepasses): resource limits and, when
 * xsd runs as root, an unprivileged user.
 *
 * uv_spawn has no hook between fork and exec, so xsd starts every child through itself:
 *     xsd --exec-worker as=B cpu=S nofile=N fsize=B uid=U gid=G -- FILE ARGV...
 * That mode (xs_isolation_exec_main, the first thing main() checks) sets the limits with
 * setrlimit, drops to the user, and execs FILE; it runs before any code of the worker, so a
 * scene that is an allocation bomb meets the address-space limit while it loads, before the
 * worker's ready line. The alternative, prlimit(2) on the new pid right after uv_spawn, would
 * race with the worker's scene loading (uv_spawn returns after the exec), and a user cannot be
 * changed from outside at all. The exec keeps the pid, so the daemon's kill, renice and
 * timeouts reach the worker itself.
 *
 * Limits (config.h, 0 = no limit): worker-max-memory (RLIMIT_AS; default 16 GiB, none in
 * AddressSanitizer builds, whose shadow memory is terabytes of address space),
 * worker-cpu-seconds (RLIMIT_CPU; SIGXCPU at the limit, SIGKILL 5 s later; default a week:
 * a worker lives for a whole job and a prepass sums its threads, so this is a backstop
 * against runaways; a hung tile is the tile timeout's business), worker-max-files (RLIMIT_NOFILE;
 * 256), worker-max-file-size (RLIMIT_FSIZE; none; with it a write past the limit fails with EFBIG,
 * named by the worker, because SIGXFSZ is ignored). Core dumps are off (RLIMIT_CORE 0).
 *
 * worker-user (default: none, the workers run as xsd): the account workers run as. It needs
 * xsd to run as root, or to be xsd's own user. With it, xsd makes the state folder 0711 and the
 * jobs folder traversable, and chowns each job's folder and its tiles/ to the user, which
 * must be able to read the scene root; the database, the cache and other jobs' files stay the
 * daemon's. Before the loop starts xsd checks, as that user, that it can reach all of this
 * (xs_isolation_check_reach) and refuses to start otherwise, so that a worker in a folder the
 * user cannot enter is one clear error at start-up, not a "Permission denied" in every job.
 * When xsd runs as root without worker-user it warns at start-up.
 */
#ifndef XS_DAEMON_ISOLATION_H
#define XS_DAEMON_ISOLATION_H

#include <stdbool.h>

#include "daemon/config.h"
#include "proto/error.h"

/* Reads the settings from cfg (after xs_config_load): finds xsd's own binary, looks up
 * worker-user. Blocking (startup only). 0, or a negative code with err naming the setting. */
int xs_isolation_init(const xs_config_t *cfg, xs_error_t *err);

/* True once xs_isolation_init succeeded: children are then started through the wrapper. */
bool xs_isolation_active(void);

/* The argv to give uv_spawn instead of (file, args): the wrapper's, NULL-terminated, in one
 * allocation the caller frees. NULL when out of memory. */
char **xs_isolation_wrap(const char *file, char *const *args);

/* Makes a job folder (and its tiles/) usable by worker-user; nothing without one. Blocking:
 * for the thread pool. 0 or a negative errno. */
int xs_isolation_prepare_dir(const char *job_dir);

/* Makes the state and jobs folders traversable by worker-user; nothing without one. */
int xs_isolation_prepare_state(const char *state_dir, const char *jobs_dir);

/* Start-up, before the loop runs (blocking: it forks and waits): with worker-user, checks as
 * that user (a child that drops to it exactly as the wrapper does) that it can execute the
 * worker and enter every folder on the way to it, enter the state and jobs folders, and read
 * and enter the scene root. Without it, or for the slurm backend, there is nothing to check.
 * 0, or XS_EUSAGE with err naming the path, what the user cannot do with it and its mode and
 * owner, so that xsd refuses to start instead of failing every job with "Permission denied". */
int xs_isolation_check_reach(const xs_config_t *cfg, const char *state_dir, const char *jobs_dir,
                             xs_error_t *err);

/* True when argv asks for the wrapper mode. */
bool xs_isolation_is_exec(int argc, char **argv);

/* The wrapper mode: applies the limits and the user, execs the worker; returns only on
 * failure (exit status 127, with the reason on stderr). */
int xs_isolation_exec_main(int argc, char **argv);

#endif
