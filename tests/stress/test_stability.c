/*
 * Numerical stability of the renderer (issue "The renderer", check 6): extreme densities,
 * near-singular phase functions, scene scales from 1e-3 to 1e5, a camera inside a medium,
 * grazing rays along a quad, degenerate triangles, a light inside a medium and a high sample
 * count; and the newer strategies (light tracing through chrome, a mirror and glass,
 * equiangular sampling of quad lights and emissive spheres) at extreme g and densities with
 * tiny and huge lights. Every pixel must be finite and non-negative, the furnace must still hold
 * where it applies, and every case must finish (meson's timeout bounds the run).
 */
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"

static void check_finite_frame(const xs_tw_t *t, int spp, const char *label, double *mean_out)
{
    const xs_film_t *f = &t->scene->film;
    long bad = 0;
    double sum = 0;
    xs_path_stats_t st = {0};
    for (int y = 0; y < f->height; y++)
        for (int x = 0; x < f->width; x++) {
            xs_v3 L = xs_render_pixel(t->world, x, y, spp, 0, &st);
            if (!xs_v3_finite(L) || L.x < 0 || L.y < 0 || L.z < 0)
                bad++;
            sum += L.y;
        }
    if (bad || st.nonfinite)
        fprintf(stderr, "%s: %ld bad pixels, %llu non-finite samples dropped\n", label, bad,
                (unsigned long long)st.nonfinite);
    XS_CHECK_INT(bad, 0);
    if (mean_out)
        *mean_out = sum / ((double)f->width * f->height);
}

/* The same check on a whole frame through xs_render, which adds light tracing's shares. */
static void check_finite_render(const xs_tw_t *t, int spp, const char *label)
{
    const xs_film_t *f = &t->scene->film;
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    XS_CHECK(xs_image_new(f->width, f->height, 0, 0, f->width, f->height, &img) == 0);
    if (!img)
        return;
    xs_image_add_channel(img, "R");
    xs_image_add_channel(img, "G");
    xs_image_add_channel(img, "B");
    xs_render_opts_t o = {.x1 = f->width, .y1 = f->height, .spp = spp, .threads = 2};
    xs_render_stats_t st = {0};
    int rc = xs_render(t->world, &o, img, &st, &err);
    if (rc)
        fprintf(stderr, "%s: render failed: %s\n", label, err.message);
    XS_CHECK_INT(rc, 0);
    long bad = 0;
    for (int c = 0; c < 3; c++)
        for (size_t i = 0; i < xs_image_pixels(img); i++)
            if (!isfinite(img->data[c][i]) || img->data[c][i] < 0)
                bad++;
    if (bad || st.nonfinite)
        fprintf(stderr, "%s: %ld bad values, %llu non-finite samples dropped\n", label, bad,
                (unsigned long long)st.nonfinite);
    XS_CHECK_INT(bad, 0);
    xs_image_free(img);
}

static char *furnace_json(double scale, double sigma, double g, const char *density,
                          const char *method)
{
    char *buf = malloc(4096);
    snprintf(buf, 4096,
             "{\"film\": {\"width\": 8, \"height\": 8, \"seed\": 2},"
             " \"camera\": {\"eye\": [0, 0, %.17g], \"look_at\": [0, 0, 0], \"fov_deg\": 30},"
             " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}],"
             " \"media\": [{\"bounds\": {\"min\": [%.17g, %.17g, %.17g], \"max\": [%.17g, %.17g,"
             " %.17g]}, \"sigma_a\": [0, 0, 0], \"sigma_s\": [%.17g, %.17g, %.17g], \"g\": %.17g,"
             " \"density\": %s}],"
             " \"integrator\": {\"max_depth\": 100000, \"rr_depth\": 100000, \"method\": \"%s\","
             " \"step\": %.17g}}",
             3 * scale, -scale, -scale, -scale, scale, scale, scale, sigma, sigma, sigma, g,
             density, method, 0.05 * scale);
    return buf;
}

/* Densities from 1e-6 to 1e6 (optical thickness 2e-6 .. 2e6 across the box): finite, and the
 * furnace holds (albedo 1), though thick media take long random walks, so the thickest cases
 * use few pixels. */
