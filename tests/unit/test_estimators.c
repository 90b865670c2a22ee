/*
 * The production estimator against the reference one (integrator.estimator = "reference",
 * worker/integrator_ref.c) on scenes too complex for closed forms: the sample scene at reduced
 * size (spot beam through noise fog, area light, a small emissive sphere, environment), a
 * scene with a quad light, an emissive sphere, a spot light, chromatic noise fog and a rough
 * conductor, and a chromatic blobs medium placed by a transform (scaled, rotated, moved) lit
 * by a point light, a directional light and an environment, with a plastic sphere.
 *
 * The comparison. Both estimators are unbiased for the same pixel integrals, so for pixel i
 * the difference D_i = production_i - reference_i (the two rendered with different seeds) has
 * mean 0, and the pixels are independent (every random number is a hash of seed, pixel and
 * sample). Over each of 4 x 4 regions and each channel, z = mean(D) / (sd(D) / sqrt(n)) is then
 * approximately standard normal, with the standard error estimated from the data itself; the
 * test fails if any |z| > 4. Under agreement one |z| > 4 has probability 6.3e-5, so with
 * 48 regions x channels per scene and three scenes the false-alarm rate is about
 * 144 * 6.3e-5 = 0.9% over the choice of seeds. Heavy tails cut both ways: an outlier that
 * is there raises sd(D) as much as mean(D) (smaller |z|), but a rare contribution that is
 * missing from a nearly deterministic region leaves sd(D) too small (larger |z|), which is why
 * the standard error has a floor of 1e-3 of the region's value (max_abs_z). The renders are
 * deterministic, so the seeds fixed here either pass or fail every time; they were not chosen
 * to pass.
 *
 * Before 2f55567 (shadow rays offset at both ends) this test failed on production: an
 * emissive sphere's shadow rays hit the sphere itself, so it lit the floor at ~1% of
 * Lambert's value (|z| 4.7 on the sample scene and 7.1 on the quad+sphere+spot one).
 *
 * Over nine more seed pairs (XS_EST_SEEDS=1..8 and the default) the largest |z| of the 27
 * scene comparisons was 3.67, the median about 2.3, as 48 draws of |N(0,1)| would give.
 *
 * The comparison can fail, and these checks show it (on the blobs scene, where its power is
 * highest: its light is mostly delta lights, which the reference samples directly):
 *   - production with the point light 5% brighter against the reference: |z| ~ 18;
 *   - both at max_depth 1 (direct light only) agree, and production at max_depth 2 against
 *     the reference at 1 is seen (|z| ~ 19): max_depth means the same thing in both.
 * Mutations tried by hand while writing this (each made the test fail): the reference's
 * ratio tracking using 0.9 sigma_t (|z| 4.9), the reference forgetting directional lights
 * (|z| 110), production's surface MIS weight for area lights raised to 0.9 + 0.1 w (|z| 14
 * on the sample scene). Its resolution is what the noise allows: 4 standard errors are 0.6%
 * of a region's value in the blobs scene but 6-8% in the two scenes whose small area lights
 * and emissive spheres the reference finds only by chance, so there a 5% change of one light
 * is below what it can see.
 *
 * `test_estimators SCENE.json [SPP_PROD SPP_REF]` runs the comparison on any scene and prints
 * the worst region (XS_NO_EQUIANGULAR=1 switches production's equiangular sampling off), for
 * chasing a disagreement down.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/image.h"
#include "tests/unit/xs_test.h"
#include "worker/render.h"
#include "worker/world.h"

#define REGIONS 4
#define Z_LIMIT 4.0
#define SPP_PROD 192
/* The reference is the noisier of the two, and its misses of rare light make |z| too large
 * where production is quiet: once production had light tracing and solid-angle rectangles,
 * the sample scene's left-wall region reached |z| 3.99 against 384 reference spp (against a
 * 4096-spp reference, production's worst |z| there is 2.0), so the reference takes 768. */
#define SPP_REF 768

