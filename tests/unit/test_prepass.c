/*
 * The prepass (issue "The XS-map", checks 1 and 2): the X-map of a homogeneous slab equals
 * e^(-sigma_t d) per pixel, of a linear density its analytic optical depth, of a scene without
 * medium exactly 1 with no quadrature at all; --reuse-depth after a medium change gives the
 * same maps bit for bit as a fresh prepass, without primary rays; and maps made for another
 * camera, film or geometry are refused.
 */
#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"
#include "worker/prepass.h"

static xs_image_t *prepass(const xs_tw_t *t, const xs_image_t *reuse, xs_prepass_stats_t *st)
{
    xs_image_t *m = NULL;
    xs_error_t err = {0};
    int rc = xs_prepass_run(t->world, reuse, 2, &m, st, &err);
    if (rc)
        fprintf(stderr, "prepass: %s\n", err.message);
    XS_CHECK_INT(rc, 0);
    return m;
}

static const char *SLAB =
    "{\"film\": {\"width\": 24, \"height\": 16},"
    " \"camera\": {\"eye\": [0.2, -0.1, 5], \"look_at\": [0, 0, 0], \"fov_deg\": 40},"
    " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}],"
    " \"media\": [{\"bounds\": {\"min\": [-100, -100, -1], \"max\": [100, 100, 1]},"
    "   \"sigma_a\": [0.3, 0.5, 0.7], \"sigma_s\": [0.1, 0.1, 0.1]%s}]}";

static void test_x_slab(void)
{
    char js[2048];
    snprintf(js, sizeof js, SLAB, "");
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    if (!t.world)
        return;
    xs_prepass_stats_t st;
    xs_image_t *m = prepass(&t, NULL, &st);
    if (m) {
        int cx = xs_image_channel(m, XS_CH_X);
        double worst = 0;
        for (int y = 0; y < 16; y++)
            for (int x = 0; x < 24; x++) {
                xs_v3 d = xs_camera_dir(&t.world->camera, x + 0.5, y + 0.5);
                double len = 2.0 / fabs(d.z);
                xs_v3 T = {exp(-0.4 * len), exp(-0.6 * len), exp(-0.8 * len)};
                worst = fmax(worst, fabs(*xs_image_at(m, cx, x, y) - xs_luminance(T)));
            }
        XS_CHECK(worst <= 1e-5);
        xs_image_free(m);
    }
    xs_tw_close(&t);
}

static void test_x_linear(void)
{
    const char *js =
        "{\"film\": {\"width\": 20, \"height\": 12},"
        " \"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"fov_deg\": 30},"
        " \"media\": [{\"bounds\": {\"min\": [-50, -50, 0], \"max\": [50, 50, 2]},"
        "   \"sigma_a\": [1, 1, 1], \"sigma_s\": [0, 0, 0],"
        "   \"density\": {\"type\": \"linear\", \"offset\": 1, \"gradient\": [0, 0, 0.4]}}]}";
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    if (!t.world)
        return;
    xs_prepass_stats_t st;
    xs_image_t *m = prepass(&t, NULL, &st);
    if (m) {
        int cx = xs_image_channel(m, XS_CH_X);
        double worst = 0;
        for (int y = 0; y < 12; y++)
            for (int x = 0; x < 20; x++) {
                xs_v3 d = xs_camera_dir(&t.world->camera, x + 0.5, y + 0.5);
                /* tau = integral over z in [0, 2] of (1 + 0.4 z) / |d.z| dz = 2.8 / |d.z|; the
                 * midpoint rule is exact for a density linear along the ray. */
                double X = exp(-2.8 / fabs(d.z));
                worst = fmax(worst, fabs(*xs_image_at(m, cx, x, y) - X) / X);
            }
        XS_CHECK(worst <= 1e-5);
        XS_CHECK(st.quadrature_steps > 0);
        xs_image_free(m);
    }
    xs_tw_close(&t);
}

static void test_x_no_medium(void)
{
    const char *js =
        "{\"film\": {\"width\": 16, \"height\": 16},"
        " \"camera\": {\"eye\": [0, 1, 5], \"look_at\": [0, 0, 0], \"fov_deg\": 40},"
        " \"materials\": {\"m\": {\"type\": \"diffuse\", \"albedo\": [0.5, 0.5, 0.5]}},"
        " \"shapes\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1,"
        "   \"material\": \"m\"}],"
        " \"lights\": [{\"type\": \"point\", \"position\": [2, 3, 2], \"intensity\": [9, 9, 9]}]}";
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    if (!t.world)
        return;
    xs_prepass_stats_t st;
    xs_image_t *m = prepass(&t, NULL, &st);
    if (m) {
        int cx = xs_image_channel(m, XS_CH_X), cd = xs_image_channel(m, XS_CH_DEPTH);
        long not_one = 0, hits = 0;
        for (size_t i = 0; i < xs_image_pixels(m); i++) {
            not_one += m->data[cx][i] != 1.0f;
            hits += isfinite(m->data[cd][i]);
        }
        XS_CHECK_INT(not_one, 0);
        XS_CHECK_INT(st.quadrature_steps, 0);
        XS_CHECK(hits > 20 && hits < 256); /* the sphere covers some pixels, not all */
        /* The estimate equals the snapshot where X = 1. */
        int er = xs_image_channel(m, "estimate.R"), sr = xs_image_channel(m, "snapshot.R");
        XS_CHECK(memcmp(m->data[er], m->data[sr], xs_image_pixels(m) * sizeof(float)) == 0);
        /* Every map is in range. */
        const char *unit[] = {XS_CH_S, XS_CH_XS, XS_CH_I, XS_CH_C, XS_CH_O};
        for (int k = 0; k < 5; k++) {
            int c = xs_image_channel(m, unit[k]);
            for (size_t i = 0; i < xs_image_pixels(m); i++)
                XS_CHECK(m->data[c][i] >= 0.0f && m->data[c][i] <= 1.0f);
        }
        xs_image_free(m);
    }
    xs_tw_close(&t);
}

