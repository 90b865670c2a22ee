/*
 * Error codes and detailed errors for every xsfarm module.
 *
 * The names, messages and HTTP statuses all come from XS_ERR_MAP in error.h, so adding a code
 * there is the only edit a new error needs. Codes outside the table that are negative are
 * taken to be negated errno values and described by the C library. xs_error_set keeps the
 * first error recorded in an xs_error_t: the innermost function that notices a problem knows
 * the most precise field, and callers further out only pass its code along.
 */
#include "proto/error.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* One row of the table, expanded from XS_ERR_MAP. */
typedef struct err_row {
    int code;
    const char *name;
    int http;
    const char *message;
} err_row_t;

static const err_row_t err_rows[] = {
#define XS_ERR_ROW(name, off, wire, http, msg) {XS_E##name, wire, http, msg},
    XS_ERR_MAP(XS_ERR_ROW)
#undef XS_ERR_ROW
};

/* The table row for one of our own codes, or NULL for anything else (0, errno, junk). */
static const err_row_t *err_find(int code)
{
    for (size_t i = 0; i < sizeof err_rows / sizeof err_rows[0]; i++) {
        if (err_rows[i].code == code)
            return &err_rows[i];
    }
    return NULL;
}

const char *xs_err_name(int code)
{
    const err_row_t *row = err_find(code);
    if (row)
        return row->name;
    if (code == 0)
        return "ok";
    if (code < 0) {
        /* glibc knows the symbolic name ("ENOENT") of every errno value it defines. */
        const char *name = strerrorname_np(-code);
        return name ? name : "errno";
    }
    return "unknown";
}

const char *xs_strerror(int code)
{
    const err_row_t *row = err_find(code);
    if (row)
        return row->message;
    if (code == 0)
        return "success";
    if (code < 0) {
        /* strerrordesc_np never writes a shared buffer, unlike strerror, so it is thread
         * safe; it returns NULL for values it does not know. */
        const char *desc = strerrordesc_np(-code);
        return desc ? desc : "unknown system error";
    }
    return "unknown error";
}

int xs_err_http_status(int code)
{
    const err_row_t *row = err_find(code);
    if (row)
        return row->http;
    return code == 0 ? 200 : 500;
}

int xs_error_set(xs_error_t *err, int code, const char *field, const char *fmt, ...)
{
    if (!err || err->code != 0)
        return code;

    err->code = code;
    err->field[0] = '\0';
    if (field)
        snprintf(err->field, sizeof err->field, "%s", field);

    /* The message repeats the whole field path, not the possibly truncated copy, so a user
     * reading only the message still sees where the problem is. */
    size_t used = 0;
    err->message[0] = '\0';
    if (field && field[0]) {
        int n = snprintf(err->message, sizeof err->message, "%s: ", field);
        used = n < 0 ? 0 : (size_t)n;
        if (used >= sizeof err->message)
            used = sizeof err->message - 1;
    }
    if (fmt) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->message + used, sizeof err->message - used, fmt, ap);
        va_end(ap);
    } else {
        snprintf(err->message + used, sizeof err->message - used, "%s", xs_strerror(code));
    }
    return code;
}

void xs_error_clear(xs_error_t *err)
{
    if (!err)
        return;
    memset(err, 0, sizeof *err);
}
