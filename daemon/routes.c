/*
 * The routes of xsd (see routes.h). Each handler gets the daemon, the connection, the
 * request and the route's captures; it returns true when it kept the request for an
 * asynchronous answer (and will free it), false when the dispatcher may free it now.
 */
#include "daemon/routes.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "daemon/batch.h"
#include "daemon/daemon.h"
#include "daemon/jobs.h"
#include "daemon/persist_retry.h"
#include "daemon/reply.h"
#include "daemon/scheduler.h"
#include "daemon/stitch.h"
#include "daemon/study.h"
#include "daemon/submit.h"
#include "daemon/views.h"
#include "daemon/web.h"
#include "proto/fields.h"
#include "proto/job.h"

typedef char caps_t[XS_ROUTE_MAX_CAPTURES][XS_HTTP_SEGMENT_MAX];
typedef bool (*handler_fn)(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps);

typedef struct route {
    xs_http_method_t method;
    const char *pattern;
    handler_fn fn;
} route_t;

/* --- helpers --- */

static void respond_json(xs_conn_t *c, int status, cJSON *o, const char *extra)
{
    xs_reply_json_extra(c, status, o, extra);
}

/* The id capture as a job id; answers 404 itself when it is not one. */
static bool parse_id(xs_conn_t *c, const char *text, int64_t *id)
{
    if (!xs_store_parse_public_id(text, id))
        return true;
    xs_conn_fail(c, XS_ENOT_FOUND, "id", "no job %s (ids look like j-000017)", text);
    return false;
}

/* Reads the job, with a state the store could not record yet laid over it
 * (persist_retry.h); answers the error itself. */
static bool get_job(xs_daemon_t *d, xs_conn_t *c, int64_t id, xs_store_job_t *j)
{
    xs_error_t err = {0};
    if (!xs_store_job_get(d->store, id, j, &err)) {
        xs_persist_retry_overlay(j);
        return true;
    }
    xs_store_job_clear(j);
    if (err.code == XS_ENOT_FOUND) {
        char pub[XS_STORE_PUBLIC_ID_MAX];
        xs_store_public_id(id, pub);
        xs_conn_fail(c, XS_ENOT_FOUND, "id", "no job %s", pub);
    } else {
        xs_conn_respond_error(c, &err);
    }
    return false;
}

static void respond_job(xs_daemon_t *d, xs_conn_t *c, int64_t id, int status, const char *extra)
{
    xs_store_job_t j = {0};
    if (!get_job(d, c, id, &j))
        return;
    cJSON *o = xs_job_json(&j, xs_sched_find(d, id), NULL);
    xs_store_job_clear(&j);
    respond_json(c, status, o, extra);
}

/* Parses a whole-number query value in [lo, hi]. */
static bool query_int(const char *v, long lo, long hi, long *out)
{
    char *end;
    errno = 0;
    long n = strtol(v, &end, 10);
    if (end == v || *end || errno || n < lo || n > hi)
        return false;
    *out = n;
    return true;
}

/* --- async file answers --- */

typedef struct file_req {
    uv_work_t work;
    xs_conn_t *conn;
    xs_http_request_t *req;
    char path[4200];
    const char *type;
    char extra[256];
    char *data;
    size_t len;
    int rc;
} file_req_t;

static void file_work(uv_work_t *w)
{
    file_req_t *f = w->data;
    FILE *fp = fopen(f->path, "rb");
    if (!fp) {
        f->rc = -errno;
        return;
    }
    xs_buf_t b = XS_BUF_INIT;
    char buf[1 << 16];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, fp)) > 0)
        if ((f->rc = xs_buf_append(&b, buf, n)))
            break;
    fclose(fp);
    f->len = b.len;
    f->data = xs_buf_steal(&b);
    if (!f->data && !f->rc)
        f->rc = XS_ENOMEM;
}

static void file_after(uv_work_t *w, int status)
{
    file_req_t *f = w->data;
    int rc = status ? status : f->rc;
    if (rc == -ENOENT)
        xs_conn_fail(f->conn, XS_ENOT_FOUND, NULL, "the file is not there (yet)");
    else if (rc)
        xs_conn_fail(f->conn, XS_EIO, NULL, "cannot read the file: %s", strerror(-rc));
    else
        xs_conn_respond(f->conn, 200, f->type, f->data, f->len, f->extra[0] ? f->extra : NULL);
    xs_conn_unref(f->conn);
    xs_http_request_free(f->req);
    free(f->data);
    free(f);
}

