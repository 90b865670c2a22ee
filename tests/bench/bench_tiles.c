/*
 * Balanced against equal-area tiles (issue 4, "Benchmarks"), as a measured simulation: xsd has
 * no switch that makes it dispatch the equal-area grid, so this program does what its tiler
 * step does (daemon/tiling.c) for both tilers and times the tiles with the real renderer.
 *
 *   bench_tiles --worker XSWORKER --scene SCENE.json --maps MAPS.exr [--name NAME]
 *               [--base-maps OLD_MAPS.exr] [--terms FILE.csv]
 *               [--mode xs|x|s] [--max-spp N] [--min-spp N] [--workers 2,3]
 *               [--tiles-per-worker 4] [--tile-reps 3] [--tmp DIR] [--list]
 *
 * (--list prints the distinct tiles in the order of the per-tile figures, each with the W
 * whose tilings first had it, and renders nothing.)
 *
 * 1. The per-pixel cost is what the daemon balances: daemon/tiling.h's xs_tiling_cost of the
 *    maps, that is spp(p) from proto/xsmap.h's xs_spp_map (the maps' xs.X and xs.S, the job's
 *    sampling) times the prepass's measured xs.cost, plus the per-pixel cost and the light
 *    shares at their anchors. --base-maps: maps made by an earlier xsworker (before the
 *    measured cost model), whose cost map (spp x its xs.cost) is tiled and judged beside it
 *    on the same rendered tiles: before and after in one run, with one renderer and clock.
 * 2. For each W in --workers, K = tiles-per-worker x W tiles, cut by xs_tiler_split (what xsd
 *    dispatches; with --base-maps also of the base cost map) and by xs_tiler_equal_area (the
 *    uniform grid), all in dispatch order.
 * 3. Every distinct tile is rendered --tile-reps times by `xsworker render --tile X0,Y0,X1,Y1
 *    --threads 1` (one thread: one farm worker, which xsd starts with --threads 1), in passes
 *    over all the tiles, so a tile's repetitions lie far apart in time. Its time
 *    is the least CPU time (user + system, from wait4) of those processes minus the least
 *    CPU time of a process that renders a single pixel: what the tile costs beyond the
 *    process start, scene load and BVH build that a farm worker pays once per job. CPU time
 *    rather than the clock because on a shared machine a single-threaded process's wall time
 *    also holds the time it waited for a core (measured here: up to +40% on one tile under
 *    load, against a few % for CPU time). The clock-based figure is kept as a check: the
 *    least xs.render_seconds (the worker's own wall clock around the render) of the same
 *    processes, with which the whole simulation is repeated in one line.
 *    How well the cost map predicts time: over all tiles rendered, each tile's predicted
 *    over actual CPU time relative to the pooled ratio (sum of predictions over sum of
 *    times; 1 = exactly as predicted), min and max, and every tile's value; the same for the
 *    base cost map, the samples alone and the area, for comparison. --terms appends one CSV
 *    row per rendered tile with its CPU time and its summed work counts (the maps must come
 *    from `xsworker prepass --cost-terms`), which is what tests/bench/cost_fit.py fits the
 *    cost model's weights on.
 * 4. Dispatch is simulated as xsd does it: W workers start together, tiles go out largest
 *    (estimated cost) first, each to the worker that is free first. Makespan is when the
 *    last worker finishes; a worker's busy time is the sum of its tiles' times; max/mean
 *    busy is 1 for a perfect balance (with greedy dispatch and no idle gaps, max busy equals
 *    the makespan).
 *
 * Output: a table on stdout and, last, one JSON line with every figure. Exit 0, 1 if a
 * render or a file fails, 2 on bad usage.
 */
#include <errno.h>
#include <spawn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "../../proto/exr.h"
#include "../../proto/lightsum.h"
#include "../../proto/xsmap.h"
#include "tiler.h"
#include "tiling.h"

extern char **environ;

#define MAX_W 16

/* The clocks a tile is timed with. */
enum { TIME_CPU, TIME_RENDER_WALL, N_TIMES };

/* The predictors of a tile's time that are judged. */
enum { PRED_COST, PRED_BASE, PRED_SAMPLES, PRED_AREA, N_PRED };
static const char *const pred_name[N_PRED] = {"cost map", "base cost map", "samples alone", "area"};

