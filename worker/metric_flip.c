/*
 * ꟻLIP, LDR and HDR, after the papers:
 *   [A20] Andersson, Nilsson, Akenine-Möller, Oskarsson, Åström, Fairchild 2020, "ꟻLIP: A
 *         Difference Evaluator for Alternating Images", Proc. ACM CGIT 3(2) (HPG 2020).
 *   [A21] Andersson, Nilsson, Shirley, Akenine-Möller 2021, "Visualizing Errors in Rendered High
 *         Dynamic Range Images", Eurographics 2021 short papers (HDR-ꟻLIP).
 * Written from the papers' descriptions; no code from the reference implementation.
 *
 * LDR-ꟻLIP per pixel, for linear RGB in [0, 1] seen at `ppd` pixels per degree:
 *   colour pipeline  linear sRGB -> XYZ -> YyCxCz (a linearised CIELAB opponent space); each of
 *                    the three channels is convolved with a spatial contrast sensitivity filter
 *                    (a sum of Gaussians, [A20] section 4.1); back to linear RGB, clamped to
 *                    [0, 1]; -> CIELAB; Hunt adjustment a, b *= 0.01 L; HyAB distance
 *                    |dL| + sqrt(da^2 + db^2); raised to q_c = 0.7 and remapped so that
 *                    distances below p_c of the largest possible one (green vs blue) fill
 *                    [0, p_t) and the rest [p_t, 1].
 *   feature pipeline on the normalised luminance y = Y / Y_white (unfiltered): edges (first
 *                    derivative of a Gaussian) and points (second derivative) of each image;
 *                    dE_f = (max(| |edge_r| - |edge_t| |, | |point_r| - |point_t| |) / sqrt 2)^q_f.
 *   combined         dE = dE_c ^ (1 - dE_f): features sharpen colour differences where edges
 *                    or points differ.
 * Every term compares the two images symmetrically, so LDR-ꟻLIP(r, t) == LDR-ꟻLIP(t, r); the
 * asymmetry of ꟻLIP as a whole comes only from HDR-ꟻLIP taking its exposure range from the
 * reference. Borders: pixels outside the image repeat the edge pixel (clamp-to-edge).
 *
 * HDR-ꟻLIP [A21]: exposures c from c_start = log2(x_85 / max Y_ref) to
 * c_stop = log2(x_85 / median Y_ref), where x_85 is the input the tone mapper maps to 0.85, and
 * N = max(2, ceil(c_stop - c_start)) of them spaced evenly; at each, both images are scaled by
 * 2^c and tone-mapped with the ACES filmic curve (Narkowicz 2015 fit, with his 0.6 input
 * scale, the default tone mapper of [A21]), clamped to [0, 1], and LDR-ꟻLIP'd; the HDR-ꟻLIP
 * map is the per-pixel maximum over exposures.
 */
#include <assert.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

#include "worker/filter.h"
#include "worker/metrics.h"
#include "worker/metrics_internal.h"

/* ---- Colour spaces ---- */

/* Linear sRGB (D65) to CIE XYZ, IEC 61966-2-1. */
static const double RGB2XYZ[3][3] = {
    {0.4124564, 0.3575761, 0.1804375},
    {0.2126729, 0.7151522, 0.0721750},
    {0.0193339, 0.1191920, 0.9503041},
};
/* Its inverse (the standard XYZ-to-sRGB matrix, to 7 digits). */
static const double XYZ2RGB[3][3] = {
    {3.2404542, -1.5371385, -0.4985314},
    {-0.9692660, 1.8760108, 0.0415560},
    {0.0556434, -0.2040259, 1.0572252},
};
/* Reference white: XYZ of RGB (1, 1, 1) under the matrix above, i.e. D65 with Y = 1. Using the
 * matrix's own row sums keeps white exactly neutral (a* = b* = 0, Cx = Cz = 0). */