static bool send_file(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, const char *path,
                      const char *type, const char *filename)
{
    file_req_t *f = calloc(1, sizeof *f);
    if (!f) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    f->conn = c;
    f->req = req;
    f->type = type;
    snprintf(f->path, sizeof f->path, "%s", path);
    if (filename)
        snprintf(f->extra, sizeof f->extra, "Content-Disposition: attachment; filename=\"%s\"\r\n",
                 filename);
    f->work.data = f;
    if (uv_queue_work(d->loop, &f->work, file_work, file_after)) {
        free(f);
        xs_conn_fail(c, XS_EINTERNAL, NULL, "cannot queue the read");
        return false;
    }
    xs_conn_ref(c);
    return true;
}

/* --- handlers --- */

/* While the daemon drains (daemon.h) new work is refused with 503 and a Retry-After of the
 * seconds the drain may still take (the earliest a restarted daemon can answer); true when
 * the request was answered so. */
static bool refuse_draining(xs_daemon_t *d, xs_conn_t *c, const char *what)
{
    if (!d->draining)
        return false;
    double left = xs_daemon_drain_left(d);
    long after = (long)ceil(left) + 1;
    xs_error_t err = {0};
    xs_error_set(&err, XS_ESHUTTING_DOWN, NULL,
                 "xsd is draining before it stops: no new %s are accepted; the tiles under way "
                 "finish within %.0f s, then the daemon stops; submit again after its restart",
                 what, ceil(left));
    xs_buf_t body = XS_BUF_INIT;
    xs_http_error_json(&body, &err);
    char hdr[64];
    snprintf(hdr, sizeof hdr, "Retry-After: %ld\r\n", after);
    xs_conn_respond(c, 503, "application/json", body.data, body.len, hdr);
    xs_buf_free(&body);
    return true;
}

typedef struct submit_req {
    xs_daemon_t *d;
    xs_conn_t *conn;
    xs_http_request_t *req;
} submit_req_t;

static void on_submitted(void *ctx, int rc, const xs_error_t *err, int64_t id)
{
    submit_req_t *s = ctx;
    if (rc) {
        xs_conn_respond_error(s->conn, err);
    } else {
        char pub[XS_STORE_PUBLIC_ID_MAX], loc[96];
        xs_store_public_id(id, pub);
        snprintf(loc, sizeof loc, "Location: /v1/jobs/%s\r\n", pub);
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "id", pub);
        cJSON_AddStringToObject(o, "state", "queued");
        respond_json(s->conn, 201, o, loc);
    }
    xs_conn_unref(s->conn);
    xs_http_request_free(s->req);
    free(s);
}

static bool h_submit(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)caps;
    if (refuse_draining(d, c, "jobs"))
        return false;
    submit_req_t *s = calloc(1, sizeof *s);
    if (!s) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    s->d = d;
    s->conn = c;
    s->req = req;
    int rc = xs_submit_start(d, req->body, req->body_len, on_submitted, s);
    if (rc) {
        free(s);
        xs_conn_fail(c, rc, NULL, "cannot accept the job now");
        return false;
    }
    xs_conn_ref(c);
    return true;
}

typedef struct list_ctx {
    xs_daemon_t *d;
    cJSON *arr;
    /* When states the store has not recorded yet are laid over its own (persist_retry.h),
     * the state filter and the limit apply here, after the overlay, not in the store. */
    const char *const *states;
    int n_states;
    long limit, n;
} list_ctx_t;

static int list_one(const xs_store_job_t *job, void *arg)
{
    list_ctx_t *l = arg;
    xs_store_job_t j = *job;
    if (xs_persist_retry_overlay(&j) || l->n_states) {
        bool want = !l->n_states;
        for (int i = 0; i < l->n_states && !want; i++)
            want = xs_job_state_parse(l->states[i]) == (int)j.state_id;
        if (!want)
            return 0;
    }
    if (l->limit > 0 && l->n >= l->limit)
        return 1;
    cJSON *o = xs_job_json(&j, xs_sched_find(l->d, j.id), NULL);
    if (!o)
        return XS_ENOMEM;
    cJSON_AddItemToArray(l->arr, o);
    l->n++;
    return 0;
}

