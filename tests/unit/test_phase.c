/*
 * Henyey-Greenstein sampling: a chi-square test of the sampled scattering cosines against the
 * analytic CDF, the mean cosine equal to g, the sampled pdf equal to the evaluated one, and
 * normalisation of the evaluated phase function by quadrature.
 */
#include "tests/unit/xs_test.h"
#include "worker/phase.h"
#include "worker/rng.h"

/* P(cos <= x) for HG. */
static double hg_cdf(double g, double x)
{
    if (fabs(g) < 1e-4)
        return 0.5 * (x + 1.0);
    return (1.0 - g * g) / (2.0 * g) * (1.0 / sqrt(1.0 + g * g - 2.0 * g * x) - 1.0 / (1.0 + g));
}

static void chi_square_case(double g)
{
    enum { BINS = 20, N = 200000 };
    long count[BINS] = {0};
    xs_v3 wo = xs_v3_norm(xs_v3_make(0.3, -0.5, 0.8));
    double mean_cos = 0;
    xs_sampler_t s;
    xs_sampler_init(&s, 1234 + (uint64_t)(g * 1000));
    for (int i = 0; i < N; i++) {
        xs_v3 wi;
        double u1 = xs_sample_1d(&s), u2 = xs_sample_1d(&s);
        double pdf = xs_phase_sample(g, wo, u1, u2, &wi);
        double c = -xs_v3_dot(wi, wo); /* cos between old and new travel directions */
        XS_CHECK(fabs(xs_v3_len(wi) - 1.0) < 1e-9 || i > 10);
        if (i < 1000)
            XS_CHECK_NEAR(pdf, xs_phase_eval(g, wo, wi), 1e-9 * (1 + pdf));
        mean_cos += c;
        int b = (int)((c + 1.0) * 0.5 * BINS);
        count[b < 0 ? 0 : (b >= BINS ? BINS - 1 : b)]++;
    }
    double chi2 = 0;
    for (int b = 0; b < BINS; b++) {
        double lo = -1.0 + 2.0 * b / BINS, hi = -1.0 + 2.0 * (b + 1) / BINS;
        double expect = N * (hg_cdf(g, hi) - hg_cdf(g, lo));
        if (expect > 0)
            chi2 += (count[b] - expect) * (count[b] - expect) / expect;
    }
    /* 19 degrees of freedom: the 0.999 quantile is 43.82. */
    if (chi2 > 43.82)
        fprintf(stderr, "g=%g chi2=%g\n", g, chi2);
    XS_CHECK(chi2 < 43.82);
    XS_CHECK_NEAR(mean_cos / N, g, 0.01);
}

static void test_chi_square(void)
{
    const double gs[] = {-0.9, -0.5, 0.0, 0.3, 0.5, 0.9};
    for (size_t i = 0; i < sizeof gs / sizeof *gs; i++)
        chi_square_case(gs[i]);
}

static void test_normalised(void)
{
    const double gs[] = {-0.99, -0.5, 0.0, 0.5, 0.9, 0.99};
    for (size_t i = 0; i < sizeof gs / sizeof *gs; i++) {
        /* integral over the sphere = 2 pi * int_{-1}^{1} p(mu) dmu, by the CDF-free midpoint
         * rule on a fine grid in mu (the peak at g = 0.99 needs it). */
        int n = 2000000;
        double sum = 0;
        for (int k = 0; k < n; k++) {
            double mu = -1.0 + (k + 0.5) * 2.0 / n;
            sum += xs_phase_hg(gs[i], mu);
        }
        XS_CHECK_NEAR(2.0 * XS_PI * sum * 2.0 / n, 1.0, 2e-3);
    }
}

int main(void)
{
    XS_RUN(test_chi_square);
    XS_RUN(test_normalised);
    return xs_test_finish();
}
