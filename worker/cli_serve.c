/*
 * `xsworker serve --job DIR [--scene-root R] [--threads N]`: the farm's worker process.
 *
 * The daemon starts it with a job directory holding scene.json (the final scene, asset paths
 * absolute), render.json ({"mode", "max_spp", "min_spp", "weights", "op"}) and, outside gold
 * mode, maps.exr. The worker loads all of that once, says
 *     {"event":"ready","pid":P,"width":W,"height":H}
 * on stdout, then reads one tile assignment per line on stdin,
 *     {"tile":N,"rect":[x0,y0,x1,y1],"attempt":A}
 * renders it exactly as `xsworker render --tile` would, writes DIR/tiles/tile-NNNN.exr (temp
 * file, fsync, rename: a crash never leaves a partial tile under the final name), then its
 * checksum DIR/tiles/tile-NNNN.exr.sum (proto/tilesum.h, which the daemon checks before it
 * trusts the tile), and answers
 *     {"event":"done","tile":N,"samples":S,"seconds":T,"file":"tiles/tile-NNNN.exr"}
 * or {"event":"error","tile":N,"message":"..."}. Human-readable log lines go to stderr, which
 * the daemon keeps as the tile's log. End of input ends the process with status 0.
 *
 * One-shot mode, `--tile N --tiles FILE`, is what a Slurm array task runs (daemon/farm_slurm.c):
 * instead of reading assignments it looks up tile N in FILE (lines "N x0 y0 x1 y1"), renders
 * that one tile through the same code as an assignment (same file, same atomic write, same
 * events on stdout), and exits 0 when the tile is on disk, 1 when it failed.
 */
#include <cjson/cJSON.h>
#include <errno.h>
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/exr.h"
#include "proto/tilesum.h"
#include "worker/cli.h"
#include "worker/cli_util.h"
#include "worker/serve_proto.h"
#include "worker/tile.h"

#define SERVE_LINE_MAX 65536

static char *read_file(const char *path, size_t max, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    char *buf = malloc(max + 1);
    size_t n = buf ? fread(buf, 1, max + 1, f) : 0;
    fclose(f);
    if (!buf || n > max) {
        free(buf);
        return NULL;
    }
    buf[n] = 0;
    *len = n;
    return buf;
}

static int parse_render_json(const char *text, xs_sampling_t *s, xs_error_t *err)
{
    cJSON *j = cJSON_Parse(text);
    if (!j)
        return xs_error_set(err, XS_EBAD_JSON, "render.json", "not valid JSON");
    int rc = 0;
    *s = (xs_sampling_t){.mode = XS_MODE_XS, .max_spp = 16, .min_spp = 1, .wx = 0.5, .ws = 0.5};
    const cJSON *v;
    if ((v = cJSON_GetObjectItemCaseSensitive(j, "mode"))) {
        int m = cJSON_IsString(v) ? xs_mode_parse(v->valuestring) : -1;
        if (m < 0)
            rc = xs_error_set(err, XS_EINVALID_FIELD, "render.mode", "unknown mode");
        else
            s->mode = (xs_mode_t)m;
    }
    if (!rc && (v = cJSON_GetObjectItemCaseSensitive(j, "op"))) {
        int o = cJSON_IsString(v) ? xs_op_parse(v->valuestring) : -1;
        if (o < 0)
            rc = xs_error_set(err, XS_EINVALID_FIELD, "render.op", "unknown op");
        else
            s->op = (xs_op_t)o;
    }
    if (!rc && (v = cJSON_GetObjectItemCaseSensitive(j, "max_spp"))) {
        if (!cJSON_IsNumber(v) || v->valuedouble < 1 || v->valuedouble > 65535)
            rc = xs_error_set(err, XS_EINVALID_FIELD, "render.max_spp", "must be 1..65535");
        else
            s->max_spp = (int)v->valuedouble;
    }
    if (!rc && (v = cJSON_GetObjectItemCaseSensitive(j, "min_spp"))) {
        if (!cJSON_IsNumber(v) || v->valuedouble < 0 || v->valuedouble > s->max_spp)
            rc = xs_error_set(err, XS_EINVALID_FIELD, "render.min_spp", "must be 0..max_spp");
        else
            s->min_spp = (int)v->valuedouble;
    }
    if (!rc && (v = cJSON_GetObjectItemCaseSensitive(j, "weights"))) {
        if (!cJSON_IsArray(v) || cJSON_GetArraySize(v) != 2 ||
            !cJSON_IsNumber(cJSON_GetArrayItem(v, 0)) || !cJSON_IsNumber(cJSON_GetArrayItem(v, 1)))
            rc = xs_error_set(err, XS_EINVALID_FIELD, "render.weights", "must be [wx, ws]");
        else {
            s->wx = cJSON_GetArrayItem(v, 0)->valuedouble;
            s->ws = cJSON_GetArrayItem(v, 1)->valuedouble;
        }
    }
    cJSON_Delete(j);
    return rc;
}