static bool h_list(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)caps;
    const char *states[XS_STORE_JOB_N_STATES * 2];
    int n_states = 0;
    long limit = 0;
    for (size_t i = 0; i < req->n_query; i++) {
        const xs_http_kv_t *q = &req->query[i];
        if (!strcmp(q->key, "state")) {
            /* state=a,b and state=a&state=b both work. */
            char buf[256];
            snprintf(buf, sizeof buf, "%s", q->value);
            for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
                int s = xs_job_state_parse(tok);
                if (s < 0) {
                    char all[128];
                    xs_vocab_join(all, sizeof all, xs_job_state_names, ", ");
                    xs_conn_fail(c, XS_EINVALID_FIELD, "state", "unknown state '%s' (%s)", tok,
                                 all);
                    return false;
                }
                if (n_states < (int)(sizeof states / sizeof *states))
                    states[n_states++] = xs_job_state_name(s);
            }
        } else if (!strcmp(q->key, "limit")) {
            if (!query_int(q->value, 1, 1000000, &limit)) {
                xs_conn_fail(c, XS_EINVALID_FIELD, "limit",
                             "must be an integer in 1..1000000, got '%s'", q->value);
                return false;
            }
        } else {
            xs_conn_fail(c, XS_EUNKNOWN_FIELD, q->key, "unknown query parameter (state, limit)");
            return false;
        }
    }
    cJSON *o = cJSON_CreateObject();
    list_ctx_t l = {d, cJSON_AddArrayToObject(o, "jobs"), NULL, 0, 0, 0};
    xs_error_t err = {0};
    if (xs_persist_retry_pending()) {
        /* A job's true state may differ from the stored one: filter after the overlay. */
        l.states = states;
        l.n_states = n_states;
        l.limit = limit;
        n_states = 0;
        limit = 0;
    }
    int rc = xs_store_job_list(d->store, states, n_states, (int)limit, list_one, &l, &err);
    if (rc < 0) {
        cJSON_Delete(o);
        xs_conn_respond_error(c, &err);
        return false;
    }
    respond_json(c, 200, o, NULL);
    return false;
}

static bool h_get(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    int64_t id;
    if (parse_id(c, caps[0], &id))
        respond_job(d, c, id, 200, NULL);
    return false;
}

typedef int (*control_fn)(xs_daemon_t *d, int64_t id, xs_error_t *err);

static bool control(xs_daemon_t *d, xs_conn_t *c, const char *idtext, control_fn fn)
{
    int64_t id;
    if (!parse_id(c, idtext, &id))
        return false;
    xs_error_t err = {0};
    if (fn != xs_sched_cancel && xs_persist_retry_has(id)) {
        /* The store still holds the job's old state: acting on it would contradict what
         * GET answers. A cancel is fine (it is stored instead, and wins). */
        xs_store_job_t j = {0};
        if (get_job(d, c, id, &j))
            xs_conn_fail(c, XS_ECONFLICT, "state",
                         "job %s is %s, but the store cannot record that yet (see "
                         "/v1/health); try again once it can",
                         idtext, j.state);
        xs_store_job_clear(&j);
        return false;
    }
    if (fn(d, id, &err)) {
        if (err.code == XS_ENOT_FOUND)
            xs_conn_fail(c, XS_ENOT_FOUND, "id", "no job %s", idtext);
        else
            xs_conn_respond_error(c, &err);
        return false;
    }
    if (fn == xs_sched_cancel)
        xs_persist_retry_forget(id);
    respond_job(d, c, id, 200, NULL);
    return false;
}

static bool h_cancel(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    return control(d, c, caps[0], xs_sched_cancel);
}

static bool h_pause(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    return control(d, c, caps[0], xs_sched_pause);
}

static bool h_resume(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    return control(d, c, caps[0], xs_sched_resume);
}

static bool h_retry(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    return control(d, c, caps[0], xs_sched_retry);
}

typedef struct priority_body {
    int priority;
} priority_body_t;

