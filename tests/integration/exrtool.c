/*
 * A test helper for the integration scripts (not installed):
 *   exrtool same FULL.exr PART.exr   exit 0 iff every channel of PART equals FULL bit for bit
 *                                    over PART's data window (FULL must cover it)
 *   exrtool stat FILE.exr            prints "channel NAME mean min max sd" for each channel
 *                                    (sd: standard deviation over pixels), the data window
 *                                    and the header attributes
 *   exrtool image FILE.exr           exit 0 iff R, G and B exist and every value is finite
 *                                    and >= 0 and some value is > 0; prints the counts
 *   exrtool preview FILE.exr FILE.png E
 *                                    exit 0 iff the 8-bit RGB PNG is the EXR's R, G, B tone
 *                                    mapped as README/png.h promise: each value times 2^E,
 *                                    clamped to [0, 1], through the sRGB curve (written out
 *                                    here, not the project's), rounded; one level of slack
 *                                    for float rounding at a step. Prints the largest error
 *                                    and how many values are neither black nor white.
 *   exrtool regions A.exr B.exr [--grid G] [--z Z] [--floor F]
 *                                    two renders of the same image with independent noise
 *                                    (different seeds) agree: per channel R, G, B and per cell
 *                                    of a G x G grid (default 4) and of the whole image,
 *                                    z = mean(A - B) / SE with
 *                                    SE = sd(A - B) / sqrt(n) over the cell's n pixels; exit 1
 *                                    if some |z| > Z (default 4) and the cell's means also
 *                                    differ by more than F (default 0.005) of the larger one.
 *                                    Prints the worst cells. See cmd_regions for the
 *                                    false-alarm rate.
 *   exrtool stitch OUT TILE...          pastes tile EXRs into one frame and adds the light-
 *                                    tracing shares found beside them (TILE.light-S.exr,
 *                                    worker/tile.h) as the daemon's stitcher does
 *                                    (proto/lightsum.h); writes OUT
 */
#include <libpng16/png.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/exr.h"
#include "proto/lightsum.h"

static int cmd_same(const char *a, const char *b)
{
    xs_error_t err = {0};
    xs_image_t *full = NULL, *part = NULL;
    int rc = 1;
    if (xs_exr_read(a, &full, &err) || xs_exr_read(b, &part, &err)) {
        fprintf(stderr, "exrtool: %s\n", err.message);
        goto done;
    }
    if (part->x0 < full->x0 || part->y0 < full->y0 || part->x1 > full->x1 || part->y1 > full->y1) {
        fprintf(stderr, "exrtool: %s's window is not inside %s's\n", b, a);
        goto done;
    }
    long diff = 0;
    for (int c = 0; c < part->n_channels; c++) {
        int fc = xs_image_channel(full, part->names[c]);
        if (fc < 0) {
            fprintf(stderr, "exrtool: channel %s missing in %s\n", part->names[c], a);
            goto done;
        }
        long before = diff;
        for (int y = part->y0; y < part->y1; y++)
            for (int x = part->x0; x < part->x1; x++)
                if (memcmp(xs_image_at(full, fc, x, y), xs_image_at(part, c, x, y), 4))
                    diff++;
        if (diff > before)
            fprintf(stderr, "exrtool: channel %s: %ld values differ\n", part->names[c],
                    diff - before);
    }
    if (diff)
        fprintf(stderr, "exrtool: %ld values differ\n", diff);
    rc = diff ? 1 : 0;
done:
    xs_image_free(full);
    xs_image_free(part);
    return rc;
}

static int cmd_stat(const char *path)
{
    xs_error_t err = {0};
    xs_image_t *img = NULL;
    if (xs_exr_read(path, &img, &err)) {
        fprintf(stderr, "exrtool: %s\n", err.message);
        return 1;
    }
    printf("window %d %d %d %d display %d %d\n", img->x0, img->y0, img->x1, img->y1, img->width,
           img->height);
    for (int c = 0; c < img->n_channels; c++) {
        double sum = 0, sum2 = 0, lo = 1e300, hi = -1e300;
        size_t n = xs_image_pixels(img);
        for (size_t i = 0; i < n; i++) {
            double v = img->data[c][i];
            sum += v;
            sum2 += v * v;
            lo = v < lo ? v : lo;
            hi = v > hi ? v : hi;
        }
        double mean = sum / (double)n;
        double var = n > 1 ? (sum2 - (double)n * mean * mean) / (double)(n - 1) : 0.0;
        printf("channel %s %.9g %.9g %.9g %.9g\n", img->names[c], mean, lo, hi,
               var > 0 ? sqrt(var) : 0.0);
    }
    for (int i = 0; i < img->n_attrs; i++) {
        const xs_image_attr_t *at = &img->attrs[i];
        if (at->type == XS_ATTR_STRING)
            printf("attr %s %s\n", at->name, at->s);
        else if (at->type == XS_ATTR_DOUBLE)
            printf("attr %s %.9g\n", at->name, at->d);
        else
            printf("attr %s %lld\n", at->name, (long long)at->i);
    }
    xs_image_free(img);
    return 0;
}

