/*
 * The batch document of batch.h: read the structure first (generators checked and their
 * frames counted, so the job limit is known before anything is expanded), then expand and
 * validate one job at a time, freeing each document as soon as its job has been parsed.
 *
 * Interpolation (sweeps with from/to/steps, camera paths): frame k of N uses t = k/(N-1)
 * (t = 0 when N = 1) and the value (1-t)*from + t*to in double precision, so the first frame
 * is exactly `from` and the last exactly `to`; spacing "log" interpolates the logarithms
 * (exp((1-t)*ln from + t*ln to), the ends again exact), for quantities like density that
 * are swept over decades.
 */
#include "proto/batch.h"

#include <cjson/cJSON.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/fields.h"
#include "proto/jsonpath.h"
#include "proto/scene.h"

#define VEC_MAX 16 /* elements of a numeric array that from/to may hold */

typedef struct sweep {
    char field[XS_JSONPATH_MAX + 1];
    const cJSON *values; /* an explicit list, or NULL */
    double from[VEC_MAX], to[VEC_MAX];
    int dim; /* 0: from/to are numbers; else arrays of dim numbers */
    int steps;
    bool log;
} sweep_t;

typedef struct camkey {
    const char *key;
    double from[3], to[3];
    int dim; /* 3 for vectors, 1 for fov_deg */
} camkey_t;

typedef struct gen {
    const cJSON *base;
    const cJSON *name; /* the generator's own name, or NULL */
    sweep_t sweeps[XS_BATCH_MAX_SWEEPS];
    int n_sweeps;
    bool sweep_list; /* "sweep" was an array: fields are sweep[j] */
    camkey_t cam[4];
    int n_cam;
    int frames;
} gen_t;

void xs_batch_free(xs_batch_t *b)
{
    if (!b)
        return;
    for (size_t i = 0; i < b->n; i++) {
        xs_job_free(b->jobs[i].job);
        free(b->jobs[i].job_json);
    }
    free(b->jobs);
    free(b->name);
    free(b);
}

/* ---- small helpers ---- */

static const cJSON *get(const cJSON *o, const char *k)
{
    return cJSON_GetObjectItemCaseSensitive(o, k);
}

/* prefix.rest, or rest alone when prefix is empty (and prefix alone when rest is). */
static void join(char *buf, size_t n, const char *prefix, const char *rest)
{
    const char *parts[3] = {prefix, prefix[0] && rest[0] && rest[0] != '[' ? "." : "", rest};
    size_t used = 0;
    for (int i = 0; i < 3; i++) {
        size_t l = strlen(parts[i]);
        if (used + l >= n)
            l = n - 1 - used;
        memcpy(buf + used, parts[i], l);
        used += l;
    }
    buf[used] = 0;
}

/* Refuses keys of obj (whose field is prefix) that table t does not have, by fields.h's
 * rules: notes skipped, unknown and repeated keys refused. */
static int check_keys(const cJSON *obj, const char *prefix, const xs_field_table_t *t,
                      xs_error_t *err)
{
    xs_fields_t f;
    xs_fields_init(&f, err, prefix, NULL);
    return xs_fields_check_keys(&f, obj, t);
}

typedef struct count {
    int n;
} count_t;

/* An integer in lo..hi at obj.key (required); above hi is a size limit. */
static int get_count(const cJSON *obj, const char *prefix, const char *key, int lo, int hi,
                     int *out, xs_error_t *err)
{
    const xs_field_t row = XS_F_INT(key, count_t, n, XS_FIELD_REQUIRED | XS_FIELD_SIZE, 0, lo, hi);
    xs_fields_t f;
    xs_fields_init(&f, err, prefix, NULL);
    count_t c;
    int rc = xs_fields_read_rows(&f, obj, &row, 1, &c);
    if (rc == 0)
        *out = c.n;
    return rc;
}

/* The keys of each object of a batch document; the code below reads their values. */
#define KEY(k) XS_F_CUSTOM(k, 0, NULL)
static const xs_field_t list_rows[] = {KEY("name"), KEY("jobs")};
static const xs_field_t gen_rows[] = {KEY("name"), KEY("base"), KEY("sweep"), KEY("camera_path")};
static const xs_field_t sweep_rows[] = {KEY("field"), KEY("values"), KEY("from"),
                                        KEY("to"),    KEY("steps"),  KEY("spacing")};
