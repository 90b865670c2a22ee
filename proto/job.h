/*
 * The job: SCENE.md's "Job" JSON (the body of POST /v1/jobs) in, a validated xs_job_t out.
 * The daemon calls xs_job_parse on every submission and stores what xs_job_to_json and
 * xs_job_scene_text give back; the client may call it to check a job before sending it.
 *
 * The invariant: an xs_job_t exists only for a job that can run. Every field is in range,
 * exactly one scene source was given, the scene (with the job's film overrides applied)
 * passed xs_scene_from_json, and every file it names lies inside the scene root. Errors name
 * the exact field of the job document ("render.mode", "film.width", "scene.shapes[2].file",
 * "scene_path") and carry the code whose HTTP status the daemon answers with.
 *
 * Parsing reads the file system in two places only, both confined to scene_root: the file a
 * scene_path names, and (through the scene parser) the existence of asset files.
 */
#ifndef XS_PROTO_JOB_H
#define XS_PROTO_JOB_H

#include <stdbool.h>
#include <stddef.h>

#include "proto/error.h"
#include "proto/scene.h"
#include "proto/vocab.h"

#define XS_JOB_DEFAULT_MAX_SPP 65535
#define XS_JOB_DEFAULT_MAX_JSON_BYTES ((size_t)64 << 20)
#define XS_JOB_MAX_JSON_DEPTH 64 /* nesting of the whole document, inline scene included */
#define XS_JOB_NAME_MAX 128      /* bytes */
#define XS_JOB_PRIORITY_MIN (-1000)
#define XS_JOB_PRIORITY_MAX 1000

typedef struct xs_job_render {
    xs_mode_t mode;    /* default xs (vocab.h) */
    int max_spp;       /* 1..limits.max_spp, default 16 */
    int min_spp;       /* 0..max_spp, default 1 */
    double weights[2]; /* [wx, ws], finite, >= 0, default [0.5, 0.5] */
    xs_op_t op;        /* default add */
} xs_job_render_t;

typedef struct xs_job_limits {
    int max_spp;           /* render.max_spp; default XS_JOB_DEFAULT_MAX_SPP */
    int max_dim;           /* film width and height; default XS_SCENE_MAX_DIM (its maximum) */
    size_t max_json_bytes; /* the job text and a scene_path file each; default 64 MiB */
} xs_job_limits_t;

typedef struct xs_job {
    char *name; /* given, or the scene file's name without ".json", or "job" */
    /* Inline scene: the scene object exactly as submitted (no overrides, relative paths kept),
     * re-serialised canonically (see xs_job_to_json). NULL for a scene_path job. */
    char *scene_json;
    char *scene_path; /* scene_path as given (relative to the root); NULL for inline */
    char *scene_file; /* real absolute path of that file; NULL for inline */
    xs_job_render_t render;
    /* The film the job renders: the scene's, with the overrides applied. */
    xs_film_t film;
    bool film_width_set, film_height_set, film_seed_set; /* which overrides the job gave */
    int priority;                                        /* XS_JOB_PRIORITY_MIN..MAX, default 0 */
    xs_scene_t *scene; /* the validated scene, overrides applied; owned */
    char *scene_text;  /* private: what xs_job_scene_text copies */
} xs_job_t;

/* Fills l with the defaults. */
void xs_job_limits_default(xs_job_limits_t *l);

/*
 * Parses and validates a job.
 *   json, len   the text (need not be NUL-terminated)
 *   lim         NULL, or limits whose 0 fields mean the default; max_dim is capped at
 *               XS_SCENE_MAX_DIM and max_spp at 65535, what the scene and EXR formats hold
 *   scene_root  the folder scene_path is relative to and no scene file may leave; NULL means
 *               none: scene_path is refused, and an inline scene may name no file
 * Inline scenes resolve relative file paths against scene_root. A scene_path scene resolves
 * them against its own folder, as xs_scene_load_file does, and may not leave scene_root.
 * scene_path is refused with XS_EBAD_PATH, field "scene_path", when it is absolute, has a ".."
 * component, or (symlinks resolved) leads out of the root; with XS_EBAD_FILE when the file is
 * missing or not a regular file.
 * On success *out owns a new job; on failure *out is NULL and err names the field.
 */
int xs_job_parse(const char *json, size_t len, const xs_job_limits_t *lim, const char *scene_root,
                 xs_job_t **out, xs_error_t *err);

/*
 * The scene JSON the worker renders, as a new string (NULL when out of memory): the inline
 * scene or the scene_path file's contents, with
 *   - the job's film overrides written into "film" (created if the scene had none), and
 *   - every asset path ("file" of each mesh shape and of each grid density) replaced by the
 *     real absolute path it resolved to,
 * serialised canonically like xs_job_to_json. Because no relative path is left, the text can
 * be written anywhere, e.g. the job directory; loading it must still pass the scene root as
 * root (xs_scene_load_file(path, scene_root, ...)) since the assets live there.
 */
char *xs_job_scene_text(const xs_job_t *job);

/*
 * The normalised job as canonical JSON for storage: every field present with its default
 * filled in ("film" holds the effective width, height and seed; "scene" is the inline scene
 * as submitted, or "scene_path" the path as given), keys sorted bytewise at every level, no
 * whitespace, numbers as cJSON prints them (exact round trip). Parsing the text again gives
 * the same job and the same text. *out is a new string.
 */
int xs_job_to_json(const xs_job_t *job, char **out, xs_error_t *err);

void xs_job_free(xs_job_t *job);

#endif
