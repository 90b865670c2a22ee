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

static void render_usage(FILE *f)
{
    fprintf(f,
            "usage: xsworker render SCENE -o OUT.exr [--mode gold|xs|x|s|xs-adaptive]\n"
            "         [--max-spp N] [--min-spp N] [--weights WX,WS] [--op add|mul]\n"
            "         [--spp-gamma G]\n"
            "         [--maps MAPS.exr] [--tile X0,Y0,X1,Y1] [--threads N] [--png P]\n"
            "         [--exposure E] [--scene-root DIR] [--quiet]\n"
            "  --scene-root DIR: folder asset files must stay inside (default: the scene's)\n"
            "  --exposure E: the --png preview shows 2^E times the linear image (default 0)\n"
            "  --spp-gamma G: spp = ceil(max_spp * XS^G) (default 1, the paper's linear rule)\n"
            "  --tile: the camera paths' part of the rectangle; the light-tracing shares whose\n"
            "          anchors it holds go beside OUT as OUT.light-S.exr (the frame is the tiles\n"
            "          pasted plus the four shares added in order, as xsd's stitcher does)\n");
}

static int parse_render_args(int argc, char **argv, render_args_t *a)
{
    *a = (render_args_t){.mode = "xs", .op = "add", .max_spp = 16, .min_spp = 1, .wx = 0.5,
                         .ws = 0.5, .spp_gamma = 1.0};
    for (int i = 0; i < argc; i++) {
        const char *arg = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
#define NEED_VALUE()                                                                           \
    do {                                                                                       \
        if (!val)                                                                              \
            return xs_cli_fail("render: %s needs a value", arg);                               \
        i++;                                                                                   \
    } while (0)
        if (!strcmp(arg, "-o") || !strcmp(arg, "--output")) {
            NEED_VALUE();
            a->out = val;
        } else if (!strcmp(arg, "--png")) {
            NEED_VALUE();
            a->png = val;
        } else if (!strcmp(arg, "--maps")) {
            NEED_VALUE();
            a->maps = val;
        } else if (!strcmp(arg, "--scene-root")) {
            NEED_VALUE();
            a->root = val;
        } else if (!strcmp(arg, "--mode")) {
            NEED_VALUE();
            a->mode = val;
        } else if (!strcmp(arg, "--op")) {
            NEED_VALUE();
            a->op = val;
        } else if (!strcmp(arg, "--max-spp")) {
            NEED_VALUE();
            if (xs_cli_int(val, 1, 65535, &a->max_spp))
                return xs_cli_fail("render: --max-spp must be an integer in 1..65535, got \"%s\"",
                                   val);
        } else if (!strcmp(arg, "--min-spp")) {
            NEED_VALUE();
            if (xs_cli_int(val, 0, 65535, &a->min_spp))
                return xs_cli_fail("render: --min-spp must be an integer in 0..65535, got \"%s\"",
                                   val);
        } else if (!strcmp(arg, "--threads")) {
            NEED_VALUE();
            if (xs_cli_int(val, 1, 1024, &a->threads))
                return xs_cli_fail("render: --threads must be an integer in 1..1024, got \"%s\"",
                                   val);
        } else if (!strcmp(arg, "--weights")) {
            NEED_VALUE();
            double w[2];
            if (xs_cli_doubles(val, w, 2) || w[0] < 0 || w[1] < 0)
                return xs_cli_fail("render: --weights must be two finite numbers >= 0 as WX,WS, "
                                   "got \"%s\"", val);
            a->wx = w[0];
            a->ws = w[1];
        } else if (!strcmp(arg, "--spp-gamma")) {
            NEED_VALUE();
            if (xs_cli_doubles(val, &a->spp_gamma, 1) || !(a->spp_gamma > 0) ||
                a->spp_gamma > 16)
                return xs_cli_fail("render: --spp-gamma must be a number in (0, 16], got \"%s\"",
                                   val);
        } else if (!strcmp(arg, "--exposure")) {
            NEED_VALUE();
            if (xs_cli_doubles(val, &a->exposure, 1))
                return xs_cli_fail("render: --exposure must be a finite number, got \"%s\"", val);
        } else if (!strcmp(arg, "--tile")) {
            NEED_VALUE();
            if (xs_cli_ints(val, a->tile, 4))
                return xs_cli_fail("render: --tile must be four integers X0,Y0,X1,Y1, got \"%s\"",
                                   val);
            a->have_tile = true;
        } else if (!strcmp(arg, "--quiet") || !strcmp(arg, "-q")) {
            a->quiet = true;
        } else if (!strcmp(arg, "-h") || !strcmp(arg, "--help")) {
            render_usage(stdout);
            exit(XS_EXIT_OK);
        } else if (arg[0] == '-' && arg[1]) {
            return xs_cli_fail("render: unknown option %s (see xsworker render --help)", arg);
        } else if (!a->scene) {
            a->scene = arg;
        } else {
            return xs_cli_fail("render: more than one scene given (\"%s\" and \"%s\")", a->scene,
                               arg);
        }
#undef NEED_VALUE
    }
    if (!a->scene)
        return xs_cli_fail("render: no scene given (see xsworker render --help)");
    if (!a->out)
        return xs_cli_fail("render: no output given: -o OUT.exr");
    if (a->min_spp > a->max_spp)
        return xs_cli_fail("render: --min-spp %d is larger than --max-spp %d", a->min_spp,
                           a->max_spp);
    if (xs_op_parse(a->op) < 0)
        return xs_cli_fail("render: --op must be add or mul, got \"%s\"", a->op);
    if (xs_mode_parse(a->mode) < 0) {
        char list[128];
        xs_vocab_join(list, sizeof list, xs_mode_names, ", ");
        return xs_cli_fail("render: --mode must be one of %s, got \"%s\"", list, a->mode);
    }
    return 0;
}

int xs_cli_render(int argc, char **argv)
{
    render_args_t a;
    if (parse_render_args(argc, argv, &a))
        return XS_EXIT_USAGE;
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
                        "%dx%d film", x0, y0, x1, y1, W, H);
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
    xs_sampling_t smp = {.mode = mode, .max_spp = a.max_spp, .min_spp = a.min_spp, .wx = a.wx,
                         .ws = a.ws, .op = (xs_op_t)xs_op_parse(a.op),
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
        fprintf(stderr, "xsworker: %dx%d px, %" PRIu64 " samples in %.2f s on %d threads "
                "(%.2f Msamples/s)\n", x1 - x0, y1 - y0, st.samples, st.seconds, st.threads,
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
