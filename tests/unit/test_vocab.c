/*
 * Unit tests for proto/vocab.c: every wire string exactly as the API, the store's columns,
 * render.json and the command lines have always spelled it (a change here is a change of the
 * protocol and of every database), the enum order the store's arrays rely on, name and parse
 * as inverses, out-of-range values, the exit codes, and the joined lists in error messages.
 */
#include "proto/vocab.h"

#include "tests/unit/xs_test.h"

static void check_names(const char *const *names, int n, const char *want)
{
    char got[256];
    xs_vocab_join(got, sizeof got, names, " ");
    XS_CHECK_STR(got, want);
    XS_CHECK(names[n] == NULL);
}

static void test_wire_strings(void)
{
    check_names(xs_job_state_names, XS_JOB_N_STATES,
                "queued prepass rendering stitching paused done failed cancelled");
    check_names(xs_tile_state_names, XS_TILE_N_STATES, "queued rendering done failed");
    check_names(xs_mode_names, XS_N_MODES, "gold xs x s xs-adaptive");
    check_names(xs_op_names, XS_N_OPS, "add mul");
    XS_CHECK_STR(xs_batch_op_name(XS_BATCH_CANCEL), "cancel");
    XS_CHECK_STR(xs_batch_op_name(XS_BATCH_PRIORITY), "priority");
    XS_CHECK_INT(XS_JOB_QUEUED, 0);
    XS_CHECK_INT(XS_JOB_CANCELLED, 7);
    XS_CHECK_INT(XS_MODE_GOLD, 0);
    XS_CHECK_INT(XS_MODE_XS_ADAPTIVE, 4);
}

static void test_round_trip(void)
{
    for (int i = 0; i < XS_JOB_N_STATES; i++)
        XS_CHECK_INT(xs_job_state_parse(xs_job_state_name(i)), i);
    for (int i = 0; i < XS_TILE_N_STATES; i++)
        XS_CHECK_INT(xs_tile_state_parse(xs_tile_state_name(i)), i);
    for (int i = 0; i < XS_N_MODES; i++)
        XS_CHECK_INT(xs_mode_parse(xs_mode_name(i)), i);
    for (int i = 0; i < XS_N_OPS; i++)
        XS_CHECK_INT(xs_op_parse(xs_op_name(i)), i);
    for (int i = 0; i < XS_BATCH_N_OPS; i++)
        XS_CHECK_INT(xs_batch_op_parse(xs_batch_op_name(i)), i);
    const int out[] = {-1, XS_JOB_N_STATES, 1 << 20};
    for (int i = 0; i < 3; i++) {
        XS_CHECK(xs_job_state_name(out[i]) == NULL);
        XS_CHECK(xs_mode_name(out[i]) == NULL);
    }
    XS_CHECK(xs_tile_state_name(XS_TILE_N_STATES) == NULL);
    XS_CHECK(xs_op_name(XS_N_OPS) == NULL);
    const char *bad[] = {NULL, "", "Done", "done ", "xs_adaptive", "XS"};
    for (int i = 0; i < 6; i++) {
        XS_CHECK_INT(xs_job_state_parse(bad[i]), -1);
        XS_CHECK_INT(xs_mode_parse(bad[i]), -1);
        XS_CHECK_INT(xs_op_parse(bad[i]), -1);
    }
    XS_CHECK(xs_job_state_final(XS_JOB_DONE) && xs_job_state_final(XS_JOB_FAILED) &&
             xs_job_state_final(XS_JOB_CANCELLED));
    XS_CHECK(!xs_job_state_final(XS_JOB_PAUSED) && !xs_job_state_final(-1));
}

static void test_exit_codes(void)
{
    XS_CHECK_INT(XS_EXIT_OK, 0);
    XS_CHECK_INT(XS_EXIT_FAILED, 1);
    XS_CHECK_INT(XS_EXIT_USAGE, 2);
    XS_CHECK_INT(XS_EXIT_UNREACHABLE, 3);
}

static void test_join(void)
{
    char buf[16];
    XS_CHECK_STR(xs_vocab_join(buf, sizeof buf, xs_mode_names, ", "), "gold, xs, x, s,");
    XS_CHECK_STR(xs_vocab_join(buf, 1, xs_mode_names, ", "), "");
    const char *none[] = {NULL};
    XS_CHECK_STR(xs_vocab_join(buf, sizeof buf, none, ", "), "");
}

int main(void)
{
    XS_RUN(test_wire_strings);
    XS_RUN(test_round_trip);
    XS_RUN(test_exit_codes);
    XS_RUN(test_join);
    return xs_test_finish();
}