static const xs_field_t path_rows[] = {KEY("frames"), KEY("from"), KEY("to")};
static const xs_field_t cam_rows[] = {KEY("eye"), KEY("look_at"), KEY("up"), KEY("fov_deg")};
#undef KEY
static const xs_field_table_t list_table = XS_FIELD_TABLE(list_rows, NULL);
static const xs_field_table_t gen_table = XS_FIELD_TABLE(gen_rows, NULL);
static const xs_field_table_t sweep_table = XS_FIELD_TABLE(sweep_rows, NULL);
static const xs_field_table_t path_table = XS_FIELD_TABLE(path_rows, NULL);
static const xs_field_table_t cam_table = XS_FIELD_TABLE(cam_rows, NULL);

/* A number or an array of 1..VEC_MAX numbers (want_dim < 0: either; else exactly that
 * shape, 0 meaning a number). */
static int get_numbers(const cJSON *v, const char *field, int want_dim, double *out, int *dim,
                       xs_error_t *err)
{
    char buf[48];
    if (!v)
        return xs_error_set(err, XS_EMISSING_FIELD, field, "is required");
    if (cJSON_IsNumber(v) && (want_dim <= 0)) {
        if (!isfinite(v->valuedouble))
            return xs_error_set(err, XS_EINVALID_FIELD, field, "must be finite");
        out[0] = v->valuedouble;
        *dim = 0;
        return 0;
    }
    int n = cJSON_IsArray(v) ? cJSON_GetArraySize(v) : -1;
    if (n < 1 || n > VEC_MAX || (want_dim >= 0 && n != want_dim)) {
        if (want_dim == 0)
            return xs_error_set(err, XS_EINVALID_FIELD, field, "must be a number like from, got %s",
                                xs_json_describe(buf, v));
        if (want_dim > 0)
            return xs_error_set(err, XS_EINVALID_FIELD, field,
                                "must be an array of %d numbers, got %s", want_dim,
                                n >= 0 ? "another size" : xs_json_describe(buf, v));
        return xs_error_set(err, XS_EINVALID_FIELD, field,
                            "must be a number or an array of 1..%d numbers, got %s", VEC_MAX,
                            xs_json_describe(buf, v));
    }
    for (int i = 0; i < n; i++) {
        const cJSON *e = cJSON_GetArrayItem(v, i);
        if (!cJSON_IsNumber(e) || !isfinite(e->valuedouble)) {
            char f[XS_ERROR_FIELD_MAX + 16];
            snprintf(f, sizeof f, "%s[%d]", field, i);
            return xs_error_set(err, XS_EINVALID_FIELD, f, "must be a finite number, got %s",
                                xs_json_describe(buf, e));
        }
        out[i] = e->valuedouble;
    }
    *dim = n;
    return 0;
}

/* The interpolation weight of frame k of n. */
static double weight(int k, int n)
{
    return n > 1 ? (double)k / (double)(n - 1) : 0.0;
}

static double lerp(double a, double b, int k, int n, bool log_)
{
    if (k == 0)
        return a;
    if (k == n - 1)
        return b;
    double t = weight(k, n);
    return log_ ? exp((1.0 - t) * log(a) + t * log(b)) : (1.0 - t) * a + t * b;
}

/* A new cJSON number or array of the interpolated values. */
static cJSON *lerp_json(const double *a, const double *b, int dim, int k, int n, bool log_)
{
    if (dim == 0)
        return cJSON_CreateNumber(lerp(a[0], b[0], k, n, log_));
    double v[VEC_MAX];
    for (int i = 0; i < dim; i++)
        v[i] = lerp(a[i], b[i], k, n, log_);
    return cJSON_CreateDoubleArray(v, dim);
}

