/*
 * The statistics of the user study's results view (paper section 6.4, table 3): the one-sample
 * chi-square of a correct/incorrect count against chance (an expected n/2 each way) and its
 * p-value with one degree of freedom.
 *
 *   chi2 = (c - n/2)^2 / (n/2) + ((n - c) - n/2)^2 / (n/2) = (2c - n)^2 / n
 *   p    = P(X > chi2) for X ~ chi-square(1) = erfc(sqrt(chi2 / 2))
 *
 * (a chi-square variable with one degree of freedom is the square of a standard normal one,
 * so its tail is the two-sided normal tail at sqrt(chi2)). Example: 20 correct of 24 gives
 * chi2 = 256/24 = 10.667 and p = 0.00109.
 */
#ifndef XS_DAEMON_STATS_H
#define XS_DAEMON_STATS_H

typedef struct xs_chi2 {
    int n, correct;
    double percent; /* 100 c / n */
    double sd;      /* standard deviation of the proportion, in percent: 100 sqrt(p(1-p)/n) */
    double chi2;
    double p;
} xs_chi2_t;

/* Fills out for correct of n answers (0 <= correct <= n). n = 0 gives percent, chi2 and sd 0
 * and p 1. Returns 0, or XS_EINVALID_FIELD for counts out of range. */
int xs_chi2_one_sample(int correct, int n, xs_chi2_t *out);

/* The upper tail of the chi-square distribution with one degree of freedom; x <= 0 gives 1. */
double xs_chi2_df1_p(double x);

#endif
