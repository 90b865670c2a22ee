/*
 * Tile rendering shared by `xsworker render` and `xsworker serve` (see tile.h).
 */
#include "worker/tile.h"

#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/exr.h"
#include "proto/tilesum.h"
#include "proto/xsmap.h"
#include "worker/prepass.h"

static int check_maps(const xs_tile_ctx_t *ctx, xs_error_t *err)
{
    int rc = xs_prepass_check(ctx->world->scene, ctx->maps, err);
    if (rc)
        return rc;
    const char *need[] = {XS_CH_X, XS_CH_S};
    for (size_t i = 0; i < 2; i++)
        if (xs_image_channel(ctx->maps, need[i]) < 0)
            return xs_error_set(err, XS_ECONFLICT, "maps", "the maps lack the %s channel", need[i]);
    return 0;
}

int xs_tile_ctx_init(xs_tile_ctx_t *ctx, const xs_world_t *world, const xs_sampling_t *s,
                     xs_image_t *maps, bool whole_frame, int threads, xs_error_t *err)
{
    memset(ctx, 0, sizeof *ctx);
    ctx->world = world;
    ctx->sampling = *s;
    ctx->maps = maps;
    ctx->threads = threads;
    const xs_scene_t *sc = world->scene;
    int W = sc->film.width, H = sc->film.height;
    size_t n = (size_t)W * H;
    int rc;
    if (s->mode != XS_MODE_GOLD) {
        if (ctx->maps) {
            if ((rc = check_maps(ctx, err)))
                goto fail;
        } else if ((rc = xs_prepass_run(world, NULL, threads, &ctx->maps, NULL, err))) {
            goto fail;
        }
        if (s->mode == XS_MODE_XS_ADAPTIVE && xs_image_channel(ctx->maps, XS_CH_VAR) < 0) {
            if (!whole_frame) {
                rc = xs_error_set(err, XS_ECONFLICT, "maps",
                                  "--mode xs-adaptive with --tile needs maps with the pilot "
                                  "variance: run xsworker prepass --pilot-spp N first");
                goto fail;
            }
            int n0 = s->min_spp > 2 ? s->min_spp : 2;
            if (n0 > s->max_spp)
                n0 = s->max_spp;
            if ((rc = xs_prepass_pilot(world, ctx->maps, n0, threads, err)))
                goto fail;
        }
    }
    ctx->spp = malloc(n * sizeof *ctx->spp);
    ctx->XS = malloc(n * sizeof *ctx->XS);
    if (!ctx->spp || !ctx->XS) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory for the spp map");
        goto fail;
    }
    const float *X = ctx->maps ? ctx->maps->data[xs_image_channel(ctx->maps, XS_CH_X)] : NULL;
    const float *S = ctx->maps ? ctx->maps->data[xs_image_channel(ctx->maps, XS_CH_S)] : NULL;
    const float *V = NULL;
    int pilot_spp = -1;
    if (s->mode == XS_MODE_XS_ADAPTIVE) {
        const xs_image_attr_t *pa = xs_image_get_attr(ctx->maps, "xs.pilot_spp");
        pilot_spp = pa && pa->type == XS_ATTR_INT ? (int)pa->i : -1;
        V = ctx->maps->data[xs_image_channel(ctx->maps, XS_CH_VAR)];
    }
    xs_spp_map_mode(s, X, S, V, pilot_spp, W, H, ctx->XS, ctx->spp);
    uint64_t samples = 0;
    for (size_t i = 0; i < n; i++)
        samples += ctx->spp[i];
    ctx->lt_paths = xs_lt_paths(world, samples);
    return 0;
fail:
    xs_tile_ctx_close(ctx);
    return rc;
}

void xs_tile_ctx_close(xs_tile_ctx_t *ctx)
{
    free(ctx->spp);
    free(ctx->XS);
    xs_image_free(ctx->maps);
    memset(ctx, 0, sizeof *ctx);
}

/* The light-tracing shares the rectangle carries (lighttrace.h): a whole frame gets them
 * added, a smaller tile hands them to the caller. */
