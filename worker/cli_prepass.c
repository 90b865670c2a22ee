/*
 * `xsworker prepass SCENE -o MAPS.exr [--reuse-depth OLD_MAPS.exr] [--png-dir DIR]
 *  [--threads N] [--pilot-spp N] [--cost-terms] [--scene-root DIR] [--quiet]`: the XS-map prepass of a scene, written as one EXR
 * (channels in prepass.h), optionally each map as a PNG in DIR (greyscale for X, heat maps for
 * S, XS and the conspicuity maps, tone-mapped colour for the snapshot and the estimate).
 * --cost-terms adds the cost pilot's raw counts (cost.h), for fitting the cost model.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "../proto/exr.h"
#include "../proto/png.h"
#include "cli.h"
#include "cli_util.h"
#include "cost.h"
#include "prepass.h"

static int write_pngs(const char *dir, const xs_image_t *m, xs_error_t *err)
{
    if (mkdir(dir, 0777) && errno != EEXIST)
        return xs_error_set(err, -errno, "--png-dir", "cannot create %s: %s", dir,
                            strerror(errno));
    char path[4096];
    int rc;
    struct {
        const char *channel, *file;
        int heat;
    } maps[] = {{XS_CH_X, "x.png", 0},  {XS_CH_S, "s.png", 1},  {XS_CH_XS, "xs.png", 1},
                {XS_CH_I, "i.png", 1},  {XS_CH_C, "c.png", 1},  {XS_CH_O, "o.png", 1},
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
    for (int i = 0; i < argc; i++) {
        const char *arg = argv[i], *val = i + 1 < argc ? argv[i + 1] : NULL;
        bool takes = !strcmp(arg, "-o") || !strcmp(arg, "--reuse-depth") ||
                     !strcmp(arg, "--scene-root") ||
                     !strcmp(arg, "--png-dir") || !strcmp(arg, "--threads") ||
                     !strcmp(arg, "--pilot-spp");
        if (takes && !val)
            return xs_cli_fail("prepass: %s needs a value", arg), XS_EXIT_USAGE;
        if (!strcmp(arg, "-o"))
            out = argv[++i];
        else if (!strcmp(arg, "--reuse-depth"))
            reuse_path = argv[++i];
        else if (!strcmp(arg, "--png-dir"))
            png_dir = argv[++i];
        else if (!strcmp(arg, "--scene-root"))
            root = argv[++i];
        else if (!strcmp(arg, "--threads")) {
            if (xs_cli_int(argv[++i], 1, 1024, &threads))
                return xs_cli_fail("prepass: --threads must be an integer in 1..1024"),
                       XS_EXIT_USAGE;
        } else if (!strcmp(arg, "--pilot-spp")) {
            if (xs_cli_int(argv[++i], 2, 65535, &pilot))
                return xs_cli_fail("prepass: --pilot-spp must be an integer in 2..65535"),
                       XS_EXIT_USAGE;
        } else if (!strcmp(arg, "--cost-terms"))
            cost_terms = true;
        else if (!strcmp(arg, "--quiet") || !strcmp(arg, "-q"))
            quiet = true;
        else if (!strcmp(arg, "-h") || !strcmp(arg, "--help")) {
            printf("usage: xsworker prepass SCENE -o MAPS.exr [--reuse-depth OLD_MAPS.exr]\n"
                   "         [--png-dir DIR] [--threads N] [--pilot-spp N] [--cost-terms]\n"
                   "         [--scene-root DIR] [--quiet]\n");
            return XS_EXIT_OK;
        } else if (arg[0] == '-' && arg[1])
            return xs_cli_fail("prepass: unknown option %s (see xsworker prepass --help)", arg),
                   XS_EXIT_USAGE;
        else if (!scene_path)
            scene_path = arg;
        else
            return xs_cli_fail("prepass: more than one scene given"), XS_EXIT_USAGE;
    }
    if (!scene_path)
        return xs_cli_fail("prepass: no scene given (see xsworker prepass --help)"),
               XS_EXIT_USAGE;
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
