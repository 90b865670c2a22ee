/*
 * Multithreaded rendering of a film rectangle (see render.h). Rows are handed out through
 * an atomic counter; a row is the unit of scheduling only, never of arithmetic, so the
 * output does not depend on which thread rendered what.
 */
#include "worker/render.h"

#include "proto/lightsum.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>

int xs_cpu_count(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 0 ? (int)n : 1;
}

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

xs_v3 xs_render_sample(const xs_world_t *w, int x, int y, int i, uint32_t stream,
                       xs_path_stats_t *st)
{
    xs_sampler_t s;
    xs_sampler_init_pixel(&s, w->scene->film.seed, stream, (uint32_t)x, (uint32_t)y, (uint32_t)i);
    double fx = x + xs_sample_dim(&s, XS_DIM_PIXEL), fy = y + xs_sample_dim(&s, XS_DIM_PIXEL + 1);
    xs_v3 d = xs_camera_dir(&w->camera, fx, fy);
    return xs_integrate(w, w->camera.eye, d, &s, st);
}

xs_v3 xs_render_pixel_from(const xs_world_t *w, int x, int y, int first, const double rgb_sum[3],
                           int spp, uint32_t stream, xs_path_stats_t *st)
{
    double sum[3] = {rgb_sum[0], rgb_sum[1], rgb_sum[2]};
    for (int i = first; i < spp; i++) {
        xs_v3 L = xs_render_sample(w, x, y, i, stream, st);
        sum[0] += L.x;
        sum[1] += L.y;
        sum[2] += L.z;
    }
    if (spp <= 0)
        return xs_v3_splat(0.0);
    return xs_v3_make(sum[0] / spp, sum[1] / spp, sum[2] / spp);
}

xs_v3 xs_render_pixel(const xs_world_t *w, int x, int y, int spp, uint32_t stream,
                      xs_path_stats_t *st)
{
    static const double zero[3] = {0, 0, 0};
    return xs_render_pixel_from(w, x, y, 0, zero, spp, stream, st);
}

typedef struct job {
    const xs_world_t *w;
    const xs_render_opts_t *o;
    xs_image_t *img;
    int cr, cg, cb, cspp, cdepth;
    _Atomic int next_row;
    _Atomic int rows_done;
    _Atomic uint64_t samples, rays, nonfinite;
} job_t;

static void *worker_main(void *arg)
{
    job_t *j = arg;
    const xs_render_opts_t *o = j->o;
    int film_w = j->w->scene->film.width;
    xs_path_stats_t st = {0};
    uint64_t samples = 0;
    for (;;) {
        int y = o->y0 + atomic_fetch_add(&j->next_row, 1);
        if (y >= o->y1)
            break;
        for (int x = o->x0; x < o->x1; x++) {
            size_t idx = (size_t)y * film_w + x;
            int spp = o->spp_map ? o->spp_map[idx] : o->spp;
            xs_v3 L;
            if (o->prefix_n > 0 && spp >= o->prefix_n) {
                double pre[3];
                for (int c = 0; c < 3; c++)
                    pre[c] = (double)o->prefix[c][idx] * o->prefix_n;
                L = xs_render_pixel_from(j->w, x, y, o->prefix_n, pre, spp, o->stream, &st);
            } else {
                L = xs_render_pixel(j->w, x, y, spp, o->stream, &st);
            }
            *xs_image_at(j->img, j->cr, x, y) = (float)L.x;
            *xs_image_at(j->img, j->cg, x, y) = (float)L.y;
            *xs_image_at(j->img, j->cb, x, y) = (float)L.z;
            if (j->cspp >= 0)
                *xs_image_at(j->img, j->cspp, x, y) = (float)spp;
            if (j->cdepth >= 0) {
                xs_hit_t hit;
                xs_v3 d = xs_camera_dir(&j->w->camera, x + 0.5, y + 0.5);
                bool found =
                    xs_geom_intersect(j->w->geom, j->w->camera.eye, d, 0.0, INFINITY, &hit);
                *xs_image_at(j->img, j->cdepth, x, y) = found ? (float)hit.t : INFINITY;
            }
            samples += (uint64_t)spp;
        }
        atomic_fetch_add(&j->rows_done, 1);
    }
    atomic_fetch_add(&j->samples, samples);
    atomic_fetch_add(&j->rays, st.rays);
    atomic_fetch_add(&j->nonfinite, st.nonfinite);
    return NULL;
}

