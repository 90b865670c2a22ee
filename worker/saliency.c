/*
 * The Itti-Koch-Niebur 1998 saliency model (saliency.h outlines it in numbered steps, which
 * the comments here refer to). The prepass and `xsworker saliency` call xs_saliency_compute on a
 * tone-mapped image of up to a few megapixels, so the code is plain float math over planar
 * buffers: separable filters, no allocation inside any loop over pixels or maps.
 *
 * The work runs in three phases. Phase 1 (serial) turns r, g, b into the level-0 intensity
 * and opponent-colour images and reduces them to level 1. Phase 2 builds the rest of the
 * three Gaussian pyramids, one task each. Phase 3 builds the feature maps and their scale-4
 * sums, one task per channel (intensity, R-G, B-Y, and one per Gabor orientation). Every task
 * writes only its own buffers, and the final combination runs serially in a fixed order, so the
 * result is bit-identical whatever the number of threads.
 *
 * Parameters and where they come from:
 *   - 9 pyramid levels, centres c in {2,3,4}, surrounds s = c + {3,4}, conspicuity and
 *     saliency at scale 4, the colour formulas, the 1/10 luminance threshold, N(.) and the
 *     final 1/3 average: Itti, Koch and Niebur 1998, section 2.
 *   - The pyramid kernel [1 5 10 10 5 1]/32, 6x6 separable: the paper only says "dyadic
 *     Gaussian pyramids"; this is the kernel of the SaliencyToolbox's dyadic pyramids (Walther
 *     and Koch 2006, gaussianSubsample) and of Itti's later descriptions of the model. An
 *     even-length kernel is centred between two fine pixels, which is exactly where a
 *     decimated pixel's centre lies, so the levels do not drift by half a pixel per octave as
 *     they would with the 5-tap [1 4 6 4 1]/16.
 *   - The Gabor filters: period 7 px, envelope standard deviation 7/3 px, elongation 1 and
 *     phases 0 and 90 degrees are the defaults of Walther and Koch's SaliencyToolbox (2006),
 *     the reference Matlab implementation of this model; the 1998 paper gives no values. We
 *     use 13 taps instead of the toolbox's 9 so the envelope is cut at 2.6 sigma rather than
 *     1.7, take the modulus of the quadrature pair (orientation energy, independent of the
 *     phase of an edge), and subtract the even filter's DC response so that a uniform region
 *     gives no orientation signal. The filter is applied to intensity levels 2..8 only
 *     (levels 0 and 1 never enter a centre-surround difference).
 *   - Double opponency: the paper writes RG(c,s) = |(R(c) - G(c)) (-) (G(s) - R(s))|. The
 *     surround term carries the opposite sign because a double-opponent cell's surround is
 *     excited by G and inhibited by R, so centre and surround responses add:
 *     (R - G)(c) + (G - R)(s) = (R - G)(c) - (R - G)(s). We compute |RG(c) - RG(s)| with
 *     RG = R - G, as the authors' own toolkits do. Taking (-) as one more subtraction would
 *     give |RG(c) + RG(s)|, which is largest inside any uniform coloured area and makes a
 *     red disc among green ones *less* salient than its neighbours.
 *   - Pyramids of R - G and B - Y instead of four pyramids R, G, B, Y: the Gaussian pyramid is
 *     linear, so both give the same levels, with half the filtering.
 *   - Interpolation across scales is bilinear on pixel centres with the dyadic factor
 *     f = 2^(s-c): centre pixel x reads the surround at (x + 0.5) / f - 0.5, clamped.
 *   - Every filter (pyramid, envelope, Gabor) extends the image by half-sample symmetric
 *     reflection. The paper does not say; replicating the edge pixel instead makes the frame
 *     of the image look like the end of any texture that touches it, and a uniform array of
 *     bars then has its most salient points along the border.
 */
#include "worker/saliency.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "worker/filter.h"
#include "worker/saliency_internal.h"

#define LEVELS XS_SALIENCY_LEVELS
#define MAP_SCALE XS_SALIENCY_MAP_SCALE
#define C_FIRST 2
#define C_LAST 4
#define DELTA_FIRST 3
#define DELTA_LAST 4
#define N_ORIENT 4
#define GABOR_R 6
#define GABOR_TAPS (2 * GABOR_R + 1)
#define GABOR_PERIOD 7.0
#define GABOR_SIGMA (7.0 / 3.0)
#define MAX_DIM 65536

