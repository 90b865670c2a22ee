/*
 * The subcommands of xsclient (SCENE.md "Commands"), each a function from its arguments to
 * an exit code, and the table cli.c dispatches from.
 *
 * stdout carries only what a script wants: the job id for submit (one per line for batch),
 * the daemon's JSON with --json, status and list text, the log, or an EXR with `-o -`.
 * Progress and every message go to stderr. Files are written to a temporary name next to
 * the destination and renamed into place once complete, so an OUT.exr that exists is whole.
 */
#include "client/internal.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/fsutil.h"

#define MAX_SCENE_BYTES (1u << 30)

/* ---- small helpers ---- */

/* Prints a JSON answer as the daemon sent it, ending the line. */
void xsc_print_raw(const char *raw)
{
    size_t n = strlen(raw);
    fputs(raw, stdout);
    if (!n || raw[n - 1] != '\n')
        fputc('\n', stdout);
    fflush(stdout);
}

static const char *json_str(const cJSON *obj, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    return cJSON_IsString(v) ? v->valuestring : NULL;
}

/* Fails early, before a long wait, when OUT could never be written. */
int xsc_check_output(const char *flag, const char *out)
{
    if (!strcmp(out, "-"))
        return 0;
    if (!*out)
        return xsc_usage_error("%s: the output path is empty", flag);
    struct stat st;
    if (stat(out, &st) == 0 && S_ISDIR(st.st_mode))
        return xsc_usage_error("%s %s: is a directory", flag, out);
    char dir[4096];
    const char *slash = strrchr(out, '/');
    if (!slash)
        snprintf(dir, sizeof dir, ".");
    else if (slash == out)
        snprintf(dir, sizeof dir, "/");
    else
        snprintf(dir, sizeof dir, "%.*s", (int)(slash - out), out);
    if (access(dir, W_OK | X_OK))
        return xsc_usage_error("%s %s: cannot write into %s: %s", flag, out, dir, strerror(errno));
    return 0;
}

/* ---- downloading a file ---- */

typedef struct download {
    FILE *fp;
    int err; /* errno of a failed write */
} download_t;

static int on_download(void *ud, const char *data, size_t len)
{
    download_t *d = ud;
    errno = 0;
    if (fwrite(data, 1, len, d->fp) != len) {
        d->err = errno ? errno : EIO;
        return -d->err;
    }
    return 0;
}

/* GET /v1/jobs/ID<suffix> into out ("-" for stdout); a file is written with xs_atomic_*
 * (fsutil.h), so a failed or interrupted download leaves out as it was. */
int xsc_download(xsc_ctx_t *ctx, const char *id, const char *suffix, const char *out)
{
    char path[512];
    int rc = xsc_api_job_path(path, sizeof path, id, suffix);
    if (rc)
        return rc;
    download_t d = {.fp = stdout};
    xs_atomic_t file = {.fd = -1};
    bool to_stdout = !strcmp(out, "-");
    if (!to_stdout) {
        rc = xs_atomic_open(&file, out, 0666, NULL);
        if (rc == -ENAMETOOLONG)
            return xsc_usage_error("%s: the path is too long", out);
        /* stdio gets a descriptor of its own, so that fclose leaves file.fd to the commit. */
        int fd = rc ? -1 : dup(file.fd);
        if (fd >= 0 && !(d.fp = fdopen(fd, "wb")))
            close(fd);
        if (rc || !d.fp) {
            rc = xsc_usage_error("cannot write %s: %s", out, strerror(rc ? -rc : errno));
            xs_atomic_abort(&file);
            return rc;
        }
    }
    xsc_call_t call = {
        .method = "GET", .path = path, .job_id = id, .on_body = on_download, .ud = &d};
    xsc_http_response_t resp = {0};
    rc = xsc_api_send(ctx, &call, &resp);
    if (rc && d.err) {
        xsc_say("cannot write %s: %s", out, strerror(d.err));
        rc = XS_EXIT_FAILED;
    } else if (rc) {
        rc = xsc_api_unreachable(ctx, rc, &resp);
    } else if (resp.status < 200 || resp.status > 299) {
        rc = xsc_api_error(ctx, &call, &resp);
    }
    xsc_http_response_close(&resp);
    if (to_stdout) {
        if (fflush(stdout) && !rc) {
            xsc_say("cannot write to standard output: %s", strerror(errno));
            rc = XS_EXIT_FAILED;
        }
        return rc;
    }
    if (fclose(d.fp) && !rc) {
        xsc_say("cannot write %s: %s", out, strerror(errno));
        rc = XS_EXIT_FAILED;
    }
    if (rc) {
        xs_atomic_abort(&file);
        return rc;
    }
    if ((rc = xs_atomic_commit(&file, NULL))) {
        xsc_say("cannot write %s: %s", out, strerror(-rc));
        rc = XS_EXIT_FAILED;
    }
    return rc;
}

