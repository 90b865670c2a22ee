/*
 * Batches: many jobs submitted as one (POST /v1/batches, `xsclient batch`), described by a
 * batch document that the daemon expands into ordinary jobs (docs/BATCH.md has the format):
 *
 *   a job                          the same JSON as POST /v1/jobs: a batch of one
 *   {"name", "jobs": [ELEMENT...]} each ELEMENT a job or a generator
 *   a generator                    {"name"?, "base": JOB, "sweep"?: SWEEP | [SWEEP...],
 *                                   "camera_path"?: {"frames", "from", "to"}}
 *   SWEEP                          {"field": PATH, "values": [...]} or
 *                                  {"field": PATH, "from", "to", "steps", "spacing"?}
 *
 * A generator makes one job per frame: a copy of base with each sweep's value k written at
 * its field path (jsonpath.h; rooted at the job: "scene.media[0].density.value",
 * "render.max_spp") and the camera fields of camera_path interpolated linearly. A base that
 * names its scene by scene_path has the file's scene (film overrides applied, asset paths
 * made absolute) put inline when a frame changes the scene, so every expanded job is a
 * complete job that POST /v1/jobs would accept as it stands.
 *
 * xs_batch_parse validates every expanded job with xs_job_parse. The invariant: a batch
 * comes back whole (every job valid) or not at all, and an error names the element of the
 * batch document that is wrong, e.g. "jobs[3].film.width", "jobs[1].sweep.values[2]",
 * "camera_path" or "base.scene_path", with the frame it showed up in. Reads the file system
 * only through xs_job_parse (scene_path files and asset checks, confined to scene_root).
 */
#ifndef XS_PROTO_BATCH_H
#define XS_PROTO_BATCH_H

#include <stddef.h>

#include "proto/error.h"
#include "proto/job.h"

#define XS_BATCH_DEFAULT_MAX_JOBS 1000
/* The expanded jobs' canonical JSON together; a batch of a big inline scene repeats it. */
#define XS_BATCH_DEFAULT_MAX_BYTES ((size_t)256 << 20)
#define XS_BATCH_MAX_SWEEPS 16

typedef struct xs_batch_limits {
    int max_jobs;     /* jobs after expansion; 0: XS_BATCH_DEFAULT_MAX_JOBS */
    size_t max_bytes; /* 0: XS_BATCH_DEFAULT_MAX_BYTES */
} xs_batch_limits_t;

typedef struct xs_batch_job {
    xs_job_t *job;  /* validated; owned */
    char *job_json; /* xs_job_to_json of it; owned */
    int element;    /* its element of "jobs" (0 for a document that is one element) */
    int frame;      /* its frame in a generator, -1 for a plain job */
} xs_batch_job_t;

typedef struct xs_batch {
    char *name; /* the document's, else its one element's job name, else "batch" */
    xs_batch_job_t *jobs;
    size_t n;
} xs_batch_t;

/* Parses, expands and validates a batch document (text need not be NUL-terminated).
 * jlim and scene_root are what xs_job_parse gets for every job. On success *out owns a
 * new batch; on failure *out is NULL and err names the field. */
int xs_batch_parse(const char *json, size_t len, const xs_batch_limits_t *blim,
                   const xs_job_limits_t *jlim, const char *scene_root, xs_batch_t **out,
                   xs_error_t *err);

void xs_batch_free(xs_batch_t *batch);

#endif
