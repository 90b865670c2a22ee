/* The user study's sessions, answers and results (see study.h). */
#include "daemon/study.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <sqlite3.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>

#include "daemon/daemon.h"
#include "daemon/reply.h"
#include "daemon/stats.h"
#include "proto/buf.h"
#include "proto/fields.h"
#include "proto/scene.h"

#define STUDY_MAX_PAIRS 64
#define STUDY_NAME_MAX 64
#define STUDY_MAX_JSON_DEPTH 64

static const char *const conditions[] = {"no_reference", "reference"};

static int db_fail(xs_conn_t *c, sqlite3 *db, const char *what)
{
    return xs_conn_fail(c, XS_EIO, NULL, "study store: %s: %s", what, sqlite3_errmsg(db));
}

/* A uniformly random integer in [0, n). */
static unsigned rand_below(unsigned n)
{
    unsigned limit = UINT32_MAX - UINT32_MAX % n, v;
    do {
        if (getrandom(&v, sizeof v, 0) != (ssize_t)sizeof v)
            v = (unsigned)rand();
    } while (v >= limit);
    return v % n;
}

static bool valid_name(const char *s)
{
    size_t n = s ? strlen(s) : 0;
    if (!n || n > STUDY_NAME_MAX)
        return false;
    for (size_t i = 0; i < n; i++)
        if ((unsigned char)s[i] < 0x20 || s[i] == ',' || s[i] == '"')
            return false;
    return true;
}

typedef struct pair {
    char scene[STUDY_NAME_MAX + 1];
    int64_t gold, test;
    int gold_slot;
} pair_t;

/* Parses and checks the pairs; answers errors itself. */
static bool parse_pairs(xs_daemon_t *d, xs_conn_t *c, const cJSON *arr, pair_t *p, int *n_out)
{
    int n = cJSON_GetArraySize(arr);
    if (!cJSON_IsArray(arr) || n < 1 || n > STUDY_MAX_PAIRS) {
        xs_conn_fail(c, XS_EINVALID_FIELD, "pairs", "must be an array of 1..%d pairs",
                     STUDY_MAX_PAIRS);
        return false;
    }
    static const xs_field_t pair_rows[] = {
        XS_F_CUSTOM("scene", 0, NULL), XS_F_CUSTOM("gold", 0, NULL), XS_F_CUSTOM("test", 0, NULL)};
    static const xs_field_table_t pair_table = XS_FIELD_TABLE(pair_rows, NULL);
    int i = 0;
    for (const cJSON *it = arr->child; it; it = it->next, i++) {
        char field[64];
        snprintf(field, sizeof field, "pairs[%d]", i);
        xs_error_t err = {0};
        xs_fields_t f;
        xs_fields_init(&f, &err, field, NULL);
        if (cJSON_IsObject(it) && xs_fields_check_keys(&f, it, &pair_table)) {
            xs_conn_respond_error(c, &err);
            return false;
        }
        const cJSON *scene = cJSON_GetObjectItemCaseSensitive(it, "scene");
        snprintf(field, sizeof field, "pairs[%d].scene", i);
        if (!cJSON_IsObject(it) || !cJSON_IsString(scene) || !valid_name(scene->valuestring)) {
            xs_conn_fail(c, XS_EINVALID_FIELD, field,
                         "must be a name of 1..%d characters without commas or quotes",
                         STUDY_NAME_MAX);
            return false;
        }
        snprintf(p[i].scene, sizeof p[i].scene, "%s", scene->valuestring);
        for (int k = 0; k < i; k++)
            if (!strcmp(p[k].scene, p[i].scene)) {
                xs_conn_fail(c, XS_EINVALID_FIELD, field,
                             "scene '%s' is named twice (one trial per scene per participant)",
                             p[i].scene);
                return false;
            }
        xs_store_job_t jobs[2];
        const char *keys[2] = {"gold", "test"};
        for (int k = 0; k < 2; k++) {
            const cJSON *v = cJSON_GetObjectItemCaseSensitive(it, keys[k]);
            snprintf(field, sizeof field, "pairs[%d].%s", i, keys[k]);
            int64_t id;
            if (!xs_reply_get_job(d, c, cJSON_IsString(v) ? v->valuestring : NULL, field, &id,
                                  &jobs[k])) {
                if (k)
                    xs_store_job_clear(&jobs[0]);
                return false;
            }
            *(k ? &p[i].test : &p[i].gold) = id;
        }
        bool ok = false;
        if (p[i].gold == p[i].test)
            xs_conn_fail(c, XS_EINVALID_FIELD, field, "gold and test are the same job");
        else if (jobs[0].state_id != XS_JOB_DONE || jobs[1].state_id != XS_JOB_DONE)
            xs_conn_fail(c, XS_ECONFLICT, field, "both jobs of a pair must be done");
        else if (jobs[0].width != jobs[1].width || jobs[0].height != jobs[1].height)
            xs_conn_fail(c, XS_EINVALID_FIELD, field, "the films differ (%dx%d and %dx%d)",
                         jobs[0].width, jobs[0].height, jobs[1].width, jobs[1].height);
        else
            ok = true;
        xs_store_job_clear(&jobs[0]);
        xs_store_job_clear(&jobs[1]);
        if (!ok)
            return false;
    }
    *n_out = n;
    return true;
}