#define WHITE_X (0.4124564 + 0.3575761 + 0.1804375)
#define WHITE_Y (0.2126729 + 0.7151522 + 0.0721750)
#define WHITE_Z (0.0193339 + 0.1191920 + 0.9503041)

static void mat3(const double m[3][3], const double in[3], double out[3])
{
    for (int i = 0; i < 3; i++)
        out[i] = m[i][0] * in[0] + m[i][1] * in[1] + m[i][2] * in[2];
}

/* YyCxCz (Kolpatzik & Bouman's linearised CIELAB, [A20] section 4.1):
 * Yy = 116 y - 16, Cx = 500 (x - y), Cz = 200 (y - z) with x, y, z = X/Xn, Y/Yn, Z/Zn. */
static void rgb_to_ycxcz(const double rgb[3], double out[3])
{
    double xyz[3];
    mat3(RGB2XYZ, rgb, xyz);
    double x = xyz[0] / WHITE_X, y = xyz[1] / WHITE_Y, z = xyz[2] / WHITE_Z;
    out[0] = 116.0 * y - 16.0;
    out[1] = 500.0 * (x - y);
    out[2] = 200.0 * (y - z);
}

static void ycxcz_to_rgb(const double ycc[3], double rgb[3])
{
    double y = (ycc[0] + 16.0) / 116.0;
    double xyz[3] = {(ycc[1] / 500.0 + y) * WHITE_X, y * WHITE_Y, (y - ycc[2] / 200.0) * WHITE_Z};
    mat3(XYZ2RGB, xyz, rgb);
}

/* CIE 1976 L*a*b* f(t) with delta = 6/29. */
static double lab_f(double t)
{
    const double d = 6.0 / 29.0;
    return t > d * d * d ? cbrt(t) : t / (3.0 * d * d) + 4.0 / 29.0;
}

/* Linear RGB in [0, 1] -> Hunt-adjusted L*a*b*: a and b scaled by 0.01 L ([A20] section 4.1:
 * the Hunt effect, colourfulness falls with lightness). */
static void rgb_to_hunt_lab(const double rgb[3], double lab[3])
{
    double xyz[3];
    mat3(RGB2XYZ, rgb, xyz);
    double fx = lab_f(xyz[0] / WHITE_X), fy = lab_f(xyz[1] / WHITE_Y), fz = lab_f(xyz[2] / WHITE_Z);
    double l = 116.0 * fy - 16.0;
    lab[0] = l;
    lab[1] = 0.01 * l * 500.0 * (fx - fy);
    lab[2] = 0.01 * l * 200.0 * (fy - fz);
}

static double hyab(const double a[3], const double b[3])
{
    double da = a[1] - b[1], db = a[2] - b[2];
    return fabs(a[0] - b[0]) + sqrt(da * da + db * db);
}

/* ---- Constants of [A20] ---- */

/* Colour-difference remapping, [A20] section 4.1: exponent q_c, and the fraction p_c of the
 * largest distance that maps to p_t. */
#define FLIP_QC 0.7
#define FLIP_PC 0.4
#define FLIP_PT 0.95
/* Feature pipeline, [A20] section 4.2: exponent q_f = 0.5 (applied as a square root in
 * flip_combine), and the edge/point filter width w in degrees, the Gaussian's sigma being
 * 0.5 w (in pixels: 0.5 w ppd). */
#define FLIP_FEATURE_W 0.082

/* The contrast sensitivity functions, [A20] section 4.1 / table: in frequency
 * A(f) = a1 exp(-b1 f^2) + a2 exp(-b2 f^2) (f in cycles/degree), in space
 * S(r) = a1 sqrt(pi/b1) exp(-pi^2 r^2 / b1) + a2 sqrt(pi/b2) exp(-pi^2 r^2 / b2) (r in degrees),
 * sampled at 1/ppd and normalised to sum 1. Order: Yy (achromatic), Cx (red-green), Cz
 * (blue-yellow). */
