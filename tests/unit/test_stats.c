/*
 * Tests of daemon/stats.h: the one-sample chi-square against chance and its df-1 p-value,
 * against values worked out by hand and against the chi-square(1) distribution's own
 * definition (the square of a standard normal: its tail at z^2 is twice the normal tail at z).
 */
#include <math.h>

#include "daemon/stats.h"
#include "proto/error.h"
#include "tests/unit/xs_test.h"

static void test_known_tables(void)
{
    xs_chi2_t r;
    /* 20 of 24: (20-12)^2/12 + (4-12)^2/12 = 64/12 + 64/12 = 10.6667 */
    XS_CHECK_INT(xs_chi2_one_sample(20, 24, &r), 0);
    XS_CHECK_NEAR(r.chi2, 128.0 / 12.0, 1e-12);
    XS_CHECK_NEAR(r.p, 0.001091, 5e-6);
    XS_CHECK_NEAR(r.percent, 100.0 * 20 / 24, 1e-12);
    /* 12 of 24: exactly chance */
    XS_CHECK_INT(xs_chi2_one_sample(12, 24, &r), 0);
    XS_CHECK_NEAR(r.chi2, 0, 0);
    XS_CHECK_NEAR(r.p, 1, 0);
    /* the paper's Road, no reference: 88% of 24 is 21: (21-12)^2*2/12 = 13.5 */
    XS_CHECK_INT(xs_chi2_one_sample(21, 24, &r), 0);
    XS_CHECK_NEAR(r.chi2, 13.5, 1e-12);
    XS_CHECK_NEAR(r.p, 0.000238, 2e-6);
    /* 16 of 24: chi2 = 2.667, p = 0.1025 (not significant, as the paper's Balls A) */
    XS_CHECK_INT(xs_chi2_one_sample(16, 24, &r), 0);
    XS_CHECK_NEAR(r.chi2, 8.0 / 3.0, 1e-12);
    XS_CHECK_NEAR(r.p, 0.102470, 2e-5);
    /* symmetric: 4 of 24 is as far from chance as 20 of 24 */
    xs_chi2_t s;
    XS_CHECK_INT(xs_chi2_one_sample(4, 24, &s), 0);
    XS_CHECK_NEAR(s.chi2, 128.0 / 12.0, 1e-12);
    XS_CHECK_NEAR(s.sd, 100.0 * sqrt((4.0 / 24) * (20.0 / 24) / 24), 1e-12);
}

static void test_critical_values(void)
{
    /* the textbook critical values of chi-square(1) */
    XS_CHECK_NEAR(xs_chi2_df1_p(3.841459), 0.05, 1e-6);
    XS_CHECK_NEAR(xs_chi2_df1_p(6.634897), 0.01, 1e-7);
    XS_CHECK_NEAR(xs_chi2_df1_p(10.827566), 0.001, 1e-8);
    XS_CHECK_NEAR(xs_chi2_df1_p(0), 1, 0);
    XS_CHECK_NEAR(xs_chi2_df1_p(-1), 1, 0);
    /* monotonically decreasing */
    double prev = 1.0;
    for (double x = 0.01; x < 40; x *= 1.3) {
        double p = xs_chi2_df1_p(x);
        XS_CHECK(p < prev && p > 0);
        prev = p;
    }
}

static void test_normal_tail(void)
{
    /* P(chi2_1 > z^2) = 2 (1 - Phi(z)), with Phi by numerical integration of the density
     * (Simpson's rule), which shares nothing with erfc. */
    for (double z = 0.5; z <= 3.5; z += 0.5) {
        int n = 20000;
        double h = z / n, sum = 0;
        for (int i = 0; i <= n; i++) {
            double x = i * h, f = exp(-x * x / 2) / sqrt(2 * M_PI);
            sum += f * (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2));
        }
        double phi_minus_half = sum * h / 3;
        XS_CHECK_NEAR(xs_chi2_df1_p(z * z), 2 * (0.5 - phi_minus_half), 1e-10);
    }
}

static void test_bad_counts(void)
{
    xs_chi2_t r;
    XS_CHECK_INT(xs_chi2_one_sample(5, 4, &r), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_chi2_one_sample(-1, 4, &r), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_chi2_one_sample(0, 0, &r), 0);
    XS_CHECK_NEAR(r.p, 1, 0);
    XS_CHECK_NEAR(r.percent, 0, 0);
}

int main(void)
{
    XS_RUN(test_known_tables);
    XS_RUN(test_critical_values);
    XS_RUN(test_normal_tail);
    XS_RUN(test_bad_counts);
    return xs_test_finish();
}
