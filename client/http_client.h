/*
 * A small blocking HTTP/1.1 client, just enough for xsclient to talk to xsd: one request per
 * connection (it sends "Connection: close"), over a Unix socket or TCP, with an idle timeout
 * on every wait. The request head and the answer's framing are proto/http_answer.h's (over
 * http-parser), so Content-Length, chunked and close-delimited bodies all work. A caller that
 * expects a long or endless body (an EXR, the event stream, `log?follow=1`) gives a callback that
 * sees the body of a 2xx answer as it arrives; any other answer is buffered so the caller can read
 * the JSON error in it.
 *
 * Every function returns 0 or a negative errno (or XSC_HTTP_EUNSAFE); nothing here prints or
 * exits.
 */
#ifndef XSC_HTTP_CLIENT_H
#define XSC_HTTP_CLIENT_H

#include <stddef.h>

#include "proto/http.h"
#include "proto/http_answer.h"

typedef enum xsc_http_kind { XSC_HTTP_UNIX, XSC_HTTP_TCP } xsc_http_kind_t;

/* A Unix socket whose folder failed the target's sockdir_rules once connected: nothing was
 * sent. Below every errno. */
#define XSC_HTTP_EUNSAFE (-100000)

/* Where the server is. label is the way users name it in messages: "unix:/run/x/xsd.sock",
 * "http://127.0.0.1:8080". */
typedef struct xsc_http_target {
    xsc_http_kind_t kind;
    char path[108]; /* XSC_HTTP_UNIX: the socket path (fits sockaddr_un.sun_path) */
    char host[256]; /* XSC_HTTP_TCP: a name or an address, IPv6 without brackets */
    char port[8];
    char label[400];
    /* XSC_HTTP_UNIX: the XS_SOCKDIR_* rules (proto/sockdir_rule.h) the socket's folder must
     * pass, checked after connecting and before sending; 0 still refuses a folder everyone
     * may write without the sticky bit. */
    unsigned sockdir_rules;
} xsc_http_target_t;

/* Parses "unix:PATH", a bare socket path that starts with '/' or '.', or
 * "http://HOST[:PORT][/]" (port 80 by default; IPv6 as [::1]). On a bad string returns
 * -EINVAL and points *why (may be NULL) at a static sentence saying what is wrong. */
int xsc_http_target_parse(const char *s, xsc_http_target_t *t, const char **why);

/* Receives the body of a 2xx answer piece by piece. Return 0 to go on; any other value stops
 * the transfer and becomes xsc_http_request's return value (use a positive value for "I have
 * what I need", a negative errno for a failure of your own). */
typedef xs_http_body_cb xsc_http_body_cb;

typedef struct xsc_http_request {
    const char *method;         /* "GET", "POST", ... */
    const char *path;           /* origin form, already percent-encoded: "/v1/jobs?state=done" */
    const char *const *headers; /* extra "Name: value" lines, NULL-terminated; may be NULL */
    const char *body;           /* may be NULL */
    size_t body_len;
    const char *content_type; /* sent when body is given; NULL for application/json */
    int timeout_ms;           /* longest silence while connecting, sending or receiving;
                                 < 0 waits for ever (a followed log may be quiet for hours) */
    xsc_http_body_cb on_body; /* NULL: the body is buffered in the response */
    void *ud;
} xsc_http_request_t;

/* Zero-initialise before xsc_http_request; release with xsc_http_response_close, also after
 * a failed request. */
typedef struct xsc_http_response {
    int status;            /* 0 until a status line arrived */
    xs_http_kv_t *headers; /* names and values as sent */
    size_t n_headers;
    char *body; /* buffered body, NUL-terminated (not counted in body_len);
                   NULL when empty or when it went to on_body */
    size_t body_len;
    int streamed;    /* 1 when the body went to on_body */
    char error[160]; /* after a failure: what went wrong, when errno alone does not
                        say it ("malformed answer: invalid chunk size") */
} xsc_http_response_t;

/* Connects, sends the request, reads the whole answer (or until on_body stops it) and closes.
 * Fails with XSC_HTTP_EUNSAFE when the Unix socket's folder fails its rules (sockdir_rules),
 * Fails with -ECONNREFUSED / -ENOENT when nothing listens, -ETIMEDOUT after timeout_ms of
 * silence, -ECONNRESET when the server hangs up mid-answer, -EPROTO for a malformed answer,
 * -EMSGSIZE for a buffered body over 256 MiB or headers over 64 KiB, -ENXIO when the host name
 * does not resolve. */
int xsc_http_request(const xsc_http_target_t *t, const xsc_http_request_t *req,
                     xsc_http_response_t *resp);

/* The first header of that name (case-insensitive), or NULL. */
const char *xsc_http_response_header(const xsc_http_response_t *resp, const char *name);

/* Frees what the response holds and zeroes it. Accepts NULL. */
void xsc_http_response_close(xsc_http_response_t *resp);

/* Appends s to out (of size cap, always NUL-terminated), percent-encoding every byte outside
 * RFC 3986's unreserved set, so a job id or a query value cannot change the URL's shape.
 * Returns 0, or -ENAMETOOLONG when it does not fit. */
int xsc_http_escape(char *out, size_t cap, const char *s);

#endif
