/*
 * A job's run (see jobs.h). The phases, each ending in a callback on the loop thread:
 *
 *   prepare   (pool)  the job folder exists with scene.json, render.json, job.json
 *   prepass   (child) maps.exr, unless gold                      -> store: prepass
 *   tiling    (pool)  first time only: tiles stored               -> store: rendering
 *   checking  (pool)  stored tiles: files sound or not
 *   rendering (farm)  until every tile is done
 *   stitching (pool)  result.exr + preview.png                   -> store: stitching, done
 *
 * Every callback first counts down `pending` and returns if the run was halted; the run is
 * freed by maybe_free() when it is halted or ended and nothing is pending.
 */
#include "daemon/jobs.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "daemon/isolation.h"
#include "daemon/persist_retry.h"
#include "daemon/scheduler.h"
#include "daemon/stitch.h"
#include "daemon/tiling.h"
#include "proto/fsutil.h"

static void enter_rendering(xs_run_t *r);
static void start_farm(xs_run_t *r);

/* --- small helpers --- */

void xs_jobs_limits(const xs_config_t *cfg, xs_job_limits_t *lim)
{
    xs_job_limits_default(lim);
    lim->max_spp = cfg->max_spp;
    lim->max_dim = cfg->max_dim;
    lim->max_json_bytes = cfg->max_body;
}

int xs_jobs_write_folder(const char *dir, const xs_job_t *job, const char *job_json,
                         xs_error_t *err)
{
    char path[4200];
    if (mkdir(dir, 0755) && errno != EEXIST)
        return xs_error_set(err, -errno, NULL, "cannot create %s: %s", dir, strerror(errno));
    snprintf(path, sizeof path, "%s/logs", dir);
    mkdir(path, 0755);
    snprintf(path, sizeof path, "%s/tiles", dir);
    mkdir(path, 0755);
    char *scene = xs_job_scene_text(job);
    if (!scene)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    snprintf(path, sizeof path, "%s/scene.json", dir);
    int rc = xs_write_atomic(path, scene, strlen(scene), 0644, NULL);
    free(scene);
    if (rc)
        return xs_error_set(err, rc, NULL, "cannot write %s: %s", path, strerror(-rc));
    char render[512];
    int n = snprintf(render, sizeof render,
                     "{\"mode\":\"%s\",\"max_spp\":%d,\"min_spp\":%d,\"weights\":[%.17g,%.17g],"
                     "\"op\":\"%s\"}\n",
                     xs_mode_name(job->render.mode), job->render.max_spp, job->render.min_spp,
                     job->render.weights[0], job->render.weights[1], xs_op_name(job->render.op));
    snprintf(path, sizeof path, "%s/render.json", dir);
    if ((rc = xs_write_atomic(path, render, (size_t)n, 0644, NULL)))
        return xs_error_set(err, rc, NULL, "cannot write %s: %s", path, strerror(-rc));
    snprintf(path, sizeof path, "%s/job.json", dir);
    if ((rc = xs_write_atomic(path, job_json, strlen(job_json), 0644, NULL)))
        return xs_error_set(err, rc, NULL, "cannot write %s: %s", path, strerror(-rc));
    return 0;
}

static void set_tile(xs_run_t *r, int t, int state, const char *error, int pid)
{
    xs_error_t err = {0};
    xs_farm_tile_t *tile = &r->tiles[t];
    if (xs_store_tile_set_state(r->d->store, r->id, t, (xs_tile_state_t)state, tile->attempts,
                                error, pid, &err))
        fprintf(stderr, "xsd: job %s: cannot store tile %d: %s\n", r->pub, t, err.message);
    else
        tile->stored_state = state;
}

static void publish_tile(xs_run_t *r, int t, const char *error)
{
    const xs_farm_tile_t *tile = &r->tiles[t];
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "event", "tile");
    cJSON_AddStringToObject(o, "id", r->pub);
    cJSON_AddNumberToObject(o, "tile", t);
    cJSON_AddStringToObject(o, "state", xs_tile_state_name(tile->state));
    cJSON_AddNumberToObject(o, "attempts", tile->attempts);
    cJSON_AddNumberToObject(o, "samples", (double)tile->samples);
    cJSON_AddNumberToObject(o, "seconds", tile->seconds);
    int done = 0;
    for (int i = 0; i < r->n_tiles; i++)
        done += r->tiles[i].state == XS_STORE_TILE_DONE;
    cJSON_AddNumberToObject(o, "tiles_done", done);
    cJSON_AddNumberToObject(o, "tiles_total", r->n_tiles);
    if (error)
        cJSON_AddStringToObject(o, "error", error);
    char *s = cJSON_PrintUnformatted(o);
    if (s)
        xs_events_publish(r->d->events, r->id, s, false);
    free(s);
    cJSON_Delete(o);
}

