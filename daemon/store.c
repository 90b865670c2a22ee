/*
 * The job store on SQLite (store.h): schema and migrations, cached prepared statements, and
 * one function per store operation, each a single short transaction.
 *
 * Every statement is prepared once at open and reset (bindings cleared) by whoever used it
 * before the call returns, on success and failure alike: a SELECT left mid-step would hold
 * its read transaction open, pin the WAL and keep checkpoints from completing. Listing
 * functions copy their rows out, end the transaction, and only then run the caller's
 * callback, so a callback may call the store again and never runs inside a transaction.
 * SQLite's error codes are translated once, in db_error; nothing outside this file sees one.
 *
 * The schema lives in migrations[]: migrations[v] takes a database from version v to v + 1.
 * Released migrations are never edited, only appended to.
 */
#include "daemon/store.h"

#include <errno.h>
#include <inttypes.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ---- states (proto/vocab.h; the columns hold their wire strings) ---- */

#define BIT(s) (1u << XS_STORE_JOB_##s)

/* The state machine of store.h, as the set of states each state may move to. paused may
 * also go back to its paused_from, which set_state checks separately. */
static const unsigned job_next[XS_STORE_JOB_N_STATES] = {
    [XS_STORE_JOB_QUEUED] =
        BIT(PREPASS) | BIT(RENDERING) | BIT(PAUSED) | BIT(FAILED) | BIT(CANCELLED),
    [XS_STORE_JOB_PREPASS] =
        BIT(RENDERING) | BIT(QUEUED) | BIT(PAUSED) | BIT(FAILED) | BIT(CANCELLED),
    [XS_STORE_JOB_RENDERING] =
        BIT(STITCHING) | BIT(QUEUED) | BIT(PAUSED) | BIT(FAILED) | BIT(CANCELLED),
    [XS_STORE_JOB_STITCHING] =
        BIT(DONE) | BIT(RENDERING) | BIT(QUEUED) | BIT(FAILED) | BIT(CANCELLED),
    [XS_STORE_JOB_PAUSED] = BIT(QUEUED) | BIT(FAILED) | BIT(CANCELLED),
    [XS_STORE_JOB_DONE] = 0,
    [XS_STORE_JOB_FAILED] = BIT(RENDERING) | BIT(QUEUED),
    [XS_STORE_JOB_CANCELLED] = 0,
};

/* The states that keep a per-state timing column, in column order (t_queued .. t_paused). */
static const int timed_states[] = {XS_STORE_JOB_QUEUED, XS_STORE_JOB_PREPASS,
                                   XS_STORE_JOB_RENDERING, XS_STORE_JOB_STITCHING,
                                   XS_STORE_JOB_PAUSED};
#define N_TIMED ((int)(sizeof timed_states / sizeof timed_states[0]))

/* ---- public ids ---- */

void xs_store_public_id(int64_t id, char out[XS_STORE_PUBLIC_ID_MAX])
{
    snprintf(out, XS_STORE_PUBLIC_ID_MAX, "j-%06" PRId64, id);
}

int xs_store_parse_public_id(const char *text, int64_t *id)
{
    *id = 0;
    if (!text || text[0] != 'j' || text[1] != '-')
        return XS_ENOT_FOUND;
    int64_t v = 0;
    const char *p = text + 2;
    if (!*p)
        return XS_ENOT_FOUND;
    for (; *p; p++) {
        if (*p < '0' || *p > '9' || v > (INT64_MAX - 9) / 10)
            return XS_ENOT_FOUND;
        v = v * 10 + (*p - '0');
    }
    char canon[XS_STORE_PUBLIC_ID_MAX];
    xs_store_public_id(v, canon);
    if (v < 1 || strcmp(canon, text) != 0)
        return XS_ENOT_FOUND;
    *id = v;
    return 0;
}

/* ---- schema ---- */

static const char *const migrations[] = {
    /* 0 -> 1: jobs and tiles. */
    "CREATE TABLE jobs ("
    "  id INTEGER PRIMARY KEY AUTOINCREMENT,"
    "  public_id TEXT GENERATED ALWAYS AS (printf('j-%06d', id)) VIRTUAL,"
    "  name TEXT,"
    "  state TEXT NOT NULL CHECK (state IN ('queued', 'prepass', 'rendering', 'stitching',"
    "                                       'paused', 'done', 'failed', 'cancelled')),"
    "  paused_from TEXT CHECK (paused_from IN ('queued', 'prepass', 'rendering')),"
    "  priority INTEGER NOT NULL DEFAULT 0,"
    "  mode TEXT NOT NULL,"
    "  max_spp INTEGER NOT NULL,"
    "  min_spp INTEGER NOT NULL,"
    "  wx REAL NOT NULL,"
    "  ws REAL NOT NULL,"
    "  op TEXT NOT NULL,"
    "  width INTEGER NOT NULL CHECK (width > 0),"
    "  height INTEGER NOT NULL CHECK (height > 0),"
    "  job_json TEXT NOT NULL,"
    "  created REAL NOT NULL,"
    "  started REAL,"
    "  finished REAL,"
    "  state_since REAL NOT NULL,"
    "  t_queued REAL NOT NULL DEFAULT 0,"
    "  t_prepass REAL NOT NULL DEFAULT 0,"
    "  t_rendering REAL NOT NULL DEFAULT 0,"
    "  t_stitching REAL NOT NULL DEFAULT 0,"
    "  t_paused REAL NOT NULL DEFAULT 0,"
    "  error TEXT,"
    "  worker_restarts INTEGER NOT NULL DEFAULT 0,"
    "  samples_total INTEGER NOT NULL DEFAULT 0,"
    "  samples_done INTEGER NOT NULL DEFAULT 0"
    ");"
    /* next_runnable reads this index in order; counts and the unfinished scan use its
     * leading column. */
    "CREATE INDEX jobs_by_state ON jobs (state, priority DESC, id);"
    "CREATE TABLE tiles ("
    "  job_id INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,"
    "  idx INTEGER NOT NULL CHECK (idx >= 0),"
    "  x0 INTEGER NOT NULL,"
    "  y0 INTEGER NOT NULL,"
    "  x1 INTEGER NOT NULL,"
    "  y1 INTEGER NOT NULL,"
    "  cost REAL NOT NULL DEFAULT 0,"
    "  samples INTEGER NOT NULL DEFAULT 0,"
    "  state TEXT NOT NULL DEFAULT 'queued'"
    "    CHECK (state IN ('queued', 'rendering', 'done', 'failed')),"
    "  attempts INTEGER NOT NULL DEFAULT 0,"
    "  last_error TEXT,"
    "  pid INTEGER NOT NULL DEFAULT 0,"
    "  started REAL,"
    "  finished REAL,"
    "  PRIMARY KEY (job_id, idx),"
    "  CHECK (x0 >= 0 AND y0 >= 0 AND x1 > x0 AND y1 > y0)"
    ");"
    "CREATE INDEX tiles_by_state ON tiles (job_id, state);",
    /* 1 -> 2: batches (daemon/batch.c); a job may belong to one, at a position in it. Jobs
     * stored before keep NULL there: they are in no batch. */
    "CREATE TABLE batches ("
    "  id INTEGER PRIMARY KEY AUTOINCREMENT,"
    "  name TEXT NOT NULL,"
    "  n_jobs INTEGER NOT NULL CHECK (n_jobs > 0),"
    "  created REAL NOT NULL"
    ");"
    "ALTER TABLE jobs ADD COLUMN batch_id INTEGER REFERENCES batches (id);"
    "ALTER TABLE jobs ADD COLUMN batch_index INTEGER;"
    "CREATE INDEX jobs_by_batch ON jobs (batch_id, batch_index) WHERE batch_id IS NOT NULL;",
    /* 2 -> 3: the user study of the web page (study.h); jobs and tiles are untouched. */
    "CREATE TABLE study_sessions ("
    "  id INTEGER PRIMARY KEY AUTOINCREMENT,"
    "  participant TEXT NOT NULL,"
    "  condition TEXT NOT NULL CHECK (condition IN ('no_reference', 'reference')),"
    "  created REAL NOT NULL"
    ");"
    "CREATE TABLE study_trials ("
    "  session_id INTEGER NOT NULL REFERENCES study_sessions (id) ON DELETE CASCADE,"
    "  seq INTEGER NOT NULL CHECK (seq >= 0),"
    "  scene TEXT NOT NULL,"
    "  gold_job INTEGER NOT NULL,"
    "  test_job INTEGER NOT NULL,"
    "  gold_slot INTEGER NOT NULL CHECK (gold_slot IN (0, 1)),"
    "  choice INTEGER CHECK (choice IN (0, 1)),"
    "  correct INTEGER CHECK (correct IN (0, 1)),"
    "  response_ms REAL,"
    "  answered REAL,"
    "  PRIMARY KEY (session_id, seq),"
    "  UNIQUE (session_id, scene)"
    ");",
    /* 3 -> 4: the study's lookups by participant (study.c: one trial per scene per
     * participant, checked at each new session) read this index instead of every session. */
    "CREATE INDEX study_sessions_by_participant ON study_sessions (participant);",
};
#define SCHEMA_VERSION ((int)(sizeof migrations / sizeof migrations[0]))