/* One trial per scene per participant, across sessions: refuses a scene the participant has
 * already answered (an unanswered trial of an abandoned session does not count). The
 * sessions are found through study_sessions_by_participant (schema 4), not a scan. */
static bool first_trials(xs_daemon_t *d, xs_conn_t *c, const char *who, const pair_t *p, int n)
{
    sqlite3 *db = xs_store_sqlite(d->store);
    sqlite3_stmt *st = NULL;
    if (sqlite3_prepare_v2(db,
                           "SELECT s.id FROM study_trials t JOIN study_sessions s ON s.id = "
                           "t.session_id WHERE s.participant = ? AND t.scene = ? AND t.choice "
                           "IS NOT NULL LIMIT 1",
                           -1, &st, NULL) != SQLITE_OK) {
        db_fail(c, db, "checking the participant's trials");
        return false;
    }
    bool ok = true;
    for (int i = 0; ok && i < n; i++) {
        sqlite3_reset(st);
        sqlite3_bind_text(st, 1, who, -1, SQLITE_STATIC);
        sqlite3_bind_text(st, 2, p[i].scene, -1, SQLITE_STATIC);
        int rc = sqlite3_step(st);
        if (rc == SQLITE_ROW) {
            char field[48];
            snprintf(field, sizeof field, "pairs[%d].scene", i);
            xs_conn_fail(c, XS_ECONFLICT, field,
                         "participant %s already judged scene %s (session %lld): one trial per "
                         "scene per participant",
                         who, p[i].scene, (long long)sqlite3_column_int64(st, 0));
            ok = false;
        } else if (rc != SQLITE_DONE) {
            db_fail(c, db, "checking the participant's trials");
            ok = false;
        }
    }
    sqlite3_finalize(st);
    return ok;
}

/* The body as a JSON object, read by the checked parser (proto/scene.h); answers errors
 * itself. */
static cJSON *parse_body(xs_conn_t *c, xs_http_request_t *req)
{
    xs_error_t err = {0};
    void *doc = NULL;
    if (xs_json_parse_untrusted(req->body, req->body_len, STUDY_MAX_JSON_DEPTH, &doc, &err)) {
        xs_conn_respond_error(c, &err);
        return NULL;
    }
    cJSON *j = doc;
    if (!cJSON_IsObject(j)) {
        cJSON_Delete(j);
        xs_conn_fail(c, XS_EBAD_JSON, NULL, "the body must be a JSON object");
        return NULL;
    }
    return j;
}

/* Reads body j by table t into out; answers errors itself. */
static bool read_body(xs_conn_t *c, const cJSON *j, const xs_field_table_t *t, void *out)
{
    xs_error_t err = {0};
    xs_fields_t f;
    xs_fields_init(&f, &err, NULL, NULL);
    if (xs_fields_check_keys(&f, j, t) || xs_fields_read_rows(&f, j, t->rows, t->n, out)) {
        xs_conn_respond_error(c, &err);
        return false;
    }
    return true;
}

