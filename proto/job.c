/*
 * The job parser of job.h: the body of POST /v1/jobs in, a job that can run (or an error
 * naming the exact field) out. Called by the daemon for every submission.
 *
 * The text is checked before cJSON sees it (nesting depth, NUL bytes, "\u0000" escapes that
 * would silently cut a string short), then the job's own fields are read with the same
 * message style as the scene parser ("render.max_spp: must be an integer in 1..65535, got
 * 0"). The scene, inline or read from scene_path, is validated by xs_scene_from_json only
 * after the job's film overrides have been written into it, so the scene that passes is the
 * very scene that renders; its errors come back with their field placed inside the job
 * document ("scene.film.height").
 *
 * Canonical JSON here means: object keys sorted bytewise at every level, duplicates kept in
 * their original order, no whitespace, numbers as cJSON prints them (the shortest of %.15g
 * and %.17g that reads back exactly). Two submissions that differ only in formatting or key
 * order therefore store identical text.
 */
#include "proto/job.h"

#include "proto/fields.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* 2^53 - 1, the largest seed a JSON number holds exactly (the scene parser's bound). */
#define JOB_MAX_SEED 9007199254740991.0
/* What the spp channel of the output (16-bit counts) can hold. */
#define JOB_SPP_CAP 65535

void xs_job_limits_default(xs_job_limits_t *l)
{
    l->max_spp = XS_JOB_DEFAULT_MAX_SPP;
    l->max_dim = XS_SCENE_MAX_DIM;
    l->max_json_bytes = XS_JOB_DEFAULT_MAX_JSON_BYTES;
}

void xs_job_free(xs_job_t *job)
{
    if (!job)
        return;
    free(job->name);
    free(job->scene_json);
    free(job->scene_path);
    free(job->scene_file);
    free(job->scene_text);
    xs_scene_free(job->scene);
    free(job);
}

/* ------------------------------------------------------------------------------------------
 * Text checks and JSON helpers.
 */

/* Checks and parses untrusted text; errors carry no field (callers place them). */
static int parse_text(const char *text, size_t len, cJSON **out, xs_error_t *err)
{
    void *doc = NULL;
    int rc = xs_json_parse_untrusted(text, len, XS_JOB_MAX_JSON_DEPTH, &doc, err);
    *out = doc;
    return rc;
}

static const cJSON *get(const cJSON *obj, const char *key)
{
    return cJSON_GetObjectItemCaseSensitive(obj, key);
}

/* True when s is valid UTF-8 without control characters. */
static bool printable_utf8(const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    while (*p) {
        unsigned c = *p;
        if (c < 0x20 || c == 0x7f)
            return false;
        if (c < 0x80) {
            p++;
            continue;
        }
        size_t n = 0;
        if (c >= 0xC2 && c <= 0xDF)
            n = 2;
        else if (c >= 0xE0 && c <= 0xEF)
            n = 3;
        else if (c >= 0xF0 && c <= 0xF4)
            n = 4;
        else
            return false;
        unsigned lo = 0x80, hi = 0xBF;
        if (c == 0xE0)
            lo = 0xA0;
        else if (c == 0xED)
            hi = 0x9F;
        else if (c == 0xF0)
            lo = 0x90;
        else if (c == 0xF4)
            hi = 0x8F;
        if (p[1] < lo || p[1] > hi)
            return false;
        for (size_t i = 2; i < n; i++) {
            if (p[i] < 0x80 || p[i] > 0xBF)
                return false;
        }
        p += n;
    }
    return true;
}

/* Sorts the keys of every object below item (see the top of the file). */
static int sort_keys(cJSON *item)
{
    if (!cJSON_IsObject(item) && !cJSON_IsArray(item))
        return 0;
    size_t n = 0;
    cJSON *child;
    for (child = item->child; child; child = child->next) {
        int rc = sort_keys(child);
        if (rc)
            return rc;
        n++;
    }
    if (!cJSON_IsObject(item) || n < 2)
        return 0;

    cJSON **v = malloc(n * sizeof *v);
    if (!v)
        return XS_ENOMEM;
    size_t i = 0;
    for (child = item->child; child; child = child->next)
        v[i++] = child;
    /* Insertion sort: stable, so duplicate keys keep their order, and objects are small. */
    for (i = 1; i < n; i++) {
        cJSON *x = v[i];
        size_t j = i;
        while (j > 0 && strcmp(v[j - 1]->string, x->string) > 0) {
            v[j] = v[j - 1];
            j--;
        }
        v[j] = x;
    }
    /* cJSON's list: next runs forward to NULL, the first child's prev is the last child. */
    for (i = 0; i < n; i++) {
        v[i]->next = i + 1 < n ? v[i + 1] : NULL;
        v[i]->prev = i > 0 ? v[i - 1] : v[n - 1];
    }
    item->child = v[0];
    free(v);
    return 0;
}