/* ---- building a job ---- */

#define SUBMIT_USAGE                                                                               \
    "SCENE|--scene-path REL " XSC_JOB_USAGE " [--name N] [--inline] [--wait] [-o OUT.exr]"

/* Reads a whole file ("-" is stdin). 0 or an exit code. */
int xsc_read_file(const char *file, char **text, size_t *len)
{
    FILE *fp = strcmp(file, "-") ? fopen(file, "rb") : stdin;
    if (!fp)
        return xsc_usage_error("%s: %s", file, strerror(errno));
    size_t n = 0, cap = 65536 * 2;
    char *buf = malloc(cap);
    int rc = buf ? 0 : xsc_usage_error("out of memory");
    while (!rc) {
        if (n + 65536 + 1 > cap) {
            cap *= 2;
            char *nb = cap > MAX_SCENE_BYTES ? NULL : realloc(buf, cap);
            if (!nb) {
                rc = xsc_usage_error("%s: too large to send inline (use --scene-path)", file);
                break;
            }
            buf = nb;
        }
        size_t got = fread(buf + n, 1, cap - n - 1, fp);
        n += got;
        if (got == 0) {
            if (ferror(fp))
                rc = xsc_usage_error("%s: %s", file, strerror(errno ? errno : EIO));
            break;
        }
    }
    if (fp != stdin)
        fclose(fp);
    if (rc) {
        free(buf);
        return rc;
    }
    buf[n] = '\0';
    *text = buf;
    *len = n;
    return 0;
}

/* Where in text p points, as "line L, column C". */
static void where(const char *text, const char *p, char *buf, size_t cap)
{
    int line = 1, col = 1;
    for (const char *q = text; q < p && *q; q++) {
        if (*q == '\n') {
            line++;
            col = 1;
        } else {
            col++;
        }
    }
    snprintf(buf, cap, "line %d, column %d", line, col);
}

/* Finds the first relative "file" (a mesh, a grid) anywhere in a scene. */
static const char *first_relative_file(const cJSON *node)
{
    for (const cJSON *c = node ? node->child : NULL; c; c = c->next) {
        if (c->string && !strcmp(c->string, "file") && cJSON_IsString(c) &&
            c->valuestring[0] != '/')
            return c->valuestring;
        const char *f = first_relative_file(c);
        if (f)
            return f;
    }
    return NULL;
}

/* The scene's own name for the job: its file name without folders or ".json". */
static void default_name(const char *file, char *buf, size_t cap)
{
    const char *base = strrchr(file, '/');
    base = base ? base + 1 : file;
    size_t n = strlen(base);
    if (n > 5 && !strcmp(base + n - 5, ".json"))
        n -= 5;
    snprintf(buf, cap, "%.*s", (int)n, base);
}

/* Adds an integer flag to obj under key. */
static int add_int(cJSON *obj, const char *key, const char *flag, const char *val)
{
    long v;
    int rc = xsc_parse_int(flag, val, -2147483647L - 1, 2147483647L, &v);
    if (rc)
        return rc;
    return cJSON_AddNumberToObject(obj, key, (double)v) ? 0 : xsc_usage_error("out of memory");
}

/* Builds the body of POST /v1/jobs (SCENE.md "Job"): the scene inline from scene_file, or
 * scene_path for the daemon to read under its scene root; render and film only as far as
 * flags were given, so the daemon's defaults apply to the rest. 0 or an exit code. */