/* Moves the job in the store and tells subscribers; a refused transition is logged (it means
 * the job was changed from outside, e.g. cancelled, and the run is being halted). */
static int set_state_err(xs_run_t *r, int state, const char *error, xs_error_t *out);

static int set_state(xs_run_t *r, int state, const char *error)
{
    return set_state_err(r, state, error, NULL);
}

/* set_state, with the store's error copied to *out (may be NULL). */
static int set_state_err(xs_run_t *r, int state, const char *error, xs_error_t *out)
{
    xs_error_t err = {0};
    int rc = xs_store_job_set_state(r->d->store, r->id, (xs_job_state_t)state, error, &err);
    if (rc)
        fprintf(stderr, "xsd: job %s: cannot enter %s: %s\n", r->pub, xs_job_state_name(state),
                err.message);
    if (out)
        *out = err;
    xs_jobs_publish_state(r->d, r->id);
    /* The scheduler starts one queued job per look (the next queued one is this one until it
     * leaves queued): now that it has, let it fill the next of max-jobs slots. */
    if (!rc && (state == XS_STORE_JOB_PREPASS || state == XS_STORE_JOB_RENDERING))
        xs_sched_kick(r->d);
    return rc;
}

static void maybe_free(xs_run_t *r)
{
    if (r->pending || !(r->halted || r->ended))
        return;
    xs_sched_run_freed(r->d, r);
    free(r->tiles);
    free(r->dir);
    free(r);
}

/* The run stops by itself with done or failed. */
static void end_run(xs_run_t *r, int state, const char *error)
{
    if (r->ended || r->halted)
        return;
    if (error)
        fprintf(stderr, "xsd: job %s failed: %s\n", r->pub, error);
    r->phase = XS_RUN_ENDED;
    r->ended = true;
    if (r->prepass)
        xs_prepass_stop(r->prepass);
    if (r->farm)
        xs_farm_stop(r->farm);
    for (int t = 0; t < r->n_tiles; t++)
        if (r->tiles[t].stored_state == XS_STORE_TILE_RENDERING &&
            r->tiles[t].state == XS_STORE_TILE_QUEUED)
            set_tile(r, t, XS_STORE_TILE_QUEUED, NULL, 0);
    xs_error_t serr = {0};
    int rc = set_state_err(r, state, error, &serr);
    if (rc && rc != XS_ECONFLICT) { /* not stored (disk full?): keep trying */
        xs_persist_retry_final_err(r->d, r->id, r->pub, state, error, serr.message);
        xs_jobs_publish_state(r->d, r->id); /* the state from memory (persist_retry.h) */
    }
    xs_sched_run_ended(r->d, r);
    maybe_free(r);
}

static void fail(xs_run_t *r, const char *error)
{
    end_run(r, XS_STORE_JOB_FAILED, error);
}

/* --- stitching --- */

static void stitch_opts(const xs_run_t *r, xs_stitch_opts_t *o, xs_stitch_tile_t *tiles)
{
    for (int t = 0; t < r->n_tiles; t++)
        tiles[t] = (xs_stitch_tile_t){r->tiles[t].x0, r->tiles[t].y0, r->tiles[t].x1,
                                      r->tiles[t].y1, true};
    *o = (xs_stitch_opts_t){.job_dir = r->dir,
                            .job_public_id = r->pub,
                            .width = r->width,
                            .height = r->height,
                            .gold = r->sampling.mode == XS_MODE_GOLD,
                            .tiles = tiles,
                            .n = (size_t)r->n_tiles,
                            .wall_seconds = r->wall_render};
}

