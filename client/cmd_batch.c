/*
 * `xsclient batch FILE...`: many scenes or frames as one batch (POST /v1/batches, format in
 * docs/BATCH.md), with one status to wait for.
 *
 * Each FILE is a scene (sent inline as a job, like `submit SCENE`), a job (the JSON of POST
 * /v1/jobs), a generator ({"base": job, "sweep" / "camera_path"}: the daemon expands it) or a
 * whole batch ({"name", "jobs": [...]}). One file that is not a scene goes out as it is; more
 * files become the elements of one {"jobs": [...]} (a batch file's own elements are spliced
 * in). Job flags (--mode, --max-spp, ...) override those fields in every job and base. Every
 * file is read and checked before anything is sent, and the daemon stores the batch whole or
 * not at all, so a typo submits nothing.
 *
 * stdout: the batch id, then the id of each job in batch order, one per line (--json: the
 * daemon's answer). --wait polls GET /v1/batches/ID with progress on stderr and exits 0 when
 * every job is done, 1 when one failed or was cancelled; -o DIR (implies --wait) then writes
 * each job's result to DIR/NAME.exr. `status` and `cancel` of a batch id (b-...) come here
 * too, and so do `pause`, `resume`, `retry` and `priority` of one (xsc_batch_op).
 */
#include "client/internal.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define POLL_MS 250

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    while (nanosleep(&ts, &ts) && errno == EINTR) {
    }
}

static const cJSON *get(const cJSON *o, const char *k)
{
    return cJSON_GetObjectItemCaseSensitive(o, k);
}

/* Writes every key of src into dst (replacing), one level deep for objects. */
static void merge_into(cJSON *dst, const cJSON *src)
{
    const cJSON *it;
    cJSON_ArrayForEach(it, src)
    {
        cJSON *have = cJSON_GetObjectItemCaseSensitive(dst, it->string);
        if (cJSON_IsObject(it) && cJSON_IsObject(have)) {
            merge_into(have, it);
            continue;
        }
        cJSON *copy = cJSON_Duplicate(it, true);
        if (have)
            cJSON_ReplaceItemInObjectCaseSensitive(dst, it->string, copy);
        else
            cJSON_AddItemToObject(dst, it->string, copy);
    }
}

/* The flags as a job fragment ({"render": ..., "film": ..., "priority": ...}), or NULL when
 * none was given. 0 or an exit code. */
static int flags_fragment(const xsc_job_flags_t *jf, cJSON **out)
{
    *out = NULL;
    if (!jf->mode && !jf->op && !jf->max_spp && !jf->min_spp && !jf->weights && !jf->priority &&
        !jf->width && !jf->height)
        return 0;
    xsc_job_flags_t only = *jf;
    only.name = NULL;
    char *body = NULL;
    int rc = xsc_build_job(&only, NULL, "-", &body);
    if (rc)
        return rc;
    cJSON *job = cJSON_Parse(body);
    free(body);
    if (!job)
        return xsc_usage_error("out of memory");
    cJSON_DeleteItemFromObjectCaseSensitive(job, "scene_path");
    cJSON_DeleteItemFromObjectCaseSensitive(job, "name");
    *out = job;
    return 0;
}

/* Applies the flag fragment to a job element, or to a generator's base. */
static void apply_flags(cJSON *el, const cJSON *frag)
{
    if (!frag)
        return;
    cJSON *base = cJSON_GetObjectItemCaseSensitive(el, "base");
    merge_into(cJSON_IsObject(base) ? base : el, frag);
}

