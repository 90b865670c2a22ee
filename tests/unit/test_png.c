/*
 * Unit tests for proto/png.c: the sRGB curve against known points and as an exact inverse,
 * previews (gradient round trip within half an 8-bit step, exposure, black outside the data
 * window, grey fallback), the heat ramp (inferno's end points, monotonic lightness,
 * auto-scaling), linear grey, reading every PNG flavour (grey, grey+alpha, RGB, RGBA, 8 and
 * 16 bit, palette with and without transparency, interlaced) written here with libpng
 * directly, the atomic write, and damaged input: missing, garbage, truncated, mutated and
 * oversized files give an error and no crash.
 */
#include "proto/png.h"

#include <dirent.h>
#include <errno.h>
#include <setjmp.h>
#include <signal.h>
#include <stdint.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

/* proto/ comes first on the include path, so <png.h> is our header; libpng by directory. */
#include <libpng16/png.h>

#include "tests/unit/xs_test.h"

static char tmpdir[256];

static void tmp_path(char *buf, size_t n, const char *name)
{
    snprintf(buf, n, "%s/%s", tmpdir, name);
}

static int dir_entries(void)
{
    return xs_test_dir_entries(tmpdir);
}

/* The 8-bit code a linear value read back from a PNG came from. */
static int code_of(float linear)
{
    return (int)lround(xs_srgb_encode(linear) * 255.0);
}

static void test_srgb_curve(void)
{
    XS_CHECK_NEAR(xs_srgb_encode(0.0), 0.0, 0);
    XS_CHECK_NEAR(xs_srgb_encode(1.0), 1.0, 0);
    XS_CHECK_NEAR(xs_srgb_encode(0.5), 0.735357, 1e-5);
    XS_CHECK_INT(lround(xs_srgb_encode(0.5) * 255.0), 188);
    XS_CHECK_NEAR(xs_srgb_encode(0.18), 0.461356, 1e-5); /* middle grey */
    XS_CHECK_NEAR(xs_srgb_decode(188.0 / 255.0), 0.502886, 1e-5);
    XS_CHECK_NEAR(xs_srgb_decode(0.5), 0.214041, 1e-5);
    /* The two pieces meet: no visible seam at the threshold. */
    XS_CHECK_NEAR(xs_srgb_encode(0.0031308), 0.04045, 1e-6);
    XS_CHECK_NEAR(xs_srgb_decode(0.04045), 0.0031308, 1e-6);
    /* Out of range and NaN clamp. */
    XS_CHECK_NEAR(xs_srgb_encode(-1.0), 0.0, 0);
    XS_CHECK_NEAR(xs_srgb_encode(7.0), 1.0, 0);
    XS_CHECK_NEAR(xs_srgb_encode(NAN), 0.0, 0);
    XS_CHECK_NEAR(xs_srgb_decode(NAN), 0.0, 0);

    double worst = 0.0, prev = -1.0;
    int monotonic = 1;
    for (int k = 0; k <= 10000; k++) {
        double x = k / 10000.0;
        worst = fmax(worst, fabs(xs_srgb_decode(xs_srgb_encode(x)) - x));
        worst = fmax(worst, fabs(xs_srgb_encode(xs_srgb_decode(x)) - x));
        double e = xs_srgb_encode(x);
        monotonic &= e > prev;
        prev = e;
    }
    XS_CHECK_NEAR(worst, 0.0, 1e-12);
    XS_CHECK(monotonic);
    /* Every 8-bit code survives decode then encode. */
    int bad = 0;
    for (int v = 0; v < 256; v++)
        bad += code_of((float)xs_srgb_decode(v / 255.0)) != v;
    XS_CHECK_INT(bad, 0);
}