/* priority, required with its own message: a PATCH that changes nothing says so. */
static int read_priority(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    if (!item)
        return xs_fields_fail(f, XS_EMISSING_FIELD, "nothing to change: give priority");
    const cJSON *p = item;
    double v = cJSON_IsNumber(p) ? p->valuedouble : NAN;
    if (!isfinite(v) || v != floor(v) || v < XS_JOB_PRIORITY_MIN || v > XS_JOB_PRIORITY_MAX)
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be an integer in %d..%d",
                              XS_JOB_PRIORITY_MIN, XS_JOB_PRIORITY_MAX);
    ((priority_body_t *)out)->priority = (int)v;
    return 0;
}

static const xs_field_t priority_rows[] = {
    XS_F_CUSTOM("priority", XS_FIELD_ABSENT, read_priority),
};

/* The body of a PATCH: {"priority": P}; answers the error itself. */
static bool parse_priority(xs_conn_t *c, const xs_http_request_t *req, int *out)
{
    static const xs_field_table_t table = {
        .rows = priority_rows, .n = 1, .expected = "only priority can be changed"};
    xs_error_t err = {0};
    void *doc = NULL;
    if (xs_json_parse_untrusted(req->body, req->body_len, XS_JOB_MAX_JSON_DEPTH, &doc, &err)) {
        xs_conn_respond_error(c, &err);
        return false;
    }
    if (!cJSON_IsObject((const cJSON *)doc)) {
        cJSON_Delete(doc);
        xs_conn_fail(c, XS_EBAD_JSON, NULL,
                     "the body must be a JSON object like {\"priority\": 5}");
        return false;
    }
    xs_fields_t f;
    xs_fields_init(&f, &err, NULL, NULL);
    priority_body_t body = {0};
    int rc = xs_fields_check_keys(&f, doc, &table);
    if (!rc)
        rc = xs_fields_read_rows(&f, doc, table.rows, table.n, &body);
    cJSON_Delete(doc);
    if (rc) {
        xs_conn_respond_error(c, &err);
        return false;
    }
    *out = body.priority;
    return true;
}

static bool h_patch(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    int64_t id;
    int v;
    if (!parse_id(c, caps[0], &id) || !parse_priority(c, req, &v))
        return false;
    xs_error_t err = {0};
    if (xs_sched_set_priority(d, id, v, &err)) {
        if (err.code == XS_ENOT_FOUND)
            xs_conn_fail(c, XS_ENOT_FOUND, "id", "no job %s", caps[0]);
        else
            xs_conn_respond_error(c, &err);
        return false;
    }
    respond_job(d, c, id, 200, NULL);
    return false;
}

static bool h_events(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    int64_t id;
    xs_store_job_t j = {0};
    if (!parse_id(c, caps[0], &id) || !get_job(d, c, id, &j))
        return false;
    cJSON *o = xs_job_json(&j, xs_sched_find(d, id), "state");
    bool final = xs_job_state_final(j.state_id);
    xs_store_job_clear(&j);
    char *s = o ? cJSON_PrintUnformatted(o) : NULL;
    cJSON_Delete(o);
    if (!s) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    xs_events_subscribe(d->events, c, id, s, final);
    free(s);
    return false;
}

typedef struct log_req {
    xs_conn_t *conn;
} log_req_t;

static void on_log_read(void *arg, int rc, char *text, size_t len)
{
    log_req_t *l = arg;
    if (rc)
        xs_conn_fail(l->conn, rc, NULL, "cannot read the log");
    else
        xs_conn_respond(l->conn, 200, "text/plain; charset=utf-8", text, len, NULL);
    xs_conn_unref(l->conn);
    free(text);
    free(l);
}