/* Is name usable as a job or batch name (1..128 bytes, no control characters)? */
static bool name_ok(const char *s)
{
    size_t n = strlen(s);
    if (n == 0 || n > XS_JOB_NAME_MAX)
        return false;
    for (const unsigned char *p = (const unsigned char *)s; *p; p++)
        if (*p < 0x20 || *p == 0x7f)
            return false;
    return true;
}

static int check_name(const cJSON *v, const char *field, xs_error_t *err)
{
    char buf[48];
    if (!cJSON_IsString(v) || !name_ok(v->valuestring))
        return xs_error_set(err, XS_EINVALID_FIELD, field,
                            "must be a string of 1..%d bytes without control characters, got %s",
                            XS_JOB_NAME_MAX, xs_json_describe(buf, v));
    return 0;
}

/* Re-records an error of a job inside the batch document: its field goes under prefix. */
static int rebase(const xs_error_t *inner, const char *prefix, xs_error_t *err)
{
    if (!prefix[0]) {
        *err = *inner;
        return inner->code;
    }
    const char *text = inner->message;
    size_t flen = strlen(inner->field);
    if (flen && !strncmp(text, inner->field, flen) && !strncmp(text + flen, ": ", 2))
        text += flen + 2;
    char field[XS_ERROR_FIELD_MAX * 2];
    join(field, sizeof field, prefix, inner->field);
    return xs_error_set(err, inner->code, field, "%s", text);
}

/* Parses a job document given as a cJSON value. */
static int parse_job(const cJSON *doc, const xs_job_limits_t *jlim, const char *root,
                     xs_job_t **job, xs_error_t *err)
{
    char *text = cJSON_PrintUnformatted(doc);
    if (!text)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    int rc = xs_job_parse(text, strlen(text), jlim, root, job, err);
    free(text);
    return rc;
}

/* ---- generators ---- */

static const char *const job_keys[] = {"name", "scene",    "scene_path", "render",
                                       "film", "priority", NULL};

static int read_sweep(const cJSON *s, const char *field, int max_jobs, sweep_t *out,
                      xs_error_t *err)
{
    char f[XS_ERROR_FIELD_MAX], buf[48];
    if (!cJSON_IsObject(s))
        return xs_error_set(err, XS_EINVALID_FIELD, field, "must be an object, got %s",
                            xs_json_describe(buf, s));
    int rc = check_keys(s, field, &sweep_table, err);
    if (rc)
        return rc;
    const cJSON *path = get(s, "field");
    join(f, sizeof f, field, "field");
    if (!path)
        return xs_error_set(err, XS_EMISSING_FIELD, f, "is required (e.g. scene.media[0].g)");
    if (!cJSON_IsString(path))
        return xs_error_set(err, XS_EINVALID_FIELD, f, "must be a field path string, got %s",
                            xs_json_describe(buf, path));
    if ((rc = xs_jsonpath_check(path->valuestring, f, err)))
        return rc;
    size_t k = strcspn(path->valuestring, ".[");
    bool known = false;
    for (int i = 0; job_keys[i] && !known; i++)
        known = strlen(job_keys[i]) == k && !strncmp(job_keys[i], path->valuestring, k);
    if (!known)
        return xs_error_set(err, XS_EINVALID_FIELD, f,
                            "\"%.200s\" must start with a field of the job (scene, scene_path, "
                            "render, film, priority, name); a scene field is scene.%.200s",
                            path->valuestring, path->valuestring);
    snprintf(out->field, sizeof out->field, "%s", path->valuestring);

    const cJSON *values = get(s, "values");
    bool range = get(s, "from") || get(s, "to") || get(s, "steps") || get(s, "spacing");
    if (values && range)
        return xs_error_set(err, XS_EINVALID_FIELD, field,
                            "give either values or from/to/steps, not both");
    if (values) {
        join(f, sizeof f, field, "values");
        int n = cJSON_IsArray(values) ? cJSON_GetArraySize(values) : -1;
        if (n < 1)
            return xs_error_set(err, XS_EINVALID_FIELD, f, "must be a non-empty array, got %s",
                                n == 0 ? "[]" : xs_json_describe(buf, values));
        if (n > max_jobs)
            return xs_error_set(err, XS_ETOO_LARGE, f,
                                "has %d values; a batch holds at most %d jobs", n, max_jobs);
        out->values = values;
        out->steps = n;
        return 0;
    }
    if (!range)
        return xs_error_set(err, XS_EMISSING_FIELD, field, "needs values, or from, to and steps");
    join(f, sizeof f, field, "from");
    if ((rc = get_numbers(get(s, "from"), f, -1, out->from, &out->dim, err)))
        return rc;
    join(f, sizeof f, field, "to");
    int dim_to;
    if ((rc = get_numbers(get(s, "to"), f, out->dim, out->to, &dim_to, err)) ||
        (rc = get_count(s, field, "steps", 1, max_jobs, &out->steps, err)))
        return rc;
    const cJSON *sp = get(s, "spacing");
    if (sp) {
        join(f, sizeof f, field, "spacing");
        if (!cJSON_IsString(sp) ||
            (strcmp(sp->valuestring, "linear") && strcmp(sp->valuestring, "log")))
            return xs_error_set(err, XS_EINVALID_FIELD, f, "must be \"linear\" or \"log\", got %s",
                                xs_json_describe(buf, sp));
        out->log = !strcmp(sp->valuestring, "log");
    }
    for (int i = 0; out->log && i < (out->dim ? out->dim : 1); i++) {
        if (!(out->from[i] > 0) || !(out->to[i] > 0))
            return xs_error_set(err, XS_EINVALID_FIELD, field,
                                "spacing \"log\" needs from and to above 0");
    }
    return 0;
}