int xsc_build_job(const xsc_job_flags_t *jf, const char *scene_file, const char *scene_path,
                  char **body)
{
    static bool noted;
    cJSON *job = cJSON_CreateObject(), *render = NULL, *film = NULL, *scene = NULL;
    char *text = NULL, name[256];
    size_t len = 0;
    int rc = job ? 0 : xsc_usage_error("out of memory");
    if (rc)
        goto out;
    default_name(scene_file ? scene_file : scene_path ? scene_path : "", name, sizeof name);
    if (jf->name || (strcmp(name, "-") && name[0]))
        cJSON_AddStringToObject(job, "name", jf->name ? jf->name : name);
    if (scene_file) {
        rc = xsc_read_file(scene_file, &text, &len);
        if (rc)
            goto out;
        const char *json = text;
        if (len >= 3 && !memcmp(text, "\xEF\xBB\xBF", 3))
            json += 3; /* a UTF-8 byte order mark */
        if (memchr(text, '\0', len)) {
            rc = xsc_usage_error("%s: not a JSON file (it holds NUL bytes)", scene_file);
            goto out;
        }
        const char *end = NULL;
        scene = cJSON_ParseWithLengthOpts(json, len - (size_t)(json - text) + 1, &end, 1);
        if (!scene) {
            char at[64];
            where(text, end ? end : cJSON_GetErrorPtr(), at, sizeof at);
            rc = xsc_usage_error("%s: not valid JSON (at %s)", scene_file, at);
            goto out;
        }
        if (!cJSON_IsObject(scene)) {
            rc = xsc_usage_error("%s: a scene must be a JSON object", scene_file);
            goto out;
        }
        const char *rel = first_relative_file(scene);
        if (rel && !noted) {
            noted = true;
            xsc_say("note: %s names \"%s\"; the daemon resolves an inline scene's files against "
                    "its scene root (to send a scene that lives there, use --scene-path REL)",
                    scene_file, rel);
        }
        /* The file's own text goes out, so the daemon judges exactly what the user wrote. */
        char *tail = text + len;
        while (tail > json &&
               (tail[-1] == '\n' || tail[-1] == '\r' || tail[-1] == ' ' || tail[-1] == '\t'))
            *--tail = '\0';
        if (!cJSON_AddRawToObject(job, "scene", json)) {
            rc = xsc_usage_error("out of memory");
            goto out;
        }
    } else {
        cJSON_AddStringToObject(job, "scene_path", scene_path);
    }
    if (jf->mode || jf->op || jf->max_spp || jf->min_spp || jf->weights) {
        render = cJSON_AddObjectToObject(job, "render");
        if (jf->mode)
            cJSON_AddStringToObject(render, "mode", jf->mode);
        if (jf->max_spp && (rc = add_int(render, "max_spp", "--max-spp", jf->max_spp)))
            goto out;
        if (jf->min_spp && (rc = add_int(render, "min_spp", "--min-spp", jf->min_spp)))
            goto out;
        if (jf->weights) {
            double w[2];
            if ((rc = xsc_parse_doubles("--weights", jf->weights, w, 2)))
                goto out;
            cJSON_AddItemToObject(render, "weights", cJSON_CreateDoubleArray(w, 2));
        }
        if (jf->op)
            cJSON_AddStringToObject(render, "op", jf->op);
    }
    if (jf->width || jf->height) {
        film = cJSON_AddObjectToObject(job, "film");
        if (jf->width && (rc = add_int(film, "width", "--width", jf->width)))
            goto out;
        if (jf->height && (rc = add_int(film, "height", "--height", jf->height)))
            goto out;
    }
    if (jf->priority && (rc = add_int(job, "priority", "--priority", jf->priority)))
        goto out;
    *body = cJSON_PrintUnformatted(job);
    if (!*body)
        rc = xsc_usage_error("out of memory");
out:
    cJSON_Delete(scene);
    cJSON_Delete(job);
    free(text);
    return rc;
}

/* POSTs a job body; the daemon's id goes to id (of size cap) and its answer to *raw. */
static int post_job(xsc_ctx_t *ctx, const char *body, char *id, size_t cap, char **raw)
{
    xsc_call_t call = {.method = "POST", .path = "/v1/jobs", .body = body};
    cJSON *ans = NULL;
    int rc = xsc_api_json(ctx, &call, &ans, raw);
    if (rc)
        return rc;
    const char *s = json_str(ans, "id");
    if (!s || !*s) {
        xsc_say("the daemon accepted the job but its answer has no \"id\"");
        rc = XS_EXIT_FAILED;
    } else {
        snprintf(id, cap, "%s", s);
    }
    cJSON_Delete(ans);
    return rc;
}

