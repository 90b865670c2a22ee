/*
 * Tests of worker/metrics.h and `xsworker compare`: identities on identical images, values
 * computed by hand for uniform pairs, monotonic growth with noise amplitude, the VDP's
 * threshold behaviour on sine gratings, ꟻLIP's symmetry and its HDR/LDR differences, and the
 * command line end to end (EXR in, JSON and PNG out, size mismatch).
 *
 * On ꟻLIP's symmetry: LDR-ꟻLIP compares the two images symmetrically in both pipelines (the
 * HyAB distance of the CSF-filtered colours, and the difference of the two images' edge and
 * point magnitudes), so swapping reference and test must give the same map. HDR-ꟻLIP takes its
 * exposure range from the reference only, so swapping two images of different dynamic range
 * changes it; that is the asymmetry the test checks.
 */
#include <fcntl.h>
#include <stdint.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/exr.h"
#include "tests/unit/xs_test.h"
#include "worker/cli.h"
#include "worker/metrics.h"

/* An owned planar RGB image and its view. */
typedef struct img {
    int w, h;
    float *c[3];
    xs_rgb_view_t v;
} img_t;

static img_t img_make(int w, int h)
{
    img_t m = {.w = w, .h = h};
    for (int k = 0; k < 3; k++) {
        m.c[k] = calloc((size_t)w * (size_t)h, sizeof(float));
        if (!m.c[k])
            abort();
    }
    m.v = (xs_rgb_view_t){.width = w, .height = h, .r = m.c[0], .g = m.c[1], .b = m.c[2]};
    return m;
}

static void img_free(img_t *m)
{
    for (int k = 0; k < 3; k++)
        free(m->c[k]);
}

static size_t npix(const img_t *m)
{
    return (size_t)m->w * (size_t)m->h;
}

static void img_fill(img_t *m, float r, float g, float b)
{
    for (size_t i = 0; i < npix(m); i++) {
        m->c[0][i] = r;
        m->c[1][i] = g;
        m->c[2][i] = b;
    }
}

static img_t img_copy(const img_t *src)
{
    img_t m = img_make(src->w, src->h);
    for (int k = 0; k < 3; k++)
        memcpy(m.c[k], src->c[k], npix(src) * sizeof(float));
    return m;
}

/* A smooth, coloured, textured test image in [0.15, 0.85]. */
static img_t img_pattern(int w, int h)
{
    img_t m = img_make(w, h);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            size_t i = (size_t)y * (size_t)w + (size_t)x;
            double s = sin(x / 7.0) * cos(y / 5.0);
            m.c[0][i] = (float)(0.5 + 0.3 * s);
            m.c[1][i] = (float)(0.4 + 0.25 * sin((x + y) / 11.0));
            m.c[2][i] = (float)(0.3 + 0.15 * (x % 16 < 8));
        }
    return m;
}

/* xorshift64*: a fixed-seed generator so the noise is the same on every run. */
static double rnd(uint64_t *s)
{
    *s ^= *s >> 12;
    *s ^= *s << 25;
    *s ^= *s >> 27;
    return (double)((*s * 2685821657736338717ULL) >> 11) * 0x1.0p-53;
}

/* base + amp * the same uniform noise in [-1, 1) for every amplitude. */
static img_t img_noisy(const img_t *base, double amp)
{
    img_t m = img_copy(base);
    uint64_t s = 0x9E3779B97F4A7C15ULL;
    for (int k = 0; k < 3; k++)
        for (size_t i = 0; i < npix(&m); i++)
            m.c[k][i] += (float)(amp * (2.0 * rnd(&s) - 1.0));
    return m;
}

static double map_max(const float *m, size_t n)
{
    double v = -INFINITY;
    for (size_t i = 0; i < n; i++)
        v = fmax(v, m[i]);
    return v;
}

static double map_min(const float *m, size_t n)
{
    double v = INFINITY;
    for (size_t i = 0; i < n; i++)
        v = fmin(v, m[i]);
    return v;
}

/* ---- Identities ---- */

