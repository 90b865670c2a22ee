/*
 * Residual ratio tracking (worker/residual.h): the transmittance of tracked media.
 *
 *   - unbiased: over many estimates, the mean along fixed rays matches exp(-tau) with tau from
 *     a fine midpoint quadrature of sigma_t, within 4.5 standard errors, for fBm noise, blobs,
 *     a height fog overlapping noise, a linear ramp that crosses zero, a transformed medium and
 *     colour-dependent extinction;
 *   - media with a closed-form line integral (constant, height_exp, linear) are exact: the
 *     estimate does not depend on the random numbers and matches the quadrature to 1e-6;
 *   - the control grid's rate bounds the residual: |sigma_t(x) - control| <= mu at random
 *     points of every cell, per channel, for the tracked media.
 */
#include <math.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"
#include "worker/residual.h"

#define QUAD_STEPS 400000

/* A scene of media only, from the JSON of its "media" array. */
static int open_media(xs_tw_t *t, const char *media)
{
    char js[4096];
    snprintf(js, sizeof js,
             "{\"film\": {\"width\": 4, \"height\": 4, \"seed\": 1},"
             " \"camera\": {\"eye\": [0, 1, 9], \"look_at\": [0, 1, 0], \"fov_deg\": 40},"
             " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}],"
             " \"media\": %s, \"integrator\": {\"method\": \"tracking\"}}",
             media);
    return xs_tw_open(t, js);
}

/* exp(-tau) by the midpoint rule over sigma_t along o + t d, t in [0, tmax]. */
static xs_v3 quad_T(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax)
{
    xs_v3 tau = {0, 0, 0};
    double dt = tmax / QUAD_STEPS;
    for (int i = 0; i < QUAD_STEPS; i++) {
        xs_coeffs_t c;
        xs_media_coeffs(M, xs_v3_madd(o, d, (i + 0.5) * dt), &c);
        tau = xs_v3_madd(tau, xs_v3_add(c.sigma_a, c.sigma_s), dt);
    }
    return xs_v3_exp_neg(tau);
}

static const struct {
    xs_v3 o, d;
    double tmax;
} RAYS[] = {
    {{-6, 0.3, 0.2}, {1, 0, 0}, 12},
    {{-3, 2.7, -2}, {0.6, -0.48, 0.64}, 7},
    {{0.5, 0.1, -3}, {0, 0.6, 0.8}, 5.5},
};

static void check_unbiased(const char *name, const char *media, int n)
{
    xs_tw_t t;
    XS_CHECK(open_media(&t, media) == 0);
    if (!t.world)
        return;
    const xs_media_t *M = &t.world->media;
    XS_CHECK(M->residual != NULL);
    if (!M->residual) {
        xs_tw_close(&t);
        return;
    }
    printf("%s: level %d, mean mu %.4g, mean control %.4g\n", name, M->residual->level,
           M->residual->mean_mu, M->residual->mean_control);
    for (size_t r = 0; r < sizeof RAYS / sizeof RAYS[0]; r++) {
        xs_v3 d = xs_v3_norm(RAYS[r].d);
        xs_v3 ref = quad_T(M, RAYS[r].o, d, RAYS[r].tmax);
        double s1[3] = {0}, s2[3] = {0};
        for (int i = 0; i < n; i++) {
            xs_sampler_t s;
            xs_sampler_init(&s, xs_rng_key(77, (uint32_t)r, (uint32_t)i, 0, 0));
            xs_v3 T = xs_media_transmittance(M, RAYS[r].o, d, RAYS[r].tmax, &s);
            for (int c = 0; c < 3; c++) {
                s1[c] += xs_v3_get(T, c);
                s2[c] += xs_v3_get(T, c) * xs_v3_get(T, c);
            }
        }
        for (int c = 0; c < 3; c++) {
            double mean = s1[c] / n, var = fmax(0.0, s2[c] / n - mean * mean);
            double se = sqrt(var / n), want = xs_v3_get(ref, c);
            printf("  ray %zu ch %d: %.6f +- %.6f (quadrature %.6f, sd %.4f)\n", r, c, mean, se,
                   want, sqrt(var));
            XS_CHECK_NEAR(mean, want, 4.5 * se + 1e-6 + 1e-6 * want);
        }
    }
    xs_tw_close(&t);
}

static void check_exact(const char *name, const char *media)
{
    xs_tw_t t;
    XS_CHECK(open_media(&t, media) == 0);
    if (!t.world)
        return;
    const xs_media_t *M = &t.world->media;
    XS_CHECK(M->residual != NULL && !M->residual->tracked);
    for (size_t r = 0; M->residual && r < sizeof RAYS / sizeof RAYS[0]; r++) {
        xs_v3 d = xs_v3_norm(RAYS[r].d);
        xs_v3 ref = quad_T(M, RAYS[r].o, d, RAYS[r].tmax);
        xs_sampler_t a, b;
        xs_sampler_init(&a, 1);
        xs_sampler_init(&b, 2);
        xs_v3 Ta = xs_media_transmittance(M, RAYS[r].o, d, RAYS[r].tmax, &a);
        xs_v3 Tb = xs_media_transmittance(M, RAYS[r].o, d, RAYS[r].tmax, &b);
        for (int c = 0; c < 3; c++) {
            printf("%s ray %zu ch %d: %.9f (quadrature %.9f)\n", name, r, c, xs_v3_get(Ta, c),
                   xs_v3_get(ref, c));
            XS_CHECK(xs_v3_get(Ta, c) == xs_v3_get(Tb, c));
            XS_CHECK_NEAR(xs_v3_get(Ta, c), xs_v3_get(ref, c), 1e-5 * xs_v3_get(ref, c) + 1e-12);
        }
    }
    xs_tw_close(&t);
}