typedef struct session_body {
    const char *participant; /* borrowed from the body */
    int condition;           /* index into conditions[] */
} session_body_t;

/* participant: a name; absent is missing, with the same sentence. */
static int read_participant(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    const cJSON *who = item;
    if (!cJSON_IsString(who) || !valid_name(who->valuestring))
        return xs_fields_fail(f, who ? XS_EINVALID_FIELD : XS_EMISSING_FIELD,
                              "must be a name of 1..%d characters without commas or quotes",
                              STUDY_NAME_MAX);
    ((session_body_t *)out)->participant = who->valuestring;
    return 0;
}

static int read_condition(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    const cJSON *cond = item;
    for (int k = 0; cJSON_IsString(cond) && k < 2; k++) {
        if (!strcmp(cond->valuestring, conditions[k])) {
            ((session_body_t *)out)->condition = k;
            return 0;
        }
    }
    return xs_fields_fail(f, cond ? XS_EINVALID_FIELD : XS_EMISSING_FIELD,
                          "must be no_reference or reference");
}

static const xs_field_t session_rows[] = {
    XS_F_CUSTOM("participant", XS_FIELD_ABSENT, read_participant),
    XS_F_CUSTOM("condition", XS_FIELD_ABSENT, read_condition),
    XS_F_CUSTOM("pairs", 0, NULL), /* parse_pairs, which needs the store */
};

bool xs_study_create(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                     char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    cJSON *j = parse_body(c, req);
    if (!j)
        return false;
    static const xs_field_table_t table = XS_FIELD_TABLE(session_rows, NULL);
    session_body_t body = {NULL, -1};
    pair_t pairs[STUDY_MAX_PAIRS];
    int n = 0;
    if (!read_body(c, j, &table, &body) ||
        !parse_pairs(d, c, cJSON_GetObjectItemCaseSensitive(j, "pairs"), pairs, &n) ||
        !first_trials(d, c, body.participant, pairs, n)) {
        cJSON_Delete(j);
        return false;
    }
    const char *who = body.participant;
    int condition = body.condition;
    /* Random order (Fisher-Yates) and a random slot for the gold image. */
    for (int i = n - 1; i > 0; i--) {
        int k = (int)rand_below((unsigned)i + 1);
        pair_t t = pairs[i];
        pairs[i] = pairs[k];
        pairs[k] = t;
    }
    for (int i = 0; i < n; i++)
        pairs[i].gold_slot = (int)rand_below(2);

    sqlite3 *db = xs_store_sqlite(d->store);
    sqlite3_stmt *st = NULL;
    int64_t session = 0;
    bool ok = sqlite3_exec(db, "BEGIN IMMEDIATE", NULL, NULL, NULL) == SQLITE_OK;
    if (ok && (ok = sqlite3_prepare_v2(db,
                                       "INSERT INTO study_sessions (participant, condition, "
                                       "created) VALUES (?, ?, ?)",
                                       -1, &st, NULL) == SQLITE_OK)) {
        sqlite3_bind_text(st, 1, who, -1, SQLITE_TRANSIENT);
        sqlite3_bind_text(st, 2, conditions[condition], -1, SQLITE_STATIC);
        sqlite3_bind_double(st, 3, xs_now());
        ok = sqlite3_step(st) == SQLITE_DONE;
        session = sqlite3_last_insert_rowid(db);
    }
    sqlite3_finalize(st);
    st = NULL;
    if (ok)
        ok = sqlite3_prepare_v2(db,
                                "INSERT INTO study_trials (session_id, seq, scene, gold_job, "
                                "test_job, gold_slot) VALUES (?, ?, ?, ?, ?, ?)",
                                -1, &st, NULL) == SQLITE_OK;
    for (int i = 0; ok && i < n; i++) {
        sqlite3_reset(st);
        sqlite3_bind_int64(st, 1, session);
        sqlite3_bind_int(st, 2, i);
        sqlite3_bind_text(st, 3, pairs[i].scene, -1, SQLITE_STATIC);
        sqlite3_bind_int64(st, 4, pairs[i].gold);
        sqlite3_bind_int64(st, 5, pairs[i].test);
        sqlite3_bind_int(st, 6, pairs[i].gold_slot);
        ok = sqlite3_step(st) == SQLITE_DONE;
    }
    sqlite3_finalize(st);
    if (ok)
        ok = sqlite3_exec(db, "COMMIT", NULL, NULL, NULL) == SQLITE_OK;
    if (!ok) {
        db_fail(c, db, "storing the session");
        if (!sqlite3_get_autocommit(db))
            sqlite3_exec(db, "ROLLBACK", NULL, NULL, NULL);
        cJSON_Delete(j);
        return false;
    }
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "session", (double)session);
    cJSON_AddStringToObject(o, "participant", who);
    cJSON_AddStringToObject(o, "condition", conditions[condition]);
    cJSON *trials = cJSON_AddArrayToObject(o, "trials");
    for (int i = 0; i < n; i++) {
        cJSON *t = cJSON_CreateObject();
        cJSON_AddNumberToObject(t, "seq", i);
        cJSON_AddStringToObject(t, "scene", pairs[i].scene);
        char g[XS_STORE_PUBLIC_ID_MAX], s[XS_STORE_PUBLIC_ID_MAX];
        xs_store_public_id(pairs[i].gold, g);
        xs_store_public_id(pairs[i].test, s);
        const char *imgs[2] = {pairs[i].gold_slot ? s : g, pairs[i].gold_slot ? g : s};
        cJSON_AddItemToObject(t, "images", cJSON_CreateStringArray(imgs, 2));
        if (condition == 1)
            cJSON_AddStringToObject(t, "reference", g);
        cJSON_AddItemToArray(trials, t);
    }
    cJSON_Delete(j);
    xs_reply_json(c, 201, o);
    return false;
}