static void test_identical(void)
{
    img_t a = img_pattern(64, 48), b = img_copy(&a);
    size_t n = npix(&a);
    XS_CHECK_NEAR(xs_metric_mse(&a.v, &b.v), 0.0, 0.0);
    XS_CHECK_NEAR(xs_metric_rmse(&a.v, &b.v), 0.0, 0.0);
    XS_CHECK_NEAR(xs_metric_relmse(&a.v, &b.v), 0.0, 0.0);
    XS_CHECK(isinf(xs_metric_psnr(&a.v, &b.v)) && xs_metric_psnr(&a.v, &b.v) > 0);
    double ssim = -1;
    XS_CHECK_INT(xs_metric_ssim(&a.v, &b.v, &ssim), 0);
    XS_CHECK_NEAR(ssim, 1.0, 1e-6);
    XS_CHECK_NEAR(xs_metric_sq_fraction_over(&a.v, &b.v, 0.0), 0.0, 0.0);

    float *map = malloc(n * sizeof *map);
    double mean = -1;
    XS_CHECK_INT(xs_metric_flip_ldr(&a.v, &b.v, XS_FLIP_DEFAULT_PPD, map, &mean), 0);
    XS_CHECK_NEAR(mean, 0.0, 0.0);
    XS_CHECK_NEAR(map_max(map, n), 0.0, 0.0);
    xs_flip_hdr_info_t info;
    XS_CHECK_INT(xs_metric_flip_hdr(&a.v, &b.v, XS_FLIP_DEFAULT_PPD, map, &mean, &info), 0);
    XS_CHECK_NEAR(mean, 0.0, 0.0);
    XS_CHECK_NEAR(map_max(map, n), 0.0, 0.0);
    XS_CHECK(info.n_exposures >= 2);
    XS_CHECK(info.stop_exposure >= info.start_exposure);

    double mp = -1, over = -1;
    XS_CHECK_INT(xs_metric_vdp(&a.v, &b.v, NULL, map, &mp, &over), 0);
    XS_CHECK_NEAR(map_max(map, n), 0.0, 0.0);
    XS_CHECK_NEAR(mp, 0.0, 0.0);
    XS_CHECK_NEAR(over, 0.0, 0.0);

    xs_metrics_t m;
    XS_CHECK_INT(xs_metrics_compute(&a.v, &b.v, NULL, &m, NULL, NULL), 0);
    XS_CHECK_NEAR(m.mse, 0.0, 0.0);
    XS_CHECK_NEAR(m.ssim, 1.0, 1e-6);
    XS_CHECK_NEAR(m.flip_ldr + m.flip_hdr + m.vdp_mean + m.vdp_pixels_over_075, 0.0, 0.0);
    XS_CHECK_INT(m.width, 64);
    XS_CHECK_INT(m.height, 48);
    free(map);
    img_free(&a);
    img_free(&b);
}

/* ---- Values by hand ---- */

