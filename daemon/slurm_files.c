/* The Slurm backend's files (see slurm_files.h). */
#include "daemon/slurm_files.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/fsutil.h"

/* The mode is set with fchmod, so the task script is executable whatever the umask. */
static int write_file(const char *path, const char *data, size_t len, mode_t mode, char *err,
                      size_t n)
{
    xs_atomic_t a;
    int rc = xs_atomic_open(&a, path, mode, NULL);
    if (!rc && (rc = xs_atomic_write(&a, data, len, NULL)) == 0 && fchmod(a.fd, mode))
        rc = -errno;
    if (rc)
        xs_atomic_abort(&a);
    else
        rc = xs_atomic_commit(&a, NULL);
    if (rc)
        snprintf(err, n, "cannot write %s: %s", path, strerror(-rc));
    return rc ? -1 : 0;
}

int xs_slurm_write_job_files(const char *dir, const char *tiles_tsv, const char *script, char *err,
                             size_t n)
{
    char path[4300];
    const char *sub[] = {"slurm", "slurm/logs", "tiles"};
    for (int i = 0; i < 3; i++) {
        snprintf(path, sizeof path, "%s/%s", dir, sub[i]);
        if (mkdir(path, 0755) && errno != EEXIST) {
            snprintf(err, n, "cannot create %s: %s", path, strerror(errno));
            return -1;
        }
    }
    snprintf(path, sizeof path, "%s/slurm/tiles.tsv", dir);
    if (write_file(path, tiles_tsv, strlen(tiles_tsv), 0644, err, n))
        return -1;
    snprintf(path, sizeof path, "%s/slurm/task.sh", dir);
    return write_file(path, script, strlen(script), 0755, err, n);
}

int xs_slurm_read_tail(const char *path, size_t max, char **text, size_t *len)
{
    *text = NULL;
    *len = 0;
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return errno;
    struct stat sb;
    off_t start = 0;
    if (!fstat(fd, &sb) && (size_t)sb.st_size > max)
        start = sb.st_size - (off_t)max;
    char *buf = malloc(max + 1);
    int rc = 0;
    ssize_t got = buf ? pread(fd, buf, max, start) : -1;
    if (got < 0) {
        rc = buf ? errno : ENOMEM;
        got = 0;
    }
    close(fd);
    if (buf) {
        buf[got] = 0;
        *text = buf;
        *len = (size_t)got;
    }
    return rc;
}
