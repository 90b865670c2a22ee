/*
 * Media placed by a transform (media[i].transform): the medium's bounds and density live in its
 * own frame, so a rotated, moved or scaled medium is an oriented box. An absorbing slab seen
 * head-on through a narrow camera transmits e^-(sigma_a * thickness) whatever the placement;
 * the closed-form (constant density) and the tracking (a linear density that happens to be
 * constant) estimators must both give it, and a blob medium moved by a transform must render
 * like the same blobs written in world coordinates. Tracking checks are within 4 standard
 * errors computed from the same run.
 */
#include <math.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"
#include "worker/xform.h"

static const xs_transform_t place = {
    .scale = {1, 1, 1}, .rotate_deg = {37, -61, 113}, .translate = {1e3, -250, 40}};

/* A camera on the slab's local +z axis 5 units out, looking at its centre, all in world. */
static char *slab_json(const char *density, double scale)
{
    xs_transform_t t = place;
    t.scale = (xs_vec3_t){scale, scale, scale};
    xs_vec3_t eye = xs_transform_point(&t, (xs_vec3_t){0, 0, 5});
    xs_vec3_t at = xs_transform_point(&t, (xs_vec3_t){0, 0, 0});
    xs_vec3_t up_pt = xs_transform_point(&t, (xs_vec3_t){0, 1, 0});
    xs_vec3_t up = {up_pt.x - at.x, up_pt.y - at.y, up_pt.z - at.z};
    char *buf = malloc(4096);
    snprintf(buf, 4096,
             "{\"film\": {\"width\": 12, \"height\": 12, \"seed\": 2},"
             " \"camera\": {\"eye\": [%.17g, %.17g, %.17g], \"look_at\": [%.17g, %.17g, %.17g],"
             " \"up\": [%.17g, %.17g, %.17g], \"fov_deg\": 0.2},"
             " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}],"
             " \"media\": [{\"bounds\": {\"min\": [-100, -100, -1], \"max\": [100, 100, 1]},"
             " \"sigma_a\": [%.17g, %.17g, %.17g], \"sigma_s\": [0, 0, 0], \"density\": %s,"
             " \"transform\": {\"scale\": %.17g, \"rotate_deg\": [37, -61, 113],"
             " \"translate\": [1e3, -250, 40]}}], \"integrator\": {\"max_depth\": 4}}",
             eye.x, eye.y, eye.z, at.x, at.y, at.z, up.x, up.y, up.z, 1 / scale, 2 / scale,
             4 / scale, density, scale);
    return buf;
}

static void slab_case(const char *density, double scale, bool exact)
{
    char *js = slab_json(density, scale);
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    free(js);
    if (!t.world)
        return;
    xs_stat3_t s = xs_tw_stats(&t, exact ? 1 : 1024);
    const double expect[3] = {exp(-2.0), exp(-4.0), exp(-8.0)};
    for (int c = 0; c < 3; c++) {
        double tol = exact ? 1e-4 * expect[c] : 4 * s.se[c] + 1e-9;
        printf("  %s scale %g channel %d: %.6f (analytic %.6f)\n", density, scale, c, s.mean[c],
               expect[c]);
        XS_CHECK_NEAR(s.mean[c], expect[c], tol);
    }
    xs_tw_close(&t);
}

static void test_rotated_slab(void)
{
    slab_case("{\"type\": \"constant\", \"value\": 1}", 1.0, true);
    slab_case("{\"type\": \"constant\", \"value\": 1}", 0.01, true);
    slab_case("{\"type\": \"linear\", \"offset\": 1, \"gradient\": [0, 0, 0]}", 1.0, false);
    slab_case("{\"type\": \"linear\", \"offset\": 1, \"gradient\": [0, 0, 0]}", 40.0, false);
}

/* Blobs at local (0.3, 0, 0) and (-0.4, 0.2, 0.1), moved by translate (2, -1, 0.5): the same
 * image as blobs written at the moved centres, within noise. */
static void test_moved_blobs(void)
{
    const char *scene =
        "{\"film\": {\"width\": 16, \"height\": 16, \"seed\": %d},"
        " \"camera\": {\"eye\": [2, -1, 5.5], \"look_at\": [2, -1, 0.5], \"fov_deg\": 20},"
        " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}],"
        " \"media\": [{\"sigma_a\": [2, 2, 2], \"sigma_s\": [0, 0, 0],"
        " \"density\": {\"type\": \"blobs\", \"blobs\": [{\"center\": [%s], \"radius\": 0.4,"
        " \"density\": 1}, {\"center\": [%s], \"radius\": 0.3, \"density\": 2}]}%s}],"
        " \"integrator\": {\"max_depth\": 4}}";
    char a[2048], b[2048];
    snprintf(a, sizeof a, scene, 1, "0.3, 0, 0", "-0.4, 0.2, 0.1",
             ", \"transform\": {\"translate\": [2, -1, 0.5]}");
    snprintf(b, sizeof b, scene, 2, "2.3, -1, 0.5", "1.6, -0.8, 0.6", "");
    xs_tw_t ta, tb;
    XS_CHECK(xs_tw_open(&ta, a) == 0);
    XS_CHECK(xs_tw_open(&tb, b) == 0);
    if (ta.world && tb.world) {
        xs_stat3_t sa = xs_tw_stats(&ta, 32), sb = xs_tw_stats(&tb, 32);
        double se = sqrt(sa.se[0] * sa.se[0] + sb.se[0] * sb.se[0]);
        printf("  blobs: transformed %.5f, world %.5f (se %.1e)\n", sa.mean[0], sb.mean[0], se);
        XS_CHECK(sa.mean[0] < 0.9); /* the blobs are in view */
        XS_CHECK_NEAR(sa.mean[0], sb.mean[0], 4 * se);
    }
    xs_tw_close(&ta);
    xs_tw_close(&tb);
}

int main(void)
{
    XS_RUN(test_rotated_slab);
    XS_RUN(test_moved_blobs);
    return xs_test_finish();
}
