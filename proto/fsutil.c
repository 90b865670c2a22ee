/*
 * Atomic, durable file writes (see fsutil.h). The order is what makes them durable: the
 * data is fsynced before the rename (otherwise a crash can leave the new name on an empty
 * or partial file), and the folder is fsynced after it (otherwise the rename itself can be
 * lost, and with it a file the caller already reported written).
 */
#include "proto/fsutil.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* Makes temporary names unique between the threads of one process. */
static atomic_uint tmp_seq;

int xs_atomic_open(xs_atomic_t *a, const char *path, mode_t mode, xs_error_t *err)
{
    a->fd = -1;
    a->tmp[0] = '\0';
    size_t n = strlen(path);
    int t = snprintf(a->tmp, sizeof a->tmp, "%s.tmp.%ld.%u", path, (long)getpid(),
                     atomic_fetch_add(&tmp_seq, 1));
    if (n >= sizeof a->path || t < 0 || (size_t)t >= sizeof a->tmp)
        return xs_errno_fail(err, path, "temporary name", ENAMETOOLONG);
    memcpy(a->path, path, n + 1);
    a->fd = open(a->tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, mode);
    if (a->fd < 0)
        return xs_errno_fail(err, a->tmp, "cannot create", errno);
    return 0;
}

int xs_atomic_write(xs_atomic_t *a, const void *data, size_t len, xs_error_t *err)
{
    const char *p = data;
    while (len > 0) {
        ssize_t w = write(a->fd, p, len);
        if (w < 0 && errno == EINTR)
            continue;
        if (w < 0)
            return xs_errno_fail(err, a->tmp, "write", errno);
        p += w;
        len -= (size_t)w;
    }
    return 0;
}

void xs_atomic_abort(xs_atomic_t *a)
{
    if (a->fd < 0)
        return;
    close(a->fd);
    a->fd = -1;
    unlink(a->tmp);
}

/* The test hook of fsutil.h: inert unless XS_TEST_KILL_AFTER_WRITE names part of path. */
static void test_kill_after_write(const char *path)
{
    const char *want = getenv("XS_TEST_KILL_AFTER_WRITE");
    if (!want || !*want || !strstr(path, want))
        return;
    fprintf(stderr, "xs_write_atomic: XS_TEST_KILL_AFTER_WRITE: %s is written; killing pid %ld\n",
            path, (long)getpid());
    fflush(stderr);
    raise(SIGKILL);
}

int xs_atomic_commit(xs_atomic_t *a, xs_error_t *err)
{
    int rc = 0;
    if (fsync(a->fd) < 0)
        rc = xs_errno_fail(err, a->tmp, "fsync", errno);
    if (close(a->fd) < 0 && rc == 0)
        rc = xs_errno_fail(err, a->tmp, "close", errno);
    a->fd = -1;
    if (rc == 0 && rename(a->tmp, a->path) < 0)
        rc = xs_errno_fail(err, a->path, "rename", errno);
    if (rc < 0) {
        unlink(a->tmp);
        return rc;
    }
    /* The file is in place; a failed directory sync only leaves the rename's durability in
     * doubt, but the caller asked for a durable write, so it hears about it. */
    rc = xs_fsync_parent(a->path);
    if (rc < 0)
        return xs_errno_fail(err, a->path, "syncing the directory", -rc);
    test_kill_after_write(a->path);
    return 0;
}

int xs_write_atomic(const char *path, const void *data, size_t len, mode_t mode, xs_error_t *err)
{
    xs_atomic_t a;
    int rc = xs_atomic_open(&a, path, mode, err);
    if (rc == 0 && (rc = xs_atomic_write(&a, data, len, err)) < 0)
        xs_atomic_abort(&a);
    return rc < 0 ? rc : xs_atomic_commit(&a, err);
}

int xs_fsync_parent(const char *path)
{
    char dir[PATH_MAX];
    const char *slash = strrchr(path, '/');
    if (!slash) {
        strcpy(dir, ".");
    } else if (slash == path) {
        strcpy(dir, "/");
    } else {
        size_t n = (size_t)(slash - path);
        if (n >= sizeof(dir))
            return -ENAMETOOLONG;
        memcpy(dir, path, n);
        dir[n] = '\0';
    }
    int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0)
        return -errno;
    int rc = 0;
    /* Some file systems cannot sync a directory; that is not a failed write. */
    if (fsync(fd) < 0 && errno != EINVAL)
        rc = -errno;
    close(fd);
    return rc;
}

int xs_errno_fail(xs_error_t *err, const char *path, const char *what, int e)
{
    return xs_error_set(err, -e, NULL, "%s: %s: %s", path, what, strerror(e));
}
