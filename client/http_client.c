/*
 * The HTTP/1.1 client behind every xsclient command (see http_client.h for the contract).
 *
 * One request is one connection: connect (non-blocking, so a dead TCP host cannot hang us
 * past the timeout), write the request, feed whatever arrives to http-parser until it reports
 * the end of the message, close. Every wait goes through poll() with the request's idle
 * timeout, and sends use MSG_NOSIGNAL so a server that hangs up costs an error, not SIGPIPE.
 * If the server closes while we are still sending (it rejected a body that was too large),
 * we still read the answer it wrote before closing: that answer says why.
 */
#include "client/http_client.h"

#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <http_parser.h>

#include "proto/sockdir_rule.h"

#define MAX_BODY (256u << 20)
#define MAX_HEADERS_BYTES (64u << 10)

/* ---- targets ---- */

static int set_why(const char **why, const char *msg)
{
    if (why)
        *why = msg;
    return -EINVAL;
}

static int parse_unix(const char *path, xsc_http_target_t *t, const char **why)
{
    if (!*path)
        return set_why(why, "the socket path is empty");
    if (strlen(path) >= sizeof t->path)
        return set_why(why, "the socket path is longer than 107 bytes");
    t->kind = XSC_HTTP_UNIX;
    snprintf(t->path, sizeof t->path, "%s", path);
    snprintf(t->label, sizeof t->label, "unix:%s", path);
    return 0;
}

static int parse_http(const char *rest, xsc_http_target_t *t, const char **why)
{
    const char *host = rest, *host_end, *p;
    int v6 = 0;
    if (*rest == '[') {
        host = rest + 1;
        host_end = strchr(host, ']');
        if (!host_end)
            return set_why(why, "an IPv6 address lacks its closing ']'");
        p = host_end + 1;
        v6 = 1;
    } else {
        host_end = host + strcspn(host, ":/");
        p = host_end;
    }
    size_t hlen = (size_t)(host_end - host);
    if (hlen == 0)
        return set_why(why, "the host is empty");
    if (hlen >= sizeof t->host)
        return set_why(why, "the host name is too long");
    memcpy(t->host, host, hlen);
    t->host[hlen] = '\0';
    snprintf(t->port, sizeof t->port, "80");
    if (*p == ':') {
        p++;
        size_t dlen = strspn(p, "0123456789");
        long port = dlen ? strtol(p, NULL, 10) : 0;
        if (dlen == 0 || dlen > 5 || port < 1 || port > 65535)
            return set_why(why, "the port must be a number in 1..65535");
        snprintf(t->port, sizeof t->port, "%ld", port);
        p += dlen;
    }
    if (*p == '/')
        p++;
    if (*p)
        return set_why(why, "the server URL may not have a path (give http://HOST:PORT)");
    t->kind = XSC_HTTP_TCP;
    snprintf(t->label, sizeof t->label, "http://%s%s%s:%s", v6 ? "[" : "", t->host, v6 ? "]" : "",
             t->port);
    return 0;
}

int xsc_http_target_parse(const char *s, xsc_http_target_t *t, const char **why)
{
    memset(t, 0, sizeof *t);
    if (!strncmp(s, "unix:", 5))
        return parse_unix(s + 5, t, why);
    if (s[0] == '/' || s[0] == '.')
        return parse_unix(s, t, why);
    if (!strncasecmp(s, "http://", 7))
        return parse_http(s + 7, t, why);
    if (!strncasecmp(s, "https://", 8))
        return set_why(why, "https is not supported: xsd speaks plain HTTP (use its Unix "
                            "socket, or a TLS proxy in front of it)");
    return set_why(why, "expected unix:PATH or http://HOST:PORT");
}

/* ---- sockets with deadlines ---- */

