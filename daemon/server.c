/*
 * Listeners and connections of xsd (see server.h for the invariants).
 *
 * A connection's life: accepted, reading; bytes are appended to its input buffer and
 * process() feeds them to the framer while no request is being answered. A complete request
 * marks the connection busy and goes to the dispatcher; the answer (now or later) clears busy
 * and process() runs again for pipelined bytes. Errors of framing are answered with the JSON
 * error and Connection: close, then the connection closes once its writes have drained.
 * conn_close() is the only way out: it tells a stream owner, stops reading and closes both
 * handles; the struct goes when both close callbacks have run and no reference is left.
 */
#include "daemon/server.h"
#include "daemon/sockdir.h"

#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#define READ_CHUNK 65536

struct xs_conn {
    union {
        uv_stream_t stream;
        uv_pipe_t pipe;
        uv_tcp_t tcp;
    } h;
    uv_timer_t timer;
    int handles_open;
    xs_server_t *srv;
    xs_conn_t *prev, *next;
    bool tcp;
    xs_http_conn_t http;
    xs_buf_t in;
    size_t in_off;
    bool busy, streaming, stream_chunked, closed, close_after_write, eof, reading, processing,
        header_armed;
    void (*on_close)(xs_conn_t *, void *);
    void *on_close_arg;
    int refs;
    size_t queued;
    int writes_pending;
    /* The request being answered. */
    bool keep_alive, head;
    int http_minor;
    const char *route;
    uint64_t t_req;
};

struct xs_server {
    unsigned long long n_evicted; /* idle connections closed at the connection limit */
    uv_loop_t *loop;
    const xs_config_t *cfg;
    uv_pipe_t pipe;
    uv_tcp_t tcp;
    bool have_pipe, have_tcp;
    int listeners_open;
    char *socket_path;
    int tcp_port;
    xs_server_dispatch_cb dispatch;
    xs_server_observe_cb observe;
    void *ctx;
    xs_conn_t *conns;
    int n_conns;
    bool closing;
    xs_http_limits_t limits;
};

typedef struct wreq {
    uv_write_t req;
    xs_conn_t *c;
    size_t len;
    char *data;
} wreq_t;

static void process(xs_conn_t *c);
static void conn_close(xs_conn_t *c);
static void on_read(uv_stream_t *st, ssize_t nread, const uv_buf_t *buf);

static void server_maybe_free(xs_server_t *s)
{
    if (!s->closing || s->listeners_open || s->conns)
        return;
    free(s->socket_path);
    free(s);
}

static void conn_maybe_free(xs_conn_t *c)
{
    if (c->handles_open || c->refs)
        return;
    xs_server_t *s = c->srv;
    if (c->prev)
        c->prev->next = c->next;
    else
        s->conns = c->next;
    if (c->next)
        c->next->prev = c->prev;
    s->n_conns--;
    xs_http_conn_close(&c->http);
    xs_buf_free(&c->in);
    free(c);
    server_maybe_free(s);
}

static void on_handle_closed(uv_handle_t *h)
{
    xs_conn_t *c = h->data;
    c->handles_open--;
    conn_maybe_free(c);
}

void xs_conn_ref(xs_conn_t *c)
{
    c->refs++;
}

void xs_conn_unref(xs_conn_t *c)
{
    if (!c)
        return;
    c->refs--;
    conn_maybe_free(c);
}

bool xs_conn_is_tcp(const xs_conn_t *c)
{
    return c->tcp;
}

void xs_conn_set_route(xs_conn_t *c, const char *route)
{
    c->route = route;
}

static void conn_close(xs_conn_t *c)
{
    if (c->closed)
        return;
    c->closed = true;
    if (c->on_close) {
        void (*cb)(xs_conn_t *, void *) = c->on_close;
        c->on_close = NULL;
        cb(c, c->on_close_arg);
    }
    c->streaming = false;
    uv_read_stop(&c->h.stream);
    uv_timer_stop(&c->timer);
    uv_close((uv_handle_t *)&c->h.stream, on_handle_closed);
    uv_close((uv_handle_t *)&c->timer, on_handle_closed);
}

static void on_write(uv_write_t *req, int status)
{
    wreq_t *w = (wreq_t *)req;
    xs_conn_t *c = w->c;
    c->queued -= w->len;
    c->writes_pending--;
    free(w->data);
    free(w);
    if (status < 0)
        conn_close(c);
    else if (!c->writes_pending && c->close_after_write)
        conn_close(c);
    xs_conn_unref(c);
}

