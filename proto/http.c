/*
 * HTTP/1.1 request framing for xsd over http-parser, plus the path, query and response
 * helpers of http.h. The daemon feeds each connection's bytes to xs_http_feed and gets whole
 * requests back; nothing here touches a socket.
 *
 * http-parser is a push parser that reports pieces of the request through callbacks; this
 * file turns those pieces into one owned xs_http_request_t per request. Three rules make it
 * safe against a hostile peer:
 *   - While the request line and headers arrive, the parser is never given more bytes than
 *     the header budget has left, nor any byte from a NUL onwards, so an oversized header or
 *     an embedded NUL is refused without storing one byte past the limit. (NUL bytes in the
 *     body are data; the scan stops at the end of the headers.)
 *   - The body limit is checked against the announced size before any body byte is stored:
 *     Content-Length in on_headers_complete, each chunk's size in on_chunk_header.
 *   - on_message_complete pauses the parser, so execute() returns exactly at the end of the
 *     request; the bytes after it (pipelined requests) stay with the caller. The parser is
 *     then re-initialised, which gives every request a clean state.
 */
#include "proto/http.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

/* Wire bytes after the headers (chunk-size lines, extensions, CRLFs and data) may exceed the
 * body limit by this much plus the limit itself, which no real client comes near; it stops a
 * peer from streaming chunk extensions forever. */
#define HTTP_FRAMING_SLACK ((size_t)64 << 10)

/* ------------------------------------------------------------------------------------------
 * Small helpers.
 */

static char *dup_n(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (!d)
        return NULL;
    if (n)
        memcpy(d, s, n);
    d[n] = '\0';
    return d;
}

static int hex_value(int ch)
{
    if (ch >= '0' && ch <= '9')
        return ch - '0';
    if (ch >= 'a' && ch <= 'f')
        return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F')
        return ch - 'A' + 10;
    return -1;
}

static void kv_free_all(xs_http_kv_t *kv, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        free(kv[i].key);
        free(kv[i].value);
    }
    free(kv);
}

