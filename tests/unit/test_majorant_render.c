/*
 * The majorant grids change the cost of tracking, never the image's expectation: each scene is
 * rendered with the grids the cost model picks (xs_majorant_grid_init_auto: in these scenes a
 * coarse walk thinned by a fine grid) and with the previous majorants' shape, one majorant for
 * the whole domain (grid_res 1: what the previous cost model kept for every noise fog of
 * scenes/, with the previous bound), and for the noise fog also walking a fine grid alone
 * (grid_res 24, no thinning). Seeds differ, so the renders are independent; every 4x4 region's
 * mean difference must be within 4 standard errors of zero (SE from the spread of 8 independent
 * replicates per pixel; pixels are independent because the random numbers are hashed per pixel).
 * 17 cells (the regions and the whole image) x 3 channels per comparison at |z| > 4 give a false
 * alarm about 1 run in 3 000 per comparison under normality; the seeds are fixed, so a run's
 * result is too.
 *
 * The scenes: the benchmark's sparse fBm fog (much of it empty, where thinning drops almost
 * every collision), a dense fBm fog (balls_a's), overlapping blobs, and height fog plus noise in
 * two overlapping boxes (balls_b's shape). The comparison can fail: the same renders with the
 * thinning grid (or the walked one, if the model walks alone) scaled to 0.4 of its bound, a
 * majorant below sigma_t in places, must be caught (|z| > 4).
 */
#include <math.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"

#define W 24
#define H 18
#define REPS 8

static const char *scene_fmt =
    "{\"film\": {\"width\": 24, \"height\": 18, \"seed\": %d},"
    " \"camera\": {\"eye\": [0, 1.5, 3.6], \"look_at\": [0, 1.1, -1], \"fov_deg\": 60},"
    " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [0.7, 0.7, 0.7]},"
    "  \"r\": {\"type\": \"diffuse\", \"albedo\": [0.7, 0.2, 0.15]}},"
    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-3, 0, -4], \"edge_u\": [6, 0, 0],"
    "  \"edge_v\": [0, 0, 8], \"material\": \"w\"},"
    "  {\"type\": \"quad\", \"origin\": [-3, 0, -4], \"edge_u\": [6, 0, 0], \"edge_v\": [0, 3, 0],"
    "  \"material\": \"w\"},"
    "  {\"type\": \"sphere\", \"center\": [0.8, 0.6, -1.5], \"radius\": 0.6, \"material\": \"r\"}],"
    " \"lights\": [{\"type\": \"point\", \"position\": [-1.2, 2.5, 0.5], \"intensity\": [6, 6, 5]},"
    "  {\"type\": \"quad\", \"origin\": [-0.5, 2.99, -2], \"edge_u\": [1, 0, 0],"
    "   \"edge_v\": [0, 0, 1], \"radiance\": [8, 7, 6]}],"
    " \"media\": [%s],"
    " \"integrator\": {\"max_depth\": 3, \"rr_depth\": 3, \"method\": \"tracking\"}}";

typedef struct render_case {
    const char *name;
    const char *media;
    bool fine_walk; /* also compare a fine grid walked alone */
} render_case_t;

static const render_case_t cases[] = {
    {"sparse fBm fog (bench)",
     "{\"bounds\": {\"min\": [-3, 0, -4], \"max\": [3, 3, 4]},"
     " \"sigma_a\": [0.05, 0.05, 0.05], \"sigma_s\": [0.8, 0.7, 0.6], \"g\": 0.3,"
     " \"density\": {\"type\": \"noise\", \"octaves\": 4, \"frequency\": 0.7, \"amplitude\": 1.5,"
     "   \"offset\": -0.25, \"seed\": 11}}",
     true},
    {"dense fBm fog (balls_a)",
     "{\"bounds\": {\"min\": [-3, 0, -4], \"max\": [3, 3, 4]},"
     " \"sigma_a\": [0.03, 0.03, 0.03], \"sigma_s\": [0.4, 0.35, 0.3], \"g\": 0.3,"
     " \"density\": {\"type\": \"noise\", \"octaves\": 4, \"frequency\": 0.45, \"amplitude\": 1.0,"
     "   \"offset\": 0.35, \"seed\": 7}}",
     false},
    {"overlapping blobs",
     "{\"sigma_a\": [0.05, 0.05, 0.05], \"sigma_s\": [1.5, 1.3, 1.1], \"g\": 0.2,"
     " \"density\": {\"type\": \"blobs\", \"blobs\": ["
     "   {\"center\": [-0.8, 1.2, -1], \"radius\": 0.5, \"density\": 2},"
     "   {\"center\": [-0.3, 1.4, -0.8], \"radius\": 0.4, \"density\": 1.5},"
     "   {\"center\": [1.2, 1.8, -2], \"radius\": 0.35, \"density\": 2.5}]}}",
     false},
    {"height fog + noise (balls_b)",
     "{\"bounds\": {\"min\": [-3, 0, -4], \"max\": [3, 3, 4]},"
     " \"sigma_a\": [0.015, 0.015, 0.015], \"sigma_s\": [0.35, 0.35, 0.35], \"g\": 0.2,"
     " \"density\": {\"type\": \"height_exp\", \"base\": 1.0, \"falloff\": 0.6, \"y0\": 0}},"
     " {\"bounds\": {\"min\": [-3, 0, -4], \"max\": [3, 1.8, 4]},"
     " \"sigma_a\": [0.005, 0.005, 0.005], \"sigma_s\": [0.3, 0.3, 0.3], \"g\": 0.5,"
     " \"density\": {\"type\": \"noise\", \"octaves\": 3, \"frequency\": 0.6, \"amplitude\": 1.0,"
     "   \"offset\": 0.0, \"seed\": 21}}",
     false},
};