static int read_camera_path(const cJSON *c, const char *field, int max_jobs, gen_t *g,
                            xs_error_t *err)
{
    static const char *const cam_keys[] = {"eye", "look_at", "up", "fov_deg", NULL};
    char f[XS_ERROR_FIELD_MAX], buf[48];
    if (!cJSON_IsObject(c))
        return xs_error_set(err, XS_EINVALID_FIELD, field, "must be an object, got %s",
                            xs_json_describe(buf, c));
    int rc = check_keys(c, field, &path_table, err);
    if (rc || (rc = get_count(c, field, "frames", 1, max_jobs, &g->frames, err)))
        return rc;
    const cJSON *from = get(c, "from"), *to = get(c, "to");
    const char *names[2] = {"from", "to"};
    const cJSON *ends[2] = {from, to};
    for (int e = 0; e < 2; e++) {
        join(f, sizeof f, field, names[e]);
        if (!ends[e])
            return xs_error_set(err, XS_EMISSING_FIELD, f,
                                "is required: the camera fields (eye, look_at, up, fov_deg) of "
                                "the %s frame",
                                e ? "last" : "first");
        if (!cJSON_IsObject(ends[e]))
            return xs_error_set(err, XS_EINVALID_FIELD, f, "must be an object, got %s",
                                xs_json_describe(buf, ends[e]));
        if ((rc = check_keys(ends[e], f, &cam_table, err)))
            return rc;
    }
    for (int i = 0; cam_keys[i]; i++) {
        const cJSON *a = get(from, cam_keys[i]), *b = get(to, cam_keys[i]);
        if (!a && !b)
            continue;
        char fa[XS_ERROR_FIELD_MAX], fb[XS_ERROR_FIELD_MAX], pf[XS_ERROR_FIELD_MAX];
        snprintf(pf, sizeof pf, "%s", field);
        join(fa, sizeof fa, pf, "from");
        join(fb, sizeof fb, pf, "to");
        if (!a || !b) {
            char fm[XS_ERROR_FIELD_MAX * 2];
            join(fm, sizeof fm, a ? fb : fa, cam_keys[i]);
            return xs_error_set(err, XS_EMISSING_FIELD, fm,
                                "is required: from and to must give the same camera fields");
        }
        camkey_t *ck = &g->cam[g->n_cam++];
        ck->key = cam_keys[i];
        int want = strcmp(cam_keys[i], "fov_deg") ? 3 : 0, dim;
        char fk[XS_ERROR_FIELD_MAX * 2];
        join(fk, sizeof fk, fa, cam_keys[i]);
        if ((rc = get_numbers(a, fk, want, ck->from, &dim, err)))
            return rc;
        join(fk, sizeof fk, fb, cam_keys[i]);
        if ((rc = get_numbers(b, fk, want, ck->to, &dim, err)))
            return rc;
        ck->dim = dim;
    }
    if (!g->n_cam)
        return xs_error_set(err, XS_EMISSING_FIELD, field,
                            "from and to give no camera field (eye, look_at, up, fov_deg)");
    return 0;
}