static xs_image_t *gradient(int w, int h, int x0, int y0, int x1, int y1)
{
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(w, h, x0, y0, x1, y1, &img), 0);
    if (!img)
        return NULL;
    xs_image_add_channel(img, "R");
    xs_image_add_channel(img, "G");
    xs_image_add_channel(img, "B");
    for (int y = y0; y < y1; y++) {
        for (int x = x0; x < x1; x++) {
            double t = (double)(x - x0) / (x1 - x0 - 1 > 0 ? x1 - x0 - 1 : 1);
            *xs_image_at(img, 0, x, y) = (float)t;
            *xs_image_at(img, 1, x, y) = (float)(1.0 - t) * (float)(y - y0 + 1) / (y1 - y0);
            *xs_image_at(img, 2, x, y) = 0.5f;
        }
    }
    return img;
}

static void test_preview_gradient(void)
{
    xs_image_t *img = gradient(256, 4, 0, 0, 256, 4);
    char path[512];
    tmp_path(path, sizeof(path), "preview.png");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_png_write_preview(path, img, 0, 1, 2, 0.0, &err), 0);
    XS_CHECK_INT(dir_entries(), 1);
    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_png_read(path, &back, &err), 0);
    if (back && img) {
        XS_CHECK_INT(back->width, 256);
        XS_CHECK_INT(back->height, 4);
        XS_CHECK_INT(back->n_channels, 3);
        XS_CHECK_STR(back->names[0], "R");
        XS_CHECK_STR(back->names[2], "B");
        /* After 8-bit sRGB quantisation each value is within half a code of the original. */
        double worst = 0.0;
        for (int c = 0; c < 3; c++)
            for (int y = 0; y < 4; y++)
                for (int x = 0; x < 256; x++)
                    worst = fmax(worst, fabs(xs_srgb_encode(*xs_image_at(back, c, x, y)) -
                                             xs_srgb_encode(*xs_image_at(img, c, x, y))));
        XS_CHECK(worst <= 0.5 / 255.0 + 1e-6);
        XS_CHECK(worst > 0.0); /* the test is not vacuous */
        XS_CHECK_INT(code_of(*xs_image_at(back, 2, 7, 1)), 188);
        XS_CHECK_INT(code_of(*xs_image_at(back, 0, 0, 0)), 0);
        XS_CHECK_INT(code_of(*xs_image_at(back, 0, 255, 0)), 255);
    }
    xs_image_free(back);

    /* Exposure +1 doubles: 0.25 shows as 0.5 does at exposure 0; 2 clamps to white. */
    if (img) {
        *xs_image_at(img, 2, 10, 2) = 0.25f;
        *xs_image_at(img, 2, 11, 2) = 2.0f;
        *xs_image_at(img, 2, 12, 2) = -3.0f;
        *xs_image_at(img, 2, 13, 2) = NAN;
    }
    XS_CHECK_INT(xs_png_write_preview(path, img, 0, 1, 2, 1.0, &err), 0);
    XS_CHECK_INT(xs_png_read(path, &back, &err), 0);
    if (back) {
        XS_CHECK_INT(code_of(*xs_image_at(back, 2, 10, 2)), 188);
        XS_CHECK_INT(code_of(*xs_image_at(back, 2, 11, 2)), 255);
        XS_CHECK_INT(code_of(*xs_image_at(back, 2, 12, 2)), 0);
        XS_CHECK_INT(code_of(*xs_image_at(back, 2, 13, 2)), 0);
    }
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);
}

static void test_preview_window_and_grey(void)
{
    xs_image_t *img = gradient(32, 16, 4, 2, 20, 10);
    char path[512];
    tmp_path(path, sizeof(path), "window.png");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_png_write_preview(path, img, 0, 1, 2, 0.0, &err), 0);
    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_png_read(path, &back, &err), 0);
    if (back && img) {
        XS_CHECK_INT(back->width, 32);
        XS_CHECK_INT(back->height, 16);
        int outside = 0, inside = 0;
        for (int c = 0; c < 3; c++) {
            for (int y = 0; y < 16; y++) {
                for (int x = 0; x < 32; x++) {
                    int in = x >= 4 && x < 20 && y >= 2 && y < 10;
                    int got = code_of(*xs_image_at(back, c, x, y));
                    if (!in)
                        outside += got != 0;
                    else
                        inside += got != code_of(*xs_image_at(img, c, x, y));
                }
            }
        }
        XS_CHECK_INT(outside, 0);
        XS_CHECK_INT(inside, 0);
    }
    xs_image_free(back);

    /* No G or B: R as grey, read back identical in all three channels. */
    XS_CHECK_INT(xs_png_write_preview(path, img, 0, -1, -1, 0.0, &err), 0);
    XS_CHECK_INT(xs_png_read(path, &back, &err), 0);
    if (back && img) {
        int bad = 0;
        for (int y = 2; y < 10; y++) {
            for (int x = 4; x < 20; x++) {
                float r = *xs_image_at(back, 0, x, y);
                bad += r != *xs_image_at(back, 1, x, y) || r != *xs_image_at(back, 2, x, y);
                bad += code_of(r) != code_of(*xs_image_at(img, 0, x, y));
            }
        }
        XS_CHECK_INT(bad, 0);
    }
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);
}

