/*
 * libFuzzer target for batch documents (proto/batch.c and proto/jsonpath.c, and through them
 * the job and scene parsers): one input is one POST /v1/batches body, expanded against the
 * scratch scene root of fuzz_support.h with a small job limit, so sweeps and camera paths of
 * every shape meet real scene files.
 *
 * For an accepted batch it checks what batch.h promises: 1..limit jobs, each a job that
 * xs_job_parse accepts again from its stored JSON with the same canonical text, and frames
 * numbered in order within their element.
 */
#include <stdlib.h>
#include <string.h>

#include "proto/batch.h"
#include "proto/error.h"
#include "proto/job.h"

#include "tests/fuzz/fuzz_support.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *root = fuzz_scene_root();
    xs_batch_limits_t bl = {.max_jobs = 16};
    xs_batch_t *b = NULL;
    xs_error_t err = {0};
    int rc = xs_batch_parse((const char *)data, size, &bl, NULL, root, &b, &err);
    if (rc < 0) {
        FUZZ_CHECK(b == NULL);
        FUZZ_CHECK(strnlen(err.message, sizeof err.message) < sizeof err.message);
        return 0;
    }
    FUZZ_CHECK(rc == 0 && b != NULL && b->n >= 1 && b->n <= 16 && b->name && b->name[0]);
    for (size_t i = 0; i < b->n; i++) {
        const xs_batch_job_t *j = &b->jobs[i];
        FUZZ_CHECK(j->job && j->job_json);
        if (i > 0 && j->element == b->jobs[i - 1].element && j->frame >= 0)
            FUZZ_CHECK(j->frame == b->jobs[i - 1].frame + 1);
        xs_job_t *again = NULL;
        xs_error_t e2 = {0};
        FUZZ_CHECK(xs_job_parse(j->job_json, strlen(j->job_json), NULL, root, &again, &e2) == 0);
        char *canon = NULL;
        FUZZ_CHECK(xs_job_to_json(again, &canon, &e2) == 0 && !strcmp(canon, j->job_json));
        free(canon);
        xs_job_free(again);
    }
    xs_batch_free(b);
    return 0;
}