/* ---- statements ---- */

#define UNFINISHED "('queued', 'prepass', 'rendering', 'stitching', 'paused')"

/* The columns job_from_row reads, in the order of the C_ enum; JSON is the job_json
 * column, or NULL where a listing leaves it out. */
#define JOB_COLS(JSON)                                                                             \
    "id, public_id, name, state, paused_from, priority, mode, max_spp, min_spp, wx, ws, op, "      \
    "width, height, " JSON ", created, started, finished, state_since, t_queued, t_prepass, "      \
    "t_rendering, t_stitching, t_paused, error, worker_restarts, samples_total, samples_done, "    \
    "batch_id, batch_index"

enum {
    C_ID,
    C_PUBLIC_ID,
    C_NAME,
    C_STATE,
    C_PAUSED_FROM,
    C_PRIORITY,
    C_MODE,
    C_MAX_SPP,
    C_MIN_SPP,
    C_WX,
    C_WS,
    C_OP,
    C_WIDTH,
    C_HEIGHT,
    C_JOB_JSON,
    C_CREATED,
    C_STARTED,
    C_FINISHED,
    C_STATE_SINCE,
    C_T_FIRST, /* t_queued; the N_TIMED columns follow in timed_states order */
    C_ERROR = C_T_FIRST + 5,
    C_RESTARTS,
    C_SAMPLES_TOTAL,
    C_SAMPLES_DONE,
    C_BATCH_ID,
    C_BATCH_INDEX,
};

#define TILE_COLS                                                                                  \
    "idx, x0, y0, x1, y1, cost, samples, state, attempts, last_error, pid, started, finished"

/* Every statement the store runs: (name, SQL). */
#define STMT_MAP(XX)                                                                               \
    XX(BEGIN, "BEGIN")                                                                             \
    XX(BEGIN_WRITE, "BEGIN IMMEDIATE")                                                             \
    XX(COMMIT, "COMMIT")                                                                           \
    XX(ROLLBACK, "ROLLBACK")                                                                       \
    XX(SYNC_FULL, "PRAGMA synchronous = FULL")                                                     \
    XX(SYNC_NORMAL, "PRAGMA synchronous = NORMAL")                                                 \
    XX(COUNT_UNFINISHED, "SELECT count(*) FROM jobs WHERE state IN " UNFINISHED)                   \
    XX(JOB_INSERT,                                                                                 \
       "INSERT INTO jobs (name, state, priority, mode, max_spp, min_spp, wx, ws, op, width, "      \
       "height, job_json, created, state_since, samples_total, batch_id, batch_index) VALUES "     \
       "(?1, 'queued', ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?12, ?13, ?14, ?15)")        \
    XX(JOB_GET, "SELECT " JOB_COLS("job_json") " FROM jobs WHERE id = ?1")                         \
    XX(JOB_LIST_ALL, "SELECT " JOB_COLS("NULL") " FROM jobs ORDER BY id DESC LIMIT ?1")            \
    XX(JOB_LIST_STATES,                                                                            \
       "SELECT " JOB_COLS("NULL") " FROM jobs WHERE state IN (?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)"     \
                                  " ORDER BY id DESC LIMIT ?1")                                    \
    XX(JOB_UNFINISHED,                                                                             \
       "SELECT " JOB_COLS("NULL") " FROM jobs WHERE state IN " UNFINISHED " ORDER BY id")          \
    XX(JOB_STATE_GET, "SELECT state, paused_from, state_since, started FROM jobs WHERE id = ?1")   \
    XX(JOB_STATE_SET,                                                                              \
       "UPDATE jobs SET state = ?2, state_since = ?3, t_queued = t_queued + ?4, "                  \
       "t_prepass = t_prepass + ?5, t_rendering = t_rendering + ?6, "                              \
       "t_stitching = t_stitching + ?7, t_paused = t_paused + ?8, started = ?9, "                  \
       "finished = ?10, error = CASE ?11 WHEN 1 THEN ?12 WHEN 2 THEN NULL ELSE error END, "        \
       "paused_from = ?13 WHERE id = ?1")                                                          \
    XX(JOB_SET_PRIORITY, "UPDATE jobs SET priority = ?2 WHERE id = ?1")                            \
    XX(JOB_ADD_RESTART, "UPDATE jobs SET worker_restarts = worker_restarts + 1 WHERE id = ?1")     \
    XX(JOB_SET_SAMPLES_DONE, "UPDATE jobs SET samples_done = ?2 WHERE id = ?1")                    \
    XX(JOB_SET_SAMPLES_TOTAL, "UPDATE jobs SET samples_total = ?2 WHERE id = ?1")                  \
    XX(JOB_EXISTS, "SELECT 1 FROM jobs WHERE id = ?1")                                             \
    XX(NEXT_RUNNABLE,                                                                              \
       "SELECT id FROM jobs WHERE state = 'queued' ORDER BY priority DESC, id LIMIT 1")            \
    XX(JOB_COUNTS, "SELECT state, count(*) FROM jobs GROUP BY state")                              \
    XX(TILE_COUNTS, "SELECT state, count(*) FROM tiles WHERE job_id = ?1 GROUP BY state")          \
    XX(TILES_ANY, "SELECT 1 FROM tiles WHERE job_id = ?1 LIMIT 1")                                 \
    XX(TILE_INSERT, "INSERT INTO tiles (job_id, idx, x0, y0, x1, y1, cost, samples) "              \
                    "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)")                                     \
    XX(TILES_DELETE, "DELETE FROM tiles WHERE job_id = ?1")                                        \
    XX(TILE_SET_STATE,                                                                             \
       "UPDATE tiles SET state = ?3, attempts = ?4, last_error = coalesce(?5, last_error), "       \
       "pid = ?6, started = CASE ?3 WHEN 'rendering' THEN ?7 WHEN 'queued' THEN NULL "             \
       "ELSE started END, finished = CASE WHEN ?3 IN ('done', 'failed') THEN ?7 "                  \
       "ELSE NULL END WHERE job_id = ?1 AND idx = ?2")                                             \
    XX(TILES_GET, "SELECT " TILE_COLS " FROM tiles WHERE job_id = ?1 ORDER BY idx")                \
    XX(TILES_RESET_RENDERING, "UPDATE tiles SET state = 'queued', pid = 0, started = NULL "        \
                              "WHERE job_id = ?1 AND state = 'rendering'")                         \
    XX(TILES_RETRY_FAILED,                                                                         \
       "UPDATE tiles SET state = 'queued', attempts = 0, pid = 0, started = NULL, "                \
       "finished = NULL WHERE job_id = ?1 AND state = 'failed'")                                   \
    XX(BATCH_INSERT, "INSERT INTO batches (name, n_jobs, created) VALUES (?1, ?2, ?3)")            \
    XX(BATCH_GET, "SELECT id, name, n_jobs, created FROM batches WHERE id = ?1")                   \
    XX(BATCH_LIST, "SELECT id, name, n_jobs, created FROM batches ORDER BY id DESC LIMIT ?1")      \
    XX(BATCH_JOBS, "SELECT " JOB_COLS("NULL") " FROM jobs WHERE batch_id = ?1 "                    \
                                              "ORDER BY batch_index")                              \
    XX(BATCH_SUMMARY,                                                                              \
       "SELECT state, count(*), sum(samples_total), sum(samples_done), min(started), "             \
       "max(finished), sum(CASE WHEN state IN ('done', 'failed', 'cancelled') THEN 1.0 "           \
       "WHEN samples_total > 0 THEN min(1.0, CAST(samples_done AS REAL) / samples_total) "         \
       "ELSE 0.0 END) FROM jobs WHERE batch_id = ?1 GROUP BY state")                               \
    XX(BATCH_TILES, "SELECT count(*), coalesce(sum(t.state = 'done'), 0) FROM tiles t "            \
                    "JOIN jobs j ON t.job_id = j.id WHERE j.batch_id = ?1")

