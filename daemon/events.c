/*
 * Subscribers and log followers (see events.h): one list of streams, each tied to a job and a
 * connection. A follower starts "catching up": appends that the tap sees before its read has
 * returned are held in its backlog and sent right after the read's text.
 */
#include "daemon/events.h"

#include <stdlib.h>
#include <string.h>

#include "proto/buf.h"

typedef struct stream {
    struct stream *next;
    xs_events_t *e;
    xs_conn_t *conn;
    int64_t job;
    bool is_log;
    int tile;
    bool catching_up, end_after_catch_up, gone;
    xs_buf_t backlog;
    int refs; /* the list's and a pending read's */
} stream_t;

struct xs_events {
    stream_t *streams;
    int count;
    bool freeing;
};

int xs_events_new(xs_events_t **out)
{
    *out = calloc(1, sizeof **out);
    return *out ? 0 : XS_ENOMEM;
}

static void stream_unref(stream_t *s)
{
    if (--s->refs == 0) {
        xs_buf_free(&s->backlog);
        free(s);
    }
}

static void unlink_stream(stream_t *s)
{
    xs_events_t *e = s->e;
    for (stream_t **p = &e->streams; *p; p = &(*p)->next)
        if (*p == s) {
            *p = s->next;
            e->count--;
            break;
        }
    s->gone = true;
    if (s->conn)
        xs_conn_unref(s->conn);
    s->conn = NULL;
    stream_unref(s);
}

static void on_conn_close(xs_conn_t *c, void *arg)
{
    (void)c;
    stream_t *s = arg;
    if (!s->gone)
        unlink_stream(s);
}

static void end_stream(stream_t *s)
{
    if (s->gone)
        return;
    xs_conn_t *c = s->conn;
    xs_conn_stream_end(c);
    unlink_stream(s);
}

static stream_t *add_stream(xs_events_t *e, xs_conn_t *c, int64_t job, bool is_log, int tile)
{
    stream_t *s = calloc(1, sizeof *s);
    if (!s)
        return NULL;
    s->e = e;
    s->conn = c;
    s->job = job;
    s->is_log = is_log;
    s->tile = tile;
    s->refs = 1;
    xs_conn_ref(c);
    s->next = e->streams;
    e->streams = s;
    e->count++;
    return s;
}

int xs_events_subscribe(xs_events_t *e, xs_conn_t *c, int64_t job_id, const char *first_line,
                        bool final)
{
    stream_t *s = add_stream(e, c, job_id, false, 0);
    if (!s)
        return xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
    int rc = xs_conn_stream_begin(c, 200, "application/x-ndjson", on_conn_close, s);
    if (rc) {
        if (!s->gone)
            unlink_stream(s);
        return rc;
    }
    xs_buf_t line = XS_BUF_INIT;
    if (!xs_buf_printf(&line, "%s\n", first_line))
        xs_conn_stream_write(c, line.data, line.len);
    xs_buf_free(&line);
    if (final)
        end_stream(s);
    return 0;
}

void xs_events_publish(xs_events_t *e, int64_t job_id, const char *line, bool final)
{
    if (!e)
        return;
    xs_buf_t b = XS_BUF_INIT;
    if (xs_buf_printf(&b, "%s\n", line))
        return;
    for (stream_t *s = e->streams, *next; s; s = next) {
        next = s->next;
        bool all = s->job == XS_EVENTS_ALL && !s->is_log;
        if (s->job != job_id && !all)
            continue;
        if (!s->is_log) {
            xs_conn_stream_write(s->conn, b.data, b.len);
            if (final && !all && !s->gone)
                end_stream(s);
        } else if (final) {
            if (s->catching_up)
                s->end_after_catch_up = true;
            else
                end_stream(s);
        }
    }
    xs_buf_free(&b);
}

void xs_events_log_tap(void *ctx, int64_t job, int tile, const char *data, size_t len)
{
    xs_events_t *e = ctx;
    if (!e)
        return;
    for (stream_t *s = e->streams, *next; s; s = next) {
        next = s->next;
        if (!s->is_log || s->job != job || (s->tile != XS_JOBLOG_ALL && s->tile != tile))
            continue;
        if (s->catching_up)
            xs_buf_append(&s->backlog, data, len);
        else
            xs_conn_stream_write(s->conn, data, len);
    }
}

static void on_read(void *arg, int rc, char *text, size_t len)
{
    stream_t *s = arg;
    if (!s->gone) {
        s->catching_up = false;
        if (!rc && len)
            xs_conn_stream_write(s->conn, text, len);
        if (!s->gone && s->backlog.len)
            xs_conn_stream_write(s->conn, s->backlog.data, s->backlog.len);
        xs_buf_free(&s->backlog);
        if (!s->gone && s->end_after_catch_up)
            end_stream(s);
    }
    free(text);
    stream_unref(s);
}

int xs_events_follow_log(xs_events_t *e, xs_joblog_t *jl, xs_conn_t *c, int64_t job_id,
                         const char *job_dir, int tile, bool final)
{
    stream_t *s = add_stream(e, c, job_id, true, tile);
    if (!s)
        return xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
    int rc = xs_conn_stream_begin(c, 200, "text/plain; charset=utf-8", on_conn_close, s);
    if (rc) {
        if (!s->gone)
            unlink_stream(s);
        return rc;
    }
    s->catching_up = true;
    s->end_after_catch_up = final;
    s->refs++;
    xs_joblog_read(jl, job_dir, tile, on_read, s);
    return 0;
}

void xs_events_free(xs_events_t *e)
{
    if (!e)
        return;
    e->freeing = true;
    while (e->streams)
        end_stream(e->streams);
    free(e);
}

int xs_events_count(const xs_events_t *e)
{
    return e ? e->count : 0;
}