/* The three pyramids. */
enum { PYR_I, PYR_RG, PYR_BY, N_PYR };
/* Phase-3 tasks, the four expensive orientation tasks first so they start early. */
enum { TASK_O0, TASK_O45, TASK_O90, TASK_O135, TASK_I, TASK_RG, TASK_BY, N_TASKS };

/* One separable complex Gabor filter: h(u, v) = g(u) g(v) exp(i (kx u + ky v)). */
typedef struct gabor {
    float hr[GABOR_TAPS], hi[GABOR_TAPS]; /* horizontal factor, real and imaginary */
    float vr[GABOR_TAPS], vi[GABOR_TAPS]; /* vertical factor */
    float dc;                             /* response of the real part to a constant 1 */
} gabor_t;

typedef struct sal_ctx {
    int w[LEVELS], h[LEVELS];
    float *pyr[N_PYR][LEVELS];       /* levels 1..8; level 0 is never stored */
    float *blur[LEVELS];             /* intensity levels 2..8 under the Gabor envelope */
    float *orient[N_ORIENT][LEVELS]; /* Gabor energy, levels 2..8 */
    float *out4[N_TASKS];            /* each phase-3 task's scale-4 result */
    int n_maps[N_TASKS];
    float envelope[GABOR_TAPS];
    gabor_t gabor[N_ORIENT];
    atomic_int failed;
    float *arena;
} sal_ctx_t;

static inline float clamp01(float v)
{
    /* Written so that NaN, failing both comparisons, becomes 0. */
    return v > 0.0f ? (v < 1.0f ? v : 1.0f) : 0.0f;
}

/* ---- Filters. ---------------------------------------------------------------------------- */

static const float K0 = 1.0f / 32.0f, K1 = 5.0f / 32.0f, K2 = 10.0f / 32.0f;

/* The vertical half of a pyramid step: row = the six source rows r[0..5] weighted by
 * [1 5 10 10 5 1] / 32. */
static void reduce_vertical(const float *const r[6], int sw, float *row)
{
    for (int x = 0; x < sw; x++)
        row[x] = K0 * (r[0][x] + r[5][x]) + K1 * (r[1][x] + r[4][x]) + K2 * (r[2][x] + r[3][x]);
}

/* The horizontal half: destination pixel x reads row[2x-2 .. 2x+3] (edges reflected), centred
 * on 2x + 0.5, the centre of the coarse pixel in fine pixel units. Both branches evaluate the
 * same expression, so a constant row gives a constant result. */
static void reduce_horizontal(const float *row, int sw, float *d, int dw)
{
    for (int x = 0; x < dw; x++) {
        int x0 = 2 * x - 2;
        float p[6];
        if (x0 >= 0 && x0 + 5 < sw) {
            for (int k = 0; k < 6; k++)
                p[k] = row[x0 + k];
        } else {
            for (int k = 0; k < 6; k++)
                p[k] = row[xs_filter_reflect(x0 + k, sw)];
        }
        d[x] = K0 * (p[0] + p[5]) + K1 * (p[1] + p[4]) + K2 * (p[2] + p[3]);
    }
}

/* One pyramid step, filter then keep every other pixel, one output row at a time so no
 * full-size temporary is needed. row: sw floats of scratch. */
static void reduce(const float *src, int sw, int sh, float *dst, int dw, int dh, float *row)
{
    for (int j = 0; j < dh; j++) {
        const float *r[6];
        for (int k = 0; k < 6; k++)
            r[k] = src + (size_t)xs_filter_reflect(2 * j - 2 + k, sh) * sw;
        reduce_vertical(r, sw, row);
        reduce_horizontal(row, sw, dst + (size_t)j * dw, dw);
    }
}

/* Row y of src interpolated horizontally onto the destination grid. */
static void lerp_row(const float *src, int sw, int y, const int *xi, const float *xf, int dw,
                     float *out)
{
    const float *r = src + (size_t)y * sw;
    for (int x = 0; x < dw; x++) {
        int i0 = xi[x], i1 = i0 + (i0 < sw - 1);
        out[x] = r[i0] + xf[x] * (r[i1] - r[i0]);
    }
}

/* Where destination coordinate x (of a grid inv_f times coarser) falls in a source of n
 * samples: index *i and fraction *f, with x + 0.5 = (source + 0.5) / inv_f, clamped. */
static void source_coord(int x, float inv_f, int n, int *i, float *f)
{
    float s = ((float)x + 0.5f) * inv_f - 0.5f;
    if (s < 0.0f)
        s = 0.0f;
    int i0 = (int)s;
    if (i0 >= n - 1) {
        *i = n - 1;
        *f = 0.0f;
    } else {
        *i = i0;
        *f = s - (float)i0;
    }
}

