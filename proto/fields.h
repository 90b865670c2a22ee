/*
 * The JSON field reader: each JSON object the farm reads (a scene's sections, a job, a batch's
 * generators, the daemon's request bodies) is described by one static table of rows, one row
 * per allowed key: its type, whether it is required, its default, its range and where in the
 * caller's struct the value goes (Redis 6.2 src/config.c, standardConfig, does the same for
 * its settings). The keys an object may have and the reads come from the same rows, so they
 * cannot drift apart, and every reader follows the same rules:
 *
 *   - keys starting with "_" or "comment" are notes for people and are skipped;
 *   - a key given twice is XS_EINVALID_FIELD, "is given more than once";
 *   - any other key not in the table is XS_EUNKNOWN_FIELD, "unknown field (expected one of:
 *     ...)", naming the key's full JSON path ("scene.media[0].density.valu");
 *   - a missing required key is XS_EMISSING_FIELD, "is required"; a missing optional one
 *     gets the row's default;
 *   - a value of the wrong type or out of range is XS_EINVALID_FIELD (XS_ETOO_LARGE for an
 *     integer above a size limit) with a message that says what it must be and what it got.
 *
 * Rules that span fields (a camera's up not parallel to its view, min_spp <= max_spp) stay as
 * code after the table is read; a row of type XS_FIELD_CUSTOM hands its value to a callback
 * (nested objects, arrays, files, values whose range comes from another field).
 *
 * The reader keeps the JSON path of the value being read in xs_fields_t, so errors name their
 * field without each caller building strings. Values are cJSON items, declared void * as in
 * scene.h so that this header needs no cJSON. Pure: no I/O, no allocation.
 */
#ifndef XS_PROTO_FIELDS_H
#define XS_PROTO_FIELDS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/error.h"
#include "proto/scene.h"

typedef enum xs_field_type {
    XS_FIELD_BOOL,   /* bool */
    XS_FIELD_INT,    /* int in imin..imax */
    XS_FIELD_U64,    /* uint64_t in imin..imax (a seed: at most 2^53 - 1, exact in a double) */
    XS_FIELD_DOUBLE, /* double, checked by num (and lo, hi for XS_NUM_RANGE) */
    XS_FIELD_VEC3,   /* xs_vec3_t from [x, y, z], each element checked by num */
    XS_FIELD_STRING, /* const char *, borrowed from the JSON document */
    XS_FIELD_ENUM,   /* int: the index of the string in names (vocab.h's lists) */
    XS_FIELD_CUSTOM, /* read by the row's callback */
} xs_field_type_t;

/* What a number must be. */
typedef enum xs_num_rule {
    XS_NUM_ANY,    /* any finite number */
    XS_NUM_NONNEG, /* finite, >= 0 */
    XS_NUM_POS,    /* finite, > 0 */
    XS_NUM_UNIT,   /* finite, in [0, 1] */
    XS_NUM_RANGE,  /* finite, in lo..hi, each end open or closed */
} xs_num_rule_t;

enum {
    XS_FIELD_REQUIRED = 1u << 0, /* absent is XS_EMISSING_FIELD */
    XS_FIELD_SIZE = 1u << 1,     /* an integer above imax is XS_ETOO_LARGE, not invalid */
    XS_FIELD_ABSENT = 1u << 2,   /* a custom row's callback runs when the key is absent too */
};

typedef struct xs_fields xs_fields_t;
typedef struct xs_field xs_field_t;

/* Reads item (NULL when absent and the row has XS_FIELD_ABSENT) into out, the caller's
 * struct (not the member: the callback may look at fields read before it). The path already
 * ends in the row's key. Returns 0 or the code it recorded with xs_fields_fail. */
typedef int (*xs_field_cb)(xs_fields_t *f, const void *item, const xs_field_t *row, void *out);

struct xs_field {
    const char *key;
    xs_field_type_t type;
    unsigned flags;
    size_t offset; /* of the member in the caller's struct */
    /* The default of an optional row (the member of the row's type). */
    union {
        bool b;
        long long i;
        double d;
        xs_vec3_t v;
        const char *s;
    } def;
    long long imin, imax;     /* XS_FIELD_INT, XS_FIELD_U64 */
    const char *ihint;        /* appended to the integer range in messages, e.g. " (at most ...)" */
    xs_num_rule_t num;        /* XS_FIELD_DOUBLE, XS_FIELD_VEC3 */
    double lo, hi;            /* XS_NUM_RANGE */
    bool lo_open, hi_open;    /* XS_NUM_RANGE */
    const char *const *names; /* XS_FIELD_ENUM: NULL-terminated */
    const char *kind;         /* XS_FIELD_ENUM: words the error, unknown KIND "x" */
    xs_field_cb read;         /* XS_FIELD_CUSTOM; NULL: the key is allowed, code reads it */
    const char *invalid;      /* replaces the type's message for a bad value, when set */
};

/* The rows of one JSON object. what completes "unknown field" ("for a sphere", or NULL);
 * expected replaces the "(expected one of: ...)" list, when set. */
typedef struct xs_field_table {
    const xs_field_t *rows;
    size_t n; /* at most 64 */
    const char *what;
    const char *expected;
} xs_field_table_t;

#define XS_FIELD_TABLE(rows_, what_)                                                               \
    {                                                                                              \
        .rows = (rows_), .n = sizeof(rows_) / sizeof((rows_)[0]), .what = (what_)                  \
    }

