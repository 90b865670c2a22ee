/*
 * Images and comparisons for the web page, on top of the job files the API already serves:
 *
 *   GET /v1/jobs/{id}/maps/{name}.png   one prepass map as a PNG, name one of
 *        x      X-map (grey, 0..1)          s      saliency map (heat, 0..1)
 *        xs     XS-map (heat, 0..1)         depth  depth (grey, 0..largest finite depth)
 *        spp    samples per pixel of the result (heat, 0..max_spp; the job must be done)
 *      x, s, xs and depth come from the job's maps.exr (404 for gold jobs and before the
 *      prepass has run). The PNG is made in the thread pool with proto/exr.h + proto/png.h and
 *      kept as map-NAME.png in the job's folder until its source EXR is newer.
 *   GET /v1/compare?a=ID&b=ID           both jobs done, same film size: runs
 *      `xsworker compare A B --json --map ...` as a child (uv_spawn; a is the reference) and
 *      answers {"a", "b", "metrics": {...the worker's JSON...}, "seconds", "map": URL}
 *   GET /v1/compare/map.png?a=ID&b=ID   the LDR-ꟻLIP map of the last such comparison
 *
 * Invariants: the loop thread only validates and queues; EXR decoding, PNG encoding and the
 * metrics run in the thread pool or in the child; each request is answered exactly once.
 */
#ifndef XS_DAEMON_VIEWS_H
#define XS_DAEMON_VIEWS_H

#include <stdbool.h>

#include "proto/http.h"

struct xs_daemon;
struct xs_conn;

/* Route handlers with routes.c's signature (caps: the path's captures; for map_png the job id
 * and the file name). */
bool xs_views_map_png(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                      char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_views_compare(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                      char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_views_compare_map(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                          char caps[][XS_HTTP_SEGMENT_MAX]);

#endif
