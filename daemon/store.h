/*
 * The daemon's durable job store: jobs and their tiles in one SQLite database (DESIGN.md §5).
 * xsd opens it at start, recovers every unfinished job from it (xs_store_unfinished), and
 * records each state change, tile outcome and progress step as it happens, so a daemon
 * killed at any instant restarts from the last committed change.
 *
 * Invariants. Every call is one short transaction: a job is stored whole or not at all, a
 * job's tiles are stored all together or not at all, a state change and its timestamps
 * land together. States are the strings of docs/API.md; the store refuses transitions the
 * job state machine does not have (XS_ECONFLICT), so a late event for a cancelled job cannot
 * resurrect it. Job ids come from SQLite's AUTOINCREMENT and are never reused, so a public id
 * ("j-000017") names one job forever.
 *
 * Durability. The database runs in WAL mode with synchronous=NORMAL. A commit then is a
 * write() of its WAL frames into the OS page cache, with no fsync; the WAL is fsynced at each
 * checkpoint. So a process crash or kill -9 at any instant loses nothing committed: the
 * frames are in the kernel, and the next open replays them. Only an OS crash or power loss
 * can lose the commits made since the WAL was last synced, rolling the database back to an
 * earlier consistent state, never corrupting it. For the daemon such a rollback mostly
 * repeats work: a job or tile state rolled back is driven forward again by recovery, and a
 * tile's EXR was fsynced by its worker before it was reported done (a cancel or pause lost
 * this way is the one visible effect: the job runs on). The one thing that
 * cannot be re-derived is a submission a client was told is accepted, so
 * xs_store_job_insert alone commits with synchronous=FULL (the WAL is fsynced before it
 * returns, which also makes every earlier commit durable): a 201 survives power loss. FULL
 * everywhere would put an fsync (0.1 to 20 ms) into every tile update on the loop thread
 * for no gain in correctness.
 *
 * Threads and cost. A store is one SQLite connection; calls must not overlap (make them all
 * from the loop thread, or hand them one at a time to the thread pool). Cheap enough for the
 * loop thread (one indexed row, tens of microseconds, no fsync): job_set_state,
 * job_set_priority, job_add_restart, job_set_samples_*, next_runnable, tile_set_state,
 * job_get for jobs whose job_json is small, counts. About every thousand written pages a
 * commit also runs SQLite's automatic checkpoint, which copies the WAL into the database and
 * fsyncs (milliseconds); that is the loop's worst case. Better on the thread pool: open,
 * close, job_insert (fsync, and job_json may be megabytes), tiles_insert and tiles_get
 * (one row per tile), job_list, unfinished.
 *
 * Strings handed in are borrowed for the call. Jobs and tiles handed out own their strings
 * (free them with xs_store_job_clear and xs_store_tiles_free); state strings in them point
 * at static storage and compare with strcmp. Timestamps are wall-clock seconds since the
 * epoch (REAL), 0 when not yet reached.
 */
#ifndef XS_DAEMON_STORE_H
#define XS_DAEMON_STORE_H

#include <stddef.h>
#include <stdint.h>

#include "proto/error.h"
#include "proto/vocab.h"

typedef struct xs_store xs_store_t;

/* The job and tile states are proto/vocab.h's (XS_JOB_*, XS_TILE_*, their wire strings in
 * the columns). XS_STORE_JOB_* and XS_STORE_TILE_* are the names the daemon used before
 * there was one vocabulary, kept as the same constants while files being edited elsewhere
 * (farm*.c, scheduler.c) still spell them so; new code writes XS_JOB_* and XS_TILE_*. */
#define XS_STORE_JOB_QUEUED XS_JOB_QUEUED
#define XS_STORE_JOB_PREPASS XS_JOB_PREPASS
#define XS_STORE_JOB_RENDERING XS_JOB_RENDERING
#define XS_STORE_JOB_STITCHING XS_JOB_STITCHING
#define XS_STORE_JOB_PAUSED XS_JOB_PAUSED
#define XS_STORE_JOB_DONE XS_JOB_DONE
#define XS_STORE_JOB_FAILED XS_JOB_FAILED
#define XS_STORE_JOB_CANCELLED XS_JOB_CANCELLED
#define XS_STORE_JOB_N_STATES XS_JOB_N_STATES
#define XS_STORE_TILE_QUEUED XS_TILE_QUEUED
#define XS_STORE_TILE_RENDERING XS_TILE_RENDERING
#define XS_STORE_TILE_DONE XS_TILE_DONE
#define XS_STORE_TILE_FAILED XS_TILE_FAILED
#define XS_STORE_TILE_N_STATES XS_TILE_N_STATES

