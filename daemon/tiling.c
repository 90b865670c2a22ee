/*
 * Maps to tiles in the thread pool (see tiling.h). The spp computation mirrors
 * worker/tile.c's context set-up, so the sample counts stored for each tile are the ones the
 * worker will report.
 */
#include "tiling.h"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../proto/exr.h"
#include "../proto/lightsum.h"

typedef struct job {
    uv_work_t work;
    xs_tiling_opts_t o;
    char *dir;
    xs_tiling_cb cb;
    void *ctx;
    int rc;
    char error[600];
    xs_tile_rect_t *tiles;
    int64_t *samples;
    size_t n;
    int64_t total;
} job_t;

static void clear_tiles(const char *dir)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/tiles", dir);
    DIR *d = opendir(path);
    if (!d)
        return;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.')
            continue;
        char file[4600];
        snprintf(file, sizeof file, "%s/%s", path, e->d_name);
        unlink(file);
    }
    closedir(d);
}

uint64_t xs_tiling_light_paths(double rate, double min_paths, uint64_t samples)
{
    if (!(rate > 0))
        return 0;
    double n = rate * (double)samples;
    double floor_n = fmin((double)samples, min_paths);
    return n >= floor_n ? (uint64_t)llround(n) : (uint64_t)fmax(1.0, floor_n);
}

static double attr_double(const xs_image_t *m, const char *name)
{
    const xs_image_attr_t *a = xs_image_get_attr(m, name);
    return a && a->type == XS_ATTR_DOUBLE ? a->d : 0.0;
}

void xs_tiling_cost(const xs_image_t *maps, const uint16_t *spp, int prefix_n, int width,
                    int height, float *cost, xs_tiling_cost_info_t *info)
{
    size_t n = (size_t)width * (size_t)height;
    xs_tiling_cost_info_t local = {0};
    xs_tiling_cost_info_t *in = info ? info : &local;
    memset(in, 0, sizeof *in);
    int cc = maps ? xs_image_channel(maps, "xs.cost") : -1;
    const float *c = cc >= 0 ? maps->data[cc] : NULL;
    const xs_image_attr_t *ma = maps ? xs_image_get_attr(maps, "xs.cost_model") : NULL;
    in->model = c && ma && ma->type == XS_ATTR_INT ? (int)ma->i : 0;
    double pixel_ns = in->model ? attr_double(maps, "xs.cost_pixel_ns") : 0.0;
    for (size_t i = 0; i < n; i++) {
        int traced = prefix_n > 0 && spp[i] >= prefix_n ? spp[i] - prefix_n : spp[i];
        cost[i] = (float)((double)traced * (c ? c[i] : 1.0f) + pixel_ns);
        in->samples += spp[i];
    }
    if (!in->model)
        return;
    in->light_paths = xs_tiling_light_paths(attr_double(maps, "xs.light_rate"),
                                            attr_double(maps, "xs.light_min_paths"), in->samples);
    double path_ns = attr_double(maps, "xs.cost_light_path_ns");
    double fixed_ns = attr_double(maps, "xs.cost_light_share_ns");
    for (int s = 0; in->light_paths && s < XS_LIGHTSUM_SHARES; s++) {
        /* Share s is paths [n s / 4, n (s + 1) / 4), as worker/lighttrace.c splits them. */
        uint64_t a = in->light_paths * (uint64_t)s / XS_LIGHTSUM_SHARES;
        uint64_t b = in->light_paths * (uint64_t)(s + 1) / XS_LIGHTSUM_SHARES;
        int ax, ay;
        xs_lightsum_anchor(width, height, s, &ax, &ay);
        double share_ns = (double)(b - a) * path_ns + fixed_ns;
        size_t i = (size_t)ay * (size_t)width + (size_t)ax;
        cost[i] = (float)((double)cost[i] + share_ns);
        in->light_ns += share_ns;
    }
}

