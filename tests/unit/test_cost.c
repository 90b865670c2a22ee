/*
 * The measured cost model (issue 17): worker/cost.h's pilot and combination, the work meter
 * under it, and daemon/tiling.h's cost map that the tiler cuts.
 *
 *   - the prepass's cost channel and attributes are the same bits on every run and for 1, 2
 *     and 3 threads (and so is every other channel of the maps);
 *   - the cost of a sample is its counted work times the weights: a pixel that sees only the
 *     sky in a scene without media costs exactly one sample and one closest-hit ray; pixels
 *     looking through more fog cost more;
 *   - the work meter counts what threads it does not run did, once they exit;
 *   - xs_tiling_cost: spp x cost + the per-pixel cost, each light share's paths at its anchor,
 *     xs-adaptive's pilot samples not counted again, legacy maps as spp x xs.cost, no maps as
 *     spp; xs_tiling_light_paths is the worker's
 *     xs_lt_paths for every sample count.
 */
#include <pthread.h>
#include <stdint.h>

#include "../../proto/lightsum.h"
#include "../../worker/cost.h"
#include "../../worker/density.h"
#include "../../worker/lighttrace.h"
#include "../../worker/prepass.h"
#include "../../worker/workmeter.h"
#include "scene_util.h"
#include "tiling.h"
#include "xs_test.h"

/* Fog, a chrome sphere (light tracing on) and a spot light. */
static const char *ROOM =
    "{\"film\": {\"width\": 40, \"height\": 30, \"seed\": 5},"
    " \"camera\": {\"eye\": [0, 1.2, 5], \"look_at\": [0, 0.8, 0], \"fov_deg\": 50},"
    " \"materials\": {\"f\": {\"type\": \"diffuse\", \"albedo\": [0.6, 0.6, 0.6]},"
    "   \"m\": {\"type\": \"conductor\", \"albedo\": [0.9, 0.9, 0.9], \"roughness\": 0.05}},"
    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-4, 0, -4], \"edge_u\": [8, 0, 0],"
    "   \"edge_v\": [0, 0, 8], \"material\": \"f\"},"
    "  {\"type\": \"sphere\", \"center\": [0, 0.6, 0], \"radius\": 0.6, \"material\": \"m\"}],"
    " \"lights\": [{\"type\": \"spot\", \"position\": [-1, 3, 1], \"direction\": [0.3, -1, -0.2],"
    "   \"intensity\": [30, 30, 30], \"cone_deg\": 25, \"falloff_deg\": 5}],"
    " \"media\": [{\"bounds\": {\"min\": [-4, 0, -4], \"max\": [4, 3, 4]},"
    "   \"sigma_a\": [0.02, 0.02, 0.02], \"sigma_s\": [0.4, 0.4, 0.4], \"g\": 0.3,"
    "   \"density\": {\"type\": \"noise\", \"octaves\": 3, \"frequency\": 0.8, \"amplitude\": 1,"
    "     \"offset\": 0.4, \"seed\": 3}}]}";

static xs_image_t *run_prepass(const xs_tw_t *t, int threads)
{
    xs_image_t *m = NULL;
    xs_error_t err = {0};
    int rc = xs_prepass_run(t->world, NULL, threads, &m, NULL, &err);
    if (rc)
        fprintf(stderr, "prepass: %s\n", err.message);
    XS_CHECK_INT(rc, 0);
    return m;
}

/* Channels that differ in any bit, and attributes (timings aside) that differ. */
static int maps_differ(const xs_image_t *a, const xs_image_t *b)
{
    int diff = a->n_channels != b->n_channels || a->n_attrs != b->n_attrs;
    for (int c = 0; c < a->n_channels; c++) {
        int cb = xs_image_channel(b, a->names[c]);
        if (cb < 0 || memcmp(a->data[c], b->data[cb], xs_image_pixels(a) * sizeof(float))) {
            fprintf(stderr, "channel %s differs\n", a->names[c]);
            diff++;
        }
    }
    for (int i = 0; i < a->n_attrs; i++) {
        const xs_image_attr_t *x = &a->attrs[i], *y = xs_image_get_attr(b, x->name);
        size_t len = strlen(x->name);
        if (len > 8 && !strcmp(x->name + len - 8, "_seconds"))
            continue;
        bool same = y && x->type == y->type &&
                    (x->type == XS_ATTR_STRING   ? !strcmp(x->s, y->s)
                     : x->type == XS_ATTR_DOUBLE ? memcmp(&x->d, &y->d, sizeof x->d) == 0
                                                 : x->i == y->i);
        if (!same) {
            fprintf(stderr, "attribute %s differs\n", x->name);
            diff++;
        }
    }
    return diff;
}

