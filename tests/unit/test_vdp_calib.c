/*
 * Calibration tests of Daly's VDP (worker/metric_vdp.c) against numbers computed here by hand
 * from the published model, not from the implementation:
 *
 *  - Threshold: a vertical sine grating at 1/12 cycle per pixel (3.31 cpd at the paper's
 *    39.75 pixels per degree) lies where exactly one cortex channel has gain 1 (the dom band of
 *    level 2 at 2/3 of its mesa radius, fan 0) and every other channel 0. Its contrast in that
 *    channel is the luminance contrast c times Daly's CSF S (restated below from [D93]), so the
 *    detection probability at a pixel of phase x is 1 - exp(-(c S |sin(2 pi x / 12)|)^beta):
 *    at c = 1/S (the CSF's threshold) the grating's crests reach 1 - 1/e. This pins the CSF's
 *    peak normalisation (P = 250), the display luminances, the pixels per degree, the
 *    non-linearity gain correction and beta: a factor 2 error in any of them moves these
 *    probabilities by far more than the tolerances.
 *  - Masking: the same grating as an increment on a masker of the same frequency; the predicted
 *    probability uses Daly's threshold elevation Te(m) of the masker's channel contrast.
 *  - White noise: Gaussian noise of RMS luminance contrast sigma on a uniform field, against the
 *    field. Far below threshold no pixel may be flagged, far above all; the 50% crossing was
 *    predicted at sigma = 3.45% (Parseval: each channel's RMS is sigma times the RMS of S times
 *    its filter over the frequency grid, 12-15 threshold units per unit sigma in the strongest
 *    channels; then probability summation over 31 independent Gaussian channels, by Monte
 *    Carlo) and the test requires it between 2.5% and 4.5%.
 *
 * Why this matters: 16-spp renders of the paper scenes have a per-pixel RMS relative error of
 * 50-130% (see docs/VDP.md), 15-40 times this noise threshold, so a VDP that flags nearly every
 * pixel of them is right; these tests show that it flags nothing when the difference is below
 * the CSF's threshold.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "tests/unit/xs_test.h"
#include "worker/metrics.h"

/* ---- Daly's CSF and masking, restated from [D93] for the hand computations ---- */

static double daly_s1(double rho, double l, double i2)
{
    double a = 0.801 * pow(1.0 + 0.7 / l, -0.2), b = 0.3 * pow(1.0 + 100.0 / l, 0.15);
    double e = 0.9 * rho;
    return pow(pow(3.23 * pow(rho * rho * i2, -0.3), 5.0) + 1.0, -0.2) * a * e * exp(-b * e) *
           sqrt(1.0 + 0.06 * exp(b * e));
}

/* S for a vertical grating (theta = 0, so r_theta = 1), foveal (r_e = 1), at distance d m. */
static double daly_csf(double rho, double l, double i2, double d)
{
    double ra = 0.856 * pow(d, 0.14);
    return 250.0 * fmin(daly_s1(rho / ra, l, i2), daly_s1(rho, l, i2));
}

/* Daly's psychometric slope and the masking slope metric_vdp.c documents, written out here so
 * that a changed default fails these tests instead of moving the predictions with it. */
#define DALY_BETA 3.5
#define DALY_MASK_SLOPE 0.7

/* The viewing condition of docs/VDP.md, likewise written out (the predictions use these, the
 * metric its defaults): the paper's 17" 1280x1024 monitor (0.2634 mm pixels) seen from 60 cm
 * gives 1 / (2 atan(0.1317 mm / 600 mm)) = 39.75 pixels per degree; 100 cd/m^2 for linear 1
 * and 0.5 cd/m^2 for linear 0. */
#define PAPER_PPD 39.75
#define PAPER_DISTANCE_M 0.60
#define DISPLAY_PEAK 100.0
#define DISPLAY_BLACK 0.5

/* Te(m) = (1 + (k1 (k2 m)^s)^b)^(1/b), k1 = 0.0153, k2 = 392.498, b = 4. */
static double daly_te(double m, double s)
{
    return pow(1.0 + pow(0.0153 * pow(392.498 * m, s), 4.0), 0.25);
}

/* ---- Images ---- */

typedef struct img {
    int w, h;
    float *c;
    xs_rgb_view_t v;
} img_t;

/* Grey images: R = G = B share one plane. */
static img_t img_make(int w, int h)
{
    img_t m = {.w = w, .h = h, .c = calloc((size_t)w * (size_t)h, sizeof(float))};
    if (!m.c)
        abort();
    m.v = (xs_rgb_view_t){.width = w, .height = h, .r = m.c, .g = m.c, .b = m.c};
    return m;
}

enum { GW = 252, GH = 96, PERIOD = 12 }; /* 21 whole periods across: one FFT bin */

