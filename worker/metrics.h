/*
 * Image metrics for comparing a rendering against a reference: the objective difference metrics
 * of the paper's section 6.1 (MSE and Daly's Visible Differences Predictor, each also as a
 * "percentage of pixels in error") plus the usual companions RMSE, relMSE, PSNR, SSIM and
 * NVIDIA's ꟻLIP. `xsworker compare` (worker/cli_compare.c) and tests/unit/test_metrics.c call
 * them.
 *
 * Every function is pure: two linear-RGB float images of the same size in, numbers (and
 * optionally a per-pixel map the caller owns) out; no I/O, no global state except FFTW's
 * planner (see xs_metric_vdp). Inputs must be finite; negative values are allowed and are
 * clamped to 0 wherever a metric models a display. "ref" is the reference (gold standard),
 * "test" the image under test; the order matters for relMSE, HDR-ꟻLIP (exposures come from the
 * reference) and nothing else.
 *
 * Implementation files: metrics.c (pixel statistics, SSIM, xs_metrics_compute),
 * metric_flip.c (LDR- and HDR-ꟻLIP), metric_vdp.c (Daly's VDP, FFTW3).
 */
#ifndef XS_WORKER_METRICS_H
#define XS_WORKER_METRICS_H

#include <stddef.h>

#include "proto/image.h"

/* A borrowed view of a linear RGB image: three planar, row-major arrays of width * height
 * floats each. The view owns nothing. */
typedef struct xs_rgb_view {
    int width, height;
    const float *r, *g, *b;
} xs_rgb_view_t;

/* Points v at img's "R", "G" and "B" channels over its data window (v->width, v->height are
 * the data window's size). 0, or XS_EINVALID_FIELD naming the missing channel in err. The view
 * borrows img's arrays: it is valid while img is. */
int xs_rgb_view_from_image(const xs_image_t *img, xs_rgb_view_t *v, xs_error_t *err);

/* ---- Pixel statistics (metrics.c). Both views must have the same size (asserted). ---- */

/* Mean over pixels and the three channels of (t - r)^2, on the unclamped linear values. */
double xs_metric_mse(const xs_rgb_view_t *ref, const xs_rgb_view_t *test);
/* sqrt(MSE). */
double xs_metric_rmse(const xs_rgb_view_t *ref, const xs_rgb_view_t *test);
/* Relative MSE: mean over pixels and channels of (t - r)^2 / (r^2 + 0.01), unclamped. The 0.01
 * keeps dark reference pixels from dominating (the usual choice in the rendering literature). */
#define XS_RELMSE_EPSILON 0.01
double xs_metric_relmse(const xs_rgb_view_t *ref, const xs_rgb_view_t *test);
/* PSNR in dB with peak 1.0, computed from the MSE of both images clamped to [0, 1] (the
 * displayable range; HDR values above 1 would make the peak meaningless):
 * 10 log10(1 / MSE_clamped). +INFINITY when the clamped images are identical. */
double xs_metric_psnr(const xs_rgb_view_t *ref, const xs_rgb_view_t *test);

/* Fraction of pixels (in [0, 1]) whose squared error exceeds threshold, the squared error of a
 * pixel being the mean over its three channels of (t - r)^2 on the values clamped to [0, 1]
 * (the MSE "percentage of pixels in error" of the paper's table 2; the paper does not say which
 * threshold it used). */
#define XS_SQ_ERROR_THRESHOLD 0.01 /* an RMS channel error of 0.1, about 26 of 255 codes */
double xs_metric_sq_fraction_over(const xs_rgb_view_t *ref, const xs_rgb_view_t *test,
                                  double threshold);

/* Fraction of the n values of map that exceed threshold (0 for n == 0). */
double xs_metric_fraction_over(const float *map, size_t n, double threshold);

/* Mean SSIM (Wang, Bovik, Sheikh, Simoncelli 2004, "Image quality assessment: from error
 * visibility to structural similarity") on the luminance Y = 0.2126 R + 0.7152 G + 0.0722 B of
 * the images clamped to [0, 1]: 11x11 Gaussian window with sigma 1.5 (normalised to sum 1),
 * K1 = 0.01, K2 = 0.03, dynamic range L = 1. The mean is over the pixels whose whole window lies
 * inside the image (the paper's "valid" region); an image narrower or lower than 11 pixels
 * averages over all pixels with the window clamped to the edge. 0, or XS_ENOMEM. */
int xs_metric_ssim(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, double *ssim);

/* ---- ꟻLIP (metric_flip.c) ---- */

/* Pixels per degree of visual angle ꟻLIP assumes by default: the paper's reference viewing
 * condition (a 0.7 m wide 3840-pixel monitor seen from 0.7 m gives 67.02 ppd), rounded. */
#define XS_FLIP_DEFAULT_PPD 67.0
/* A pixel is "in error" for ꟻLIP when its error exceeds this. ꟻLIP errors are designed to be
 * comparable across images; 0.1 is well above the noise floor of converged renders yet low
 * enough to count any difference an observer notices when flipping between the images. */
#define XS_FLIP_ERROR_THRESHOLD 0.1