/*
 * Bilinear interpolation of src (sw x sh) onto the finer grid dst (dw x dh) that is f = 1/inv_f
 * times denser: dst pixel x reads src at (x + 0.5) inv_f - 0.5, clamped to [0, sw - 1]. The
 * two source rows around each output row are interpolated horizontally once and kept, so each
 * output row is one linear blend. Scratch: hr (2 dw floats), xi (dw ints), xf (dw floats). The
 * form a + t (b - a) returns a constant source exactly.
 */
static void upsample(const float *src, int sw, int sh, float *dst, int dw, int dh, float inv_f,
                     float *hr, int *xi, float *xf)
{
    for (int x = 0; x < dw; x++)
        source_coord(x, inv_f, sw, &xi[x], &xf[x]);
    float *a = hr, *b = hr + dw;
    int ya = -1, yb = -1;
    for (int y = 0; y < dh; y++) {
        int y0, y1;
        float fy;
        source_coord(y, inv_f, sh, &y0, &fy);
        y1 = y0 + (y0 < sh - 1);
        if (ya != y0) {
            if (yb == y0) {
                float *t = a;
                a = b, b = t;
                ya = y0, yb = -1;
            } else {
                lerp_row(src, sw, y0, xi, xf, dw, a);
                ya = y0;
            }
        }
        if (yb != y1) {
            lerp_row(src, sw, y1, xi, xf, dw, b);
            yb = y1;
        }
        float *d = dst + (size_t)y * dw;
        for (int x = 0; x < dw; x++)
            d[x] = a[x] + fy * (b[x] - a[x]);
    }
}

/* Copies a row into pad[GABOR_R .. GABOR_R + w) and extends it by GABOR_R reflected pixels on
 * each side, so a 13-tap filter can run over it without bounds checks. */
static void pad_row(const float *src, int w, float *pad)
{
    for (int i = 0; i < GABOR_R; i++) {
        pad[i] = src[xs_filter_reflect(i - GABOR_R, w)];
        pad[GABOR_R + w + i] = src[xs_filter_reflect(w + i, w)];
    }
    memcpy(pad + GABOR_R, src, (size_t)w * sizeof *src);
}

/*
 * Gabor orientation energy of one intensity level: out = |z - dc * blur| where
 * z(x, y) = sum_{u,v} g(u) g(v) exp(i (kx u + ky v)) I(x + u, y + v). The complex filter is the
 * product of a horizontal and a vertical complex factor, so it runs as two 1-D passes; the
 * real part's DC response dc * blur is removed, the imaginary (odd) part has none.
 * Scratch: ar, ai (w * h floats), zr, zi (w floats), pad (w + 2 GABOR_R floats).
 */
static void gabor_energy(const gabor_t *gb, const float *img, const float *blur, int w, int h,
                         float *out, float *ar, float *ai, float *zr, float *zi, float *pad)
{
    for (int y = 0; y < h; y++) {
        pad_row(img + (size_t)y * w, w, pad);
        float *pr = ar + (size_t)y * w, *pi = ai + (size_t)y * w;
        for (int x = 0; x < w; x++) {
            float sr = 0.0f, si = 0.0f;
            for (int j = 0; j < GABOR_TAPS; j++) {
                sr += gb->hr[j] * pad[x + j];
                si += gb->hi[j] * pad[x + j];
            }
            pr[x] = sr;
            pi[x] = si;
        }
    }
    for (int y = 0; y < h; y++) {
        memset(zr, 0, (size_t)w * sizeof *zr);
        memset(zi, 0, (size_t)w * sizeof *zi);
        for (int j = 0; j < GABOR_TAPS; j++) {
            size_t off = (size_t)xs_filter_reflect(y + j - GABOR_R, h) * w;
            const float *pr = ar + off, *pi = ai + off;
            float c = gb->vr[j], s = gb->vi[j];
            for (int x = 0; x < w; x++) {
                zr[x] += c * pr[x] - s * pi[x];
                zi[x] += c * pi[x] + s * pr[x];
            }
        }
        const float *b = blur + (size_t)y * w;
        float *o = out + (size_t)y * w;
        for (int x = 0; x < w; x++) {
            float re = zr[x] - gb->dc * b[x];
            o[x] = sqrtf(re * re + zi[x] * zi[x]);
        }
    }
}

/* Builds the envelope and the four oriented filters. Orientation theta is the orientation of
 * the bar the filter prefers, counter-clockwise from horizontal as displayed (rows go down in
 * memory); the wave vector is perpendicular to it: (kx, ky) = k (sin theta, cos theta). */
