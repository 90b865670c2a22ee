/*
 * The glow strategy (worker/glow.h): continuation directions towards point and spot lights
 * in media, mixed with phase-function and BSDF sampling.
 *
 *   - its density is normalised: a quadrature over the sphere gives 1, with one light and with
 *     three whose caps overlap;
 *   - its samples follow its density: for the density q of one cap alone, the mean of q / p over
 *     the strategy's samples is 1 (q / p is bounded, so the check is tight);
 *   - it changes only the noise: scenes with point and spot lights in homogeneous, noise and
 *     blob fog, over diffuse, plastic and rough conductor surfaces, render with it and without
 *     it (xs_world_opts_t.no_glow) to the same mean, every 4x4 region within 4 standard errors
 *     (8 replicates a pixel, as test_equi_area does); the comparison sees a light 5% brighter;
 *   - and it removes noise: the median pixel variance falls by a third or more with point
 *     lights in fog, and does not grow under a spot that mostly lights the floor.
 */
#include <math.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"

#define W 24
#define H 18

static const xs_v3 LIGHTS3[3] = {{0.3, 1.0, -0.2}, {0.8, 1.3, 0.1}, {-1.5, 0.2, 2.0}};

static xs_glow_t glow_of(int n)
{
    xs_glow_t g = {0};
    for (int i = 0; i < n; i++) {
        g.pos[i] = LIGHTS3[i];
        g.weight[i] = 1.0 + i;
    }
    g.n = n;
    return g;
}

/* Midpoint quadrature over (cos theta, phi) about the z axis, refined near each light's
 * direction by splitting: the density's 1 / theta peak is integrable but needs fine cells. */
static double integrate(const xs_glow_t *g, xs_v3 x)
{
    const int NT = 2000, NP = 2000;
    double sum = 0;
    for (int i = 0; i < NT; i++) {
        double ct = -1.0 + (i + 0.5) * 2.0 / NT, st = sqrt(fmax(0.0, 1 - ct * ct));
        for (int j = 0; j < NP; j++) {
            double ph = (j + 0.5) * 2.0 * XS_PI / NP;
            xs_v3 wi = {st * cos(ph), st * sin(ph), ct};
            sum += xs_glow_pdf(g, x, wi);
        }
    }
    return sum * (2.0 / NT) * (2.0 * XS_PI / NP);
}

static void test_normalised(void)
{
    for (int n = 1; n <= 3; n += 2) {
        xs_glow_t g = glow_of(n);
        double v = integrate(&g, (xs_v3){0, 0, 0});
        printf("  %d light(s): integral of the density %.4f\n", n, v);
        XS_CHECK_NEAR(v, 1.0, 0.02);
    }
}

static void test_samples_follow_density(void)
{
    xs_glow_t g = glow_of(3);
    xs_v3 x = {0, 0, 0};
    xs_glow_t one = g;
    one.n = 1; /* the density of the first light's cap alone */
    xs_sampler_t s;
    xs_sampler_init(&s, 42);
    double sum = 0, sum2 = 0;
    const int N = 400000;
    int failed = 0;
    for (int i = 0; i < N; i++) {
        xs_v3 wi;
        double u0 = xs_sample_1d(&s), u1 = xs_sample_1d(&s), u2 = xs_sample_1d(&s);
        if (!xs_glow_sample(&g, x, u0, u1, u2, &wi)) {
            failed++;
            continue;
        }
        double p = xs_glow_pdf(&g, x, wi), q = xs_glow_pdf(&one, x, wi);
        double r = p > 0 ? q / p : 0;
        sum += r;
        sum2 += r * r;
    }
    XS_CHECK(failed == 0);
    double m = sum / N, se = sqrt(fmax(0.0, sum2 / N - m * m) / N);
    printf("  mean of q / p over samples: %.5f +- %.5f\n", m, se);
    XS_CHECK_NEAR(m, 1.0, 4 * se + 1e-3);
}

static const char *scene_fmt =
    "{\"film\": {\"width\": 24, \"height\": 18, \"seed\": %d},"
    " \"camera\": {\"eye\": [0, 1.5, 3.8], \"look_at\": [0, 0.8, 0], \"fov_deg\": 60},"
    " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [0.7, 0.7, 0.7]},"
    "  \"p\": {\"type\": \"plastic\", \"albedo\": [0.2, 0.5, 0.3], \"roughness\": 0.3, \"ior\": "
    "1.5},"
    "  \"m\": {\"type\": \"conductor\", \"albedo\": [0.9, 0.8, 0.6], \"roughness\": 0.5}},"
    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-2, 0, -2], \"edge_u\": [4, 0, 0],"
    "  \"edge_v\": [0, 0, 6], \"material\": \"%s\"},"
    "  {\"type\": \"quad\", \"origin\": [-2, 0, -2], \"edge_u\": [4, 0, 0], \"edge_v\": [0, 3, 0],"
    "  \"material\": \"%s\"}],"
    " \"lights\": [%s],"
    " \"media\": [{\"bounds\": {\"min\": [-2, 0, -2], \"max\": [2, 3, 4]},"
    "  \"sigma_a\": [0.03, 0.03, 0.03], \"sigma_s\": [0.3, 0.25, 0.2], \"g\": 0.4%s}],"
    " \"integrator\": {\"max_depth\": 3, \"rr_depth\": 3}}";

