/*
 * The cost pilot and the cost model (see cost.h).
 *
 * The weights are CPU nanoseconds per counted operation on the machine they were fitted on:
 * least squares, in relative error, of each tile's measured CPU time (tests/bench/bench_tiles
 * --terms: `xsworker render --tile --threads 1`, least of 3 processes less a 1-pixel process)
 * on its summed counts, over the tiles of road, balls_a, balls_b, statue and sample at
 * 256x192, xs, 16 spp (tests/bench/cost_fit.py; the figures are in
 * tests/bench/COST_RESULTS.md). Only their ratios matter to the tiler: a machine that is
 * uniformly faster or slower gives the same tiles. They are fixed here, never measured at run
 * time, so the cost map is a function of the scene alone.
 */
#include "cost.h"

#include <math.h>
#include <stdint.h>

#include "lighttrace.h"
#include "parallel.h"
#include "render.h"
#include "workmeter.h"

/* Fitted on the 200 tiles of the five scenes of tests/bench/COST_RESULTS.md, section 1 (their
 * repetitions rendered in passes, minutes apart); the weights of a camera sample's and a light
 * path's own overhead came out negative and were dropped: they go with the first ray. */
#define COST_SAMPLE_NS 0.0        /* a camera sample beyond its rays and lookups */
#define COST_ISECT_NS 217.0       /* a closest-hit ray (Embree and the hit's shading set-up) */
#define COST_RAY_LIGHT_NS 19.74   /* and per light it weighs for equiangular sampling */
#define COST_OCCL_NS 659.1        /* a shadow ray (with the light sample that aims it) */
#define COST_DDA_NS 24.9          /* a majorant cell walked (and the tentative collisions) */
#define COST_DENSITY 1.65         /* times density.h's modelled cost of the lookups */
#define COST_PIXEL_NS 1728.5      /* a tile's pixel whatever its spp (depth AOV ray, EXR) */
#define COST_LT_PATH_NS 0.0       /* a light path beyond its rays and lookups */
#define COST_SHARE_PIXEL_NS 166.8 /* a light share, per film pixel (its full-film image) */

/* Light paths the pilot traces (their mean work is what a share's paths cost). */
#define COST_LT_PILOT 8192

/* The pilot traces one pixel of every COST_PILOT_STRIDE x COST_PILOT_STRIDE block, its
 * samples 0..COST_PILOT_SPP-1 of stream 0, and gives the block that pixel's cost. A tile of
 * the minimum 8 x 8 pixels still holds 16 such pixels, and a sample's cost varies by about
 * 30% about its mean (balls_a), so a tile of 1000 pixels is predicted within about 2% for
 * a quarter of the pilot's work at every pixel. */
#define COST_PILOT_SPP 1
#define COST_PILOT_STRIDE 2

double xs_cost_sample_ns(const xs_cost_terms_t *t)
{
    return COST_SAMPLE_NS + (COST_ISECT_NS + COST_RAY_LIGHT_NS * t->ray_lights) * t->isect +
           COST_OCCL_NS * t->occl + COST_DDA_NS * t->dda + COST_DENSITY * t->density_ns;
}

double xs_cost_light_path_ns(const xs_cost_terms_t *t)
{
    return COST_LT_PATH_NS + COST_ISECT_NS * t->isect + COST_OCCL_NS * t->occl +
           COST_DDA_NS * t->dda + COST_DENSITY * t->density_ns;
}

double xs_cost_pixel_ns(void)
{
    return COST_PIXEL_NS;
}

double xs_cost_light_share_ns(int width, int height)
{
    return COST_SHARE_PIXEL_NS * (double)width * (double)height;
}

/* The lights a ray segment in a medium weighs for equiangular sampling (light.c's
 * xs_lights_pick_for_ray and xs_lights_prob_for_ray loop over all of them): 0 when the
 * integrator does not sample equiangularly. */
static int ray_lights(const xs_world_t *w)
{
    return w->equiangular ? (int)w->lights.n : 0;
}

static xs_cost_terms_t terms_of(const xs_work_t *d, double n)
{
    return (xs_cost_terms_t){(double)d->isect / n, (double)d->occl / n, (double)d->dda / n,
                             0.25 * (double)d->density_q / n, 0.0};
}

typedef struct pilot {
    const xs_world_t *w;
    int width, height;
    double ray_lights;
    float *cost;
    float *term[4]; /* NULL unless terms were asked for */
} pilot_t;

/* The pixel of block (bx, by) the pilot traces: a fixed pseudo-random one of the block, so
 * that no regular structure of the image lines up with the pilot's grid. */
static void block_pixel(const pilot_t *p, int bx, int by, int *x, int *y)
{
    uint32_t h = (uint32_t)bx * 0x9e3779b1u ^ (uint32_t)by * 0x85ebca77u;
    h ^= h >> 15;
    h *= 0x2c1b3c6du;
    h ^= h >> 12;
    int k = (int)(h % (COST_PILOT_STRIDE * COST_PILOT_STRIDE));
    int x0 = bx * COST_PILOT_STRIDE, y0 = by * COST_PILOT_STRIDE;
    *x = x0 + k % COST_PILOT_STRIDE;
    *y = y0 + k / COST_PILOT_STRIDE;
    if (*x >= p->width)
        *x = p->width - 1;
    if (*y >= p->height)
        *y = p->height - 1;
}

