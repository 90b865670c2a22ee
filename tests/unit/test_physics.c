/*
 * Physics of the renderer against analytic answers (issue "The renderer", checks 1 to 4):
 * absorbing slabs in closed form and by tracking, optical depth of a linear density by ratio
 * tracking and marching, white furnaces, single scattering from a point light against
 * quadrature, and an emissive absorbing slab.
 *
 * Statistical checks compare against 3 standard errors (or the stated relative tolerance)
 * computed from the same run, so they fail when an estimator is biased, not when it is noisy.
 */
#include <math.h>

#include "tests/unit/ref_single_scatter.h"
#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"

/* A camera at z = 5 looking down -z through a medium slab z in [z0, z1], with a narrow field
 * of view so every ray crosses the slab almost perpendicularly. */
static char *slab_scene(const char *medium, const char *extra_lights, int w, int h, double fov,
                        const char *integrator)
{
    char *buf = malloc(8192);
    snprintf(buf, 8192,
             "{\"film\": {\"width\": %d, \"height\": %d, \"seed\": 3},"
             " \"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"fov_deg\": %g},"
             " \"lights\": [%s], \"media\": [%s], \"integrator\": %s}",
             w, h, fov, extra_lights, medium, integrator);
    return buf;
}

static void test_slab_closed_form(void)
{
    char *js = slab_scene("{\"bounds\": {\"min\": [-100, -100, -1], \"max\": [100, 100, 1]},"
                          " \"sigma_a\": [1, 1, 1], \"sigma_s\": [0, 0, 0]}",
                          "{\"type\": \"environment\", \"radiance\": [1, 1, 1]}", 16, 16, 1.0,
                          "{\"max_depth\": 8}");
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    free(js);
    if (!t.world)
        return;
    XS_CHECK(t.world->media.pc); /* homogeneous: closed form */
    xs_stat3_t s = xs_tw_stats(&t, 4);
    for (int c = 0; c < 3; c++) {
        XS_CHECK_NEAR(s.min[c], exp(-2.0), 1e-4);
        XS_CHECK_NEAR(s.max[c], exp(-2.0), 1e-4);
    }
    xs_tw_close(&t);
}

/* The same slab as a "heterogeneous" field that happens to be constant (one enormous blob),
 * which forces delta tracking; and the transmittance by ratio tracking. */
static void test_slab_tracking(void)
{
    char *js = slab_scene("{\"bounds\": {\"min\": [-100, -100, -1], \"max\": [100, 100, 1]},"
                          " \"sigma_a\": [1, 1, 1], \"sigma_s\": [0, 0, 0],"
                          " \"density\": {\"type\": \"blobs\", \"blobs\": [{\"center\": [0, 0, 0],"
                          " \"radius\": 1e7, \"density\": 1}]}}",
                          "{\"type\": \"environment\", \"radiance\": [1, 1, 1]}", 16, 16, 1.0,
                          "{\"max_depth\": 8}");
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    free(js);
    if (!t.world)
        return;
    XS_CHECK(!t.world->media.pc);
    xs_stat3_t s = xs_tw_stats(&t, 64);
    for (int c = 0; c < 3; c++)
        XS_CHECK_NEAR(s.mean[c], exp(-2.0), 3 * s.se[c] + 1e-6);
    /* Ratio tracking straight along -z. */
    double s1 = 0, s2 = 0;
    int n = 20000;
    for (int i = 0; i < n; i++) {
        xs_sampler_t smp;
        xs_sampler_init(&smp, xs_rng_key(11, 9, (uint32_t)i, 0, 0));
        xs_v3 T = xs_media_transmittance(&t.world->media, xs_v3_make(0, 0, 5), xs_v3_make(0, 0, -1),
                                         INFINITY, &smp);
        s1 += T.y;
        s2 += T.y * T.y;
    }
    double mean = s1 / n, se = sqrt((s2 / n - mean * mean) / (n - 1));
    XS_CHECK_NEAR(mean, exp(-2.0), 3 * se + 1e-6);
    xs_tw_close(&t);
}

