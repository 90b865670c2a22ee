/*
 * Unit tests for proto/http.c: request framing (whole, byte by byte, in odd-sized pieces and
 * pipelined all give the same requests), keep-alive rules, chunked bodies, every limit (header
 * bytes, header count, Content-Length, chunk sizes) refused with 413 before the bytes beyond
 * it are stored, malformed input refused with 400 and the byte offset, path and query
 * decoding, route matching, and the exact bytes of responses and error bodies.
 *
 * Requests are fed through feed_request(), which hands the framer `step` bytes at a time
 * (0: everything at once) and re-feeds leftovers the way the daemon will.
 */
#include <cjson/cJSON.h>
#include <errno.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "proto/buf.h"
#include "proto/error.h"
#include "proto/http.h"
#include "tests/unit/xs_test.h"

/* Feeds text[*pos..len) in pieces of `step` bytes (0: all at once) until a request is
 * complete, an error occurs or the text runs out; advances *pos by what was consumed. */
static int feed_request(xs_http_conn_t *c, const char *text, size_t len, size_t *pos, size_t step,
                        xs_http_request_t **req, xs_error_t *err)
{
    *req = NULL;
    while (*pos < len) {
        size_t n = len - *pos;
        if (step && n > step)
            n = step;
        size_t used = 0;
        int rc = xs_http_feed(c, text + *pos, n, &used, req, err);
        *pos += used;
        if (rc || *req)
            return rc;
        if (used != n) {
            fprintf(stderr, "feed consumed %zu of %zu bytes without a request\n", used, n);
            return XS_EINTERNAL;
        }
    }
    return 0;
}

/* Parses one request from text with a fresh connection. */
static xs_http_request_t *parse_one(const char *text, size_t len, size_t step,
                                    const xs_http_limits_t *lim, int *rc, xs_error_t *err)
{
    xs_http_conn_t c;
    xs_http_conn_init(&c, lim);
    size_t pos = 0;
    xs_http_request_t *req = NULL;
    *rc = feed_request(&c, text, len, &pos, step, &req, err);
    xs_http_conn_close(&c);
    return req;
}

/* Expects text to be refused with code, HTTP status, field and a message containing `msg`,
 * whether it is fed at once or byte by byte. */
static void expect_refused(const char *text, size_t len, const xs_http_limits_t *lim, int code,
                           int status, const char *field, const char *msg)
{
    static const size_t steps[] = {0, 1, 7};
    for (size_t i = 0; i < sizeof steps / sizeof steps[0]; i++) {
        xs_error_t err = {0};
        int rc = 0;
        xs_http_request_t *req = parse_one(text, len, steps[i], lim, &rc, &err);
        XS_CHECK(req == NULL);
        xs_http_request_free(req);
        XS_CHECK_INT(rc, code);
        XS_CHECK_INT(err.code, code);
        XS_CHECK_INT(xs_err_http_status(err.code), status);
        XS_CHECK_STR(err.field, field);
        XS_CHECK_CONTAINS(err.message, msg);
        if (rc != code || !strstr(err.message, msg))
            fprintf(stderr, "  (step %zu, message \"%s\")\n", steps[i], err.message);
    }
}

static bool kv_equal(const xs_http_kv_t *a, size_t na, const xs_http_kv_t *b, size_t nb)
{
    if (na != nb)
        return false;
    for (size_t i = 0; i < na; i++) {
        if (strcmp(a[i].key, b[i].key) || strcmp(a[i].value, b[i].value))
            return false;
    }
    return true;
}

static bool req_equal(const xs_http_request_t *a, const xs_http_request_t *b)
{
    return a && b && a->method == b->method && strcmp(a->method_name, b->method_name) == 0 &&
           a->http_major == b->http_major && a->http_minor == b->http_minor &&
           strcmp(a->target, b->target) == 0 && strcmp(a->path, b->path) == 0 &&
           kv_equal(a->query, a->n_query, b->query, b->n_query) &&
           kv_equal(a->headers, a->n_headers, b->headers, b->n_headers) &&
           a->body_len == b->body_len && memcmp(a->body, b->body, a->body_len) == 0 &&
           a->chunked == b->chunked && a->keep_alive == b->keep_alive;
}

/* ------------------------------------------------------------------------------------------ */

static void test_simple_get(void)
{
    const char text[] = "GET /v1/jobs?state=done&state=failed&limit=5 HTTP/1.1\r\n"
                        "Host: localhost\r\n"
                        "User-Agent: curl/7.88.1   \r\n"
                        "X-Empty:\r\n"
                        "Accept: */*\r\n"
                        "\r\n";
    int rc = 0;
    xs_error_t err = {0};
    xs_http_request_t *req = parse_one(text, sizeof text - 1, 0, NULL, &rc, &err);
    XS_CHECK_INT(rc, 0);
    XS_CHECK(req != NULL);
    if (!req)
        return;
    XS_CHECK_INT(req->method, XS_HTTP_GET);
    XS_CHECK_STR(req->method_name, "GET");
    XS_CHECK_INT(req->http_major, 1);
    XS_CHECK_INT(req->http_minor, 1);
    XS_CHECK_STR(req->target, "/v1/jobs?state=done&state=failed&limit=5");
    XS_CHECK_STR(req->path, "/v1/jobs");
    XS_CHECK_INT(req->n_query, 3);
    if (req->n_query == 3) {
        XS_CHECK_STR(req->query[0].key, "state");
        XS_CHECK_STR(req->query[0].value, "done");
        XS_CHECK_STR(req->query[1].key, "state");
        XS_CHECK_STR(req->query[1].value, "failed");
        XS_CHECK_STR(req->query[2].key, "limit");
        XS_CHECK_STR(req->query[2].value, "5");
    }
    XS_CHECK_STR(xs_http_query(req, "state"), "done");
    XS_CHECK_STR(xs_http_query(req, "limit"), "5");
    XS_CHECK(xs_http_query(req, "LIMIT") == NULL);
    XS_CHECK_INT(req->n_headers, 4);
    XS_CHECK_STR(xs_http_header(req, "host"), "localhost");
    XS_CHECK_STR(xs_http_header(req, "HOST"), "localhost");
    XS_CHECK_STR(xs_http_header(req, "user-agent"), "curl/7.88.1");
    XS_CHECK_STR(xs_http_header(req, "x-empty"), "");
    XS_CHECK(xs_http_header(req, "content-type") == NULL);
    XS_CHECK_STR(req->headers[0].key, "Host");
    XS_CHECK(req->body != NULL);
    XS_CHECK_INT(req->body_len, 0);
    XS_CHECK(req->keep_alive);
    XS_CHECK(!req->chunked);
    xs_http_request_free(req);
}

