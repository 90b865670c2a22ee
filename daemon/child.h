/*
 * A child process with line-oriented pipes: how the daemon runs `xsworker serve` (farm_local.c)
 * and `xsworker prepass` (prepass.c) without ever blocking its loop.
 *
 * The child is spawned with uv_spawn; its stdout and stderr arrive as whole lines through
 * callbacks (a line longer than 64 KiB is delivered in pieces), its stdin takes writes.
 * Invariants: on_exit is called exactly once for every child that spawned, and only after the
 * process has exited *and* both output pipes have reached end of file (or a short grace period
 * has passed), so a line the child wrote just before dying is never lost and never arrives
 * after on_exit. After on_exit returns, the child closes its handles and frees itself; the
 * owner must forget it. To abandon a child, kill it and wait for on_exit.
 */
#ifndef XS_DAEMON_CHILD_H
#define XS_DAEMON_CHILD_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <uv.h>

typedef struct xs_child xs_child_t;

typedef struct xs_child_cbs {
    /* One line without its newline (len may be 0); NUL-terminated for convenience. */
    void (*on_stdout)(xs_child_t *c, void *arg, const char *line, size_t len);
    void (*on_stderr)(xs_child_t *c, void *arg, const char *line, size_t len);
    /* exit_status is the exit code when term_signal is 0. */
    void (*on_exit)(xs_child_t *c, void *arg, int64_t exit_status, int term_signal);
} xs_child_cbs_t;

/* Spawns file with args (args[0] is the program name, NULL-terminated). with_stdin: a pipe
 * the caller writes to; otherwise stdin is /dev/null. Returns 0 and *out, or a negative libuv
 * code (nothing to clean up then; on_exit is never called). */
int xs_child_spawn(uv_loop_t *loop, const char *file, char *const *args, bool with_stdin,
                   const xs_child_cbs_t *cbs, void *arg, xs_child_t **out);

/* The same for a tool of the daemon's own (sbatch, squeue...): never through the worker
 * isolation wrapper (no worker limits, no worker-user, file looked up on PATH by libuv). */
int xs_child_spawn_tool(uv_loop_t *loop, const char *file, char *const *args,
                        const xs_child_cbs_t *cbs, void *arg, xs_child_t **out);

/* Writes to the child's stdin (copied). Errors once stdin is closed or the child is gone. */
int xs_child_write(xs_child_t *c, const char *data, size_t len);

/* Closes the child's stdin: a worker reading assignments then ends cleanly. */
void xs_child_close_stdin(xs_child_t *c);

/* Sends a signal (SIGKILL to stop a worker at once). Harmless after the child exited. */
void xs_child_kill(xs_child_t *c, int signum);

int xs_child_pid(const xs_child_t *c);

/* Lowers the child's scheduling priority by nice steps (setpriority), so that rendering never
 * starves the daemon's loop of CPU. Best effort: failures are ignored. */
void xs_child_renice(xs_child_t *c, int nice);

/* Seconds since the child was spawned. */
double xs_child_age(const xs_child_t *c);

#endif
