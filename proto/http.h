/*
 * HTTP/1.1 for xsd: request framing over http-parser, request-path and query decoding, route
 * matching, and response building. Pure code: bytes in, structs or bytes out, no sockets and
 * no clock other than the Date header's time(NULL).
 *
 * The daemon owns one xs_http_conn_t per connection and feeds it whatever it read. The
 * framer enforces every size limit *before* it stores the bytes that would exceed it (a
 * Content-Length or a chunk size over the body limit is refused as soon as it is known), so
 * a hostile client can make a connection hold at most about max_header_bytes plus
 * max_body_bytes. Errors carry the HTTP status to answer through the error table
 * (xs_err_http_status): XS_ETOO_LARGE (413) for limits, XS_EINVALID_FIELD (400) for a
 * malformed request (the field says which part: "request_line", "headers", "body", "query"),
 * XS_EUNSUPPORTED (400) for an HTTP major version other than 1.
 *
 * Paths are kept percent-encoded in the request; xs_http_path_split and xs_route_match decode
 * them one segment at a time, so "%2F" can never act as a separator and "%2e%2e" can never act
 * as "..".
 */
#ifndef XS_PROTO_HTTP_H
#define XS_PROTO_HTTP_H

#include <http_parser.h>
#include <stdbool.h>
#include <stddef.h>

#include "proto/buf.h"
#include "proto/error.h"

/* Defaults of xs_http_limits_t (docs/API.md "Limits"). */
#define XS_HTTP_DEFAULT_MAX_HEADER_BYTES ((size_t)64 << 10)
#define XS_HTTP_DEFAULT_MAX_HEADERS 100
#define XS_HTTP_DEFAULT_MAX_BODY_BYTES ((size_t)64 << 20)

/* Bytes of one decoded path segment or route capture, including its NUL. */
#define XS_HTTP_SEGMENT_MAX 64
/* Segments a path may have; routes have far fewer. */
#define XS_HTTP_SEGMENTS_MAX 16
/* Captures a route pattern may have; captures[] arguments need room for this many. */
#define XS_ROUTE_MAX_CAPTURES 8

typedef struct xs_http_limits {
    /* Everything before the body: request line, header lines and the empty line, counted in
     * bytes on the wire from the first byte after the previous request. Also caps the
     * trailers of a chunked body. http-parser itself stops at 80 KiB (its compiled-in
     * HTTP_MAX_HEADER_SIZE, a process-wide setting this module leaves alone), which is also
     * answered with 413, so larger values behave as 80 KiB. */
    size_t max_header_bytes;
    size_t max_headers;    /* header fields (lines) */
    size_t max_body_bytes; /* decoded body, for Content-Length and chunked bodies alike */
} xs_http_limits_t;

typedef enum xs_http_method {
    XS_HTTP_OTHER = 0, /* any other method http-parser knows; see method_name */
    XS_HTTP_GET,
    XS_HTTP_HEAD,
    XS_HTTP_POST,
    XS_HTTP_PUT,
    XS_HTTP_DELETE,
    XS_HTTP_PATCH,
    XS_HTTP_OPTIONS,
} xs_http_method_t;

/* A header field or a query parameter. Both strings are NUL-terminated and owned by the
 * request; neither contains a NUL byte (such requests are refused). */
typedef struct xs_http_kv {
    char *key;
    char *value;
} xs_http_kv_t;

/* A complete request. Owned by the caller once xs_http_feed returns it. */
typedef struct xs_http_request {
    xs_http_method_t method;
    const char *method_name; /* "GET", "MKCOL", ...: a static string */
    int http_major, http_minor;
    char *target; /* the request target exactly as sent: "/v1/jobs?state=done" */
    /* The path of the target, still percent-encoded, without query or fragment ("/v1/jobs").
     * For an absolute-form target ("http://h/v1/x") the path part; for an authority-form or
     * asterisk-form target (CONNECT host:port, OPTIONS *) the target itself. */
    char *path;
    xs_http_kv_t *query; /* decoded ('+' is a space), in order; keys may repeat */
    size_t n_query;
    xs_http_kv_t *headers; /* names as sent (compare ignoring case), values trimmed */
    size_t n_headers;
    char *body; /* decoded body; body[body_len] is an extra NUL; never NULL */
    size_t body_len;
    bool chunked;    /* the body came with Transfer-Encoding: chunked */
    bool keep_alive; /* false: answer with Connection: close, then close */
} xs_http_request_t;