static void on_stitched(void *ctx, int rc, const char *error, const int *bad, size_t n_bad)
{
    xs_run_t *r = ctx;
    r->pending--;
    if (r->halted || r->ended) {
        maybe_free(r);
        return;
    }
    if (rc) {
        fail(r, error ? error : "stitch failed");
        return;
    }
    if (n_bad) {
        /* Unsound tiles are rendered again, within their attempt budget. */
        for (size_t i = 0; i < n_bad; i++) {
            int t = bad[i];
            if (r->tiles[t].attempts >= r->d->cfg->tile_attempts) {
                char msg[300];
                snprintf(msg, sizeof msg,
                         "tile %d: its file is corrupt or incomplete after %d attempts", t,
                         r->tiles[t].attempts);
                r->tiles[t].state = XS_STORE_TILE_FAILED;
                set_tile(r, t, XS_STORE_TILE_FAILED, msg, 0);
                fail(r, msg);
                return;
            }
            r->tiles[t].state = XS_STORE_TILE_QUEUED;
            r->samples_done -= r->tiles[t].samples;
            r->tiles[t].samples = 0;
            set_tile(r, t, XS_STORE_TILE_QUEUED, "the tile file was corrupt or incomplete", 0);
        }
        fprintf(stderr, "xsd: job %s: %zu unsound tiles queued again\n", r->pub, n_bad);
        xs_store_job_set_samples_done(r->d->store, r->id, r->samples_done, NULL);
        set_state(r, XS_STORE_JOB_RENDERING, NULL);
        start_farm(r);
        return;
    }
    end_run(r, XS_STORE_JOB_DONE, NULL);
}

static void start_stitch(xs_run_t *r)
{
    r->phase = XS_RUN_STITCHING;
    xs_store_job_t j = {0};
    xs_error_t err = {0};
    if (!xs_store_job_get(r->d->store, r->id, &j, &err) && j.state_id != XS_JOB_STITCHING)
        set_state(r, XS_STORE_JOB_STITCHING, NULL);
    xs_store_job_clear(&j);
    xs_stitch_tile_t *tiles = malloc((size_t)(r->n_tiles ? r->n_tiles : 1) * sizeof *tiles);
    if (!tiles) {
        fail(r, "stitch: out of memory");
        return;
    }
    xs_stitch_opts_t o;
    stitch_opts(r, &o, tiles);
    int rc = xs_stitch_run(r->d->loop, &o, on_stitched, r);
    free(tiles);
    if (rc) {
        fail(r, "stitch: cannot queue the work");
        return;
    }
    r->pending++;
}

/* --- the farm --- */

static void cb_tile_started(void *ctx, int tile, int pid)
{
    xs_run_t *r = ctx;
    set_tile(r, tile, XS_STORE_TILE_RENDERING, NULL, pid);
    publish_tile(r, tile, NULL);
}

static void cb_tile_done(void *ctx, int tile, int64_t samples, double seconds)
{
    xs_run_t *r = ctx;
    (void)seconds;
    set_tile(r, tile, XS_STORE_TILE_DONE, NULL, 0);
    r->samples_done += samples;
    xs_store_job_set_samples_done(r->d->store, r->id, r->samples_done, NULL);
    r->d->metrics.tiles_rendered_total++;
    xs_metrics_add_samples(&r->d->metrics, (uint64_t)samples, xs_now());
    publish_tile(r, tile, NULL);
}

static void cb_tile_failed(void *ctx, int tile, const char *error, bool final)
{
    xs_run_t *r = ctx;
    r->d->metrics.tiles_failed_total++;
    set_tile(r, tile, final ? XS_STORE_TILE_FAILED : XS_STORE_TILE_QUEUED, error, 0);
    publish_tile(r, tile, error);
    if (final) {
        char msg[900];
        snprintf(msg, sizeof msg, "%s (after %d attempts)", error, r->tiles[tile].attempts);
        fail(r, msg);
    }
}

static void cb_worker_restarted(void *ctx, int pid, const char *why)
{
    (void)pid;
    (void)why;
    xs_run_t *r = ctx;
    r->d->metrics.worker_restarts_total++;
    xs_store_job_add_restart(r->d->store, r->id, NULL);
}

static void cb_broken(void *ctx, const char *error)
{
    fail(ctx, error);
}

static void cb_all_done(void *ctx)
{
    xs_run_t *r = ctx;
    if (r->halted || r->ended)
        return;
    r->wall_render += xs_now() - r->t_render;
    start_stitch(r);
}

static void cb_closed(void *ctx)
{
    xs_run_t *r = ctx;
    r->farm = NULL;
    r->pending--;
    maybe_free(r);
}