/* The canonical text of item (sorted in place). */
static int canonical(cJSON *item, char **out, xs_error_t *err)
{
    *out = NULL;
    if (sort_keys(item) || !(*out = cJSON_PrintUnformatted(item)))
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * The job's own fields, read through proto/fields tables; what the rows' callbacks share.
 */

typedef struct job_ctx {
    const xs_job_limits_t *lim;
    xs_job_t *job;
} job_ctx_t;

_Static_assert(sizeof(xs_mode_t) == sizeof(int) && sizeof(xs_op_t) == sizeof(int),
               "enum members are read as int");

/* min_spp: at most the max_spp read before it, which its message names. */
static int read_min_spp(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_job_render_t *r = out;
    long long v;
    int rc = xs_fields_int(f, item, 0, r->max_spp, false, " (at most max_spp)", &v);
    if (rc == 0)
        r->min_spp = (int)v;
    return rc;
}

/* weights: [wx, ws], each finite and >= 0. */
static int read_weights(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    static const xs_field_t weight = {.num = XS_NUM_NONNEG};
    xs_job_render_t *r = out;
    const cJSON *w = item;
    char buf[48];
    int n = cJSON_IsArray(w) ? cJSON_GetArraySize(w) : -1;
    if (n < 0)
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be an array of 2 numbers, got %s",
                              xs_json_describe(buf, w));
    if (n != 2)
        return xs_fields_fail(f, XS_EINVALID_FIELD,
                              "must be an array of 2 numbers, got %d elements", n);
    for (int i = 0; i < 2; i++) {
        size_t mark = xs_fields_index(f, (size_t)i);
        int rc = xs_fields_number(f, cJSON_GetArrayItem(w, i), &weight, &r->weights[i]);
        if (rc)
            return rc;
        xs_fields_pop(f, mark);
    }
    return 0;
}

/* render (xs_job_render_t of the job); absent: every default. */
static int read_render(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    const job_ctx_t *jc = f->ctx;
    xs_job_render_t *r = &((xs_job_t *)out)->render;
    /* The rows in the order of the key list; weights is read last, after op. */
    const xs_field_t rows[] = {
        XS_F_ENUM("mode", xs_job_render_t, mode, 0, XS_MODE_XS, xs_mode_names, "mode"),
        XS_F_INT("max_spp", xs_job_render_t, max_spp, XS_FIELD_SIZE, 16, 1, jc->lim->max_spp),
        XS_F_CUSTOM("min_spp", 0, read_min_spp),
        XS_F_CUSTOM("weights", 0, read_weights),
        XS_F_ENUM("op", xs_job_render_t, op, 0, XS_OP_ADD, xs_op_names, "op"),
    };
    const xs_field_table_t t = XS_FIELD_TABLE(rows, NULL);
    *r = (xs_job_render_t){
        .mode = XS_MODE_XS, .max_spp = 16, .min_spp = 1, .weights = {0.5, 0.5}, .op = XS_OP_ADD};
    if (!item)
        return 0;
    int rc = xs_fields_object(f, item);
    if (rc || (rc = xs_fields_check_keys(f, item, &t)) ||
        (rc = xs_fields_read_rows(f, item, rows, 3, r)) ||
        (rc = xs_fields_read_rows(f, item, &rows[4], 1, r)))
        return rc;
    return xs_fields_read_rows(f, item, &rows[3], 1, r);
}

/* The film overrides; they go into the scene before it is validated. */
static int read_film(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    const job_ctx_t *jc = f->ctx;
    xs_job_t *job = out;
    const xs_field_t rows[] = {
        XS_F_INT("width", xs_film_t, width, XS_FIELD_SIZE, 0, 1, jc->lim->max_dim),
        XS_F_INT("height", xs_film_t, height, XS_FIELD_SIZE, 0, 1, jc->lim->max_dim),
        XS_F_U64("seed", xs_film_t, seed, 0, 0, 0, (long long)JOB_MAX_SEED),
    };
    const xs_field_table_t t = XS_FIELD_TABLE(rows, NULL);
    int rc = xs_fields_read(f, item, &t, &job->film);
    if (rc)
        return rc;
    job->film_width_set = get(item, "width") != NULL;
    job->film_height_set = get(item, "height") != NULL;
    job->film_seed_set = get(item, "seed") != NULL;
    return 0;
}