static double luminance(const xs_image_t *img, int x)
{
    xs_image_t *m = (xs_image_t *)img;
    return 0.2126 * *xs_image_at(m, 0, x, 0) + 0.7152 * *xs_image_at(m, 1, x, 0) +
           0.0722 * *xs_image_at(m, 2, x, 0);
}

static void test_heat(void)
{
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(256, 1, 0, 0, 256, 1, &img), 0);
    if (!img)
        return;
    xs_image_add_channel(img, "err");
    xs_image_add_channel(img, "err10");
    for (int x = 0; x < 256; x++) {
        *xs_image_at(img, 0, x, 0) = x / 255.0f;
        *xs_image_at(img, 1, x, 0) = 10.0f * x / 255.0f;
    }
    char path[512], path2[512];
    tmp_path(path, sizeof(path), "heat.png");
    tmp_path(path2, sizeof(path2), "heat10.png");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_png_write_heat(path, img, 0, 1.0, &err), 0);
    /* Scaled by its own maximum, the 0..10 ramp is the same picture. */
    XS_CHECK_INT(xs_png_write_heat(path2, img, 1, 0.0, &err), 0);
    xs_image_t *a = NULL, *b = NULL;
    XS_CHECK_INT(xs_png_read(path, &a, &err), 0);
    XS_CHECK_INT(xs_png_read(path2, &b, &err), 0);
    if (a && b) {
        XS_CHECK_INT(code_of(*xs_image_at(a, 0, 0, 0)), 0);
        XS_CHECK_INT(code_of(*xs_image_at(a, 1, 0, 0)), 0);
        XS_CHECK_INT(code_of(*xs_image_at(a, 2, 0, 0)), 4);
        XS_CHECK_INT(code_of(*xs_image_at(a, 0, 255, 0)), 252);
        XS_CHECK_INT(code_of(*xs_image_at(a, 1, 255, 0)), 255);
        XS_CHECK_INT(code_of(*xs_image_at(a, 2, 255, 0)), 164);
        int same = 1, rising = 1;
        for (int c = 0; c < 3; c++)
            same &= memcmp(a->data[c], b->data[c], 256 * sizeof(float)) == 0;
        XS_CHECK(same);
        /* Perceptually ordered: lightness never falls along the ramp. */
        for (int x = 1; x < 256; x++)
            rising &= luminance(a, x) >= luminance(a, x - 1) - 1e-4;
        XS_CHECK(rising);
        XS_CHECK(luminance(a, 255) > 0.9 && luminance(a, 0) < 0.001);
    }
    xs_image_free(a);
    xs_image_free(b);
    xs_image_free(img);
    unlink(path);
    unlink(path2);
}