static void draw_progress(int done, int total, double elapsed, bool final)
{
    double frac = total ? (double)done / total : 1.0;
    int width = 30, filled = (int)(frac * width);
    char bar[64];
    for (int i = 0; i < width; i++)
        bar[i] = i < filled ? '#' : '.';
    bar[width] = 0;
    double eta = frac > 0 ? elapsed * (1.0 - frac) / frac : 0;
    fprintf(stderr, "\r[%s] %5.1f%%  %6.1fs elapsed  ETA %6.1fs%s", bar, 100.0 * frac, elapsed, eta,
            final ? "\n" : "");
    fflush(stderr);
}

int xs_render(const xs_world_t *w, const xs_render_opts_t *o, xs_image_t *img,
              xs_render_stats_t *stats, xs_error_t *err)
{
    if (o->x0 < img->x0 || o->y0 < img->y0 || o->x1 > img->x1 || o->y1 > img->y1 ||
        o->x0 >= o->x1 || o->y0 >= o->y1)
        return xs_error_set(err, XS_EINVALID_FIELD, "tile",
                            "rectangle [%d,%d)x[%d,%d) is empty "
                            "or outside the image",
                            o->x0, o->x1, o->y0, o->y1);
    job_t j = {.w = w, .o = o, .img = img};
    j.cr = xs_image_channel(img, "R");
    j.cg = xs_image_channel(img, "G");
    j.cb = xs_image_channel(img, "B");
    j.cspp = xs_image_channel(img, "spp");
    j.cdepth = xs_image_channel(img, "depth");
    if (j.cr < 0 || j.cg < 0 || j.cb < 0)
        return xs_error_set(err, XS_EINTERNAL, NULL, "render target lacks R, G or B");

    int n = o->threads > 0 ? o->threads : xs_cpu_count();
    int rows = o->y1 - o->y0;
    if (n > rows)
        n = rows;
    pthread_t *tids = calloc((size_t)n, sizeof *tids);
    if (!tids)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    double t0 = now_seconds();
    int started = 0;
    for (; started < n; started++)
        if (pthread_create(&tids[started], NULL, worker_main, &j) != 0)
            break;
    if (started == 0) {
        worker_main(&j); /* no thread could be created: render on this one */
    } else if (o->progress) {
        while (atomic_load(&j.rows_done) < rows) {
            draw_progress(atomic_load(&j.rows_done), rows, now_seconds() - t0, false);
            struct timespec ts = {0, 200 * 1000 * 1000};
            nanosleep(&ts, NULL);
        }
    }
    for (int i = 0; i < started; i++)
        pthread_join(tids[i], NULL);
    free(tids);
    xs_lt_stats_t ls = {0};
    int W = w->camera.width, H = w->camera.height;
    if (!o->camera_only && w->lt.on && o->x0 == 0 && o->y0 == 0 && o->x1 == W && o->y1 == H) {
        xs_image_t *shares[XS_LT_SHARES];
        uint64_t n_paths = xs_lt_paths(w, atomic_load(&j.samples));
        int rc = xs_lt_trace_rect(w, 0, 0, W, H, n_paths, o->threads, shares, &ls, err);
        if (!rc)
            rc = xs_lightsum_add(img, shares, XS_LT_SHARES, err);
        for (int k = 0; k < XS_LT_SHARES; k++)
            xs_image_free(shares[k]);
        if (rc)
            return rc;
    }
    double secs = now_seconds() - t0;
    if (o->progress)
        draw_progress(rows, rows, secs, true);
    if (stats) {
        stats->samples = atomic_load(&j.samples);
        stats->rays = atomic_load(&j.rays) + ls.rays;
        stats->nonfinite = atomic_load(&j.nonfinite) + ls.dropped;
        stats->bad_rays = xs_geom_bad_rays(w->geom);
        stats->seconds = secs;
        stats->threads = started ? started : 1;
    }
    return 0;
}
