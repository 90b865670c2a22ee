/*
 * `xsworker prepass SCENE -o MAPS.exr [--reuse-depth OLD_MAPS.exr] [--png-dir DIR]
 *  [--threads N] [--pilot-spp N] [--cost-terms] [--scene-root DIR] [--quiet]`: the XS-map prepass
 * of a scene, written as one EXR (channels in prepass.h), optionally each map as a PNG in DIR
 * (greyscale for X, heat maps for S, XS and the conspicuity maps, tone-mapped colour for the
 * snapshot and the estimate).
 * --cost-terms adds the cost pilot's raw counts (cost.h), for fitting the cost model.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "proto/exr.h"
#include "proto/png.h"
#include "worker/cli.h"
#include "worker/cli_util.h"
#include "worker/cost.h"
#include "worker/prepass.h"

static int write_pngs(const char *dir, const xs_image_t *m, xs_error_t *err)
{
    if (mkdir(dir, 0777) && errno != EEXIST)
        return xs_error_set(err, -errno, "--png-dir", "cannot create %s: %s", dir, strerror(errno));
    char path[4096];
    int rc;
    struct {
        const char *channel, *file;
        int heat;
    } maps[] = {{XS_CH_X, "x.png", 0},         {XS_CH_S, "s.png", 1},      {XS_CH_XS, "xs.png", 1},
                {XS_CH_I, "i.png", 1},         {XS_CH_C, "c.png", 1},      {XS_CH_O, "o.png", 1},
                {XS_CH_DEPTH, "depth.png", 0}, {XS_CH_COST, "cost.png", 1}};
    for (size_t i = 0; i < sizeof maps / sizeof *maps; i++) {
        int c = xs_image_channel(m, maps[i].channel);
        if (c < 0)
            continue;
        snprintf(path, sizeof path, "%s/%s", dir, maps[i].file);
        double maxv = 1.0;
        if (!strcmp(maps[i].channel, XS_CH_DEPTH) || !strcmp(maps[i].channel, XS_CH_COST)) {
            maxv = 0; /* the channel's finite maximum */
            for (size_t k = 0; k < xs_image_pixels(m); k++)
                if (isfinite(m->data[c][k]) && m->data[c][k] > maxv)
                    maxv = m->data[c][k];
        }
        rc = maps[i].heat ? xs_png_write_heat(path, m, c, maxv, err)
                          : xs_png_write_grey(path, m, c, maxv, err);
        if (rc)
            return rc;
    }
    const char *rgb[][4] = {{"snapshot.R", "snapshot.G", "snapshot.B", "snapshot.png"},
                            {"estimate.R", "estimate.G", "estimate.B", "estimate.png"}};
    for (int i = 0; i < 2; i++) {
        snprintf(path, sizeof path, "%s/%s", dir, rgb[i][3]);
        rc = xs_png_write_preview(path, m, xs_image_channel(m, rgb[i][0]),
                                  xs_image_channel(m, rgb[i][1]), xs_image_channel(m, rgb[i][2]),
                                  0.0, err);
        if (rc)
            return rc;
    }
    return 0;
}