/* Requests that every way of feeding must parse identically. */
static const char *const same_requests[] = {
    "GET / HTTP/1.1\r\nHost: a\r\n\r\n",
    "POST /v1/jobs HTTP/1.1\r\nHost: a\r\nContent-Type: application/json\r\n"
    "Content-Length: 17\r\n\r\n{\"scene_path\":1}\n",
    "POST /v1/jobs?x=%41+b HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"
    "4\r\nWiki\r\n5;name=val\r\npedia\r\nE\r\n in\r\n\r\nchunks.\r\n0\r\nX-Trailer: 1\r\n\r\n",
    "\r\nDELETE /v1/jobs/j-000001 HTTP/1.0\r\nConnection: keep-alive\r\n\r\n",
    "PATCH /v1/jobs/j-1 HTTP/1.1\r\nX-Folded: first\r\n  second\r\nContent-Length: 2\r\n\r\n{}",
    "GET http://localhost:8080/v1/health?verbose=1 HTTP/1.1\r\nConnection: close\r\n\r\n",
};

static void test_byte_by_byte(void)
{
    for (size_t i = 0; i < sizeof same_requests / sizeof same_requests[0]; i++) {
        const char *text = same_requests[i];
        size_t len = strlen(text);
        int rc0 = 0, rc1 = 0, rc5 = 0;
        xs_error_t e0 = {0}, e1 = {0}, e5 = {0};
        xs_http_request_t *whole = parse_one(text, len, 0, NULL, &rc0, &e0);
        xs_http_request_t *bytes = parse_one(text, len, 1, NULL, &rc1, &e1);
        xs_http_request_t *fives = parse_one(text, len, 5, NULL, &rc5, &e5);
        XS_CHECK_INT(rc0, 0);
        XS_CHECK_INT(rc1, 0);
        XS_CHECK_INT(rc5, 0);
        XS_CHECK(req_equal(whole, bytes));
        XS_CHECK(req_equal(whole, fives));
        if (rc0 || !req_equal(whole, bytes))
            fprintf(stderr, "  (request %zu: %s)\n", i, e0.message);
        xs_http_request_free(whole);
        xs_http_request_free(bytes);
        xs_http_request_free(fives);
    }

    /* And the values are the right ones. */
    int rc = 0;
    xs_error_t err = {0};
    xs_http_request_t *req =
        parse_one(same_requests[2], strlen(same_requests[2]), 1, NULL, &rc, &err);
    XS_CHECK(req != NULL);
    if (req) {
        XS_CHECK(req->chunked);
        XS_CHECK_INT(req->body_len, 23);
        XS_CHECK_STR(req->body, "Wikipedia in\r\n\r\nchunks.");
        XS_CHECK_STR(xs_http_query(req, "x"), "A b");
        XS_CHECK_INT(req->n_headers, 1); /* the trailer is not a header */
    }
    xs_http_request_free(req);

    req = parse_one(same_requests[4], strlen(same_requests[4]), 1, NULL, &rc, &err);
    XS_CHECK(req != NULL);
    if (req) {
        XS_CHECK_INT(req->method, XS_HTTP_PATCH);
        XS_CHECK_STR(xs_http_header(req, "x-folded"), "first  second");
        XS_CHECK_STR(req->body, "{}");
    }
    xs_http_request_free(req);

    req = parse_one(same_requests[5], strlen(same_requests[5]), 0, NULL, &rc, &err);
    XS_CHECK(req != NULL);
    if (req) {
        XS_CHECK_STR(req->path, "/v1/health");
        XS_CHECK_STR(xs_http_query(req, "verbose"), "1");
        XS_CHECK(!req->keep_alive);
    }
    xs_http_request_free(req);
}

static void test_pipelined(void)
{
    const char text[] = "GET /v1/jobs/a HTTP/1.1\r\nHost: x\r\n\r\n"
                        "POST /v1/jobs HTTP/1.1\r\nContent-Length: 5\r\n\r\nhello"
                        "POST /v1/jobs HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"
                        "3\r\nabc\r\n0\r\n\r\n"
                        "GET /v1/jobs/b HTTP/1.1\r\nConnection: close\r\n\r\n";
    static const char *const paths[] = {"/v1/jobs/a", "/v1/jobs", "/v1/jobs", "/v1/jobs/b"};
    static const char *const bodies[] = {"", "hello", "abc", ""};
    static const size_t steps[] = {0, 1, 3, 10, 64};

    for (size_t s = 0; s < sizeof steps / sizeof steps[0]; s++) {
        xs_http_conn_t c;
        xs_http_conn_init(&c, NULL);
        size_t pos = 0;
        for (int i = 0; i < 4; i++) {
            xs_http_request_t *req = NULL;
            xs_error_t err = {0};
            XS_CHECK_INT(feed_request(&c, text, sizeof text - 1, &pos, steps[s], &req, &err), 0);
            XS_CHECK(req != NULL);
            if (!req)
                break;
            XS_CHECK_STR(req->path, paths[i]);
            XS_CHECK_STR(req->body, bodies[i]);
            XS_CHECK(req->keep_alive == (i < 3));
            xs_http_request_free(req);
        }
        XS_CHECK_INT(pos, sizeof text - 1);
        XS_CHECK_INT(xs_http_conn_phase(&c), XS_HTTP_DONE);
        xs_http_conn_close(&c);
    }

    /* One call with everything returns the first request and leaves the rest. */
    xs_http_conn_t c;
    xs_http_conn_init(&c, NULL);
    size_t used = 0;
    xs_http_request_t *req = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_http_feed(&c, text, sizeof text - 1, &used, &req, &err), 0);
    XS_CHECK(req != NULL);
    XS_CHECK_INT(used, strlen("GET /v1/jobs/a HTTP/1.1\r\nHost: x\r\n\r\n"));
    XS_CHECK_INT(xs_http_conn_phase(&c), XS_HTTP_IDLE);
    xs_http_request_free(req);
    xs_http_conn_close(&c);
}

