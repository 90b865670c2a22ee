/*
 * Unit tests for daemon/store.c, each on a fresh database in a temporary folder: schema and
 * reopening, job round trip, scheduling order, the state machine and its timings (on a fake
 * clock), listing, tiles, the queue limit, counts, and crash safety: a forked child inserting
 * jobs is killed with SIGKILL mid-stream, and the reopened database must hold every job the
 * child saw committed, each whole, and no partial one.
 */
#include <errno.h>
#include <inttypes.h>
#include <signal.h>
#include <sqlite3.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "daemon/store.h"
#include "tests/unit/xs_test.h"

/* The schema version this xsd writes (store.c's migrations). */
#define SCHEMA_NOW 4
#define SCHEMA_NOW_TEXT "4"

static char tmp_dir[256];
static char db_path[300];

/* A fresh, empty folder and the database path inside it. */
static void fresh_db(void)
{
    const char *base = getenv("TMPDIR");
    snprintf(tmp_dir, sizeof tmp_dir, "%s/xs-store-XXXXXX", base && base[0] ? base : "/tmp");
    if (!mkdtemp(tmp_dir)) {
        perror("mkdtemp");
        exit(1);
    }
    snprintf(db_path, sizeof db_path, "%s/jobs.db", tmp_dir);
}

static void remove_db(void)
{
    static const char *const suffix[] = {"", "-wal", "-shm", "-journal"};
    char p[340];
    for (size_t i = 0; i < sizeof suffix / sizeof suffix[0]; i++) {
        snprintf(p, sizeof p, "%s%s", db_path, suffix[i]);
        unlink(p);
    }
    rmdir(tmp_dir);
}

static double fake_clock(void *ctx)
{
    return *(const double *)ctx;
}

static xs_store_t *open_store(double *clock)
{
    xs_store_t *s = NULL;
    xs_error_t err = {0};
    int rc = xs_store_open(db_path, &s, &err);
    if (rc != 0) {
        fprintf(stderr, "xs_store_open: %s\n", err.message);
        exit(1);
    }
    if (clock)
        xs_store_set_clock(s, fake_clock, clock);
    return s;
}

static xs_store_job_t job_in(const char *name, int priority, const char *json)
{
    xs_store_job_t in = {0};
    in.name = name;
    in.priority = priority;
    in.mode = "xs";
    in.max_spp = 16;
    in.min_spp = 1;
    in.wx = 0.5;
    in.ws = 0.5;
    in.op = "add";
    in.width = 64;
    in.height = 48;
    in.job_json = json ? json : "{\"name\":\"x\"}";
    in.samples_total = 64 * 48 * 16;
    return in;
}

static int64_t insert(xs_store_t *s, const char *name, int priority)
{
    xs_store_job_t in = job_in(name, priority, NULL);
    int64_t id = 0;
    xs_error_t err = {0};
    int rc = xs_store_job_insert(s, &in, 0, &id, &err);
    XS_CHECK_INT(rc, 0);
    if (rc)
        fprintf(stderr, "  insert: %s\n", err.message);
    return id;
}

static int set_state(xs_store_t *s, int64_t id, xs_job_state_t state)
{
    return xs_store_job_set_state(s, id, state, NULL, NULL);
}

/* A raw connection, to look behind the store's back. */
static sqlite3 *raw_open(void)
{
    sqlite3 *db = NULL;
    if (sqlite3_open(db_path, &db) != SQLITE_OK) {
        fprintf(stderr, "sqlite3_open failed\n");
        exit(1);
    }
    return db;
}

static void raw_text(sqlite3 *db, const char *sql, char *out, size_t size)
{
    sqlite3_stmt *st = NULL;
    out[0] = '\0';
    if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW)
        snprintf(out, size, "%s", (const char *)sqlite3_column_text(st, 0));
    sqlite3_finalize(st);
}

static void test_public_id(void)
{
    char buf[XS_STORE_PUBLIC_ID_MAX];
    xs_store_public_id(17, buf);
    XS_CHECK_STR(buf, "j-000017");
    xs_store_public_id(12345678, buf);
    XS_CHECK_STR(buf, "j-12345678");
    int64_t id = -1;
    XS_CHECK_INT(xs_store_parse_public_id("j-000017", &id), 0);
    XS_CHECK_INT(id, 17);
    XS_CHECK_INT(xs_store_parse_public_id("j-12345678", &id), 0);
    XS_CHECK_INT(id, 12345678);
    static const char *const bad[] = {
        "j-17", "j-0000017", "j-000000", "k-000017",  "j-00001x",
        "j-",   "",          "j--00017", "j-000017 ", "j-99999999999999999999"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        XS_CHECK_INT(xs_store_parse_public_id(bad[i], &id), XS_ENOT_FOUND);
        XS_CHECK_INT(id, 0);
    }
    XS_CHECK_INT(xs_store_parse_public_id(NULL, &id), XS_ENOT_FOUND);

    /* The store's state names are proto/vocab.h's. */
    XS_CHECK_STR(xs_job_state_name(XS_STORE_JOB_STITCHING), "stitching");
    XS_CHECK(xs_job_state_name(XS_STORE_JOB_N_STATES) == NULL);
    XS_CHECK_INT(xs_job_state_parse("cancelled"), XS_STORE_JOB_CANCELLED);
    XS_CHECK_INT(xs_tile_state_parse("failed"), XS_STORE_TILE_FAILED);
}

static void test_open_schema(void)
{
    fresh_db();
    xs_store_t *s = open_store(NULL);
    XS_CHECK_INT(xs_store_schema_version(s), SCHEMA_NOW);
    xs_store_close(s);

    sqlite3 *db = raw_open();
    char text[64];
    raw_text(db, "PRAGMA journal_mode", text, sizeof text);
    XS_CHECK_STR(text, "wal");
    raw_text(db, "SELECT version FROM schema_version", text, sizeof text);
    XS_CHECK_STR(text, SCHEMA_NOW_TEXT);

    /* Reopening an up-to-date database changes nothing. */
    s = open_store(NULL);
    XS_CHECK_INT(xs_store_schema_version(s), SCHEMA_NOW);
    xs_store_close(s);

    /* A database from a newer xsd is refused, not touched. */
    XS_CHECK_INT(sqlite3_exec(db, "UPDATE schema_version SET version = 99", 0, 0, 0), SQLITE_OK);
    xs_error_t err = {0};
    s = (xs_store_t *)1;
    XS_CHECK_INT(xs_store_open(db_path, &s, &err), XS_EUNSUPPORTED);
    XS_CHECK(s == NULL);
    XS_CHECK_CONTAINS(err.message, "99");
    raw_text(db, "SELECT version FROM schema_version", text, sizeof text);
    XS_CHECK_STR(text, "99");
    sqlite3_close(db);
    remove_db();

    /* Not a database at all. */
    fresh_db();
    FILE *f = fopen(db_path, "w");
    for (int i = 0; i < 200; i++)
        fputs("this is not an SQLite database, just text. ", f);
    fclose(f);
    xs_error_clear(&err);
    XS_CHECK_INT(xs_store_open(db_path, &s, &err), XS_EBAD_FILE);
    XS_CHECK(s == NULL);
    remove_db();

    /* A folder that does not exist: the store creates no folders. */
    xs_error_clear(&err);
    XS_CHECK(xs_store_open("/nonexistent-xs-dir/jobs.db", &s, &err) < 0);
    XS_CHECK(s == NULL);
    XS_CHECK(err.message[0] != '\0');
    xs_store_close(NULL);
}

/* A version-2 database (jobs, tiles and batches, before the user study) is migrated to the
 * current version: its jobs are kept and the study tables appear. */
