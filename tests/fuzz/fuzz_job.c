/*
 * libFuzzer target for job validation (proto/job.c, and through it the scene parser and the
 * path confinement): one input is one POST /v1/jobs body, parsed against a scratch scene root
 * (fuzz_support.h) so that scene_path and asset paths meet real files, folders and symlinks.
 *
 * For an accepted job it also checks the promises job.h makes about what the daemon stores:
 * the canonical JSON parses again to the same text, and the scene text the worker will get
 * is itself a valid scene under the same root.
 */
#include <stdlib.h>
#include <string.h>

#include "proto/error.h"
#include "proto/job.h"
#include "proto/scene.h"

#include "tests/fuzz/fuzz_support.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *root = fuzz_scene_root();
    xs_job_t *job = NULL;
    xs_error_t err = {0};
    int rc = xs_job_parse((const char *)data, size, NULL, root, &job, &err);
    if (rc < 0) {
        FUZZ_CHECK(job == NULL);
        FUZZ_CHECK(strnlen(err.message, sizeof err.message) < sizeof err.message);
        return 0;
    }
    FUZZ_CHECK(rc == 0 && job != NULL && job->scene != NULL);

    char *canon = NULL;
    FUZZ_CHECK(xs_job_to_json(job, &canon, &err) == 0 && canon != NULL);
    xs_job_t *again = NULL;
    FUZZ_CHECK(xs_job_parse(canon, strlen(canon), NULL, root, &again, &err) == 0);
    char *canon2 = NULL;
    FUZZ_CHECK(xs_job_to_json(again, &canon2, &err) == 0 && canon2 != NULL);
    FUZZ_CHECK(strcmp(canon, canon2) == 0);

    char *text = xs_job_scene_text(job);
    FUZZ_CHECK(text != NULL);
    xs_scene_t *scene = NULL;
    FUZZ_CHECK(xs_scene_parse(text, strlen(text), root, root, &scene, &err) == 0);
    FUZZ_CHECK(scene->film.width == job->film.width && scene->film.height == job->film.height);

    xs_scene_free(scene);
    free(text);
    free(canon2);
    xs_job_free(again);
    free(canon);
    xs_job_free(job);
    return 0;
}