static const struct flip_csf {
    double a1, b1, a2, b2;
} FLIP_CSF[3] = {
    {1.0, 0.0047, 0.0, 1.0e-5},
    {1.0, 0.0053, 0.0, 1.0e-5},
    {34.1, 0.04, 13.5, 0.025},
};
#define FLIP_CSF_B_MAX 0.04

/* The largest HyAB distance, between Hunt-adjusted green and blue, raised to q_c. */
static double flip_cmax(void)
{
    const double green[3] = {0.0, 1.0, 0.0}, blue[3] = {0.0, 0.0, 1.0};
    double lg[3], lb[3];
    rgb_to_hunt_lab(green, lg);
    rgb_to_hunt_lab(blue, lb);
    return pow(hyab(lg, lb), FLIP_QC);
}

/* [A20]'s remapping of a q_c-compressed distance e into [0, 1]. */
static double flip_remap(double e, double cmax)
{
    double knee = FLIP_PC * cmax, v;
    if (e < knee)
        v = FLIP_PT / knee * e;
    else
        v = FLIP_PT + (e - knee) / (cmax - knee) * (1.0 - FLIP_PT);
    return v > 1.0 ? 1.0 : v;
}

/* ---- Filters ---- */

#define FLIP_MAX_RADIUS 512 /* a ppd of ~3000; far beyond any display */

typedef struct flip_filters {
    double ppd;
    /* CSF: per channel up to two separable Gaussian terms with 1D kernels csf_k[c][term] of
     * radius csf_r, and weights csf_w[c][term] that make the 2D kernel sum to 1. */
    int csf_r;
    int csf_terms[3];
    float *csf_k[3][2];
    double csf_w[3][2];
    /* Features: normalised Gaussian g, first derivative dx, second derivative ddx, radius f_r. */
    int f_r;
    float *g, *dx, *ddx;
    double cmax;
    float *storage;
} flip_filters_t;

static void flip_filters_free(flip_filters_t *f)
{
    free(f->storage);
}

