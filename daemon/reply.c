/* Answer helpers (reply.h). */
#include "daemon/reply.h"

#include <stdlib.h>
#include <string.h>

#include "daemon/daemon.h"

char *xs_reply_json_text(cJSON *o, size_t *len)
{
    char *s = o ? cJSON_PrintUnformatted(o) : NULL;
    cJSON_Delete(o);
    *len = 0;
    if (!s)
        return NULL;
    size_t n = strlen(s);
    char *body = realloc(s, n + 2);
    if (body) {
        body[n++] = '\n';
        body[n] = 0;
        s = body;
    }
    *len = n;
    return s;
}

void xs_reply_json_extra(xs_conn_t *c, int status, cJSON *o, const char *extra)
{
    size_t n;
    char *s = xs_reply_json_text(o, &n);
    if (!s) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return;
    }
    xs_conn_respond(c, status, "application/json", s, n, extra);
    free(s);
}

void xs_reply_json(xs_conn_t *c, int status, cJSON *o)
{
    xs_reply_json_extra(c, status, o, NULL);
}

bool xs_reply_get_job(xs_daemon_t *d, xs_conn_t *c, const char *text, const char *field,
                      int64_t *id, xs_store_job_t *j)
{
    *j = (xs_store_job_t){0};
    if (!text || xs_store_parse_public_id(text, id)) {
        xs_conn_fail(c, XS_ENOT_FOUND, field, "no job %s (ids look like j-000017)",
                     text ? text : "(none given)");
        return false;
    }
    xs_error_t err = {0};
    if (!xs_store_job_get(d->store, *id, j, &err))
        return true;
    xs_store_job_clear(j);
    if (err.code == XS_ENOT_FOUND)
        xs_conn_fail(c, XS_ENOT_FOUND, field, "no job %s", text);
    else
        xs_conn_respond_error(c, &err);
    return false;
}