typedef struct answer_body {
    uint64_t session;
    int seq, choice;
    double response_ms; /* NAN when not given */
} answer_body_t;

static const xs_field_t answer_rows[] = {
    {.key = "session",
     .type = XS_FIELD_U64,
     .flags = XS_FIELD_REQUIRED,
     .offset = offsetof(answer_body_t, session),
     .imin = 1,
     .imax = 9000000000000000LL,
     .invalid = "must be a number in 1..9e+15"},
    {.key = "seq",
     .type = XS_FIELD_INT,
     .flags = XS_FIELD_REQUIRED,
     .offset = offsetof(answer_body_t, seq),
     .imin = 0,
     .imax = STUDY_MAX_PAIRS,
     .invalid = "must be a number in 0..64"},
    {.key = "choice",
     .type = XS_FIELD_INT,
     .flags = XS_FIELD_REQUIRED,
     .offset = offsetof(answer_body_t, choice),
     .imin = 0,
     .imax = 1,
     .invalid = "must be a number in 0..1"},
    {.key = "response_ms",
     .type = XS_FIELD_DOUBLE,
     .offset = offsetof(answer_body_t, response_ms),
     .def.d = NAN,
     .num = XS_NUM_RANGE,
     .lo = 0,
     .hi = 1e9,
     .invalid = "must be a number in 0..1e+09"},
};
_Static_assert(STUDY_MAX_PAIRS == 64, "answer_rows' message for seq says 0..64");