/* Queues b's bytes (taking them over: b is left empty). Cuts the connection when its queue
 * would pass the cap; one write larger than the cap is allowed onto an empty queue, so a big
 * result file can still be fetched by a reader that keeps up. */
static int conn_write(xs_conn_t *c, xs_buf_t *b)
{
    if (c->closed) {
        xs_buf_free(b);
        return -ECANCELED;
    }
    if (!b->len) {
        xs_buf_free(b);
        return 0;
    }
    if (c->queued && c->queued + b->len > c->srv->cfg->max_write_queue) {
        fprintf(stderr, "xsd: connection cut: %zu bytes already queued to a slow reader\n",
                c->queued);
        xs_buf_free(b);
        conn_close(c);
        return -ENOBUFS;
    }
    wreq_t *w = malloc(sizeof *w);
    if (!w) {
        xs_buf_free(b);
        conn_close(c);
        return XS_ENOMEM;
    }
    w->c = c;
    w->len = b->len;
    w->data = b->data;
    xs_buf_init(b);
    uv_buf_t ub = uv_buf_init(w->data, (unsigned)w->len);
    int rc = uv_write(&w->req, &c->h.stream, &ub, 1, on_write);
    if (rc) {
        free(w->data);
        free(w);
        conn_close(c);
        return rc;
    }
    c->queued += w->len;
    c->writes_pending++;
    xs_conn_ref(c);
    return 0;
}

static void on_timer(uv_timer_t *t)
{
    xs_conn_t *c = t->data;
    if (c->closed || c->busy)
        return;
    xs_http_phase_t phase = xs_http_conn_phase(&c->http);
    if (phase == XS_HTTP_HEADERS || phase == XS_HTTP_BODY) {
        /* Slow loris: the head did not arrive in time, or the body stopped coming for the
         * idle time. Say so, then hang up. */
        xs_error_t err = {0};
        if (phase == XS_HTTP_HEADERS)
            xs_error_set(&err, XS_EINVALID_FIELD, "headers",
                         "the request head was not complete within %g s",
                         c->srv->cfg->header_timeout);
        else
            xs_error_set(&err, XS_EINVALID_FIELD, "body",
                         "the request body stalled: no byte for %g s", c->srv->cfg->idle_timeout);
        xs_buf_t body = XS_BUF_INIT, out = XS_BUF_INIT;
        if (!xs_http_error_json(&body, &err) &&
            !xs_http_response(&out, 408, "application/json", body.data, body.len, false, NULL)) {
            c->close_after_write = true;
            xs_buf_free(&body);
            if (!conn_write(c, &out))
                return;
        }
        xs_buf_free(&body);
        xs_buf_free(&out);
    }
    conn_close(c);
}

/* Arms the timer for the connection's phase; none while the daemon is answering. The head's
 * deadline counts from its first byte: armed once, not pushed back by each trickled byte. */
static void conn_arm_timer(xs_conn_t *c)
{
    if (c->closed)
        return;
    if (c->busy) {
        uv_timer_stop(&c->timer);
        c->header_armed = false;
        return;
    }
    const xs_config_t *cfg = c->srv->cfg;
    if (xs_http_conn_phase(&c->http) == XS_HTTP_HEADERS) {
        if (!c->header_armed)
            uv_timer_start(&c->timer, on_timer, (uint64_t)(cfg->header_timeout * 1000), 0);
        c->header_armed = true;
        return;
    }
    c->header_armed = false;
    uv_timer_start(&c->timer, on_timer, (uint64_t)(cfg->idle_timeout * 1000), 0);
}

static void on_alloc(uv_handle_t *h, size_t suggested, uv_buf_t *buf)
{
    (void)h;
    (void)suggested;
    buf->base = malloc(READ_CHUNK);
    buf->len = buf->base ? READ_CHUNK : 0;
}

static void conn_update_reading(xs_conn_t *c)
{
    if (c->closed || c->eof)
        return;
    size_t pending = c->in.len - c->in_off;
    bool want = !c->busy || pending < c->srv->cfg->max_header + READ_CHUNK;
    if (want && !c->reading) {
        if (!uv_read_start(&c->h.stream, on_alloc, on_read))
            c->reading = true;
    } else if (!want && c->reading) {
        uv_read_stop(&c->h.stream);
        c->reading = false;
    }
}