static void test_migrate_v2(void)
{
    fresh_db();
    xs_store_t *s = open_store(NULL);
    int64_t id = insert(s, "old", 3);
    xs_store_close(s);
    sqlite3 *db = raw_open();
    XS_CHECK_INT(sqlite3_exec(db,
                              "DROP TABLE study_trials; DROP TABLE study_sessions;"
                              "UPDATE schema_version SET version = 2",
                              0, 0, 0),
                 SQLITE_OK);
    s = open_store(NULL);
    XS_CHECK_INT(xs_store_schema_version(s), SCHEMA_NOW);
    xs_store_job_t j = {0};
    xs_error_t err = {0};
    XS_CHECK_INT(xs_store_job_get(s, id, &j, &err), 0);
    XS_CHECK_STR(j.name, "old");
    XS_CHECK_INT(j.priority, 3);
    xs_store_job_clear(&j);
    xs_store_close(s);
    char text[64];
    raw_text(db, "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name LIKE 'study_%'",
             text, sizeof text);
    XS_CHECK_STR(text, "2");
    raw_text(db, "SELECT count(*) FROM sqlite_master WHERE name = 'study_sessions_by_participant'",
             text, sizeof text);
    XS_CHECK_STR(text, "1");
    raw_text(db, "SELECT version FROM schema_version", text, sizeof text);
    XS_CHECK_STR(text, SCHEMA_NOW_TEXT);
    sqlite3_close(db);
    remove_db();
}

/* The study's lookup of a participant's answered trials (study.c, first_trials). */
static const char participant_lookup[] =
    "SELECT s.id FROM study_trials t JOIN study_sessions s ON s.id = t.session_id "
    "WHERE s.participant = 'p7' AND t.scene = 'fog' AND t.choice IS NOT NULL LIMIT 1";

/* Whether SQLite's plan for sql names the index. */
static int plan_uses(sqlite3 *db, const char *sql, const char *index)
{
    char q[600];
    snprintf(q, sizeof q, "EXPLAIN QUERY PLAN %s", sql);
    sqlite3_stmt *st = NULL;
    int found = 0;
    if (sqlite3_prepare_v2(db, q, -1, &st, NULL) != SQLITE_OK)
        return -1;
    while (sqlite3_step(st) == SQLITE_ROW) {
        const char *detail = (const char *)sqlite3_column_text(st, 3);
        if (detail && strstr(detail, index))
            found = 1;
    }
    sqlite3_finalize(st);
    return found;
}

/* A version-3 database (the study tables, no index on participant) is migrated to 4: its
 * jobs and study sessions stay, the index appears, and the participant lookup reads it. */
static void test_migrate_v3(void)
{
    fresh_db();
    xs_store_t *s = open_store(NULL);
    int64_t id = insert(s, "v3job", 1);
    xs_store_close(s);
    sqlite3 *db = raw_open();
    XS_CHECK_INT(plan_uses(db, participant_lookup, "study_sessions_by_participant"), 1);
    XS_CHECK_INT(sqlite3_exec(db,
                              "DROP INDEX study_sessions_by_participant;"
                              "INSERT INTO study_sessions (participant, condition, created) "
                              "VALUES ('p7', 'reference', 1), ('p8', 'no_reference', 2);"
                              "INSERT INTO study_trials (session_id, seq, scene, gold_job, "
                              "test_job, gold_slot, choice, correct) VALUES (1, 0, 'fog', 1, 2, "
                              "0, 1, 0);"
                              "UPDATE schema_version SET version = 3",
                              0, 0, 0),
                 SQLITE_OK);
    /* Without the index the lookup scans the sessions. */
    XS_CHECK_INT(plan_uses(db, participant_lookup, "study_sessions_by_participant"), 0);
    s = open_store(NULL);
    XS_CHECK_INT(xs_store_schema_version(s), 4);
    xs_store_job_t j = {0};
    XS_CHECK_INT(xs_store_job_get(s, id, &j, NULL), 0);
    XS_CHECK_STR(j.name, "v3job");
    xs_store_job_clear(&j);
    xs_store_close(s);
    char text[64];
    raw_text(db, "SELECT version FROM schema_version", text, sizeof text);
    XS_CHECK_STR(text, "4");
    raw_text(db,
             "SELECT count(*) FROM sqlite_master WHERE type = 'index' AND "
             "name = 'study_sessions_by_participant'",
             text, sizeof text);
    XS_CHECK_STR(text, "1");
    raw_text(db, "SELECT group_concat(participant) FROM study_sessions", text, sizeof text);
    XS_CHECK_STR(text, "p7,p8");
    raw_text(db, participant_lookup, text, sizeof text);
    XS_CHECK_STR(text, "1");
    XS_CHECK_INT(plan_uses(db, participant_lookup, "study_sessions_by_participant"), 1);
    sqlite3_close(db);
    remove_db();
}

/* The read connection (xs_store_open_reader) sees what the writer commits and refuses to
 * write itself. */
static void test_reader(void)
{
    fresh_db();
    xs_store_t *w = open_store(NULL), *r = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_store_open_reader(db_path, &r, &err), 0);
    if (!r) {
        xs_store_close(w);
        remove_db();
        return;
    }
    int64_t id = insert(w, "seen", 2);
    xs_store_job_t j = {0};
    XS_CHECK_INT(xs_store_job_get(r, id, &j, NULL), 0);
    XS_CHECK_STR(j.name, "seen");
    XS_CHECK_STR(j.state, "queued");
    xs_store_job_clear(&j);
    XS_CHECK_INT(set_state(w, id, XS_JOB_PAUSED), 0);
    XS_CHECK_INT(xs_store_job_get(r, id, &j, NULL), 0);
    XS_CHECK_STR(j.state, "paused");
    xs_store_job_clear(&j);
    xs_error_clear(&err);
    XS_CHECK(xs_store_job_set_priority(r, id, 9, &err) != 0);
    XS_CHECK(err.message[0] != '\0');
    xs_store_job_t in = job_in("nope", 0, NULL);
    int64_t id2 = 0;
    XS_CHECK(xs_store_job_insert(r, &in, 0, &id2, NULL) != 0);
    XS_CHECK_INT(xs_store_job_get(w, id, &j, NULL), 0);
    XS_CHECK_INT(j.priority, 2);
    xs_store_job_clear(&j);
    int64_t counts[XS_STORE_JOB_N_STATES];
    XS_CHECK_INT(xs_store_counts(w, counts, NULL), 0);
    XS_CHECK_INT(counts[XS_STORE_JOB_PAUSED], 1);
    XS_CHECK_INT(counts[XS_STORE_JOB_QUEUED], 0);
    xs_store_close(r);
    xs_store_close(w);
    remove_db();
}