/* Reads one FILE into the batch's element list (or, for a lone non-scene file, *whole). */
static int read_one(const char *file, const xsc_job_flags_t *jf, const cJSON *frag, cJSON *elems,
                    bool lone, cJSON **whole)
{
    char *text = NULL;
    size_t len = 0;
    int rc = xsc_read_file(file, &text, &len);
    if (rc)
        return rc;
    cJSON *doc = memchr(text, '\0', len) ? NULL : cJSON_ParseWithLength(text, len);
    free(text);
    if (!doc)
        return xsc_usage_error("%s: not a JSON file", file);
    if (!cJSON_IsObject(doc)) {
        cJSON_Delete(doc);
        return xsc_usage_error("%s: must hold a JSON object (a scene, a job or a batch)", file);
    }
    bool is_batch = get(doc, "jobs"), is_gen = get(doc, "base");
    bool is_job = get(doc, "scene") || get(doc, "scene_path");
    if (!is_batch && !is_gen && !is_job) {
        /* A scene: the job submit would make of it (named after the file, the flags on it);
         * built from what was read, so "-" (stdin) is read once. */
        cJSON *job = cJSON_CreateObject();
        const char *base = strrchr(file, '/');
        base = base ? base + 1 : file;
        size_t n = strlen(base);
        if (n > 5 && !strcmp(base + n - 5, ".json"))
            n -= 5;
        char name[256];
        snprintf(name, sizeof name, "%.*s", (int)(n < 200 ? n : 200), base);
        if (!job) {
            cJSON_Delete(doc);
            return xsc_usage_error("out of memory");
        }
        if (strcmp(file, "-") && name[0])
            cJSON_AddStringToObject(job, "name", name);
        cJSON_AddItemToObject(job, "scene", doc);
        if (frag)
            merge_into(job, frag);
        cJSON_AddItemToArray(elems, job);
        return 0;
    }
    if (is_batch) {
        cJSON *jobs = cJSON_GetObjectItemCaseSensitive(doc, "jobs");
        cJSON *el;
        cJSON_ArrayForEach(el, jobs) apply_flags(el, frag);
    } else {
        apply_flags(doc, frag);
    }
    if (jf->name) {
        cJSON *n = cJSON_CreateString(jf->name);
        if (get(doc, "name"))
            cJSON_ReplaceItemInObjectCaseSensitive(doc, "name", n);
        else
            cJSON_AddItemToObject(doc, "name", n);
    }
    if (lone) {
        *whole = doc;
        return 0;
    }
    if (is_batch && cJSON_IsArray(get(doc, "jobs"))) {
        cJSON *jobs = cJSON_DetachItemFromObjectCaseSensitive(doc, "jobs");
        cJSON *el;
        while ((el = jobs->child))
            cJSON_AddItemToArray(elems, cJSON_DetachItemViaPointer(jobs, el));
        cJSON_Delete(jobs);
        cJSON_Delete(doc);
        return 0;
    }
    cJSON_AddItemToArray(elems, doc);
    return 0;
}

/* "b-000003 running: 2/5 jobs done, 1 rendering, 41%" */
static void describe(const cJSON *b, char *buf, size_t cap)
{
    const cJSON *c = get(b, "counts");
    const cJSON *st = get(b, "state"), *id = get(b, "id"), *pr = get(b, "progress");
    double total = cJSON_GetNumberValue(get(c, "total"));
    double done = cJSON_GetNumberValue(get(c, "done"));
    double failed = cJSON_GetNumberValue(get(c, "failed"));
    double cancelled = cJSON_GetNumberValue(get(c, "cancelled"));
    double running = cJSON_GetNumberValue(get(c, "prepass")) +
                     cJSON_GetNumberValue(get(c, "rendering")) +
                     cJSON_GetNumberValue(get(c, "stitching"));
    int n =
        snprintf(buf, cap, "%s %s: %.0f/%.0f jobs done", cJSON_IsString(id) ? id->valuestring : "?",
                 cJSON_IsString(st) ? st->valuestring : "?", done, total);
    if (running > 0 && n > 0 && (size_t)n < cap)
        n += snprintf(buf + n, cap - (size_t)n, ", %.0f running", running);
    if (failed > 0 && n > 0 && (size_t)n < cap)
        n += snprintf(buf + n, cap - (size_t)n, ", %.0f failed", failed);
    if (cancelled > 0 && n > 0 && (size_t)n < cap)
        n += snprintf(buf + n, cap - (size_t)n, ", %.0f cancelled", cancelled);
    if (cJSON_IsNumber(pr) && n > 0 && (size_t)n < cap)
        snprintf(buf + n, cap - (size_t)n, ", %.0f%%", pr->valuedouble * 100);
}

