/*
 * Tests of the single-scattering reference (tests/unit/ref_single_scatter.h) that renderer
 * tests compare against: closed forms where they exist (no extinction and isotropic phase;
 * a light on the ray's line, where transmittance and phase are constant or the integral is
 * elementary; a box that covers only part of the ray), an independent brute-force Simpson
 * integration of the same physics for general cases with box-edge kinks, and convergence as
 * the requested tolerance is halved.
 */
#include <math.h>
#include <stdio.h>

#include "tests/unit/ref_single_scatter.h"
#include "tests/unit/xs_test.h"

#define PI 3.14159265358979323846

static double rel_err(double a, double b)
{
    return fabs(a - b) / fmax(fabs(b), 1e-300);
}

#define CHECK_REL(a, b, tol)                                                                       \
    do {                                                                                           \
        double ra_ = (a), rb_ = (b);                                                               \
        XS_CHECK_NEAR(ra_, rb_, (tol)*fabs(rb_));                                                  \
    } while (0)

static double huge_min[3] = {-1e9, -1e9, -1e9}, huge_max[3] = {1e9, 1e9, 1e9};

static void test_hg_normalised(void)
{
    const double gs[] = {-0.9, -0.3, 0, 0.5, 0.95};
    for (size_t k = 0; k < sizeof gs / sizeof gs[0]; k++) {
        /* 2 pi * integral of p over cos theta in [-1, 1], composite Simpson. */
        const int n = 200000;
        double sum = 0, h = 2.0 / n;
        for (int i = 0; i <= n; i++) {
            double w = (i == 0 || i == n) ? 1 : (i & 1) ? 4 : 2;
            sum += w * xs_ref_hg(-1 + i * h, gs[k]);
        }
        CHECK_REL(2 * PI * sum * h / 3, 1.0, 1e-6);
    }
    XS_CHECK_NEAR(xs_ref_hg(0.3, 0), 1 / (4 * PI), 1e-15);
}

/* sigma_t = 0 and g = 0: L = sigma_s I / (4 pi) * integral dt / (h^2 + s^2)
 *                          = sigma_s I / (4 pi h) * (atan(s1 / h) - atan(s0 / h)). */
static void test_no_extinction_isotropic(void)
{
    double o[3] = {-50, 0, 0}, d[3] = {1, 0, 0}, light[3] = {5, 0.7, 0};
    double sigma_s = 0.3, intensity = 20, h = 0.7;
    double s0 = -55, s1 = 45;
    double exact = sigma_s * intensity / (4 * PI * h) * (atan(s1 / h) - atan(s0 / h));
    double l =
        xs_ref_single_scatter(o, d, 100, huge_min, huge_max, 0, sigma_s, 0, light, intensity);
    CHECK_REL(l, exact, 1e-6);

    /* The same with the light very close to the ray: still accurate. */
    light[1] = 1e-4;
    h = 1e-4;
    exact = sigma_s * intensity / (4 * PI * h) * (atan(s1 / h) - atan(s0 / h));
    l = xs_ref_single_scatter(o, d, 100, huge_min, huge_max, 0, sigma_s, 0, light, intensity);
    CHECK_REL(l, exact, 1e-6);

    /* An infinite line at distance h: integral dt / (h^2 + t^2) = pi / h, so
     * L = sigma_s I / (4 h). A ray of length 2e8 through the light's foot point is infinite to
     * within h / 1e8. */
    double far_o[3] = {-1e8, 0, 2}, far_light[3] = {0, 0, 0};
    h = 2;
    l = xs_ref_single_scatter(far_o, d, 2e8, huge_min, huge_max, 0, sigma_s, 0, far_light,
                              intensity);
    CHECK_REL(l, sigma_s * intensity / (4 * h), 1e-6);
}

/* A light on the ray's line beyond its end, everything inside the medium: the light travels
 * along -d to x(t) and on to the camera, so cos theta = 1, and the two transmittances
 * multiply to exp(-sigma_t D) for every t (D = distance from the camera to the light):
 *   L = sigma_s p(1) I exp(-sigma_t D) (1 / (D - T) - 1 / D). */