/* Linear density 1 + 0.4 z over z in [0, 2]: optical depth 2.8 per unit sigma_t, per channel
 * sigma_a = (0.5, 1, 1.5). Ratio tracking within 3 SE; marching is exact for a linear density
 * (midpoint rule), so within rounding. */
static void test_linear_density(void)
{
    const char *medium =
        "{\"bounds\": {\"min\": [-50, -50, 0], \"max\": [50, 50, 2]},"
        " \"sigma_a\": [0.5, 1, 1.5], \"sigma_s\": [0, 0, 0],"
        " \"density\": {\"type\": \"linear\", \"offset\": 1, \"gradient\": [0, 0, 0.4]}}";
    const double tau[3] = {1.4, 2.8, 4.2};
    for (int method = 0; method < 2; method++) {
        char *js = slab_scene(medium, "", 4, 4, 1.0,
                              method ? "{\"method\": \"marching\", \"step\": 0.05}"
                                     : "{\"method\": \"tracking\"}");
        xs_tw_t t;
        XS_CHECK(xs_tw_open(&t, js) == 0);
        free(js);
        if (!t.world)
            continue;
        int n = method ? 1 : 40000;
        double s1[3] = {0}, s2[3] = {0};
        for (int i = 0; i < n; i++) {
            xs_sampler_t smp;
            xs_sampler_init(&smp, xs_rng_key(5, 9, (uint32_t)i, 1, 0));
            xs_v3 T = xs_media_transmittance(&t.world->media, xs_v3_make(0.3, -0.2, 5),
                                             xs_v3_make(0, 0, -1), INFINITY, &smp);
            double v[3] = {T.x, T.y, T.z};
            for (int c = 0; c < 3; c++) {
                s1[c] += v[c];
                s2[c] += v[c] * v[c];
            }
        }
        for (int c = 0; c < 3; c++) {
            double mean = s1[c] / n;
            if (method) {
                XS_CHECK_NEAR(mean, exp(-tau[c]), 1e-9);
            } else {
                double se = sqrt(fmax(0, s2[c] / n - mean * mean) / (n - 1));
                XS_CHECK_NEAR(mean, exp(-tau[c]), 3 * se + 1e-7);
            }
        }
        xs_tw_close(&t);
    }
}

/* Marching a height_exp density, whose midpoint-rule error is bounded by
 * L h^2 max|f''| / 24 per unit sigma_t. */
static void test_marching_error_bound(void)
{
    const char *medium =
        "{\"bounds\": {\"min\": [-50, -50, -50], \"max\": [50, 50, 50]},"
        " \"sigma_a\": [1, 1, 1], \"sigma_s\": [0, 0, 0],"
        " \"density\": {\"type\": \"height_exp\", \"base\": 1, \"falloff\": 1.5, \"y0\": 0}}";
    char buf[4096];
    snprintf(buf, sizeof buf,
             "{\"film\": {\"width\": 2, \"height\": 2},"
             " \"camera\": {\"eye\": [0, 5, 0], \"look_at\": [0, 0, 0], \"up\": [0, 0, 1],"
             " \"fov_deg\": 1}, \"media\": [%s],"
             " \"integrator\": {\"method\": \"marching\", \"step\": 0.1}}",
             medium);
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, buf) == 0);
    if (!t.world)
        return;
    /* Vertical ray from y = 3 down to y = 0: tau = (1 - e^{-4.5}) / 1.5. */
    xs_sampler_t smp;
    xs_sampler_init(&smp, 1);
    xs_v3 o = xs_v3_make(0, 3, 0);
    xs_v3 T = xs_media_transmittance(&t.world->media, o, xs_v3_make(0, -1, 0), 3.0, &smp);
    double tau = (1.0 - exp(-4.5)) / 1.5;
    double bound = 3.0 * 0.1 * 0.1 * (1.5 * 1.5 * 1.0) / 24.0; /* max f'' at y = 0 */
    double tau_m = -log(T.x);
    XS_CHECK(fabs(tau_m - tau) <= bound);
    XS_CHECK(fabs(tau_m - tau) > 0); /* it is a quadrature, not the closed form */
    xs_tw_close(&t);
}

