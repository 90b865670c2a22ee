/*
 * The per-pixel scrambled Sobol dimensions of worker/rng.h: a pure function of their inputs,
 * a (0, m, 2)-net in every pair for the first 2^m samples of a pixel, uniform and independent
 * across pairs and pixels, and a lower-variance estimate of a smooth integral than
 * independent samples; a sampler without a sequence draws exactly as xs_sample_1d.
 */
#include "tests/unit/xs_test.h"
#include "worker/rng.h"

static double dim_value(uint64_t seed, uint32_t x, uint32_t y, uint32_t i, int vertex, uint32_t off)
{
    xs_sampler_t s;
    xs_sampler_init_pixel(&s, seed, 0, x, y, i);
    if (vertex >= 0)
        xs_sampler_at_vertex(&s, vertex);
    return xs_sample_dim(&s, off);
}

static void test_pure_function(void)
{
    for (uint32_t i = 0; i < 8; i++) {
        double a = dim_value(3, 10, 20, i, 1, XS_DIM_DIR);
        /* The same absolute dimension addressed from vertex 0 (vertex 1 starts
         * XS_DIM_PER_VERTEX dimensions later): the value depends on the dimension alone. */
        XS_CHECK(a == dim_value(3, 10, 20, i, 0, XS_DIM_DIR + XS_DIM_PER_VERTEX));
        /* A sampler reused from another pixel, sample and vertex, with counter draws in
         * between, carries nothing over once initialised for this one. */
        xs_sampler_t r;
        xs_sampler_init_pixel(&r, 9, 1, 7, 7, i + 40);
        xs_sampler_at_vertex(&r, 5);
        (void)xs_sample_dim(&r, XS_DIM_NEE_UV);
        for (int k = 0; k < 3; k++)
            (void)xs_sample_1d(&r);
        xs_sampler_init_pixel(&r, 3, 0, 10, 20, i);
        XS_CHECK(xs_sample_dim(&r, XS_DIM_PIXEL + 1) == dim_value(3, 10, 20, i, -1, 1));
        xs_sampler_at_vertex(&r, 1);
        XS_CHECK(a == xs_sample_dim(&r, XS_DIM_DIR));
        XS_CHECK(a >= 0.0 && a < 1.0);
        XS_CHECK(a != dim_value(3, 11, 20, i, 1, XS_DIM_DIR));
        XS_CHECK(a != dim_value(4, 10, 20, i, 1, XS_DIM_DIR));
        XS_CHECK(a != dim_value(3, 10, 20, i, 2, XS_DIM_DIR));
    }
    /* Drawing the counter stream in between changes nothing. */
    xs_sampler_t s;
    xs_sampler_init_pixel(&s, 3, 0, 1, 2, 5);
    double first = xs_sample_dim(&s, XS_DIM_NEE_UV);
    for (int k = 0; k < 10; k++)
        (void)xs_sample_1d(&s);
    XS_CHECK(first == xs_sample_dim(&s, XS_DIM_NEE_UV));
}

/* Every elementary interval of area 1/n holds exactly one of the first n points of a pair. */
static int net_ok(const double *u, const double *v, int m)
{
    int n = 1 << m;
    for (int a = 0; a <= m; a++) {
        int nx = 1 << a, ny = 1 << (m - a);
        int count[256] = {0};
        for (int k = 0; k < n; k++) {
            int cx = (int)(u[k] * nx), cy = (int)(v[k] * ny);
            count[cy * nx + cx]++;
        }
        for (int c = 0; c < n; c++)
            if (count[c] != 1)
                return 0;
    }
    return 1;
}

static void test_nets(void)
{
    static const uint32_t pairs[][2] = {
        {0, 0}, {XS_DIM_EQUI, 0}, {XS_DIM_NEE_UV, 1}, {XS_DIM_DIR, 3}, {XS_DIM_FLIGHT_CHANNEL, 5}};
    for (size_t p = 0; p < sizeof pairs / sizeof *pairs; p++)
        for (uint32_t px = 0; px < 6; px++)
            for (int m = 1; m <= 8; m++) {
                double u[256], v[256];
                int vertex = p == 0 ? -1 : (int)pairs[p][1];
                for (int k = 0; k < (1 << m); k++) {
                    u[k] = dim_value(17, px, 3 * px, (uint32_t)k, vertex, pairs[p][0]);
                    v[k] = dim_value(17, px, 3 * px, (uint32_t)k, vertex, pairs[p][0] + 1);
                }
                XS_CHECK(net_ok(u, v, m));
            }
}

