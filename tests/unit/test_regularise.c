/*
 * Opt-in regularisation (integrator.sample_clamp_direct, sample_clamp_indirect, filter_glossy):
 * off by default and then without effect on a single bit; when on, a clamp bounds every
 * contribution of its kind and leaves the other kind alone, and filter glossy lets next-event
 * estimation find a point light through a mirror after a diffuse bounce (a caustic plain path
 * tracing cannot find), but never roughens what the camera sees directly. Bad values are
 * refused naming the field.
 */
#include <math.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"

/* A white floor and ceiling with a bright point light between them, seen from just under the
 * ceiling; max_depth as given. */
static void floor_scene(char *buf, size_t n, int max_depth, const char *extra)
{
    snprintf(buf, n,
             "{\"film\": {\"width\": 16, \"height\": 16, \"seed\": 4},"
             " \"camera\": {\"eye\": [0, 1.8, 0.01], \"look_at\": [0, 0, 0], \"fov_deg\": 60},"
             " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [0.9, 0.9, 0.9]}},"
             " \"shapes\": [{\"type\": \"quad\", \"origin\": [-5, 0, -5], \"edge_u\": [10, 0, 0],"
             " \"edge_v\": [0, 0, 10], \"material\": \"w\"}, {\"type\": \"quad\", \"origin\":"
             " [-5, 2, -5], \"edge_u\": [0, 0, 10], \"edge_v\": [10, 0, 0], \"material\": \"w\"}],"
             " \"lights\": [{\"type\": \"point\", \"position\": [0.3, 0.5, 0.2], \"intensity\":"
             " [40, 30, 20]}], \"integrator\": {\"max_depth\": %d, \"rr_depth\": 8%s}}",
             max_depth, extra);
}

/* Renders every pixel at spp; returns the per-pixel values (caller frees). */
static double *render_all(const char *json, int spp, int *n)
{
    xs_tw_t t;
    if (xs_tw_open(&t, json))
        return NULL;
    const xs_film_t *f = &t.scene->film;
    *n = f->width * f->height;
    double *v = malloc(sizeof(double) * 3 * (size_t)*n);
    xs_path_stats_t st = {0};
    for (int y = 0; y < f->height; y++)
        for (int x = 0; x < f->width; x++) {
            xs_v3 L = xs_render_pixel(t.world, x, y, spp, 0, &st);
            double *p = &v[3 * (y * f->width + x)];
            p[0] = L.x, p[1] = L.y, p[2] = L.z;
        }
    xs_tw_close(&t);
    return v;
}

static double max_of(const double *v, int n)
{
    double m = 0;
    for (int i = 0; i < 3 * n; i++)
        m = fmax(m, v[i]);
    return m;
}

static double sum_of(const double *v, int n)
{
    double s = 0;
    for (int i = 0; i < 3 * n; i++)
        s += v[i];
    return s;
}

static void test_off_is_identity(void)
{
    char a[2048], b[2048];
    floor_scene(a, sizeof a, 4, "");
    floor_scene(b, sizeof b, 4,
                ", \"sample_clamp_direct\": 0, \"sample_clamp_indirect\": 0, "
                "\"filter_glossy\": 0");
    int n = 0, m = 0;
    double *va = render_all(a, 4, &n), *vb = render_all(b, 4, &m);
    XS_CHECK(va && vb && n == m);
    if (va && vb)
        XS_CHECK(memcmp(va, vb, sizeof(double) * 3 * (size_t)n) == 0);
    free(va);
    free(vb);
}

/* Direct light only: every sample is one contribution, so with the direct clamp at c no
 * pixel (a mean of samples) exceeds c; the indirect clamp changes no bit. */
static void test_direct_clamp(void)
{
    char plain[2048], clamped[2048], indirect[2048];
    floor_scene(plain, sizeof plain, 1, "");
    floor_scene(clamped, sizeof clamped, 1, ", \"sample_clamp_direct\": 2");
    floor_scene(indirect, sizeof indirect, 1, ", \"sample_clamp_indirect\": 0.001");
    int n = 0;
    double *vp = render_all(plain, 4, &n), *vc = render_all(clamped, 4, &n),
           *vi = render_all(indirect, 4, &n);
    XS_CHECK(vp && vc && vi);
    if (vp && vc && vi) {
        printf("  brightest: plain %.3f, direct clamp 2: %.3f\n", max_of(vp, n), max_of(vc, n));
        XS_CHECK(max_of(vp, n) > 2.5);
        XS_CHECK(max_of(vc, n) <= 2.0 * (1 + 1e-12));
        XS_CHECK(memcmp(vp, vi, sizeof(double) * 3 * (size_t)n) == 0);
        /* The clamp keeps colour: R:G:B stays 4:3:2 in a clamped pixel. */
        for (int i = 0; i < n; i++)
            if (vc[3 * i] > 1.99) {
                XS_CHECK_NEAR(vc[3 * i + 1] / vc[3 * i], 0.75, 1e-9);
                break;
            }
    }
    free(vp);
    free(vc);
    free(vi);
}

