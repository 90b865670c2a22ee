/*
 * Daly's Visible Differences Predictor:
 *   [D93] S. Daly 1993, "The visible differences predictor: an algorithm for the assessment of
 *         image fidelity", in Digital Images and Human Vision (A. B. Watson, ed.), MIT Press,
 *         pp. 179-206.
 * Written from the published description of the model, with the constants of [D93] as they
 * are commonly restated (e.g. by Mantiuk, Myszkowski and Seidel 2004, "Visible difference
 * predicator for high dynamic range images", whose HDR-VDP starts from Daly's); no code from
 * other VDP implementations. The stages, each run on both images:
 *
 *   display model    linear RGB clamped to [0, 1] -> luminance Y (Rec. 709 weights) -> cd/m^2:
 *                    L = L_black + (L_peak - L_black) Y, the display of the paper's experiment
 *                    (luminances are not given there; see xs_vdp_params_default).
 *   amplitude non-linearity ([D93] "amplitude nonlinearity", local adaptation: each pixel
 *                    adapts to its own luminance, Daly's most conservative case):
 *                    R = L / (L + c1 L^b), c1 = 12.6, b = 0.63, R in [0, 1).
 *   CSF              R's spectrum (FFTW, r2c) is multiplied by Daly's contrast sensitivity
 *                    S(rho, theta) (absolute sensitivity, peak P = 250), for the adaptation
 *                    luminance l = the reference's mean display luminance, the image area i^2
 *                    in deg^2, the viewing distance d and eccentricity 0. After the CSF a
 *                    signal of contrast c has amplitude c S: the bands are in threshold units.
 *   cortex transform ([D93], after Watson 1987): 6 radial frequency levels, each an octave:
 *                    5 "dom" (difference of mesa) bands, each split by 6 fan filters 30 degrees
 *                    apart, plus an unoriented Gaussian baseband: 31 channels whose filters
 *                    sum to 1 at every frequency. Band images come back by inverse FFT (c2r).
 *   contrast         band / (mean(R) g) of the same image: Daly's global contrast (the mean R
 *                    is the DC term, which the CSF itself removes), divided by the gain
 *                    g = dlnR/dlnL of the non-linearity at the adaptation luminance so that
 *                    the CSF keeps its calibration (our choice; see xs_metric_vdp).
 *   masking          threshold elevation per channel and pixel, [D93]:
 *                    Te(m) = (1 + (k1 (k2 |m|)^s)^b)^(1/b), k1 = 0.0153, k2 = 392.498, b = 4,
 *                    s the "learning slope" (0.65 .. 1; 0.7 here, where the constants put the
 *                    onset of masking at m = 1 threshold unit); mutual masking:
 *                    Te = min(Te(m_ref), Te(m_test)).
 *   psychometric     P_k = 1 - exp(-(|m_test - m_ref| / Te)^beta), Weibull with beta = 3.5
 *                    ([D93]); a difference at threshold is seen with probability 1 - 1/e.
 *   summation        P = 1 - prod_k (1 - P_k) over the 31 channels (probability summation).
 *
 * Approximations and choices of ours: the FFT treats the image as periodic (no padding), so
 * a difference at one edge also shows faintly at the opposite one; the CSF uses one adaptation
 * luminance for the whole image (the local adaptation is in the amplitude non-linearity); the
 * highest band is a high-pass (1 - mesa(1/2)) so the spectrum's corners beyond Nyquist are not
 * dropped; the contrast gain calibration above; channel terms below 1e-12 are skipped (see
 * xs_metric_vdp). The model is achromatic, like Daly's.
 *
 * Calibration (tests/unit/test_vdp_calib.c, docs/VDP.md, with a table of every parameter and
 * its source): a grating in a single channel at the CSF's threshold contrast 1/S reaches
 * P = 1 - 1/e at its crests, as predicted by hand to 4 digits; masking matches Daly's threshold
 * elevation; white noise on grey is flagged on half the pixels at an RMS contrast of about 3.5%
 * (0% at 1.2%, 100% at 12%). Renders of 16 spp of the paper scenes have a median per-pixel
 * relative error near 30%, so P > 0.75 on ~100% of their pixels is the model's honest answer,
 * not saturation: see docs/VDP.md.
 */