/* Waits for a job with progress on stderr, then writes its result to out (may be NULL).
 * With print_json the final job goes to stdout as the daemon sends it. */
static int wait_job(xsc_ctx_t *ctx, const char *id, const char *out, bool print_json)
{
    xsc_progress_t prog;
    xsc_job_t job;
    xsc_progress_init(&prog, stderr);
    int rc = xsc_follow(ctx, id, &prog, &job);
    if (rc)
        return rc;
    if (print_json) {
        char path[512], *raw = NULL;
        xsc_call_t call = {.method = "GET", .path = path, .job_id = id};
        if ((rc = xsc_api_job_path(path, sizeof path, id, "")) ||
            (rc = xsc_api_json(ctx, &call, NULL, &raw)))
            return rc;
        xsc_print_raw(raw);
        free(raw);
    }
    if (xs_job_state_parse(job.state) != XS_JOB_DONE) {
        xsc_say("job %s %s%s%s", id, job.state, job.error[0] ? ": " : "", job.error);
        return XS_EXIT_FAILED;
    }
    return out ? xsc_download(ctx, id, "/result", out) : XS_EXIT_OK;
}

/* ---- the commands ---- */

static int cmd_submit(xsc_ctx_t *ctx, int argc, char **argv)
{
    xsc_job_flags_t jf = {0};
    const char *scene_path = NULL, *out = NULL;
    bool wait = false, inline_ = false;
    const xs_args_opt_t flags[] = {
        XSC_JOB_FLAGS(jf),
        {"--name", NULL, XS_ARGS_STRING, &jf.name, 0, 0, "N", "the job's name"},
        {"--scene-path", NULL, XS_ARGS_STRING, &scene_path, 0, 0, "REL",
         "a scene file under the daemon's scene root, instead of SCENE"},
        {"--inline", NULL, XS_ARGS_BOOL, &inline_, 0, 0, NULL,
         "send SCENE's JSON inline (the default)"},
        {"--wait", NULL, XS_ARGS_BOOL, &wait, 0, 0, NULL, "wait for the job, showing progress"},
        {"--output", "-o", XS_ARGS_STRING, &out, 0, 0, "OUT.exr", "wait, then write the result"},
        {0},
    };
    const char **pos = NULL;
    char *body = NULL, *raw = NULL, id[128];
    int npos;
    int rc = xsc_args_parse(ctx, argc, argv, flags, SUBMIT_USAGE, 0, 1, &pos, &npos);
    if (rc)
        goto out;
    if (npos == 1 && scene_path) {
        rc = xsc_usage_error("submit: give SCENE or --scene-path, not both");
    } else if (npos == 0 && !scene_path) {
        rc = xsc_usage_error("submit: which scene? give a scene file, or --scene-path REL for "
                             "a scene under the daemon's scene root");
    } else if (inline_ && scene_path) {
        rc = xsc_usage_error("submit: --inline sends a local file; --scene-path names one on "
                             "the daemon's side");
    }
    if (rc || (out && (rc = xsc_check_output("-o", out))))
        goto out;
    if ((rc = xsc_build_job(&jf, npos ? pos[0] : NULL, scene_path, &body)) ||
        (rc = post_job(ctx, body, id, sizeof id, &raw)))
        goto out;
    if (ctx->json)
        xsc_print_raw(raw);
    else
        printf("%s\n", id);
    fflush(stdout);
    /* -o means the user wants the picture: that needs waiting for it. */
    if (wait || out)
        rc = wait_job(ctx, id, out, false);
out:
    free(raw);
    free(body);
    free(pos);
    return rc;
}

