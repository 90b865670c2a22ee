/*
 * The serial log queue (see joblog.h). One operation is in progress at a time: an append
 * opens its file (creating the logs folder on ENOENT), writes, closes, each step a uv_fs_*
 * request whose callback starts the next; a read runs in the thread pool. Consecutive appends
 * to the same file are merged into one write when their turn comes.
 */
#include "daemon/joblog.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "proto/buf.h"
#include "proto/error.h"

typedef struct op {
    struct op *next;
    bool is_read;
    char *path; /* append: the file; read: the job folder */
    int tile;
    xs_buf_t data;
    xs_joblog_read_cb cb;
    void *arg;
    /* read results */
    int rc;
    char *text;
    size_t len;
} op_t;

struct xs_joblog {
    uv_loop_t *loop;
    xs_joblog_tap_cb tap;
    void *tap_ctx;
    op_t *head, *tail;
    op_t *cur;
    bool busy, closing, freeing, mkdir_tried;
    uv_fs_t fs;
    uv_work_t work;
    uv_file fd;
    xs_buf_t wbuf;
};

static void run_next(xs_joblog_t *jl);

static void op_free(op_t *o)
{
    free(o->path);
    xs_buf_free(&o->data);
    free(o->text);
    free(o);
}

static void maybe_free(xs_joblog_t *jl)
{
    if (jl->freeing && !jl->busy && !jl->head) {
        xs_buf_free(&jl->wbuf);
        free(jl);
    }
}

int xs_joblog_new(uv_loop_t *loop, xs_joblog_tap_cb tap, void *tap_ctx, xs_joblog_t **out)
{
    xs_joblog_t *jl = calloc(1, sizeof *jl);
    if (!jl)
        return UV_ENOMEM;
    jl->loop = loop;
    jl->tap = tap;
    jl->tap_ctx = tap_ctx;
    *out = jl;
    return 0;
}

static void log_path(char *buf, size_t n, const char *dir, int tile)
{
    if (tile == XS_JOBLOG_PREPASS)
        snprintf(buf, n, "%s/logs/prepass.log", dir);
    else if (tile == XS_JOBLOG_WORKERS)
        snprintf(buf, n, "%s/logs/workers.log", dir);
    else
        snprintf(buf, n, "%s/logs/tile-%04d.log", dir, tile);
}

static void enqueue(xs_joblog_t *jl, op_t *o)
{
    if (jl->tail)
        jl->tail->next = o;
    else
        jl->head = o;
    jl->tail = o;
    if (!jl->busy)
        run_next(jl);
}

void xs_joblog_append(xs_joblog_t *jl, int64_t job, const char *job_dir, int tile, const char *data,
                      size_t len)
{
    if (!jl || !len)
        return;
    if (jl->tap)
        jl->tap(jl->tap_ctx, job, tile, data, len);
    char path[4096];
    log_path(path, sizeof path, job_dir, tile);
    /* Merge into a queued, not yet started append to the same file. */
    if (jl->tail && !jl->tail->is_read && jl->tail != jl->cur && !strcmp(jl->tail->path, path)) {
        xs_buf_append(&jl->tail->data, data, len);
        return;
    }
    op_t *o = calloc(1, sizeof *o);
    if (!o || !(o->path = strdup(path)) || xs_buf_append(&o->data, data, len)) {
        if (o)
            op_free(o);
        fprintf(stderr, "xsd: log append dropped: out of memory\n");
        return;
    }
    o->tile = tile;
    enqueue(jl, o);
}

void xs_joblog_printf(xs_joblog_t *jl, int64_t job, const char *job_dir, int tile, const char *fmt,
                      ...)
{
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (n < 0)
        return;
    if ((size_t)n >= sizeof buf)
        n = sizeof buf - 1;
    xs_joblog_append(jl, job, job_dir, tile, buf, (size_t)n);
}

void xs_joblog_read(xs_joblog_t *jl, const char *job_dir, int tile, xs_joblog_read_cb cb, void *arg)
{
    op_t *o = calloc(1, sizeof *o);
    if (!o || !(o->path = strdup(job_dir)) || jl->closing) {
        if (o)
            op_free(o);
        cb(arg, XS_ENOMEM, NULL, 0);
        return;
    }
    o->is_read = true;
    o->tile = tile;
    o->cb = cb;
    o->arg = arg;
    enqueue(jl, o);
}

/* --- appends --- */

static void op_done(xs_joblog_t *jl)
{
    op_t *o = jl->cur;
    jl->cur = NULL;
    jl->head = o->next;
    if (!jl->head)
        jl->tail = NULL;
    op_free(o);
    jl->busy = false;
    run_next(jl);
}

static void on_close(uv_fs_t *req)
{
    xs_joblog_t *jl = req->data;
    uv_fs_req_cleanup(req);
    op_done(jl);
}