static int flip_filters_init(flip_filters_t *f, double ppd)
{
    assert(ppd > 0.0 && isfinite(ppd));
    memset(f, 0, sizeof *f);
    f->ppd = ppd;
    /* The CSF kernel spans 3 standard deviations of the widest Gaussian: exp(-pi^2 r^2 / b) has
     * sigma = sqrt(b / (2 pi^2)) degrees. */
    double sigma_csf = sqrt(FLIP_CSF_B_MAX / (2.0 * M_PI * M_PI)) * ppd;
    f->csf_r = (int)fmin(ceil(3.0 * sigma_csf), FLIP_MAX_RADIUS);
    double sigma_f = 0.5 * FLIP_FEATURE_W * ppd;
    f->f_r = (int)fmin(ceil(3.0 * sigma_f), FLIP_MAX_RADIUS);
    int nc = 2 * f->csf_r + 1, nf = 2 * f->f_r + 1;
    f->storage = malloc(((size_t)6 * (size_t)nc + (size_t)3 * (size_t)nf) * sizeof(float));
    if (!f->storage)
        return XS_ENOMEM;
    float *p = f->storage;

    for (int c = 0; c < 3; c++) {
        const struct flip_csf *s = &FLIP_CSF[c];
        double a[2] = {s->a1, s->a2}, b[2] = {s->b1, s->b2};
        double total = 0.0, sums[2] = {0.0, 0.0};
        int nt = 0;
        for (int t = 0; t < 2; t++) {
            if (a[t] == 0.0)
                continue;
            float *k = p;
            p += nc;
            for (int i = -f->csf_r; i <= f->csf_r; i++) {
                double r = i / ppd; /* degrees */
                k[i + f->csf_r] = (float)exp(-M_PI * M_PI * r * r / b[t]);
                sums[nt] += k[i + f->csf_r];
            }
            f->csf_k[c][nt] = k;
            /* The 2D term is amp * k(x) k(y), amp = a sqrt(pi / b) as [A20] writes S. */
            f->csf_w[c][nt] = a[t] * sqrt(M_PI / b[t]);
            total += f->csf_w[c][nt] * sums[nt] * sums[nt];
            nt++;
        }
        f->csf_terms[c] = nt;
        for (int t = 0; t < nt; t++)
            f->csf_w[c][t] /= total;
    }

    /* Edge and point filters, [A20] section 4.2: the 2D first derivative -x g(x) g(y) is scaled
     * so its positive weights sum to 1 (its negative ones then sum to -1); the second derivative
     * (x^2 / sigma^2 - 1) g(x) g(y) has its positive and its negative weights scaled separately
     * to 1 and -1, so it sums to 0. Both are separable: g normalised to sum 1 along the other
     * axis, the 1D derivative normalised on its own. */
    f->g = p;
    f->dx = p + nf;
    f->ddx = p + 2 * nf;
    double gauss[2 * FLIP_MAX_RADIUS + 1];
    double gsum = xs_filter_gauss(gauss, f->f_r, sigma_f), dpos = 0.0, ddpos = 0.0, ddneg = 0.0;
    for (int i = -f->f_r; i <= f->f_r; i++) {
        double x = i, g = gauss[i + f->f_r];
        double d = -x * g, dd = (x * x / (sigma_f * sigma_f) - 1.0) * g;
        f->g[i + f->f_r] = (float)g;
        f->dx[i + f->f_r] = (float)d;
        f->ddx[i + f->f_r] = (float)dd;
        if (d > 0)
            dpos += d;
        if (dd > 0)
            ddpos += dd;
        else
            ddneg -= dd;
    }
    /* g is normalised after its rounding to float (by the double sum of the unrounded
     * values): FLIP's values depend on it to the last bit, so it stays. */
    for (int i = 0; i < nf; i++) {
        f->g[i] = (float)(f->g[i] / gsum);
        f->dx[i] = dpos > 0 ? (float)(f->dx[i] / dpos) : 0.0f;
        f->ddx[i] = f->ddx[i] > 0 ? (float)(f->ddx[i] / ddpos)
                    : ddneg > 0   ? (float)(f->ddx[i] / ddneg)
                                  : 0.0f;
    }
    f->cmax = flip_cmax();
    return 0;
}

/* ---- One image through both pipelines ---- */

/* How the linear input becomes display values in [0, 1]. */
typedef struct flip_display {
    bool tonemap; /* ACES after scaling (HDR-ꟻLIP); else clamp only (LDR-ꟻLIP) */
    double scale; /* 2^exposure */
} flip_display_t;

/* Narkowicz 2015 ACES filmic fit, y = x (a x + b) / (x (c x + d) + e), evaluated at 0.6 x. */
#define ACES_A 2.51
#define ACES_B 0.03
#define ACES_C 2.43
#define ACES_D 0.59
#define ACES_E 0.14
#define ACES_PRESCALE 0.6

static double aces(double x)
{
    x *= ACES_PRESCALE;
    return x * (ACES_A * x + ACES_B) / (x * (ACES_C * x + ACES_D) + ACES_E);
}

/* The x >= 0 with aces(x) = t, for 0 < t < ACES_A / ACES_C: the positive root of
 * (A - t C) u^2 + (B - t D) u - t E = 0 in u = 0.6 x. */
static double aces_inverse(double t)
{
    double qa = ACES_A - t * ACES_C, qb = ACES_B - t * ACES_D, qc = -t * ACES_E;
    double u = (-qb + sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa);
    return u / ACES_PRESCALE;
}

static double to_display(const flip_display_t *d, double v)
{
    if (d->tonemap) {
        v *= d->scale;
        v = v > 0.0 ? aces(v) : 0.0;
    }
    return xs_metric__clamp01(v);
}