static void test_insert_get(void)
{
    fresh_db();
    double now = 1000.25;
    xs_store_t *s = open_store(&now);
    xs_store_job_t in = job_in("balls-a", 3, "{\"scene_path\":\"balls_a.json\"}");
    int64_t id = 0;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_store_job_insert(s, &in, 0, &id, &err), 0);
    XS_CHECK_INT(id, 1);

    xs_store_job_t j;
    XS_CHECK_INT(xs_store_job_get(s, id, &j, &err), 0);
    XS_CHECK_INT(j.id, 1);
    XS_CHECK_STR(j.public_id, "j-000001");
    XS_CHECK_STR(j.name, "balls-a");
    XS_CHECK_STR(j.state, "queued");
    XS_CHECK_INT(j.state_id, XS_JOB_QUEUED);
    XS_CHECK(j.paused_from == NULL);
    XS_CHECK_INT(j.paused_from_id, -1);
    XS_CHECK_INT(j.priority, 3);
    XS_CHECK_STR(j.mode, "xs");
    XS_CHECK_INT(j.mode_id, XS_MODE_XS);
    XS_CHECK_INT(j.op_id, XS_OP_ADD);
    XS_CHECK_INT(j.max_spp, 16);
    XS_CHECK_INT(j.min_spp, 1);
    XS_CHECK_NEAR(j.wx, 0.5, 0.0);
    XS_CHECK_NEAR(j.ws, 0.5, 0.0);
    XS_CHECK_STR(j.op, "add");
    XS_CHECK_INT(j.width, 64);
    XS_CHECK_INT(j.height, 48);
    XS_CHECK_STR(j.job_json, "{\"scene_path\":\"balls_a.json\"}");
    XS_CHECK_NEAR(j.created, 1000.25, 0.0);
    XS_CHECK_NEAR(j.started, 0.0, 0.0);
    XS_CHECK_NEAR(j.finished, 0.0, 0.0);
    XS_CHECK(j.error == NULL);
    XS_CHECK_INT(j.worker_restarts, 0);
    XS_CHECK_INT(j.samples_total, 64 * 48 * 16);
    XS_CHECK_INT(j.samples_done, 0);
    XS_CHECK_INT(j.tiles_total, 0);
    xs_store_job_clear(&j);
    xs_store_job_clear(&j); /* clearing twice is fine */

    /* A job without a name, and the single-field updates. */
    in = job_in(NULL, 0, NULL);
    XS_CHECK_INT(xs_store_job_insert(s, &in, 0, &id, &err), 0);
    XS_CHECK_INT(id, 2);
    XS_CHECK_INT(xs_store_job_add_restart(s, id, &err), 0);
    XS_CHECK_INT(xs_store_job_add_restart(s, id, &err), 0);
    XS_CHECK_INT(xs_store_job_set_samples_done(s, id, 12345, &err), 0);
    XS_CHECK_INT(xs_store_job_set_samples_total(s, id, 99999, &err), 0);
    XS_CHECK_INT(xs_store_job_set_priority(s, id, -4, &err), 0);
    XS_CHECK_INT(xs_store_job_get(s, id, &j, &err), 0);
    XS_CHECK(j.name == NULL);
    XS_CHECK_STR(j.public_id, "j-000002");
    XS_CHECK_INT(j.worker_restarts, 2);
    XS_CHECK_INT(j.samples_done, 12345);
    XS_CHECK_INT(j.samples_total, 99999);
    XS_CHECK_INT(j.priority, -4);
    xs_store_job_clear(&j);

    /* Unknown jobs. */
    XS_CHECK_INT(xs_store_job_get(s, 77, &j, &err), XS_ENOT_FOUND);
    XS_CHECK_CONTAINS(err.message, "j-000077");
    XS_CHECK(j.state == NULL && j.owned_ == NULL);
    XS_CHECK_INT(xs_store_job_set_priority(s, 77, 1, NULL), XS_ENOT_FOUND);
    XS_CHECK_INT(xs_store_job_add_restart(s, 77, NULL), XS_ENOT_FOUND);
    XS_CHECK_INT(xs_store_job_set_samples_done(s, 77, 1, NULL), XS_ENOT_FOUND);

    /* Bad input is refused before anything is stored. */
    xs_store_job_t bad = job_in("bad", 0, NULL);
    bad.mode = NULL;
    xs_error_clear(&err);
    XS_CHECK_INT(xs_store_job_insert(s, &bad, 0, &id, &err), XS_EINVALID_FIELD);
    XS_CHECK_STR(err.field, "render.mode");
    XS_CHECK_INT(id, 0);
    bad = job_in("bad", 0, NULL);
    bad.width = 0;
    XS_CHECK_INT(xs_store_job_insert(s, &bad, 0, &id, NULL), XS_EINVALID_FIELD);
    bad = job_in("bad", 0, NULL);
    bad.job_json = NULL;
    XS_CHECK_INT(xs_store_job_insert(s, &bad, 0, &id, NULL), XS_EINVALID_FIELD);

    /* Ids are never reused: the next job is 3 even after refused inserts. */
    XS_CHECK_INT(insert(s, "third", 0), 3);
    xs_store_close(s);
    remove_db();
}

static void test_next_runnable(void)
{
    fresh_db();
    xs_store_t *s = open_store(NULL);
    int64_t next = -1;
    XS_CHECK_INT(xs_store_next_runnable(s, &next, NULL), 0);
    XS_CHECK_INT(next, 0);

    int64_t a = insert(s, "a", 0), b = insert(s, "b", 5), c = insert(s, "c", 0),
            d = insert(s, "d", 5), e = insert(s, "e", -1);
    /* Highest priority first, submission order within a priority. */
    int64_t order[] = {b, d, a, c, e};
    for (size_t i = 0; i < 5; i++) {
        XS_CHECK_INT(xs_store_next_runnable(s, &next, NULL), 0);
        XS_CHECK_INT(next, order[i]);
        XS_CHECK_INT(set_state(s, next, XS_JOB_PREPASS), 0);
    }
    XS_CHECK_INT(xs_store_next_runnable(s, &next, NULL), 0);
    XS_CHECK_INT(next, 0);

    /* Back in the queue, a raised priority jumps ahead; paused jobs are not runnable. */
    XS_CHECK_INT(set_state(s, a, XS_JOB_QUEUED), 0);
    XS_CHECK_INT(set_state(s, c, XS_JOB_QUEUED), 0);
    XS_CHECK_INT(set_state(s, e, XS_JOB_QUEUED), 0);
    XS_CHECK_INT(xs_store_next_runnable(s, &next, NULL), 0);
    XS_CHECK_INT(next, a);
    XS_CHECK_INT(xs_store_job_set_priority(s, e, 10, NULL), 0);
    XS_CHECK_INT(xs_store_next_runnable(s, &next, NULL), 0);
    XS_CHECK_INT(next, e);
    XS_CHECK_INT(set_state(s, e, XS_JOB_PAUSED), 0);
    XS_CHECK_INT(xs_store_next_runnable(s, &next, NULL), 0);
    XS_CHECK_INT(next, a);
    xs_store_close(s);
    remove_db();
}

