/*
 * Unit tests for proto/http_answer.c, the client's side of HTTP/1.1: the request head (Host,
 * Content-Length rules, refused targets and header lines) and the answer's framing fed byte by
 * byte and all at once (Content-Length, chunked, close-delimited, 100 Continue skipped),
 * streamed 2xx bodies against buffered error bodies, a callback that stops the answer, the
 * header and body limits, and a malformed answer.
 */
#include "proto/http_answer.h"

#include <string.h>

#include "proto/buf.h"
#include "proto/error.h"
#include "tests/unit/xs_test.h"

static void test_request_head(void)
{
    xs_buf_t b = XS_BUF_INIT;
    const char *hdrs[] = {"Authorization: Bearer abc", NULL};
    XS_CHECK_INT(
        xs_http_request_head(&b, "GET", "/v1/jobs?state=done", "localhost", hdrs, false, 0, NULL),
        0);
    XS_CHECK_STR(b.data, "GET /v1/jobs?state=done HTTP/1.1\r\nHost: localhost\r\n"
                         "User-Agent: xsclient\r\nAccept: */*\r\nConnection: close\r\n"
                         "Authorization: Bearer abc\r\n\r\n");
    xs_buf_reset(&b);
    XS_CHECK_INT(xs_http_request_head(&b, "POST", "/v1/jobs", "[::1]:80", NULL, true, 12, NULL), 0);
    XS_CHECK_CONTAINS(b.data, "Host: [::1]:80\r\n");
    XS_CHECK_CONTAINS(b.data, "Content-Length: 12\r\nContent-Type: application/json\r\n\r\n");
    xs_buf_reset(&b);
    /* A POST without a body still says it has none; a GET with none says nothing. */
    XS_CHECK_INT(
        xs_http_request_head(&b, "POST", "/v1/jobs/j-1/pause", "h:1", NULL, false, 0, NULL), 0);
    XS_CHECK_CONTAINS(b.data, "Content-Length: 0\r\n\r\n");
    XS_CHECK(strstr(b.data, "Content-Type") == NULL);
    xs_buf_reset(&b);
    XS_CHECK_INT(xs_http_request_head(&b, "PUT", "/x", "h:1", NULL, true, 3, "image/png"), 0);
    XS_CHECK_CONTAINS(b.data, "Content-Type: image/png\r\n");

    size_t before = b.len;
    const char *smuggle[] = {"X-A: 1\r\nX-B: 2", NULL};
    const char *no_colon[] = {"X-A 1", NULL};
    XS_CHECK_INT(xs_http_request_head(&b, "GET", "/x", "h", smuggle, false, 0, NULL),
                 XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_http_request_head(&b, "GET", "/x", "h", no_colon, false, 0, NULL),
                 XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_http_request_head(&b, "GET", "x", "h", NULL, false, 0, NULL),
                 XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_http_request_head(&b, "GET", "/a b", "h", NULL, false, 0, NULL),
                 XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_http_request_head(&b, "GET", "/a\n", "h", NULL, false, 0, NULL),
                 XS_EINVALID_FIELD);
    XS_CHECK(b.len == before); /* nothing appended */
    xs_buf_free(&b);
}

typedef struct sink {
    xs_buf_t got;
    size_t stop_after; /* 0: never stop */
} sink_t;

static int collect(void *ud, const char *data, size_t len)
{
    sink_t *s = ud;
    xs_buf_append(&s->got, data, len);
    return s->stop_after && s->got.len >= s->stop_after ? 7 : 0;
}

/* Feeds text in pieces of step bytes (0: all at once), then the end of the stream when eof. */
static int feed_all(xs_http_answer_t *a, const char *text, size_t step, bool eof)
{
    size_t len = strlen(text);
    for (size_t i = 0; i < len;) {
        size_t n = step && step < len - i ? step : len - i;
        int rc = xs_http_answer_feed(a, text + i, n);
        if (rc)
            return rc;
        i += n;
    }
    return eof ? xs_http_answer_feed(a, NULL, 0) : 0;
}