static int light_shares(const xs_tile_ctx_t *ctx, xs_image_t *img, xs_image_t **shares,
                        xs_render_stats_t *st, xs_error_t *err)
{
    const xs_world_t *w = ctx->world;
    int W = w->camera.width, H = w->camera.height;
    bool whole = img->x0 == 0 && img->y0 == 0 && img->x1 == W && img->y1 == H;
    xs_image_t *mine[XS_LT_SHARES];
    xs_lt_stats_t ls = {0};
    int rc = xs_lt_trace_rect(w, img->x0, img->y0, img->x1, img->y1, ctx->lt_paths, ctx->threads,
                              mine, &ls, err);
    if (!rc && whole)
        rc = xs_lightsum_add(img, mine, XS_LT_SHARES, err);
    for (int k = 0; k < XS_LT_SHARES; k++) {
        if (!rc && !whole && shares) {
            shares[k] = mine[k];
            continue;
        }
        xs_image_free(mine[k]);
    }
    st->rays += ls.rays;
    st->nonfinite += ls.dropped;
    st->seconds += ls.seconds;
    xs_image_set_attr_int(img, "xs.light_paths", (int64_t)ctx->lt_paths);
    xs_image_set_attr_double(img, "xs.light_seconds", ls.seconds);
    if (whole) /* a one-tile job's tile: nothing is left for the stitcher to add */
        xs_image_set_attr_int(img, "xs.light_added", 1);
    return rc;
}

