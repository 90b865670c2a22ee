/*
 * Static files of the web page and benchmark CSVs (see web.h): path checks on the loop
 * thread, realpath confinement and the read in the thread pool.
 */
#include "daemon/web.h"

#include <cjson/cJSON.h>
#include <dirent.h>
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include "daemon/daemon.h"
#include "daemon/reply.h"
#include "proto/buf.h"
#include "proto/scene.h"

#ifndef XS_WEB_INSTALL_DIR
#define XS_WEB_INSTALL_DIR "/usr/local/share/xsfarm/web"
#endif
#ifndef XS_WEB_SOURCE_DIR
#define XS_WEB_SOURCE_DIR ""
#endif
#ifndef XS_BUILD_ROOT
#define XS_BUILD_ROOT ""
#endif

#define WEB_HEADERS                                                                                \
    "X-Content-Type-Options: nosniff\r\n"                                                          \
    "Cache-Control: no-cache\r\n"                                                                  \
    "Content-Security-Policy: default-src 'self'; img-src 'self' blob: data:; "                    \
    "style-src 'self'; script-src 'self'; connect-src 'self'; frame-ancestors 'none'\r\n"

static int real_dir(char **slot, const char *flag, xs_error_t *err)
{
    char real[PATH_MAX];
    struct stat st;
    if (!realpath(*slot, real))
        return xs_error_set(err, XS_EUSAGE, flag, "%s: %s", *slot, strerror(errno));
    if (stat(real, &st) || !S_ISDIR(st.st_mode))
        return xs_error_set(err, XS_EUSAGE, flag, "%s is not a folder", real);
    char *copy = strdup(real);
    if (!copy)
        return xs_error_set(err, XS_ENOMEM, flag, "out of memory");
    free(*slot);
    *slot = copy;
    return 0;
}

