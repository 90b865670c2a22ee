/*
 * 8-bit PNG previews of xs_image_t, and PNG input, through libpng.
 *
 * The worker writes a tone-mapped preview (and heat maps of sample counts or error) next to
 * each EXR for the web UI; `xsworker saliency` reads PNGs back as linear RGB. Writes are
 * atomic and durable like EXR writes (xs_atomic_*, fsutil.h): a temporary file, fsync, rename
 * over PATH, fsync the directory, and the temporary file is removed on any failure.
 *
 * libpng reports errors by longjmp. Each function that calls setjmp here touches, after the
 * setjmp, only objects that are not local to it (the caller's state struct, reached through
 * a pointer that never changes) or locals it never modifies, so nothing is indeterminate
 * after the jump and every resource is released by the caller, which libpng cannot skip.
 */
#include "proto/png.h"
#include "proto/fsutil.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* proto/ is on the include path ahead of libpng's own directory, so <png.h> would be this
 * module's header: name libpng's by its directory. */
#include <libpng16/png.h>

double xs_srgb_encode(double linear)
{
    if (!(linear > 0.0)) /* also NaN */
        return 0.0;
    if (linear >= 1.0)
        return 1.0;
    if (linear <= 0.0031308)
        return 12.92 * linear;
    return 1.055 * pow(linear, 1.0 / 2.4) - 0.055;
}

double xs_srgb_decode(double encoded)
{
    if (!(encoded > 0.0))
        return 0.0;
    if (encoded >= 1.0)
        return 1.0;
    if (encoded <= 0.04045)
        return encoded / 12.92;
    return pow((encoded + 0.055) / 1.055, 2.4);
}

/* [0, 1] to 0..255, rounding to nearest; anything else (NaN included) is clamped. */
static uint8_t quantise(double v)
{
    if (!(v > 0.0))
        return 0;
    if (v >= 1.0)
        return 255;
    return (uint8_t)(v * 255.0 + 0.5);
}

/* Inferno, matplotlib's perceptually uniform map, sampled in sRGB at eleven evenly spaced
 * points; between them we interpolate linearly, which keeps lightness monotonic. */
static const uint8_t heat_ramp[11][3] = {
    {0, 0, 4},     {22, 11, 57},   {66, 10, 104},  {106, 23, 110}, {147, 38, 103},  {188, 55, 84},
    {221, 81, 58}, {243, 120, 25}, {252, 165, 10}, {246, 215, 70}, {252, 255, 164},
};

static void heat_color(double t, uint8_t rgb[3])
{
    if (!(t > 0.0))
        t = 0.0;
    if (t > 1.0)
        t = 1.0;
    double at = t * 10.0;
    int k = (int)at;
    if (k > 9)
        k = 9;
    double f = at - k;
    for (int c = 0; c < 3; c++)
        rgb[c] = (uint8_t)(heat_ramp[k][c] + f * (heat_ramp[k + 1][c] - heat_ramp[k][c]) + 0.5);
}

/* ---- Writing ---------------------------------------------------------------------------- */

/* Produces output row y (width * channels bytes) of a PNG being written. */
typedef void (*png_row_fn)(const void *ctx, int y, uint8_t *row);

typedef struct png_job {
    int width, height;
    int channels; /* 1 (grey) or 3 (RGB) */
    int srgb;     /* tag the file as sRGB */
    png_row_fn fill;
    const void *ctx;
} png_job_t;

/* What libpng's error callback leaves for the code after the setjmp. */
typedef struct png_status {
    char msg[256];
} png_status_t;

static void on_png_error(png_structp png, png_const_charp msg)
{
    png_status_t *status = png_get_error_ptr(png);
    snprintf(status->msg, sizeof(status->msg), "%s", msg ? msg : "libpng error");
    png_longjmp(png, 1);
}

static void on_png_warning(png_structp png, png_const_charp msg)
{
    /* Warnings concern ancillary data we do not use; they are not worth a log line. */
    (void)png;
    (void)msg;
}

/* The writer's resources, owned by png_write_file so that a longjmp cannot leak them. */
typedef struct png_writer {
    png_structp png;
    png_infop info;
    uint8_t *row;
    png_status_t status;
} png_writer_t;

