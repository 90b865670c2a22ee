/*
 * Following one job until it ends, for `wait`, `submit --wait` and `batch --wait`.
 *
 * The job is read once (which also proves it exists), then its /events stream is read line by
 * line: "state" events carry the whole job, "tile" events carry a tile's state and perhaps
 * the job's counts (when they do not, the job is re-read, at most four times a second). The
 * stream ends after a final state. Anything else is survivable: a stream that ends early or
 * falls silent for the timeout is replaced after a fresh read of the job; a daemon without a
 * stream is polled; a daemon that vanishes (a restart, `kill -9` and start again: jobs survive
 * that) is retried for up to the timeout before we give up with exit code 3.
 */
#include "client/internal.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define POLL_MS 500
#define RETRY_MS 1000
#define REFRESH_MIN_S 0.25
#define MAX_EVENT_LINE (4u << 20)

/* What one attempt at the event stream came to. */
enum { STREAM_ENDED, STREAM_FINAL, STREAM_NONE, STREAM_LOST, STREAM_ERROR };

typedef struct stream {
    xsc_ctx_t *ctx;
    const char *id;
    xsc_job_t *job;
    xsc_progress_t *prog;
    char *line;
    size_t len, cap;
    double last_refresh;
} stream_t;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    while (nanosleep(&ts, &ts) && errno == EINTR) {
    }
}

/* Reads the job into *job. 0; a negative errno when the daemon did not answer (nothing
 * printed); or the exit code for an error answer (printed unless quiet). */
static int read_job(xsc_ctx_t *ctx, const char *id, xsc_job_t *job, bool quiet)
{
    char path[512];
    int rc = xsc_api_job_path(path, sizeof path, id, "");
    if (rc)
        return rc;
    xsc_call_t call = {.method = "GET", .path = path, .job_id = id};
    xsc_http_response_t resp = {0};
    rc = xsc_api_send(ctx, &call, &resp);
    if (rc == 0 && (resp.status < 200 || resp.status > 299)) {
        rc = quiet ? XS_EXIT_FAILED : xsc_api_error(ctx, &call, &resp);
    } else if (rc == 0) {
        cJSON *obj = resp.body ? cJSON_ParseWithLength(resp.body, resp.body_len) : NULL;
        if (obj) {
            xsc_job_merge(job, obj);
        } else {
            if (!quiet)
                xsc_say("the daemon at %s answered GET %s with something that is not JSON",
                        ctx->target.label, path);
            rc = XS_EXIT_FAILED;
        }
        cJSON_Delete(obj);
    }
    xsc_http_response_close(&resp);
    return rc;
}

/* read_job, riding out a daemon that is gone for less than the timeout. */
static int refresh(stream_t *s, double *lost_since)
{
    for (;;) {
        int rc = read_job(s->ctx, s->id, s->job, false);
        if (rc >= 0) {
            if (rc == 0 && *lost_since >= 0) {
                xsc_progress_note(s->prog, "the daemon at %s is back", s->ctx->target.label);
                *lost_since = -1;
            }
            return rc;
        }
        double t = now_s();
        if (rc == XSC_HTTP_EUNSAFE) { /* someone else's socket: waiting would not help */
            xsc_progress_clear(s->prog);
            return xsc_api_unreachable(s->ctx, rc, NULL);
        }
        if (*lost_since < 0) {
            *lost_since = t;
            xsc_progress_note(s->prog, "lost the daemon at %s (%s); retrying for %.0f s",
                              s->ctx->target.label, strerror(-rc), s->ctx->timeout_ms / 1000.0);
        } else if ((t - *lost_since) * 1000 >= s->ctx->timeout_ms) {
            xsc_progress_clear(s->prog);
            return xsc_api_unreachable(s->ctx, rc, NULL);
        }
        sleep_ms(RETRY_MS);
    }
}