/* LDR-ꟻLIP (Andersson et al. 2020, "ꟻLIP: A Difference Evaluator for Alternating Images"): the
 * images are clamped to [0, 1] and taken as the linear values of an sRGB display (clamping
 * then sRGB-encoding, as a PNG preview does, and ꟻLIP's own sRGB decode cancel exactly).
 * map (width * height floats, may be NULL) receives the per-pixel error in [0, 1]; *mean its
 * mean. ppd > 0. LDR-ꟻLIP is symmetric: swapping ref and test gives the same map (both the
 * colour and the feature difference compare the two images symmetrically). 0, or XS_ENOMEM. */
int xs_metric_flip_ldr(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, double ppd, float *map,
                       double *mean);

/* What HDR-ꟻLIP did: the exposures (log2 scale factors) it evaluated. */
typedef struct xs_flip_hdr_info {
    int n_exposures;
    double start_exposure, stop_exposure;
} xs_flip_hdr_info_t;

/* Largest number of exposures HDR-ꟻLIP evaluates; a wider range spaces them more than a stop
 * apart (the paper sets no limit; this keeps a pathological image from taking minutes). */
#define XS_FLIP_HDR_MAX_EXPOSURES 24

/* HDR-ꟻLIP (Andersson, Nilsson, Shirley, Akenine-Möller 2021, "Visualizing Errors in Rendered
 * High Dynamic Range Images"): both images are exposure-scaled by 2^c and tone-mapped with the
 * ACES filmic curve for each of n exposures c spread evenly over [start, stop], which come from
 * the *reference* only; LDR-ꟻLIP is computed per exposure and the per-pixel maximum is the map.
 * Not symmetric in ref and test, because of the reference-derived exposure range. info may be
 * NULL. 0, or XS_ENOMEM. */
int xs_metric_flip_hdr(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, double ppd, float *map,
                       double *mean, xs_flip_hdr_info_t *info);

/* ---- Daly's Visible Differences Predictor (metric_vdp.c) ---- */

/* Viewing and model parameters of the VDP. xs_vdp_params_default fills in the paper's viewing
 * condition (section 6.2.2: a 17" 1280x1024 display seen from 60 cm) and Daly's constants; see
 * metric_vdp.c for where each number comes from. */
typedef struct xs_vdp_params {
    double ppd;             /* pixels per degree of visual angle */
    double distance_m;      /* viewing distance (Daly's CSF accommodation term) */
    double peak_luminance;  /* cd/m^2 of a display value 1.0 */
    double black_luminance; /* cd/m^2 of a display value 0.0 */
    double mask_slope;      /* Daly's masking "learning slope" s, 0.65 .. 1.0 */
    double beta;            /* slope of the Weibull psychometric function */
} xs_vdp_params_t;

/* Pixels per degree of a display with diagonal diag_inch, aspect res_x:res_y and square pixels
 * at res_x x res_y, seen from distance_m, for the pixel at the centre of view. */
double xs_vdp_ppd(double diag_inch, int res_x, int res_y, double distance_m);
void xs_vdp_params_default(xs_vdp_params_t *p);

/* A detection probability above this counts as a visible difference (the usual VDP reading:
 * three observers in four would see it). */
#define XS_VDP_DETECTION_THRESHOLD 0.75

/* Daly 1993, "The visible differences predictor: an algorithm for the assessment of image
 * fidelity". pmap (width * height floats, may be NULL) receives the per-pixel probability of
 * detecting a difference, in [0, 1]; *mean_p its mean and *frac_over the fraction of pixels with
 * P > XS_VDP_DETECTION_THRESHOLD (either may be NULL). p NULL means the defaults. Plans FFTs
 * with FFTW, whose planner is not thread-safe: do not call this concurrently with other FFTW
 * planning. 0, or XS_ENOMEM. */
int xs_metric_vdp(const xs_rgb_view_t *ref, const xs_rgb_view_t *test, const xs_vdp_params_t *p,
                  float *pmap, double *mean_p, double *frac_over);

/* ---- Everything at once (metrics.c) ---- */

typedef struct xs_metrics_options {
    double flip_ppd;       /* XS_FLIP_DEFAULT_PPD */
    double flip_threshold; /* XS_FLIP_ERROR_THRESHOLD */
    double sq_threshold;   /* XS_SQ_ERROR_THRESHOLD */
    xs_vdp_params_t vdp;   /* xs_vdp_params_default */
} xs_metrics_options_t;

void xs_metrics_options_default(xs_metrics_options_t *o);

typedef struct xs_metrics {
    int width, height;
    double mse, rmse, relmse, psnr, ssim;
    double flip_ldr, flip_hdr;  /* mean ꟻLIP errors */
    double flip_pixels_over;    /* fraction of pixels with LDR-ꟻLIP error > flip_threshold */
    double sq_pixels_over;      /* fraction of pixels with squared error > sq_threshold */
    double vdp_mean;            /* mean detection probability */
    double vdp_pixels_over_075; /* fraction of pixels with P > 0.75 */
    xs_flip_hdr_info_t flip_hdr_info;
} xs_metrics_t;

/* Computes every metric. opt NULL means the defaults. flip_map and vdp_map (width * height
 * floats each, may be NULL) receive the LDR-ꟻLIP error map and the VDP probability map.
 * 0, or XS_ENOMEM. */
int xs_metrics_compute(const xs_rgb_view_t *ref, const xs_rgb_view_t *test,
                       const xs_metrics_options_t *opt, xs_metrics_t *out, float *flip_map,
                       float *vdp_map);

#endif
