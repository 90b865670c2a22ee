/*
 * Unit tests for proto/error.c: the X-macro table's names, messages and HTTP statuses,
 * errno pass-through, and xs_error_set's first-wins, prefixing and truncation rules.
 */
#include <errno.h>
#include <string.h>

#include "proto/error.h"
#include "tests/unit/xs_test.h"

/* Every code in the table has its own name, message and status, and codes do not collide
 * with each other or with errno values. */
static void test_table(void)
{
    struct row {
        int code;
        const char *wire;
        int http;
        const char *msg;
    } rows[] = {
#define ROW(name, off, wire, http, msg) {XS_E##name, wire, http, msg},
        XS_ERR_MAP(ROW)
#undef ROW
    };
    size_t n = sizeof rows / sizeof rows[0];
    XS_CHECK(n >= 16); /* the table grows; offsets must stay unique and dense */
    for (size_t i = 0; i < n; i++)
        XS_CHECK_INT(rows[i].code, XS_ERR_BASE - (int)(i + 1));
    for (size_t i = 0; i < n; i++) {
        XS_CHECK(rows[i].code < XS_ERR_BASE);
        XS_CHECK_STR(xs_err_name(rows[i].code), rows[i].wire);
        XS_CHECK_STR(xs_strerror(rows[i].code), rows[i].msg);
        XS_CHECK_INT(xs_err_http_status(rows[i].code), rows[i].http);
        for (size_t j = i + 1; j < n; j++) {
            XS_CHECK(rows[i].code != rows[j].code);
            XS_CHECK(strcmp(rows[i].wire, rows[j].wire) != 0);
        }
    }
    XS_CHECK_INT(XS_EINVALID_FIELD, XS_ERR_BASE - 1);
    XS_CHECK_STR(xs_err_name(XS_EINVALID_FIELD), "invalid_field");
    XS_CHECK_STR(xs_err_name(XS_ETOO_LARGE), "too_large");
    XS_CHECK_INT(xs_err_http_status(XS_ETOO_LARGE), 413);
    XS_CHECK_INT(xs_err_http_status(XS_ENOT_FOUND), 404);
    XS_CHECK_INT(xs_err_http_status(XS_ECONFLICT), 409);
    XS_CHECK_INT(xs_err_http_status(XS_EINTERNAL), 500);
    XS_CHECK_STR(xs_strerror(XS_EBAD_JSON), "the body is not valid JSON");
}

/* Negative errno values are described by the C library and map to HTTP 500. */
static void test_errno(void)
{
    XS_CHECK_STR(xs_err_name(-ENOENT), "ENOENT");
    XS_CHECK_STR(xs_err_name(-EACCES), "EACCES");
    XS_CHECK_STR(xs_strerror(-ENOENT), strerror(ENOENT));
    XS_CHECK_STR(xs_strerror(-ENOENT), "No such file or directory");
    XS_CHECK_INT(xs_err_http_status(-ENOENT), 500);
    XS_CHECK_INT(xs_err_http_status(-EPIPE), 500);

    /* Values that are neither ours nor errno still give a printable answer. */
    XS_CHECK(xs_err_name(-99999) != NULL);
    XS_CHECK(xs_strerror(-99999) != NULL);
    XS_CHECK(xs_strerror(12345) != NULL);
    XS_CHECK_STR(xs_err_name(0), "ok");
    XS_CHECK_STR(xs_strerror(0), "success");
    XS_CHECK_INT(xs_err_http_status(0), 200);
}

static void test_set_prefix(void)
{
    xs_error_t err = {0};
    int rc = xs_error_set(&err, XS_EINVALID_FIELD, "film.width", "must be 1..%d", 16384);
    XS_CHECK_INT(rc, XS_EINVALID_FIELD);
    XS_CHECK_INT(err.code, XS_EINVALID_FIELD);
    XS_CHECK_STR(err.field, "film.width");
    XS_CHECK_STR(err.message, "film.width: must be 1..16384");

    /* Without a field there is no prefix. */
    xs_error_clear(&err);
    XS_CHECK_INT(err.code, 0);
    XS_CHECK_STR(err.field, "");
    XS_CHECK_STR(err.message, "");
    xs_error_set(&err, XS_EBAD_JSON, NULL, "invalid JSON at line %d, column %d", 3, 7);
    XS_CHECK_STR(err.field, "");
    XS_CHECK_STR(err.message, "invalid JSON at line 3, column 7");

    /* A NULL format falls back to the code's default message. */
    xs_error_clear(&err);
    xs_error_set(&err, XS_ENOT_FOUND, "jobs.42", NULL);
    XS_CHECK_STR(err.message, "jobs.42: no such object");
}

/* The first error wins; later ones are ignored until the error is cleared. */
static void test_first_wins(void)
{
    xs_error_t err = {0};
    xs_error_set(&err, XS_EBAD_PATH, "shapes[2].file", "inner cause");
    int rc = xs_error_set(&err, XS_EINVALID_FIELD, "shapes", "outer cause");
    XS_CHECK_INT(rc, XS_EINVALID_FIELD); /* the caller's code is still returned */
    XS_CHECK_INT(err.code, XS_EBAD_PATH);
    XS_CHECK_STR(err.field, "shapes[2].file");
    XS_CHECK_STR(err.message, "shapes[2].file: inner cause");

    xs_error_clear(&err);
    xs_error_set(&err, XS_EINVALID_FIELD, "shapes", "outer cause");
    XS_CHECK_INT(err.code, XS_EINVALID_FIELD);
    XS_CHECK_STR(err.message, "shapes: outer cause");
}

/* A NULL error is allowed everywhere. */
static void test_null_error(void)
{
    XS_CHECK_INT(xs_error_set(NULL, XS_EIO, "x", "y %d", 1), XS_EIO);
    xs_error_clear(NULL);
}

/* Over-long fields and messages are cut, terminated, and never overflow. */
static void test_truncation(void)
{
    char longfield[600], longmsg[2000];
    memset(longfield, 'f', sizeof longfield - 1);
    longfield[sizeof longfield - 1] = '\0';
    memset(longmsg, 'm', sizeof longmsg - 1);
    longmsg[sizeof longmsg - 1] = '\0';

    xs_error_t err = {0};
    xs_error_set(&err, XS_EINVALID_FIELD, longfield, "%s", longmsg);
    XS_CHECK_INT(strlen(err.field), XS_ERROR_FIELD_MAX - 1);
    XS_CHECK_INT(strlen(err.message), XS_ERROR_MESSAGE_MAX - 1);
    XS_CHECK(strncmp(err.message, longfield, 100) == 0);

    xs_error_clear(&err);
    xs_error_set(&err, XS_EINVALID_FIELD, "short", "%s", longmsg);
    XS_CHECK_INT(strlen(err.message), XS_ERROR_MESSAGE_MAX - 1);
    XS_CHECK(strncmp(err.message, "short: mmm", 10) == 0);
}

int main(void)
{
    XS_RUN(test_table);
    XS_RUN(test_errno);
    XS_RUN(test_set_prefix);
    XS_RUN(test_first_wins);
    XS_RUN(test_null_error);
    XS_RUN(test_truncation);
    return xs_test_finish();
}