static void test_keep_alive(void)
{
    static const struct {
        const char *text;
        bool keep_alive;
        int minor;
    } cases[] = {
        {"GET / HTTP/1.1\r\n\r\n", true, 1},
        {"GET / HTTP/1.1\r\nConnection: close\r\n\r\n", false, 1},
        {"GET / HTTP/1.1\r\nConnection: Close\r\n\r\n", false, 1},
        {"GET / HTTP/1.0\r\n\r\n", false, 0},
        {"GET / HTTP/1.0\r\nConnection: keep-alive\r\n\r\n", true, 0},
        {"CONNECT localhost:80 HTTP/1.1\r\n\r\n", false, 1},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        int rc = 0;
        xs_error_t err = {0};
        xs_http_request_t *req =
            parse_one(cases[i].text, strlen(cases[i].text), 0, NULL, &rc, &err);
        XS_CHECK_INT(rc, 0);
        XS_CHECK(req != NULL);
        if (req) {
            XS_CHECK(req->keep_alive == cases[i].keep_alive);
            XS_CHECK_INT(req->http_minor, cases[i].minor);
        }
        xs_http_request_free(req);
    }

    /* After a final request only blank lines are tolerated. */
    xs_http_conn_t c;
    xs_http_conn_init(&c, NULL);
    const char text[] = "GET / HTTP/1.0\r\n\r\n";
    size_t used = 0;
    xs_http_request_t *req = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_http_feed(&c, text, sizeof text - 1, &used, &req, &err), 0);
    XS_CHECK(req && !req->keep_alive);
    xs_http_request_free(req);
    XS_CHECK_INT(xs_http_conn_phase(&c), XS_HTTP_DONE);
    XS_CHECK_INT(xs_http_feed(&c, "\r\n", 2, &used, &req, &err), 0);
    XS_CHECK_INT(used, 2);
    XS_CHECK(req == NULL);
    XS_CHECK_INT(xs_http_feed(&c, "GET / HTTP/1.1\r\n\r\n", 18, &used, &req, &err),
                 XS_EINVALID_FIELD);
    XS_CHECK(req == NULL);
    XS_CHECK_CONTAINS(err.message, "after a request that closed the connection");
    XS_CHECK_INT(xs_http_conn_phase(&c), XS_HTTP_FAILED);
    xs_http_conn_close(&c);

    /* An Upgrade header is ignored: the client goes on with HTTP/1.1. */
    const char up[] = "GET / HTTP/1.1\r\nUpgrade: h2c\r\nConnection: Upgrade, HTTP2-Settings\r\n"
                      "HTTP2-Settings: AAMAAABkAAQAoAAAAAIAAAAA\r\n\r\nGET /two HTTP/1.1\r\n\r\n";
    xs_http_conn_init(&c, NULL);
    size_t pos = 0;
    xs_error_t e = {0};
    XS_CHECK_INT(feed_request(&c, up, sizeof up - 1, &pos, 0, &req, &e), 0);
    XS_CHECK(req && req->keep_alive);
    xs_http_request_free(req);
    XS_CHECK_INT(feed_request(&c, up, sizeof up - 1, &pos, 0, &req, &e), 0);
    XS_CHECK(req != NULL);
    if (req)
        XS_CHECK_STR(req->path, "/two");
    xs_http_request_free(req);
    xs_http_conn_close(&c);
}

static void test_chunked_limits(void)
{
    xs_http_limits_t lim = {.max_body_bytes = 8};
    const char ok[] = "POST /x HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"
                      "3\r\nabc\r\n5\r\ndefgh\r\n0\r\n\r\n";
    int rc = 0;
    xs_error_t err = {0};
    xs_http_request_t *req = parse_one(ok, sizeof ok - 1, 1, &lim, &rc, &err);
    XS_CHECK_INT(rc, 0);
    XS_CHECK(req && req->body_len == 8);
    xs_http_request_free(req);

    /* The chunk that would pass the limit is refused from its size line alone. */
    const char big[] = "POST /x HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"
                       "3\r\nabc\r\n6\r\n";
    expect_refused(big, sizeof big - 1, &lim, XS_ETOO_LARGE, 413, "body",
                   "the chunked body exceeds the limit of 8 bytes");

    const char bad[] = "POST /x HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n";
    expect_refused(bad, sizeof bad - 1, NULL, XS_EINVALID_FIELD, 400, "body",
                   "invalid character in chunk size header (HPE_INVALID_CHUNK_SIZE)");

    const char huge[] = "POST /x HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"
                        "ffffffffffffffffffff\r\n";
    expect_refused(huge, sizeof huge - 1, NULL, XS_ETOO_LARGE, 413, "body", "a chunk size");

    /* Unknown codings and a Content-Length next to chunked (request smuggling) are refused. */
    const char gzip[] = "POST /x HTTP/1.1\r\nTransfer-Encoding: gzip\r\n\r\n";
    expect_refused(gzip, sizeof gzip - 1, NULL, XS_EINVALID_FIELD, 400, "body",
                   "HPE_INVALID_TRANSFER_ENCODING");
    const char both[] = "POST /x HTTP/1.1\r\nContent-Length: 3\r\n"
                        "Transfer-Encoding: chunked\r\n\r\n";
    expect_refused(both, sizeof both - 1, NULL, XS_EINVALID_FIELD, 400, "headers",
                   "HPE_UNEXPECTED_CONTENT_LENGTH");
}

/* A 1 MB header line is refused once the header limit is reached, and the framer never holds
 * more than the limit of it. */