static bool h_log(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    int64_t id;
    xs_store_job_t j = {0};
    if (!parse_id(c, caps[0], &id) || !get_job(d, c, id, &j))
        return false;
    bool final = xs_job_state_final(j.state_id);
    int64_t n_tiles = j.tiles_total;
    xs_store_job_clear(&j);
    int tile = XS_JOBLOG_ALL;
    bool follow = false;
    for (size_t i = 0; i < req->n_query; i++) {
        const xs_http_kv_t *q = &req->query[i];
        long v;
        if (!strcmp(q->key, "tile")) {
            if (!query_int(q->value, 0, 9999999, &v)) {
                xs_conn_fail(c, XS_EINVALID_FIELD, "tile", "must be a tile number, got '%s'",
                             q->value);
                return false;
            }
            if (v >= n_tiles) {
                xs_conn_fail(c, XS_ENOT_FOUND, "tile", "job %s has %lld tiles", caps[0],
                             (long long)n_tiles);
                return false;
            }
            tile = (int)v;
        } else if (!strcmp(q->key, "follow")) {
            if (!strcmp(q->value, "1") || !strcmp(q->value, "true"))
                follow = true;
            else if (strcmp(q->value, "0") && strcmp(q->value, "false")) {
                xs_conn_fail(c, XS_EINVALID_FIELD, "follow", "must be 0 or 1, got '%s'", q->value);
                return false;
            }
        } else {
            xs_conn_fail(c, XS_EUNKNOWN_FIELD, q->key, "unknown query parameter (tile, follow)");
            return false;
        }
    }
    char dir[4200];
    xs_daemon_job_dir(d, id, dir, sizeof dir);
    if (follow) {
        xs_events_follow_log(d->events, d->log, c, id, dir, tile, final);
        return false;
    }
    log_req_t *l = calloc(1, sizeof *l);
    if (!l) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    l->conn = c;
    xs_conn_ref(c);
    xs_joblog_read(d->log, dir, tile, on_log_read, l);
    return false;
}

static bool h_tiles(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    int64_t id;
    xs_store_job_t j = {0};
    if (!parse_id(c, caps[0], &id) || !get_job(d, c, id, &j))
        return false;
    xs_store_job_clear(&j);
    xs_store_tile_t *t = NULL;
    size_t n = 0;
    xs_error_t err = {0};
    if (xs_store_tiles_get(d->store, id, &t, &n, &err)) {
        xs_conn_respond_error(c, &err);
        return false;
    }
    cJSON *o = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(o, "tiles");
    for (size_t i = 0; i < n; i++) {
        cJSON *e = cJSON_CreateObject();
        cJSON_AddNumberToObject(e, "id", t[i].index);
        int rect[4] = {t[i].x0, t[i].y0, t[i].x1, t[i].y1};
        cJSON_AddItemToObject(e, "rect", cJSON_CreateIntArray(rect, 4));
        cJSON_AddStringToObject(e, "state", t[i].state);
        cJSON_AddNumberToObject(e, "attempts", t[i].attempts);
        cJSON_AddNumberToObject(e, "cost", t[i].cost);
        cJSON_AddNumberToObject(e, "samples", (double)t[i].samples);
        if (t[i].pid)
            cJSON_AddNumberToObject(e, "pid", t[i].pid);
        if (t[i].last_error)
            cJSON_AddStringToObject(e, "error", t[i].last_error);
        cJSON_AddItemToArray(arr, e);
    }
    xs_store_tiles_free(t, n);
    respond_json(c, 200, o, NULL);
    return false;
}

static bool h_result(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    int64_t id;
    xs_store_job_t j = {0};
    if (!parse_id(c, caps[0], &id) || !get_job(d, c, id, &j))
        return false;
    bool done = j.state_id == XS_JOB_DONE;
    char state[32];
    snprintf(state, sizeof state, "%s", j.state);
    xs_store_job_clear(&j);
    if (!done) {
        xs_conn_fail(c, XS_ECONFLICT, "state", "job %s is %s; its result exists once it is done",
                     caps[0], state);
        return false;
    }
    char path[4300], name[64];
    xs_daemon_job_dir(d, id, path, sizeof path);
    strcat(path, "/result.exr");
    snprintf(name, sizeof name, "%s.exr", caps[0]);
    return send_file(d, c, req, path, "image/x-exr", name);
}

static bool h_maps(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    int64_t id;
    xs_store_job_t j = {0};
    if (!parse_id(c, caps[0], &id) || !get_job(d, c, id, &j))
        return false;
    bool gold = j.mode_id == XS_MODE_GOLD;
    xs_store_job_clear(&j);
    if (gold) {
        xs_conn_fail(c, XS_ENOT_FOUND, "mode", "job %s renders in gold mode, which has no maps",
                     caps[0]);
        return false;
    }
    char path[4300], name[64];
    xs_daemon_job_dir(d, id, path, sizeof path);
    strcat(path, "/maps.exr");
    snprintf(name, sizeof name, "%s-maps.exr", caps[0]);
    return send_file(d, c, req, path, "image/x-exr", name);
}