static void test_light_ahead_on_the_line(void)
{
    double o[3] = {1, 2, 3}, d[3] = {0, 0.6, 0.8};
    double T = 7, D = 9.5, sigma_t = 0.35, sigma_s = 0.25, g = 0.6, intensity = 40;
    double light[3] = {o[0] + D * d[0], o[1] + D * d[1], o[2] + D * d[2]};
    double p1 = (1 + g) / (4 * PI * (1 - g) * (1 - g));
    double exact = sigma_s * p1 * intensity * exp(-sigma_t * D) * (1 / (D - T) - 1 / D);
    double l =
        xs_ref_single_scatter(o, d, T, huge_min, huge_max, sigma_t, sigma_s, g, light, intensity);
    CHECK_REL(l, exact, 1e-6);
    XS_CHECK_NEAR(p1, xs_ref_hg(1, g), 1e-12);
}

/* A light on the line behind the camera, no extinction: cos theta = -1 (back scattering),
 *   L = sigma_s p(-1) I (1 / a - 1 / (T + a)). */
static void test_light_behind(void)
{
    double o[3] = {0, 0, 0}, d[3] = {0, 0, -1}, light[3] = {0, 0, 1.5};
    double T = 12, a = 1.5, sigma_s = 0.5, g = -0.3, intensity = 3;
    double pm1 = (1 - g) / (4 * PI * (1 + g) * (1 + g));
    double exact = sigma_s * pm1 * intensity * (1 / a - 1 / (T + a));
    double l = xs_ref_single_scatter(o, d, T, huge_min, huge_max, 0, sigma_s, g, light, intensity);
    CHECK_REL(l, exact, 1e-6);
}

/* The medium covers only t in [2, 6] of a ray of length 8, the light sits on the line at
 * t = 10 outside it: inside, Tr_cam Tr_light = exp(-sigma_t (t - 2)) exp(-sigma_t (6 - t)).
 *   L = sigma_s p(1) I exp(-4 sigma_t) (1 / (10 - 6) - 1 / (10 - 2)). */
static void test_partial_box(void)
{
    double o[3] = {0, 0, 0}, d[3] = {1, 0, 0}, light[3] = {10, 0, 0};
    double bmin[3] = {2, -1, -1}, bmax[3] = {6, 1, 1};
    double sigma_t = 0.5, sigma_s = 0.2, g = 0.3, intensity = 10;
    double exact = sigma_s * xs_ref_hg(1, g) * intensity * exp(-4 * sigma_t) * (0.25 - 0.125);
    double l = xs_ref_single_scatter(o, d, 8, bmin, bmax, sigma_t, sigma_s, g, light, intensity);
    CHECK_REL(l, exact, 1e-6);

    /* The ray ends inside the box: only [2, 5] scatters and the light path still runs to the
     * box's end at 6. */
    exact = sigma_s * xs_ref_hg(1, g) * intensity * exp(-4 * sigma_t) * (0.2 - 0.125);
    l = xs_ref_single_scatter(o, d, 5, bmin, bmax, sigma_t, sigma_s, g, light, intensity);
    CHECK_REL(l, exact, 1e-6);

    /* Missing the box, or an empty ray, gives nothing. */
    double up[3] = {0, 1, 0};
    XS_CHECK_NEAR(
        xs_ref_single_scatter(o, up, 8, bmin, bmax, sigma_t, sigma_s, g, light, intensity), 0, 0);
    XS_CHECK_NEAR(
        xs_ref_single_scatter(o, d, 1.5, bmin, bmax, sigma_t, sigma_s, g, light, intensity), 0, 0);
    XS_CHECK_NEAR(xs_ref_single_scatter(o, d, 0, bmin, bmax, sigma_t, sigma_s, g, light, intensity),
                  0, 0);
}

/* An independent implementation of the same physics: its own box-overlap arithmetic and
 * phase function, and a plain composite Simpson rule in t with millions of points, without
 * the reference's substitution or breakpoints. */
typedef struct brute {
    double o[3], d[3], bmin[3], bmax[3], light[3];
    double sigma_t, sigma_s, g, intensity;
} brute_t;

static double inside_length(const double a[3], const double b[3], const double bmin[3],
                            const double bmax[3])
{
    double enter = 0, leave = 1;
    for (int i = 0; i < 3; i++) {
        double delta = b[i] - a[i];
        if (fabs(delta) < 1e-300) {
            if (a[i] < bmin[i] || a[i] > bmax[i])
                return 0;
            continue;
        }
        double u0 = (bmin[i] - a[i]) / delta, u1 = (bmax[i] - a[i]) / delta;
        enter = fmax(enter, fmin(u0, u1));
        leave = fmin(leave, fmax(u0, u1));
    }
    if (leave <= enter)
        return 0;
    double len = 0;
    for (int i = 0; i < 3; i++)
        len += (b[i] - a[i]) * (b[i] - a[i]);
    return (leave - enter) * sqrt(len);
}