static void test_header_too_large(void)
{
    const size_t big = (size_t)1 << 20;
    const char head[] = "GET / HTTP/1.1\r\nX-Big: ";
    char *text = malloc(sizeof head - 1 + big + 4);
    XS_CHECK(text != NULL);
    if (!text)
        return;
    memcpy(text, head, sizeof head - 1);
    memset(text + sizeof head - 1, 'a', big);
    memcpy(text + sizeof head - 1 + big, "\r\n\r\n", 4);
    size_t len = sizeof head - 1 + big + 4;

    /* All at once: refused, having consumed exactly the limit. */
    xs_http_conn_t c;
    xs_http_conn_init(&c, NULL);
    size_t used = 0;
    xs_http_request_t *req = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_http_feed(&c, text, len, &used, &req, &err), XS_ETOO_LARGE);
    XS_CHECK_INT(xs_err_http_status(err.code), 413);
    XS_CHECK_STR(err.field, "headers");
    XS_CHECK_CONTAINS(err.message, "exceed 65536 bytes");
    XS_CHECK_INT(used, XS_HTTP_DEFAULT_MAX_HEADER_BYTES);
    XS_CHECK(req == NULL);
    /* The error sticks. */
    xs_error_t again = {0};
    XS_CHECK_INT(xs_http_feed(&c, "x", 1, &used, &req, &again), XS_ETOO_LARGE);
    XS_CHECK_STR(again.message, err.message);
    xs_http_conn_close(&c);

    /* In 4 KiB reads: what the framer holds never passes the limit. */
    xs_http_conn_init(&c, NULL);
    size_t pos = 0, peak = 0;
    int rc = 0;
    while (pos < len) {
        size_t n = len - pos < 4096 ? len - pos : 4096;
        xs_error_t e = {0};
        rc = xs_http_feed(&c, text + pos, n, &used, &req, &e);
        size_t held = c.url.cap + c.field.cap + c.value.cap + c.body.cap;
        if (held > peak)
            peak = held;
        pos += used;
        if (rc)
            break;
    }
    XS_CHECK_INT(rc, XS_ETOO_LARGE);
    XS_CHECK(pos <= XS_HTTP_DEFAULT_MAX_HEADER_BYTES);
    XS_CHECK(peak <= 2 * XS_HTTP_DEFAULT_MAX_HEADER_BYTES); /* capacities double */
    xs_http_conn_close(&c);
    free(text);

    /* A smaller configured limit, and the header count limit. */
    xs_http_limits_t lim = {.max_header_bytes = 100, .max_headers = 3};
    const char longer[] = "GET / HTTP/1.1\r\nX-A: 0123456789012345678901234567890123456789\r\n"
                          "X-B: 0123456789012345678901234567890123456789\r\n\r\n";
    expect_refused(longer, sizeof longer - 1, &lim, XS_ETOO_LARGE, 413, "headers",
                   "exceed 100 bytes");
    char exact[101];
    snprintf(exact, sizeof exact, "GET / HTTP/1.1\r\nX-A: %075d\r\n\r\n", 7);
    XS_CHECK_INT(strlen(exact), 100); /* exactly the limit: accepted */
    xs_error_t e = {0};
    req = parse_one(exact, 100, 1, &lim, &rc, &e);
    XS_CHECK_INT(rc, 0);
    XS_CHECK(req != NULL);
    xs_http_request_free(req);
    const char many[] = "GET / HTTP/1.1\r\nA: 1\r\nB: 2\r\nC: 3\r\nD: 4\r\n\r\n";
    expect_refused(many, sizeof many - 1, &lim, XS_ETOO_LARGE, 413, "headers",
                   "more than 3 header fields");
}

static void test_content_length(void)
{
    const char absurd[] = "POST /v1/jobs HTTP/1.1\r\nContent-Length: 99999999999999999999\r\n\r\n";
    expect_refused(absurd, sizeof absurd - 1, NULL, XS_ETOO_LARGE, 413, "body",
                   "Content-Length at byte");

    /* Over the limit: refused from the headers alone, before any body byte is sent. */
    const char over[] = "POST /v1/jobs HTTP/1.1\r\nContent-Length: 67108865\r\n\r\n";
    expect_refused(over, sizeof over - 1, NULL, XS_ETOO_LARGE, 413, "body",
                   "Content-Length 67108865 exceeds the limit of 67108864 bytes");

    xs_http_limits_t lim = {.max_body_bytes = 10};
    const char ten[] = "POST / HTTP/1.1\r\nContent-Length: 10\r\n\r\n0123456789";
    int rc = 0;
    xs_error_t err = {0};
    xs_http_request_t *req = parse_one(ten, sizeof ten - 1, 0, &lim, &rc, &err);
    XS_CHECK(req && req->body_len == 10);
    xs_http_request_free(req);
    const char eleven[] = "POST / HTTP/1.1\r\nContent-Length: 11\r\n\r\n";
    expect_refused(eleven, sizeof eleven - 1, &lim, XS_ETOO_LARGE, 413, "body",
                   "Content-Length 11 exceeds the limit of 10 bytes");

    const char junk[] = "POST / HTTP/1.1\r\nContent-Length: 12a\r\n\r\n";
    expect_refused(junk, sizeof junk - 1, NULL, XS_EINVALID_FIELD, 400, "headers",
                   "malformed request at byte 35: invalid character in content-length header "
                   "(HPE_INVALID_CONTENT_LENGTH)");
    const char twice[] = "POST / HTTP/1.1\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\n";
    expect_refused(twice, sizeof twice - 1, NULL, XS_EINVALID_FIELD, 400, "headers",
                   "HPE_UNEXPECTED_CONTENT_LENGTH");
}