static void test_constant_offset(void)
{
    /* Grey 0.5 against grey 0.6. */
    img_t r = img_make(40, 30), t = img_make(40, 30);
    img_fill(&r, 0.5f, 0.5f, 0.5f);
    img_fill(&t, 0.6f, 0.6f, 0.6f);
    double d = (double)0.6f - (double)0.5f; /* 0.1 up to float rounding */
    XS_CHECK_NEAR(xs_metric_mse(&r.v, &t.v), 0.01, 1e-8);
    XS_CHECK_NEAR(xs_metric_mse(&r.v, &t.v), d * d, 1e-15);
    XS_CHECK_NEAR(xs_metric_rmse(&r.v, &t.v), 0.1, 1e-7);
    XS_CHECK_NEAR(xs_metric_psnr(&r.v, &t.v), 20.0, 1e-5);
    /* relMSE = 0.01 / (0.25 + 0.01). */
    XS_CHECK_NEAR(xs_metric_relmse(&r.v, &t.v), 0.01 / 0.26, 1e-7);
    /* relMSE is not symmetric: swapped, 0.01 / (0.36 + 0.01). */
    XS_CHECK_NEAR(xs_metric_relmse(&t.v, &r.v), 0.01 / 0.37, 1e-7);
    /* SSIM of two constants: only the luminance term survives,
     * (2 * 0.5 * 0.6 + C1) / (0.25 + 0.36 + C1), C1 = 1e-4. */
    double ssim;
    XS_CHECK_INT(xs_metric_ssim(&r.v, &t.v, &ssim), 0);
    XS_CHECK_NEAR(ssim, (0.6 + 1e-4) / (0.61 + 1e-4), 1e-6);
    /* Every pixel has squared error 0.01. */
    XS_CHECK_NEAR(xs_metric_sq_fraction_over(&r.v, &t.v, 0.005), 1.0, 0.0);
    XS_CHECK_NEAR(xs_metric_sq_fraction_over(&r.v, &t.v, 0.02), 0.0, 0.0);

    /* Uniform images: the CSF filters are normalised and the borders repeat, so the colour
     * pipeline sees the plain colours and there are no features; ꟻLIP is the remapped HyAB
     * distance. L* of grey 0.5 and 0.6: 76.069 and 81.838; cmax = 203.297^0.7 = 41.2755;
     * 5.769^0.7 = 3.4081 < 0.4 cmax, so the error is 0.95 / (0.4 cmax) * 3.4081 = 0.19622. */
    double mean;
    XS_CHECK_INT(xs_metric_flip_ldr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &mean), 0);
    XS_CHECK_NEAR(mean, 0.196218, 2e-4);
    /* Black against white: HyAB 100, 100^0.7 = 25.119 > 0.4 cmax:
     * 0.95 + (25.119 - 16.510) / (41.275 - 16.510) * 0.05 = 0.96738. */
    img_fill(&r, 0, 0, 0);
    img_fill(&t, 1, 1, 1);
    XS_CHECK_INT(xs_metric_flip_ldr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &mean), 0);
    XS_CHECK_NEAR(mean, 0.967381, 2e-4);
    /* A chromatic pair, (0.2, 0.3, 0.4) against (0.4, 0.3, 0.2): 0.493746. */
    img_fill(&r, 0.2f, 0.3f, 0.4f);
    img_fill(&t, 0.4f, 0.3f, 0.2f);
    XS_CHECK_INT(xs_metric_flip_ldr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &mean), 0);
    XS_CHECK_NEAR(mean, 0.493746, 2e-4);
    /* A uniform difference has no spatial structure: Daly's CSF is 0 at DC, so the VDP, a
     * detector of patterns, sees nothing. */
    double over;
    XS_CHECK_INT(xs_metric_vdp(&r.v, &t.v, NULL, NULL, NULL, &over), 0);
    XS_CHECK_NEAR(over, 0.0, 0.0);
    img_free(&r);
    img_free(&t);

    /* PSNR clamps: values above 1 in both images compare equal. */
    r = img_make(8, 8);
    t = img_make(8, 8);
    img_fill(&r, 2.0f, 3.0f, 1.5f);
    img_fill(&t, 5.0f, 1.0f, 9.0f);
    XS_CHECK(isinf(xs_metric_psnr(&r.v, &t.v)));
    XS_CHECK(xs_metric_mse(&r.v, &t.v) > 1.0);
    img_free(&r);
    img_free(&t);
}

static void test_helpers(void)
{
    const float m[5] = {0.0f, 0.05f, 0.1f, 0.2f, 0.9f};
    XS_CHECK_NEAR(xs_metric_fraction_over(m, 5, 0.15), 0.4, 1e-12);
    XS_CHECK_NEAR(xs_metric_fraction_over(m, 5, 0.9), 0.0, 0.0);
    XS_CHECK_NEAR(xs_metric_fraction_over(m, 0, 0.1), 0.0, 0.0);
    /* The paper's display: 17" at 1280x1024 from 60 cm. */
    XS_CHECK_NEAR(xs_vdp_ppd(17.0, 1280, 1024, 0.6), 39.76, 0.05);
    xs_vdp_params_t p;
    xs_vdp_params_default(&p);
    XS_CHECK_NEAR(p.ppd, 39.76, 0.05);
    XS_CHECK_NEAR(p.beta, 3.5, 0.0);

    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(4, 3, 0, 0, 4, 3, &img), 0);
    xs_image_add_channel(img, "R");
    xs_image_add_channel(img, "G");
    xs_rgb_view_t v;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_rgb_view_from_image(img, &v, &err), XS_EINVALID_FIELD);
    XS_CHECK_CONTAINS(err.message, "\"B\"");
    xs_image_add_channel(img, "B");
    XS_CHECK_INT(xs_rgb_view_from_image(img, &v, NULL), 0);
    XS_CHECK_INT(v.width, 4);
    XS_CHECK_INT(v.height, 3);
    XS_CHECK(v.b == img->data[2]);
    xs_image_free(img);
}