/* The work terms of --terms: camera samples, pixels, then (camera and light paths together)
 * closest-hit rays, shadow rays, majorant cells, density ns, and light paths, the film
 * pixels of the light shares carried (each share writes a full-film image), and the camera
 * paths' closest-hit rays times the lights each weighs for equiangular sampling. */
#define N_TERMS 9
static const char *const term_name[N_TERMS] = {"samples",     "pixels",       "isect",
                                               "occl",        "dda",          "density_ns",
                                               "light_paths", "share_pixels", "isect_lights"};

typedef struct rendered {
    int x0, y0, x1, y1;
    double pred[N_PRED]; /* sums over the tile */
    double terms[N_TERMS];
    double seconds[N_TIMES]; /* CPU beyond the 1-pixel process; xs.render_seconds (least) */
    double best_cpu;         /* least CPU time of its processes so far */
    int run;                 /* the --workers entry whose tilings first had it */
} rendered_t;

typedef struct opts {
    const char *worker, *scene, *maps, *name, *tmp, *base_maps, *terms;
    xs_sampling_t sampling;
    int workers[MAX_W];
    int n_workers;
    int per_worker;
    int reps;
    int list; /* --list: print the distinct tiles (W first met, rectangle) and render none */
} opts_t;

typedef struct sim {
    size_t tiles;
    double makespan, max_busy, mean_busy, total;
    double cost_spread; /* max tile cost / mean tile cost: the model's own view */
    double time_spread; /* max tile time / mean tile time */
} sim_t;

static rendered_t *cache;
static size_t n_cache, cap_cache;
static int n_renders;
static double wall_sum, cpu_sum;  /* over every tile process, for the overhead figure */
static double base_cpu;           /* least CPU time of a 1-pixel render */
static const uint16_t *spp_map;   /* the frame's spp, for the tiles' sample counts */
static const float *cost_maps[2]; /* the cost maps tiled: measured, base (or NULL) */
static const float *term_ch[4];   /* per-sample isect, occl, dda, density_ns, or NULL */
static double lt_terms[4];        /* the same per light path */
static uint64_t light_paths;      /* the frame's */
static double ray_lights;         /* the maps' xs.cost.ray_lights */
static int frame_w, frame_h;

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void usage(void)
{
    fprintf(stderr,
            "usage: bench_tiles --worker XSWORKER --scene SCENE.json --maps MAPS.exr "
            "[--name NAME]\n"
            "                   [--base-maps OLD_MAPS.exr] [--terms FILE.csv]\n"
            "                   [--mode xs|x|s] [--max-spp N] [--min-spp N] [--workers 2,3]\n"
            "                   [--tiles-per-worker 4] [--tile-reps 3] [--tmp DIR] [--list]\n");
    exit(2);
}

static int parse_int(const char *s, int lo, int hi, int *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi)
        return -1;
    *out = (int)v;
    return 0;
}