static void on_read(uv_stream_t *st, ssize_t nread, const uv_buf_t *buf)
{
    xs_conn_t *c = st->data;
    if (nread > 0) {
        int rc = xs_buf_append(&c->in, buf->base, (size_t)nread);
        free(buf->base);
        if (rc) {
            conn_close(c);
            return;
        }
        process(c);
        conn_arm_timer(c);
        return;
    }
    free(buf->base);
    if (nread == 0)
        return;
    /* EOF or error. A request still being answered (not a stream) gets its answer first. */
    c->eof = true;
    c->reading = false;
    uv_read_stop(st);
    if (c->busy && !c->streaming && nread == UV_EOF)
        c->close_after_write = true;
    else
        conn_close(c);
}

static void send_continue(xs_conn_t *c)
{
    xs_buf_t b = XS_BUF_INIT;
    if (!xs_buf_append_str(&b, "HTTP/1.1 100 Continue\r\n\r\n"))
        conn_write(c, &b);
    xs_buf_free(&b);
}

static void answer_framing_error(xs_conn_t *c, const xs_error_t *err)
{
    c->busy = true;
    c->keep_alive = false;
    c->head = false;
    c->route = "unmatched";
    c->t_req = uv_hrtime();
    xs_conn_respond_error(c, err);
}

static void process(xs_conn_t *c)
{
    if (c->processing)
        return;
    c->processing = true;
    while (!c->closed && !c->busy && c->in.len > c->in_off) {
        size_t consumed = 0;
        xs_http_request_t *req = NULL;
        xs_error_t err = {0};
        int rc = xs_http_feed(&c->http, c->in.data + c->in_off, c->in.len - c->in_off, &consumed,
                              &req, &err);
        if (rc < 0) {
            c->in_off = c->in.len;
            answer_framing_error(c, &err);
            break;
        }
        c->in_off += consumed;
        if (xs_http_conn_take_continue(&c->http))
            send_continue(c);
        if (!req)
            break;
        c->busy = true;
        c->keep_alive = req->keep_alive && !c->srv->closing;
        c->head = req->method == XS_HTTP_HEAD;
        c->http_minor = req->http_minor;
        c->route = "unmatched";
        c->t_req = uv_hrtime();
        uv_timer_stop(&c->timer);
        c->header_armed = false;
        c->srv->dispatch(c->srv->ctx, c, req);
    }
    if (c->in_off == c->in.len) {
        xs_buf_reset(&c->in);
        c->in_off = 0;
    } else if (c->in_off > READ_CHUNK) {
        memmove(c->in.data, c->in.data + c->in_off, c->in.len - c->in_off);
        c->in.len -= c->in_off;
        c->in.data[c->in.len] = 0;
        c->in_off = 0;
    }
    c->processing = false;
    if (!c->closed && c->eof && !c->busy && !c->writes_pending)
        conn_close(c);
    conn_update_reading(c);
}

/* The current request has been answered (or its stream ended). */
static void after_answer(xs_conn_t *c)
{
    c->busy = false;
    c->streaming = false;
    c->on_close = NULL;
    if (c->closed)
        return;
    if (!c->keep_alive || c->eof) {
        c->close_after_write = true;
        if (!c->writes_pending)
            conn_close(c);
        return;
    }
    conn_arm_timer(c);
    if (!c->processing)
        process(c);
}

static void observe(xs_conn_t *c, int status)
{
    if (c->srv->observe)
        c->srv->observe(c->srv->ctx, c->route ? c->route : "unmatched", status,
                        (double)(uv_hrtime() - c->t_req) / 1e9);
}

int xs_conn_respond(xs_conn_t *c, int status, const char *content_type, const void *body,
                    size_t len, const char *extra_headers)
{
    if (!c->busy || c->streaming)
        return XS_EINTERNAL;
    observe(c, status);
    if (c->closed) {
        after_answer(c);
        return -ECANCELED;
    }
    xs_buf_t out = XS_BUF_INIT;
    int rc = xs_http_response(&out, status, content_type, body, len, c->keep_alive, extra_headers);
    if (rc) {
        xs_buf_free(&out);
        c->keep_alive = false;
        after_answer(c);
        return rc;
    }
    if (c->head && out.len >= len)
        out.len -= len;
    rc = conn_write(c, &out);
    after_answer(c);
    return rc;
}

