/*
 * xsworker's entry point: dispatches to the subcommand, and the two ways every subcommand
 * reads its options (proto/args.h) and reports a failure.
 */
#include "worker/cli.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/error.h"
#include "worker/cli_util.h"
#include "worker/world.h"

int xs_cli_fail(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("xsworker: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    return -1;
}

void xs_cli_warn_world(const struct xs_world *w)
{
    const char *msg = xs_geom_warning(w->geom);
    if (msg)
        fprintf(stderr, "xsworker: warning: %s\n", msg);
}

int xs_cli_args(const xs_args_spec_t *spec, int argc, char **argv, const char **pos, int *npos)
{
    xs_error_t err = {0};
    int rc = xs_args_parse(spec, argc, argv, pos, npos, &err);
    if (rc == XS_ARGS_HELP) {
        xs_args_help(spec, stdout);
        return XS_ARGS_HELP;
    }
    if (rc)
        return xs_cli_fail("%s: %s", argv[0], err.message);
    return 0;
}

int xs_cli_args_one(const xs_args_spec_t *spec, int argc, char **argv, const char *what,
                    const char **first)
{
    const char *pos[argc > 0 ? argc : 1];
    int npos = 0;
    int rc = xs_cli_args(spec, argc, argv, pos, &npos);
    if (rc)
        return rc;
    if (npos > 1)
        return xs_cli_fail("%s: more than one %s given (\"%s\" and \"%s\")", argv[0], what, pos[0],
                           pos[1]);
    *first = npos ? pos[0] : NULL;
    return 0;
}

int xs_cli_is_input_error(int code)
{
    return code == XS_EBAD_FILE || code == XS_EBAD_PATH || code == XS_ETOO_LARGE ||
           code == XS_EINVALID_FIELD || code == XS_EUNSUPPORTED || code == XS_EMISSING_FIELD ||
           code == XS_EBAD_JSON || (code < 0 && code > XS_ERR_BASE);
}

static void usage(FILE *f)
{
    fprintf(f, "usage: xsworker COMMAND [...]\n"
               "commands:\n"
               "  render  SCENE -o OUT.exr [...]   render a scene or a tile of it\n"
               "  saliency IMAGE -o S.exr [...]    Itti-Koch-Niebur saliency of an EXR or PNG\n"
               "  prepass SCENE -o MAPS.exr [...]  the XS-map prepass: depth, X, snapshot, S, XS\n"
               "  serve   --job DIR                 the farm's worker protocol (not for people)\n"
               "  compare REF.exr TEST.exr [...]   MSE, SSIM, FLIP, VDP of two images\n"
               "run 'xsworker COMMAND --help' for a command's options\n");
}

int xs_worker_main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return XS_EXIT_USAGE;
    }
    const char *cmd = argv[1];
    if (!strcmp(cmd, "render"))
        return xs_cli_render(argc - 1, argv + 1);
    if (!strcmp(cmd, "saliency"))
        return xs_cli_saliency(argc - 1, argv + 1);
    if (!strcmp(cmd, "prepass"))
        return xs_cli_prepass(argc - 1, argv + 1);
    if (!strcmp(cmd, "serve"))
        return xs_cli_serve(argc - 1, argv + 1);
    if (!strcmp(cmd, "compare"))
        return xs_cli_compare(argc - 1, argv + 1);
    if (!strcmp(cmd, "-h") || !strcmp(cmd, "--help") || !strcmp(cmd, "help")) {
        usage(stdout);
        return XS_EXIT_OK;
    }
    xs_cli_fail("unknown command \"%s\"", cmd);
    usage(stderr);
    return XS_EXIT_USAGE;
}