/* Per-image pipeline output: Hunt-adjusted Lab of the CSF-filtered image (3 planes) and the
 * edge and point magnitudes. */
typedef struct flip_prepared {
    float *lab[3];
    float *edge, *point;
} flip_prepared_t;

/* Scratch: 5 planes (3 YyCxCz, 1 filter output, 1 convolution temporary) + 1 for a second
 * CSF term, then the convolution's padded row (flip_pad_floats). */
#define FLIP_SCRATCH_PLANES 6

static size_t flip_pad_floats(const flip_filters_t *f, size_t n)
{
    return n + 2 * (size_t)(f->csf_r > f->f_r ? f->csf_r : f->f_r);
}

static void flip_prepare(const flip_filters_t *f, const xs_rgb_view_t *v,
                         const flip_display_t *disp, flip_prepared_t *out, float *scratch)
{
    int w = v->width, h = v->height;
    size_t n = (size_t)w * (size_t)h;
    float *ycc[3] = {scratch, scratch + n, scratch + 2 * n};
    float *filt = scratch + 3 * n, *tmp = scratch + 4 * n, *term = scratch + 5 * n;
    float *pad = scratch + FLIP_SCRATCH_PLANES * n;

    for (size_t i = 0; i < n; i++) {
        double rgb[3] = {to_display(disp, v->r[i]), to_display(disp, v->g[i]),
                         to_display(disp, v->b[i])},
               c[3];
        rgb_to_ycxcz(rgb, c);
        for (int k = 0; k < 3; k++)
            ycc[k][i] = (float)c[k];
    }

    /* Feature pipeline first, on y = (Yy + 16) / 116 = Y / Yn in [0, 1]: reuse filt for y. */
    float *y = filt;
    for (size_t i = 0; i < n; i++)
        y[i] = (ycc[0][i] + 16.0f) / 116.0f;
    int r = f->f_r;
    /* edge = |(dx (x) g) * y, (g (x) dx) * y|, point likewise with ddx. out->lab[] is still
     * free and serves as the second component's buffer. */
    float *gx = out->lab[0], *gy = out->lab[1];
    xs_filter_sep(y, gx, tmp, pad, w, h, f->dx, r, f->g, r, XS_FILTER_EDGE_CLAMP);
    xs_filter_sep(y, gy, tmp, pad, w, h, f->g, r, f->dx, r, XS_FILTER_EDGE_CLAMP);
    for (size_t i = 0; i < n; i++)
        out->edge[i] = sqrtf(gx[i] * gx[i] + gy[i] * gy[i]);
    xs_filter_sep(y, gx, tmp, pad, w, h, f->ddx, r, f->g, r, XS_FILTER_EDGE_CLAMP);
    xs_filter_sep(y, gy, tmp, pad, w, h, f->g, r, f->ddx, r, XS_FILTER_EDGE_CLAMP);
    for (size_t i = 0; i < n; i++)
        out->point[i] = sqrtf(gx[i] * gx[i] + gy[i] * gy[i]);

    /* Colour pipeline: CSF-filter each opponent channel in place. */
    for (int c = 0; c < 3; c++) {
        int rc = f->csf_r;
        for (int t = 0; t < f->csf_terms[c]; t++) {
            const float *k = f->csf_k[c][t];
            float wgt = (float)f->csf_w[c][t];
            xs_filter_sep(ycc[c], t == 0 ? filt : term, tmp, pad, w, h, k, rc, k, rc,
                          XS_FILTER_EDGE_CLAMP);
            if (t == 0)
                for (size_t i = 0; i < n; i++)
                    filt[i] *= wgt;
            else
                for (size_t i = 0; i < n; i++)
                    filt[i] += wgt * term[i];
        }
        memcpy(ycc[c], filt, n * sizeof *filt);
    }
    for (size_t i = 0; i < n; i++) {
        double c[3] = {ycc[0][i], ycc[1][i], ycc[2][i]}, rgb[3], lab[3];
        ycxcz_to_rgb(c, rgb);
        for (int k = 0; k < 3; k++)
            rgb[k] = xs_metric__clamp01(rgb[k]);
        rgb_to_hunt_lab(rgb, lab);
        for (int k = 0; k < 3; k++)
            out->lab[k][i] = (float)lab[k];
    }
}

