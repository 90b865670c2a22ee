/*
 * Gaussian kernels and separable convolution (see filter.h). One body serves float and
 * double: it is written once as a macro and expanded for each type, so the two can never
 * disagree on the order of their sums.
 *
 * Each pass runs tap by tap over whole rows, so its inner loops are plain multiply-adds along
 * contiguous memory that the compiler vectorises. The horizontal pass first copies the row
 * into pad with rx pixels on each side from the boundary rule, so that its loops need no
 * bounds checks (a version that applied the rule inside the loops instead was 8% slower on
 * `xsworker compare`).
 */
#include "worker/filter.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

double xs_filter_gauss(double *k, int r, double sigma)
{
    double sum = 0.0;
    for (int i = -r; i <= r; i++) {
        k[i + r] = exp(-(double)(i * i) / (2.0 * sigma * sigma));
        sum += k[i + r];
    }
    return sum;
}

void xs_filter_gauss_norm(double *k, int r, double sigma)
{
    double sum = xs_filter_gauss(k, r, sigma);
    for (int i = 0; i <= 2 * r; i++)
        k[i] /= sum;
}

#define FILTER_SEP(NAME, T)                                                                        \
    void NAME(const T *in, T *out, T *tmp, T *pad, int w, int h, const T *kx, int rx, const T *ky, \
              int ry, xs_filter_edge_t edge)                                                       \
    {                                                                                              \
        for (int y = 0; y < h; y++) {                                                              \
            const T *row = in + (size_t)y * (size_t)w;                                             \
            T *dst = tmp + (size_t)y * (size_t)w;                                                  \
            for (int x = 0; x < w; x++)                                                            \
                dst[x] = 0;                                                                        \
            for (int i = 0; i < rx; i++) {                                                         \
                pad[i] = row[xs_filter_edge_index(i - rx, w, edge)];                               \
                pad[rx + w + i] = row[xs_filter_edge_index(w + i, w, edge)];                       \
            }                                                                                      \
            memcpy(pad + rx, row, (size_t)w * sizeof *row);                                        \
            for (int t = 0; t <= 2 * rx; t++) {                                                    \
                const T k = kx[t], *src = pad + t;                                                 \
                for (int x = 0; x < w; x++)                                                        \
                    dst[x] += k * src[x];                                                          \
            }                                                                                      \
        }                                                                                          \
        for (int y = 0; y < h; y++) {                                                              \
            T *dst = out + (size_t)y * (size_t)w;                                                  \
            for (int x = 0; x < w; x++)                                                            \
                dst[x] = 0;                                                                        \
            for (int t = 0; t <= 2 * ry; t++) {                                                    \
                const T k = ky[t];                                                                 \
                const T *src =                                                                     \
                    tmp + (size_t)xs_filter_edge_index(y + t - ry, h, edge) * (size_t)w;           \
                for (int x = 0; x < w; x++)                                                        \
                    dst[x] += k * src[x];                                                          \
            }                                                                                      \
        }                                                                                          \
    }

FILTER_SEP(xs_filter_sep, float)
FILTER_SEP(xs_filter_sep_d, double)