/* Per-pixel mean and variance of the mean, RGB. */
typedef struct px_stats {
    double mean[3 * W * H], var[3 * W * H];
} px_stats_t;

/* grid_res as xs_media_opts_t takes it (0: the cost model's grids); shrink > 0 scales the
 * grid that bounds the density lookups (the thinning grid, or the walked one) by that factor. */
typedef struct variant {
    int grid_res;
    double shrink;
} variant_t;

static void shrink_grid(xs_media_t *M, double f)
{
    xs_majorant_grid_t *g = M->has_fine ? &M->fine : &M->grid;
    size_t cells = (size_t)g->n[0] * g->n[1] * g->n[2];
    for (size_t i = 0; i < cells; i++)
        g->sigma[i] = (float)(g->sigma[i] * f);
    g->max_sigma *= f;
}

static int render_one(const render_case_t *c, int seed, variant_t v, int spp, px_stats_t *acc,
                      char *desc, size_t desc_len)
{
    char json[8192];
    snprintf(json, sizeof json, scene_fmt, seed, c->media);
    xs_scene_t *s = NULL;
    xs_world_t *w = NULL;
    xs_error_t err = {0};
    if (xs_scene_parse(json, strlen(json), "/tmp", "/tmp", &s, &err)) {
        fprintf(stderr, "parse: %s\n", err.message);
        return -1;
    }
    xs_world_opts_t opts = {.media = {.grid_res = v.grid_res}};
    if (xs_world_new(s, &opts, &w, &err)) {
        fprintf(stderr, "world: %s\n", err.message);
        xs_scene_free(s);
        return -1;
    }
    xs_media_t *M = &w->media;
    if (v.shrink > 0)
        shrink_grid(M, v.shrink);
    if (desc)
        snprintf(desc, desc_len, "walk %dx%dx%d%s", M->grid.n[0], M->grid.n[1], M->grid.n[2],
                 M->has_fine ? ", thinned" : "");
    xs_path_stats_t st = {0};
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            xs_v3 L = xs_render_pixel(w, x, y, spp, 0, &st);
            double val[3] = {L.x, L.y, L.z};
            for (int k = 0; k < 3; k++) {
                acc->mean[3 * (y * W + x) + k] += val[k];
                acc->var[3 * (y * W + x) + k] += val[k] * val[k];
            }
        }
    xs_world_free(w);
    xs_scene_free(s);
    return 0;
}

/* REPS independent replicates (seeds seed * 100 + r) of spp samples each. */
static px_stats_t *render_case(const render_case_t *c, int seed, variant_t v, int spp, char *desc,
                               size_t desc_len)
{
    px_stats_t *r = calloc(1, sizeof *r);
    for (int k = 0; r && k < REPS; k++)
        if (render_one(c, seed * 100 + k, v, spp, r, k == 0 ? desc : NULL, desc_len)) {
            free(r);
            return NULL;
        }
    if (r)
        xs_reps_finish(r->mean, r->var, 3 * W * H, REPS);
    return r;
}

/* Worst |z| of a against b, and the relative difference of their whole-image means. */
static double compare(const px_stats_t *a, const px_stats_t *b, double *rel)
{
    double sa = 0, sb = 0;
    for (int i = 0; i < 3 * W * H; i++) {
        sa += a->mean[i];
        sb += b->mean[i];
    }
    *rel = sb > 0 ? sa / sb - 1 : 0;
    return xs_reps_worst_z(a->mean, a->var, b->mean, b->var, W, H);
}

#define SPP 24

static void test_same_image(void)
{
    const variant_t chosen = {0, 0}, one_cell = {1, 0}, fine_walk = {24, 0};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char desc[64] = "", desc_b[64] = "";
        px_stats_t *a = render_case(&cases[i], 1, chosen, SPP, desc, sizeof desc);
        px_stats_t *b = render_case(&cases[i], 2, one_cell, SPP, desc_b, sizeof desc_b);
        XS_CHECK(a && b);
        if (a && b) {
            double rel, z = compare(a, b, &rel);
            printf("  %-30s %-24s vs one cell: worst |z| %.2f, image mean %+.4f\n", cases[i].name,
                   desc, z, rel);
            XS_CHECK(z <= 4.0);
        }
        if (a && cases[i].fine_walk) {
            px_stats_t *c = render_case(&cases[i], 3, fine_walk, SPP, desc_b, sizeof desc_b);
            XS_CHECK(c != NULL);
            if (c) {
                double rel, z = compare(a, c, &rel);
                printf("  %-30s %-24s vs %s: worst |z| %.2f, image mean %+.4f\n", cases[i].name,
                       desc, desc_b, z, rel);
                XS_CHECK(z <= 4.0);
            }
            free(c);
        }
        free(a);
        free(b);
    }
}

/* A majorant below sigma_t somewhere biases tracking, and the comparison sees it. */
static void test_sees_bias(void)
{
    const variant_t broken = {0, 0.4}, one_cell = {1, 0};
    for (size_t i = 0; i < 2; i++) {
        char desc[64] = "";
        px_stats_t *a = render_case(&cases[i], 1, broken, SPP, desc, sizeof desc);
        px_stats_t *b = render_case(&cases[i], 2, one_cell, SPP, NULL, 0);
        XS_CHECK(a && b);
        if (a && b) {
            double rel, z = compare(a, b, &rel);
            printf("  %-30s lookup grid x 0.4: worst |z| %.2f, image mean %+.4f\n", cases[i].name,
                   z, rel);
            XS_CHECK(z > 4.0);
        }
        free(a);
        free(b);
    }
}

int main(void)
{
    XS_RUN(test_same_image);
    XS_RUN(test_sees_bias);
    return xs_test_finish();
}