/* Reads a generator's structure and counts its frames. */
static int read_gen(const cJSON *el, const char *prefix, int max_jobs, gen_t *g, xs_error_t *err)
{
    char f[XS_ERROR_FIELD_MAX], buf[48];
    memset(g, 0, sizeof *g);
    int rc = check_keys(el, prefix, &gen_table, err);
    if (rc)
        return rc;
    g->base = get(el, "base");
    join(f, sizeof f, prefix, "base");
    if (!cJSON_IsObject(g->base))
        return xs_error_set(err, XS_EINVALID_FIELD, f, "must be a job object, got %s",
                            xs_json_describe(buf, g->base));
    if ((g->name = get(el, "name"))) {
        join(f, sizeof f, prefix, "name");
        if ((rc = check_name(g->name, f, err)))
            return rc;
    }
    const cJSON *sw = get(el, "sweep"), *cp = get(el, "camera_path");
    if (!sw && !cp)
        return xs_error_set(err, XS_EMISSING_FIELD, prefix[0] ? prefix : NULL,
                            "a generator with a base needs a sweep or a camera_path");
    int count = -1;
    char count_from[XS_ERROR_FIELD_MAX + 16] = "";
    if (sw) {
        g->sweep_list = cJSON_IsArray(sw);
        int n = g->sweep_list ? cJSON_GetArraySize(sw) : 1;
        join(f, sizeof f, prefix, "sweep");
        if (n < 1 || n > XS_BATCH_MAX_SWEEPS)
            return xs_error_set(err, XS_EINVALID_FIELD, f,
                                "must be a sweep or an array of 1..%d sweeps", XS_BATCH_MAX_SWEEPS);
        for (int j = 0; j < n; j++) {
            char sf[XS_ERROR_FIELD_MAX + 16];
            if (g->sweep_list)
                snprintf(sf, sizeof sf, "%s[%d]", f, j);
            else
                snprintf(sf, sizeof sf, "%s", f);
            if ((rc = read_sweep(g->sweep_list ? cJSON_GetArrayItem(sw, j) : sw, sf, max_jobs,
                                 &g->sweeps[j], err)))
                return rc;
            g->n_sweeps++;
            if (count < 0) {
                count = g->sweeps[j].steps;
                snprintf(count_from, sizeof count_from, "%s", sf);
            } else if (g->sweeps[j].steps != count) {
                return xs_error_set(err, XS_EINVALID_FIELD, sf,
                                    "has %d values but %s has %d; sweeps of one generator run "
                                    "side by side and need the same count",
                                    g->sweeps[j].steps, count_from, count);
            }
        }
    }
    if (cp) {
        join(f, sizeof f, prefix, "camera_path");
        if ((rc = read_camera_path(cp, f, max_jobs, g, err)))
            return rc;
        if (count >= 0 && g->frames != count) {
            char ff[XS_ERROR_FIELD_MAX * 2];
            join(ff, sizeof ff, f, "frames");
            return xs_error_set(err, XS_EINVALID_FIELD, ff,
                                "is %d but %s has %d values; they must agree", g->frames,
                                count_from, count);
        }
    }
    if (!cp)
        g->frames = count;
    return 0;
}

/* Does the generator change anything inside the scene? */
static bool changes_scene(const gen_t *g)
{
    if (g->n_cam)
        return true;
    for (int j = 0; j < g->n_sweeps; j++)
        if (xs_jsonpath_covers("scene", g->sweeps[j].field))
            return true;
    return false;
}

