/*
 * `xsworker saliency IMAGE -o S.exr [--png-dir DIR] [--threads N] [--quiet]`: the saliency
 * map of one image, outside any scene, to look at S on its own or to test the model on
 * pictures with a known answer.
 *
 * IMAGE is an OpenEXR or a PNG file, recognised by its first bytes rather than its name. An
 * EXR holds linear radiance: its R, G, B channels (or Y, or its only channel, as grey) are
 * tone-mapped exactly like the PNG preview, clamp(2^0 x) to [0, 1] then the sRGB curve.
 * xs_png_read hands back linear values with the sRGB curve undone, so a PNG is re-encoded to
 * the display values it stored. Pixels outside an EXR's data window are black.
 *
 * The output EXR has the channels xs.S, xs.I, xs.C and xs.O (saliency.h says what each
 * holds). With --png-dir, DIR (created if missing) also gets each map as a grey PNG and as a
 * heat map: S.png, S_heat.png, I.png, I_heat.png, C.png, C_heat.png, O.png, O_heat.png.
 *
 * Exit codes: 2 for bad usage or an input that is missing, unreadable or not an image; 1 when
 * the computation or a write fails; 0 on success.
 */
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "proto/exr.h"
#include "proto/png.h"
#include "worker/cli.h"
#include "worker/cli_util.h"
#include "worker/saliency.h"

typedef struct saliency_args {
    const char *in, *out, *png_dir;
    int threads;
    bool quiet;
} saliency_args_t;

/* 0, XS_ARGS_HELP after printing the help, or -1 after printing the error. */
static int parse_saliency_args(int argc, char **argv, saliency_args_t *a)
{
    *a = (saliency_args_t){.threads = 1};
    const xs_args_opt_t opts[] = {
        {"--output", "-o", XS_ARGS_STRING, &a->out, 0, 0, "S.exr", "the maps (required)"},
        {"--png-dir", NULL, XS_ARGS_STRING, &a->png_dir, 0, 0, "DIR",
         "also each map as a grey PNG and a heat map"},
        {"--threads", NULL, XS_ARGS_INT, &a->threads, 1, 1024, "N", "threads (1)"},
        {"--quiet", "-q", XS_ARGS_BOOL, &a->quiet, 0, 0, NULL, "no timings"},
        {0},
    };
    const xs_args_spec_t spec = {
        .prog = "xsworker saliency",
        .synopsis = "IMAGE(.exr|.png) -o S.exr [OPTION]...",
        .opts = opts,
        .max_pos = -1,
        .notes = "Itti-Koch-Niebur saliency of an image: writes the channels xs.S, xs.I, xs.C, "
                 "xs.O\n(all in [0,1]).\n"};
    int rc = xs_cli_args_one(&spec, argc, argv, "image", &a->in);
    if (rc)
        return rc;
    if (!a->in)
        return xs_cli_fail("saliency: no image given (see xsworker saliency --help)");
    if (!a->out)
        return xs_cli_fail("saliency: no output given: -o S.exr");
    return 0;
}

typedef enum { FMT_UNKNOWN, FMT_EXR, FMT_PNG } file_format_t;

/* Looks at the magic number; -errno when the file cannot be opened or read. */
static int sniff_format(const char *path, file_format_t *fmt)
{
    static const unsigned char png_magic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    static const unsigned char exr_magic[4] = {0x76, 0x2f, 0x31, 0x01};
    FILE *f = fopen(path, "rb");
    if (!f)
        return -errno;
    unsigned char head[8] = {0};
    errno = 0;
    size_t got = fread(head, 1, sizeof head, f);
    int rc = ferror(f) ? -(errno ? errno : EIO) : 0; /* EISDIR for a directory */
    fclose(f);
    *fmt = FMT_UNKNOWN;
    if (got >= 8 && !memcmp(head, png_magic, 8))
        *fmt = FMT_PNG;
    else if (got >= 4 && !memcmp(head, exr_magic, 4))
        *fmt = FMT_EXR;
    return rc;
}

/* The display value of a linear one: the PNG preview's tone map at exposure 0. */
static float display_value(double linear)
{
    double v = linear > 0.0 ? (linear < 1.0 ? linear : 1.0) : 0.0; /* NaN becomes 0 */
    return (float)xs_srgb_encode(v);
}

/*
 * Fills planar display values rgb (3 * width * height floats, zeroed by the caller) from img.
 * Returns 0, or -1 after printing why the image has no usable channels.
 */