/* One line of the stream: an event object. Returns 1 once the job is final. */
static int handle_event(stream_t *s)
{
    if (s->len && s->line[s->len - 1] == '\r')
        s->len--;
    s->line[s->len] = '\0';
    if (s->len == 0)
        return 0; /* a keep-alive */
    cJSON *ev = cJSON_ParseWithLength(s->line, s->len);
    if (!cJSON_IsObject(ev)) {
        cJSON_Delete(ev);
        return 0; /* not for us; the next state event or read will put us right */
    }
    const cJSON *kind = cJSON_GetObjectItemCaseSensitive(ev, "event");
    const char *k = cJSON_IsString(kind) ? kind->valuestring : "state";
    if (!strcmp(k, "state")) {
        xsc_job_merge(s->job, ev);
    } else {
        xsc_job_merge_progress(s->job, ev);
        if (!strcmp(k, "tile") && !cJSON_GetObjectItemCaseSensitive(ev, "tiles") &&
            now_s() - s->last_refresh >= REFRESH_MIN_S) {
            s->last_refresh = now_s();
            read_job(s->ctx, s->id, s->job, true);
        }
    }
    cJSON_Delete(ev);
    xsc_progress_update(s->prog, s->job);
    return xsc_job_state_final(s->job->state);
}

static int on_events(void *ud, const char *data, size_t len)
{
    stream_t *s = ud;
    for (size_t i = 0; i < len; i++) {
        if (data[i] == '\n') {
            int final = handle_event(s);
            s->len = 0;
            if (final)
                return 1;
            continue;
        }
        if (s->len + 2 > s->cap) {
            size_t cap = s->cap ? s->cap * 2 : 4096;
            if (cap > MAX_EVENT_LINE)
                return -EMSGSIZE;
            char *np = realloc(s->line, cap);
            if (!np)
                return -ENOMEM;
            s->line = np;
            s->cap = cap;
        }
        s->line[s->len++] = data[i];
    }
    return 0;
}

static int read_stream(stream_t *s, int *exit_code)
{
    char path[512];
    int rc = xsc_api_job_path(path, sizeof path, s->id, "/events");
    if (rc) {
        *exit_code = rc;
        return STREAM_ERROR;
    }
    xsc_call_t call = {
        .method = "GET", .path = path, .job_id = s->id, .on_body = on_events, .ud = s};
    xsc_http_response_t resp = {0};
    s->len = 0;
    rc = xsc_api_send(s->ctx, &call, &resp);
    int what;
    if (rc == 1)
        what = STREAM_FINAL;
    else if (rc < 0)
        what = STREAM_LOST;
    else if (resp.status >= 200 && resp.status <= 299)
        what = STREAM_ENDED;
    else if (resp.status == 404 || resp.status == 405 || resp.status == 501)
        what = STREAM_NONE; /* no stream here; polling will tell a vanished job apart */
    else if (resp.status == 503)
        what = STREAM_LOST;
    else {
        xsc_progress_clear(s->prog);
        *exit_code = xsc_api_error(s->ctx, &call, &resp);
        what = STREAM_ERROR;
    }
    xsc_http_response_close(&resp);
    return what;
}

int xsc_follow(xsc_ctx_t *ctx, const char *id, xsc_progress_t *prog, xsc_job_t *job)
{
    stream_t s = {.ctx = ctx, .id = id, .job = job, .prog = prog};
    xsc_job_init(job);
    int rc = read_job(ctx, id, job, false);
    if (rc < 0)
        return xsc_api_unreachable(ctx, rc, NULL);
    if (rc)
        return rc;
    if (!job->id[0])
        snprintf(job->id, sizeof job->id, "%s", id);
    xsc_progress_update(prog, job);
    double lost_since = -1;
    bool polling = false, final_from_stream = false;
    int short_streams = 0;
    while (!xsc_job_state_final(job->state)) {
        if (!polling) {
            double t0 = now_s();
            int what = read_stream(&s, &rc);
            if (what == STREAM_FINAL) {
                final_from_stream = true;
                break;
            }
            if (what == STREAM_ERROR)
                goto out;
            /* A stream that keeps breaking at once (a proxy that buffers, a bug) must not make
             * us hammer the daemon: after a few, poll instead. */
            short_streams = now_s() - t0 < 1 ? short_streams + 1 : 0;
            if (what == STREAM_NONE || short_streams >= 5)
                polling = true;
            else if (short_streams)
                sleep_ms(POLL_MS);
        } else {
            sleep_ms(POLL_MS);
        }
        rc = refresh(&s, &lost_since);
        if (rc)
            goto out;
        xsc_progress_update(prog, job);
    }
    /* The final event may lack details (the error, the timings); the job has them all. */
    if (final_from_stream)
        read_job(ctx, id, job, true);
    xsc_progress_end(prog, job);
    rc = 0;
out:
    free(s.line);
    return rc;
}
