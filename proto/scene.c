/*
 * The scene parser and validator: SCENE.md's "Scene" JSON in, an xs_scene_t or an error that
 * names the exact field out. The worker calls it before rendering and the daemon calls it to
 * validate and hash submitted jobs.
 *
 * The invariant it keeps: every xs_scene_t it returns satisfies every rule written in
 * scene.h (finite numbers, ranges, known names, unit directions, files confined to the root),
 * so no later stage has to re-check user input. Parsing is a single pass over the cJSON tree
 * that keeps the JSON path of the value being read ("media[0].density.octaves") in a small
 * buffer, so every error can name its field without each function building strings.
 *
 * Untrusted text is pre-scanned for nesting depth before cJSON sees it, because cJSON parses
 * recursively; after that, the walk below only descends as deep as the schema does.
 * The hashes at the end of the file serialise parsed values (never the JSON text) into
 * FNV-1a, so formatting, key order and default-vs-explicit values do not change them.
 */
#include "scene.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define SCENE_MAX_JSON_DEPTH 64
#define SCENE_MAX_TEXT_BYTES ((size_t)64 << 20)
#define SCENE_MAX_PIXELS ((long long)1 << 28)
/* 2^53 - 1: every integer up to it is exact in a double, which is how cJSON stores numbers. */
#define SCENE_MAX_SEED 9007199254740991.0
/* Vectors whose directions differ by less than this (sine of the angle) count as parallel. */
#define SCENE_PARALLEL_EPS 1e-6

/* ------------------------------------------------------------------------------------------
 * Parse context: where we are in the document and where errors go.
 */

/* A material name and its index, sorted by name for lookups while parsing shapes. */
typedef struct mat_key {
    const char *name;
    int index;
} mat_key_t;

typedef struct parse_ctx {
    xs_error_t *err;
    const char *base_dir; /* real path, or NULL when the scene may name no relative file */
    const char *root;     /* real path, or NULL when the scene may name no file at all */
    mat_key_t *mat_keys;  /* sorted; n_mat_keys entries */
    size_t n_mat_keys;
    char path[512]; /* JSON path of the value being read, e.g. "shapes[2].transform" */
    size_t len;
} parse_ctx_t;

/* Appends to the JSON path; returns the previous length for ctx_pop. A path too long for the
 * buffer is cut short, which only affects how much of it an error message shows. */
__attribute__((format(printf, 2, 3))) static size_t ctx_push(parse_ctx_t *c, const char *fmt, ...)
{
    size_t mark = c->len;
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(c->path + c->len, sizeof c->path - c->len, fmt, ap);
    va_end(ap);
    if (n > 0)
        c->len += (size_t)n;
    if (c->len >= sizeof c->path)
        c->len = sizeof c->path - 1;
    return mark;
}

static size_t ctx_key(parse_ctx_t *c, const char *key)
{
    return c->len == 0 ? ctx_push(c, "%s", key) : ctx_push(c, ".%s", key);
}

static size_t ctx_index(parse_ctx_t *c, size_t i)
{
    return ctx_push(c, "[%zu]", i);
}

static void ctx_pop(parse_ctx_t *c, size_t mark)
{
    c->len = mark;
    c->path[mark] = '\0';
}

/* Records an error at the current path (or with no field at the top level). */
__attribute__((format(printf, 3, 4))) static int ctx_fail(parse_ctx_t *c, int code, const char *fmt,
                                                          ...)
{
    char msg[XS_ERROR_MESSAGE_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return xs_error_set(c->err, code, c->len ? c->path : NULL, "%s", msg);
}

/* Describes a number for a message: integers without exponent, others with 6 digits. */
static const char *fmt_num(char buf[48], double v)
{
    if (isfinite(v) && v == floor(v) && fabs(v) < 1e15)
        snprintf(buf, 48, "%.0f", v);
    else
        snprintf(buf, 48, "%.6g", v);
    return buf;
}

const char *xs_json_describe(char buf[48], const void *json_item)
{
    const cJSON *item = json_item;
    if (cJSON_IsNumber(item))
        return fmt_num(buf, item->valuedouble);
    if (cJSON_IsString(item))
        return "a string";
    if (cJSON_IsBool(item))
        return "a boolean";
    if (cJSON_IsNull(item))
        return "null";
    if (cJSON_IsArray(item))
        return "an array";
    if (cJSON_IsObject(item))
        return "an object";
    return "an invalid value";
}

/* Keys that start with "_" or "comment" hold notes for people and are skipped everywhere. */
static bool is_note(const char *key)
{
    return key && (key[0] == '_' || strncmp(key, "comment", 7) == 0);
}

const char *xs_join_names(char *buf, size_t size, const char *const names[])
{
    size_t used = 0;
    buf[0] = '\0';
    for (size_t i = 0; names[i] && used < size; i++) {
        int n = snprintf(buf + used, size - used, "%s%s", i ? ", " : "", names[i]);
        if (n < 0)
            break;
        used += (size_t)n;
    }
    return buf;
}

/*
 * Rejects keys of obj that are not in `allowed` (a NULL-terminated list of at most 32 names)
 * and keys given twice. `what` completes "unknown field" ("for a sphere") and may be "".
 */
static int check_keys(parse_ctx_t *c, const cJSON *obj, const char *what,
                      const char *const allowed[])
{
    uint32_t seen = 0;
    const cJSON *child;
    cJSON_ArrayForEach(child, obj)
    {
        const char *key = child->string ? child->string : "";
        if (is_note(key))
            continue;
        int found = -1;
        for (int i = 0; allowed[i]; i++) {
            if (strcmp(key, allowed[i]) == 0) {
                found = i;
                break;
            }
        }
        if (found < 0) {
            char list[256];
            ctx_key(c, key);
            return ctx_fail(c, XS_EUNKNOWN_FIELD, "unknown field%s%s (expected one of: %s)",
                            what[0] ? " " : "", what, xs_join_names(list, sizeof list, allowed));
        }
        if (seen & (UINT32_C(1) << found)) {
            ctx_key(c, key);
            return ctx_fail(c, XS_EINVALID_FIELD, "is given more than once");
        }
        seen |= UINT32_C(1) << found;
    }
    return 0;
}

/* cJSON's plain lookup ignores case; the scene format does not. */
static const cJSON *obj_get(const cJSON *obj, const char *key)
{
    return cJSON_GetObjectItemCaseSensitive(obj, key);
}

/* Looks up a key that must be present. */
static int need(parse_ctx_t *c, const cJSON *obj, const char *key, const cJSON **out)
{
    *out = obj_get(obj, key);
    if (*out)
        return 0;
    ctx_key(c, key);
    return ctx_fail(c, XS_EMISSING_FIELD, "is required");
}

/* ------------------------------------------------------------------------------------------
 * Typed field readers. Each pushes the key on the path, checks, and pops on success; on
 * failure the path is left pointing at the bad value, which is what the error recorded.
 */

typedef enum num_rule {
    NUM_ANY,    /* any finite number */
    NUM_NONNEG, /* finite, >= 0 */
    NUM_POS,    /* finite, > 0 */
    NUM_UNIT,   /* finite, in [0, 1] */
} num_rule_t;

static const char *const num_rule_text[] = {
    [NUM_ANY] = "must be a finite number",
    [NUM_NONNEG] = "must be finite and >= 0",
    [NUM_POS] = "must be finite and > 0",
    [NUM_UNIT] = "must be finite and in [0, 1]",
};

static bool num_rule_ok(double v, num_rule_t rule)
{
    if (!isfinite(v))
        return false;
    switch (rule) {
    case NUM_ANY:
        return true;
    case NUM_NONNEG:
        return v >= 0;
    case NUM_POS:
        return v > 0;
    case NUM_UNIT:
        return v >= 0 && v <= 1;
    }
    return false;
}

/* Checks the value at the current path. */
static int item_number(parse_ctx_t *c, const cJSON *item, num_rule_t rule, double *out)
{
    char buf[48];
    if (!cJSON_IsNumber(item) || !num_rule_ok(item->valuedouble, rule))
        return ctx_fail(c, XS_EINVALID_FIELD, "%s, got %s", num_rule_text[rule],
                        xs_json_describe(buf, item));
    *out = item->valuedouble;
    return 0;
}

static int get_number(parse_ctx_t *c, const cJSON *obj, const char *key, bool required, double def,
                      num_rule_t rule, double *out)
{
    const cJSON *item = obj_get(obj, key);
    if (!item) {
        if (required)
            return need(c, obj, key, &item);
        *out = def;
        return 0;
    }
    size_t mark = ctx_key(c, key);
    int rc = item_number(c, item, rule, out);
    if (rc == 0)
        ctx_pop(c, mark);
    return rc;
}

/* A number in the interval lo..hi, each end open or closed. */
static int get_range(parse_ctx_t *c, const cJSON *obj, const char *key, bool required, double def,
                     double lo, bool lo_open, double hi, bool hi_open, double *out)
{
    const cJSON *item = obj_get(obj, key);
    if (!item) {
        if (required)
            return need(c, obj, key, &item);
        *out = def;
        return 0;
    }
    size_t mark = ctx_key(c, key);
    double v = cJSON_IsNumber(item) ? item->valuedouble : NAN;
    bool ok = isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
    if (!ok) {
        char b0[48], b1[48], b2[48];
        return ctx_fail(c, XS_EINVALID_FIELD, "must be finite and in %c%s, %s%c, got %s",
                        lo_open ? '(' : '[', fmt_num(b0, lo), fmt_num(b1, hi), hi_open ? ')' : ']',
                        xs_json_describe(b2, item));
    }
    *out = v;
    ctx_pop(c, mark);
    return 0;
}

/* An integer in min..max. Values above max hit a size limit (XS_ETOO_LARGE); anything else
 * out of range or not an integer is an invalid value. */
static int get_int(parse_ctx_t *c, const cJSON *obj, const char *key, bool required, int def,
                   int min, int max, int *out)
{
    const cJSON *item = obj_get(obj, key);
    if (!item) {
        if (required)
            return need(c, obj, key, &item);
        *out = def;
        return 0;
    }
    size_t mark = ctx_key(c, key);
    double v = cJSON_IsNumber(item) ? item->valuedouble : NAN;
    if (!(isfinite(v) && v == floor(v) && v >= min && v <= max)) {
        char buf[48];
        int code = isfinite(v) && v == floor(v) && v > max ? XS_ETOO_LARGE : XS_EINVALID_FIELD;
        return ctx_fail(c, code, "must be an integer in %d..%d, got %s", min, max,
                        xs_json_describe(buf, item));
    }
    *out = (int)v;
    ctx_pop(c, mark);
    return 0;
}

/* A seed: an integer that a double holds exactly. */
static int get_seed(parse_ctx_t *c, const cJSON *obj, const char *key, uint64_t *out)
{
    const cJSON *item = obj_get(obj, key);
    if (!item) {
        *out = 0;
        return 0;
    }
    size_t mark = ctx_key(c, key);
    double v = cJSON_IsNumber(item) ? item->valuedouble : NAN;
    if (!(isfinite(v) && v == floor(v) && v >= 0 && v <= SCENE_MAX_SEED)) {
        char buf[48];
        return ctx_fail(c, XS_EINVALID_FIELD, "must be an integer in 0..%.0f, got %s",
                        SCENE_MAX_SEED, xs_json_describe(buf, item));
    }
    *out = (uint64_t)v;
    ctx_pop(c, mark);
    return 0;
}

/* Checks the value at the current path as [x, y, z]. */
static int item_vec3(parse_ctx_t *c, const cJSON *item, num_rule_t rule, xs_vec3_t *out)
{
    char buf[48];
    if (!cJSON_IsArray(item))
        return ctx_fail(c, XS_EINVALID_FIELD, "must be an array of 3 numbers, got %s",
                        xs_json_describe(buf, item));
    size_t n = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, item)
    {
        n++;
    }
    if (n != 3)
        return ctx_fail(c, XS_EINVALID_FIELD, "must be an array of 3 numbers, got %zu elements", n);
    double v[3];
    size_t i = 0;
    cJSON_ArrayForEach(e, item)
    {
        size_t mark = ctx_index(c, i);
        int rc = item_number(c, e, rule, &v[i]);
        if (rc)
            return rc;
        ctx_pop(c, mark);
        i++;
    }
    *out = (xs_vec3_t){v[0], v[1], v[2]};
    return 0;
}