static void start_farm(xs_run_t *r)
{
    bool all_done = true;
    for (int t = 0; t < r->n_tiles; t++)
        if (r->tiles[t].state != XS_STORE_TILE_DONE)
            all_done = false;
    if (all_done) {
        start_stitch(r);
        return;
    }
    r->phase = XS_RUN_RENDERING;
    r->t_render = xs_now();
    r->samples_at_render = r->samples_done;
    if (r->d->draining) {
        /* No tile starts now: the next xsd renders them. */
        xs_joblog_printf(r->d->log, r->id, r->dir, XS_JOBLOG_WORKERS,
                         "xsd: draining: the tiles are left for the next start\n");
        return;
    }
    xs_farm_opts_t o = {.loop = r->d->loop,
                        .cfg = r->d->cfg,
                        .log = r->d->log,
                        .job_id = r->id,
                        .job_public_id = r->pub,
                        .job_dir = r->dir,
                        .workers = r->d->cfg->workers,
                        .width = r->width,
                        .height = r->height,
                        .gold = r->sampling.mode == XS_MODE_GOLD,
                        .tiles = r->tiles,
                        .n_tiles = r->n_tiles};
    xs_farm_cbs_t cbs = {.tile_started = cb_tile_started,
                         .tile_done = cb_tile_done,
                         .tile_failed = cb_tile_failed,
                         .worker_restarted = cb_worker_restarted,
                         .broken = cb_broken,
                         .all_done = cb_all_done,
                         .closed = cb_closed};
    r->pending++;
    if (xs_farm_start(&o, &cbs, r, &r->farm)) {
        r->pending--;
        fail(r, "cannot start the farm: out of memory");
    }
}

/* --- tiles: first tiling, or the check of stored ones --- */

static void on_checked(void *ctx, const bool *sound, const int64_t *samples, const double *seconds,
                       size_t n)
{
    xs_run_t *r = ctx;
    r->pending--;
    if (r->halted || r->ended) {
        maybe_free(r);
        return;
    }
    int kept = 0, redone = 0;
    r->samples_done = 0;
    for (size_t t = 0; t < n && (int)t < r->n_tiles; t++) {
        xs_farm_tile_t *tile = &r->tiles[t];
        if (sound[t]) {
            tile->samples = samples[t];
            tile->seconds = seconds[t];
            if (tile->state != XS_STORE_TILE_DONE) {
                tile->state = XS_STORE_TILE_DONE;
                set_tile(r, (int)t, XS_STORE_TILE_DONE, NULL, 0);
            }
            r->samples_done += tile->samples;
            kept++;
        } else if (tile->state == XS_STORE_TILE_DONE) {
            tile->state = XS_STORE_TILE_QUEUED;
            tile->samples = 0;
            set_tile(r, (int)t, XS_STORE_TILE_QUEUED, "the tile file was missing or unsound", 0);
            redone++;
        }
    }
    xs_store_job_set_samples_done(r->d->store, r->id, r->samples_done, NULL);
    xs_joblog_printf(r->d->log, r->id, r->dir, XS_JOBLOG_WORKERS,
                     "xsd: resuming: %d of %d tiles already on disk are kept, %d queued again\n",
                     kept, r->n_tiles, redone);
    fprintf(stderr, "xsd: job %s: resuming with %d of %d tiles kept\n", r->pub, kept, r->n_tiles);
    start_farm(r);
}

static void on_tiled(void *ctx, int rc, const char *error, xs_tile_rect_t *rects, int64_t *samples,
                     size_t n, int64_t total)
{
    xs_run_t *r = ctx;
    r->pending--;
    if (r->halted || r->ended) {
        free(rects);
        free(samples);
        maybe_free(r);
        return;
    }
    if (rc) {
        fail(r, error ? error : "tiling failed");
        return;
    }
    xs_store_tile_t *st = calloc(n ? n : 1, sizeof *st);
    r->tiles = calloc(n ? n : 1, sizeof *r->tiles);
    if (!st || !r->tiles) {
        free(st);
        free(rects);
        free(samples);
        fail(r, "tiling: out of memory");
        return;
    }
    for (size_t t = 0; t < n; t++) {
        st[t] = (xs_store_tile_t){.index = (int)t,
                                  .x0 = rects[t].x0,
                                  .y0 = rects[t].y0,
                                  .x1 = rects[t].x1,
                                  .y1 = rects[t].y1,
                                  .cost = rects[t].cost,
                                  .samples = samples[t]};
        r->tiles[t] = (xs_farm_tile_t){.x0 = rects[t].x0,
                                       .y0 = rects[t].y0,
                                       .x1 = rects[t].x1,
                                       .y1 = rects[t].y1,
                                       .cost = rects[t].cost,
                                       .state = XS_STORE_TILE_QUEUED,
                                       .stored_state = XS_STORE_TILE_QUEUED};
    }
    r->n_tiles = (int)n;
    xs_error_t err = {0};
    rc = xs_store_tiles_insert(r->d->store, r->id, st, n, &err);
    free(st);
    free(rects);
    free(samples);
    if (rc) {
        fail(r, err.message);
        return;
    }
    r->samples_total = total;
    r->samples_done = 0;
    xs_store_job_set_samples_total(r->d->store, r->id, total, NULL);
    xs_store_job_set_samples_done(r->d->store, r->id, 0, NULL);
    xs_jobs_publish_state(r->d, r->id);
    start_farm(r);
}

