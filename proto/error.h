/*
 * xsfarm error codes, shared by every module and by the wire protocol.
 *
 * Fallible functions return 0 or a negative code. POSIX and libuv errors pass through as
 * negative errno values; xsfarm's own codes live below XS_ERR_BASE so they never collide
 * with errno. One X-macro table gives each code its name, its default message and the
 * HTTP status the daemon answers with, so the three can never drift apart.
 *
 * Where a caller needs to know *which* field or byte was wrong, functions also take an
 * optional xs_error_t, filled with the code, the field path and a sentence a user can act
 * on ("media[0].sigma_s[1]: must be finite and >= 0").
 */
#ifndef XS_PROTO_ERROR_H
#define XS_PROTO_ERROR_H

#include <stddef.h>

#define XS_ERR_BASE (-20000)

/* XX(name, offset, wire code, http status, default message) */
#define XS_ERR_MAP(XX)                                                                             \
    XX(INVALID_FIELD, 1, "invalid_field", 400, "a field has an invalid value")                     \
    XX(MISSING_FIELD, 2, "missing_field", 400, "a required field is missing")                      \
    XX(UNKNOWN_FIELD, 3, "unknown_field", 400, "an unknown field was given")                       \
    XX(BAD_JSON, 4, "bad_json", 400, "the body is not valid JSON")                                 \
    XX(BAD_PATH, 5, "bad_path", 400, "a path leaves the allowed folder")                           \
    XX(BAD_FILE, 6, "bad_file", 400, "a file is missing, unreadable or corrupt")                   \
    XX(TOO_LARGE, 7, "too_large", 413, "a size limit was exceeded")                                \
    XX(UNSUPPORTED, 8, "unsupported", 400, "the feature is not supported")                         \
    XX(NOMEM, 9, "no_memory", 500, "out of memory")                                                \
    XX(IO, 10, "io_error", 500, "an input/output operation failed")                                \
    XX(EXR, 11, "exr_error", 500, "an OpenEXR operation failed")                                   \
    XX(EMBREE, 12, "embree_error", 500, "an Embree operation failed")                              \
    XX(USAGE, 13, "usage", 400, "bad command-line usage")                                          \
    XX(NOT_FOUND, 14, "not_found", 404, "no such object")                                          \
    XX(CONFLICT, 15, "conflict", 409, "the request conflicts with the object's state")             \
    XX(INTERNAL, 16, "internal", 500, "internal error")                                            \
    XX(QUEUE_FULL, 17, "queue_full", 429, "the queue is full")                                     \
    XX(SHUTTING_DOWN, 18, "shutting_down", 503, "the daemon is shutting down")                     \
    XX(UNAUTHORIZED, 19, "unauthorized", 401, "a valid bearer token is required")                  \
    XX(METHOD, 20, "method_not_allowed", 405, "method not allowed")                                \
    XX(TIMEOUT, 21, "timeout", 504, "an operation did not finish in time")

enum {
#define XS_ERR_ENUM(name, off, wire, http, msg) XS_E##name = XS_ERR_BASE - (off),
    XS_ERR_MAP(XS_ERR_ENUM)
#undef XS_ERR_ENUM
};

#define XS_ERROR_FIELD_MAX 128
#define XS_ERROR_MESSAGE_MAX 512

/* A detailed error. Zero-initialise it; the first xs_error_set wins (later calls with an
 * error already set are ignored), so the innermost, most precise cause is what survives. */
typedef struct xs_error {
    int code;
    char field[XS_ERROR_FIELD_MAX];
    char message[XS_ERROR_MESSAGE_MAX];
} xs_error_t;

/* Name of a code ("invalid_field"), or "errno" style name for negative errno values. */
const char *xs_err_name(int code);
/* Default human message for a code (strerror for negative errno). */
const char *xs_strerror(int code);
/* HTTP status that fits the code (500 for errno values). */
int xs_err_http_status(int code);

/* Records code, field (may be NULL) and a printf-style message; returns code so callers can
 * write `return xs_error_set(err, XS_EINVALID_FIELD, "film.width", "must be 1..%d", max);`.
 * err may be NULL. The stored message is prefixed with "field: " when field is given. */
int xs_error_set(xs_error_t *err, int code, const char *field, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* Forgets any recorded error. */
void xs_error_clear(xs_error_t *err);

#endif