/* The scene file's name without folders and without ".json", if that is a usable name. */
static char *default_name(const char *scene_path)
{
    if (scene_path) {
        const char *base = strrchr(scene_path, '/');
        base = base ? base + 1 : scene_path;
        size_t n = strlen(base);
        if (n > 5 && strcmp(base + n - 5, ".json") == 0)
            n -= 5;
        if (n > 0 && n <= XS_JOB_NAME_MAX) {
            char *name = strndup(base, n);
            if (!name || printable_utf8(name))
                return name;
            free(name);
        }
    }
    return strdup("job");
}

/* name (absent: from the scene file's name, else "job"). */
static int read_name(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_job_t *job = out;
    if (!item) {
        job->name = default_name(job->scene_path);
        return job->name ? 0 : xs_error_set(f->err, XS_ENOMEM, NULL, "out of memory");
    }
    const char *name = NULL;
    int rc = xs_fields_string(f, item, &name);
    if (rc)
        return rc;
    size_t n = strlen(name);
    if (n == 0 || n > XS_JOB_NAME_MAX)
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be 1..%d bytes long, got %zu",
                              XS_JOB_NAME_MAX, n);
    if (!printable_utf8(name))
        return xs_fields_fail(f, XS_EINVALID_FIELD,
                              "must be valid UTF-8 without control characters");
    job->name = strdup(name);
    return job->name ? 0 : xs_error_set(f->err, XS_ENOMEM, NULL, "out of memory");
}

/* The job document's keys in the order they are read; scene and scene_path are read by
 * xs_job_parse and load_scene (exactly one of them, before the rest). */
static const xs_field_t job_rows[] = {
    XS_F_CUSTOM("name", XS_FIELD_ABSENT, read_name),
    XS_F_CUSTOM("scene", 0, NULL),
    XS_F_CUSTOM("scene_path", 0, NULL),
    XS_F_CUSTOM("render", XS_FIELD_ABSENT, read_render),
    XS_F_CUSTOM("film", 0, read_film),
    XS_F_INT("priority", xs_job_t, priority, 0, 0, XS_JOB_PRIORITY_MIN, XS_JOB_PRIORITY_MAX),
};

/* ------------------------------------------------------------------------------------------
 * The scene.
 */

/* Reads a whole regular file of at most `limit` bytes. */
static int read_file(const char *path, const char *field, size_t limit, char **out, size_t *out_len,
                     xs_error_t *err)
{
    *out = NULL;
    /* path is a real path, so no component is a symlink; O_NOFOLLOW keeps the last one from
     * being swapped for one between the check and the open. */
    int fd = open(path, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    if (fd < 0)
        return xs_error_set(err, XS_EBAD_FILE, field, "%s: %s", path, xs_strerror(-errno));
    int rc = 0;
    char *buf = NULL;
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        rc = xs_error_set(err, XS_EBAD_FILE, field, "%s: not a readable regular file", path);
        goto out;
    }
    /* The size is a hint (the file may change while it is read); the loop enforces the
     * limit on what it actually reads. */
    size_t cap = (size_t)st.st_size < limit ? (size_t)st.st_size + 1 : limit + 1, len = 0;
    if (!(buf = malloc(cap))) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto out;
    }
    for (;;) {
        if (len == cap) {
            if (cap > limit) {
                rc = xs_error_set(err, XS_ETOO_LARGE, field,
                                  "%s: scene files are limited to %zu bytes", path, limit);
                goto out;
            }
            size_t ncap = cap * 2 > limit + 1 ? limit + 1 : cap * 2;
            char *bigger = realloc(buf, ncap);
            if (!bigger) {
                rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
                goto out;
            }
            buf = bigger;
            cap = ncap;
        }
        ssize_t n = read(fd, buf + len, cap - len);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            rc = xs_error_set(err, XS_EBAD_FILE, field, "%s: %s", path, xs_strerror(-errno));
            goto out;
        }
        if (n == 0)
            break;
        len += (size_t)n;
    }
    if (len > limit) {
        rc = xs_error_set(err, XS_ETOO_LARGE, field, "%s: scene files are limited to %zu bytes",
                          path, limit);
        goto out;
    }
    *out = buf;
    *out_len = len;
    buf = NULL;