#include <assert.h>
#include <fftw3.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "worker/metrics.h"
#include "worker/metrics_internal.h"

/* ---- Parameters ---- */

double xs_vdp_ppd(double diag_inch, int res_x, int res_y, double distance_m)
{
    double width_m = diag_inch * 0.0254 * res_x / hypot((double)res_x, (double)res_y);
    double pitch = width_m / res_x;
    /* Degrees subtended by one pixel at the centre of view. */
    double deg_per_px = 2.0 * atan(0.5 * pitch / distance_m) * 180.0 / M_PI;
    return 1.0 / deg_per_px;
}

/* The paper's section 6.2.2: 17" monitor at 1280x1024 (5:4, so 33.7 cm wide, 0.263 mm
 * pixels), viewed from 60 cm: 39.8 pixels per degree. The paper gives no luminances; 100 cd/m^2
 * peak and 0.5 cd/m^2 black are typical of a CRT in the dimmed room it describes. s and beta
 * are discussed at the top of this file. */
void xs_vdp_params_default(xs_vdp_params_t *p)
{
    p->distance_m = 0.60;
    p->ppd = xs_vdp_ppd(17.0, 1280, 1024, p->distance_m);
    p->peak_luminance = 100.0;
    p->black_luminance = 0.5;
    p->mask_slope = 0.7;
    p->beta = 3.5;
}

/* Amplitude non-linearity constants, [D93]. */
#define VDP_NL_C1 12.6
#define VDP_NL_B 0.63

/* CSF constants, [D93]. */
#define VDP_CSF_P 250.0 /* absolute peak sensitivity */
#define VDP_CSF_EPS 0.9 /* frequency scaling epsilon */
#define VDP_CSF_ECC 0.0 /* eccentricity e in degrees: foveal viewing everywhere */

/* Masking constants, [D93]. */
#define VDP_MASK_K1 0.0153
#define VDP_MASK_K2 392.498
#define VDP_MASK_B 4.0

/* Cortex transform: VDP_LEVELS radial levels (VDP_LEVELS - 1 dom bands and the baseband) and
 * VDP_FANS orientations per dom band, [D93]. */
#define VDP_LEVELS 6
#define VDP_FANS 6

/* ---- CSF ---- */

/* [D93]'s S1(rho, l, i^2): rho in cycles/degree, l in cd/m^2, i2 in deg^2. */
static double csf_s1(double rho, double l, double i2)
{
    if (rho <= 0.0)
        return 0.0;
    double al = 0.801 * pow(1.0 + 0.7 / l, -0.2);
    double bl = 0.3 * pow(1.0 + 100.0 / l, 0.15);
    double low = pow(pow(3.23 * pow(rho * rho * i2, -0.3), 5.0) + 1.0, -0.2);
    double er = VDP_CSF_EPS * rho;
    return low * al * er * exp(-bl * er) * sqrt(1.0 + 0.06 * exp(bl * er));
}

/* [D93]'s S(rho, theta, l, i^2, d, e) = P min(S1(rho / (r_a r_e r_theta)), S1(rho)), with the
 * accommodation r_a = 0.856 d^0.14 (d in metres), eccentricity r_e = 1 / (1 + 0.24 e) and the
 * oblique effect r_theta = 0.11 cos(4 theta) + 0.89. */
static double csf_daly(double rho, double theta, double l, double i2, double d)
{
    double ra = 0.856 * pow(d, 0.14);
    double re = 1.0 / (1.0 + 0.24 * VDP_CSF_ECC);
    double rt = 0.11 * cos(4.0 * theta) + 0.89;
    return VDP_CSF_P * fmin(csf_s1(rho / (ra * re * rt), l, i2), csf_s1(rho, l, i2));
}