/* ---- Monotonic in the noise amplitude ---- */

static void test_monotonic_noise(void)
{
    enum { N = 4 };
    const double amp[N] = {0.005, 0.02, 0.08, 0.2};
    img_t base = img_pattern(96, 96);
    xs_metrics_t m[N];
    for (int k = 0; k < N; k++) {
        img_t t = img_noisy(&base, amp[k]);
        XS_CHECK_INT(xs_metrics_compute(&base.v, &t.v, NULL, &m[k], NULL, NULL), 0);
        img_free(&t);
    }
    for (int k = 1; k < N; k++) {
        XS_CHECK(m[k].mse > m[k - 1].mse);
        XS_CHECK(m[k].rmse > m[k - 1].rmse);
        XS_CHECK(m[k].relmse > m[k - 1].relmse);
        XS_CHECK(m[k].psnr < m[k - 1].psnr);
        XS_CHECK(m[k].ssim < m[k - 1].ssim);
        XS_CHECK(m[k].flip_ldr > m[k - 1].flip_ldr);
        XS_CHECK(m[k].flip_hdr > m[k - 1].flip_hdr);
        XS_CHECK(m[k].flip_pixels_over >= m[k - 1].flip_pixels_over);
        XS_CHECK(m[k].sq_pixels_over >= m[k - 1].sq_pixels_over);
        XS_CHECK(m[k].vdp_mean > m[k - 1].vdp_mean);
        XS_CHECK(m[k].vdp_pixels_over_075 >= m[k - 1].vdp_pixels_over_075);
    }
    /* Uniform noise of amplitude a has MSE a^2 / 3 (no clamping here). */
    XS_CHECK_NEAR(m[3].mse, 0.04 / 3.0, 0.04 / 3.0 * 0.02);
    /* The weakest noise (+-0.005, about 1 code value) is invisible, the strongest obvious. */
    XS_CHECK(m[0].vdp_pixels_over_075 < 0.01);
    XS_CHECK(m[N - 1].vdp_pixels_over_075 > 0.5);
    XS_CHECK(m[0].flip_pixels_over < 0.01);
    XS_CHECK(m[N - 1].flip_pixels_over > 0.5);
    XS_CHECK(m[0].ssim > 0.99);
    for (int k = 0; k < N; k++)
        fprintf(stderr,
                "  noise %.3f: mse %.3g psnr %.2f ssim %.4f flip %.4f/%.4f vdp %.4f (%.2f%%)\n",
                amp[k], m[k].mse, m[k].psnr, m[k].ssim, m[k].flip_ldr, m[k].flip_hdr, m[k].vdp_mean,
                100 * m[k].vdp_pixels_over_075);
    img_free(&base);
}

/* ---- The VDP on gratings ---- */

/* Mid-grey (linear 0.5) with a vertical sine grating of Michelson contrast c at cpd cycles per
 * degree of the default viewing condition. */
static img_t grating(int w, int h, double cpd, double c)
{
    xs_vdp_params_t p;
    xs_vdp_params_default(&p);
    double f = cpd / p.ppd; /* cycles per pixel */
    img_t m = img_make(w, h);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            float v = (float)(0.5 * (1.0 + c * sin(2.0 * M_PI * f * x)));
            size_t i = (size_t)y * (size_t)w + (size_t)x;
            m.c[0][i] = m.c[1][i] = m.c[2][i] = v;
        }
    return m;
}

