/*
 * Pure helpers of the Slurm backend (farm_slurm.c), kept apart so unit tests reach them:
 * squeue's output lines, which job states are still running, shell quoting for the task
 * script and splitting of the extra sbatch arguments.
 * No I/O here.
 */
#ifndef XS_DAEMON_SLURM_UTIL_H
#define XS_DAEMON_SLURM_UTIL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/buf.h"

/* The squeue format the backend asks for (`squeue -h -t all -o ...`). */
#define XS_SLURM_SQUEUE_FORMAT "%F|%K|%T|%N"

/* One line of squeue output in XS_SLURM_SQUEUE_FORMAT. */
typedef struct xs_slurm_rec {
    int64_t array;   /* the array's job id (%F) */
    char tasks[256]; /* %K: "7", or a pending set "4-5,9%4"; the throttle after % is dropped */
    char state[32];  /* %T: RUNNING, PENDING, COMPLETED, FAILED, ... */
    char node[128];  /* %N: the node list, empty while pending */
} xs_slurm_rec_t;

/* Parses one line; 0, or -1 when it is not in the format (the line is then ignored). */
int xs_slurm_parse_squeue(const char *line, xs_slurm_rec_t *rec);

/* Whether task index t is in a %K set such as "3", "4-7" or "1,3-5". */
bool xs_slurm_tasks_contain(const char *tasks, int t);

/* Whether a job in this state may still run or write (pending, running, completing...):
 * unknown states count as active, so a task is never given up on by mistake. */
bool xs_slurm_state_active(const char *state);

/* Appends s single-quoted for /bin/sh. */
int xs_slurm_shell_quote(const char *s, xs_buf_t *out);

/* Splits s at spaces and tabs into a NULL-terminated array of copies (*argv, freed with
 * xs_slurm_free_args); no quoting rules. Returns the count or -1 (out of memory). */
int xs_slurm_split_args(const char *s, char ***argv);
void xs_slurm_free_args(char **argv);

/* Adds node to the comma-separated list (capacity cap) unless it is in it already or empty;
 * returns 1 when added, 0 otherwise (also when it does not fit). */
int xs_slurm_add_node(char *list, size_t cap, const char *node);

/* The last lines of a log, at most max bytes of it from a line start, newlines shown as
 * " | ", into out (always NUL-terminated). */
void xs_slurm_log_tail(const char *text, size_t len, size_t max, char *out, size_t n);

/* FNV-1a of s: names a daemon's jobs folder in its Slurm job names. */
unsigned xs_slurm_hash(const char *s);

/* The resource limits a task puts on its worker: the local workers' (isolation.h), 0 = none. */
typedef struct xs_slurm_limits {
    size_t as_bytes;    /* RLIMIT_AS (worker-max-memory) */
    size_t fsize_bytes; /* RLIMIT_FSIZE (worker-max-file-size) */
    double cpu_seconds; /* RLIMIT_CPU (worker-cpu-seconds): soft; hard 5 s later */
    int nofile;         /* RLIMIT_NOFILE (worker-max-files) */
} xs_slurm_limits_t;

/* The task script (malloc'd): /bin/sh whose arguments are the tiles of its array; task I
 * (SLURM_ARRAY_TASK_ID) takes argument I+1 as its tile, exports it as XS_TILE, sets the
 * limits of lim (NULL: none) with the shell's ulimit, no core dumps, SIGXFSZ ignored (a write
 * past the file-size limit then fails with EFBIG, which the worker names) and execs
 * `WORKER serve --job DIR --scene-root ROOT --threads T --tiles DIR/slurm/tiles.tsv --tile
 * $XS_TILE`, paths quoted. A limit above a hard limit the node already has keeps the node's.
 * An index past the arguments exits 2 with a message. */
char *xs_slurm_task_script(const char *worker, const char *dir, const char *scene_root, int threads,
                           const char *job, const xs_slurm_limits_t *lim);

/* MaxArraySize from `scontrol show config` output ("MaxArraySize            = 1001"), or -1
 * when no such line is there. */
int xs_slurm_parse_max_array(const char *text);

/* The tile table (malloc'd): a comment, then "N x0 y0 x1 y1" per tile. */
char *xs_slurm_tiles_table(const int (*rects)[4], int n);

#endif
