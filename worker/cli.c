/*
 * xsworker's entry point: dispatches to the subcommand and holds the flag helpers.
 */
#include "worker/cli.h"

#include <errno.h>
#include <math.h>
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

int xs_cli_int(const char *s, long lo, long hi, int *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi)
        return -1;
    *out = (int)v;
    return 0;
}

int xs_cli_ints(const char *s, int *out, int n)
{
    const char *p = s;
    for (int i = 0; i < n; i++) {
        char *end;
        errno = 0;
        long v = strtol(p, &end, 10);
        if (errno || end == p || v < -1000000000L || v > 1000000000L)
            return -1;
        out[i] = (int)v;
        if (i + 1 < n) {
            if (*end != ',')
                return -1;
            p = end + 1;
        } else if (*end) {
            return -1;
        }
    }
    return 0;
}

int xs_cli_doubles(const char *s, double *out, int n)
{
    const char *p = s;
    for (int i = 0; i < n; i++) {
        char *end;
        double v = strtod(p, &end);
        if (end == p || !isfinite(v))
            return -1;
        out[i] = v;
        if (i + 1 < n) {
            if (*end != ',')
                return -1;
            p = end + 1;
        } else if (*end) {
            return -1;
        }
    }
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
        return xs_cli_render(argc - 2, argv + 2);
    if (!strcmp(cmd, "saliency"))
        return xs_cli_saliency(argc - 2, argv + 2);
    if (!strcmp(cmd, "prepass"))
        return xs_cli_prepass(argc - 2, argv + 2);
    if (!strcmp(cmd, "serve"))
        return xs_cli_serve(argc - 2, argv + 2);
    if (!strcmp(cmd, "compare"))
        return xs_cli_compare(argc - 2, argv + 2);
    if (!strcmp(cmd, "-h") || !strcmp(cmd, "--help") || !strcmp(cmd, "help")) {
        usage(stdout);
        return XS_EXIT_OK;
    }
    xs_cli_fail("unknown command \"%s\"", cmd);
    usage(stderr);
    return XS_EXIT_USAGE;
}
