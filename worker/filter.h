/*
 * Gaussian kernels and separable convolution of single-channel images: the filtering under
 * the image metrics (metrics.c's SSIM window; metric_flip.c's CSF and its edge and point
 * filters) and the saliency (saliency.c's Gabor envelope).
 *
 * Boundary rule: the caller names one; a pixel outside the image reads
 *   XS_FILTER_EDGE_CLAMP    the nearest edge pixel (i < 0 -> 0, i >= n -> n - 1): the
 *                           metrics' rule;
 *   XS_FILTER_EDGE_REFLECT  its mirror image about the half-sample edge (-1 -> 0, n -> n - 1,
 *                           -2 -> 1 ...), periodic with period 2n for filters wider than the
 *                           image: the saliency's rule.
 *
 * Arithmetic, which the bit-identity of every metric value and saliency map rests on: the
 * horizontal pass runs first, into tmp, then the vertical one; each output value starts at 0
 * and adds k[t] * input for t = 0 .. 2r in that order, in the element type (float, or double
 * for the _d form). A change to this order changes the last bits of SSIM, FLIP and the maps.
 */
#ifndef XS_WORKER_FILTER_H
#define XS_WORKER_FILTER_H

typedef enum xs_filter_edge {
    XS_FILTER_EDGE_CLAMP,
    XS_FILTER_EDGE_REFLECT,
} xs_filter_edge_t;

static inline int xs_filter_clamp(int i, int n)
{
    return i < 0 ? 0 : i >= n ? n - 1 : i;
}

static inline int xs_filter_reflect(int i, int n)
{
    int period = 2 * n;
    i %= period;
    if (i < 0)
        i += period;
    return i < n ? i : period - 1 - i;
}

/* The index in [0, n) that position i reads under the rule. */
static inline int xs_filter_edge_index(int i, int n, xs_filter_edge_t edge)
{
    return edge == XS_FILTER_EDGE_CLAMP ? xs_filter_clamp(i, n) : xs_filter_reflect(i, n);
}

/* Fills k[0 .. 2r] with the Gaussian exp(-x^2 / (2 sigma^2)) at x = -r .. r, unnormalised,
 * and returns their sum (added in index order). */
double xs_filter_gauss(double *k, int r, double sigma);

/* The same kernel divided by that sum, so that it sums to 1 (up to rounding). */
void xs_filter_gauss_norm(double *k, int r, double sigma);

/* out = (ky (x) kx) * in over a w x h image: kx has 2 rx + 1 taps centred on index rx, ky
 * 2 ry + 1 on ry, k[t] weighting the pixel at offset t - r. Scratch: tmp holds w * h values,
 * pad w + 2 rx. out may be in; neither may be tmp or pad. */
void xs_filter_sep(const float *in, float *out, float *tmp, float *pad, int w, int h,
                   const float *kx, int rx, const float *ky, int ry, xs_filter_edge_t edge);
void xs_filter_sep_d(const double *in, double *out, double *tmp, double *pad, int w, int h,
                     const double *kx, int rx, const double *ky, int ry, xs_filter_edge_t edge);

#endif