static void enter_rendering(xs_run_t *r)
{
    xs_store_job_t j = {0};
    xs_error_t err = {0};
    if (xs_store_job_get(r->d->store, r->id, &j, &err)) {
        fail(r, err.message);
        return;
    }
    int state = j.state_id;
    r->samples_total = j.samples_total;
    xs_store_job_clear(&j);
    if (state == XS_STORE_JOB_QUEUED || state == XS_STORE_JOB_PREPASS)
        set_state(r, XS_STORE_JOB_RENDERING, NULL);

    xs_store_tile_t *st = NULL;
    size_t n = 0;
    if (xs_store_tiles_get(r->d->store, r->id, &st, &n, &err)) {
        fail(r, err.message);
        return;
    }
    if (!n) {
        r->phase = XS_RUN_TILING;
        int k = 4 * r->d->cfg->workers;
        xs_tiling_opts_t o = {.job_dir = r->dir,
                              .sampling = r->sampling,
                              .width = r->width,
                              .height = r->height,
                              .k = k};
        if (xs_tiling_start(r->d->loop, &o, on_tiled, r)) {
            fail(r, "tiling: cannot queue the work");
            return;
        }
        r->pending++;
        return;
    }
    /* Stored tiles: those a dead daemon left rendering are queued again (their workers died
     * with it); files on disk decide what is done. */
    xs_store_tiles_reset_rendering(r->d->store, r->id, NULL, NULL);
    free(r->tiles);
    r->tiles = calloc(n, sizeof *r->tiles);
    xs_stitch_tile_t *ct = calloc(n, sizeof *ct);
    if (!r->tiles || !ct) {
        free(ct);
        xs_store_tiles_free(st, n);
        fail(r, "out of memory");
        return;
    }
    for (size_t t = 0; t < n; t++) {
        int s = st[t].state_id;
        if (s == XS_STORE_TILE_RENDERING)
            s = XS_STORE_TILE_QUEUED;
        r->tiles[t] = (xs_farm_tile_t){.x0 = st[t].x0,
                                       .y0 = st[t].y0,
                                       .x1 = st[t].x1,
                                       .y1 = st[t].y1,
                                       .cost = st[t].cost,
                                       .state = s,
                                       .attempts = st[t].attempts,
                                       .samples = st[t].samples,
                                       .stored_state = s};
        ct[t] = (xs_stitch_tile_t){st[t].x0, st[t].y0, st[t].x1, st[t].y1,
                                   s == XS_STORE_TILE_DONE || s == XS_STORE_TILE_QUEUED};
    }
    r->n_tiles = (int)n;
    xs_store_tiles_free(st, n);
    r->phase = XS_RUN_CHECKING;
    xs_stitch_opts_t o = {.job_dir = r->dir,
                          .job_public_id = r->pub,
                          .width = r->width,
                          .height = r->height,
                          .gold = r->sampling.mode == XS_MODE_GOLD,
                          .tiles = ct,
                          .n = n};
    int rc = xs_stitch_check(r->d->loop, &o, on_checked, r);
    free(ct);
    if (rc) {
        fail(r, "cannot queue the tile check");
        return;
    }
    r->pending++;
}

/* --- prepass --- */

