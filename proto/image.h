/*
 * A float image with named channels: what the worker renders, what EXR files hold, what the
 * stitcher assembles. Channels are stored planar (one float array per channel) over the
 * data window [x0, x1) x [y0, y1) of a display window of width x height pixels, matching
 * OpenEXR's model so that a tile is just an image whose data window is the tile.
 *
 * Attributes are the header metadata we write (spp, mode, seconds, job id, scene hash...).
 * An xs_image_t owns its channel arrays, names and attributes; xs_image_free releases them.
 */
#ifndef XS_PROTO_IMAGE_H
#define XS_PROTO_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "proto/error.h"

#define XS_IMAGE_MAX_CHANNELS 32
#define XS_IMAGE_MAX_ATTRS 32
#define XS_IMAGE_NAME_MAX 64
/* Largest display window side xs_image_new accepts. */
#define XS_IMAGE_MAX_DIM 65536
/* Largest data window (in pixels) the EXR and PNG readers accept from a file; a corrupt or
 * hostile header cannot make them allocate more than this many floats per channel. */
#define XS_IMAGE_MAX_FILE_PIXELS ((size_t)1 << 28)

typedef enum xs_attr_type {
    XS_ATTR_STRING,
    XS_ATTR_DOUBLE,
    XS_ATTR_INT,
} xs_attr_type_t;

typedef struct xs_image_attr {
    char name[XS_IMAGE_NAME_MAX];
    xs_attr_type_t type;
    char *s;   /* XS_ATTR_STRING, owned */
    double d;  /* XS_ATTR_DOUBLE */
    int64_t i; /* XS_ATTR_INT; written to EXR as a 32-bit int when it fits, else as double */
} xs_image_attr_t;

typedef struct xs_image {
    int width, height;  /* display window */
    int x0, y0, x1, y1; /* data window, half-open; x0 < x1 <= width, y0 < y1 <= height */
    int n_channels;
    char names[XS_IMAGE_MAX_CHANNELS][XS_IMAGE_NAME_MAX];
    float *data[XS_IMAGE_MAX_CHANNELS]; /* each (x1-x0)*(y1-y0) floats, row-major from y0 */
    int n_attrs;
    xs_image_attr_t attrs[XS_IMAGE_MAX_ATTRS];
} xs_image_t;

/* Allocates an image with no channels over the given windows. */
int xs_image_new(int width, int height, int x0, int y0, int x1, int y1, xs_image_t **out);
void xs_image_free(xs_image_t *img);

/* Adds a zero-filled channel and returns its index (>= 0) or a negative code. Names must be
 * unique; OpenEXR orders channels by name on disk, we keep insertion order in memory. */
int xs_image_add_channel(xs_image_t *img, const char *name);
/* Index of a channel by name, or -1. */
int xs_image_channel(const xs_image_t *img, const char *name);
/* Pointer to pixel (x, y) of channel c, (x, y) in absolute display coordinates. */
static inline float *xs_image_at(xs_image_t *img, int c, int x, int y)
{
    return img->data[c] + (size_t)(y - img->y0) * (size_t)(img->x1 - img->x0) + (x - img->x0);
}
static inline size_t xs_image_pixels(const xs_image_t *img)
{
    return (size_t)(img->x1 - img->x0) * (size_t)(img->y1 - img->y0);
}

/* Sets (or replaces) a header attribute. */
int xs_image_set_attr_string(xs_image_t *img, const char *name, const char *value);
int xs_image_set_attr_double(xs_image_t *img, const char *name, double value);
int xs_image_set_attr_int(xs_image_t *img, const char *name, int64_t value);
/* Looks an attribute up; NULL if absent. */
const xs_image_attr_t *xs_image_get_attr(const xs_image_t *img, const char *name);

#endif
