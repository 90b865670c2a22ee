/*
 * Light tracing of caustics (worker/lighttrace.h).
 *
 * 1. A mirror caustic in closed form. A point light of intensity I at height h over a
 *    diffuse floor (albedo rho) under a horizontal mirror at height m (reflectance 1): the
 *    floor gets the light directly and from its mirror image at height 2m - h, so with
 *    max_depth 2 a floor point at horizontal distance s from the light has radiance
 *        L = rho / pi * I * (h / r1^3 + (2m - h) / r2^3),  r1^2 = s^2 + h^2, r2^2 = s^2 + (2m-h)^2.
 *    A path tracer cannot find the second term at all (next-event estimation cannot pass a
 *    mirror): with light_tracing "off" the image lacks it, which the test also checks, so the
 *    comparison can fail. Rendered where it sits and moved far from the origin.
 * 2. Unbiasedness on a glossy sphere (roughness 0.15, the sample scene's chrome) and a
 *    plastic one (the path tracer's) under a spot, a point, a quad light and an emissive sphere,
 *    in fog that ends before the camera and in fog the camera sits in: light
 *    tracing on against off, 4x4 regions and the whole image, replicates
 *    with independent seeds, |z| <= 5 (17 cells x 3 channels; under normality a false alarm
 *    in about 1 of 30 000 runs, and the seeds are fixed, so a run is reproducible).
 * 3. The same bits from 1 and 2 threads, and from two tiles whose shares are added by
 *    proto/lightsum.h, as the daemon's stitcher does.
 */
#include <math.h>

#include "proto/lightsum.h"
#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"
#include "worker/tile.h"

/* A whole-frame gold render through the tile path (what xsworker render does). */
static xs_image_t *render_frame(const char *json, int spp, int threads)
{
    xs_tw_t t;
    if (xs_tw_open(&t, json))
        return NULL;
    xs_sampling_t smp = {.mode = XS_MODE_GOLD, .max_spp = spp, .min_spp = spp};
    xs_tile_ctx_t ctx;
    xs_error_t err = {0};
    xs_image_t *img = NULL;
    if (xs_tile_ctx_init(&ctx, t.world, &smp, NULL, true, threads, &err) ||
        xs_tile_render(&ctx, 0, 0, t.scene->film.width, t.scene->film.height, false, &img, NULL,
                       NULL, &err))
        fprintf(stderr, "render failed: %s\n", err.message);
    xs_tile_ctx_close(&ctx);
    xs_tw_close(&t);
    return img;
}

/* ---- 1. mirror caustic ------------------------------------------------------------------ */

#define MW 24
#define MH 18
static const double RHO = 0.5, INTENSITY = 10, LH = 1.0, MIRROR = 2.0, CAM = 1.5;
static const double LX = 0.5, FOV = 30;

static void mirror_scene(char *buf, size_t n, double sx, double sy, double sz, const char *lt)
{
    /* lt: the value of integrator.light_tracing, optionally followed by more fields. */
    snprintf(buf, n,
             "{\"film\": {\"width\": %d, \"height\": %d, \"seed\": 5},"
             " \"camera\": {\"eye\": [%.17g, %.17g, %.17g], \"look_at\": [%.17g, %.17g, %.17g],"
             "  \"up\": [0, 0, -1], \"fov_deg\": %g},"
             " \"materials\": {\"floor\": {\"type\": \"diffuse\", \"albedo\": [%g, %g, %g]},"
             "  \"mirror\": {\"type\": \"conductor\", \"albedo\": [1, 1, 1], \"roughness\": 0}},"
             " \"shapes\": [{\"type\": \"quad\", \"origin\": [%.17g, %.17g, %.17g],"
             "  \"edge_u\": [8, 0, 0], \"edge_v\": [0, 0, 8], \"material\": \"floor\"},"
             "  {\"type\": \"quad\", \"origin\": [%.17g, %.17g, %.17g], \"edge_u\": [8, 0, 0],"
             "  \"edge_v\": [0, 0, 8], \"material\": \"mirror\"}],"
             " \"lights\": [{\"type\": \"point\", \"position\": [%.17g, %.17g, %.17g],"
             "  \"intensity\": [%g, %g, %g]}],"
             " \"integrator\": {\"max_depth\": 2, \"rr_depth\": 5, \"light_tracing\": %s}}",
             MW, MH, sx, sy + CAM, sz, sx, sy, sz, FOV, RHO, RHO, RHO, sx - 4, sy, sz - 4, sx - 4,
             sy + MIRROR, sz - 4, sx + LX, sy + LH, sz, INTENSITY, INTENSITY, INTENSITY, lt);
}