static int cmd_status(xsc_ctx_t *ctx, int argc, char **argv)
{
    const char **pos = NULL;
    char path[512], *raw = NULL;
    int npos;
    cJSON *obj = NULL;
    int rc = xsc_args_parse(ctx, argc, argv, NULL, "ID", 1, 1, &pos, &npos);
    if (!rc && !strncmp(pos[0], "b-", 2)) {
        rc = xsc_batch_op(ctx, pos[0], "GET", "", NULL);
        goto out;
    }
    if (rc || (rc = xsc_api_job_path(path, sizeof path, pos[0], "")))
        goto out;
    xsc_call_t call = {.method = "GET", .path = path, .job_id = pos[0]};
    if ((rc = xsc_api_json(ctx, &call, &obj, &raw)))
        goto out;
    if (ctx->json) {
        xsc_print_raw(raw);
    } else {
        xsc_job_t job;
        xsc_job_init(&job);
        xsc_job_merge(&job, obj);
        xsc_show_status(stdout, &job);
    }
out:
    cJSON_Delete(obj);
    free(raw);
    free(pos);
    return rc;
}

static int cmd_wait(xsc_ctx_t *ctx, int argc, char **argv)
{
    const char *out = NULL;
    const xs_args_opt_t flags[] = {
        {"--output", "-o", XS_ARGS_STRING, &out, 0, 0, "OUT",
         "write the result (a batch: into folder OUT)"},
        {0},
    };
    const char **pos = NULL;
    int npos;
    int rc = xsc_args_parse(ctx, argc, argv, flags, "ID [-o OUT.exr]", 1, 1, &pos, &npos);
    if (!rc && !strncmp(pos[0], "b-", 2)) {
        /* A batch: -o names a folder for every result. */
        struct stat st;
        if (out && (stat(out, &st) || !S_ISDIR(st.st_mode)))
            rc = xsc_usage_error("wait %s -o %s: a batch's results go into a folder", pos[0], out);
        else
            rc = xsc_batch_follow(ctx, pos[0], out);
    } else if (!rc && !(out && (rc = xsc_check_output("-o", out)))) {
        rc = wait_job(ctx, pos[0], out, ctx->json);
    }
    free(pos);
    return rc;
}

static int cmd_list(xsc_ctx_t *ctx, int argc, char **argv)
{
    xs_args_list_t states = {0};
    const char *limit = NULL;
    const xs_args_opt_t flags[] = {
        {"--state", NULL, XS_ARGS_LIST, &states, 0, 0, "S", "only jobs in state S (repeatable)"},
        {"--limit", NULL, XS_ARGS_STRING, &limit, 0, 0, "N", "at most N jobs"},
        {0},
    };
    const char **pos = NULL;
    char path[2048] = "/v1/jobs", *raw = NULL;
    int npos;
    cJSON *obj = NULL;
    int rc =
        xsc_args_parse(ctx, argc, argv, flags, "[--state S]... [--limit N]", 0, 0, &pos, &npos);
    if (rc)
        goto out;
    long n = 0;
    if (limit && (rc = xsc_parse_int("--limit", limit, 1, 1000000000L, &n)))
        goto out;
    for (int i = 0; i < states.n; i++) {
        if (strlen(path) + 8 < sizeof path)
            strcat(path, i ? "&state=" : "?state=");
        if (xsc_http_escape(path, sizeof path - 32, states.v[i])) {
            rc = xsc_usage_error("--state: too long");
            goto out;
        }
    }
    if (limit)
        snprintf(path + strlen(path), sizeof path - strlen(path), "%slimit=%ld",
                 states.n ? "&" : "?", n);
    xsc_call_t call = {.method = "GET", .path = path};
    if ((rc = xsc_api_json(ctx, &call, &obj, &raw)))
        goto out;
    if (ctx->json) {
        xsc_print_raw(raw);
        goto out;
    }
    const cJSON *jobs = cJSON_GetObjectItemCaseSensitive(obj, "jobs");
    if (!cJSON_IsArray(jobs)) {
        xsc_say("the daemon's job list has no \"jobs\" array");
        rc = XS_EXIT_FAILED;
        goto out;
    }
    if (cJSON_GetArraySize(jobs) > 0)
        xsc_show_list_header(stdout);
    else
        xsc_say("no jobs%s", states.n ? " in that state" : "");
    const cJSON *it;
    cJSON_ArrayForEach(it, jobs)
    {
        xsc_job_t job;
        xsc_job_init(&job);
        xsc_job_merge(&job, it);
        xsc_show_list_row(stdout, &job);
    }
out:
    cJSON_Delete(obj);
    free(raw);
    free(pos);
    return rc;
}

/* An operation on one job that answers with the job: cancel, pause, resume, retry, priority.
 * Prints "ID STATE" (or "ID priority P"), or the job's JSON. */