int xs_tile_render(const xs_tile_ctx_t *ctx, int x0, int y0, int x1, int y1, bool progress,
                   xs_image_t **out, xs_image_t *shares[XS_LT_SHARES], xs_render_stats_t *stats,
                   xs_error_t *err)
{
    *out = NULL;
    if (shares)
        for (int k = 0; k < XS_LT_SHARES; k++)
            shares[k] = NULL;
    const xs_scene_t *sc = ctx->world->scene;
    const xs_sampling_t *s = &ctx->sampling;
    int W = sc->film.width, H = sc->film.height;
    if (x0 < 0 || y0 < 0 || x1 > W || y1 > H || x0 >= x1 || y0 >= y1)
        return xs_error_set(err, XS_EINVALID_FIELD, "tile",
                            "%d,%d,%d,%d is not a non-empty rectangle inside the %dx%d film", x0,
                            y0, x1, y1, W, H);
    xs_image_t *img = NULL;
    int rc = xs_image_new(W, H, x0, y0, x1, y1, &img);
    if (rc)
        return xs_error_set(err, rc, NULL, "cannot allocate a %dx%d tile", x1 - x0, y1 - y0);
    const char *channels[] = {"R", "G", "B", "spp", "depth", XS_CH_X, XS_CH_S, XS_CH_XS};
    int n_channels = s->mode == XS_MODE_GOLD ? 5 : 8;
    for (int i = 0; i < n_channels; i++)
        if (xs_image_add_channel(img, channels[i]) < 0) {
            xs_image_free(img);
            return xs_error_set(err, XS_ENOMEM, NULL, "cannot add channel %s", channels[i]);
        }
    xs_render_opts_t ro = {.x0 = x0,
                           .y0 = y0,
                           .x1 = x1,
                           .y1 = y1,
                           .threads = ctx->threads,
                           .spp = s->max_spp,
                           .spp_map = ctx->spp,
                           .progress = progress,
                           .camera_only = true};
    if (s->mode == XS_MODE_XS_ADAPTIVE) {
        /* Continue from the pilot's samples rather than tracing them again (prepass.h). */
        const char *pn[3] = {XS_CH_PILOT_R, XS_CH_PILOT_G, XS_CH_PILOT_B};
        const xs_image_attr_t *pa = xs_image_get_attr(ctx->maps, "xs.pilot_spp");
        int c[3] = {xs_image_channel(ctx->maps, pn[0]), xs_image_channel(ctx->maps, pn[1]),
                    xs_image_channel(ctx->maps, pn[2])};
        if (pa && pa->type == XS_ATTR_INT && pa->i > 0 && c[0] >= 0 && c[1] >= 0 && c[2] >= 0) {
            for (int k = 0; k < 3; k++)
                ro.prefix[k] = ctx->maps->data[c[k]];
            ro.prefix_n = (int)pa->i;
        }
    }
    xs_render_stats_t st = {0};
    if ((rc = xs_render(ctx->world, &ro, img, &st, err))) {
        xs_image_free(img);
        return rc;
    }
    if (ctx->lt_paths && (rc = light_shares(ctx, img, shares, &st, err))) {
        xs_image_free(img);
        return rc;
    }
    if (ctx->maps) {
        const char *aov[] = {XS_CH_X, XS_CH_S};
        for (int k = 0; k < 2; k++) {
            int cs = xs_image_channel(ctx->maps, aov[k]), cd = xs_image_channel(img, aov[k]);
            for (int y = y0; y < y1; y++)
                for (int x = x0; x < x1; x++)
                    *xs_image_at(img, cd, x, y) = *xs_image_at(ctx->maps, cs, x, y);
        }
        int cd = xs_image_channel(img, XS_CH_XS);
        for (int y = y0; y < y1; y++)
            for (int x = x0; x < x1; x++)
                *xs_image_at(img, cd, x, y) = ctx->XS[(size_t)y * W + x];
    }
    char buf[64];
    snprintf(buf, sizeof buf, "%016" PRIx64, xs_scene_hash(sc));
    xs_image_set_attr_string(img, "xs.scene_hash", buf);
    xs_image_set_attr_string(img, "xs.mode", xs_mode_name(s->mode));
    xs_image_set_attr_string(img, "xs.estimator", xs_estimator_name(sc->integrator.estimator));
    xs_image_set_attr_int(img, "xs.max_spp", s->max_spp);
    xs_image_set_attr_int(img, "xs.min_spp", s->min_spp);
    if (s->mode != XS_MODE_GOLD) {
        double wx, ws;
        xs_sampling_weights(s, &wx, &ws);
        snprintf(buf, sizeof buf, "%g,%g", wx, ws);
        xs_image_set_attr_string(img, "xs.weights", buf);
        xs_image_set_attr_string(img, "xs.op", xs_op_name(s->op));
        if (s->spp_gamma > 0 && s->spp_gamma != 1.0)
            xs_image_set_attr_double(img, "xs.spp_gamma", s->spp_gamma);
    }
    xs_image_set_attr_int(img, "xs.samples", (int64_t)st.samples);
    xs_image_set_attr_double(img, "xs.render_seconds", st.seconds);
    xs_image_set_attr_int(img, "xs.nonfinite_samples", (int64_t)st.nonfinite);
    /* Opt-in regularisation is biased: a render made with it says so. */
    const xs_integrator_t *in = &sc->integrator;
    if (in->sample_clamp_direct > 0)
        xs_image_set_attr_double(img, "xs.sample_clamp_direct", in->sample_clamp_direct);
    if (in->sample_clamp_indirect > 0)
        xs_image_set_attr_double(img, "xs.sample_clamp_indirect", in->sample_clamp_indirect);
    if (in->filter_glossy > 0)
        xs_image_set_attr_double(img, "xs.filter_glossy", in->filter_glossy);
    const char *warning = xs_geom_warning(ctx->world->geom);
    if (warning)
        xs_image_set_attr_string(img, "xs.warning", warning);
    if (stats)
        *stats = st;
    *out = img;
    return 0;
}

int xs_tile_write_shares(const char *tile_path, xs_image_t *const shares[XS_LT_SHARES],
                         xs_error_t *err)
{
    for (int k = 0; k < XS_LT_SHARES; k++) {
        if (!shares[k])
            continue;
        char path[4200];
        if (xs_lightsum_share_path(path, sizeof path, tile_path, k))
            return xs_error_set(err, XS_EINVALID_FIELD, NULL, "path too long: %s", tile_path);
        int rc = xs_exr_write(path, shares[k], err);
        if (!rc)
            rc = xs_tilesum_write(path, err);
        if (rc)
            return rc;
    }
    return 0;
}
