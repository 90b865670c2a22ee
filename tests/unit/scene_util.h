/*
 * Test helpers for renderer tests: build a world from a JSON string, render pixels, and
 * summarise them (mean and standard error over pixels, which are independent estimates when
 * the scene makes every pixel see the same expected radiance).
 */
#ifndef XS_TEST_SCENE_UTIL_H
#define XS_TEST_SCENE_UTIL_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/scene.h"
#include "worker/render.h"
#include "worker/world.h"

typedef struct xs_tw {
    xs_scene_t *scene;
    xs_world_t *world;
} xs_tw_t;

static inline int xs_tw_open(xs_tw_t *t, const char *json)
{
    xs_error_t err = {0};
    t->scene = NULL;
    t->world = NULL;
    if (xs_scene_parse(json, strlen(json), "/tmp", "/tmp", &t->scene, &err)) {
        fprintf(stderr, "scene parse failed: %s\n", err.message);
        return -1;
    }
    if (xs_world_new(t->scene, NULL, &t->world, &err)) {
        fprintf(stderr, "world build failed: %s\n", err.message);
        xs_scene_free(t->scene);
        t->scene = NULL;
        return -1;
    }
    return 0;
}

static inline void xs_tw_close(xs_tw_t *t)
{
    xs_world_free(t->world);
    xs_scene_free(t->scene);
}

typedef struct xs_stat3 {
    double mean[3], se[3], min[3], max[3];
    long n;
} xs_stat3_t;

/* Renders every pixel of the film at spp and summarises the per-pixel means. */
static inline xs_stat3_t xs_tw_stats(const xs_tw_t *t, int spp)
{
    const xs_film_t *f = &t->scene->film;
    double s1[3] = {0}, s2[3] = {0};
    xs_stat3_t r = {.min = {INFINITY, INFINITY, INFINITY},
                    .max = {-INFINITY, -INFINITY, -INFINITY}};
    xs_path_stats_t st = {0};
    for (int y = 0; y < f->height; y++)
        for (int x = 0; x < f->width; x++) {
            xs_v3 L = xs_render_pixel(t->world, x, y, spp, 0, &st);
            double v[3] = {L.x, L.y, L.z};
            for (int c = 0; c < 3; c++) {
                s1[c] += v[c];
                s2[c] += v[c] * v[c];
                r.min[c] = fmin(r.min[c], v[c]);
                r.max[c] = fmax(r.max[c], v[c]);
            }
        }
    r.n = (long)f->width * f->height;
    for (int c = 0; c < 3; c++) {
        r.mean[c] = s1[c] / r.n;
        double var = s2[c] / r.n - r.mean[c] * r.mean[c];
        r.se[c] = sqrt(fmax(var, 0.0) / (r.n > 1 ? r.n - 1 : 1));
    }
    return r;
}

/* One replicate for the region comparisons below: the scene `json` built with world options
 * `opts` (may be NULL) and rendered at spp, each pixel's value added to sum[] and its square to
 * sum2[] (3 values a pixel, w x h the film). inspect (may be NULL) sees the world first, for
 * checks on what it built. Returns 0, or -1 with the reason on stderr. */
static inline int xs_reps_add(const char *json, const xs_world_opts_t *opts, int spp, int w, int h,
                              double *sum, double *sum2,
                              void (*inspect)(const xs_world_t *, void *), void *ctx)
{
    xs_scene_t *s = NULL;
    xs_world_t *world = NULL;
    xs_error_t err = {0};
    if (xs_scene_parse(json, strlen(json), "/tmp", "/tmp", &s, &err)) {
        fprintf(stderr, "parse: %s\n", err.message);
        return -1;
    }
    if (xs_world_new(s, opts, &world, &err)) {
        fprintf(stderr, "world: %s\n", err.message);
        xs_scene_free(s);
        return -1;
    }
    if (inspect)
        inspect(world, ctx);
    xs_path_stats_t st = {0};
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            xs_v3 L = xs_render_pixel(world, x, y, spp, 0, &st);
            double v[3] = {L.x, L.y, L.z};
            for (int k = 0; k < 3; k++) {
                sum[3 * (y * w + x) + k] += v[k];
                sum2[3 * (y * w + x) + k] += v[k] * v[k];
            }
        }
    xs_world_free(world);
    xs_scene_free(s);
    return 0;
}

/* Replicates (tests that compare two renderers by region): per-pixel means of `reps`
 * independent renders were summed into mean[] and their squares into var[] (3 values a
 * pixel); this turns them into the mean of the replicates and the variance of that mean,
 * estimated from their spread. */
static inline void xs_reps_finish(double *mean, double *var, int n_values, int reps)
{
    for (int i = 0; i < n_values; i++) {
        double m = mean[i] / reps;
        var[i] = fmax(0.0, var[i] - reps * m * m) / (reps - 1) / reps;
        mean[i] = m;
    }
}

/* Largest |z| of a - b over the 4x4 regions and the whole image of a w x h RGB image, per
 * channel, the variance of each region's difference summed from its pixels' own. */
static inline double xs_reps_worst_z(const double *am, const double *av, const double *bm,
                                     const double *bv, int w, int h)
{
    double worst = 0;
    for (int k = 0; k < 17; k++)
        for (int c = 0; c < 3; c++) {
            int nr = k == 16 ? 1 : 4, rx = k == 16 ? 0 : k % 4, ry = k == 16 ? 0 : k / 4;
            double d = 0, var = 0;
            for (int y = ry * h / nr; y < (ry + 1) * h / nr; y++)
                for (int x = rx * w / nr; x < (rx + 1) * w / nr; x++) {
                    int i = 3 * (y * w + x) + c;
                    d += am[i] - bm[i];
                    var += av[i] + bv[i];
                }
            if (var > 0)
                worst = fmax(worst, fabs(d) / sqrt(var));
        }
    return worst;
}

#endif