/* Public ids: "j-" and the decimal id, zero-padded to at least six digits. */
#define XS_STORE_PUBLIC_ID_MAX 24
void xs_store_public_id(int64_t id, char out[XS_STORE_PUBLIC_ID_MAX]);
/* Parses the canonical form only ("j-000017", not "j-17" nor "j-0000017", so each job has
 * one name); returns 0 and the id, or XS_ENOT_FOUND (what an unknown id deserves). */
int xs_store_parse_public_id(const char *text, int64_t *id);

/*
 * One job. For xs_store_job_insert the caller fills name (may be NULL), priority, mode,
 * max_spp, min_spp, wx, ws, op, width, height, job_json and samples_total; the store sets
 * everything else. Jobs the store hands out have every field filled and own their strings.
 */
typedef struct xs_store_job {
    int64_t id;
    char public_id[XS_STORE_PUBLIC_ID_MAX];
    const char *name;        /* NULL when the job has none */
    const char *state;       /* the wire string of state_id */
    const char *paused_from; /* the state a paused job resumes to; NULL unless paused */
    xs_job_state_t state_id;
    int paused_from_id; /* an xs_job_state_t, -1 unless paused */
    int priority;
    const char *mode; /* gold, xs, x, s, xs-adaptive (not checked here) */
    int max_spp, min_spp;
    double wx, ws;
    const char *op;     /* add, mul */
    int mode_id, op_id; /* mode and op as xs_mode_t and xs_op_t, -1 for an unknown string */
    int width, height;
    const char *job_json; /* the normalised job; NULL in job_list and unfinished results */
    double created, started, finished;
    double state_since; /* when the job entered its current state */
    /* Seconds spent in each state, indexed by XS_STORE_JOB_*; the current state's entry
     * includes the time up to the read. Final states stay 0. */
    double timings[XS_STORE_JOB_N_STATES];
    const char *error; /* NULL when none */
    int worker_restarts;
    int64_t samples_total, samples_done;
    /* Tiles by state (XS_STORE_TILE_*) and their total, from the tiles table. */
    int64_t tiles[XS_STORE_TILE_N_STATES];
    int64_t tiles_total;
    int64_t batch_id; /* the batch the job belongs to, 0 for none */
    int batch_index;  /* its position in that batch */
    void *owned_;     /* the store's allocation behind the strings; do not touch */
} xs_store_job_t;

/* Frees the strings of a job the store filled in and zeroes it; NULL and zeroed jobs are
 * fine. */
void xs_store_job_clear(xs_store_job_t *job);

/* One tile of a job. index is its position in the job (0 ..), which is also its dispatch
 * rank, since the tiler sorts costliest first. */
typedef struct xs_store_tile {
    int index;
    int x0, y0, x1, y1; /* half-open pixel rectangle */
    double cost;
    int64_t samples;
    const char *state; /* the wire string of state_id */
    xs_tile_state_t state_id;
    int attempts;
    const char *last_error; /* NULL when none */
    int pid;                /* the worker rendering it, 0 when none */
    double started, finished;
} xs_store_tile_t;

/* Frees an array from xs_store_tiles_get; NULL is fine. */
void xs_store_tiles_free(xs_store_tile_t *tiles, size_t n);

/* Opens (creating if needed) the database at path, which the caller chose inside an
 * existing folder, and brings its schema to the current version by running each missing
 * migration in one transaction. A database written by a newer xsd: XS_EUNSUPPORTED; not a
 * database: XS_EBAD_FILE; file-system failures: negative errno or XS_EIO. */
int xs_store_open(const char *path, xs_store_t **store_out, xs_error_t *err);

/* The same, then the connection refuses every write (PRAGMA query_only): the thread pool's
 * reader (readq.h), which WAL lets read while the loop thread's connection writes. */
int xs_store_open_reader(const char *path, xs_store_t **store_out, xs_error_t *err);

/* Closes the connection (SQLite checkpoints the WAL into the database). NULL is fine. */
void xs_store_close(xs_store_t *store);

/* The clock behind every timestamp the store writes (wall-clock seconds); tests make time
 * deterministic with it. now == NULL restores the real clock. */
void xs_store_set_clock(xs_store_t *store, double (*now)(void *ctx), void *ctx);

/* The schema version of the open database. */
int xs_store_schema_version(const xs_store_t *store);

/* The store's SQLite connection, for modules with tables of their own in the same database
 * (study.c: schema version 2). Same threading rule as the store's calls. */
struct sqlite3;
struct sqlite3 *xs_store_sqlite(xs_store_t *store);