static void furnace_case(const char *density, double g, const char *label)
{
    char medium[1024];
    snprintf(medium, sizeof medium,
             "{\"bounds\": {\"min\": [-1, -1, -1], \"max\": [1, 1, 1]},"
             " \"sigma_a\": [0, 0, 0], \"sigma_s\": [2, 2, 2], \"g\": %g, \"density\": %s}",
             g, density);
    char *js = slab_scene(medium, "{\"type\": \"environment\", \"radiance\": [1, 1, 1]}", 12, 12,
                          30.0, "{\"max_depth\": 1000, \"rr_depth\": 1000}");
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    free(js);
    if (!t.world)
        return;
    xs_stat3_t s = xs_tw_stats(&t, 160);
    double err = fabs(s.mean[1] - 1.0);
    if (err > 0.01 || s.se[1] >= 0.004)
        fprintf(stderr, "furnace %s g=%g: mean %.5f se %.5f\n", label, g, s.mean[1], s.se[1]);
    XS_CHECK(err <= 0.01);
    XS_CHECK(s.se[1] < 0.004); /* the check above has power */
    xs_tw_close(&t);
}

static void test_furnace_media(void)
{
    const double gs[3] = {-0.9, 0.0, 0.9};
    for (int i = 0; i < 3; i++) {
        furnace_case("{\"type\": \"constant\", \"value\": 1}", gs[i], "homogeneous");
        furnace_case("{\"type\": \"noise\", \"octaves\": 3, \"frequency\": 1.5, \"amplitude\": 1,"
                     " \"offset\": 0.5, \"seed\": 4}",
                     gs[i], "noise");
    }
}

static void test_furnace_sphere(void)
{
    const char *js = "{\"film\": {\"width\": 12, \"height\": 12},"
                     " \"camera\": {\"eye\": [0, 0, 4], \"look_at\": [0, 0, 0], \"fov_deg\": 30},"
                     " \"materials\": {\"white\": {\"type\": \"diffuse\", \"albedo\": [1, 1, 1]}},"
                     " \"shapes\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1,"
                     "   \"material\": \"white\"}],"
                     " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}],"
                     " \"integrator\": {\"max_depth\": 1000, \"rr_depth\": 1000}}";
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    if (!t.world)
        return;
    xs_stat3_t s = xs_tw_stats(&t, 32);
    XS_CHECK_NEAR(s.mean[1], 1.0, 0.01);
    XS_CHECK(s.se[1] < 0.004);
    xs_tw_close(&t);
}

/* Single scattering of a point light in a homogeneous box, one pixel with a tiny field of
 * view, against the quadrature reference. */
static void single_scatter_case(double g, int force_tracking)
{
    char js[4096];
    const char *density = force_tracking
                              ? ", \"density\": {\"type\": \"blobs\", \"blobs\": [{\"center\": "
                                "[0, 0, 0], \"radius\": 1e7, \"density\": 1}]}"
                              : "";
    snprintf(js, sizeof js,
             "{\"film\": {\"width\": 1, \"height\": 1, \"seed\": 9},"
             " \"camera\": {\"eye\": [0, 0, 4], \"look_at\": [0, 0, 0], \"fov_deg\": 0.001},"
             " \"lights\": [{\"type\": \"point\", \"position\": [0.8, 0.5, 0.3],"
             "   \"intensity\": [10, 10, 10]}],"
             " \"media\": [{\"bounds\": {\"min\": [-2, -2, -2], \"max\": [2, 2, 2]},"
             "   \"sigma_a\": [0.1, 0.1, 0.1], \"sigma_s\": [0.5, 0.5, 0.5], \"g\": %g%s}],"
             " \"integrator\": {\"max_depth\": 1}}",
             g, density);
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    if (!t.world)
        return;
    int spp = force_tracking ? 200000 : 40000;
    double s1 = 0, s2 = 0;
    xs_path_stats_t st = {0};
    for (int i = 0; i < spp; i++) {
        xs_sampler_t smp;
        xs_sampler_init(&smp, xs_rng_key(9, 0, 0, 0, (uint32_t)i));
        xs_sample_1d(&smp);
        xs_sample_1d(&smp);
        xs_v3 L = xs_integrate(t.world, xs_v3_make(0, 0, 4), xs_v3_make(0, 0, -1), &smp, &st);
        s1 += L.x;
        s2 += L.x * L.x;
    }
    double mean = s1 / spp, se = sqrt(fmax(0, s2 / spp - mean * mean) / (spp - 1));
    double o[3] = {0, 0, 4}, d[3] = {0, 0, -1}, lo[3] = {-2, -2, -2}, hi[3] = {2, 2, 2};
    double lp[3] = {0.8, 0.5, 0.3};
    double ref = xs_ref_single_scatter(o, d, INFINITY, lo, hi, 0.6, 0.5, g, lp, 10.0);
    double rel = fabs(mean - ref) / ref;
    if (rel > 0.01)
        fprintf(stderr, "single scatter g=%g tracking=%d: %.6f vs ref %.6f (se %.6f)\n", g,
                force_tracking, mean, ref, se);
    XS_CHECK(rel <= 0.01);
    XS_CHECK(se / ref < 0.004);
    xs_tw_close(&t);
}