/* Linear value 0.5 (1 + a sin(2 pi x / 12)). */
static img_t grating(double a)
{
    img_t m = img_make(GW, GH);
    for (int y = 0; y < GH; y++)
        for (int x = 0; x < GW; x++)
            m.c[(size_t)y * GW + (size_t)x] =
                (float)(0.5 * (1.0 + a * sin(2.0 * M_PI * x / PERIOD)));
    return m;
}

typedef struct calib {
    double ppd;
    double lum;    /* display luminance of linear 0.5 */
    double to_lum; /* luminance contrast per unit of linear amplitude a */
    double s;      /* Daly's CSF at the grating's frequency */
} calib_t;

static calib_t calib_make(int w, int h)
{
    calib_t c = {.ppd = PAPER_PPD};
    c.lum = DISPLAY_BLACK + 0.5 * (DISPLAY_PEAK - DISPLAY_BLACK);
    c.to_lum = 0.5 * (DISPLAY_PEAK - DISPLAY_BLACK) / c.lum;
    double i2 = (w / c.ppd) * (h / c.ppd);
    c.s = daly_csf(c.ppd / PERIOD, c.lum, i2, PAPER_DISTANCE_M);
    return c;
}

/* Hand-computed max and mean detection probability of an increment of k threshold contrasts
 * on a masker of mk threshold contrasts (0: a uniform field), over the 12 phases. */
static void predict(double k, double mk, double *pmax, double *pmean)
{
    *pmax = 0.0;
    *pmean = 0.0;
    for (int x = 0; x < PERIOD; x++) {
        double sn = fabs(sin(2.0 * M_PI * x / PERIOD));
        double te = mk > 0.0 ? daly_te(mk * sn, DALY_MASK_SLOPE) : 1.0;
        double pd = 1.0 - exp(-pow(k * sn / te, DALY_BETA));
        *pmax = fmax(*pmax, pd);
        *pmean += pd / PERIOD;
    }
}

static void measure(const img_t *ref, const img_t *test, double *pmax, double *pmean, double *over)
{
    size_t n = (size_t)ref->w * (size_t)ref->h;
    float *map = malloc(n * sizeof *map);
    XS_CHECK(map != NULL);
    XS_CHECK_INT(xs_metric_vdp(&ref->v, &test->v, NULL, map, pmean, over), 0);
    *pmax = 0.0;
    for (size_t i = 0; i < n; i++)
        *pmax = fmax(*pmax, map[i]);
    free(map);
}

/* ---- Tests ---- */

static void test_threshold_grating(void)
{
    calib_t c = calib_make(GW, GH);
    double ct = 1.0 / c.s; /* luminance contrast at threshold */
    fprintf(stderr, "  %.2f cpd, %.1f cd/m^2: S = %.1f, threshold contrast %.5f\n", c.ppd / PERIOD,
            c.lum, c.s, ct);
    /* Daly's CSF near its peak at ~50 cd/m^2 is a little above 200 (P = 250 times S1's peak). */
    XS_CHECK(c.s > 180.0 && c.s < 260.0);
    img_t grey = grating(0.0);
    const double ks[] = {0.5, 1.0, 1.5, 2.0, 3.0};
    for (size_t i = 0; i < sizeof ks / sizeof *ks; i++) {
        img_t t = grating(ks[i] * ct / c.to_lum);
        double pmax, pmean, over, emax, emean;
        measure(&grey, &t, &pmax, &pmean, &over);
        predict(ks[i], 0.0, &emax, &emean);
        fprintf(stderr,
                "  %.1f x threshold: max P %.4f (predicted %.4f), mean P %.4f (%.4f), "
                "P > 0.75 on %.1f%%\n",
                ks[i], pmax, emax, pmean, emean, 100 * over);
        XS_CHECK_NEAR(pmax, emax, 0.03 + 0.05 * emax * (1.0 - emax));
        XS_CHECK_NEAR(pmean, emean, 0.03);
        /* Pixels over 0.75: the phases with |sin| of 0.866 and 1 cross once k >= 1.5, those of
         * 0.5 once k >= 2.2 (k |sin| > ln(4)^(1/3.5) = 1.098). */
        double want = ks[i] < 1.2 ? 0.0 : ks[i] < 2.2 ? 0.5 : 10.0 / 12.0;
        XS_CHECK_NEAR(over, want, 0.01);
        free(t.c);
    }
    free(grey.c);
}