typedef enum xs_http_phase {
    XS_HTTP_IDLE,    /* between requests: no byte of the next one seen yet */
    XS_HTTP_HEADERS, /* inside a request line or headers (the header timeout applies) */
    XS_HTTP_BODY,    /* headers complete, body still arriving */
    XS_HTTP_DONE,    /* the last request had keep_alive false: nothing more is accepted */
    XS_HTTP_FAILED,  /* an error was returned; every later feed returns it again */
} xs_http_phase_t;

/* Per-connection framing state. Caller-allocated; initialise with xs_http_conn_init and
 * release with xs_http_conn_close. Fields are private. */
typedef struct xs_http_conn {
    http_parser parser;
    xs_http_limits_t limits;
    xs_http_phase_t phase;
    size_t msg_bytes;    /* wire bytes of the current request so far */
    size_t header_bytes; /* wire bytes before the end of the headers */
    size_t body_wire;    /* wire bytes after the headers (chunk framing included) */
    size_t trailer_bytes;
    bool line_started, line_done; /* a request byte / the request line's LF was seen */
    bool headers_done, message_done, continue_pending, in_header_value, have_header;
    int cb_code;        /* error a callback recorded, 0 if none */
    xs_error_t cb_err;  /* and its details */
    xs_error_t failure; /* the error every feed returns once phase is XS_HTTP_FAILED */
    xs_buf_t url, field, value, body;
    xs_http_kv_t *headers;
    size_t n_headers, cap_headers;
    xs_http_request_t *req; /* being assembled */
} xs_http_conn_t;

/* Fills l with the defaults above. */
void xs_http_limits_default(xs_http_limits_t *l);

/* limits NULL, or any field of it 0: the default for that field. */
void xs_http_conn_init(xs_http_conn_t *c, const xs_http_limits_t *limits);

/* Frees whatever a partly received request holds. The connection may be initialised again. */
void xs_http_conn_close(xs_http_conn_t *c);

/*
 * Feeds bytes read from the connection.
 *   Returns 0 and *req_out NULL: every byte was consumed (*consumed == len) and more are
 *     needed (len 0 is allowed and does nothing).
 *   Returns 0 and *req_out a complete request: *consumed bytes (<= len) made up its end; the
 *     remaining len - *consumed bytes are the start of pipelined requests and must be fed
 *     again (after answering this one, to keep responses in order).
 *   Returns a negative code: the request is refused; err says why and xs_err_http_status gives
 *     the status. The message of a malformed request names the byte offset, counted from 0 at
 *     the first byte after the previous request (leading empty lines included), and http-
 *     parser's description and name of the problem:
 *     "request_line: malformed request at byte 3: invalid HTTP method (HPE_INVALID_METHOD)".
 *     *consumed tells how far the parser got; no byte past a limit was stored. The connection
 *     is then unusable (every later feed returns the same error): answer, then close.
 * After a request with keep_alive false, later feeds are refused with XS_EINVALID_FIELD
 * unless they hold only CR and LF bytes (the client sent more after asking to close).
 */
int xs_http_feed(xs_http_conn_t *c, const char *data, size_t len, size_t *consumed,
                 xs_http_request_t **req_out, xs_error_t *err);

/* Where the connection is; see xs_http_phase_t. */
xs_http_phase_t xs_http_conn_phase(const xs_http_conn_t *c);

/* True once, after the headers of an HTTP/1.1 request with "Expect: 100-continue" and an
 * acceptable body size are complete: the caller should then send
 * "HTTP/1.1 100 Continue\r\n\r\n" so that clients such as curl send the body at once. */
bool xs_http_conn_take_continue(xs_http_conn_t *c);