static void test_nul_bytes(void)
{
    const char in_header[] = "GET / HTTP/1.1\r\nX-A: a\0b\r\n\r\n";
    expect_refused(in_header, sizeof in_header - 1, NULL, XS_EINVALID_FIELD, 400, "headers",
                   "NUL byte at byte 22 of the request");
    const char in_name[] = "GET / HTTP/1.1\r\nX-\0A: a\r\n\r\n";
    expect_refused(in_name, sizeof in_name - 1, NULL, XS_EINVALID_FIELD, 400, "headers",
                   "NUL byte at byte 18 of the request");
    const char in_line[] = "GET /v1/\0jobs HTTP/1.1\r\n\r\n";
    expect_refused(in_line, sizeof in_line - 1, NULL, XS_EINVALID_FIELD, 400, "request_line",
                   "NUL byte at byte 8 of the request");
    const char first[] = "\0GET / HTTP/1.1\r\n\r\n";
    expect_refused(first, sizeof first - 1, NULL, XS_EINVALID_FIELD, 400, "request_line",
                   "NUL byte at byte 0 of the request");

    /* In a body NUL is data. */
    const char body[] = "POST / HTTP/1.1\r\nContent-Length: 3\r\n\r\na\0b";
    for (size_t step = 0; step < 3; step++) {
        int rc = 0;
        xs_error_t err = {0};
        xs_http_request_t *req = parse_one(body, sizeof body - 1, step, NULL, &rc, &err);
        XS_CHECK_INT(rc, 0);
        XS_CHECK(req && req->body_len == 3 && memcmp(req->body, "a\0b", 3) == 0);
        xs_http_request_free(req);
    }
}

static void test_malformed(void)
{
    const char method[] = "G@T / HTTP/1.1\r\n\r\n";
    expect_refused(method, sizeof method - 1, NULL, XS_EINVALID_FIELD, 400, "request_line",
                   "malformed request at byte 1: invalid HTTP method (HPE_INVALID_METHOD)");
    const char version[] = "GET / HTTP/x.1\r\n\r\n";
    expect_refused(version, sizeof version - 1, NULL, XS_EINVALID_FIELD, 400, "request_line",
                   "malformed request at byte 11: invalid HTTP version (HPE_INVALID_VERSION)");
    const char space[] = "GET /a b HTTP/1.1\r\n\r\n";
    expect_refused(space, sizeof space - 1, NULL, XS_EINVALID_FIELD, 400, "request_line",
                   "malformed request at byte 7:");
    const char header[] = "GET / HTTP/1.1\r\nBad Header\r\n\r\n";
    expect_refused(header, sizeof header - 1, NULL, XS_EINVALID_FIELD, 400, "headers",
                   "malformed request at byte 26: invalid character in header "
                   "(HPE_INVALID_HEADER_TOKEN)");
    /* The offset counts from the start of the current request, not of the connection. */
    const char second[] = "GET / HTTP/1.1\r\n\r\nGET / HTTP/1.1\r\nA:b\r\n\x01\r\n\r\n";
    xs_http_conn_t c;
    xs_http_conn_init(&c, NULL);
    size_t pos = 0;
    xs_http_request_t *req = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(feed_request(&c, second, sizeof second - 1, &pos, 0, &req, &err), 0);
    xs_http_request_free(req);
    XS_CHECK_INT(feed_request(&c, second, sizeof second - 1, &pos, 0, &req, &err),
                 XS_EINVALID_FIELD);
    XS_CHECK_CONTAINS(err.message, "at byte 21:");
    xs_http_conn_close(&c);

    const char http2[] = "GET / HTTP/2.0\r\n\r\n";
    expect_refused(http2, sizeof http2 - 1, NULL, XS_EUNSUPPORTED, 400, "request_line",
                   "HTTP/2.0 is not supported");
    const char bad_query[] = "GET /v1/jobs?state=%zz HTTP/1.1\r\n\r\n";
    expect_refused(bad_query, sizeof bad_query - 1, NULL, XS_EINVALID_FIELD, 400, "query",
                   "malformed percent-escape at byte 6 of the query");
    const char nul_query[] = "GET /v1/jobs?state=a%00 HTTP/1.1\r\n\r\n";
    expect_refused(nul_query, sizeof nul_query - 1, NULL, XS_EINVALID_FIELD, 400, "query",
                   "%00 at byte 7 of the query");
}

static void test_query(void)
{
    const char text[] = "GET /x?a=1+2&b=%41%42%2b&&c&=v&d=&e=x=y#frag HTTP/1.1\r\n\r\n";
    int rc = 0;
    xs_error_t err = {0};
    xs_http_request_t *req = parse_one(text, sizeof text - 1, 0, NULL, &rc, &err);
    XS_CHECK_INT(rc, 0);
    XS_CHECK(req != NULL);
    if (!req)
        return;
    XS_CHECK_STR(req->path, "/x");
    static const char *const want[][2] = {{"a", "1 2"}, {"b", "AB+"}, {"c", ""},
                                          {"", "v"},    {"d", ""},    {"e", "x=y"}};
    XS_CHECK_INT(req->n_query, 6);
    for (size_t i = 0; i < 6 && i < req->n_query; i++) {
        XS_CHECK_STR(req->query[i].key, want[i][0]);
        XS_CHECK_STR(req->query[i].value, want[i][1]);
    }
    xs_http_request_free(req);
}

static void test_expect_continue(void)
{
    xs_http_conn_t c;
    xs_http_conn_init(&c, NULL);
    const char head[] = "POST /v1/jobs HTTP/1.1\r\nExpect: 100-continue\r\nContent-Length: 5\r\n"
                        "\r\n";
    size_t used = 0;
    xs_http_request_t *req = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_http_conn_phase(&c), XS_HTTP_IDLE);
    XS_CHECK_INT(xs_http_feed(&c, head, 10, &used, &req, &err), 0);
    XS_CHECK_INT(xs_http_conn_phase(&c), XS_HTTP_HEADERS);
    XS_CHECK(!xs_http_conn_take_continue(&c));
    XS_CHECK_INT(xs_http_feed(&c, head + 10, sizeof head - 11, &used, &req, &err), 0);
    XS_CHECK(req == NULL);
    XS_CHECK_INT(xs_http_conn_phase(&c), XS_HTTP_BODY);
    XS_CHECK(xs_http_conn_take_continue(&c));
    XS_CHECK(!xs_http_conn_take_continue(&c));
    XS_CHECK_INT(xs_http_feed(&c, "hel", 3, &used, &req, &err), 0);
    XS_CHECK(req == NULL);

    /* The connection struct may move between calls. */
    xs_http_conn_t moved;
    memcpy(&moved, &c, sizeof c);
    XS_CHECK_INT(xs_http_feed(&moved, "lo", 2, &used, &req, &err), 0);
    XS_CHECK(req != NULL);
    if (req)
        XS_CHECK_STR(req->body, "hello");
    xs_http_request_free(req);
    XS_CHECK_INT(xs_http_conn_phase(&moved), XS_HTTP_IDLE);
    xs_http_conn_close(&moved);
}