/* Polls the batch until it is final; *out is its last object. 0 or an exit code. */
static int wait_batch(xsc_ctx_t *ctx, const char *id, cJSON **out)
{
    char path[256], line[512], last[512] = "";
    snprintf(path, sizeof path, "/v1/batches/");
    if (xsc_http_escape(path + strlen(path), sizeof path - strlen(path), id))
        return xsc_usage_error("batch id too long");
    bool tty = isatty(fileno(stderr));
    int lost_ms = 0;
    for (;;) {
        xsc_call_t call = {.method = "GET", .path = path};
        xsc_http_response_t resp = {0};
        int rc = xsc_api_send(ctx, &call, &resp);
        if (rc < 0) {
            xsc_http_response_close(&resp);
            /* The daemon may be restarting: batches survive that. */
            if (lost_ms >= ctx->timeout_ms || rc == XSC_HTTP_EUNSAFE)
                return xsc_api_unreachable(ctx, rc, NULL);
            lost_ms += 500;
            sleep_ms(500);
            continue;
        }
        lost_ms = 0;
        if (resp.status != 200) {
            rc = xsc_api_error(ctx, &call, &resp);
            xsc_http_response_close(&resp);
            return rc;
        }
        cJSON *b = cJSON_ParseWithLength(resp.body, resp.body_len);
        xsc_http_response_close(&resp);
        const cJSON *st = get(b, "state");
        if (!cJSON_IsString(st)) {
            cJSON_Delete(b);
            xsc_say("the daemon's batch %s has no state", id);
            return XS_EXIT_FAILED;
        }
        describe(b, line, sizeof line);
        bool fin = xsc_job_state_final(st->valuestring);
        if (strcmp(line, last)) {
            fprintf(stderr, tty ? "\r\033[K%s%s" : "%s%s", line, tty && !fin ? "" : "\n");
            fflush(stderr);
            snprintf(last, sizeof last, "%s", line);
        } else if (fin && tty) {
            fputc('\n', stderr);
        }
        if (fin) {
            *out = b;
            return 0;
        }
        cJSON_Delete(b);
        sleep_ms(POLL_MS);
    }
}

/* DIR/NAME.exr for each job, NAME made safe for a file name (and unique). */
static int fetch_all(xsc_ctx_t *ctx, const cJSON *b, const char *dir)
{
    const cJSON *jobs = get(b, "jobs"), *j;
    int rc = 0, i = 0;
    cJSON_ArrayForEach(j, jobs)
    {
        const cJSON *id = get(j, "id"), *name = get(j, "name");
        if (!cJSON_IsString(id))
            continue;
        char safe[200], out[4400];
        snprintf(safe, sizeof safe, "%s", cJSON_IsString(name) ? name->valuestring : "");
        for (char *p = safe; *p; p++)
            if (*p == '/' || (unsigned char)*p < 0x20)
                *p = '_';
        if (!safe[0] || !strcmp(safe, ".") || !strcmp(safe, ".."))
            snprintf(safe, sizeof safe, "%s", id->valuestring);
        /* Two jobs of one name (a batch of the same scene twice) keep both results. */
        bool dup = false;
        const cJSON *k;
        int m = 0;
        cJSON_ArrayForEach(k, jobs)
        {
            const cJSON *kn = get(k, "name");
            if (m++ != i && cJSON_IsString(kn) && cJSON_IsString(name) &&
                !strcmp(kn->valuestring, name->valuestring))
                dup = true;
        }
        if (dup)
            snprintf(out, sizeof out, "%s/%s-%s.exr", dir, safe, id->valuestring);
        else
            snprintf(out, sizeof out, "%s/%s.exr", dir, safe);
        int r = xsc_download(ctx, id->valuestring, "/result", out);
        if (r)
            rc = rc ? rc : r;
        i++;
    }
    return rc;
}

int xsc_batch_follow(xsc_ctx_t *ctx, const char *id, const char *dir)
{
    cJSON *final = NULL;
    int rc = wait_batch(ctx, id, &final);
    if (rc)
        return rc;
    const char *state = get(final, "state")->valuestring;
    const cJSON *j;
    if (strcmp(state, "done")) {
        cJSON_ArrayForEach(j, get(final, "jobs"))
        {
            const cJSON *js = get(j, "state"), *je = get(j, "error"), *ji = get(j, "id");
            if (cJSON_IsString(js) && strcmp(js->valuestring, "done"))
                xsc_say("job %s %s%s%s", cJSON_IsString(ji) ? ji->valuestring : "?",
                        js->valuestring, cJSON_IsString(je) ? ": " : "",
                        cJSON_IsString(je) ? je->valuestring : "");
        }
        xsc_say("batch %s %s", id, state);
        rc = XS_EXIT_FAILED;
    } else if (dir) {
        rc = fetch_all(ctx, final, dir);
    }
    cJSON_Delete(final);
    return rc;
}