/* The field of the batch document a frame's error belongs to (see batch.h). */
static void frame_field(const gen_t *g, const char *prefix, int k, const char *inner, char *out,
                        size_t n)
{
    char rest[XS_ERROR_FIELD_MAX * 2];
    for (int j = 0; inner[0] && j < g->n_sweeps; j++) {
        if (!xs_jsonpath_covers(g->sweeps[j].field, inner))
            continue;
        if (g->sweep_list)
            snprintf(rest, sizeof rest, "sweep[%d].values[%d]", j, k);
        else
            snprintf(rest, sizeof rest, "sweep.values[%d]", k);
        join(out, n, prefix, rest);
        return;
    }
    if (g->n_cam && inner[0] && xs_jsonpath_covers("scene.camera", inner)) {
        join(out, n, prefix, "camera_path");
        return;
    }
    snprintf(rest, sizeof rest, "base%s%s", inner[0] ? "." : "", inner);
    join(out, n, prefix, rest);
}

/* "prefix-0003", the prefix cut (at a character boundary) to keep the name in bounds. */
static int frame_name(cJSON *doc, const char *prefix, int k)
{
    char buf[XS_JOB_NAME_MAX + 1];
    size_t keep = strlen(prefix), room = XS_JOB_NAME_MAX - 8;
    if (keep > room) {
        keep = room;
        while (keep > 0 && ((unsigned char)prefix[keep] & 0xC0) == 0x80)
            keep--;
    }
    snprintf(buf, sizeof buf, "%.*s-%04d", (int)keep, prefix, k);
    cJSON *s = cJSON_CreateString(buf);
    if (!s)
        return XS_ENOMEM;
    if (get(doc, "name"))
        cJSON_ReplaceItemInObjectCaseSensitive(doc, "name", s);
    else
        cJSON_AddItemToObject(doc, "name", s);
    return 0;
}

/* ---- the batch ---- */

typedef struct builder {
    xs_batch_t *b;
    size_t cap, bytes;
    const xs_batch_limits_t *blim;
    const xs_job_limits_t *jlim;
    const char *root;
} builder_t;

static int add_job(builder_t *bd, xs_job_t *job, int element, int frame, const char *prefix,
                   xs_error_t *err)
{
    char *json = NULL;
    int rc = xs_job_to_json(job, &json, err);
    if (rc) {
        xs_job_free(job);
        return rc;
    }
    bd->bytes += strlen(json);
    if (bd->bytes > bd->blim->max_bytes) {
        xs_job_free(job);
        free(json);
        return xs_error_set(err, XS_ETOO_LARGE, prefix[0] ? prefix : NULL,
                            "the batch's jobs come to more than %zu bytes of JSON (a big inline "
                            "scene is repeated in each job: name it by scene_path instead)",
                            bd->blim->max_bytes);
    }
    xs_batch_t *b = bd->b;
    if (b->n == bd->cap) {
        size_t cap = bd->cap ? bd->cap * 2 : 8;
        xs_batch_job_t *v = realloc(b->jobs, cap * sizeof *v);
        if (!v) {
            xs_job_free(job);
            free(json);
            return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        }
        b->jobs = v;
        bd->cap = cap;
    }
    b->jobs[b->n++] = (xs_batch_job_t){job, json, element, frame};
    return 0;
}

