/*
 * Tile files to frames (see stitch.h). One task struct serves the three entry points; its
 * `kind` says which work function runs and which callback is called.
 */
#include "daemon/stitch.h"

#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "proto/buf.h"
#include "proto/exr.h"
#include "proto/lightsum.h"
#include "proto/png.h"
#include "proto/tilesum.h"

enum kind { CHECK, RUN, PREVIEW };

typedef struct task {
    uv_work_t work;
    enum kind kind;
    char *dir, *job_id;
    int width, height;
    bool gold, final;
    double wall, exposure;
    xs_stitch_tile_t *tiles;
    size_t n;
    void *cb;
    void *ctx;
    /* results */
    int rc;
    char error[600];
    bool *sound;
    int64_t *samples;
    double *seconds;
    int *bad;
    size_t n_bad;
    char *png;
    size_t png_len;
} task_t;

static const char *const channels_gold[] = {"R", "G", "B", "spp", "depth"};
static const char *const channels_maps[] = {"xs.X", "xs.S", "xs.XS"};

static void tile_path(char *buf, size_t n, const char *dir, size_t t)
{
    snprintf(buf, n, "%s/tiles/tile-%04zu.exr", dir, t);
}

static int64_t attr_int(const xs_image_t *img, const char *name);

/* Reads path after checking its checksum (proto/tilesum.h); what: "tile" or "light share",
 * for the log. */
static bool read_checked(const char *path, const char *what, xs_image_t **out)
{
    *out = NULL;
    char why[600];
    if (!xs_tilesum_verify(path, why, sizeof why)) {
        fprintf(stderr, "xsd: %s %s is unsound: %s\n", what, path, why);
        return false;
    }
    xs_error_t err = {0};
    if (xs_exr_read(path, out, &err)) {
        fprintf(stderr, "xsd: %s %s is unreadable: %s\n", what, path, err.message);
        *out = NULL;
        return false;
    }
    return true;
}

/* The light-tracing share s that tile t carries (worker/lighttrace.h), beside the tile. */
static bool read_share(const task_t *k, size_t t, int s, xs_image_t **out)
{
    char tile[4200], path[4300];
    tile_path(tile, sizeof tile, k->dir, t);
    if (xs_lightsum_share_path(path, sizeof path, tile, s) ||
        !read_checked(path, "light share", out))
        return false;
    xs_error_t err = {0};
    if (xs_lightsum_check(*out, k->width, k->height, s, &err)) {
        fprintf(stderr, "xsd: light share %s is unusable: %s\n", path, err.message);
        xs_image_free(*out);
        *out = NULL;
        return false;
    }
    return true;
}

/* Reads the shares tile t (its image `img`) carries into shares[] (NULL: only checks them). A
 * tile rendered with light tracing says how many light paths its frame has. */
static bool read_tile_shares(const task_t *k, size_t t, const xs_image_t *img, xs_image_t **shares)
{
    if (attr_int(img, "xs.light_paths") <= 0 || attr_int(img, "xs.light_added") == 1)
        return true;
    const xs_stitch_tile_t *r = &k->tiles[t];
    for (int s = 0; s < XS_LIGHTSUM_SHARES; s++) {
        if (!xs_lightsum_carries(k->width, k->height, s, r->x0, r->y0, r->x1, r->y1))
            continue;
        xs_image_t *sh;
        if (!read_share(k, t, s, &sh))
            return false;
        if (shares) {
            xs_image_free(shares[s]);
            shares[s] = sh;
        } else {
            xs_image_free(sh);
        }
    }
    return true;
}

/* Reads tile t and checks it; *out is the image when sound, else NULL. */
static bool read_sound(const task_t *k, size_t t, xs_image_t **out)
{
    *out = NULL;
    char path[4200];
    tile_path(path, sizeof path, k->dir, t);
    if (access(path, F_OK))
        return false;
    xs_image_t *img = NULL;
    if (!read_checked(path, "tile", &img))
        return false;
    const xs_stitch_tile_t *r = &k->tiles[t];
    bool ok = img->width == k->width && img->height == k->height && img->x0 == r->x0 &&
              img->y0 == r->y0 && img->x1 == r->x1 && img->y1 == r->y1;
    for (size_t i = 0; ok && i < 5; i++)
        ok = xs_image_channel(img, channels_gold[i]) >= 0;
    for (size_t i = 0; ok && !k->gold && i < 3; i++)
        ok = xs_image_channel(img, channels_maps[i]) >= 0;
    if (!ok) {
        fprintf(stderr, "xsd: tile %s does not match its rectangle or lacks channels\n", path);
        xs_image_free(img);
        return false;
    }
    *out = img;
    return true;
}