static const char *MIXED =
    "{\"film\": {\"width\": 64, \"height\": 48, \"seed\": 3},"
    " \"camera\": {\"eye\": [0, 1.3, 4.5], \"look_at\": [0, 0.8, 0], \"fov_deg\": 50},"
    " \"materials\": {\"floor\": {\"type\": \"diffuse\", \"albedo\": [0.6, 0.55, 0.5]},"
    "   \"gold\": {\"type\": \"conductor\", \"albedo\": [0.9, 0.7, 0.3], \"roughness\": 0.25},"
    "   \"lamp\": {\"type\": \"emissive\", \"radiance\": [4, 3, 2]}},"
    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-3, 0, -3], \"edge_u\": [6, 0, 0],"
    "   \"edge_v\": [0, 0, 6], \"material\": \"floor\"},"
    "  {\"type\": \"quad\", \"origin\": [-3, 0, -2], \"edge_u\": [6, 0, 0],"
    "   \"edge_v\": [0, 3, 0], \"material\": \"floor\"},"
    "  {\"type\": \"sphere\", \"center\": [0.6, 0.6, 0], \"radius\": 0.6, \"material\": \"gold\"},"
    "  {\"type\": \"sphere\", \"center\": [-1, 1.4, -0.5], \"radius\": 0.35,"
    "   \"material\": \"lamp\"}],"
    " \"lights\": [{\"type\": \"quad\", \"origin\": [-0.6, 2.9, -0.6], \"edge_u\": [1.2, 0, 0],"
    "   \"edge_v\": [0, 0, 1.2], \"radiance\": [3, 3, 3]},"
    "  {\"type\": \"spot\", \"position\": [1.5, 2.8, 1.5], \"direction\": [-0.5, -1, -0.5],"
    "   \"intensity\": [25, 22, 18], \"cone_deg\": 25, \"falloff_deg\": 5}],"
    " \"media\": [{\"bounds\": {\"min\": [-3, 0, -2], \"max\": [3, 3, 3]},"
    "   \"sigma_a\": [0.03, 0.03, 0.03], \"sigma_s\": [0.25, 0.3, 0.35], \"g\": 0.3,"
    "   \"density\": {\"type\": \"noise\", \"octaves\": 3, \"frequency\": 0.9,"
    "     \"amplitude\": 0.7, \"offset\": 0.5, \"seed\": 11}}],"
    " \"integrator\": {\"max_depth\": 4, \"rr_depth\": 2}}";

static const char *BLOBS =
    "{\"film\": {\"width\": 64, \"height\": 48, \"seed\": 4},"
    " \"camera\": {\"eye\": [0, 1, 4], \"look_at\": [0, 1, 0], \"fov_deg\": 45},"
    " \"materials\": {\"floor\": {\"type\": \"diffuse\", \"albedo\": [0.5, 0.5, 0.5]},"
    "   \"plastic\": {\"type\": \"plastic\", \"albedo\": [0.2, 0.4, 0.8], \"roughness\": 0.3}},"
    " \"shapes\": [{\"type\": \"quad\", \"origin\": [-3, 0, -3], \"edge_u\": [6, 0, 0],"
    "   \"edge_v\": [0, 0, 6], \"material\": \"floor\"},"
    "  {\"type\": \"sphere\", \"center\": [-1.2, 0.4, 0.3], \"radius\": 0.4,"
    "   \"material\": \"plastic\"}],"
    " \"lights\": [{\"type\": \"point\", \"position\": [0.3, 2.2, 0.8], \"intensity\": [8, 8, 8]},"
    "  {\"type\": \"directional\", \"direction\": [0.4, -1, -0.3],"
    "   \"irradiance\": [0.4, 0.35, 0.3]},"
    "  {\"type\": \"environment\", \"radiance\": [0.1, 0.12, 0.15]}],"
    " \"media\": [{\"sigma_a\": [0.1, 0.1, 0.1], \"sigma_s\": [1.2, 1.0, 0.8], \"g\": 0.5,"
    "   \"transform\": {\"scale\": [1.3, 0.8, 1], \"rotate_deg\": [0, 0, 25],"
    "     \"translate\": [0.1, 0.2, 0]},"
    "   \"density\": {\"type\": \"blobs\", \"blobs\": ["
    "     {\"center\": [0, 1, 0], \"radius\": 0.5, \"density\": 1.0},"
    "     {\"center\": [0.6, 1.3, -0.3], \"radius\": 0.35, \"density\": 1.5}]}}],"
    " \"integrator\": {\"max_depth\": 5, \"rr_depth\": 3}}";

