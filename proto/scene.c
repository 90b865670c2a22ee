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
#include "proto/scene.h"

#include "proto/fields.h"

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
 * Parse context: the field reader (fields.h), which keeps the JSON path of the value being
 * read ("media[0].density.octaves") and where errors go, and what the sections share.
 */

/* A material name and its index, sorted by name for lookups while parsing shapes. */
typedef struct mat_key {
    const char *name;
    int index;
} mat_key_t;

typedef struct parse_ctx {
    xs_fields_t f;        /* f.ctx points back here, for the row callbacks */
    const char *base_dir; /* real path, or NULL when the scene may name no relative file */
    const char *root;     /* real path, or NULL when the scene may name no file at all */
    mat_key_t *mat_keys;  /* sorted; n_mat_keys entries */
    size_t n_mat_keys;
} parse_ctx_t;

/* The rows write enums as int. */
_Static_assert(sizeof(xs_material_type_t) == sizeof(int) &&
                   sizeof(xs_shape_type_t) == sizeof(int) &&
                   sizeof(xs_light_type_t) == sizeof(int) &&
                   sizeof(xs_density_type_t) == sizeof(int) && sizeof(xs_method_t) == sizeof(int) &&
                   sizeof(xs_estimator_t) == sizeof(int) &&
                   sizeof(xs_light_tracing_t) == sizeof(int),
               "enum members are read as int");

static parse_ctx_t *ctx_of(xs_fields_t *f)
{
    return f->ctx;
}

const char *xs_json_describe(char buf[48], const void *json_item)
{
    const cJSON *item = json_item;
    if (cJSON_IsNumber(item))
        return xs_fields_fmt_num(buf, item->valuedouble);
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

/* Reads a type-dependent object: its "type" row first (the same row heads each type's
 * table), then the keys and the other rows of the table of that type. `what` completes
 * "unknown field" with the type's name ("for a %s light"). */
static int read_typed(xs_fields_t *f, const cJSON *obj, const xs_field_table_t *tables,
                      const char *const names[], const char *what, void *out)
{
    int rc = xs_fields_object(f, obj);
    if (rc || (rc = xs_fields_read_rows(f, obj, tables[0].rows, 1, out)))
        return rc;
    int type = *(const int *)((const char *)out + tables[0].rows[0].offset);
    char words[48];
    snprintf(words, sizeof words, what, names[type]);
    xs_field_table_t t = tables[type];
    t.what = words;
    if ((rc = xs_fields_check_keys(f, obj, &t)))
        return rc;
    return xs_fields_read_rows(f, obj, t.rows + 1, t.n - 1, out);
}

/* The number of elements of the array at the current path, limited to XS_SCENE_MAX_OBJECTS. */
static int array_count(xs_fields_t *f, const cJSON *item, size_t *count)
{
    char buf[48];
    if (!cJSON_IsArray(item))
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be an array, got %s",
                              xs_json_describe(buf, item));
    *count = (size_t)cJSON_GetArraySize(item);
    if (*count > XS_SCENE_MAX_OBJECTS)
        return xs_fields_fail(f, XS_ETOO_LARGE, "has %zu entries; the limit is %d", *count,
                              XS_SCENE_MAX_OBJECTS);
    return 0;
}

