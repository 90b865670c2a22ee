/*
 * proto/fields.c, the table-driven JSON field reader, on its own: the rules every reader of
 * the farm shares (notes skipped, a key given twice refused, an unknown key named by its full
 * path, required and default rows) and each row type's checks and messages. The readers
 * built on it are covered by test_fields_golden.
 */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/fields.h"

static int checks, failures;

#define EXPECT(cond)                                                                               \
    do {                                                                                           \
        checks++;                                                                                  \
        if (!(cond)) {                                                                             \
            failures++;                                                                            \
            fprintf(stderr, "%s:%d: %s\n", __FILE__, __LINE__, #cond);                             \
        }                                                                                          \
    } while (0)

typedef struct thing {
    int n;
    uint64_t seed;
    double x, g;
    xs_vec3_t v;
    const char *name;
    int kind;
    bool on;
    int custom_calls;
} thing_t;

static const char *const kinds[] = {"small", "large", NULL};

static int count_calls(xs_fields_t *f, const void *item, const xs_field_t *row, void *out)
{
    ((thing_t *)out)->custom_calls++;
    return 0;
}

static const xs_field_t rows[] = {
    XS_F_INT("n", thing_t, n, XS_FIELD_REQUIRED | XS_FIELD_SIZE, 0, 1, 10),
    XS_F_U64("seed", thing_t, seed, 0, 7, 0, 9007199254740991LL),
    XS_F_NUM("x", thing_t, x, 0, 0.25, XS_NUM_POS),
    XS_F_RANGE("g", thing_t, g, 0, 0, -1, true, 1, false),
    XS_F_VEC3("v", thing_t, v, 0, 1, 2, 3, XS_NUM_NONNEG),
    XS_F_STRING("name", thing_t, name, 0),
    XS_F_ENUM("kind", thing_t, kind, 0, 1, kinds, "thing kind"),
    XS_F_BOOL("on", thing_t, on, 0, true),
    XS_F_CUSTOM("extra", XS_FIELD_ABSENT, count_calls),
};
static const xs_field_table_t table = XS_FIELD_TABLE(rows, "for a thing");

/* The document of the last read, which t.name points into. */
static cJSON *doc;

/* Reads text at the path "things[2]"; returns the code, *t and err filled. */
static int read(const char *text, thing_t *t, xs_error_t *err)
{
    memset(t, 0, sizeof *t);
    memset(err, 0, sizeof *err);
    cJSON_Delete(doc);
    doc = cJSON_Parse(text);
    if (!doc) {
        fprintf(stderr, "bad test JSON: %s\n", text);
        exit(1);
    }
    xs_fields_t f;
    xs_fields_init(&f, err, "things[2]", NULL);
    return xs_fields_read(&f, doc, &table, t);
}

static void expect_error(const char *text, int code, const char *field, const char *message)
{
    thing_t t;
    xs_error_t err;
    int rc = read(text, &t, &err);
    checks++;
    if (rc != code || strcmp(err.field, field) || strcmp(err.message, message)) {
        failures++;
        fprintf(stderr, "for %s\n  wanted %s [%s] %s\n  got    %s [%s] %s\n", text,
                xs_err_name(code), field, message, xs_err_name(rc), err.field, err.message);
    }
}

int main(void)
{
    thing_t t;
    xs_error_t err;

    /* Defaults, and notes skipped wherever they stand. */
    EXPECT(read("{\"_a\": 1, \"n\": 3, \"comment\": \"x\", \"commentary\": [1], \"_\": {}}", &t,
                &err) == 0);
    EXPECT(t.n == 3 && t.seed == 7 && t.x == 0.25 && t.g == 0 && t.v.x == 1 && t.v.z == 3);
    EXPECT(t.name == NULL && t.kind == 1 && t.on && t.custom_calls == 1);

    EXPECT(read("{\"n\": 10, \"seed\": 9007199254740991, \"x\": 2, \"g\": 1, \"v\": [0, 0.5, 9], "
                "\"name\": \"a\", \"kind\": \"small\", \"on\": false, \"extra\": null}",
                &t, &err) == 0);
    EXPECT(t.n == 10 && t.seed == 9007199254740991ULL && t.x == 2 && t.g == 1 && t.v.y == 0.5);
    EXPECT(t.name && strcmp(t.name, "a") == 0 && t.kind == 0 && !t.on && t.custom_calls == 1);

    /* The rules. */
    expect_error("{\"n\": 1, \"bogus\": 1}", XS_EUNKNOWN_FIELD, "things[2].bogus",
                 "things[2].bogus: unknown field for a thing (expected one of: n, seed, x, g, v, "
                 "name, kind, on, extra)");
    expect_error("{\"n\": 1, \"Comment\": 1}", XS_EUNKNOWN_FIELD, "things[2].Comment",
                 "things[2].Comment: unknown field for a thing (expected one of: n, seed, x, g, v, "
                 "name, kind, on, extra)");
    expect_error("{\"n\": 1, \"x\": 1, \"n\": 2}", XS_EINVALID_FIELD, "things[2].n",
                 "things[2].n: is given more than once");
    expect_error("{\"x\": 1}", XS_EMISSING_FIELD, "things[2].n", "things[2].n: is required");
    expect_error("[1]", XS_EINVALID_FIELD, "things[2]",
                 "things[2]: must be an object, got an array");

    /* Each type's messages. */
    expect_error("{\"n\": 11}", XS_ETOO_LARGE, "things[2].n",
                 "things[2].n: must be an integer in 1..10, got 11");
    expect_error("{\"n\": 0.5}", XS_EINVALID_FIELD, "things[2].n",
                 "things[2].n: must be an integer in 1..10, got 0.5");
    expect_error("{\"n\": \"3\"}", XS_EINVALID_FIELD, "things[2].n",
                 "things[2].n: must be an integer in 1..10, got a string");
    expect_error("{\"n\": 1, \"seed\": -1}", XS_EINVALID_FIELD, "things[2].seed",
                 "things[2].seed: must be an integer in 0..9007199254740991, got -1");
    expect_error("{\"n\": 1, \"x\": 0}", XS_EINVALID_FIELD, "things[2].x",
                 "things[2].x: must be finite and > 0, got 0");
    expect_error("{\"n\": 1, \"g\": -1}", XS_EINVALID_FIELD, "things[2].g",
                 "things[2].g: must be finite and in (-1, 1], got -1");
    expect_error("{\"n\": 1, \"v\": [1, 2]}", XS_EINVALID_FIELD, "things[2].v",
                 "things[2].v: must be an array of 3 numbers, got 2 elements");
    expect_error("{\"n\": 1, \"v\": [1, -2, 3]}", XS_EINVALID_FIELD, "things[2].v[1]",
                 "things[2].v[1]: must be finite and >= 0, got -2");
    expect_error("{\"n\": 1, \"name\": 5}", XS_EINVALID_FIELD, "things[2].name",
                 "things[2].name: must be a string, got 5");
    expect_error("{\"n\": 1, \"kind\": \"huge\"}", XS_EINVALID_FIELD, "things[2].kind",
                 "things[2].kind: unknown thing kind \"huge\" (expected small, large)");
    expect_error("{\"n\": 1, \"on\": 1}", XS_EINVALID_FIELD, "things[2].on",
                 "things[2].on: must be true or false");

    /* Notes and the sibling of a row. */
    EXPECT(xs_fields_is_note("_") && xs_fields_is_note("comment") &&
           xs_fields_is_note("comment_1") && !xs_fields_is_note("Comment") &&
           !xs_fields_is_note("acomment") && !xs_fields_is_note(NULL));
    xs_fields_t f;
    xs_fields_init(&f, &err, "quad", NULL);
    xs_fields_key(&f, "edge_v");
    static const xs_field_t edge_v = {.key = "edge_v"};
    xs_fields_sibling(&f, &edge_v, "edge_u");
    EXPECT(strcmp(f.path, "quad.edge_u") == 0);

    cJSON_Delete(doc);
    printf("%d checks, %d failed\n", checks, failures);
    return failures ? 1 : 0;
}
