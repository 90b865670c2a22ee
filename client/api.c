/*
 * One call to xsd, and what its answer means for the user: the layer between the HTTP client
 * and the commands.
 *
 * It adds the token to every request, and it is the one place that turns failures into the
 * exit codes and messages of SCENE.md: a daemon that cannot be reached (3, with how to start
 * it), the daemon's JSON error for bad input (2, its message naming the field, as in
 * "film.width: must be an integer in 1..16384, got 0"), an unknown job (2, "no such job ID"),
 * a refused operation on an existing job (1).
 */
#include "client/internal.h"

#include "proto/sockdir_rule.h"

#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>

int xsc_api_send(const xsc_ctx_t *ctx, const xsc_call_t *call, xsc_http_response_t *resp)
{
    const char *headers[2] = {ctx->auth, NULL};
    xsc_http_request_t req = {
        .method = call->method,
        .path = call->path,
        .headers = headers,
        .body = call->body,
        .body_len = call->body ? strlen(call->body) : 0,
        .timeout_ms = call->timeout_ms == 0 ? ctx->timeout_ms : call->timeout_ms,
        .on_body = call->on_body,
        .ud = call->ud,
    };
    return xsc_http_request(&ctx->target, &req, resp);
}

/* How to start a daemon that would listen where we looked. */
static void start_hint(const xsc_ctx_t *ctx, char *buf, size_t cap)
{
    const xsc_http_target_t *t = &ctx->target;
    if (t->kind == XSC_HTTP_TCP)
        snprintf(buf, cap, "xsd --listen %s%s%s:%s --token-file F", strchr(t->host, ':') ? "[" : "",
                 t->host, strchr(t->host, ':') ? "]" : "", t->port);
    else if (ctx->default_target)
        snprintf(buf, cap, "xsd");
    else
        snprintf(buf, cap, "xsd --socket %s", t->path);
}

/* Why the socket's folder was refused (XSC_HTTP_EUNSAFE): the rule is asked again, since the
 * transport says only that it failed. */
static void refuse_unsafe(const xsc_ctx_t *ctx)
{
    xs_sockdir_t sd;
    char why[PATH_MAX + 512];
    if (xs_sockdir_inspect(ctx->target.path, ctx->target.sockdir_rules, &sd) == XS_SOCKDIR_OK)
        snprintf(why, sizeof why, "its folder failed the safety check while connecting");
    else
        xs_sockdir_describe(&sd, why, sizeof why);
    xsc_say("refusing to talk to the daemon at %s, nothing sent: %s", ctx->target.label, why);
}

int xsc_api_unreachable(const xsc_ctx_t *ctx, int err, const xsc_http_response_t *resp)
{
    const char *label = ctx->target.label;
    if (err == XSC_HTTP_EUNSAFE) {
        refuse_unsafe(ctx);
        return XS_EXIT_UNREACHABLE;
    }
    const char *detail = resp && resp->error[0] ? resp->error : strerror(-err);
    char hint[400];
    switch (-err) {
    case ECONNREFUSED:
    case ENOENT:
    case ENOTDIR:
    case ENOTSOCK:
        start_hint(ctx, hint, sizeof hint);
        xsc_say("cannot reach the daemon at %s (is xsd running? start it with: %s)", label, hint);
        break;
    case ENXIO:
        xsc_say("cannot reach the daemon at %s: unknown host %s", label, ctx->target.host);
        break;
    case EACCES:
    case EPERM:
        xsc_say("cannot reach the daemon at %s: permission denied (the socket is only for the "
                "user who runs xsd)",
                label);
        break;
    case ETIMEDOUT:
        xsc_say("no answer from the daemon at %s within %.0f s", label, ctx->timeout_ms / 1000.0);
        break;
    case ECONNRESET:
    case EPIPE:
    case EPROTO:
    case EMSGSIZE:
        xsc_say("lost the daemon at %s: %s", label, detail);
        break;
    default:
        xsc_say("cannot reach the daemon at %s: %s", label, detail);
        break;
    }
    return XS_EXIT_UNREACHABLE;
}

