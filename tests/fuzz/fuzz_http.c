/*
 * libFuzzer target for the HTTP request framer (proto/http.c): the bytes of one connection,
 * fed in pieces, through every request they hold.
 *
 * The piece sizes come from a hash of the first bytes, so the same input always splits the
 * same way and the corpus (plain requests, as curl would send them) needs no header of its
 * own. An input that starts with the byte 0xFF (never valid HTTP) instead takes its next three
 * bytes as small limits (header bytes, header count, body bytes) and is fed from its fifth
 * byte on, which lets the fuzzer reach every "too large" path with short inputs.
 *
 * Besides the sanitizers, it checks what http.h promises: no more bytes consumed than given,
 * every byte consumed while a request is incomplete, a NUL after every body, no NUL inside a
 * header, the same error again after a failure, and progress on every returned request.
 */
#include <stdbool.h>
#include <string.h>

#include "proto/buf.h"
#include "proto/error.h"
#include "proto/http.h"

#include "tests/fuzz/fuzz_support.h"

static uint64_t next_rand(uint64_t *s)
{
    /* splitmix64: any seed, including 0, gives a full-period sequence. */
    uint64_t z = (*s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

/* Everything a handler might look at, so the sanitizers see every byte of the request. */
static void exercise_request(const xs_http_request_t *req)
{
    FUZZ_CHECK(req->method_name != NULL);
    FUZZ_CHECK(req->target != NULL && req->path != NULL);
    FUZZ_CHECK(req->body != NULL && req->body[req->body_len] == '\0');
    FUZZ_CHECK(req->n_headers == 0 || req->headers != NULL);
    FUZZ_CHECK(req->n_query == 0 || req->query != NULL);
    size_t total = strlen(req->target) + strlen(req->path);
    for (size_t i = 0; i < req->n_headers; i++)
        total += strlen(req->headers[i].key) + strlen(req->headers[i].value);
    for (size_t i = 0; i < req->n_query; i++)
        total += strlen(req->query[i].key) + strlen(req->query[i].value);
    (void)total;
    (void)xs_http_header(req, "content-length");
    (void)xs_http_header(req, "Host");
    (void)xs_http_query(req, "state");

    char segs[XS_HTTP_SEGMENTS_MAX][XS_HTTP_SEGMENT_MAX];
    int n = -1;
    xs_error_t err = {0};
    if (xs_http_path_split(req->path, segs, XS_HTTP_SEGMENTS_MAX, &n, &err) == 0) {
        FUZZ_CHECK(n >= 0 && n <= XS_HTTP_SEGMENTS_MAX);
        for (int i = 0; i < n; i++) {
            size_t len = strnlen(segs[i], XS_HTTP_SEGMENT_MAX);
            FUZZ_CHECK(len > 0 && len < XS_HTTP_SEGMENT_MAX);
            FUZZ_CHECK(strchr(segs[i], '/') == NULL);
            FUZZ_CHECK(strcmp(segs[i], ".") != 0 && strcmp(segs[i], "..") != 0);
        }
    }
    static const char *const patterns[] = {
        "/v1/health", "/v1/jobs", "/v1/jobs/{id}", "/v1/jobs/{id}/log", "/v1/jobs/{id}/tiles/{t}",
    };
    char caps[XS_ROUTE_MAX_CAPTURES][XS_HTTP_SEGMENT_MAX];
    for (size_t p = 0; p < sizeof patterns / sizeof patterns[0]; p++) {
        int nc = -1;
        if (xs_route_match(patterns[p], req->path, caps, &nc))
            FUZZ_CHECK(nc >= 0 && nc <= XS_ROUTE_MAX_CAPTURES);
    }
}

/* The error answer the daemon would send: exercises the escaping of the message, which
 * quotes bytes of the request. */
static void exercise_error(const xs_error_t *err)
{
    xs_buf_t out;
    xs_buf_init(&out);
    FUZZ_CHECK(xs_http_error_json(&out, err) == 0);
    xs_buf_free(&out);
    (void)xs_err_http_status(err->code);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    xs_http_limits_t lim = {0};
    if (size >= 4 && data[0] == 0xFF) {
        lim.max_header_bytes = 16 + (size_t)data[1] * 4;
        lim.max_headers = 1 + data[2] % 16;
        lim.max_body_bytes = 1 + (size_t)data[3] * 2;
        data += 4;
        size -= 4;
    }
    uint64_t seed = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < size && i < 8; i++)
        seed = (seed ^ data[i]) * 0x100000001b3ull;

    xs_http_conn_t c;
    xs_http_conn_init(&c, lim.max_header_bytes ? &lim : NULL);
    size_t pos = 0;
    bool failed = false;
    int fail_code = 0;
    while (pos < size && !failed) {
        uint64_t r = next_rand(&seed);
        size_t left = size - pos;
        /* Mostly small pieces, which split tokens and CRLFs; now and then all the rest. */
        size_t piece = r % 8 == 0 ? left : 1 + (size_t)(r >> 8) % 24;
        if (piece > left)
            piece = left;
        const char *p = (const char *)data + pos;
        size_t n = piece;
        int empty_requests = 0;
        for (;;) {
            size_t used = (size_t)-1;
            xs_http_request_t *req = NULL;
            xs_error_t err = {0};
            int rc = xs_http_feed(&c, p, n, &used, &req, &err);
            (void)xs_http_conn_take_continue(&c);
            if (rc < 0) {
                FUZZ_CHECK(req == NULL);
                FUZZ_CHECK(used <= n);
                FUZZ_CHECK(xs_http_conn_phase(&c) == XS_HTTP_FAILED);
                exercise_error(&err);
                failed = true;
                fail_code = rc;
                break;
            }
            FUZZ_CHECK(rc == 0 && used <= n);
            if (!req) {
                FUZZ_CHECK(used == n);
                break;
            }
            exercise_request(req);
            xs_http_request_free(req);
            /* A request made of no new bytes twice in a row would spin the daemon. */
            empty_requests = used == 0 ? empty_requests + 1 : 0;
            FUZZ_CHECK(empty_requests < 2);
            p += used;
            n -= used;
            if (n == 0)
                break;
        }
        pos += piece;
    }
    if (failed) {
        /* Once failed, every later feed gives the same error. */
        size_t used = 0;
        xs_http_request_t *req = NULL;
        xs_error_t err = {0};
        int rc = xs_http_feed(&c, "GET / HTTP/1.1\r\n\r\n", 18, &used, &req, &err);
        FUZZ_CHECK(rc == fail_code && req == NULL);
    }
    xs_http_conn_close(&c);
    return 0;
}