static int expand_gen(builder_t *bd, const gen_t *g, int element, const char *prefix,
                      char **name_out, xs_error_t *err)
{
    xs_error_t inner = {0};
    xs_job_t *base_job = NULL;
    char f[XS_ERROR_FIELD_MAX];
    join(f, sizeof f, prefix, "base");
    int rc = parse_job(g->base, bd->jlim, bd->root, &base_job, &inner);
    if (rc)
        return rebase(&inner, f, err);

    cJSON *tmpl = cJSON_Duplicate(g->base, true);
    if (!tmpl) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto out;
    }
    /* A frame that changes the scene of a scene_path base carries the scene inline: the
     * file's scene as the job parser resolved it (assets absolute, so they resolve the same
     * from anywhere under the root). */
    if (get(tmpl, "scene_path") && changes_scene(g)) {
        cJSON *scene = cJSON_Parse(base_job->scene_text);
        if (!scene) {
            rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
            goto out;
        }
        cJSON_DeleteItemFromObjectCaseSensitive(tmpl, "scene_path");
        cJSON_AddItemToObject(tmpl, "scene", scene);
    }
    const char *prefix_name = g->name ? g->name->valuestring : base_job->name;
    if (!(*name_out = strdup(prefix_name))) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto out;
    }
    for (int k = 0; k < g->frames; k++) {
        cJSON *doc = cJSON_Duplicate(tmpl, true);
        if (!doc || frame_name(doc, prefix_name, k)) {
            cJSON_Delete(doc);
            rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
            goto out;
        }
        for (int c = 0; !rc && c < g->n_cam; c++) {
            char path[64];
            snprintf(path, sizeof path, "scene.camera.%s", g->cam[c].key);
            cJSON *v = lerp_json(g->cam[c].from, g->cam[c].to, g->cam[c].dim, k, g->frames, false);
            join(f, sizeof f, prefix, "camera_path");
            rc = v ? xs_jsonpath_set(doc, path, v, f, err)
                   : xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
            cJSON_Delete(v);
        }
        for (int j = 0; !rc && j < g->n_sweeps; j++) {
            const sweep_t *s = &g->sweeps[j];
            cJSON *v = s->values ? cJSON_Duplicate(cJSON_GetArrayItem(s->values, k), true)
                                 : lerp_json(s->from, s->to, s->dim, k, s->steps, s->log);
            char sf[XS_ERROR_FIELD_MAX];
            if (g->sweep_list)
                snprintf(sf, sizeof sf, "%s%ssweep[%d].field", prefix, prefix[0] ? "." : "", j);
            else
                snprintf(sf, sizeof sf, "%s%ssweep.field", prefix, prefix[0] ? "." : "");
            rc = v ? xs_jsonpath_set(doc, s->field, v, sf, err)
                   : xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
            cJSON_Delete(v);
        }
        if (rc) {
            cJSON_Delete(doc);
            goto out;
        }
        xs_job_t *job = NULL;
        xs_error_clear(&inner);
        rc = parse_job(doc, bd->jlim, bd->root, &job, &inner);
        cJSON_Delete(doc);
        if (rc) {
            char field[XS_ERROR_FIELD_MAX * 2];
            frame_field(g, prefix, k, inner.field, field, sizeof field);
            rc = xs_error_set(err, inner.code, field, "frame %d: %s", k, inner.message);
            goto out;
        }
        if ((rc = add_job(bd, job, element, k, prefix, err)))
            goto out;
    }
out:
    cJSON_Delete(tmpl);
    xs_job_free(base_job);
    return rc;
}

/* Checks an element's structure and returns how many jobs it makes. */
static int count_element(const cJSON *el, const char *prefix, int max_jobs, int *n, xs_error_t *err)
{
    char buf[48];
    if (!cJSON_IsObject(el))
        return xs_error_set(err, XS_EINVALID_FIELD, prefix[0] ? prefix : NULL,
                            "must be a job or a generator object, got %s",
                            xs_json_describe(buf, el));
    if (!get(el, "base")) {
        *n = 1;
        return 0;
    }
    gen_t *g = malloc(sizeof *g);
    if (!g)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    int rc = read_gen(el, prefix, max_jobs, g, err);
    *n = g->frames;
    free(g);
    return rc;
}

static int expand_element(builder_t *bd, const cJSON *el, int element, const char *prefix,
                          char **name_out, xs_error_t *err)
{
    xs_error_t inner = {0};
    if (!get(el, "base")) {
        xs_job_t *job = NULL;
        int rc = parse_job(el, bd->jlim, bd->root, &job, &inner);
        if (rc)
            return rebase(&inner, prefix, err);
        if (!(*name_out = strdup(job->name))) {
            xs_job_free(job);
            return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        }
        return add_job(bd, job, element, -1, prefix, err);
    }
    gen_t *g = malloc(sizeof *g);
    if (!g)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    int rc = read_gen(el, prefix, bd->blim->max_jobs, g, err);
    if (!rc)
        rc = expand_gen(bd, g, element, prefix, name_out, err);
    free(g);
    return rc;
}