/* Is the running binary inside the build tree? Then the page comes from the source tree. */
static bool running_from_build_tree(void)
{
    char self[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    size_t b = strlen(XS_BUILD_ROOT);
    if (n <= 0 || !b)
        return false;
    self[n] = 0;
    return !strncmp(self, XS_BUILD_ROOT, b) && self[b] == '/';
}

int xs_web_config(char **web_root, char **bench_dir, xs_error_t *err)
{
    int rc;
    if (*bench_dir && (rc = real_dir(bench_dir, "--bench-dir", err)))
        return rc;
    if (*web_root)
        return real_dir(web_root, "--web-root", err);
    const char *def =
        running_from_build_tree() && XS_WEB_SOURCE_DIR[0] ? XS_WEB_SOURCE_DIR : XS_WEB_INSTALL_DIR;
    if (!(*web_root = strdup(def)))
        return xs_error_set(err, XS_ENOMEM, "--web-root", "out of memory");
    xs_error_t ignored = {0};
    if (real_dir(web_root, "--web-root", &ignored)) {
        /* No page installed: keep the path for the 404's message. */
    }
    return 0;
}

const char *xs_web_content_type(const char *name)
{
    static const struct {
        const char *ext, *type;
    } types[] = {
        {".html", "text/html; charset=utf-8"},
        {".css", "text/css; charset=utf-8"},
        {".js", "text/javascript; charset=utf-8"},
        {".mjs", "text/javascript; charset=utf-8"},
        {".json", "application/json"},
        {".svg", "image/svg+xml"},
        {".png", "image/png"},
        {".ico", "image/x-icon"},
        {".txt", "text/plain; charset=utf-8"},
        {".csv", "text/csv; charset=utf-8"},
    };
    const char *dot = strrchr(name, '.');
    if (dot && !strchr(dot, '/'))
        for (size_t i = 0; i < sizeof types / sizeof *types; i++)
            if (!strcasecmp(dot, types[i].ext))
                return types[i].type;
    return "application/octet-stream";
}

/* --- a confined read in the thread pool --- */

typedef struct read_req {
    uv_work_t work;
    xs_conn_t *conn;
    xs_http_request_t *req;
    char *root, *rel;
    const char *type;
    const char *extra;
    char *data;
    size_t len;
    int rc;
    char error[512];
} read_req_t;

static void read_work(uv_work_t *w)
{
    read_req_t *r = w->data;
    char *abs = NULL;
    xs_error_t err = {0};
    if (xs_path_confine(r->root, r->root, r->rel, "path", &abs, &err)) {
        r->rc = XS_ENOT_FOUND;
        snprintf(r->error, sizeof r->error, "no file %s here", r->rel);
        return;
    }
    int rc = xs_buf_read_file(abs, &r->data, &r->len);
    free(abs);
    if (rc == XS_ENOMEM) {
        r->rc = XS_ENOMEM;
    } else if (rc == -EIO) {
        r->rc = XS_EIO;
        snprintf(r->error, sizeof r->error, "cannot read %s", r->rel);
    } else if (rc) {
        r->rc = XS_ENOT_FOUND;
        snprintf(r->error, sizeof r->error, "cannot open %s: %s", r->rel, xs_strerror(rc));
    }
}

static void read_after(uv_work_t *w, int status)
{
    read_req_t *r = w->data;
    int rc = status ? XS_EINTERNAL : r->rc;
    if (rc)
        xs_conn_fail(r->conn, rc, "path", "%s", r->error[0] ? r->error : "cannot read the file");
    else
        xs_conn_respond(r->conn, 200, r->type, r->data ? r->data : "", r->len, r->extra);
    xs_conn_unref(r->conn);
    xs_http_request_free(r->req);
    free(r->data);
    free(r->root);
    free(r->rel);
    free(r);
}

bool xs_web_send_confined(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, const char *root,
                          const char *rel, const char *extra)
{
    read_req_t *r = calloc(1, sizeof *r);
    if (!r || !(r->root = strdup(root)) || !(r->rel = strdup(rel))) {
        if (r) {
            free(r->root);
            free(r);
        }
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    r->conn = c;
    r->req = req;
    r->type = xs_web_content_type(rel);
    r->extra = extra;
    r->work.data = r;
    if (uv_queue_work(d->loop, &r->work, read_work, read_after)) {
        free(r->root);
        free(r->rel);
        free(r);
        xs_conn_fail(c, XS_EINTERNAL, NULL, "cannot queue the read");
        return false;
    }
    xs_conn_ref(c);
    return true;
}

/* Joins decoded segments with "/" into out; false when too long. */
static bool join_segments(char segs[][XS_HTTP_SEGMENT_MAX], int from, int n, char *out, size_t size)
{
    size_t len = 0;
    out[0] = 0;
    for (int i = from; i < n; i++) {
        int k = snprintf(out + len, size - len, "%s%s", i > from ? "/" : "", segs[i]);
        if (k < 0 || (size_t)k >= size - len)
            return false;
        len += (size_t)k;
    }
    return len > 0;
}

#define WEB_MAX_SEGMENTS 5

bool xs_web_try(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req)
{
    if (req->method != XS_HTTP_GET && req->method != XS_HTTP_HEAD)
        return false;
    const char *p = req->path;
    bool index = !strcmp(p, "/") || !strcmp(p, "/index.html");
    if (!index && strncmp(p, "/web/", 5))
        return false;
    xs_conn_set_route(c, index ? "/" : "/web/*");
    char rel[1024];
    if (index) {
        snprintf(rel, sizeof rel, "index.html");
    } else {
        char segs[WEB_MAX_SEGMENTS][XS_HTTP_SEGMENT_MAX];
        int n = 0;
        xs_error_t err = {0};
        if (xs_http_path_split(p, segs, WEB_MAX_SEGMENTS, &n, &err)) {
            xs_conn_respond_error(c, &err);
            xs_http_request_free(req);
            return true;
        }
        if (n < 2 || !join_segments(segs, 1, n, rel, sizeof rel)) {
            xs_conn_fail(c, XS_ENOT_FOUND, "path", "no file %s", p);
            xs_http_request_free(req);
            return true;
        }
    }
    if (!d->cfg->web_root) {
        xs_conn_fail(c, XS_ENOT_FOUND, "path", "this xsd has no web page (give --web-root)");
        xs_http_request_free(req);
        return true;
    }
    if (!xs_web_send_confined(d, c, req, d->cfg->web_root, rel, WEB_HEADERS))
        xs_http_request_free(req);
    return true;
}

/* --- every job's events --- */

bool xs_web_all_events(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                       char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)req;
    (void)caps;
    char first[96];
    snprintf(first, sizeof first, "{\"event\":\"hello\",\"time\":%.3f}", xs_now());
    xs_events_subscribe(d->events, c, XS_EVENTS_ALL, first, false);
    return false;
}

/* --- benchmark CSVs --- */

typedef struct list_req {
    uv_work_t work;
    xs_conn_t *conn;
    char *root;
    cJSON *files;
    int rc;
} list_req_t;

static void list_dir(list_req_t *l, const char *dir, const char *prefix, int depth)
{
    DIR *dp = opendir(dir);
    if (!dp)
        return;
    struct dirent *e;
    while ((e = readdir(dp)) && cJSON_GetArraySize(l->files) < 1000) {
        if (e->d_name[0] == '.')
            continue;
        char path[PATH_MAX], rel[PATH_MAX];
        if (snprintf(path, sizeof path, "%s/%s", dir, e->d_name) >= (int)sizeof path ||
            snprintf(rel, sizeof rel, "%s%s%s", prefix, prefix[0] ? "/" : "", e->d_name) >=
                (int)sizeof rel)
            continue;
        struct stat st;
        if (lstat(path, &st))
            continue;
        if (S_ISDIR(st.st_mode) && depth < 4) {
            list_dir(l, path, rel, depth + 1);
        } else if (S_ISREG(st.st_mode)) {
            size_t n = strlen(e->d_name);
            if (n > 4 && !strcmp(e->d_name + n - 4, ".csv"))
                cJSON_AddItemToArray(l->files, cJSON_CreateString(rel));
        }
    }
    closedir(dp);
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static void list_work(uv_work_t *w)
{
    list_req_t *l = w->data;
    list_dir(l, l->root, "", 0);
    /* sorted, for a stable answer */
    int n = cJSON_GetArraySize(l->files);
    char **names = calloc((size_t)n + 1, sizeof *names);
    if (!names)
        return;
    int k = 0;
    for (cJSON *it = l->files->child; it; it = it->next)
        names[k++] = it->valuestring;
    qsort(names, (size_t)n, sizeof *names, cmp_str);
    cJSON *sorted = cJSON_CreateArray();
    for (int i = 0; i < n; i++)
        cJSON_AddItemToArray(sorted, cJSON_CreateString(names[i]));
    free(names);
    cJSON_Delete(l->files);
    l->files = sorted;
}

static void list_after(uv_work_t *w, int status)
{
    list_req_t *l = w->data;
    if (status) {
        xs_conn_fail(l->conn, XS_EINTERNAL, NULL, "cannot list the benchmark folder");
        cJSON_Delete(l->files);
    } else {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddItemToObject(o, "files", l->files);
        xs_reply_json(l->conn, 200, o);
    }
    xs_conn_unref(l->conn);
    free(l->root);
    free(l);
}

bool xs_web_bench_list(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                       char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    (void)req;
    if (!d->cfg->bench_dir) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddArrayToObject(o, "files");
        cJSON_AddNullToObject(o, "dir");
        xs_reply_json(c, 200, o);
        return false;
    }
    list_req_t *l = calloc(1, sizeof *l);
    if (!l || !(l->root = strdup(d->cfg->bench_dir)) || !(l->files = cJSON_CreateArray())) {
        if (l)
            free(l->root);
        free(l);
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    l->conn = c;
    l->work.data = l;
    if (uv_queue_work(d->loop, &l->work, list_work, list_after)) {
        cJSON_Delete(l->files);
        free(l->root);
        free(l);
        xs_conn_fail(c, XS_EINTERNAL, NULL, "cannot queue the listing");
        return false;
    }
    xs_conn_ref(c);
    return false;
}

bool xs_web_bench_file(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                       char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    const char *path = NULL;
    for (size_t i = 0; i < req->n_query; i++) {
        if (!strcmp(req->query[i].key, "path")) {
            path = req->query[i].value;
        } else {
            xs_conn_fail(c, XS_EUNKNOWN_FIELD, req->query[i].key, "unknown query parameter (path)");
            return false;
        }
    }
    if (!path || !path[0]) {
        xs_conn_fail(c, XS_EMISSING_FIELD, "path", "give ?path=NAME.csv (see GET /v1/bench)");
        return false;
    }
    if (!d->cfg->bench_dir) {
        xs_conn_fail(c, XS_ENOT_FOUND, "path", "this xsd has no --bench-dir");
        return false;
    }
    size_t n = strlen(path);
    if (path[0] == '/' || n < 5 || strcmp(path + n - 4, ".csv")) {
        xs_conn_fail(c, XS_EBAD_PATH, "path", "must be a relative path to a .csv file, got '%s'",
                     path);
        return false;
    }
    return xs_web_send_confined(d, c, req, d->cfg->bench_dir, path, NULL);
}