out:
    free(buf);
    close(fd);
    return rc;
}

/* Checks the form of scene_path before touching the file system. */
static int check_scene_path(const cJSON *item, const char *scene_root, xs_error_t *err)
{
    char buf[48];
    if (!cJSON_IsString(item) || !item->valuestring)
        return xs_error_set(err, XS_EINVALID_FIELD, "scene_path", "must be a string, got %s",
                            xs_json_describe(buf, item));
    const char *p = item->valuestring;
    if (!p[0])
        return xs_error_set(err, XS_EINVALID_FIELD, "scene_path", "must be a non-empty path");
    if (p[0] == '/')
        return xs_error_set(err, XS_EBAD_PATH, "scene_path",
                            "must be relative to the scene root, got an absolute path");
    for (const char *s = p; *s;) {
        size_t n = strcspn(s, "/");
        if (n == 2 && s[0] == '.' && s[1] == '.')
            return xs_error_set(err, XS_EBAD_PATH, "scene_path",
                                "must not have a \"..\" component, got \"%.200s\"", p);
        s += n;
        if (*s == '/')
            s++;
    }
    if (!scene_root)
        return xs_error_set(err, XS_EBAD_PATH, "scene_path",
                            "this server has no scene root; send the scene inline");
    return 0;
}

/* Re-records a scene error with its field placed inside the job document. */
static int scene_error(const xs_error_t *inner, bool from_file, const char *rel, xs_error_t *err)
{
    const char *text = inner->message;
    size_t flen = strlen(inner->field);
    if (flen && strncmp(text, inner->field, flen) == 0 && strncmp(text + flen, ": ", 2) == 0)
        text += flen + 2;
    if (from_file) {
        if (flen)
            return xs_error_set(err, inner->code, "scene_path", "%s: %s: %s", rel, inner->field,
                                text);
        return xs_error_set(err, inner->code, "scene_path", "%s: %s", rel, text);
    }
    char field[XS_ERROR_FIELD_MAX + 8]; /* xs_error_set cuts it to the field size */
    snprintf(field, sizeof field, "scene%s%s", flen ? "." : "", inner->field);
    return xs_error_set(err, inner->code, field, "%s", text);
}

/* Writes the job's film overrides into the scene document. A "film" that is not an object
 * is left alone for the scene parser to reject. */
static int apply_overrides(cJSON *scene, const xs_job_t *job)
{
    cJSON *film = cJSON_GetObjectItemCaseSensitive(scene, "film");
    if (!film) {
        if (!job->film_width_set && !job->film_height_set && !job->film_seed_set)
            return 0;
        if (!(film = cJSON_AddObjectToObject(scene, "film")))
            return XS_ENOMEM;
    }
    if (!cJSON_IsObject(film))
        return 0;
    struct {
        bool set;
        const char *key;
        double value;
    } fields[] = {
        {job->film_width_set, "width", job->film.width},
        {job->film_height_set, "height", job->film.height},
        {job->film_seed_set, "seed", (double)job->film.seed},
    };
    for (size_t i = 0; i < sizeof fields / sizeof fields[0]; i++) {
        if (!fields[i].set)
            continue;
        cJSON *num = cJSON_CreateNumber(fields[i].value);
        if (!num)
            return XS_ENOMEM;
        /* Replace every copy of the key, so a duplicate cannot hide behind the override. */
        while (cJSON_GetObjectItemCaseSensitive(film, fields[i].key))
            cJSON_DeleteItemFromObjectCaseSensitive(film, fields[i].key);
        if (!cJSON_AddItemToObject(film, fields[i].key, num)) {
            cJSON_Delete(num);
            return XS_ENOMEM;
        }
    }
    return 0;
}

/* Replaces obj's "file" by abs (when both exist). */
static int replace_file(cJSON *obj, const char *abs)
{
    if (!abs || !cJSON_IsObject(obj) || !cJSON_GetObjectItemCaseSensitive(obj, "file"))
        return 0;
    cJSON *s = cJSON_CreateString(abs);
    if (!s)
        return XS_ENOMEM;
    if (!cJSON_ReplaceItemInObjectCaseSensitive(obj, "file", s)) {
        cJSON_Delete(s);
        return XS_ENOMEM;
    }
    return 0;
}

