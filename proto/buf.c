/*
 * The growable byte buffer of buf.h. Capacity doubles (from a small first allocation), so
 * appending n bytes one at a time costs O(n) copies in total; every size computation checks
 * for overflow first, so a length near SIZE_MAX fails with XS_ENOMEM instead of wrapping
 * around to a small allocation that a later memcpy would overrun.
 */
#include "proto/buf.h"

#include <errno.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/error.h"

#define BUF_MIN_CAP 64

void xs_buf_init(xs_buf_t *b)
{
    b->data = NULL;
    b->len = 0;
    b->cap = 0;
}

int xs_buf_reserve(xs_buf_t *b, size_t extra)
{
    if (extra > SIZE_MAX - 1 - b->len)
        return XS_ENOMEM;
    size_t need = b->len + extra + 1;
    if (need <= b->cap)
        return 0;
    size_t cap = b->cap ? b->cap : BUF_MIN_CAP;
    while (cap < need)
        cap = cap > SIZE_MAX / 2 ? need : cap * 2;
    char *data = realloc(b->data, cap);
    if (!data)
        return XS_ENOMEM;
    b->data = data;
    b->cap = cap;
    return 0;
}

int xs_buf_append(xs_buf_t *b, const void *data, size_t len)
{
    int rc = xs_buf_reserve(b, len);
    if (rc)
        return rc;
    if (len)
        memcpy(b->data + b->len, data, len);
    b->len += len;
    b->data[b->len] = '\0';
    return 0;
}

int xs_buf_append_str(xs_buf_t *b, const char *s)
{
    return xs_buf_append(b, s, strlen(s));
}

int xs_buf_printf(xs_buf_t *b, const char *fmt, ...)
{
    /* First try in whatever room is left; only a message that does not fit costs a second
     * formatting pass after growing. */
    char dummy[1];
    size_t room = b->cap > b->len ? b->cap - b->len : 0;
    char *at = room ? b->data + b->len : dummy;
    if (!room)
        room = sizeof dummy;

    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(at, room, fmt, ap);
    va_end(ap);
    if (n < 0) {
        if (b->data)
            b->data[b->len] = '\0';
        return XS_EINTERNAL; /* a bad format or wide character: a bug in the caller */
    }
    if ((size_t)n < room && at != dummy) {
        b->len += (size_t)n;
        return 0;
    }
    int rc = xs_buf_reserve(b, (size_t)n);
    if (rc) {
        if (b->data)
            b->data[b->len] = '\0'; /* undo the partial write of the first attempt */
        return rc;
    }
    va_start(ap, fmt);
    vsnprintf(b->data + b->len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    b->len += (size_t)n;
    return 0;
}

void xs_buf_reset(xs_buf_t *b)
{
    b->len = 0;
    if (b->data)
        b->data[0] = '\0';
}

int xs_buf_read_file(const char *path, char **out, size_t *len)
{
    *out = NULL;
    *len = 0;
    FILE *f = fopen(path, "rb");
    if (!f)
        return -errno;
    xs_buf_t b = XS_BUF_INIT;
    char chunk[65536];
    size_t n;
    int rc = 0;
    while (!rc && (n = fread(chunk, 1, sizeof chunk, f)) > 0)
        rc = xs_buf_append(&b, chunk, n);
    if (!rc && ferror(f))
        rc = -EIO;
    fclose(f);
    if (rc) {
        xs_buf_free(&b);
        return rc;
    }
    *len = b.len;
    *out = xs_buf_steal(&b);
    return *out ? 0 : XS_ENOMEM;
}

char *xs_buf_steal(xs_buf_t *b)
{
    char *s = b->data;
    if (!s) {
        s = malloc(1);
        if (s)
            s[0] = '\0';
        return s;
    }
    xs_buf_init(b);
    return s;
}

void xs_buf_free(xs_buf_t *b)
{
    if (!b)
        return;
    free(b->data);
    xs_buf_init(b);
}