/* Waits for events on fd; 0 when ready, -ETIMEDOUT, or -errno. */
static int wait_fd(int fd, short events, int timeout_ms)
{
    struct pollfd pfd = {.fd = fd, .events = events};
    for (;;) {
        int n = poll(&pfd, 1, timeout_ms < 0 ? -1 : timeout_ms);
        if (n > 0)
            return 0;
        if (n == 0)
            return -ETIMEDOUT;
        if (errno != EINTR)
            return -errno;
    }
}

static int set_nonblocking(int fd)
{
    int fl = fcntl(fd, F_GETFL);
    if (fl < 0 || fcntl(fd, F_SETFL, fl | O_NONBLOCK) < 0)
        return -errno;
    return 0;
}

/* Connects fd to addr, giving up after timeout_ms. */
static int connect_fd(int fd, const struct sockaddr *addr, socklen_t len, int timeout_ms)
{
    int rc = set_nonblocking(fd);
    if (rc)
        return rc;
    for (int waited = 0;;) {
        if (connect(fd, addr, len) == 0)
            return 0;
        if (errno == EINTR)
            continue;
        if (errno == EAGAIN && addr->sa_family == AF_UNIX) {
            /* A Unix listener's backlog is full: it is alive but busy, so try again. */
            if (timeout_ms >= 0 && waited >= timeout_ms)
                return -ETIMEDOUT;
            struct timespec ts = {0, 10 * 1000 * 1000};
            nanosleep(&ts, NULL);
            waited += 10;
            continue;
        }
        if (errno != EINPROGRESS)
            return -errno;
        rc = wait_fd(fd, POLLOUT, timeout_ms);
        if (rc)
            return rc;
        int err = 0;
        socklen_t elen = sizeof err;
        if (getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &elen) < 0)
            return -errno;
        return err ? -err : 0;
    }
}

static int open_unix(const xsc_http_target_t *t, int timeout_ms, int *out)
{
    struct sockaddr_un sa = {.sun_family = AF_UNIX};
    snprintf(sa.sun_path, sizeof sa.sun_path, "%s", t->path);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0)
        return -errno;
    int rc = connect_fd(fd, (const struct sockaddr *)&sa, sizeof sa, timeout_ms);
    /* Checked once connected: a folder that passes now held the socket we reached, whereas a
     * check before connecting could pass on a missing folder that a squatter then creates. */
    xs_sockdir_t sd;
    if (!rc && xs_sockdir_inspect(t->path, t->sockdir_rules, &sd) != XS_SOCKDIR_OK)
        rc = XSC_HTTP_EUNSAFE;
    if (rc) {
        close(fd);
        return rc;
    }
    *out = fd;
    return 0;
}

/* Tries each address the host resolves to; the error of the last one wins. */
static int open_tcp(const xsc_http_target_t *t, int timeout_ms, int *out)
{
    struct addrinfo hints = {.ai_family = AF_UNSPEC, .ai_socktype = SOCK_STREAM};
    struct addrinfo *res = NULL;
    int gai = getaddrinfo(t->host, t->port, &hints, &res);
    if (gai == EAI_SYSTEM)
        return -errno;
    if (gai)
        return -ENXIO;
    int rc = -ECONNREFUSED;
    for (struct addrinfo *ai = res; ai; ai = ai->ai_next) {
        int fd = socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC, ai->ai_protocol);
        if (fd < 0) {
            rc = -errno;
            continue;
        }
        rc = connect_fd(fd, ai->ai_addr, ai->ai_addrlen, timeout_ms);
        if (rc == 0) {
            *out = fd;
            break;
        }
        close(fd);
    }
    freeaddrinfo(res);
    return rc;
}

static int send_all(int fd, const char *p, size_t n, int timeout_ms)
{
    while (n > 0) {
        ssize_t w = send(fd, p, n, MSG_NOSIGNAL);
        if (w > 0) {
            p += w;
            n -= (size_t)w;
            continue;
        }
        if (w < 0 && errno == EINTR)
            continue;
        if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            int rc = wait_fd(fd, POLLOUT, timeout_ms);
            if (rc)
                return rc;
            continue;
        }
        return -errno;
    }
    return 0;
}