/* The closed form at floor point (x, z) (relative to the light's foot at x = LX). */
static double mirror_expect(double x, double z)
{
    double s2 = (x - LX) * (x - LX) + z * z, h2 = 2 * MIRROR - LH;
    double r1 = sqrt(s2 + LH * LH), r2 = sqrt(s2 + h2 * h2);
    return RHO / XS_PI * INTENSITY * (LH / (r1 * r1 * r1) + h2 / (r2 * r2 * r2));
}

/* Mean over pixel (px, py) of the closed form, 4 x 4 points per pixel: the camera looks
 * straight down from height CAM with up = -z, so film x runs along +x and film y along +z. */
static double mirror_pixel(int px, int py)
{
    double t = tan(0.5 * FOV * XS_PI / 180.0), aspect = (double)MW / MH, sum = 0;
    for (int j = 0; j < 4; j++)
        for (int i = 0; i < 4; i++) {
            double fx = px + (i + 0.5) / 4, fy = py + (j + 0.5) / 4;
            double sx = (2 * fx / MW - 1) * t * aspect, sy = (1 - 2 * fy / MH) * t;
            sum += mirror_expect(CAM * sx, -CAM * sy);
        }
    return sum / 16;
}

/* z of (image - closed form) over all pixels, the noise estimated from the residuals. */
static double mirror_z(const xs_image_t *img, double *rel)
{
    int c = xs_image_channel(img, "G");
    double s1 = 0, s2 = 0, e = 0;
    int n = MW * MH;
    for (int y = 0; y < MH; y++)
        for (int x = 0; x < MW; x++) {
            double want = mirror_pixel(x, y);
            double d = *xs_image_at((xs_image_t *)img, c, x, y) - want;
            s1 += d;
            s2 += d * d;
            e += want;
        }
    double mean = s1 / n, var = s2 / n - mean * mean;
    *rel = s1 / e;
    return mean / sqrt(fmax(var, 1e-300) / (n - 1));
}

/* Renders the mirror scene (moved by sh, integrator fields lt) and returns image / closed
 * form - 1 and its z; false if it did not render. */
static bool mirror_case(const double sh[3], const char *lt, int spp, const char *label, double *rel,
                        double *z)
{
    char json[4096];
    mirror_scene(json, sizeof json, sh[0], sh[1], sh[2], lt);
    xs_image_t *img = render_frame(json, spp, 2);
    XS_CHECK(img != NULL);
    if (!img)
        return false;
    *z = mirror_z(img, rel);
    printf("mirror caustic, %s: image / closed form - 1 = %+.4f, z %+.2f\n", label, *rel, *z);
    xs_image_free(img);
    return true;
}

static void test_mirror(void)
{
    static const double shifts[][3] = {{0, 0, 0}, {1e3, -500, 200}};
    static const char *const labels[] = {"where it is", "moved by (1e3, -500, 200)"};
    double rel, z;
    for (size_t k = 0; k < 2; k++)
        if (mirror_case(shifts[k], "\"auto\"", 256, labels[k], &rel, &z))
            XS_CHECK(fabs(z) <= 4 && fabs(rel) <= 0.01);
    /* filter_glossy (biased, opt-in) leaves light-traced paths alone: still the closed form. */
    if (mirror_case(shifts[0], "\"auto\", \"filter_glossy\": 1", 256, "filter_glossy 1", &rel, &z))
        XS_CHECK(fabs(z) <= 4 && fabs(rel) <= 0.01);
    /* Without light tracing the mirror's light is missing: far below the closed form. */
    if (mirror_case(shifts[0], "\"off\"", 16, "light tracing off", &rel, &z))
        XS_CHECK(rel < -0.05 && z < -10);
}

/* ---- 2. unbiased on a rough glossy sphere ----------------------------------------------- */

#define GW 24
#define GH 18
#define REPS 8