typedef struct preview_req {
    xs_conn_t *conn;
} preview_req_t;

static void on_preview(void *ctx, int rc, const char *error, char *png, size_t len)
{
    preview_req_t *p = ctx;
    if (rc)
        xs_conn_fail(p->conn, rc, NULL, "%s", error ? error : "cannot make the preview");
    else
        xs_conn_respond(p->conn, 200, "image/png", png, len, NULL);
    xs_conn_unref(p->conn);
    free(png);
    free(p);
}

static bool h_preview(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    int64_t id;
    xs_store_job_t j = {0};
    if (!parse_id(c, caps[0], &id) || !get_job(d, c, id, &j))
        return false;
    double exposure = 0;
    for (size_t i = 0; i < req->n_query; i++) {
        const xs_http_kv_t *q = &req->query[i];
        if (!strcmp(q->key, "exposure")) {
            char *end;
            exposure = strtod(q->value, &end);
            if (end == q->value || *end || !isfinite(exposure) || fabs(exposure) > 30) {
                xs_store_job_clear(&j);
                xs_conn_fail(c, XS_EINVALID_FIELD, "exposure",
                             "must be a number of stops in -30..30, got '%s'", q->value);
                return false;
            }
        } else {
            xs_store_job_clear(&j);
            xs_conn_fail(c, XS_EUNKNOWN_FIELD, q->key, "unknown query parameter (exposure)");
            return false;
        }
    }
    bool final = j.state_id == XS_JOB_DONE;
    bool gold = j.mode_id == XS_MODE_GOLD;
    int W = j.width, H = j.height;
    xs_store_job_clear(&j);
    xs_store_tile_t *t = NULL;
    size_t n = 0;
    xs_error_t err = {0};
    if (!final && xs_store_tiles_get(d->store, id, &t, &n, &err)) {
        xs_conn_respond_error(c, &err);
        return false;
    }
    xs_stitch_tile_t *st = calloc(n ? n : 1, sizeof *st);
    preview_req_t *p = calloc(1, sizeof *p);
    if (!st || !p) {
        free(st);
        free(p);
        xs_store_tiles_free(t, n);
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    for (size_t i = 0; i < n; i++)
        st[i] =
            (xs_stitch_tile_t){t[i].x0, t[i].y0, t[i].x1, t[i].y1, t[i].state_id == XS_TILE_DONE};
    xs_store_tiles_free(t, n);
    char dir[4200];
    xs_daemon_job_dir(d, id, dir, sizeof dir);
    xs_stitch_opts_t o = {.job_dir = dir,
                          .job_public_id = caps[0],
                          .width = W,
                          .height = H,
                          .gold = gold,
                          .tiles = st,
                          .n = n};
    p->conn = c;
    int rc = xs_stitch_preview(d->loop, &o, final, exposure, on_preview, p);
    free(st);
    if (rc) {
        free(p);
        xs_conn_fail(c, XS_EINTERNAL, NULL, "cannot queue the preview");
        return false;
    }
    xs_conn_ref(c);
    return false;
}

static bool h_health(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    (void)caps;
    cJSON *o = cJSON_CreateObject();
    char reason[XS_ERROR_MESSAGE_MAX + 200];
    int unstored = xs_persist_retry_reason(reason, sizeof reason);
    if (d->draining) {
        cJSON_AddStringToObject(o, "status", "draining");
        cJSON_AddNumberToObject(o, "drain_seconds_left", xs_daemon_drain_left(d));
    } else {
        cJSON_AddStringToObject(o, "status", unstored ? "degraded" : "ok");
    }
    if (unstored) {
        cJSON_AddStringToObject(o, "reason", reason);
        cJSON_AddNumberToObject(o, "unstored_jobs", unstored);
    }
    cJSON_AddStringToObject(o, "version", "0.1.0");
    cJSON_AddNumberToObject(o, "uptime_seconds", xs_now() - d->t_start);
    cJSON_AddNumberToObject(o, "workers", xs_sched_workers(d));
    cJSON_AddStringToObject(o, "backend", d->cfg->backend);
    respond_json(c, 200, o, NULL);
    return false;
}

static bool h_metrics(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    (void)caps;
    xs_metrics_gauges_t g = {0};
    xs_error_t err = {0};
    if (xs_store_counts(d->store, g.jobs, &err)) {
        xs_conn_respond_error(c, &err);
        return false;
    }
    g.workers = xs_sched_workers(d);
    g.connections = xs_server_connections(d->server);
    g.uptime = xs_now() - d->t_start;
    g.loop_lag_turns = d->lag.turns_over;
    xs_buf_t out = XS_BUF_INIT;
    if (xs_metrics_render(&d->metrics, &g, xs_now(), &out)) {
        xs_buf_free(&out);
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    xs_conn_respond(c, 200, "text/plain; version=0.0.4; charset=utf-8", out.data, out.len, NULL);
    xs_buf_free(&out);
    return false;
}

static bool h_batch_submit(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)caps;
    if (refuse_draining(d, c, "batches"))
        return false;
    return xs_batch_route_submit(d, c, req);
}

static bool h_batch_list(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)caps;
    return xs_batch_route_list(d, c, req);
}