static int rgb_channels(const xs_image_t *img, const char *path, int ch[3])
{
    const char *names[3] = {"R", "G", "B"};
    for (int k = 0; k < 3; k++)
        if ((ch[k] = xs_image_channel(img, names[k])) < 0) {
            fprintf(stderr, "exrtool: %s has no channel %s\n", path, names[k]);
            return 1;
        }
    return 0;
}

static int cmd_image(const char *path)
{
    xs_error_t err = {0};
    xs_image_t *img = NULL;
    if (xs_exr_read(path, &img, &err)) {
        fprintf(stderr, "exrtool: %s\n", err.message);
        return 1;
    }
    int ch[3];
    if (rgb_channels(img, path, ch)) {
        xs_image_free(img);
        return 1;
    }
    size_t n = xs_image_pixels(img), nonfinite = 0, negative = 0, positive = 0;
    double sum = 0.0;
    for (int k = 0; k < 3; k++)
        for (size_t i = 0; i < n; i++) {
            float v = img->data[ch[k]][i];
            if (!isfinite(v))
                nonfinite++;
            else if (v < 0.0f)
                negative++;
            else if (v > 0.0f)
                positive++;
            if (isfinite(v))
                sum += v;
        }
    printf("values %zu nonfinite %zu negative %zu positive %zu mean %.6g\n", 3 * n, nonfinite,
           negative, positive, sum / (3.0 * (double)n));
    xs_image_free(img);
    if (nonfinite || negative || !positive) {
        fprintf(stderr, "exrtool: %s: %zu non-finite, %zu negative, %zu positive of %zu values\n",
                path, nonfinite, negative, positive, 3 * n);
        return 1;
    }
    return 0;
}

/* IEC 61966-2-1, on [0, 1]. */
static double srgb(double v)
{
    return v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
}

static int cmd_preview(const char *exr, const char *png, const char *exposure)
{
    char *end;
    double e = strtod(exposure, &end);
    if (end == exposure || *end || !isfinite(e)) {
        fprintf(stderr, "exrtool: exposure must be a number, got '%s'\n", exposure);
        return 2;
    }
    xs_error_t err = {0};
    xs_image_t *img = NULL;
    if (xs_exr_read(exr, &img, &err)) {
        fprintf(stderr, "exrtool: %s\n", err.message);
        return 1;
    }
    int ch[3], rc = 1;
    png_image pi = {.version = PNG_IMAGE_VERSION};
    unsigned char *px = NULL;
    if (rgb_channels(img, exr, ch))
        goto done;
    if (!png_image_begin_read_from_file(&pi, png)) {
        fprintf(stderr, "exrtool: %s: %s\n", png, pi.message);
        goto done;
    }
    /* The file's own 8-bit samples, no colour conversion: it must be 8-bit RGB. */
    if (pi.format != PNG_FORMAT_RGB || (int)pi.width != img->width ||
        (int)pi.height != img->height) {
        fprintf(stderr, "exrtool: %s: format %u, %ux%u; wanted 8-bit RGB %dx%d\n", png,
                (unsigned)pi.format, (unsigned)pi.width, (unsigned)pi.height, img->width,
                img->height);
        goto done;
    }
    px = malloc(PNG_IMAGE_SIZE(pi));
    if (!px || !png_image_finish_read(&pi, NULL, px, 0, NULL)) {
        fprintf(stderr, "exrtool: %s: %s\n", png, px ? pi.message : "out of memory");
        goto done;
    }
    double scale = exp2(e);
    int worst = 0;
    size_t mid = 0, bad = 0;
    for (int y = 0; y < img->height; y++)
        for (int x = 0; x < img->width; x++)
            for (int k = 0; k < 3; k++) {
                bool inside = x >= img->x0 && x < img->x1 && y >= img->y0 && y < img->y1;
                double l = inside ? scale * (double)*xs_image_at(img, ch[k], x, y) : 0.0;
                l = l > 0.0 ? (l < 1.0 ? l : 1.0) : 0.0;
                int want = (int)floor(255.0 * srgb(l) + 0.5);
                int got = px[((size_t)y * (size_t)img->width + (size_t)x) * 3 + (size_t)k];
                int d = abs(want - got);
                worst = d > worst ? d : worst;
                bad += d > 1;
                mid += want > 0 && want < 255;
            }
    printf("worst %d bad %zu mid %zu of %zu\n", worst, bad, mid,
           (size_t)img->width * (size_t)img->height * 3);
    if (bad)
        fprintf(stderr,
                "exrtool: %s: %zu values off by more than one level (worst %d) from "
                "sRGB(2^%g x %s)\n",
                png, bad, worst, e, exr);
    rc = bad ? 1 : 0;
done:
    free(px);
    png_image_free(&pi);
    xs_image_free(img);
    return rc;
}