static void test_density_range(void)
{
    const double sig[] = {1e-6, 1e-3, 1.0, 1e2, 1e6};
    for (size_t i = 0; i < sizeof sig / sizeof *sig; i++) {
        char *js =
            furnace_json(1.0, sig[i], 0.0, "{\"type\": \"constant\", \"value\": 1}", "tracking");
        xs_tw_t t;
        XS_CHECK(xs_tw_open(&t, js) == 0);
        free(js);
        if (!t.world)
            continue;
        char label[64];
        snprintf(label, sizeof label, "density %g", sig[i]);
        double mean;
        check_finite_frame(&t, sig[i] > 100 ? 1 : 16, label, &mean);
        if (sig[i] <= 100)
            XS_CHECK_NEAR(mean, 1.0, 0.03);
        xs_tw_close(&t);
    }
    /* Extreme densities without albedo 1: absorbing, very thick and very thin, heterogeneous. */
    const double ext[] = {1e-6, 1e6};
    for (size_t i = 0; i < 2; i++) {
        char js[2048];
        snprintf(js, sizeof js,
                 "{\"film\": {\"width\": 8, \"height\": 8},"
                 " \"camera\": {\"eye\": [0, 0, 3], \"look_at\": [0, 0, 0], \"fov_deg\": 40},"
                 " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]},"
                 "  {\"type\": \"point\", \"position\": [0, 0, 0], \"intensity\": [5, 5, 5]}],"
                 " \"media\": [{\"bounds\": {\"min\": [-1, -1, -1], \"max\": [1, 1, 1]},"
                 " \"sigma_a\": [%g, %g, %g], \"sigma_s\": [%g, %g, %g], \"g\": 0.5,"
                 " \"density\": {\"type\": \"noise\", \"octaves\": 4, \"frequency\": 2,"
                 " \"amplitude\": 1, \"offset\": 0.5, \"seed\": 3}}], \"integrator\": {}}",
                 ext[i], ext[i], ext[i], ext[i], ext[i], ext[i]);
        xs_tw_t t;
        XS_CHECK(xs_tw_open(&t, js) == 0);
        if (!t.world)
            continue;
        check_finite_frame(&t, 4, "heterogeneous extreme", NULL);
        xs_tw_close(&t);
    }
}

/* g = +-0.999 in homogeneous and marched media: finite, furnace within 3%. */
static void test_extreme_g(void)
{
    const double gs[] = {-0.999, 0.999};
    const char *methods[] = {"tracking", "marching"};
    for (int i = 0; i < 2; i++)
        for (int m = 0; m < 2; m++) {
            char *js =
                furnace_json(1.0, 1.0, gs[i], "{\"type\": \"constant\", \"value\": 1}", methods[m]);
            xs_tw_t t;
            XS_CHECK(xs_tw_open(&t, js) == 0);
            free(js);
            if (!t.world)
                continue;
            double mean;
            check_finite_frame(&t, 32, "extreme g", &mean);
            XS_CHECK_NEAR(mean, 1.0, 0.03);
            xs_tw_close(&t);
        }
}

/* The same furnace at scales 1e-3 .. 1e5 with optical thickness kept fixed. */
static void test_scales(void)
{
    const double scales[] = {1e-3, 1.0, 1e3, 1e5};
    for (size_t i = 0; i < sizeof scales / sizeof *scales; i++) {
        for (int het = 0; het < 2; het++) {
            char density[256];
            if (het)
                snprintf(density, sizeof density,
                         "{\"type\": \"noise\", \"octaves\": 3, \"frequency\": %.17g,"
                         " \"amplitude\": 1, \"offset\": 0.5, \"seed\": 1}",
                         1.5 / scales[i]);
            else
                snprintf(density, sizeof density, "{\"type\": \"constant\", \"value\": 1}");
            char *js = furnace_json(scales[i], 1.0 / scales[i], 0.3, density, "tracking");
            xs_tw_t t;
            XS_CHECK(xs_tw_open(&t, js) == 0);
            free(js);
            if (!t.world)
                continue;
            double mean;
            char label[64];
            snprintf(label, sizeof label, "scale %g het %d", scales[i], het);
            check_finite_frame(&t, 32, label, &mean);
            if (fabs(mean - 1.0) > 0.03)
                fprintf(stderr, "%s: furnace mean %g\n", label, mean);
            XS_CHECK_NEAR(mean, 1.0, 0.03);
            xs_tw_close(&t);
        }
    }
    /* Surfaces at extreme scales: a diffuse white sphere furnace, radius 1e-3 and 1e5. */
    const double r[] = {1e-3, 1e5};
    for (int i = 0; i < 2; i++) {
        char js[2048];
        snprintf(js, sizeof js,
                 "{\"film\": {\"width\": 8, \"height\": 8},"
                 " \"camera\": {\"eye\": [0, 0, %.17g], \"look_at\": [0, 0, 0], \"fov_deg\": 30},"
                 " \"materials\": {\"w\": {\"type\": \"diffuse\", \"albedo\": [1, 1, 1]}},"
                 " \"shapes\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": %.17g,"
                 " \"material\": \"w\"}],"
                 " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}],"
                 " \"integrator\": {\"max_depth\": 10000, \"rr_depth\": 10000}}",
                 4 * r[i], r[i]);
        xs_tw_t t;
        XS_CHECK(xs_tw_open(&t, js) == 0);
        if (!t.world)
            continue;
        double mean;
        check_finite_frame(&t, 32, "sphere scale", &mean);
        XS_CHECK_NEAR(mean, 1.0, 0.03);
        xs_tw_close(&t);
    }
}