static bool h_batch_get(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    return xs_batch_route_get(d, c, req, caps[0]);
}

static bool h_batch_cancel(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    return xs_batch_route_op(d, c, caps[0], XS_BATCH_CANCEL, 0);
}

static bool h_batch_pause(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    return xs_batch_route_op(d, c, caps[0], XS_BATCH_PAUSE, 0);
}

static bool h_batch_resume(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    return xs_batch_route_op(d, c, caps[0], XS_BATCH_RESUME, 0);
}

static bool h_batch_retry(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    (void)req;
    return xs_batch_route_op(d, c, caps[0], XS_BATCH_RETRY, 0);
}

static bool h_batch_patch(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, caps_t caps)
{
    int v;
    if (!parse_priority(c, req, &v))
        return false;
    return xs_batch_route_op(d, c, caps[0], XS_BATCH_PRIORITY, v);
}

static const route_t routes[] = {
    {XS_HTTP_POST, "/v1/jobs", h_submit},
    {XS_HTTP_GET, "/v1/jobs", h_list},
    {XS_HTTP_GET, "/v1/jobs/{id}", h_get},
    {XS_HTTP_DELETE, "/v1/jobs/{id}", h_cancel},
    {XS_HTTP_PATCH, "/v1/jobs/{id}", h_patch},
    {XS_HTTP_POST, "/v1/jobs/{id}/pause", h_pause},
    {XS_HTTP_POST, "/v1/jobs/{id}/resume", h_resume},
    {XS_HTTP_POST, "/v1/jobs/{id}/retry", h_retry},
    {XS_HTTP_GET, "/v1/jobs/{id}/events", h_events},
    {XS_HTTP_GET, "/v1/jobs/{id}/log", h_log},
    {XS_HTTP_GET, "/v1/jobs/{id}/tiles", h_tiles},
    {XS_HTTP_GET, "/v1/jobs/{id}/result", h_result},
    {XS_HTTP_GET, "/v1/jobs/{id}/maps", h_maps},
    {XS_HTTP_GET, "/v1/jobs/{id}/preview.png", h_preview},
    {XS_HTTP_POST, "/v1/batches", h_batch_submit},
    {XS_HTTP_GET, "/v1/batches", h_batch_list},
    {XS_HTTP_GET, "/v1/batches/{id}", h_batch_get},
    {XS_HTTP_DELETE, "/v1/batches/{id}", h_batch_cancel},
    {XS_HTTP_PATCH, "/v1/batches/{id}", h_batch_patch},
    {XS_HTTP_POST, "/v1/batches/{id}/pause", h_batch_pause},
    {XS_HTTP_POST, "/v1/batches/{id}/resume", h_batch_resume},
    {XS_HTTP_POST, "/v1/batches/{id}/retry", h_batch_retry},
    {XS_HTTP_GET, "/v1/health", h_health},
    {XS_HTTP_GET, "/metrics", h_metrics},
    /* the web page's (web.h, views.h, study.h) */
    {XS_HTTP_GET, "/v1/events", xs_web_all_events},
    {XS_HTTP_GET, "/v1/jobs/{id}/maps/{name}", xs_views_map_png},
    {XS_HTTP_GET, "/v1/compare", xs_views_compare},
    {XS_HTTP_GET, "/v1/compare/map.png", xs_views_compare_map},
    {XS_HTTP_GET, "/v1/bench", xs_web_bench_list},
    {XS_HTTP_GET, "/v1/bench/file", xs_web_bench_file},
    {XS_HTTP_POST, "/v1/study/sessions", xs_study_create},
    {XS_HTTP_GET, "/v1/study/sessions/{n}", xs_study_session},
    {XS_HTTP_POST, "/v1/study/answers", xs_study_answer},
    {XS_HTTP_GET, "/v1/study/answers.csv", xs_study_answers_csv},
    {XS_HTTP_GET, "/v1/study/results", xs_study_results},
    {XS_HTTP_GET, "/v1/study/results.csv", xs_study_results_csv},
};

