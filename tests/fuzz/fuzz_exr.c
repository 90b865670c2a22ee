/*
 * libFuzzer target for the EXR reader (proto/exr.c over OpenEXRCore): one input is one file.
 * xs_exr_read takes a path, so the input goes to a memory file first (fuzz_support.h).
 *
 * An accepted image is read back in full, so that a channel shorter than its data window or
 * a pixel the decoder never wrote shows up under the sanitizers, and its geometry is checked
 * against image.h's promises.
 */
#include <string.h>

#include "proto/error.h"
#include "proto/exr.h"
#include "proto/image.h"

#include "tests/fuzz/fuzz_support.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = fuzz_memfile(data, size);
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    int rc = xs_exr_read(path, &img, &err);
    if (rc < 0) {
        FUZZ_CHECK(img == NULL);
        return 0;
    }
    FUZZ_CHECK(rc == 0 && img != NULL);
    FUZZ_CHECK(img->width >= 1 && img->width <= XS_IMAGE_MAX_DIM);
    FUZZ_CHECK(img->height >= 1 && img->height <= XS_IMAGE_MAX_DIM);
    FUZZ_CHECK(0 <= img->x0 && img->x0 < img->x1 && img->x1 <= img->width);
    FUZZ_CHECK(0 <= img->y0 && img->y0 < img->y1 && img->y1 <= img->height);
    FUZZ_CHECK(img->n_channels >= 1 && img->n_channels <= XS_IMAGE_MAX_CHANNELS);
    size_t pixels = (size_t)(img->x1 - img->x0) * (size_t)(img->y1 - img->y0);
    /* Summing the bits (not the floats: NaN is a fine pixel) reads every value. */
    unsigned bits = 0;
    for (int c = 0; c < img->n_channels; c++) {
        FUZZ_CHECK(xs_image_channel(img, img->names[c]) == c);
        for (size_t i = 0; i < pixels; i++) {
            unsigned u;
            memcpy(&u, &img->data[c][i], sizeof u);
            bits += u;
        }
    }
    (void)bits;
    for (int a = 0; a < img->n_attrs; a++)
        FUZZ_CHECK(strnlen(img->attrs[a].name, XS_IMAGE_NAME_MAX) < XS_IMAGE_NAME_MAX);
    xs_image_free(img);
    return 0;
}