/* A file (char * member): resolved through xs_path_confine, which names the field. */
static int read_file_row(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    const char *rel = NULL;
    int rc = xs_fields_string(f, item, &rel);
    if (rc)
        return rc;
    parse_ctx_t *c = ctx_of(f);
    return xs_path_confine(c->base_dir, c->root, rel, f->path, (char **)((char *)out + row->offset),
                           f->err);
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

/* A direction (xs_vec3_t member): non-zero, stored normalised. */
static int read_direction(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_vec3_t d;
    int rc = xs_fields_vec3(f, item, XS_NUM_ANY, &d);
    if (rc)
        return rc;
    if (!v_unit(d, (xs_vec3_t *)((char *)out + row->offset)))
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be non-zero");
    return 0;
}

/* The edge_v row of a quad (shape or light), read after origin and edge_u: both edges
 * non-zero and not parallel. */
static int read_quad_edge_v(xs_fields_t *f, const void *item, const xs_field_t *row,
                            xs_vec3_t edge_u, xs_vec3_t *edge_v)
{
    int rc = xs_fields_vec3(f, item, XS_NUM_ANY, edge_v);
    if (rc)
        return rc;
    xs_vec3_t unused;
    if (!v_unit(edge_u, &unused)) {
        xs_fields_sibling(f, row, "edge_u");
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be non-zero");
    }
    if (!v_unit(*edge_v, &unused))
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be non-zero");
    if (v_parallel(edge_u, *edge_v))
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must not be parallel to edge_u");
    return 0;
}

static int read_shape_edge_v(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_shape_t *sh = out;
    return read_quad_edge_v(f, item, row, sh->edge_u, &sh->edge_v);
}

static int read_light_edge_v(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_light_t *l = out;
    return read_quad_edge_v(f, item, row, l->edge_u, &l->edge_v);
}

/* ------------------------------------------------------------------------------------------
 * Sections of the scene, in document order.
 */

static const xs_field_t film_rows[] = {
    XS_F_INT("width", xs_film_t, width, XS_FIELD_REQUIRED | XS_FIELD_SIZE, 0, 1, XS_SCENE_MAX_DIM),
    XS_F_INT("height", xs_film_t, height, XS_FIELD_REQUIRED | XS_FIELD_SIZE, 0, 1,
             XS_SCENE_MAX_DIM),
    XS_F_U64("seed", xs_film_t, seed, 0, 0, 0, (long long)SCENE_MAX_SEED),
};

static int read_film(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    static const xs_field_table_t t = XS_FIELD_TABLE(film_rows, NULL);
    xs_film_t *film = &((xs_scene_t *)out)->film;
    int rc = xs_fields_read(f, item, &t, film);
    if (rc)
        return rc;
    long long pixels = (long long)film->width * film->height;
    if (pixels > SCENE_MAX_PIXELS)
        return xs_fields_fail(f, XS_ETOO_LARGE, "%d x %d is %lld pixels; the limit is %lld",
                              film->width, film->height, pixels, SCENE_MAX_PIXELS);
    return 0;
}

static const xs_field_t camera_rows[] = {
    XS_F_VEC3("eye", xs_camera_t, eye, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
    XS_F_VEC3("look_at", xs_camera_t, look_at, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
    XS_F_VEC3("up", xs_camera_t, up, 0, 0, 1, 0, XS_NUM_ANY),
    XS_F_RANGE("fov_deg", xs_camera_t, fov_deg, XS_FIELD_REQUIRED, 0, 0, true, 180, true),
};

static int read_camera(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    static const xs_field_table_t t = XS_FIELD_TABLE(camera_rows, NULL);
    xs_camera_t *cam = &((xs_scene_t *)out)->camera;
    int rc = xs_fields_read(f, item, &t, cam);
    if (rc)
        return rc;
    xs_vec3_t view = v_sub(cam->look_at, cam->eye), unused;
    if (!v_unit(view, &unused)) {
        xs_fields_key(f, "look_at");
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must differ from camera.eye");
    }
    if (!v_unit(cam->up, &unused)) {
        xs_fields_key(f, "up");
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be non-zero");
    }
    if (v_parallel(view, cam->up)) {
        xs_fields_key(f, "up");
        return xs_fields_fail(f, XS_EINVALID_FIELD,
                              "must not be parallel to the view direction (look_at - eye)");
    }
    return 0;
}

static const char *const material_type_names[] = {
    [XS_MAT_DIFFUSE] = "diffuse",       [XS_MAT_CONDUCTOR] = "conductor",
    [XS_MAT_DIELECTRIC] = "dielectric", [XS_MAT_PLASTIC] = "plastic",
    [XS_MAT_EMISSIVE] = "emissive",     NULL,
};

/* Each type's rows; the defaults of albedo and roughness differ by type: dielectrics tint
 * transmission, so their neutral albedo is white, and plastic's coat is a little rough. */
#define MAT_TYPE                                                                                   \
    XS_F_ENUM("type", xs_material_t, type, XS_FIELD_REQUIRED, 0, material_type_names,              \
              "material type")
#define MAT_ALBEDO(d) XS_F_VEC3("albedo", xs_material_t, albedo, 0, d, d, d, XS_NUM_UNIT)
#define MAT_ROUGHNESS(d) XS_F_RANGE("roughness", xs_material_t, roughness, 0, d, 0, false, 1, false)
#define MAT_IOR XS_F_NUM("ior", xs_material_t, ior, 0, 1.5, XS_NUM_POS)
static const xs_field_t mat_diffuse[] = {MAT_TYPE, MAT_ALBEDO(0.8)};
static const xs_field_t mat_conductor[] = {MAT_TYPE, MAT_ALBEDO(0.8), MAT_ROUGHNESS(0)};
static const xs_field_t mat_dielectric[] = {MAT_TYPE, MAT_ALBEDO(1), MAT_ROUGHNESS(0), MAT_IOR};
static const xs_field_t mat_plastic[] = {MAT_TYPE, MAT_ALBEDO(0.8), MAT_ROUGHNESS(0.2), MAT_IOR};
static const xs_field_t mat_emissive[] = {
    MAT_TYPE,
    XS_F_VEC3("radiance", xs_material_t, radiance, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_NONNEG)};
static const xs_field_table_t material_tables[] = {
    [XS_MAT_DIFFUSE] = XS_FIELD_TABLE(mat_diffuse, NULL),
    [XS_MAT_CONDUCTOR] = XS_FIELD_TABLE(mat_conductor, NULL),
    [XS_MAT_DIELECTRIC] = XS_FIELD_TABLE(mat_dielectric, NULL),
    [XS_MAT_PLASTIC] = XS_FIELD_TABLE(mat_plastic, NULL),
    [XS_MAT_EMISSIVE] = XS_FIELD_TABLE(mat_emissive, NULL),
};

/* One material object; the path already ends in "materials.<name>". The members a type has
 * no row for keep fixed values: an emissive surface is black, every ior is 1.5. */
static int parse_material(xs_fields_t *f, const cJSON *obj, xs_material_t *m)
{
    m->albedo = (xs_vec3_t){0, 0, 0};
    m->roughness = 0;
    m->ior = 1.5;
    m->radiance = (xs_vec3_t){0, 0, 0};
    return read_typed(f, obj, material_tables, material_type_names, "for a %s material", m);
}

static int mat_key_cmp(const void *a, const void *b)
{
    return strcmp(((const mat_key_t *)a)->name, ((const mat_key_t *)b)->name);
}

/* The "materials" object: its keys are the names, so it has no table of its own. */
static int read_materials(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_scene_t *s = out;
    parse_ctx_t *c = ctx_of(f);
    const cJSON *obj = item;
    int rc = xs_fields_object(f, obj);
    if (rc)
        return rc;

    size_t n = 0;
    const cJSON *child;
    cJSON_ArrayForEach(child, obj)
    {
        if (!xs_fields_is_note(child->string))
            n++;
    }
    if (n > XS_SCENE_MAX_OBJECTS)
        return xs_fields_fail(f, XS_ETOO_LARGE, "has %zu materials; the limit is %d", n,
                              XS_SCENE_MAX_OBJECTS);
    if (n == 0)
        return 0;

    s->materials = calloc(n, sizeof *s->materials);
    c->mat_keys = calloc(n, sizeof *c->mat_keys);
    if (!s->materials || !c->mat_keys)
        return xs_fields_fail(f, XS_ENOMEM, "out of memory");
    s->n_materials = n;

    size_t i = 0;
    cJSON_ArrayForEach(child, obj)
    {
        if (xs_fields_is_note(child->string))
            continue;
        if (!child->string || !child->string[0])
            return xs_fields_fail(f, XS_EINVALID_FIELD, "a material name must not be empty");
        xs_material_t *m = &s->materials[i];
        m->name = strdup(child->string);
        if (!m->name)
            return xs_fields_fail(f, XS_ENOMEM, "out of memory");
        size_t inner = xs_fields_key(f, child->string);
        if ((rc = parse_material(f, child, m)))
            return rc;
        xs_fields_pop(f, inner);
        c->mat_keys[i] = (mat_key_t){m->name, (int)i};
        i++;
    }
    c->n_mat_keys = n;

    /* Sorting once makes both the duplicate check and every shape's lookup logarithmic. */
    qsort(c->mat_keys, n, sizeof *c->mat_keys, mat_key_cmp);
    for (size_t k = 1; k < n; k++) {
        if (strcmp(c->mat_keys[k - 1].name, c->mat_keys[k].name) == 0) {
            xs_fields_key(f, c->mat_keys[k].name);
            return xs_fields_fail(f, XS_EINVALID_FIELD, "is defined more than once");
        }
    }
    return 0;
}

static const char *const shape_type_names[] = {
    [XS_SHAPE_SPHERE] = "sphere",
    [XS_SHAPE_QUAD] = "quad",
    [XS_SHAPE_MESH] = "mesh",
    NULL,
};

/* "scale" is a positive number (uniform) or a vector of three positive numbers. */
static int read_scale(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    static const xs_field_t positive = {.num = XS_NUM_POS};
    xs_vec3_t *scale = (xs_vec3_t *)((char *)out + row->offset);
    if (cJSON_IsArray((const cJSON *)item))
        return xs_fields_vec3(f, item, XS_NUM_POS, scale);
    double k = 0;
    int rc = xs_fields_number(f, item, &positive, &k);
    *scale = (xs_vec3_t){k, k, k};
    return rc;
}

static const xs_field_t transform_rows[] = {
    XS_F_MEMBER("scale", xs_transform_t, scale, 0, read_scale),
    XS_F_VEC3("rotate_deg", xs_transform_t, rotate_deg, 0, 0, 0, 0, XS_NUM_ANY),
    XS_F_VEC3("translate", xs_transform_t, translate, 0, 0, 0, 0, XS_NUM_ANY),
};

/* A transform (xs_transform_t member, whose scale the caller set to 1). */
static int read_transform(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    static const xs_field_table_t t = XS_FIELD_TABLE(transform_rows, NULL);
    return xs_fields_read(f, item, &t, (char *)out + row->offset);
}

/* A shape's material (int member): the index of a material of the scene, by name. */
static int read_material_ref(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    parse_ctx_t *c = ctx_of(f);
    const char *name = NULL;
    int rc = xs_fields_string(f, item, &name);
    if (rc)
        return rc;
    mat_key_t probe = {name, -1};
    const mat_key_t *hit =
        c->n_mat_keys ? bsearch(&probe, c->mat_keys, c->n_mat_keys, sizeof probe, mat_key_cmp)
                      : NULL;
    if (!hit)
        return xs_fields_fail(f, XS_EINVALID_FIELD, "unknown material \"%s\"%s", name,
                              c->n_mat_keys ? "" : " (the scene defines no materials)");
    *(int *)((char *)out + row->offset) = hit->index;
    return 0;
}

#define SHAPE_TYPE                                                                                 \
    XS_F_ENUM("type", xs_shape_t, type, XS_FIELD_REQUIRED, 0, shape_type_names, "shape type")
#define SHAPE_MATERIAL                                                                             \
    XS_F_MEMBER("material", xs_shape_t, material, XS_FIELD_REQUIRED, read_material_ref)
static const xs_field_t shape_sphere[] = {
    SHAPE_TYPE,
    XS_F_VEC3("center", xs_shape_t, center, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
    XS_F_NUM("radius", xs_shape_t, radius, XS_FIELD_REQUIRED, 0, XS_NUM_POS),
    SHAPE_MATERIAL,
};
static const xs_field_t shape_quad[] = {
    SHAPE_TYPE,
    XS_F_VEC3("origin", xs_shape_t, origin, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
    XS_F_VEC3("edge_u", xs_shape_t, edge_u, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
    XS_F_MEMBER("edge_v", xs_shape_t, edge_v, XS_FIELD_REQUIRED, read_shape_edge_v),
    SHAPE_MATERIAL,
};
/* A mesh reads its material last (after file and transform), as it always has. */
static const xs_field_t shape_mesh[] = {
    SHAPE_TYPE,
    XS_F_MEMBER("file", xs_shape_t, file, XS_FIELD_REQUIRED, read_file_row),
    SHAPE_MATERIAL,
    XS_F_MEMBER("transform", xs_shape_t, transform, 0, read_transform),
};
static const xs_field_table_t shape_tables[] = {
    [XS_SHAPE_SPHERE] = XS_FIELD_TABLE(shape_sphere, NULL),
    [XS_SHAPE_QUAD] = XS_FIELD_TABLE(shape_quad, NULL),
    [XS_SHAPE_MESH] = XS_FIELD_TABLE(shape_mesh, NULL),
};

/* One shape; the path already ends in "shapes[i]". */
static int parse_shape(xs_fields_t *f, const cJSON *obj, void *elem)
{
    xs_shape_t *sh = elem;
    sh->transform = (xs_transform_t){.scale = {1, 1, 1}};
    int rc = xs_fields_object(f, obj);
    if (rc || (rc = xs_fields_read_rows(f, obj, shape_sphere, 1, sh)))
        return rc;
    xs_field_table_t t = shape_tables[sh->type];
    char what[32];
    snprintf(what, sizeof what, "for a %s", shape_type_names[sh->type]);
    t.what = what;
    if ((rc = xs_fields_check_keys(f, obj, &t)))
        return rc;
    if (sh->type != XS_SHAPE_MESH)
        return xs_fields_read_rows(f, obj, t.rows + 1, t.n - 1, sh);
    if ((rc = xs_fields_read_rows(f, obj, &shape_mesh[1], 1, sh)) ||
        (rc = xs_fields_read_rows(f, obj, &shape_mesh[3], 1, sh)))
        return rc;
    return xs_fields_read_rows(f, obj, &shape_mesh[2], 1, sh);
}

/* Reads the array at the current path into a new array of n elements of `size` bytes, each
 * by `one` with the path "key[i]"; *out and *n_out are set as soon as the array exists, so
 * the scene owns it (and frees it) even when an element fails. */
typedef int (*parse_one_fn)(xs_fields_t *f, const cJSON *obj, void *elem);

static int parse_list(xs_fields_t *f, const cJSON *arr, size_t size, parse_one_fn one, void **out,
                      size_t *n_out)
{
    size_t n = 0;
    int rc = array_count(f, arr, &n);
    if (rc || n == 0)
        return rc;
    char *elems = calloc(n, size);
    if (!elems)
        return xs_fields_fail(f, XS_ENOMEM, "out of memory");
    *out = elems;
    *n_out = n;
    size_t i = 0;
    const cJSON *item;
    cJSON_ArrayForEach(item, arr)
    {
        size_t inner = xs_fields_index(f, i);
        if ((rc = one(f, item, elems + i * size)))
            return rc;
        xs_fields_pop(f, inner);
        i++;
    }
    return 0;
}

static int read_shapes(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_scene_t *s = out;
    void *elems = NULL;
    int rc = parse_list(f, item, sizeof(xs_shape_t), parse_shape, &elems, &s->n_shapes);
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

#define LIGHT_TYPE                                                                                 \
    XS_F_ENUM("type", xs_light_t, type, XS_FIELD_REQUIRED, 0, light_type_names, "light type")
#define LIGHT_VEC(k, m, rule) XS_F_VEC3(k, xs_light_t, m, XS_FIELD_REQUIRED, 0, 0, 0, rule)
#define LIGHT_DIRECTION                                                                            \
    XS_F_MEMBER("direction", xs_light_t, direction, XS_FIELD_REQUIRED, read_direction)
static const xs_field_t light_point[] = {
    LIGHT_TYPE,
    LIGHT_VEC("position", position, XS_NUM_ANY),
    LIGHT_VEC("intensity", intensity, XS_NUM_NONNEG),
};
static const xs_field_t light_spot[] = {
    LIGHT_TYPE,
    LIGHT_VEC("position", position, XS_NUM_ANY),
    LIGHT_DIRECTION,
    LIGHT_VEC("intensity", intensity, XS_NUM_NONNEG),
    XS_F_RANGE("cone_deg", xs_light_t, cone_deg, XS_FIELD_REQUIRED, 0, 0, true, 90, false),
    XS_F_NUM("falloff_deg", xs_light_t, falloff_deg, 0, 0, XS_NUM_NONNEG),
};
static const xs_field_t light_quad[] = {
    LIGHT_TYPE,
    LIGHT_VEC("origin", origin, XS_NUM_ANY),
    LIGHT_VEC("edge_u", edge_u, XS_NUM_ANY),
    XS_F_MEMBER("edge_v", xs_light_t, edge_v, XS_FIELD_REQUIRED, read_light_edge_v),
    LIGHT_VEC("radiance", radiance, XS_NUM_NONNEG),
};
static const xs_field_t light_directional[] = {
    LIGHT_TYPE,
    LIGHT_DIRECTION,
    LIGHT_VEC("irradiance", irradiance, XS_NUM_NONNEG),
};
static const xs_field_t light_environment[] = {
    LIGHT_TYPE,
    LIGHT_VEC("radiance", radiance, XS_NUM_NONNEG),
};
static const xs_field_table_t light_tables[] = {
    [XS_LIGHT_POINT] = XS_FIELD_TABLE(light_point, NULL),
    [XS_LIGHT_SPOT] = XS_FIELD_TABLE(light_spot, NULL),
    [XS_LIGHT_QUAD] = XS_FIELD_TABLE(light_quad, NULL),
    [XS_LIGHT_DIRECTIONAL] = XS_FIELD_TABLE(light_directional, NULL),
    [XS_LIGHT_ENVIRONMENT] = XS_FIELD_TABLE(light_environment, NULL),
};

/* One light; the path already ends in "lights[i]". */
static int parse_light(xs_fields_t *f, const cJSON *obj, void *elem)
{
    xs_light_t *l = elem;
    int rc = read_typed(f, obj, light_tables, light_type_names, "for a %s light", l);
    if (rc)
        return rc;
    if (l->type == XS_LIGHT_SPOT && l->falloff_deg > l->cone_deg) {
        char b0[48], b1[48];
        xs_fields_key(f, "falloff_deg");
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be <= cone_deg (%s), got %s",
                              xs_fields_fmt_num(b0, l->cone_deg),
                              xs_fields_fmt_num(b1, l->falloff_deg));
    }
    return 0;
}

static int read_lights(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_scene_t *s = out;
    void *elems = NULL;
    int rc = parse_list(f, item, sizeof(xs_light_t), parse_light, &elems, &s->n_lights);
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

static const xs_field_t blob_rows[] = {
    XS_F_VEC3("center", xs_blob_t, center, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
    XS_F_NUM("radius", xs_blob_t, radius, XS_FIELD_REQUIRED, 0, XS_NUM_POS),
    XS_F_NUM("density", xs_blob_t, density, 0, 1, XS_NUM_NONNEG),
};

/* The "blobs" list of a blobs density (xs_density_t). */
static int read_blobs(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    static const xs_field_table_t t = XS_FIELD_TABLE(blob_rows, "for a blob");
    xs_density_t *d = out;
    size_t n = 0;
    int rc = array_count(f, item, &n);
    if (rc)
        return rc;
    if (n == 0)
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be a non-empty array");
    d->blobs = calloc(n, sizeof *d->blobs);
    if (!d->blobs)
        return xs_fields_fail(f, XS_ENOMEM, "out of memory");
    d->n_blobs = n;
    size_t i = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, (const cJSON *)item)
    {
        size_t inner = xs_fields_index(f, i);
        if ((rc = xs_fields_read(f, e, &t, &d->blobs[i])))
            return rc;
        xs_fields_pop(f, inner);
        i++;
    }
    return 0;
}

#define DENSITY_TYPE                                                                               \
    XS_F_ENUM("type", xs_density_t, type, XS_FIELD_REQUIRED, 0, density_type_names, "density type")
#define DENSITY_NUM(k, m, d, rule) XS_F_NUM(k, xs_density_t, m, 0, d, rule)
static const xs_field_t density_constant[] = {
    DENSITY_TYPE,
    DENSITY_NUM("value", value, 1, XS_NUM_NONNEG),
};
static const xs_field_t density_height[] = {
    DENSITY_TYPE,
    DENSITY_NUM("base", base, 1, XS_NUM_NONNEG),
    DENSITY_NUM("falloff", falloff, 1, XS_NUM_ANY),
    DENSITY_NUM("y0", y0, 0, XS_NUM_ANY),
};
static const xs_field_t density_linear[] = {
    DENSITY_TYPE,
    DENSITY_NUM("offset", offset, 0, XS_NUM_ANY),
    XS_F_VEC3("gradient", xs_density_t, gradient, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
};
static const xs_field_t density_noise[] = {
    DENSITY_TYPE,
    XS_F_INT("octaves", xs_density_t, octaves, XS_FIELD_SIZE, 4, 1, XS_SCENE_MAX_OCTAVES),
    DENSITY_NUM("frequency", frequency, 1, XS_NUM_POS),
    DENSITY_NUM("amplitude", amplitude, 1, XS_NUM_ANY),
    DENSITY_NUM("offset", offset, 0, XS_NUM_ANY),
    XS_F_U64("seed", xs_density_t, seed, 0, 0, 0, (long long)SCENE_MAX_SEED),
};
static const xs_field_t density_blobs[] = {
    DENSITY_TYPE,
    XS_F_CUSTOM("blobs", XS_FIELD_REQUIRED, read_blobs),
};
static const xs_field_t density_grid[] = {
    DENSITY_TYPE,
    XS_F_MEMBER("file", xs_density_t, file, XS_FIELD_REQUIRED, read_file_row),
    DENSITY_NUM("scale", scale, 1, XS_NUM_NONNEG),
};
static const xs_field_table_t density_tables[] = {
    [XS_DENSITY_CONSTANT] = XS_FIELD_TABLE(density_constant, NULL),
    [XS_DENSITY_HEIGHT_EXP] = XS_FIELD_TABLE(density_height, NULL),
    [XS_DENSITY_LINEAR] = XS_FIELD_TABLE(density_linear, NULL),
    [XS_DENSITY_NOISE] = XS_FIELD_TABLE(density_noise, NULL),
    [XS_DENSITY_BLOBS] = XS_FIELD_TABLE(density_blobs, NULL),
    [XS_DENSITY_GRID] = XS_FIELD_TABLE(density_grid, NULL),
};

/* A medium's density (xs_density_t member); absent means constant 1. */
static int read_density(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_density_t *d = (xs_density_t *)((char *)out + row->offset);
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
    if (!item)
        return 0;
    return read_typed(f, item, density_tables, density_type_names, "for a %s density", d);
}

static const xs_field_t bounds_rows[] = {
    XS_F_VEC3("min", xs_medium_t, bmin, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
    XS_F_VEC3("max", xs_medium_t, bmax, XS_FIELD_REQUIRED, 0, 0, 0, XS_NUM_ANY),
};

/* Optional axis-aligned bounds of a medium, strictly min < max on every axis. */
static int read_bounds(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    static const xs_field_table_t t = XS_FIELD_TABLE(bounds_rows, NULL);
    static const char axis_names[3] = {'x', 'y', 'z'};
    xs_medium_t *m = out;
    int rc = xs_fields_read(f, item, &t, m);
    if (rc)
        return rc;
    const double lo[3] = {m->bmin.x, m->bmin.y, m->bmin.z};
    const double hi[3] = {m->bmax.x, m->bmax.y, m->bmax.z};
    for (int a = 0; a < 3; a++) {
        if (!(lo[a] < hi[a])) {
            char b0[48], b1[48], key[16];
            snprintf(key, sizeof key, "max[%d]", a);
            xs_fields_key(f, key);
            return xs_fields_fail(
                f, XS_EINVALID_FIELD, "must be > min[%d] (%s) on the %c axis, got %s", a,
                xs_fields_fmt_num(b0, lo[a]), axis_names[a], xs_fields_fmt_num(b1, hi[a]));
        }
    }
    m->bounded = true;
    return 0;
}

#define MEDIUM_VEC(k, m) XS_F_VEC3(k, xs_medium_t, m, 0, 0, 0, 0, XS_NUM_NONNEG)
static const xs_field_t medium_rows[] = {
    XS_F_CUSTOM("bounds", 0, read_bounds),
    MEDIUM_VEC("sigma_a", sigma_a),
    MEDIUM_VEC("sigma_s", sigma_s),
    XS_F_RANGE("g", xs_medium_t, g, 0, 0, -1, true, 1, true),
    MEDIUM_VEC("emission", emission),
    XS_F_MEMBER("density", xs_medium_t, density, XS_FIELD_ABSENT, read_density),
    XS_F_MEMBER("transform", xs_medium_t, transform, 0, read_transform),
};

/* One medium; the path already ends in "media[i]". */
static int parse_medium(xs_fields_t *f, const cJSON *obj, void *elem)
{
    static const xs_field_table_t t = XS_FIELD_TABLE(medium_rows, "for a medium");
    xs_medium_t *m = elem;
    m->transform = (xs_transform_t){.scale = {1, 1, 1}};
    int rc = xs_fields_read(f, obj, &t, m);
    if (rc)
        return rc;
    m->has_transform = cJSON_GetObjectItemCaseSensitive(obj, "transform") != NULL;
    return 0;
}

static int read_media(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    xs_scene_t *s = out;
    void *elems = NULL;
    int rc = parse_list(f, item, sizeof(xs_medium_t), parse_medium, &elems, &s->n_media);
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

static const char *const light_tracing_names[] = {
    [XS_LIGHT_TRACING_AUTO] = "auto",
    [XS_LIGHT_TRACING_OFF] = "off",
    NULL,
};

static const char *const method_names[] = {
    [XS_METHOD_TRACKING] = "tracking",
    [XS_METHOD_MARCHING] = "marching",
    NULL,
};

#define INTEGRATOR_NUM(k, m) XS_F_NUM(k, xs_integrator_t, m, 0, 0, XS_NUM_NONNEG)
static const xs_field_t integrator_rows[] = {
    XS_F_INT("max_depth", xs_integrator_t, max_depth, XS_FIELD_SIZE, 8, 1, XS_SCENE_MAX_DEPTH),
    XS_F_INT("rr_depth", xs_integrator_t, rr_depth, XS_FIELD_SIZE, 3, 0, XS_SCENE_MAX_DEPTH),
    XS_F_ENUM("method", xs_integrator_t, method, 0, XS_METHOD_TRACKING, method_names,
              "integrator method"),
    XS_F_NUM("step", xs_integrator_t, step, 0, 0.05, XS_NUM_POS),
    INTEGRATOR_NUM("sample_clamp_direct", sample_clamp_direct),
    INTEGRATOR_NUM("sample_clamp_indirect", sample_clamp_indirect),
    INTEGRATOR_NUM("filter_glossy", filter_glossy),
    XS_F_ENUM("estimator", xs_integrator_t, estimator, 0, XS_ESTIMATOR_PRODUCTION, estimator_names,
              "integrator estimator"),
    XS_F_ENUM("light_tracing", xs_integrator_t, light_tracing, 0, XS_LIGHT_TRACING_AUTO,
              light_tracing_names, "integrator light_tracing"),
    XS_F_RANGE("light_paths", xs_integrator_t, light_paths, 0, 1.0, 0, true, 64, false),
};

/* The integrator (absent: every default). */
static int read_integrator(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    static const xs_field_table_t t = XS_FIELD_TABLE(integrator_rows, NULL);
    xs_integrator_t *in = &((xs_scene_t *)out)->integrator;
    if (!item)
        return xs_fields_read_rows(f, NULL, t.rows, t.n, in);
    return xs_fields_read(f, item, &t, in);
}

/* The document's sections, in the order they are read. */
static const xs_field_t scene_rows[] = {
    XS_F_CUSTOM("film", XS_FIELD_REQUIRED, read_film),
    XS_F_CUSTOM("camera", XS_FIELD_REQUIRED, read_camera),
    XS_F_CUSTOM("materials", 0, read_materials),
    XS_F_CUSTOM("shapes", 0, read_shapes),
    XS_F_CUSTOM("lights", 0, read_lights),
    XS_F_CUSTOM("media", 0, read_media),
    XS_F_CUSTOM("integrator", XS_FIELD_ABSENT, read_integrator),
};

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
    static const xs_field_table_t table = XS_FIELD_TABLE(scene_rows, NULL);
    const cJSON *doc = cjson_obj;
    parse_ctx_t c = {0};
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
    xs_fields_init(&c.f, err, NULL, &c);

    if ((rc = xs_fields_check_keys(&c.f, doc, &table)) ||
        (rc = xs_fields_read_rows(&c.f, doc, table.rows, table.n, s)))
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