/* Camera inside a medium, a light inside it too, grazing rays along a quad, 4096 spp. */
static void test_inside_and_grazing(void)
{
    const char *js =
        "{\"film\": {\"width\": 12, \"height\": 8, \"seed\": 4},"
        " \"camera\": {\"eye\": [0, 1e-7, 0], \"look_at\": [0, 1e-7, -1], \"fov_deg\": 60},"
        " \"materials\": {\"f\": {\"type\": \"diffuse\", \"albedo\": [0.5, 0.5, 0.5]},"
        "   \"g\": {\"type\": \"dielectric\", \"ior\": 1.5}},"
        " \"shapes\": [{\"type\": \"quad\", \"origin\": [-5, 0, -10], \"edge_u\": [10, 0, 0],"
        "   \"edge_v\": [0, 0, 10], \"material\": \"f\"},"
        "  {\"type\": \"sphere\", \"center\": [0.5, 0.3, -2], \"radius\": 0.3, \"material\": "
        "\"g\"}],"
        " \"lights\": [{\"type\": \"point\", \"position\": [0, 0.5, -1], \"intensity\": [3, 3, 3]},"
        "  {\"type\": \"spot\", \"position\": [0.2, 1, -2], \"direction\": [0, -1, 0],"
        "   \"intensity\": [5, 5, 5], \"cone_deg\": 30, \"falloff_deg\": 10},"
        "  {\"type\": \"environment\", \"radiance\": [0.1, 0.1, 0.1]}],"
        " \"media\": [{\"sigma_a\": [0.05, 0.05, 0.05], \"sigma_s\": [0.3, 0.3, 0.3], \"g\": 0.7}],"
        " \"integrator\": {\"max_depth\": 6}}";
    xs_tw_t t;
    XS_CHECK(xs_tw_open(&t, js) == 0);
    if (!t.world)
        return;
    check_finite_frame(&t, 16, "inside/grazing", NULL);
    /* One pixel at 4096 spp. */
    xs_path_stats_t st = {0};
    xs_v3 L = xs_render_pixel(t.world, 6, 4, 4096, 0, &st);
    XS_CHECK(xs_v3_finite(L) && L.x >= 0);
    xs_tw_close(&t);
}

/* A mesh with degenerate triangles (zero area, repeated vertices, collinear). */
static void test_degenerate_mesh(void)
{
    char dir[] = "/tmp/xs_stress_XXXXXX";
    if (!mkdtemp(dir))
        XS_SKIP("mkdtemp failed");
    char path[256];
    snprintf(path, sizeof path, "%s/degenerate.ply", dir);
    FILE *f = fopen(path, "w");
    fprintf(f, "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n"
               "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
               "end_header\n-1 0 -1\n1 0 -1\n0 0 1\n0 0 1\n2 0 -1\n3 0 -1\n"
               "3 0 1 2\n3 2 2 3\n3 0 0 0\n3 0 4 5\n");
    fclose(f);
    char js[2048];
    snprintf(js, sizeof js,
             "{\"film\": {\"width\": 8, \"height\": 8},"
             " \"camera\": {\"eye\": [0, 2, 2], \"look_at\": [0, 0, 0], \"fov_deg\": 60},"
             " \"materials\": {\"f\": {\"type\": \"diffuse\", \"albedo\": [0.5, 0.5, 0.5]}},"
             " \"shapes\": [{\"type\": \"mesh\", \"file\": \"%s\", \"material\": \"f\"}],"
             " \"lights\": [{\"type\": \"environment\", \"radiance\": [1, 1, 1]}]}",
             path);
    xs_error_t err = {0};
    xs_scene_t *scene = NULL;
    XS_CHECK_INT(xs_scene_parse(js, strlen(js), dir, dir, &scene, &err), 0);
    if (scene) {
        xs_world_t *w = NULL;
        XS_CHECK_INT(xs_world_new(scene, NULL, &w, &err), 0);
        if (w) {
            size_t tris, degen;
            xs_geom_stats(w->geom, &tris, &degen);
            XS_CHECK_INT(tris, 1);
            XS_CHECK(degen >= 2);
            xs_tw_t t = {scene, w};
            check_finite_frame(&t, 8, "degenerate mesh", NULL);
            xs_world_free(w);
        }
        xs_scene_free(scene);
    }
    unlink(path);
    rmdir(dir);
}