void xsc_api_error_message(const xsc_http_response_t *resp, char *buf, size_t cap)
{
    cJSON *root = resp->body ? cJSON_ParseWithLength(resp->body, resp->body_len) : NULL;
    const cJSON *err = cJSON_GetObjectItemCaseSensitive(root, "error");
    const cJSON *msg = cJSON_GetObjectItemCaseSensitive(err, "message");
    const cJSON *field = cJSON_GetObjectItemCaseSensitive(err, "field");
    const cJSON *code = cJSON_GetObjectItemCaseSensitive(err, "code");
    if (cJSON_IsString(err) && err->valuestring[0]) {
        snprintf(buf, cap, "%s", err->valuestring);
    } else if (cJSON_IsString(msg) && msg->valuestring[0]) {
        const char *m = msg->valuestring;
        const char *f = cJSON_IsString(field) ? field->valuestring : "";
        /* The daemon's messages already start with the field; add it only when missing. */
        if (*f && strncmp(m, f, strlen(f)))
            snprintf(buf, cap, "%s: %s", f, m);
        else
            snprintf(buf, cap, "%s", m);
    } else if (cJSON_IsString(code)) {
        snprintf(buf, cap, "the daemon answered %d (%s)", resp->status, code->valuestring);
    } else {
        /* Not our JSON (a proxy, an old daemon): show the start of what came. */
        int n = 0;
        const char *b = resp->body ? resp->body : "";
        while (b[n] && b[n] != '\n' && b[n] != '\r' && n < 200)
            n++;
        snprintf(buf, cap, "the daemon answered %d%s%.*s", resp->status, n ? ": " : "", n, b);
    }
    cJSON_Delete(root);
}

/* For a 404 under /v1/jobs/ID/...: does the job itself exist? */
static bool job_exists(const xsc_ctx_t *ctx, const xsc_call_t *call, const char *id)
{
    char path[512];
    if (xsc_api_job_path(path, sizeof path, id, "") || !strcmp(call->path, path))
        return false;
    xsc_call_t probe = {.method = "GET", .path = path};
    xsc_http_response_t resp = {0};
    bool yes = !xsc_api_send(ctx, &probe, &resp) && resp.status == 200;
    xsc_http_response_close(&resp);
    return yes;
}

int xsc_api_error(const xsc_ctx_t *ctx, const xsc_call_t *call, const xsc_http_response_t *resp)
{
    char msg[1200];
    xsc_api_error_message(resp, msg, sizeof msg);
    const char *id = call->job_id;
    /* Put the job in front of a job's error, unless the daemon already named it. */
    char where[160] = "";
    if (id && !strstr(msg, id))
        snprintf(where, sizeof where, "%s: ", id);
    int st = resp->status;
    if (st == 400 || st == 413 || st == 422) {
        xsc_say("%s", msg);
        return XS_EXIT_USAGE;
    }
    if (st == 401 || st == 403) {
        xsc_say("%s", msg);
        if (ctx->auth)
            xsc_say("the daemon at %s refused the token (check --token-file or "
                    "XSFARM_TOKEN_FILE)",
                    ctx->target.label);
        else
            xsc_say("the daemon at %s wants a token: give --token-file F or set "
                    "XSFARM_TOKEN_FILE",
                    ctx->target.label);
        return XS_EXIT_USAGE;
    }
    if (st == 404) {
        if (id && job_exists(ctx, call, id)) {
            xsc_say("%s%s", where, msg);
            return XS_EXIT_FAILED;
        }
        if (id)
            xsc_say("no such job %s", id);
        else
            xsc_say("%s", msg);
        return XS_EXIT_USAGE;
    }
    if (st == 503) {
        xsc_say("the daemon at %s is not serving: %s", ctx->target.label, msg);
        return XS_EXIT_UNREACHABLE;
    }
    xsc_say("%s%s", where, msg);
    return st >= 400 && st < 500 && st != 409 && st != 429 ? XS_EXIT_USAGE : XS_EXIT_FAILED;
}

int xsc_api_json(xsc_ctx_t *ctx, const xsc_call_t *call, cJSON **out, char **raw)
{
    xsc_http_response_t resp = {0};
    int rc = xsc_api_send(ctx, call, &resp);
    if (out)
        *out = NULL;
    if (raw)
        *raw = NULL;
    if (rc) {
        rc = xsc_api_unreachable(ctx, rc, &resp);
        goto out;
    }
    if (resp.status < 200 || resp.status > 299) {
        rc = xsc_api_error(ctx, call, &resp);
        goto out;
    }
    if (out) {
        *out = resp.body ? cJSON_ParseWithLength(resp.body, resp.body_len) : NULL;
        if (!*out) {
            xsc_say("the daemon at %s answered %s %s with something that is not JSON",
                    ctx->target.label, call->method, call->path);
            rc = XS_EXIT_FAILED;
            goto out;
        }
    }
    if (raw) {
        *raw = resp.body ? resp.body : strdup("");
        resp.body = NULL;
        if (!*raw) {
            cJSON_Delete(out ? *out : NULL);
            if (out)
                *out = NULL;
            xsc_say("out of memory");
            rc = XS_EXIT_FAILED;
        }
    }
out:
    xsc_http_response_close(&resp);
    return rc;
}

int xsc_api_job_path(char *buf, size_t cap, const char *id, const char *suffix)
{
    if (!*id)
        return xsc_usage_error("the job id is empty");
    snprintf(buf, cap, "/v1/jobs/");
    if (xsc_http_escape(buf, cap, id) || strlen(buf) + strlen(suffix) + 1 > cap)
        return xsc_usage_error("the job id is too long");
    strcat(buf, suffix);
    return 0;
}
