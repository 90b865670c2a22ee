/*
 * Unit tests for worker/filter.c: the boundary rules index by index, the Gaussian kernels
 * (sum, symmetry, normalisation), and the separable convolution against a direct 2D sum
 * written here (same order of additions, so equal to the bit) for both rules, float and
 * double, kernels wider than the image, different horizontal and vertical kernels, and out
 * aliasing in.
 */
#include "worker/filter.h"

#include <stdlib.h>

#include "tests/unit/xs_test.h"

static void test_edges(void)
{
    const int clamp[] = {0, 0, 0, 1, 2, 3, 3, 3};
    const int reflect[] = {1, 0, 0, 1, 2, 3, 3, 2};
    for (int i = -2; i <= 5; i++) {
        XS_CHECK_INT(xs_filter_edge_index(i, 4, XS_FILTER_EDGE_CLAMP), clamp[i + 2]);
        XS_CHECK_INT(xs_filter_edge_index(i, 4, XS_FILTER_EDGE_REFLECT), reflect[i + 2]);
    }
    /* Reflection repeats with period 2n, so any offset lands in the image. */
    XS_CHECK_INT(xs_filter_reflect(-7, 2), 1);
    XS_CHECK_INT(xs_filter_reflect(9, 2), 1);
    XS_CHECK_INT(xs_filter_reflect(5, 1), 0);
    XS_CHECK_INT(xs_filter_clamp(100, 1), 0);
}

static void test_gauss(void)
{
    double k[13], n[13];
    double sum = xs_filter_gauss(k, 6, 7.0 / 3.0);
    xs_filter_gauss_norm(n, 6, 7.0 / 3.0);
    double s = 0.0, t = 0.0;
    for (int i = 0; i < 13; i++) {
        s += k[i];
        t += n[i];
        XS_CHECK(k[i] == k[12 - i]);
        XS_CHECK(n[i] == k[i] / sum);
    }
    XS_CHECK(s == sum);
    XS_CHECK(k[6] == 1.0);
    XS_CHECK_NEAR(t, 1.0, 1e-15);
    XS_CHECK_NEAR(k[5], exp(-1.0 / (2.0 * (7.0 / 3.0) * (7.0 / 3.0))), 1e-17);
}

/* The reference, in double and in float at once: each output sums over the vertical taps of
 * (the sum over the horizontal taps), both from 0 in tap order, as filter.h promises. */
static void direct(const double *in, const float *fin, int w, int h, const double *kx,
                   const float *fkx, int rx, const double *ky, const float *fky, int ry,
                   xs_filter_edge_t e, int x, int y, double *v, float *fv)
{
    *v = 0.0;
    *fv = 0.0f;
    for (int j = 0; j <= 2 * ry; j++) {
        size_t row = (size_t)xs_filter_edge_index(y + j - ry, h, e) * w;
        double r = 0.0;
        float fr = 0.0f;
        for (int i = 0; i <= 2 * rx; i++) {
            size_t at = row + xs_filter_edge_index(x + i - rx, w, e);
            r += kx[i] * in[at];
            fr += fkx[i] * fin[at];
        }
        *v += ky[j] * r;
        *fv += fky[j] * fr;
    }
}

static void check_case(int w, int h, int rx, int ry, xs_filter_edge_t e)
{
    size_t n = (size_t)w * h;
    double *in = malloc(n * sizeof *in), *out = malloc(n * sizeof *out);
    double *tmp = malloc(n * sizeof *tmp), *kx = malloc((2 * rx + 1) * sizeof *kx);
    double *ky = malloc((2 * ry + 1) * sizeof *ky);
    float *fin = malloc(n * sizeof *fin), *fout = malloc(n * sizeof *fout);
    float *ftmp = malloc(n * sizeof *ftmp), *fkx = malloc((2 * rx + 1) * sizeof *fkx);
    float *fky = malloc((2 * ry + 1) * sizeof *fky);
    double *pad = malloc((w + 2 * rx) * sizeof *pad);
    float *fpad = malloc((w + 2 * rx) * sizeof *fpad);
    unsigned s = 12345u + (unsigned)(w * 31 + h * 7 + rx);
    for (size_t i = 0; i < n; i++) {
        s = s * 1664525u + 1013904223u;
        in[i] = fin[i] = (float)((s >> 8) / 16777216.0);
    }
    xs_filter_gauss_norm(kx, rx, 0.5 + rx / 2.0);
    for (int i = 0; i <= 2 * ry; i++)
        ky[i] = (i - ry) * 0.25; /* odd, like FLIP's derivative filters */
    for (int i = 0; i <= 2 * rx; i++)
        fkx[i] = (float)kx[i];
    for (int i = 0; i <= 2 * ry; i++)
        fky[i] = (float)ky[i];
    xs_filter_sep_d(in, out, tmp, pad, w, h, kx, rx, ky, ry, e);
    xs_filter_sep(fin, fout, ftmp, fpad, w, h, fkx, rx, fky, ry, e);
    int bad = 0, fbad = 0;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double v;
            float fv;
            direct(in, fin, w, h, kx, fkx, rx, ky, fky, ry, e, x, y, &v, &fv);
            bad += out[(size_t)y * w + x] != v;
            fbad += fout[(size_t)y * w + x] != fv;
        }
    if (bad || fbad)
        fprintf(stderr, "w %d h %d rx %d ry %d edge %d: %d double, %d float values differ\n", w, h,
                rx, ry, (int)e, bad, fbad);
    XS_CHECK_INT(bad, 0);
    XS_CHECK_INT(fbad, 0);
    /* In place: out may be in. */
    xs_filter_sep(fin, fin, ftmp, fpad, w, h, fkx, rx, fky, ry, e);
    XS_CHECK(memcmp(fin, fout, n * sizeof *fin) == 0);
    free(in), free(out), free(tmp), free(kx), free(ky);
    free(fin), free(fout), free(ftmp), free(fkx), free(fky), free(pad), free(fpad);
}

static void test_sep(void)
{
    const int sizes[][4] = {{17, 11, 2, 3}, {5, 4, 6, 6},  {1, 1, 3, 2},
                            {64, 3, 0, 5},  {3, 40, 7, 0}, {2, 2, 9, 9}};
    for (int c = 0; c < 6; c++)
        for (int e = 0; e < 2; e++)
            check_case(sizes[c][0], sizes[c][1], sizes[c][2], sizes[c][3], (xs_filter_edge_t)e);
}

int main(void)
{
    XS_RUN(test_edges);
    XS_RUN(test_gauss);
    XS_RUN(test_sep);
    return xs_test_finish();
}