/* Light tracing (a spot on a chrome sphere and a mirror) and equiangular sampling of area
 * lights in fog, at extreme phase functions and densities, with tiny and huge lights: every
 * value finite and non-negative. */
static void test_new_strategies(void)
{
    static const double gs[] = {-0.999, 0.0, 0.999};
    static const double dens[] = {1e-5, 1.0, 300.0};
    /* light size: quad light edge, emissive sphere radius, spot cone (degrees) */
    static const double sizes[][3] = {{1e-4, 1e-4, 0.5}, {0.5, 0.1, 20}, {2e3, 50, 89}};
    char json[4096], label[160];
    for (size_t a = 0; a < 3; a++)
        for (size_t b = 0; b < 3; b++)
            for (size_t c = 0; c < 3; c++) {
                const double *z = sizes[c];
                snprintf(
                    json, sizeof json,
                    "{\"film\": {\"width\": 10, \"height\": 8, \"seed\": 4},"
                    " \"camera\": {\"eye\": [0, 1, 4], \"look_at\": [0, 0.5, 0], \"fov_deg\": 50},"
                    " \"materials\": {\"d\": {\"type\": \"diffuse\", \"albedo\": [0.7, 0.7, 0.7]},"
                    "  \"c\": {\"type\": \"conductor\", \"albedo\": [0.9, 0.9, 0.9], "
                    "\"roughness\": 0.1},"
                    "  \"m\": {\"type\": \"conductor\", \"albedo\": [1, 1, 1]},"
                    "  \"g\": {\"type\": \"dielectric\", \"ior\": 1.5},"
                    "  \"e\": {\"type\": \"emissive\", \"radiance\": [5, 5, 5]}},"
                    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-3, 0, -3], \"edge_u\": [6, "
                    "0, 0],"
                    "  \"edge_v\": [0, 0, 6], \"material\": \"d\"},"
                    "  {\"type\": \"sphere\", \"center\": [0.5, 0.5, 0], \"radius\": 0.5, "
                    "\"material\": \"c\"},"
                    "  {\"type\": \"sphere\", \"center\": [-0.7, 0.3, 0.5], \"radius\": 0.3, "
                    "\"material\": \"g\"},"
                    "  {\"type\": \"quad\", \"origin\": [-3, 0, -1], \"edge_u\": [2, 0, 0],"
                    "  \"edge_v\": [0, 2, 0], \"material\": \"m\"},"
                    "  {\"type\": \"sphere\", \"center\": [1.2, 1.5, -0.5], \"radius\": %.17g, "
                    "\"material\": \"e\"}],"
                    " \"lights\": [{\"type\": \"spot\", \"position\": [-1, 2.5, 1], \"direction\": "
                    "[0.5, -1, -0.3],"
                    "  \"intensity\": [20, 20, 20], \"cone_deg\": %.17g, \"falloff_deg\": %.17g},"
                    "  {\"type\": \"quad\", \"origin\": [%.17g, 2.9, %.17g], \"edge_u\": [%.17g, "
                    "0, 0],"
                    "  \"edge_v\": [0, 0, %.17g], \"radiance\": [3, 3, 3]}],"
                    " \"media\": [{\"bounds\": {\"min\": [-3, 0, -3], \"max\": [3, 3, 3]},"
                    "  \"sigma_a\": [0.01, 0.01, 0.01], \"sigma_s\": [%.17g, %.17g, %.17g], \"g\": "
                    "%.17g}],"
                    " \"integrator\": {\"max_depth\": 6, \"rr_depth\": 3}}",
                    z[1], z[2], 0.2 * z[2], -0.5 * z[0], -0.5 * z[0], z[0], z[0], 0.1 * dens[b],
                    0.1 * dens[b], 0.1 * dens[b], gs[a]);
                snprintf(label, sizeof label, "g %g, density %g, lights %g/%g/%g", gs[a], dens[b],
                         z[0], z[1], z[2]);
                xs_tw_t t;
                if (xs_tw_open(&t, json)) {
                    fprintf(stderr, "%s: scene refused\n", label);
                    XS_CHECK(0);
                    continue;
                }
                /* The quad light and the emissive sphere light the chrome sphere, the mirror
                 * and the glass whatever the spot's cone. */
                XS_CHECK(t.world->lt.on);
                check_finite_render(&t, 4, label);
                xs_tw_close(&t);
            }
}

int main(void)
{
    XS_RUN(test_density_range);
    XS_RUN(test_extreme_g);
    XS_RUN(test_scales);
    XS_RUN(test_inside_and_grazing);
    XS_RUN(test_degenerate_mesh);
    XS_RUN(test_new_strategies);
    return xs_test_finish();
}