/* Stores a new job in state queued and returns its id. max_queued > 0 bounds the number of
 * unfinished jobs (queued, prepass, rendering, stitching, paused): when that many exist the
 * job is refused with XS_EQUEUE_FULL, counted and inserted in the same transaction so the
 * bound holds exactly. XS_EINVALID_FIELD for a missing mode, op or job_json or a
 * non-positive size. Commits with fsync (see Durability). */
int xs_store_job_insert(xs_store_t *store, const xs_store_job_t *in, int max_queued,
                        int64_t *id_out, xs_error_t *err);

/* Reads one job, job_json and tile counts included; XS_ENOT_FOUND when there is none. The
 * caller clears *out, also after an error (it is zeroed then). */
int xs_store_job_get(xs_store_t *store, int64_t id, xs_store_job_t *out, xs_error_t *err);

/* Called with each job of a list; the job is valid during the call only. Return 0 to go on,
 * anything else to stop: a negative value is then returned by the listing function. The
 * callback may call the store: it runs after the listing's transaction has ended. */
typedef int (*xs_store_job_cb)(const xs_store_job_t *job, void *ctx);

/* Jobs whose state is one of states[0 .. n_states) (all jobs when n_states is 0), newest
 * first, at most limit of them (limit <= 0: no limit), without job_json. An unknown state
 * string: XS_EINVALID_FIELD with field "state". */
int xs_store_job_list(xs_store_t *store, const char *const *states, int n_states, int limit,
                      xs_store_job_cb cb, void *ctx, xs_error_t *err);

/* Every job a restarted daemon must pick up again (queued, prepass, rendering, stitching,
 * paused), oldest first, without job_json. */
int xs_store_unfinished(xs_store_t *store, xs_store_job_cb cb, void *ctx, xs_error_t *err);

/*
 * Moves a job to new_state and records the times: the seconds spent in the old state are
 * added to its timing, started is set on first entering prepass, rendering or stitching,
 * finished is set on entering done, failed or cancelled and cleared on leaving them (retry),
 * paused_from is set on entering paused. error, when not NULL, replaces the job's error
 * text; leaving failed for a running state clears it.
 *
 * Allowed transitions (anything else is XS_ECONFLICT, the job unchanged):
 *   queued    -> prepass, rendering (gold mode has no prepass), paused, failed, cancelled
 *   prepass   -> rendering, queued, paused, failed, cancelled
 *   rendering -> stitching, queued, paused, failed, cancelled
 *   stitching -> done, rendering, queued, failed, cancelled
 *   paused    -> its paused_from state, queued, failed, cancelled
 *   failed    -> rendering, queued (retry)
 *   done, cancelled -> nothing
 * "queued" from a running state is how recovery restarts a job from scratch. XS_ENOT_FOUND
 * for an unknown job, XS_EINVALID_FIELD for a value that is not a state.
 */
int xs_store_job_set_state(xs_store_t *store, int64_t id, xs_job_state_t new_state,
                           const char *error, xs_error_t *err);

/* How many times job_set_state on this connection has written (or tried to write) a state.
 * Every job's state is changed only there, so the states read on another connection are still
 * every job's states while this count has not moved since the read began. */
uint64_t xs_store_state_changes(const xs_store_t *store);

/* Single-field updates; XS_ENOT_FOUND for an unknown job. Allowed in any state. */
int xs_store_job_set_priority(xs_store_t *store, int64_t id, int priority, xs_error_t *err);
int xs_store_job_add_restart(xs_store_t *store, int64_t id, xs_error_t *err);
int xs_store_job_set_samples_done(xs_store_t *store, int64_t id, int64_t samples_done,
                                  xs_error_t *err);
/* The total is known only once the prepass has produced the spp map. */
int xs_store_job_set_samples_total(xs_store_t *store, int64_t id, int64_t samples_total,
                                   xs_error_t *err);

/* The queued job to start next: highest priority first, first submitted first within a
 * priority. *id_out is 0 (and the call succeeds) when no job is queued. */
int xs_store_next_runnable(xs_store_t *store, int64_t *id_out, xs_error_t *err);

/* Stores a job's tiles, tiles[i] becoming tile i in state queued with 0 attempts (only the
 * rectangle, cost and samples of the input are read), in one transaction. XS_ECONFLICT when
 * the job already has tiles, XS_ENOT_FOUND when the job does not exist, XS_EINVALID_FIELD
 * for an empty rectangle. */
int xs_store_tiles_insert(xs_store_t *store, int64_t job_id, const xs_store_tile_t *tiles, size_t n,
                          xs_error_t *err);

/* Removes all of a job's tiles (before re-tiling a job whose prepass is redone). */
int xs_store_tiles_delete(xs_store_t *store, int64_t job_id, xs_error_t *err);