static void test_masking(void)
{
    calib_t c = calib_make(GW, GH);
    double ct = 1.0 / c.s;
    /* A masker of 12 threshold contrasts (about 5.5% contrast) raises Daly's threshold about
     * 5.7 times: an increment of 4 thresholds, certain on a uniform field, is seen at the crests
     * with P = 1 - exp(-(4 / 5.7)^3.5), about 0.27. */
    const double mk = 12.0, k = 4.0;
    img_t mask = grating(mk * ct / c.to_lum), inc = grating((mk + k) * ct / c.to_lum);
    img_t grey = grating(0.0), alone = grating(k * ct / c.to_lum);
    double pmax, pmean, over, emax, emean, gmax, gmean, gover;
    measure(&mask, &inc, &pmax, &pmean, &over);
    predict(k, mk, &emax, &emean);
    measure(&grey, &alone, &gmax, &gmean, &gover);
    fprintf(stderr,
            "  increment of 4 thresholds: on grey max P %.4f, on a 12-threshold masker "
            "max P %.4f (predicted %.4f), mean P %.4f (%.4f)\n",
            gmax, pmax, emax, pmean, emean);
    XS_CHECK(gmax > 0.999);
    XS_CHECK(gover > 0.8);
    XS_CHECK_NEAR(pmax, emax, 0.05);
    XS_CHECK_NEAR(pmean, emean, 0.04);
    XS_CHECK_NEAR(over, 0.0, 0.0);
    free(mask.c);
    free(inc.c);
    free(grey.c);
    free(alone.c);
}

/* Gaussian white noise of RMS luminance contrast sigma on linear 0.5 (splitmix64 +
 * Box-Muller, so the images are the same on every machine up to libm rounding). */
static uint64_t rng_state;
static double rnd(void)
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return ((double)((z ^ (z >> 31)) >> 11) + 0.5) / 9007199254740992.0;
}

static double noise_over(const calib_t *c, const img_t *grey, double sigma, double *mean_p)
{
    img_t t = img_make(grey->w, grey->h);
    rng_state = 42;
    for (size_t i = 0; i < (size_t)t.w * (size_t)t.h; i++) {
        double g = sqrt(-2.0 * log(rnd())) * cos(2.0 * M_PI * rnd());
        t.c[i] = (float)(0.5 * (1.0 + sigma / c->to_lum * g));
    }
    double mean, over;
    XS_CHECK_INT(xs_metric_vdp(&grey->v, &t.v, NULL, NULL, &mean, &over), 0);
    fprintf(stderr, "  white noise, RMS contrast %.4f: P > 0.75 on %.2f%%, mean P %.4f\n", sigma,
            100 * over, mean);
    if (mean_p)
        *mean_p = mean;
    free(t.c);
    return over;
}

static void test_white_noise(void)
{
    calib_t c = calib_make(192, 192);
    img_t grey = img_make(192, 192);
    for (size_t i = 0; i < 192 * 192; i++)
        grey.c[i] = 0.5f;
    /* Far below threshold: no pixel flagged, and the mean probability small too (a per-channel
     * probability floor summed over 31 channels would show here before it shows in the
     * fraction over 0.75). */
    double mean;
    XS_CHECK(noise_over(&c, &grey, 0.005, &mean) < 0.001);
    XS_CHECK(mean < 0.01);
    XS_CHECK(noise_over(&c, &grey, 0.012, &mean) < 0.001);
    XS_CHECK(mean < 0.1);
    double lo = noise_over(&c, &grey, 0.025, NULL), hi = noise_over(&c, &grey, 0.045, NULL);
    XS_CHECK(lo < 0.5);
    XS_CHECK(hi > 0.5);
    XS_CHECK(noise_over(&c, &grey, 0.12, NULL) > 0.999);
    /* The render noise of a 16-spp image is far above all of these (docs/VDP.md). */
    XS_CHECK(noise_over(&c, &grey, 0.5, NULL) > 0.999);
    free(grey.c);
}

/* The defaults xs_metric_vdp uses when given no parameters are the documented ones. */
static void test_defaults(void)
{
    xs_vdp_params_t p;
    xs_vdp_params_default(&p);
    XS_CHECK_NEAR(p.ppd, PAPER_PPD, 0.01);
    XS_CHECK_NEAR(p.distance_m, PAPER_DISTANCE_M, 1e-12);
    XS_CHECK_NEAR(p.peak_luminance, DISPLAY_PEAK, 1e-12);
    XS_CHECK_NEAR(p.black_luminance, DISPLAY_BLACK, 1e-12);
    XS_CHECK_NEAR(p.beta, DALY_BETA, 0.0);
    XS_CHECK_NEAR(p.mask_slope, DALY_MASK_SLOPE, 0.0);
    /* The paper's geometry through xs_vdp_ppd, and one number computed another way: a 19"
     * 1600x1200 (4:3) display has 0.2413 mm pixels; from 50 cm one degree spans
     * 2 * 500 tan(0.5 deg) = 8.7267 mm, 36.17 pixels. */
    XS_CHECK_NEAR(xs_vdp_ppd(17.0, 1280, 1024, 0.60), PAPER_PPD, 0.01);
    XS_CHECK_NEAR(xs_vdp_ppd(19.0, 1600, 1200, 0.50), 36.17, 0.01);
}

int main(void)
{
    XS_RUN(test_defaults);
    XS_RUN(test_threshold_grating);
    XS_RUN(test_masking);
    XS_RUN(test_white_noise);
    return xs_test_finish();
}