static const char *method_name(xs_http_method_t m)
{
    switch (m) {
    case XS_HTTP_GET:
        return "GET";
    case XS_HTTP_POST:
        return "POST";
    case XS_HTTP_DELETE:
        return "DELETE";
    case XS_HTTP_PATCH:
        return "PATCH";
    default:
        return "?";
    }
}

/* Constant-time comparison: the time taken does not depend on where the strings differ. */
static bool same_token(const char *a, const char *b)
{
    size_t na = strlen(a), nb = strlen(b);
    unsigned char diff = (unsigned char)(na != nb);
    for (size_t i = 0; i < nb; i++)
        diff |= (unsigned char)(a[i < na ? i : 0] ^ b[i]);
    return diff == 0;
}

static bool authorised(xs_daemon_t *d, xs_conn_t *c, const xs_http_request_t *req)
{
    if (!xs_conn_is_tcp(c) || !d->cfg->token)
        return true;
    const char *h = xs_http_header(req, "Authorization");
    if (!h) {
        xs_conn_fail(c, XS_EUNAUTHORIZED, "authorization",
                     "missing bearer token: send Authorization: Bearer TOKEN");
        return false;
    }
    if (strncasecmp(h, "Bearer ", 7) || !same_token(h + 7, d->cfg->token)) {
        xs_conn_fail(c, XS_EUNAUTHORIZED, "authorization", "wrong bearer token");
        return false;
    }
    return true;
}

void xs_routes_dispatch(void *ctx, xs_conn_t *c, xs_http_request_t *req)
{
    xs_daemon_t *d = ctx;
    bool kept = false;
    if (d->stopping) {
        xs_conn_fail(c, XS_ESHUTTING_DOWN, NULL, "the daemon is shutting down");
    } else if (xs_web_try(d, c, req)) {
        kept = true; /* static page files: no token needed (web.h) */
    } else if (authorised(d, c, req)) {
        xs_http_method_t m = req->method == XS_HTTP_HEAD ? XS_HTTP_GET : req->method;
        caps_t caps;
        const route_t *hit = NULL;
        char allow[128] = "";
        for (size_t i = 0; i < sizeof routes / sizeof *routes; i++) {
            if (!xs_route_match(routes[i].pattern, req->path, caps, NULL))
                continue;
            if (routes[i].method == m) {
                hit = &routes[i];
                break;
            }
            size_t n = strlen(allow);
            snprintf(allow + n, sizeof allow - n, "%s%s", n ? ", " : "",
                     method_name(routes[i].method));
        }
        if (hit) {
            xs_conn_set_route(c, hit->pattern);
            kept = hit->fn(d, c, req, caps);
        } else if (allow[0]) {
            char hdr[160];
            snprintf(hdr, sizeof hdr, "Allow: %s\r\n", allow);
            xs_error_t err = {0};
            xs_error_set(&err, XS_EMETHOD, "method", "%s is not allowed here; use %s",
                         req->method_name, allow);
            xs_buf_t body = XS_BUF_INIT;
            xs_http_error_json(&body, &err);
            xs_conn_respond(c, 405, "application/json", body.data, body.len, hdr);
            xs_buf_free(&body);
        } else {
            xs_conn_fail(c, XS_ENOT_FOUND, "path", "no route for %s %s", req->method_name,
                         req->path);
        }
    }
    if (!kept)
        xs_http_request_free(req);
}

void xs_routes_observe(void *ctx, const char *route, int status, double seconds)
{
    xs_daemon_t *d = ctx;
    xs_metrics_observe_request(&d->metrics, route, status, seconds);
}