enum {
#define STMT_ENUM(name, sql) S_##name,
    STMT_MAP(STMT_ENUM)
#undef STMT_ENUM
        N_STMT
};

static const char *const stmt_sql[N_STMT] = {
#define STMT_SQL(name, sql) sql,
    STMT_MAP(STMT_SQL)
#undef STMT_SQL
};

struct xs_store {
    sqlite3 *db;
    sqlite3_stmt *st[N_STMT];
    double (*now)(void *ctx);
    void *now_ctx;
    int version;
    uint64_t state_changes; /* job_set_state calls that wrote (xs_store_state_changes) */
};

static double real_now(void *ctx)
{
    (void)ctx;
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static double store_now(const xs_store_t *s)
{
    return s->now(s->now_ctx);
}

/* ---- errors ---- */

/* Translates an SQLite result code into ours and records what failed. The connection's
 * message must still be the one of the failing call, so call this before any reset. */
static int db_error(const xs_store_t *s, int rc, xs_error_t *err, const char *what)
{
    int code;
    int sys = s && s->db ? sqlite3_system_errno(s->db) : 0;
    switch (rc & 0xff) {
    case SQLITE_NOMEM:
        code = XS_ENOMEM;
        break;
    case SQLITE_FULL:
        code = -ENOSPC;
        break;
    case SQLITE_IOERR:
    case SQLITE_CANTOPEN:
    case SQLITE_READONLY:
    case SQLITE_PERM:
        code = sys > 0 ? -sys : XS_EIO;
        break;
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
        code = XS_EBAD_FILE;
        break;
    case SQLITE_CONSTRAINT:
        code = XS_ECONFLICT;
        break;
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
        code = -EBUSY;
        break;
    default:
        code = XS_EINTERNAL;
        break;
    }
    const char *msg = s && s->db ? sqlite3_errmsg(s->db) : sqlite3_errstr(rc);
    return xs_error_set(err, code, NULL, "job store: %s: %s", what, msg);
}

/* ---- statement helpers ---- */

static sqlite3_stmt *stmt(const xs_store_t *s, int which)
{
    return s->st[which];
}

static void stmt_done(sqlite3_stmt *st)
{
    sqlite3_reset(st);
    sqlite3_clear_bindings(st);
}

/* Binds text, NULL for NULL; SQLite copies it. Fails only for lack of memory or a string
 * past SQLite's length limit. */
static int bind_text(const xs_store_t *s, sqlite3_stmt *st, int i, const char *v, xs_error_t *err)
{
    int rc = v ? sqlite3_bind_text(st, i, v, -1, SQLITE_TRANSIENT) : sqlite3_bind_null(st, i);
    return rc == SQLITE_OK ? 0 : db_error(s, rc, err, "binding a string");
}

/* Binds a timestamp: NULL for 0 (not reached). */
static void bind_time(sqlite3_stmt *st, int i, double t)
{
    if (t > 0.0)
        sqlite3_bind_double(st, i, t);
    else
        sqlite3_bind_null(st, i);
}

/* Runs a statement that returns no rows, then resets it. */
static int run(const xs_store_t *s, int which, xs_error_t *err, const char *what)
{
    sqlite3_stmt *st = stmt(s, which);
    int rc = sqlite3_step(st);
    int ret = 0;
    if (rc != SQLITE_DONE && rc != SQLITE_ROW)
        ret = db_error(s, rc, err, what);
    stmt_done(st);
    return ret;
}

/* Runs an UPDATE and reports XS_ENOT_FOUND when it touched no row. */
static int run_update(const xs_store_t *s, int which, xs_error_t *err, const char *what, int64_t id)
{
    int rc = run(s, which, err, what);
    if (rc == 0 && sqlite3_changes(s->db) == 0) {
        char pub[XS_STORE_PUBLIC_ID_MAX];
        xs_store_public_id(id, pub);
        rc = xs_error_set(err, XS_ENOT_FOUND, NULL, "no job %s", pub);
    }
    return rc;
}

static int tx_begin(const xs_store_t *s, int write, xs_error_t *err)
{
    return run(s, write ? S_BEGIN_WRITE : S_BEGIN, err, "beginning a transaction");
}

/* Ends a transaction: commits when rc is 0, else rolls back; returns rc or the commit's
 * error. Some failures (I/O, disk full) already rolled back; then there is nothing left. */
static int tx_end(const xs_store_t *s, int rc, xs_error_t *err)
{
    if (rc == 0) {
        rc = run(s, S_COMMIT, err, "committing");
        if (rc == 0)
            return 0;
    }
    if (!sqlite3_get_autocommit(s->db))
        run(s, S_ROLLBACK, NULL, "rolling back");
    return rc;
}

static int not_found(xs_error_t *err, int64_t id)
{
    char pub[XS_STORE_PUBLIC_ID_MAX];
    xs_store_public_id(id, pub);
    return xs_error_set(err, XS_ENOT_FOUND, NULL, "no job %s", pub);
}

/* ---- open and close ---- */

/* Runs a script outside the statement cache (pragmas at open, migrations). */
static int exec(const xs_store_t *s, const char *sql, xs_error_t *err, const char *what)
{
    int rc = sqlite3_exec(s->db, sql, NULL, NULL, NULL);
    return rc == SQLITE_OK ? 0 : db_error(s, rc, err, what);
}

/* Brings the schema to SCHEMA_VERSION in one write transaction, so a crash mid-migration
 * leaves the old version intact. */
static int migrate(xs_store_t *s, xs_error_t *err)
{
    int rc = exec(s, "BEGIN IMMEDIATE", err, "beginning the schema check");
    if (rc < 0)
        return rc;
    rc = exec(s,
              "CREATE TABLE IF NOT EXISTS schema_version ("
              "  one INTEGER PRIMARY KEY CHECK (one = 1),"
              "  version INTEGER NOT NULL);"
              "INSERT OR IGNORE INTO schema_version (one, version) VALUES (1, 0);",
              err, "creating the schema version table");
    sqlite3_stmt *st = NULL;
    int version = -1;
    if (rc == 0) {
        int src = sqlite3_prepare_v2(s->db, "SELECT version FROM schema_version", -1, &st, NULL);
        if (src == SQLITE_OK)
            src = sqlite3_step(st);
        if (src == SQLITE_ROW)
            version = sqlite3_column_int(st, 0);
        else
            rc = db_error(s, src, err, "reading the schema version");
        sqlite3_finalize(st);
    }
    if (rc == 0 && (version < 0 || version > SCHEMA_VERSION)) {
        rc = xs_error_set(err, XS_EUNSUPPORTED, NULL,
                          "job store: schema version %d is not one this xsd knows (1..%d)", version,
                          SCHEMA_VERSION);
    }
    for (int v = version; rc == 0 && v < SCHEMA_VERSION; v++)
        rc = exec(s, migrations[v], err, "migrating the schema");
    if (rc == 0 && version < SCHEMA_VERSION) {
        char sql[80];
        snprintf(sql, sizeof sql, "UPDATE schema_version SET version = %d", SCHEMA_VERSION);
        rc = exec(s, sql, err, "recording the schema version");
    }
    if (rc == 0)
        rc = exec(s, "COMMIT", err, "committing the schema");
    if (rc < 0) {
        if (!sqlite3_get_autocommit(s->db))
            sqlite3_exec(s->db, "ROLLBACK", NULL, NULL, NULL);
        return rc;
    }
    s->version = SCHEMA_VERSION;
    return 0;
}

int xs_store_open(const char *path, xs_store_t **store_out, xs_error_t *err)
{
    *store_out = NULL;
    if (!path || !path[0])
        return xs_error_set(err, XS_EINVALID_FIELD, "path", "the job store needs a path");
    xs_store_t *s = calloc(1, sizeof *s);
    if (!s)
        return xs_error_set(err, XS_ENOMEM, NULL, "no memory for the job store");
    s->now = real_now;

    /* NOMUTEX: the store is never used by two threads at once (store.h), so SQLite's
     * per-call mutex would buy nothing. */
    int rc = sqlite3_open_v2(path, &s->db,
                             SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX |
                                 SQLITE_OPEN_EXRESCODE,
                             NULL);
    if (rc != SQLITE_OK) {
        rc = db_error(s, rc, err, path);
        goto fail;
    }
    /* A second process (an operator's sqlite3 shell) may hold a lock for a moment; wait
     * briefly rather than fail. The daemon itself is the only writer. */
    sqlite3_busy_timeout(s->db, 1000);

    /* journal_mode answers with the mode it ended up in: a file system without shared
     * memory support keeps "delete", and the durability argument of store.h needs WAL. */
    sqlite3_stmt *st = NULL;
    rc = sqlite3_prepare_v2(s->db, "PRAGMA journal_mode = WAL", -1, &st, NULL);
    if (rc == SQLITE_OK)
        rc = sqlite3_step(st);
    if (rc != SQLITE_ROW) {
        rc = db_error(s, rc, err, path);
        sqlite3_finalize(st);
        goto fail;
    }
    const char *mode = (const char *)sqlite3_column_text(st, 0);
    int wal = mode && strcmp(mode, "wal") == 0;
    sqlite3_finalize(st);
    if (!wal) {
        rc = xs_error_set(err, XS_EIO, NULL, "job store: %s: cannot use WAL journaling", path);
        goto fail;
    }
    /* temp_store: statement journals (an UPDATE inside BEGIN ... COMMIT that checks a
     * constraint keeps one) stay in memory; Debian's default, a temporary file, made every
     * job state change cost a 190 KB heap grow-and-trim, ten times the update itself. */
    rc = exec(s,
              "PRAGMA synchronous = NORMAL;"
              "PRAGMA foreign_keys = ON;"
              "PRAGMA temp_store = MEMORY;"
              "PRAGMA journal_size_limit = 67108864;",
              err, path);
    if (rc < 0)
        goto fail;
    rc = migrate(s, err);
    if (rc < 0)
        goto fail;

    for (int i = 0; i < N_STMT; i++) {
        int prc =
            sqlite3_prepare_v3(s->db, stmt_sql[i], -1, SQLITE_PREPARE_PERSISTENT, &s->st[i], NULL);
        if (prc != SQLITE_OK) {
            rc = db_error(s, prc, err, "preparing a statement");
            goto fail;
        }
    }
    *store_out = s;
    return 0;

fail:
    xs_store_close(s);
    return rc;
}

int xs_store_open_reader(const char *path, xs_store_t **store_out, xs_error_t *err)
{
    int rc = xs_store_open(path, store_out, err);
    if (rc == 0 && (rc = exec(*store_out, "PRAGMA query_only = ON", err, path)) < 0) {
        xs_store_close(*store_out);
        *store_out = NULL;
    }
    return rc;
}

void xs_store_close(xs_store_t *store)
{
    if (!store)
        return;
    for (int i = 0; i < N_STMT; i++)
        sqlite3_finalize(store->st[i]);
    /* Every statement is finalized, so close cannot be refused as busy. */
    sqlite3_close(store->db);
    free(store);
}

void xs_store_set_clock(xs_store_t *store, double (*now)(void *ctx), void *ctx)
{
    store->now = now ? now : real_now;
    store->now_ctx = now ? ctx : NULL;
}

sqlite3 *xs_store_sqlite(xs_store_t *store)
{
    return store->db;
}

int xs_store_schema_version(const xs_store_t *store)
{
    return store->version;
}

/* ---- jobs ---- */

void xs_store_job_clear(xs_store_job_t *job)
{
    if (!job)
        return;
    free(job->owned_);
    memset(job, 0, sizeof *job);
}

/* Copies the text columns of the current row into one allocation owned by the job. */
static int job_strings(const xs_store_t *s, sqlite3_stmt *st, xs_store_job_t *job, xs_error_t *err)
{
    static const int cols[] = {C_NAME, C_MODE, C_OP, C_JOB_JSON, C_ERROR};
    const char **dst[] = {&job->name, &job->mode, &job->op, &job->job_json, &job->error};
    enum { N = sizeof cols / sizeof cols[0] };
    const unsigned char *text[N];
    size_t len[N], total = 0;
    for (int i = 0; i < N; i++) {
        text[i] = sqlite3_column_text(st, cols[i]);
        len[i] = text[i] ? (size_t)sqlite3_column_bytes(st, cols[i]) : 0;
        if (!text[i] && sqlite3_column_type(st, cols[i]) != SQLITE_NULL)
            return db_error(s, SQLITE_NOMEM, err, "reading a job");
        total += text[i] ? len[i] + 1 : 0;
    }
    char *block = malloc(total ? total : 1);
    if (!block)
        return xs_error_set(err, XS_ENOMEM, NULL, "no memory for a job's %zu bytes", total);
    job->owned_ = block;
    for (int i = 0; i < N; i++) {
        *dst[i] = NULL;
        if (!text[i])
            continue;
        memcpy(block, text[i], len[i]);
        block[len[i]] = '\0';
        *dst[i] = block;
        block += len[i] + 1;
    }
    return 0;
}

/* Fills job from the current row of a JOB_COLS statement; now completes the current state's
 * timing. */
static int job_from_row(const xs_store_t *s, sqlite3_stmt *st, xs_store_job_t *job, double now,
                        xs_error_t *err)
{
    memset(job, 0, sizeof *job);
    int state = xs_job_state_parse((const char *)sqlite3_column_text(st, C_STATE));
    int paused_from = xs_job_state_parse((const char *)sqlite3_column_text(st, C_PAUSED_FROM));
    job->id = sqlite3_column_int64(st, C_ID);
    if (state < 0)
        return xs_error_set(err, XS_EBAD_FILE, NULL,
                            "job store: job %" PRId64 " has an unknown state", job->id);
    const unsigned char *pub = sqlite3_column_text(st, C_PUBLIC_ID);
    snprintf(job->public_id, sizeof job->public_id, "%s", pub ? (const char *)pub : "");
    job->state = xs_job_state_names[state];
    job->paused_from = paused_from >= 0 ? xs_job_state_names[paused_from] : NULL;
    job->state_id = (xs_job_state_t)state;
    job->paused_from_id = paused_from;
    job->priority = sqlite3_column_int(st, C_PRIORITY);
    job->max_spp = sqlite3_column_int(st, C_MAX_SPP);
    job->min_spp = sqlite3_column_int(st, C_MIN_SPP);
    job->wx = sqlite3_column_double(st, C_WX);
    job->ws = sqlite3_column_double(st, C_WS);
    job->width = sqlite3_column_int(st, C_WIDTH);
    job->height = sqlite3_column_int(st, C_HEIGHT);
    job->created = sqlite3_column_double(st, C_CREATED);
    job->started = sqlite3_column_double(st, C_STARTED);
    job->finished = sqlite3_column_double(st, C_FINISHED);
    job->state_since = sqlite3_column_double(st, C_STATE_SINCE);
    for (int i = 0; i < N_TIMED; i++)
        job->timings[timed_states[i]] = sqlite3_column_double(st, C_T_FIRST + i);
    if (!xs_job_state_final(state) && now > job->state_since)
        job->timings[state] += now - job->state_since;
    job->worker_restarts = sqlite3_column_int(st, C_RESTARTS);
    job->samples_total = sqlite3_column_int64(st, C_SAMPLES_TOTAL);
    job->samples_done = sqlite3_column_int64(st, C_SAMPLES_DONE);
    job->batch_id = sqlite3_column_int64(st, C_BATCH_ID);
    job->batch_index = sqlite3_column_int(st, C_BATCH_INDEX);
    int rc = job_strings(s, st, job, err);
    job->mode_id = xs_mode_parse(job->mode);
    job->op_id = xs_op_parse(job->op);
    return rc;
}

/* Fills a job's tile counts. */
static int job_tile_counts(const xs_store_t *s, xs_store_job_t *job, xs_error_t *err)
{
    sqlite3_stmt *st = stmt(s, S_TILE_COUNTS);
    sqlite3_bind_int64(st, 1, job->id);
    int rc;
    memset(job->tiles, 0, sizeof job->tiles);
    job->tiles_total = 0;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        int t = xs_tile_state_parse((const char *)sqlite3_column_text(st, 0));
        int64_t n = sqlite3_column_int64(st, 1);
        if (t >= 0)
            job->tiles[t] = n;
        job->tiles_total += n;
    }
    int ret = rc == SQLITE_DONE ? 0 : db_error(s, rc, err, "counting tiles");
    stmt_done(st);
    return ret;
}