static void emit(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void emit(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stdout, fmt, ap);
    va_end(ap);
    fputc('\n', stdout);
    fflush(stdout);
}

static void emit_error(int tile, const char *msg)
{
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "event", "error");
    cJSON_AddNumberToObject(o, "tile", tile);
    cJSON_AddStringToObject(o, "message", msg);
    char *s = cJSON_PrintUnformatted(o);
    if (s)
        emit("%s", s);
    free(s);
    cJSON_Delete(o);
}

/* Renders one tile into DIR/tiles/tile-NNNN.exr and reports it; 0 when the file is written. */
static int serve_tile(xs_tile_ctx_t *ctx, const char *dir, int tile, const int rect[4], int attempt)
{
    char path[4200];
    fprintf(stderr, "xsworker[%d]: tile %d attempt %d: [%d,%d)x[%d,%d)\n", (int)getpid(), tile,
            attempt, rect[0], rect[2], rect[1], rect[3]);
    xs_image_t *img = NULL, *shares[XS_LT_SHARES] = {0};
    xs_render_stats_t st = {0};
    xs_error_t terr = {0};
    char file[64];
    int rc = 0;
    snprintf(file, sizeof file, "tiles/tile-%04d.exr", tile);
    snprintf(path, sizeof path, "%s/%s", dir, file);
    if (xs_tile_render(ctx, rect[0], rect[1], rect[2], rect[3], false, &img, shares, &st, &terr) ||
        xs_tile_write_shares(path, shares, &terr) || xs_exr_write(path, img, &terr) ||
        xs_tilesum_write(path, &terr)) {
        fprintf(stderr, "xsworker[%d]: tile %d failed: %s\n", (int)getpid(), tile, terr.message);
        emit_error(tile, terr.message);
        rc = -1;
    } else {
        fprintf(stderr, "xsworker[%d]: tile %d done: %" PRIu64 " samples in %.3f s\n",
                (int)getpid(), tile, st.samples, st.seconds);
        emit("{\"event\":\"done\",\"tile\":%d,\"samples\":%" PRIu64 ",\"seconds\":%.6f,"
             "\"file\":\"%s\"}",
             tile, st.samples, st.seconds, file);
    }
    fflush(stderr);
    xs_image_free(img);
    for (int k = 0; k < XS_LT_SHARES; k++)
        xs_image_free(shares[k]);
    return rc;
}

/* Tile `tile`'s rectangle from a table of "N x0 y0 x1 y1" lines. */
static int find_rect(const char *table, int tile, int rect[4])
{
    FILE *f = fopen(table, "r");
    if (!f)
        return xs_cli_fail("serve: --tiles: cannot open %s: %s", table, strerror(errno)), -1;
    char line[256];
    int found = -1, lineno = 0;
    while (found && fgets(line, sizeof line, f)) {
        lineno++;
        int n, r[4];
        char extra;
        if (line[0] == '#' || line[0] == '\n')
            continue;
        if (sscanf(line, "%d %d %d %d %d %c", &n, &r[0], &r[1], &r[2], &r[3], &extra) != 5) {
            xs_cli_fail("serve: --tiles: %s:%d: expected \"N x0 y0 x1 y1\"", table, lineno);
            found = -2;
            break;
        }
        if (n == tile) {
            memcpy(rect, r, sizeof r);
            found = 0;
        }
    }
    fclose(f);
    if (found == -1)
        xs_cli_fail("serve: --tiles: %s has no tile %d", table, tile);
    return found ? -1 : 0;
}