static void parse_args(int argc, char **argv, opts_t *o)
{
    memset(o, 0, sizeof *o);
    o->sampling = (xs_sampling_t){
        .mode = XS_MODE_XS, .max_spp = 16, .min_spp = 1, .wx = 0.5, .ws = 0.5, .op = XS_OP_ADD};
    o->workers[0] = 2;
    o->workers[1] = 3;
    o->n_workers = 2;
    o->per_worker = 4;
    o->reps = 3;
    o->tmp = "/tmp";
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--list")) {
            o->list = 1;
            continue;
        }
        if (!v)
            usage();
        i++;
        if (!strcmp(a, "--worker")) {
            o->worker = v;
        } else if (!strcmp(a, "--scene")) {
            o->scene = v;
        } else if (!strcmp(a, "--maps")) {
            o->maps = v;
        } else if (!strcmp(a, "--name")) {
            o->name = v;
        } else if (!strcmp(a, "--base-maps")) {
            o->base_maps = v;
        } else if (!strcmp(a, "--terms")) {
            o->terms = v;
        } else if (!strcmp(a, "--tmp")) {
            o->tmp = v;
        } else if (!strcmp(a, "--mode")) {
            int m = xs_mode_parse(v);
            if (m != XS_MODE_XS && m != XS_MODE_X && m != XS_MODE_S) {
                fprintf(stderr, "bench_tiles: --mode: xs, x or s, got %s\n", v);
                exit(2);
            }
            o->sampling.mode = (xs_mode_t)m;
        } else if (!strcmp(a, "--max-spp")) {
            if (parse_int(v, 1, 65535, &o->sampling.max_spp))
                usage();
        } else if (!strcmp(a, "--min-spp")) {
            if (parse_int(v, 1, 65535, &o->sampling.min_spp))
                usage();
        } else if (!strcmp(a, "--tiles-per-worker")) {
            if (parse_int(v, 1, 64, &o->per_worker))
                usage();
        } else if (!strcmp(a, "--tile-reps")) {
            if (parse_int(v, 1, 100, &o->reps))
                usage();
        } else if (!strcmp(a, "--workers")) {
            char buf[128];
            snprintf(buf, sizeof buf, "%s", v);
            o->n_workers = 0;
            for (char *save, *t = strtok_r(buf, ",", &save); t; t = strtok_r(NULL, ",", &save)) {
                if (o->n_workers == MAX_W || parse_int(t, 1, 64, &o->workers[o->n_workers]))
                    usage();
                o->n_workers++;
            }
            if (!o->n_workers)
                usage();
        } else {
            usage();
        }
    }
    if (!o->worker || !o->scene || !o->maps)
        usage();
    if (o->sampling.min_spp > o->sampling.max_spp)
        o->sampling.min_spp = o->sampling.max_spp;
    if (!o->name) {
        const char *s = strrchr(o->scene, '/');
        o->name = s ? s + 1 : o->scene;
    }
}

/* One `xsworker render --tile` process: its CPU time (user + system), its wall time and the
 * xs.render_seconds it wrote. */