int xs_conn_respond_error(xs_conn_t *c, const xs_error_t *err)
{
    xs_buf_t body = XS_BUF_INIT;
    int status = xs_err_http_status(err->code);
    if (xs_http_error_json(&body, err)) {
        xs_buf_free(&body);
        return xs_conn_respond(c, 500, "text/plain", "out of memory\n", 14, NULL);
    }
    const char *extra = NULL;
    if (status == 401)
        extra = "WWW-Authenticate: Bearer realm=\"xsd\"\r\n";
    int rc = xs_conn_respond(c, status, "application/json", body.data, body.len, extra);
    xs_buf_free(&body);
    return rc;
}

int xs_conn_fail(xs_conn_t *c, int code, const char *field, const char *fmt, ...)
{
    xs_error_t err = {0};
    char msg[XS_ERROR_MESSAGE_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    xs_error_set(&err, code, field, "%s", msg);
    return xs_conn_respond_error(c, &err);
}

int xs_conn_stream_begin(xs_conn_t *c, int status, const char *content_type,
                         void (*on_close)(xs_conn_t *c, void *arg), void *arg)
{
    if (!c->busy || c->streaming)
        return XS_EINTERNAL;
    observe(c, status);
    if (c->closed) {
        after_answer(c);
        return -ECANCELED;
    }
    xs_buf_t out = XS_BUF_INIT;
    int rc;
    if (c->http_minor >= 1) {
        c->stream_chunked = true;
        rc = xs_http_chunked_head(&out, status, content_type, c->keep_alive, NULL);
    } else {
        /* HTTP/1.0 has no chunks: the body ends when the connection does. */
        c->stream_chunked = false;
        c->keep_alive = false;
        rc = xs_buf_printf(&out,
                           "HTTP/1.0 %d %s\r\nServer: xsfarm\r\nContent-Type: %s\r\n"
                           "Connection: close\r\n\r\n",
                           status, xs_http_status_reason(status), content_type);
    }
    if (rc) {
        xs_buf_free(&out);
        c->keep_alive = false;
        after_answer(c);
        return rc;
    }
    c->streaming = true;
    c->on_close = on_close;
    c->on_close_arg = arg;
    rc = conn_write(c, &out);
    if (rc)
        return rc; /* conn_write closed it; on_close ran */
    if (c->head)
        xs_conn_stream_end(c);
    return 0;
}

int xs_conn_stream_write(xs_conn_t *c, const void *data, size_t len)
{
    if (c->closed || !c->streaming)
        return -ECANCELED;
    if (c->head || !len)
        return 0;
    xs_buf_t out = XS_BUF_INIT;
    int rc = c->stream_chunked ? xs_http_chunk(&out, data, len) : xs_buf_append(&out, data, len);
    if (rc) {
        xs_buf_free(&out);
        conn_close(c);
        return rc;
    }
    return conn_write(c, &out);
}

void xs_conn_stream_end(xs_conn_t *c)
{
    if (!c->streaming)
        return;
    c->on_close = NULL;
    if (!c->closed) {
        if (c->stream_chunked && !c->head) {
            xs_buf_t out = XS_BUF_INIT;
            if (!xs_http_chunk_end(&out))
                conn_write(c, &out);
            xs_buf_free(&out);
        } else if (!c->stream_chunked) {
            c->keep_alive = false;
        }
    }
    after_answer(c);
}

/* At the connection limit, makes room for a new connection by closing the oldest one that is
 * doing nothing: no request being answered or streamed, no unprocessed input and no answer
 * still being written (idle keep-alive connections, and clients that opened a connection
 * but sent no complete head: the header timeout would cut them later anyway). So a crowd of
 * idle connections cannot keep a working client out. Returns false when every connection is
 * busy. The list is newest first, so the last match is the oldest. */
static bool evict_idle(xs_server_t *s, xs_conn_t *fresh)
{
    xs_conn_t *victim = NULL;
    for (xs_conn_t *c = s->conns; c; c = c->next)
        if (c != fresh && !c->closed && !c->busy && !c->streaming && !c->writes_pending &&
            c->in.len == c->in_off)
            victim = c;
    if (!victim)
        return false;
    s->n_evicted++;
    if (s->n_evicted == 1 || s->n_evicted % 1000 == 0)
        fprintf(stderr,
                "xsd: at the connection limit (%d): closing the longest idle connection to "
                "admit a new one (%llu so far)\n",
                s->cfg->max_connections, (unsigned long long)s->n_evicted);
    conn_close(victim);
    return true;
}

static void on_connection(uv_stream_t *listener, int status)
{
    xs_server_t *s = listener->data;
    if (status < 0 || s->closing)
        return;
    xs_conn_t *c = calloc(1, sizeof *c);
    if (!c)
        return;
    c->srv = s;
    c->tcp = listener == (uv_stream_t *)&s->tcp;
    int rc = c->tcp ? uv_tcp_init(s->loop, &c->h.tcp) : uv_pipe_init(s->loop, &c->h.pipe, 0);
    if (rc) {
        free(c);
        return;
    }
    uv_timer_init(s->loop, &c->timer);
    c->handles_open = 2;
    c->h.stream.data = c;
    c->timer.data = c;
    xs_http_conn_init(&c->http, &s->limits);
    c->next = s->conns;
    if (s->conns)
        s->conns->prev = c;
    s->conns = c;
    s->n_conns++;
    if (uv_accept(listener, &c->h.stream)) {
        conn_close(c);
        return;
    }
    if (s->n_conns > s->cfg->max_connections && !evict_idle(s, c)) {
        fprintf(stderr, "xsd: refusing a connection: %d open (limit %d), none idle\n",
                s->n_conns - 1, s->cfg->max_connections);
        conn_close(c);
        return;
    }
    if (c->tcp)
        uv_tcp_nodelay(&c->h.tcp, 1);
    conn_update_reading(c);
    conn_arm_timer(c);
}

static int mkdir_parents(const char *path, xs_error_t *err)
{
    char dir[4096];
    snprintf(dir, sizeof dir, "%s", path);
    char *slash = strrchr(dir, '/');
    if (!slash || slash == dir)
        return 0;
    *slash = 0;
    for (char *p = dir + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = 0;
        if (mkdir(dir, 0755) && errno != EEXIST)
            return xs_error_set(err, -errno, "--socket", "cannot create %s: %s", dir,
                                strerror(errno));
        *p = '/';
    }
    if (mkdir(dir, 0700) && errno != EEXIST)
        return xs_error_set(err, -errno, "--socket", "cannot create %s: %s", dir, strerror(errno));
    return 0;
}

/* Startup only (before the loop runs): is a live daemon answering on path? */
static bool socket_is_live(const char *path)
{
    struct sockaddr_un a = {.sun_family = AF_UNIX};
    if (strlen(path) >= sizeof a.sun_path)
        return false;
    strcpy(a.sun_path, path);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0)
        return false;
    bool live = connect(fd, (struct sockaddr *)&a, sizeof a) == 0;
    close(fd);
    return live;
}

