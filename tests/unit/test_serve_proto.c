/*
 * The worker protocol's assignment lines (worker/serve_proto.h): valid lines with and without
 * "attempt", unknown keys ignored, and every malformed or out-of-range line refused.
 */
#include "tests/unit/xs_test.h"
#include "worker/serve_proto.h"

static void test_valid(void)
{
    int tile = -1, rect[4] = {0}, attempt = -1;
    XS_CHECK_INT(xs_serve_parse_assignment("{\"tile\":3,\"rect\":[1,2,30,40],\"attempt\":2}\n",
                                           &tile, rect, &attempt),
                 0);
    XS_CHECK_INT(tile, 3);
    XS_CHECK_INT(rect[0], 1);
    XS_CHECK_INT(rect[1], 2);
    XS_CHECK_INT(rect[2], 30);
    XS_CHECK_INT(rect[3], 40);
    XS_CHECK_INT(attempt, 2);
    XS_CHECK_INT(xs_serve_parse_assignment("{\"rect\":[0,0,8,8],\"tile\":0,\"x\":\"y\"}", &tile,
                                           rect, &attempt),
                 0);
    XS_CHECK_INT(tile, 0);
    XS_CHECK_INT(attempt, 1); /* absent: the first attempt */
}

static void test_refused(void)
{
    const char *bad[] = {
        "",
        "not json",
        "{\"tile\":1}",
        "{\"rect\":[0,0,8,8]}",
        "{\"tile\":-1,\"rect\":[0,0,8,8]}",
        "{\"tile\":1e9,\"rect\":[0,0,8,8]}",
        "{\"tile\":\"1\",\"rect\":[0,0,8,8]}",
        "{\"tile\":1,\"rect\":[0,0,8]}",
        "{\"tile\":1,\"rect\":[0,0,8,8,8]}",
        "{\"tile\":1,\"rect\":[0,-1,8,8]}",
        "{\"tile\":1,\"rect\":[0,0,8,2e6]}",
        "{\"tile\":1,\"rect\":[0,0,\"8\",8]}",
        "{\"tile\":1,\"rect\":[0,0,8,8],\"attempt\":2.2e61}",
        "{\"tile\":1,\"rect\":[0,0,8,8],\"attempt\":-3}",
        "[1,2,3]",
    };
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        int tile, rect[4], attempt;
        int rc = xs_serve_parse_assignment(bad[i], &tile, rect, &attempt);
        if (rc != -1)
            fprintf(stderr, "accepted: %s\n", bad[i]);
        XS_CHECK_INT(rc, -1);
    }
}

int main(void)
{
    XS_RUN(test_valid);
    XS_RUN(test_refused);
    return xs_test_finish();
}