static int render_once(const opts_t *o, const char *rect, double *cpu, double *wall, double *render)
{
    char spp[16], minspp[16], out[4200];
    snprintf(spp, sizeof spp, "%d", o->sampling.max_spp);
    snprintf(minspp, sizeof minspp, "%d", o->sampling.min_spp);
    snprintf(out, sizeof out, "%s/bench-tile-%d.exr", o->tmp, (int)getpid());
    char *argv[] = {(char *)o->worker,
                    "render",
                    (char *)o->scene,
                    "-o",
                    out,
                    "--mode",
                    (char *)xs_mode_name(o->sampling.mode),
                    "--max-spp",
                    spp,
                    "--min-spp",
                    minspp,
                    "--maps",
                    (char *)o->maps,
                    "--tile",
                    (char *)rect,
                    "--threads",
                    "1",
                    "--quiet",
                    NULL};
    double t0 = now();
    pid_t pid;
    int rc = posix_spawn(&pid, o->worker, NULL, NULL, argv, environ);
    if (rc) {
        fprintf(stderr, "bench_tiles: cannot start %s: %s\n", o->worker, strerror(rc));
        return 1;
    }
    int status;
    struct rusage ru;
    while (wait4(pid, &status, 0, &ru) < 0)
        if (errno != EINTR) {
            perror("bench_tiles: wait4");
            return 1;
        }
    *wall = now() - t0;
    *cpu = (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
           (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
    if (!WIFEXITED(status) || WEXITSTATUS(status)) {
        fprintf(stderr, "bench_tiles: xsworker render --tile %s failed (status %d)\n", rect,
                status);
        return 1;
    }
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    if (xs_exr_read(out, &img, &err)) {
        fprintf(stderr, "bench_tiles: %s\n", err.message);
        return 1;
    }
    const xs_image_attr_t *a = xs_image_get_attr(img, "xs.render_seconds");
    rc = !a || a->type != XS_ATTR_DOUBLE;
    if (rc)
        fprintf(stderr, "bench_tiles: %s has no xs.render_seconds\n", out);
    else
        *render = a->d;
    xs_image_free(img);
    unlink(out);
    return rc;
}

/* The tile's entry, made (with its predictors and terms, not yet rendered) when it is new:
 * tilings share rectangles, and each is rendered once per pass. */
static int add_tile(const xs_tile_rect_t *t, int run, rendered_t **out)
{
    for (size_t i = 0; i < n_cache; i++)
        if (cache[i].x0 == t->x0 && cache[i].y0 == t->y0 && cache[i].x1 == t->x1 &&
            cache[i].y1 == t->y1) {
            *out = &cache[i];
            return 0;
        }
    if (n_cache == cap_cache) {
        size_t cap = cap_cache ? 2 * cap_cache : 64;
        rendered_t *c = realloc(cache, cap * sizeof *c);
        if (!c) {
            fprintf(stderr, "bench_tiles: out of memory\n");
            return 1;
        }
        cache = c;
        cap_cache = cap;
    }
    rendered_t *e = &cache[n_cache++];
    *e = (rendered_t){.x0 = t->x0, .y0 = t->y0, .x1 = t->x1, .y1 = t->y1, .run = run};
    for (int y = t->y0; y < t->y1; y++)
        for (int x = t->x0; x < t->x1; x++) {
            size_t i = (size_t)y * frame_w + x;
            double spp = spp_map[i];
            for (int k = 0; k < 2; k++)
                e->pred[PRED_COST + k] += cost_maps[k] ? cost_maps[k][i] : 0.0;
            e->pred[PRED_SAMPLES] += spp;
            e->terms[0] += spp;
            for (int k = 0; k < 4 && term_ch[0]; k++)
                e->terms[2 + k] += spp * term_ch[k][i];
            if (term_ch[0])
                e->terms[8] += spp * term_ch[0][i] * ray_lights;
        }
    e->pred[PRED_AREA] = (double)(t->x1 - t->x0) * (double)(t->y1 - t->y0);
    e->terms[1] = e->pred[PRED_AREA];
    for (int s = 0; s < XS_LIGHTSUM_SHARES; s++)
        if (xs_lightsum_carries(frame_w, frame_h, s, t->x0, t->y0, t->x1, t->y1)) {
            double paths = (double)(light_paths * (uint64_t)(s + 1) / XS_LIGHTSUM_SHARES -
                                    light_paths * (uint64_t)s / XS_LIGHTSUM_SHARES);
            e->terms[6] += paths;
            e->terms[7] += (double)frame_w * (double)frame_h;
            for (int k = 0; k < 4; k++)
                e->terms[2 + k] += paths * lt_terms[k];
        }
    *out = e;
    return 0;
}

/* Renders every tile --tile-reps times, in passes over all of them (a pass also renders the
 * single pixel (0, 0), the process overhead), so that the repetitions of a tile lie minutes
 * apart and a burst of load from elsewhere on a shared machine cannot spoil all of them; each
 * tile keeps its least times. */
static int render_all(const opts_t *o)
{
    for (int r = 0; r < o->reps; r++) {
        double cpu, wall, render;
        if (render_once(o, "0,0,1,1", &cpu, &wall, &render))
            return 1;
        if (r == 0 || cpu < base_cpu)
            base_cpu = cpu;
        for (size_t i = 0; i < n_cache; i++) {
            rendered_t *e = &cache[i];
            char rect[80];
            snprintf(rect, sizeof rect, "%d,%d,%d,%d", e->x0, e->y0, e->x1, e->y1);
            if (render_once(o, rect, &cpu, &wall, &render))
                return 1;
            if (r == 0 || cpu < e->best_cpu)
                e->best_cpu = cpu;
            if (r == 0 || render < e->seconds[TIME_RENDER_WALL])
                e->seconds[TIME_RENDER_WALL] = render;
            wall_sum += wall;
            cpu_sum += cpu;
            n_renders++;
        }
    }
    for (size_t i = 0; i < n_cache; i++)
        cache[i].seconds[TIME_CPU] =
            cache[i].best_cpu > base_cpu ? cache[i].best_cpu - base_cpu : 0;
    return 0;
}

/* Greedy largest-first dispatch of the tiles (already in dispatch order) to w workers, with
 * the tiles' times on the given clock. */
static int simulate(const xs_tile_rect_t *tiles, size_t n, int w, int which, sim_t *s)
{
    double busy[64] = {0};
    double cost_sum = 0, cost_max = 0, time_max = 0;
    memset(s, 0, sizeof *s);
    s->tiles = n;
    for (size_t i = 0; i < n; i++) {
        rendered_t *r;
        if (add_tile(&tiles[i], -1, &r))
            return 1;
        double t = r->seconds[which];
        int best = 0;
        for (int k = 1; k < w; k++)
            if (busy[k] < busy[best])
                best = k;
        busy[best] += t;
        s->total += t;
        if (t > time_max)
            time_max = t;
        cost_sum += tiles[i].cost;
        if (tiles[i].cost > cost_max)
            cost_max = tiles[i].cost;
    }
    for (int k = 0; k < w; k++)
        if (busy[k] > s->max_busy)
            s->max_busy = busy[k];
    s->makespan = s->max_busy;
    s->mean_busy = s->total / w;
    s->cost_spread = cost_sum > 0 ? cost_max / (cost_sum / (double)n) : 0;
    s->time_spread = s->total > 0 ? time_max / (s->total / (double)n) : 0;
    return 0;
}

/* A tile's prediction over its CPU time, relative to the pooled ratio (sum of predictions
 * over sum of times): 1 for a perfect predictor; 0 for a tile that took no time. */
static double pred_ratio(const rendered_t *r, int which)
{
    double ts = 0, ps = 0;
    for (size_t i = 0; i < n_cache; i++) {
        ts += cache[i].seconds[TIME_CPU];
        ps += cache[i].pred[which];
    }
    double t = r->seconds[TIME_CPU];
    return t > 0 && ps > 0 ? (r->pred[which] / t) / (ps / ts) : 0;
}

/* Min and max of pred_ratio over every rendered tile. */
static void cost_fit(int which, double *lo, double *hi)
{
    *lo = *hi = 0;
    for (size_t i = 0; i < n_cache; i++) {
        double r = pred_ratio(&cache[i], which);
        if (i == 0 || r < *lo)
            *lo = r;
        if (i == 0 || r > *hi)
            *hi = r;
    }
}

/* Min and max of pred_ratio over the tiles the tilings of --workers entry `run` have (each of
 * them, rendered once, belongs to the first entry whose tilings had it). */
static void cost_fit_run(int which, int run, double *lo, double *hi)
{
    int first = 1;
    *lo = *hi = 0;
    for (size_t i = 0; i < n_cache; i++) {
        if (cache[i].run != run)
            continue;
        double r = pred_ratio(&cache[i], which);
        if (first || r < *lo)
            *lo = r;
        if (first || r > *hi)
            *hi = r;
        first = 0;
    }
}

/* --terms: one row per rendered tile. */
static int write_terms(const opts_t *o)
{
    FILE *f = fopen(o->terms, "a");
    if (!f) {
        fprintf(stderr, "bench_tiles: cannot open %s: %s\n", o->terms, strerror(errno));
        return 1;
    }
    if (ftell(f) == 0) {
        fprintf(f, "scene,x0,y0,x1,y1,cpu_s");
        for (int k = 0; k < N_TERMS; k++)
            fprintf(f, ",%s", term_name[k]);
        fprintf(f, "\n");
    }
    for (size_t i = 0; i < n_cache; i++) {
        const rendered_t *r = &cache[i];
        fprintf(f, "%s,%d,%d,%d,%d,%.6f", o->name, r->x0, r->y0, r->x1, r->y1,
                r->seconds[TIME_CPU]);
        for (int k = 0; k < N_TERMS; k++)
            fprintf(f, ",%.6g", r->terms[k]);
        fprintf(f, "\n");
    }
    return fclose(f) ? 1 : 0;
}

static double ratio(double a, double b)
{
    return b > 0 ? a / b : 0;
}

static void print_sim(const char *what, const sim_t *s)
{
    printf("    %-11s %3zu tiles  makespan %7.3f s  busy max %7.3f / mean %7.3f s = %.3f  "
           "tile time max/mean %.2f  (cost max/mean %.2f)\n",
           what, s->tiles, s->makespan, s->max_busy, s->mean_busy, ratio(s->max_busy, s->mean_busy),
           s->time_spread, s->cost_spread);
}

static void json_sim(const char *what, const sim_t *s)
{
    printf("\"%s\":{\"tiles\":%zu,\"makespan_s\":%.4f,\"max_busy_s\":%.4f,\"mean_busy_s\":%.4f,"
           "\"max_over_mean_busy\":%.4f,\"tile_time_max_over_mean\":%.4f,"
           "\"tile_cost_max_over_mean\":%.4f}",
           what, s->tiles, s->makespan, s->max_busy, s->mean_busy, ratio(s->max_busy, s->mean_busy),
           s->time_spread, s->cost_spread);
}

/* Reads maps and checks they are a full frame with xs.X and xs.S. */
static xs_image_t *read_maps(const char *path)
{
    xs_error_t err = {0};
    xs_image_t *m = NULL;
    if (xs_exr_read(path, &m, &err)) {
        fprintf(stderr, "bench_tiles: %s\n", err.message);
        return NULL;
    }
    if (xs_image_channel(m, "xs.X") < 0 || xs_image_channel(m, "xs.S") < 0 || m->x0 || m->y0 ||
        m->x1 != m->width || m->y1 != m->height) {
        fprintf(stderr, "bench_tiles: %s is not a full map with xs.X and xs.S\n", path);
        xs_image_free(m);
        return NULL;
    }
    return m;
}

static double attr_d(const xs_image_t *m, const char *name)
{
    const xs_image_attr_t *a = xs_image_get_attr(m, name);
    return a && a->type == XS_ATTR_DOUBLE ? a->d : 0.0;
}

enum { TILING_BALANCED, TILING_BASE, TILING_EQUAL, N_TILINGS };
static const char *const tiling_name[N_TILINGS] = {"balanced", "base-bal.", "equal-area"};
static const char *const tiling_json[N_TILINGS] = {"balanced", "balanced_base", "equal_area"};

int main(int argc, char **argv)
{
    opts_t o;
    parse_args(argc, argv, &o);
    xs_error_t err = {0};
    xs_image_t *maps = read_maps(o.maps), *base = NULL;
    if (!maps || (o.base_maps && !(base = read_maps(o.base_maps))))
        return 1;
    int W = maps->width, H = maps->height;
    if (base && (base->width != W || base->height != H)) {
        fprintf(stderr, "bench_tiles: %s is %dx%d, %s %dx%d\n", o.base_maps, base->width,
                base->height, o.maps, W, H);
        return 1;
    }
    size_t n = (size_t)W * H;
    uint16_t *spp = malloc(n * sizeof *spp), *spp_base = malloc(n * sizeof *spp_base);
    float *cost = malloc(n * sizeof *cost), *cost_base = malloc(n * sizeof *cost_base);
    if (!spp || !cost || !spp_base || !cost_base) {
        fprintf(stderr, "bench_tiles: out of memory\n");
        return 1;
    }
    int cx = xs_image_channel(maps, "xs.X"), cs = xs_image_channel(maps, "xs.S");
    xs_spp_map(&o.sampling, maps->data[cx], maps->data[cs], n, NULL, spp);
    xs_tiling_cost_info_t info;
    xs_tiling_cost(maps, spp, 0, W, H, cost, &info);
    if (base) {
        /* The base maps' spp should be the new ones' (same X and S); their own is used for
         * their own cost map, exactly as the base daemon would have. */
        int bx = xs_image_channel(base, "xs.X"), bs = xs_image_channel(base, "xs.S");
        xs_spp_map(&o.sampling, base->data[bx], base->data[bs], n, NULL, spp_base);
        xs_tiling_cost(base, spp_base, 0, W, H, cost_base, NULL);
        if (memcmp(spp, spp_base, n * sizeof *spp))
            fprintf(stderr, "bench_tiles: note: the base maps give other spp than the new\n");
    }
    spp_map = spp;
    cost_maps[0] = cost;
    cost_maps[1] = base ? cost_base : NULL;
    frame_w = W;
    frame_h = H;
    light_paths = info.light_paths;
    static const char *const tn[4] = {"xs.cost.isect", "xs.cost.occl", "xs.cost.dda",
                                      "xs.cost.density_ns"};
    static const char *const ltn[4] = {"xs.cost.lt_isect", "xs.cost.lt_occl", "xs.cost.lt_dda",
                                       "xs.cost.lt_density_ns"};
    for (int k = 0; k < 4; k++) {
        int c = xs_image_channel(maps, tn[k]);
        term_ch[k] = c >= 0 ? maps->data[c] : NULL;
        lt_terms[k] = attr_d(maps, ltn[k]);
    }
    const xs_image_attr_t *rl = xs_image_get_attr(maps, "xs.cost.ray_lights");
    ray_lights = rl && rl->type == XS_ATTR_INT ? (double)rl->i : 0.0;
    if (o.terms && !term_ch[0]) {
        fprintf(stderr, "bench_tiles: --terms needs maps from xsworker prepass --cost-terms\n");
        return 1;
    }
    double light_share = 0;
    for (size_t i = 0; i < n; i++)
        light_share += cost[i];
    light_share = light_share > 0 ? info.light_ns / light_share : 0;
    printf("%s: %dx%d, mode %s, max %d spp, %.2f spp mean, cost model %d%s; %llu light paths "
           "(%.1f%% of the predicted time, on the tiles of the 4 anchors)\n",
           o.name, W, H, xs_mode_name(o.sampling.mode), o.sampling.max_spp,
           (double)info.samples / (double)n, info.model, base ? ", base maps given" : "",
           (unsigned long long)info.light_paths, 100.0 * light_share);
    /* Every tiling first, then every distinct tile rendered in passes, then the dispatch of
     * each tiling simulated with those times. */
    sim_t sims[MAX_W][N_TIMES][N_TILINGS]; /* [run][clock][tiling] */
    xs_tile_rect_t *tl[MAX_W][N_TILINGS] = {{0}};
    size_t nt[MAX_W][N_TILINGS] = {{0}};
    int k_of[MAX_W];
    for (int r = 0; r < o.n_workers; r++) {
        int k = o.per_worker * o.workers[r];
        k_of[r] = k;
        if (xs_tiler_split(cost, W, H, k, XS_TILER_MIN_SIZE, &tl[r][TILING_BALANCED],
                           &nt[r][TILING_BALANCED], &err) ||
            (base && xs_tiler_split(cost_base, W, H, k, XS_TILER_MIN_SIZE, &tl[r][TILING_BASE],
                                    &nt[r][TILING_BASE], &err)) ||
            xs_tiler_equal_area(cost, W, H, k, XS_TILER_MIN_SIZE, &tl[r][TILING_EQUAL],
                                &nt[r][TILING_EQUAL], &err)) {
            fprintf(stderr, "bench_tiles: tiler: %s\n", err.message);
            return 1;
        }
        for (int t = 0; t < N_TILINGS; t++)
            for (size_t i = 0; i < nt[r][t]; i++) {
                rendered_t *e;
                if (add_tile(&tl[r][t][i], r, &e))
                    return 1;
            }
    }
    if (o.list) {
        for (size_t i = 0; i < n_cache; i++)
            printf("%d %d,%d,%d,%d\n", o.workers[cache[i].run], cache[i].x0, cache[i].y0,
                   cache[i].x1, cache[i].y1);
        return 0;
    }
    if (render_all(&o))
        return 1;
    for (int r = 0; r < o.n_workers; r++) {
        int w = o.workers[r];
        for (int c = 0; c < N_TIMES; c++)
            for (int t = 0; t < N_TILINGS; t++)
                if (tl[r][t] && simulate(tl[r][t], nt[r][t], w, c, &sims[r][c][t]))
                    return 1;
        const sim_t *b = &sims[r][TIME_CPU][TILING_BALANCED];
        const sim_t *e = &sims[r][TIME_CPU][TILING_EQUAL];
        printf("  W = %d, K = %d (tile CPU seconds):\n", w, k_of[r]);
        for (int t = 0; t < N_TILINGS; t++)
            if (tl[r][t])
                print_sim(tiling_name[t], &sims[r][TIME_CPU][t]);
        printf("    balanced makespan = %.3f x ideal (total/W %.3f s), %.3f x equal-area's",
               ratio(b->makespan, b->mean_busy), b->mean_busy, ratio(b->makespan, e->makespan));
        if (base) {
            const sim_t *bb = &sims[r][TIME_CPU][TILING_BASE];
            printf("; base: %.3f x ideal, %.3f x equal-area's", ratio(bb->makespan, bb->mean_busy),
                   ratio(bb->makespan, e->makespan));
        }
        printf("; by the render's wall clock: %.3f x equal-area's\n",
               ratio(sims[r][TIME_RENDER_WALL][TILING_BALANCED].makespan,
                     sims[r][TIME_RENDER_WALL][TILING_EQUAL].makespan));
        double lo, hi, blo, bhi;
        cost_fit_run(PRED_COST, r, &lo, &hi);
        cost_fit_run(PRED_BASE, r, &blo, &bhi);
        printf("    predicted/actual of the tiles first met at this W: cost map %.2f to %.2f", lo,
               hi);
        if (base)
            printf(", base cost map %.2f to %.2f", blo, bhi);
        printf("\n");
        for (int t = 0; t < N_TILINGS; t++)
            free(tl[r][t]);
    }
    double fit_lo[N_PRED], fit_hi[N_PRED];
    for (int p = 0; p < N_PRED; p++)
        cost_fit(p, &fit_lo[p], &fit_hi[p]);
    double overhead_wall = n_renders ? wall_sum / n_renders : 0;
    double overhead_cpu = n_renders ? cpu_sum / n_renders : 0;
    printf("  %zu distinct tiles x %d renders; the 1-pixel process (start, scene load, BVH, EXR"
           " write) costs %.3f CPU s, subtracted; mean tile process %.3f s wall, %.3f s CPU\n",
           n_cache, o.reps, base_cpu, overhead_wall, overhead_cpu);
    printf("  how well each predicts a tile's CPU time (predicted / actual relative to the pooled"
           " ratio, min to max; 1 to 1 is perfect):\n   ");
    for (int p = 0; p < N_PRED; p++)
        if (p != PRED_BASE || base)
            printf(" %s %.2f to %.2f%s", pred_name[p], fit_lo[p], fit_hi[p],
                   p + 1 < N_PRED ? "," : "\n");
    for (int p = 0; p < 2; p++) {
        if (p == PRED_BASE && !base)
            continue;
        printf("    each tile, %s:", pred_name[p]);
        for (size_t i = 0; i < n_cache; i++)
            printf(" %.2f", pred_ratio(&cache[i], p));
        printf("\n");
    }
    if (o.terms && write_terms(&o)) {
        fprintf(stderr, "bench_tiles: cannot write %s\n", o.terms);
        return 1;
    }
    printf("{\"scene\":\"%s\",\"width\":%d,\"height\":%d,\"mode\":\"%s\",\"max_spp\":%d,"
           "\"method\":\"simulation: each tile rendered %d times (in passes over all tiles) by "
           "xsworker render --tile --threads 1, its time the least CPU time minus a 1-pixel "
           "render's; greedy "
           "largest-first dispatch to W workers simulated\","
           "\"distinct_tiles\":%zu,\"base_cpu_s\":%.4f,\"cost_model\":%d,\"light_paths\":%llu,"
           "\"pred_over_actual\":{",
           o.name, W, H, xs_mode_name(o.sampling.mode), o.sampling.max_spp, o.reps, n_cache,
           base_cpu, info.model, (unsigned long long)info.light_paths);
    static const char *const pj[N_PRED] = {"cost", "base_cost", "samples", "area"};
    for (int p = 0; p < N_PRED; p++)
        printf("%s\"%s\":[%.4f,%.4f]", p ? "," : "", pj[p], base || p != PRED_BASE ? fit_lo[p] : 0,
               base || p != PRED_BASE ? fit_hi[p] : 0);
    printf("},\"runs\":[");
    for (int r = 0; r < o.n_workers; r++) {
        printf("%s{\"workers\":%d,\"k\":%d", r ? "," : "", o.workers[r], k_of[r]);
        for (int t = 0; t < N_TILINGS; t++) {
            if (t == TILING_BASE && !base)
                continue;
            putchar(',');
            json_sim(tiling_json[t], &sims[r][TIME_CPU][t]);
        }
        const sim_t *b = &sims[r][TIME_CPU][TILING_BALANCED];
        const sim_t *e = &sims[r][TIME_CPU][TILING_EQUAL];
        printf(",\"makespan_over_ideal\":%.4f,\"makespan_ratio\":%.4f,"
               "\"makespan_ratio_render_wall\":%.4f}",
               ratio(b->makespan, b->mean_busy), ratio(b->makespan, e->makespan),
               ratio(sims[r][TIME_RENDER_WALL][TILING_BALANCED].makespan,
                     sims[r][TIME_RENDER_WALL][TILING_EQUAL].makespan));
    }
    printf("]}\n");
    free(spp);
    free(spp_base);
    free(cost);
    free(cost_base);
    free(cache);
    xs_image_free(maps);
    xs_image_free(base);
    return 0;
}