/* The ꟻLIP error of every pixel from the two prepared images. */
static void flip_combine(const flip_filters_t *f, const flip_prepared_t *a,
                         const flip_prepared_t *b, size_t n, float *map)
{
    for (size_t i = 0; i < n; i++) {
        double la[3] = {a->lab[0][i], a->lab[1][i], a->lab[2][i]};
        double lb[3] = {b->lab[0][i], b->lab[1][i], b->lab[2][i]};
        double ec = flip_remap(pow(hyab(la, lb), FLIP_QC), f->cmax);
        double de = fabs((double)a->edge[i] - b->edge[i]);
        double dp = fabs((double)a->point[i] - b->point[i]);
        double ef = sqrt(fmin(fmax(de, dp) / M_SQRT2, 1.0)); /* ^q_f, q_f = 0.5 */
        map[i] = (float)(ef > 0.0 ? pow(ec, 1.0 - ef) : ec);
    }
}

/* A workspace for one or more LDR-ꟻLIP evaluations of one image size. */
typedef struct flip_work {
    flip_filters_t filters;
    flip_prepared_t prep[2];
    float *scratch, *buf;
} flip_work_t;

static void flip_work_close(flip_work_t *w)
{
    flip_filters_free(&w->filters);
    free(w->buf);
}

static int flip_work_init(flip_work_t *w, size_t n, double ppd)
{
    memset(w, 0, sizeof *w);
    int rc = flip_filters_init(&w->filters, ppd);
    if (rc < 0)
        return rc;
    w->buf = malloc((n * (2 * 5 + FLIP_SCRATCH_PLANES) + flip_pad_floats(&w->filters, n)) *
                    sizeof(float));
    if (!w->buf) {
        flip_filters_free(&w->filters);
        return XS_ENOMEM;
    }
    float *p = w->buf;
    for (int k = 0; k < 2; k++) {
        for (int c = 0; c < 3; c++, p += n)
            w->prep[k].lab[c] = p;
        w->prep[k].edge = p;
        p += n;
        w->prep[k].point = p;
        p += n;
    }
    w->scratch = p;
    return 0;
}

static void flip_run(flip_work_t *w, const xs_rgb_view_t *ref, const xs_rgb_view_t *test,
                     const flip_display_t *disp, float *map)
{
    flip_prepare(&w->filters, ref, disp, &w->prep[0], w->scratch);
    flip_prepare(&w->filters, test, disp, &w->prep[1], w->scratch);
    flip_combine(&w->filters, &w->prep[0], &w->prep[1], (size_t)ref->width * (size_t)ref->height,
                 map);
}

static double map_mean(const float *map, size_t n)
{
    double s = 0.0;
    for (size_t i = 0; i < n; i++)
        s += map[i];
    return s / (double)n;
}

int xs_metric_flip_ldr(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, double ppd, float *map,
                       double *mean)
{
    assert(ref->width == test->width && ref->height == test->height);
    size_t n = (size_t)ref->width * (size_t)ref->height;
    float *own = NULL;
    if (!map && !(map = own = malloc(n * sizeof *map)))
        return XS_ENOMEM;
    flip_work_t w;
    int rc = flip_work_init(&w, n, ppd);
    if (rc < 0) {
        free(own);
        return rc;
    }
    const flip_display_t disp = {.tonemap = false, .scale = 1.0};
    flip_run(&w, ref, test, &disp, map);
    if (mean)
        *mean = map_mean(map, n);
    flip_work_close(&w);
    free(own);
    return 0;
}

