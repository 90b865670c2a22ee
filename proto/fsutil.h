/*
 * Atomic, durable file writes, the one way every xsfarm program puts a file in place (the EXR
 * and PNG writers, the tile checksums, the daemon's job folders, Slurm files and prepass
 * cache, the client's downloads).
 *
 * A file is written under a temporary name in its own folder (PATH.tmp.<pid>.<n>), fsynced,
 * closed, renamed over PATH, and then the folder is fsynced so that the rename itself
 * survives a crash. Readers see the old file or the whole new one, never a part; after a
 * successful return the new file survives a power cut. On failure the temporary file is
 * removed and PATH is untouched.
 *
 * Errors name the file and the step: "PATH.tmp.1.0: cannot create: Permission denied",
 * "...: write: ...", "...: fsync: ...", "...: close: ...", "PATH: rename: ...",
 * "PATH: syncing the directory: ...". Functions return 0 or a negative errno.
 *
 * Test hook: when the environment variable XS_TEST_KILL_AFTER_WRITE is set and not empty, a
 * process whose committed PATH contains its value as a substring prints one line to stderr
 * and raises SIGKILL on itself right after the folder fsync, so that a test can kill a real
 * daemon exactly after a write it made (tests/integration/test_xsd_crash_writes.sh). Unset
 * or empty, it does nothing; it is read at each commit.
 */
#ifndef XS_PROTO_FSUTIL_H
#define XS_PROTO_FSUTIL_H

#include <limits.h>
#include <stddef.h>
#include <sys/types.h>

#include "proto/error.h"

/* An atomic write under way. Between xs_atomic_open and xs_atomic_commit or
 * xs_atomic_abort, fd is the temporary file, open for writing; the caller may write to it
 * directly (it must not close it). */
typedef struct xs_atomic {
    int fd;
    char path[PATH_MAX];
    char tmp[PATH_MAX];
} xs_atomic_t;

/* Creates the temporary file for path with the given mode (less the umask). 0, or a negative
 * errno with err set; a->fd is -1 then and nothing needs undoing. */
int xs_atomic_open(xs_atomic_t *a, const char *path, mode_t mode, xs_error_t *err);

/* Appends len bytes to the temporary file (retrying short writes and EINTR). On failure the
 * write stays open: the caller aborts it. */
int xs_atomic_write(xs_atomic_t *a, const void *data, size_t len, xs_error_t *err);

/* fsync, close, rename over the final path, fsync the folder. On failure before the rename
 * the temporary file is removed; a failed folder sync leaves the new file in place but its
 * durability in doubt, and is reported. Either way a->fd is closed. */
int xs_atomic_commit(xs_atomic_t *a, xs_error_t *err);

/* Closes and removes the temporary file; a no-op once committed or after a failed open. */
void xs_atomic_abort(xs_atomic_t *a);

/* The whole write in one call: data[0 .. len) becomes path's content. err may be NULL. */
int xs_write_atomic(const char *path, const void *data, size_t len, mode_t mode, xs_error_t *err);

/* fsyncs the directory containing path; 0 or a negative errno. File systems that cannot sync
 * a directory (EINVAL) count as success. */
int xs_fsync_parent(const char *path);

/* Records "PATH: WHAT: strerror(e)" with code -e and returns -e. */
int xs_errno_fail(xs_error_t *err, const char *path, const char *what, int e);

#endif