static double brute_integrand(const brute_t *b, double t, double t_enter)
{
    double x[3], r2 = 0, dot = 0;
    for (int i = 0; i < 3; i++) {
        x[i] = b->o[i] + t * b->d[i];
        r2 += (b->light[i] - x[i]) * (b->light[i] - x[i]);
        dot += (b->light[i] - x[i]) * b->d[i];
    }
    double cos_theta = dot / sqrt(r2); /* light->x against x->eye = -d */
    double g = b->g;
    double phase = (1 - g * g) / (4 * PI * pow(1 + g * g - 2 * g * cos_theta, 1.5));
    double tr_cam = exp(-b->sigma_t * (t - t_enter));
    double tr_light = exp(-b->sigma_t * inside_length(x, b->light, b->bmin, b->bmax));
    return tr_cam * b->sigma_s * phase * b->intensity / r2 * tr_light;
}

static double brute_force(brute_t *b, double tmax, int n)
{
    double t_enter = 0, t_leave = tmax;
    for (int i = 0; i < 3; i++) {
        double u0 = (b->bmin[i] - b->o[i]) / b->d[i], u1 = (b->bmax[i] - b->o[i]) / b->d[i];
        t_enter = fmax(t_enter, fmin(u0, u1));
        t_leave = fmin(t_leave, fmax(u0, u1));
    }
    if (t_leave <= t_enter)
        return 0;
    double h = (t_leave - t_enter) / n, sum = 0;
    for (int i = 0; i <= n; i++) {
        double w = (i == 0 || i == n) ? 1 : (i & 1) ? 4 : 2;
        sum += w * brute_integrand(b, t_enter + i * h, t_enter);
    }
    return sum * h / 3;
}

static double ref_of(brute_t *b, double tmax, double tol)
{
    return xs_ref_single_scatter_tol(b->o, b->d, tmax, b->bmin, b->bmax, b->sigma_t, b->sigma_s,
                                     b->g, b->light, b->intensity, tol);
}

static void normalise(double d[3])
{
    double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int i = 0; i < 3; i++)
        d[i] /= l;
}

static void test_against_brute_force(void)
{
    /* Camera outside, light outside and beside the box, every component of d nonzero. */
    brute_t a = {{-3, 0.4, 0.3},
                 {1, 0.05, 0.02},
                 {-1, -1, -1},
                 {2, 1.5, 1},
                 {0.5, 2.5, -1.7},
                 0.8,
                 0.6,
                 0.4,
                 30};
    normalise(a.d);
    double ref = ref_of(&a, 10, 1e-6), bf = brute_force(&a, 10, 2000000);
    CHECK_REL(ref, bf, 2e-7);
    fprintf(stderr, "  kinks: ref %.12g brute %.12g\n", ref, bf);

    /* Camera inside the box, light inside too, strong forward scattering. */
    brute_t b = {{0.1, 0.2, 0.3},
                 {0.3, -0.2, 0.9},
                 {-1, -1, -1},
                 {1, 1, 2},
                 {0.4, 0.6, 1.9},
                 1.3,
                 1.0,
                 0.85,
                 5};
    normalise(b.d);
    ref = ref_of(&b, 3, 1e-6);
    bf = brute_force(&b, 3, 2000000);
    CHECK_REL(ref, bf, 2e-7);

    /* The light close to the ray and outside the box, backward scattering. */
    brute_t c = {{-4, -0.05, 0.02},
                 {1, 0.01, -0.003},
                 {-2, -0.5, -0.5},
                 {2, 0.5, 0.5},
                 {0.3, 0.55, 0.0},
                 2.0,
                 1.5,
                 -0.5,
                 1};
    normalise(c.d);
    ref = ref_of(&c, 10, 1e-6);
    bf = brute_force(&c, 10, 4000000);
    CHECK_REL(ref, bf, 2e-7);
}

/* A light beside the unit box: from x(t) = (t - 5, 0, 0) the segment to (3, 3, 0) leaves
 * through the top face while x <= 0 and through the side x = 1 after, a kink at t = 5
 * where it passes the edge (1, 1, z). */