/* ---- Cortex filters ---- */

/* Watson's mesa filter: 1 below r - tw/2, 0 above r + tw/2, a raised cosine between;
 * transition width tw = 2r/3 ([D93]). rho is normalised so that 1 is the Nyquist frequency. */
static double mesa(double rho, double r)
{
    double tw = 2.0 * r / 3.0, lo = r - 0.5 * tw;
    if (rho <= lo)
        return 1.0;
    if (rho >= r + 0.5 * tw)
        return 0.0;
    return 0.5 * (1.0 + cos(M_PI * (rho - lo) / tw));
}

/* Radial level k (0-based) at normalised frequency rho. Level 0 is everything above
 * r_1 = 1/2 (a high-pass, so the spectrum's corners beyond Nyquist are kept); levels
 * 1 .. LEVELS-3 are mesa(r_k) - mesa(r_{k+1}) with r_k = 2^-k; level LEVELS-2 is
 * mesa(r_{LEVELS-2}) - baseband; the baseband (LEVELS-1) is Daly's Gaussian with
 * sigma = (r_{LEVELS-1} + tw/2) / 3. Together they sum to 1. */
static double radial_level(int k, double rho)
{
    const double r_base = ldexp(1.0, -(VDP_LEVELS - 1));
    const double sigma = (r_base + r_base / 3.0) / 3.0;
    double base = exp(-rho * rho / (2.0 * sigma * sigma));
    if (k == VDP_LEVELS - 1)
        return base;
    double hi = k == 0 ? 1.0 : mesa(rho, ldexp(1.0, -k));
    double lo = k == VDP_LEVELS - 2 ? base : mesa(rho, ldexp(1.0, -(k + 1)));
    return fmax(hi - lo, 0.0);
}

/* Fan filter l of VDP_FANS at orientation theta (radians, any range): a raised cosine in the
 * angular distance to its centre l * 180/VDP_FANS degrees, of half-width 180/VDP_FANS degrees;
 * orientation is taken modulo 180 degrees (a real image's spectrum is point-symmetric), and
 * neighbouring fans sum to 1. */
static double fan(int l, double theta)
{
    const double tw = M_PI / VDP_FANS;
    double d = fmod(fabs(theta - l * tw), M_PI);
    if (d > 0.5 * M_PI)
        d = M_PI - d;
    return d >= tw ? 0.0 : 0.5 * (1.0 + cos(M_PI * d / tw));
}

/* ---- The predictor ---- */

/* Masking threshold elevation of a channel contrast magnitude am >= 0 (threshold units).
 * Below m_min, where k1 (k2 am)^s < 1e-3, Te is 1 to within 3e-13 and is returned as 1. */
static double threshold_elevation(double am, double s, double m_min)
{
    if (am <= m_min)
        return 1.0;
    double t = VDP_MASK_K1 * exp(s * log(VDP_MASK_K2 * am));
    double t2 = t * t;
    return sqrt(sqrt(1.0 + t2 * t2)); /* (1 + t^b)^(1/b) with b = 4 */
}

/* x^beta, with the default beta = 3.5 without pow. */
static double pow_beta(double x, double beta)
{
    return beta == 3.5 ? x * x * x * sqrt(x) : pow(x, beta);
}

/* d ln R / d ln L of the non-linearity at luminance l: for R = L / (L + c1 L^b),
 * 1 - (L + b c1 L^b) / (L + c1 L^b) = (1 - b) c1 L^b / (L + c1 L^b). */
static double nonlinearity_gain(double l)
{
    double cl = VDP_NL_C1 * pow(l, VDP_NL_B);
    return (1.0 - VDP_NL_B) * cl / (l + cl);
}

/* Display luminance after the amplitude non-linearity, for every pixel of v. Returns the mean
 * display luminance in *mean_lum. */