/* ---- building the request ---- */

typedef struct strbuf {
    char *p;
    size_t len, cap;
} strbuf_t;

static int sb_add(strbuf_t *b, const char *s, size_t n)
{
    if (b->len + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 512;
        while (cap < b->len + n + 1)
            cap *= 2;
        char *np = realloc(b->p, cap);
        if (!np)
            return -ENOMEM;
        b->p = np;
        b->cap = cap;
    }
    memcpy(b->p + b->len, s, n);
    b->len += n;
    b->p[b->len] = '\0';
    return 0;
}

static int sb_printf(strbuf_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static int sb_printf(strbuf_t *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (n < 0)
        return -EINVAL;
    char *tmp = malloc((size_t)n + 1);
    if (!tmp)
        return -ENOMEM;
    va_start(ap, fmt);
    vsnprintf(tmp, (size_t)n + 1, fmt, ap);
    va_end(ap);
    int rc = sb_add(b, tmp, (size_t)n);
    free(tmp);
    return rc;
}

/* A header line must not smuggle in another header or end the head early. */
static int header_ok(const char *h)
{
    for (const char *p = h; *p; p++)
        if (*p == '\r' || *p == '\n')
            return 0;
    return strchr(h, ':') != NULL;
}

static int build_head(const xsc_http_target_t *t, const xsc_http_request_t *req, strbuf_t *b)
{
    int rc = 0;
    if (!req->path || req->path[0] != '/' || strpbrk(req->path, " \r\n"))
        return -EINVAL;
    rc |= sb_printf(b, "%s %s HTTP/1.1\r\n", req->method, req->path);
    if (t->kind == XSC_HTTP_UNIX)
        rc |= sb_printf(b, "Host: localhost\r\n");
    else if (strchr(t->host, ':'))
        rc |= sb_printf(b, "Host: [%s]:%s\r\n", t->host, t->port);
    else
        rc |= sb_printf(b, "Host: %s:%s\r\n", t->host, t->port);
    rc |= sb_printf(b, "User-Agent: xsclient\r\nAccept: */*\r\nConnection: close\r\n");
    for (const char *const *h = req->headers; h && *h; h++) {
        if (!header_ok(*h))
            return -EINVAL;
        rc |= sb_add(b, *h, strlen(*h));
        rc |= sb_add(b, "\r\n", 2);
    }
    int has_body = req->body != NULL;
    if (has_body || !strcmp(req->method, "POST") || !strcmp(req->method, "PUT") ||
        !strcmp(req->method, "PATCH"))
        rc |= sb_printf(b, "Content-Length: %zu\r\n", has_body ? req->body_len : 0);
    if (has_body)
        rc |= sb_printf(b, "Content-Type: %s\r\n",
                        req->content_type ? req->content_type : "application/json");
    rc |= sb_add(b, "\r\n", 2);
    return rc ? -ENOMEM : 0;
}

/* ---- reading the answer ---- */

typedef struct reader {
    const xsc_http_request_t *req;
    xsc_http_response_t *resp;
    size_t head_bytes;
    int in_value; /* the last header callback was a value (a new field starts a header) */
    int complete;
    int cb_rc; /* what on_body returned when it stopped us */
    int err;   /* our own failure inside a parser callback */
    size_t body_cap;
} reader_t;

static int append(char **dst, const char *at, size_t len)
{
    size_t old = *dst ? strlen(*dst) : 0;
    char *np = realloc(*dst, old + len + 1);
    if (!np)
        return -ENOMEM;
    memcpy(np + old, at, len);
    np[old + len] = '\0';
    *dst = np;
    return 0;
}

static int count_head(reader_t *r, size_t len)
{
    r->head_bytes += len;
    if (r->head_bytes > MAX_HEADERS_BYTES) {
        r->err = -EMSGSIZE;
        snprintf(r->resp->error, sizeof r->resp->error, "the answer's headers exceed 64 KiB");
        return -1;
    }
    return 0;
}

static int on_header_field(http_parser *p, const char *at, size_t len)
{
    reader_t *r = p->data;
    xsc_http_response_t *resp = r->resp;
    if (count_head(r, len))
        return -1;
    if (r->in_value || resp->n_headers == 0) {
        xsc_http_header_t *nh = realloc(resp->headers, (resp->n_headers + 1) * sizeof *nh);
        if (!nh) {
            r->err = -ENOMEM;
            return -1;
        }
        resp->headers = nh;
        resp->headers[resp->n_headers++] = (xsc_http_header_t){0};
        r->in_value = 0;
    }
    if (append(&resp->headers[resp->n_headers - 1].name, at, len)) {
        r->err = -ENOMEM;
        return -1;
    }
    return 0;
}

static int on_header_value(http_parser *p, const char *at, size_t len)
{
    reader_t *r = p->data;
    xsc_http_response_t *resp = r->resp;
    if (count_head(r, len))
        return -1;
    r->in_value = 1;
    if (resp->n_headers == 0)
        return 0;
    if (append(&resp->headers[resp->n_headers - 1].value, at, len)) {
        r->err = -ENOMEM;
        return -1;
    }
    return 0;
}

static int on_headers_complete(http_parser *p)
{
    reader_t *r = p->data;
    r->resp->status = p->status_code;
    /* Only a success streams: an error's JSON body is for the caller to read. */
    r->resp->streamed = r->req->on_body && p->status_code >= 200 && p->status_code < 300;
    for (size_t i = 0; i < r->resp->n_headers; i++)
        if (!r->resp->headers[i].value && append(&r->resp->headers[i].value, "", 0)) {
            r->err = -ENOMEM;
            return -1;
        }
    return 0;
}

static int on_body(http_parser *p, const char *at, size_t len)
{
    reader_t *r = p->data;
    xsc_http_response_t *resp = r->resp;
    if (resp->streamed) {
        int rc = r->req->on_body(r->req->ud, at, len);
        if (rc) {
            r->cb_rc = rc;
            return -1;
        }
        return 0;
    }
    if (resp->body_len + len > MAX_BODY) {
        r->err = -EMSGSIZE;
        snprintf(resp->error, sizeof resp->error, "the answer's body exceeds 256 MiB");
        return -1;
    }
    if (resp->body_len + len + 1 > r->body_cap) {
        size_t cap = r->body_cap ? r->body_cap : 4096;
        while (cap < resp->body_len + len + 1)
            cap *= 2;
        char *np = realloc(resp->body, cap);
        if (!np) {
            r->err = -ENOMEM;
            return -1;
        }
        resp->body = np;
        r->body_cap = cap;
    }
    memcpy(resp->body + resp->body_len, at, len);
    resp->body_len += len;
    resp->body[resp->body_len] = '\0';
    return 0;
}

static int on_message_complete(http_parser *p)
{
    reader_t *r = p->data;
    /* An interim 1xx answer is not the answer; keep reading for the real one. */
    if (p->status_code >= 100 && p->status_code < 200)
        return 0;
    r->complete = 1;
    http_parser_pause(p, 1);
    return 0;
}

/* Feeds n bytes (0 = end of stream) to the parser; 0, or the error that ends the request. */
static int feed(http_parser *p, const http_parser_settings *s, reader_t *r, const char *buf,
                size_t n)
{
    http_parser_execute(p, s, buf, n);
    enum http_errno e = HTTP_PARSER_ERRNO(p);
    if (e == HPE_OK || (e == HPE_PAUSED && r->complete))
        return 0;
    if (r->cb_rc)
        return r->cb_rc;
    if (r->err)
        return r->err;
    snprintf(r->resp->error, sizeof r->resp->error, "malformed answer: %s",
             http_errno_description(e));
    return -EPROTO;
}

static int read_answer(int fd, const xsc_http_request_t *req, xsc_http_response_t *resp)
{
    http_parser_settings settings;
    http_parser_settings_init(&settings);
    settings.on_header_field = on_header_field;
    settings.on_header_value = on_header_value;
    settings.on_headers_complete = on_headers_complete;
    settings.on_body = on_body;
    settings.on_message_complete = on_message_complete;
    reader_t r = {.req = req, .resp = resp};
    http_parser parser;
    http_parser_init(&parser, HTTP_RESPONSE);
    parser.data = &r;
    char buf[64 * 1024];
    size_t total = 0;
    while (!r.complete) {
        ssize_t n = recv(fd, buf, sizeof buf, 0);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            int rc = wait_fd(fd, POLLIN, req->timeout_ms);
            if (rc)
                return rc;
            continue;
        }
        if (n < 0)
            return -errno;
        if (n == 0) {
            int rc = feed(&parser, &settings, &r, NULL, 0);
            if (rc)
                return rc;
            if (!r.complete) {
                snprintf(resp->error, sizeof resp->error, "%s",
                         total ? "the server hung up in the middle of its answer"
                               : "the server hung up without answering");
                return -ECONNRESET;
            }
            break;
        }
        total += (size_t)n;
        int rc = feed(&parser, &settings, &r, buf, (size_t)n);
        if (rc)
            return rc;
    }
    return 0;
}

