/*
 * Frame = camera image + light-tracing shares (see lightsum.h).
 */
#include "proto/lightsum.h"

#include <stdio.h>
#include <string.h>

void xs_lightsum_anchor(int width, int height, int share, int *x, int *y)
{
    *x = (int)(((2 * (long long)share + 1) * width) / (2 * XS_LIGHTSUM_SHARES));
    *y = height / 2;
}

int xs_lightsum_share_path(char *buf, size_t n, const char *tile_path, int share)
{
    size_t len = strlen(tile_path);
    if (len >= 4 && !strcmp(tile_path + len - 4, ".exr"))
        len -= 4;
    int w = snprintf(buf, n, "%.*s.light-%d.exr", (int)len, tile_path, share);
    return w < 0 || (size_t)w >= n ? -1 : 0;
}

bool xs_lightsum_carries(int width, int height, int share, int x0, int y0, int x1, int y1)
{
    int ax, ay;
    xs_lightsum_anchor(width, height, share, &ax, &ay);
    return ax >= x0 && ax < x1 && ay >= y0 && ay < y1;
}

int xs_lightsum_check(const xs_image_t *img, int width, int height, int share, xs_error_t *err)
{
    if (img->width != width || img->height != height || img->x0 != 0 || img->y0 != 0 ||
        img->x1 != width || img->y1 != height)
        return xs_error_set(err, XS_EBAD_FILE, NULL,
                            "light share %d covers [%d,%d)x[%d,%d) of a %dx%d film, not the "
                            "whole %dx%d film",
                            share, img->x0, img->x1, img->y0, img->y1, img->width, img->height,
                            width, height);
    static const char *const ch[3] = {"R", "G", "B"};
    for (int c = 0; c < 3; c++)
        if (xs_image_channel(img, ch[c]) < 0)
            return xs_error_set(err, XS_EBAD_FILE, NULL, "light share %d has no channel %s", share,
                                ch[c]);
    const xs_image_attr_t *a = xs_image_get_attr(img, "xs.light_share");
    if (!a || a->type != XS_ATTR_INT || a->i != share)
        return xs_error_set(err, XS_EBAD_FILE, NULL,
                            "light share %d lacks xs.light_share = %d in its header", share, share);
    return 0;
}

int xs_lightsum_add(xs_image_t *frame, xs_image_t *const *shares, int n, xs_error_t *err)
{
    int W = frame->width, H = frame->height;
    if (frame->x0 != 0 || frame->y0 != 0 || frame->x1 != W || frame->y1 != H)
        return xs_error_set(err, XS_EINTERNAL, NULL, "light shares are added to whole frames only");
    static const char *const ch[3] = {"R", "G", "B"};
    int fc[3], sc[XS_LIGHTSUM_SHARES][3];
    if (n > XS_LIGHTSUM_SHARES)
        return xs_error_set(err, XS_EINTERNAL, NULL, "%d light shares, at most %d", n,
                            XS_LIGHTSUM_SHARES);
    for (int c = 0; c < 3; c++)
        if ((fc[c] = xs_image_channel(frame, ch[c])) < 0)
            return xs_error_set(err, XS_EINTERNAL, NULL, "frame has no channel %s", ch[c]);
    for (int s = 0; s < n; s++) {
        if (!shares[s])
            continue;
        int rc = xs_lightsum_check(shares[s], W, H, s, err);
        if (rc)
            return rc;
        for (int c = 0; c < 3; c++)
            sc[s][c] = xs_image_channel(shares[s], ch[c]);
    }
    size_t np = (size_t)W * (size_t)H;
    for (int c = 0; c < 3; c++) {
        float *dst = frame->data[fc[c]];
        for (size_t i = 0; i < np; i++) {
            double v = dst[i];
            for (int s = 0; s < n; s++)
                if (shares[s])
                    v += shares[s]->data[sc[s][c]][i];
            dst[i] = (float)v;
        }
    }
    return 0;
}