static void init_gabor(sal_ctx_t *ctx)
{
    double g[GABOR_TAPS];
    xs_filter_gauss_norm(g, GABOR_R, GABOR_SIGMA);
    for (int j = 0; j < GABOR_TAPS; j++)
        ctx->envelope[j] = (float)g[j];
    const double k = 2.0 * M_PI / GABOR_PERIOD;
    for (int o = 0; o < N_ORIENT; o++) {
        double theta = o * M_PI / 4.0;
        double kx = k * sin(theta), ky = k * cos(theta);
        double dcx = 0.0, dcy = 0.0;
        gabor_t *gb = &ctx->gabor[o];
        for (int j = 0; j < GABOR_TAPS; j++) {
            double u = j - GABOR_R;
            gb->hr[j] = (float)(g[j] * cos(kx * u));
            gb->hi[j] = (float)(g[j] * sin(kx * u));
            gb->vr[j] = (float)(g[j] * cos(ky * u));
            gb->vi[j] = (float)(g[j] * sin(ky * u));
            dcx += g[j] * cos(kx * u);
            dcy += g[j] * cos(ky * u);
        }
        /* The sine sums vanish by symmetry, so the DC of the real part is the product. */
        gb->dc = (float)(dcx * dcy);
    }
}

/* ---- N(.) --------------------------------------------------------------------------------- */

/* Rescales m to [0, 1] in place; a flat map becomes zeros and 0 is returned, else 1.
 * *imax receives the index of the first pixel holding the maximum. Dividing (rather than
 * multiplying by the reciprocal) makes the maximum exactly 1. */
static int rescale01(float *m, size_t n, size_t *imax)
{
    float mn = m[0], mx = m[0];
    size_t at = 0;
    for (size_t i = 1; i < n; i++) {
        float v = m[i];
        if (v < mn)
            mn = v;
        if (v > mx) {
            mx = v;
            at = i;
        }
    }
    float range = mx - mn;
    if (!(range > XS_SALIENCY_FLAT_EPS) || !isfinite(range)) {
        memset(m, 0, n * sizeof *m);
        return 0;
    }
    for (size_t i = 0; i < n; i++)
        m[i] = (m[i] - mn) / range;
    if (imax)
        *imax = at;
    return 1;
}

float xs_saliency__normalize(float *map, int w, int h)
{
    size_t n = (size_t)w * h, imax = 0;
    if (!rescale01(map, n, &imax))
        return 0.0f;
    double sum = 0.0;
    int count = 0;
    for (int y = 0; y < h; y++) {
        const float *row = map + (size_t)y * w;
        const float *up = y > 0 ? row - w : NULL, *down = y + 1 < h ? row + w : NULL;
        for (int x = 0; x < w; x++) {
            float v = row[x];
            if (v <= XS_SALIENCY_PEAK_THRESHOLD || (size_t)y * w + x == imax)
                continue;
            bool left = x > 0, right = x + 1 < w;
            /* Neighbours already visited in raster order must be strictly lower. */
            if (left && !(v > row[x - 1]))
                continue;
            if (up && (!(v > up[x]) || (left && !(v > up[x - 1])) || (right && !(v > up[x + 1]))))
                continue;
            /* The others may be equal. */
            if (right && !(v >= row[x + 1]))
                continue;
            if (down && (!(v >= down[x]) || (left && !(v >= down[x - 1])) ||
                         (right && !(v >= down[x + 1]))))
                continue;
            sum += v;
            count++;
        }
    }
    float mbar = count ? (float)(sum / count) : 0.0f;
    float weight = (1.0f - mbar) * (1.0f - mbar);
    for (size_t i = 0; i < n; i++)
        map[i] *= weight;
    return weight;
}

/* ---- Phase 1: the level-0 channels, straight into level 1. ------------------------------- */

static inline float intensity(float r, float g, float b)
{
    return (r + g + b) * (1.0f / 3.0f);
}

/* One row of the level-0 channels I, R - G and B - Y. thr is 1/10 of the image's largest
 * intensity: hue is not perceivable at low luminance, so below it r = g = b = 0. */