/* What to change in a scene before rendering it. */
typedef struct variant {
    xs_estimator_t estimator;
    uint64_t seed;
    int width, height; /* 0: as the scene says */
    int spp;
    int light; /* index of a light whose intensity is scaled, or -1 */
    double scale;
    int max_depth; /* 0: as the scene says */
} variant_t;

static char *read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = n >= 0 ? malloc((size_t)n + 1) : NULL;
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    if (buf)
        buf[n] = '\0';
    fclose(f);
    return buf;
}

/* Debugging only (compare_file, XS_NO_EQUIANGULAR=1): production without equiangular
 * sampling, to tell which of its strategies a disagreement comes from. */
static int no_equiangular;

/* Renders the scene with the variant's changes; returns the RGB image or NULL. */
static xs_image_t *render(const char *json, const variant_t *v, double *seconds)
{
    xs_error_t err = {0};
    xs_scene_t *s = NULL;
    xs_world_t *w = NULL;
    xs_image_t *img = NULL;
    if (xs_scene_parse(json, strlen(json), "/tmp", "/tmp", &s, &err)) {
        fprintf(stderr, "scene parse failed: %s\n", err.message);
        return NULL;
    }
    s->integrator.estimator = v->estimator;
    if (v->max_depth > 0)
        s->integrator.max_depth = v->max_depth;
    s->film.seed = v->seed;
    if (v->width > 0) {
        s->film.width = v->width;
        s->film.height = v->height;
    }
    if (v->light >= 0 && (size_t)v->light < s->n_lights) {
        xs_light_t *l = &s->lights[v->light];
        l->intensity = xs_v3_scale(l->intensity, v->scale);
        l->radiance = xs_v3_scale(l->radiance, v->scale);
        l->irradiance = xs_v3_scale(l->irradiance, v->scale);
    }
    xs_world_opts_t opts = {.no_equiangular = no_equiangular};
    if (xs_world_new(s, &opts, &w, &err)) {
        fprintf(stderr, "world build failed: %s\n", err.message);
        goto done;
    }
    if (xs_image_new(s->film.width, s->film.height, 0, 0, s->film.width, s->film.height, &img))
        goto done;
    xs_image_add_channel(img, "R");
    xs_image_add_channel(img, "G");
    xs_image_add_channel(img, "B");
    xs_render_opts_t o = {.x1 = s->film.width, .y1 = s->film.height, .spp = v->spp};
    xs_render_stats_t st = {0};
    if (xs_render(w, &o, img, &st, &err)) {
        fprintf(stderr, "render failed: %s\n", err.message);
        xs_image_free(img);
        img = NULL;
    } else if (seconds) {
        *seconds = st.seconds;
    }
done:
    xs_world_free(w);
    xs_scene_free(s);
    return img;
}

/* The largest |z| over REGIONS x REGIONS regions and the three channels of a - b (see the top
 * of the file); prints the worst region. */