static void test_vdp_gratings(void)
{
    img_t grey = grating(256, 256, 4.0, 0.0);
    img_t weak = grating(256, 256, 4.0, 0.001), strong = grating(256, 256, 4.0, 0.2);
    size_t n = npix(&grey);
    float *pm = malloc(n * sizeof *pm);
    double mean, over;
    XS_CHECK_INT(xs_metric_vdp(&grey.v, &weak.v, NULL, pm, &mean, &over), 0);
    fprintf(stderr, "  grating 4 cpd contrast 0.001: P > 0.75 on %.3f%%, mean P %.3g\n", 100 * over,
            mean);
    XS_CHECK(over < 0.01);
    XS_CHECK(map_min(pm, n) >= 0.0 && map_max(pm, n) <= 1.0);
    XS_CHECK_INT(xs_metric_vdp(&grey.v, &strong.v, NULL, pm, &mean, &over), 0);
    fprintf(stderr, "  grating 4 cpd contrast 0.2:   P > 0.75 on %.3f%%, mean P %.3g\n", 100 * over,
            mean);
    XS_CHECK(over > 0.5);
    XS_CHECK(map_min(pm, n) >= 0.0 && map_max(pm, n) <= 1.0);
    /* The mutual masking and the contrast difference are symmetric, so is P here (the CSF's
     * adaptation luminance comes from the reference, equal for these two). */
    double over2;
    XS_CHECK_INT(xs_metric_vdp(&strong.v, &grey.v, NULL, NULL, NULL, &over2), 0);
    XS_CHECK_NEAR(over2, over, 0.01);
    /* Masking: the same weak-to-strong step is harder to see on top of a strong grating than
     * on a uniform field. A contrast step of 0.01 at 4 cpd: */
    img_t c1 = grating(256, 256, 4.0, 0.01), s1 = grating(256, 256, 4.0, 0.21);
    double on_grey, on_mask;
    XS_CHECK_INT(xs_metric_vdp(&grey.v, &c1.v, NULL, NULL, &on_grey, NULL), 0);
    XS_CHECK_INT(xs_metric_vdp(&strong.v, &s1.v, NULL, NULL, &on_mask, NULL), 0);
    fprintf(stderr, "  contrast step 0.01: mean P %.3g on grey, %.3g on a 0.2 grating\n", on_grey,
            on_mask);
    XS_CHECK(on_mask < on_grey);
    img_free(&c1);
    img_free(&s1);
    free(pm);
    img_free(&grey);
    img_free(&weak);
    img_free(&strong);
}

/* ---- ꟻLIP symmetry, HDR vs LDR ---- */