static void test_single_scattering(void)
{
    const double gs[3] = {0.0, 0.5, -0.5};
    for (int i = 0; i < 3; i++)
        single_scatter_case(gs[i], 0);
    single_scatter_case(0.5, 1);
}

/* Single scattering of a spot light whose cone the camera ray crosses partly: the renderer
 * (equiangular sampling clipped to the cone, MIS with distance sampling) against a brute-force
 * midpoint quadrature of the same integral with the spot's smoothstep falloff. */
static double spot_factor(const double L[3], const double axis[3], double cos_o, double cos_i,
                          const double x[3])
{
    double v[3] = {x[0] - L[0], x[1] - L[1], x[2] - L[2]};
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    double c = (v[0] * axis[0] + v[1] * axis[1] + v[2] * axis[2]) / l;
    if (c >= cos_i)
        return 1.0;
    if (c <= cos_o)
        return 0.0;
    double u = (c - cos_o) / (cos_i - cos_o);
    return u * u * (3.0 - 2.0 * u);
}

static void test_spot_single_scattering(void)
{
    for (int tracking = 0; tracking < 2; tracking++) {
        char js[4096];
        snprintf(js, sizeof js,
                 "{\"film\": {\"width\": 1, \"height\": 1, \"seed\": 5},"
                 " \"camera\": {\"eye\": [0, 0, 4], \"look_at\": [0, 0, 0], \"fov_deg\": 0.001},"
                 " \"lights\": [{\"type\": \"spot\", \"position\": [0.2, 1.5, 0.2],"
                 "   \"direction\": [0.1, -1, -0.3], \"intensity\": [20, 20, 20],"
                 "   \"cone_deg\": 20, \"falloff_deg\": 6}],"
                 " \"media\": [{\"bounds\": {\"min\": [-2, -2, -2], \"max\": [2, 2, 2]},"
                 "   \"sigma_a\": [0.1, 0.1, 0.1], \"sigma_s\": [0.5, 0.5, 0.5], \"g\": 0.3%s}],"
                 " \"integrator\": {\"max_depth\": 1}}",
                 tracking ? ", \"density\": {\"type\": \"blobs\", \"blobs\": [{\"center\": "
                            "[0, 0, 0], \"radius\": 1e7, \"density\": 1}]}"
                          : "");
        xs_tw_t t;
        XS_CHECK(xs_tw_open(&t, js) == 0);
        if (!t.world)
            continue;
        int spp = tracking ? 240000 : 60000;
        double s1 = 0, s2 = 0;
        xs_path_stats_t st = {0};
        for (int i = 0; i < spp; i++) {
            xs_sampler_t smp;
            xs_sampler_init(&smp, xs_rng_key(5, 0, 0, 0, (uint32_t)i));
            xs_sample_1d(&smp);
            xs_sample_1d(&smp);
            xs_v3 Lr = xs_integrate(t.world, xs_v3_make(0, 0, 4), xs_v3_make(0, 0, -1), &smp, &st);
            s1 += Lr.x;
            s2 += Lr.x * Lr.x;
        }
        double mean = s1 / spp, se = sqrt(fmax(0, s2 / spp - mean * mean) / (spp - 1));
        /* Reference: the ray enters the box at z = 2 (t = 2) and leaves at z = -2 (t = 6). */
        double Lp[3] = {0.2, 1.5, 0.2}, ax[3] = {0.1, -1, -0.3};
        double an = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
        for (int k = 0; k < 3; k++)
            ax[k] /= an;
        double cos_o = cos(20 * XS_PI / 180), cos_i = cos(14 * XS_PI / 180);
        double bmin[3] = {-2, -2, -2}, bmax[3] = {2, 2, 2};
        int n = 400000;
        double ref = 0;
        for (int k = 0; k < n; k++) {
            double tt = 2.0 + 4.0 * (k + 0.5) / n;
            double x[3] = {0, 0, 4 - tt};
            double v[3] = {Lp[0] - x[0], Lp[1] - x[1], Lp[2] - x[2]};
            double r = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            double u[3] = {v[0] / r, v[1] / r, v[2] / r};
            double lo = 0, hi = r;
            double rin = xs_ref_clip(x, u, bmin, bmax, &lo, &hi) ? hi - lo : 0;
            /* light travels -u, then towards the eye along +z: cos = dot(-u, (0,0,1)) */
            double ph = xs_ref_hg(-u[2], 0.3);
            ref += exp(-0.6 * (tt - 2.0)) * 0.5 * ph * 20.0 * spot_factor(Lp, ax, cos_o, cos_i, x) /
                   (r * r) * exp(-0.6 * rin);
        }
        ref *= 4.0 / n;
        double rel = fabs(mean - ref) / ref;
        /* Tracking's estimator is noisier (ratio-tracked transmittance, approximate MIS
         * weights), so its power check is looser: 1% is still over 1.4 standard errors. */
        double se_max = tracking ? 0.007 : 0.004;
        if (rel > 0.01 || se / ref >= se_max)
            fprintf(stderr, "spot single scatter tracking=%d: %.6f vs ref %.6f (se %.6f)\n",
                    tracking, mean, ref, se);
        XS_CHECK(ref > 0.01);
        XS_CHECK(rel <= 0.01);
        XS_CHECK(se / ref < se_max);
        xs_tw_close(&t);
    }
}