static void test_states_timings(void)
{
    fresh_db();
    double now = 100.0;
    xs_store_t *s = open_store(&now);
    int64_t id = insert(s, "t", 0);
    xs_store_job_t j;

    now = 103.0;
    XS_CHECK_INT(set_state(s, id, XS_JOB_PREPASS), 0);
    now = 110.0;
    XS_CHECK_INT(set_state(s, id, XS_JOB_RENDERING), 0);
    now = 111.0;
    XS_CHECK_INT(set_state(s, id, XS_JOB_PAUSED), 0);
    XS_CHECK_INT(xs_store_job_get(s, id, &j, NULL), 0);
    XS_CHECK_STR(j.state, "paused");
    XS_CHECK_STR(j.paused_from, "rendering");
    XS_CHECK_NEAR(j.started, 103.0, 0.0);
    xs_store_job_clear(&j);

    /* A paused job resumes to where it was (or is re-queued), nowhere else. */
    now = 115.0;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_store_job_set_state(s, id, XS_JOB_PREPASS, NULL, &err), XS_ECONFLICT);
    XS_CHECK_CONTAINS(err.message, "paused");
    XS_CHECK_INT(xs_store_job_set_state(s, id, XS_JOB_STITCHING, NULL, NULL), XS_ECONFLICT);
    XS_CHECK_INT(set_state(s, id, XS_JOB_PAUSED), XS_ECONFLICT);
    XS_CHECK_INT(set_state(s, id, XS_JOB_RENDERING), 0);
    now = 120.0;
    XS_CHECK_INT(set_state(s, id, XS_JOB_STITCHING), 0);

    /* The current state's timing runs up to the read. */
    now = 120.5;
    XS_CHECK_INT(xs_store_job_get(s, id, &j, NULL), 0);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_STITCHING], 0.5, 1e-9);
    XS_CHECK(j.paused_from == NULL);
    xs_store_job_clear(&j);

    now = 121.0;
    XS_CHECK_INT(set_state(s, id, XS_JOB_DONE), 0);
    now = 500.0;
    XS_CHECK_INT(xs_store_job_get(s, id, &j, NULL), 0);
    XS_CHECK_STR(j.state, "done");
    XS_CHECK_NEAR(j.created, 100.0, 0.0);
    XS_CHECK_NEAR(j.started, 103.0, 0.0);
    XS_CHECK_NEAR(j.finished, 121.0, 0.0);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_QUEUED], 3.0, 1e-9);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_PREPASS], 7.0, 1e-9);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_RENDERING], 1.0 + 5.0, 1e-9);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_PAUSED], 4.0, 1e-9);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_STITCHING], 1.0, 1e-9);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_DONE], 0.0, 0.0);
    XS_CHECK(j.error == NULL);
    xs_store_job_clear(&j);

    /* Final is final. */
    XS_CHECK_INT(set_state(s, id, XS_JOB_RENDERING), XS_ECONFLICT);
    XS_CHECK_INT(set_state(s, id, XS_JOB_CANCELLED), XS_ECONFLICT);
    XS_CHECK_INT(set_state(s, id, XS_JOB_DONE), XS_ECONFLICT);

    /* Failure records the error; a retry goes back to rendering and clears it. */
    now = 600.0;
    int64_t f = insert(s, "f", 0);
    now = 601.0;
    XS_CHECK_INT(set_state(s, f, XS_JOB_RENDERING), 0); /* gold: no prepass */
    now = 602.0;
    XS_CHECK_INT(
        xs_store_job_set_state(s, f, XS_JOB_FAILED, "tile 3: worker crashed 3 times", NULL), 0);
    XS_CHECK_INT(xs_store_job_get(s, f, &j, NULL), 0);
    XS_CHECK_STR(j.error, "tile 3: worker crashed 3 times");
    XS_CHECK_NEAR(j.finished, 602.0, 0.0);
    xs_store_job_clear(&j);
    XS_CHECK_INT(set_state(s, f, XS_JOB_STITCHING), XS_ECONFLICT);
    now = 610.0;
    XS_CHECK_INT(set_state(s, f, XS_JOB_RENDERING), 0);
    XS_CHECK_INT(xs_store_job_get(s, f, &j, NULL), 0);
    XS_CHECK_STR(j.state, "rendering");
    XS_CHECK(j.error == NULL);
    XS_CHECK_NEAR(j.finished, 0.0, 0.0);
    XS_CHECK_NEAR(j.started, 601.0, 0.0);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_RENDERING], 1.0, 1e-9);
    xs_store_job_clear(&j);

    /* Cancel straight from the queue; a clock stepping backwards never gives negative time. */
    int64_t c = insert(s, "c", 0);
    now = 605.0;
    XS_CHECK_INT(set_state(s, c, XS_JOB_CANCELLED), 0);
    XS_CHECK_INT(xs_store_job_get(s, c, &j, NULL), 0);
    XS_CHECK_STR(j.state, "cancelled");
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_QUEUED], 0.0, 0.0);
    XS_CHECK_NEAR(j.started, 0.0, 0.0);
    xs_store_job_clear(&j);

    /* Errors: unknown state, unknown job. */
    xs_error_clear(&err);
    XS_CHECK_INT(xs_store_job_set_state(s, f, (xs_job_state_t)-1, NULL, &err), XS_EINVALID_FIELD);
    XS_CHECK_STR(err.field, "state");
    XS_CHECK_INT(xs_store_job_set_state(s, f, (xs_job_state_t)XS_JOB_N_STATES, NULL, NULL),
                 XS_EINVALID_FIELD);
    XS_CHECK_INT(set_state(s, 999, XS_JOB_RENDERING), XS_ENOT_FOUND);
    xs_store_close(s);
    remove_db();
}

/* Collects the ids a listing hands out. */
typedef struct collect {
    int64_t ids[32];
    int n;
    int stop_after; /* 0: never */
    int fail_after; /* 0: never */
    xs_store_t *store;
    int nested_ok;
} collect_t;

static int collect_cb(const xs_store_job_t *job, void *ctx)
{
    collect_t *c = ctx;
    if (c->n < 32)
        c->ids[c->n] = job->id;
    c->n++;
    XS_CHECK(job->job_json == NULL);
    XS_CHECK(job->state != NULL && job->mode != NULL);
    if (c->store) {
        /* The callback may use the store: it runs outside the listing. */
        xs_store_job_t j;
        if (xs_store_job_get(c->store, job->id, &j, NULL) == 0 && j.job_json)
            c->nested_ok++;
        xs_store_job_clear(&j);
        xs_store_job_set_samples_done(c->store, job->id, 7, NULL);
    }
    if (c->fail_after && c->n == c->fail_after)
        return -EIO;
    if (c->stop_after && c->n == c->stop_after)
        return 1;
    return 0;
}