static int64_t attr_int(const xs_image_t *img, const char *name)
{
    const xs_image_attr_t *a = xs_image_get_attr(img, name);
    if (!a)
        return 0;
    return a->type == XS_ATTR_INT ? a->i : a->type == XS_ATTR_DOUBLE ? (int64_t)a->d : 0;
}

static double attr_double(const xs_image_t *img, const char *name)
{
    const xs_image_attr_t *a = xs_image_get_attr(img, name);
    if (!a)
        return 0;
    return a->type == XS_ATTR_DOUBLE ? a->d : a->type == XS_ATTR_INT ? (double)a->i : 0;
}

static void check_work(task_t *k)
{
    k->sound = calloc(k->n ? k->n : 1, sizeof *k->sound);
    k->samples = calloc(k->n ? k->n : 1, sizeof *k->samples);
    k->seconds = calloc(k->n ? k->n : 1, sizeof *k->seconds);
    if (!k->sound || !k->samples || !k->seconds)
        return;
    for (size_t t = 0; t < k->n; t++) {
        if (!k->tiles[t].use)
            continue;
        xs_image_t *img;
        k->sound[t] = read_sound(k, t, &img);
        if (img && !read_tile_shares(k, t, img, NULL))
            k->sound[t] = false;
        if (img) {
            k->samples[t] = attr_int(img, "xs.samples");
            k->seconds[t] = attr_double(img, "xs.render_seconds");
        }
        xs_image_free(img);
    }
}

/* Copies the tile's pixels of every channel of dst that the tile has. */
static void paste(xs_image_t *dst, const xs_image_t *tile)
{
    for (int c = 0; c < dst->n_channels; c++) {
        int tc = xs_image_channel(tile, dst->names[c]);
        if (tc < 0)
            continue;
        size_t w = (size_t)(tile->x1 - tile->x0);
        for (int y = tile->y0; y < tile->y1; y++)
            memcpy(xs_image_at(dst, c, tile->x0, y), tile->data[tc] + (size_t)(y - tile->y0) * w,
                   w * sizeof(float));
    }
}

static void copy_attrs(xs_image_t *dst, const xs_image_t *src)
{
    for (int i = 0; i < src->n_attrs; i++) {
        const xs_image_attr_t *a = &src->attrs[i];
        if (a->type == XS_ATTR_STRING)
            xs_image_set_attr_string(dst, a->name, a->s);
        else if (a->type == XS_ATTR_DOUBLE)
            xs_image_set_attr_double(dst, a->name, a->d);
        else
            xs_image_set_attr_int(dst, a->name, a->i);
    }
}