static void on_prepass(void *ctx, int rc, const char *error, bool cached)
{
    xs_run_t *r = ctx;
    r->prepass = NULL;
    r->pending--;
    if (r->halted || r->ended) {
        maybe_free(r);
        return;
    }
    if (rc) {
        fail(r, error ? error : "prepass failed");
        return;
    }
    if (cached)
        fprintf(stderr, "xsd: job %s: prepass maps from the cache\n", r->pub);
    enter_rendering(r);
}

/* --- preparing the folder --- */

typedef struct prep {
    uv_work_t work;
    xs_run_t *r;
    char *job_json;
    char *scene_root;
    xs_job_limits_t lim;
    bool maps_exist;
    int rc;
    xs_error_t err;
} prep_t;

static void prep_work(uv_work_t *w)
{
    prep_t *p = w->data;
    char path[4200];
    bool complete = true;
    const char *files[] = {"scene.json", "render.json", "job.json"};
    for (int i = 0; i < 3; i++) {
        snprintf(path, sizeof path, "%s/%s", p->r->dir, files[i]);
        if (access(path, F_OK))
            complete = false;
    }
    if (!complete) {
        xs_job_t *job = NULL;
        if (!(p->rc = xs_job_parse(p->job_json, strlen(p->job_json), &p->lim, p->scene_root, &job,
                                   &p->err)))
            p->rc = xs_jobs_write_folder(p->r->dir, job, p->job_json, &p->err);
        xs_job_free(job);
    } else {
        snprintf(path, sizeof path, "%s/logs", p->r->dir);
        mkdir(path, 0755);
        snprintf(path, sizeof path, "%s/tiles", p->r->dir);
        mkdir(path, 0755);
    }
    int own = p->rc ? 0 : xs_isolation_prepare_dir(p->r->dir);
    if (own)
        p->rc = xs_error_set(&p->err, own, NULL, "cannot give %s to worker-user: %s", p->r->dir,
                             strerror(-own));
    snprintf(path, sizeof path, "%s/maps.exr", p->r->dir);
    p->maps_exist = !access(path, F_OK);
}

static void prep_after(uv_work_t *w, int status)
{
    prep_t *p = w->data;
    xs_run_t *r = p->r;
    int rc = status ? status : p->rc;
    char msg[XS_ERROR_MESSAGE_MAX + 64] = "";
    if (rc) /* uv_strerror(0) would allocate a string it never frees */
        snprintf(msg, sizeof msg, "cannot prepare the job folder: %s",
                 p->err.message[0] ? p->err.message : uv_strerror(rc));
    bool maps = p->maps_exist;
    free(p->job_json);
    free(p->scene_root);
    free(p);
    r->pending--;
    if (r->halted || r->ended) {
        maybe_free(r);
        return;
    }
    if (rc) {
        fail(r, msg);
        return;
    }
    xs_store_job_t j = {0};
    xs_error_t err = {0};
    if (xs_store_job_get(r->d->store, r->id, &j, &err)) {
        fail(r, err.message);
        return;
    }
    int state = j.state_id;
    xs_store_job_clear(&j);
    bool gold = r->sampling.mode == XS_MODE_GOLD;
    if (!gold && (state == XS_STORE_JOB_QUEUED || state == XS_STORE_JOB_PREPASS || !maps)) {
        if (state == XS_STORE_JOB_QUEUED)
            set_state(r, XS_STORE_JOB_PREPASS, NULL);
        r->phase = XS_RUN_PREPASS;
        xs_prepass_opts_t o = {.loop = r->d->loop,
                               .cfg = r->d->cfg,
                               .log = r->d->log,
                               .job_id = r->id,
                               .job_dir = r->dir,
                               .cache_dir = r->d->cache_dir,
                               .mode = r->sampling.mode,
                               .min_spp = r->sampling.min_spp,
                               .max_spp = r->sampling.max_spp,
                               .metrics = &r->d->metrics};
        if (xs_prepass_start(&o, on_prepass, r, &r->prepass)) {
            fail(r, "prepass: cannot start");
            return;
        }
        r->pending++;
        return;
    }
    enter_rendering(r);
}