static void block_row(void *arg, int by)
{
    pilot_t *p = arg;
    xs_path_stats_t st = {0};
    int nbx = (p->width + COST_PILOT_STRIDE - 1) / COST_PILOT_STRIDE;
    for (int bx = 0; bx < nbx; bx++) {
        int px, py;
        block_pixel(p, bx, by, &px, &py);
        /* Counters are this thread's own: the difference is this pixel's work exactly. */
        xs_work_t a = *xs_work_here(), b, d;
        for (int i = 0; i < COST_PILOT_SPP; i++)
            (void)xs_render_sample(p->w, px, py, i, 0, &st);
        b = *xs_work_here();
        xs_work_diff(&b, &a, &d);
        xs_cost_terms_t t = terms_of(&d, COST_PILOT_SPP);
        t.ray_lights = p->ray_lights;
        float c = (float)xs_cost_sample_ns(&t);
        for (int y = by * COST_PILOT_STRIDE; y < (by + 1) * COST_PILOT_STRIDE && y < p->height; y++)
            for (int x = bx * COST_PILOT_STRIDE; x < (bx + 1) * COST_PILOT_STRIDE && x < p->width;
                 x++) {
                size_t i = (size_t)y * (size_t)p->width + (size_t)x;
                p->cost[i] = c;
                if (p->term[0]) {
                    p->term[0][i] = (float)t.isect;
                    p->term[1][i] = (float)t.occl;
                    p->term[2][i] = (float)t.dda;
                    p->term[3][i] = (float)t.density_ns;
                }
            }
    }
}

static int channel(xs_image_t *m, const char *name, float **data, xs_error_t *err)
{
    int c = xs_image_channel(m, name);
    if (c < 0)
        c = xs_image_add_channel(m, name);
    if (c < 0)
        return xs_error_set(err, XS_ENOMEM, NULL, "cannot add channel %s", name);
    *data = m->data[c];
    return 0;
}

/* Mean work of one light path, from COST_LT_PILOT paths (those of share 0 of a frame of
 * 4 x COST_LT_PILOT paths: indices 0..COST_LT_PILOT-1). The light tracer runs its own
 * threads, whose counters reach us when they exit. */
static int light_pilot(const xs_world_t *w, int threads, xs_cost_terms_t *t, xs_error_t *err)
{
    *t = (xs_cost_terms_t){0};
    if (!w->lt.on)
        return 0;
    xs_work_t a, b, d;
    xs_work_exited(&a);
    xs_image_t *img = NULL;
    xs_lt_stats_t ls = {0};
    int rc =
        xs_lt_trace_share(w, 0, (uint64_t)COST_LT_PILOT * XS_LT_SHARES, threads, &img, &ls, err);
    xs_image_free(img);
    if (rc)
        return rc;
    xs_work_exited(&b);
    xs_work_diff(&b, &a, &d);
    *t = terms_of(&d, ls.paths ? (double)ls.paths : 1.0);
    return 0;
}

int xs_cost_measure(const xs_world_t *w, xs_image_t *maps, int threads, bool terms, xs_error_t *err)
{
    pilot_t p = {.w = w, .width = maps->width, .height = maps->height, .ray_lights = ray_lights(w)};
    int rc = channel(maps, "xs.cost", &p.cost, err);
    static const char *const names[4] = {"xs.cost.isect", "xs.cost.occl", "xs.cost.dda",
                                         "xs.cost.density_ns"};
    for (int k = 0; terms && !rc && k < 4; k++)
        rc = channel(maps, names[k], &p.term[k], err);
    if (rc)
        return rc;
    xs_parallel_rows((maps->height + COST_PILOT_STRIDE - 1) / COST_PILOT_STRIDE, threads, block_row,
                     &p);

    xs_cost_terms_t lt;
    if ((rc = light_pilot(w, threads, &lt, err)))
        return rc;
    double rate = 0;
    if (w->lt.on)
        rate = w->scene->integrator.light_paths * fmin(1.0, w->lt.glossy_share / XS_LT_FULL_SHARE);
    xs_image_set_attr_int(maps, "xs.cost_model", XS_COST_MODEL);
    xs_image_set_attr_double(maps, "xs.cost_pixel_ns", xs_cost_pixel_ns());
    xs_image_set_attr_double(maps, "xs.cost_light_path_ns",
                             w->lt.on ? xs_cost_light_path_ns(&lt) : 0.0);
    xs_image_set_attr_double(maps, "xs.cost_light_share_ns",
                             w->lt.on ? xs_cost_light_share_ns(maps->width, maps->height) : 0.0);
    xs_image_set_attr_double(maps, "xs.light_rate", rate);
    xs_image_set_attr_double(maps, "xs.light_min_paths", w->lt.on ? XS_LT_MIN_PATHS : 0.0);
    if (terms) {
        xs_image_set_attr_double(maps, "xs.cost.lt_isect", lt.isect);
        xs_image_set_attr_double(maps, "xs.cost.lt_occl", lt.occl);
        xs_image_set_attr_double(maps, "xs.cost.lt_dda", lt.dda);
        xs_image_set_attr_double(maps, "xs.cost.lt_density_ns", lt.density_ns);
        xs_image_set_attr_int(maps, "xs.cost.ray_lights", ray_lights(w));
    }
    return 0;
}
