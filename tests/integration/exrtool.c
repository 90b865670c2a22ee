/*
 * A test helper for the integration scripts (not installed):
 *   exrtool same FULL.exr PART.exr   exit 0 iff every channel of PART equals FULL bit for bit
 *                                    over PART's data window (FULL must cover it)
 *   exrtool stat FILE.exr            prints "channel NAME mean min max sd" for each channel
 *                                    (sd: standard deviation over pixels), the data window
 *                                    and the header attributes
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "../../proto/exr.h"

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

int main(int argc, char **argv)
{
    if (argc == 4 && !strcmp(argv[1], "same"))
        return cmd_same(argv[2], argv[3]);
    if (argc == 3 && !strcmp(argv[1], "stat"))
        return cmd_stat(argv[2]);
    fprintf(stderr, "usage: exrtool same FULL PART | exrtool stat FILE\n");
    return 2;
}
