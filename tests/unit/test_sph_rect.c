/*
 * Solid-angle sampling of rectangles (worker/sph_rect.h): the solid angle against a fine
 * quadrature of |cos| / r^2 over the rectangle, every sample on the rectangle, the density
 * uniform in solid angle (the share of samples in each quarter of the rectangle against that
 * quarter's own solid angle, within 4.5 standard errors), and the far case declined.
 */
#include <math.h>

#include "tests/unit/xs_test.h"
#include "worker/rng.h"
#include "worker/sph_rect.h"

static double quad_solid(xs_v3 c, xs_v3 eu, xs_v3 ev, xs_v3 o)
{
    const int n = 600;
    xs_v3 nz = xs_v3_norm(xs_v3_cross(eu, ev));
    double area = xs_v3_len(xs_v3_cross(eu, ev)), sum = 0;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            xs_v3 p = xs_v3_add(
                c, xs_v3_add(xs_v3_scale(eu, (i + 0.5) / n), xs_v3_scale(ev, (j + 0.5) / n)));
            xs_v3 d = xs_v3_sub(p, o);
            double r2 = xs_v3_dot(d, d);
            sum += fabs(xs_v3_dot(d, nz)) / (r2 * sqrt(r2));
        }
    return sum * area / ((double)n * n);
}

typedef struct rcase {
    xs_v3 corner, eu, ev, o;
} rcase_t;

static void test_cases(void)
{
    const rcase_t cases[] = {
        {{-0.5, 3.99, -0.5}, {1, 0, 0}, {0, 0, 1}, {0.2, 0.5, 0.1}}, /* ceiling panel */
        {{-0.5, 3.99, -0.5}, {1, 0, 0}, {0, 0, 1}, {3, 3.5, -2}},    /* grazing, off to the side */
        {{0, 0, 0}, {0, 2, 0}, {0, 0, 0.5}, {0.05, 1, 0.2}},         /* very close: nearly 2 pi */
        {{1, 1, 1}, {0.3, 0.3, 0}, {-0.2, 0.2, 0.4}, {1.2, 0.4, 1.5}}, /* tilted, below */
        {{1, 1, 1}, {0.3, 0.3, 0}, {-0.2, 0.2, 0.4}, {0.5, 2, 1.3}},   /* the other side */
    };
    for (size_t k = 0; k < sizeof cases / sizeof *cases; k++) {
        const rcase_t *c = &cases[k];
        xs_sph_rect_t r;
        XS_CHECK(xs_sph_rect_init(&r, c->corner, c->eu, c->ev, c->o));
        double want = quad_solid(c->corner, c->eu, c->ev, c->o);
        printf("case %zu: S %.6f, quadrature %.6f\n", k, r.S, want);
        XS_CHECK_NEAR(r.S / want, 1.0, 2e-4);
        /* Quarters of the rectangle and their own solid angles. */
        xs_v3 hu = xs_v3_scale(c->eu, 0.5), hv = xs_v3_scale(c->ev, 0.5);
        double sq[4];
        for (int q = 0; q < 4; q++) {
            xs_v3 qc =
                xs_v3_add(c->corner, xs_v3_add(xs_v3_scale(hu, q & 1), xs_v3_scale(hv, q >> 1)));
            xs_sph_rect_t rq;
            sq[q] = xs_sph_rect_init(&rq, qc, hu, hv, c->o) ? rq.S : quad_solid(qc, hu, hv, c->o);
        }
        const long N = 200000;
        long in[4] = {0}, off = 0;
        xs_v3 nu = xs_v3_norm(c->eu), nv = xs_v3_norm(c->ev);
        double lu = xs_v3_len(c->eu), lv = xs_v3_len(c->ev);
        xs_sampler_t s;
        xs_sampler_init(&s, 1234 + k);
        for (long i = 0; i < N; i++) {
            xs_v3 p = xs_sph_rect_sample(&r, xs_sample_1d(&s), xs_sample_1d(&s));
            xs_v3 d = xs_v3_sub(p, c->corner);
            double a = xs_v3_dot(d, nu) / lu, b = xs_v3_dot(d, nv) / lv;
            double h = fabs(xs_v3_dot(d, xs_v3_norm(xs_v3_cross(c->eu, c->ev))));
            if (!(a >= -1e-9 && a <= 1 + 1e-9 && b >= -1e-9 && b <= 1 + 1e-9 && h < 1e-9)) {
                off++;
                continue;
            }
            in[(a >= 0.5) + 2 * (b >= 0.5)]++;
        }
        XS_CHECK_INT(off, 0);
        for (int q = 0; q < 4; q++) {
            double p = sq[q] / r.S, se = sqrt(p * (1 - p) / N);
            double got = (double)in[q] / N;
            if (fabs(got - p) > 4.5 * se)
                printf("  quarter %d: %.5f of the samples, %.5f of the solid angle\n", q, got, p);
            XS_CHECK(fabs(got - p) <= 4.5 * se);
        }
    }
}

static void test_far_declined(void)
{
    xs_sph_rect_t r;
    XS_CHECK(!xs_sph_rect_init(&r, xs_v3_make(100, 0, 0), xs_v3_make(1, 0, 0), xs_v3_make(0, 1, 0),
                               xs_v3_make(0, 0, 5)));
    /* In its plane: no solid angle. */
    XS_CHECK(!xs_sph_rect_init(&r, xs_v3_make(0, 0, 0), xs_v3_make(1, 0, 0), xs_v3_make(0, 1, 0),
                               xs_v3_make(2, 0.5, 0)));
}

int main(void)
{
    XS_RUN(test_cases);
    XS_RUN(test_far_declined);
    return xs_test_finish();
}
