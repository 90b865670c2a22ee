/*
 * The pixel-statistic metrics (MSE, RMSE, relMSE, PSNR, the squared-error pixel count), SSIM,
 * the convolution helper the perceptual metrics share, and xs_metrics_compute, which runs all
 * of them for `xsworker compare`. See metrics.h for the definitions; sums are accumulated in
 * double so a 4K image does not lose the small errors of a converged render.
 */
#include "worker/metrics.h"

#include <assert.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "worker/filter.h"
#include "worker/metrics_internal.h"

int xs_rgb_view_from_image(const xs_image_t *img, xs_rgb_view_t *v, xs_error_t *err)
{
    static const char *const names[3] = {"R", "G", "B"};
    int c[3];
    for (int i = 0; i < 3; i++) {
        c[i] = xs_image_channel(img, names[i]);
        if (c[i] < 0)
            return xs_error_set(err, XS_EINVALID_FIELD, names[i], "the image has no \"%s\" channel",
                                names[i]);
    }
    v->width = img->x1 - img->x0;
    v->height = img->y1 - img->y0;
    v->r = img->data[c[0]];
    v->g = img->data[c[1]];
    v->b = img->data[c[2]];
    return 0;
}

static size_t view_pixels(const xs_rgb_view_t *ref, const xs_rgb_view_t *test)
{
    assert(ref->width == test->width && ref->height == test->height);
    assert(ref->width > 0 && ref->height > 0);
    return (size_t)ref->width * (size_t)ref->height;
}

double xs_metric_mse(const xs_rgb_view_t *ref, const xs_rgb_view_t *test)
{
    size_t n = view_pixels(ref, test);
    const float *rc[3] = {ref->r, ref->g, ref->b}, *tc[3] = {test->r, test->g, test->b};
    double sum = 0.0;
    for (int c = 0; c < 3; c++)
        for (size_t i = 0; i < n; i++) {
            double d = (double)tc[c][i] - (double)rc[c][i];
            sum += d * d;
        }
    return sum / (3.0 * (double)n);
}

double xs_metric_rmse(const xs_rgb_view_t *ref, const xs_rgb_view_t *test)
{
    return sqrt(xs_metric_mse(ref, test));
}

double xs_metric_relmse(const xs_rgb_view_t *ref, const xs_rgb_view_t *test)
{
    size_t n = view_pixels(ref, test);
    const float *rc[3] = {ref->r, ref->g, ref->b}, *tc[3] = {test->r, test->g, test->b};
    double sum = 0.0;
    for (int c = 0; c < 3; c++)
        for (size_t i = 0; i < n; i++) {
            double r = rc[c][i], d = (double)tc[c][i] - r;
            sum += d * d / (r * r + XS_RELMSE_EPSILON);
        }
    return sum / (3.0 * (double)n);
}

/* Squared error of pixel i on the clamped values, averaged over the channels. */
static double clamped_sq_error(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, size_t i)
{
    double dr = xs_metric__clamp01(test->r[i]) - xs_metric__clamp01(ref->r[i]);
    double dg = xs_metric__clamp01(test->g[i]) - xs_metric__clamp01(ref->g[i]);
    double db = xs_metric__clamp01(test->b[i]) - xs_metric__clamp01(ref->b[i]);
    return (dr * dr + dg * dg + db * db) / 3.0;
}

double xs_metric_psnr(const xs_rgb_view_t *ref, const xs_rgb_view_t *test)
{
    size_t n = view_pixels(ref, test);
    double sum = 0.0;
    for (size_t i = 0; i < n; i++)
        sum += clamped_sq_error(ref, test, i);
    double mse = sum / (double)n;
    if (mse <= 0.0)
        return INFINITY;
    return 10.0 * log10(1.0 / mse);
}

double xs_metric_sq_fraction_over(const xs_rgb_view_t *ref, const xs_rgb_view_t *test,
                                  double threshold)
{
    size_t n = view_pixels(ref, test), over = 0;
    for (size_t i = 0; i < n; i++)
        over += clamped_sq_error(ref, test, i) > threshold;
    return (double)over / (double)n;
}

double xs_metric_fraction_over(const float *map, size_t n, double threshold)
{
    if (n == 0)
        return 0.0;
    size_t over = 0;
    for (size_t i = 0; i < n; i++)
        over += map[i] > threshold;
    return (double)over / (double)n;
}

/* ---- SSIM ---- */

static double luminance_clamped(const xs_rgb_view_t *v, size_t i)
{
    return xs_metric__luminance(xs_metric__clamp01(v->r[i]), xs_metric__clamp01(v->g[i]),
                                xs_metric__clamp01(v->b[i]));
}

/* Wang et al. 2004, section III-C: the window and the constants of their reference setup. */
#define SSIM_RADIUS 5 /* 11 x 11 */
#define SSIM_SIGMA 1.5
#define SSIM_K1 0.01
#define SSIM_K2 0.03
#define SSIM_L 1.0

/* SSIM's window sums run in double (xs_filter_sep_d): with float storage the variances of a
 * flat region carry rounding errors of ~1e-7, a visible 1e-4 against C2 = 9e-4. Clamp-to-edge
 * borders; only the small-image fallback ever reads them. */