/* Checks what an insert needs from a job. */
static int insert_check(const xs_store_job_t *in, xs_error_t *err)
{
    if (!in->mode || !in->mode[0])
        return xs_error_set(err, XS_EINVALID_FIELD, "render.mode", "is required");
    if (!in->op || !in->op[0])
        return xs_error_set(err, XS_EINVALID_FIELD, "render.op", "is required");
    if (!in->job_json)
        return xs_error_set(err, XS_EINVALID_FIELD, "job_json", "is required");
    if (in->width < 1 || in->height < 1)
        return xs_error_set(err, XS_EINVALID_FIELD, "film", "size must be positive, got %dx%d",
                            in->width, in->height);
    return 0;
}

/* Inside a write transaction: refuses with XS_EQUEUE_FULL when adding n unfinished jobs
 * would pass max_queued (> 0). */
static int queue_room(xs_store_t *store, int max_queued, int64_t n_new, xs_error_t *err)
{
    if (max_queued <= 0)
        return 0;
    sqlite3_stmt *st = stmt(store, S_COUNT_UNFINISHED);
    int src = sqlite3_step(st), rc = 0;
    int64_t n = src == SQLITE_ROW ? sqlite3_column_int64(st, 0) : 0;
    if (src != SQLITE_ROW)
        rc = db_error(store, src, err, "counting queued jobs");
    stmt_done(st);
    if (rc == 0 && n + n_new > max_queued) {
        if (n_new == 1)
            rc = xs_error_set(err, XS_EQUEUE_FULL, NULL,
                              "the queue is full: %" PRId64 " unfinished jobs (limit %d)", n,
                              max_queued);
        else
            rc = xs_error_set(err, XS_EQUEUE_FULL, NULL,
                              "the queue has room for %" PRId64 " more jobs (%" PRId64
                              " unfinished, limit %d); the batch has %" PRId64,
                              n < max_queued ? max_queued - n : 0, n, max_queued, n_new);
    }
    return rc;
}

