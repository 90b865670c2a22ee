/*
 * regions: compares a render (TEST) with a reference (REF) per colour channel and per region of
 * a G x G grid (default 4 x 4), for the Cycles benchmark (tests/bench/cycles/README.md).
 *
 *   regions [--grid G] [--test2 T2.exr] [--ref2 R2.exr] [--summary] REF.exr TEST.exr
 *   regions --relmse REF.exr TEST.exr     relMSE of TEST against REF (as worker/metrics.c)
 *   regions --mean X0,Y0,X1,Y1 IMG.exr    mean R G B over the half-open pixel box
 *
 * The ratio of a region is mean(TEST)/mean(REF) over its pixels (of the averages of the two
 * seeds when second renders are given). Its standard error comes from the noise of each mean:
 * with two independent-seed renders A, B of a renderer, the mean of (A+B)/2 over n pixels has
 * variance sum_p (A_p - B_p)^2 / (4 n^2) (the pixels are independent); the two relative
 * errors add in quadrature. Without a second render of either image, the spread of the
 * difference image TEST - REF within the region stands in for both (an upper bound: it also
 * holds the region's own structure in the difference). relMSE = mean over pixels and channels of
 * (t - r)^2 / (r^2 + 0.01). Channels are R, G, B or any name ending in .R, .G, .B.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../../../proto/exr.h"

typedef struct img {
    xs_image_t *im;
    int ch[3];
} img_t;

static int find_channel(const xs_image_t *im, char c)
{
    for (int i = 0; i < im->n_channels; i++) {
        const char *n = im->names[i];
        size_t l = strlen(n);
        if (l >= 1 && n[l - 1] == c && (l == 1 || n[l - 2] == '.'))
            return i;
    }
    return -1;
}

static int load(const char *path, img_t *out)
{
    xs_error_t err = {0};
    if (xs_exr_read(path, &out->im, &err)) {
        fprintf(stderr, "regions: %s: %s\n", path, err.message);
        return -1;
    }
    for (int c = 0; c < 3; c++) {
        out->ch[c] = find_channel(out->im, "RGB"[c]);
        if (out->ch[c] < 0) {
            fprintf(stderr, "regions: %s: no %c channel\n", path, "RGB"[c]);
            return -1;
        }
    }
    return 0;
}

static double px(const img_t *m, int c, int x, int y)
{
    return *xs_image_at(m->im, m->ch[c], x, y);
}

static int same_size(const img_t *a, const img_t *b, const char *what)
{
    if (a->im->width != b->im->width || a->im->height != b->im->height || a->im->x0 || a->im->y0 ||
        b->im->x0 || b->im->y0 || a->im->x1 != a->im->width || b->im->x1 != b->im->width ||
        a->im->y1 != a->im->height || b->im->y1 != b->im->height) {
        fprintf(stderr, "regions: %s: image sizes or data windows differ\n", what);
        return -1;
    }
    return 0;
}

/* Value of image pair (A, optional B) at a pixel: their average. */
static double avg(const img_t *a, const img_t *b, int c, int x, int y)
{
    return b ? 0.5 * (px(a, c, x, y) + px(b, c, x, y)) : px(a, c, x, y);
}

static double relmse(const img_t *r, const img_t *r2, const img_t *t, const img_t *t2)
{
    double sum = 0;
    int w = r->im->width, h = r->im->height;
    for (int c = 0; c < 3; c++)
        for (int y = 0; y < h; y++)
            for (int x = 0; x < w; x++) {
                double rv = avg(r, r2, c, x, y), d = avg(t, t2, c, x, y) - rv;
                sum += d * d / (rv * rv + 0.01);
            }
    return sum / (3.0 * w * h);
}

typedef struct stat {
    double ratio, se;
} stat_t;

static stat_t region(const img_t *r, const img_t *r2, const img_t *t, const img_t *t2, int c,
                     int x0, int y0, int x1, int y1)
{
    double sr = 0, st = 0, vr = 0, vt = 0, sd = 0, sdd = 0;
    double n = (double)(x1 - x0) * (y1 - y0);
    for (int y = y0; y < y1; y++)
        for (int x = x0; x < x1; x++) {
            double rv = avg(r, r2, c, x, y), tv = avg(t, t2, c, x, y);
            sr += rv;
            st += tv;
            if (r2) {
                double d = px(r, c, x, y) - px(r2, c, x, y);
                vr += d * d;
            }
            if (t2) {
                double d = px(t, c, x, y) - px(t2, c, x, y);
                vt += d * d;
            }
            sd += tv - rv;
            sdd += (tv - rv) * (tv - rv);
        }
    stat_t s = {sr > 0 ? st / sr : (st > 0 ? INFINITY : 1.0), 0};
    double mr = sr / n, mt = st / n;
    if (r2 && t2) {
        double ser = sqrt(vr) / (2 * n), set = sqrt(vt) / (2 * n);
        s.se = s.ratio * hypot(mr > 0 ? ser / mr : 0, mt > 0 ? set / mt : 0);
    } else {
        /* Spread of the difference image: SE of its mean, relative to the reference. */
        double var = n > 1 ? (sdd - sd * sd / n) / (n - 1) : 0;
        s.se = mr > 0 ? sqrt(fmax(var, 0) / n) / mr : 0;
    }
    return s;
}

