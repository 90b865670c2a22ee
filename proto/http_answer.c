/*
 * The client's side of HTTP/1.1 (http_answer.h): a request head out, an answer in.
 *
 * The answer's framing is http-parser's in HTTP_RESPONSE mode; the callbacks below only
 * store what it hands over, counting header bytes and buffered body bytes against their
 * limits before storing them. When the answer is complete the parser is paused, so bytes
 * after it (there should be none: we ask for Connection: close) are never read as a second
 * answer.
 */
#include "proto/http_answer.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "proto/error.h"

static int fail(xs_http_answer_t *a, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Records why the answer failed inside a callback; returns -1 so http-parser stops. */
static int fail(xs_http_answer_t *a, int code, const char *fmt, ...)
{
    a->code = code;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(a->error, sizeof a->error, fmt, ap);
    va_end(ap);
    return -1;
}

static xs_http_answer_t *answer_of(http_parser *p)
{
    return p->data;
}

/* Appends len bytes to a NUL-terminated heap string (NULL counts as empty). */
static int append(char **dst, const char *at, size_t len)
{
    size_t old = *dst ? strlen(*dst) : 0;
    char *np = realloc(*dst, old + len + 1);
    if (!np)
        return -1;
    memcpy(np + old, at, len);
    np[old + len] = '\0';
    *dst = np;
    return 0;
}

static int count_head(xs_http_answer_t *a, size_t len)
{
    a->head_bytes += len;
    if (a->head_bytes > a->max_head)
        return fail(a, XS_ETOO_LARGE, "the answer's headers exceed the limit of %zu bytes",
                    a->max_head);
    return 0;
}

static int on_header_field(http_parser *p, const char *at, size_t len)
{
    xs_http_answer_t *a = answer_of(p);
    if (count_head(a, len))
        return -1;
    if (a->in_value || a->n_headers == 0) {
        if (a->n_headers == a->cap_headers) {
            size_t cap = a->cap_headers ? a->cap_headers * 2 : 16;
            xs_http_kv_t *nh = realloc(a->headers, cap * sizeof *nh);
            if (!nh)
                return fail(a, XS_ENOMEM, "out of memory");
            a->headers = nh;
            a->cap_headers = cap;
        }
        a->headers[a->n_headers++] = (xs_http_kv_t){0};
        a->in_value = false;
    }
    if (append(&a->headers[a->n_headers - 1].key, at, len))
        return fail(a, XS_ENOMEM, "out of memory");
    return 0;
}

static int on_header_value(http_parser *p, const char *at, size_t len)
{
    xs_http_answer_t *a = answer_of(p);
    if (count_head(a, len))
        return -1;
    a->in_value = true;
    if (a->n_headers && append(&a->headers[a->n_headers - 1].value, at, len))
        return fail(a, XS_ENOMEM, "out of memory");
    return 0;
}

static int on_headers_complete(http_parser *p)
{
    xs_http_answer_t *a = answer_of(p);
    a->status = p->status_code;
    /* Only a success streams: an error's JSON body is for the caller to read. */
    a->streamed = a->on_body && p->status_code >= 200 && p->status_code < 300;
    for (size_t i = 0; i < a->n_headers; i++)
        if (!a->headers[i].value && append(&a->headers[i].value, "", 0))
            return fail(a, XS_ENOMEM, "out of memory");
    return 0;
}

static int on_body_bytes(http_parser *p, const char *at, size_t len)
{
    xs_http_answer_t *a = answer_of(p);
    if (a->streamed) {
        int rc = a->on_body(a->ud, at, len);
        if (rc) {
            a->code = rc;
            return -1;
        }
        return 0;
    }
    if (a->body.len + len > a->max_body)
        return fail(a, XS_ETOO_LARGE, "the answer's body exceeds the limit of %zu bytes",
                    a->max_body);
    if (xs_buf_append(&a->body, at, len))
        return fail(a, XS_ENOMEM, "out of memory");
    return 0;
}

static int on_message_complete(http_parser *p)
{
    xs_http_answer_t *a = answer_of(p);
    /* An interim 1xx answer (100 Continue) is not the answer; keep reading for the real one. */
    if (p->status_code >= 100 && p->status_code < 200)
        return 0;
    a->complete = true;
    http_parser_pause(p, 1);
    return 0;
}

void xs_http_answer_init(xs_http_answer_t *a, size_t max_head, size_t max_body,
                         xs_http_body_cb on_body, void *ud)
{
    memset(a, 0, sizeof *a);
    a->max_head = max_head;
    a->max_body = max_body;
    a->on_body = on_body;
    a->ud = ud;
    http_parser_settings_init(&a->settings);
    a->settings.on_header_field = on_header_field;
    a->settings.on_header_value = on_header_value;
    a->settings.on_headers_complete = on_headers_complete;
    a->settings.on_body = on_body_bytes;
    a->settings.on_message_complete = on_message_complete;
    http_parser_init(&a->parser, HTTP_RESPONSE);
    a->parser.data = a;
}

int xs_http_answer_feed(xs_http_answer_t *a, const char *data, size_t len)
{
    if (a->complete)
        return 0;
    if (a->code)
        return a->code;
    http_parser_execute(&a->parser, &a->settings, data, len);
    enum http_errno e = HTTP_PARSER_ERRNO(&a->parser);
    if (e == HPE_OK || (e == HPE_PAUSED && a->complete))
        return 0;
    if (a->code)
        return a->code;
    a->code = XS_EINVALID_FIELD;
    snprintf(a->error, sizeof a->error, "malformed answer: %s", http_errno_description(e));
    return a->code;
}

const char *xs_http_answer_header(const xs_http_answer_t *a, const char *name)
{
    for (size_t i = 0; i < a->n_headers; i++)
        if (a->headers[i].key && !strcasecmp(a->headers[i].key, name))
            return a->headers[i].value;
    return NULL;
}

void xs_http_answer_close(xs_http_answer_t *a)
{
    if (!a)
        return;
    for (size_t i = 0; i < a->n_headers; i++) {
        free(a->headers[i].key);
        free(a->headers[i].value);
    }
    free(a->headers);
    xs_buf_free(&a->body);
    a->headers = NULL;
    a->n_headers = a->cap_headers = 0;
}

/* A header line must not smuggle in another header or end the head early. */
static bool header_line_ok(const char *h)
{
    return !strpbrk(h, "\r\n") && strchr(h, ':') != NULL;
}

int xs_http_request_head(xs_buf_t *out, const char *method, const char *target, const char *host,
                         const char *const *headers, bool has_body, size_t body_len,
                         const char *content_type)
{
    if (!target || target[0] != '/' || strpbrk(target, " \r\n") || strpbrk(method, " \r\n") ||
        strpbrk(host, " \r\n"))
        return XS_EINVALID_FIELD;
    for (const char *const *h = headers; h && *h; h++)
        if (!header_line_ok(*h))
            return XS_EINVALID_FIELD;
    size_t start = out->len;
    int rc = xs_buf_printf(out,
                           "%s %s HTTP/1.1\r\nHost: %s\r\nUser-Agent: xsclient\r\nAccept: */*\r\n"
                           "Connection: close\r\n",
                           method, target, host);
    for (const char *const *h = headers; !rc && h && *h; h++)
        rc = xs_buf_printf(out, "%s\r\n", *h);
    if (!rc &&
        (has_body || !strcmp(method, "POST") || !strcmp(method, "PUT") || !strcmp(method, "PATCH")))
        rc = xs_buf_printf(out, "Content-Length: %zu\r\n", has_body ? body_len : 0);
    if (!rc && has_body)
        rc = xs_buf_printf(out, "Content-Type: %s\r\n",
                           content_type ? content_type : "application/json");
    if (!rc)
        rc = xs_buf_append(out, "\r\n", 2);
    if (rc) {
        out->len = start; /* nothing appended */
        if (out->data)
            out->data[start] = '\0';
        return XS_ENOMEM;
    }
    return 0;
}
