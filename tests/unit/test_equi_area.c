/*
 * Equiangular sampling of area lights in media (integrator.c, equi_area_density): light point
 * first, then the scattering distance towards it, MIS-combined with distance sampling followed
 * by next-event estimation and by the phase function. It changes only the noise, never the
 * mean: each scene is rendered with it and without it (xs_world_opts_t.no_equiangular), with
 * independent seeds, and every 4x4 region's mean difference must be within 4 standard errors
 * of zero (SE from the spread of 8 independent replicates per pixel, pixels being independent
 * because the random numbers are hashed per pixel; 17 cells (the regions and the whole image) x 3
 * channels x 5 scenes at |z| > 4 give a false alarm about 1 run in 60 000 x 3 = 1 in 3 000 under
 * normality). The scenes: a one-sided quad light, an emissive sphere, a two-sided emissive quad, in
 * homogeneous fog (closed form) and in noise fog (tracking), and one with a spot light too (there
 * the area lights leave equiangular sampling to the spot: light.c). A sanity check makes sure the
 * comparison can fail: the light 5% brighter in one of the two renders is caught.
 */
#include <math.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"

#define W 24
#define H 18

static const char *scene_fmt =
    "{\"film\": {\"width\": 24, \"height\": 18, \"seed\": %d},"
    " \"camera\": {\"eye\": [0, 1.5, 3.8], \"look_at\": [0, 0.6, 0], \"fov_deg\": 60},"
    " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [0.7, 0.7, 0.7]},"
    "  \"lamp\": {\"type\": \"emissive\", \"radiance\": [%g, 6, 4]}},"
    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-2, 0, -2], \"edge_u\": [4, 0, 0],"
    "  \"edge_v\": [0, 0, 6], \"material\": \"w\"},"
    "  {\"type\": \"quad\", \"origin\": [-2, 0, -2], \"edge_u\": [4, 0, 0], \"edge_v\": [0, 3, 0],"
    "  \"material\": \"w\"}%s],"
    " \"lights\": [%s],"
    " \"media\": [{\"bounds\": {\"min\": [-2, 0, -2], \"max\": [2, 3, 4]},"
    "  \"sigma_a\": [0.03, 0.03, 0.03], \"sigma_s\": [0.3, 0.25, 0.2], \"g\": 0.4%s}],"
    " \"integrator\": {\"max_depth\": 3, \"rr_depth\": 3}}";

typedef struct area_case {
    const char *name;
    const char *shapes; /* extra shapes */
    const char *lights;
    const char *density;
} area_case_t;

static const area_case_t cases[] = {
    {"quad light, homogeneous", "",
     "{\"type\": \"quad\", \"origin\": [-0.5, 2.9, -0.5], \"edge_u\": [1, 0, 0],"
     " \"edge_v\": [0, 0, 1], \"radiance\": [%g, 6, 4]}",
     ""},
    {"emissive sphere, homogeneous",
     ", {\"type\": \"sphere\", \"center\": [0.6, 1.8, 0], \"radius\": 0.2, \"material\": \"lamp\"}",
     "", ""},
    {"emissive quad + spot, noise fog",
     ", {\"type\": \"quad\", \"origin\": [-1.2, 1, -1], \"edge_u\": [0.8, 0, 0],"
     " \"edge_v\": [0, 0.8, 0], \"material\": \"lamp\"}",
     "{\"type\": \"spot\", \"position\": [1, 2.5, 1], \"direction\": [-0.3, -1, -0.2],"
     " \"intensity\": [5, 5, 5], \"cone_deg\": 25, \"falloff_deg\": 5}",
     ", \"density\": {\"type\": \"noise\", \"octaves\": 3, \"frequency\": 0.8,"
     " \"amplitude\": 0.7, \"offset\": 0.5, \"seed\": 3}"},
    {"quad light, noise fog", "",
     "{\"type\": \"quad\", \"origin\": [-0.5, 2.9, -0.5], \"edge_u\": [1, 0, 0],"
     " \"edge_v\": [0, 0, 1], \"radiance\": [%g, 6, 4]}",
     ", \"density\": {\"type\": \"noise\", \"octaves\": 2, \"frequency\": 1.1,"
     " \"amplitude\": 0.8, \"offset\": 0.4, \"seed\": 5}"},
    {"sphere + quad light, homogeneous",
     ", {\"type\": \"sphere\", \"center\": [-0.8, 2.2, 0.5], \"radius\": 0.3, \"material\": "
     "\"lamp\"}",
     "{\"type\": \"quad\", \"origin\": [0.2, 2.9, -1], \"edge_u\": [0, 0, 0.6],"
     " \"edge_v\": [0.6, 0, 0], \"radiance\": [%g, 6, 4]}",
     ""},
};

/* Per-pixel mean and variance of the mean (from the spread of its samples), RGB. */
typedef struct px_stats {
    double mean[3 * W * H], var[3 * W * H];
} px_stats_t;

/* Renders one replicate of the case (its own seed) into sum and sum of squares of its pixel
 * means. */
static int render_one(const area_case_t *c, int seed, double red, bool equi, int spp,
                      px_stats_t *acc)
{
    char lights[512], json[4096];
    snprintf(lights, sizeof lights, c->lights, red);
    snprintf(json, sizeof json, scene_fmt, seed, red, c->shapes, lights, c->density);
    xs_world_opts_t opts = {.no_equiangular = !equi};
    return xs_reps_add(json, &opts, spp, W, H, acc->mean, acc->var, NULL, NULL);
}

/* REPS independent replicates (seeds seed * 100 + r) of spp samples each: per pixel, the mean
 * of the replicates and the variance of that mean, estimated from their spread (so it is the
 * true variance of the stratified estimate, not an overestimate from single samples). */
#define REPS 8
static px_stats_t *render_case(const area_case_t *c, int seed, double red, bool equi, int spp)
{
    px_stats_t *r = calloc(1, sizeof *r);
    for (int k = 0; r && k < REPS; k++)
        if (render_one(c, seed * 100 + k, red, equi, spp, r)) {
            free(r);
            return NULL;
        }
    if (r)
        xs_reps_finish(r->mean, r->var, 3 * W * H, REPS);
    return r;
}

/* Largest |z| over the 4x4 regions (and the whole image, k = 16) and channels of a - b, with
 * the variance of the difference of region means summed from the pixels' own variances. */
static double worst_z(const px_stats_t *a, const px_stats_t *b)
{
    return xs_reps_worst_z(a->mean, a->var, b->mean, b->var, W, H);
}

static void test_unbiased(void)
{
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        px_stats_t *a = render_case(&cases[i], 1, 8, true, 64);
        px_stats_t *b = render_case(&cases[i], 2, 8, false, 64);
        XS_CHECK(a && b);
        if (a && b) {
            double z = worst_z(a, b);
            printf("  %-34s worst |z| %.2f\n", cases[i].name, z);
            XS_CHECK(z <= 4.0);
        }
        free(a);
        free(b);
    }
}

/* The same comparison sees a light 5% brighter (the red channel of the quad light). */
static void test_sees_bias(void)
{
    px_stats_t *a = render_case(&cases[0], 1, 8 * 1.05, true, 64);
    px_stats_t *b = render_case(&cases[0], 2, 8, false, 64);
    XS_CHECK(a && b);
    if (a && b) {
        double z = worst_z(a, b);
        printf("  5%% brighter: worst |z| %.2f\n", z);
        XS_CHECK(z > 4.0);
    }
    free(a);
    free(b);
}

int main(void)
{
    XS_RUN(test_unbiased);
    XS_RUN(test_sees_bias);
    return xs_test_finish();
}