int xs_metric_ssim(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, double *ssim)
{
    size_t n = view_pixels(ref, test);
    int w = ref->width, h = ref->height;
    enum { X, Y, IN, TMP, MX, MY, MXX, MYY, MXY, NBUF };
    /* NBUF planes, then the convolution's padded row. */
    double *buf = malloc((n * NBUF + (size_t)w + 2 * SSIM_RADIUS) * sizeof *buf);
    if (!buf)
        return XS_ENOMEM;
    double *p[NBUF];
    for (int i = 0; i < NBUF; i++)
        p[i] = buf + (size_t)i * n;
    for (size_t i = 0; i < n; i++) {
        p[X][i] = luminance_clamped(ref, i);
        p[Y][i] = luminance_clamped(test, i);
    }
    double k[2 * SSIM_RADIUS + 1];
    xs_filter_gauss_norm(k, SSIM_RADIUS, SSIM_SIGMA);
    /* Window means of x, y, x^2, y^2, xy. */
    const int r = SSIM_RADIUS;
    double *pad = buf + n * NBUF;
    xs_filter_sep_d(p[X], p[MX], p[TMP], pad, w, h, k, r, k, r, XS_FILTER_EDGE_CLAMP);
    xs_filter_sep_d(p[Y], p[MY], p[TMP], pad, w, h, k, r, k, r, XS_FILTER_EDGE_CLAMP);
    const int prod[3][2] = {{X, X}, {Y, Y}, {X, Y}};
    for (int q = 0; q < 3; q++) {
        for (size_t i = 0; i < n; i++)
            p[IN][i] = p[prod[q][0]][i] * p[prod[q][1]][i];
        xs_filter_sep_d(p[IN], p[MXX + q], p[TMP], pad, w, h, k, r, k, r, XS_FILTER_EDGE_CLAMP);
    }

    const double c1 = (SSIM_K1 * SSIM_L) * (SSIM_K1 * SSIM_L);
    const double c2 = (SSIM_K2 * SSIM_L) * (SSIM_K2 * SSIM_L);
    /* The valid region: centres whose whole window is inside the image. */
    int x0 = SSIM_RADIUS, x1 = w - SSIM_RADIUS, y0 = SSIM_RADIUS, y1 = h - SSIM_RADIUS;
    if (x1 <= x0 || y1 <= y0) {
        x0 = 0;
        x1 = w;
        y0 = 0;
        y1 = h;
    }
    double sum = 0.0;
    for (int yy = y0; yy < y1; yy++)
        for (int xx = x0; xx < x1; xx++) {
            size_t i = (size_t)yy * (size_t)w + (size_t)xx;
            double mx = p[MX][i], my = p[MY][i];
            /* E[x^2] - E[x]^2 may come out a rounding error below 0; C2 makes that harmless,
             * and not clamping keeps SSIM(x, x) exactly 1. */
            double sxx = p[MXX][i] - mx * mx, syy = p[MYY][i] - my * my;
            double sxy = p[MXY][i] - mx * my;
            sum += ((2.0 * mx * my + c1) * (2.0 * sxy + c2)) /
                   ((mx * mx + my * my + c1) * (sxx + syy + c2));
        }
    *ssim = sum / ((double)(x1 - x0) * (double)(y1 - y0));
    free(buf);
    return 0;
}

/* ---- All metrics ---- */

void xs_metrics_options_default(xs_metrics_options_t *o)
{
    o->flip_ppd = XS_FLIP_DEFAULT_PPD;
    o->flip_threshold = XS_FLIP_ERROR_THRESHOLD;
    o->sq_threshold = XS_SQ_ERROR_THRESHOLD;
    xs_vdp_params_default(&o->vdp);
}

int xs_metrics_compute(const xs_rgb_view_t *ref, const xs_rgb_view_t *test,
                       const xs_metrics_options_t *opt, xs_metrics_t *out, float *flip_map,
                       float *vdp_map)
{
    xs_metrics_options_t defaults;
    if (!opt) {
        xs_metrics_options_default(&defaults);
        opt = &defaults;
    }
    size_t n = view_pixels(ref, test);
    memset(out, 0, sizeof *out);
    out->width = ref->width;
    out->height = ref->height;
    out->mse = xs_metric_mse(ref, test);
    out->rmse = sqrt(out->mse);
    out->relmse = xs_metric_relmse(ref, test);
    out->psnr = xs_metric_psnr(ref, test);
    out->sq_pixels_over = xs_metric_sq_fraction_over(ref, test, opt->sq_threshold);

    int rc;
    float *own_map = NULL;
    if (!flip_map) {
        own_map = malloc(n * sizeof *own_map);
        if (!own_map)
            return XS_ENOMEM;
        flip_map = own_map;
    }
    if ((rc = xs_metric_ssim(ref, test, &out->ssim)) < 0)
        goto done;
    if ((rc = xs_metric_flip_ldr(ref, test, opt->flip_ppd, flip_map, &out->flip_ldr)) < 0)
        goto done;
    out->flip_pixels_over = xs_metric_fraction_over(flip_map, n, opt->flip_threshold);
    if ((rc = xs_metric_flip_hdr(ref, test, opt->flip_ppd, NULL, &out->flip_hdr,
                                 &out->flip_hdr_info)) < 0)
        goto done;
    rc = xs_metric_vdp(ref, test, &opt->vdp, vdp_map, &out->vdp_mean, &out->vdp_pixels_over_075);
done:
    free(own_map);
    return rc;
}