static int png_encode(png_writer_t *wr, FILE *fp, const png_job_t *job)
{
    wr->png =
        png_create_write_struct(PNG_LIBPNG_VER_STRING, &wr->status, on_png_error, on_png_warning);
    if (!wr->png)
        return XS_ENOMEM;
    wr->info = png_create_info_struct(wr->png);
    wr->row = malloc((size_t)job->width * (size_t)job->channels);
    if (!wr->info || !wr->row)
        return XS_ENOMEM;
    if (setjmp(png_jmpbuf(wr->png)))
        return XS_EIO;

    png_init_io(wr->png, fp);
    png_set_IHDR(wr->png, wr->info, (png_uint_32)job->width, (png_uint_32)job->height, 8,
                 job->channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    if (job->srgb)
        png_set_sRGB_gAMA_and_cHRM(wr->png, wr->info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(wr->png, wr->info);
    for (int y = 0; y < job->height; y++) {
        job->fill(job->ctx, y, wr->row);
        png_write_row(wr->png, wr->row);
    }
    png_write_end(wr->png, wr->info);
    return 0;
}

static int png_write_file(const char *path, const png_job_t *job, xs_error_t *err)
{
    xs_atomic_t out;
    int rc = xs_atomic_open(&out, path, 0644, err);
    if (rc < 0)
        return rc;
    /* libpng writes through stdio; the stream gets its own descriptor so that closing it
     * leaves out.fd to the commit. */
    int fd = dup(out.fd);
    FILE *fp = fd < 0 ? NULL : fdopen(fd, "wb");
    if (!fp) {
        rc = xs_errno_fail(err, out.tmp, "fdopen", errno);
        if (fd >= 0)
            close(fd);
        xs_atomic_abort(&out);
        return rc;
    }

    png_writer_t wr = {0};
    errno = 0;
    rc = png_encode(&wr, fp, job);
    if (rc < 0) {
        /* A failed fwrite inside libpng leaves errno; prefer it to libpng's "Write Error". */
        if (ferror(fp) && errno)
            rc = xs_errno_fail(err, out.tmp, wr.status.msg[0] ? wr.status.msg : "encoding", errno);
        else
            rc = xs_error_set(err, rc, NULL, "%s: %s", path,
                              wr.status.msg[0] ? wr.status.msg : xs_strerror(rc));
    }
    png_destroy_write_struct(&wr.png, &wr.info);
    free(wr.row);

    if (rc == 0 && fflush(fp) != 0)
        rc = xs_errno_fail(err, out.tmp, "write", errno);
    if (fclose(fp) != 0 && rc == 0)
        rc = xs_errno_fail(err, out.tmp, "close", errno);
    if (rc < 0) {
        xs_atomic_abort(&out);
        return rc;
    }
    return xs_atomic_commit(&out, err);
}

/* One channel, or three, of an image mapped to bytes, for the row functions. */
typedef struct png_src {
    const xs_image_t *img;
    int c[3];
    double scale;
} png_src_t;

/* Row y (inside the data window) of the k-th source channel. */
static const float *src_row(const png_src_t *s, int k, int y)
{
    const xs_image_t *img = s->img;
    return img->data[s->c[k]] + (size_t)(y - img->y0) * (size_t)(img->x1 - img->x0);
}

static int row_in_window(const xs_image_t *img, int y)
{
    return y >= img->y0 && y < img->y1;
}

static void preview_row(const void *ctx, int y, uint8_t *row)
{
    const png_src_t *s = ctx;
    const xs_image_t *img = s->img;
    const int channels = s->c[1] < 0 ? 1 : 3;
    memset(row, 0, (size_t)img->width * (size_t)channels);
    if (!row_in_window(img, y))
        return;
    for (int k = 0; k < channels; k++) {
        const float *src = src_row(s, k, y);
        for (int x = img->x0; x < img->x1; x++)
            row[x * channels + k] = quantise(xs_srgb_encode(src[x - img->x0] * s->scale));
    }
}

static void heat_row(const void *ctx, int y, uint8_t *row)
{
    const png_src_t *s = ctx;
    const xs_image_t *img = s->img;
    memset(row, 0, (size_t)img->width * 3);
    if (!row_in_window(img, y))
        return;
    const float *src = src_row(s, 0, y);
    for (int x = img->x0; x < img->x1; x++)
        heat_color(src[x - img->x0] * s->scale, row + 3 * x);
}

static void grey_row(const void *ctx, int y, uint8_t *row)
{
    const png_src_t *s = ctx;
    const xs_image_t *img = s->img;
    memset(row, 0, (size_t)img->width);
    if (!row_in_window(img, y))
        return;
    const float *src = src_row(s, 0, y);
    for (int x = img->x0; x < img->x1; x++)
        row[x] = quantise(src[x - img->x0] * s->scale);
}

static int check_channel(const xs_image_t *img, int c, const char *path, xs_error_t *err)
{
    if (c < 0 || c >= img->n_channels)
        return xs_error_set(err, XS_EINVALID_FIELD, NULL, "%s: no channel %d (image has %d)", path,
                            c, img->n_channels);
    return 0;
}

/* 1/max_value, or 1 over the channel's largest finite value when max_value <= 0; 0 when
 * there is nothing positive to scale by (the picture is then black). */
static double channel_scale(const xs_image_t *img, int c, double max_value)
{
    if (max_value > 0.0 && isfinite(max_value))
        return 1.0 / max_value;
    double top = 0.0;
    size_t n = xs_image_pixels(img);
    for (size_t k = 0; k < n; k++) {
        double v = img->data[c][k];
        if (isfinite(v) && v > top)
            top = v;
    }
    return top > 0.0 ? 1.0 / top : 0.0;
}

int xs_png_write_preview(const char *path, const xs_image_t *img, int r, int g, int b,
                         double exposure, xs_error_t *err)
{
    int rc = check_channel(img, r, path, err);
    if (rc == 0 && g >= 0)
        rc = check_channel(img, g, path, err);
    if (rc == 0 && b >= 0)
        rc = check_channel(img, b, path, err);
    if (rc < 0)
        return rc;
    if (!isfinite(exposure))
        return xs_error_set(err, XS_EINVALID_FIELD, NULL, "%s: exposure must be finite", path);
    /* Without both G and B the preview is R as grey. */
    int grey = g < 0 || b < 0;
    png_src_t src = {img, {r, grey ? -1 : g, grey ? -1 : b}, exp2(exposure)};
    png_job_t job = {img->width, img->height, grey ? 1 : 3, 1, preview_row, &src};
    return png_write_file(path, &job, err);
}

int xs_png_write_heat(const char *path, const xs_image_t *img, int channel, double max_value,
                      xs_error_t *err)
{
    int rc = check_channel(img, channel, path, err);
    if (rc < 0)
        return rc;
    png_src_t src = {img, {channel, -1, -1}, channel_scale(img, channel, max_value)};
    png_job_t job = {img->width, img->height, 3, 1, heat_row, &src};
    return png_write_file(path, &job, err);
}

int xs_png_write_grey(const char *path, const xs_image_t *img, int channel, double max_value,
                      xs_error_t *err)
{
    int rc = check_channel(img, channel, path, err);
    if (rc < 0)
        return rc;
    png_src_t src = {img, {channel, -1, -1}, channel_scale(img, channel, max_value)};
    png_job_t job = {img->width, img->height, 1, 0, grey_row, &src};
    return png_write_file(path, &job, err);
}

/* ---- Reading ---------------------------------------------------------------------------- */

/* The reader's resources, owned by xs_png_read so that a longjmp cannot leak them. */
typedef struct png_reader {
    FILE *fp;
    png_structp png;
    png_infop info;
    uint8_t *pixels;
    png_bytep *rows;
    xs_image_t *img;
    png_status_t status;
} png_reader_t;

static int png_decode(png_reader_t *rd, const char *path, xs_error_t *err)
{
    rd->png =
        png_create_read_struct(PNG_LIBPNG_VER_STRING, &rd->status, on_png_error, on_png_warning);
    if (!rd->png)
        return xs_error_set(err, XS_ENOMEM, NULL, "%s: out of memory", path);
    rd->info = png_create_info_struct(rd->png);
    if (!rd->info)
        return xs_error_set(err, XS_ENOMEM, NULL, "%s: out of memory", path);
    if (setjmp(png_jmpbuf(rd->png)))
        return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: %s", path, rd->status.msg);

    png_init_io(rd->png, rd->fp);
    png_set_sig_bytes(rd->png, 8);
    png_set_user_limits(rd->png, XS_IMAGE_MAX_DIM, XS_IMAGE_MAX_DIM);
    png_read_info(rd->png, rd->info);

    png_uint_32 w = 0, h = 0;
    int depth = 0, color = 0, interlace = 0;
    png_get_IHDR(rd->png, rd->info, &w, &h, &depth, &color, &interlace, NULL, NULL);
    if ((uint64_t)w * (uint64_t)h > XS_IMAGE_MAX_FILE_PIXELS)
        return xs_error_set(err, XS_ETOO_LARGE, NULL, "%s: %ux%u pixels exceed %zu", path,
                            (unsigned)w, (unsigned)h, XS_IMAGE_MAX_FILE_PIXELS);

    /* Whole bytes per sample; alpha, if any, is read and ignored. */
    if (color == PNG_COLOR_TYPE_PALETTE)
        png_set_palette_to_rgb(rd->png);
    if (color == PNG_COLOR_TYPE_GRAY && depth < 8)
        png_set_expand_gray_1_2_4_to_8(rd->png);
    png_set_interlace_handling(rd->png);
    png_read_update_info(rd->png, rd->info);

    int channels = png_get_channels(rd->png, rd->info);
    int bytes = png_get_bit_depth(rd->png, rd->info) == 16 ? 2 : 1;
    size_t rowbytes = png_get_rowbytes(rd->png, rd->info);
    if (channels < 1 || channels > 4 || rowbytes != (size_t)w * (size_t)channels * (size_t)bytes)
        return xs_error_set(err, XS_EUNSUPPORTED, NULL, "%s: unexpected PNG layout", path);

    int rc = xs_image_new((int)w, (int)h, 0, 0, (int)w, (int)h, &rd->img);
    for (int c = 0; rc >= 0 && c < 3; c++)
        rc = xs_image_add_channel(rd->img, c == 0 ? "R" : c == 1 ? "G" : "B");
    rd->pixels = malloc(rowbytes * h);
    rd->rows = malloc(sizeof(png_bytep) * h);
    if (rc < 0 || !rd->pixels || !rd->rows)
        return xs_error_set(err, rc < 0 ? rc : XS_ENOMEM, NULL, "%s: out of memory", path);
    for (png_uint_32 y = 0; y < h; y++)
        rd->rows[y] = rd->pixels + rowbytes * y;
    png_read_image(rd->png, rd->rows);
    png_read_end(rd->png, NULL);

    /* Samples to linear light; grey (one or two channels) fills R, G and B alike. */
    float lut8[256];
    for (int v = 0; v < 256; v++)
        lut8[v] = (float)xs_srgb_decode(v / 255.0);
    const int colour = channels >= 3;
    for (png_uint_32 y = 0; y < h; y++) {
        const uint8_t *p = rd->rows[y];
        for (png_uint_32 x = 0; x < w; x++, p += (size_t)channels * (size_t)bytes) {
            size_t at = (size_t)y * w + x;
            for (int c = 0; c < 3; c++) {
                const uint8_t *sample = p + (colour ? c : 0) * bytes;
                float v = bytes == 1
                              ? lut8[sample[0]]
                              : (float)xs_srgb_decode((sample[0] << 8 | sample[1]) / 65535.0);
                rd->img->data[c][at] = v;
            }
        }
    }
    return 0;
}

int xs_png_read(const char *path, xs_image_t **out, xs_error_t *err)
{
    *out = NULL;
    png_reader_t rd = {0};
    rd.fp = fopen(path, "rbe");
    if (!rd.fp)
        return xs_errno_fail(err, path, "cannot open", errno);

    int rc;
    unsigned char sig[8];
    if (fread(sig, 1, sizeof(sig), rd.fp) != sizeof(sig) || png_sig_cmp(sig, 0, sizeof(sig)))
        rc = xs_error_set(err, XS_EBAD_FILE, NULL, "%s: not a PNG file", path);
    else
        rc = png_decode(&rd, path, err);

    png_destroy_read_struct(&rd.png, &rd.info, NULL);
    free(rd.rows);
    free(rd.pixels);
    fclose(rd.fp);
    if (rc < 0) {
        xs_image_free(rd.img);
        return rc;
    }
    *out = rd.img;
    return 0;
}