/* Emissive absorbing slab, sigma_a = 1, thickness 1, emission 1, nothing behind it:
 * L = 1 - e^-1 (closed form exactly, tracking within 3 SE). */
static void test_emissive_slab(void)
{
    for (int tracking = 0; tracking < 2; tracking++) {
        char medium[1024];
        snprintf(medium, sizeof medium,
                 "{\"bounds\": {\"min\": [-100, -100, 0], \"max\": [100, 100, 1]},"
                 " \"sigma_a\": [1, 1, 1], \"sigma_s\": [0, 0, 0], \"emission\": [1, 1, 1]%s}",
                 tracking ? ", \"density\": {\"type\": \"blobs\", \"blobs\": [{\"center\": "
                            "[0, 0, 0], \"radius\": 1e7, \"density\": 1}]}"
                          : "");
        char *js = slab_scene(medium, "", 8, 8, 0.5, "{\"max_depth\": 4}");
        xs_tw_t t;
        XS_CHECK(xs_tw_open(&t, js) == 0);
        free(js);
        if (!t.world)
            continue;
        xs_stat3_t s = xs_tw_stats(&t, tracking ? 256 : 2);
        double want = 1.0 - exp(-1.0);
        if (tracking)
            XS_CHECK_NEAR(s.mean[0], want, 3 * s.se[0] + 1e-6);
        else
            XS_CHECK_NEAR(s.mean[0], want, 1e-4);
        xs_tw_close(&t);
    }
}

int main(void)
{
    XS_RUN(test_slab_closed_form);
    XS_RUN(test_slab_tracking);
    XS_RUN(test_linear_density);
    XS_RUN(test_marching_error_bound);
    XS_RUN(test_emissive_slab);
    XS_RUN(test_furnace_sphere);
    XS_RUN(test_furnace_media);
    XS_RUN(test_single_scattering);
    XS_RUN(test_spot_single_scattering);
    return xs_test_finish();
}