static const char *ROOM =
    "{\"film\": {\"width\": 40, \"height\": 30, \"seed\": 2},"
    " \"camera\": {\"eye\": [%g, 1.2, 5], \"look_at\": [0, 0.8, 0], \"fov_deg\": 50},"
    " \"materials\": {\"f\": {\"type\": \"diffuse\", \"albedo\": [0.6, 0.6, 0.6]},"
    "   \"r\": {\"type\": \"diffuse\", \"albedo\": [0.8, 0.1, 0.1]}},"
    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-4, 0, -4], \"edge_u\": [8, 0, 0],"
    "   \"edge_v\": [0, 0, 8], \"material\": \"f\"},"
    "  {\"type\": \"sphere\", \"center\": [0, 0.6, 0], \"radius\": %g, \"material\": \"r\"}],"
    " \"lights\": [{\"type\": \"spot\", \"position\": [-1, 3, 1], \"direction\": [0.3, -1, -0.2],"
    "   \"intensity\": [30, 30, 30], \"cone_deg\": 25, \"falloff_deg\": 5}],"
    " \"media\": [{\"bounds\": {\"min\": [-4, 0, -4], \"max\": [4, 3, 4]},"
    "   \"sigma_a\": [0.02, 0.02, 0.02], \"sigma_s\": [%g, %g, %g], \"g\": 0.3,"
    "   \"density\": {\"type\": \"noise\", \"octaves\": 3, \"frequency\": %g, \"amplitude\": 1,"
    "     \"offset\": 0.4, \"seed\": 3}}]}";

static int open_room(xs_tw_t *t, double eye_x, double radius, double sigma, double freq)
{
    char js[4096];
    snprintf(js, sizeof js, ROOM, eye_x, radius, sigma, sigma, sigma, freq);
    return xs_tw_open(t, js);
}

static long channel_diff(const xs_image_t *a, const xs_image_t *b)
{
    long diff = 0;
    for (int c = 0; c < a->n_channels; c++) {
        int cb = xs_image_channel(b, a->names[c]);
        if (cb < 0)
            return -1;
        diff += memcmp(a->data[c], b->data[cb], xs_image_pixels(a) * sizeof(float)) != 0;
    }
    return diff;
}

static void test_reuse_depth(void)
{
    xs_tw_t a, b;
    XS_CHECK(open_room(&a, 0.0, 0.6, 0.3, 0.8) == 0);
    XS_CHECK(open_room(&b, 0.0, 0.6, 0.9, 1.7) == 0); /* same geometry, other medium */
    if (!a.world || !b.world)
        return;
    xs_prepass_stats_t sa, sb, sc;
    xs_image_t *ma = prepass(&a, NULL, &sa);
    xs_image_t *mb = prepass(&b, NULL, &sb);
    xs_image_t *mc = ma ? prepass(&b, ma, &sc) : NULL;
    if (ma && mb && mc) {
        XS_CHECK_INT(channel_diff(mb, mc), 0);
        XS_CHECK(channel_diff(ma, mb) > 0); /* the medium change did change the maps */
        XS_CHECK_INT(sc.primary_rays, 0);
        XS_CHECK(sb.primary_rays > 0);
        fprintf(stderr, "prepass fresh %.4f s (depth+snapshot %.4f s), reused %.4f s\n", sb.t_total,
                sb.t_snapshot, sc.t_total);
    }
    xs_image_free(mc);
    /* Another camera, another geometry: refused with a clear error. */
    xs_tw_t cam, geo;
    XS_CHECK(open_room(&cam, 0.5, 0.6, 0.3, 0.8) == 0);
    XS_CHECK(open_room(&geo, 0.0, 0.7, 0.3, 0.8) == 0);
    if (ma && cam.world && geo.world) {
        xs_image_t *m = NULL;
        xs_error_t err = {0};
        XS_CHECK_INT(xs_prepass_run(cam.world, ma, 1, &m, NULL, &err), XS_ECONFLICT);
        XS_CHECK_CONTAINS(err.message, "camera");
        xs_error_t err2 = {0};
        XS_CHECK_INT(xs_prepass_run(geo.world, ma, 1, &m, NULL, &err2), XS_ECONFLICT);
        XS_CHECK_CONTAINS(err2.message, "geometry");
        XS_CHECK(m == NULL);
    }
    xs_tw_close(&cam);
    xs_tw_close(&geo);
    xs_image_free(ma);
    xs_image_free(mb);
    xs_tw_close(&a);
    xs_tw_close(&b);
}

int main(void)
{
    XS_RUN(test_x_slab);
    XS_RUN(test_x_linear);
    XS_RUN(test_x_no_medium);
    XS_RUN(test_reuse_depth);
    return xs_test_finish();
}