static int usage(void)
{
    fprintf(stderr, "usage: regions [--grid G] [--test2 T2.exr] [--ref2 R2.exr] [--summary] "
                    "REF.exr TEST.exr\n       regions --relmse REF.exr TEST.exr\n"
                    "       regions --mean X0,Y0,X1,Y1 IMG.exr\n");
    return 2;
}

int main(int argc, char **argv)
{
    int grid = 4, summary = 0, want_relmse = 0, box[4], want_mean = 0;
    const char *test2 = NULL, *ref2 = NULL, *pos[2] = {NULL, NULL};
    int npos = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--grid") && i + 1 < argc)
            grid = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--test2") && i + 1 < argc)
            test2 = argv[++i];
        else if (!strcmp(argv[i], "--ref2") && i + 1 < argc)
            ref2 = argv[++i];
        else if (!strcmp(argv[i], "--summary"))
            summary = 1;
        else if (!strcmp(argv[i], "--relmse"))
            want_relmse = 1;
        else if (!strcmp(argv[i], "--mean") && i + 1 < argc) {
            if (sscanf(argv[++i], "%d,%d,%d,%d", &box[0], &box[1], &box[2], &box[3]) != 4)
                return usage();
            want_mean = 1;
        } else if (argv[i][0] == '-' || npos == 2)
            return usage();
        else
            pos[npos++] = argv[i];
    }
    if (grid < 1 || grid > 64)
        return usage();
    if (want_mean) {
        img_t m;
        if (npos != 1)
            return usage();
        if (load(pos[0], &m))
            return 1;
        if (box[0] < 0 || box[1] < 0 || box[2] > m.im->width || box[3] > m.im->height ||
            box[0] >= box[2] || box[1] >= box[3]) {
            fprintf(stderr, "regions: --mean box outside the image\n");
            return 2;
        }
        double s[3] = {0, 0, 0}, n = (double)(box[2] - box[0]) * (box[3] - box[1]);
        for (int c = 0; c < 3; c++)
            for (int y = box[1]; y < box[3]; y++)
                for (int x = box[0]; x < box[2]; x++)
                    s[c] += px(&m, c, x, y);
        printf("%.6g %.6g %.6g\n", s[0] / n, s[1] / n, s[2] / n);
        return 0;
    }
    if (npos != 2)
        return usage();
    img_t r, t, r2b, t2b, *r2 = NULL, *t2 = NULL;
    if (load(pos[0], &r) || load(pos[1], &t) || same_size(&r, &t, pos[1]))
        return 1;
    if (ref2) {
        if (load(ref2, &r2b) || same_size(&r, &r2b, ref2))
            return 1;
        r2 = &r2b;
    }
    if (test2) {
        if (load(test2, &t2b) || same_size(&r, &t2b, test2))
            return 1;
        t2 = &t2b;
    }
    if (want_relmse) {
        printf("%.6g\n", relmse(&r, r2, &t, t2));
        return 0;
    }
    int w = r.im->width, h = r.im->height;
    double maxdev = 0, maxse = 0;
    int outside = 0;
    for (int c = 0; c < 3; c++) {
        stat_t all = region(&r, r2, &t, t2, c, 0, 0, w, h);
        if (!summary)
            printf("channel %c: whole image ratio %.4f +- %.4f\n", "RGB"[c], all.ratio, all.se);
        for (int gy = 0; gy < grid; gy++) {
            for (int gx = 0; gx < grid; gx++) {
                stat_t s = region(&r, r2, &t, t2, c, gx * w / grid, gy * h / grid,
                                  (gx + 1) * w / grid, (gy + 1) * h / grid);
                double dev = fabs(s.ratio - 1);
                maxdev = fmax(maxdev, dev);
                maxse = fmax(maxse, s.se);
                if (dev > 0.01 && dev > 3 * s.se)
                    outside++;
                if (!summary)
                    printf("  %.4f+-%.4f", s.ratio, s.se);
            }
            if (!summary)
                printf("\n");
        }
        if (summary)
            printf("%c %.4f %.4f ", "RGB"[c], all.ratio, all.se);
    }
    double rm = relmse(&r, r2, &t, t2);
    if (summary)
        printf("maxdev %.4f maxse %.4f outside %d relmse %.3g\n", maxdev, maxse, outside, rm);
    else
        printf("max |ratio-1| %.4f, max SE %.4f, regions outside 1%% and 3 SE: %d of %d, "
               "relMSE %.3g\n",
               maxdev, maxse, outside, 3 * grid * grid, rm);
    xs_image_free(r.im);
    xs_image_free(t.im);
    if (r2)
        xs_image_free(r2->im);
    if (t2)
        xs_image_free(t2->im);
    return 0;
}