/* Inside a write transaction: one job row (batch_id 0: in no batch). */
static int insert_row(xs_store_t *store, const xs_store_job_t *in, int64_t batch_id, int index,
                      double now, int64_t *id_out, xs_error_t *err)
{
    sqlite3_stmt *st = stmt(store, S_JOB_INSERT);
    int rc = bind_text(store, st, 1, in->name, err);
    if (rc == 0)
        rc = bind_text(store, st, 3, in->mode, err);
    if (rc == 0)
        rc = bind_text(store, st, 8, in->op, err);
    if (rc == 0)
        rc = bind_text(store, st, 11, in->job_json, err);
    sqlite3_bind_int(st, 2, in->priority);
    sqlite3_bind_int(st, 4, in->max_spp);
    sqlite3_bind_int(st, 5, in->min_spp);
    sqlite3_bind_double(st, 6, in->wx);
    sqlite3_bind_double(st, 7, in->ws);
    sqlite3_bind_int(st, 9, in->width);
    sqlite3_bind_int(st, 10, in->height);
    sqlite3_bind_double(st, 12, now);
    sqlite3_bind_int64(st, 13, in->samples_total);
    if (batch_id > 0) {
        sqlite3_bind_int64(st, 14, batch_id);
        sqlite3_bind_int(st, 15, index);
    }
    if (rc == 0)
        rc = run(store, S_JOB_INSERT, err, "inserting a job");
    else
        stmt_done(st);
    if (rc == 0)
        *id_out = sqlite3_last_insert_rowid(store->db);
    return rc;
}

int xs_store_job_insert(xs_store_t *store, const xs_store_job_t *in, int max_queued,
                        int64_t *id_out, xs_error_t *err)
{
    *id_out = 0;
    int rc = insert_check(in, err);
    if (rc)
        return rc;
    /* synchronous can only change outside a transaction; it holds for the next commit. */
    rc = run(store, S_SYNC_FULL, err, "setting synchronous");
    if (rc < 0)
        return rc;
    rc = tx_begin(store, 1, err);
    if (rc < 0)
        goto out;
    rc = queue_room(store, max_queued, 1, err);
    if (rc == 0)
        rc = insert_row(store, in, 0, 0, store_now(store), id_out, err);
    rc = tx_end(store, rc, err);
    if (rc < 0)
        *id_out = 0;

out:
    /* A failure here changes nothing stored; the next insert sets FULL again anyway. */
    run(store, S_SYNC_NORMAL, NULL, "setting synchronous");
    return rc;
}

int xs_store_job_get(xs_store_t *store, int64_t id, xs_store_job_t *out, xs_error_t *err)
{
    memset(out, 0, sizeof *out);
    int rc = tx_begin(store, 0, err);
    if (rc < 0)
        return rc;
    sqlite3_stmt *st = stmt(store, S_JOB_GET);
    sqlite3_bind_int64(st, 1, id);
    int src = sqlite3_step(st);
    if (src == SQLITE_ROW)
        rc = job_from_row(store, st, out, store_now(store), err);
    else if (src == SQLITE_DONE)
        rc = not_found(err, id);
    else
        rc = db_error(store, src, err, "reading a job");
    stmt_done(st);
    if (rc == 0)
        rc = job_tile_counts(store, out, err);
    rc = tx_end(store, rc, err);
    if (rc < 0)
        xs_store_job_clear(out);
    return rc;
}

/* A growing array of jobs copied out of a listing. */
typedef struct job_vec {
    xs_store_job_t *v;
    size_t n, cap;
} job_vec_t;

static void job_vec_free(job_vec_t *jv)
{
    for (size_t i = 0; i < jv->n; i++)
        xs_store_job_clear(&jv->v[i]);
    free(jv->v);
    memset(jv, 0, sizeof *jv);
}

/* Steps a bound JOB_COLS statement to the end inside one read transaction, copying every
 * row and its tile counts; then calls cb on each, outside the transaction. */
static int list_run(xs_store_t *s, int which, xs_store_job_cb cb, void *ctx, xs_error_t *err)
{
    job_vec_t jv = {0};
    sqlite3_stmt *st = stmt(s, which);
    int rc = tx_begin(s, 0, err);
    if (rc < 0) {
        stmt_done(st);
        return rc;
    }
    double now = store_now(s);
    int src;
    while (rc == 0 && (src = sqlite3_step(st)) == SQLITE_ROW) {
        if (jv.n == jv.cap) {
            size_t cap = jv.cap ? 2 * jv.cap : 16;
            xs_store_job_t *v = realloc(jv.v, cap * sizeof *v);
            if (!v) {
                rc = xs_error_set(err, XS_ENOMEM, NULL, "no memory to list %zu jobs", cap);
                break;
            }
            jv.v = v;
            jv.cap = cap;
        }
        rc = job_from_row(s, st, &jv.v[jv.n], now, err);
        if (rc < 0)
            xs_store_job_clear(&jv.v[jv.n]);
        else
            jv.n++;
    }
    if (rc == 0 && src != SQLITE_DONE)
        rc = db_error(s, src, err, "listing jobs");
    stmt_done(st);
    for (size_t i = 0; rc == 0 && i < jv.n; i++)
        rc = job_tile_counts(s, &jv.v[i], err);
    rc = tx_end(s, rc, err);

    for (size_t i = 0; rc == 0 && i < jv.n; i++) {
        int crc = cb(&jv.v[i], ctx);
        if (crc != 0) {
            rc = crc < 0 ? crc : 0;
            break;
        }
    }
    job_vec_free(&jv);
    return rc;
}