void xs_http_request_free(xs_http_request_t *req);

/* First header called `name` (compared ignoring ASCII case), or NULL. */
const char *xs_http_header(const xs_http_request_t *req, const char *name);

/* First query parameter called `key` (compared exactly), or NULL. */
const char *xs_http_query(const xs_http_request_t *req, const char *key);

/*
 * Splits a raw (percent-encoded) path into decoded segments. The path must start with "/";
 * "/" alone has no segments. Refused, with XS_ENOT_FOUND (404: no resource can have such a
 * name, and the answer is the same as for an unknown route) and field "path":
 *   an empty segment ("//", or a trailing "/"), a segment that is "." or ".." after decoding,
 *   a segment that contains NUL or "/" after decoding, more than max_segments segments, a
 *   segment longer than XS_HTTP_SEGMENT_MAX - 1 bytes after decoding, a path not starting
 *   with "/".
 * Refused with XS_EINVALID_FIELD (400), field "path": a "%" not followed by two hex digits.
 * segments may be NULL to only validate. *n_out (may be NULL) gets the count.
 */
int xs_http_path_split(const char *raw_path, char segments[][XS_HTTP_SEGMENT_MAX], int max_segments,
                       int *n_out, xs_error_t *err);

/*
 * Matches a raw path against a pattern such as "/v1/jobs/{id}/log": literal segments must
 * equal the decoded segment, "{name}" captures one decoded segment. Returns true on a match,
 * with the captures in order in captures[0 .. *n) (captures needs room for as many as the
 * pattern has, at most XS_ROUTE_MAX_CAPTURES). A path that xs_http_path_split refuses never
 * matches. n may be NULL.
 */
bool xs_route_match(const char *pattern, const char *path, char captures[][XS_HTTP_SEGMENT_MAX],
                    int *n);

/* Reason phrase of a status ("Not Found"); "Unknown" for statuses it does not know. */
const char *xs_http_status_reason(int status);

/* The IMF-fixdate form of t for the Date header ("Sun, 06 Nov 1994 08:49:37 GMT"). */
void xs_http_date(char buf[32], long long t);

/*
 * Appends a complete response: status line, Date, Server: xsfarm, Connection (keep-alive or
 * close), Content-Type (when content_type is not NULL), Content-Length, the extra headers,
 * the empty line and the body. extra_headers is NULL or zero or more complete header lines,
 * each ending in "\r\n" (e.g. "Location: /v1/jobs/j-000001\r\n"); a missing final "\r\n" is
 * added, and a bare CR or LF (which would let a value inject headers) is refused with
 * XS_EINTERNAL. 204 and 304 responses get no Content-Length and must have len 0.
 * Returns 0 or a negative code (XS_ENOMEM).
 */
int xs_http_response(xs_buf_t *out, int status, const char *content_type, const char *body,
                     size_t len, bool keep_alive, const char *extra_headers);

/* The head of a chunked response (Transfer-Encoding: chunked instead of Content-Length);
 * follow it with xs_http_chunk calls and one xs_http_chunk_end. Chunked responses are
 * HTTP/1.1 only: for an HTTP/1.0 client stream without a length and close instead. */
int xs_http_chunked_head(xs_buf_t *out, int status, const char *content_type, bool keep_alive,
                         const char *extra_headers);

/* One chunk. len 0 appends nothing (an empty chunk would end the body). */
int xs_http_chunk(xs_buf_t *out, const void *data, size_t len);

/* The last chunk and the empty trailer. */
int xs_http_chunk_end(xs_buf_t *out);

/*
 * Appends the error body docs/API.md specifies:
 *   {"error":{"code":"invalid_field","message":"...","field":"film.width"}}
 * code is the wire name of err->code ("internal" for codes outside the error table), message
 * is err->message (its default message when empty), and "field" is left out when err->field
 * is empty. Strings are JSON-escaped; bytes that are not valid UTF-8 become U+FFFD.
 */
int xs_http_error_json(xs_buf_t *out, const xs_error_t *err);

#endif