int xs_cli_prepass(int argc, char **argv)
{
    const char *scene_path = NULL, *out = NULL, *reuse_path = NULL, *png_dir = NULL;
    const char *root = NULL;
    int threads = 0, pilot = 0;
    bool quiet = false, cost_terms = false;
    const xs_args_opt_t opts[] = {
        {"--output", "-o", XS_ARGS_STRING, &out, 0, 0, "MAPS.exr", "the maps (required)"},
        {"--reuse-depth", NULL, XS_ARGS_STRING, &reuse_path, 0, 0, "OLD_MAPS.exr",
         "reuse the depth of an earlier prepass of the same geometry and camera"},
        {"--png-dir", NULL, XS_ARGS_STRING, &png_dir, 0, 0, "DIR", "also each map as a PNG"},
        {"--threads", NULL, XS_ARGS_INT, &threads, 1, 1024, "N", "threads (all cores)"},
        {"--pilot-spp", NULL, XS_ARGS_INT, &pilot, 2, 65535, "N",
         "samples of xs-adaptive's pilot pass"},
        {"--scene-root", NULL, XS_ARGS_STRING, &root, 0, 0, "DIR",
         "folder asset files must stay inside (the scene's)"},
        {"--cost-terms", NULL, XS_ARGS_BOOL, &cost_terms, 0, 0, NULL,
         "also the cost pilot's raw work counts (for tests/bench/cost_fit.py)"},
        {"--quiet", "-q", XS_ARGS_BOOL, &quiet, 0, 0, NULL, "no timings"},
        {0},
    };
    const xs_args_spec_t spec = {.prog = "xsworker prepass",
                                 .synopsis = "SCENE -o MAPS.exr [OPTION]...",
                                 .opts = opts,
                                 .max_pos = -1};
    int parsed = xs_cli_args_one(&spec, argc, argv, "scene", &scene_path);
    if (parsed)
        return parsed == XS_ARGS_HELP ? XS_EXIT_OK : XS_EXIT_USAGE;
    if (!scene_path)
        return xs_cli_fail("prepass: no scene given (see xsworker prepass --help)"), XS_EXIT_USAGE;
    if (!out)
        return xs_cli_fail("prepass: no output given: -o MAPS.exr"), XS_EXIT_USAGE;

    xs_error_t err = {0};
    xs_scene_t *scene = NULL;
    xs_world_t *world = NULL;
    xs_image_t *reuse = NULL, *maps = NULL;
    int rc = XS_EXIT_USAGE;
    if (xs_scene_load_file(scene_path, root, &scene, &err)) {
        xs_cli_fail("%s: %s", scene_path, err.message);
        goto done;
    }
    if (reuse_path && xs_exr_read(reuse_path, &reuse, &err)) {
        xs_cli_fail("--reuse-depth: %s", err.message);
        goto done;
    }
    int code = xs_world_new(scene, NULL, &world, &err);
    if (code) {
        xs_cli_fail("%s: %s", scene_path, err.message);
        rc = xs_cli_is_input_error(code) ? XS_EXIT_USAGE : XS_EXIT_FAILED;
        goto done;
    }
    xs_cli_warn_world(world);
    xs_prepass_stats_t st;
    code = xs_prepass_run(world, reuse, threads, &maps, &st, &err);
    if (code) {
        xs_cli_fail("%s%s", code == XS_ECONFLICT ? "--reuse-depth: " : "", err.message);
        rc = code == XS_ECONFLICT ? XS_EXIT_USAGE : XS_EXIT_FAILED;
        goto done;
    }
    rc = XS_EXIT_FAILED;
    if (cost_terms && xs_cost_measure(world, maps, threads, true, &err)) {
        xs_cli_fail("%s", err.message);
        goto done;
    }
    if (pilot && xs_prepass_pilot(world, maps, pilot, threads, &err)) {
        xs_cli_fail("%s", err.message);
        goto done;
    }
    if (xs_exr_write(out, maps, &err) || (png_dir && write_pngs(png_dir, maps, &err))) {
        xs_cli_fail("%s", err.message);
        goto done;
    }
    if (!quiet)
        fprintf(stderr,
                "xsworker: prepass %dx%d in %.3f s: depth+snapshot %.3f s%s, X %.3f s, "
                "cost pilot %.3f s, saliency %.3f s, combine %.3f s; %llu quadrature steps\n",
                scene->film.width, scene->film.height, st.t_total, st.t_snapshot,
                reuse ? " (reused)" : "", st.t_depth_x, st.t_cost, st.t_saliency, st.t_combine,
                (unsigned long long)st.quadrature_steps);
    rc = XS_EXIT_OK;
done:
    xs_image_free(maps);
    xs_image_free(reuse);
    xs_world_free(world);
    xs_scene_free(scene);
    return rc;
}