static void test_deterministic(void)
{
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, ROOM) == 0);
    if (!t.world)
        return;
    XS_CHECK(t.world->lt.on);
    xs_image_t *m1 = run_prepass(&t, 1), *m1b = run_prepass(&t, 1);
    xs_image_t *m2 = run_prepass(&t, 2), *m3 = run_prepass(&t, 3);
    if (m1 && m1b && m2 && m3) {
        XS_CHECK_INT(maps_differ(m1, m1b), 0);
        XS_CHECK_INT(maps_differ(m1, m2), 0);
        XS_CHECK_INT(maps_differ(m1, m3), 0);
        const xs_image_attr_t *cm = xs_image_get_attr(m1, "xs.cost_model");
        XS_CHECK(cm && cm->type == XS_ATTR_INT && cm->i == XS_COST_MODEL);
        const xs_image_attr_t *lp = xs_image_get_attr(m1, "xs.cost_light_path_ns");
        XS_CHECK(lp && lp->type == XS_ATTR_DOUBLE && lp->d > 0);
        int c = xs_image_channel(m1, XS_CH_COST);
        XS_CHECK(c >= 0);
        long bad = 0;
        for (size_t i = 0; c >= 0 && i < xs_image_pixels(m1); i++)
            bad += !(m1->data[c][i] > 0 && isfinite(m1->data[c][i]));
        XS_CHECK_INT(bad, 0);
    }
    xs_image_free(m1);
    xs_image_free(m1b);
    xs_image_free(m2);
    xs_image_free(m3);
    xs_tw_close(&t);
}

/* Sky only, no medium, no light that a path could reach: a sample is one closest-hit ray and
 * nothing else, so its cost is exactly the weights' sum for that. */
static void test_combination(void)
{
    const char *js = "{\"film\": {\"width\": 8, \"height\": 8},"
                     " \"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"fov_deg\": 30},"
                     " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}]}";
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    if (!t.world)
        return;
    xs_image_t *m = run_prepass(&t, 2);
    if (m) {
        xs_cost_terms_t one_ray = {.isect = 1};
        float want = (float)xs_cost_sample_ns(&one_ray);
        int c = xs_image_channel(m, XS_CH_COST);
        long off = 0;
        for (size_t i = 0; i < xs_image_pixels(m); i++)
            off += m->data[c][i] != want;
        XS_CHECK_INT(off, 0);
        const xs_image_attr_t *lp = xs_image_get_attr(m, "xs.cost_light_path_ns");
        XS_CHECK(lp && lp->d == 0.0);
        xs_image_free(m);
    }
    xs_tw_close(&t);
    /* The combination is affine in the counts, and each operation costs something. */
    xs_cost_terms_t z = {0}, a = {2, 3, 10, 100, 0}, b = {1, 0, 5, 50, 0}, ab = {3, 3, 15, 150, 0};
    double c0 = xs_cost_sample_ns(&z);
    XS_CHECK(c0 >= 0);
    XS_CHECK_NEAR(xs_cost_sample_ns(&ab) - c0,
                  (xs_cost_sample_ns(&a) - c0) + (xs_cost_sample_ns(&b) - c0), 1e-9);
    xs_cost_terms_t unit[4] = {{.isect = 1}, {.occl = 1}, {.dda = 1}, {.density_ns = 1}};
    for (int k = 0; k < 4; k++) {
        XS_CHECK(xs_cost_sample_ns(&unit[k]) > c0);
        XS_CHECK(xs_cost_light_path_ns(&unit[k]) > xs_cost_light_path_ns(&z));
    }
    XS_CHECK(xs_cost_pixel_ns() >= 0);
}