static int job_op(xsc_ctx_t *ctx, const char *id, const char *method, const char *suffix,
                  const char *body, bool show_priority)
{
    char path[512], *raw = NULL;
    cJSON *obj = NULL;
    int rc = xsc_api_job_path(path, sizeof path, id, suffix);
    if (rc)
        return rc;
    xsc_call_t call = {.method = method, .path = path, .body = body, .job_id = id};
    if ((rc = xsc_api_json(ctx, &call, &obj, &raw)))
        return rc;
    if (ctx->json) {
        xsc_print_raw(raw);
    } else {
        xsc_job_t job;
        xsc_job_init(&job);
        xsc_job_merge(&job, obj);
        if (show_priority && job.priority != XSC_JOB_NO_PRIORITY)
            printf("%s priority %ld\n", id, job.priority);
        else
            printf("%s %s\n", id, job.state[0] ? job.state : "ok");
    }
    cJSON_Delete(obj);
    free(raw);
    return XS_EXIT_OK;
}

/* cancel, pause, resume and retry: `xsclient VERB ID`. */
static int simple_op(xsc_ctx_t *ctx, int argc, char **argv, const char *method, const char *suffix)
{
    const char **pos = NULL;
    int npos;
    int rc = xsc_args_parse(ctx, argc, argv, NULL, "ID", 1, 1, &pos, &npos);
    if (!rc && !strncmp(pos[0], "b-", 2))
        rc = xsc_batch_op(ctx, pos[0], method, suffix, NULL); /* every job of a batch */
    else if (!rc)
        rc = job_op(ctx, pos[0], method, suffix, NULL, false);
    free(pos);
    return rc;
}

static int cmd_cancel(xsc_ctx_t *ctx, int argc, char **argv)
{
    return simple_op(ctx, argc, argv, "DELETE", "");
}

static int cmd_pause(xsc_ctx_t *ctx, int argc, char **argv)
{
    return simple_op(ctx, argc, argv, "POST", "/pause");
}

static int cmd_resume(xsc_ctx_t *ctx, int argc, char **argv)
{
    return simple_op(ctx, argc, argv, "POST", "/resume");
}

static int cmd_retry(xsc_ctx_t *ctx, int argc, char **argv)
{
    return simple_op(ctx, argc, argv, "POST", "/retry");
}

static int cmd_priority(xsc_ctx_t *ctx, int argc, char **argv)
{
    const char **pos = NULL;
    char body[64];
    int npos;
    long p;
    int rc = xsc_args_parse(ctx, argc, argv, NULL, "ID P", 2, 2, &pos, &npos);
    if (!rc && !(rc = xsc_parse_int("priority", pos[1], -2147483647L - 1, 2147483647L, &p))) {
        snprintf(body, sizeof body, "{\"priority\":%ld}", p);
        if (!strncmp(pos[0], "b-", 2))
            rc = xsc_batch_op(ctx, pos[0], "PATCH", "", body);
        else
            rc = job_op(ctx, pos[0], "PATCH", "", body, true);
    }
    free(pos);
    return rc;
}

static int cmd_fetch(xsc_ctx_t *ctx, int argc, char **argv)
{
    const char *out = NULL, *png = NULL;
    bool maps = false;
    const xs_args_opt_t flags[] = {
        {"--output", "-o", XS_ARGS_STRING, &out, 0, 0, "OUT.exr", "where the EXR goes"},
        {"--maps", NULL, XS_ARGS_BOOL, &maps, 0, 0, NULL, "the prepass maps, not the result"},
        {"--png", NULL, XS_ARGS_STRING, &png, 0, 0, "P", "also the PNG preview"},
        {0},
    };
    const char **pos = NULL;
    int npos;
    int rc = xsc_args_parse(ctx, argc, argv, flags, "ID -o OUT.exr [--maps] [--png P]", 1, 1, &pos,
                            &npos);
    if (rc)
        goto out;
    if (!out && !png)
        rc = xsc_usage_error("fetch: give -o OUT.exr (and/or --png P)");
    else if (maps && !out)
        rc = xsc_usage_error("fetch: --maps writes the prepass maps to -o OUT.exr; give -o");
    else if (out && png && !strcmp(out, "-") && !strcmp(png, "-"))
        rc = xsc_usage_error("fetch: -o and --png cannot both go to standard output");
    if (rc || (out && (rc = xsc_check_output("-o", out))) ||
        (png && (rc = xsc_check_output("--png", png))))
        goto out;
    if (out && (rc = xsc_download(ctx, pos[0], maps ? "/maps" : "/result", out)))
        goto out;
    if (png)
        rc = xsc_download(ctx, pos[0], "/preview.png", png);
out:
    free(pos);
    return rc;
}