int xs_store_job_list(xs_store_t *store, const char *const *states, int n_states, int limit,
                      xs_store_job_cb cb, void *ctx, xs_error_t *err)
{
    int which = n_states > 0 ? S_JOB_LIST_STATES : S_JOB_LIST_ALL;
    sqlite3_stmt *st = stmt(store, which);
    /* The state filter is a fixed IN list of eight parameters (one per state there is);
     * repeated states bind the same value twice, unused slots stay NULL and match nothing. */
    for (int i = 0; i < n_states; i++) {
        int idx = xs_job_state_parse(states[i]);
        if (idx < 0) {
            stmt_done(st);
            return xs_error_set(err, XS_EINVALID_FIELD, "state", "unknown job state \"%s\"",
                                states[i] ? states[i] : "(null)");
        }
        sqlite3_bind_text(st, 2 + idx, xs_job_state_names[idx], -1, SQLITE_STATIC);
    }
    sqlite3_bind_int64(st, 1, limit > 0 ? limit : -1);
    return list_run(store, which, cb, ctx, err);
}

int xs_store_unfinished(xs_store_t *store, xs_store_job_cb cb, void *ctx, xs_error_t *err)
{
    return list_run(store, S_JOB_UNFINISHED, cb, ctx, err);
}

int xs_store_job_set_state(xs_store_t *store, int64_t id, xs_job_state_t new_state,
                           const char *error, xs_error_t *err)
{
    int to = (int)new_state;
    if (!xs_job_state_name(to))
        return xs_error_set(err, XS_EINVALID_FIELD, "state", "unknown job state %d", to);
    int rc = tx_begin(store, 1, err);
    if (rc < 0)
        return rc;

    sqlite3_stmt *st = stmt(store, S_JOB_STATE_GET);
    sqlite3_bind_int64(st, 1, id);
    int src = sqlite3_step(st);
    int from = -1, paused_from = -1;
    double since = 0.0, started = 0.0;
    if (src == SQLITE_ROW) {
        from = xs_job_state_parse((const char *)sqlite3_column_text(st, 0));
        paused_from = xs_job_state_parse((const char *)sqlite3_column_text(st, 1));
        since = sqlite3_column_double(st, 2);
        started = sqlite3_column_double(st, 3);
        if (from < 0)
            rc = xs_error_set(err, XS_EBAD_FILE, NULL,
                              "job store: job %" PRId64 " has an unknown state", id);
    } else if (src == SQLITE_DONE) {
        rc = not_found(err, id);
    } else {
        rc = db_error(store, src, err, "reading a job's state");
    }
    stmt_done(st);

    if (rc == 0) {
        int ok = (job_next[from] & (1u << to)) != 0 ||
                 (from == XS_STORE_JOB_PAUSED && to == paused_from);
        if (!ok) {
            char pub[XS_STORE_PUBLIC_ID_MAX];
            xs_store_public_id(id, pub);
            rc = xs_error_set(err, XS_ECONFLICT, NULL, "job %s is %s and cannot become %s", pub,
                              xs_job_state_names[from], xs_job_state_names[to]);
        }
    }
    if (rc == 0) {
        double now = store_now(store);
        double spent = now > since ? now - since : 0.0;
        int running = to == XS_STORE_JOB_PREPASS || to == XS_STORE_JOB_RENDERING ||
                      to == XS_STORE_JOB_STITCHING;
        st = stmt(store, S_JOB_STATE_SET);
        sqlite3_bind_int64(st, 1, id);
        sqlite3_bind_text(st, 2, xs_job_state_names[to], -1, SQLITE_STATIC);
        sqlite3_bind_double(st, 3, now);
        for (int i = 0; i < N_TIMED; i++)
            sqlite3_bind_double(st, 4 + i, timed_states[i] == from ? spent : 0.0);
        bind_time(st, 9, started > 0.0 ? started : running ? now : 0.0);
        bind_time(st, 10, xs_job_state_final(to) ? now : 0.0);
        /* ?11 chooses the error: 1 replace with ?12, 2 clear (a retry), 0 keep. */
        int error_op = error ? 1 : (from == XS_STORE_JOB_FAILED && !xs_job_state_final(to)) ? 2 : 0;
        sqlite3_bind_int(st, 11, error_op);
        rc = bind_text(store, st, 12, error, err);
        if (to == XS_STORE_JOB_PAUSED)
            sqlite3_bind_text(st, 13, xs_job_state_names[from], -1, SQLITE_STATIC);
        if (rc == 0)
            rc = run(store, S_JOB_STATE_SET, err, "changing a job's state");
        else
            stmt_done(st);
        store->state_changes++;
    }
    return tx_end(store, rc, err);
}

uint64_t xs_store_state_changes(const xs_store_t *store)
{
    return store->state_changes;
}

int xs_store_job_set_priority(xs_store_t *store, int64_t id, int priority, xs_error_t *err)
{
    sqlite3_stmt *st = stmt(store, S_JOB_SET_PRIORITY);
    sqlite3_bind_int64(st, 1, id);
    sqlite3_bind_int(st, 2, priority);
    return run_update(store, S_JOB_SET_PRIORITY, err, "changing a job's priority", id);
}

int xs_store_job_add_restart(xs_store_t *store, int64_t id, xs_error_t *err)
{
    sqlite3_bind_int64(stmt(store, S_JOB_ADD_RESTART), 1, id);
    return run_update(store, S_JOB_ADD_RESTART, err, "counting a worker restart", id);
}

int xs_store_job_set_samples_done(xs_store_t *store, int64_t id, int64_t samples_done,
                                  xs_error_t *err)
{
    sqlite3_stmt *st = stmt(store, S_JOB_SET_SAMPLES_DONE);
    sqlite3_bind_int64(st, 1, id);
    sqlite3_bind_int64(st, 2, samples_done);
    return run_update(store, S_JOB_SET_SAMPLES_DONE, err, "recording progress", id);
}

int xs_store_job_set_samples_total(xs_store_t *store, int64_t id, int64_t samples_total,
                                   xs_error_t *err)
{
    sqlite3_stmt *st = stmt(store, S_JOB_SET_SAMPLES_TOTAL);
    sqlite3_bind_int64(st, 1, id);
    sqlite3_bind_int64(st, 2, samples_total);
    return run_update(store, S_JOB_SET_SAMPLES_TOTAL, err, "recording the sample total", id);
}

int xs_store_next_runnable(xs_store_t *store, int64_t *id_out, xs_error_t *err)
{
    *id_out = 0;
    sqlite3_stmt *st = stmt(store, S_NEXT_RUNNABLE);
    int src = sqlite3_step(st);
    int rc = 0;
    if (src == SQLITE_ROW)
        *id_out = sqlite3_column_int64(st, 0);
    else if (src != SQLITE_DONE)
        rc = db_error(store, src, err, "finding the next job");
    stmt_done(st);
    return rc;
}

int xs_store_counts(xs_store_t *store, int64_t counts[XS_STORE_JOB_N_STATES], xs_error_t *err)
{
    memset(counts, 0, XS_STORE_JOB_N_STATES * sizeof counts[0]);
    sqlite3_stmt *st = stmt(store, S_JOB_COUNTS);
    int src;
    while ((src = sqlite3_step(st)) == SQLITE_ROW) {
        int i = xs_job_state_parse((const char *)sqlite3_column_text(st, 0));
        if (i >= 0)
            counts[i] = sqlite3_column_int64(st, 1);
    }
    int rc = src == SQLITE_DONE ? 0 : db_error(store, src, err, "counting jobs");
    stmt_done(st);
    return rc;
}