static void test_path_split(void)
{
    char seg[XS_HTTP_SEGMENTS_MAX][XS_HTTP_SEGMENT_MAX];
    int n = -1;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_http_path_split("/v1/jobs/j-000017/log", seg, XS_HTTP_SEGMENTS_MAX, &n, &err),
                 0);
    XS_CHECK_INT(n, 4);
    XS_CHECK_STR(seg[0], "v1");
    XS_CHECK_STR(seg[2], "j-000017");
    XS_CHECK_STR(seg[3], "log");
    XS_CHECK_INT(xs_http_path_split("/", seg, XS_HTTP_SEGMENTS_MAX, &n, &err), 0);
    XS_CHECK_INT(n, 0);
    XS_CHECK_INT(xs_http_path_split("/a%20b/%7E", seg, XS_HTTP_SEGMENTS_MAX, &n, &err), 0);
    XS_CHECK_STR(seg[0], "a b");
    XS_CHECK_STR(seg[1], "~");
    XS_CHECK_INT(xs_http_path_split("/.x/..y/...", NULL, XS_HTTP_SEGMENTS_MAX, &n, &err), 0);
    XS_CHECK_INT(n, 3);

    static const struct {
        const char *path;
        int code;
        const char *msg;
    } bad[] = {
        {"/v1/jobs/../x", XS_ENOT_FOUND, "segment 3 (\"..\") is \"..\" after decoding"},
        {"/v1/jobs/%2e%2e/x", XS_ENOT_FOUND, "segment 3 (\"%2e%2e\") is \"..\" after decoding"},
        {"/v1/jobs/%2E%2e", XS_ENOT_FOUND, "is \"..\" after decoding"},
        {"/v1/./jobs", XS_ENOT_FOUND, "segment 2 (\".\") is \".\" after decoding"},
        {"/v1/%2e/jobs", XS_ENOT_FOUND, "is \".\" after decoding"},
        {"/v1/jobs/a%2fb", XS_ENOT_FOUND, "contains \"/\" after decoding"},
        {"/v1/jobs/..%2f..", XS_ENOT_FOUND, "contains \"/\" after decoding"},
        {"/v1/jobs/a%00b", XS_ENOT_FOUND, "contains NUL after decoding"},
        {"/v1//jobs", XS_ENOT_FOUND, "segment 2 is empty"},
        {"/v1/jobs/", XS_ENOT_FOUND, "segment 3 is empty"},
        {"v1/jobs", XS_ENOT_FOUND, "must start with \"/\""},
        {"", XS_ENOT_FOUND, "must start with \"/\""},
        {"/v1/jobs/%zz", XS_EINVALID_FIELD, "malformed percent-escape"},
        {"/v1/jobs/%4", XS_EINVALID_FIELD, "malformed percent-escape"},
        {"/v1/jobs/%", XS_EINVALID_FIELD, "malformed percent-escape"},
        {"/a/b/c/d/e/f/g/h/i/j/k/l/m/n/o/p/q", XS_ENOT_FOUND, "more than 16 segments"},
        {"/0123456789012345678901234567890123456789012345678901234567890123", XS_ENOT_FOUND,
         "longer than 63 bytes"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        xs_error_t e = {0};
        int rc = xs_http_path_split(bad[i].path, seg, XS_HTTP_SEGMENTS_MAX, &n, &e);
        XS_CHECK_INT(rc, bad[i].code);
        XS_CHECK_STR(e.field, "path");
        XS_CHECK_CONTAINS(e.message, bad[i].msg);
    }
    XS_CHECK_INT(xs_http_path_split("/"
                                    "012345678901234567890123456789012345678901234567890123456"
                                    "789012",
                                    seg, XS_HTTP_SEGMENTS_MAX, &n, &err),
                 0);
    XS_CHECK_INT(strlen(seg[0]), 63);
    XS_CHECK_INT(xs_err_http_status(XS_ENOT_FOUND), 404);
}

static void test_route_match(void)
{
    char caps[XS_ROUTE_MAX_CAPTURES][XS_HTTP_SEGMENT_MAX];
    int n = -1;
    XS_CHECK(xs_route_match("/v1/jobs/{id}/log", "/v1/jobs/j-000017/log", caps, &n));
    XS_CHECK_INT(n, 1);
    XS_CHECK_STR(caps[0], "j-000017");
    XS_CHECK(xs_route_match("/v1/jobs/{id}", "/v1/jobs/j%2D1", caps, &n));
    XS_CHECK_STR(caps[0], "j-1");
    XS_CHECK(xs_route_match("/v1/jobs", "/v1/jobs", caps, &n));
    XS_CHECK_INT(n, 0);
    XS_CHECK(xs_route_match("/v1/{a}/x/{b}", "/v1/one/x/two", caps, &n));
    XS_CHECK_INT(n, 2);
    XS_CHECK_STR(caps[0], "one");
    XS_CHECK_STR(caps[1], "two");
    XS_CHECK(xs_route_match("/", "/", NULL, NULL));
    XS_CHECK(xs_route_match("/metrics", "/metrics", NULL, &n));

    XS_CHECK(!xs_route_match("/v1/jobs/{id}/log", "/v1/jobs/j-1/logs", caps, &n));
    XS_CHECK(!xs_route_match("/v1/jobs/{id}/log", "/v1/jobs/j-1", caps, &n));
    XS_CHECK(!xs_route_match("/v1/jobs/{id}/log", "/v1/jobs/j-1/log/x", caps, &n));
    XS_CHECK(!xs_route_match("/v1/jobs/{id}/log", "/v1/jobs/%2e%2e/log", caps, &n));
    XS_CHECK(!xs_route_match("/v1/jobs/{id}/log", "/v1/jobs/../log", caps, &n));
    XS_CHECK(!xs_route_match("/v1/jobs/{id}/log", "/v1/jobs//log", caps, &n));
    XS_CHECK(!xs_route_match("/v1/jobs/{id}", "/v1/jobs/a%2fb", caps, &n));
    XS_CHECK(!xs_route_match("/v1/jobs", "/v1/jobs/", caps, &n));
    XS_CHECK(!xs_route_match("/v1/jobs", "/V1/jobs", caps, &n));
    XS_CHECK(!xs_route_match("/v1/health", "/", caps, &n));
    XS_CHECK(!xs_route_match("/", "/v1", caps, &n));
    XS_CHECK_INT(n, 0);
}