/* Thicker fog on one side of the frame: the pilot must see it cost more there. */
static void test_fog_costs_more(void)
{
    const char *js =
        "{\"film\": {\"width\": 32, \"height\": 8},"
        " \"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"fov_deg\": 40},"
        " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [0.5, 0.5, 0.5]}},"
        " \"shapes\": [{\"type\": \"quad\", \"origin\": [-10, -10, -2], \"edge_u\": [20, 0, 0],"
        "   \"edge_v\": [0, 20, 0], \"material\": \"w\"}],"
        " \"lights\": [{\"type\": \"point\", \"position\": [0, 2, 3], \"intensity\": [5, 5, 5]}],"
        " \"media\": [{\"bounds\": {\"min\": [0, -10, -2], \"max\": [10, 10, 4]},"
        "   \"sigma_a\": [0.1, 0.1, 0.1], \"sigma_s\": [0.8, 0.8, 0.8],"
        "   \"density\": {\"type\": \"noise\", \"octaves\": 2, \"frequency\": 0.5,"
        "     \"amplitude\": 0.5, \"offset\": 1, \"seed\": 1}}]}";
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    if (!t.world)
        return;
    xs_image_t *m = run_prepass(&t, 2);
    if (m) {
        int c = xs_image_channel(m, XS_CH_COST);
        double left = 0, right = 0;
        for (int y = 0; y < 8; y++)
            for (int x = 0; x < 12; x++) {
                left += *xs_image_at(m, c, x, y);
                right += *xs_image_at(m, c, 31 - x, y);
            }
        fprintf(stderr, "clear half %.0f ns, foggy half %.0f ns per sample\n", left / 96,
                right / 96);
        XS_CHECK(right > 1.5 * left);
        xs_image_free(m);
    }
    xs_tw_close(&t);
}

static void *eval_many(void *arg)
{
    const xs_density_field_t *f = arg;
    for (int i = 0; i < 1000; i++)
        (void)xs_density_eval(f, (xs_vec3_t){i * 0.01, 0, 0});
    return NULL;
}

static void test_meter_threads(void)
{
    xs_density_t d = {
        .type = XS_DENSITY_NOISE, .octaves = 2, .frequency = 1, .amplitude = 1, .offset = 1};
    xs_density_field_t *f = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_density_field_new(&d, &f, &err), 0);
    if (!f)
        return;
    xs_work_t a, b, here0 = *xs_work_here(), diff;
    xs_work_exited(&a);
    pthread_t th[3];
    for (int i = 0; i < 3; i++)
        XS_CHECK_INT(pthread_create(&th[i], NULL, eval_many, f), 0);
    for (int i = 0; i < 3; i++)
        pthread_join(th[i], NULL);
    xs_work_exited(&b);
    xs_work_diff(&b, &a, &diff);
    XS_CHECK_INT(diff.density, 3000);
    XS_CHECK_INT(diff.density_q,
                 (uint64_t)3000 * (uint64_t)llround(4 * xs_density_eval_cost_ns(f)));
    /* This thread's own counters were not touched by the others. */
    XS_CHECK_INT(xs_work_here()->density, here0.density);
    xs_density_field_free(f);
}

static void test_light_paths(void)
{
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, ROOM) == 0);
    if (!t.world)
        return;
    xs_image_t *m = run_prepass(&t, 2);
    if (m) {
        const xs_image_attr_t *r = xs_image_get_attr(m, "xs.light_rate");
        const xs_image_attr_t *mp = xs_image_get_attr(m, "xs.light_min_paths");
        XS_CHECK(r && mp && r->d > 0);
        const uint64_t samples[] = {1, 7, 100, 4095, 4096, 4097, 20000, 123457, 3000000};
        for (size_t i = 0; r && mp && i < sizeof samples / sizeof *samples; i++)
            XS_CHECK_INT(xs_tiling_light_paths(r->d, mp->d, samples[i]),
                         xs_lt_paths(t.world, samples[i]));
        xs_image_free(m);
    }
    xs_tw_close(&t);
}