/* Appends one key/value pair (taking ownership of both strings, freeing them on failure). */
static int kv_push(xs_http_kv_t **arr, size_t *n, size_t *cap, char *key, char *value)
{
    if (*n == *cap) {
        size_t ncap = *cap ? *cap * 2 : 8;
        xs_http_kv_t *bigger = realloc(*arr, ncap * sizeof **arr);
        if (!bigger) {
            free(key);
            free(value);
            return XS_ENOMEM;
        }
        *arr = bigger;
        *cap = ncap;
    }
    (*arr)[*n].key = key;
    (*arr)[*n].value = value;
    (*n)++;
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * Requests.
 */

void xs_http_request_free(xs_http_request_t *req)
{
    if (!req)
        return;
    free(req->target);
    free(req->path);
    kv_free_all(req->query, req->n_query);
    kv_free_all(req->headers, req->n_headers);
    free(req->body);
    free(req);
}

const char *xs_http_header(const xs_http_request_t *req, const char *name)
{
    if (!req || !name)
        return NULL;
    for (size_t i = 0; i < req->n_headers; i++) {
        if (strcasecmp(req->headers[i].key, name) == 0)
            return req->headers[i].value;
    }
    return NULL;
}

const char *xs_http_query(const xs_http_request_t *req, const char *key)
{
    if (!req || !key)
        return NULL;
    for (size_t i = 0; i < req->n_query; i++) {
        if (strcmp(req->query[i].key, key) == 0)
            return req->query[i].value;
    }
    return NULL;
}

/*
 * Decodes one query component (text[0..n)): '+' is a space, %XX a byte. `base` is the
 * offset of text inside the query, for the error message.
 */
static int query_decode(const char *text, size_t n, size_t base, char **out, xs_error_t *err)
{
    char *d = malloc(n + 1);
    if (!d)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    size_t len = 0;
    for (size_t i = 0; i < n; i++) {
        int ch = (unsigned char)text[i];
        if (ch == '+') {
            ch = ' ';
        } else if (ch == '%') {
            int hi = i + 1 < n ? hex_value((unsigned char)text[i + 1]) : -1;
            int lo = i + 2 < n ? hex_value((unsigned char)text[i + 2]) : -1;
            if (hi < 0 || lo < 0) {
                free(d);
                return xs_error_set(err, XS_EINVALID_FIELD, "query",
                                    "malformed percent-escape at byte %zu of the query", base + i);
            }
            ch = hi * 16 + lo;
            i += 2;
            if (ch == 0) {
                free(d);
                return xs_error_set(err, XS_EINVALID_FIELD, "query",
                                    "%%00 at byte %zu of the query: NUL is not allowed",
                                    base + i - 2);
            }
        }
        d[len++] = (char)ch;
    }
    d[len] = '\0';
    *out = d;
    return 0;
}

/* Splits "a=1&b=2&a=3" into decoded pairs; empty pieces ("&&") are skipped. */
static int query_parse(xs_http_request_t *req, const char *q, size_t n, xs_error_t *err)
{
    size_t cap = 0, i = 0;
    while (i < n) {
        size_t end = i;
        while (end < n && q[end] != '&')
            end++;
        if (end > i) {
            size_t eq = i;
            while (eq < end && q[eq] != '=')
                eq++;
            char *key = NULL, *value = NULL;
            int rc = query_decode(q + i, eq - i, i, &key, err);
            if (rc)
                return rc;
            size_t vstart = eq < end ? eq + 1 : end;
            if ((rc = query_decode(q + vstart, end - vstart, vstart, &value, err))) {
                free(key);
                return rc;
            }
            if ((rc = kv_push(&req->query, &req->n_query, &cap, key, value)))
                return xs_error_set(err, rc, NULL, "out of memory");
        }
        i = end + 1;
    }
    return 0;
}

/* Fills req->path and req->query from req->target (see http.h for the three target forms). */
static int target_split(xs_http_request_t *req, xs_error_t *err)
{
    const char *t = req->target;
    size_t path_start = 0, path_end;

    if (t[0] != '/') {
        const char *scheme_end = strstr(t, "://");
        if (!scheme_end) {
            /* Authority form (CONNECT) or "*": no path to speak of; the router refuses it. */
            req->path = strdup(t);
            return req->path ? 0 : xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        }
        path_start = (size_t)(scheme_end - t) + 3;
        path_start += strcspn(t + path_start, "/?#");
    }
    path_end = path_start + strcspn(t + path_start, "?#");
    if (path_end == path_start)
        req->path = strdup("/"); /* "http://host" and "http://host?x" mean the root */
    else
        req->path = dup_n(t + path_start, path_end - path_start);
    if (!req->path)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");

    if (t[path_end] == '?') {
        const char *q = t + path_end + 1;
        return query_parse(req, q, strcspn(q, "#"), err);
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * The connection: http-parser callbacks.
 */

static xs_http_conn_t *conn_of(http_parser *p)
{
    return p->data;
}

/* Records an error from inside a callback and returns the value that stops the parser. */
__attribute__((format(printf, 4, 5))) static int cb_fail(xs_http_conn_t *c, int code,
                                                         const char *field, const char *fmt, ...)
{
    char msg[XS_ERROR_MESSAGE_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (!c->cb_code) {
        c->cb_code = code;
        xs_error_set(&c->cb_err, code, field, "%s", msg);
    }
    return -1;
}

static int on_message_begin(http_parser *p)
{
    xs_http_conn_t *c = conn_of(p);
    if (!c->req && !(c->req = calloc(1, sizeof *c->req)))
        return cb_fail(c, XS_ENOMEM, NULL, "out of memory");
    return 0;
}

static int on_url(http_parser *p, const char *at, size_t len)
{
    xs_http_conn_t *c = conn_of(p);
    if (xs_buf_append(&c->url, at, len))
        return cb_fail(c, XS_ENOMEM, NULL, "out of memory");
    return 0;
}

/* Moves the header being assembled into the list. */
static int header_push(xs_http_conn_t *c)
{
    /* http-parser drops leading blanks of a value but passes trailing ones on. */
    size_t vlen = c->value.len;
    while (vlen > 0 && (c->value.data[vlen - 1] == ' ' || c->value.data[vlen - 1] == '\t'))
        vlen--;
    char *key = dup_n(c->field.data ? c->field.data : "", c->field.len);
    char *value = dup_n(c->value.data ? c->value.data : "", vlen);
    if (!key || !value) {
        free(key);
        free(value);
        return cb_fail(c, XS_ENOMEM, NULL, "out of memory");
    }
    if (kv_push(&c->headers, &c->n_headers, &c->cap_headers, key, value))
        return cb_fail(c, XS_ENOMEM, NULL, "out of memory");
    xs_buf_reset(&c->field);
    xs_buf_reset(&c->value);
    c->have_header = false;
    c->in_header_value = false;
    return 0;
}

/* Trailer fields after a chunked body are counted against the header limit and dropped. */
static int trailer_bytes(xs_http_conn_t *c, size_t len)
{
    c->trailer_bytes += len;
    if (c->trailer_bytes > c->limits.max_header_bytes)
        return cb_fail(c, XS_ETOO_LARGE, "headers", "the trailers exceed %zu bytes",
                       c->limits.max_header_bytes);
    return 0;
}

/*
 * A field name may arrive in several pieces (one per execute call it spans); a new header
 * starts when a name piece follows a value piece. http-parser always reports a value, if
 * only as an empty piece, so "A:\r\nB: 1" cannot merge into one name "AB".
 */
static int on_header_field(http_parser *p, const char *at, size_t len)
{
    xs_http_conn_t *c = conn_of(p);
    if (c->headers_done)
        return trailer_bytes(c, len);
    if (c->in_header_value && header_push(c))
        return -1;
    if (!c->have_header) {
        if (c->n_headers >= c->limits.max_headers)
            return cb_fail(c, XS_ETOO_LARGE, "headers", "more than %zu header fields",
                           c->limits.max_headers);
        c->have_header = true;
    }
    if (xs_buf_append(&c->field, at, len))
        return cb_fail(c, XS_ENOMEM, NULL, "out of memory");
    return 0;
}

static int on_header_value(http_parser *p, const char *at, size_t len)
{
    xs_http_conn_t *c = conn_of(p);
    if (c->headers_done)
        return trailer_bytes(c, len);
    c->in_header_value = true;
    if (xs_buf_append(&c->value, at, len))
        return cb_fail(c, XS_ENOMEM, NULL, "out of memory");
    return 0;
}

static xs_http_method_t method_of(unsigned m)
{
    switch (m) {
    case HTTP_GET:
        return XS_HTTP_GET;
    case HTTP_HEAD:
        return XS_HTTP_HEAD;
    case HTTP_POST:
        return XS_HTTP_POST;
    case HTTP_PUT:
        return XS_HTTP_PUT;
    case HTTP_DELETE:
        return XS_HTTP_DELETE;
    case HTTP_PATCH:
        return XS_HTTP_PATCH;
    case HTTP_OPTIONS:
        return XS_HTTP_OPTIONS;
    default:
        return XS_HTTP_OTHER;
    }
}

static int on_headers_complete(http_parser *p)
{
    xs_http_conn_t *c = conn_of(p);
    xs_http_request_t *req = c->req;

    if (c->have_header && header_push(c))
        return -1;
    req->headers = c->headers;
    req->n_headers = c->n_headers;
    c->headers = NULL;
    c->n_headers = c->cap_headers = 0;

    req->http_major = p->http_major;
    req->http_minor = p->http_minor;
    req->method = method_of(p->method);
    req->method_name = http_method_str((enum http_method)p->method);
    if (p->http_major != 1)
        return cb_fail(c, XS_EUNSUPPORTED, "request_line",
                       "HTTP/%d.%d is not supported; use HTTP/1.1", p->http_major, p->http_minor);

    req->target = dup_n(c->url.data ? c->url.data : "", c->url.len);
    if (!req->target)
        return cb_fail(c, XS_ENOMEM, NULL, "out of memory");
    xs_error_t err = {0};
    if (target_split(req, &err)) {
        c->cb_code = err.code;
        c->cb_err = err;
        return -1;
    }

    req->chunked = (p->flags & F_CHUNKED) != 0;
    /* A tunnel (CONNECT) is not something this server offers; the request is answered (with
     * an error, by the router) and the connection closed. An Upgrade header is ignored: the
     * client then simply goes on speaking HTTP/1.1. */
    req->keep_alive = http_should_keep_alive(p) && p->method != HTTP_CONNECT;

    /* Without Content-Length, http-parser leaves content_length at its "unset" value. */
    if (!req->chunked && p->content_length != UINT64_MAX &&
        p->content_length > c->limits.max_body_bytes)
        return cb_fail(c, XS_ETOO_LARGE, "body",
                       "Content-Length %llu exceeds the limit of %zu bytes",
                       (unsigned long long)p->content_length, c->limits.max_body_bytes);

    const char *expect = xs_http_header(req, "expect");
    bool has_body = req->chunked || (p->content_length != UINT64_MAX && p->content_length > 0);
    c->continue_pending =
        expect && strcasecmp(expect, "100-continue") == 0 && p->http_minor >= 1 && has_body;
    c->headers_done = true;
    return 0;
}

static int on_chunk_header(http_parser *p)
{
    xs_http_conn_t *c = conn_of(p);
    /* content_length holds the size of the chunk that follows. */
    if (p->content_length > c->limits.max_body_bytes - c->body.len)
        return cb_fail(c, XS_ETOO_LARGE, "body", "the chunked body exceeds the limit of %zu bytes",
                       c->limits.max_body_bytes);
    return 0;
}

static int on_body(http_parser *p, const char *at, size_t len)
{
    xs_http_conn_t *c = conn_of(p);
    if (len > c->limits.max_body_bytes - c->body.len)
        return cb_fail(c, XS_ETOO_LARGE, "body", "the body exceeds the limit of %zu bytes",
                       c->limits.max_body_bytes);
    if (xs_buf_append(&c->body, at, len))
        return cb_fail(c, XS_ENOMEM, NULL, "out of memory");
    return 0;
}

static int on_message_complete(http_parser *p)
{
    xs_http_conn_t *c = conn_of(p);
    c->message_done = true;
    http_parser_pause(p, 1);
    return 0;
}

static const http_parser_settings parser_settings = {
    .on_message_begin = on_message_begin,
    .on_url = on_url,
    .on_header_field = on_header_field,
    .on_header_value = on_header_value,
    .on_headers_complete = on_headers_complete,
    .on_body = on_body,
    .on_message_complete = on_message_complete,
    .on_chunk_header = on_chunk_header,
};

/* ------------------------------------------------------------------------------------------
 * The connection: feeding.
 */

void xs_http_limits_default(xs_http_limits_t *l)
{
    l->max_header_bytes = XS_HTTP_DEFAULT_MAX_HEADER_BYTES;
    l->max_headers = XS_HTTP_DEFAULT_MAX_HEADERS;
    l->max_body_bytes = XS_HTTP_DEFAULT_MAX_BODY_BYTES;
}

/* Forgets everything about the request in progress; limits and phase stay. */
static void conn_reset_message(xs_http_conn_t *c)
{
    http_parser_init(&c->parser, HTTP_REQUEST);
    c->parser.data = c;
    c->msg_bytes = c->header_bytes = c->body_wire = c->trailer_bytes = 0;
    c->line_started = c->line_done = false;
    c->headers_done = c->message_done = c->continue_pending = false;
    c->in_header_value = c->have_header = false;
    c->cb_code = 0;
    xs_error_clear(&c->cb_err);
    xs_buf_free(&c->url);
    xs_buf_free(&c->field);
    xs_buf_free(&c->value);
    xs_buf_free(&c->body);
    kv_free_all(c->headers, c->n_headers);
    c->headers = NULL;
    c->n_headers = c->cap_headers = 0;
    xs_http_request_free(c->req);
    c->req = NULL;
}

void xs_http_conn_init(xs_http_conn_t *c, const xs_http_limits_t *limits)
{
    memset(c, 0, sizeof *c);
    xs_http_limits_default(&c->limits);
    if (limits) {
        if (limits->max_header_bytes)
            c->limits.max_header_bytes = limits->max_header_bytes;
        if (limits->max_headers)
            c->limits.max_headers = limits->max_headers;
        if (limits->max_body_bytes)
            c->limits.max_body_bytes = limits->max_body_bytes;
    }
    c->phase = XS_HTTP_IDLE;
    conn_reset_message(c);
}

void xs_http_conn_close(xs_http_conn_t *c)
{
    if (!c)
        return;
    conn_reset_message(c);
}

xs_http_phase_t xs_http_conn_phase(const xs_http_conn_t *c)
{
    if (c->phase == XS_HTTP_FAILED || c->phase == XS_HTTP_DONE)
        return c->phase;
    if (c->headers_done)
        return XS_HTTP_BODY;
    return c->msg_bytes > 0 ? XS_HTTP_HEADERS : XS_HTTP_IDLE;
}

bool xs_http_conn_take_continue(xs_http_conn_t *c)
{
    bool pending = c->continue_pending && c->phase != XS_HTTP_FAILED;
    c->continue_pending = false;
    return pending;
}

/* Which part of the request the parser was in, for the field of an error. */
static const char *conn_part(const xs_http_conn_t *c)
{
    if (c->headers_done)
        return "body";
    return c->line_done ? "headers" : "request_line";
}

/* Puts the connection in the failed state with the given error and returns its code. */
static int conn_fail(xs_http_conn_t *c, xs_error_t *err, const xs_error_t *e)
{
    c->failure = *e;
    c->phase = XS_HTTP_FAILED;
    conn_reset_message(c);
    if (err && err->code == 0)
        *err = *e;
    return e->code;
}

__attribute__((format(printf, 5, 6))) static int
conn_failf(xs_http_conn_t *c, xs_error_t *err, int code, const char *field, const char *fmt, ...)
{
    char msg[XS_ERROR_MESSAGE_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    xs_error_t e = {0};
    xs_error_set(&e, code, field, "%s", msg);
    return conn_fail(c, err, &e);
}

/* Notes where the request line ends in bytes the parser consumed (the empty lines
 * http-parser skips before a request do not end it). */
static void conn_track_line(xs_http_conn_t *c, const char *p, size_t n)
{
    for (size_t i = 0; i < n && !c->line_done; i++) {
        if (p[i] != '\r' && p[i] != '\n')
            c->line_started = true;
        else if (p[i] == '\n' && c->line_started)
            c->line_done = true;
    }
}

/* Translates a parser error; `at` is the offending byte, or NULL when none is known. */
static int conn_parse_error(xs_http_conn_t *c, enum http_errno e, const char *at, xs_error_t *err)
{
    if (c->cb_code) {
        xs_error_t copy = c->cb_err;
        return conn_fail(c, err, &copy);
    }
    if (e == HPE_HEADER_OVERFLOW)
        return conn_failf(c, err, XS_ETOO_LARGE, "headers",
                          "the request line and headers exceed http-parser's limit of %d bytes",
                          HTTP_MAX_HEADER_SIZE);
    /* http-parser reports a number too big for 64 bits as a bad character: the digit that
     * would overflow. That is an absurd size, not a malformed request. */
    if (e == HPE_INVALID_CONTENT_LENGTH && at && isxdigit((unsigned char)*at) &&
        (c->headers_done || isdigit((unsigned char)*at)))
        return conn_failf(c, err, XS_ETOO_LARGE, "body",
                          "%s at byte %zu is larger than the limit of %zu bytes",
                          c->headers_done ? "a chunk size" : "Content-Length", c->msg_bytes,
                          c->limits.max_body_bytes);
    return conn_failf(c, err, XS_EINVALID_FIELD, conn_part(c),
                      "malformed request at byte %zu: %s (%s)", c->msg_bytes,
                      http_errno_description(e), http_errno_name(e));
}

/* Hands the finished request over and gets ready for the next one. */
static xs_http_request_t *conn_finish(xs_http_conn_t *c)
{
    xs_http_request_t *req = c->req;
    req->body_len = c->body.len;
    req->body = xs_buf_steal(&c->body);
    if (!req->body)
        return NULL;
    c->req = NULL;
    c->phase = req->keep_alive ? XS_HTTP_IDLE : XS_HTTP_DONE;
    conn_reset_message(c);
    return req;
}

int xs_http_feed(xs_http_conn_t *c, const char *data, size_t len, size_t *consumed,
                 xs_http_request_t **req_out, xs_error_t *err)
{
    *consumed = 0;
    *req_out = NULL;
    c->parser.data = c; /* the caller may have moved the struct since the last call */

    if (c->phase == XS_HTTP_FAILED) {
        if (err && err->code == 0)
            *err = c->failure;
        return c->failure.code;
    }
    size_t off = 0;
    if (c->phase == XS_HTTP_DONE) {
        /* Blank lines after a final request are tolerated (some clients end a body with an
         * extra CRLF); anything else is a request the client was told would not be read. */
        while (off < len && (data[off] == '\r' || data[off] == '\n'))
            off++;
        *consumed = off;
        if (off == len)
            return 0;
        return conn_failf(c, err, XS_EINVALID_FIELD, "request_line",
                          "data after a request that closed the connection");
    }

    while (off < len) {
        size_t n = len - off;
        bool in_head = !c->headers_done, nul_stop = false;
        if (in_head) {
            size_t budget = c->limits.max_header_bytes - c->header_bytes;
            if (n > budget)
                n = budget;
            const char *nul = memchr(data + off, '\0', n);
            if (nul) {
                n = (size_t)(nul - (data + off));
                nul_stop = true;
            }
        }

        size_t got = n ? http_parser_execute(&c->parser, &parser_settings, data + off, n) : 0;
        enum http_errno e = HTTP_PARSER_ERRNO(&c->parser);
        if (in_head)
            conn_track_line(c, data + off, got);
        if (in_head && !c->headers_done)
            c->header_bytes += got;
        else if (!in_head)
            c->body_wire += got;
        c->msg_bytes += got;
        off += got;
        *consumed = off; /* on an error too: how far the parser got */

        if (e == HPE_PAUSED && c->message_done) {
            xs_http_request_t *req = conn_finish(c);
            if (!req)
                return conn_failf(c, err, XS_ENOMEM, NULL, "out of memory");
            *consumed = off;
            *req_out = req;
            return 0;
        }
        if (e != HPE_OK)
            return conn_parse_error(c, e, off < len ? data + off : NULL, err);
        if (!c->headers_done) {
            if (nul_stop && got == n)
                return conn_failf(c, err, XS_EINVALID_FIELD, conn_part(c),
                                  "NUL byte at byte %zu of the request", c->msg_bytes);
            if (c->header_bytes >= c->limits.max_header_bytes)
                return conn_failf(c, err, XS_ETOO_LARGE, "headers",
                                  "the request line and headers exceed %zu bytes",
                                  c->limits.max_header_bytes);
        } else if (c->body_wire > c->limits.max_body_bytes + HTTP_FRAMING_SLACK &&
                   c->body_wire - c->body.len > HTTP_FRAMING_SLACK) {
            return conn_failf(c, err, XS_ETOO_LARGE, "body",
                              "chunk framing exceeds the limit of %zu bytes",
                              c->limits.max_body_bytes + HTTP_FRAMING_SLACK);
        }
        if (got < n)
            return conn_failf(c, err, XS_EINTERNAL, NULL,
                              "http-parser stopped at byte %zu without an error", c->msg_bytes);
    }
    *consumed = len;
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * Paths and routes.
 */

int xs_http_path_split(const char *raw_path, char segments[][XS_HTTP_SEGMENT_MAX], int max_segments,
                       int *n_out, xs_error_t *err)
{
    if (n_out)
        *n_out = 0;
    if (!raw_path || raw_path[0] != '/')
        return xs_error_set(err, XS_ENOT_FOUND, "path", "must start with \"/\"");
    if (raw_path[1] == '\0')
        return 0;

    int n = 0;
    const char *p = raw_path + 1;
    for (;;) {
        size_t raw_len = strcspn(p, "/");
        int shown = raw_len > 64 ? 64 : (int)raw_len;
        if (raw_len == 0)
            return xs_error_set(err, XS_ENOT_FOUND, "path", "segment %d is empty", n + 1);
        if (n >= max_segments)
            return xs_error_set(err, XS_ENOT_FOUND, "path", "has more than %d segments",
                                max_segments);

        char seg[XS_HTTP_SEGMENT_MAX];
        size_t dlen = 0;
        for (size_t i = 0; i < raw_len; i++) {
            int ch = (unsigned char)p[i];
            if (ch == '%') {
                /* A hex digit is never '/' or NUL, so both reads stay inside the segment. */
                int hi = hex_value((unsigned char)p[i + 1]);
                int lo = hi < 0 ? -1 : hex_value((unsigned char)p[i + 2]);
                if (lo < 0)
                    return xs_error_set(err, XS_EINVALID_FIELD, "path",
                                        "segment %d (\"%.*s\") has a malformed percent-escape",
                                        n + 1, shown, p);
                ch = hi * 16 + lo;
                i += 2;
            }
            if (ch == '\0')
                return xs_error_set(err, XS_ENOT_FOUND, "path",
                                    "segment %d (\"%.*s\") contains NUL after decoding", n + 1,
                                    shown, p);
            if (ch == '/')
                return xs_error_set(err, XS_ENOT_FOUND, "path",
                                    "segment %d (\"%.*s\") contains \"/\" after decoding", n + 1,
                                    shown, p);
            if (dlen + 1 >= sizeof seg)
                return xs_error_set(err, XS_ENOT_FOUND, "path",
                                    "segment %d is longer than %d bytes", n + 1,
                                    XS_HTTP_SEGMENT_MAX - 1);
            seg[dlen++] = (char)ch;
        }
        seg[dlen] = '\0';
        if (strcmp(seg, ".") == 0 || strcmp(seg, "..") == 0)
            return xs_error_set(err, XS_ENOT_FOUND, "path",
                                "segment %d (\"%.*s\") is \"%s\" after decoding", n + 1, shown, p,
                                seg);
        if (segments)
            memcpy(segments[n], seg, dlen + 1);
        n++;
        if (p[raw_len] == '\0')
            break;
        p += raw_len + 1;
    }
    if (n_out)
        *n_out = n;
    return 0;
}

bool xs_route_match(const char *pattern, const char *path, char captures[][XS_HTTP_SEGMENT_MAX],
                    int *n)
{
    char segs[XS_HTTP_SEGMENTS_MAX][XS_HTTP_SEGMENT_MAX];
    char caps[XS_ROUTE_MAX_CAPTURES][XS_HTTP_SEGMENT_MAX];
    int ns = 0, nc = 0, i = 0;

    if (n)
        *n = 0;
    if (!pattern || pattern[0] != '/')
        return false;
    if (xs_http_path_split(path, segs, XS_HTTP_SEGMENTS_MAX, &ns, NULL))
        return false;

    const char *p = pattern + 1;
    while (*p) {
        size_t l = strcspn(p, "/");
        if (i >= ns)
            return false;
        if (l >= 2 && p[0] == '{' && p[l - 1] == '}') {
            if (nc >= XS_ROUTE_MAX_CAPTURES)
                return false;
            memcpy(caps[nc], segs[i], sizeof caps[nc]);
            nc++;
        } else if (strlen(segs[i]) != l || memcmp(segs[i], p, l) != 0) {
            return false;
        }
        i++;
        p += l;
        if (*p == '/')
            p++;
    }
    if (i != ns)
        return false;
    for (int k = 0; k < nc && captures; k++)
        memcpy(captures[k], caps[k], sizeof caps[k]);
    if (n)
        *n = nc;
    return true;
}

/* ------------------------------------------------------------------------------------------
 * Responses.
 */

/* Reason phrases (RFC 9110 wording) of the statuses a server like this one sends. */
static const struct status_reason {
    int status;
    const char *reason;
} status_reasons[] = {
    {100, "Continue"},
    {101, "Switching Protocols"},
    {200, "OK"},
    {201, "Created"},
    {202, "Accepted"},
    {204, "No Content"},
    {206, "Partial Content"},
    {301, "Moved Permanently"},
    {302, "Found"},
    {303, "See Other"},
    {304, "Not Modified"},
    {307, "Temporary Redirect"},
    {308, "Permanent Redirect"},
    {400, "Bad Request"},
    {401, "Unauthorized"},
    {403, "Forbidden"},
    {404, "Not Found"},
    {405, "Method Not Allowed"},
    {406, "Not Acceptable"},
    {408, "Request Timeout"},
    {409, "Conflict"},
    {410, "Gone"},
    {411, "Length Required"},
    {412, "Precondition Failed"},
    {413, "Content Too Large"},
    {414, "URI Too Long"},
    {415, "Unsupported Media Type"},
    {416, "Range Not Satisfiable"},
    {417, "Expectation Failed"},
    {422, "Unprocessable Content"},
    {426, "Upgrade Required"},
    {429, "Too Many Requests"},
    {431, "Request Header Fields Too Large"},
    {500, "Internal Server Error"},
    {501, "Not Implemented"},
    {502, "Bad Gateway"},
    {503, "Service Unavailable"},
    {504, "Gateway Timeout"},
    {505, "HTTP Version Not Supported"},
    {507, "Insufficient Storage"},
};

const char *xs_http_status_reason(int status)
{
    for (size_t i = 0; i < sizeof status_reasons / sizeof status_reasons[0]; i++) {
        if (status_reasons[i].status == status)
            return status_reasons[i].reason;
    }
    return "Unknown";
}

void xs_http_date(char buf[32], long long t)
{
    /* Spelled out rather than strftime'd: %a and %b follow the locale, and HTTP dates are
     * always English. */
    static const char days[7][4] = {"Sun", "Mon", "Tue", "Wed", "Thu", "Fri", "Sat"};
    static const char months[12][4] = {"Jan", "Feb", "Mar", "Apr", "May", "Jun",
                                       "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"};
    time_t tt = (time_t)t;
    struct tm tm;
    if (!gmtime_r(&tt, &tm) || tm.tm_year + 1900 > 9999 || tm.tm_year + 1900 < 0) {
        snprintf(buf, 32, "Thu, 01 Jan 1970 00:00:00 GMT");
        return;
    }
    /* The unsigned remainders only tell the compiler how wide each field can get. */
    snprintf(buf, 32, "%s, %02u %s %04u %02u:%02u:%02u GMT", days[(unsigned)tm.tm_wday % 7u],
             (unsigned)tm.tm_mday % 100u, months[(unsigned)tm.tm_mon % 12u],
             (unsigned)(tm.tm_year + 1900) % 10000u, (unsigned)tm.tm_hour % 100u,
             (unsigned)tm.tm_min % 100u, (unsigned)tm.tm_sec % 100u);
}

/* True when s is a sequence of "Name: value" lines that each end in CRLF, with no CR or LF
 * anywhere else and no empty line (the final CRLF may be missing; *needs_crlf then says so). */
static bool headers_ok(const char *s, bool *needs_crlf)
{
    *needs_crlf = false;
    const char *p = s;
    while (*p) {
        size_t n = strcspn(p, "\r\n");
        if (n == 0 || !memchr(p, ':', n))
            return false;
        p += n;
        if (*p == '\0') {
            *needs_crlf = true;
            break;
        }
        if (p[0] != '\r' || p[1] != '\n')
            return false;
        p += 2;
    }
    return true;
}

/* The head of a response; chunked selects Transfer-Encoding over Content-Length. */
static int response_head(xs_buf_t *out, int status, const char *content_type, bool chunked,
                         size_t len, bool keep_alive, const char *extra_headers)
{
    bool needs_crlf = false;
    if (status < 100 || status > 999)
        return XS_EINTERNAL;
    if (extra_headers && !headers_ok(extra_headers, &needs_crlf))
        return XS_EINTERNAL;
    if (content_type && strpbrk(content_type, "\r\n"))
        return XS_EINTERNAL;
    bool no_body = status < 200 || status == 204 || status == 304;
    if (no_body && len > 0)
        return XS_EINTERNAL;

    char date[32];
    xs_http_date(date, (long long)time(NULL));
    size_t mark = out->len;
    int rc = xs_buf_printf(
        out, "HTTP/1.1 %d %s\r\nDate: %s\r\nServer: xsfarm\r\nConnection: %s\r\n", status,
        xs_http_status_reason(status), date, keep_alive ? "keep-alive" : "close");
    if (!rc && content_type)
        rc = xs_buf_printf(out, "Content-Type: %s\r\n", content_type);
    if (!rc && chunked)
        rc = xs_buf_append_str(out, "Transfer-Encoding: chunked\r\n");
    else if (!rc && !no_body)
        rc = xs_buf_printf(out, "Content-Length: %zu\r\n", len);
    if (!rc && extra_headers)
        rc = xs_buf_append_str(out, extra_headers);
    if (!rc && needs_crlf)
        rc = xs_buf_append_str(out, "\r\n");
    if (!rc)
        rc = xs_buf_append_str(out, "\r\n");
    if (rc) {
        out->len = mark; /* never leave half a response in the buffer */
        if (out->data)
            out->data[mark] = '\0';
    }
    return rc;
}

int xs_http_response(xs_buf_t *out, int status, const char *content_type, const char *body,
                     size_t len, bool keep_alive, const char *extra_headers)
{
    size_t mark = out->len;
    int rc = response_head(out, status, content_type, false, len, keep_alive, extra_headers);
    if (rc)
        return rc;
    if (len && (rc = xs_buf_append(out, body, len))) {
        out->len = mark;
        out->data[mark] = '\0';
    }
    return rc;
}

int xs_http_chunked_head(xs_buf_t *out, int status, const char *content_type, bool keep_alive,
                         const char *extra_headers)
{
    return response_head(out, status, content_type, true, 0, keep_alive, extra_headers);
}

int xs_http_chunk(xs_buf_t *out, const void *data, size_t len)
{
    if (len == 0)
        return 0;
    size_t mark = out->len;
    int rc = xs_buf_printf(out, "%zx\r\n", len);
    if (!rc)
        rc = xs_buf_append(out, data, len);
    if (!rc)
        rc = xs_buf_append(out, "\r\n", 2);
    if (rc && out->data) {
        out->len = mark;
        out->data[mark] = '\0';
    }
    return rc;
}

int xs_http_chunk_end(xs_buf_t *out)
{
    return xs_buf_append(out, "0\r\n\r\n", 5);
}

/* ------------------------------------------------------------------------------------------
 * Error bodies.
 */

/* The wire name of one of our codes; anything outside the table is an internal error. */
static const char *wire_code(int code)
{
    switch (code) {
#define XS_WIRE_CASE(name, off, wire, http, msg)                                                   \
    case XS_E##name:                                                                               \
        return wire;
        XS_ERR_MAP(XS_WIRE_CASE)
#undef XS_WIRE_CASE
    default:
        return "internal";
    }
}

/* Length of the valid UTF-8 sequence at s (1..4), or 0 when it is not one. */
static size_t utf8_len(const unsigned char *s)
{
    unsigned c = s[0];
    if (c < 0x80)
        return 1;
    size_t n;
    unsigned lo = 0x80, hi = 0xBF;
    if (c >= 0xC2 && c <= 0xDF) {
        n = 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
        n = 3;
        if (c == 0xE0)
            lo = 0xA0; /* no overlong forms */
        if (c == 0xED)
            hi = 0x9F; /* no UTF-16 surrogates */
    } else if (c >= 0xF0 && c <= 0xF4) {
        n = 4;
        if (c == 0xF0)
            lo = 0x90;
        if (c == 0xF4)
            hi = 0x8F; /* nothing above U+10FFFF */
    } else {
        return 0;
    }
    if (s[1] < lo || s[1] > hi)
        return 0;
    for (size_t i = 2; i < n; i++) {
        if (s[i] < 0x80 || s[i] > 0xBF)
            return 0;
    }
    return n;
}

/* Appends s as a JSON string literal. */
static int json_string(xs_buf_t *out, const char *s)
{
    int rc = xs_buf_append(out, "\"", 1);
    const unsigned char *p = (const unsigned char *)s;
    while (!rc && *p) {
        unsigned c = *p;
        if (c == '"' || c == '\\') {
            char esc[2] = {'\\', (char)c};
            rc = xs_buf_append(out, esc, 2);
            p++;
        } else if (c < 0x20 || c == 0x7f) {
            switch (c) {
            case '\n':
                rc = xs_buf_append(out, "\\n", 2);
                break;
            case '\r':
                rc = xs_buf_append(out, "\\r", 2);
                break;
            case '\t':
                rc = xs_buf_append(out, "\\t", 2);
                break;
            case '\b':
                rc = xs_buf_append(out, "\\b", 2);
                break;
            case '\f':
                rc = xs_buf_append(out, "\\f", 2);
                break;
            default:
                rc = xs_buf_printf(out, "\\u%04x", c);
                break;
            }
            p++;
        } else {
            size_t n = utf8_len(p);
            if (n) {
                rc = xs_buf_append(out, p, n);
                p += n;
            } else {
                rc = xs_buf_append(out, "\xEF\xBF\xBD", 3); /* U+FFFD for a broken byte */
                p++;
            }
        }
    }
    if (!rc)
        rc = xs_buf_append(out, "\"", 1);
    return rc;
}

int xs_http_error_json(xs_buf_t *out, const xs_error_t *err)
{
    int code = err && err->code ? err->code : XS_EINTERNAL;
    const char *message = err && err->message[0] ? err->message : xs_strerror(code);
    size_t mark = out->len;

    int rc = xs_buf_printf(out, "{\"error\":{\"code\":\"%s\",\"message\":", wire_code(code));
    if (!rc)
        rc = json_string(out, message);
    if (!rc && err && err->field[0]) {
        rc = xs_buf_append_str(out, ",\"field\":");
        if (!rc)
            rc = json_string(out, err->field);
    }
    if (!rc)
        rc = xs_buf_append_str(out, "}}");
    if (rc && out->data) {
        out->len = mark;
        out->data[mark] = '\0';
    }
    return rc;
}