/* Checks that a response starts with the status line and a valid, current Date header, and
 * returns the Date value (for building the expected text). */
static const char *response_date(const char *resp, char date[32])
{
    date[0] = '\0';
    const char *d = strstr(resp, "\r\nDate: ");
    if (!d)
        return date;
    d += 8;
    size_t n = strcspn(d, "\r");
    if (n >= 32)
        return date;
    memcpy(date, d, n);
    date[n] = '\0';
    struct tm tm = {0};
    const char *end = strptime(date, "%a, %d %b %Y %H:%M:%S GMT", &tm);
    XS_CHECK(end && *end == '\0');
    long long t = (long long)timegm(&tm), now = (long long)time(NULL);
    XS_CHECK(t <= now && now - t < 60);
    return date;
}

static void test_responses(void)
{
    char d[32];
    xs_http_date(d, 784111777);
    XS_CHECK_STR(d, "Sun, 06 Nov 1994 08:49:37 GMT");
    xs_http_date(d, 0);
    XS_CHECK_STR(d, "Thu, 01 Jan 1970 00:00:00 GMT");

    xs_buf_t out = XS_BUF_INIT;
    const char body[] = "{\"id\":\"j-000017\",\"state\":\"queued\"}";
    XS_CHECK_INT(xs_http_response(&out, 201, "application/json", body, sizeof body - 1, true,
                                  "Location: /v1/jobs/j-000017\r\n"),
                 0);
    char date[32], want[512];
    response_date(out.data, date);
    snprintf(want, sizeof want,
             "HTTP/1.1 201 Created\r\nDate: %s\r\nServer: xsfarm\r\nConnection: keep-alive\r\n"
             "Content-Type: application/json\r\nContent-Length: %zu\r\n"
             "Location: /v1/jobs/j-000017\r\n\r\n%s",
             date, sizeof body - 1, body);
    XS_CHECK_STR(out.data, want);
    XS_CHECK_INT(out.len, strlen(want));

    /* Appends; no content type; a final CRLF is added to the extra headers. */
    size_t first = out.len;
    XS_CHECK_INT(xs_http_response(&out, 404, NULL, "nope", 4, false, "X-A: 1\r\nX-B: 2"), 0);
    response_date(out.data + first, date);
    snprintf(want, sizeof want,
             "HTTP/1.1 404 Not Found\r\nDate: %s\r\nServer: xsfarm\r\nConnection: close\r\n"
             "Content-Length: 4\r\nX-A: 1\r\nX-B: 2\r\n\r\nnope",
             date);
    XS_CHECK_STR(out.data + first, want);
    xs_buf_reset(&out);

    XS_CHECK_INT(xs_http_response(&out, 204, NULL, NULL, 0, true, NULL), 0);
    response_date(out.data, date);
    snprintf(want, sizeof want,
             "HTTP/1.1 204 No Content\r\nDate: %s\r\nServer: xsfarm\r\nConnection: keep-alive\r\n"
             "\r\n",
             date);
    XS_CHECK_STR(out.data, want);
    xs_buf_reset(&out);

    /* Header injection and nonsense are refused and leave the buffer as it was. */
    XS_CHECK_INT(xs_buf_append_str(&out, "kept"), 0);
    XS_CHECK_INT(xs_http_response(&out, 200, NULL, "x", 1, true, "X-A: 1\nX-B: 2\r\n"),
                 XS_EINTERNAL);
    XS_CHECK_INT(xs_http_response(&out, 200, NULL, "x", 1, true, "X-A: 1\r\n\r\nbody"),
                 XS_EINTERNAL);
    XS_CHECK_INT(xs_http_response(&out, 200, "text/plain\r\nX-Evil: 1", "x", 1, true, NULL),
                 XS_EINTERNAL);
    XS_CHECK_INT(xs_http_response(&out, 200, NULL, "x", 1, true, "no colon\r\n"), XS_EINTERNAL);
    XS_CHECK_INT(xs_http_response(&out, 42, NULL, "x", 1, true, NULL), XS_EINTERNAL);
    XS_CHECK_INT(xs_http_response(&out, 304, NULL, "x", 1, true, NULL), XS_EINTERNAL);
    XS_CHECK_STR(out.data, "kept");
    xs_buf_reset(&out);

    /* Chunked. */
    XS_CHECK_INT(xs_http_chunked_head(&out, 200, "application/x-ndjson", true, NULL), 0);
    XS_CHECK_INT(xs_http_chunk(&out, "{\"event\":\"state\"}\n", 18), 0);
    XS_CHECK_INT(xs_http_chunk(&out, "", 0), 0);
    XS_CHECK_INT(xs_http_chunk(&out, "0123456789abcdefX", 17), 0);
    XS_CHECK_INT(xs_http_chunk_end(&out), 0);
    response_date(out.data, date);
    snprintf(want, sizeof want,
             "HTTP/1.1 200 OK\r\nDate: %s\r\nServer: xsfarm\r\nConnection: keep-alive\r\n"
             "Content-Type: application/x-ndjson\r\nTransfer-Encoding: chunked\r\n\r\n"
             "12\r\n{\"event\":\"state\"}\n\r\n11\r\n0123456789abcdefX\r\n0\r\n\r\n",
             date);
    XS_CHECK_STR(out.data, want);
    xs_buf_free(&out);

    XS_CHECK_STR(xs_http_status_reason(200), "OK");
    XS_CHECK_STR(xs_http_status_reason(404), "Not Found");
    XS_CHECK_STR(xs_http_status_reason(405), "Method Not Allowed");
    XS_CHECK_STR(xs_http_status_reason(409), "Conflict");
    XS_CHECK_STR(xs_http_status_reason(413), "Content Too Large");
    XS_CHECK_STR(xs_http_status_reason(429), "Too Many Requests");
    XS_CHECK_STR(xs_http_status_reason(503), "Service Unavailable");
    XS_CHECK_STR(xs_http_status_reason(299), "Unknown");
}

