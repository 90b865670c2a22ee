/*
 * `xsworker render SCENE -o OUT.exr [...]`: parse the flags, load the scene, render the
 * frame or one --tile of it, write the EXR (and optionally a PNG preview).
 *
 * Usage errors and bad scenes exit 2 with a message naming the flag or field; a render that
 * fails after the input was accepted exits 1.
 */
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "proto/exr.h"
#include "proto/png.h"
#include "worker/cli.h"
#include "worker/cli_util.h"
#include "worker/render.h"
#include "worker/tile.h"

typedef struct render_args {
    const char *scene, *out, *png, *maps, *mode, *op, *root;
    int max_spp, min_spp, threads;
    double wx, ws, exposure, spp_gamma;
    bool have_tile;
    int tile[4];
    bool quiet;
} render_args_t;

static const char render_notes[] =
    "The light-tracing shares whose anchors a --tile holds go beside OUT as OUT.light-S.exr\n"
    "(the frame is the tiles pasted plus the four shares added in order, as xsd's stitcher\n"
    "does).\n";

/* 0, XS_ARGS_HELP after printing the help, or -1 after printing the error. */
static int parse_render_args(int argc, char **argv, render_args_t *a)
{
    *a = (render_args_t){.mode = "xs",
                         .op = "add",
                         .max_spp = 16,
                         .min_spp = 1,
                         .wx = 0.5,
                         .ws = 0.5,
                         .spp_gamma = 1.0};
    const char *weights = NULL, *spp_gamma = NULL, *exposure = NULL, *tile = NULL;
    const xs_args_opt_t opts[] = {
        {"--output", "-o", XS_ARGS_STRING, &a->out, 0, 0, "OUT.exr", "the image (required)"},
        {"--mode", NULL, XS_ARGS_STRING, &a->mode, 0, 0, "M", "gold|xs|x|s|xs-adaptive (xs)"},
        {"--max-spp", NULL, XS_ARGS_INT, &a->max_spp, 1, 65535, "N", "samples per pixel (16)"},
        {"--min-spp", NULL, XS_ARGS_INT, &a->min_spp, 0, 65535, "N", "least samples (1)"},
        {"--weights", NULL, XS_ARGS_STRING, &weights, 0, 0, "WX,WS", "XS weights (0.5,0.5)"},
        {"--op", NULL, XS_ARGS_STRING, &a->op, 0, 0, "add|mul", "XS operator (add)"},
        {"--spp-gamma", NULL, XS_ARGS_STRING, &spp_gamma, 0, 0, "G",
         "spp = ceil(max_spp * XS^G) (1, the paper's linear rule)"},
        {"--maps", NULL, XS_ARGS_STRING, &a->maps, 0, 0, "MAPS.exr", "a prepass to reuse"},
        {"--tile", NULL, XS_ARGS_STRING, &tile, 0, 0, "X0,Y0,X1,Y1",
         "render the camera paths of this rectangle only"},
        {"--threads", NULL, XS_ARGS_INT, &a->threads, 1, 1024, "N", "threads (all cores)"},
        {"--png", NULL, XS_ARGS_STRING, &a->png, 0, 0, "P", "also a PNG preview"},
        {"--exposure", NULL, XS_ARGS_STRING, &exposure, 0, 0, "E",
         "the preview shows 2^E times the linear image (0)"},
        {"--scene-root", NULL, XS_ARGS_STRING, &a->root, 0, 0, "DIR",
         "folder asset files must stay inside (the scene's)"},
        {"--quiet", "-q", XS_ARGS_BOOL, &a->quiet, 0, 0, NULL, "no progress or timings"},
        {0},
    };
    const xs_args_spec_t spec = {.prog = "xsworker render",
                                 .synopsis = "SCENE -o OUT.exr [OPTION]...",
                                 .opts = opts,
                                 .notes = render_notes,
                                 .max_pos = -1};
    int rc = xs_cli_args_one(&spec, argc, argv, "scene", &a->scene);
    if (rc)
        return rc;

    xs_error_t err = {0};
    double w[2];
    if (weights && (xs_args_doubles("--weights", weights, w, 2, &err) || w[0] < 0 || w[1] < 0))
        return xs_cli_fail("render: --weights: must be two finite numbers >= 0 as WX,WS, got "
                           "\"%s\"",
                           weights);
    if (weights)
        a->wx = w[0], a->ws = w[1];
    if (spp_gamma && (xs_args_doubles("--spp-gamma", spp_gamma, &a->spp_gamma, 1, &err) ||
                      !(a->spp_gamma > 0) || a->spp_gamma > 16))
        return xs_cli_fail("render: --spp-gamma: must be a number in (0, 16], got \"%s\"",
                           spp_gamma);
    if (exposure && xs_args_doubles("--exposure", exposure, &a->exposure, 1, &err))
        return xs_cli_fail("render: %s", err.message);
    if (tile && xs_args_ints("--tile", tile, a->tile, 4, -1000000000L, 1000000000L, &err))
        return xs_cli_fail("render: --tile: must be four integers X0,Y0,X1,Y1, got \"%s\"", tile);
    a->have_tile = tile != NULL;
    if (!a->scene)
        return xs_cli_fail("render: no scene given (see xsworker render --help)");
    if (!a->out)
        return xs_cli_fail("render: no output given: -o OUT.exr");
    if (a->min_spp > a->max_spp)
        return xs_cli_fail("render: --min-spp %d is larger than --max-spp %d", a->min_spp,
                           a->max_spp);
    if (xs_op_parse(a->op) < 0)
        return xs_cli_fail("render: --op: must be add or mul, got \"%s\"", a->op);
    if (xs_mode_parse(a->mode) < 0) {
        char list[128];
        xs_vocab_join(list, sizeof list, xs_mode_names, ", ");
        return xs_cli_fail("render: --mode: must be one of %s, got \"%s\"", list, a->mode);
    }
    return 0;
}