bool xs_study_answer(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                     char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    cJSON *j = parse_body(c, req);
    if (!j)
        return false;
    static const xs_field_table_t table = XS_FIELD_TABLE(answer_rows, NULL);
    answer_body_t body;
    bool ok = read_body(c, j, &table, &body);
    cJSON_Delete(j);
    if (!ok)
        return false;
    double session = (double)body.session, seq = body.seq, choice = body.choice,
           ms = body.response_ms;
    sqlite3 *db = xs_store_sqlite(d->store);
    sqlite3_stmt *st = NULL;
    if (sqlite3_prepare_v2(db,
                           "SELECT s.condition, t.gold_slot, t.choice IS NOT NULL FROM "
                           "study_trials t JOIN study_sessions s ON s.id = t.session_id "
                           "WHERE t.session_id = ? AND t.seq = ?",
                           -1, &st, NULL) != SQLITE_OK) {
        db_fail(c, db, "reading the trial");
        return false;
    }
    sqlite3_bind_int64(st, 1, (int64_t)session);
    sqlite3_bind_int(st, 2, (int)seq);
    int rc = sqlite3_step(st);
    if (rc != SQLITE_ROW) {
        if (rc == SQLITE_DONE)
            xs_conn_fail(c, XS_ENOT_FOUND, "seq", "session %.0f has no trial %.0f", session, seq);
        else
            db_fail(c, db, "reading the trial");
        sqlite3_finalize(st);
        return false;
    }
    bool reference = !strcmp((const char *)sqlite3_column_text(st, 0), "reference");
    int gold_slot = sqlite3_column_int(st, 1);
    bool answered = sqlite3_column_int(st, 2);
    sqlite3_finalize(st);
    if (answered) {
        xs_conn_fail(c, XS_ECONFLICT, "seq", "trial %.0f of session %.0f is already answered", seq,
                     session);
        return false;
    }
    /* reference: the gold image is the closer one; no reference: the selective one is worse */
    int correct = reference ? (int)choice == gold_slot : (int)choice != gold_slot;
    st = NULL;
    if (sqlite3_prepare_v2(db,
                           "UPDATE study_trials SET choice = ?, correct = ?, response_ms = ?, "
                           "answered = ? WHERE session_id = ? AND seq = ? AND choice IS NULL",
                           -1, &st, NULL) != SQLITE_OK) {
        db_fail(c, db, "storing the answer");
        return false;
    }
    sqlite3_bind_int(st, 1, (int)choice);
    sqlite3_bind_int(st, 2, correct);
    if (isnan(ms))
        sqlite3_bind_null(st, 3);
    else
        sqlite3_bind_double(st, 3, ms);
    sqlite3_bind_double(st, 4, xs_now());
    sqlite3_bind_int64(st, 5, (int64_t)session);
    sqlite3_bind_int(st, 6, (int)seq);
    rc = sqlite3_step(st);
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE) {
        db_fail(c, db, "storing the answer");
        return false;
    }
    int remaining = 0;
    if (sqlite3_prepare_v2(db,
                           "SELECT count(*) FROM study_trials WHERE session_id = ? AND choice "
                           "IS NULL",
                           -1, &st, NULL) == SQLITE_OK) {
        sqlite3_bind_int64(st, 1, (int64_t)session);
        if (sqlite3_step(st) == SQLITE_ROW)
            remaining = sqlite3_column_int(st, 0);
    }
    sqlite3_finalize(st);
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "session", session);
    cJSON_AddNumberToObject(o, "seq", seq);
    cJSON_AddBoolToObject(o, "recorded", 1);
    cJSON_AddNumberToObject(o, "remaining", remaining);
    xs_reply_json(c, 200, o);
    return false;
}

