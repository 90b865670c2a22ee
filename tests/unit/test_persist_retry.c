/*
 * Tests of daemon/persist_retry.h on a real libuv loop and a real store whose connection is
 * made to refuse writes (PRAGMA query_only, which fails them as a full disk would: an error
 * other than a conflict). With the waits shortened to 20 ms doubling up to 160 ms: three
 * stuck jobs share one schedule whose waits run 20, 40, 80, 160, 160 ... and each refused
 * round tries one write, not three; once writes go through, every job is stored failed with
 * its error in one round; a round that stored something resets the wait to 20 ms; shutdown
 * frees what is left, and the loop closes with no handle open.
 */
#include <sqlite3.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <uv.h>

#include "daemon/daemon.h"
#include "daemon/persist_retry.h"
#include "daemon/store.h"
#include "tests/unit/xs_test.h"

static char tmp_dir[256], db_path[300];

/* The waits seen by a 1 ms sampler, each change once. */
static uint64_t seen[64];
static int n_seen;
static uv_timer_t sampler, stopper;

static void on_sample(uv_timer_t *t)
{
    (void)t;
    uint64_t d = xs_persist_retry_delay_ms();
    if (d && (n_seen == 0 || seen[n_seen - 1] != d) && n_seen < 64)
        seen[n_seen++] = d;
}

static void on_stop(uv_timer_t *t)
{
    (void)t;
    uv_timer_stop(&sampler);
}

/* Runs the loop for ms milliseconds (the retry timer alone does not keep it alive). */
static void run_for(uv_loop_t *loop, uint64_t ms)
{
    uv_timer_start(&sampler, on_sample, 1, 1);
    uv_timer_start(&stopper, on_stop, ms, 0);
    uv_run(loop, UV_RUN_DEFAULT);
}

static void refuse(xs_store_t *s, int on)
{
    XS_CHECK_INT(sqlite3_exec(xs_store_sqlite(s),
                              on ? "PRAGMA query_only = ON" : "PRAGMA query_only = OFF", 0, 0, 0),
                 SQLITE_OK);
}

static int64_t rendering_job(xs_store_t *s)
{
    xs_store_job_t in = {.mode = "gold",
                         .op = "add",
                         .max_spp = 1,
                         .min_spp = 1,
                         .width = 4,
                         .height = 4,
                         .job_json = "{}"};
    int64_t id = 0;
    XS_CHECK_INT(xs_store_job_insert(s, &in, 0, &id, NULL), 0);
    XS_CHECK_INT(xs_store_job_set_state(s, id, XS_JOB_RENDERING, NULL, NULL), 0);
    return id;
}

static void check_job(xs_store_t *s, int64_t id, const char *state, const char *error)
{
    xs_store_job_t j = {0};
    XS_CHECK_INT(xs_store_job_get(s, id, &j, NULL), 0);
    XS_CHECK_STR(j.state, state);
    if (error)
        XS_CHECK_STR(j.error, error);
    xs_store_job_clear(&j);
}

