/*
 * The table-driven JSON field reader of fields.h, used by the scene, job and batch parsers
 * and the daemon's request bodies. It reads an object in two passes: first every key, in
 * document order, against the table (notes skipped, unknown and repeated keys refused), then
 * each row in table order, so the first error a user sees does not depend on the order in
 * which they wrote their keys, except between keys that are wrong themselves.
 *
 * The invariant: a member named by a row is written only with a value that passed the row's
 * checks, or with the row's default; on an error the path is left at the bad value, which is
 * what the error names.
 */
#include "proto/fields.h"

#include <cjson/cJSON.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* The longest path an error message repeats. */
#define XS_FIELDS_MESSAGE_PATH (XS_ERROR_MESSAGE_MAX / 2)

void xs_fields_init(xs_fields_t *f, xs_error_t *err, const char *prefix, void *ctx)
{
    f->err = err;
    f->ctx = ctx;
    f->len = 0;
    f->path[0] = '\0';
    if (prefix && prefix[0]) {
        snprintf(f->path, sizeof f->path, "%s", prefix);
        f->len = strlen(f->path);
    }
}

__attribute__((format(printf, 2, 3))) static size_t push(xs_fields_t *f, const char *fmt, ...)
{
    size_t mark = f->len;
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(f->path + f->len, sizeof f->path - f->len, fmt, ap);
    va_end(ap);
    if (n > 0)
        f->len += (size_t)n;
    if (f->len >= sizeof f->path)
        f->len = sizeof f->path - 1;
    return mark;
}

size_t xs_fields_key(xs_fields_t *f, const char *key)
{
    return f->len == 0 ? push(f, "%s", key) : push(f, ".%s", key);
}

size_t xs_fields_index(xs_fields_t *f, size_t i)
{
    return push(f, "[%zu]", i);
}

void xs_fields_pop(xs_fields_t *f, size_t mark)
{
    f->len = mark;
    f->path[mark] = '\0';
}

void xs_fields_sibling(xs_fields_t *f, const xs_field_t *row, const char *key)
{
    size_t n = strlen(row->key);
    if (f->len >= n && strcmp(f->path + f->len - n, row->key) == 0) {
        size_t mark = f->len - n;
        xs_fields_pop(f, mark > 0 ? mark - 1 : 0);
    }
    xs_fields_key(f, key);
}

int xs_fields_fail(xs_fields_t *f, int code, const char *fmt, ...)
{
    char msg[XS_ERROR_MESSAGE_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    /* A path of more than half a message (a key of thousands of bytes) is cut, so that the
     * sentence after it survives. */
    char field[XS_FIELDS_MESSAGE_PATH + 1];
    size_t n = f->len < XS_FIELDS_MESSAGE_PATH ? f->len : XS_FIELDS_MESSAGE_PATH;
    memcpy(field, f->path, n);
    field[n] = '\0';
    return xs_error_set(f->err, code, f->len ? field : NULL, "%s", msg);
}

bool xs_fields_is_note(const char *key)
{
    return key && (key[0] == '_' || strncmp(key, "comment", 7) == 0);
}

const char *xs_fields_fmt_num(char buf[48], double v)
{
    if (isfinite(v) && v == floor(v) && fabs(v) < 1e15)
        snprintf(buf, 48, "%.0f", v);
    else
        snprintf(buf, 48, "%.6g", v);
    return buf;
}

int xs_fields_check_keys(xs_fields_t *f, const void *obj, const xs_field_table_t *t)
{
    uint64_t seen = 0;
    const cJSON *child;
    cJSON_ArrayForEach(child, (const cJSON *)obj)
    {
        const char *key = child->string ? child->string : "";
        if (xs_fields_is_note(key))
            continue;
        size_t found = t->n;
        for (size_t i = 0; i < t->n; i++) {
            if (strcmp(key, t->rows[i].key) == 0) {
                found = i;
                break;
            }
        }
        if (found == t->n) {
            const char *what = t->what ? t->what : "";
            xs_fields_key(f, key);
            if (t->expected)
                return xs_fields_fail(f, XS_EUNKNOWN_FIELD, "unknown field%s%s (%s)",
                                      what[0] ? " " : "", what, t->expected);
            char list[256];
            size_t used = 0;
            list[0] = '\0';
            for (size_t i = 0; i < t->n && used < sizeof list; i++) {
                int n = snprintf(list + used, sizeof list - used, "%s%s", i ? ", " : "",
                                 t->rows[i].key);
                if (n < 0)
                    break;
                used += (size_t)n;
            }
            return xs_fields_fail(f, XS_EUNKNOWN_FIELD, "unknown field%s%s (expected one of: %s)",
                                  what[0] ? " " : "", what, list);
        }
        if (seen & (UINT64_C(1) << found)) {
            xs_fields_key(f, key);
            return xs_fields_fail(f, XS_EINVALID_FIELD, "is given more than once");
        }
        seen |= UINT64_C(1) << found;
    }
    return 0;
}

int xs_fields_object(xs_fields_t *f, const void *item)
{
    char buf[48];
    if (!cJSON_IsObject((const cJSON *)item))
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be an object, got %s",
                              xs_json_describe(buf, item));
    return 0;
}