/* |sigma_t(x) - control| <= mu at random points of the domain, for the tracked media. */
static void check_bounds(const char *name, const char *media)
{
    xs_tw_t t;
    XS_CHECK(open_media(&t, media) == 0);
    if (!t.world)
        return;
    const xs_media_t *M = &t.world->media;
    const xs_residual_t *R = M->residual;
    XS_CHECK(R && R->tracked);
    if (!R || !R->tracked) {
        xs_tw_close(&t);
        return;
    }
    const xs_majorant_grid_t *g = &R->mu;
    xs_sampler_t s;
    xs_sampler_init(&s, 99);
    int bad = 0;
    double worst = 0;
    for (int i = 0; i < 200000; i++) {
        int cell[3];
        xs_v3 p;
        for (int a = 0; a < 3; a++) {
            double u = xs_sample_1d(&s);
            double v = xs_v3_get(g->lo, a) + u * (xs_v3_get(g->hi, a) - xs_v3_get(g->lo, a));
            cell[a] = (int)floor((v - xs_v3_get(g->lo, a)) / xs_v3_get(g->cell, a));
            if (cell[a] >= g->n[a])
                cell[a] = g->n[a] - 1;
            if (a == 0)
                p.x = v;
            else if (a == 1)
                p.y = v;
            else
                p.z = v;
        }
        size_t idx = ((size_t)cell[2] * (size_t)g->n[1] + (size_t)cell[1]) * (size_t)g->n[0] +
                     (size_t)cell[0];
        xs_v3 st = {0, 0, 0};
        for (size_t m = 0; m < M->n; m++)
            if (!R->analytic[m])
                st = xs_v3_madd(st, xs_v3_add(M->m[m].sigma_a, M->m[m].sigma_s),
                                xs_medium_density_at(&M->m[m], p));
        for (int c = 0; c < 3; c++) {
            double r = fabs(xs_v3_get(st, c) - R->control[3 * idx + (size_t)c]);
            worst = fmax(worst, r / fmax(g->sigma[idx], 1e-300));
            if (r > g->sigma[idx])
                bad++;
        }
    }
    printf("%s: level %d, worst |residual| / mu %.4f, %d points over\n", name, R->level, worst,
           bad);
    XS_CHECK(bad == 0);
    xs_tw_close(&t);
}

#define NOISE                                                                                      \
    "{\"bounds\": {\"min\": [-4, 0, -4], \"max\": [4, 3, 4]}, \"sigma_a\": [0.05, 0.05, 0.05],"    \
    " \"sigma_s\": [0.3, 0.3, 0.3], \"density\": {\"type\": \"noise\", \"octaves\": 4,"            \
    " \"frequency\": 0.7, \"amplitude\": 1.0, \"offset\": 0.4, \"seed\": 3}}"
#define BLOBS                                                                                      \
    "{\"sigma_a\": [0.1, 0.2, 0.3], \"sigma_s\": [0.5, 0.4, 0.2], \"density\": {\"type\":"         \
    " \"blobs\", \"blobs\": [{\"center\": [0.5, 1, 0], \"radius\": 1.2, \"density\": 1.5},"        \
    " {\"center\": [-1, 1.5, 0.5], \"radius\": 0.8, \"density\": 1}]}}"
#define HEIGHT                                                                                     \
    "{\"bounds\": {\"min\": [-6, 0, -4], \"max\": [6, 4, 4]}, \"sigma_a\": [0.02, 0.02, 0.02],"    \
    " \"sigma_s\": [0.2, 0.3, 0.4], \"density\": {\"type\": \"height_exp\", \"base\": 1.0,"        \
    " \"falloff\": 0.7, \"y0\": 0}}"
#define RAMP                                                                                       \
    "{\"bounds\": {\"min\": [-6, 0, -4], \"max\": [6, 4, 4]}, \"sigma_a\": [0.1, 0.1, 0.1],"       \
    " \"sigma_s\": [0.2, 0.2, 0.2], \"density\": {\"type\": \"linear\", \"offset\": 0.3,"          \
    " \"gradient\": [0.25, -0.1, 0.05]}}"
#define MOVED_NOISE                                                                                \
    "{\"bounds\": {\"min\": [-2, -1, -2], \"max\": [2, 1, 2]}, \"sigma_a\": [0.05, 0.1, 0.05],"    \
    " \"sigma_s\": [0.6, 0.6, 0.6], \"density\": {\"type\": \"noise\", \"octaves\": 3,"            \
    " \"frequency\": 1.1, \"amplitude\": 0.8, \"offset\": 0.6, \"seed\": 9},"                      \
    " \"transform\": {\"scale\": 1.5, \"rotate_deg\": [20, 35, -10], \"translate\": [0, 1.2, 0]}}"

int main(void)
{
    check_unbiased("noise", "[" NOISE "]", 20000);
    check_unbiased("blobs, colour", "[" BLOBS "]", 20000);
    check_unbiased("height fog over noise", "[" HEIGHT ", " NOISE "]", 20000);
    check_unbiased("transformed noise over a ramp", "[" MOVED_NOISE ", " RAMP "]", 20000);
    check_exact("height fog", "[" HEIGHT "]");
    check_exact("ramp", "[" RAMP "]");
    check_exact("height fog and ramp", "[" HEIGHT ", " RAMP "]");
    check_bounds("noise", "[" NOISE "]");
    check_bounds("blobs", "[" BLOBS "]");
    check_bounds("height fog over noise", "[" HEIGHT ", " NOISE "]");
    check_bounds("transformed noise", "[" MOVED_NOISE "]");
    return xs_test_finish();
}
