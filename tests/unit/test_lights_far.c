/*
 * Lights that are geometry, away from the world origin (issue 13). A white diffuse floor seen
 * straight down at one point, lit only by direct light from a quad light, an emissive quad or
 * an emissive sphere, must show albedo / pi times the irradiance the emitter gives there in
 * closed form, and the same when the whole scene is moved by 10, 1e3 or 1e5 units. Before the
 * shadow-ray fix the shadow ray towards a light sample started at the offset point but kept the
 * length measured from the surface, so once the offset (which grows with |p|) exceeded its
 * 1e-5 relative margin the ray ended past the emitter and the emitter occluded itself: 1e-05
 * instead of 0.01666 at z = 2.5, 9e-05 instead of 0.04399 when moved by 10.
 *
 * Each case renders a tiny film whose pixels all see the same point; the check is within
 * 4 standard errors plus 0.2% (quad samples are uniform by area, so the estimate is noisy).
 */
#include <math.h>
#include <stdlib.h>
#include <unistd.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"

typedef struct v3d {
    double x, y, z;
} v3d_t;

static v3d_t sub(v3d_t a, v3d_t b)
{
    return (v3d_t){a.x - b.x, a.y - b.y, a.z - b.z};
}

static double dot(v3d_t a, v3d_t b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

static v3d_t cross(v3d_t a, v3d_t b)
{
    return (v3d_t){a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

/* Irradiance at x (unit normal n) from a Lambertian polygon of radiance L (Lambert's formula:
 * E = L/2 * sum over edges of the angle the edge subtends times n . the edge's unit normal),
 * written out here independently of the renderer. */
static double polygon_irradiance(v3d_t x, v3d_t n, const v3d_t *v, int k, double L)
{
    double sum = 0;
    for (int i = 0; i < k; i++) {
        v3d_t a = sub(v[i], x), b = sub(v[(i + 1) % k], x);
        v3d_t c = cross(a, b);
        double lc = sqrt(dot(c, c));
        double theta = atan2(lc, dot(a, b));
        sum += theta * dot(n, c) / lc;
    }
    return 0.5 * L * fabs(sum);
}

/* Renders the scene JSON and returns the mean red value and its standard error. */
static int render_mean(const char *json, int spp, double *mean, double *se)
{
    xs_tw_t t;
    if (xs_tw_open(&t, json))
        return -1;
    xs_stat3_t s = xs_tw_stats(&t, spp);
    *mean = s.mean[0];
    *se = s.se[0];
    xs_tw_close(&t);
    return 0;
}

#define FILM "\"film\": {\"width\": 6, \"height\": 6, \"seed\": 5}"

static void check_value(const char *what, const char *json, int spp, double expect)
{
    double mean = 0, se = 0;
    XS_CHECK(render_mean(json, spp, &mean, &se) == 0);
    double tol = 4 * se + 2e-3 * expect;
    printf("  %-44s %.6f (analytic %.6f, se %.1e)\n", what, mean, expect, se);
    XS_CHECK_NEAR(mean, expect, tol);
}

/* Radiance of the white floor at (0, 0, z) under the 1.5 x 1.5 light at y = 3.8. */
static double floor_expect(double z)
{
    const v3d_t quad[4] = {{-0.75, 3.8, -1.5}, {0.75, 3.8, -1.5}, {0.75, 3.8, 0}, {-0.75, 3.8, 0}};
    return polygon_irradiance((v3d_t){0, 0, z}, (v3d_t){0, 1, 0}, quad, 4, 1.0) / M_PI;
}

static const v3d_t shifts[] = {{0, 0, 0}, {10, 0, 0}, {-1e3, 700, 400}, {1e5, 3e4, -6e4}};

/* The issue's reproduction: floor quad [-3,3]x[-3,5] under a 1.5 x 1.5 quad light at y = 3.8,
 * as a light and as an emissive quad shape (two-sided, so the same irradiance below). */
static void test_quad_light_far(void)
{
    const double zs[] = {0, 1.5, 2.5};
    for (int kind = 0; kind < 2; kind++)
        for (size_t si = 0; si < sizeof shifts / sizeof shifts[0]; si++)
            for (size_t zi = 0; zi < 3; zi++) {
                v3d_t t = shifts[si];
                double z = zs[zi];
                char emitter[512];
                if (kind == 0)
                    snprintf(emitter, sizeof emitter,
                             "], \"lights\": [{\"type\": \"quad\", \"origin\": [%.17g, %.17g, "
                             "%.17g], \"edge_u\": [1.5, 0, 0], \"edge_v\": [0, 0, 1.5], "
                             "\"radiance\": [1, 1, 1]}]",
                             t.x - 0.75, t.y + 3.8, t.z - 1.5);
                else
                    snprintf(emitter, sizeof emitter,
                             ", {\"type\": \"quad\", \"origin\": [%.17g, %.17g, %.17g], "
                             "\"edge_u\": [0, 0, 1.5], \"edge_v\": [1.5, 0, 0], "
                             "\"material\": \"lamp\"}]",
                             t.x - 0.75, t.y + 3.8, t.z - 1.5);
                char json[2048];
                snprintf(json, sizeof json,
                         "{" FILM ", \"camera\": {\"eye\": [%.17g, %.17g, %.17g], \"look_at\": "
                         "[%.17g, %.17g, %.17g], \"up\": [0, 0, -1], \"fov_deg\": 0.01},"
                         " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [1, 1, 1]},"
                         " \"lamp\": {\"type\": \"emissive\", \"radiance\": [1, 1, 1]}},"
                         " \"shapes\": [{\"type\": \"quad\", \"origin\": [%.17g, %.17g, %.17g],"
                         " \"edge_u\": [6, 0, 0], \"edge_v\": [0, 0, 8], \"material\": \"w\"}%s,"
                         " \"integrator\": {\"max_depth\": 1}}",
                         t.x, t.y + 1, t.z + z, t.x, t.y, t.z + z, t.x - 3, t.y, t.z - 3, emitter);
                double expect = floor_expect(z);
                char what[128];
                snprintf(what, sizeof what, "%s z=%.1f moved (%g, %g, %g)",
                         kind ? "emissive quad" : "quad light", z, t.x, t.y, t.z);
                check_value(what, json, 64, expect);
            }
}

/* The analytic answer must be the issue's numbers, so the formula above is the right one. */
static void test_formula(void)
{
    const double zs[] = {0, 1.5, 2.5}, issue[] = {0.04399, 0.02694, 0.01666};
    for (int i = 0; i < 3; i++)
        XS_CHECK_NEAR(floor_expect(zs[i]), issue[i], 1e-5);
}

/* An emissive sphere (radius 0.2, radiance 10) whose centre is 2.2 above the floor point:
 * E = pi L (r/d)^2, so the floor shows L (r/d)^2 = 0.0826. */
static void test_emissive_sphere_far(void)
{
    for (size_t si = 0; si < sizeof shifts / sizeof shifts[0]; si++) {
        v3d_t t = shifts[si];
        char json[2048];
        snprintf(json, sizeof json,
                 "{" FILM ", \"camera\": {\"eye\": [%.17g, %.17g, %.17g], \"look_at\": "
                 "[%.17g, %.17g, %.17g], \"up\": [0, 0, -1], \"fov_deg\": 0.01},"
                 " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [1, 1, 1]},"
                 " \"e\": {\"type\": \"emissive\", \"radiance\": [10, 10, 10]}},"
                 " \"shapes\": [{\"type\": \"quad\", \"origin\": [%.17g, %.17g, %.17g],"
                 " \"edge_u\": [6, 0, 0], \"edge_v\": [0, 0, 8], \"material\": \"w\"},"
                 " {\"type\": \"sphere\", \"center\": [%.17g, %.17g, %.17g], \"radius\": 0.2,"
                 " \"material\": \"e\"}], \"integrator\": {\"max_depth\": 1}}",
                 t.x, t.y + 1, t.z, t.x, t.y, t.z, t.x - 3, t.y, t.z - 3, t.x, t.y + 2.2, t.z);
        char what[128];
        snprintf(what, sizeof what, "emissive sphere moved (%g, %g, %g)", t.x, t.y, t.z);
        check_value(what, json, 16, 10.0 * (0.2 / 2.2) * (0.2 / 2.2));
    }
}

/* The floor as a triangle mesh (an OBJ written here), lit by the quad light: mesh hits are put
 * back on the plane of their float triangle, so a mesh far away keeps its precision too. */
static void test_mesh_floor_far(void)
{
    char dir[] = "/tmp/xs_lights_far_XXXXXX";
    XS_CHECK(mkdtemp(dir) != NULL);
    char obj[256];
    snprintf(obj, sizeof obj, "%s/floor.obj", dir);
    FILE *f = fopen(obj, "w");
    XS_CHECK(f != NULL);
    if (!f)
        return;
    fprintf(f, "v -3 0 -3\nv 3 0 -3\nv 3 0 5\nv -3 0 5\nf 1 3 2\nf 1 4 3\n");
    fclose(f);
    for (size_t si = 0; si < sizeof shifts / sizeof shifts[0]; si++) {
        v3d_t t = shifts[si];
        char json[2048];
        snprintf(json, sizeof json,
                 "{" FILM ", \"camera\": {\"eye\": [%.17g, %.17g, %.17g], \"look_at\": "
                 "[%.17g, %.17g, %.17g], \"up\": [0, 0, -1], \"fov_deg\": 0.01},"
                 " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [1, 1, 1]}},"
                 " \"shapes\": [{\"type\": \"mesh\", \"file\": \"%s\", \"material\": \"w\","
                 " \"transform\": {\"translate\": [%.17g, %.17g, %.17g]}}],"
                 " \"lights\": [{\"type\": \"quad\", \"origin\": [%.17g, %.17g, %.17g],"
                 " \"edge_u\": [1.5, 0, 0], \"edge_v\": [0, 0, 1.5], \"radiance\": [1, 1, 1]}],"
                 " \"integrator\": {\"max_depth\": 1}}",
                 t.x, t.y + 1, t.z + 2.5, t.x, t.y, t.z + 2.5, obj, t.x, t.y, t.z, t.x - 0.75,
                 t.y + 3.8, t.z - 1.5);
        char what[128];
        snprintf(what, sizeof what, "mesh floor z=2.5 moved (%g, %g, %g)", t.x, t.y, t.z);
        check_value(what, json, 64, floor_expect(2.5));
    }
    unlink(obj);
    rmdir(dir);
}

/* A sphere of radius 0.2 seen from 3e5 units is below what single precision holds there (the
 * error bound, 2e-5 of the distance, is 6 units): the world says so, naming the shape; the
 * same sphere 1e3 units away and every scene above is silent. */
static void test_precision_warning(void)
{
    const double dist[] = {3e5, 1e3};
    for (int i = 0; i < 2; i++) {
        char json[1024];
        snprintf(json, sizeof json,
                 "{" FILM
                 ", \"camera\": {\"eye\": [0, 0, %g], \"look_at\": [0, 0, 0], \"fov_deg\": 10},"
                 " \"materials\": {\"w\": {\"type\": \"diffuse\"}},"
                 " \"shapes\": [{\"type\": \"quad\", \"origin\": [-1e4, -1e4, -1], \"edge_u\":"
                 " [2e4, 0, 0], \"edge_v\": [0, 2e4, 0], \"material\": \"w\"},"
                 " {\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 0.2,"
                 " \"material\": \"w\"}]}",
                 dist[i]);
        xs_tw_t t;
        XS_CHECK(xs_tw_open(&t, json) == 0);
        if (!t.world)
            continue;
        const char *w = xs_geom_warning(t.world->geom);
        if (i == 0) {
            XS_CHECK(w != NULL);
            if (w) {
                printf("  warning: %s\n", w);
                XS_CHECK_CONTAINS(w, "shapes[1]");
                XS_CHECK_CONTAINS(w, "single-precision");
            }
        } else {
            XS_CHECK(w == NULL);
        }
        xs_tw_close(&t);
    }
}

int main(void)
{
    XS_RUN(test_precision_warning);
    XS_RUN(test_formula);
    XS_RUN(test_quad_light_far);
    XS_RUN(test_emissive_sphere_far);
    XS_RUN(test_mesh_floor_far);
    return xs_test_finish();
}
