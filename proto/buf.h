/*
 * A growable byte buffer: the one way proto/ builds text of unknown length (HTTP responses,
 * chunks, error bodies) without each caller doing its own realloc arithmetic.
 *
 * The invariant: whenever data is not NULL, data[len] is a NUL byte that len does not count,
 * so a buffer holding text can be handed to anything that wants a C string, while binary
 * contents (which may hold NULs of their own) are still described exactly by data and len.
 * A zero-initialised xs_buf_t (or XS_BUF_INIT) is a valid empty buffer. Every function that
 * can fail returns 0 or XS_ENOMEM and leaves the contents as they were on failure.
 */
#ifndef XS_PROTO_BUF_H
#define XS_PROTO_BUF_H

#include <stddef.h>

typedef struct xs_buf {
    char *data; /* NULL until something is appended; owned */
    size_t len; /* bytes used, not counting the terminating NUL */
    size_t cap; /* bytes allocated at data, including room for the NUL */
} xs_buf_t;

#define XS_BUF_INIT                                                                                \
    {                                                                                              \
        NULL, 0, 0                                                                                 \
    }

/* Makes b an empty buffer (does not free what it held: use xs_buf_free for that). */
void xs_buf_init(xs_buf_t *b);

/* Makes sure `extra` more bytes (plus the NUL) fit without another allocation. */
int xs_buf_reserve(xs_buf_t *b, size_t extra);

/* Appends len bytes (which may include NULs). */
int xs_buf_append(xs_buf_t *b, const void *data, size_t len);

/* Appends a C string without its NUL. */
int xs_buf_append_str(xs_buf_t *b, const char *s);

/* Appends printf-style formatted text. */
int xs_buf_printf(xs_buf_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Forgets the contents but keeps the allocation for reuse. */
void xs_buf_reset(xs_buf_t *b);

/* Hands the contents to the caller as a malloc'd, NUL-terminated string (an empty string for
 * an empty buffer) and leaves b empty. Returns NULL only when out of memory. */
char *xs_buf_steal(xs_buf_t *b);

/* Reads the whole file at path into a malloc'd, NUL-terminated buffer (*out, *len bytes
 * before the NUL): 0, a negative errno when the file cannot be opened or read, or XS_ENOMEM.
 * The caller frees *out. */
int xs_buf_read_file(const char *path, char **out, size_t *len);

/* Releases the memory and leaves b empty. Accepts NULL. */
void xs_buf_free(xs_buf_t *b);

#endif