bool xs_study_session(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                      char caps[][XS_HTTP_SEGMENT_MAX])
{
    const char *text = caps[0];
    (void)req;
    char *end;
    errno = 0;
    long long id = strtoll(text, &end, 10);
    if (end == text || *end || errno || id < 1) {
        xs_conn_fail(c, XS_ENOT_FOUND, "session", "no study session %s", text);
        return false;
    }
    sqlite3 *db = xs_store_sqlite(d->store);
    sqlite3_stmt *st = NULL;
    cJSON *o = NULL;
    if (sqlite3_prepare_v2(db,
                           "SELECT s.participant, s.condition, s.created, t.seq, t.scene, "
                           "t.gold_job, t.test_job, t.gold_slot, t.choice, t.correct, "
                           "t.response_ms FROM study_sessions s JOIN study_trials t ON "
                           "t.session_id = s.id WHERE s.id = ? ORDER BY t.seq",
                           -1, &st, NULL) != SQLITE_OK) {
        db_fail(c, db, "reading the session");
        return false;
    }
    sqlite3_bind_int64(st, 1, id);
    cJSON *trials = NULL;
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        if (!o) {
            o = cJSON_CreateObject();
            cJSON_AddNumberToObject(o, "session", (double)id);
            cJSON_AddStringToObject(o, "participant", (const char *)sqlite3_column_text(st, 0));
            cJSON_AddStringToObject(o, "condition", (const char *)sqlite3_column_text(st, 1));
            cJSON_AddNumberToObject(o, "created", sqlite3_column_double(st, 2));
            trials = cJSON_AddArrayToObject(o, "trials");
        }
        cJSON *t = cJSON_CreateObject();
        char g[XS_STORE_PUBLIC_ID_MAX], s[XS_STORE_PUBLIC_ID_MAX];
        xs_store_public_id(sqlite3_column_int64(st, 5), g);
        xs_store_public_id(sqlite3_column_int64(st, 6), s);
        cJSON_AddNumberToObject(t, "seq", sqlite3_column_int(st, 3));
        cJSON_AddStringToObject(t, "scene", (const char *)sqlite3_column_text(st, 4));
        cJSON_AddStringToObject(t, "gold", g);
        cJSON_AddStringToObject(t, "test", s);
        cJSON_AddNumberToObject(t, "gold_slot", sqlite3_column_int(st, 7));
        for (int k = 8; k <= 10; k++) {
            const char *name = k == 8 ? "choice" : k == 9 ? "correct" : "response_ms";
            if (sqlite3_column_type(st, k) == SQLITE_NULL)
                cJSON_AddNullToObject(t, name);
            else if (k == 9)
                cJSON_AddBoolToObject(t, name, sqlite3_column_int(st, k));
            else
                cJSON_AddNumberToObject(t, name, sqlite3_column_double(st, k));
        }
        cJSON_AddItemToArray(trials, t);
    }
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE) {
        cJSON_Delete(o);
        db_fail(c, db, "reading the session");
        return false;
    }
    if (!o) {
        xs_conn_fail(c, XS_ENOT_FOUND, "session", "no study session %s", text);
        return false;
    }
    xs_reply_json(c, 200, o);
    return false;
}

/* Calls row(scene, condition, stats) for each scene and condition with answers, in order. */
typedef void (*row_fn)(void *ctx, const char *scene, const char *condition, const xs_chi2_t *r);

static int each_result(sqlite3 *db, row_fn row, void *ctx, int *answers)
{
    sqlite3_stmt *st = NULL;
    int rc = sqlite3_prepare_v2(db,
                                "SELECT t.scene, s.condition, count(*), sum(t.correct) FROM "
                                "study_trials t JOIN study_sessions s ON s.id = t.session_id "
                                "WHERE t.choice IS NOT NULL GROUP BY t.scene, s.condition "
                                "ORDER BY t.scene, s.condition = 'reference'",
                                -1, &st, NULL);
    if (rc != SQLITE_OK)
        return rc;
    *answers = 0;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        xs_chi2_t r;
        int n = sqlite3_column_int(st, 2);
        xs_chi2_one_sample(sqlite3_column_int(st, 3), n, &r);
        *answers += n;
        row(ctx, (const char *)sqlite3_column_text(st, 0), (const char *)sqlite3_column_text(st, 1),
            &r);
    }
    sqlite3_finalize(st);
    return rc == SQLITE_DONE ? SQLITE_OK : rc;
}

static void json_row(void *ctx, const char *scene, const char *condition, const xs_chi2_t *r)
{
    cJSON *e = cJSON_CreateObject();
    cJSON_AddStringToObject(e, "scene", scene);
    cJSON_AddStringToObject(e, "condition", condition);
    cJSON_AddNumberToObject(e, "n", r->n);
    cJSON_AddNumberToObject(e, "correct", r->correct);
    cJSON_AddNumberToObject(e, "percent", r->percent);
    cJSON_AddNumberToObject(e, "sd", r->sd);
    cJSON_AddNumberToObject(e, "chi2", r->chi2);
    cJSON_AddNumberToObject(e, "p", r->p);
    cJSON_AddItemToArray(ctx, e);
}

