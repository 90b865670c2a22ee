/*
 * The in-memory float image shared by the renderer, the EXR and PNG modules and the stitcher.
 *
 * An xs_image_t is one heap block holding the windows, the channel names and the attribute
 * table; each channel's pixels are a separate zero-filled array over the data window. The
 * invariants kept here, and relied on by every reader of the struct, are: the windows satisfy
 * 1 <= width, height <= XS_IMAGE_MAX_DIM and 0 <= x0 < x1 <= width (same for y); channel names
 * are unique, non-empty and shorter than XS_IMAGE_NAME_MAX; every data[c] for c < n_channels
 * holds xs_image_pixels() floats; attribute names are unique and each string attribute owns
 * its value.
 */
#include "proto/image.h"

#include <assert.h>
#include <stdlib.h>
#include <string.h>

/* A name is usable as a channel or attribute name: non-empty and fits the fixed buffers. */
static int check_name(const char *name)
{
    if (!name || !name[0])
        return XS_EINVALID_FIELD;
    if (strlen(name) >= XS_IMAGE_NAME_MAX)
        return XS_ETOO_LARGE;
    return 0;
}

int xs_image_new(int width, int height, int x0, int y0, int x1, int y1, xs_image_t **out)
{
    assert(out);
    *out = NULL;
    if (width < 1 || width > XS_IMAGE_MAX_DIM || height < 1 || height > XS_IMAGE_MAX_DIM)
        return XS_EINVALID_FIELD;
    if (x0 < 0 || x0 >= x1 || x1 > width || y0 < 0 || y0 >= y1 || y1 > height)
        return XS_EINVALID_FIELD;

    xs_image_t *img = calloc(1, sizeof(*img));
    if (!img)
        return XS_ENOMEM;
    img->width = width;
    img->height = height;
    img->x0 = x0;
    img->y0 = y0;
    img->x1 = x1;
    img->y1 = y1;
    *out = img;
    return 0;
}

void xs_image_free(xs_image_t *img)
{
    if (!img)
        return;
    for (int c = 0; c < img->n_channels; c++)
        free(img->data[c]);
    for (int a = 0; a < img->n_attrs; a++)
        free(img->attrs[a].s);
    free(img);
}

int xs_image_add_channel(xs_image_t *img, const char *name)
{
    int rc = check_name(name);
    if (rc < 0)
        return rc;
    if (xs_image_channel(img, name) >= 0)
        return XS_EINVALID_FIELD;
    if (img->n_channels >= XS_IMAGE_MAX_CHANNELS)
        return XS_ETOO_LARGE;

    float *data = calloc(xs_image_pixels(img), sizeof(float));
    if (!data)
        return XS_ENOMEM;
    int c = img->n_channels++;
    strcpy(img->names[c], name);
    img->data[c] = data;
    return c;
}

int xs_image_channel(const xs_image_t *img, const char *name)
{
    if (!name)
        return -1;
    for (int c = 0; c < img->n_channels; c++) {
        if (strcmp(img->names[c], name) == 0)
            return c;
    }
    return -1;
}

const xs_image_attr_t *xs_image_get_attr(const xs_image_t *img, const char *name)
{
    if (!name)
        return NULL;
    for (int a = 0; a < img->n_attrs; a++) {
        if (strcmp(img->attrs[a].name, name) == 0)
            return &img->attrs[a];
    }
    return NULL;
}

/* The slot an attribute called name goes into: its current slot, or a fresh one at the end.
 * A fresh slot is only claimed (n_attrs bumped) by the caller once nothing can fail. */
static int attr_slot(xs_image_t *img, const char *name, xs_image_attr_t **slot, int *fresh)
{
    int rc = check_name(name);
    if (rc < 0)
        return rc;
    const xs_image_attr_t *found = xs_image_get_attr(img, name);
    if (found) {
        *slot = &img->attrs[found - img->attrs];
        *fresh = 0;
        return 0;
    }
    if (img->n_attrs >= XS_IMAGE_MAX_ATTRS)
        return XS_ETOO_LARGE;
    *slot = &img->attrs[img->n_attrs];
    *fresh = 1;
    return 0;
}

/* Overwrites *slot with a value of the given type, releasing any string it held. */
static void attr_store(xs_image_t *img, xs_image_attr_t *slot, int fresh, const char *name,
                       xs_attr_type_t type, char *s, double d, int64_t i)
{
    if (fresh) {
        memset(slot, 0, sizeof(*slot));
        strcpy(slot->name, name);
        img->n_attrs++;
    }
    free(slot->s);
    slot->type = type;
    slot->s = s;
    slot->d = d;
    slot->i = i;
}

int xs_image_set_attr_string(xs_image_t *img, const char *name, const char *value)
{
    if (!value)
        return XS_EINVALID_FIELD;
    xs_image_attr_t *slot;
    int fresh;
    int rc = attr_slot(img, name, &slot, &fresh);
    if (rc < 0)
        return rc;
    /* Copy first so that a failed allocation leaves any previous value in place. */
    char *copy = strdup(value);
    if (!copy)
        return XS_ENOMEM;
    attr_store(img, slot, fresh, name, XS_ATTR_STRING, copy, 0.0, 0);
    return 0;
}

int xs_image_set_attr_double(xs_image_t *img, const char *name, double value)
{
    xs_image_attr_t *slot;
    int fresh;
    int rc = attr_slot(img, name, &slot, &fresh);
    if (rc < 0)
        return rc;
    attr_store(img, slot, fresh, name, XS_ATTR_DOUBLE, NULL, value, 0);
    return 0;
}

int xs_image_set_attr_int(xs_image_t *img, const char *name, int64_t value)
{
    xs_image_attr_t *slot;
    int fresh;
    int rc = attr_slot(img, name, &slot, &fresh);
    if (rc < 0)
        return rc;
    attr_store(img, slot, fresh, name, XS_ATTR_INT, NULL, 0.0, value);
    return 0;
}