static void run_work(task_t *k)
{
    xs_image_t *frame = NULL;
    xs_error_t err = {0};
    int64_t samples = 0, nonfinite = 0, light_paths = 0;
    double seconds = 0, light_seconds = 0;
    xs_image_t *shares[XS_LIGHTSUM_SHARES] = {0};
    k->bad = calloc(k->n ? k->n : 1, sizeof *k->bad);
    if (!k->bad) {
        k->rc = XS_ENOMEM;
        return;
    }
    for (size_t t = 0; t < k->n; t++) {
        xs_image_t *img;
        if (!read_sound(k, t, &img) || !read_tile_shares(k, t, img, shares)) {
            xs_image_free(img);
            k->bad[k->n_bad++] = (int)t;
            continue;
        }
        int64_t lp = attr_int(img, "xs.light_paths");
        if (t > 0 && lp != light_paths) {
            k->rc = XS_EBAD_FILE;
            snprintf(k->error, sizeof k->error,
                     "stitch: tile %zu has %" PRId64 " light paths, tile 0 %" PRId64, t, lp,
                     light_paths);
            xs_image_free(img);
            break;
        }
        light_paths = lp;
        light_seconds += attr_double(img, "xs.light_seconds");
        if (!frame && !k->n_bad) {
            if ((k->rc = xs_image_new(k->width, k->height, 0, 0, k->width, k->height, &frame))) {
                xs_image_free(img);
                snprintf(k->error, sizeof k->error, "stitch: cannot allocate the frame");
                return;
            }
            for (int c = 0; c < img->n_channels; c++)
                if (xs_image_add_channel(frame, img->names[c]) < 0) {
                    k->rc = XS_ENOMEM;
                    snprintf(k->error, sizeof k->error, "stitch: out of memory");
                    xs_image_free(img);
                    xs_image_free(frame);
                    return;
                }
            copy_attrs(frame, img);
        }
        if (frame)
            paste(frame, img);
        samples += attr_int(img, "xs.samples");
        nonfinite += attr_int(img, "xs.nonfinite_samples");
        seconds += attr_double(img, "xs.render_seconds");
        xs_image_free(img);
    }
    bool added = frame && attr_int(frame, "xs.light_added") == 1;
    for (int s = 0;
         !k->rc && !k->n_bad && frame && light_paths > 0 && !added && s < XS_LIGHTSUM_SHARES; s++)
        if (!shares[s]) {
            k->rc = XS_EBAD_FILE;
            snprintf(k->error, sizeof k->error, "stitch: no tile carried light share %d", s);
        }
    if (!k->rc && !k->n_bad && frame && light_paths > 0 && !added &&
        (k->rc = xs_lightsum_add(frame, shares, XS_LIGHTSUM_SHARES, &err)))
        snprintf(k->error, sizeof k->error, "stitch: %s", err.message);
    for (int s = 0; s < XS_LIGHTSUM_SHARES; s++)
        xs_image_free(shares[s]);
    if (k->rc || k->n_bad || !frame) {
        xs_image_free(frame);
        return;
    }
    if (light_paths > 0)
        xs_image_set_attr_double(frame, "xs.light_seconds", light_seconds);
    xs_image_set_attr_int(frame, "xs.samples", samples);
    xs_image_set_attr_int(frame, "xs.nonfinite_samples", nonfinite);
    xs_image_set_attr_double(frame, "xs.render_seconds", seconds);
    xs_image_set_attr_double(frame, "xs.wall_seconds", k->wall);
    xs_image_set_attr_string(frame, "xs.job_id", k->job_id);
    xs_image_set_attr_int(frame, "xs.tiles", (int64_t)k->n);
    char path[4200];
    snprintf(path, sizeof path, "%s/result.exr", k->dir);
    if ((k->rc = xs_exr_write(path, frame, &err))) {
        snprintf(k->error, sizeof k->error, "stitch: %s", err.message);
    } else {
        snprintf(path, sizeof path, "%s/preview.png", k->dir);
        if (xs_png_write_preview(path, frame, xs_image_channel(frame, "R"),
                                 xs_image_channel(frame, "G"), xs_image_channel(frame, "B"), 0.0,
                                 &err))
            fprintf(stderr, "xsd: cannot write %s: %s\n", path, err.message);
    }
    xs_image_free(frame);
}

static int slurp(const char *path, char **out, size_t *len)
{
    return xs_buf_read_file(path, out, len);
}

static void preview_work(task_t *k)
{
    xs_image_t *frame = NULL;
    xs_error_t err = {0};
    char path[4200];
    if (k->final) {
        snprintf(path, sizeof path, "%s/preview.png", k->dir);
        if (k->exposure == 0 && !slurp(path, &k->png, &k->png_len))
            return;
        snprintf(path, sizeof path, "%s/result.exr", k->dir);
        if ((k->rc = xs_exr_read(path, &frame, &err))) {
            snprintf(k->error, sizeof k->error, "preview: %s", err.message);
            return;
        }
    } else {
        if ((k->rc = xs_image_new(k->width, k->height, 0, 0, k->width, k->height, &frame)) ||
            xs_image_add_channel(frame, "R") < 0 || xs_image_add_channel(frame, "G") < 0 ||
            xs_image_add_channel(frame, "B") < 0) {
            k->rc = XS_ENOMEM;
            snprintf(k->error, sizeof k->error, "preview: out of memory");
            xs_image_free(frame);
            return;
        }
        for (size_t t = 0; t < k->n; t++) {
            xs_image_t *img;
            if (k->tiles[t].use && read_sound(k, t, &img)) {
                paste(frame, img);
                xs_image_free(img);
            }
        }
    }
    static int counter;
    snprintf(path, sizeof path, "%s/.preview-%d-%d.png", k->dir, (int)getpid(),
             __atomic_fetch_add(&counter, 1, __ATOMIC_RELAXED));
    if ((k->rc = xs_png_write_preview(path, frame, xs_image_channel(frame, "R"),
                                      xs_image_channel(frame, "G"), xs_image_channel(frame, "B"),
                                      k->exposure, &err))) {
        snprintf(k->error, sizeof k->error, "preview: %s", err.message);
    } else if ((k->rc = slurp(path, &k->png, &k->png_len))) {
        snprintf(k->error, sizeof k->error, "preview: cannot read %.500s back", path);
    }
    unlink(path);
    xs_image_free(frame);
}