static void channel_row(const float *r, const float *g, const float *b, int w, float thr, float *I,
                        float *RG, float *BY)
{
    for (int x = 0; x < w; x++) {
        float rr = clamp01(r[x]), gg = clamp01(g[x]), bb = clamp01(b[x]);
        float v = intensity(rr, gg, bb);
        I[x] = v;
        if (!(v > 0.0f) || v < thr) {
            RG[x] = BY[x] = 0.0f;
            continue;
        }
        float inv = 1.0f / v;
        float rn = rr * inv, gn = gg * inv, bn = bb * inv;
        float R = rn - 0.5f * (gn + bn), G = gn - 0.5f * (rn + bn);
        float B = bn - 0.5f * (rn + gn), Y = 0.5f * (rn + gn) - 0.5f * fabsf(rn - gn) - bn;
        R = R > 0.0f ? R : 0.0f;
        G = G > 0.0f ? G : 0.0f;
        B = B > 0.0f ? B : 0.0f;
        Y = Y > 0.0f ? Y : 0.0f;
        RG[x] = R - G;
        BY[x] = B - Y;
    }
}

/*
 * Level 1 of the three pyramids from r, g, b. Level 0 is never stored whole: it would be the
 * largest buffer of the model (three full-resolution images), and touching that much fresh
 * memory costs more than computing it. Its rows are made on demand into a ring of 8 rows,
 * which always holds the 6 rows (at most 6 consecutive indices) one output row reads.
 */
#define RING 8
static int build_level1(sal_ctx_t *ctx, const float *r, const float *g, const float *b)
{
    int w = ctx->w[0], h = ctx->h[0], w1 = ctx->w[1];
    size_t n = (size_t)w * h;
    float imax = 0.0f;
    for (size_t i = 0; i < n; i++) {
        float v = intensity(clamp01(r[i]), clamp01(g[i]), clamp01(b[i]));
        if (v > imax)
            imax = v;
    }
    float *ring = malloc(((size_t)RING * N_PYR + 1) * w * sizeof *ring);
    if (!ring)
        return -1;
    float *row = ring + (size_t)RING * N_PYR * w;
    int tag[RING];
    for (int k = 0; k < RING; k++)
        tag[k] = -1;
    for (int j = 0; j < ctx->h[1]; j++) {
        const float *rows[N_PYR][6];
        for (int k = 0; k < 6; k++) {
            int y = xs_filter_reflect(2 * j - 2 + k, h), slot = y % RING;
            float *base = ring + (size_t)slot * N_PYR * w;
            if (tag[slot] != y) {
                size_t off = (size_t)y * w;
                channel_row(r + off, g + off, b + off, w, 0.1f * imax, base, base + w,
                            base + 2 * (size_t)w);
                tag[slot] = y;
            }
            for (int p = 0; p < N_PYR; p++)
                rows[p][k] = base + (size_t)p * w;
        }
        for (int p = 0; p < N_PYR; p++) {
            reduce_vertical(rows[p], w, row);
            reduce_horizontal(row, w, ctx->pyr[p][1] + (size_t)j * w1, w1);
        }
    }
    free(ring);
    return 0;
}
#undef RING

/* ---- Phase 2: pyramids. -------------------------------------------------------------------- */

static void pyramid_task(sal_ctx_t *ctx, int p)
{
    size_t need = (size_t)ctx->w[1];
    if (p == PYR_I)
        need += (size_t)ctx->w[C_FIRST] * ctx->h[C_FIRST] + ctx->w[C_FIRST] + 2 * GABOR_R;
    float *scratch = malloc(need * sizeof *scratch);
    if (!scratch) {
        atomic_store(&ctx->failed, 1);
        return;
    }
    for (int l = 1; l + 1 < LEVELS; l++)
        reduce(ctx->pyr[p][l], ctx->w[l], ctx->h[l], ctx->pyr[p][l + 1], ctx->w[l + 1],
               ctx->h[l + 1], scratch);
    if (p == PYR_I) {
        /* The local mean under the Gabor envelope, for the DC correction of the even filter. */
        float *tmp = scratch + ctx->w[1];
        float *pad = tmp + (size_t)ctx->w[C_FIRST] * ctx->h[C_FIRST];
        const float *g = ctx->envelope;
        for (int l = C_FIRST; l < LEVELS; l++)
            xs_filter_sep(ctx->pyr[PYR_I][l], ctx->blur[l], tmp, pad, ctx->w[l], ctx->h[l], g,
                          GABOR_R, g, GABOR_R, XS_FILTER_EDGE_REFLECT);
    }
    free(scratch);
}

/* ---- Phase 3: feature maps and across-scale sums. ------------------------------------------ */

/* A phase-3 task's scratch, sized for the largest centre level (2). */
typedef struct task_scratch {
    float *fmap;    /* the feature map being built */
    float *red[2];  /* reduction towards scale 4: one level-3 and one level-4 buffer */
    float *row;     /* w[2] floats */
    float *hr;      /* 2 w[2] floats */
    float *xf;      /* w[2] floats */
    int *xi;        /* w[2] ints */
    float *ar, *ai; /* Gabor only: w[2] * h[2] floats each */
    float *zr, *zi, *pad;
    void *block;
} task_scratch_t;