static const char *const num_rule_text[] = {
    [XS_NUM_ANY] = "must be a finite number",
    [XS_NUM_NONNEG] = "must be finite and >= 0",
    [XS_NUM_POS] = "must be finite and > 0",
    [XS_NUM_UNIT] = "must be finite and in [0, 1]",
};

static bool num_ok(double v, const xs_field_t *row)
{
    if (!isfinite(v))
        return false;
    switch (row->num) {
    case XS_NUM_ANY:
        return true;
    case XS_NUM_NONNEG:
        return v >= 0;
    case XS_NUM_POS:
        return v > 0;
    case XS_NUM_UNIT:
        return v >= 0 && v <= 1;
    case XS_NUM_RANGE:
        return (row->lo_open ? v > row->lo : v >= row->lo) &&
               (row->hi_open ? v < row->hi : v <= row->hi);
    }
    return false;
}

int xs_fields_number(xs_fields_t *f, const void *item, const xs_field_t *row, double *out)
{
    const cJSON *it = item;
    double v = cJSON_IsNumber(it) ? it->valuedouble : NAN;
    if (num_ok(v, row)) {
        *out = v;
        return 0;
    }
    char buf[48];
    const char *got = xs_json_describe(buf, it);
    if (row->invalid)
        return xs_fields_fail(f, XS_EINVALID_FIELD, "%s", row->invalid);
    if (row->num == XS_NUM_RANGE) {
        char b0[48], b1[48];
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be finite and in %c%s, %s%c, got %s",
                              row->lo_open ? '(' : '[', xs_fields_fmt_num(b0, row->lo),
                              xs_fields_fmt_num(b1, row->hi), row->hi_open ? ')' : ']', got);
    }
    return xs_fields_fail(f, XS_EINVALID_FIELD, "%s, got %s", num_rule_text[row->num], got);
}

int xs_fields_int(xs_fields_t *f, const void *item, long long min, long long max, bool size,
                  const char *hint, long long *out)
{
    const cJSON *it = item;
    double v = cJSON_IsNumber(it) ? it->valuedouble : NAN;
    bool integer = isfinite(v) && v == floor(v);
    if (integer && v >= (double)min && v <= (double)max) {
        *out = (long long)v;
        return 0;
    }
    char buf[48];
    int code = size && integer && v > (double)max ? XS_ETOO_LARGE : XS_EINVALID_FIELD;
    return xs_fields_fail(f, code, "must be an integer in %lld..%lld%s, got %s", min, max,
                          hint ? hint : "", xs_json_describe(buf, it));
}

int xs_fields_vec3(xs_fields_t *f, const void *item, xs_num_rule_t rule, xs_vec3_t *out)
{
    const cJSON *it = item;
    char buf[48];
    if (!cJSON_IsArray(it))
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be an array of 3 numbers, got %s",
                              xs_json_describe(buf, it));
    int n = cJSON_GetArraySize(it);
    if (n != 3)
        return xs_fields_fail(f, XS_EINVALID_FIELD,
                              "must be an array of 3 numbers, got %d elements", n);
    const xs_field_t elem = {.num = rule};
    double v[3];
    size_t i = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, it)
    {
        size_t mark = xs_fields_index(f, i);
        int rc = xs_fields_number(f, e, &elem, &v[i]);
        if (rc)
            return rc;
        xs_fields_pop(f, mark);
        i++;
    }
    *out = (xs_vec3_t){v[0], v[1], v[2]};
    return 0;
}

int xs_fields_string(xs_fields_t *f, const void *item, const char **out)
{
    const cJSON *it = item;
    if (!cJSON_IsString(it) || !it->valuestring) {
        char buf[48];
        return xs_fields_fail(f, XS_EINVALID_FIELD, "must be a string, got %s",
                              xs_json_describe(buf, it));
    }
    *out = it->valuestring;
    return 0;
}

int xs_fields_enum(xs_fields_t *f, const void *item, const char *const names[], const char *kind,
                   int *out)
{
    const char *s = NULL;
    int rc = xs_fields_string(f, item, &s);
    if (rc)
        return rc;
    for (int i = 0; names[i]; i++) {
        if (strcmp(s, names[i]) == 0) {
            *out = i;
            return 0;
        }
    }
    char list[256];
    return xs_fields_fail(f, XS_EINVALID_FIELD, "unknown %s \"%.64s\" (expected %s)", kind, s,
                          xs_join_names(list, sizeof list, names));
}