int xs_run_start(xs_daemon_t *d, int64_t id, xs_run_t **out, xs_error_t *err)
{
    *out = NULL;
    xs_store_job_t j = {0};
    int rc = xs_store_job_get(d->store, id, &j, err);
    if (rc) {
        xs_store_job_clear(&j);
        return rc;
    }
    int state = j.state_id;
    if (state != XS_STORE_JOB_QUEUED && state != XS_STORE_JOB_PREPASS &&
        state != XS_STORE_JOB_RENDERING && state != XS_STORE_JOB_STITCHING) {
        xs_store_job_clear(&j);
        return xs_error_set(err, XS_ECONFLICT, NULL, "job is %s", j.state);
    }
    xs_run_t *r = calloc(1, sizeof *r);
    prep_t *p = calloc(1, sizeof *p);
    char dir[4200];
    xs_daemon_job_dir(d, id, dir, sizeof dir);
    if (!r || !p || !(r->dir = strdup(dir)) ||
        !(p->job_json = strdup(j.job_json ? j.job_json : "")) ||
        !(p->scene_root = strdup(d->cfg->scene_root))) {
        if (r)
            free(r->dir);
        if (p) {
            free(p->job_json);
            free(p->scene_root);
        }
        free(p);
        free(r);
        xs_store_job_clear(&j);
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    }
    r->d = d;
    r->id = id;
    snprintf(r->pub, sizeof r->pub, "%s", j.public_id);
    int mode = j.mode_id, op = j.op_id;
    r->sampling = (xs_sampling_t){.mode = mode < 0 ? XS_MODE_XS : (xs_mode_t)mode,
                                  .max_spp = j.max_spp,
                                  .min_spp = j.min_spp,
                                  .wx = j.wx,
                                  .ws = j.ws,
                                  .op = op < 0 ? XS_OP_ADD : (xs_op_t)op};
    r->width = j.width;
    r->height = j.height;
    r->samples_total = j.samples_total;
    r->samples_done = j.samples_done;
    xs_store_job_clear(&j);
    xs_jobs_limits(d->cfg, &p->lim);
    p->r = r;
    p->work.data = p;
    r->phase = XS_RUN_PREPARING;
    if ((rc = uv_queue_work(d->loop, &p->work, prep_work, prep_after))) {
        free(p->job_json);
        free(p->scene_root);
        free(p);
        free(r->dir);
        free(r);
        return xs_error_set(err, rc, NULL, "cannot queue work: %s", uv_strerror(rc));
    }
    r->pending = 1;
    *out = r;
    return 0;
}

void xs_run_halt(xs_run_t *r)
{
    if (r->halted || r->ended)
        return;
    r->halted = true;
    if (r->prepass)
        xs_prepass_stop(r->prepass);
    if (r->farm)
        xs_farm_stop(r->farm);
    for (int t = 0; t < r->n_tiles; t++)
        if (r->tiles[t].stored_state == XS_STORE_TILE_RENDERING &&
            r->tiles[t].state == XS_STORE_TILE_QUEUED)
            set_tile(r, t, XS_STORE_TILE_QUEUED, NULL, 0);
    maybe_free(r);
}

void xs_run_drain(xs_run_t *r)
{
    if (!r->halted && !r->ended)
        xs_farm_drain(r->farm);
}

bool xs_run_busy(const xs_run_t *r)
{
    if (r->halted || r->ended)
        return false;
    if (r->phase != XS_RUN_RENDERING)
        return true;
    return xs_farm_busy(r->farm) > 0;
}

int xs_run_workers(const xs_run_t *r)
{
    return r ? xs_farm_workers(r->farm) : 0;
}

/* --- the API's job object --- */

static void add_time(cJSON *o, const char *key, double t)
{
    if (t > 0)
        cJSON_AddNumberToObject(o, key, t);
    else
        cJSON_AddNullToObject(o, key);
}

void xs_job_live(const xs_run_t *run, double now, xs_job_live_t *out)
{
    *out = (xs_job_live_t){.workers = xs_run_workers(run)};
    if (run && run->phase == XS_RUN_RENDERING && !run->halted && !run->ended) {
        double dt = now - run->t_render;
        if (dt > 0.05)
            out->samples_per_second = (double)(run->samples_done - run->samples_at_render) / dt;
    }
}

cJSON *xs_job_json(const xs_store_job_t *j, const xs_run_t *run, const char *event)
{
    xs_job_live_t live;
    xs_job_live(run, xs_now(), &live);
    return xs_job_json_live(j, &live, event);
}