static int scratch_init(const sal_ctx_t *ctx, bool gabor, task_scratch_t *t)
{
    size_t w2 = (size_t)ctx->w[C_FIRST], a2 = w2 * ctx->h[C_FIRST];
    size_t a3 = (size_t)ctx->w[3] * ctx->h[3], a4 = (size_t)ctx->w[4] * ctx->h[4];
    size_t floats = a2 + a3 + a4 + 4 * w2;
    if (gabor)
        floats += 2 * a2 + 3 * w2 + 2 * GABOR_R;
    /* Every region holds 4-byte elements, so carving one block keeps all of them aligned. */
    float *f = malloc(floats * sizeof(float) + w2 * sizeof(int));
    *t = (task_scratch_t){.block = f};
    if (!f)
        return -1;
    t->fmap = f, f += a2;
    t->red[0] = f, f += a3;
    t->red[1] = f, f += a4;
    t->row = f, f += w2;
    t->hr = f, f += 2 * w2;
    t->xf = f, f += w2;
    if (gabor) {
        t->ar = f, f += a2;
        t->ai = f, f += a2;
        t->zr = f, f += w2;
        t->zi = f, f += w2;
        t->pad = f, f += w2 + 2 * GABOR_R;
    }
    t->xi = (int *)(void *)f;
    return 0;
}

/* Adds map (at centre level c) to acc (at scale 4), reducing it with the pyramid filter. */
static void add_at_scale4(const sal_ctx_t *ctx, task_scratch_t *t, const float *map, int c,
                          float *acc)
{
    const float *cur = map;
    for (int l = c; l < MAP_SCALE; l++) {
        float *next = t->red[l + 1 - 3];
        reduce(cur, ctx->w[l], ctx->h[l], next, ctx->w[l + 1], ctx->h[l + 1], t->row);
        cur = next;
    }
    size_t n = (size_t)ctx->w[MAP_SCALE] * ctx->h[MAP_SCALE];
    for (size_t i = 0; i < n; i++)
        acc[i] += cur[i];
}

/* The six centre-surround maps |P(c) - P(s)| of one pyramid, each through N and summed into
 * acc at scale 4. Returns how many maps it built. */
static int feature_maps(const sal_ctx_t *ctx, task_scratch_t *t, float *const *pyr, float *acc)
{
    int made = 0;
    for (int c = C_FIRST; c <= C_LAST; c++) {
        for (int d = DELTA_FIRST; d <= DELTA_LAST; d++) {
            int s = c + d;
            upsample(pyr[s], ctx->w[s], ctx->h[s], t->fmap, ctx->w[c], ctx->h[c],
                     1.0f / (float)(1 << d), t->hr, t->xi, t->xf);
            size_t n = (size_t)ctx->w[c] * ctx->h[c];
            const float *centre = pyr[c];
            for (size_t i = 0; i < n; i++)
                t->fmap[i] = fabsf(centre[i] - t->fmap[i]);
            xs_saliency__normalize(t->fmap, ctx->w[c], ctx->h[c]);
            add_at_scale4(ctx, t, t->fmap, c, acc);
            made++;
        }
    }
    return made;
}

static void feature_task(sal_ctx_t *ctx, int task)
{
    bool gabor = task < N_ORIENT;
    task_scratch_t t;
    if (scratch_init(ctx, gabor, &t)) {
        atomic_store(&ctx->failed, 1);
        return;
    }
    float *acc = ctx->out4[task];
    memset(acc, 0, (size_t)ctx->w[MAP_SCALE] * ctx->h[MAP_SCALE] * sizeof *acc);
    if (gabor) {
        float **lev = ctx->orient[task];
        for (int l = C_FIRST; l < LEVELS; l++)
            gabor_energy(&ctx->gabor[task], ctx->pyr[PYR_I][l], ctx->blur[l], ctx->w[l], ctx->h[l],
                         lev[l], t.ar, t.ai, t.zr, t.zi, t.pad);
        ctx->n_maps[task] = feature_maps(ctx, &t, lev, acc);
        /* Per orientation, N of the across-scale sum: the paper sums N(sum N(O(c,s,theta))). */
        xs_saliency__normalize(acc, ctx->w[MAP_SCALE], ctx->h[MAP_SCALE]);
    } else {
        int p = task == TASK_I ? PYR_I : task == TASK_RG ? PYR_RG : PYR_BY;
        ctx->n_maps[task] = feature_maps(ctx, &t, ctx->pyr[p], acc);
    }
    free(t.block);
}

