/*
 * Maps to tiles in the thread pool (see tiling.h). The spp computation mirrors
 * worker/tile.c's context set-up, so the sample counts stored for each tile are the ones the
 * worker will report.
 */
#include "tiling.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../proto/exr.h"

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
    const float *ccost = NULL;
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
        int cc = xs_image_channel(maps, "xs.cost"), cv = xs_image_channel(maps, "xs.var");
        if (maps->width != W || maps->height != H || maps->x0 || maps->y0 || maps->x1 != W ||
            maps->y1 != H || cx < 0 || cs < 0 ||
            (s->mode == XS_MODE_XS_ADAPTIVE && cv < 0)) {
            j->rc = XS_EBAD_FILE;
            snprintf(j->error, sizeof j->error,
                     "tiling: %.400s is not a full %dx%d map with the channels this mode needs",
                     path, W, H);
            goto done;
        }
        const xs_image_attr_t *pa = xs_image_get_attr(maps, "xs.pilot_spp");
        xs_spp_map_mode(s, maps->data[cx], maps->data[cs], cv >= 0 ? maps->data[cv] : NULL,
                        pa && pa->type == XS_ATTR_INT ? (int)pa->i : -1, W, H, XS, spp);
        if (cc >= 0)
            ccost = maps->data[cc];
    }
    for (size_t i = 0; i < n; i++)
        cost[i] = (float)spp[i] * (ccost ? ccost[i] : 1.0f);
    if ((j->rc = xs_tiler_split(cost, W, H, j->o.k, XS_TILER_MIN_SIZE, &j->tiles, &j->n,
                                &err))) {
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