static void test_list(void)
{
    fresh_db();
    xs_store_t *s = open_store(NULL);
    int64_t id[6];
    for (int i = 0; i < 6; i++)
        id[i] = insert(s, "l", 0);
    XS_CHECK_INT(set_state(s, id[1], XS_JOB_RENDERING), 0);
    XS_CHECK_INT(set_state(s, id[2], XS_JOB_CANCELLED), 0);
    XS_CHECK_INT(set_state(s, id[3], XS_JOB_PREPASS), 0);
    XS_CHECK_INT(set_state(s, id[3], XS_JOB_PAUSED), 0);
    XS_CHECK_INT(set_state(s, id[4], XS_JOB_FAILED), 0);

    collect_t c = {0};
    XS_CHECK_INT(xs_store_job_list(s, NULL, 0, 0, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 6);
    for (int i = 0; i < 6 && i < c.n; i++)
        XS_CHECK_INT(c.ids[i], id[5 - i]); /* newest first */

    memset(&c, 0, sizeof c);
    XS_CHECK_INT(xs_store_job_list(s, NULL, 0, 2, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 2);
    XS_CHECK_INT(c.ids[0], id[5]);
    XS_CHECK_INT(c.ids[1], id[4]);

    const char *const queued[] = {"queued"};
    memset(&c, 0, sizeof c);
    XS_CHECK_INT(xs_store_job_list(s, queued, 1, 0, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 2);
    XS_CHECK_INT(c.ids[0], id[5]);
    XS_CHECK_INT(c.ids[1], id[0]);

    /* Several states, a repeated one, and a limit. */
    const char *const some[] = {"paused", "failed", "rendering", "paused"};
    memset(&c, 0, sizeof c);
    XS_CHECK_INT(xs_store_job_list(s, some, 4, 0, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 3);
    XS_CHECK_INT(c.ids[0], id[4]);
    XS_CHECK_INT(c.ids[1], id[3]);
    XS_CHECK_INT(c.ids[2], id[1]);
    memset(&c, 0, sizeof c);
    XS_CHECK_INT(xs_store_job_list(s, some, 4, 1, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 1);

    const char *const done[] = {"done"};
    memset(&c, 0, sizeof c);
    XS_CHECK_INT(xs_store_job_list(s, done, 1, 0, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 0);

    /* The statement is reset after an error: the next listing works. */
    const char *const bogus[] = {"queued", "frozen"};
    xs_error_t err = {0};
    XS_CHECK_INT(xs_store_job_list(s, bogus, 2, 0, collect_cb, &c, &err), XS_EINVALID_FIELD);
    XS_CHECK_STR(err.field, "state");
    XS_CHECK_CONTAINS(err.message, "frozen");
    memset(&c, 0, sizeof c);
    XS_CHECK_INT(xs_store_job_list(s, NULL, 0, 0, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 6);

    /* Stopping early, failing, and calling the store from the callback. */
    memset(&c, 0, sizeof c);
    c.stop_after = 2;
    XS_CHECK_INT(xs_store_job_list(s, NULL, 0, 0, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 2);
    memset(&c, 0, sizeof c);
    c.fail_after = 3;
    XS_CHECK_INT(xs_store_job_list(s, NULL, 0, 0, collect_cb, &c, NULL), -EIO);
    XS_CHECK_INT(c.n, 3);
    memset(&c, 0, sizeof c);
    c.store = s;
    XS_CHECK_INT(xs_store_job_list(s, NULL, 0, 0, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.nested_ok, 6);

    /* Recovery sees the unfinished jobs, oldest first. */
    memset(&c, 0, sizeof c);
    XS_CHECK_INT(xs_store_unfinished(s, collect_cb, &c, NULL), 0);
    XS_CHECK_INT(c.n, 4);
    XS_CHECK_INT(c.ids[0], id[0]);
    XS_CHECK_INT(c.ids[1], id[1]);
    XS_CHECK_INT(c.ids[2], id[3]);
    XS_CHECK_INT(c.ids[3], id[5]);

    int64_t counts[XS_STORE_JOB_N_STATES];
    XS_CHECK_INT(xs_store_counts(s, counts, NULL), 0);
    XS_CHECK_INT(counts[XS_STORE_JOB_QUEUED], 2);
    XS_CHECK_INT(counts[XS_STORE_JOB_RENDERING], 1);
    XS_CHECK_INT(counts[XS_STORE_JOB_PAUSED], 1);
    XS_CHECK_INT(counts[XS_STORE_JOB_FAILED], 1);
    XS_CHECK_INT(counts[XS_STORE_JOB_CANCELLED], 1);
    XS_CHECK_INT(counts[XS_STORE_JOB_DONE], 0);
    XS_CHECK_INT(counts[XS_STORE_JOB_PREPASS], 0);
    xs_store_close(s);
    remove_db();
}

static void make_tiles(xs_store_tile_t *t, int n)
{
    for (int i = 0; i < n; i++) {
        memset(&t[i], 0, sizeof t[i]);
        t[i].x0 = (i % 4) * 16;
        t[i].y0 = (i / 4) * 16;
        t[i].x1 = t[i].x0 + 16;
        t[i].y1 = t[i].y0 + 16;
        t[i].cost = 1000.5 - i;
        t[i].samples = 256 * (i + 1);
    }
}

static void test_tiles(void)
{
    fresh_db();
    double now = 50.0;
    xs_store_t *s = open_store(&now);
    int64_t id = insert(s, "tiles", 0), other = insert(s, "other", 0);
    xs_store_tile_t in[12];
    make_tiles(in, 12);
    xs_error_t err = {0};
    XS_CHECK_INT(xs_store_tiles_insert(s, id, in, 12, &err), 0);

    xs_store_tile_t *t = NULL;
    size_t n = 0;
    XS_CHECK_INT(xs_store_tiles_get(s, id, &t, &n, &err), 0);
    XS_CHECK_INT(n, 12);
    for (size_t i = 0; i < n; i++) {
        XS_CHECK_INT(t[i].index, i);
        XS_CHECK_INT(t[i].x0, in[i].x0);
        XS_CHECK_INT(t[i].y0, in[i].y0);
        XS_CHECK_INT(t[i].x1, in[i].x1);
        XS_CHECK_INT(t[i].y1, in[i].y1);
        XS_CHECK_NEAR(t[i].cost, in[i].cost, 0.0);
        XS_CHECK_INT(t[i].samples, in[i].samples);
        XS_CHECK_STR(t[i].state, "queued");
        XS_CHECK_INT(t[i].attempts, 0);
        XS_CHECK(t[i].last_error == NULL);
        XS_CHECK_INT(t[i].pid, 0);
        XS_CHECK_NEAR(t[i].started, 0.0, 0.0);
    }
    xs_store_tiles_free(t, n);

    /* Tiles go in once, for a job that exists, with real rectangles. */
    XS_CHECK_INT(xs_store_tiles_insert(s, id, in, 12, NULL), XS_ECONFLICT);
    XS_CHECK_INT(xs_store_tiles_insert(s, 999, in, 12, NULL), XS_ENOT_FOUND);
    xs_store_tile_t empty = in[0];
    empty.x1 = empty.x0;
    XS_CHECK_INT(xs_store_tiles_insert(s, other, &empty, 1, NULL), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_store_tiles_get(s, other, &t, &n, NULL), 0);
    XS_CHECK(t == NULL && n == 0);

    /* A tile's life: rendering, failing, rendering again, done. */
    now = 60.0;
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 0, XS_TILE_RENDERING, 1, NULL, 4242, NULL), 0);
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 1, XS_TILE_RENDERING, 1, NULL, 4243, NULL), 0);
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 2, XS_TILE_RENDERING, 1, NULL, 4244, NULL), 0);
    now = 61.0;
    XS_CHECK_INT(
        xs_store_tile_set_state(s, id, 1, XS_TILE_FAILED, 1, "worker exited with 139", 0, NULL), 0);
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 2, XS_TILE_DONE, 1, NULL, 0, NULL), 0);
    now = 62.0;
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 3, XS_TILE_RENDERING, 1, NULL, 4245, NULL), 0);
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 3, XS_TILE_FAILED, 1, "first", 0, NULL), 0);
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 3, XS_TILE_RENDERING, 2, NULL, 4246, NULL), 0);
    now = 63.0;
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 3, XS_TILE_DONE, 2, NULL, 0, NULL), 0);

    XS_CHECK_INT(xs_store_tiles_get(s, id, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 12);
    if (n == 12) {
        XS_CHECK_STR(t[0].state, "rendering");
        XS_CHECK_INT(t[0].pid, 4242);
        XS_CHECK_INT(t[0].attempts, 1);
        XS_CHECK_NEAR(t[0].started, 60.0, 0.0);
        XS_CHECK_NEAR(t[0].finished, 0.0, 0.0);
        XS_CHECK_STR(t[1].state, "failed");
        XS_CHECK_STR(t[1].last_error, "worker exited with 139");
        XS_CHECK_NEAR(t[1].finished, 61.0, 0.0);
        XS_CHECK_STR(t[2].state, "done");
        XS_CHECK_NEAR(t[2].started, 60.0, 0.0);
        XS_CHECK_NEAR(t[2].finished, 61.0, 0.0);
        XS_CHECK_STR(t[3].state, "done");
        XS_CHECK_INT(t[3].attempts, 2);
        XS_CHECK_STR(t[3].last_error, "first"); /* kept for the log */
        XS_CHECK_NEAR(t[3].started, 62.0, 0.0);
        XS_CHECK_NEAR(t[3].finished, 63.0, 0.0);
    }
    xs_store_tiles_free(t, n);

    xs_store_job_t j;
    XS_CHECK_INT(xs_store_job_get(s, id, &j, NULL), 0);
    XS_CHECK_INT(j.tiles_total, 12);
    XS_CHECK_INT(j.tiles[XS_STORE_TILE_QUEUED], 8);
    XS_CHECK_INT(j.tiles[XS_STORE_TILE_RENDERING], 1);
    XS_CHECK_INT(j.tiles[XS_STORE_TILE_DONE], 2);
    XS_CHECK_INT(j.tiles[XS_STORE_TILE_FAILED], 1);
    xs_store_job_clear(&j);

    /* Recovery re-queues the rendering tile; retry re-queues the failed one afresh. */
    size_t moved = 99;
    XS_CHECK_INT(xs_store_tiles_reset_rendering(s, id, &moved, NULL), 0);
    XS_CHECK_INT(moved, 1);
    XS_CHECK_INT(xs_store_tiles_retry_failed(s, id, &moved, NULL), 0);
    XS_CHECK_INT(moved, 1);
    XS_CHECK_INT(xs_store_tiles_retry_failed(s, id, NULL, NULL), 0);
    XS_CHECK_INT(xs_store_tiles_get(s, id, &t, &n, NULL), 0);
    if (n == 12) {
        XS_CHECK_STR(t[0].state, "queued");
        XS_CHECK_INT(t[0].pid, 0);
        XS_CHECK_INT(t[0].attempts, 1);
        XS_CHECK_NEAR(t[0].started, 0.0, 0.0);
        XS_CHECK_STR(t[1].state, "queued");
        XS_CHECK_INT(t[1].attempts, 0);
        XS_CHECK_NEAR(t[1].finished, 0.0, 0.0);
        XS_CHECK_STR(t[1].last_error, "worker exited with 139");
        XS_CHECK_STR(t[2].state, "done");
        XS_CHECK_STR(t[3].state, "done");
    }
    xs_store_tiles_free(t, n);
    XS_CHECK_INT(xs_store_tiles_reset_rendering(s, other, &moved, NULL), 0);
    XS_CHECK_INT(moved, 0);

    /* Errors. */
    xs_error_clear(&err);
    XS_CHECK_INT(xs_store_tile_set_state(s, id, 12, XS_TILE_DONE, 1, NULL, 0, &err), XS_ENOT_FOUND);
    XS_CHECK_CONTAINS(err.message, "tile 12");
    XS_CHECK_INT(
        xs_store_tile_set_state(s, id, 0, (xs_tile_state_t)XS_TILE_N_STATES, 1, NULL, 0, NULL),
        XS_EINVALID_FIELD);

    /* Deleting tiles makes room for a new tiling. */
    XS_CHECK_INT(xs_store_tiles_delete(s, id, NULL), 0);
    XS_CHECK_INT(xs_store_tiles_get(s, id, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 0);
    XS_CHECK_INT(xs_store_tiles_insert(s, id, in, 4, NULL), 0);
    XS_CHECK_INT(xs_store_tiles_get(s, id, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 4);
    xs_store_tiles_free(t, n);
    xs_store_tiles_free(NULL, 0);
    xs_store_close(s);
    remove_db();
}

static void test_queue_full(void)
{
    fresh_db();
    xs_store_t *s = open_store(NULL);
    xs_store_job_t in = job_in("q", 0, NULL);
    int64_t id[3], extra = -1;
    for (int i = 0; i < 3; i++)
        XS_CHECK_INT(xs_store_job_insert(s, &in, 3, &id[i], NULL), 0);
    xs_error_t err = {0};
    XS_CHECK_INT(xs_store_job_insert(s, &in, 3, &extra, &err), XS_EQUEUE_FULL);
    XS_CHECK_INT(extra, 0);
    XS_CHECK_INT(xs_err_http_status(err.code), 429);
    XS_CHECK_CONTAINS(err.message, "3");

    /* Running and paused jobs still count; finished ones free their place. */
    XS_CHECK_INT(set_state(s, id[0], XS_JOB_RENDERING), 0);
    XS_CHECK_INT(set_state(s, id[1], XS_JOB_PAUSED), 0);
    XS_CHECK_INT(xs_store_job_insert(s, &in, 3, &extra, NULL), XS_EQUEUE_FULL);
    XS_CHECK_INT(set_state(s, id[2], XS_JOB_CANCELLED), 0);
    XS_CHECK_INT(xs_store_job_insert(s, &in, 3, &extra, NULL), 0);
    XS_CHECK_INT(extra, 4);
    XS_CHECK_INT(xs_store_job_insert(s, &in, 3, &extra, NULL), XS_EQUEUE_FULL);
    /* 0 means no limit. */
    XS_CHECK_INT(xs_store_job_insert(s, &in, 0, &extra, NULL), 0);
    XS_CHECK_INT(extra, 5);
    xs_store_close(s);
    remove_db();
}

/* Everything survives close and reopen, and ids continue where they left off. */
static void test_reopen(void)
{
    fresh_db();
    double now = 10.0;
    xs_store_t *s = open_store(&now);
    int64_t a = insert(s, "keep-a", 2), b = insert(s, "keep-b", 1);
    xs_store_tile_t in[6];
    make_tiles(in, 6);
    XS_CHECK_INT(xs_store_tiles_insert(s, a, in, 6, NULL), 0);
    now = 12.0;
    XS_CHECK_INT(set_state(s, a, XS_JOB_PREPASS), 0);
    now = 15.0;
    XS_CHECK_INT(set_state(s, a, XS_JOB_RENDERING), 0);
    XS_CHECK_INT(xs_store_tile_set_state(s, a, 0, XS_TILE_DONE, 1, NULL, 0, NULL), 0);
    XS_CHECK_INT(xs_store_tile_set_state(s, a, 1, XS_TILE_RENDERING, 1, NULL, 777, NULL), 0);
    XS_CHECK_INT(xs_store_job_set_samples_done(s, a, 4096, NULL), 0);
    XS_CHECK_INT(xs_store_job_add_restart(s, a, NULL), 0);
    xs_store_close(s);

    now = 20.0;
    s = open_store(&now);
    xs_store_job_t j;
    XS_CHECK_INT(xs_store_job_get(s, a, &j, NULL), 0);
    XS_CHECK_STR(j.name, "keep-a");
    XS_CHECK_STR(j.state, "rendering");
    XS_CHECK_INT(j.priority, 2);
    XS_CHECK_NEAR(j.started, 12.0, 0.0);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_QUEUED], 2.0, 1e-9);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_PREPASS], 3.0, 1e-9);
    XS_CHECK_NEAR(j.timings[XS_STORE_JOB_RENDERING], 5.0, 1e-9);
    XS_CHECK_INT(j.samples_done, 4096);
    XS_CHECK_INT(j.worker_restarts, 1);
    XS_CHECK_INT(j.tiles_total, 6);
    XS_CHECK_INT(j.tiles[XS_STORE_TILE_DONE], 1);
    XS_CHECK_INT(j.tiles[XS_STORE_TILE_RENDERING], 1);
    xs_store_job_clear(&j);
    XS_CHECK_INT(xs_store_job_get(s, b, &j, NULL), 0);
    XS_CHECK_STR(j.state, "queued");
    xs_store_job_clear(&j);

    /* What a restarted daemon does: re-queue the tiles of dead workers. */
    size_t moved = 0;
    XS_CHECK_INT(xs_store_tiles_reset_rendering(s, a, &moved, NULL), 0);
    XS_CHECK_INT(moved, 1);
    XS_CHECK_INT(insert(s, "after", 0), 3);
    xs_store_close(s);
    remove_db();
}

