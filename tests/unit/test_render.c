/*
 * The render invariant: the image does not depend on how it was rendered. The full frame
 * equals the union of uneven tiles bit for bit, one thread equals two, and rendering twice
 * gives the same bits. Uses a scene with every kind of light, surface and a heterogeneous and
 * a homogeneous medium, so every estimator's random number use is covered.
 */
#include "proto/image.h"
#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"

static const char *SCENE =
    "{\"film\": {\"width\": 37, \"height\": 23, \"seed\": 5},"
    " \"camera\": {\"eye\": [0, 1.2, 5], \"look_at\": [0, 0.8, 0], \"fov_deg\": 50},"
    " \"materials\": {\"floor\": {\"type\": \"diffuse\", \"albedo\": [0.6, 0.6, 0.6]},"
    "   \"gold\": {\"type\": \"conductor\", \"albedo\": [0.9, 0.7, 0.3], \"roughness\": 0.2},"
    "   \"mirror\": {\"type\": \"conductor\", \"albedo\": [0.9, 0.9, 0.9]},"
    "   \"glass\": {\"type\": \"dielectric\", \"ior\": 1.5},"
    "   \"plastic\": {\"type\": \"plastic\", \"albedo\": [0.1, 0.3, 0.8], \"roughness\": 0.3},"
    "   \"lamp\": {\"type\": \"emissive\", \"radiance\": [5, 4, 3]}},"
    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-4, 0, -4], \"edge_u\": [8, 0, 0],"
    "   \"edge_v\": [0, 0, 8], \"material\": \"floor\"},"
    "  {\"type\": \"sphere\", \"center\": [-1.2, 0.5, 0], \"radius\": 0.5, \"material\": \"gold\"},"
    "  {\"type\": \"sphere\", \"center\": [0, 0.5, 0.5], \"radius\": 0.5, \"material\": \"glass\"},"
    "  {\"type\": \"sphere\", \"center\": [1.2, 0.5, 0], \"radius\": 0.5, \"material\": "
    "\"plastic\"},"
    "  {\"type\": \"sphere\", \"center\": [0, 1.6, -1], \"radius\": 0.3, \"material\": \"mirror\"},"
    "  {\"type\": \"sphere\", \"center\": [2, 2, -2], \"radius\": 0.2, \"material\": \"lamp\"}],"
    " \"lights\": [{\"type\": \"point\", \"position\": [1, 3, 1], \"intensity\": [10, 10, 10]},"
    "  {\"type\": \"spot\", \"position\": [-2, 3, 1], \"direction\": [0.5, -1, -0.2],"
    "   \"intensity\": [30, 30, 30], \"cone_deg\": 20, \"falloff_deg\": 5},"
    "  {\"type\": \"quad\", \"origin\": [-0.5, 3, -0.5], \"edge_u\": [1, 0, 0],"
    "   \"edge_v\": [0, 0, 1], \"radiance\": [3, 3, 3]},"
    "  {\"type\": \"directional\", \"direction\": [0.3, -1, 0.2], \"irradiance\": [0.5, 0.5, 0.5]},"
    "  {\"type\": \"environment\", \"radiance\": [0.05, 0.05, 0.08]}],"
    " \"media\": [{\"bounds\": {\"min\": [-3, 0, -3], \"max\": [3, 3, 3]},"
    "   \"sigma_a\": [0.02, 0.02, 0.02], \"sigma_s\": [0.2, 0.25, 0.3], \"g\": 0.4,"
    "   \"density\": {\"type\": \"noise\", \"octaves\": 3, \"frequency\": 0.8, \"amplitude\": 1,"
    "     \"offset\": 0.3, \"seed\": 7}},"
    "  {\"sigma_a\": [0.01, 0.01, 0.01], \"sigma_s\": [0.02, 0.02, 0.02], \"g\": -0.2}],"
    " \"integrator\": {\"max_depth\": 5, \"rr_depth\": 2}}";

static xs_image_t *new_target(const xs_scene_t *s, int x0, int y0, int x1, int y1)
{
    xs_image_t *img = NULL;
    if (xs_image_new(s->film.width, s->film.height, x0, y0, x1, y1, &img))
        return NULL;
    xs_image_add_channel(img, "R");
    xs_image_add_channel(img, "G");
    xs_image_add_channel(img, "B");
    return img;
}

static void render_rect(const xs_tw_t *t, xs_image_t *img, int x0, int y0, int x1, int y1,
                        int threads, int spp)
{
    /* The camera paths' part only: a whole frame would also get light tracing's shares, which
     * tiles carry apart (test_lighttrace.c checks those bits). */
    xs_render_opts_t o = {.x0 = x0,
                          .y0 = y0,
                          .x1 = x1,
                          .y1 = y1,
                          .threads = threads,
                          .spp = spp,
                          .camera_only = true};
    xs_error_t err = {0};
    XS_CHECK_INT(xs_render(t->world, &o, img, NULL, &err), 0);
}