/* ---- tiles ---- */

void xs_store_tiles_free(xs_store_tile_t *tiles, size_t n)
{
    if (!tiles)
        return;
    for (size_t i = 0; i < n; i++)
        free((char *)tiles[i].last_error);
    free(tiles);
}

/* Does a query on one job id return a row? */
static int exists(const xs_store_t *s, int which, int64_t id, int *found, xs_error_t *err)
{
    sqlite3_stmt *st = stmt(s, which);
    sqlite3_bind_int64(st, 1, id);
    int src = sqlite3_step(st);
    int rc = 0;
    *found = src == SQLITE_ROW;
    if (src != SQLITE_ROW && src != SQLITE_DONE)
        rc = db_error(s, src, err, "looking up a job");
    stmt_done(st);
    return rc;
}

int xs_store_tiles_insert(xs_store_t *store, int64_t job_id, const xs_store_tile_t *tiles, size_t n,
                          xs_error_t *err)
{
    for (size_t i = 0; i < n; i++) {
        const xs_store_tile_t *t = &tiles[i];
        if (t->x0 < 0 || t->y0 < 0 || t->x1 <= t->x0 || t->y1 <= t->y0)
            return xs_error_set(err, XS_EINVALID_FIELD, "tiles",
                                "tile %zu: empty rectangle "
                                "[%d, %d) x [%d, %d)",
                                i, t->x0, t->x1, t->y0, t->y1);
    }
    if (n > (size_t)INT32_MAX)
        return xs_error_set(err, XS_ETOO_LARGE, "tiles", "%zu tiles", n);
    int rc = tx_begin(store, 1, err);
    if (rc < 0)
        return rc;
    int found = 0;
    rc = exists(store, S_JOB_EXISTS, job_id, &found, err);
    if (rc == 0 && !found)
        rc = not_found(err, job_id);
    if (rc == 0)
        rc = exists(store, S_TILES_ANY, job_id, &found, err);
    if (rc == 0 && found) {
        char pub[XS_STORE_PUBLIC_ID_MAX];
        xs_store_public_id(job_id, pub);
        rc = xs_error_set(err, XS_ECONFLICT, NULL, "job %s already has tiles", pub);
    }
    sqlite3_stmt *st = stmt(store, S_TILE_INSERT);
    for (size_t i = 0; rc == 0 && i < n; i++) {
        const xs_store_tile_t *t = &tiles[i];
        sqlite3_bind_int64(st, 1, job_id);
        sqlite3_bind_int(st, 2, (int)i);
        sqlite3_bind_int(st, 3, t->x0);
        sqlite3_bind_int(st, 4, t->y0);
        sqlite3_bind_int(st, 5, t->x1);
        sqlite3_bind_int(st, 6, t->y1);
        sqlite3_bind_double(st, 7, t->cost);
        sqlite3_bind_int64(st, 8, t->samples);
        rc = run(store, S_TILE_INSERT, err, "inserting a tile");
    }
    return tx_end(store, rc, err);
}

int xs_store_tiles_delete(xs_store_t *store, int64_t job_id, xs_error_t *err)
{
    sqlite3_bind_int64(stmt(store, S_TILES_DELETE), 1, job_id);
    return run(store, S_TILES_DELETE, err, "deleting tiles");
}

int xs_store_tile_set_state(xs_store_t *store, int64_t job_id, int tile, xs_tile_state_t state,
                            int attempts, const char *error, int pid, xs_error_t *err)
{
    int t = (int)state;
    if (!xs_tile_state_name(t))
        return xs_error_set(err, XS_EINVALID_FIELD, "state", "unknown tile state %d", t);
    sqlite3_stmt *st = stmt(store, S_TILE_SET_STATE);
    sqlite3_bind_int64(st, 1, job_id);
    sqlite3_bind_int(st, 2, tile);
    sqlite3_bind_text(st, 3, xs_tile_state_names[t], -1, SQLITE_STATIC);
    sqlite3_bind_int(st, 4, attempts);
    int rc = bind_text(store, st, 5, error, err);
    if (rc < 0) {
        stmt_done(st);
        return rc;
    }
    sqlite3_bind_int(st, 6, pid);
    sqlite3_bind_double(st, 7, store_now(store));
    rc = run(store, S_TILE_SET_STATE, err, "changing a tile's state");
    if (rc == 0 && sqlite3_changes(store->db) == 0) {
        char pub[XS_STORE_PUBLIC_ID_MAX];
        xs_store_public_id(job_id, pub);
        rc = xs_error_set(err, XS_ENOT_FOUND, NULL, "job %s has no tile %d", pub, tile);
    }
    return rc;
}

int xs_store_tiles_get(xs_store_t *store, int64_t job_id, xs_store_tile_t **tiles_out,
                       size_t *n_out, xs_error_t *err)
{
    *tiles_out = NULL;
    *n_out = 0;
    xs_store_tile_t *v = NULL;
    size_t n = 0, cap = 0;
    sqlite3_stmt *st = stmt(store, S_TILES_GET);
    sqlite3_bind_int64(st, 1, job_id);
    int src, rc = 0;
    while ((src = sqlite3_step(st)) == SQLITE_ROW) {
        if (n == cap) {
            size_t ncap = cap ? 2 * cap : 64;
            xs_store_tile_t *nv = realloc(v, ncap * sizeof *nv);
            if (!nv) {
                rc = xs_error_set(err, XS_ENOMEM, NULL, "no memory for %zu tiles", ncap);
                break;
            }
            v = nv;
            cap = ncap;
        }
        xs_store_tile_t *t = &v[n];
        memset(t, 0, sizeof *t);
        t->index = sqlite3_column_int(st, 0);
        t->x0 = sqlite3_column_int(st, 1);
        t->y0 = sqlite3_column_int(st, 2);
        t->x1 = sqlite3_column_int(st, 3);
        t->y1 = sqlite3_column_int(st, 4);
        t->cost = sqlite3_column_double(st, 5);
        t->samples = sqlite3_column_int64(st, 6);
        int state = xs_tile_state_parse((const char *)sqlite3_column_text(st, 7));
        t->state = state >= 0 ? xs_tile_state_names[state] : NULL;
        t->state_id = (xs_tile_state_t)state;
        t->attempts = sqlite3_column_int(st, 8);
        t->pid = sqlite3_column_int(st, 10);
        t->started = sqlite3_column_double(st, 11);
        t->finished = sqlite3_column_double(st, 12);
        n++;
        if (state < 0) {
            rc = xs_error_set(err, XS_EBAD_FILE, NULL, "job store: a tile has an unknown state");
            break;
        }
        const unsigned char *e = sqlite3_column_text(st, 9);
        if (e && !(t->last_error = strdup((const char *)e))) {
            rc = xs_error_set(err, XS_ENOMEM, NULL, "no memory for a tile's error");
            break;
        }
    }
    if (rc == 0 && src != SQLITE_DONE)
        rc = db_error(store, src, err, "reading tiles");
    stmt_done(st);
    if (rc < 0) {
        xs_store_tiles_free(v, n);
        return rc;
    }
    if (n == 0) {
        free(v);
        v = NULL;
    }
    *tiles_out = v;
    *n_out = n;
    return 0;
}

/* Runs one of the bulk tile resets and reports how many tiles it moved. */
static int tiles_reset(xs_store_t *store, int which, int64_t job_id, size_t *n_reset,
                       xs_error_t *err, const char *what)
{
    if (n_reset)
        *n_reset = 0;
    sqlite3_bind_int64(stmt(store, which), 1, job_id);
    int rc = run(store, which, err, what);
    if (rc == 0 && n_reset)
        *n_reset = (size_t)sqlite3_changes(store->db);
    return rc;
}

int xs_store_tiles_reset_rendering(xs_store_t *store, int64_t job_id, size_t *n_reset,
                                   xs_error_t *err)
{
    return tiles_reset(store, S_TILES_RESET_RENDERING, job_id, n_reset, err,
                       "re-queueing rendering tiles");
}