/* The error body of one error, as a new string. */
static char *error_body(const xs_error_t *err)
{
    xs_buf_t out = XS_BUF_INIT;
    XS_CHECK_INT(xs_http_error_json(&out, err), 0);
    return xs_buf_steal(&out);
}

static void test_error_json(void)
{
    xs_error_t err = {0};
    xs_error_set(&err, XS_EINVALID_FIELD, "film.width", "must be an integer in 1..16384, got 0");
    char *s = error_body(&err);
    XS_CHECK_STR(s, "{\"error\":{\"code\":\"invalid_field\",\"message\":\"film.width: must be an "
                    "integer in 1..16384, got 0\",\"field\":\"film.width\"}}");
    free(s);

    xs_error_t nofield = {0};
    xs_error_set(&nofield, XS_EBAD_JSON, NULL, "invalid JSON at line 1, column 2");
    s = error_body(&nofield);
    XS_CHECK_STR(s, "{\"error\":{\"code\":\"bad_json\",\"message\":\"invalid JSON at line 1, "
                    "column 2\"}}");
    free(s);

    xs_error_t esc = {0};
    xs_error_set(&esc, XS_EUNKNOWN_FIELD, "a\"b", "q\"b\\s\n\t\x01 \xc3\xa9 \xff\xe2\x82 end");
    s = error_body(&esc);
    XS_CHECK_STR(s, "{\"error\":{\"code\":\"unknown_field\",\"message\":\"a\\\"b: q\\\"b\\\\s\\n\\t"
                    "\\u0001 \xc3\xa9 \xef\xbf\xbd\xef\xbf\xbd\xef\xbf\xbd end\",\"field\":"
                    "\"a\\\"b\"}}");
    cJSON *doc = cJSON_Parse(s);
    XS_CHECK(doc != NULL);
    cJSON_Delete(doc);
    free(s);

    /* Codes outside the table go out as "internal"; an empty message gets the default. */
    xs_error_t sys = {.code = -2};
    s = error_body(&sys);
    XS_CHECK_STR(s, "{\"error\":{\"code\":\"internal\",\"message\":\"No such file or "
                    "directory\"}}");
    free(s);
    s = error_body(NULL);
    XS_CHECK_STR(s, "{\"error\":{\"code\":\"internal\",\"message\":\"internal error\"}}");
    free(s);

    /* Each error code of the table gives its own wire name and status. */
    xs_error_t big = {0};
    xs_error_set(&big, XS_ETOO_LARGE, "body", "too big");
    s = error_body(&big);
    XS_CHECK_CONTAINS(s, "\"code\":\"too_large\"");
    XS_CHECK_INT(xs_err_http_status(big.code), 413);
    free(s);
}

static void test_buf(void)
{
    xs_buf_t b = XS_BUF_INIT;
    for (int i = 0; i < 1000; i++)
        XS_CHECK_INT(xs_buf_printf(&b, "%d,", i % 10), 0);
    XS_CHECK_INT(b.len, 2000);
    XS_CHECK_INT(b.data[b.len], '\0');
    XS_CHECK(strncmp(b.data, "0,1,2,", 6) == 0);
    XS_CHECK_INT(xs_buf_append(&b, "a\0b", 3), 0);
    XS_CHECK_INT(b.len, 2003);
    XS_CHECK_INT(b.data[2001], '\0');
    XS_CHECK_INT(xs_buf_reserve(&b, (size_t)-1), XS_ENOMEM);
    XS_CHECK_INT(b.len, 2003);
    char *s = xs_buf_steal(&b);
    XS_CHECK(s && b.data == NULL && b.len == 0);
    free(s);
    s = xs_buf_steal(&b);
    XS_CHECK_STR(s, "");
    free(s);
    xs_buf_free(&b);
    xs_buf_free(NULL);

    /* A whole file, past one read chunk and with a NUL inside; a missing file gives -ENOENT. */
    char path[] = "/tmp/xs_test_buf_XXXXXX";
    int fd = mkstemp(path);
    XS_CHECK(fd >= 0);
    FILE *f = fd >= 0 ? fdopen(fd, "wb") : NULL;
    for (int i = 0; f && i < 100000; i++)
        fputc(i == 5 ? 0 : 'a' + i % 26, f);
    if (f)
        fclose(f);
    char *data = NULL;
    size_t len = 0;
    XS_CHECK_INT(xs_buf_read_file(path, &data, &len), 0);
    XS_CHECK_INT(len, 100000);
    XS_CHECK(data && data[5] == 0 && data[99999] == 'a' + 99999 % 26 && data[len] == 0);
    free(data);
    remove(path);
    XS_CHECK_INT(xs_buf_read_file(path, &data, &len), -ENOENT);
    XS_CHECK(data == NULL && len == 0);
}

int main(void)
{
    XS_RUN(test_simple_get);
    XS_RUN(test_byte_by_byte);
    XS_RUN(test_pipelined);
    XS_RUN(test_keep_alive);
    XS_RUN(test_chunked_limits);
    XS_RUN(test_header_too_large);
    XS_RUN(test_content_length);
    XS_RUN(test_nul_bytes);
    XS_RUN(test_malformed);
    XS_RUN(test_query);
    XS_RUN(test_expect_continue);
    XS_RUN(test_path_split);
    XS_RUN(test_route_match);
    XS_RUN(test_responses);
    XS_RUN(test_error_json);
    XS_RUN(test_buf);
    return xs_test_finish();
}