static long count_diff(const xs_image_t *full, const xs_image_t *tile)
{
    long diff = 0;
    for (int c = 0; c < 3; c++)
        for (int y = tile->y0; y < tile->y1; y++)
            for (int x = tile->x0; x < tile->x1; x++) {
                float a = *xs_image_at((xs_image_t *)full, c, x, y);
                float b = *xs_image_at((xs_image_t *)tile, c, x, y);
                if (memcmp(&a, &b, sizeof a) != 0)
                    diff++;
            }
    return diff;
}

static void test_tiles_and_threads(void)
{
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, SCENE) == 0);
    if (!t.world)
        return;
    const xs_scene_t *s = t.scene;
    int W = s->film.width, H = s->film.height;
    xs_image_t *full = new_target(s, 0, 0, W, H);
    render_rect(&t, full, 0, 0, W, H, 2, 3);
    /* The picture is not trivially black or constant. */
    double sum = 0, sum2 = 0;
    for (size_t i = 0; i < xs_image_pixels(full); i++) {
        sum += full->data[1][i];
        sum2 += full->data[1][i] * full->data[1][i];
    }
    double mean = sum / xs_image_pixels(full);
    XS_CHECK(mean > 0.01);
    XS_CHECK(sum2 / xs_image_pixels(full) - mean * mean > 1e-6);

    const int tiles[][4] = {
        {0, 0, 11, 7}, {11, 0, 37, 7}, {0, 7, 5, 23}, {5, 7, 36, 23}, {36, 7, 37, 23}};
    for (size_t i = 0; i < sizeof tiles / sizeof *tiles; i++) {
        const int *r = tiles[i];
        xs_image_t *tile = new_target(s, r[0], r[1], r[2], r[3]);
        render_rect(&t, tile, r[0], r[1], r[2], r[3], 1, 3);
        XS_CHECK_INT(count_diff(full, tile), 0);
        xs_image_free(tile);
    }
    xs_image_t *one = new_target(s, 0, 0, W, H);
    render_rect(&t, one, 0, 0, W, H, 1, 3);
    XS_CHECK_INT(count_diff(full, one), 0);
    xs_image_free(one);
    xs_image_free(full);
    xs_tw_close(&t);
}

/* Continuing a pixel from the exact sum of its first samples is the same arithmetic as
 * rendering it in one go (xs-adaptive's pilot reuse), and a prefix is the first samples:
 * a render given the float means of samples 0..1 stays within float rounding of the fresh
 * one and traces only the rest. */
static void test_continue_from_prefix(void)
{
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, SCENE) == 0);
    if (!t.world)
        return;
    const xs_scene_t *s = t.scene;
    int W = s->film.width, H = s->film.height;
    float *mean[3];
    for (int c = 0; c < 3; c++)
        mean[c] = calloc((size_t)W * H, sizeof(float));
    long exact = 0, pixels = 0;
    for (int y = 0; y < H; y += 3)
        for (int x = 0; x < W; x += 2) {
            xs_path_stats_t st = {0};
            double sum[3] = {0, 0, 0};
            for (int i = 0; i < 2; i++) {
                xs_v3 L = xs_render_sample(t.world, x, y, i, 0, &st);
                sum[0] += L.x, sum[1] += L.y, sum[2] += L.z;
            }
            for (int c = 0; c < 3; c++)
                mean[c][(size_t)y * W + x] = (float)(sum[c] / 2);
            xs_v3 a = xs_render_pixel(t.world, x, y, 6, 0, &st);
            xs_v3 b = xs_render_pixel_from(t.world, x, y, 2, sum, 6, 0, &st);
            exact += !memcmp(&a, &b, sizeof a);
            pixels++;
        }
    XS_CHECK_INT(exact, pixels);

    xs_image_t *fresh = new_target(s, 0, 0, W, H), *cont = new_target(s, 0, 0, W, H);
    xs_render_opts_t o = {.x0 = 0, .y0 = 0, .x1 = W, .y1 = H, .threads = 2, .spp = 6};
    xs_render_stats_t st_fresh = {0}, st_cont = {0};
    xs_error_t err = {0};
    XS_CHECK_INT(xs_render(t.world, &o, fresh, &st_fresh, &err), 0);
    for (int c = 0; c < 3; c++)
        o.prefix[c] = mean[c];
    o.prefix_n = 2;
    XS_CHECK_INT(xs_render(t.world, &o, cont, &st_cont, &err), 0);
    double worst = 0;
    for (int c = 0; c < 3; c++)
        for (int y = 0; y < H; y += 3)
            for (int x = 0; x < W; x += 2) {
                double a = *xs_image_at(fresh, c, x, y), b = *xs_image_at(cont, c, x, y);
                worst = fmax(worst, fabs(a - b) / (fabs(a) + 1e-6));
            }
    XS_CHECK(worst < 1e-5);
    /* Fewer paths were traced: the pilot's were not traced again. */
    XS_CHECK(st_cont.rays < st_fresh.rays);
    XS_CHECK_INT(st_cont.samples, st_fresh.samples);
    xs_image_free(fresh);
    xs_image_free(cont);
    for (int c = 0; c < 3; c++)
        free(mean[c]);
    xs_tw_close(&t);
}

int main(void)
{
    XS_RUN(test_tiles_and_threads);
    XS_RUN(test_continue_from_prefix);
    return xs_test_finish();
}