/* ---- Running tasks. ------------------------------------------------------------------------ */

typedef void (*task_fn)(sal_ctx_t *ctx, int task);

typedef struct runner {
    sal_ctx_t *ctx;
    task_fn fn;
    int n;
    atomic_int next;
} runner_t;

static void *runner_main(void *arg)
{
    runner_t *r = arg;
    for (;;) {
        int task = atomic_fetch_add(&r->next, 1);
        if (task >= r->n)
            return NULL;
        r->fn(r->ctx, task);
    }
}

/* Runs tasks 0..n-1 on the calling thread plus up to threads - 1 helpers; a helper that cannot
 * be created just leaves its share to the others. Returns the number of threads that ran. */
static int run_tasks(sal_ctx_t *ctx, task_fn fn, int n, int threads)
{
    runner_t r = {.ctx = ctx, .fn = fn, .n = n};
    atomic_init(&r.next, 0);
    pthread_t tid[N_TASKS];
    int helpers = (threads < n ? threads : n) - 1, started = 0;
    while (started < helpers && !pthread_create(&tid[started], NULL, runner_main, &r))
        started++;
    runner_main(&r);
    for (int i = 0; i < started; i++)
        pthread_join(tid[i], NULL);
    return started + 1;
}

/* ---- The whole model. ---------------------------------------------------------------------- */

static int alloc_ctx(sal_ctx_t *ctx, int width, int height)
{
    ctx->w[0] = width, ctx->h[0] = height;
    for (int l = 1; l < LEVELS; l++) {
        /* Halve, but never below one pixel: small images keep 1x1 levels down to level 8. */
        ctx->w[l] = ctx->w[l - 1] / 2 > 0 ? ctx->w[l - 1] / 2 : 1;
        ctx->h[l] = ctx->h[l - 1] / 2 > 0 ? ctx->h[l - 1] / 2 : 1;
    }
    size_t area[LEVELS], total = 0;
    for (int l = 0; l < LEVELS; l++) {
        area[l] = (size_t)ctx->w[l] * ctx->h[l];
        if (l >= 1)
            total += N_PYR * area[l];
        if (l >= C_FIRST)
            total += (1 + N_ORIENT) * area[l];
    }
    total += N_TASKS * area[MAP_SCALE];
    float *f = malloc(total * sizeof *f);
    if (!f)
        return -1;
    ctx->arena = f;
    for (int l = 1; l < LEVELS; l++) {
        for (int p = 0; p < N_PYR; p++)
            ctx->pyr[p][l] = f, f += area[l];
        if (l >= C_FIRST) {
            ctx->blur[l] = f, f += area[l];
            for (int o = 0; o < N_ORIENT; o++)
                ctx->orient[o][l] = f, f += area[l];
        }
    }
    for (int t = 0; t < N_TASKS; t++)
        ctx->out4[t] = f, f += area[MAP_SCALE];
    return 0;
}

void xs_saliency_close(xs_saliency_t *sal)
{
    if (!sal)
        return;
    free(sal->s);
    free(sal->i);
    free(sal->c);
    free(sal->o);
    *sal = (xs_saliency_t){0};
}