static void glossy_scene(char *buf, size_t n, int seed, const char *lt, double fog_z)
{
    snprintf(
        buf, n,
        "{\"film\": {\"width\": %d, \"height\": %d, \"seed\": %d},"
        " \"camera\": {\"eye\": [0, 1.4, 4.5], \"look_at\": [0.3, 0.5, 0], \"fov_deg\": 45},"
        " \"materials\": {\"floor\": {\"type\": \"diffuse\", \"albedo\": [0.6, 0.55, 0.5]},"
        "  \"chrome\": {\"type\": \"conductor\", \"albedo\": [0.9, 0.9, 0.9], \"roughness\": 0.15},"
        "  \"coat\": {\"type\": \"plastic\", \"albedo\": [0.2, 0.4, 0.8], \"roughness\": 0.1},"
        "  \"lamp\": {\"type\": \"emissive\", \"radiance\": [6, 5, 4]}},"
        " \"shapes\": [{\"type\": \"quad\", \"origin\": [-4, 0, -4], \"edge_u\": [8, 0, 0],"
        "  \"edge_v\": [0, 0, 8], \"material\": \"floor\"},"
        "  {\"type\": \"quad\", \"origin\": [-4, 0, -2], \"edge_u\": [8, 0, 0],"
        "  \"edge_v\": [0, 4, 0], \"material\": \"floor\"},"
        "  {\"type\": \"sphere\", \"center\": [0.6, 0.6, 0.3], \"radius\": 0.6, \"material\": "
        "\"chrome\"},"
        "  {\"type\": \"sphere\", \"center\": [-0.8, 0.4, 0.6], \"radius\": 0.4, \"material\": "
        "\"coat\"},"
        "  {\"type\": \"sphere\", \"center\": [1.6, 1.6, -0.5], \"radius\": 0.12, \"material\": "
        "\"lamp\"}],"
        " \"lights\": [{\"type\": \"spot\", \"position\": [-1.2, 3, 1.5], \"direction\": [0.45, "
        "-1, -0.3],"
        "  \"intensity\": [30, 28, 25], \"cone_deg\": 25, \"falloff_deg\": 5},"
        "  {\"type\": \"point\", \"position\": [1.8, 2.2, 1.8], \"intensity\": [3, 3, 4]},"
        "  {\"type\": \"quad\", \"origin\": [-0.3, 2.9, -0.3], \"edge_u\": [0.6, 0, 0],"
        "  \"edge_v\": [0, 0, 0.6], \"radiance\": [4, 4, 4]}],"
        " \"media\": [{\"bounds\": {\"min\": [-4, 0, -2], \"max\": [4, 4, %g]},"
        "  \"sigma_a\": [0.01, 0.01, 0.01], \"sigma_s\": [0.12, 0.12, 0.12], \"g\": 0.3}],"
        " \"integrator\": {\"max_depth\": 4, \"rr_depth\": 2, \"light_tracing\": \"%s\"}}",
        GW, GH, seed, fog_z, lt);
}

static void reps(const char *lt, double fog_z, int spp, int seed0, double *mean, double *var)
{
    char json[4096];
    memset(mean, 0, sizeof(double) * 3 * GW * GH);
    memset(var, 0, sizeof(double) * 3 * GW * GH);
    for (int r = 0; r < REPS; r++) {
        glossy_scene(json, sizeof json, seed0 + r, lt, fog_z);
        xs_image_t *img = render_frame(json, spp, 2);
        XS_CHECK(img != NULL);
        if (!img)
            return;
        for (int c = 0; c < 3; c++)
            for (int i = 0; i < GW * GH; i++) {
                double v = img->data[c][i];
                mean[3 * i + c] += v;
                var[3 * i + c] += v * v;
            }
        xs_image_free(img);
    }
    xs_reps_finish(mean, var, 3 * GW * GH, REPS);
}

/* Light tracing on against off in the scene with fog up to z = fog_z (the eye is at 4.5). */
static void glossy_unbiased(double fog_z, const char *what)
{
    static double am[3 * GW * GH], av[3 * GW * GH], bm[3 * GW * GH], bv[3 * GW * GH];
    reps("auto", fog_z, 16, 100, am, av);
    reps("off", fog_z, 64, 200, bm, bv);
    double z = xs_reps_worst_z(am, av, bm, bv, GW, GH);
    double sa = 0, sb = 0;
    for (int i = 0; i < 3 * GW * GH; i++) {
        sa += am[i];
        sb += bm[i];
    }
    printf("glossy sphere in fog, %s: light tracing on / off = %.4f, worst region |z| %.2f\n", what,
           sa / sb, z);
    XS_CHECK(z <= 5);
    /* The comparison can fail: 5% more light in one of them is caught. */
    for (int i = 0; i < 3 * GW * GH; i++) {
        am[i] *= 1.05;
        av[i] *= 1.05 * 1.05;
    }
    XS_CHECK(xs_reps_worst_z(am, av, bm, bv, GW, GH) > 5);
}