static void test_flip_symmetry(void)
{
    img_t a = img_pattern(80, 60), b = img_noisy(&a, 0.1);
    /* Also a structural change: a bright square only in b. */
    for (int y = 20; y < 30; y++)
        for (int x = 30; x < 45; x++)
            b.c[0][(size_t)y * 80 + (size_t)x] = 0.95f;
    size_t n = npix(&a);
    float *ab = malloc(n * sizeof *ab), *ba = malloc(n * sizeof *ba);
    double mab, mba;
    XS_CHECK_INT(xs_metric_flip_ldr(&a.v, &b.v, XS_FLIP_DEFAULT_PPD, ab, &mab), 0);
    XS_CHECK_INT(xs_metric_flip_ldr(&b.v, &a.v, XS_FLIP_DEFAULT_PPD, ba, &mba), 0);
    double worst = 0;
    for (size_t i = 0; i < n; i++)
        worst = fmax(worst, fabs((double)ab[i] - ba[i]));
    XS_CHECK_NEAR(worst, 0.0, 1e-5);
    XS_CHECK_NEAR(mab, mba, 1e-7);
    XS_CHECK(mab > 0.05);
    XS_CHECK(map_min(ab, n) >= 0.0 && map_max(ab, n) <= 1.0);

    /* HDR-ꟻLIP is not symmetric: its exposures come from the reference. A dim reference and a
     * test with a bright highlight give different exposure ranges when swapped. */
    img_t dim = img_pattern(64, 64), hot = img_copy(&dim);
    for (size_t i = 0; i < npix(&dim); i++)
        for (int k = 0; k < 3; k++)
            dim.c[k][i] *= 0.1f;
    for (int y = 28; y < 36; y++)
        for (int x = 28; x < 36; x++)
            for (int k = 0; k < 3; k++)
                hot.c[k][(size_t)y * 64 + (size_t)x] = 20.0f;
    xs_flip_hdr_info_t i1, i2;
    double h1, h2;
    XS_CHECK_INT(xs_metric_flip_hdr(&dim.v, &hot.v, XS_FLIP_DEFAULT_PPD, NULL, &h1, &i1), 0);
    XS_CHECK_INT(xs_metric_flip_hdr(&hot.v, &dim.v, XS_FLIP_DEFAULT_PPD, NULL, &h2, &i2), 0);
    fprintf(stderr,
            "  HDR-FLIP dim->hot %.4f (%d exposures %.2f..%.2f), hot->dim %.4f "
            "(%d exposures %.2f..%.2f)\n",
            h1, i1.n_exposures, i1.start_exposure, i1.stop_exposure, h2, i2.n_exposures,
            i2.start_exposure, i2.stop_exposure);
    XS_CHECK(fabs(i1.start_exposure - i2.start_exposure) > 1.0);
    XS_CHECK(fabs(h1 - h2) > 1e-3);
    free(ab);
    free(ba);
    img_free(&a);
    img_free(&b);
    img_free(&dim);
    img_free(&hot);
}

static void test_flip_hdr_vs_ldr(void)
{
    /* Above 1: both images clamp to white for LDR-ꟻLIP, HDR-ꟻLIP's exposures reveal them. */
    img_t r = img_pattern(48, 48), t = img_copy(&r);
    for (int k = 0; k < 3; k++)
        for (size_t i = 0; i < npix(&r); i++) {
            r.c[k][i] = 2.0f + r.c[k][i];
            t.c[k][i] = 2.0f * r.c[k][i];
        }
    double ldr, hdr;
    XS_CHECK_INT(xs_metric_flip_ldr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &ldr), 0);
    XS_CHECK_INT(xs_metric_flip_hdr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &hdr, NULL), 0);
    fprintf(stderr, "  above 1: LDR-FLIP %.4f, HDR-FLIP %.4f\n", ldr, hdr);
    XS_CHECK_NEAR(ldr, 0.0, 0.0);
    XS_CHECK(hdr > 0.1);

    /* Very dark: a doubling of 0.001 is nearly black-on-black for LDR-ꟻLIP, but HDR-ꟻLIP
     * exposes the reference up to a bright grey. */
    img_fill(&r, 0.001f, 0.001f, 0.001f);
    img_fill(&t, 0.002f, 0.002f, 0.002f);
    XS_CHECK_INT(xs_metric_flip_ldr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &ldr), 0);
    XS_CHECK_INT(xs_metric_flip_hdr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &hdr, NULL), 0);
    fprintf(stderr, "  dark: LDR-FLIP %.4f, HDR-FLIP %.4f\n", ldr, hdr);
    XS_CHECK(ldr < 0.1);
    XS_CHECK(hdr > 2.0 * ldr);

    /* In range, HDR-ꟻLIP is at least as strict as LDR-ꟻLIP would be around mid-grey; both see
     * a clear difference. */
    img_free(&t);
    img_free(&r);
    r = img_pattern(48, 48);
    t = img_noisy(&r, 0.1);
    XS_CHECK_INT(xs_metric_flip_ldr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &ldr), 0);
    XS_CHECK_INT(xs_metric_flip_hdr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &hdr, NULL), 0);
    XS_CHECK(ldr > 0.05 && hdr > 0.05);
    img_free(&r);
    img_free(&t);

    /* A black reference: one exposure, no NaN. */
    r = img_make(16, 16);
    t = img_make(16, 16);
    img_fill(&t, 0.5f, 0.5f, 0.5f);
    xs_flip_hdr_info_t info;
    XS_CHECK_INT(xs_metric_flip_hdr(&r.v, &t.v, XS_FLIP_DEFAULT_PPD, NULL, &hdr, &info), 0);
    XS_CHECK_INT(info.n_exposures, 1);
    XS_CHECK(isfinite(hdr) && hdr > 0.1);
    img_free(&r);
    img_free(&t);
}

