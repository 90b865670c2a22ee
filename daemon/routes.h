/*
 * The HTTP API of docs/API.md: one static table of {method, path pattern, handler}, and the
 * dispatcher the server calls with each request.
 *
 * Order of checks, all before any handler runs: the daemon is not shutting down (503), a TCP
 * request carries the bearer token when one is configured (401, compared in constant time),
 * the path matches a route (404) with this method (405, with Allow). Handlers then validate
 * their own inputs (ids, query parameters, bodies) and answer with the JSON error of
 * docs/API.md, the status coming from proto/error.h's table. Invariant: every request gets
 * exactly one answer, and every handler that goes asynchronous holds a reference on the
 * connection until it answers.
 */
#ifndef XS_DAEMON_ROUTES_H
#define XS_DAEMON_ROUTES_H

#include "daemon/server.h"
#include "proto/http.h"

/* The xs_server_dispatch_cb of xsd; ctx is the xs_daemon_t. */
void xs_routes_dispatch(void *ctx, xs_conn_t *conn, xs_http_request_t *req);

/* The xs_server_observe_cb: request metrics. */
void xs_routes_observe(void *ctx, const char *route, int status, double seconds);

#endif