/* A hand-made maps image: cost c(x, y) = 100 + x, the given attributes. */
static xs_image_t *fake_maps(int w, int h, bool model)
{
    xs_image_t *m = NULL;
    XS_CHECK_INT(xs_image_new(w, h, 0, 0, w, h, &m), 0);
    int c = xs_image_add_channel(m, XS_CH_COST);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            *xs_image_at(m, c, x, y) = (float)(100 + x);
    if (model) {
        xs_image_set_attr_int(m, "xs.cost_model", XS_COST_MODEL);
        xs_image_set_attr_double(m, "xs.cost_pixel_ns", 7.0);
        xs_image_set_attr_double(m, "xs.cost_light_path_ns", 3.0);
        xs_image_set_attr_double(m, "xs.cost_light_share_ns", 11.0);
        xs_image_set_attr_double(m, "xs.light_rate", 0.5);
        xs_image_set_attr_double(m, "xs.light_min_paths", 10.0);
    }
    return m;
}

static void test_tiling_cost(void)
{
    enum { W = 64, H = 16 };
    uint16_t spp[W * H];
    uint64_t total = 0;
    for (int i = 0; i < W * H; i++)
        total += spp[i] = (uint16_t)(1 + i % 5);
    float cost[W * H];
    xs_image_t *m = fake_maps(W, H, true);
    xs_tiling_cost_info_t info;
    xs_tiling_cost(m, spp, 0, W, H, cost, &info);
    XS_CHECK_INT(info.model, XS_COST_MODEL);
    XS_CHECK_INT(info.samples, total);
    XS_CHECK_INT(info.light_paths, xs_tiling_light_paths(0.5, 10.0, total));
    XS_CHECK_NEAR(info.light_ns, 3.0 * (double)info.light_paths + 11.0 * XS_LIGHTSUM_SHARES, 1e-6);
    bool anchor[W * H] = {0};
    double light = 0;
    for (int s = 0; s < XS_LIGHTSUM_SHARES; s++) {
        int ax, ay;
        xs_lightsum_anchor(W, H, s, &ax, &ay);
        anchor[ay * W + ax] = true;
    }
    long off = 0;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            int i = y * W + x;
            double want = spp[i] * (100.0 + x) + 7.0;
            if (anchor[i])
                light += cost[i] - want;
            else
                off += fabs(cost[i] - want) > 1e-3;
        }
    XS_CHECK_INT(off, 0);
    XS_CHECK_NEAR(light, info.light_ns, 1e-3 * info.light_ns);
    xs_image_free(m);

    /* Legacy maps (no model): spp x xs.cost, nothing else; no maps: spp. */
    m = fake_maps(W, H, false);
    xs_tiling_cost(m, spp, 0, W, H, cost, &info);
    XS_CHECK_INT(info.model, 0);
    XS_CHECK_INT(info.light_paths, 0);
    off = 0;
    for (int i = 0; i < W * H; i++)
        off += cost[i] != (float)spp[i] * (float)(100 + i % W);
    XS_CHECK_INT(off, 0);
    xs_image_free(m);
    xs_tiling_cost(NULL, spp, 0, W, H, cost, NULL);
    off = 0;
    for (int i = 0; i < W * H; i++)
        off += cost[i] != (float)spp[i];
    XS_CHECK_INT(off, 0);
    XS_CHECK_INT(xs_tiling_light_paths(0.0, 4096, 1000), 0);

    /* xs-adaptive: pixels of spp >= 2 trace spp - 2 samples after a 2-sample pilot; the
     * light paths follow every sample of the frame. */
    m = fake_maps(W, H, true);
    xs_tiling_cost(m, spp, 2, W, H, cost, &info);
    XS_CHECK_INT(info.samples, total);
    XS_CHECK_INT(info.light_paths, xs_tiling_light_paths(0.5, 10.0, total));
    off = 0;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            int i = y * W + x, traced = spp[i] >= 2 ? spp[i] - 2 : spp[i];
            off += !anchor[i] && fabs(cost[i] - (traced * (100.0 + x) + 7.0)) > 1e-3;
        }
    XS_CHECK_INT(off, 0);
    xs_image_free(m);
}

int main(void)
{
    XS_RUN(test_deterministic);
    XS_RUN(test_combination);
    XS_RUN(test_fog_costs_more);
    XS_RUN(test_meter_threads);
    XS_RUN(test_light_paths);
    XS_RUN(test_tiling_cost);
    return xs_test_finish();
}