static void on_listener_closed(uv_handle_t *h)
{
    xs_server_t *s = h->data;
    s->listeners_open--;
    server_maybe_free(s);
}

static int start_unix(xs_server_t *s, xs_error_t *err)
{
    const char *path = s->cfg->socket_path;
    struct sockaddr_un probe;
    if (strlen(path) >= sizeof probe.sun_path)
        return xs_error_set(err, XS_EUSAGE, "--socket", "%s is longer than %zu bytes", path,
                            sizeof probe.sun_path - 1);
    int rc = mkdir_parents(path, err);
    if (!rc)
        rc = xs_sockdir_check(path, "--socket", err);
    if (rc)
        return rc;
    struct stat st;
    if (!lstat(path, &st)) {
        if (!S_ISSOCK(st.st_mode))
            return xs_error_set(err, -EEXIST, "--socket", "%s exists and is not a socket", path);
        if (socket_is_live(path))
            return xs_error_set(err, -EADDRINUSE, "--socket",
                                "another daemon is already listening on %s", path);
        unlink(path);
    }
    if ((rc = uv_pipe_init(s->loop, &s->pipe, 0)))
        return xs_error_set(err, rc, "--socket", "%s", uv_strerror(rc));
    s->pipe.data = s;
    s->have_pipe = true;
    s->listeners_open++;
    mode_t old = umask(0177);
    rc = uv_pipe_bind(&s->pipe, path);
    umask(old);
    if (rc)
        return xs_error_set(err, rc, "--socket", "cannot bind %s: %s", path, uv_strerror(rc));
    chmod(path, 0600);
    if (!(s->socket_path = strdup(path)))
        return XS_ENOMEM;
    if ((rc = uv_listen((uv_stream_t *)&s->pipe, 128, on_connection)))
        return xs_error_set(err, rc, "--socket", "cannot listen on %s: %s", path, uv_strerror(rc));
    return 0;
}