static int on_log(void *ud, const char *data, size_t len)
{
    bool *follow = ud;
    if (fwrite(data, 1, len, stdout) != len)
        return -EIO;
    if (*follow)
        fflush(stdout);
    return 0;
}

static int cmd_logs(xsc_ctx_t *ctx, int argc, char **argv)
{
    bool follow = false;
    const char *tile = NULL;
    const xs_args_opt_t flags[] = {
        {"--follow", "-f", XS_ARGS_BOOL, &follow, 0, 0, NULL, "keep printing as the log grows"},
        {"--tile", NULL, XS_ARGS_STRING, &tile, 0, 0, "N", "only tile N's log"},
        {0},
    };
    const char **pos = NULL;
    char path[600];
    int npos;
    long t = 0;
    xsc_http_response_t resp = {0};
    int rc = xsc_args_parse(ctx, argc, argv, flags, "ID [-f] [--tile N]", 1, 1, &pos, &npos);
    if (rc || (tile && (rc = xsc_parse_int("--tile", tile, 0, 1000000000L, &t))) ||
        (rc = xsc_api_job_path(path, sizeof path - 40, pos[0], "/log")))
        goto out;
    if (tile)
        snprintf(path + strlen(path), 40, "?tile=%ld", t);
    if (follow)
        strcat(path, tile ? "&follow=1" : "?follow=1");
    /* A followed log may be quiet for as long as a tile renders: no idle timeout then. */
    xsc_call_t call = {.method = "GET",
                       .path = path,
                       .job_id = pos[0],
                       .on_body = on_log,
                       .ud = &follow,
                       .timeout_ms = follow ? -1 : 0};
    rc = xsc_api_send(ctx, &call, &resp);
    if (rc == -EIO) {
        xsc_say("cannot write to standard output");
        rc = XS_EXIT_FAILED;
    } else if (rc) {
        rc = xsc_api_unreachable(ctx, rc, &resp);
    } else if (resp.status < 200 || resp.status > 299) {
        rc = xsc_api_error(ctx, &call, &resp);
    }
    fflush(stdout);
out:
    xsc_http_response_close(&resp);
    free(pos);
    return rc;
}

const xsc_command_t xsc_commands[] = {
    {"submit", cmd_submit, SUBMIT_USAGE,
     "submit a job (the scene file inline, or a path under the daemon's scene root); prints "
     "its id"},
    {"status", cmd_status, "ID", "show a job's (or a batch's) state, progress and timings"},
    {"wait", cmd_wait, "ID [-o OUT.exr]",
     "wait for a job (or batch ID, -o DIR) with progress on stderr; exit 0 when done, 1 when "
     "failed or cancelled"},
    {"list", cmd_list, "[--state S]... [--limit N]", "list jobs, newest first"},
    {"cancel", cmd_cancel, "ID", "cancel a job, or every unfinished job of batch ID (b-...)"},
    {"fetch", cmd_fetch, "ID -o OUT.exr [--maps] [--png P]",
     "download the result (--maps: the prepass maps instead; --png: the preview)"},
    {"batch", xsc_cmd_batch, XSC_BATCH_USAGE,
     "submit scenes, jobs, sweeps and camera paths as one batch; prints its id, then the job "
     "ids"},
    {"logs", cmd_logs, "ID [-f] [--tile N]", "print the workers' logs (-f: follow them)"},
    {"pause", cmd_pause, "ID", "pause a job, or every pausable job of batch ID"},
    {"resume", cmd_resume, "ID", "resume a paused job, or every paused job of batch ID"},
    {"retry", cmd_retry, "ID", "re-queue a job's failed tiles, or every failed job's of batch ID"},
    {"priority", cmd_priority, "ID P",
     "change a job's priority, or every unfinished job's of batch ID"},
    {NULL, NULL, NULL, NULL},
};