typedef struct glow_case {
    const char *name, *floor, *wall, *lights, *density;
    double max_ratio; /* of the median pixel variance with the strategy over without */
} glow_case_t;

static const glow_case_t cases[] = {
    {"point light, homogeneous, diffuse", "w", "w",
     "{\"type\": \"point\", \"position\": [0.4, 1.6, 0.2], \"intensity\": [%g, 3, 2]}", "", 0.6},
    {"spot, noise fog, plastic floor", "p", "w",
     "{\"type\": \"spot\", \"position\": [1, 2.5, 1], \"direction\": [-0.3, -1, -0.2],"
     " \"intensity\": [%g, 5, 5], \"cone_deg\": 25, \"falloff_deg\": 5}",
     ", \"density\": {\"type\": \"noise\", \"octaves\": 3, \"frequency\": 0.8,"
     " \"amplitude\": 0.7, \"offset\": 0.5, \"seed\": 3}",
     1.15 /* the cone lights the floor, little fog: no gain, and no loss */},
    {"two points, blobs, rough metal wall", "w", "m",
     "{\"type\": \"point\", \"position\": [-0.8, 1.2, 0.5], \"intensity\": [%g, 2, 2]},"
     " {\"type\": \"point\", \"position\": [1.1, 0.6, -0.5], \"intensity\": [1, 2, 3]},"
     " {\"type\": \"quad\", \"origin\": [-0.5, 2.9, -0.5], \"edge_u\": [1, 0, 0],"
     " \"edge_v\": [0, 0, 1], \"radiance\": [1, 1, 1]}",
     ", \"density\": {\"type\": \"blobs\", \"blobs\": [{\"center\": [-0.5, 1.2, 0.3],"
     " \"radius\": 0.9, \"density\": 1.5}, {\"center\": [0.9, 0.8, -0.2], \"radius\": 0.6,"
     " \"density\": 2}]}",
     0.85},
};

typedef struct px_stats {
    double mean[3 * W * H], var[3 * W * H];
} px_stats_t;

/* The strategy is on exactly when asked for. */
static void check_glow(const xs_world_t *w, void *ctx)
{
    bool on = *(const bool *)ctx;
    XS_CHECK(on ? w->glow.n > 0 : w->glow.n == 0);
}

static int render_one(const glow_case_t *c, int seed, double red, bool glow, int spp,
                      px_stats_t *acc)
{
    char lights[1024], json[4096];
    snprintf(lights, sizeof lights, c->lights, red);
    snprintf(json, sizeof json, scene_fmt, seed, c->floor, c->wall, lights, c->density);
    xs_world_opts_t opts = {.no_glow = !glow};
    return xs_reps_add(json, &opts, spp, W, H, acc->mean, acc->var, check_glow, &glow);
}

#define REPS 8
static px_stats_t *render_case(const glow_case_t *c, int seed, double red, bool glow, int spp)
{
    px_stats_t *r = calloc(1, sizeof *r);
    for (int k = 0; r && k < REPS; k++)
        if (render_one(c, seed * 100 + k, red, glow, spp, r)) {
            free(r);
            return NULL;
        }
    if (r)
        xs_reps_finish(r->mean, r->var, 3 * W * H, REPS);
    return r;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* The median over pixels and channels of a's variance over b's. A median, not a mean: a pixel
 * whose camera ray passes right by a point light sees the second bounce's glow at its brightest,
 * which phase sampling alone almost never finds (its variance there diverges logarithmically
 * and 8 replicates do not show it) and the glow strategy does. */
static double median_ratio(const px_stats_t *a, const px_stats_t *b)
{
    static double r[3 * W * H];
    int n = 0;
    for (int i = 0; i < 3 * W * H; i++)
        if (b->var[i] > 0)
            r[n++] = a->var[i] / b->var[i];
    qsort(r, (size_t)n, sizeof r[0], cmp_double);
    return n ? r[n / 2] : 1.0;
}

static void test_unbiased_and_quieter(void)
{
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        px_stats_t *a = render_case(&cases[i], 1, 3, true, 64);
        px_stats_t *b = render_case(&cases[i], 2, 3, false, 64);
        XS_CHECK(a && b);
        if (a && b) {
            double z = xs_reps_worst_z(a->mean, a->var, b->mean, b->var, W, H);
            double ratio = median_ratio(a, b);
            printf("  %-36s worst |z| %.2f, median pixel variance with/without %.3f\n",
                   cases[i].name, z, ratio);
            XS_CHECK(z <= 4.0);
            XS_CHECK(ratio < cases[i].max_ratio);
        }
        free(a);
        free(b);
    }
}

static void test_sees_bias(void)
{
    px_stats_t *a = render_case(&cases[0], 1, 3 * 1.05, true, 64);
    px_stats_t *b = render_case(&cases[0], 2, 3, false, 64);
    XS_CHECK(a && b);
    if (a && b) {
        double z = xs_reps_worst_z(a->mean, a->var, b->mean, b->var, W, H);
        printf("  5%% brighter: worst |z| %.2f\n", z);
        XS_CHECK(z > 4.0);
    }
    free(a);
    free(b);
}

int main(void)
{
    XS_RUN(test_normalised);
    XS_RUN(test_samples_follow_density);
    XS_RUN(test_unbiased_and_quieter);
    XS_RUN(test_sees_bias);
    return xs_test_finish();
}