static double max_abs_z(const xs_image_t *a, const xs_image_t *b, const char *what)
{
    int W = a->x1 - a->x0, H = a->y1 - a->y0;
    double worst = 0, worst_mean = 0, worst_se = 0, worst_ref = 0;
    int wx = 0, wy = 0, wc = 0;
    for (int ry = 0; ry < REGIONS; ry++)
        for (int rx = 0; rx < REGIONS; rx++)
            for (int c = 0; c < 3; c++) {
                int x0 = rx * W / REGIONS, x1 = (rx + 1) * W / REGIONS;
                int y0 = ry * H / REGIONS, y1 = (ry + 1) * H / REGIONS;
                double s1 = 0, s2 = 0, sb = 0;
                long n = 0;
                for (int y = y0; y < y1; y++)
                    for (int x = x0; x < x1; x++) {
                        double va = *xs_image_at((xs_image_t *)a, c, x, y);
                        double vb = *xs_image_at((xs_image_t *)b, c, x, y);
                        double dv = va - vb;
                        s1 += dv;
                        s2 += dv * dv;
                        sb += vb;
                        n++;
                    }
                double mean = s1 / n;
                double var = (s2 - n * mean * mean) / (n - 1);
                /* A floor under the standard error: 1e-3 of the region's value. The data cannot
                 * show the variance of a contribution that arrives in only a few of the
                 * region's samples (the reference finds light scattered in a blob's faint tail
                 * by rare collisions; production by equiangular sampling, every time), so a
                 * region that is almost deterministic (sky seen through that tail) would
                 * otherwise give |z| ~ 5 for a difference of 4e-5 of its value. Biases this test
                 * is meant to find are percents. */
                double floor_se = 1e-3 * fabs(sb / n);
                double se = sqrt(fmax(var, 0.0) / n + floor_se * floor_se);
                double z = se > 0 ? fabs(mean) / se : (mean == 0 ? 0 : INFINITY);
                if (z >= worst) {
                    worst = z;
                    worst_mean = mean;
                    worst_se = se;
                    worst_ref = sb / n;
                    wx = rx;
                    wy = ry;
                    wc = c;
                }
            }
    printf("%-34s max |z| %6.2f  (region %d,%d channel %c: mean diff %+.3g, se %.3g, "
           "reference mean %.4g)\n",
           what, worst, wx, wy, "RGB"[wc], worst_mean, worst_se, worst_ref);
    return worst;
}

/* The reference's one majorant bounds sigma_t in every channel at 200000 random points of the
 * media domain (its invariant: delta and ratio tracking are unbiased only then). */
static void check_majorant(const char *json, const char *name)
{
    xs_error_t err = {0};
    xs_scene_t *s = NULL;
    xs_world_t *w = NULL;
    if (xs_scene_parse(json, strlen(json), "/tmp", "/tmp", &s, &err)) {
        XS_CHECK(0);
        return;
    }
    s->integrator.estimator = XS_ESTIMATOR_REFERENCE;
    XS_CHECK_INT(xs_world_new(s, NULL, &w, &err), 0);
    if (w) {
        const xs_media_t *M = &w->media;
        double mu = w->ref_majorant, worst = 0;
        XS_CHECK(mu > 0 && isfinite(mu));
        xs_sampler_t smp;
        xs_sampler_init(&smp, 12345);
        for (int i = 0; i < 200000; i++) {
            xs_v3 p = {M->lo.x + xs_sample_1d(&smp) * (M->hi.x - M->lo.x),
                       M->lo.y + xs_sample_1d(&smp) * (M->hi.y - M->lo.y),
                       M->lo.z + xs_sample_1d(&smp) * (M->hi.z - M->lo.z)};
            xs_coeffs_t c;
            xs_media_coeffs(M, p, &c);
            worst = fmax(worst, xs_v3_maxc(xs_v3_add(c.sigma_a, c.sigma_s)));
        }
        printf("%-34s majorant %.4g, largest sigma_t found %.4g\n", name, mu, worst);
        XS_CHECK(worst <= mu);
    }
    xs_world_free(w);
    xs_scene_free(s);
}

typedef struct scene_case {
    const char *name;
    const char *json;
    int width, height, spp_prod, spp_ref;
    int bias_light; /* the light made 5% brighter for the must-fail checks, or -1 */
} scene_case_t;

/* test_estimators SCENE.json [SPP_PROD SPP_REF]: the comparison on any scene file, for
 * debugging a disagreement (prints the worst region, checks nothing). */