/* Records a tile's new state, attempt count and worker pid (0: none). error, when not
 * NULL, replaces last_error (a later success keeps the last error for the log). started is
 * set on entering rendering, finished on entering done or failed (and cleared on entering
 * queued or rendering). XS_ENOT_FOUND for an unknown tile, XS_EINVALID_FIELD for a value
 * that is not a state. */
int xs_store_tile_set_state(xs_store_t *store, int64_t job_id, int tile, xs_tile_state_t state,
                            int attempts, const char *error, int pid, xs_error_t *err);

/* All of a job's tiles in index order (*tiles_out heap, xs_store_tiles_free; NULL and 0
 * when it has none). */
int xs_store_tiles_get(xs_store_t *store, int64_t job_id, xs_store_tile_t **tiles_out,
                       size_t *n_out, xs_error_t *err);

/* Recovery: the job's rendering tiles go back to queued, their pid cleared (their workers
 * died with the old daemon); attempts are kept. *n_reset (may be NULL) says how many. */
int xs_store_tiles_reset_rendering(xs_store_t *store, int64_t job_id, size_t *n_reset,
                                   xs_error_t *err);

/* Retry: the job's failed tiles go back to queued with 0 attempts, so the bounded-retry
 * budget starts afresh; last_error is kept. *n_reset (may be NULL) says how many. The job's
 * own state is changed separately (failed -> rendering). */
int xs_store_tiles_retry_failed(xs_store_t *store, int64_t job_id, size_t *n_reset,
                                xs_error_t *err);

/* The number of jobs in each state, indexed by XS_STORE_JOB_* (for /metrics). */
int xs_store_counts(xs_store_t *store, int64_t counts[XS_STORE_JOB_N_STATES], xs_error_t *err);

/*
 * Batches (daemon/batch.c): a named group of jobs stored in one transaction, so a batch is
 * there whole or not at all. Public ids are "b-" and six or more digits, like jobs'. A
 * batch's state and progress are not stored: they are read from its jobs.
 */
typedef struct xs_store_batch {
    int64_t id;
    char public_id[XS_STORE_PUBLIC_ID_MAX];
    char *name;
    int64_t n_jobs;
    double created;
} xs_store_batch_t;

void xs_store_batch_public_id(int64_t id, char out[XS_STORE_PUBLIC_ID_MAX]);
/* The canonical form only ("b-000003"); XS_ENOT_FOUND otherwise. */
int xs_store_parse_batch_id(const char *text, int64_t *id);

/* Stores a batch and its n jobs (filled as for xs_store_job_insert; job i gets batch_index
 * i) in one transaction committed with fsync; ids_out[0 .. n) receive the job ids. The queue
 * bound counts the whole batch: when fewer than n more unfinished jobs fit under max_queued
 * (> 0), nothing is stored and the answer is XS_EQUEUE_FULL. Thread-pool work (it writes n
 * rows). */
int xs_store_batch_insert(xs_store_t *store, const char *name, const xs_store_job_t *jobs, size_t n,
                          int max_queued, int64_t *batch_out, int64_t *ids_out, xs_error_t *err);

/* One batch; XS_ENOT_FOUND when there is none. Clear *out afterwards. */
int xs_store_batch_get(xs_store_t *store, int64_t id, xs_store_batch_t *out, xs_error_t *err);
void xs_store_batch_clear(xs_store_batch_t *b);

/* Batches newest first, at most limit (<= 0: all); free with xs_store_batches_free. */
int xs_store_batch_list(xs_store_t *store, int limit, xs_store_batch_t **out, size_t *n_out,
                        xs_error_t *err);
void xs_store_batches_free(xs_store_batch_t *v, size_t n);

/* A batch's totals in two aggregate queries, whatever its size (for listings). progress_sum
 * adds, over its jobs, 1 for a final job and samples_done / samples_total (at most 1) for
 * the others; started is the earliest job start, finished the latest job end (0: none). */
typedef struct xs_store_batch_summary {
    int64_t n, counts[XS_STORE_JOB_N_STATES];
    int64_t tiles_total, tiles_done, samples_total, samples_done;
    double progress_sum, started, finished;
} xs_store_batch_summary_t;

int xs_store_batch_summary(xs_store_t *store, int64_t batch_id, xs_store_batch_summary_t *out,
                           xs_error_t *err);

/* The batch's jobs in batch order, without job_json (as xs_store_job_list). */
int xs_store_batch_jobs(xs_store_t *store, int64_t batch_id, xs_store_job_cb cb, void *ctx,
                        xs_error_t *err);

#endif
