/*
 * The XS-map combination and sample allocation (xsmap.h): the spp formula exactly, x and s as
 * xs with weights (1,0) and (0,1), gold as max_spp everywhere, the mul operator, and
 * xs-adaptive spending exactly the stated budget within its caps.
 */
#include "proto/xsmap.h"
#include "tests/unit/xs_test.h"
#include "worker/rng.h"

static void test_formula(void)
{
    XS_CHECK_INT(xs_spp_from_xs(0.0, 1, 16), 1);
    XS_CHECK_INT(xs_spp_from_xs(0.5, 1, 16), 8);
    XS_CHECK_INT(xs_spp_from_xs(0.5001, 1, 16), 9);
    XS_CHECK_INT(xs_spp_from_xs(1.0, 1, 16), 16);
    XS_CHECK_INT(xs_spp_from_xs(0.01, 4, 16), 4);
    XS_CHECK_INT(xs_spp_from_xs(0.0625, 0, 16), 1);
    XS_CHECK_INT(xs_spp_from_xs(0.0, 0, 16), 0);
    XS_CHECK_NEAR(xs_combine(0.4, 0.8, 0.5, 0.5, XS_OP_ADD), 0.6, 1e-15);
    XS_CHECK_NEAR(xs_combine(1.0, 1.0, 0.7, 0.7, XS_OP_ADD), 1.0, 0); /* clamped */
    XS_CHECK_NEAR(xs_combine(0.25, 0.5, 1, 1, XS_OP_MUL), 0.125, 1e-15);
    XS_CHECK_NEAR(xs_combine(0.25, 0.5, 0.5, 0, XS_OP_MUL), 0.5, 1e-15);
    XS_CHECK_INT(xs_mode_parse("xs-adaptive"), XS_MODE_XS_ADAPTIVE);
    XS_CHECK_INT(xs_mode_parse("fast"), -1);
}

static void test_modes(void)
{
    enum { N = 1000 };
    float X[N], S[N], xs1[N], xs2[N];
    uint16_t a[N], b[N];
    xs_sampler_t s;
    xs_sampler_init(&s, 42);
    for (int i = 0; i < N; i++) {
        X[i] = (float)xs_sample_1d(&s);
        S[i] = (float)xs_sample_1d(&s);
    }
    xs_sampling_t xs = {.mode = XS_MODE_XS, .max_spp = 16, .min_spp = 1, .wx = 0.5, .ws = 0.5};
    xs_spp_map(&xs, X, S, N, xs1, a);
    for (int i = 0; i < N; i++) {
        int want = (int)ceil((double)(float)(0.5 * X[i] + 0.5 * S[i]) * 16);
        if (want < 1)
            want = 1;
        XS_CHECK_INT(a[i], want);
    }
    const struct {
        xs_mode_t mode;
        double wx, ws;
    } eq[] = {{XS_MODE_X, 1, 0}, {XS_MODE_S, 0, 1}};
    for (int k = 0; k < 2; k++) {
        xs_sampling_t m = {.mode = eq[k].mode, .max_spp = 16, .min_spp = 1, .wx = 0.5, .ws = 0.5};
        xs_sampling_t w = {
            .mode = XS_MODE_XS, .max_spp = 16, .min_spp = 1, .wx = eq[k].wx, .ws = eq[k].ws};
        xs_spp_map(&m, X, S, N, xs1, a);
        xs_spp_map(&w, X, S, N, xs2, b);
        XS_CHECK(memcmp(a, b, sizeof a) == 0);
        XS_CHECK(memcmp(xs1, xs2, sizeof xs1) == 0);
    }
    xs_sampling_t gold = {.mode = XS_MODE_GOLD, .max_spp = 16, .min_spp = 1};
    xs_spp_map(&gold, NULL, NULL, N, NULL, a);
    for (int i = 0; i < N; i++)
        XS_CHECK_INT(a[i], 16);
}