/* ---- crash safety ---- */

#define KILL_TILES 256
#define KILL_JSON 40000

/* The job_json of crash job i: its number, then a long filler that depends on it. */
static char *kill_json(int i)
{
    char *j = malloc(KILL_JSON + 1);
    int n = snprintf(j, KILL_JSON + 1, "{\"job\":%d,\"pad\":\"", i);
    for (int k = n; k < KILL_JSON - 2; k++)
        j[k] = (char)('a' + (k * 7 + i) % 26);
    memcpy(j + KILL_JSON - 2, "\"}", 3);
    return j;
}

/* The child: inserts job after job, each followed by its tiles, and tells the parent each
 * index whose insert has returned (is committed). It never stops by itself in time. */
static void kill_child(int fd)
{
    xs_store_t *s = NULL;
    if (xs_store_open(db_path, &s, NULL) != 0)
        _exit(2);
    static xs_store_tile_t tiles[KILL_TILES];
    make_tiles(tiles, KILL_TILES);
    for (int i = 0; i < 100000; i++) {
        char name[32];
        snprintf(name, sizeof name, "kill-%d", i);
        char *json = kill_json(i);
        xs_store_job_t in = job_in(name, i % 3, json);
        int64_t id = 0;
        if (xs_store_job_insert(s, &in, 0, &id, NULL) != 0)
            _exit(3);
        free(json);
        if (write(fd, &i, sizeof i) != (ssize_t)sizeof i)
            _exit(4);
        if (xs_store_tiles_insert(s, id, tiles, KILL_TILES, NULL) != 0)
            _exit(5);
        if (xs_store_job_set_state(s, id, XS_JOB_RENDERING, NULL, NULL) != 0)
            _exit(6);
    }
    _exit(0);
}