/* With bounces, the indirect clamp lowers the image but not below the direct-only image. */
static void test_indirect_clamp(void)
{
    char direct[2048], full[2048], clamped[2048];
    floor_scene(direct, sizeof direct, 1, "");
    floor_scene(full, sizeof full, 4, "");
    floor_scene(clamped, sizeof clamped, 4, ", \"sample_clamp_indirect\": 0.05");
    int n = 0;
    double *vd = render_all(direct, 8, &n), *vf = render_all(full, 8, &n),
           *vc = render_all(clamped, 8, &n);
    XS_CHECK(vd && vf && vc);
    if (vd && vf && vc) {
        double sd = sum_of(vd, n), sf = sum_of(vf, n), sc = sum_of(vc, n);
        printf("  sums: direct %.2f, full %.2f, indirect clamp 0.05: %.2f\n", sd, sf, sc);
        XS_CHECK(sc < sf);
        XS_CHECK(sc > sd);
    }
    free(vd);
    free(vf);
    free(vc);
}

/* A mirror sphere hanging over a floor, lit only by a spot light under it pointing up at it:
 * all the floor's light comes via the mirror, a caustic the path tracer alone finds only once
 * the mirror is blurred after the floor's diffuse bounce; pixels that see the mirror directly
 * do not change at all. Light tracing is off here, to see the filter's own effect on the path
 * tracer: on (the default), that caustic is light-traced exactly (test_lighttrace.c's mirror)
 * and the path tracer leaves it alone, blurred or not. */
static void mirror_scene(char *buf, size_t n, const char *extra, double fov)
{
    snprintf(buf, n,
             "{\"film\": {\"width\": 16, \"height\": 16, \"seed\": 9},"
             " \"camera\": {\"eye\": [0, 4, 0.01], \"look_at\": [0, 1.5, 0], \"fov_deg\": %g},"
             " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [0.8, 0.8, 0.8]},"
             " \"m\": {\"type\": \"conductor\", \"albedo\": [0.95, 0.95, 0.95]}},"
             " \"shapes\": [{\"type\": \"quad\", \"origin\": [-6, 0, -6], \"edge_u\": [12, 0, 0],"
             " \"edge_v\": [0, 0, 12], \"material\": \"w\"}, {\"type\": \"sphere\", \"center\":"
             " [0, 1.5, 0], \"radius\": 0.8, \"material\": \"m\"}],"
             " \"lights\": [{\"type\": \"spot\", \"position\": [0, 0.2, 0], \"direction\":"
             " [0, 1, 0], \"intensity\": [30, 30, 30], \"cone_deg\": 30, \"falloff_deg\": 2}],"
             " \"integrator\": {\"max_depth\": 3, \"rr_depth\": 8, \"light_tracing\": \"off\"%s}}",
             fov, extra);
}

static void test_filter_glossy(void)
{
    char plain[2048], blurred[2048];
    /* Wide view: floor and sphere. Black without the filter; the caustic with it. */
    mirror_scene(plain, sizeof plain, "", 90);
    mirror_scene(blurred, sizeof blurred, ", \"filter_glossy\": 1", 90);
    int n = 0;
    double *vp = render_all(plain, 16, &n), *vb = render_all(blurred, 16, &n);
    XS_CHECK(vp && vb);
    if (vp && vb) {
        printf("  sums: plain %.2f, filter_glossy 1: %.2f\n", sum_of(vp, n), sum_of(vb, n));
        XS_CHECK(sum_of(vp, n) == 0);
        XS_CHECK(sum_of(vb, n) > 0.1);
    }
    free(vp);
    free(vb);
    /* Narrow view of the mirror only: its first vertex is never blurred, and what it
     * reflects is diffuse, so not a bit changes. */
    mirror_scene(plain, sizeof plain, "", 8);
    mirror_scene(blurred, sizeof blurred, ", \"filter_glossy\": 1", 8);
    vp = render_all(plain, 4, &n);
    vb = render_all(blurred, 4, &n);
    XS_CHECK(vp && vb);
    if (vp && vb)
        XS_CHECK(memcmp(vp, vb, sizeof(double) * 3 * (size_t)n) == 0);
    free(vp);
    free(vb);
}

static void test_bad_values(void)
{
    const char *fields[] = {"sample_clamp_direct", "sample_clamp_indirect", "filter_glossy"};
    for (int i = 0; i < 3; i++) {
        char json[512];
        snprintf(json, sizeof json,
                 "{\"film\": {\"width\": 4, \"height\": 4}, \"camera\": {\"eye\": [0, 0, 1],"
                 " \"look_at\": [0, 0, 0], \"fov_deg\": 40}, \"integrator\": {\"%s\": -1}}",
                 fields[i]);
        xs_scene_t *s = NULL;
        xs_error_t err = {0};
        XS_CHECK(xs_scene_parse(json, strlen(json), "/tmp", "/tmp", &s, &err) != 0);
        char want[96];
        snprintf(want, sizeof want, "integrator.%s", fields[i]);
        XS_CHECK_CONTAINS(err.message, want);
        xs_scene_free(s);
    }
}

int main(void)
{
    XS_RUN(test_off_is_identity);
    XS_RUN(test_direct_clamp);
    XS_RUN(test_indirect_clamp);
    XS_RUN(test_filter_glossy);
    XS_RUN(test_bad_values);
    return xs_test_finish();
}