static void on_write(uv_fs_t *req)
{
    xs_joblog_t *jl = req->data;
    if (req->result < 0)
        fprintf(stderr, "xsd: cannot write %s: %s\n", jl->cur->path, uv_strerror((int)req->result));
    uv_fs_req_cleanup(req);
    uv_fs_close(jl->loop, &jl->fs, jl->fd, on_close);
}

static void on_open(uv_fs_t *req);

static void on_mkdir(uv_fs_t *req)
{
    xs_joblog_t *jl = req->data;
    uv_fs_req_cleanup(req);
    uv_fs_open(jl->loop, &jl->fs, jl->cur->path, O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644,
               on_open);
}

static void on_open(uv_fs_t *req)
{
    xs_joblog_t *jl = req->data;
    ssize_t r = req->result;
    uv_fs_req_cleanup(req);
    if (r == UV_ENOENT && !jl->mkdir_tried) {
        jl->mkdir_tried = true;
        char dir[4096];
        snprintf(dir, sizeof dir, "%s", jl->cur->path);
        char *slash = strrchr(dir, '/');
        if (slash)
            *slash = 0;
        uv_fs_mkdir(jl->loop, &jl->fs, dir, 0755, on_mkdir);
        return;
    }
    if (r < 0) {
        fprintf(stderr, "xsd: cannot open %s: %s\n", jl->cur->path, uv_strerror((int)r));
        op_done(jl);
        return;
    }
    jl->fd = (uv_file)r;
    uv_buf_t b = uv_buf_init(jl->cur->data.data, (unsigned)jl->cur->data.len);
    uv_fs_write(jl->loop, &jl->fs, jl->fd, &b, 1, -1, on_write);
}

/* --- reads (thread pool) --- */

static int cmp_names(const struct dirent **a, const struct dirent **b)
{
    return strcmp((*a)->d_name, (*b)->d_name);
}

static int is_tile_log(const struct dirent *e)
{
    size_t n = strlen(e->d_name);
    return !strncmp(e->d_name, "tile-", 5) && n > 9 && !strcmp(e->d_name + n - 4, ".log");
}

static void append_file(xs_buf_t *out, const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return;
    char buf[65536];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, f)) > 0)
        if (xs_buf_append(out, buf, n))
            break;
    fclose(f);
}

static void read_work(uv_work_t *w)
{
    xs_joblog_t *jl = w->data;
    op_t *o = jl->cur;
    xs_buf_t out = XS_BUF_INIT;
    char path[4096];
    if (o->tile != XS_JOBLOG_ALL) {
        log_path(path, sizeof path, o->path, o->tile);
        append_file(&out, path);
    } else {
        snprintf(path, sizeof path, "%s/logs", o->path);
        struct dirent **names = NULL;
        int n = scandir(path, &names, is_tile_log, cmp_names);
        for (int i = 0; i < n; i++) {
            char file[4096 + 300];
            snprintf(file, sizeof file, "%s/%s", path, names[i]->d_name);
            append_file(&out, file);
            free(names[i]);
        }
        free(names);
        log_path(path, sizeof path, o->path, XS_JOBLOG_PREPASS);
        append_file(&out, path);
        log_path(path, sizeof path, o->path, XS_JOBLOG_WORKERS);
        append_file(&out, path);
    }
    if (out.len > XS_JOBLOG_READ_MAX) {
        size_t cut = out.len - XS_JOBLOG_READ_MAX;
        memmove(out.data, out.data + cut, XS_JOBLOG_READ_MAX);
        out.len = XS_JOBLOG_READ_MAX;
        out.data[out.len] = 0;
    }
    o->len = out.len;
    o->text = xs_buf_steal(&out);
    o->rc = o->text ? 0 : XS_ENOMEM;
}

static void read_after(uv_work_t *w, int status)
{
    xs_joblog_t *jl = w->data;
    op_t *o = jl->cur;
    char *text = o->text;
    o->text = NULL;
    o->cb(o->arg, status ? status : o->rc, text, o->len);
    op_done(jl);
}

static void run_next(xs_joblog_t *jl)
{
    if (jl->busy)
        return;
    if (!jl->head) {
        maybe_free(jl);
        return;
    }
    jl->busy = true;
    jl->cur = jl->head;
    jl->mkdir_tried = false;
    jl->fs.data = jl;
    jl->work.data = jl;
    if (jl->cur->is_read) {
        uv_queue_work(jl->loop, &jl->work, read_work, read_after);
        return;
    }
    uv_fs_open(jl->loop, &jl->fs, jl->cur->path, O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644,
               on_open);
}

void xs_joblog_close(xs_joblog_t *jl)
{
    if (!jl)
        return;
    jl->closing = true;
    jl->tap = NULL; /* its target (the event streams) goes away with the daemon's shutdown */
}

void xs_joblog_free(xs_joblog_t *jl)
{
    if (!jl)
        return;
    jl->closing = jl->freeing = true;
    jl->tap = NULL;
    maybe_free(jl);
}