/* Writes the row's default into its member. */
static void put_default(const xs_field_t *row, char *base)
{
    void *m = base + row->offset;
    switch (row->type) {
    case XS_FIELD_BOOL:
        *(bool *)m = row->def.b;
        break;
    case XS_FIELD_INT:
    case XS_FIELD_ENUM:
        *(int *)m = (int)row->def.i;
        break;
    case XS_FIELD_U64:
        *(uint64_t *)m = (uint64_t)row->def.i;
        break;
    case XS_FIELD_DOUBLE:
        *(double *)m = row->def.d;
        break;
    case XS_FIELD_VEC3:
        *(xs_vec3_t *)m = row->def.v;
        break;
    case XS_FIELD_STRING:
        *(const char **)m = row->def.s;
        break;
    case XS_FIELD_CUSTOM:
        break;
    }
}

/* Reads a present value at the current path (the row's key). */
static int read_value(xs_fields_t *f, const cJSON *item, const xs_field_t *row, char *base)
{
    void *m = base + row->offset;
    char buf[48];
    long long i;
    int rc = 0;
    switch (row->type) {
    case XS_FIELD_BOOL:
        if (!cJSON_IsBool(item))
            return xs_fields_fail(f, XS_EINVALID_FIELD, "%s",
                                  row->invalid ? row->invalid : "must be true or false");
        *(bool *)m = cJSON_IsTrue(item);
        return 0;
    case XS_FIELD_INT:
    case XS_FIELD_U64:
        if (row->invalid) {
            double v = cJSON_IsNumber(item) ? item->valuedouble : NAN;
            if (!(isfinite(v) && v == floor(v) && v >= (double)row->imin && v <= (double)row->imax))
                return xs_fields_fail(f, XS_EINVALID_FIELD, "%s", row->invalid);
        }
        rc = xs_fields_int(f, item, row->imin, row->imax, row->flags & XS_FIELD_SIZE, row->ihint,
                           &i);
        if (rc)
            return rc;
        if (row->type == XS_FIELD_INT)
            *(int *)m = (int)i;
        else
            *(uint64_t *)m = (uint64_t)i;
        return 0;
    case XS_FIELD_DOUBLE:
        return xs_fields_number(f, item, row, m);
    case XS_FIELD_VEC3:
        return xs_fields_vec3(f, item, row->num, m);
    case XS_FIELD_STRING:
        if (!cJSON_IsString(item) && row->invalid)
            return xs_fields_fail(f, XS_EINVALID_FIELD, "%s", row->invalid);
        return xs_fields_string(f, item, m);
    case XS_FIELD_ENUM: {
        int v;
        if ((rc = xs_fields_enum(f, item, row->names, row->kind, &v)))
            return rc;
        *(int *)m = v;
        return 0;
    }
    case XS_FIELD_CUSTOM:
        return row->read ? row->read(f, item, row, base) : 0;
    }
    return xs_fields_fail(f, XS_EINTERNAL, "field type %d of %s: %s", (int)row->type, row->key,
                          xs_json_describe(buf, item));
}

int xs_fields_read_rows(xs_fields_t *f, const void *obj, const xs_field_t *rows, size_t n,
                        void *out)
{
    for (size_t i = 0; i < n; i++) {
        const xs_field_t *row = &rows[i];
        const cJSON *item = cJSON_GetObjectItemCaseSensitive(obj, row->key);
        if (!item) {
            if (row->type == XS_FIELD_CUSTOM && (row->flags & XS_FIELD_ABSENT) && row->read) {
                size_t mark = xs_fields_key(f, row->key);
                int rc = row->read(f, NULL, row, out);
                if (rc)
                    return rc;
                xs_fields_pop(f, mark);
                continue;
            }
            if (row->flags & XS_FIELD_REQUIRED) {
                xs_fields_key(f, row->key);
                return xs_fields_fail(f, XS_EMISSING_FIELD, "is required");
            }
            put_default(row, out);
            continue;
        }
        size_t mark = xs_fields_key(f, row->key);
        int rc = read_value(f, item, row, out);
        if (rc)
            return rc;
        xs_fields_pop(f, mark);
    }
    return 0;
}

int xs_fields_read(xs_fields_t *f, const void *obj, const xs_field_table_t *t, void *out)
{
    int rc = xs_fields_object(f, obj);
    if (!rc)
        rc = xs_fields_check_keys(f, obj, t);
    if (!rc)
        rc = xs_fields_read_rows(f, obj, t->rows, t->n, out);
    return rc;
}
