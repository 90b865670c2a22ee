/*
 * OpenEXR files through OpenEXR's C core API (openexr.h, library OpenEXRCore).
 * This module is the only place that sees exr_result_t; errors become XS_EEXR / errno with
 * the path and OpenEXR's message in xs_error_t.
 *
 * Writing: scanline file, ZIP compression, FLOAT pixels, every channel of the image, the
 * image's data window inside its display window, and its attributes as header attributes.
 * The write is atomic and durable (xs_atomic_*, fsutil.h): a temporary file, fsynced, renamed
 * over PATH, the folder fsynced, so a reader (or the stitcher after a crash) never sees a
 * half-written file.
 *
 * Reading: any scanline or tiled EXR with HALF/FLOAT/UINT channels; pixels become float.
 */
#ifndef XS_PROTO_EXR_H
#define XS_PROTO_EXR_H

#include "proto/image.h"

/* Write details: channels are sorted by name in the file (OpenEXR's rule) whatever their order
 * in img; names over 31 characters turn on OpenEXR's long-name flag. Attribute names that
 * OpenEXR reserves (channels, compression, dataWindow, displayWindow, lineOrder,
 * pixelAspectRatio, screenWindowCenter, screenWindowWidth, tiles, name, type, version,
 * chunkCount) are refused with XS_EINVALID_FIELD. A failed system call gives its negative
 * errno (-ENOENT for a missing directory, -ENOSPC...), any other failure XS_EEXR; err's
 * message names the path. Chunks are compressed on up to 8 threads. */
int xs_exr_write(const char *path, const xs_image_t *img, xs_error_t *err);

/* Reading refuses images whose decoded float data would exceed this multiple of the file's
 * size plus the slack: more than any OpenEXR compression can expand (an allocation bomb). */
#define XS_EXR_MAX_EXPANSION 1100u
#define XS_EXR_EXPANSION_SLACK (16u << 20)

/* Read details: the first part of a multi-part file; level (0, 0) of a mip- or rip-mapped
 * one. A display window that does not start at (0, 0) is moved there, with the data window.
 * Errors: a missing or unreadable file gives a negative errno, a directory XS_EBAD_FILE, a
 * damaged file XS_EEXR (or XS_EBAD_FILE for a header that parses but makes no sense), a data
 * window over XS_IMAGE_MAX_FILE_PIXELS, a display window side over XS_IMAGE_MAX_DIM or more
 * than XS_IMAGE_MAX_CHANNELS channels XS_ETOO_LARGE, deep data, subsampled channels or a
 * data window outside the display window XS_EUNSUPPORTED. DWAA/DWAB files fail with XS_EEXR
 * because OpenEXRCore 3.1 cannot decode them. Attributes of type string, int, double and
 * float (as XS_ATTR_DOUBLE) are kept, up to XS_IMAGE_MAX_ATTRS; OpenEXR's reserved ones and
 * all other types are skipped. */

/* Reads the whole file. *out is a new image (channels in file order). */
int xs_exr_read(const char *path, xs_image_t **out, xs_error_t *err);

#endif
