/*
 * The HTTP/1.1 client behind every xsclient command (see http_client.h for the contract).
 *
 * One request is one connection: connect (non-blocking, so a dead TCP host cannot hang us
 * past the timeout), write the request, feed whatever arrives to the answer's framing
 * (proto/http_answer.h, over http-parser) until it is complete, close. This file moves bytes;
 * the request head and the answer's framing are the wire library's. Every wait goes through poll()
 * with the request's idle timeout, and sends use MSG_NOSIGNAL so a server that hangs up costs an
 * error, not SIGPIPE. If the server closes while we are still sending (it rejected a body that was
 * too large), we still read the answer it wrote before closing: that answer says why.
 */
#include "client/http_client.h"

#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include "proto/buf.h"
#include "proto/error.h"
#include "proto/http_answer.h"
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

/* ---- the request and its answer (framed by proto/http_answer.h) ---- */

static int build_head(const xsc_http_target_t *t, const xsc_http_request_t *req, xs_buf_t *b)
{
    char host[300];
    if (t->kind == XSC_HTTP_UNIX)
        snprintf(host, sizeof host, "localhost");
    else if (strchr(t->host, ':'))
        snprintf(host, sizeof host, "[%s]:%s", t->host, t->port);
    else
        snprintf(host, sizeof host, "%s:%s", t->host, t->port);
    int rc = xs_http_request_head(b, req->method, req->path, host, req->headers, req->body != NULL,
                                  req->body_len, req->content_type);
    return rc == XS_EINVALID_FIELD ? -EINVAL : rc ? -ENOMEM : 0;
}

/* Feeds n bytes (0 = end of stream) to the answer; 0, or the error that ends the request:
 * on_body's own value, or an errno for what proto/ reports. */
static int feed(xs_http_answer_t *a, const char *buf, size_t n)
{
    int rc = xs_http_answer_feed(a, buf, n);
    if (rc == XS_ETOO_LARGE)
        return -EMSGSIZE;
    if (rc == XS_ENOMEM)
        return -ENOMEM;
    if (rc == XS_EINVALID_FIELD)
        return -EPROTO;
    return rc;
}

static int read_answer(int fd, const xsc_http_request_t *req, xs_http_answer_t *a)
{
    char buf[64 * 1024];
    size_t total = 0;
    while (!a->complete) {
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
            int rc = feed(a, NULL, 0);
            if (rc)
                return rc;
            if (!a->complete) {
                snprintf(a->error, sizeof a->error, "%s",
                         total ? "the server hung up in the middle of its answer"
                               : "the server hung up without answering");
                return -ECONNRESET;
            }
            break;
        }
        total += (size_t)n;
        int rc = feed(a, buf, (size_t)n);
        if (rc)
            return rc;
    }
    return 0;
}

/* Hands what the answer holds to the response, which then owns it. */
static void take_answer(xs_http_answer_t *a, xsc_http_response_t *resp)
{
    resp->status = a->status;
    resp->streamed = a->streamed;
    resp->headers = a->headers;
    resp->n_headers = a->n_headers;
    resp->body = a->body.data;
    resp->body_len = a->body.len;
    snprintf(resp->error, sizeof resp->error, "%s", a->error);
    a->headers = NULL;
    a->n_headers = 0;
    xs_buf_init(&a->body);
}

int xsc_http_request(const xsc_http_target_t *t, const xsc_http_request_t *req,
                     xsc_http_response_t *resp)
{
    xs_buf_t head = XS_BUF_INIT;
    xs_http_answer_t answer;
    xs_http_answer_init(&answer, MAX_HEADERS_BYTES, MAX_BODY, req->on_body, req->ud);
    int fd = -1;
    resp->error[0] = '\0';
    int rc = build_head(t, req, &head);
    if (rc)
        goto out;
    rc = t->kind == XSC_HTTP_UNIX ? open_unix(t, req->timeout_ms, &fd)
                                  : open_tcp(t, req->timeout_ms, &fd);
    if (rc)
        goto out;
    rc = send_all(fd, head.data, head.len, req->timeout_ms);
    if (!rc && req->body && req->body_len)
        rc = send_all(fd, req->body, req->body_len, req->timeout_ms);
    if (rc == -EPIPE || rc == -ECONNRESET) {
        /* The server stopped listening to us; it may have said why before closing. */
        int send_rc = rc;
        rc = read_answer(fd, req, &answer);
        if (rc || answer.status == 0)
            rc = send_rc;
    } else if (!rc) {
        /* No shutdown(SHUT_WR): some servers take a half-close for a vanished client. */
        rc = read_answer(fd, req, &answer);
    }
out:
    take_answer(&answer, resp);
    xs_http_answer_close(&answer);
    if (fd >= 0)
        close(fd);
    xs_buf_free(&head);
    return rc;
}

const char *xsc_http_response_header(const xsc_http_response_t *resp, const char *name)
{
    for (size_t i = 0; i < resp->n_headers; i++)
        if (resp->headers[i].key && !strcasecmp(resp->headers[i].key, name))
            return resp->headers[i].value;
    return NULL;
}

void xsc_http_response_close(xsc_http_response_t *resp)
{
    if (!resp)
        return;
    for (size_t i = 0; i < resp->n_headers; i++) {
        free(resp->headers[i].key);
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
