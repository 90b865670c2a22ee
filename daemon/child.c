/*
 * Child processes over pipes (see child.h). Five handles per child: the process, three pipes
 * (stdin optional) and a grace timer. The child is "finished" when the process has exited and
 * both output pipes are at EOF; if the pipes stay open after the exit (a grandchild holding
 * them), the grace timer finishes it anyway after a second. Finishing calls on_exit once,
 * then closes every handle; the struct is freed when the last close callback has run.
 */
#include "daemon/child.h"

#include <errno.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#include "daemon/isolation.h"
#include "proto/buf.h"

#define LINE_MAX_BYTES 65536
#define GRACE_MS 1000

typedef struct stream {
    uv_pipe_t pipe;
    xs_buf_t line;
    bool open, eof;
    bool is_err;
} stream_t;

struct xs_child {
    uv_process_t proc;
    uv_pipe_t in;
    stream_t out, err;
    uv_timer_t grace;
    int handles_open;
    bool has_in, in_open, exited, finished;
    int64_t exit_status;
    int term_signal;
    int pid;
    uint64_t t_spawn;
    xs_child_cbs_t cbs;
    void *arg;
};

typedef struct child_write {
    uv_write_t req;
    char data[];
} child_write_t;

static void on_closed(uv_handle_t *h)
{
    xs_child_t *c = h->data;
    if (--c->handles_open == 0) {
        xs_buf_free(&c->out.line);
        xs_buf_free(&c->err.line);
        free(c);
    }
}

static void close_handle(xs_child_t *c, uv_handle_t *h)
{
    if (!uv_is_closing(h))
        uv_close(h, on_closed);
}

static void deliver(xs_child_t *c, stream_t *s, const char *line, size_t len)
{
    if (c->finished)
        return;
    void (*cb)(xs_child_t *, void *, const char *, size_t) =
        s->is_err ? c->cbs.on_stderr : c->cbs.on_stdout;
    if (cb)
        cb(c, c->arg, line, len);
}

static void flush_partial(xs_child_t *c, stream_t *s)
{
    if (s->line.len) {
        deliver(c, s, s->line.data, s->line.len);
        xs_buf_reset(&s->line);
    }
}

static void finish(xs_child_t *c)
{
    if (c->finished)
        return;
    flush_partial(c, &c->out);
    flush_partial(c, &c->err);
    if (c->cbs.on_exit)
        c->cbs.on_exit(c, c->arg, c->exit_status, c->term_signal);
    c->finished = true;
    close_handle(c, (uv_handle_t *)&c->proc);
    if (c->has_in)
        close_handle(c, (uv_handle_t *)&c->in);
    close_handle(c, (uv_handle_t *)&c->out.pipe);
    close_handle(c, (uv_handle_t *)&c->err.pipe);
    close_handle(c, (uv_handle_t *)&c->grace);
}

static void maybe_finish(xs_child_t *c)
{
    if (c->exited && c->out.eof && c->err.eof)
        finish(c);
}

static void on_grace(uv_timer_t *t)
{
    finish(t->data);
}

static void on_exit_cb(uv_process_t *p, int64_t status, int signum)
{
    xs_child_t *c = p->data;
    c->exited = true;
    c->exit_status = status;
    c->term_signal = signum;
    if (c->has_in && c->in_open) {
        c->in_open = false;
        close_handle(c, (uv_handle_t *)&c->in);
    }
    maybe_finish(c);
    if (!c->finished)
        uv_timer_start(&c->grace, on_grace, GRACE_MS, 0);
}

static void on_alloc(uv_handle_t *h, size_t suggested, uv_buf_t *buf)
{
    (void)h;
    (void)suggested;
    buf->base = malloc(LINE_MAX_BYTES);
    buf->len = buf->base ? LINE_MAX_BYTES : 0;
}

static void on_read(uv_stream_t *st, ssize_t n, const uv_buf_t *buf)
{
    stream_t *s = (stream_t *)st; /* the pipe is the first member */
    xs_child_t *c = st->data;
    if (n > 0) {
        const char *p = buf->base, *end = buf->base + n;
        while (p < end) {
            const char *nl = memchr(p, '\n', (size_t)(end - p));
            size_t take = nl ? (size_t)(nl - p) : (size_t)(end - p);
            if (s->line.len + take > LINE_MAX_BYTES) {
                flush_partial(c, s);
                if (take > LINE_MAX_BYTES) {
                    deliver(c, s, p, LINE_MAX_BYTES);
                    p += LINE_MAX_BYTES;
                    continue;
                }
            }
            if (nl) {
                /* Lines go through the buffer even when whole in this read, for the NUL
                 * the callback is promised. */
                xs_buf_append(&s->line, p, take);
                if (s->line.len)
                    flush_partial(c, s);
                else
                    deliver(c, s, "", 0);
                p = nl + 1;
            } else {
                xs_buf_append(&s->line, p, take);
                p = end;
            }
        }
    }
    free(buf->base);
    if (n < 0) {
        s->eof = true;
        uv_read_stop(st);
        maybe_finish(c);
    }
}

