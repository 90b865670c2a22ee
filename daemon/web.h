/*
 * The farm's web page (issue 8): xsd serves the static files of the repository's web/ folder
 * (index.html, CSS, JavaScript modules; no build step, nothing fetched at run time) and the
 * benchmark CSVs the page plots.
 *
 *   GET /                     web-root/index.html
 *   GET /web/PATH             web-root/PATH (PATH of up to 4 segments)
 *   GET /v1/bench             {"files": ["quick/curves.csv", ...]}: the *.csv under bench-dir
 *   GET /v1/bench/file?path=P that CSV (text/csv)
 *   GET /v1/events            every job's state and tile lines (one stream for the queue view)
 *
 * Token rule: the static files are answered without the bearer token (they hold no data; the
 * page itself asks the user for the token and sends it with every API call), everything under
 * /v1 keeps the API's rule. The files are read in the thread pool; the path is split and
 * decoded by proto/http.h (no "." or ".." segments, no NUL or "/" inside a segment) and then
 * confined to the root by xs_path_confine (symlinks resolved, regular files only), so nothing
 * outside web-root or bench-dir can be read. Answers carry their Content-Type, nosniff and a
 * Content-Security-Policy that lets the page talk to its own origin only.
 *
 * web-root defaults to the installed folder (DATADIR/xsfarm/web), or the source tree's web/
 * when the running xsd is the one in the build tree (meson passes both paths in). A missing
 * default folder is not an error: / then answers 404 saying where the page was looked for.
 */
#ifndef XS_DAEMON_WEB_H
#define XS_DAEMON_WEB_H

#include <stdbool.h>

#include "proto/error.h"
#include "proto/http.h"

struct xs_daemon;
struct xs_conn;

/* Config time (blocking is fine): resolves *web_root (given or default) and checks *bench_dir;
 * both become real paths. */
int xs_web_config(char **web_root, char **bench_dir, xs_error_t *err);

/* Called by the dispatcher before the token check: answers GET/HEAD of / and /web/... and
 * returns true (the request is then owned by this module), or returns false and does
 * nothing. */
bool xs_web_try(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req);

/* Route handlers with routes.c's signature, after the token check: GET /v1/bench,
 * GET /v1/bench/file, and GET /v1/events (every job's events: events.h XS_EVENTS_ALL). */
bool xs_web_bench_list(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                       char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_web_bench_file(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                       char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_web_all_events(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                       char caps[][XS_HTTP_SEGMENT_MAX]);

/* Answers with root/rel read in the thread pool (rel confined to root, Content-Type by its
 * extension, extra headers as for xs_conn_respond); takes req. Returns true (the request is
 * kept) unless it failed at once (answered, req not taken). */
bool xs_web_send_confined(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                          const char *root, const char *rel, const char *extra);

/* The Content-Type for a file name, by its extension. */
const char *xs_web_content_type(const char *name);

#endif