static void work(uv_work_t *w)
{
    task_t *k = w->data;
    if (k->kind == CHECK)
        check_work(k);
    else if (k->kind == RUN)
        run_work(k);
    else
        preview_work(k);
}

static void after(uv_work_t *w, int status)
{
    task_t *k = w->data;
    if (status && !k->rc) {
        k->rc = status;
        snprintf(k->error, sizeof k->error, "cancelled");
    }
    if (k->kind == CHECK) {
        xs_stitch_check_cb cb = (xs_stitch_check_cb)k->cb;
        if (!k->sound || !k->samples || !k->seconds) {
            free(k->sound);
            free(k->samples);
            free(k->seconds);
            k->sound = calloc(k->n ? k->n : 1, sizeof *k->sound);
            k->samples = calloc(k->n ? k->n : 1, sizeof *k->samples);
            k->seconds = calloc(k->n ? k->n : 1, sizeof *k->seconds);
        }
        cb(k->ctx, k->sound, k->samples, k->seconds,
           k->sound && k->samples && k->seconds ? k->n : 0);
    } else if (k->kind == RUN) {
        xs_stitch_run_cb cb = (xs_stitch_run_cb)k->cb;
        cb(k->ctx, k->rc, k->rc ? k->error : NULL, k->bad, k->n_bad);
    } else {
        xs_stitch_preview_cb cb = (xs_stitch_preview_cb)k->cb;
        char *png = k->png;
        k->png = NULL;
        cb(k->ctx, k->rc, k->rc ? k->error : NULL, png, k->png_len);
    }
    free(k->sound);
    free(k->samples);
    free(k->seconds);
    free(k->bad);
    free(k->png);
    free(k->tiles);
    free(k->dir);
    free(k->job_id);
    free(k);
}

static int start(uv_loop_t *loop, const xs_stitch_opts_t *o, enum kind kind, void *cb, void *ctx,
                 bool final, double exposure)
{
    task_t *k = calloc(1, sizeof *k);
    if (!k)
        return UV_ENOMEM;
    k->kind = kind;
    k->width = o->width;
    k->height = o->height;
    k->gold = o->gold;
    k->final = final;
    k->exposure = exposure;
    k->wall = o->wall_seconds;
    k->n = o->n;
    k->cb = cb;
    k->ctx = ctx;
    k->dir = strdup(o->job_dir);
    k->job_id = strdup(o->job_public_id ? o->job_public_id : "");
    k->tiles = malloc((o->n ? o->n : 1) * sizeof *k->tiles);
    if (!k->dir || !k->job_id || !k->tiles) {
        free(k->dir);
        free(k->job_id);
        free(k->tiles);
        free(k);
        return UV_ENOMEM;
    }
    if (o->n)
        memcpy(k->tiles, o->tiles, o->n * sizeof *k->tiles);
    k->work.data = k;
    int rc = uv_queue_work(loop, &k->work, work, after);
    if (rc) {
        free(k->dir);
        free(k->job_id);
        free(k->tiles);
        free(k);
    }
    return rc;
}

int xs_stitch_check(uv_loop_t *loop, const xs_stitch_opts_t *opts, xs_stitch_check_cb cb, void *ctx)
{
    return start(loop, opts, CHECK, (void *)cb, ctx, false, 0);
}

int xs_stitch_run(uv_loop_t *loop, const xs_stitch_opts_t *opts, xs_stitch_run_cb cb, void *ctx)
{
    return start(loop, opts, RUN, (void *)cb, ctx, false, 0);
}

int xs_stitch_preview(uv_loop_t *loop, const xs_stitch_opts_t *opts, bool final, double exposure,
                      xs_stitch_preview_cb cb, void *ctx)
{
    return start(loop, opts, PREVIEW, (void *)cb, ctx, final, exposure);
}