/* One cell of the regions comparison. */
typedef struct cell {
    int ch, gx, gy;
    long n;
    double mean_a, mean_b, z, rel, resolve;
    bool tested, failed;
} cell_t;

static int cell_order(const void *a, const void *b)
{
    double za = fabs(((const cell_t *)a)->z), zb = fabs(((const cell_t *)b)->z);
    return za < zb ? 1 : za > zb ? -1 : 0;
}

/* The test is valid because every pixel's noise is independent of every other's (the renderer
 * hashes its random numbers per pixel and per seed), so the pixel differences A - B of a cell
 * are n independent draws with mean 0 when the two images agree, and z is approximately
 * standard normal for the hundreds of pixels a cell holds.
 *
 * False-alarm rate: 3 channels x (16 cells + the whole image) = 51 tests at |z| > 4, each
 * with two-sided normal tail 6.3e-5, give about 51 x 6.3e-5 = 0.32% per comparison when the
 * images agree (less: the channels are correlated, and the whole image overlaps its cells).
 * Path-tracing noise has heavier tails than the normal (fireflies: a rare huge sample inflates both
 * the mean difference and the sd of one cell), which raises the rate; two guards keep it down: a
 * cell fails only if its means also differ by more than
 * --floor (0.5%) of the larger mean, so a nearly noiseless cell (a sky, a slab) cannot fail on
 * a difference of float rounding, and cells whose means are both ~0 (below 1e-6 of the image's
 * mean, or 1e-30) are skipped, not tested. A genuinely wrong image (a light lost, a medium
 * misplaced) differs by far more than either guard in many cells. */