/* ---- HDR-ꟻLIP ---- */

static int cmp_float(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

/* The exposure range of [A21] from the reference's luminance Y (Rec. 709 weights, linear,
 * unclamped). A reference with no positive Y has no range: one exposure, 0. When at least half
 * the pixels have Y <= 0 (a mostly black frame, whose plain median 0 would put c_stop at
 * infinity) the median of the positive luminances is used instead. */
static int hdr_exposures(const xs_rgb_view_t *ref, xs_flip_hdr_info_t *info)
{
    size_t n = (size_t)ref->width * (size_t)ref->height, np = 0;
    float *lum = malloc(n * sizeof *lum);
    if (!lum)
        return XS_ENOMEM;
    float ymax = 0.0f;
    for (size_t i = 0; i < n; i++) {
        double y = xs_metric__luminance(ref->r[i], ref->g[i], ref->b[i]);
        if (y > 0.0) {
            lum[np++] = (float)y;
            if (y > ymax)
                ymax = (float)y;
        }
    }
    if (np == 0) {
        free(lum);
        *info = (xs_flip_hdr_info_t){.n_exposures = 1, .start_exposure = 0, .stop_exposure = 0};
        return 0;
    }
    size_t zeros = n - np;
    qsort(lum, np, sizeof *lum, cmp_float);
    double median;
    if (zeros < n / 2) {
        /* Median of all n values, np of them positive and sorted after the zeros. */
        size_t lo = (n - 1) / 2, hi = n / 2;
        median = 0.5 * ((double)lum[lo - zeros] + (double)lum[hi - zeros]);
    } else {
        median = 0.5 * ((double)lum[(np - 1) / 2] + (double)lum[np / 2]);
    }
    free(lum);
    const double x85 = aces_inverse(0.85);
    double start = log2(x85 / ymax), stop = log2(x85 / median);
    double span = ceil(stop - start);
    int count = span > XS_FLIP_HDR_MAX_EXPOSURES ? XS_FLIP_HDR_MAX_EXPOSURES
                : span < 2.0                     ? 2
                                                 : (int)span;
    *info =
        (xs_flip_hdr_info_t){.n_exposures = count, .start_exposure = start, .stop_exposure = stop};
    return 0;
}

int xs_metric_flip_hdr(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, double ppd, float *map,
                       double *mean, xs_flip_hdr_info_t *info)
{
    assert(ref->width == test->width && ref->height == test->height);
    size_t n = (size_t)ref->width * (size_t)ref->height;
    xs_flip_hdr_info_t ex;
    int rc = hdr_exposures(ref, &ex);
    if (rc < 0)
        return rc;
    float *own = NULL, *cur = malloc(n * sizeof *cur);
    if (!cur)
        return XS_ENOMEM;
    if (!map && !(map = own = malloc(n * sizeof *map))) {
        free(cur);
        return XS_ENOMEM;
    }
    flip_work_t w;
    if ((rc = flip_work_init(&w, n, ppd)) < 0) {
        free(own);
        free(cur);
        return rc;
    }
    for (int e = 0; e < ex.n_exposures; e++) {
        double c = ex.n_exposures == 1
                       ? ex.start_exposure
                       : ex.start_exposure +
                             e * (ex.stop_exposure - ex.start_exposure) / (ex.n_exposures - 1);
        const flip_display_t disp = {.tonemap = true, .scale = exp2(c)};
        flip_run(&w, ref, test, &disp, e == 0 ? map : cur);
        if (e > 0)
            for (size_t i = 0; i < n; i++)
                map[i] = fmaxf(map[i], cur[i]);
    }
    if (mean)
        *mean = map_mean(map, n);
    if (info)
        *info = ex;
    flip_work_close(&w);
    free(own);
    free(cur);
    return 0;
}
