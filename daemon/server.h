/*
 * xsd's HTTP server: the listeners (a Unix socket, mode 0600, and optionally TCP) and the
 * connections they accept. Bytes read are framed by proto/http.h; each complete request goes
 * to one dispatch callback (routes.c), which answers through the xs_conn_* calls below, at
 * once or later (after thread-pool work), or by streaming a chunked body (events, log follow).
 *
 * Invariants. A connection answers its requests one at a time and in order: while a request
 * is being answered, pipelined bytes wait in the connection's input buffer (reading stops
 * when that holds more than a request's worth). Each connection has one timer: the header
 * timeout while a request's head arrives (a slow-loris client is answered 408 and cut off),
 * the idle timeout while a body trickles in or nothing happens between requests; no timer
 * runs while the daemon itself is answering. Bytes queued for writing are capped: a reader
 * too slow to keep up is disconnected instead of growing the daemon's memory. A connection
 * struct embeds its uv handles and is freed in the close callback, and only once no async
 * operation still holds a reference to it (xs_conn_ref), so a late answer to a closed
 * connection is dropped safely.
 */
#ifndef XS_DAEMON_SERVER_H
#define XS_DAEMON_SERVER_H

#include <stdbool.h>
#include <stddef.h>
#include <uv.h>

#include "daemon/config.h"
#include "proto/http.h"

typedef struct xs_server xs_server_t;
typedef struct xs_conn xs_conn_t;

/* Called with each complete request; the callee owns req (xs_http_request_free) and must
 * answer exactly once: xs_conn_respond*, or xs_conn_stream_begin ... xs_conn_stream_end. */
typedef void (*xs_server_dispatch_cb)(void *ctx, xs_conn_t *conn, xs_http_request_t *req);

/* Called after each answer is queued, for /metrics: the route label the dispatcher set with
 * xs_conn_set_route ("unmatched" if none), the status, and seconds since the request was
 * complete. */
typedef void (*xs_server_observe_cb)(void *ctx, const char *route, int status, double seconds);

/* Starts listening as cfg says. The Unix socket's folder is created (mode 0700) if needed; a
 * socket file left by a dead daemon is replaced, one that a live daemon answers on is an
 * error (-EADDRINUSE). */
int xs_server_start(uv_loop_t *loop, const xs_config_t *cfg, xs_server_dispatch_cb dispatch,
                    xs_server_observe_cb observe, void *ctx, xs_server_t **out, xs_error_t *err);

/* Stops accepting: closes the listeners and removes the socket file. Connections stay. */
void xs_server_stop_listening(xs_server_t *s);

/* Closes every connection (streams are ended first) and frees the server once all handles
 * are closed. NULL is fine. */
void xs_server_close(xs_server_t *s);

/* The TCP port actually bound (useful with port 0), or 0. */
int xs_server_tcp_port(const xs_server_t *s);

/* Number of open connections. */
int xs_server_connections(const xs_server_t *s);

/* --- one connection --- */

/* Did this connection come over TCP (and so needs the bearer token)? */
bool xs_conn_is_tcp(const xs_conn_t *c);

/* The route label for metrics; a static string. */
void xs_conn_set_route(xs_conn_t *c, const char *route);

/* Keeps c allocated across an async operation; xs_conn_unref releases it. */
void xs_conn_ref(xs_conn_t *c);
void xs_conn_unref(xs_conn_t *c);

/* Answers the current request. body is copied. extra_headers as for xs_http_response.
 * HEAD requests get the head only. Returns 0, or a negative code when the connection was
 * closed (the answer is dropped). */
int xs_conn_respond(xs_conn_t *c, int status, const char *content_type, const void *body,
                    size_t len, const char *extra_headers);

/* Answers with docs/API.md's JSON error, the status from the error table. */
int xs_conn_respond_error(xs_conn_t *c, const xs_error_t *err);

/* Same, from a code, field and printf message. */
int xs_conn_fail(xs_conn_t *c, int code, const char *field, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* A streamed answer: the head (chunked for HTTP/1.1, close-delimited for 1.0), then any
 * number of writes, then the end. on_close, if given, is called once if the connection closes
 * before xs_conn_stream_end (the stream's owner must then forget c). */
int xs_conn_stream_begin(xs_conn_t *c, int status, const char *content_type,
                         void (*on_close)(xs_conn_t *c, void *arg), void *arg);
int xs_conn_stream_write(xs_conn_t *c, const void *data, size_t len);
void xs_conn_stream_end(xs_conn_t *c);

#endif
