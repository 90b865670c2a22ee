/*
 * Small answer helpers shared by the routes (routes.c, batch.c, web.c, views.c, study.c): a cJSON
 * object as the JSON answer, and a job looked up by its public id with the API's 404.
 */
#ifndef XS_DAEMON_REPLY_H
#define XS_DAEMON_REPLY_H

#include <cjson/cJSON.h>
#include <stdbool.h>
#include <stdint.h>

#include "daemon/server.h"
#include "daemon/store.h"

struct xs_daemon;

/* Answers with o (printed unformatted, then deleted; NULL answers 500 out of memory). */
void xs_reply_json(xs_conn_t *c, int status, cJSON *o);

/* The body xs_reply_json answers for o (deleted here), heap, *len bytes; NULL when out of
 * memory. Thread-pool safe, for answers built off the loop. */
char *xs_reply_json_text(cJSON *o, size_t *len);

/* The same with extra header lines ("Name: value\r\n"..., or NULL). */
void xs_reply_json_extra(xs_conn_t *c, int status, cJSON *o, const char *extra);

/* Parses a public id and reads the job; on failure answers (404 naming `field`) and returns
 * false. A job filled here is freed with xs_store_job_clear. */
bool xs_reply_get_job(struct xs_daemon *d, xs_conn_t *c, const char *text, const char *field,
                      int64_t *id, xs_store_job_t *j);

#endif