/* Writes the resolved absolute path of every asset into the scene document. The validated
 * scene's arrays are in document order, so index i of each array is element i. */
static int absolute_assets(cJSON *doc, const xs_scene_t *scene)
{
    const cJSON *shapes = cJSON_GetObjectItemCaseSensitive(doc, "shapes");
    for (size_t i = 0; i < scene->n_shapes && cJSON_IsArray(shapes); i++) {
        int rc = replace_file(cJSON_GetArrayItem(shapes, (int)i), scene->shapes[i].file);
        if (rc)
            return rc;
    }
    const cJSON *media = cJSON_GetObjectItemCaseSensitive(doc, "media");
    for (size_t i = 0; i < scene->n_media && cJSON_IsArray(media); i++) {
        cJSON *medium = cJSON_GetArrayItem(media, (int)i);
        int rc = replace_file(cJSON_GetObjectItemCaseSensitive(medium, "density"),
                              scene->media[i].density.file);
        if (rc)
            return rc;
    }
    return 0;
}

/* The real path of the folder holding the file at abs (itself a real path). */
static char *folder_of(const char *abs)
{
    const char *slash = strrchr(abs, '/');
    if (!slash || slash == abs)
        return strdup("/");
    return strndup(abs, (size_t)(slash - abs));
}

/*
 * Builds the scene document (inline copy or the file's contents), applies the overrides,
 * validates it and fills job->scene, job->film, job->scene_text (and scene_json or
 * scene_file).
 */
static int load_scene(const cJSON *doc, const char *scene_root, const xs_job_limits_t *lim,
                      xs_job_t *job, xs_error_t *err)
{
    const cJSON *inline_scene = get(doc, "scene");
    cJSON *work = NULL;
    char *text = NULL, *folder = NULL;
    size_t len = 0;
    int rc = 0;
    xs_error_t inner = {0};
    bool from_file = inline_scene == NULL;

    if (!from_file) {
        char buf[48];
        if (!cJSON_IsObject(inline_scene))
            return xs_error_set(err, XS_EINVALID_FIELD, "scene", "must be an object, got %s",
                                xs_json_describe(buf, inline_scene));
        if (!(work = cJSON_Duplicate(inline_scene, true)))
            return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        /* The copy is sorted for scene_json; sorting never changes what a scene means. */
        if ((rc = canonical(work, &job->scene_json, err)))
            goto out;
    } else {
        if ((rc = xs_path_confine(scene_root, scene_root, job->scene_path, "scene_path",
                                  &job->scene_file, err)) ||
            (rc = read_file(job->scene_file, "scene_path", lim->max_json_bytes, &text, &len, err)))
            goto out;
        if ((rc = parse_text(text, len, &work, &inner))) {
            rc = scene_error(&inner, true, job->scene_path, err);
            goto out;
        }
        if (!(folder = folder_of(job->scene_file))) {
            rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
            goto out;
        }
    }

    if ((rc = apply_overrides(work, job))) {
        rc = xs_error_set(err, rc, NULL, "out of memory");
        goto out;
    }
    if ((rc = xs_scene_from_json(work, from_file ? folder : scene_root, scene_root, &job->scene,
                                 &inner))) {
        rc = scene_error(&inner, from_file, job->scene_path, err);
        goto out;
    }
    job->film = job->scene->film;
    if ((rc = absolute_assets(work, job->scene))) {
        rc = xs_error_set(err, rc, NULL, "out of memory");
        goto out;
    }
    rc = canonical(work, &job->scene_text, err);

out:
    cJSON_Delete(work);
    free(folder);
    free(text);
    return rc;
}

/* ------------------------------------------------------------------------------------------
 * Entry points.
 */