static void test_grey(void)
{
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(100, 2, 0, 0, 100, 2, &img), 0);
    if (!img)
        return;
    xs_image_add_channel(img, "spp");
    for (int y = 0; y < 2; y++)
        for (int x = 0; x < 100; x++)
            *xs_image_at(img, 0, x, y) = (float)x * 0.02f * (float)(y + 1); /* up to 3.96 */
    char path[512];
    tmp_path(path, sizeof(path), "grey.png");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_png_write_grey(path, img, 0, 2.0, &err), 0);
    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_png_read(path, &back, &err), 0);
    if (back) {
        int bad = 0;
        for (int y = 0; y < 2; y++) {
            for (int x = 0; x < 100; x++) {
                double v = fmin(*xs_image_at(img, 0, x, y) / 2.0, 1.0);
                bad += code_of(*xs_image_at(back, 0, x, y)) != (int)lround(v * 255.0);
            }
        }
        XS_CHECK_INT(bad, 0);
    }
    xs_image_free(back);
    /* Auto scale: the maximum becomes white. */
    XS_CHECK_INT(xs_png_write_grey(path, img, 0, -1.0, &err), 0);
    XS_CHECK_INT(xs_png_read(path, &back, &err), 0);
    if (back) {
        XS_CHECK_INT(code_of(*xs_image_at(back, 0, 99, 1)), 255);
        XS_CHECK_INT(code_of(*xs_image_at(back, 0, 50, 1)), lround(2.0 / 3.96 * 255.0));
    }
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);
}

static void test_write_errors(void)
{
    xs_image_t *img = gradient(8, 8, 0, 0, 8, 8);
    char path[512];
    tmp_path(path, sizeof(path), "x.png");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_png_write_preview(path, img, 3, 1, 2, 0.0, &err), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_png_write_preview(path, img, 0, 1, 9, 0.0, &err), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_png_write_preview(path, img, 0, 1, 2, NAN, &err), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_png_write_heat(path, img, -1, 1.0, &err), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_png_write_grey(path, img, 5, 1.0, &err), XS_EINVALID_FIELD);
    XS_CHECK_INT(dir_entries(), 0);

    char bad[600];
    snprintf(bad, sizeof(bad), "%s/missing/dir/p.png", tmpdir);
    xs_error_t e2 = {0};
    XS_CHECK_INT(xs_png_write_preview(bad, img, 0, 1, 2, 0.0, &e2), -ENOENT);
    XS_CHECK_CONTAINS(e2.message, "/missing/dir/p.png");
    xs_error_t e3 = {0};
    XS_CHECK_INT(xs_png_write_heat(bad, img, 0, 1.0, &e3), -ENOENT);
    XS_CHECK_INT(dir_entries(), 0);

    /* Replacing a file keeps exactly one entry; over a directory, the rename fails. */
    XS_CHECK_INT(xs_png_write_grey(path, img, 0, 1.0, &err), 0);
    XS_CHECK_INT(xs_png_write_grey(path, img, 1, 1.0, &err), 0);
    XS_CHECK_INT(dir_entries(), 1);
    unlink(path);
    XS_CHECK_INT(mkdir(path, 0755), 0);
    xs_error_t e4 = {0};
    XS_CHECK(xs_png_write_grey(path, img, 0, 1.0, &e4) < 0);
    XS_CHECK_INT(dir_entries(), 1);
    rmdir(path);
    xs_image_free(img);
}

static void test_write_fails_midway(void)
{
    /* Noise does not compress, so 300x300 RGB is far over the 20000-byte file size limit. */
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(300, 300, 0, 0, 300, 300, &img), 0);
    if (!img)
        return;
    uint32_t s = 7;
    for (int c = 0; c < 3; c++) {
        xs_image_add_channel(img, c == 0 ? "R" : c == 1 ? "G" : "B");
        for (size_t k = 0; k < xs_image_pixels(img); k++) {
            s = s * 1664525u + 1013904223u;
            img->data[c][k] = (float)(s >> 8) / 16777216.0f;
        }
    }
    char path[512];
    tmp_path(path, sizeof(path), "full-disk.png");
    struct rlimit old, lim;
    XS_CHECK_INT(getrlimit(RLIMIT_FSIZE, &old), 0);
    lim.rlim_cur = 20000;
    lim.rlim_max = old.rlim_max;
    void (*prev)(int) = signal(SIGXFSZ, SIG_IGN);
    XS_CHECK_INT(setrlimit(RLIMIT_FSIZE, &lim), 0);
    xs_error_t err = {0};
    int rc = xs_png_write_preview(path, img, 0, 1, 2, 0.0, &err);
    XS_CHECK_INT(setrlimit(RLIMIT_FSIZE, &old), 0);
    signal(SIGXFSZ, prev);
    XS_CHECK_INT(rc, -EFBIG);
    XS_CHECK_CONTAINS(err.message, "full-disk.png");
    XS_CHECK_INT(dir_entries(), 0);
    xs_image_free(img);
}