static void test_framing(void)
{
    static const char *const answers[] = {
        "HTTP/1.1 200 OK\r\nContent-Length: 5\r\nX-Id: j-1\r\n\r\nhello",
        "HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\nX-Id: j-1\r\n\r\n"
        "2\r\nhe\r\n3\r\nllo\r\n0\r\n\r\n",
        "HTTP/1.1 100 Continue\r\n\r\nHTTP/1.1 200 OK\r\nX-Id: j-1\r\nContent-Length: 5\r\n\r\n"
        "hello",
        "HTTP/1.0 200 OK\r\nX-Id: j-1\r\n\r\nhello", /* ends with the connection */
    };
    for (size_t k = 0; k < sizeof answers / sizeof *answers; k++)
        for (size_t step = 0; step <= 1; step++) {
            xs_http_answer_t a;
            xs_http_answer_init(&a, 1024, 1024, NULL, NULL);
            XS_CHECK_INT(feed_all(&a, answers[k], step, k == 3), 0);
            XS_CHECK(a.complete);
            XS_CHECK_INT(a.status, 200);
            XS_CHECK(!a.streamed);
            XS_CHECK_STR(a.body.data, "hello");
            XS_CHECK_STR(xs_http_answer_header(&a, "x-id"), "j-1");
            XS_CHECK(xs_http_answer_header(&a, "X-None") == NULL);
            /* Bytes after a complete answer are ignored. */
            XS_CHECK_INT(xs_http_answer_feed(&a, "junk", 4), 0);
            xs_http_answer_close(&a);
        }

    /* Without its end, a close-delimited body is not complete yet. */
    xs_http_answer_t a;
    xs_http_answer_init(&a, 1024, 1024, NULL, NULL);
    XS_CHECK_INT(feed_all(&a, "HTTP/1.1 200 OK\r\nContent-Length: 9\r\n\r\nhel", 0, false), 0);
    XS_CHECK(!a.complete);
    XS_CHECK_INT(a.status, 200);
    xs_http_answer_close(&a);
}

static void test_streaming(void)
{
    sink_t s = {XS_BUF_INIT, 0};
    xs_http_answer_t a;
    xs_http_answer_init(&a, 1024, 4, collect, &s); /* the limit is for buffered bodies only */
    XS_CHECK_INT(feed_all(&a, "HTTP/1.1 200 OK\r\nContent-Length: 11\r\n\r\nhello world", 3, false),
                 0);
    XS_CHECK(a.complete && a.streamed);
    XS_CHECK_STR(s.got.data, "hello world");
    XS_CHECK(a.body.data == NULL);
    xs_http_answer_close(&a);

    /* An error is buffered even with a callback, for its JSON. */
    xs_buf_reset(&s.got);
    xs_http_answer_init(&a, 1024, 1024, collect, &s);
    XS_CHECK_INT(feed_all(&a, "HTTP/1.1 404 Not Found\r\nContent-Length: 2\r\n\r\n{}", 0, false),
                 0);
    XS_CHECK(a.complete && !a.streamed);
    XS_CHECK_INT(a.status, 404);
    XS_CHECK_STR(a.body.data, "{}");
    XS_CHECK_INT((int)s.got.len, 0);
    xs_http_answer_close(&a);

    /* The callback stops the answer with its own value, again on every later feed. */
    s.stop_after = 4;
    xs_http_answer_init(&a, 1024, 1024, collect, &s);
    XS_CHECK_INT(feed_all(&a, "HTTP/1.1 200 OK\r\nContent-Length: 11\r\n\r\nhello world", 2, false),
                 7);
    XS_CHECK(!a.complete);
    XS_CHECK_INT(xs_http_answer_feed(&a, "x", 1), 7);
    xs_http_answer_close(&a);
    xs_buf_free(&s.got);
}

static void test_failures(void)
{
    xs_http_answer_t a;
    xs_http_answer_init(&a, 30, 1024, NULL, NULL); /* field and value bytes count */
    XS_CHECK_INT(feed_all(&a,
                          "HTTP/1.1 200 OK\r\nX-Padding: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\r\n\r\n", 0,
                          false),
                 XS_ETOO_LARGE);
    XS_CHECK_STR(a.error, "the answer's headers exceed the limit of 30 bytes");
    xs_http_answer_close(&a);

    xs_http_answer_init(&a, 1024, 4, NULL, NULL);
    XS_CHECK_INT(feed_all(&a, "HTTP/1.1 500 Oops\r\nContent-Length: 5\r\n\r\nhello", 1, false),
                 XS_ETOO_LARGE);
    XS_CHECK_STR(a.error, "the answer's body exceeds the limit of 4 bytes");
    XS_CHECK(a.body.len <= 4);
    xs_http_answer_close(&a);

    xs_http_answer_init(&a, 1024, 1024, NULL, NULL);
    XS_CHECK_INT(
        feed_all(&a, "HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n", 0, false),
        XS_EINVALID_FIELD);
    XS_CHECK_STR(a.error, "malformed answer: invalid character in chunk size header");
    xs_http_answer_close(&a);

    xs_http_answer_init(&a, 1024, 1024, NULL, NULL);
    XS_CHECK_INT(feed_all(&a, "SMTP ready\r\n", 0, false), XS_EINVALID_FIELD);
    XS_CHECK_CONTAINS(a.error, "malformed answer: ");
    xs_http_answer_close(&a);
    xs_http_answer_close(NULL);
}

int main(void)
{
    XS_RUN(test_request_head);
    XS_RUN(test_framing);
    XS_RUN(test_streaming);
    XS_RUN(test_failures);
    return xs_test_finish();
}