int xsc_http_request(const xsc_http_target_t *t, const xsc_http_request_t *req,
                     xsc_http_response_t *resp)
{
    strbuf_t head = {0};
    int fd = -1;
    resp->error[0] = '\0';
    int rc = build_head(t, req, &head);
    if (rc)
        goto out;
    rc = t->kind == XSC_HTTP_UNIX ? open_unix(t, req->timeout_ms, &fd)
                                  : open_tcp(t, req->timeout_ms, &fd);
    if (rc)
        goto out;
    rc = send_all(fd, head.p, head.len, req->timeout_ms);
    if (!rc && req->body && req->body_len)
        rc = send_all(fd, req->body, req->body_len, req->timeout_ms);
    if (rc == -EPIPE || rc == -ECONNRESET) {
        /* The server stopped listening to us; it may have said why before closing. */
        int send_rc = rc;
        rc = read_answer(fd, req, resp);
        if (rc || resp->status == 0)
            rc = send_rc;
    } else if (!rc) {
        /* No shutdown(SHUT_WR): some servers take a half-close for a vanished client. */
        rc = read_answer(fd, req, resp);
    }
out:
    if (fd >= 0)
        close(fd);
    free(head.p);
    return rc;
}

const char *xsc_http_response_header(const xsc_http_response_t *resp, const char *name)
{
    for (size_t i = 0; i < resp->n_headers; i++)
        if (resp->headers[i].name && !strcasecmp(resp->headers[i].name, name))
            return resp->headers[i].value;
    return NULL;
}

void xsc_http_response_close(xsc_http_response_t *resp)
{
    if (!resp)
        return;
    for (size_t i = 0; i < resp->n_headers; i++) {
        free(resp->headers[i].name);
        free(resp->headers[i].value);
    }
    free(resp->headers);
    free(resp->body);
    memset(resp, 0, sizeof *resp);
}

int xsc_http_escape(char *out, size_t cap, const char *s)
{
    static const char hex[] = "0123456789ABCDEF";
    size_t len = strlen(out);
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        int plain = (*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') ||
                    (*p >= '0' && *p <= '9') || *p == '-' || *p == '_' || *p == '.' || *p == '~';
        size_t need = plain ? 1 : 3;
        if (len + need + 1 > cap)
            return -ENAMETOOLONG;
        if (plain) {
            out[len++] = (char)*p;
        } else {
            out[len++] = '%';
            out[len++] = hex[*p >> 4];
            out[len++] = hex[*p & 15];
        }
    }
    out[len] = '\0';
    return 0;
}