/* ---- Small and odd sizes ---- */

static void test_small_sizes(void)
{
    const int sizes[][2] = {{1, 1}, {3, 7}, {10, 10}, {17, 5}};
    for (size_t s = 0; s < sizeof sizes / sizeof *sizes; s++) {
        img_t a = img_pattern(sizes[s][0], sizes[s][1]), b = img_noisy(&a, 0.05);
        xs_metrics_t m;
        XS_CHECK_INT(xs_metrics_compute(&a.v, &b.v, NULL, &m, NULL, NULL), 0);
        XS_CHECK(isfinite(m.mse) && isfinite(m.psnr) && isfinite(m.ssim));
        XS_CHECK(isfinite(m.flip_ldr) && isfinite(m.flip_hdr) && isfinite(m.vdp_mean));
        XS_CHECK(m.ssim <= 1.0 + 1e-9 && m.ssim > 0.0);
        img_free(&a);
        img_free(&b);
    }
}

/* ---- The command line ---- */

static char tmpdir[256];

static int write_exr(const char *name, const img_t *m, int dw, int dh)
{
    char path[512];
    snprintf(path, sizeof path, "%s/%s", tmpdir, name);
    xs_image_t *img = NULL;
    if (xs_image_new(dw, dh, 0, 0, m->w, m->h, &img))
        return -1;
    const char *ch[3] = {"R", "G", "B"};
    for (int k = 0; k < 3; k++) {
        int c = xs_image_add_channel(img, ch[k]);
        memcpy(img->data[c], m->c[k], npix(m) * sizeof(float));
    }
    xs_error_t err = {0};
    int rc = xs_exr_write(path, img, &err);
    if (rc)
        fprintf(stderr, "write_exr: %s\n", err.message);
    xs_image_free(img);
    return rc;
}

/* Runs `xsworker ARGS...` in-process with stdout captured into out. */
static int run_cli(char *out, size_t outlen, int argc, char **argv)
{
    char path[512];
    snprintf(path, sizeof path, "%s/stdout.txt", tmpdir);
    fflush(stdout);
    int saved = dup(1);
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    dup2(fd, 1);
    close(fd);
    int rc = xs_worker_main(argc, argv);
    fflush(stdout);
    dup2(saved, 1);
    close(saved);
    FILE *f = fopen(path, "r");
    size_t got = f ? fread(out, 1, outlen - 1, f) : 0;
    out[got] = 0;
    if (f)
        fclose(f);
    return rc;
}

