/*
 * PNG previews through libpng: 8-bit sRGB, written atomically (temp file, fsync, rename).
 *
 * xs_png_write_preview tone-maps linear RGB: multiply by 2^exposure, clamp to [0,1], apply
 * the sRGB transfer curve, quantise with rounding. Missing G/B (a one-channel image) gives
 * grey. Pixels outside the data window are black.
 *
 * xs_png_read loads an 8- or 16-bit PNG (grey, RGB, with or without alpha) into an image
 * with linear R, G, B float channels (sRGB curve undone), for `xsworker saliency`.
 */
#ifndef XS_PROTO_PNG_H
#define XS_PROTO_PNG_H

#include "proto/image.h"

/* r, g, b: channel indices in img (g, b may be -1 for a grey image). */
int xs_png_write_preview(const char *path, const xs_image_t *img, int r, int g, int b,
                         double exposure, xs_error_t *err);

/* A single channel as a false-colour heat map (0 = dark blue .. 1 = yellow/white),
 * values scaled by 1/max_value first (max_value <= 0: use the channel's maximum). */
/* The ramp approximates matplotlib's inferno: near-black (0, 0, 4), purple, red, orange, pale
 * yellow (252, 255, 164); lightness rises monotonically. NaN and negative values map to 0. */
int xs_png_write_heat(const char *path, const xs_image_t *img, int channel, double max_value,
                      xs_error_t *err);

/* Single channel as linear grey, values scaled by 1/max_value (<= 0: channel maximum). */
int xs_png_write_grey(const char *path, const xs_image_t *img, int channel, double max_value,
                      xs_error_t *err);

/* Also reads palette and 1/2/4-bit grey files; alpha and transparency are ignored, and the
 * samples are always taken as sRGB (gAMA/iCCP chunks are not consulted). Errors: negative
 * errno for a missing file, XS_EBAD_FILE for anything that is not a valid PNG, XS_ETOO_LARGE
 * over XS_IMAGE_MAX_FILE_PIXELS. */
int xs_png_read(const char *path, xs_image_t **out, xs_error_t *err);

/* The sRGB transfer function and its inverse, on [0,1]. */
double xs_srgb_encode(double linear);
double xs_srgb_decode(double encoded);

#endif