static int spawn(uv_loop_t *loop, const char *file, char *const *args, bool with_stdin,
                 bool isolate, const xs_child_cbs_t *cbs, void *arg, xs_child_t **out)
{
    *out = NULL;
    /* Through xsd's exec wrapper once isolation is set up (limits, user: isolation.h). */
    char **wrapped = NULL;
    if (isolate && xs_isolation_active() && !(wrapped = xs_isolation_wrap(file, args)))
        return UV_ENOMEM;
    xs_child_t *c = calloc(1, sizeof *c);
    if (!c) {
        free(wrapped);
        return UV_ENOMEM;
    }
    c->cbs = *cbs;
    c->arg = arg;
    c->has_in = with_stdin;
    c->out.is_err = false;
    c->err.is_err = true;
    uv_pipe_init(loop, &c->out.pipe, 0);
    uv_pipe_init(loop, &c->err.pipe, 0);
    uv_timer_init(loop, &c->grace);
    c->handles_open = 3;
    if (with_stdin) {
        uv_pipe_init(loop, &c->in, 0);
        c->handles_open++;
    }
    c->proc.data = c->out.pipe.data = c->err.pipe.data = c->grace.data = c->in.data = c;

    uv_stdio_container_t stdio[3];
    if (with_stdin) {
        stdio[0].flags = UV_CREATE_PIPE | UV_READABLE_PIPE;
        stdio[0].data.stream = (uv_stream_t *)&c->in;
    } else {
        stdio[0].flags = UV_IGNORE;
    }
    stdio[1].flags = UV_CREATE_PIPE | UV_WRITABLE_PIPE;
    stdio[1].data.stream = (uv_stream_t *)&c->out.pipe;
    stdio[2].flags = UV_CREATE_PIPE | UV_WRITABLE_PIPE;
    stdio[2].data.stream = (uv_stream_t *)&c->err.pipe;
    uv_process_options_t opt = {
        .exit_cb = on_exit_cb,
        .file = file,
        .args = (char **)args,
        .stdio_count = 3,
        .stdio = stdio,
    };
    if (wrapped) {
        opt.file = wrapped[0];
        opt.args = wrapped;
    }
    int rc = uv_spawn(loop, &c->proc, &opt);
    free(wrapped);
    c->handles_open++; /* the process handle is initialised even when the spawn fails */
    if (rc) {
        c->finished = true; /* no callbacks from here on */
        /* Close every handle; the struct goes with the last. */
        close_handle(c, (uv_handle_t *)&c->proc);
        if (with_stdin)
            close_handle(c, (uv_handle_t *)&c->in);
        close_handle(c, (uv_handle_t *)&c->out.pipe);
        close_handle(c, (uv_handle_t *)&c->err.pipe);
        close_handle(c, (uv_handle_t *)&c->grace);
        return rc;
    }
    c->pid = c->proc.pid;
    c->t_spawn = uv_hrtime();
    c->in_open = with_stdin;
    c->out.open = c->err.open = true;
    uv_read_start((uv_stream_t *)&c->out.pipe, on_alloc, on_read);
    uv_read_start((uv_stream_t *)&c->err.pipe, on_alloc, on_read);
    *out = c;
    return 0;
}

int xs_child_spawn(uv_loop_t *loop, const char *file, char *const *args, bool with_stdin,
                   const xs_child_cbs_t *cbs, void *arg, xs_child_t **out)
{
    return spawn(loop, file, args, with_stdin, true, cbs, arg, out);
}

int xs_child_spawn_tool(uv_loop_t *loop, const char *file, char *const *args,
                        const xs_child_cbs_t *cbs, void *arg, xs_child_t **out)
{
    return spawn(loop, file, args, false, false, cbs, arg, out);
}

static void on_write(uv_write_t *req, int status)
{
    (void)status;
    free(req);
}

int xs_child_write(xs_child_t *c, const char *data, size_t len)
{
    if (!c->has_in || !c->in_open || c->exited)
        return UV_EPIPE;
    child_write_t *w = malloc(sizeof *w + len);
    if (!w)
        return UV_ENOMEM;
    memcpy(w->data, data, len);
    uv_buf_t b = uv_buf_init(w->data, (unsigned)len);
    int rc = uv_write(&w->req, (uv_stream_t *)&c->in, &b, 1, on_write);
    if (rc)
        free(w);
    return rc;
}

void xs_child_close_stdin(xs_child_t *c)
{
    if (c->has_in && c->in_open) {
        c->in_open = false;
        close_handle(c, (uv_handle_t *)&c->in);
    }
}

void xs_child_kill(xs_child_t *c, int signum)
{
    if (!c->exited)
        uv_process_kill(&c->proc, signum);
}

void xs_child_renice(xs_child_t *c, int nice)
{
    if (nice > 0 && !c->exited) {
        errno = 0;
        int cur = getpriority(PRIO_PROCESS, (id_t)c->pid);
        if (errno == 0)
            setpriority(PRIO_PROCESS, (id_t)c->pid, cur + nice > 19 ? 19 : cur + nice);
    }
}

int xs_child_pid(const xs_child_t *c)
{
    return c->pid;
}

double xs_child_age(const xs_child_t *c)
{
    return (double)(uv_hrtime() - c->t_spawn) / 1e9;
}