int xs_store_tiles_retry_failed(xs_store_t *store, int64_t job_id, size_t *n_reset, xs_error_t *err)
{
    return tiles_reset(store, S_TILES_RETRY_FAILED, job_id, n_reset, err,
                       "re-queueing failed tiles");
}

/* ---- batches ---- */

void xs_store_batch_public_id(int64_t id, char out[XS_STORE_PUBLIC_ID_MAX])
{
    snprintf(out, XS_STORE_PUBLIC_ID_MAX, "b-%06" PRId64, id);
}

int xs_store_parse_batch_id(const char *text, int64_t *id)
{
    *id = 0;
    if (!text || text[0] != 'b' || text[1] != '-')
        return XS_ENOT_FOUND;
    /* The job id parser knows the canonical digits; reuse it on a "j-" spelling. */
    char j[XS_STORE_PUBLIC_ID_MAX + 2];
    if (snprintf(j, sizeof j, "j-%s", text + 2) >= (int)sizeof j)
        return XS_ENOT_FOUND;
    return xs_store_parse_public_id(j, id);
}

int xs_store_batch_insert(xs_store_t *store, const char *name, const xs_store_job_t *jobs, size_t n,
                          int max_queued, int64_t *batch_out, int64_t *ids_out, xs_error_t *err)
{
    *batch_out = 0;
    if (n == 0 || n > INT32_MAX)
        return xs_error_set(err, XS_EINVALID_FIELD, "jobs", "a batch has 1..%d jobs", INT32_MAX);
    for (size_t i = 0; i < n; i++) {
        int rc = insert_check(&jobs[i], err);
        if (rc)
            return rc;
    }
    int rc = run(store, S_SYNC_FULL, err, "setting synchronous");
    if (rc < 0)
        return rc;
    rc = tx_begin(store, 1, err);
    if (rc < 0)
        goto out;
    rc = queue_room(store, max_queued, (int64_t)n, err);
    double now = store_now(store);
    int64_t batch = 0;
    if (rc == 0) {
        sqlite3_stmt *st = stmt(store, S_BATCH_INSERT);
        rc = bind_text(store, st, 1, name ? name : "batch", err);
        sqlite3_bind_int64(st, 2, (int64_t)n);
        sqlite3_bind_double(st, 3, now);
        if (rc == 0)
            rc = run(store, S_BATCH_INSERT, err, "inserting a batch");
        else
            stmt_done(st);
        batch = sqlite3_last_insert_rowid(store->db);
    }
    for (size_t i = 0; rc == 0 && i < n; i++)
        rc = insert_row(store, &jobs[i], batch, (int)i, now, &ids_out[i], err);
    rc = tx_end(store, rc, err);
    if (rc == 0)
        *batch_out = batch;
out:
    run(store, S_SYNC_NORMAL, NULL, "setting synchronous");
    return rc;
}

/* Fills a batch from the current row of BATCH_GET or BATCH_LIST. */
static int batch_from_row(sqlite3_stmt *st, xs_store_batch_t *b, xs_error_t *err)
{
    memset(b, 0, sizeof *b);
    b->id = sqlite3_column_int64(st, 0);
    xs_store_batch_public_id(b->id, b->public_id);
    const unsigned char *name = sqlite3_column_text(st, 1);
    b->name = strdup(name ? (const char *)name : "");
    b->n_jobs = sqlite3_column_int64(st, 2);
    b->created = sqlite3_column_double(st, 3);
    return b->name ? 0 : xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
}

void xs_store_batch_clear(xs_store_batch_t *b)
{
    if (!b)
        return;
    free(b->name);
    memset(b, 0, sizeof *b);
}

int xs_store_batch_get(xs_store_t *store, int64_t id, xs_store_batch_t *out, xs_error_t *err)
{
    memset(out, 0, sizeof *out);
    sqlite3_stmt *st = stmt(store, S_BATCH_GET);
    sqlite3_bind_int64(st, 1, id);
    int src = sqlite3_step(st), rc;
    if (src == SQLITE_ROW) {
        rc = batch_from_row(st, out, err);
    } else if (src == SQLITE_DONE) {
        char pub[XS_STORE_PUBLIC_ID_MAX];
        xs_store_batch_public_id(id, pub);
        rc = xs_error_set(err, XS_ENOT_FOUND, NULL, "no batch %s", pub);
    } else {
        rc = db_error(store, src, err, "reading a batch");
    }
    stmt_done(st);
    return rc;
}

int xs_store_batch_list(xs_store_t *store, int limit, xs_store_batch_t **out, size_t *n_out,
                        xs_error_t *err)
{
    *out = NULL;
    *n_out = 0;
    sqlite3_stmt *st = stmt(store, S_BATCH_LIST);
    sqlite3_bind_int64(st, 1, limit > 0 ? limit : -1);
    xs_store_batch_t *v = NULL;
    size_t n = 0, cap = 0;
    int src, rc = 0;
    while (rc == 0 && (src = sqlite3_step(st)) == SQLITE_ROW) {
        if (n == cap) {
            size_t ncap = cap ? cap * 2 : 16;
            xs_store_batch_t *nv = realloc(v, ncap * sizeof *nv);
            if (!nv) {
                rc = xs_error_set(err, XS_ENOMEM, NULL, "no memory to list batches");
                break;
            }
            v = nv;
            cap = ncap;
        }
        rc = batch_from_row(st, &v[n], err);
        n++;
    }
    if (rc == 0 && src != SQLITE_DONE)
        rc = db_error(store, src, err, "listing batches");
    stmt_done(st);
    if (rc) {
        xs_store_batches_free(v, n);
        return rc;
    }
    *out = v;
    *n_out = n;
    return 0;
}

void xs_store_batches_free(xs_store_batch_t *v, size_t n)
{
    for (size_t i = 0; v && i < n; i++)
        xs_store_batch_clear(&v[i]);
    free(v);
}

int xs_store_batch_jobs(xs_store_t *store, int64_t batch_id, xs_store_job_cb cb, void *ctx,
                        xs_error_t *err)
{
    sqlite3_bind_int64(stmt(store, S_BATCH_JOBS), 1, batch_id);
    return list_run(store, S_BATCH_JOBS, cb, ctx, err);
}

int xs_store_batch_summary(xs_store_t *store, int64_t batch_id, xs_store_batch_summary_t *out,
                           xs_error_t *err)
{
    memset(out, 0, sizeof *out);
    int rc = tx_begin(store, 0, err);
    if (rc < 0)
        return rc;
    sqlite3_stmt *st = stmt(store, S_BATCH_SUMMARY);
    sqlite3_bind_int64(st, 1, batch_id);
    int src;
    while ((src = sqlite3_step(st)) == SQLITE_ROW) {
        int state = xs_job_state_parse((const char *)sqlite3_column_text(st, 0));
        int64_t n = sqlite3_column_int64(st, 1);
        out->n += n;
        if (state >= 0)
            out->counts[state] += n;
        out->samples_total += sqlite3_column_int64(st, 2);
        out->samples_done += sqlite3_column_int64(st, 3);
        double started = sqlite3_column_double(st, 4), finished = sqlite3_column_double(st, 5);
        if (started > 0 && (out->started == 0 || started < out->started))
            out->started = started;
        if (finished > out->finished)
            out->finished = finished;
        out->progress_sum += sqlite3_column_double(st, 6);
    }
    if (src != SQLITE_DONE)
        rc = db_error(store, src, err, "summing a batch");
    stmt_done(st);
    if (rc == 0) {
        st = stmt(store, S_BATCH_TILES);
        sqlite3_bind_int64(st, 1, batch_id);
        src = sqlite3_step(st);
        if (src == SQLITE_ROW) {
            out->tiles_total = sqlite3_column_int64(st, 0);
            out->tiles_done = sqlite3_column_int64(st, 1);
        } else {
            rc = db_error(store, src, err, "counting a batch's tiles");
        }
        stmt_done(st);
    }
    return tx_end(store, rc, err);
}