/* One crash: the child is killed delay_us after it confirmed its 41st job. */
static void kill_round(unsigned delay_us)
{
    fresh_db();
    /* Create the schema first so the child starts inserting at once. */
    xs_store_close(open_store(NULL));

    int fds[2];
    if (pipe(fds) != 0) {
        perror("pipe");
        exit(1);
    }
    fflush(NULL);
    pid_t pid = fork();
    if (pid < 0) {
        perror("fork");
        exit(1);
    }
    if (pid == 0) {
        close(fds[0]);
        kill_child(fds[1]);
    }
    close(fds[1]);
    int last = -1, got;
    while (last < 40 && read(fds[0], &got, sizeof got) == (ssize_t)sizeof got)
        last = got;
    /* Strike at some point inside the child's next few transactions. */
    if (delay_us)
        usleep(delay_us);
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    close(fds[0]);
    XS_CHECK(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
    XS_CHECK(last >= 40);

    xs_store_t *s = open_store(NULL);
    int64_t counts[XS_STORE_JOB_N_STATES];
    XS_CHECK_INT(xs_store_counts(s, counts, NULL), 0);
    int64_t total = 0;
    for (int i = 0; i < XS_STORE_JOB_N_STATES; i++)
        total += counts[i];
    XS_CHECK(total >= last + 1);
    fprintf(stderr, "  killed after %u us: child confirmed %d jobs, %" PRId64 " committed\n",
            delay_us, last + 1, total);

    /* Ids 1..total, each a whole job: its json intact, and no tiles or all of them. Only
     * the newest job may lack tiles (the child died between the two transactions). */
    int broken = 0, without_tiles = 0;
    for (int64_t id = 1; id <= total; id++) {
        xs_store_job_t j;
        if (xs_store_job_get(s, id, &j, NULL) != 0) {
            broken++;
            continue;
        }
        int i = (int)id - 1;
        char name[32];
        snprintf(name, sizeof name, "kill-%d", i);
        char *want = kill_json(i);
        if (!j.name || strcmp(j.name, name) != 0 || !j.job_json || strcmp(j.job_json, want) != 0)
            broken++;
        free(want);
        if (j.tiles_total == 0) {
            without_tiles++;
            if (id != total)
                broken++;
        } else if (j.tiles_total != KILL_TILES) {
            broken++;
        }
        xs_store_job_clear(&j);
    }
    XS_CHECK_INT(broken, 0);
    XS_CHECK(without_tiles <= 1);
    xs_store_job_t none;
    XS_CHECK_INT(xs_store_job_get(s, total + 1, &none, NULL), XS_ENOT_FOUND);

    /* The database is sound and takes new work. */
    XS_CHECK_INT(insert(s, "after-crash", 0), total + 1);
    xs_store_close(s);
    sqlite3 *db = raw_open();
    char text[64];
    raw_text(db, "PRAGMA integrity_check", text, sizeof text);
    XS_CHECK_STR(text, "ok");
    sqlite3_close(db);
    remove_db();
}

static void test_kill9(void)
{
    static const unsigned delays[] = {0, 300, 1100, 2900, 7000};
    for (size_t i = 0; i < sizeof delays / sizeof delays[0]; i++)
        kill_round(delays[i]);
}

/* Batches: stored whole in one transaction, the queue bound counting the whole batch, jobs
 * listed in batch order and carrying their batch. */
static void test_batches(void)
{
    fresh_db();
    xs_store_t *s = open_store(NULL);
    xs_store_job_t in[4];
    for (int i = 0; i < 4; i++)
        in[i] = job_in("frame", 0, NULL);
    int64_t lone = insert(s, "lone", 0), batch = 0, ids[4] = {0};
    xs_error_t err = {0};
    /* 1 unfinished + 4 > 4: refused, nothing stored. */
    XS_CHECK_INT(xs_store_batch_insert(s, "sweep", in, 4, 4, &batch, ids, &err), XS_EQUEUE_FULL);
    XS_CHECK_CONTAINS(err.message, "room for 3 more jobs");
    XS_CHECK_INT(batch, 0);
    int64_t counts[XS_STORE_JOB_N_STATES];
    XS_CHECK_INT(xs_store_counts(s, counts, NULL), 0);
    XS_CHECK_INT(counts[XS_STORE_JOB_QUEUED], 1);
    xs_store_batch_t *v = NULL;
    size_t n = 9;
    XS_CHECK_INT(xs_store_batch_list(s, 0, &v, &n, NULL), 0);
    XS_CHECK_INT(n, 0);
    xs_store_batches_free(v, n);

    XS_CHECK_INT(xs_store_batch_insert(s, "sweep", in, 4, 5, &batch, ids, NULL), 0);
    XS_CHECK_INT(batch, 1);
    for (int i = 0; i < 4; i++)
        XS_CHECK_INT(ids[i], lone + 1 + i);
    xs_store_job_t j = {0};
    XS_CHECK_INT(xs_store_job_get(s, ids[2], &j, NULL), 0);
    XS_CHECK_INT(j.batch_id, batch);
    XS_CHECK_INT(j.batch_index, 2);
    xs_store_job_clear(&j);
    XS_CHECK_INT(xs_store_job_get(s, lone, &j, NULL), 0);
    XS_CHECK_INT(j.batch_id, 0);
    xs_store_job_clear(&j);

    xs_store_batch_t b = {0};
    XS_CHECK_INT(xs_store_batch_get(s, batch, &b, NULL), 0);
    XS_CHECK_STR(b.name, "sweep");
    XS_CHECK_STR(b.public_id, "b-000001");
    XS_CHECK_INT(b.n_jobs, 4);
    xs_store_batch_clear(&b);
    XS_CHECK_INT(xs_store_batch_get(s, 7, &b, NULL), XS_ENOT_FOUND);
    int64_t bid;
    XS_CHECK_INT(xs_store_parse_batch_id("b-000001", &bid), 0);
    XS_CHECK_INT(bid, 1);
    XS_CHECK_INT(xs_store_parse_batch_id("j-000001", &bid), XS_ENOT_FOUND);
    XS_CHECK_INT(xs_store_parse_batch_id("b-1", &bid), XS_ENOT_FOUND);

    /* The summary: states counted, progress 1 per final job plus samples done / total. */
    XS_CHECK_INT(set_state(s, lone + 1, XS_JOB_RENDERING), 0);
    XS_CHECK_INT(xs_store_job_set_samples_total(s, lone + 1, 400, NULL), 0);
    XS_CHECK_INT(xs_store_job_set_samples_done(s, lone + 1, 100, NULL), 0);
    XS_CHECK_INT(set_state(s, lone + 2, XS_JOB_CANCELLED), 0);
    xs_store_tile_t tl[3] = {{.x0 = 0, .y0 = 0, .x1 = 4, .y1 = 4},
                             {.x0 = 4, .y0 = 0, .x1 = 8, .y1 = 4},
                             {.x0 = 0, .y0 = 4, .x1 = 8, .y1 = 8}};
    XS_CHECK_INT(xs_store_tiles_insert(s, lone + 1, tl, 3, NULL), 0);
    XS_CHECK_INT(xs_store_tile_set_state(s, lone + 1, 1, XS_TILE_DONE, 1, NULL, 0, NULL), 0);
    xs_store_batch_summary_t sum;
    XS_CHECK_INT(xs_store_batch_summary(s, batch, &sum, NULL), 0);
    XS_CHECK_INT(sum.n, 4);
    XS_CHECK_INT(sum.counts[XS_STORE_JOB_QUEUED], 2);
    XS_CHECK_INT(sum.counts[XS_STORE_JOB_RENDERING], 1);
    XS_CHECK_INT(sum.counts[XS_STORE_JOB_CANCELLED], 1);
    XS_CHECK_INT(sum.samples_total, 400 + 3 * in[0].samples_total);
    XS_CHECK_INT(sum.samples_done, 100);
    XS_CHECK_NEAR(sum.progress_sum, 1.25, 1e-12);
    XS_CHECK_INT(sum.tiles_total, 3);
    XS_CHECK_INT(sum.tiles_done, 1);
    XS_CHECK(sum.started > 0 && sum.finished > 0);
    XS_CHECK_INT(xs_store_batch_summary(s, 99, &sum, NULL), 0);
    XS_CHECK_INT(sum.n, 0);

    XS_CHECK_INT(xs_store_batch_insert(s, "two", in, 2, 0, &batch, ids, NULL), 0);
    XS_CHECK_INT(xs_store_batch_list(s, 0, &v, &n, NULL), 0);
    XS_CHECK_INT(n, 2);
    if (n == 2) {
        XS_CHECK_STR(v[0].name, "two");
        XS_CHECK_STR(v[1].name, "sweep");
    }
    xs_store_batches_free(v, n);
    xs_store_close(s);
    remove_db();
}

/* The released version-1 schema (migration 0 of store.c): a database made by the xsd
 * before batches. */
static const char v1_schema[] =
    "CREATE TABLE schema_version (one INTEGER PRIMARY KEY CHECK (one = 1),"
    "  version INTEGER NOT NULL);"
    "INSERT INTO schema_version VALUES (1, 1);"
    "CREATE TABLE jobs (id INTEGER PRIMARY KEY AUTOINCREMENT,"
    "  public_id TEXT GENERATED ALWAYS AS (printf('j-%06d', id)) VIRTUAL, name TEXT,"
    "  state TEXT NOT NULL CHECK (state IN ('queued', 'prepass', 'rendering', 'stitching',"
    "    'paused', 'done', 'failed', 'cancelled')),"
    "  paused_from TEXT CHECK (paused_from IN ('queued', 'prepass', 'rendering')),"
    "  priority INTEGER NOT NULL DEFAULT 0, mode TEXT NOT NULL, max_spp INTEGER NOT NULL,"
    "  min_spp INTEGER NOT NULL, wx REAL NOT NULL, ws REAL NOT NULL, op TEXT NOT NULL,"
    "  width INTEGER NOT NULL CHECK (width > 0), height INTEGER NOT NULL CHECK (height > 0),"
    "  job_json TEXT NOT NULL, created REAL NOT NULL, started REAL, finished REAL,"
    "  state_since REAL NOT NULL, t_queued REAL NOT NULL DEFAULT 0,"
    "  t_prepass REAL NOT NULL DEFAULT 0, t_rendering REAL NOT NULL DEFAULT 0,"
    "  t_stitching REAL NOT NULL DEFAULT 0, t_paused REAL NOT NULL DEFAULT 0, error TEXT,"
    "  worker_restarts INTEGER NOT NULL DEFAULT 0, samples_total INTEGER NOT NULL DEFAULT 0,"
    "  samples_done INTEGER NOT NULL DEFAULT 0);"
    "CREATE INDEX jobs_by_state ON jobs (state, priority DESC, id);"
    "CREATE TABLE tiles (job_id INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,"
    "  idx INTEGER NOT NULL CHECK (idx >= 0), x0 INTEGER NOT NULL, y0 INTEGER NOT NULL,"
    "  x1 INTEGER NOT NULL, y1 INTEGER NOT NULL, cost REAL NOT NULL DEFAULT 0,"
    "  samples INTEGER NOT NULL DEFAULT 0, state TEXT NOT NULL DEFAULT 'queued'"
    "  CHECK (state IN ('queued', 'rendering', 'done', 'failed')),"
    "  attempts INTEGER NOT NULL DEFAULT 0, last_error TEXT, pid INTEGER NOT NULL DEFAULT 0,"
    "  started REAL, finished REAL, PRIMARY KEY (job_id, idx),"
    "  CHECK (x0 >= 0 AND y0 >= 0 AND x1 > x0 AND y1 > y0));"
    "CREATE INDEX tiles_by_state ON tiles (job_id, state);"
    "INSERT INTO jobs (name, state, mode, max_spp, min_spp, wx, ws, op, width, height,"
    "  job_json, created, state_since) VALUES ('old', 'rendering', 'xs', 16, 1, 0.5, 0.5,"
    "  'add', 8, 6, '{}', 1, 1);"
    "INSERT INTO tiles (job_id, idx, x0, y0, x1, y1, state) VALUES (1, 0, 0, 0, 8, 6, 'done');";

/* A version-1 database is migrated in place: its jobs and tiles stay, in no batch. */
static void test_migrate_v1(void)
{
    fresh_db();
    sqlite3 *db = raw_open();
    XS_CHECK_INT(sqlite3_exec(db, v1_schema, 0, 0, 0), SQLITE_OK);
    sqlite3_close(db);
    xs_store_t *s = open_store(NULL);
    XS_CHECK(s != NULL);
    if (!s)
        return;
    XS_CHECK_INT(xs_store_schema_version(s), SCHEMA_NOW);
    xs_store_job_t j = {0};
    XS_CHECK_INT(xs_store_job_get(s, 1, &j, NULL), 0);
    XS_CHECK_STR(j.name, "old");
    XS_CHECK_STR(j.state, "rendering");
    XS_CHECK_INT(j.tiles[XS_STORE_TILE_DONE], 1);
    XS_CHECK_INT(j.batch_id, 0);
    xs_store_job_clear(&j);
    xs_store_job_t in[2] = {job_in("a", 0, NULL), job_in("b", 0, NULL)};
    int64_t batch = 0, ids[2];
    XS_CHECK_INT(xs_store_batch_insert(s, "after", in, 2, 0, &batch, ids, NULL), 0);
    XS_CHECK_INT(ids[0], 2);
    xs_store_close(s);
    remove_db();
}

int main(void)
{
    XS_RUN(test_public_id);
    XS_RUN(test_open_schema);
    XS_RUN(test_migrate_v2);
    XS_RUN(test_migrate_v3);
    XS_RUN(test_reader);
    XS_RUN(test_insert_get);
    XS_RUN(test_next_runnable);
    XS_RUN(test_states_timings);
    XS_RUN(test_list);
    XS_RUN(test_tiles);
    XS_RUN(test_queue_full);
    XS_RUN(test_reopen);
    XS_RUN(test_kill9);
    XS_RUN(test_batches);
    XS_RUN(test_migrate_v1);
    return xs_test_finish();
}