static void work(uv_work_t *w)
{
    job_t *j = w->data;
    const xs_sampling_t *s = &j->o.sampling;
    int W = j->o.width, H = j->o.height;
    size_t n = (size_t)W * H;
    xs_error_t err = {0};
    xs_image_t *maps = NULL;
    uint16_t *spp = malloc(n * sizeof *spp);
    float *cost = malloc(n * sizeof *cost);
    float *XS = malloc(n * sizeof *XS);
    if (!spp || !cost || !XS) {
        j->rc = XS_ENOMEM;
        snprintf(j->error, sizeof j->error, "tiling: out of memory");
        goto done;
    }
    clear_tiles(j->dir);
    int prefix_n = 0;
    if (s->mode == XS_MODE_GOLD) {
        xs_spp_map(s, NULL, NULL, n, NULL, spp);
    } else {
        char path[4200];
        snprintf(path, sizeof path, "%s/maps.exr", j->dir);
        if ((j->rc = xs_exr_read(path, &maps, &err))) {
            snprintf(j->error, sizeof j->error, "tiling: %s", err.message);
            goto done;
        }
        int cx = xs_image_channel(maps, "xs.X"), cs = xs_image_channel(maps, "xs.S");
        int cv = xs_image_channel(maps, "xs.var");
        if (maps->width != W || maps->height != H || maps->x0 || maps->y0 || maps->x1 != W ||
            maps->y1 != H || cx < 0 || cs < 0 || (s->mode == XS_MODE_XS_ADAPTIVE && cv < 0)) {
            j->rc = XS_EBAD_FILE;
            snprintf(j->error, sizeof j->error,
                     "tiling: %.400s is not a full %dx%d map with the channels this mode needs",
                     path, W, H);
            goto done;
        }
        const xs_image_attr_t *pa = xs_image_get_attr(maps, "xs.pilot_spp");
        int pilot = pa && pa->type == XS_ATTR_INT ? (int)pa->i : -1;
        xs_spp_map_mode(s, maps->data[cx], maps->data[cs], cv >= 0 ? maps->data[cv] : NULL, pilot,
                        W, H, XS, spp);
        /* xs-adaptive renders continue from the pilot's samples (worker/tile.c). */
        if (s->mode == XS_MODE_XS_ADAPTIVE && pilot > 0 &&
            xs_image_channel(maps, "xs.pilot.R") >= 0)
            prefix_n = pilot;
    }
    xs_tiling_cost(maps, spp, prefix_n, W, H, cost, NULL);
    if ((j->rc = xs_tiler_split(cost, W, H, j->o.k, XS_TILER_MIN_SIZE, &j->tiles, &j->n, &err))) {
        snprintf(j->error, sizeof j->error, "tiling: %s", err.message);
        goto done;
    }
    if (!(j->samples = calloc(j->n ? j->n : 1, sizeof *j->samples))) {
        j->rc = XS_ENOMEM;
        goto done;
    }
    for (size_t t = 0; t < j->n; t++) {
        const xs_tile_rect_t *r = &j->tiles[t];
        for (int y = r->y0; y < r->y1; y++)
            for (int x = r->x0; x < r->x1; x++)
                j->samples[t] += spp[(size_t)y * W + x];
        j->total += j->samples[t];
    }
done:
    xs_image_free(maps);
    free(spp);
    free(cost);
    free(XS);
}

static void after(uv_work_t *w, int status)
{
    job_t *j = w->data;
    if (status && !j->rc) {
        j->rc = status;
        snprintf(j->error, sizeof j->error, "tiling: cancelled");
    }
    if (j->rc) {
        free(j->tiles);
        free(j->samples);
        j->cb(j->ctx, j->rc, j->error, NULL, NULL, 0, 0);
    } else {
        j->cb(j->ctx, 0, NULL, j->tiles, j->samples, j->n, j->total);
    }
    free(j->dir);
    free(j);
}

int xs_tiling_start(uv_loop_t *loop, const xs_tiling_opts_t *opts, xs_tiling_cb cb, void *ctx)
{
    job_t *j = calloc(1, sizeof *j);
    if (!j)
        return UV_ENOMEM;
    j->o = *opts;
    j->cb = cb;
    j->ctx = ctx;
    if (!(j->dir = strdup(opts->job_dir))) {
        free(j);
        return UV_ENOMEM;
    }
    j->o.job_dir = j->dir;
    j->work.data = j;
    int rc = uv_queue_work(loop, &j->work, work, after);
    if (rc) {
        free(j->dir);
        free(j);
    }
    return rc;
}