static void test_cli(void)
{
    const char *base = getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
    snprintf(tmpdir, sizeof tmpdir, "%s/test_metrics.XXXXXX", base);
    if (!mkdtemp(tmpdir)) {
        XS_CHECK(0);
        return;
    }
    img_t a = img_pattern(64, 40), b = img_noisy(&a, 0.05), c = img_pattern(32, 40);
    XS_CHECK_INT(write_exr("a.exr", &a, 64, 40), 0);
    XS_CHECK_INT(write_exr("b.exr", &b, 64, 40), 0);
    XS_CHECK_INT(write_exr("c.exr", &c, 32, 40), 0);
    XS_CHECK_INT(write_exr("d.exr", &c, 64, 40), 0); /* a 32x40 data window in 64x40 */
    char pa[600], pb[600], pc[600], pd[600], map[600], vmap[600];
    snprintf(pa, sizeof pa, "%s/a.exr", tmpdir);
    snprintf(pb, sizeof pb, "%s/b.exr", tmpdir);
    snprintf(pc, sizeof pc, "%s/c.exr", tmpdir);
    snprintf(pd, sizeof pd, "%s/d.exr", tmpdir);
    snprintf(map, sizeof map, "%s/flip.png", tmpdir);
    snprintf(vmap, sizeof vmap, "%s/vdp.png", tmpdir);
    static char out[8192];

    /* Identical files. */
    char *id[] = {"xsworker", "compare", pa, pa, "--json", NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 5, id), 0);
    XS_CHECK_CONTAINS(out, "{\"mse\":0,");
    XS_CHECK_CONTAINS(out, "\"psnr\":null");
    XS_CHECK_CONTAINS(out, "\"ssim\":1");
    XS_CHECK_CONTAINS(out, "\"flip_ldr\":0,");
    XS_CHECK_CONTAINS(out, "\"vdp_pixels_over_075\":0,");
    XS_CHECK_CONTAINS(out, "\"width\":64,\"height\":40}");

    /* A noisy pair, with both maps. */
    char *noisy[] = {"xsworker", "compare", pa,          pb,   "--json",
                     "--map",    map,       "--vdp-map", vmap, NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 9, noisy), 0);
    const char *keys[] = {
        "mse",      "rmse",     "relmse",           "psnr",           "ssim",
        "flip_ldr", "flip_hdr", "flip_pixels_over", "sq_pixels_over", "vdp_pixels_over_075"};
    for (size_t k = 0; k < sizeof keys / sizeof *keys; k++) {
        char key[64];
        snprintf(key, sizeof key, "\"%s\":", keys[k]);
        XS_CHECK_CONTAINS(out, key);
    }
    XS_CHECK(strstr(out, "null") == NULL);
    struct stat st;
    XS_CHECK(stat(map, &st) == 0 && st.st_size > 0);
    XS_CHECK(stat(vmap, &st) == 0 && st.st_size > 0);

    /* Human-readable output. */
    char *human[] = {"xsworker", "compare", pa, pb, NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 4, human), 0);
    XS_CHECK_CONTAINS(out, "PSNR");
    XS_CHECK_CONTAINS(out, "VDP");

    /* Sizes differ: exit 2, stderr names both sizes (not captured here). */
    char *diff[] = {"xsworker", "compare", pa, pc, NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 4, diff), XS_EXIT_USAGE);
    char *dwin[] = {"xsworker", "compare", pa, pd, NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 4, dwin), XS_EXIT_USAGE);
    /* Equal partial data windows are fine. */
    char *dd[] = {"xsworker", "compare", pd, pd, "--json", NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 5, dd), 0);
    XS_CHECK_CONTAINS(out, "\"width\":32,\"height\":40}");
    /* Usage errors. */
    char *missing[] = {"xsworker", "compare", pa, NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 3, missing), XS_EXIT_USAGE);
    char *bogus[] = {"xsworker", "compare", pa, pb, "--frobnicate", NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 5, bogus), XS_EXIT_USAGE);
    char nofile[600];
    snprintf(nofile, sizeof nofile, "%s/absent.exr", tmpdir);
    char *absent[] = {"xsworker", "compare", pa, nofile, NULL};
    XS_CHECK_INT(run_cli(out, sizeof out, 4, absent), XS_EXIT_USAGE);

    const char *files[] = {"a.exr", "b.exr", "c.exr", "d.exr", "flip.png", "vdp.png", "stdout.txt"};
    for (size_t k = 0; k < sizeof files / sizeof *files; k++) {
        char p[600];
        snprintf(p, sizeof p, "%s/%s", tmpdir, files[k]);
        unlink(p);
    }
    rmdir(tmpdir);
    img_free(&a);
    img_free(&b);
    img_free(&c);
}

int main(void)
{
    XS_RUN(test_identical);
    XS_RUN(test_constant_offset);
    XS_RUN(test_helpers);
    XS_RUN(test_monotonic_noise);
    XS_RUN(test_vdp_gratings);
    XS_RUN(test_flip_symmetry);
    XS_RUN(test_flip_hdr_vs_ldr);
    XS_RUN(test_small_sizes);
    XS_RUN(test_cli);
    return xs_test_finish();
}