int xs_cli_render(int argc, char **argv)
{
    render_args_t a;
    int parsed = parse_render_args(argc, argv, &a);
    if (parsed)
        return parsed == XS_ARGS_HELP ? XS_EXIT_OK : XS_EXIT_USAGE;
    xs_mode_t mode = (xs_mode_t)xs_mode_parse(a.mode);
    if (mode == XS_MODE_GOLD && a.maps)
        return xs_cli_fail("render: --maps is for the selective modes; gold needs no prepass"),
               XS_EXIT_USAGE;

    xs_error_t err = {0};
    xs_scene_t *scene = NULL;
    if (xs_scene_load_file(a.scene, a.root, &scene, &err))
        return xs_cli_fail("%s: %s", a.scene, err.message), XS_EXIT_USAGE;
    int W = scene->film.width, H = scene->film.height;
    int x0 = 0, y0 = 0, x1 = W, y1 = H;
    if (a.have_tile) {
        x0 = a.tile[0], y0 = a.tile[1], x1 = a.tile[2], y1 = a.tile[3];
        if (x0 < 0 || y0 < 0 || x1 > W || y1 > H || x0 >= x1 || y0 >= y1) {
            xs_cli_fail("render: --tile %d,%d,%d,%d is not a non-empty rectangle inside the "
                        "%dx%d film",
                        x0, y0, x1, y1, W, H);
            xs_scene_free(scene);
            return XS_EXIT_USAGE;
        }
    }

    int rc = XS_EXIT_FAILED;
    xs_world_t *world = NULL;
    xs_image_t *img = NULL, *maps = NULL, *shares[XS_LT_SHARES] = {0};
    xs_tile_ctx_t ctx = {0};
    int code = xs_world_new(scene, NULL, &world, &err);
    if (code) {
        xs_cli_fail("%s: %s", a.scene, err.message);
        rc = xs_cli_is_input_error(code) ? XS_EXIT_USAGE : XS_EXIT_FAILED;
        goto done;
    }
    xs_cli_warn_world(world);
    if (a.maps && (code = xs_exr_read(a.maps, &maps, &err))) {
        xs_cli_fail("--maps: %s", err.message);
        rc = XS_EXIT_USAGE;
        goto done;
    }
    xs_sampling_t smp = {.mode = mode,
                         .max_spp = a.max_spp,
                         .min_spp = a.min_spp,
                         .wx = a.wx,
                         .ws = a.ws,
                         .op = (xs_op_t)xs_op_parse(a.op),
                         .spp_gamma = a.spp_gamma};
    code = xs_tile_ctx_init(&ctx, world, &smp, maps, !a.have_tile, a.threads, &err);
    maps = NULL; /* owned by ctx now, even on failure */
    if (code) {
        xs_cli_fail("%s", err.message);
        rc = xs_cli_is_input_error(code) || code == XS_ECONFLICT ? XS_EXIT_USAGE : XS_EXIT_FAILED;
        goto done;
    }
    xs_render_stats_t st = {0};
    if (xs_tile_render(&ctx, x0, y0, x1, y1, !a.quiet && isatty(2), &img, shares, &st, &err)) {
        xs_cli_fail("render: %s", err.message);
        goto done;
    }
    if (xs_tile_write_shares(a.out, shares, &err) || xs_exr_write(a.out, img, &err)) {
        xs_cli_fail("%s", err.message);
        goto done;
    }
    if (a.png && xs_png_write_preview(a.png, img, 0, 1, 2, a.exposure, &err)) {
        xs_cli_fail("%s", err.message);
        goto done;
    }
    if (!a.quiet && ctx.maps && !a.maps) {
        /* The prepass (and pilot) ran in this process, before the render loop. */
        const xs_image_attr_t *pt = xs_image_get_attr(ctx.maps, "xs.prepass_seconds");
        const xs_image_attr_t *pp = xs_image_get_attr(ctx.maps, "xs.pilot_seconds");
        fprintf(stderr, "xsworker: prepass %.3f s, pilot %.3f s (in process)\n",
                pt && pt->type == XS_ATTR_DOUBLE ? pt->d : 0.0,
                pp && pp->type == XS_ATTR_DOUBLE ? pp->d : 0.0);
    }
    if (!a.quiet && ctx.lt_paths) {
        const xs_image_attr_t *lt = xs_image_get_attr(img, "xs.light_seconds");
        fprintf(stderr, "xsworker: light tracing: %" PRIu64 " paths, %.2f s%s\n", ctx.lt_paths,
                lt && lt->type == XS_ATTR_DOUBLE ? lt->d : 0.0,
                a.have_tile ? " (the shares this tile carries, beside -o)" : "");
    }
    if (!a.quiet)
        fprintf(stderr,
                "xsworker: %dx%d px, %" PRIu64 " samples in %.2f s on %d threads "
                "(%.2f Msamples/s)\n",
                x1 - x0, y1 - y0, st.samples, st.seconds, st.threads,
                st.seconds > 0 ? st.samples / st.seconds * 1e-6 : 0.0);
    if (st.nonfinite)
        fprintf(stderr, "xsworker: warning: %" PRIu64 " non-finite samples were dropped\n",
                st.nonfinite);
    rc = XS_EXIT_OK;
done:
    for (int k = 0; k < XS_LT_SHARES; k++)
        xs_image_free(shares[k]);
    xs_tile_ctx_close(&ctx);
    xs_image_free(maps);
    xs_image_free(img);
    xs_world_free(world);
    xs_scene_free(scene);
    return rc;
}