/* Across pixels: mean 1/2, variance 1/12, and no correlation between pairs or with the
 * counter stream. */
static void test_uniform_independent(void)
{
    int n = 200000;
    double s1 = 0, s2 = 0, cross = 0, cross_stream = 0;
    for (int k = 0; k < n; k++) {
        xs_sampler_t s;
        xs_sampler_init_pixel(&s, 9, 0, (uint32_t)(k % 641), (uint32_t)(k / 641),
                              (uint32_t)(k % 7));
        xs_sampler_at_vertex(&s, 0);
        double a = xs_sample_dim(&s, XS_DIM_NEE_UV), b = xs_sample_dim(&s, XS_DIM_DIR);
        double c = xs_sample_1d(&s);
        s1 += a;
        s2 += a * a;
        cross += (a - 0.5) * (b - 0.5);
        cross_stream += (a - 0.5) * (c - 0.5);
    }
    double mean = s1 / n, var = s2 / n - mean * mean;
    double se = sqrt(1.0 / 12.0 / n); /* standard error of the mean */
    XS_CHECK_NEAR(mean, 0.5, 5 * se);
    XS_CHECK_NEAR(var, 1.0 / 12.0, 0.002);
    XS_CHECK_NEAR(cross / n, 0.0, 5 * se / sqrt(12.0));
    XS_CHECK_NEAR(cross_stream / n, 0.0, 5 * se / sqrt(12.0));
}

/* 16 samples per pixel of f(u, v) = exp(u) sin(pi v) against its exact integral, with the
 * pixel's pair against independent numbers: the spread across pixels must be far smaller. */
static void test_variance_reduction(void)
{
    double exact = (exp(1.0) - 1.0) * 2.0 / M_PI;
    int pixels = 4096, spp = 16;
    double e_seq = 0, e_iid = 0, m_seq = 0;
    for (int p = 0; p < pixels; p++) {
        double a = 0, b = 0;
        for (int i = 0; i < spp; i++) {
            xs_sampler_t s;
            xs_sampler_init_pixel(&s, 5, 0, (uint32_t)(p % 64), (uint32_t)(p / 64), (uint32_t)i);
            xs_sampler_at_vertex(&s, 2);
            double u = xs_sample_dim(&s, XS_DIM_DIR), v = xs_sample_dim(&s, XS_DIM_DIR + 1);
            a += exp(u) * sin(M_PI * v);
            double u2 = xs_sample_1d(&s), v2 = xs_sample_1d(&s);
            b += exp(u2) * sin(M_PI * v2);
        }
        a /= spp, b /= spp;
        e_seq += (a - exact) * (a - exact);
        e_iid += (b - exact) * (b - exact);
        m_seq += a;
    }
    e_seq /= pixels, e_iid /= pixels, m_seq /= pixels;
    printf("16-spp variance: scrambled Sobol %.3g, independent %.3g (ratio %.1f)\n", e_seq, e_iid,
           e_iid / e_seq);
    XS_CHECK(e_seq * 8 < e_iid);
    XS_CHECK_NEAR(m_seq, exact, 5 * sqrt(e_seq / pixels));
}

/* Without a sequence, xs_sample_dim is the counter stream in call order. */
static void test_fallback(void)
{
    xs_sampler_t a, b;
    xs_sampler_init(&a, 77);
    xs_sampler_init(&b, 77);
    for (int k = 0; k < 40; k++) {
        double u = xs_sample_dim(&a, (uint32_t)(k % 11));
        XS_CHECK(u == xs_sample_1d(&b));
    }
    /* Vertices past the stratified layout also fall back to the counter stream. */
    xs_sampler_t c, d;
    xs_sampler_init_pixel(&c, 1, 0, 2, 3, 4);
    xs_sampler_init_pixel(&d, 1, 0, 2, 3, 4);
    xs_sampler_at_vertex(&c, XS_DIM_MAX_VERTEX);
    XS_CHECK(xs_sample_dim(&c, XS_DIM_DIR) == xs_sample_1d(&d));
}

int main(void)
{
    XS_RUN(test_pure_function);
    XS_RUN(test_nets);
    XS_RUN(test_uniform_independent);
    XS_RUN(test_variance_reduction);
    XS_RUN(test_fallback);
    return xs_test_finish();
}