static int start_tcp(xs_server_t *s, xs_error_t *err)
{
    const xs_config_t *cfg = s->cfg;
    struct sockaddr_storage addr;
    int rc = strchr(cfg->listen_host, ':')
                 ? uv_ip6_addr(cfg->listen_host, cfg->listen_port, (struct sockaddr_in6 *)&addr)
                 : uv_ip4_addr(cfg->listen_host, cfg->listen_port, (struct sockaddr_in *)&addr);
    if (rc)
        return xs_error_set(err, rc, "--listen", "%s: %s", cfg->listen, uv_strerror(rc));
    if ((rc = uv_tcp_init(s->loop, &s->tcp)))
        return xs_error_set(err, rc, "--listen", "%s", uv_strerror(rc));
    s->tcp.data = s;
    s->have_tcp = true;
    s->listeners_open++;
    if ((rc = uv_tcp_bind(&s->tcp, (struct sockaddr *)&addr, 0)) ||
        (rc = uv_listen((uv_stream_t *)&s->tcp, 128, on_connection)))
        return xs_error_set(err, rc, "--listen", "cannot listen on %s: %s", cfg->listen,
                            uv_strerror(rc));
    struct sockaddr_storage bound;
    int len = sizeof bound;
    if (!uv_tcp_getsockname(&s->tcp, (struct sockaddr *)&bound, &len))
        s->tcp_port = bound.ss_family == AF_INET6
                          ? ntohs(((struct sockaddr_in6 *)&bound)->sin6_port)
                          : ntohs(((struct sockaddr_in *)&bound)->sin_port);
    return 0;
}

int xs_server_start(uv_loop_t *loop, const xs_config_t *cfg, xs_server_dispatch_cb dispatch,
                    xs_server_observe_cb observe_cb, void *ctx, xs_server_t **out, xs_error_t *err)
{
    *out = NULL;
    xs_server_t *s = calloc(1, sizeof *s);
    if (!s)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    s->loop = loop;
    s->cfg = cfg;
    s->dispatch = dispatch;
    s->observe = observe_cb;
    s->ctx = ctx;
    s->limits = (xs_http_limits_t){.max_header_bytes = cfg->max_header,
                                   .max_headers = XS_HTTP_DEFAULT_MAX_HEADERS,
                                   .max_body_bytes = cfg->max_body};
    int rc = 0;
    if (cfg->socket_path)
        rc = start_unix(s, err);
    if (!rc && cfg->listen)
        rc = start_tcp(s, err);
    if (rc) {
        xs_server_close(s);
        return rc;
    }
    *out = s;
    return 0;
}

void xs_server_stop_listening(xs_server_t *s)
{
    if (!s)
        return;
    if (s->have_pipe) {
        s->have_pipe = false;
        uv_close((uv_handle_t *)&s->pipe, on_listener_closed);
        if (s->socket_path)
            unlink(s->socket_path);
    }
    if (s->have_tcp) {
        s->have_tcp = false;
        uv_close((uv_handle_t *)&s->tcp, on_listener_closed);
    }
}

void xs_server_close(xs_server_t *s)
{
    if (!s)
        return;
    s->closing = true;
    xs_server_stop_listening(s);
    for (xs_conn_t *c = s->conns; c;) {
        xs_conn_t *next = c->next;
        if (c->streaming) {
            c->keep_alive = false;
            xs_conn_stream_end(c);
        } else if (!c->busy && !c->closed && c->writes_pending) {
            /* An answer still being written is finished first (a reader that stopped reading
             * is cut at its idle timeout): closing now would truncate it. */
            c->keep_alive = false;
            c->close_after_write = true;
        } else if (!c->busy || c->closed) {
            conn_close(c);
        } else {
            c->keep_alive = false; /* closes once its answer is written */
        }
        c = next;
    }
    server_maybe_free(s);
}

int xs_server_tcp_port(const xs_server_t *s)
{
    return s ? s->tcp_port : 0;
}

int xs_server_connections(const xs_server_t *s)
{
    return s ? s->n_conns : 0;
}