static void test_backoff(void)
{
    const char *base = getenv("TMPDIR");
    snprintf(tmp_dir, sizeof tmp_dir, "%s/xs-retry-XXXXXX", base && base[0] ? base : "/tmp");
    if (!mkdtemp(tmp_dir)) {
        perror("mkdtemp");
        exit(1);
    }
    snprintf(db_path, sizeof db_path, "%s/xsd.db", tmp_dir);
    uv_loop_t loop;
    uv_loop_init(&loop);
    uv_timer_init(&loop, &sampler);
    uv_timer_init(&loop, &stopper);
    xs_daemon_t d = {0};
    d.loop = &loop;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_store_open(db_path, &d.store, &err), 0);
    if (!d.store)
        return;
    int64_t ids[3];
    for (int i = 0; i < 3; i++)
        ids[i] = rendering_job(d.store);

    xs_persist_retry_set_timing(20, 160);
    refuse(d.store, 1);
    char pub[XS_STORE_PUBLIC_ID_MAX];
    for (int i = 0; i < 3; i++) {
        xs_store_public_id(ids[i], pub);
        xs_persist_retry_final(&d, ids[i], pub, XS_STORE_JOB_FAILED, "no space left");
    }
    XS_CHECK_INT(xs_persist_retry_pending(), 3);
    XS_CHECK_INT(xs_persist_retry_delay_ms(), 20);

    /* Until stored, the read paths see the failure from memory, and health has a reason. */
    xs_store_job_t j = {0};
    XS_CHECK_INT(xs_store_job_get(d.store, ids[1], &j, &err), 0);
    XS_CHECK_STR(j.state, "rendering");
    XS_CHECK(xs_persist_retry_overlay(&j));
    XS_CHECK_STR(j.state, "failed");
    XS_CHECK_STR(j.error, "no space left");
    XS_CHECK(j.finished > 0);
    xs_store_job_clear(&j);
    XS_CHECK(xs_persist_retry_has(ids[0]));
    char reason[600];
    XS_CHECK_INT(xs_persist_retry_reason(reason, sizeof reason), 3);
    xs_store_public_id(ids[0], pub);
    XS_CHECK_CONTAINS(reason, "cannot record the state of 3 jobs");
    XS_CHECK_CONTAINS(reason, pub);

    /* Refused rounds at 20, 60, 140, 300, 460, ... ms: about 7 in 1.1 s, one write each. */
    run_for(&loop, 1100);
    uint64_t tried = xs_persist_retry_attempts();
    fprintf(stderr, "  refused for 1.1 s: %llu writes tried, waits", (unsigned long long)tried);
    for (int i = 0; i < n_seen; i++)
        fprintf(stderr, " %llu", (unsigned long long)seen[i]);
    fputc('\n', stderr);
    XS_CHECK(tried >= 4 && tried <= 9);
    XS_CHECK_INT(n_seen, 4);
    XS_CHECK_INT(seen[0], 20);
    XS_CHECK_INT(seen[1], 40);
    XS_CHECK_INT(seen[2], 80);
    XS_CHECK_INT(seen[3], 160);
    XS_CHECK_INT(xs_persist_retry_pending(), 3);
    xs_persist_retry_reason(reason, sizeof reason);
    XS_CHECK_CONTAINS(reason, "readonly"); /* the store's own error, from a refused round */
    refuse(d.store, 0);
    for (int i = 0; i < 3; i++)
        check_job(d.store, ids[i], "rendering", NULL);

    /* Writes go through: the next round (within 160 ms) stores all three. */
    run_for(&loop, 400);
    XS_CHECK_INT(xs_persist_retry_pending(), 0);
    XS_CHECK_INT(xs_persist_retry_delay_ms(), 0);
    XS_CHECK_INT(xs_persist_retry_attempts(), tried + 3);
    for (int i = 0; i < 3; i++)
        check_job(d.store, ids[i], "failed", "no space left");
    XS_CHECK_INT(xs_persist_retry_reason(reason, sizeof reason), 0);
    XS_CHECK_INT(xs_store_job_get(d.store, ids[1], &j, &err), 0);
    XS_CHECK(!xs_persist_retry_overlay(&j));
    xs_store_job_clear(&j);

    /* Reset on success: a job stored in a round brings the wait back to 20 ms for the one
     * still refused behind it (a job the store does not have is refused every time). */
    int64_t a = rendering_job(d.store), missing = 999999;
    refuse(d.store, 1);
    xs_persist_retry_final(&d, a, "j-a", XS_STORE_JOB_FAILED, "again");
    xs_persist_retry_final(&d, missing, "j-missing", XS_STORE_JOB_FAILED, NULL);
    XS_CHECK_INT(xs_persist_retry_delay_ms(), 20);
    n_seen = 0;
    run_for(&loop, 600); /* rounds at 20, 60, 140, 300, 460 */
    XS_CHECK(xs_persist_retry_delay_ms() == 160);
    refuse(d.store, 0);
    n_seen = 0;
    run_for(&loop, 200);
    XS_CHECK_INT(xs_persist_retry_pending(), 1);
    check_job(d.store, a, "failed", "again");
    bool reset = false;
    for (int i = 0; i < n_seen; i++)
        reset |= seen[i] == 20;
    XS_CHECK(reset);
    fprintf(stderr, "  after a stored round, waits");
    for (int i = 0; i < n_seen; i++)
        fprintf(stderr, " %llu", (unsigned long long)seen[i]);
    fputc('\n', stderr);

    /* Shutdown frees the rest and closes the timer. */
    xs_persist_retry_close();
    XS_CHECK_INT(xs_persist_retry_pending(), 0);
    uv_close((uv_handle_t *)&sampler, NULL);
    uv_close((uv_handle_t *)&stopper, NULL);
    uv_run(&loop, UV_RUN_DEFAULT);
    XS_CHECK_INT(uv_loop_close(&loop), 0);
    xs_store_close(d.store);
    char p[340];
    static const char *const suffix[] = {"", "-wal", "-shm"};
    for (int i = 0; i < 3; i++) {
        snprintf(p, sizeof p, "%s%s", db_path, suffix[i]);
        unlink(p);
    }
    rmdir(tmp_dir);
}

int main(void)
{
    XS_RUN(test_backoff);
    return xs_test_finish();
}