cJSON *xs_job_json_live(const xs_store_job_t *j, const xs_job_live_t *live, const char *event)
{
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    if (event)
        cJSON_AddStringToObject(o, "event", event);
    cJSON_AddStringToObject(o, "id", j->public_id);
    if (j->name)
        cJSON_AddStringToObject(o, "name", j->name);
    else
        cJSON_AddNullToObject(o, "name");
    cJSON_AddStringToObject(o, "state", j->state);
    if (j->paused_from)
        cJSON_AddStringToObject(o, "paused_from", j->paused_from);
    cJSON_AddNumberToObject(o, "priority", j->priority);
    if (j->batch_id > 0) {
        char bpub[XS_STORE_PUBLIC_ID_MAX];
        xs_store_batch_public_id(j->batch_id, bpub);
        cJSON_AddStringToObject(o, "batch", bpub);
        cJSON_AddNumberToObject(o, "batch_index", j->batch_index);
    }
    cJSON_AddStringToObject(o, "mode", j->mode);
    cJSON_AddNumberToObject(o, "max_spp", j->max_spp);
    cJSON_AddNumberToObject(o, "min_spp", j->min_spp);
    double w[2] = {j->wx, j->ws};
    cJSON_AddItemToObject(o, "weights", cJSON_CreateDoubleArray(w, 2));
    cJSON_AddStringToObject(o, "op", j->op);
    cJSON_AddNumberToObject(o, "width", j->width);
    cJSON_AddNumberToObject(o, "height", j->height);
    cJSON *tiles = cJSON_AddObjectToObject(o, "tiles");
    cJSON_AddNumberToObject(tiles, "total", (double)j->tiles_total);
    cJSON_AddNumberToObject(tiles, "done", (double)j->tiles[XS_STORE_TILE_DONE]);
    cJSON_AddNumberToObject(tiles, "failed", (double)j->tiles[XS_STORE_TILE_FAILED]);
    cJSON_AddNumberToObject(tiles, "rendering", (double)j->tiles[XS_STORE_TILE_RENDERING]);
    cJSON_AddNumberToObject(tiles, "queued", (double)j->tiles[XS_STORE_TILE_QUEUED]);
    cJSON *samples = cJSON_AddObjectToObject(o, "samples");
    cJSON_AddNumberToObject(samples, "total", (double)j->samples_total);
    cJSON_AddNumberToObject(samples, "done", (double)j->samples_done);
    double rate = live ? live->samples_per_second : 0, eta = -1;
    if (rate > 0 && j->samples_total >= j->samples_done)
        eta = (double)(j->samples_total - j->samples_done) / rate;
    cJSON_AddNumberToObject(o, "samples_per_second", rate);
    if (eta >= 0)
        cJSON_AddNumberToObject(o, "eta_seconds", eta);
    else
        cJSON_AddNullToObject(o, "eta_seconds");
    cJSON_AddNumberToObject(o, "workers", live ? live->workers : 0);
    cJSON_AddNumberToObject(o, "worker_restarts", j->worker_restarts);
    add_time(o, "created", j->created);
    add_time(o, "started", j->started);
    add_time(o, "finished", j->finished);
    cJSON *t = cJSON_AddObjectToObject(o, "timings");
    cJSON_AddNumberToObject(t, "queued", j->timings[XS_STORE_JOB_QUEUED]);
    cJSON_AddNumberToObject(t, "prepass", j->timings[XS_STORE_JOB_PREPASS]);
    cJSON_AddNumberToObject(t, "rendering", j->timings[XS_STORE_JOB_RENDERING]);
    cJSON_AddNumberToObject(t, "stitching", j->timings[XS_STORE_JOB_STITCHING]);
    cJSON_AddNumberToObject(t, "paused", j->timings[XS_STORE_JOB_PAUSED]);
    if (j->error)
        cJSON_AddStringToObject(o, "error", j->error);
    else
        cJSON_AddNullToObject(o, "error");
    return o;
}

void xs_jobs_publish_state(xs_daemon_t *d, int64_t id)
{
    if (!xs_events_count(d->events))
        return;
    xs_store_job_t j = {0};
    xs_error_t err = {0};
    if (xs_store_job_get(d->store, id, &j, &err)) {
        xs_store_job_clear(&j);
        return;
    }
    xs_persist_retry_overlay(&j);
    cJSON *o = xs_job_json(&j, xs_sched_find(d, id), "state");
    bool final = xs_job_state_final(j.state_id);
    xs_store_job_clear(&j);
    if (!o)
        return;
    char *s = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    if (s)
        xs_events_publish(d->events, id, s, final);
    free(s);
}