/* ---- Fixtures written with libpng directly -------------------------------------------- */

typedef struct fixture {
    int color_type, depth, interlace;
    int width, height;
    int with_trns; /* palette: a transparent entry */
} fixture_t;

/* Sample c of pixel (x, y) at full scale (255 or 65535). */
static unsigned fixture_sample(const fixture_t *f, int c, int x, int y)
{
    unsigned max = f->depth == 16 ? 65535u : (1u << f->depth) - 1u;
    return (unsigned)((x * 37u + y * 11u + (unsigned)c * 101u) * 2654435761u >> 7) % (max + 1u);
}

static const png_color fixture_palette[4] = {
    {0, 0, 0}, {255, 0, 0}, {10, 200, 30}, {128, 128, 255}};

static int write_fixture(const char *path, const fixture_t *f)
{
    FILE *fp = fopen(path, "wb");
    if (!fp)
        return -1;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    int channels = f->color_type == PNG_COLOR_TYPE_RGB          ? 3
                   : f->color_type == PNG_COLOR_TYPE_RGB_ALPHA  ? 4
                   : f->color_type == PNG_COLOR_TYPE_GRAY_ALPHA ? 2
                                                                : 1;
    int bytes = f->depth == 16 ? 2 : 1;
    size_t rowbytes = (size_t)f->width * (size_t)channels * (size_t)bytes;
    unsigned char *pixels = calloc(rowbytes * (size_t)f->height, 1);
    png_bytep *rows = calloc((size_t)f->height, sizeof(png_bytep));
    if (!png || !info || !pixels || !rows || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        free(pixels);
        free(rows);
        fclose(fp);
        return -1;
    }
    for (int y = 0; y < f->height; y++) {
        rows[y] = pixels + rowbytes * (size_t)y;
        for (int x = 0; x < f->width; x++) {
            for (int c = 0; c < channels; c++) {
                unsigned v = fixture_sample(f, c, x, y);
                if (f->color_type == PNG_COLOR_TYPE_PALETTE)
                    v %= 4;
                unsigned char *p = rows[y] + ((size_t)x * channels + c) * bytes;
                if (bytes == 2) {
                    p[0] = (unsigned char)(v >> 8);
                    p[1] = (unsigned char)v;
                } else {
                    p[0] = (unsigned char)v;
                }
            }
        }
    }
    png_init_io(png, fp);
    png_set_IHDR(png, info, (png_uint_32)f->width, (png_uint_32)f->height, f->depth, f->color_type,
                 f->interlace, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    if (f->color_type == PNG_COLOR_TYPE_PALETTE) {
        png_set_PLTE(png, info, fixture_palette, 4);
        if (f->with_trns) {
            png_byte alpha[2] = {255, 0};
            png_set_tRNS(png, info, alpha, 2, NULL);
        }
    }
    png_write_info(png, info);
    if (f->depth < 8)
        png_set_packing(png); /* our rows hold one sample per byte */
    png_write_image(png, rows);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    free(pixels);
    free(rows);
    return fclose(fp) == 0 ? 0 : -1;
}

/* The linear value channel c of pixel (x, y) must read back as. */
static double fixture_expect(const fixture_t *f, int c, int x, int y)
{
    if (f->color_type == PNG_COLOR_TYPE_PALETTE) {
        const png_color *e = &fixture_palette[fixture_sample(f, 0, x, y) % 4];
        unsigned v = c == 0 ? e->red : c == 1 ? e->green : e->blue;
        return xs_srgb_decode(v / 255.0);
    }
    int colour = f->color_type & PNG_COLOR_MASK_COLOR;
    double max = f->depth == 16 ? 65535.0 : (double)((1u << f->depth) - 1u);
    return xs_srgb_decode(fixture_sample(f, colour ? c : 0, x, y) / max);
}

static void test_read_formats(void)
{
    const fixture_t fixtures[] = {
        {PNG_COLOR_TYPE_GRAY, 8, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_GRAY, 16, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_GRAY, 1, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_GRAY, 4, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_GRAY_ALPHA, 8, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_GRAY_ALPHA, 16, PNG_INTERLACE_NONE, 5, 3, 0},
        {PNG_COLOR_TYPE_RGB, 8, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_RGB, 16, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_RGB_ALPHA, 8, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_RGB_ALPHA, 16, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_PALETTE, 8, PNG_INTERLACE_NONE, 19, 7, 0},
        {PNG_COLOR_TYPE_PALETTE, 2, PNG_INTERLACE_NONE, 19, 7, 1},
        {PNG_COLOR_TYPE_RGB, 8, PNG_INTERLACE_ADAM7, 23, 17, 0},
        {PNG_COLOR_TYPE_GRAY, 16, PNG_INTERLACE_ADAM7, 1, 1, 0},
    };
    char path[512];
    tmp_path(path, sizeof(path), "fixture.png");
    for (size_t k = 0; k < sizeof(fixtures) / sizeof(fixtures[0]); k++) {
        const fixture_t *f = &fixtures[k];
        XS_CHECK_INT(write_fixture(path, f), 0);
        xs_image_t *img = NULL;
        xs_error_t err = {0};
        XS_CHECK_INT(xs_png_read(path, &img, &err), 0);
        if (!img) {
            fprintf(stderr, "  fixture %zu: %s\n", k, err.message);
            continue;
        }
        XS_CHECK_INT(img->width, f->width);
        XS_CHECK_INT(img->height, f->height);
        XS_CHECK_INT(img->x0, 0);
        XS_CHECK_INT(img->y1, f->height);
        XS_CHECK_INT(img->n_channels, 3);
        double worst = 0.0;
        for (int c = 0; c < 3 && img->n_channels == 3; c++)
            for (int y = 0; y < f->height; y++)
                for (int x = 0; x < f->width; x++)
                    worst =
                        fmax(worst, fabs(*xs_image_at(img, c, x, y) - fixture_expect(f, c, x, y)));
        if (worst > 1e-6)
            fprintf(stderr, "  fixture %zu (type %d, depth %d): off by %g\n", k, f->color_type,
                    f->depth, worst);
        XS_CHECK(worst <= 1e-6);
        xs_image_free(img);
    }
    unlink(path);
}

/* ---- Damaged input ---------------------------------------------------------------------- */

static int write_bytes(const char *path, const void *buf, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    size_t done = fwrite(buf, 1, n, f);
    return fclose(f) == 0 && done == n ? 0 : -1;
}

static unsigned char *read_bytes(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *buf = malloc(len > 0 ? (size_t)len : 1);
    *n = buf ? fread(buf, 1, (size_t)len, f) : 0;
    fclose(f);
    return buf;
}

static int read_damaged(const char *path)
{
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    int rc = xs_png_read(path, &img, &err);
    if (rc < 0) {
        XS_CHECK(img == NULL);
        XS_CHECK(err.code == rc);
        XS_CHECK(err.message[0] != '\0');
    } else {
        XS_CHECK(img && img->n_channels == 3);
    }
    xs_image_free(img);
    return rc;
}

static uint32_t crc32_of(const unsigned char *p, size_t n)
{
    uint32_t crc = 0xffffffffu;
    for (size_t k = 0; k < n; k++) {
        crc ^= p[k];
        for (int b = 0; b < 8; b++)
            crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static void put_be32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* Rewrites the IHDR size of a PNG in memory, with a valid CRC so that only the size is
 * wrong. IHDR is always the first chunk: length at 8, type at 12, data at 16. */
static void set_ihdr_size(unsigned char *png, uint32_t w, uint32_t h)
{
    put_be32(png + 16, w);
    put_be32(png + 20, h);
    put_be32(png + 29, crc32_of(png + 12, 17));
}

static void test_read_damaged(void)
{
    char path[512], bad[512];
    tmp_path(path, sizeof(path), "good.png");
    tmp_path(bad, sizeof(bad), "bad.png");
    xs_error_t err = {0};
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_png_read(path, &img, &err), -ENOENT);
    XS_CHECK(img == NULL);
    XS_CHECK_CONTAINS(err.message, "good.png");

    const fixture_t f = {PNG_COLOR_TYPE_RGB, 8, PNG_INTERLACE_NONE, 40, 30, 0};
    XS_CHECK_INT(write_fixture(path, &f), 0);
    size_t n = 0;
    unsigned char *bytes = read_bytes(path, &n);
    XS_CHECK(bytes && n > 100);
    if (!bytes)
        return;

    int failures = 0, tries = 0;
    for (size_t len = 0; len < n; len += len < 64 ? 1 : 53) {
        XS_CHECK_INT(write_bytes(bad, bytes, len), 0);
        failures += read_damaged(bad) < 0;
        tries++;
    }
    XS_CHECK_INT(failures, tries);

    unsigned char junk[2048];
    uint32_t s = 99;
    for (size_t k = 0; k < sizeof(junk); k++) {
        s = s * 1664525u + 1013904223u;
        junk[k] = (unsigned char)(s >> 24);
    }
    XS_CHECK_INT(write_bytes(bad, junk, sizeof(junk)), 0);
    xs_error_t e2 = {0};
    XS_CHECK_INT(xs_png_read(bad, &img, &e2), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(e2.message, "bad.png");
    memcpy(junk, bytes, 8); /* a PNG signature followed by noise */
    XS_CHECK_INT(write_bytes(bad, junk, sizeof(junk)), 0);
    XS_CHECK_INT(read_damaged(bad), XS_EBAD_FILE);

    unsigned char *m = malloc(n);
    for (int round = 0; round < 300 && m; round++) {
        memcpy(m, bytes, n);
        for (int flips = 1 + round % 3; flips > 0; flips--) {
            s = s * 1664525u + 1013904223u;
            size_t at = (s >> 8) % n;
            s = s * 1664525u + 1013904223u;
            m[at] = (unsigned char)(s >> 24);
        }
        XS_CHECK_INT(write_bytes(bad, m, n), 0);
        read_damaged(bad);
    }

    /* Sizes: over libpng's per-side limit, and within it but over our pixel limit. */
    if (m) {
        memcpy(m, bytes, n);
        set_ihdr_size(m, 70000, 10);
        XS_CHECK_INT(write_bytes(bad, m, n), 0);
        XS_CHECK_INT(read_damaged(bad), XS_EBAD_FILE);
        set_ihdr_size(m, 30000, 30000);
        XS_CHECK_INT(write_bytes(bad, m, n), 0);
        xs_error_t e3 = {0};
        XS_CHECK_INT(xs_png_read(bad, &img, &e3), XS_ETOO_LARGE);
        XS_CHECK(img == NULL);
        /* Valid header, bigger than the data that follows. */
        set_ihdr_size(m, 4000, 4000);
        XS_CHECK_INT(write_bytes(bad, m, n), 0);
        XS_CHECK_INT(read_damaged(bad), XS_EBAD_FILE);
    }
    free(m);
    free(bytes);
    unlink(bad);
    unlink(path);
}

int main(void)
{
    const char *base = getenv("TMPDIR");
    snprintf(tmpdir, sizeof(tmpdir), "%s/xs_test_png.XXXXXX", base && *base ? base : "/tmp");
    if (!mkdtemp(tmpdir))
        XS_SKIP("cannot create a temporary directory under %s", tmpdir);

    XS_RUN(test_srgb_curve);
    XS_RUN(test_preview_gradient);
    XS_RUN(test_preview_window_and_grey);
    XS_RUN(test_heat);
    XS_RUN(test_grey);
    XS_RUN(test_write_errors);
    XS_RUN(test_write_fails_midway);
    XS_RUN(test_read_formats);
    XS_RUN(test_read_damaged);

    XS_CHECK_INT(dir_entries(), 0);
    XS_CHECK_INT(rmdir(tmpdir), 0);
    return xs_test_finish();
}