static int cmd_regions(int argc, char **argv)
{
    int grid = 4;
    double zmax = 4, floor_rel = 0.005;
    for (int i = 4; i < argc; i += 2) {
        char *end = NULL;
        double v = i + 1 < argc ? strtod(argv[i + 1], &end) : NAN;
        bool ok = end && end != argv[i + 1] && !*end && isfinite(v);
        if (ok && !strcmp(argv[i], "--grid") && v >= 1 && v <= 64 && v == floor(v))
            grid = (int)v;
        else if (ok && !strcmp(argv[i], "--z") && v > 0)
            zmax = v;
        else if (ok && !strcmp(argv[i], "--floor") && v >= 0)
            floor_rel = v;
        else {
            fprintf(stderr, "exrtool: regions: bad option %s\n", argv[i]);
            return 2;
        }
    }
    xs_error_t err = {0};
    xs_image_t *a = NULL, *b = NULL;
    cell_t *cells = NULL;
    int rc = 1, cha[3], chb[3];
    if (xs_exr_read(argv[2], &a, &err) || xs_exr_read(argv[3], &b, &err)) {
        fprintf(stderr, "exrtool: %s\n", err.message);
        goto done;
    }
    if (rgb_channels(a, argv[2], cha) || rgb_channels(b, argv[3], chb))
        goto done;
    if (a->x0 != b->x0 || a->y0 != b->y0 || a->x1 != b->x1 || a->y1 != b->y1) {
        fprintf(stderr, "exrtool: regions: %s and %s have different data windows\n", argv[2],
                argv[3]);
        goto done;
    }
    int w = a->x1 - a->x0, h = a->y1 - a->y0;
    if (w < grid || h < grid) {
        fprintf(stderr, "exrtool: regions: a %dx%d image has no %dx%d grid\n", w, h, grid, grid);
        goto done;
    }
    double image_mean = 0;
    size_t npx = xs_image_pixels(a);
    for (int k = 0; k < 3; k++)
        for (size_t i = 0; i < npx; i++)
            image_mean += a->data[cha[k]][i] / (3.0 * (double)npx);
    double skip_below = fmax(1e-30, 1e-6 * fabs(image_mean));

    /* The 3 whole-image cells first (a bias too small for any one cell to show is still
     * seen over the whole image), then the 3 G^2 cells of the grid. */
    int n_cells = 3 + 3 * grid * grid, n_tested = 0, n_failed = 0;
    cells = calloc((size_t)n_cells, sizeof *cells);
    if (!cells)
        goto done;
    for (int i = 0; i < n_cells; i++) {
        int k = i < 3 ? i : (i - 3) / (grid * grid), j = i < 3 ? 0 : (i - 3) % (grid * grid);
        int g = i < 3 ? 1 : grid, gx = j % g, gy = j / g;
        cell_t *c = &cells[i];
        *c = (cell_t){.ch = k, .gx = i < 3 ? -1 : gx, .gy = i < 3 ? -1 : gy};
        int cx0 = a->x0 + gx * w / g, cx1 = a->x0 + (gx + 1) * w / g;
        int cy0 = a->y0 + gy * h / g, cy1 = a->y0 + (gy + 1) * h / g;
        double sa = 0, sb = 0, sd = 0, sd2 = 0;
        bool finite = true;
        for (int y = cy0; y < cy1; y++)
            for (int x = cx0; x < cx1; x++) {
                double va = *xs_image_at(a, cha[k], x, y);
                double vb = *xs_image_at(b, chb[k], x, y);
                finite = finite && isfinite(va) && isfinite(vb);
                sa += va, sb += vb, sd += va - vb, sd2 += (va - vb) * (va - vb);
            }
        c->n = (long)(cx1 - cx0) * (cy1 - cy0);
        double n = (double)c->n;
        c->mean_a = sa / n, c->mean_b = sb / n;
        double md = sd / n, var = c->n > 1 ? (sd2 - n * md * md) / (n - 1) : 0;
        double se = var > 0 ? sqrt(var / n) : 0;
        double big = fmax(fabs(c->mean_a), fabs(c->mean_b));
        c->rel = big > 0 ? fabs(c->mean_a - c->mean_b) / big : 0;
        c->resolve = big > 0 ? zmax * se / big : 0;
        if (finite && big <= skip_below)
            continue;
        c->tested = true;
        n_tested++;
        c->z = !finite ? INFINITY : se > 0 ? md / se : md != 0 ? INFINITY : 0;
        c->failed = !finite || (fabs(c->z) > zmax && c->rel > floor_rel);
        n_failed += c->failed;
    }
    /* What the test can see: the median over tested cells of the relative difference at
     * which it would fail (zmax standard errors, or the floor). */
    double *res = calloc((size_t)n_cells, sizeof *res);
    int n_res = 0;
    for (int i = 0; res && i < n_cells; i++)
        if (cells[i].tested)
            res[n_res++] = fmax(cells[i].resolve, floor_rel);
    double median = 0;
    for (int i = 0; i < n_res; i++) { /* n_res <= 3 G^2: a selection by counting is enough */
        int below = 0, equal = 0;
        for (int j = 0; j < n_res; j++)
            below += res[j] < res[i], equal += res[j] == res[i];
        if (below <= n_res / 2 && n_res / 2 < below + equal)
            median = res[i];
    }
    free(res);
    qsort(cells, (size_t)n_cells, sizeof *cells, cell_order);
    const char *names = "RGB";
    printf("regions %d tested %d skipped %d failed (|z| > %g and > %g relative); worst |z| %.3g; "
           "resolves %.2g%% (median cell)\n",
           n_tested, n_cells - n_tested, n_failed, zmax, floor_rel, fabs(cells[0].z), 100 * median);
    for (int i = 0; i < n_cells && i < (n_failed > 5 ? n_failed : 5); i++) {
        const cell_t *c = &cells[i];
        if (!c->tested)
            break;
        char at[32];
        if (c->gx < 0)
            snprintf(at, sizeof at, "whole image");
        else
            snprintf(at, sizeof at, "cell (%d,%d)", c->gx, c->gy);
        printf("  %c %s n %ld: mean A %.6g B %.6g, z %.3g, rel %.3g%s\n", names[c->ch], at, c->n,
               c->mean_a, c->mean_b, c->z, c->rel, c->failed ? "  FAIL" : "");
    }
    rc = n_failed ? 1 : 0;
done:
    free(cells);
    xs_image_free(a);
    xs_image_free(b);
    return rc;
}