static int get_vec3(parse_ctx_t *c, const cJSON *obj, const char *key, bool required, xs_vec3_t def,
                    num_rule_t rule, xs_vec3_t *out)
{
    const cJSON *item = obj_get(obj, key);
    if (!item) {
        if (required)
            return need(c, obj, key, &item);
        *out = def;
        return 0;
    }
    size_t mark = ctx_key(c, key);
    int rc = item_vec3(c, item, rule, out);
    if (rc == 0)
        ctx_pop(c, mark);
    return rc;
}

static int get_string(parse_ctx_t *c, const cJSON *obj, const char *key, const char **out)
{
    const cJSON *item;
    int rc = need(c, obj, key, &item);
    if (rc)
        return rc;
    if (!cJSON_IsString(item) || !item->valuestring) {
        char buf[48];
        ctx_key(c, key);
        return ctx_fail(c, XS_EINVALID_FIELD, "must be a string, got %s", xs_json_describe(buf, item));
    }
    *out = item->valuestring;
    return 0;
}

/* One of `names` (NULL-terminated); `kind` words the error: unknown material type "metal". */
static int get_enum(parse_ctx_t *c, const cJSON *obj, const char *key, bool required, int def,
                    const char *kind, const char *const names[], int *out)
{
    if (!required && !obj_get(obj, key)) {
        *out = def;
        return 0;
    }
    const char *s = NULL;
    int rc = get_string(c, obj, key, &s);
    if (rc)
        return rc;
    for (int i = 0; names[i]; i++) {
        if (strcmp(s, names[i]) == 0) {
            *out = i;
            return 0;
        }
    }
    char list[256];
    ctx_key(c, key);
    return ctx_fail(c, XS_EINVALID_FIELD, "unknown %s \"%s\" (expected %s)", kind, s,
                    xs_join_names(list, sizeof list, names));
}

/* Checks that the value at the current path is an object. */
static int item_object(parse_ctx_t *c, const cJSON *item)
{
    char buf[48];
    if (!cJSON_IsObject(item))
        return ctx_fail(c, XS_EINVALID_FIELD, "must be an object, got %s", xs_json_describe(buf, item));
    return 0;
}

/* An optional top-level array: its item and length, limited to XS_SCENE_MAX_OBJECTS. */
static int get_array(parse_ctx_t *c, const cJSON *obj, const char *key, const cJSON **out,
                     size_t *count)
{
    *out = obj_get(obj, key);
    *count = 0;
    if (!*out)
        return 0;
    size_t mark = ctx_key(c, key);
    if (!cJSON_IsArray(*out)) {
        char buf[48];
        return ctx_fail(c, XS_EINVALID_FIELD, "must be an array, got %s", xs_json_describe(buf, *out));
    }
    const cJSON *e;
    cJSON_ArrayForEach(e, *out)
    {
        (*count)++;
    }
    if (*count > XS_SCENE_MAX_OBJECTS)
        return ctx_fail(c, XS_ETOO_LARGE, "has %zu entries; the limit is %d", *count,
                        XS_SCENE_MAX_OBJECTS);
    ctx_pop(c, mark);
    return 0;
}

/* Resolves a file field through xs_path_confine, naming the field in its errors. */
static int get_file(parse_ctx_t *c, const cJSON *obj, const char *key, char **out)
{
    const char *rel = NULL;
    int rc = get_string(c, obj, key, &rel);
    if (rc)
        return rc;
    size_t mark = ctx_key(c, key);
    rc = xs_path_confine(c->base_dir, c->root, rel, c->path, out, c->err);
    if (rc == 0)
        ctx_pop(c, mark);
    return rc;
}

/* ------------------------------------------------------------------------------------------
 * Small vector helpers for the geometric checks.
 */

static xs_vec3_t v_sub(xs_vec3_t a, xs_vec3_t b)
{
    return (xs_vec3_t){a.x - b.x, a.y - b.y, a.z - b.z};
}