bool xs_study_results(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                      char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    (void)req;
    cJSON *o = cJSON_CreateObject();
    cJSON *rows = cJSON_AddArrayToObject(o, "rows");
    int answers = 0;
    if (each_result(xs_store_sqlite(d->store), json_row, rows, &answers) != SQLITE_OK) {
        cJSON_Delete(o);
        db_fail(c, xs_store_sqlite(d->store), "reading the results");
        return false;
    }
    cJSON_AddNumberToObject(o, "answers", answers);
    xs_reply_json(c, 200, o);
    return false;
}

static void csv_row(void *ctx, const char *scene, const char *condition, const xs_chi2_t *r)
{
    xs_buf_printf(ctx, "%s,%s,%d,%d,%.4f,%.4f,%.6f,%.6g\n", scene, condition, r->n, r->correct,
                  r->percent, r->sd, r->chi2, r->p);
}

bool xs_study_results_csv(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                          char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    (void)req;
    xs_buf_t b = XS_BUF_INIT;
    xs_buf_printf(&b, "scene,condition,n,correct,percent,sd,chi2,p\n");
    int answers;
    if (each_result(xs_store_sqlite(d->store), csv_row, &b, &answers) != SQLITE_OK) {
        xs_buf_free(&b);
        db_fail(c, xs_store_sqlite(d->store), "reading the results");
        return false;
    }
    xs_conn_respond(c, 200, "text/csv; charset=utf-8", b.data, b.len,
                    "Content-Disposition: attachment; filename=\"study-results.csv\"\r\n");
    xs_buf_free(&b);
    return false;
}

bool xs_study_answers_csv(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                          char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    (void)req;
    sqlite3 *db = xs_store_sqlite(d->store);
    sqlite3_stmt *st = NULL;
    if (sqlite3_prepare_v2(db,
                           "SELECT s.id, s.participant, s.condition, t.seq, t.scene, t.gold_job, "
                           "t.test_job, t.gold_slot, t.choice, t.correct, t.response_ms, "
                           "t.answered FROM study_trials t JOIN study_sessions s ON s.id = "
                           "t.session_id WHERE t.choice IS NOT NULL ORDER BY s.id, t.seq",
                           -1, &st, NULL) != SQLITE_OK) {
        db_fail(c, db, "reading the answers");
        return false;
    }
    xs_buf_t b = XS_BUF_INIT;
    xs_buf_printf(&b, "session,participant,condition,seq,scene,gold,test,gold_slot,choice,"
                      "correct,response_ms,answered\n");
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        char g[XS_STORE_PUBLIC_ID_MAX], s[XS_STORE_PUBLIC_ID_MAX];
        xs_store_public_id(sqlite3_column_int64(st, 5), g);
        xs_store_public_id(sqlite3_column_int64(st, 6), s);
        xs_buf_printf(&b, "%lld,%s,%s,%d,%s,%s,%s,%d,%d,%d,%.0f,%.3f\n",
                      (long long)sqlite3_column_int64(st, 0), sqlite3_column_text(st, 1),
                      sqlite3_column_text(st, 2), sqlite3_column_int(st, 3),
                      sqlite3_column_text(st, 4), g, s, sqlite3_column_int(st, 7),
                      sqlite3_column_int(st, 8), sqlite3_column_int(st, 9),
                      sqlite3_column_double(st, 10), sqlite3_column_double(st, 11));
    }
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE) {
        xs_buf_free(&b);
        db_fail(c, db, "reading the answers");
        return false;
    }
    xs_conn_respond(c, 200, "text/csv; charset=utf-8", b.data, b.len,
                    "Content-Disposition: attachment; filename=\"study-answers.csv\"\r\n");
    xs_buf_free(&b);
    return false;
}