static int to_display(const char *path, const xs_image_t *img, float *rgb)
{
    int ch[3] = {xs_image_channel(img, "R"), xs_image_channel(img, "G"),
                 xs_image_channel(img, "B")};
    if (ch[0] < 0 || ch[1] < 0 || ch[2] < 0) {
        int grey = xs_image_channel(img, "Y");
        if (grey < 0 && img->n_channels == 1)
            grey = 0;
        if (grey < 0)
            return xs_cli_fail("%s: no R, G, B channels (nor a Y or single channel)", path);
        ch[0] = ch[1] = ch[2] = grey;
    }
    size_t n = (size_t)img->width * img->height;
    for (int k = 0; k < 3; k++) {
        float *dst = rgb + k * n;
        for (int y = img->y0; y < img->y1; y++) {
            const float *src = img->data[ch[k]] + (size_t)(y - img->y0) * (img->x1 - img->x0);
            for (int x = img->x0; x < img->x1; x++)
                dst[(size_t)y * img->width + x] = display_value(src[x - img->x0]);
        }
    }
    return 0;
}

static int write_pngs(const char *dir, const xs_image_t *img)
{
    if (mkdir(dir, 0777) && errno != EEXIST)
        return xs_cli_fail("saliency: cannot create %s: %s", dir, strerror(errno));
    static const char *const names[4] = {"S", "I", "C", "O"};
    for (int k = 0; k < 4; k++) {
        char path[PATH_MAX];
        xs_error_t err = {0};
        if (snprintf(path, sizeof path, "%s/%s.png", dir, names[k]) >= (int)sizeof path)
            return xs_cli_fail("saliency: --png-dir path is too long");
        if (xs_png_write_grey(path, img, k, 1.0, &err))
            return xs_cli_fail("%s", err.message);
        snprintf(path, sizeof path, "%s/%s_heat.png", dir, names[k]);
        if (xs_png_write_heat(path, img, k, 1.0, &err))
            return xs_cli_fail("%s", err.message);
    }
    return 0;
}

int xs_cli_saliency(int argc, char **argv)
{
    saliency_args_t a;
    int parsed = parse_saliency_args(argc, argv, &a);
    if (parsed)
        return parsed == XS_ARGS_HELP ? XS_EXIT_OK : XS_EXIT_USAGE;

    file_format_t fmt = FMT_UNKNOWN;
    int code = sniff_format(a.in, &fmt);
    if (code)
        return xs_cli_fail("%s: %s", a.in, strerror(-code)), XS_EXIT_USAGE;
    if (fmt == FMT_UNKNOWN)
        return xs_cli_fail("%s: not an OpenEXR or PNG file", a.in), XS_EXIT_USAGE;

    int rc = XS_EXIT_USAGE;
    xs_error_t err = {0};
    xs_image_t *in = NULL, *out = NULL;
    xs_saliency_t sal = {0};
    float *rgb = NULL;
    code = fmt == FMT_EXR ? xs_exr_read(a.in, &in, &err) : xs_png_read(a.in, &in, &err);
    if (code) {
        xs_cli_fail("%s", err.message[0] ? err.message : xs_strerror(code));
        goto done;
    }
    int W = in->width, H = in->height;
    size_t n = (size_t)W * H;
    rc = XS_EXIT_FAILED;
    rgb = calloc(3 * n, sizeof *rgb);
    if (!rgb) {
        xs_cli_fail("saliency: out of memory for a %dx%d image", W, H);
        goto done;
    }
    /* Both readers give linear values, so one tone map serves both formats. */
    if (to_display(a.in, in, rgb)) {
        rc = XS_EXIT_USAGE;
        goto done;
    }

    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    if (xs_saliency_compute(rgb, rgb + n, rgb + 2 * n, W, H, a.threads, &sal, &err)) {
        xs_cli_fail("saliency: %s", err.message);
        goto done;
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);

    static const char *const channels[4] = {"xs.S", "xs.I", "xs.C", "xs.O"};
    const float *maps[4] = {sal.s, sal.i, sal.c, sal.o};
    if (xs_image_new(W, H, 0, 0, W, H, &out)) {
        xs_cli_fail("saliency: out of memory for a %dx%d image", W, H);
        goto done;
    }
    for (int k = 0; k < 4; k++) {
        int c = xs_image_add_channel(out, channels[k]);
        if (c < 0) {
            xs_cli_fail("saliency: cannot add channel %s", channels[k]);
            goto done;
        }
        memcpy(out->data[c], maps[k], n * sizeof(float));
    }
    if (xs_exr_write(a.out, out, &err)) {
        xs_cli_fail("%s", err.message);
        goto done;
    }
    if (a.png_dir && write_pngs(a.png_dir, out))
        goto done;
    if (!a.quiet)
        fprintf(stderr, "xsworker: saliency of %dx%d px in %.1f ms on %d thread%s\n", W, H,
                (double)(t1.tv_sec - t0.tv_sec) * 1e3 + (double)(t1.tv_nsec - t0.tv_nsec) * 1e-6,
                a.threads, a.threads == 1 ? "" : "s");
    rc = XS_EXIT_OK;
done:
    xs_saliency_close(&sal);
    xs_image_free(out);
    xs_image_free(in);
    free(rgb);
    return rc;
}