int xs_saliency__compute(const float *r, const float *g, const float *b, int width, int height,
                         int threads, xs_saliency_t *out, xs_saliency__stats_t *stats,
                         xs_error_t *err)
{
    if (!out)
        return xs_error_set(err, XS_EINVALID_FIELD, "saliency", "no output given");
    *out = (xs_saliency_t){0};
    if (!r || !g || !b)
        return xs_error_set(err, XS_EINVALID_FIELD, "saliency", "an input channel is missing");
    if (width < 1 || height < 1 || width > MAX_DIM || height > MAX_DIM)
        return xs_error_set(err, XS_EINVALID_FIELD, "saliency", "image size %dx%d is outside 1..%d",
                            width, height, MAX_DIM);
    if (threads <= 0) {
        long cpus = sysconf(_SC_NPROCESSORS_ONLN);
        threads = cpus > 0 ? (int)(cpus < N_TASKS ? cpus : N_TASKS) : 1;
    }
    if (threads > N_TASKS)
        threads = N_TASKS;

    sal_ctx_t *ctx = calloc(1, sizeof *ctx);
    if (!ctx || alloc_ctx(ctx, width, height)) {
        free(ctx);
        return xs_error_set(err, XS_ENOMEM, "saliency", "out of memory for a %dx%d image", width,
                            height);
    }
    atomic_init(&ctx->failed, 0);
    init_gabor(ctx);

    int rc = 0, used = 1;
    size_t n = (size_t)width * height;
    float *tmp4 = NULL;
    if (build_level1(ctx, r, g, b))
        atomic_store(&ctx->failed, 1);
    if (!atomic_load(&ctx->failed)) {
        int ran = run_tasks(ctx, pyramid_task, N_PYR, threads);
        used = ran > used ? ran : used;
    }
    if (!atomic_load(&ctx->failed)) {
        int ran = run_tasks(ctx, feature_task, N_TASKS, threads);
        used = ran > used ? ran : used;
    }
    int w4 = ctx->w[MAP_SCALE], h4 = ctx->h[MAP_SCALE];
    size_t n4 = (size_t)w4 * h4;
    tmp4 = malloc(4 * n4 * sizeof *tmp4);
    out->s = malloc(n * sizeof *out->s);
    out->i = malloc(n * sizeof *out->i);
    out->c = malloc(n * sizeof *out->c);
    out->o = malloc(n * sizeof *out->o);
    float *row = malloc(3 * (size_t)width * sizeof *row);
    int *xi = malloc((size_t)width * sizeof *xi);
    if (atomic_load(&ctx->failed) || !tmp4 || !out->s || !out->i || !out->c || !out->o || !row ||
        !xi) {
        rc = xs_error_set(err, XS_ENOMEM, "saliency", "out of memory for a %dx%d image", width,
                          height);
        xs_saliency_close(out);
        goto done;
    }

    /* Step 6: the conspicuity maps. Colour and orientation gather their tasks' sums. */
    float *cons[3] = {ctx->out4[TASK_I], ctx->out4[TASK_RG], ctx->out4[TASK_O0]};
    for (size_t i = 0; i < n4; i++) {
        cons[1][i] += ctx->out4[TASK_BY][i];
        cons[2][i] += ctx->out4[TASK_O45][i] + ctx->out4[TASK_O90][i] + ctx->out4[TASK_O135][i];
    }
    /* Display copies, rescaled to [0, 1]; then N of each and their mean, step 7. */
    float *disp[3] = {tmp4, tmp4 + n4, tmp4 + 2 * n4}, *S4 = tmp4 + 3 * n4;
    float weight[3];
    for (int k = 0; k < 3; k++) {
        memcpy(disp[k], cons[k], n4 * sizeof *disp[k]);
        rescale01(disp[k], n4, NULL);
        weight[k] = xs_saliency__normalize(cons[k], w4, h4);
    }
    for (size_t i = 0; i < n4; i++)
        S4[i] = (cons[0][i] + cons[1][i] + cons[2][i]) * (1.0f / 3.0f);
    rescale01(S4, n4, NULL);

    const float *src[4] = {S4, disp[0], disp[1], disp[2]};
    float *dst[4] = {out->s, out->i, out->c, out->o};
    float *xf = row + 2 * (size_t)width;
    const float inv16 = 1.0f / (float)(1 << MAP_SCALE);
    for (int k = 0; k < 4; k++) {
        /* Rescaled again after upsampling, whose samples miss the scale-4 extremes, so that a
         * map that is not flat spans exactly [0, 1]. */
        upsample(src[k], w4, h4, dst[k], width, height, inv16, row, xi, xf);
        rescale01(dst[k], n, NULL);
    }
    out->width = width;
    out->height = height;
    if (stats) {
        *stats = (xs_saliency__stats_t){0};
        stats->intensity_maps = ctx->n_maps[TASK_I];
        stats->color_maps = ctx->n_maps[TASK_RG] + ctx->n_maps[TASK_BY];
        for (int o = 0; o < N_ORIENT; o++)
            stats->orientation_maps += ctx->n_maps[TASK_O0 + o];
        stats->feature_maps = stats->intensity_maps + stats->color_maps + stats->orientation_maps;
        for (int l = 0; l < LEVELS; l++) {
            stats->level_w[l] = ctx->w[l];
            stats->level_h[l] = ctx->h[l];
        }
        stats->weight_i = weight[0];
        stats->weight_c = weight[1];
        stats->weight_o = weight[2];
        stats->threads = used;
    }
done:
    free(xi);
    free(row);
    free(tmp4);
    free(ctx->arena);
    free(ctx);
    return rc;
}

int xs_saliency_compute(const float *r, const float *g, const float *b, int width, int height,
                        int threads, xs_saliency_t *out, xs_error_t *err)
{
    return xs_saliency__compute(r, g, b, width, height, threads, out, NULL, err);
}