int xsc_batch_op(xsc_ctx_t *ctx, const char *id, const char *method, const char *suffix,
                 const char *body)
{
    char path[256] = "/v1/batches/", *raw = NULL, line[512];
    if (xsc_http_escape(path + strlen(path), sizeof path - strlen(path), id) ||
        strlen(path) + strlen(suffix) >= sizeof path)
        return xsc_usage_error("batch id too long");
    strcat(path, suffix);
    cJSON *b = NULL;
    xsc_call_t call = {.method = method, .path = path, .body = body};
    int rc = xsc_api_json(ctx, &call, &b, &raw);
    if (rc)
        return rc;
    if (ctx->json) {
        xsc_print_raw(raw);
    } else {
        describe(b, line, sizeof line);
        const cJSON *changed = get(b, "changed");
        if (cJSON_IsNumber(changed))
            printf("%s (%.0f jobs changed)\n", line, changed->valuedouble);
        else
            printf("%s\n", line);
        const cJSON *j;
        cJSON_ArrayForEach(j, get(b, "jobs"))
        {
            const cJSON *ji = get(j, "id"), *jn = get(j, "name"), *js = get(j, "state");
            printf("  %s  %-10s %s\n", cJSON_IsString(ji) ? ji->valuestring : "?",
                   cJSON_IsString(js) ? js->valuestring : "?",
                   cJSON_IsString(jn) ? jn->valuestring : "");
        }
    }
    cJSON_Delete(b);
    free(raw);
    return XS_EXIT_OK;
}

int xsc_cmd_batch(xsc_ctx_t *ctx, int argc, char **argv)
{
    xsc_job_flags_t jf = {0};
    bool wait = false;
    const char *dir = NULL;
    const xs_args_opt_t flags[] = {
        XSC_JOB_FLAGS(jf),
        {"--name", NULL, XS_ARGS_STRING, &jf.name, 0, 0, "N", "the batch's name"},
        {"--wait", NULL, XS_ARGS_BOOL, &wait, 0, 0, NULL, "wait for every job"},
        {"--output-dir", "-o", XS_ARGS_STRING, &dir, 0, 0, "DIR", "wait, then write each result"},
        {0},
    };
    const char **pos = NULL;
    char *body = NULL, *raw = NULL;
    int npos = 0;
    cJSON *frag = NULL, *doc = NULL, *ans = NULL;
    int rc = xsc_args_parse(ctx, argc, argv, flags, XSC_BATCH_USAGE, 1, -1, &pos, &npos);
    if (rc)
        goto out;
    if (dir) {
        struct stat st;
        if (stat(dir, &st) || !S_ISDIR(st.st_mode) || access(dir, W_OK | X_OK)) {
            rc = xsc_usage_error("-o %s: not a folder this user can write into", dir);
            goto out;
        }
    }
    if ((rc = flags_fragment(&jf, &frag)))
        goto out;
    cJSON *elems = cJSON_CreateArray();
    cJSON *whole = NULL;
    if (!elems) {
        rc = xsc_usage_error("out of memory");
        goto out;
    }
    for (int i = 0; !rc && i < npos; i++)
        rc = read_one(pos[i], &jf, frag, elems, npos == 1, &whole);
    if (rc) {
        cJSON_Delete(elems);
        cJSON_Delete(whole);
        goto out;
    }
    if (whole) {
        cJSON_Delete(elems);
        doc = whole;
    } else {
        doc = cJSON_CreateObject();
        cJSON_AddStringToObject(doc, "name", jf.name ? jf.name : "batch");
        cJSON_AddItemToObject(doc, "jobs", elems);
    }
    if (!(body = cJSON_PrintUnformatted(doc))) {
        rc = xsc_usage_error("out of memory");
        goto out;
    }
    xsc_call_t call = {.method = "POST", .path = "/v1/batches", .body = body};
    if ((rc = xsc_api_json(ctx, &call, &ans, &raw)))
        goto out;
    const cJSON *id = get(ans, "id"), *jobs = get(ans, "jobs"), *j;
    if (!cJSON_IsString(id)) {
        xsc_say("the daemon accepted the batch but its answer has no \"id\"");
        rc = XS_EXIT_FAILED;
        goto out;
    }
    if (ctx->json) {
        xsc_print_raw(raw);
    } else {
        printf("%s\n", id->valuestring);
        cJSON_ArrayForEach(j, jobs) if (cJSON_IsString(j)) printf("%s\n", j->valuestring);
    }
    fflush(stdout);
    if (wait || dir)
        rc = xsc_batch_follow(ctx, id->valuestring, dir);
out:
    cJSON_Delete(ans);
    cJSON_Delete(doc);
    cJSON_Delete(frag);
    free(raw);
    free(body);
    free(pos);
    return rc;
}