int xs_cli_serve(int argc, char **argv)
{
    const char *dir = NULL, *root = NULL, *table = NULL;
    int threads = 0, one_tile = -1, one_rect[4] = {0};

    const xs_args_opt_t opts[] = {
        {"--job", NULL, XS_ARGS_STRING, &dir, 0, 0, "DIR", "the job folder (required)"},
        {"--scene-root", NULL, XS_ARGS_STRING, &root, 0, 0, "R",
         "folder asset files must stay inside (the job folder)"},
        {"--threads", NULL, XS_ARGS_INT, &threads, 1, 1024, "N", "threads (all cores)"},
        {"--tile", NULL, XS_ARGS_INT, &one_tile, 0, 9999999, "N",
         "render only tile N of --tiles, then exit (a Slurm array task)"},
        {"--tiles", NULL, XS_ARGS_STRING, &table, 0, 0, "FILE", "the tile table for --tile"},
        {0},
    };
    const xs_args_spec_t spec = {
        .prog = "xsworker serve",
        .synopsis = "--job DIR [OPTION]...",
        .opts = opts,
        .max_pos = 0,
        .notes = "The farm's worker protocol (not for people): tile assignments as JSON lines\n"
                 "on stdin, progress and results on stdout.\n"};
    const char *pos[1];
    int npos = 0;
    int parsed = xs_cli_args(&spec, argc, argv, pos, &npos);
    if (parsed)
        return parsed == XS_ARGS_HELP ? XS_EXIT_OK : XS_EXIT_USAGE;
    if (!dir)
        return xs_cli_fail("serve: --job DIR is required"), XS_EXIT_USAGE;
    if ((one_tile >= 0) != (table != NULL))
        return xs_cli_fail("serve: --tile and --tiles go together"), XS_EXIT_USAGE;
    if (table && find_rect(table, one_tile, one_rect))
        return XS_EXIT_USAGE;

    char path[4096];
    xs_error_t err = {0};
    xs_scene_t *scene = NULL;
    xs_world_t *world = NULL;
    xs_image_t *maps = NULL;
    xs_tile_ctx_t ctx = {0};
    int rc = XS_EXIT_FAILED;
    size_t len;
    snprintf(path, sizeof path, "%s/scene.json", dir);
    char *text = read_file(path, 64u << 20, &len);
    if (!text) {
        xs_cli_fail("serve: cannot read %s: %s", path, strerror(errno));
        goto done;
    }
    const char *base = root ? root : dir;
    int code = xs_scene_parse(text, len, base, base, &scene, &err);
    free(text);
    if (code) {
        xs_cli_fail("serve: %s: %s", path, err.message);
        goto done;
    }
    snprintf(path, sizeof path, "%s/render.json", dir);
    text = read_file(path, 1u << 20, &len);
    xs_sampling_t smp;
    if (!text || parse_render_json(text, &smp, &err)) {
        xs_cli_fail("serve: %s: %s", path, text ? err.message : strerror(errno));
        free(text);
        goto done;
    }
    free(text);
    if ((code = xs_world_new(scene, NULL, &world, &err))) {
        xs_cli_fail("serve: %s", err.message);
        goto done;
    }
    xs_cli_warn_world(world);
    if (smp.mode != XS_MODE_GOLD) {
        snprintf(path, sizeof path, "%s/maps.exr", dir);
        if (xs_exr_read(path, &maps, &err)) {
            xs_cli_fail("serve: %s", err.message);
            goto done;
        }
    }
    code = xs_tile_ctx_init(&ctx, world, &smp, maps, false, threads, &err);
    maps = NULL;
    if (code) {
        xs_cli_fail("serve: %s", err.message);
        goto done;
    }
    snprintf(path, sizeof path, "%s/tiles", dir);
    if (mkdir(path, 0755) && errno != EEXIST) {
        xs_cli_fail("serve: cannot create %s: %s", path, strerror(errno));
        goto done;
    }
    if (table) {
        rc = serve_tile(&ctx, dir, one_tile, one_rect, 1) ? XS_EXIT_FAILED : XS_EXIT_OK;
        goto done;
    }
    emit("{\"event\":\"ready\",\"pid\":%d,\"width\":%d,\"height\":%d}", (int)getpid(),
         scene->film.width, scene->film.height);

    char *line = malloc(SERVE_LINE_MAX);
    if (!line)
        goto done;
    while (fgets(line, SERVE_LINE_MAX, stdin)) {
        size_t n = strlen(line);
        if (n && line[n - 1] != '\n' && !feof(stdin)) {
            /* An overlong line: skip the rest of it and refuse it. */
            int ch;
            while ((ch = getchar()) != EOF && ch != '\n')
                ;
            emit_error(-1, "assignment line too long");
            continue;
        }
        int tile, rect[4], attempt;
        if (xs_serve_parse_assignment(line, &tile, rect, &attempt)) {
            emit_error(-1, "malformed assignment line");
            continue;
        }
        serve_tile(&ctx, dir, tile, rect, attempt);
    }
    free(line);
    rc = XS_EXIT_OK;
done:
    xs_tile_ctx_close(&ctx);
    xs_image_free(maps);
    xs_world_free(world);
    xs_scene_free(scene);
    return rc;
}