static xs_vec3_t v_cross(xs_vec3_t a, xs_vec3_t b)
{
    return (xs_vec3_t){a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

static double v_len(xs_vec3_t a)
{
    return sqrt(a.x * a.x + a.y * a.y + a.z * a.z);
}

/* Unit vector along a; false when a is zero. Divides by the largest component first so that
 * huge but finite inputs do not overflow to infinity when squared. */
static bool v_unit(xs_vec3_t a, xs_vec3_t *out)
{
    double m = fmax(fabs(a.x), fmax(fabs(a.y), fabs(a.z)));
    if (!(m > 0))
        return false;
    xs_vec3_t s = {a.x / m, a.y / m, a.z / m};
    double l = v_len(s);
    *out = (xs_vec3_t){s.x / l, s.y / l, s.z / l};
    return true;
}

/* True when non-zero a and b point along the same or opposite directions. */
static bool v_parallel(xs_vec3_t a, xs_vec3_t b)
{
    xs_vec3_t ua, ub;
    if (!v_unit(a, &ua) || !v_unit(b, &ub))
        return true;
    return v_len(v_cross(ua, ub)) < SCENE_PARALLEL_EPS;
}

/* A required direction: non-zero, returned normalised. */
static int get_direction(parse_ctx_t *c, const cJSON *obj, const char *key, xs_vec3_t *out)
{
    xs_vec3_t d;
    int rc = get_vec3(c, obj, key, true, (xs_vec3_t){0, 0, 0}, NUM_ANY, &d);
    if (rc)
        return rc;
    if (!v_unit(d, out)) {
        ctx_key(c, key);
        return ctx_fail(c, XS_EINVALID_FIELD, "must be non-zero");
    }
    return 0;
}

/* The origin and two edges of a quad (shape or light): edges non-zero and not parallel. */
static int get_quad(parse_ctx_t *c, const cJSON *obj, xs_vec3_t *origin, xs_vec3_t *edge_u,
                    xs_vec3_t *edge_v)
{
    const xs_vec3_t zero = {0, 0, 0};
    int rc = get_vec3(c, obj, "origin", true, zero, NUM_ANY, origin);
    if (rc == 0)
        rc = get_vec3(c, obj, "edge_u", true, zero, NUM_ANY, edge_u);
    if (rc == 0)
        rc = get_vec3(c, obj, "edge_v", true, zero, NUM_ANY, edge_v);
    if (rc)
        return rc;
    xs_vec3_t unused;
    if (!v_unit(*edge_u, &unused)) {
        ctx_key(c, "edge_u");
        return ctx_fail(c, XS_EINVALID_FIELD, "must be non-zero");
    }
    if (!v_unit(*edge_v, &unused)) {
        ctx_key(c, "edge_v");
        return ctx_fail(c, XS_EINVALID_FIELD, "must be non-zero");
    }
    if (v_parallel(*edge_u, *edge_v)) {
        ctx_key(c, "edge_v");
        return ctx_fail(c, XS_EINVALID_FIELD, "must not be parallel to edge_u");
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * Sections of the scene, in document order.
 */

static int parse_film(parse_ctx_t *c, const cJSON *doc, xs_film_t *film)
{
    static const char *const keys[] = {"width", "height", "seed", NULL};
    const cJSON *obj;
    int rc = need(c, doc, "film", &obj);
    if (rc)
        return rc;
    size_t mark = ctx_key(c, "film");
    if ((rc = item_object(c, obj)) || (rc = check_keys(c, obj, "", keys)) ||
        (rc = get_int(c, obj, "width", true, 0, 1, XS_SCENE_MAX_DIM, &film->width)) ||
        (rc = get_int(c, obj, "height", true, 0, 1, XS_SCENE_MAX_DIM, &film->height)) ||
        (rc = get_seed(c, obj, "seed", &film->seed)))
        return rc;
    long long pixels = (long long)film->width * film->height;
    if (pixels > SCENE_MAX_PIXELS)
        return ctx_fail(c, XS_ETOO_LARGE, "%d x %d is %lld pixels; the limit is %lld", film->width,
                        film->height, pixels, SCENE_MAX_PIXELS);
    ctx_pop(c, mark);
    return 0;
}

static int parse_camera(parse_ctx_t *c, const cJSON *doc, xs_camera_t *cam)
{
    static const char *const keys[] = {"eye", "look_at", "up", "fov_deg", NULL};
    const xs_vec3_t zero = {0, 0, 0};
    const cJSON *obj;
    int rc = need(c, doc, "camera", &obj);
    if (rc)
        return rc;
    size_t mark = ctx_key(c, "camera");
    if ((rc = item_object(c, obj)) || (rc = check_keys(c, obj, "", keys)) ||
        (rc = get_vec3(c, obj, "eye", true, zero, NUM_ANY, &cam->eye)) ||
        (rc = get_vec3(c, obj, "look_at", true, zero, NUM_ANY, &cam->look_at)) ||
        (rc = get_vec3(c, obj, "up", false, (xs_vec3_t){0, 1, 0}, NUM_ANY, &cam->up)) ||
        (rc = get_range(c, obj, "fov_deg", true, 0, 0, true, 180, true, &cam->fov_deg)))
        return rc;
    xs_vec3_t view = v_sub(cam->look_at, cam->eye), unused;
    if (!v_unit(view, &unused)) {
        ctx_key(c, "look_at");
        return ctx_fail(c, XS_EINVALID_FIELD, "must differ from camera.eye");
    }
    if (!v_unit(cam->up, &unused)) {
        ctx_key(c, "up");
        return ctx_fail(c, XS_EINVALID_FIELD, "must be non-zero");
    }
    if (v_parallel(view, cam->up)) {
        ctx_key(c, "up");
        return ctx_fail(c, XS_EINVALID_FIELD,
                        "must not be parallel to the view direction (look_at - eye)");
    }
    ctx_pop(c, mark);
    return 0;
}

static const char *const material_type_names[] = {
    [XS_MAT_DIFFUSE] = "diffuse",       [XS_MAT_CONDUCTOR] = "conductor",
    [XS_MAT_DIELECTRIC] = "dielectric", [XS_MAT_PLASTIC] = "plastic",
    [XS_MAT_EMISSIVE] = "emissive",     NULL,
};

/* One material object; the path already ends in "materials.<name>". */
static int parse_material(parse_ctx_t *c, const cJSON *obj, xs_material_t *m)
{
    static const char *const keys_diffuse[] = {"type", "albedo", NULL};
    static const char *const keys_conductor[] = {"type", "albedo", "roughness", NULL};
    static const char *const keys_dielectric[] = {"type", "albedo", "roughness", "ior", NULL};
    static const char *const keys_plastic[] = {"type", "albedo", "roughness", "ior", NULL};
    static const char *const keys_emissive[] = {"type", "radiance", NULL};
    static const char *const *const keys[] = {
        [XS_MAT_DIFFUSE] = keys_diffuse,       [XS_MAT_CONDUCTOR] = keys_conductor,
        [XS_MAT_DIELECTRIC] = keys_dielectric, [XS_MAT_PLASTIC] = keys_plastic,
        [XS_MAT_EMISSIVE] = keys_emissive,
    };
    const xs_vec3_t zero = {0, 0, 0};
    int type, rc;
    if ((rc = item_object(c, obj)) ||
        (rc = get_enum(c, obj, "type", true, 0, "material type", material_type_names, &type)))
        return rc;
    m->type = (xs_material_type_t)type;

    char what[48];
    snprintf(what, sizeof what, "for a %s material", material_type_names[type]);
    if ((rc = check_keys(c, obj, what, keys[type])))
        return rc;

    /* Dielectrics tint transmission, so their neutral albedo is white; an emissive surface is
     * black and only emits. */
    xs_vec3_t albedo_def = {0.8, 0.8, 0.8};
    if (m->type == XS_MAT_DIELECTRIC)
        albedo_def = (xs_vec3_t){1, 1, 1};
    double rough_def = m->type == XS_MAT_PLASTIC ? 0.2 : 0.0;
    m->albedo = m->type == XS_MAT_EMISSIVE ? zero : albedo_def;
    m->roughness = rough_def;
    m->ior = 1.5;
    m->radiance = zero;

    if (m->type == XS_MAT_EMISSIVE)
        return get_vec3(c, obj, "radiance", true, zero, NUM_NONNEG, &m->radiance);
    if ((rc = get_vec3(c, obj, "albedo", false, albedo_def, NUM_UNIT, &m->albedo)) ||
        (rc =
             get_range(c, obj, "roughness", false, rough_def, 0, false, 1, false, &m->roughness)) ||
        (rc = get_number(c, obj, "ior", false, 1.5, NUM_POS, &m->ior)))
        return rc;
    return 0;
}

static int mat_key_cmp(const void *a, const void *b)
{
    return strcmp(((const mat_key_t *)a)->name, ((const mat_key_t *)b)->name);
}

static int parse_materials(parse_ctx_t *c, const cJSON *doc, xs_scene_t *s)
{
    const cJSON *obj = obj_get(doc, "materials");
    if (!obj)
        return 0;
    size_t mark = ctx_key(c, "materials");
    int rc = item_object(c, obj);
    if (rc)
        return rc;

    size_t n = 0;
    const cJSON *child;
    cJSON_ArrayForEach(child, obj)
    {
        if (!is_note(child->string))
            n++;
    }
    if (n > XS_SCENE_MAX_OBJECTS)
        return ctx_fail(c, XS_ETOO_LARGE, "has %zu materials; the limit is %d", n,
                        XS_SCENE_MAX_OBJECTS);
    if (n == 0) {
        ctx_pop(c, mark);
        return 0;
    }

    s->materials = calloc(n, sizeof *s->materials);
    c->mat_keys = calloc(n, sizeof *c->mat_keys);
    if (!s->materials || !c->mat_keys)
        return ctx_fail(c, XS_ENOMEM, "out of memory");
    s->n_materials = n;

    size_t i = 0;
    cJSON_ArrayForEach(child, obj)
    {
        if (is_note(child->string))
            continue;
        if (!child->string || !child->string[0])
            return ctx_fail(c, XS_EINVALID_FIELD, "a material name must not be empty");
        xs_material_t *m = &s->materials[i];
        m->name = strdup(child->string);
        if (!m->name)
            return ctx_fail(c, XS_ENOMEM, "out of memory");
        size_t inner = ctx_key(c, child->string);
        if ((rc = parse_material(c, child, m)))
            return rc;
        ctx_pop(c, inner);
        c->mat_keys[i] = (mat_key_t){m->name, (int)i};
        i++;
    }
    c->n_mat_keys = n;

    /* Sorting once makes both the duplicate check and every shape's lookup logarithmic. */
    qsort(c->mat_keys, n, sizeof *c->mat_keys, mat_key_cmp);
    for (size_t k = 1; k < n; k++) {
        if (strcmp(c->mat_keys[k - 1].name, c->mat_keys[k].name) == 0) {
            ctx_key(c, c->mat_keys[k].name);
            return ctx_fail(c, XS_EINVALID_FIELD, "is defined more than once");
        }
    }
    ctx_pop(c, mark);
    return 0;
}

static const char *const shape_type_names[] = {
    [XS_SHAPE_SPHERE] = "sphere",
    [XS_SHAPE_QUAD] = "quad",
    [XS_SHAPE_MESH] = "mesh",
    NULL,
};

/* "scale" is a positive number (uniform) or a vector of three positive numbers. */
static int parse_transform(parse_ctx_t *c, const cJSON *shape_obj, xs_transform_t *t)
{
    static const char *const keys[] = {"scale", "rotate_deg", "translate", NULL};
    const xs_vec3_t zero = {0, 0, 0};
    const cJSON *obj = obj_get(shape_obj, "transform");
    if (!obj)
        return 0;
    size_t mark = ctx_key(c, "transform");
    int rc;
    if ((rc = item_object(c, obj)) || (rc = check_keys(c, obj, "", keys)))
        return rc;

    const cJSON *scale = obj_get(obj, "scale");
    if (scale) {
        size_t inner = ctx_key(c, "scale");
        if (cJSON_IsArray(scale)) {
            rc = item_vec3(c, scale, NUM_POS, &t->scale);
        } else {
            double k = 0;
            rc = item_number(c, scale, NUM_POS, &k);
            t->scale = (xs_vec3_t){k, k, k};
        }
        if (rc)
            return rc;
        ctx_pop(c, inner);
    }
    if ((rc = get_vec3(c, obj, "rotate_deg", false, zero, NUM_ANY, &t->rotate_deg)) ||
        (rc = get_vec3(c, obj, "translate", false, zero, NUM_ANY, &t->translate)))
        return rc;
    ctx_pop(c, mark);
    return 0;
}

/* One shape; the path already ends in "shapes[i]". */
static int parse_shape(parse_ctx_t *c, const cJSON *obj, xs_shape_t *sh)
{
    static const char *const keys_sphere[] = {"type", "center", "radius", "material", NULL};
    static const char *const keys_quad[] = {"type", "origin", "edge_u", "edge_v", "material", NULL};
    static const char *const keys_mesh[] = {"type", "file", "material", "transform", NULL};
    static const char *const *const keys[] = {
        [XS_SHAPE_SPHERE] = keys_sphere,
        [XS_SHAPE_QUAD] = keys_quad,
        [XS_SHAPE_MESH] = keys_mesh,
    };
    int type, rc;
    if ((rc = item_object(c, obj)) ||
        (rc = get_enum(c, obj, "type", true, 0, "shape type", shape_type_names, &type)))
        return rc;
    sh->type = (xs_shape_type_t)type;
    char what[32];
    snprintf(what, sizeof what, "for a %s", shape_type_names[type]);
    if ((rc = check_keys(c, obj, what, keys[type])))
        return rc;

    sh->transform = (xs_transform_t){.scale = {1, 1, 1}};
    switch (sh->type) {
    case XS_SHAPE_SPHERE:
        if ((rc = get_vec3(c, obj, "center", true, (xs_vec3_t){0, 0, 0}, NUM_ANY, &sh->center)) ||
            (rc = get_number(c, obj, "radius", true, 0, NUM_POS, &sh->radius)))
            return rc;
        break;
    case XS_SHAPE_QUAD:
        if ((rc = get_quad(c, obj, &sh->origin, &sh->edge_u, &sh->edge_v)))
            return rc;
        break;
    case XS_SHAPE_MESH:
        if ((rc = get_file(c, obj, "file", &sh->file)) ||
            (rc = parse_transform(c, obj, &sh->transform)))
            return rc;
        break;
    }

    const char *name = NULL;
    if ((rc = get_string(c, obj, "material", &name)))
        return rc;
    mat_key_t probe = {name, -1};
    const mat_key_t *hit =
        c->n_mat_keys ? bsearch(&probe, c->mat_keys, c->n_mat_keys, sizeof probe, mat_key_cmp)
                      : NULL;
    if (!hit) {
        ctx_key(c, "material");
        return ctx_fail(c, XS_EINVALID_FIELD, "unknown material \"%s\"%s", name,
                        c->n_mat_keys ? "" : " (the scene defines no materials)");
    }
    sh->material = hit->index;
    return 0;
}

/* Parses the top-level array `key` into a new array of n elements of `size` bytes, each by
 * `one` with the path "key[i]"; *out and *n_out are set as soon as the array exists, so the
 * scene owns it (and frees it) even when an element fails. */
typedef int (*parse_one_fn)(parse_ctx_t *c, const cJSON *obj, void *elem);

static int parse_list(parse_ctx_t *c, const cJSON *doc, const char *key, size_t size,
                      parse_one_fn one, void **out, size_t *n_out)
{
    const cJSON *arr;
    size_t n;
    int rc = get_array(c, doc, key, &arr, &n);
    if (rc || n == 0)
        return rc;
    char *elems = calloc(n, size);
    if (!elems)
        return ctx_fail(c, XS_ENOMEM, "out of memory");
    *out = elems;
    *n_out = n;
    size_t mark = ctx_key(c, key), i = 0;
    const cJSON *item;
    cJSON_ArrayForEach(item, arr)
    {
        size_t inner = ctx_index(c, i);
        if ((rc = one(c, item, elems + i * size)))
            return rc;
        ctx_pop(c, inner);
        i++;
    }
    ctx_pop(c, mark);
    return 0;
}

static int parse_shape_elem(parse_ctx_t *c, const cJSON *obj, void *elem)
{
    return parse_shape(c, obj, elem);
}

static int parse_shapes(parse_ctx_t *c, const cJSON *doc, xs_scene_t *s)
{
    void *elems = NULL;
    int rc = parse_list(c, doc, "shapes", sizeof(xs_shape_t), parse_shape_elem, &elems, &s->n_shapes);
    s->shapes = elems;
    return rc;
}

static const char *const light_type_names[] = {
    [XS_LIGHT_POINT] = "point",
    [XS_LIGHT_SPOT] = "spot",
    [XS_LIGHT_QUAD] = "quad",
    [XS_LIGHT_DIRECTIONAL] = "directional",
    [XS_LIGHT_ENVIRONMENT] = "environment",
    NULL,
};

/* One light; the path already ends in "lights[i]". */
static int parse_light(parse_ctx_t *c, const cJSON *obj, xs_light_t *l)
{
    static const char *const keys_point[] = {"type", "position", "intensity", NULL};
    static const char *const keys_spot[] = {"type",     "position",    "direction", "intensity",
                                            "cone_deg", "falloff_deg", NULL};
    static const char *const keys_quad[] = {"type", "origin", "edge_u", "edge_v", "radiance", NULL};
    static const char *const keys_directional[] = {"type", "direction", "irradiance", NULL};
    static const char *const keys_environment[] = {"type", "radiance", NULL};
    static const char *const *const keys[] = {
        [XS_LIGHT_POINT] = keys_point,
        [XS_LIGHT_SPOT] = keys_spot,
        [XS_LIGHT_QUAD] = keys_quad,
        [XS_LIGHT_DIRECTIONAL] = keys_directional,
        [XS_LIGHT_ENVIRONMENT] = keys_environment,
    };
    const xs_vec3_t zero = {0, 0, 0};
    int type, rc;
    if ((rc = item_object(c, obj)) ||
        (rc = get_enum(c, obj, "type", true, 0, "light type", light_type_names, &type)))
        return rc;
    l->type = (xs_light_type_t)type;
    char what[48];
    snprintf(what, sizeof what, "for a %s light", light_type_names[type]);
    if ((rc = check_keys(c, obj, what, keys[type])))
        return rc;

    switch (l->type) {
    case XS_LIGHT_POINT:
        if ((rc = get_vec3(c, obj, "position", true, zero, NUM_ANY, &l->position)) ||
            (rc = get_vec3(c, obj, "intensity", true, zero, NUM_NONNEG, &l->intensity)))
            return rc;
        break;
    case XS_LIGHT_SPOT:
        if ((rc = get_vec3(c, obj, "position", true, zero, NUM_ANY, &l->position)) ||
            (rc = get_direction(c, obj, "direction", &l->direction)) ||
            (rc = get_vec3(c, obj, "intensity", true, zero, NUM_NONNEG, &l->intensity)) ||
            (rc = get_range(c, obj, "cone_deg", true, 0, 0, true, 90, false, &l->cone_deg)) ||
            (rc = get_number(c, obj, "falloff_deg", false, 0, NUM_NONNEG, &l->falloff_deg)))
            return rc;
        if (l->falloff_deg > l->cone_deg) {
            char b0[48], b1[48];
            ctx_key(c, "falloff_deg");
            return ctx_fail(c, XS_EINVALID_FIELD, "must be <= cone_deg (%s), got %s",
                            fmt_num(b0, l->cone_deg), fmt_num(b1, l->falloff_deg));
        }
        break;
    case XS_LIGHT_QUAD:
        if ((rc = get_quad(c, obj, &l->origin, &l->edge_u, &l->edge_v)) ||
            (rc = get_vec3(c, obj, "radiance", true, zero, NUM_NONNEG, &l->radiance)))
            return rc;
        break;
    case XS_LIGHT_DIRECTIONAL:
        if ((rc = get_direction(c, obj, "direction", &l->direction)) ||
            (rc = get_vec3(c, obj, "irradiance", true, zero, NUM_NONNEG, &l->irradiance)))
            return rc;
        break;
    case XS_LIGHT_ENVIRONMENT:
        if ((rc = get_vec3(c, obj, "radiance", true, zero, NUM_NONNEG, &l->radiance)))
            return rc;
        break;
    }
    return 0;
}

static int parse_light_elem(parse_ctx_t *c, const cJSON *obj, void *elem)
{
    return parse_light(c, obj, elem);
}

static int parse_lights(parse_ctx_t *c, const cJSON *doc, xs_scene_t *s)
{
    void *elems = NULL;
    int rc = parse_list(c, doc, "lights", sizeof(xs_light_t), parse_light_elem, &elems, &s->n_lights);
    s->lights = elems;
    return rc;
}

static const char *const density_type_names[] = {
    [XS_DENSITY_CONSTANT] = "constant",
    [XS_DENSITY_HEIGHT_EXP] = "height_exp",
    [XS_DENSITY_LINEAR] = "linear",
    [XS_DENSITY_NOISE] = "noise",
    [XS_DENSITY_BLOBS] = "blobs",
    [XS_DENSITY_GRID] = "grid",
    NULL,
};

/* The "blobs" list of a blobs density; the path ends in "density". */
static int parse_blobs(parse_ctx_t *c, const cJSON *obj, xs_density_t *d)
{
    static const char *const keys[] = {"center", "radius", "density", NULL};
    const cJSON *arr;
    int rc = need(c, obj, "blobs", &arr);
    if (rc)
        return rc;
    size_t n;
    if ((rc = get_array(c, obj, "blobs", &arr, &n)))
        return rc;
    size_t mark = ctx_key(c, "blobs");
    if (n == 0)
        return ctx_fail(c, XS_EINVALID_FIELD, "must be a non-empty array");
    d->blobs = calloc(n, sizeof *d->blobs);
    if (!d->blobs)
        return ctx_fail(c, XS_ENOMEM, "out of memory");
    d->n_blobs = n;
    size_t i = 0;
    const cJSON *item;
    cJSON_ArrayForEach(item, arr)
    {
        xs_blob_t *b = &d->blobs[i];
        size_t inner = ctx_index(c, i);
        if ((rc = item_object(c, item)) || (rc = check_keys(c, item, "for a blob", keys)) ||
            (rc = get_vec3(c, item, "center", true, (xs_vec3_t){0, 0, 0}, NUM_ANY, &b->center)) ||
            (rc = get_number(c, item, "radius", true, 0, NUM_POS, &b->radius)) ||
            (rc = get_number(c, item, "density", false, 1, NUM_NONNEG, &b->density)))
            return rc;
        ctx_pop(c, inner);
        i++;
    }
    ctx_pop(c, mark);
    return 0;
}

/* A medium's density; absent means constant 1. The path ends in "media[i]". */
static int parse_density(parse_ctx_t *c, const cJSON *medium_obj, xs_density_t *d)
{
    static const char *const keys_constant[] = {"type", "value", NULL};
    static const char *const keys_height[] = {"type", "base", "falloff", "y0", NULL};
    static const char *const keys_linear[] = {"type", "offset", "gradient", NULL};
    static const char *const keys_noise[] = {"type",   "octaves", "frequency", "amplitude",
                                             "offset", "seed",    NULL};
    static const char *const keys_blobs[] = {"type", "blobs", NULL};
    static const char *const keys_grid[] = {"type", "file", "scale", NULL};
    static const char *const *const keys[] = {
        [XS_DENSITY_CONSTANT] = keys_constant, [XS_DENSITY_HEIGHT_EXP] = keys_height,
        [XS_DENSITY_LINEAR] = keys_linear,     [XS_DENSITY_NOISE] = keys_noise,
        [XS_DENSITY_BLOBS] = keys_blobs,       [XS_DENSITY_GRID] = keys_grid,
    };

    /* Defaults of every parameter, so a density of any type is fully defined. */
    *d = (xs_density_t){
        .type = XS_DENSITY_CONSTANT,
        .value = 1,
        .base = 1,
        .falloff = 1,
        .octaves = 4,
        .frequency = 1,
        .amplitude = 1,
        .scale = 1,
    };
    const cJSON *obj = obj_get(medium_obj, "density");
    if (!obj)
        return 0;
    size_t mark = ctx_key(c, "density");
    int type, rc;
    if ((rc = item_object(c, obj)) ||
        (rc = get_enum(c, obj, "type", true, 0, "density type", density_type_names, &type)))
        return rc;
    d->type = (xs_density_type_t)type;
    char what[48];
    snprintf(what, sizeof what, "for a %s density", density_type_names[type]);
    if ((rc = check_keys(c, obj, what, keys[type])))
        return rc;

    switch (d->type) {
    case XS_DENSITY_CONSTANT:
        rc = get_number(c, obj, "value", false, 1, NUM_NONNEG, &d->value);
        break;
    case XS_DENSITY_HEIGHT_EXP:
        if ((rc = get_number(c, obj, "base", false, 1, NUM_NONNEG, &d->base)) ||
            (rc = get_number(c, obj, "falloff", false, 1, NUM_ANY, &d->falloff)))
            break;
        rc = get_number(c, obj, "y0", false, 0, NUM_ANY, &d->y0);
        break;
    case XS_DENSITY_LINEAR:
        if ((rc = get_number(c, obj, "offset", false, 0, NUM_ANY, &d->offset)))
            break;
        rc = get_vec3(c, obj, "gradient", true, (xs_vec3_t){0, 0, 0}, NUM_ANY, &d->gradient);
        break;
    case XS_DENSITY_NOISE:
        if ((rc = get_int(c, obj, "octaves", false, 4, 1, XS_SCENE_MAX_OCTAVES, &d->octaves)) ||
            (rc = get_number(c, obj, "frequency", false, 1, NUM_POS, &d->frequency)) ||
            (rc = get_number(c, obj, "amplitude", false, 1, NUM_ANY, &d->amplitude)) ||
            (rc = get_number(c, obj, "offset", false, 0, NUM_ANY, &d->offset)))
            break;
        rc = get_seed(c, obj, "seed", &d->seed);
        break;
    case XS_DENSITY_BLOBS:
        rc = parse_blobs(c, obj, d);
        break;
    case XS_DENSITY_GRID:
        if ((rc = get_file(c, obj, "file", &d->file)))
            break;
        rc = get_number(c, obj, "scale", false, 1, NUM_NONNEG, &d->scale);
        break;
    }
    if (rc)
        return rc;
    ctx_pop(c, mark);
    return 0;
}

/* Optional axis-aligned bounds, strictly min < max on every axis. */
static int parse_bounds(parse_ctx_t *c, const cJSON *medium_obj, xs_medium_t *m)
{
    static const char *const keys[] = {"min", "max", NULL};
    static const char axis_names[3] = {'x', 'y', 'z'};
    const xs_vec3_t zero = {0, 0, 0};
    const cJSON *obj = obj_get(medium_obj, "bounds");
    if (!obj)
        return 0;
    size_t mark = ctx_key(c, "bounds");
    int rc;
    if ((rc = item_object(c, obj)) || (rc = check_keys(c, obj, "", keys)) ||
        (rc = get_vec3(c, obj, "min", true, zero, NUM_ANY, &m->bmin)) ||
        (rc = get_vec3(c, obj, "max", true, zero, NUM_ANY, &m->bmax)))
        return rc;
    const double lo[3] = {m->bmin.x, m->bmin.y, m->bmin.z};
    const double hi[3] = {m->bmax.x, m->bmax.y, m->bmax.z};
    for (int a = 0; a < 3; a++) {
        if (!(lo[a] < hi[a])) {
            char b0[48], b1[48];
            ctx_push(c, ".max[%d]", a);
            return ctx_fail(c, XS_EINVALID_FIELD, "must be > min[%d] (%s) on the %c axis, got %s",
                            a, fmt_num(b0, lo[a]), axis_names[a], fmt_num(b1, hi[a]));
        }
    }
    m->bounded = true;
    ctx_pop(c, mark);
    return 0;
}

/* One medium; the path already ends in "media[i]". */
static int parse_medium(parse_ctx_t *c, const cJSON *obj, xs_medium_t *m)
{
    static const char *const keys[] = {"bounds",  "sigma_a", "sigma_s",   "g",
                                       "emission", "density", "transform", NULL};
    const xs_vec3_t zero = {0, 0, 0};
    int rc;
    if ((rc = item_object(c, obj)) || (rc = check_keys(c, obj, "for a medium", keys)) ||
        (rc = parse_bounds(c, obj, m)) ||
        (rc = get_vec3(c, obj, "sigma_a", false, zero, NUM_NONNEG, &m->sigma_a)) ||
        (rc = get_vec3(c, obj, "sigma_s", false, zero, NUM_NONNEG, &m->sigma_s)) ||
        (rc = get_range(c, obj, "g", false, 0, -1, true, 1, true, &m->g)) ||
        (rc = get_vec3(c, obj, "emission", false, zero, NUM_NONNEG, &m->emission)) ||
        (rc = parse_density(c, obj, &m->density)))
        return rc;
    m->transform = (xs_transform_t){.scale = {1, 1, 1}};
    m->has_transform = obj_get(obj, "transform") != NULL;
    if ((rc = parse_transform(c, obj, &m->transform)))
        return rc;
    return 0;
}

static int parse_medium_elem(parse_ctx_t *c, const cJSON *obj, void *elem)
{
    return parse_medium(c, obj, elem);
}

static int parse_media(parse_ctx_t *c, const cJSON *doc, xs_scene_t *s)
{
    void *elems = NULL;
    int rc = parse_list(c, doc, "media", sizeof(xs_medium_t), parse_medium_elem, &elems, &s->n_media);
    s->media = elems;
    return rc;
}

static const char *const estimator_names[] = {
    [XS_ESTIMATOR_PRODUCTION] = "production",
    [XS_ESTIMATOR_REFERENCE] = "reference",
    NULL,
};

const char *xs_estimator_name(xs_estimator_t e)
{
    return (unsigned)e < 2 ? estimator_names[e] : "unknown";
}

static int parse_integrator(parse_ctx_t *c, const cJSON *doc, xs_integrator_t *in)
{
    static const char *const keys[] = {"max_depth",
                                       "rr_depth",
                                       "method",
                                       "step",
                                       "sample_clamp_direct",
                                       "sample_clamp_indirect",
                                       "filter_glossy",
                                       "estimator",
                                       "light_tracing",
                                       "light_paths",
                                       NULL};
    static const char *const lt_names[] = {
        [XS_LIGHT_TRACING_AUTO] = "auto",
        [XS_LIGHT_TRACING_OFF] = "off",
        NULL,
    };
    static const char *const methods[] = {
        [XS_METHOD_TRACKING] = "tracking",
        [XS_METHOD_MARCHING] = "marching",
        NULL,
    };
    *in = (xs_integrator_t){.max_depth = 8,
                            .rr_depth = 3,
                            .method = XS_METHOD_TRACKING,
                            .step = 0.05,
                            .estimator = XS_ESTIMATOR_PRODUCTION,
                            .light_tracing = XS_LIGHT_TRACING_AUTO,
                            .light_paths = 1.0};
    const cJSON *obj = obj_get(doc, "integrator");
    if (!obj)
        return 0;
    size_t mark = ctx_key(c, "integrator");
    int method, estimator, light_tracing, rc;
    if ((rc = item_object(c, obj)) || (rc = check_keys(c, obj, "", keys)) ||
        (rc = get_int(c, obj, "max_depth", false, 8, 1, XS_SCENE_MAX_DEPTH, &in->max_depth)) ||
        (rc = get_int(c, obj, "rr_depth", false, 3, 0, XS_SCENE_MAX_DEPTH, &in->rr_depth)) ||
        (rc = get_enum(c, obj, "method", false, XS_METHOD_TRACKING, "integrator method", methods,
                       &method)) ||
        (rc = get_number(c, obj, "step", false, 0.05, NUM_POS, &in->step)) ||
        (rc = get_number(c, obj, "sample_clamp_direct", false, 0, NUM_NONNEG,
                         &in->sample_clamp_direct)) ||
        (rc = get_number(c, obj, "sample_clamp_indirect", false, 0, NUM_NONNEG,
                         &in->sample_clamp_indirect)) ||
        (rc = get_number(c, obj, "filter_glossy", false, 0, NUM_NONNEG, &in->filter_glossy)) ||
        (rc = get_enum(c, obj, "estimator", false, XS_ESTIMATOR_PRODUCTION, "integrator estimator",
                       estimator_names, &estimator)) ||
        (rc = get_enum(c, obj, "light_tracing", false, XS_LIGHT_TRACING_AUTO,
                       "integrator light_tracing", lt_names, &light_tracing)) ||
        (rc = get_range(c, obj, "light_paths", false, 1.0, 0, true, 64, false,
                        &in->light_paths)))
        return rc;
    in->light_tracing = (xs_light_tracing_t)light_tracing;
    in->method = (xs_method_t)method;
    in->estimator = (xs_estimator_t)estimator;
    ctx_pop(c, mark);
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * Entry points.
 */

/* Real path of dir, or an error naming what the folder is for. */
static int real_dir(const char *dir, const char *what, char **out, xs_error_t *err)
{
    *out = realpath(dir, NULL);
    if (*out)
        return 0;
    return xs_error_set(err, XS_EBAD_FILE, NULL, "%s %s: %s", what, dir, xs_strerror(-errno));
}

int xs_scene_from_json(const void *cjson_obj, const char *base_dir, const char *root,
                       xs_scene_t **out, xs_error_t *err)
{
    static const char *const keys[] = {"film",   "camera", "materials",  "shapes",
                                       "lights", "media",  "integrator", NULL};
    const cJSON *doc = cjson_obj;
    parse_ctx_t c = {.err = err};
    int rc = 0;

    *out = NULL;
    if (!cJSON_IsObject(doc))
        return xs_error_set(err, XS_EINVALID_FIELD, NULL, "the scene must be a JSON object");

    xs_scene_t *s = calloc(1, sizeof *s);
    if (!s)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");

    /* Relative paths need a folder; with only a root, they resolve against the root. */
    if (base_dir && (rc = real_dir(base_dir, "scene folder", &s->base_dir, err)))
        goto fail;
    if (root && (rc = real_dir(root, "scene root", &s->root, err)))
        goto fail;
    if (!s->root && s->base_dir && !(s->root = strdup(s->base_dir))) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto fail;
    }
    if (!s->base_dir && s->root && !(s->base_dir = strdup(s->root))) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto fail;
    }
    c.base_dir = s->base_dir;
    c.root = s->root;

    if ((rc = check_keys(&c, doc, "", keys)) || (rc = parse_film(&c, doc, &s->film)) ||
        (rc = parse_camera(&c, doc, &s->camera)) || (rc = parse_materials(&c, doc, s)) ||
        (rc = parse_shapes(&c, doc, s)) || (rc = parse_lights(&c, doc, s)) ||
        (rc = parse_media(&c, doc, s)) || (rc = parse_integrator(&c, doc, &s->integrator)))
        goto fail;

    free(c.mat_keys);
    *out = s;
    return 0;

fail:
    free(c.mat_keys);
    xs_scene_free(s);
    return rc;
}

/* 1-based line and column (in bytes) of text[offset]. */
static void text_position(const char *text, size_t offset, size_t *line, size_t *col)
{
    *line = 1;
    *col = 1;
    for (size_t i = 0; i < offset; i++) {
        if (text[i] == '\n') {
            (*line)++;
            *col = 1;
        } else {
            (*col)++;
        }
    }
}

/*
 * Rejects what cJSON must not see: NUL bytes (cJSON would stop there and accept a prefix) and
 * nesting deeper than max_depth (cJSON recurses once per level): a NUL byte is XS_EBAD_JSON,
 * too deep is XS_ETOO_LARGE, both with the line and column. Brackets inside strings do not
 * count; the scan knows just enough of JSON's string syntax to skip them.
 */
int xs_json_depth_check(const char *json, size_t len, int max_depth, xs_error_t *err)
{
    int depth = 0;
    bool in_string = false, escaped = false;
    for (size_t i = 0; i < len; i++) {
        char ch = json[i];
        size_t line, col;
        if (ch == '\0') {
            text_position(json, i, &line, &col);
            return xs_error_set(err, XS_EBAD_JSON, NULL,
                                "invalid JSON at line %zu, column %zu: NUL byte", line, col);
        }
        if (in_string) {
            if (escaped)
                escaped = false;
            else if (ch == '\\')
                escaped = true;
            else if (ch == '"')
                in_string = false;
        } else if (ch == '"') {
            in_string = true;
        } else if (ch == '[' || ch == '{') {
            if (++depth > max_depth) {
                text_position(json, i, &line, &col);
                return xs_error_set(err, XS_ETOO_LARGE, NULL,
                                    "JSON nested deeper than %d levels at line %zu, column %zu",
                                    max_depth, line, col);
            }
        } else if ((ch == ']' || ch == '}') && depth > 0) {
            depth--;
        }
    }
    return 0;
}

int xs_scene_parse(const char *json, size_t len, const char *base_dir, const char *root,
                   xs_scene_t **out, xs_error_t *err)
{
    *out = NULL;
    if (!json)
        return xs_error_set(err, XS_EBAD_JSON, NULL, "no JSON text");
    if (len > SCENE_MAX_TEXT_BYTES)
        return xs_error_set(err, XS_ETOO_LARGE, NULL, "the scene is %zu bytes; the limit is %zu",
                            len, SCENE_MAX_TEXT_BYTES);
    void *doc = NULL;
    int rc = xs_json_parse_untrusted(json, len, SCENE_MAX_JSON_DEPTH, &doc, err);
    if (rc)
        return rc;
    rc = xs_scene_from_json(doc, base_dir, root, out, err);
    cJSON_Delete(doc);
    return rc;
}

int xs_json_parse_untrusted(const char *json, size_t len, int max_depth, void **out,
                            xs_error_t *err)
{
    *out = NULL;
    int rc = xs_json_depth_check(json, len, max_depth, err);
    if (!rc)
        rc = xs_json_nul_check(json, len, err);
    if (rc)
        return rc;
    /* cJSON wants a terminated string; a private copy also lets the caller's text be any
     * slice of a larger buffer. */
    char *text = malloc(len + 1);
    if (!text)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    memcpy(text, json, len);
    text[len] = '\0';
    /* return_parse_end reports the error position of this call, unlike the global
     * cJSON_GetErrorPtr, so concurrent parses on several threads stay correct. */
    const char *end = NULL;
    cJSON *doc = cJSON_ParseWithOpts(text, &end, true);
    if (!doc) {
        size_t offset = end && end >= text && end <= text + len ? (size_t)(end - text) : len;
        size_t line, col;
        text_position(text, offset, &line, &col);
        rc = xs_error_set(err, XS_EBAD_JSON, NULL, "invalid JSON at line %zu, column %zu%s", line,
                          col, offset >= len ? " (unexpected end of text)" : "");
    }
    free(text);
    *out = doc;
    return rc;
}

/* Reads at most SCENE_MAX_TEXT_BYTES of a regular file into a new buffer. */
static int read_scene_text(const char *path, char **out, size_t *out_len, xs_error_t *err)
{
    int rc = 0;
    char *buf = NULL;
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return xs_error_set(err, XS_EBAD_FILE, path, "%s", xs_strerror(-errno));

    struct stat st;
    if (fstat(fd, &st) != 0) {
        rc = xs_error_set(err, XS_EBAD_FILE, path, "%s", xs_strerror(-errno));
        goto out;
    }
    if (!S_ISREG(st.st_mode)) {
        rc = xs_error_set(err, XS_EBAD_FILE, path, "not a regular file");
        goto out;
    }
    if ((uint64_t)st.st_size > SCENE_MAX_TEXT_BYTES) {
        rc = xs_error_set(err, XS_ETOO_LARGE, path, "is %lld bytes; scene files are limited to %zu",
                          (long long)st.st_size, SCENE_MAX_TEXT_BYTES);
        goto out;
    }

    /* The size is a hint only: the file may change while it is read, so the loop stops at
     * end of file and enforces the limit on what it actually read. */
    size_t cap = (size_t)st.st_size + 1, len = 0;
    buf = malloc(cap);
    if (!buf) {
        rc = xs_error_set(err, XS_ENOMEM, path, "out of memory");
        goto out;
    }
    for (;;) {
        if (len == cap) {
            if (cap > SCENE_MAX_TEXT_BYTES) {
                rc = xs_error_set(err, XS_ETOO_LARGE, path, "scene files are limited to %zu bytes",
                                  SCENE_MAX_TEXT_BYTES);
                goto out;
            }
            char *bigger = realloc(buf, cap * 2);
            if (!bigger) {
                rc = xs_error_set(err, XS_ENOMEM, path, "out of memory");
                goto out;
            }
            buf = bigger;
            cap *= 2;
        }
        ssize_t n = read(fd, buf + len, cap - len);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            rc = xs_error_set(err, XS_EBAD_FILE, path, "%s", xs_strerror(-errno));
            goto out;
        }
        if (n == 0)
            break;
        len += (size_t)n;
    }
    if (len > SCENE_MAX_TEXT_BYTES) {
        rc = xs_error_set(err, XS_ETOO_LARGE, path, "scene files are limited to %zu bytes",
                          SCENE_MAX_TEXT_BYTES);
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

int xs_scene_load_file(const char *path, const char *root, xs_scene_t **out, xs_error_t *err)
{
    char *text = NULL, *dir = NULL, *base = NULL;
    size_t len = 0;
    int rc;

    *out = NULL;
    if (!path || !path[0])
        return xs_error_set(err, XS_EINVALID_FIELD, NULL, "no scene file given");
    if ((rc = read_scene_text(path, &text, &len, err)))
        return rc;

    /* The folder of the file: everything before the last slash, "/" or ".". */
    const char *slash = strrchr(path, '/');
    if (!slash)
        dir = strdup(".");
    else if (slash == path)
        dir = strdup("/");
    else
        dir = strndup(path, (size_t)(slash - path));
    if (!dir) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
        goto out;
    }
    if ((rc = real_dir(dir, "scene folder", &base, err)))
        goto out;
    rc = xs_scene_parse(text, len, base, root ? root : base, out, err);

out:
    free(base);
    free(dir);
    free(text);
    return rc;
}

void xs_scene_free(xs_scene_t *scene)
{
    if (!scene)
        return;
    for (size_t i = 0; i < scene->n_materials; i++)
        free(scene->materials[i].name);
    for (size_t i = 0; i < scene->n_shapes; i++)
        free(scene->shapes[i].file);
    for (size_t i = 0; i < scene->n_media; i++) {
        free(scene->media[i].density.blobs);
        free(scene->media[i].density.file);
    }
    free(scene->materials);
    free(scene->shapes);
    free(scene->lights);
    free(scene->media);
    free(scene->root);
    free(scene->base_dir);
    free(scene);
}

int xs_scene_find_material(const xs_scene_t *scene, const char *name)
{
    if (!scene || !name)
        return -1;
    for (size_t i = 0; i < scene->n_materials; i++) {
        if (scene->materials[i].name && strcmp(scene->materials[i].name, name) == 0)
            return (int)i;
    }
    return -1;
}

/* ------------------------------------------------------------------------------------------
 * Hashes. Each value is fed as fixed-width little-endian bytes, strings and lists with their
 * length first, so two different scenes cannot serialise to the same byte stream. Only the
 * values that a shape, light or density of its type uses are fed, and materials go in name
 * order with shapes naming their material, so neither key order nor unused fields matter.
 */

typedef struct hasher {
    uint64_t h;
} hasher_t;

#define FNV_OFFSET UINT64_C(0xcbf29ce484222325)
#define FNV_PRIME UINT64_C(0x100000001b3)

static void h_bytes(hasher_t *hs, const void *data, size_t n)
{
    const unsigned char *p = data;
    for (size_t i = 0; i < n; i++) {
        hs->h ^= p[i];
        hs->h *= FNV_PRIME;
    }
}

static void h_u64(hasher_t *hs, uint64_t v)
{
    unsigned char b[8];
    for (int i = 0; i < 8; i++)
        b[i] = (unsigned char)(v >> (8 * i));
    h_bytes(hs, b, sizeof b);
}

static void h_f64(hasher_t *hs, double v)
{
    if (v == 0)
        v = 0; /* -0 and +0 are the same value */
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    h_u64(hs, bits);
}

static void h_vec(hasher_t *hs, xs_vec3_t v)
{
    h_f64(hs, v.x);
    h_f64(hs, v.y);
    h_f64(hs, v.z);
}

static void h_str(hasher_t *hs, const char *s)
{
    if (!s) {
        h_u64(hs, UINT64_MAX);
        return;
    }
    size_t n = strlen(s);
    h_u64(hs, n);
    h_bytes(hs, s, n);
}

/*
 * Feeds a file's contents. The name's extension goes in too, since readers pick a format by
 * it, but not the folder: the same bytes anywhere are the same geometry. A file that cannot
 * be read feeds a marker and the errno, so the hash still differs from any readable file.
 */
static void h_file(hasher_t *hs, const char *path)
{
    const char *base = path ? strrchr(path, '/') : NULL;
    base = base ? base + 1 : path;
    const char *dot = base ? strrchr(base, '.') : NULL;
    h_str(hs, dot ? dot : "");

    int fd = path ? open(path, O_RDONLY | O_CLOEXEC) : -1;
    if (fd < 0) {
        h_str(hs, "unreadable");
        h_u64(hs, (uint64_t)errno);
        return;
    }
    unsigned char buf[1 << 16];
    uint64_t total = 0;
    for (;;) {
        ssize_t n = read(fd, buf, sizeof buf);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            h_str(hs, "read error");
            h_u64(hs, (uint64_t)errno);
            break;
        }
        if (n == 0)
            break;
        h_bytes(hs, buf, (size_t)n);
        total += (uint64_t)n;
    }
    close(fd);
    h_u64(hs, total);
}

static void h_camera(hasher_t *hs, const xs_scene_t *s)
{
    h_str(hs, "camera");
    h_u64(hs, (uint64_t)s->film.width);
    h_u64(hs, (uint64_t)s->film.height);
    h_vec(hs, s->camera.eye);
    h_vec(hs, s->camera.look_at);
    h_vec(hs, s->camera.up);
    h_f64(hs, s->camera.fov_deg);
}

static void h_material(hasher_t *hs, const xs_material_t *m)
{
    h_str(hs, m->name);
    h_u64(hs, (uint64_t)m->type);
    switch (m->type) {
    case XS_MAT_DIFFUSE:
        h_vec(hs, m->albedo);
        break;
    case XS_MAT_CONDUCTOR:
        h_vec(hs, m->albedo);
        h_f64(hs, m->roughness);
        break;
    case XS_MAT_DIELECTRIC:
        h_vec(hs, m->albedo);
        h_f64(hs, m->ior);
        break;
    case XS_MAT_PLASTIC:
        h_vec(hs, m->albedo);
        h_f64(hs, m->roughness);
        h_f64(hs, m->ior);
        break;
    case XS_MAT_EMISSIVE:
        h_vec(hs, m->radiance);
        break;
    }
}

static int mat_ptr_cmp(const void *a, const void *b)
{
    const xs_material_t *ma = *(const xs_material_t *const *)a;
    const xs_material_t *mb = *(const xs_material_t *const *)b;
    return strcmp(ma->name ? ma->name : "", mb->name ? mb->name : "");
}

static void h_geometry(hasher_t *hs, const xs_scene_t *s)
{
    h_str(hs, "materials");
    h_u64(hs, s->n_materials);
    /* Names are unique in a parsed scene, so name order is a canonical order. If the sort
     * buffer cannot be had, document order still gives a stable (if order-sensitive) hash. */
    const xs_material_t **order = s->n_materials ? malloc(s->n_materials * sizeof *order) : NULL;
    if (order) {
        for (size_t i = 0; i < s->n_materials; i++)
            order[i] = &s->materials[i];
        qsort(order, s->n_materials, sizeof *order, mat_ptr_cmp);
        for (size_t i = 0; i < s->n_materials; i++)
            h_material(hs, order[i]);
        free(order);
    } else {
        for (size_t i = 0; i < s->n_materials; i++)
            h_material(hs, &s->materials[i]);
    }

    h_str(hs, "shapes");
    h_u64(hs, s->n_shapes);
    for (size_t i = 0; i < s->n_shapes; i++) {
        const xs_shape_t *sh = &s->shapes[i];
        h_u64(hs, (uint64_t)sh->type);
        bool has_mat = sh->material >= 0 && (size_t)sh->material < s->n_materials;
        h_str(hs, has_mat ? s->materials[sh->material].name : NULL);
        switch (sh->type) {
        case XS_SHAPE_SPHERE:
            h_vec(hs, sh->center);
            h_f64(hs, sh->radius);
            break;
        case XS_SHAPE_QUAD:
            h_vec(hs, sh->origin);
            h_vec(hs, sh->edge_u);
            h_vec(hs, sh->edge_v);
            break;
        case XS_SHAPE_MESH:
            h_file(hs, sh->file);
            h_vec(hs, sh->transform.scale);
            h_vec(hs, sh->transform.rotate_deg);
            h_vec(hs, sh->transform.translate);
            break;
        }
    }
}

static void h_lights(hasher_t *hs, const xs_scene_t *s)
{
    h_str(hs, "lights");
    h_u64(hs, s->n_lights);
    for (size_t i = 0; i < s->n_lights; i++) {
        const xs_light_t *l = &s->lights[i];
        h_u64(hs, (uint64_t)l->type);
        switch (l->type) {
        case XS_LIGHT_POINT:
            h_vec(hs, l->position);
            h_vec(hs, l->intensity);
            break;
        case XS_LIGHT_SPOT:
            h_vec(hs, l->position);
            h_vec(hs, l->direction);
            h_vec(hs, l->intensity);
            h_f64(hs, l->cone_deg);
            h_f64(hs, l->falloff_deg);
            break;
        case XS_LIGHT_QUAD:
            h_vec(hs, l->origin);
            h_vec(hs, l->edge_u);
            h_vec(hs, l->edge_v);
            h_vec(hs, l->radiance);
            break;
        case XS_LIGHT_DIRECTIONAL:
            h_vec(hs, l->direction);
            h_vec(hs, l->irradiance);
            break;
        case XS_LIGHT_ENVIRONMENT:
            h_vec(hs, l->radiance);
            break;
        }
    }
}

static void h_density(hasher_t *hs, const xs_density_t *d)
{
    h_u64(hs, (uint64_t)d->type);
    switch (d->type) {
    case XS_DENSITY_CONSTANT:
        h_f64(hs, d->value);
        break;
    case XS_DENSITY_HEIGHT_EXP:
        h_f64(hs, d->base);
        h_f64(hs, d->falloff);
        h_f64(hs, d->y0);
        break;
    case XS_DENSITY_LINEAR:
        h_f64(hs, d->offset);
        h_vec(hs, d->gradient);
        break;
    case XS_DENSITY_NOISE:
        h_u64(hs, (uint64_t)d->octaves);
        h_f64(hs, d->frequency);
        h_f64(hs, d->amplitude);
        h_f64(hs, d->offset);
        h_u64(hs, d->seed);
        break;
    case XS_DENSITY_BLOBS:
        h_u64(hs, d->n_blobs);
        for (size_t i = 0; i < d->n_blobs; i++) {
            h_vec(hs, d->blobs[i].center);
            h_f64(hs, d->blobs[i].radius);
            h_f64(hs, d->blobs[i].density);
        }
        break;
    case XS_DENSITY_GRID:
        h_file(hs, d->file);
        h_f64(hs, d->scale);
        break;
    }
}

static void h_media(hasher_t *hs, const xs_scene_t *s)
{
    h_str(hs, "media");
    h_u64(hs, s->n_media);
    for (size_t i = 0; i < s->n_media; i++) {
        const xs_medium_t *m = &s->media[i];
        h_u64(hs, m->bounded);
        if (m->bounded) {
            h_vec(hs, m->bmin);
            h_vec(hs, m->bmax);
        }
        h_vec(hs, m->sigma_a);
        h_vec(hs, m->sigma_s);
        h_vec(hs, m->emission);
        h_f64(hs, m->g);
        h_density(hs, &m->density);
        if (m->has_transform) { /* absent: the hash of scenes from before transforms */
            h_str(hs, "transform");
            h_vec(hs, m->transform.scale);
            h_vec(hs, m->transform.rotate_deg);
            h_vec(hs, m->transform.translate);
        }
    }
}

static void h_integrator(hasher_t *hs, const xs_integrator_t *in)
{
    h_str(hs, "integrator");
    h_u64(hs, (uint64_t)in->max_depth);
    h_u64(hs, (uint64_t)in->rr_depth);
    h_u64(hs, (uint64_t)in->method);
    /* The step only matters to ray marching. */
    if (in->method == XS_METHOD_MARCHING)
        h_f64(hs, in->step);
    /* Regularisation only when on, so that scenes without it keep their hashes. */
    if (in->sample_clamp_direct > 0 || in->sample_clamp_indirect > 0 || in->filter_glossy > 0) {
        h_str(hs, "regularise");
        h_f64(hs, in->sample_clamp_direct);
        h_f64(hs, in->sample_clamp_indirect);
        h_f64(hs, in->filter_glossy);
    }
    /* Hashed only when not the default, so production scenes keep the hashes they had. */
    if (in->estimator != XS_ESTIMATOR_PRODUCTION)
        h_u64(hs, (uint64_t)in->estimator);
    if (in->light_tracing != XS_LIGHT_TRACING_AUTO || in->light_paths != 1.0) {
        h_str(hs, "light_tracing");
        h_u64(hs, (uint64_t)in->light_tracing);
        h_f64(hs, in->light_paths);
    }
}

uint64_t xs_scene_hash_geometry(const xs_scene_t *scene)
{
    hasher_t hs = {FNV_OFFSET};
    if (!scene)
        return 0;
    h_str(&hs, "xsfarm geometry v1");
    h_geometry(&hs, scene);
    return hs.h;
}

uint64_t xs_scene_hash_camera(const xs_scene_t *scene)
{
    hasher_t hs = {FNV_OFFSET};
    if (!scene)
        return 0;
    h_str(&hs, "xsfarm camera v1");
    h_camera(&hs, scene);
    return hs.h;
}

uint64_t xs_scene_hash(const xs_scene_t *scene)
{
    hasher_t hs = {FNV_OFFSET};
    if (!scene)
        return 0;
    h_str(&hs, "xsfarm scene v1");
    h_camera(&hs, scene);
    h_u64(&hs, scene->film.seed);
    h_geometry(&hs, scene);
    h_lights(&hs, scene);
    h_media(&hs, scene);
    h_integrator(&hs, &scene->integrator);
    return hs.h;
}

uint64_t xs_scene_hash_lights(const xs_scene_t *scene)
{
    hasher_t hs = {FNV_OFFSET};
    if (!scene)
        return 0;
    h_str(&hs, "xsfarm lights v1");
    h_lights(&hs, scene);
    return hs.h;
}

int xs_json_nul_check(const char *text, size_t len, xs_error_t *err)
{
    bool in_string = false;
    for (size_t i = 0; i < len; i++) {
        if (!in_string) {
            in_string = text[i] == '"';
            continue;
        }
        if (text[i] == '"') {
            in_string = false;
        } else if (text[i] == '\\' && i + 1 < len) {
            if (text[i + 1] == 'u' && i + 5 < len && memcmp(text + i + 2, "0000", 4) == 0) {
                size_t line, col;
                text_position(text, i, &line, &col);
                return xs_error_set(err, XS_EBAD_JSON, NULL,
                                    "invalid JSON at line %zu, column %zu: \\u0000 in a string",
                                    line, col);
            }
            i++; /* the escaped character can be neither a quote nor the start of an escape */
        }
    }
    return 0;
}