static void test_glossy_unbiased(void)
{
    glossy_unbiased(4, "camera outside it");
    /* The eye in the fog: scattering next to it stays the path tracer's (xs_lt_near_camera),
     * and the partition must still count every path once. */
    glossy_unbiased(6, "camera inside it");
}

/* ---- 3. the same bits however it is rendered -------------------------------------------- */

static void test_bits(void)
{
    char json[4096];
    glossy_scene(json, sizeof json, 7, "auto", 6);
    xs_image_t *one = render_frame(json, 4, 1), *two = render_frame(json, 4, 2);
    XS_CHECK(one && two);
    if (!one || !two)
        goto out;
    for (int c = 0; c < 3; c++)
        XS_CHECK(memcmp(one->data[c], two->data[c], sizeof(float) * GW * GH) == 0);

    /* Two tiles, left and right of x = 9: the anchors of shares 0 and 1 (x = 3, 9) fall in
     * different tiles, so each tile carries some. Pasted, shares added: the frame. */
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, json) == 0);
    xs_sampling_t smp = {.mode = XS_MODE_GOLD, .max_spp = 4, .min_spp = 4};
    xs_tile_ctx_t ctx;
    xs_error_t err = {0};
    XS_CHECK(xs_tile_ctx_init(&ctx, t.world, &smp, NULL, false, 2, &err) == 0);
    xs_image_t *frame = NULL, *shares[XS_LT_SHARES] = {0};
    XS_CHECK(xs_image_new(GW, GH, 0, 0, GW, GH, &frame) == 0);
    for (int c = 0; c < 3; c++)
        xs_image_add_channel(frame, c == 0 ? "R" : c == 1 ? "G" : "B");
    int carried = 0, tiles_with_shares = 0;
    const int rects[2][4] = {{0, 0, 9, GH}, {9, 0, GW, GH}};
    for (int k = 0; k < 2; k++) {
        xs_image_t *tile = NULL, *mine[XS_LT_SHARES] = {0};
        XS_CHECK(xs_tile_render(&ctx, rects[k][0], rects[k][1], rects[k][2], rects[k][3], false,
                                &tile, mine, NULL, &err) == 0);
        if (!tile)
            continue;
        int here = 0;
        for (int s = 0; s < XS_LT_SHARES; s++)
            if (mine[s]) {
                XS_CHECK(shares[s] == NULL);
                shares[s] = mine[s];
                here++;
            }
        carried += here;
        tiles_with_shares += here > 0;
        for (int c = 0; c < 3; c++)
            for (int y = tile->y0; y < tile->y1; y++)
                for (int x = tile->x0; x < tile->x1; x++)
                    *xs_image_at(frame, c, x, y) = *xs_image_at(tile, c, x, y);
        xs_image_free(tile);
    }
    XS_CHECK_INT(carried, XS_LT_SHARES);
    XS_CHECK_INT(tiles_with_shares, 2);
    XS_CHECK(xs_lightsum_add(frame, shares, XS_LT_SHARES, &err) == 0);
    for (int c = 0; c < 3; c++)
        XS_CHECK(memcmp(frame->data[c], one->data[c], sizeof(float) * GW * GH) == 0);
    /* And light tracing did contribute (the shares are not all zero). */
    double lt = 0;
    for (int s = 0; s < XS_LT_SHARES; s++)
        if (shares[s])
            for (int i = 0; i < GW * GH; i++)
                lt += shares[s]->data[1][i];
    XS_CHECK(lt > 0);
    for (int s = 0; s < XS_LT_SHARES; s++)
        xs_image_free(shares[s]);
    xs_image_free(frame);
    xs_tile_ctx_close(&ctx);
    xs_tw_close(&t);
out:
    xs_image_free(one);
    xs_image_free(two);
}

int main(void)
{
    XS_RUN(test_mirror);
    XS_RUN(test_bits);
    XS_RUN(test_glossy_unbiased);
    return xs_test_finish();
}