static void test_edge_kink(void)
{
    brute_t a = {{-5, 0, 0}, {1, 0, 0}, {-1, -1, -1}, {1, 1, 1}, {3, 3, 0}, 1.5, 1, 0.3, 10};
    xs_ref_ss_t c = {.o = {-5, 0, 0},
                     .d = {1, 0, 0},
                     .bmin = {-1, -1, -1},
                     .bmax = {1, 1, 1},
                     .light = {3, 3, 0},
                     .t0 = 4,
                     .tstar = 8,
                     .h = 3};
    double breaks[XS_REF_MAX_BREAKS];
    int n = xs_ref_edge_breaks(&c, 6, breaks, 0);
    XS_CHECK_INT(n, 1);
    if (n == 1)
        XS_CHECK_NEAR(breaks[0], 5, 1e-12);
    /* The brute force needs no zero direction components: tilt the same setting slightly. */
    a.d[1] = 1e-3, a.d[2] = 2e-3;
    normalise(a.d);
    a.light[2] = 0.2;
    CHECK_REL(ref_of(&a, 10, 1e-6), brute_force(&a, 10, 2000000), 2e-7);
}

/* Halving the tolerance from 1e-2 down to 1e-12: every result is within the tolerance asked
 * for of the tightest one, and consecutive results differ by less than the looser one. */
static void check_convergence(brute_t *a, double tmax)
{
    double best = ref_of(a, tmax, 1e-12), prev = NAN;
    XS_CHECK(isfinite(best) && best > 0);
    for (double tol = 1e-2; tol >= 1e-12; tol *= 0.5) {
        double l = ref_of(a, tmax, tol);
        if (!(rel_err(l, best) <= tol + 1e-12))
            fprintf(stderr, "  tol %.3g: error %.3g\n", tol, rel_err(l, best));
        XS_CHECK(rel_err(l, best) <= tol + 1e-12);
        if (!isnan(prev))
            XS_CHECK(rel_err(l, prev) <= 2 * tol + 1e-12);
        prev = l;
    }
    CHECK_REL(xs_ref_single_scatter(a->o, a->d, tmax, a->bmin, a->bmax, a->sigma_t, a->sigma_s,
                                    a->g, a->light, a->intensity),
              best, 1e-6);
}

static void test_convergence(void)
{
    brute_t a = {{-3, 0.4, 0.3},
                 {1, 0.05, 0.02},
                 {-1, -1, -1},
                 {2, 1.5, 1},
                 {0.5, 2.5, -1.7},
                 0.8,
                 0.6,
                 0.4,
                 30};
    normalise(a.d);
    check_convergence(&a, 10);
    /* Dense medium, the light beyond the box's far end, g = 0.99: a sharp forward peak on an
     * integrand that spans e^-150. */
    brute_t b = {{0, 0, 0}, {1, 0, 0}, {-1, -3, -3}, {30, 3, 3}, {40, 0.3, 0}, 5, 4, 0.99, 30};
    check_convergence(&b, 35);
}

/* Strong extinction along a long ray with the light off to the side: the integrand falls by
 * e^-80, which a single panel cannot follow, so the adaptive bisection has to work. */
static void test_dense_medium(void)
{
    brute_t a = {
        {0, 0, 0}, {0.6, 0.8, 0.001}, {-20, -20, -20}, {20, 20, 20}, {3, 1, 0.5}, 8, 6, 0.2, 100};
    normalise(a.d);
    double ref = ref_of(&a, 10, 1e-6), bf = brute_force(&a, 10, 2000000);
    CHECK_REL(ref, bf, 2e-7);
}

static void test_linearity_and_light_on_ray(void)
{
    double o[3] = {0, 0, 0}, d[3] = {0, 1, 0}, light[3] = {0.5, 3, 0.5};
    double bmin[3] = {-1, 1, -1}, bmax[3] = {1, 4, 1};
    double l1 = xs_ref_single_scatter(o, d, 10, bmin, bmax, 0.7, 0.4, 0.2, light, 2);
    double l2 = xs_ref_single_scatter(o, d, 10, bmin, bmax, 0.7, 0.8, 0.2, light, 6);
    CHECK_REL(l2, 6 * l1, 1e-6);
    XS_CHECK(l1 > 0);
    double on_ray[3] = {0, 2, 0};
    XS_CHECK(isinf(xs_ref_single_scatter(o, d, 10, bmin, bmax, 0.7, 0.4, 0.2, on_ray, 2)));
}

int main(void)
{
    XS_RUN(test_hg_normalised);
    XS_RUN(test_no_extinction_isotropic);
    XS_RUN(test_light_ahead_on_the_line);
    XS_RUN(test_light_behind);
    XS_RUN(test_partial_box);
    XS_RUN(test_against_brute_force);
    XS_RUN(test_edge_kink);
    XS_RUN(test_convergence);
    XS_RUN(test_dense_medium);
    XS_RUN(test_linearity_and_light_on_ray);
    return xs_test_finish();
}