static void test_adaptive_budget(void)
{
    enum { W = 40, H = 25, N = W * H };
    float XS[N], var[N];
    uint16_t spp[N];
    xs_sampler_t s;
    xs_sampler_init(&s, 7);
    uint64_t xs_total = 0;
    for (int i = 0; i < N; i++) {
        XS[i] = (float)xs_sample_1d(&s);
        var[i] = i % 7 == 0 ? 0.0f : (float)(10 * xs_sample_1d(&s));
        xs_total += (uint64_t)xs_spp_from_xs(XS[i], 1, 16);
    }
    xs_sampling_t m = {.mode = XS_MODE_XS_ADAPTIVE, .max_spp = 16, .min_spp = 1};
    uint64_t got = xs_adaptive_allocate(&m, XS, var, W, H, 2, xs_total, spp);
    uint64_t sum = 0;
    int lo = 99, hi = 0;
    for (int i = 0; i < N; i++) {
        sum += spp[i];
        lo = spp[i] < lo ? spp[i] : lo;
        hi = spp[i] > hi ? spp[i] : hi;
    }
    XS_CHECK_INT(got, xs_total);
    XS_CHECK_INT(sum, xs_total);
    XS_CHECK(lo >= 2 && hi <= 16);
    /* Pixels with zero weight keep only the pilot. */
    for (int i = 0; i < N; i += 7)
        XS_CHECK_INT(spp[i], 2);
    /* More weight never gets fewer samples (up to rounding by one). */
    for (int i = 1; i < N; i++)
        for (int j = 0; j < 3; j++) {
            int k = (i * 31 + j * 17) % N;
            double wi = XS[i] * var[i], wk = XS[k] * var[k];
            if (wi > wk && spp[i] + 1 < spp[k] && spp[k] < 16)
                XS_CHECK(0);
        }
    /* A budget larger than the caps allow: everyone at max_spp. */
    got = xs_adaptive_allocate(&m, XS, var, W, H, 2, (uint64_t)N * 100, spp);
    XS_CHECK_INT(got, (uint64_t)N * 16);
    /* A budget below the pilot: the pilot only. */
    got = xs_adaptive_allocate(&m, XS, var, W, H, 2, 10, spp);
    XS_CHECK_INT(got, (uint64_t)N * 2);
}

/* spp_gamma: 0 and 1 are the paper's linear rule; g uses XS^g and keeps the XS map. */
static void test_spp_gamma(void)
{
    enum { N = 64 };
    float X[N], S[N], xs_a[N], xs_b[N];
    uint16_t a[N], b[N], c[N];
    for (int i = 0; i < N; i++) {
        X[i] = (float)i / (N - 1);
        S[i] = (float)((i * 37) % N) / N;
    }
    xs_sampling_t lin = {.mode = XS_MODE_XS, .max_spp = 16, .min_spp = 1, .wx = 0.5, .ws = 0.5};
    xs_sampling_t one = lin, sq = lin;
    one.spp_gamma = 1.0;
    sq.spp_gamma = 2.0;
    xs_spp_map(&lin, X, S, N, xs_a, a);
    xs_spp_map(&one, X, S, N, NULL, b);
    xs_spp_map(&sq, X, S, N, xs_b, c);
    int fewer = 0;
    for (int i = 0; i < N; i++) {
        XS_CHECK_INT(a[i], b[i]);
        XS_CHECK(xs_a[i] == xs_b[i]);
        double u = (double)xs_a[i] * (double)xs_a[i];
        XS_CHECK_INT(c[i], xs_spp_from_xs(u, 1, 16));
        XS_CHECK(c[i] <= a[i]);
        fewer += c[i] < a[i];
    }
    XS_CHECK(fewer > N / 4);
}

int main(void)
{
    XS_RUN(test_spp_gamma);
    XS_RUN(test_formula);
    XS_RUN(test_modes);
    XS_RUN(test_adaptive_budget);
    return xs_test_finish();
}