static int cmd_stitch(const char *out, int n, char **tiles)
{
    xs_error_t err = {0};
    xs_image_t *frame = NULL, *shares[XS_LIGHTSUM_SHARES] = {0};
    int rc = 1, found = 0;
    for (int i = 0; i < n; i++) {
        xs_image_t *t = NULL;
        if (xs_exr_read(tiles[i], &t, &err)) {
            fprintf(stderr, "exrtool: %s\n", err.message);
            goto done;
        }
        if (!frame) {
            if (xs_image_new(t->width, t->height, 0, 0, t->width, t->height, &frame)) {
                xs_image_free(t);
                goto done;
            }
            for (int c = 0; c < t->n_channels; c++)
                xs_image_add_channel(frame, t->names[c]);
        }
        for (int c = 0; c < frame->n_channels; c++) {
            int tc = xs_image_channel(t, frame->names[c]);
            for (int y = t->y0; tc >= 0 && y < t->y1; y++)
                for (int x = t->x0; x < t->x1; x++)
                    *xs_image_at(frame, c, x, y) = *xs_image_at(t, tc, x, y);
        }
        xs_image_free(t);
        for (int k = 0; k < XS_LIGHTSUM_SHARES; k++) {
            char path[4200];
            if (xs_lightsum_share_path(path, sizeof path, tiles[i], k))
                goto done;
            FILE *f = fopen(path, "rb");
            if (!f)
                continue;
            fclose(f);
            if (shares[k]) {
                fprintf(stderr, "exrtool: two tiles carry light share %d\n", k);
                goto done;
            }
            if (xs_exr_read(path, &shares[k], &err)) {
                fprintf(stderr, "exrtool: %s\n", err.message);
                goto done;
            }
            found++;
        }
    }
    if (found && found != XS_LIGHTSUM_SHARES) {
        fprintf(stderr, "exrtool: %d of %d light shares beside the tiles\n", found,
                XS_LIGHTSUM_SHARES);
        goto done;
    }
    if (found && xs_lightsum_add(frame, shares, XS_LIGHTSUM_SHARES, &err)) {
        fprintf(stderr, "exrtool: %s\n", err.message);
        goto done;
    }
    if (xs_exr_write(out, frame, &err)) {
        fprintf(stderr, "exrtool: %s\n", err.message);
        goto done;
    }
    printf("stitched %d tiles, %d light shares\n", n, found);
    rc = 0;
done:
    for (int k = 0; k < XS_LIGHTSUM_SHARES; k++)
        xs_image_free(shares[k]);
    xs_image_free(frame);
    return rc;
}

int main(int argc, char **argv)
{
    if (argc >= 4 && !strcmp(argv[1], "stitch"))
        return cmd_stitch(argv[2], argc - 3, argv + 3);
    if (argc == 3 && !strcmp(argv[1], "image"))
        return cmd_image(argv[2]);
    if (argc == 5 && !strcmp(argv[1], "preview"))
        return cmd_preview(argv[2], argv[3], argv[4]);
    if (argc == 4 && !strcmp(argv[1], "same"))
        return cmd_same(argv[2], argv[3]);
    if (argc == 3 && !strcmp(argv[1], "stat"))
        return cmd_stat(argv[2]);
    if (argc >= 4 && argc % 2 == 0 && !strcmp(argv[1], "regions"))
        return cmd_regions(argc, argv);
    fprintf(stderr, "usage: exrtool same FULL PART | stat FILE | image FILE | preview EXR PNG E"
                    " | regions A B [--grid G] [--z Z] [--floor F] | stitch OUT TILE...\n");
    return 2;
}
