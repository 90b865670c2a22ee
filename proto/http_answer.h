/*
 * HTTP/1.1 from the client's side: the head of a request, and the framing of the answer over
 * http-parser (Content-Length, chunked and close-delimited bodies, interim 1xx answers
 * skipped). xsclient's connection code (client/http_client.c) moves the bytes; this module
 * only turns bytes into a status, headers and a body. Pure: no sockets, no clock.
 *
 * The answer holds at most max_head bytes of headers and, unless its body is streamed,
 * max_body bytes of body: the limit is checked before the bytes that would pass it are stored.
 * A 2xx body goes to on_body as it arrives when a callback is given (an EXR, the event
 * stream, a followed log); any other body is buffered, so the caller can read the JSON error
 * in it.
 */
#ifndef XS_PROTO_HTTP_ANSWER_H
#define XS_PROTO_HTTP_ANSWER_H

#include <http_parser.h>
#include <stdbool.h>
#include <stddef.h>

#include "proto/buf.h"
#include "proto/http.h"

/* Receives a streamed body piece by piece. 0 goes on; any other value stops the answer and
 * is what xs_http_answer_feed returns. */
typedef int (*xs_http_body_cb)(void *ud, const char *data, size_t len);

/* One answer being read. Initialise with xs_http_answer_init, release with
 * xs_http_answer_close. The public fields are valid as far as the answer has come. */
typedef struct xs_http_answer {
    int status;            /* 0 until the headers are complete */
    xs_http_kv_t *headers; /* names and values as sent, in order; owned */
    size_t n_headers;
    xs_buf_t body;   /* the buffered body (body.data NULL while empty, or when streamed) */
    bool streamed;   /* the body goes to on_body */
    bool complete;   /* the whole answer has arrived */
    char error[160]; /* after a failure: what was wrong with the answer */
    /* private */
    http_parser parser;
    http_parser_settings settings;
    size_t max_head, max_body, head_bytes, cap_headers;
    bool in_value;
    int code; /* the failure a callback recorded */
    xs_http_body_cb on_body;
    void *ud;
} xs_http_answer_t;

/* on_body may be NULL (everything is buffered). */
void xs_http_answer_init(xs_http_answer_t *a, size_t max_head, size_t max_body,
                         xs_http_body_cb on_body, void *ud);

/*
 * Feeds bytes as they arrive; len 0 tells that the connection ended (which completes a
 * close-delimited body). Returns 0, with a->complete telling whether the answer is whole
 * (bytes after it are ignored); on_body's non-zero value when it stopped the answer;
 * XS_ETOO_LARGE when the headers or the buffered body pass their limit; XS_ENOMEM; or
 * XS_EINVALID_FIELD for bytes that are not an HTTP answer. On failure a->error says why
 * ("malformed answer: invalid character in chunk size header"), except for on_body's own values.
 */
int xs_http_answer_feed(xs_http_answer_t *a, const char *data, size_t len);

/* The first header called name (compared ignoring ASCII case), or NULL. */
const char *xs_http_answer_header(const xs_http_answer_t *a, const char *name);

/* Frees what the answer holds (it may be initialised again). Accepts NULL. */
void xs_http_answer_close(xs_http_answer_t *a);

/*
 * Appends a request head: "METHOD TARGET HTTP/1.1", Host (host, e.g. "localhost",
 * "127.0.0.1:8080", "[::1]:8080"), "User-Agent: xsclient", an Accept of any type,
 * "Connection: close",
 * the extra header lines (NULL-terminated "Name: value" strings, or NULL), Content-Length
 * when has_body or the method is POST, PUT or PATCH, Content-Type when has_body
 * (content_type NULL: application/json), and the empty line. Refused with XS_EINVALID_FIELD
 * (nothing appended): a target that does not start with '/' or holds a space, CR or LF; a
 * header line without ':' or with a CR or LF (it could smuggle in another header). XS_ENOMEM.
 */
int xs_http_request_head(xs_buf_t *out, const char *method, const char *target, const char *host,
                         const char *const *headers, bool has_body, size_t body_len,
                         const char *content_type);

#endif