/* Row makers: XS_F_<TYPE>(key, struct type, member, flags, ...). */
#define XS_F_BOOL(k, T, m, fl, dflt)                                                               \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_BOOL, .flags = (fl), .offset = offsetof(T, m),                \
        .def.b = (dflt)                                                                            \
    }
#define XS_F_INT(k, T, m, fl, dflt, lo_, hi_)                                                      \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_INT, .flags = (fl), .offset = offsetof(T, m),                 \
        .def.i = (dflt), .imin = (lo_), .imax = (hi_)                                              \
    }
#define XS_F_U64(k, T, m, fl, dflt, lo_, hi_)                                                      \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_U64, .flags = (fl), .offset = offsetof(T, m),                 \
        .def.i = (dflt), .imin = (lo_), .imax = (hi_)                                              \
    }
#define XS_F_NUM(k, T, m, fl, dflt, rule)                                                          \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_DOUBLE, .flags = (fl), .offset = offsetof(T, m),              \
        .def.d = (dflt), .num = (rule)                                                             \
    }
#define XS_F_RANGE(k, T, m, fl, dflt, lo_, lo_open_, hi_, hi_open_)                                \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_DOUBLE, .flags = (fl), .offset = offsetof(T, m),              \
        .def.d = (dflt), .num = XS_NUM_RANGE, .lo = (lo_), .lo_open = (lo_open_), .hi = (hi_),     \
        .hi_open = (hi_open_)                                                                      \
    }
#define XS_F_VEC3(k, T, m, fl, dx, dy, dz, rule)                                                   \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_VEC3, .flags = (fl), .offset = offsetof(T, m),                \
        .def.v = {(dx), (dy), (dz)}, .num = (rule)                                                 \
    }
#define XS_F_STRING(k, T, m, fl)                                                                   \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_STRING, .flags = (fl), .offset = offsetof(T, m)               \
    }
#define XS_F_ENUM(k, T, m, fl, dflt, names_, kind_)                                                \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_ENUM, .flags = (fl), .offset = offsetof(T, m),                \
        .def.i = (dflt), .names = (names_), .kind = (kind_)                                        \
    }
#define XS_F_CUSTOM(k, fl, cb)                                                                     \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_CUSTOM, .flags = (fl), .read = (cb)                           \
    }
/* A custom row whose callback writes the member m (at out + row->offset). */
#define XS_F_MEMBER(k, T, m, fl, cb)                                                               \
    {                                                                                              \
        .key = (k), .type = XS_FIELD_CUSTOM, .flags = (fl), .offset = offsetof(T, m), .read = (cb) \
    }

/* The reader's state: where errors go and the JSON path of the value being read. */
struct xs_fields {
    xs_error_t *err;
    void *ctx; /* the caller's, for custom callbacks */
    char path[512];
    size_t len;
};

/* Starts a reader whose paths begin with prefix ("" or NULL at the document's top). */
void xs_fields_init(xs_fields_t *f, xs_error_t *err, const char *prefix, void *ctx);

/* The path: push a key (".key", or "key" at the top) or an index ("[i]"); each returns the
 * previous length for xs_fields_pop. A path too long for the buffer is cut short. */
size_t xs_fields_key(xs_fields_t *f, const char *key);
size_t xs_fields_index(xs_fields_t *f, size_t i);
void xs_fields_pop(xs_fields_t *f, size_t mark);
/* In a callback of row: points the path at the key beside it ("quad.edge_v" -> "quad.edge_u"),
 * for an error about a field read before. */
void xs_fields_sibling(xs_fields_t *f, const xs_field_t *row, const char *key);

/* Records an error at the current path (no field at the top); returns code. */
int xs_fields_fail(xs_fields_t *f, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Is the key a note ("_..." or "comment...")? Notes are skipped by every reader. */
bool xs_fields_is_note(const char *key);

/* The whole object: must be an object, keys checked, then each row read in table order. */
int xs_fields_read(xs_fields_t *f, const void *obj, const xs_field_table_t *t, void *out);
/* Refuses note-less unknown keys and keys given twice. */
int xs_fields_check_keys(xs_fields_t *f, const void *obj, const xs_field_table_t *t);
/* Reads rows[0..n) of a table from obj into out (no key check): for code that reads a type
 * first and then picks the table, or checks something between two rows. */
int xs_fields_read_rows(xs_fields_t *f, const void *obj, const xs_field_t *rows, size_t n,
                        void *out);

/* Checks that the value at the current path is an object: "must be an object, got X". */
int xs_fields_object(xs_fields_t *f, const void *item);

/* The value readers the rows use, for custom callbacks; item is at the current path. */
int xs_fields_number(xs_fields_t *f, const void *item, const xs_field_t *row, double *out);
int xs_fields_int(xs_fields_t *f, const void *item, long long min, long long max, bool size,
                  const char *hint, long long *out);
int xs_fields_vec3(xs_fields_t *f, const void *item, xs_num_rule_t rule, xs_vec3_t *out);
int xs_fields_string(xs_fields_t *f, const void *item, const char **out);
int xs_fields_enum(xs_fields_t *f, const void *item, const char *const names[], const char *kind,
                   int *out);

/* For messages: a number as the readers print it (integers without exponent). */
const char *xs_fields_fmt_num(char buf[48], double v);

#endif