static void amplitude_nonlinearity(const xs_rgb_view_t *v, const xs_vdp_params_t *p, double *out,
                                   double *mean_lum)
{
    size_t n = (size_t)v->width * (size_t)v->height;
    double sum = 0.0;
    for (size_t i = 0; i < n; i++) {
        double y = xs_metric__luminance(xs_metric__clamp01(v->r[i]), xs_metric__clamp01(v->g[i]),
                                        xs_metric__clamp01(v->b[i]));
        double l = p->black_luminance + (p->peak_luminance - p->black_luminance) * y;
        sum += l;
        out[i] = l > 0.0 ? l / (l + VDP_NL_C1 * pow(l, VDP_NL_B)) : 0.0;
    }
    *mean_lum = sum / (double)n;
}

int xs_metric_vdp(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, const xs_vdp_params_t *p,
                  float *pmap, double *mean_p, double *frac_over)
{
    assert(ref->width == test->width && ref->height == test->height);
    xs_vdp_params_t defaults;
    if (!p) {
        xs_vdp_params_default(&defaults);
        p = &defaults;
    }
    const int w = ref->width, h = ref->height, wc = w / 2 + 1;
    const size_t n = (size_t)w * (size_t)h, nf = (size_t)wc * (size_t)h;
    int rc = XS_ENOMEM;

    double *img[2] = {fftw_malloc(n * sizeof(double)), fftw_malloc(n * sizeof(double))};
    fftw_complex *spec[2] = {fftw_malloc(nf * sizeof(fftw_complex)),
                             fftw_malloc(nf * sizeof(fftw_complex))};
    fftw_complex *work = fftw_malloc(nf * sizeof(fftw_complex));
    double *band[2] = {img[0], img[1]}; /* the spatial images are free once transformed */
    float *radial = malloc(nf * VDP_LEVELS * sizeof *radial);
    float *fans = malloc(nf * VDP_FANS * sizeof *fans);
    double *keep = malloc(n * sizeof *keep); /* prod (1 - P_k) */
    fftw_plan fwd[2] = {NULL, NULL}, inv = NULL;
    if (!img[0] || !img[1] || !spec[0] || !spec[1] || !work || !radial || !fans || !keep)
        goto done;
    /* FFTW_ESTIMATE plans without touching the arrays (and in microseconds). */
    fwd[0] = fftw_plan_dft_r2c_2d(h, w, img[0], spec[0], FFTW_ESTIMATE);
    fwd[1] = fftw_plan_dft_r2c_2d(h, w, img[1], spec[1], FFTW_ESTIMATE);
    inv = fftw_plan_dft_c2r_2d(h, w, work, band[0], FFTW_ESTIMATE);
    if (!fwd[0] || !fwd[1] || !inv)
        goto done;

    double mean_lum[2], mean_r[2];
    const xs_rgb_view_t *views[2] = {ref, test};
    for (int k = 0; k < 2; k++) {
        amplitude_nonlinearity(views[k], p, img[k], &mean_lum[k]);
        fftw_execute(fwd[k]);
        /* The DC term is the sum of R. */
        mean_r[k] = spec[k][0][0] / (double)n;
    }

    /* CSF (with the inverse FFT's 1/n folded in) applied to both spectra; cortex filter
     * tables. Frequencies: column kx is kx / w cycles/pixel, row ky is ky / h or (ky - h) / h. */
    const double l_adapt = fmax(mean_lum[0], 1e-3);
    const double i2 = ((double)w / p->ppd) * ((double)h / p->ppd);
    for (int ky = 0; ky < h; ky++) {
        double fy = (ky <= h / 2 ? ky : ky - h) / (double)h;
        for (int kx = 0; kx < wc; kx++) {
            size_t i = (size_t)ky * (size_t)wc + (size_t)kx;
            double fx = kx / (double)w;
            double rho_px = hypot(fx, fy), theta = atan2(fy, fx);
            double s = csf_daly(rho_px * p->ppd, theta, l_adapt, i2, p->distance_m) / (double)n;
            for (int k = 0; k < 2; k++) {
                spec[k][i][0] *= s;
                spec[k][i][1] *= s;
            }
            double rho_n = 2.0 * rho_px; /* 1 = Nyquist */
            for (int lv = 0; lv < VDP_LEVELS; lv++)
                radial[(size_t)lv * nf + i] = (float)radial_level(lv, rho_n);
            for (int l = 0; l < VDP_FANS; l++)
                fans[(size_t)l * nf + i] = (float)fan(l, theta);
        }
    }

    for (size_t i = 0; i < n; i++)
        keep[i] = 1.0;
    /* Contrast of a band value: divide by the image's mean R (guarded: a black display with
     * black level 0 has R = 0 everywhere, and then no contrast at all), and by the
     * non-linearity's gain g = dlnR/dlnL at the adaptation luminance, so that a luminance
     * contrast c at l_adapt reaches c S threshold units: Daly's CSF is a sensitivity to
     * luminance contrast, and the non-linearity should shape the response, not rescale the
     * CSF (without this, g ~ 0.28 at 50 cd/m^2 would make the model 3-4 times less sensitive
     * than the CSF says). This calibration is ours; [D93] leaves the scaling implicit. */
    const double gain = nonlinearity_gain(l_adapt);
    double to_contrast[2];
    for (int k = 0; k < 2; k++)
        to_contrast[k] = mean_r[k] > 1e-12 ? 1.0 / (mean_r[k] * gain) : 0.0;
    const double s_mask = p->mask_slope, beta = p->beta;
    const double m_min = pow(1e-3 / VDP_MASK_K1, 1.0 / s_mask) / VDP_MASK_K2;
    /* A contrast difference below d_min has (d / Te)^beta < 1e-12 (Te >= 1): its P_k is
     * skipped, which changes P by less than 1e-10 over all channels. */
    const double d_min = pow(1e-12, 1.0 / beta);

    for (int lv = 0; lv < VDP_LEVELS; lv++) {
        int nfan = lv == VDP_LEVELS - 1 ? 1 : VDP_FANS;
        for (int l = 0; l < nfan; l++) {
            const float *rad = radial + (size_t)lv * nf;
            const float *fa = nfan > 1 ? fans + (size_t)l * nf : NULL;
            for (int k = 0; k < 2; k++) {
                for (size_t i = 0; i < nf; i++) {
                    double g = fa ? (double)rad[i] * fa[i] : rad[i];
                    work[i][0] = spec[k][i][0] * g;
                    work[i][1] = spec[k][i][1] * g;
                }
                fftw_execute_dft_c2r(inv, work, band[k]);
            }
            for (size_t i = 0; i < n; i++) {
                double mr = band[0][i] * to_contrast[0], mt = band[1][i] * to_contrast[1];
                double diff = fabs(mt - mr);
                if (diff <= d_min)
                    continue;
                /* Mutual masking, min(Te(m_ref), Te(m_test)): Te grows with |m|. */
                double te = threshold_elevation(fmin(fabs(mr), fabs(mt)), s_mask, m_min);
                keep[i] *= exp(-pow_beta(diff / te, beta)); /* 1 - P_k */
            }
        }
    }

    double sum = 0.0;
    size_t over = 0;
    for (size_t i = 0; i < n; i++) {
        double pd = xs_metric__clamp01(1.0 - keep[i]);
        sum += pd;
        over += pd > XS_VDP_DETECTION_THRESHOLD;
        if (pmap)
            pmap[i] = (float)pd;
    }
    if (mean_p)
        *mean_p = sum / (double)n;
    if (frac_over)
        *frac_over = (double)over / (double)n;
    rc = 0;
done:
    if (inv)
        fftw_destroy_plan(inv);
    for (int k = 1; k >= 0; k--)
        if (fwd[k])
            fftw_destroy_plan(fwd[k]);
    free(keep);
    free(fans);
    free(radial);
    fftw_free(work);
    for (int k = 1; k >= 0; k--) {
        fftw_free(spec[k]);
        fftw_free(img[k]);
    }
    return rc;
}
