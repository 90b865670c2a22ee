/*
 * The Slurm backend's disk work, for the thread pool (blocking calls, never on the loop):
 * writing a job's slurm/ folder (task script and tile table, each atomically) and reading the
 * tail of a task's log. farm_slurm.c queues both with uv_queue_work.
 */
#ifndef XS_DAEMON_SLURM_FILES_H
#define XS_DAEMON_SLURM_FILES_H

#include <stddef.h>

/* Creates DIR/slurm, DIR/slurm/logs and DIR/tiles, writes DIR/slurm/tiles.tsv (0644) and
 * DIR/slurm/task.sh (0755), each with xs_write_atomic's steps (fsutil.h). Returns 0, or -1 with
 * a message naming the file in err. */
int xs_slurm_write_job_files(const char *dir, const char *tiles_tsv, const char *script, char *err,
                             size_t n);

/* Reads the last max bytes of path into *text (malloc'd, NUL-terminated) and *len. Returns 0
 * or an errno value (then *text may be NULL and *len 0). */
int xs_slurm_read_tail(const char *path, size_t max, char **text, size_t *len);

#endif