int xs_batch_parse(const char *json, size_t len, const xs_batch_limits_t *blim,
                   const xs_job_limits_t *jlim, const char *scene_root, xs_batch_t **out,
                   xs_error_t *err)
{
    *out = NULL;
    xs_batch_limits_t bl = {XS_BATCH_DEFAULT_MAX_JOBS, XS_BATCH_DEFAULT_MAX_BYTES};
    if (blim && blim->max_jobs > 0)
        bl.max_jobs = blim->max_jobs;
    if (blim && blim->max_bytes > 0)
        bl.max_bytes = blim->max_bytes;
    xs_job_limits_t jl;
    xs_job_limits_default(&jl);
    if (jlim)
        jl = *jlim;
    if (!json)
        return xs_error_set(err, XS_EBAD_JSON, NULL, "no JSON text");
    if (jl.max_json_bytes > 0 && len > jl.max_json_bytes)
        return xs_error_set(err, XS_ETOO_LARGE, NULL, "the batch is %zu bytes; the limit is %zu",
                            len, jl.max_json_bytes);
    void *parsed = NULL;
    int rc = xs_json_parse_untrusted(json, len, XS_JOB_MAX_JSON_DEPTH + 4, &parsed, err);
    if (rc)
        return rc;
    cJSON *doc = parsed;
    xs_batch_t *b = calloc(1, sizeof *b);
    char *el_name = NULL;
    builder_t bd = {.b = b, .blim = &bl, .jlim = &jl, .root = scene_root};
    char buf[48];
    if (!b) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto fail;
    }
    if (!cJSON_IsObject(doc)) {
        rc = xs_error_set(err, XS_EINVALID_FIELD, NULL,
                          "a batch must be a JSON object (a job, a generator or "
                          "{\"jobs\": [...]}), got %s",
                          xs_json_describe(buf, doc));
        goto fail;
    }
    const cJSON *jobs = get(doc, "jobs");
    bool list = jobs != NULL;
    if (list) {
        if ((rc = check_keys(doc, "", &list_table, err)))
            goto fail;
        int n = cJSON_IsArray(jobs) ? cJSON_GetArraySize(jobs) : -1;
        if (n < 1) {
            rc = xs_error_set(err, XS_EINVALID_FIELD, "jobs",
                              "must be a non-empty array of jobs and generators, got %s",
                              n == 0 ? "[]" : xs_json_describe(buf, jobs));
            goto fail;
        }
        const cJSON *name = get(doc, "name");
        if (name && (rc = check_name(name, "name", err)))
            goto fail;
        if (name && !(b->name = strdup(name->valuestring))) {
            rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
            goto fail;
        }
    }
    /* Pass 1: structure and the job count, before any job is expanded. */
    int n_el = list ? cJSON_GetArraySize(jobs) : 1;
    long total = 0;
    for (int i = 0; i < n_el; i++) {
        char prefix[32] = "";
        if (list)
            snprintf(prefix, sizeof prefix, "jobs[%d]", i);
        int n = 0;
        if ((rc = count_element(list ? cJSON_GetArrayItem(jobs, i) : doc, prefix, bl.max_jobs, &n,
                                err)))
            goto fail;
        total += n;
        if (total > bl.max_jobs) {
            rc = xs_error_set(err, XS_ETOO_LARGE, list ? "jobs" : NULL,
                              "the batch expands to more than %d jobs (the daemon's "
                              "max-batch-jobs)",
                              bl.max_jobs);
            goto fail;
        }
    }
    /* Pass 2: every job expanded and validated. */
    for (int i = 0; i < n_el; i++) {
        char prefix[32] = "";
        if (list)
            snprintf(prefix, sizeof prefix, "jobs[%d]", i);
        free(el_name);
        el_name = NULL;
        if ((rc = expand_element(&bd, list ? cJSON_GetArrayItem(jobs, i) : doc, i, prefix, &el_name,
                                 err)))
            goto fail;
    }
    if (!b->name && !(b->name = strdup(!list && el_name ? el_name : "batch"))) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto fail;
    }
    free(el_name);
    cJSON_Delete(doc);
    *out = b;
    return 0;
fail:
    free(el_name);
    xs_batch_free(b);
    cJSON_Delete(doc);
    return rc;
}