int xs_job_parse(const char *json, size_t len, const xs_job_limits_t *lim, const char *scene_root,
                 xs_job_t **out, xs_error_t *err)
{
    static const xs_field_table_t table = XS_FIELD_TABLE(job_rows, NULL);
    xs_job_limits_t l;
    xs_job_limits_default(&l);
    if (lim) {
        if (lim->max_spp > 0)
            l.max_spp = lim->max_spp < JOB_SPP_CAP ? lim->max_spp : JOB_SPP_CAP;
        if (lim->max_dim > 0)
            l.max_dim = lim->max_dim < XS_SCENE_MAX_DIM ? lim->max_dim : XS_SCENE_MAX_DIM;
        if (lim->max_json_bytes > 0)
            l.max_json_bytes = lim->max_json_bytes;
    }

    *out = NULL;
    if (!json)
        return xs_error_set(err, XS_EBAD_JSON, NULL, "no JSON text");
    if (len > l.max_json_bytes)
        return xs_error_set(err, XS_ETOO_LARGE, NULL, "the job is %zu bytes; the limit is %zu", len,
                            l.max_json_bytes);

    cJSON *doc = NULL;
    int rc = parse_text(json, len, &doc, err);
    if (rc)
        return rc;
    xs_job_t *job = NULL;
    char buf[48];
    if (!cJSON_IsObject(doc)) {
        rc = xs_error_set(err, XS_EINVALID_FIELD, NULL, "the job must be a JSON object, got %s",
                          xs_json_describe(buf, doc));
        goto fail;
    }
    xs_fields_t f;
    job_ctx_t jc = {&l, NULL};
    xs_fields_init(&f, err, NULL, &jc);
    if ((rc = xs_fields_check_keys(&f, doc, &table)))
        goto fail;
    if (!(job = calloc(1, sizeof *job))) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto fail;
    }

    const cJSON *scene = get(doc, "scene"), *scene_path = get(doc, "scene_path");
    if (!scene == !scene_path) {
        rc = xs_error_set(err, scene ? XS_EINVALID_FIELD : XS_EMISSING_FIELD, "scene",
                          "exactly one of scene and scene_path must be given");
        goto fail;
    }
    if (scene_path) {
        if ((rc = check_scene_path(scene_path, scene_root, err)))
            goto fail;
        if (!(job->scene_path = strdup(scene_path->valuestring))) {
            rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
            goto fail;
        }
    }

    jc.job = job;
    if ((rc = xs_fields_read_rows(&f, doc, table.rows, table.n, job)))
        goto fail;

    if ((rc = load_scene(doc, scene_root, &l, job, err)))
        goto fail;

    cJSON_Delete(doc);
    *out = job;
    return 0;

fail:
    xs_job_free(job);
    cJSON_Delete(doc);
    return rc;
}

char *xs_job_scene_text(const xs_job_t *job)
{
    return job && job->scene_text ? strdup(job->scene_text) : NULL;
}

int xs_job_to_json(const xs_job_t *job, char **out, xs_error_t *err)
{
    *out = NULL;
    cJSON *doc = cJSON_CreateObject(), *scene = NULL;
    if (!doc)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    int rc = 0;

    cJSON *film = cJSON_AddObjectToObject(doc, "film");
    cJSON *render = cJSON_AddObjectToObject(doc, "render");
    cJSON *weights = render ? cJSON_AddArrayToObject(render, "weights") : NULL;
    bool ok = film && render && weights && cJSON_AddStringToObject(doc, "name", job->name) &&
              cJSON_AddNumberToObject(doc, "priority", job->priority) &&
              cJSON_AddNumberToObject(film, "width", job->film.width) &&
              cJSON_AddNumberToObject(film, "height", job->film.height) &&
              cJSON_AddNumberToObject(film, "seed", (double)job->film.seed) &&
              cJSON_AddStringToObject(render, "mode", xs_mode_name(job->render.mode)) &&
              cJSON_AddNumberToObject(render, "max_spp", job->render.max_spp) &&
              cJSON_AddNumberToObject(render, "min_spp", job->render.min_spp) &&
              cJSON_AddStringToObject(render, "op", xs_op_name(job->render.op));
    for (int i = 0; ok && i < 2; i++) {
        cJSON *w = cJSON_CreateNumber(job->render.weights[i]);
        ok = w && cJSON_AddItemToArray(weights, w);
        if (w && !ok)
            cJSON_Delete(w);
    }
    if (ok && job->scene_json) {
        /* scene_json came from cJSON, so it parses; only memory can fail here. */
        scene = cJSON_Parse(job->scene_json);
        ok = scene && cJSON_AddItemToObject(doc, "scene", scene);
        if (scene && !ok)
            cJSON_Delete(scene);
    } else if (ok) {
        ok = cJSON_AddStringToObject(doc, "scene_path", job->scene_path) != NULL;
    }
    if (!ok)
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    else
        rc = canonical(doc, out, err);
    cJSON_Delete(doc);
    return rc;
}
