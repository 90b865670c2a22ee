/* One-sample chi-square against chance (see stats.h). */
#include "daemon/stats.h"

#include <math.h>

#include "proto/error.h"

double xs_chi2_df1_p(double x)
{
    if (!(x > 0))
        return 1.0;
    return erfc(sqrt(x / 2.0));
}

int xs_chi2_one_sample(int correct, int n, xs_chi2_t *out)
{
    *out = (xs_chi2_t){.n = n, .correct = correct, .p = 1.0};
    if (n < 0 || correct < 0 || correct > n)
        return XS_EINVALID_FIELD;
    if (n == 0)
        return 0;
    double prop = (double)correct / n;
    double d = 2.0 * correct - n;
    out->percent = 100.0 * prop;
    out->sd = 100.0 * sqrt(prop * (1.0 - prop) / n);
    out->chi2 = d * d / n;
    out->p = xs_chi2_df1_p(out->chi2);
    return 0;
}