static int compare_file(int argc, char **argv)
{
    char *json = read_text(argv[1]);
    if (!json) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    int sp = argc > 2 ? atoi(argv[2]) : 64, sr = argc > 3 ? atoi(argv[3]) : 128;
    no_equiangular = getenv("XS_NO_EQUIANGULAR") && atoi(getenv("XS_NO_EQUIANGULAR"));
    variant_t vp = {XS_ESTIMATOR_PRODUCTION, 101, 0, 0, sp, -1, 1, 0};
    variant_t vr = {XS_ESTIMATOR_REFERENCE, 202, 0, 0, sr, -1, 1, 0};
    double tp = 0, tr = 0;
    xs_image_t *p = render(json, &vp, &tp), *r = render(json, &vr, &tr);
    if (p && r) {
        max_abs_z(p, r, argv[1]);
        printf("    production %d spp %.2f s, reference %d spp %.2f s\n", sp, tp, sr, tr);
    }
    xs_image_free(p);
    xs_image_free(r);
    free(json);
    return p && r ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc > 1)
        return compare_file(argc, argv);
    const char *root = getenv("XS_SOURCE_ROOT");
    /* XS_EST_SEEDS=K shifts both seeds by K, to measure the false-alarm rate over seeds. */
    uint64_t shift = getenv("XS_EST_SEEDS") ? (uint64_t)atoll(getenv("XS_EST_SEEDS")) : 0;
    char path[4096];
    snprintf(path, sizeof path, "%s/scenes/sample.json", root ? root : ".");
    char *sample = read_text(path);
    XS_CHECK(sample != NULL);
    if (!sample)
        return xs_test_finish();

    const scene_case_t cases[] = {
        {"sample.json at 64x48", sample, 64, 48, SPP_PROD, SPP_REF, -1},
        {"quad+sphere+spot, noise, gold", MIXED, 0, 0, SPP_PROD, SPP_REF, -1},
        {"blobs, point+directional+env", BLOBS, 0, 0, SPP_PROD, SPP_REF, 0},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        const scene_case_t *sc = &cases[k];
        variant_t vp = {
            XS_ESTIMATOR_PRODUCTION, 101 + shift, sc->width, sc->height, sc->spp_prod, -1, 1, 0};
        variant_t vr = {
            XS_ESTIMATOR_REFERENCE, 202 + shift, sc->width, sc->height, sc->spp_ref, -1, 1, 0};
        check_majorant(sc->json, sc->name);
        double tp = 0, tr = 0;
        xs_image_t *p = render(sc->json, &vp, &tp), *r = render(sc->json, &vr, &tr);
        XS_CHECK(p && r);
        if (p && r) {
            char what[128];
            snprintf(what, sizeof what, "%s:", sc->name);
            double z = max_abs_z(p, r, what);
            printf("    production %d spp %.2f s, reference %d spp %.2f s\n", sc->spp_prod, tp,
                   sc->spp_ref, tr);
            XS_CHECK(z <= Z_LIMIT);
            if (sc->bias_light >= 0) {
                /* One delta light 5% brighter in production only: a bias the comparison
                 * must see. */
                variant_t vb = vp;
                vb.light = sc->bias_light;
                vb.scale = 1.05;
                xs_image_t *pb = render(sc->json, &vb, NULL);
                XS_CHECK(pb != NULL);
                if (pb) {
                    snprintf(what, sizeof what, "  the same, lights[%d] x 1.05:", sc->bias_light);
                    XS_CHECK(max_abs_z(pb, r, what) > Z_LIMIT);
                }
                xs_image_free(pb);
                /* max_depth means the same in both: at max_depth 1 (direct light only, as
                 * SCENE.md says) they agree, and production at 2 against the reference at 1
                 * is seen. */
                variant_t v1p = vp, v1r = vr;
                v1p.max_depth = v1r.max_depth = 1;
                v1p.spp /= 2;
                v1r.spp /= 2;
                xs_image_t *p1 = render(sc->json, &v1p, NULL), *r1 = render(sc->json, &v1r, NULL);
                v1p.max_depth = 2;
                xs_image_t *p2 = render(sc->json, &v1p, NULL);
                XS_CHECK(p1 && r1 && p2);
                if (p1 && r1 && p2) {
                    XS_CHECK(max_abs_z(p1, r1, "  the same, max_depth 1:") <= Z_LIMIT);
                    XS_CHECK(max_abs_z(p2, r1, "  production max_depth 2, reference 1:") > Z_LIMIT);
                }
                xs_image_free(p1);
                xs_image_free(r1);
                xs_image_free(p2);
            }
        }
        xs_image_free(p);
        xs_image_free(r);
    }
    free(sample);
    return xs_test_finish();
}
