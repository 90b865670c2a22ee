/*
 * The renderer benchmark: how fast the path tracer runs on a fixed built-in room, compared
 * with what Embree alone can do on the same frame, and how much time each of the renderer's
 * shortcuts saves. Run by `meson test --benchmark --suite bench` and `ninja bench`; work is
 * multiplied by the bench_scale option (or `--scale N`).
 *
 *   1. Primary rays: every pixel centre of the frame traced with xs_geom_intersect in a tight
 *      loop, on 1 and 2 threads (rows interleaved over the threads).
 *   2. Paths: xs_render of the frame on 1 and 2 threads, samples/s and rays/s, set against a
 *      raw mix of rays like the integrator's: jittered primary rays, cosine-distributed
 *      closest-hit rays and occluded rays towards the lights, both from random surface points
 *      found by primary rays. The proportions of the mix are not guessed: a counting render
 *      first tallies the integrator's intersect and occluded calls (the link wraps both
 *      functions, see meson.build), so "ratio" compares like with like.
 *   3. Each skip as the same render timed with and without it: the majorant grids over a
 *      sparse noise medium, closed-form homogeneous media against ray marching, and no medium
 *      against an unreachable one (the volume code runs and contributes nothing). For the
 *      grids also what tracking pays for: the mean majorant of the density lookups over the
 *      mean sigma_t (issue 17's figure: 25.1 with the lattice bounds of main 786b803, target
 *      <= 3), and the density lookups per sample counted in both renders (the link wraps
 *      xs_density_eval too).
 *
 * Every timing is the best of RUNS runs, all printed; the runs of configurations that are
 * compared with each other are interleaved, so a change of load hits them alike. Each run
 * also records its process CPU time: a run that got less than CONTENDED_BELOW of its threads'
 * wall time shared the CPUs with something else and is marked, and comparisons are printed by
 * CPU time as well. Results go to stdout as aligned text, then one JSON line. Missing a target
 * is reported, never a failure: the exit code is 0 unless a scene fails to build or render.
 */
#include <inttypes.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../../proto/image.h"
#include "../../proto/scene.h"
#include "../../worker/render.h"
#include "../../worker/sampling.h"
#include "../../worker/world.h"

#ifndef XS_BENCH_SCALE
#define XS_BENCH_SCALE 1
#endif

#define RUNS 3
#define MAX_THREADS 2
#define RAW_STREAM 0x62656e63u /* "benc": keeps the raw mix's numbers apart from renders' */

/* Work per timing at scale 1: each run takes 0.3 to 2.5 s and the whole benchmark under a
 * minute on an idle two-core server (about 1.5 minutes when other work shares the CPUs). */
#define PRIMARY_REPS 100 /* passes over the frame per primary-ray run */
#define PATH_SPP 16      /* no-medium room, 1 and 2 threads */
#define MIX_SPP 16       /* raw mix: primary rays per pixel, each with its bounces and shadows */
#define MEDIUM_SPP 4     /* room with the sparse noise medium, 1 and 2 threads */
#define GRID_SPP 2       /* skip (a): majorant grid on / off */
#define HOMOG_SPP 4      /* skip (b): closed form / marching */
#define EMPTY_SPP 16     /* skip (c): no medium / unreachable medium */

/* ---- the scene ------------------------------------------------------------------------ */

/* A room open towards the camera's back: floor (large, so nothing passes under it), ceiling,
 * three walls, four spheres (diffuse, rough metal, plastic, glass), a point light and an area
 * light under the ceiling. The media and the integrator block are appended per variant. */
static const char ROOM[] =
    "{\"film\": {\"width\": 256, \"height\": 192, \"seed\": 1},"
    " \"camera\": {\"eye\": [0, 1.4, 3.6], \"look_at\": [0, 1.0, -1], \"up\": [0, 1, 0],"
    "   \"fov_deg\": 55},"
    " \"materials\": {"
    "   \"floor\": {\"type\": \"diffuse\", \"albedo\": [0.6, 0.6, 0.6]},"
    "   \"white\": {\"type\": \"diffuse\", \"albedo\": [0.75, 0.75, 0.75]},"
    "   \"red\": {\"type\": \"diffuse\", \"albedo\": [0.7, 0.15, 0.12]},"
    "   \"green\": {\"type\": \"diffuse\", \"albedo\": [0.15, 0.6, 0.2]},"
    "   \"metal\": {\"type\": \"conductor\", \"albedo\": [0.9, 0.8, 0.6], \"roughness\": 0.15},"
    "   \"plastic\": {\"type\": \"plastic\", \"albedo\": [0.1, 0.25, 0.8], \"roughness\": 0.3},"
    "   \"glass\": {\"type\": \"dielectric\", \"ior\": 1.5}},"
    " \"shapes\": ["
    "   {\"type\": \"quad\", \"origin\": [-20, 0, -20], \"edge_u\": [40, 0, 0],"
    "    \"edge_v\": [0, 0, 40], \"material\": \"floor\"},"
    "   {\"type\": \"quad\", \"origin\": [-3, 3, -4], \"edge_u\": [6, 0, 0],"
    "    \"edge_v\": [0, 0, 8], \"material\": \"white\"},"
    "   {\"type\": \"quad\", \"origin\": [-3, 0, -4], \"edge_u\": [6, 0, 0],"
    "    \"edge_v\": [0, 3, 0], \"material\": \"white\"},"
    "   {\"type\": \"quad\", \"origin\": [-3, 0, -4], \"edge_u\": [0, 0, 8],"
    "    \"edge_v\": [0, 3, 0], \"material\": \"red\"},"
    "   {\"type\": \"quad\", \"origin\": [3, 0, -4], \"edge_u\": [0, 0, 8],"
    "    \"edge_v\": [0, 3, 0], \"material\": \"green\"},"
    "   {\"type\": \"sphere\", \"center\": [-1.3, 0.7, -2], \"radius\": 0.7, \"material\": "
    "\"white\"},"
    "   {\"type\": \"sphere\", \"center\": [0.9, 0.55, -1.2], \"radius\": 0.55, \"material\": "
    "\"metal\"},"
    "   {\"type\": \"sphere\", \"center\": [-0.2, 0.35, 0.2], \"radius\": 0.35,"
    "    \"material\": \"plastic\"},"
    "   {\"type\": \"sphere\", \"center\": [1.6, 0.4, 0.6], \"radius\": 0.4, \"material\": "
    "\"glass\"}],"
    " \"lights\": ["
    "   {\"type\": \"point\", \"position\": [-1.5, 2.4, 0.8], \"intensity\": [4, 4, 3.5]},"
    "   {\"type\": \"quad\", \"origin\": [-0.6, 2.99, -2.1], \"edge_u\": [1.2, 0, 0],"
    "    \"edge_v\": [0, 0, 1.2], \"radiance\": [12, 11, 10]}]";

/* Sparse: density max(0, -0.25 + 1.5 fbm) is zero wherever fbm < 1/6, most of the room. */
static const char MEDIUM_NOISE[] =
    "{\"bounds\": {\"min\": [-3, 0, -4], \"max\": [3, 3, 4]},"
    " \"sigma_a\": [0.05, 0.05, 0.05], \"sigma_s\": [0.8, 0.8, 0.8], \"g\": 0.3,"
    " \"density\": {\"type\": \"noise\", \"octaves\": 4, \"frequency\": 0.7, \"amplitude\": 1.5,"
    "   \"offset\": -0.25, \"seed\": 11}}";

/* Localised: four small dense smoke blobs in an otherwise clear room (a grid's best case). */
static const char MEDIUM_BLOBS[] =
    "{\"bounds\": {\"min\": [-3, 0, -4], \"max\": [3, 3, 4]},"
    " \"sigma_a\": [0.05, 0.05, 0.05], \"sigma_s\": [2.0, 2.0, 2.0], \"g\": 0.3,"
    " \"density\": {\"type\": \"blobs\", \"blobs\": ["
    "   {\"center\": [-1.5, 1.2, -1], \"radius\": 0.35, \"density\": 2},"
    "   {\"center\": [0.8, 2.0, -2.5], \"radius\": 0.3, \"density\": 3},"
    "   {\"center\": [1.8, 0.8, 0.5], \"radius\": 0.25, \"density\": 2},"
    "   {\"center\": [-0.3, 1.6, 1.5], \"radius\": 0.3, \"density\": 2.5}]}}";

static const char MEDIUM_HOMOG[] =
    "{\"bounds\": {\"min\": [-3, 0, -4], \"max\": [3, 3, 4]},"
    " \"sigma_a\": [0.01, 0.01, 0.01], \"sigma_s\": [0.12, 0.12, 0.12], \"g\": 0.2,"
    " \"density\": {\"type\": \"constant\", \"value\": 1}}";

/* Under the floor, which is a 40 x 40 opaque quad around the room: no ray reaches it. */
static const char MEDIUM_UNREACHABLE[] =
    "{\"bounds\": {\"min\": [-0.1, -2.0, -0.1], \"max\": [0.1, -1.9, 0.1]},"
    " \"sigma_a\": [0.1, 0.1, 0.1], \"sigma_s\": [0.5, 0.5, 0.5],"
    " \"density\": {\"type\": \"constant\", \"value\": 1}}";

static const char INTEG_TRACKING[] = "\"max_depth\": 8, \"rr_depth\": 3, \"method\": \"tracking\"";
static const char INTEG_MARCHING[] =
    "\"max_depth\": 8, \"rr_depth\": 3, \"method\": \"marching\", \"step\": 0.05";

/* ---- counting the integrator's rays ---------------------------------------------------- */

/* The link wraps xs_geom_intersect and xs_geom_occluded (-Wl,--wrap), so every call, the
 * integrator's and ours, comes through here. Counting is on only for the untimed counting
 * render; otherwise the cost is one relaxed load per ray, the same for every timing. */
bool __real_xs_geom_intersect(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax,
                              xs_hit_t *hit);
bool __real_xs_geom_occluded(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax);
bool __wrap_xs_geom_intersect(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax,
                              xs_hit_t *hit);
bool __wrap_xs_geom_occluded(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax);

static atomic_bool count_on;
static _Atomic uint64_t count_intersect, count_occluded, count_density;

/* Density lookups (tracking's, via xs_medium_density_at), counted like the rays. */
double __real_xs_density_eval(const xs_density_field_t *f, xs_vec3_t p);
double __wrap_xs_density_eval(const xs_density_field_t *f, xs_vec3_t p);

double __wrap_xs_density_eval(const xs_density_field_t *f, xs_vec3_t p)
{
    if (atomic_load_explicit(&count_on, memory_order_relaxed))
        atomic_fetch_add_explicit(&count_density, 1, memory_order_relaxed);
    return __real_xs_density_eval(f, p);
}

bool __wrap_xs_geom_intersect(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax,
                              xs_hit_t *hit)
{
    if (atomic_load_explicit(&count_on, memory_order_relaxed))
        atomic_fetch_add_explicit(&count_intersect, 1, memory_order_relaxed);
    return __real_xs_geom_intersect(g, o, d, tmin, tmax, hit);
}

bool __wrap_xs_geom_occluded(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax)
{
    if (atomic_load_explicit(&count_on, memory_order_relaxed))
        atomic_fetch_add_explicit(&count_occluded, 1, memory_order_relaxed);
    return __real_xs_geom_occluded(g, o, d, tmin, tmax);
}

/* ---- small utilities -------------------------------------------------------------------- */

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double cpu_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The three load averages of /proc/loadavg, or "?". */
static void load_average(char *out, size_t cap)
{
    snprintf(out, cap, "?");
    FILE *f = fopen("/proc/loadavg", "r");
    if (!f)
        return;
    double a, b, c;
    if (fscanf(f, "%lf %lf %lf", &a, &b, &c) == 3)
        snprintf(out, cap, "%.2f %.2f %.2f", a, b, c);
    fclose(f);
}

/* The first "model name" of /proc/cpuinfo, or "unknown". */
static void cpu_model(char *out, size_t cap)
{
    snprintf(out, cap, "unknown");
    FILE *f = fopen("/proc/cpuinfo", "r");
    if (!f)
        return;
    char line[512];
    while (fgets(line, sizeof line, f)) {
        if (strncmp(line, "model name", 10) != 0)
            continue;
        const char *v = strchr(line, ':');
        if (!v)
            continue;
        v++;
        while (*v == ' ' || *v == '\t')
            v++;
        size_t n = strcspn(v, "\n");
        snprintf(out, cap, "%.*s", (int)n, v);
        break;
    }
    fclose(f);
}

/* Writes s as a JSON string literal. */
static void json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            fprintf(f, "\\%c", c);
        else if (c < 0x20)
            fprintf(f, "\\u%04x", c);
        else
            fputc(c, f);
    }
    fputc('"', f);
}

/* A world built from ROOM plus an optional medium and an integrator block. */
typedef struct bench_world {
    xs_scene_t *scene;
    xs_world_t *world;
    double build_seconds;
} bench_world_t;

static int bench_world_open(bench_world_t *b, const char *medium, const char *integrator,
                            int grid_res)
{
    char json[8192];
    int n = snprintf(json, sizeof json, "%s, \"media\": [%s], \"integrator\": {%s}}", ROOM,
                     medium ? medium : "", integrator);
    if (n < 0 || (size_t)n >= sizeof json) {
        fprintf(stderr, "bench_render: scene text does not fit its buffer\n");
        return -1;
    }
    xs_error_t err = {0};
    b->scene = NULL;
    b->world = NULL;
    int rc = xs_scene_parse(json, (size_t)n, "/tmp", "/tmp", &b->scene, &err);
    if (rc) {
        fprintf(stderr, "bench_render: scene parse failed: %s\n", err.message);
        return rc;
    }
    xs_world_opts_t opts = {.media = {.grid_res = grid_res}};
    double t0 = now_seconds();
    rc = xs_world_new(b->scene, &opts, &b->world, &err);
    b->build_seconds = now_seconds() - t0;
    if (rc) {
        fprintf(stderr, "bench_render: world build failed: %s\n", err.message);
        xs_scene_free(b->scene);
        b->scene = NULL;
        return rc;
    }
    return 0;
}

static void bench_world_close(bench_world_t *b)
{
    xs_world_free(b->world);
    xs_scene_free(b->scene);
    b->world = NULL;
    b->scene = NULL;
}

/* ---- timings ---------------------------------------------------------------------------- */

typedef struct run_result {
    double seconds;
    double cpu_seconds; /* process CPU time over the run, all threads */
    int threads;
    uint64_t rays, samples;
} run_result_t;

/* Share of its threads' wall time the process actually ran: below this, something else on the
 * machine took CPU time from the run and its figure (above all a speedup) is unreliable. */
#define CONTENDED_BELOW 0.90

static double cpu_share(const run_result_t *r)
{
    return r->seconds > 0 && r->threads > 0 ? r->cpu_seconds / (r->seconds * r->threads) : 0.0;
}

typedef struct timing {
    run_result_t run[RUNS];
    int best; /* index of the fastest run */
} timing_t;

typedef int (*bench_fn)(void *ctx, run_result_t *r);

/* One configuration of a group: what runs, with what, and where its timing goes. */
typedef struct bench_case {
    bench_fn fn;
    void *ctx;
    timing_t *out;
} bench_case_t;

/*
 * Runs every case RUNS times, round-robin (1, 2, ..., 1, 2, ...), so that when the load on the
 * machine changes during a group it hits all the cases that are compared with each other, not
 * the one that happened to run last.
 */
static int time_group(const bench_case_t *cases, int n)
{
    for (int k = 0; k < n; k++)
        cases[k].out->best = 0;
    for (int i = 0; i < RUNS; i++)
        for (int k = 0; k < n; k++) {
            run_result_t r = {0};
            double c0 = cpu_seconds();
            int rc = cases[k].fn(cases[k].ctx, &r);
            r.cpu_seconds = cpu_seconds() - c0;
            if (rc)
                return rc;
            timing_t *t = cases[k].out;
            t->run[i] = r;
            if (r.seconds < t->run[t->best].seconds)
                t->best = i;
        }
    return 0;
}

static double best_s(const timing_t *t)
{
    return t->run[t->best].seconds;
}

/* The least CPU time any run took. It moves much less than wall time when other processes
 * share the CPUs, so it is a second opinion on a comparison of two renders made on a busy
 * machine; it cannot measure a speedup. */
static double best_cpu_s(const timing_t *t)
{
    double c = t->run[0].cpu_seconds;
    for (int i = 1; i < RUNS; i++)
        c = t->run[i].cpu_seconds < c ? t->run[i].cpu_seconds : c;
    return c;
}

static bool contended(const timing_t *t)
{
    return cpu_share(&t->run[t->best]) < CONTENDED_BELOW;
}

static double mrays_per_s(const timing_t *t)
{
    const run_result_t *r = &t->run[t->best];
    return r->seconds > 0 ? 1e-6 * (double)r->rays / r->seconds : 0.0;
}

static double ksamples_per_s(const timing_t *t)
{
    const run_result_t *r = &t->run[t->best];
    return r->seconds > 0 ? 1e-3 * (double)r->samples / r->seconds : 0.0;
}

/* rays/s of a over rays/s of b, by wall time or by CPU time. */
static double rate_ratio(const timing_t *a, const timing_t *b, bool by_cpu)
{
    const run_result_t *ra = &a->run[a->best], *rb = &b->run[b->best];
    double ta = by_cpu ? best_cpu_s(a) : ra->seconds, tb = by_cpu ? best_cpu_s(b) : rb->seconds;
    return ((double)ra->rays / ta) / ((double)rb->rays / tb);
}

static int contended_runs; /* over the whole benchmark, for the closing note */

/* The label, every run (a * marks a contended one), the best, its CPU share and the least CPU
 * time; the caller appends rates and the newline. */
static void print_runs(const char *label, const timing_t *t)
{
    printf("  %-36s", label);
    for (int i = 0; i < RUNS; i++) {
        bool c = cpu_share(&t->run[i]) < CONTENDED_BELOW;
        contended_runs += c;
        printf(" %8.3f s%s", t->run[i].seconds, c ? "*" : " ");
    }
    printf("| %7.3f s %3.0f%% | %7.3f s", best_s(t), 100.0 * cpu_share(&t->run[t->best]),
           best_cpu_s(t));
}

static void print_render_row(const char *label, const timing_t *t)
{
    const run_result_t *r = &t->run[t->best];
    print_runs(label, t);
    printf(" | %7.1f ksamples/s %6.3f Mrays/s %5.2f rays/sample\n", ksamples_per_s(t),
           mrays_per_s(t), r->samples ? (double)r->rays / (double)r->samples : 0.0);
}

static void print_raw_row(const char *label, const timing_t *t)
{
    print_runs(label, t);
    printf(" | %18s %6.3f Mrays/s\n", "", mrays_per_s(t));
}

static void print_target(const char *what, double value, double target, bool busy)
{
    if (value >= target)
        printf("  %-36s %6.3f  target >= %.2f: met", what, value, target);
    else
        printf("  %-36s %6.3f  target >= %.2f: MISSED by %.3f (%.1f%%)", what, value, target,
               target - value, 100.0 * (target - value) / target);
    printf("%s\n", busy ? "  [contended]" : "");
}

static void print_speedup(const char *what, const timing_t *t1, const timing_t *t2)
{
    print_target(what, best_s(t1) / best_s(t2), 1.9, contended(t1) || contended(t2));
}

static void json_timing(FILE *f, const char *name, const timing_t *t)
{
    const run_result_t *r = &t->run[t->best];
    fprintf(f, "\"%s\":{\"runs_s\":[", name);
    for (int i = 0; i < RUNS; i++)
        fprintf(f, "%s%.6f", i ? "," : "", t->run[i].seconds);
    fprintf(f,
            "],\"best_s\":%.6f,\"best_cpu_s\":%.6f,\"cpu_share\":%.3f,\"threads\":%d,"
            "\"rays\":%" PRIu64 ",\"samples\":%" PRIu64 ",\"mrays_per_s\":%.4f,"
            "\"ksamples_per_s\":%.4f}",
            r->seconds, best_cpu_s(t), cpu_share(r), r->threads, r->rays, r->samples,
            mrays_per_s(t), ksamples_per_s(t));
}

/* ---- raw Embree kernels ----------------------------------------------------------------- */

/* A camera-visible surface point: origin for the raw mix's secondary rays. */
typedef struct surface_point {
    xs_v3 p, n; /* n faces the camera */
} surface_point_t;

/* Where shadow rays go: a point light, or a quad light sampled uniformly. */
typedef struct light_target {
    xs_v3 origin, edge_u, edge_v; /* edges zero for a point light */
} light_target_t;

typedef enum raw_kind { RAW_PRIMARY, RAW_MIX } raw_kind_t;

typedef struct raw_setup {
    const xs_world_t *w;
    raw_kind_t kind;
    int threads;
    int reps; /* RAW_PRIMARY: passes over the frame; RAW_MIX: primary rays per pixel */
    const surface_point_t *pool;
    size_t n_pool;
    const light_target_t *lights;
    size_t n_lights;
    double bounces_per_sample, shadows_per_sample;
} raw_setup_t;

/* One per thread, each on its own cache line: the counter changes on every ray, and two of
 * them sharing a line made the 2-thread raw mix no faster than one thread. */
typedef struct raw_thread {
    _Alignas(64) const raw_setup_t *s;
    int index;
    uint64_t rays;
} raw_thread_t;

static void raw_primary_rows(raw_thread_t *t)
{
    const raw_setup_t *s = t->s;
    const xs_camera_rt_t *cam = &s->w->camera;
    xs_hit_t hit;
    for (int rep = 0; rep < s->reps; rep++)
        for (int y = t->index; y < cam->height; y += s->threads)
            for (int x = 0; x < cam->width; x++) {
                xs_v3 d = xs_camera_dir(cam, x + 0.5, y + 0.5);
                (void)xs_geom_intersect(s->w->geom, cam->eye, d, 0.0, INFINITY, &hit);
                t->rays++;
            }
}

static void raw_bounce(raw_thread_t *t, xs_sampler_t *smp)
{
    const raw_setup_t *s = t->s;
    size_t i = (size_t)(xs_sample_1d(smp) * (double)s->n_pool);
    const surface_point_t *sp = &s->pool[i < s->n_pool ? i : s->n_pool - 1];
    double u1 = xs_sample_1d(smp), u2 = xs_sample_1d(smp);
    xs_v3 tb, bb;
    xs_v3_basis(sp->n, &tb, &bb);
    xs_v3 wi = xs_frame_to_world(xs_sample_cosine_hemisphere(u1, u2), tb, bb, sp->n);
    xs_v3 o = xs_geom_offset(s->w->geom, sp->p, sp->n, wi);
    xs_hit_t hit;
    (void)xs_geom_intersect(s->w->geom, o, wi, 0.0, INFINITY, &hit);
    t->rays++;
}

static void raw_shadow(raw_thread_t *t, xs_sampler_t *smp)
{
    const raw_setup_t *s = t->s;
    size_t i = (size_t)(xs_sample_1d(smp) * (double)s->n_pool);
    const surface_point_t *sp = &s->pool[i < s->n_pool ? i : s->n_pool - 1];
    size_t l = (size_t)(xs_sample_1d(smp) * (double)s->n_lights);
    const light_target_t *lt = &s->lights[l < s->n_lights ? l : s->n_lights - 1];
    double u1 = xs_sample_1d(smp), u2 = xs_sample_1d(smp);
    xs_v3 y =
        xs_v3_add(lt->origin, xs_v3_add(xs_v3_scale(lt->edge_u, u1), xs_v3_scale(lt->edge_v, u2)));
    xs_v3 ny = xs_v3_is_zero(lt->edge_u) ? xs_v3_splat(0.0)
                                         : xs_v3_norm(xs_v3_cross(lt->edge_u, lt->edge_v));
    xs_geom_seg_t seg;
    if (!xs_geom_segment(s->w->geom, sp->p, sp->n, y, ny, &seg))
        return;
    (void)xs_geom_occluded(s->w->geom, seg.o, seg.d, 0.0, seg.tmax);
    t->rays++;
}

/* Per pixel sample: one jittered primary ray, then bounces and shadows at the measured rates
 * (fractional rates carried over from sample to sample), shadow first as at a vertex. */
static void raw_mix_rows(raw_thread_t *t)
{
    const raw_setup_t *s = t->s;
    const xs_camera_rt_t *cam = &s->w->camera;
    uint64_t seed = s->w->scene->film.seed;
    double acc_b = 0, acc_s = 0;
    xs_hit_t hit;
    for (int y = t->index; y < cam->height; y += s->threads)
        for (int x = 0; x < cam->width; x++)
            for (int i = 0; i < s->reps; i++) {
                xs_sampler_t smp;
                xs_sampler_init(
                    &smp, xs_rng_key(seed, RAW_STREAM, (uint32_t)x, (uint32_t)y, (uint32_t)i));
                double fx = x + xs_sample_1d(&smp), fy = y + xs_sample_1d(&smp);
                xs_v3 d = xs_camera_dir(cam, fx, fy);
                (void)xs_geom_intersect(s->w->geom, cam->eye, d, 0.0, INFINITY, &hit);
                t->rays++;
                acc_b += s->bounces_per_sample;
                acc_s += s->shadows_per_sample;
                while (acc_b >= 1.0 || acc_s >= 1.0) {
                    if (acc_s >= 1.0) {
                        raw_shadow(t, &smp);
                        acc_s -= 1.0;
                    }
                    if (acc_b >= 1.0) {
                        raw_bounce(t, &smp);
                        acc_b -= 1.0;
                    }
                }
            }
}

static void *raw_thread_main(void *arg)
{
    raw_thread_t *t = arg;
    if (t->s->kind == RAW_PRIMARY)
        raw_primary_rows(t);
    else
        raw_mix_rows(t);
    return NULL;
}

/* Runs the raw kernel on s->threads threads, timed from the first create to the last join
 * (as xs_render times itself). */
static int raw_run(void *ctx, run_result_t *r)
{
    const raw_setup_t *s = ctx;
    raw_thread_t th[MAX_THREADS];
    pthread_t tid[MAX_THREADS];
    double t0 = now_seconds();
    for (int i = 0; i < s->threads; i++) {
        th[i] = (raw_thread_t){.s = s, .index = i};
        if (pthread_create(&tid[i], NULL, raw_thread_main, &th[i]) != 0) {
            fprintf(stderr, "bench_render: pthread_create failed\n");
            for (int j = 0; j < i; j++)
                pthread_join(tid[j], NULL);
            return -1;
        }
    }
    for (int i = 0; i < s->threads; i++)
        pthread_join(tid[i], NULL);
    r->seconds = now_seconds() - t0;
    r->threads = s->threads;
    for (int i = 0; i < s->threads; i++)
        r->rays += th[i].rays;
    return 0;
}

/* Camera-visible, non-emitting surface points at pixel centres: the raw mix's origins. */
static surface_point_t *build_pool(const xs_world_t *w, size_t *n)
{
    const xs_camera_rt_t *cam = &w->camera;
    surface_point_t *pool = malloc((size_t)cam->width * (size_t)cam->height * sizeof *pool);
    *n = 0;
    if (!pool)
        return NULL;
    for (int y = 0; y < cam->height; y++)
        for (int x = 0; x < cam->width; x++) {
            xs_v3 d = xs_camera_dir(cam, x + 0.5, y + 0.5);
            xs_hit_t hit;
            if (!xs_geom_intersect(w->geom, cam->eye, d, 0.0, INFINITY, &hit) || hit.light >= 0 ||
                hit.material < 0 || w->scene->materials[hit.material].type == XS_MAT_EMISSIVE)
                continue;
            xs_v3 nf = xs_v3_dot(hit.ng, d) > 0 ? xs_v3_neg(hit.ng) : hit.ng;
            pool[(*n)++] = (surface_point_t){hit.p, nf};
        }
    return pool;
}

static size_t build_light_targets(const xs_scene_t *sc, light_target_t *out, size_t cap)
{
    size_t n = 0;
    for (size_t i = 0; i < sc->n_lights && n < cap; i++) {
        const xs_light_t *l = &sc->lights[i];
        if (l->type == XS_LIGHT_POINT || l->type == XS_LIGHT_SPOT)
            out[n++] = (light_target_t){l->position, {0, 0, 0}, {0, 0, 0}};
        else if (l->type == XS_LIGHT_QUAD)
            out[n++] = (light_target_t){l->origin, l->edge_u, l->edge_v};
    }
    return n;
}

/* ---- renders ---------------------------------------------------------------------------- */

typedef struct render_setup {
    const xs_world_t *w;
    xs_image_t *img;
    int threads, spp;
} render_setup_t;

static int render_run(void *ctx, run_result_t *r)
{
    const render_setup_t *s = ctx;
    const xs_film_t *f = &s->w->scene->film;
    xs_render_opts_t o = {.x1 = f->width, .y1 = f->height, .threads = s->threads, .spp = s->spp};
    xs_render_stats_t st = {0};
    xs_error_t err = {0};
    int rc = xs_render(s->w, &o, s->img, &st, &err);
    if (rc) {
        fprintf(stderr, "bench_render: render failed: %s\n", err.message);
        return rc;
    }
    if (st.nonfinite || st.bad_rays)
        fprintf(stderr,
                "bench_render: warning: %" PRIu64 " non-finite samples, %" PRIu64 " bad rays\n",
                st.nonfinite, st.bad_rays);
    r->seconds = st.seconds;
    r->threads = st.threads;
    r->rays = st.rays;
    r->samples = st.samples;
    return 0;
}

static xs_image_t *new_target(const xs_scene_t *sc)
{
    xs_image_t *img = NULL;
    if (xs_image_new(sc->film.width, sc->film.height, 0, 0, sc->film.width, sc->film.height, &img))
        return NULL;
    if (xs_image_add_channel(img, "R") < 0 || xs_image_add_channel(img, "G") < 0 ||
        xs_image_add_channel(img, "B") < 0) {
        xs_image_free(img);
        return NULL;
    }
    return img;
}

/* What the majorant grid knows about a medium, against what is there. */
typedef struct grid_stats {
    size_t cells;
    int n[3];     /* the walked grid's cells per axis */
    bool thinned; /* collisions thinned by a fine grid */
    int fine_n[3];
    double empty_frac;  /* cells whose majorant is 0: crossed in one DDA step, no lookup */
    double mean_maj;    /* mean majorant over the cells (all cells have the same volume) */
    double mean_lookup; /* the same for the density lookups: min(walk, fine) when thinned */
    double max_maj;
    double mean_sigma_t;       /* mean max-channel extinction, sampled over the domain */
    double nonzero_frac;       /* share of those samples with any extinction */
    double lookups_per_sample; /* counted in an untimed render (0 if not counted) */
} grid_stats_t;

/* Delta and ratio tracking make about majorant / sigma_t lookups per real collision, so the
 * grid pays for its DDA steps only where it brings the majorant well below the single cell's. */
static grid_stats_t measure_grid(const xs_world_t *w)
{
    grid_stats_t gs = {0};
    const xs_media_t *M = &w->media;
    if (!M->has_grid)
        return gs;
    const xs_majorant_grid_t *g = &M->grid;
    gs.cells = (size_t)g->n[0] * (size_t)g->n[1] * (size_t)g->n[2];
    memcpy(gs.n, g->n, sizeof gs.n);
    size_t empty = 0;
    double sum = 0;
    for (size_t i = 0; i < gs.cells; i++) {
        empty += g->sigma[i] == 0;
        sum += g->sigma[i];
    }
    gs.empty_frac = (double)empty / (double)gs.cells;
    gs.mean_maj = sum / (double)gs.cells;
    gs.mean_lookup = gs.mean_maj;
    gs.max_maj = g->max_sigma;
    gs.thinned = M->has_fine;
    if (M->has_fine) {
        const xs_majorant_choice_t *ch = &M->grid_choice;
        memcpy(gs.fine_n, M->fine.n, sizeof gs.fine_n);
        gs.mean_lookup = ch->mean_thin[ch->chosen];
    }

    enum { N_POINTS = 20000 };
    size_t nonzero = 0;
    double st_sum = 0;
    xs_sampler_t smp;
    xs_sampler_init(&smp, xs_rng_key(1, RAW_STREAM, 0, 0, 1));
    xs_v3 ext = xs_v3_sub(M->hi, M->lo);
    for (int i = 0; i < N_POINTS; i++) {
        double u0 = xs_sample_1d(&smp), u1 = xs_sample_1d(&smp), u2 = xs_sample_1d(&smp);
        xs_v3 p = xs_v3_add(M->lo, xs_v3_make(ext.x * u0, ext.y * u1, ext.z * u2));
        xs_coeffs_t c;
        xs_media_coeffs(M, p, &c);
        double sigma_t = xs_v3_maxc(xs_v3_add(c.sigma_a, c.sigma_s));
        st_sum += sigma_t;
        nonzero += sigma_t > 0;
    }
    gs.mean_sigma_t = st_sum / N_POINTS;
    gs.nonzero_frac = (double)nonzero / N_POINTS;
    return gs;
}

/* ---- the three sections ----------------------------------------------------------------- */

/* A skip: the same render timed with the shortcut and without it. */
typedef struct skip_result {
    const char *name;
    int spp;
    timing_t with, without;
    double build_with_s, build_without_s;
    grid_stats_t grid_with, grid_without;
} skip_result_t;

typedef struct results {
    int width, height;
    timing_t prim[MAX_THREADS], path[MAX_THREADS], mix[MAX_THREADS], medium[MAX_THREADS];
    double bounces_per_sample, shadows_per_sample;
    size_t n_pool;
    skip_result_t grid, grid_blobs, closed_form, empty;
} results_t;

static const char *thread_word(int t)
{
    return t > 1 ? "threads" : "thread";
}

/*
 * An untimed 1-spp render with the ray counters on: the integrator's closest-hit and occluded
 * calls per sample, which set the raw mix's proportions. It also warms the caches.
 */
static int count_rays(const xs_world_t *w, xs_image_t *img, results_t *R)
{
    atomic_store(&count_intersect, 0);
    atomic_store(&count_occluded, 0);
    atomic_store(&count_on, true);
    render_setup_t cs = {w, img, 1, 1};
    run_result_t r = {0};
    int rc = render_run(&cs, &r);
    atomic_store(&count_on, false);
    if (rc)
        return rc;
    uint64_t ni = atomic_load(&count_intersect), no = atomic_load(&count_occluded);
    if (ni + no != r.rays || r.samples == 0) {
        fprintf(stderr,
                "bench_render: counted %" PRIu64 " + %" PRIu64 " calls but the render "
                "reports %" PRIu64 " rays (is the link still wrapping them?)\n",
                ni, no, r.rays);
        return -1;
    }
    R->bounces_per_sample = ((double)ni - (double)r.samples) / (double)r.samples;
    R->shadows_per_sample = (double)no / (double)r.samples;
    return 0;
}

/* Sections 1 and 2 on the room without a medium, then the room with the noise medium. */
static int bench_throughput(int scale, results_t *R, xs_image_t *img)
{
    bench_world_t room;
    int rc = bench_world_open(&room, NULL, INTEG_TRACKING, 0);
    if (rc)
        return rc;
    const xs_world_t *w = room.world;
    surface_point_t *pool = NULL;
    R->width = w->camera.width;
    R->height = w->camera.height;

    printf("\n1. Primary rays: xs_geom_intersect at every pixel centre, %d passes per run\n",
           PRIMARY_REPS * scale);
    raw_setup_t prim[MAX_THREADS];
    bench_case_t cases[2 * MAX_THREADS];
    for (int t = 1; t <= MAX_THREADS; t++) {
        prim[t - 1] =
            (raw_setup_t){.w = w, .kind = RAW_PRIMARY, .threads = t, .reps = PRIMARY_REPS * scale};
        cases[t - 1] = (bench_case_t){raw_run, &prim[t - 1], &R->prim[t - 1]};
    }
    rc = time_group(cases, MAX_THREADS);
    if (rc)
        goto done;
    for (int t = 1; t <= MAX_THREADS; t++) {
        char label[64];
        snprintf(label, sizeof label, "primary, %d %s", t, thread_word(t));
        print_raw_row(label, &R->prim[t - 1]);
    }

    rc = count_rays(w, img, R);
    if (rc)
        goto done;
    pool = build_pool(w, &R->n_pool);
    light_target_t lights[16];
    size_t n_lights = build_light_targets(room.scene, lights, 16);
    if (!pool || R->n_pool == 0 || n_lights == 0) {
        fprintf(stderr, "bench_render: no surface points or lights for the raw mix\n");
        rc = -1;
        goto done;
    }
    printf("\n2. Paths: xs_render of the %dx%d frame at %d spp (max_depth %d), against a raw\n"
           "   mix per sample of 1 jittered primary + %.3f closest-hit + %.3f occluded rays\n"
           "   (counted from the integrator), from %zu surface points to %zu lights, %d per "
           "pixel\n",
           R->width, R->height, PATH_SPP * scale, room.scene->integrator.max_depth,
           R->bounces_per_sample, R->shadows_per_sample, R->n_pool, n_lights, MIX_SPP * scale);
    render_setup_t path[MAX_THREADS];
    raw_setup_t mix[MAX_THREADS];
    for (int t = 1; t <= MAX_THREADS; t++) {
        path[t - 1] = (render_setup_t){w, img, t, PATH_SPP * scale};
        mix[t - 1] = (raw_setup_t){.w = w,
                                   .kind = RAW_MIX,
                                   .threads = t,
                                   .reps = MIX_SPP * scale,
                                   .pool = pool,
                                   .n_pool = R->n_pool,
                                   .lights = lights,
                                   .n_lights = n_lights,
                                   .bounces_per_sample = R->bounces_per_sample,
                                   .shadows_per_sample = R->shadows_per_sample};
        cases[2 * (t - 1)] = (bench_case_t){render_run, &path[t - 1], &R->path[t - 1]};
        cases[2 * (t - 1) + 1] = (bench_case_t){raw_run, &mix[t - 1], &R->mix[t - 1]};
    }
    rc = time_group(cases, 2 * MAX_THREADS);
    if (rc)
        goto done;
    for (int t = 1; t <= MAX_THREADS; t++) {
        char label[64];
        snprintf(label, sizeof label, "integrator, no medium, %d %s", t, thread_word(t));
        print_render_row(label, &R->path[t - 1]);
    }
    for (int t = 1; t <= MAX_THREADS; t++) {
        char label[64];
        snprintf(label, sizeof label, "raw mix, %d %s", t, thread_word(t));
        print_raw_row(label, &R->mix[t - 1]);
    }

done:
    free(pool);
    bench_world_close(&room);
    if (rc)
        return rc;

    bench_world_t noisy;
    rc = bench_world_open(&noisy, MEDIUM_NOISE, INTEG_TRACKING, 0);
    if (rc)
        return rc;
    printf("  -- the same room filled with the sparse noise medium (tracking), %d spp --\n",
           MEDIUM_SPP * scale);
    render_setup_t med[MAX_THREADS];
    for (int t = 1; t <= MAX_THREADS; t++) {
        med[t - 1] = (render_setup_t){noisy.world, img, t, MEDIUM_SPP * scale};
        cases[t - 1] = (bench_case_t){render_run, &med[t - 1], &R->medium[t - 1]};
    }
    rc = time_group(cases, MAX_THREADS);
    for (int t = 1; t <= MAX_THREADS && !rc; t++) {
        char label[64];
        snprintf(label, sizeof label, "integrator, noise medium, %d %s", t, thread_word(t));
        print_render_row(label, &R->medium[t - 1]);
    }
    bench_world_close(&noisy);
    return rc;
}

static void print_throughput_summary(const results_t *R)
{
    printf("  -- integrator rays/s over raw rays/s, same ray kinds, no medium --\n");
    print_target("ratio, 1 thread", rate_ratio(&R->path[0], &R->mix[0], false), 0.70,
                 contended(&R->path[0]) || contended(&R->mix[0]));
    print_target("ratio, 2 threads", rate_ratio(&R->path[1], &R->mix[1], false), 0.70,
                 contended(&R->path[1]) || contended(&R->mix[1]));
    printf("  %-36s %6.3f (1 thread), %.3f (2 threads)\n", "the same ratio by CPU time",
           rate_ratio(&R->path[0], &R->mix[0], true), rate_ratio(&R->path[1], &R->mix[1], true));
    printf("  -- speedup, 2 threads over 1 --\n");
    print_speedup("primary rays", &R->prim[0], &R->prim[1]);
    print_speedup("raw mix", &R->mix[0], &R->mix[1]);
    print_speedup("integrator, no medium", &R->path[0], &R->path[1]);
    print_speedup("integrator, noise medium", &R->medium[0], &R->medium[1]);
}

/* An untimed render with the counters on: density lookups per sample (media only). */
static int count_lookups(const xs_world_t *w, xs_image_t *img, int spp, grid_stats_t *gs)
{
    if (!w->media.has_grid)
        return 0;
    atomic_store(&count_density, 0);
    atomic_store(&count_on, true);
    render_setup_t cs = {w, img, 0, spp};
    run_result_t r = {0};
    int rc = render_run(&cs, &r);
    atomic_store(&count_on, false);
    if (rc)
        return rc;
    gs->lookups_per_sample =
        r.samples ? (double)atomic_load(&count_density) / (double)r.samples : 0.0;
    return 0;
}

/* One skip: two worlds of the same room, rendered alike on all CPUs, runs interleaved. */
static int bench_skip(skip_result_t *k, const char *name, int spp, xs_image_t *img,
                      const char *medium_with, const char *integ_with, int grid_with,
                      const char *medium_without, const char *integ_without, int grid_without)
{
    k->name = name;
    k->spp = spp;
    bench_world_t a, b;
    int rc = bench_world_open(&a, medium_with, integ_with, grid_with);
    if (rc)
        return rc;
    rc = bench_world_open(&b, medium_without, integ_without, grid_without);
    if (rc) {
        bench_world_close(&a);
        return rc;
    }
    k->build_with_s = a.build_seconds;
    k->build_without_s = b.build_seconds;
    k->grid_with = measure_grid(a.world);
    k->grid_without = measure_grid(b.world);
    rc = count_lookups(a.world, img, spp, &k->grid_with);
    if (!rc)
        rc = count_lookups(b.world, img, spp, &k->grid_without);
    if (rc) {
        bench_world_close(&b);
        bench_world_close(&a);
        return rc;
    }
    render_setup_t sa = {a.world, img, 0, spp}, sb = {b.world, img, 0, spp};
    bench_case_t cases[2] = {{render_run, &sa, &k->with}, {render_run, &sb, &k->without}};
    rc = time_group(cases, 2);
    bench_world_close(&b);
    bench_world_close(&a);
    return rc;
}

static void print_skip(const skip_result_t *k, const char *with_label, const char *without_label)
{
    print_runs(with_label, &k->with);
    printf("\n");
    print_runs(without_label, &k->without);
    printf("\n  %-36s %.2fx by wall time, %.2fx by CPU time (without the skip / with it)%s\n",
           "ratio", best_s(&k->without) / best_s(&k->with),
           best_cpu_s(&k->without) / best_cpu_s(&k->with),
           contended(&k->with) || contended(&k->without) ? "  [contended]" : "");
}

/* The figures of issue 17 for one medium: the grids, and what they make tracking pay. */
static void print_grids(const grid_stats_t *g, double build_s, const grid_stats_t *one,
                        double target)
{
    char fine[64] = "walked alone";
    if (g->thinned)
        snprintf(fine, sizeof fine, "thinned by %dx%dx%d", g->fine_n[0], g->fine_n[1],
                 g->fine_n[2]);
    printf("  %-36s walk %dx%dx%d %s (built in %.3f s), %.1f%% of walk cells empty\n", "grids",
           g->n[0], g->n[1], g->n[2], fine, build_s, 100.0 * g->empty_frac);
    printf("  %-36s mean sigma_t %.4f, nonzero at %.1f%% of points\n", "the medium, sampled",
           g->mean_sigma_t, 100.0 * g->nonzero_frac);
    if (!(g->mean_sigma_t > 0))
        return;
    double ratio = g->mean_lookup / g->mean_sigma_t;
    printf("  %-36s density lookups %.2f (walk %.2f); one cell %.2f",
           "mean majorant / mean sigma_t", ratio, g->mean_maj / g->mean_sigma_t,
           one->mean_maj / one->mean_sigma_t);
    if (target > 0)
        printf("; target <= %.0f: %s (issue 17 measured 25.1 before, main 786b803)", target,
               ratio <= target ? "met" : "MISSED");
    printf("\n");
    printf("  %-36s %.2f with the grids, %.2f with one cell (%.2fx fewer)\n",
           "density lookups per sample", g->lookups_per_sample, one->lookups_per_sample,
           g->lookups_per_sample > 0 ? one->lookups_per_sample / g->lookups_per_sample : 0.0);
}

static int bench_skips(int scale, int nproc, results_t *R, xs_image_t *img)
{
    printf("\n3. Skips: the same render with and without each shortcut, %d %s, runs "
           "interleaved\n",
           nproc, thread_word(nproc));

    printf(" (a) majorant grids over the sparse noise medium, tracking, %d spp\n",
           GRID_SPP * scale);
    int rc = bench_skip(&R->grid, "majorant_grid", GRID_SPP * scale, img, MEDIUM_NOISE,
                        INTEG_TRACKING, 0, MEDIUM_NOISE, INTEG_TRACKING, 1);
    if (rc)
        return rc;
    const grid_stats_t *g = &R->grid.grid_with, *one = &R->grid.grid_without;
    print_skip(&R->grid, "grids of the cost model", "grid_res 1 (one cell)");
    print_grids(g, R->grid.build_with_s, one, 3.0);

    printf(" (a') majorant grids over four small smoke blobs, tracking, %d spp\n",
           GRID_SPP * scale);
    rc = bench_skip(&R->grid_blobs, "majorant_grid_blobs", GRID_SPP * scale, img, MEDIUM_BLOBS,
                    INTEG_TRACKING, 0, MEDIUM_BLOBS, INTEG_TRACKING, 1);
    if (rc)
        return rc;
    print_skip(&R->grid_blobs, "grids of the cost model", "grid_res 1 (one cell)");
    print_grids(&R->grid_blobs.grid_with, R->grid_blobs.build_with_s, &R->grid_blobs.grid_without,
                0);

    printf(" (b) homogeneous medium: closed form vs marching (step 0.05), %d spp\n",
           HOMOG_SPP * scale);
    rc = bench_skip(&R->closed_form, "closed_form", HOMOG_SPP * scale, img, MEDIUM_HOMOG,
                    INTEG_TRACKING, 0, MEDIUM_HOMOG, INTEG_MARCHING, 0);
    if (rc)
        return rc;
    print_skip(&R->closed_form, "method tracking (closed form)", "method marching");

    printf(" (c) no medium vs an unreachable medium box under the floor, %d spp\n",
           EMPTY_SPP * scale);
    rc = bench_skip(&R->empty, "no_medium", EMPTY_SPP * scale, img, NULL, INTEG_TRACKING, 0,
                    MEDIUM_UNREACHABLE, INTEG_TRACKING, 0);
    if (rc)
        return rc;
    print_skip(&R->empty, "no medium", "unreachable medium box");
    return 0;
}

/* ---- output ----------------------------------------------------------------------------- */

static void json_skip(FILE *f, const skip_result_t *k)
{
    fprintf(f, "\"%s\":{\"spp\":%d,", k->name, k->spp);
    json_timing(f, "with_skip", &k->with);
    fputc(',', f);
    json_timing(f, "without_skip", &k->without);
    fprintf(f, ",\"ratio\":%.4f,\"cpu_ratio\":%.4f}", best_s(&k->without) / best_s(&k->with),
            best_cpu_s(&k->without) / best_cpu_s(&k->with));
}

static void print_json(int scale, int nproc, const char *cpu, const char *load_start,
                       const char *load_end, double total_s, const results_t *R)
{
    FILE *f = stdout;
    fprintf(f, "{\"bench\":\"render\",\"scale\":%d,\"nproc\":%d,\"cpu\":", scale, nproc);
    json_string(f, cpu);
    fprintf(f, ",\"load_start\":");
    json_string(f, load_start);
    fprintf(f, ",\"load_end\":");
    json_string(f, load_end);
    fprintf(f, ",\"total_s\":%.3f,\"contended_runs\":%d,\"width\":%d,\"height\":%d,\"runs\":%d,",
            total_s, contended_runs, R->width, R->height, RUNS);
    const struct {
        const char *name;
        const timing_t *t;
    } rows[] = {
        {"primary_1t", &R->prim[0]},       {"primary_2t", &R->prim[1]},
        {"path_1t", &R->path[0]},          {"path_2t", &R->path[1]},
        {"raw_mix_1t", &R->mix[0]},        {"raw_mix_2t", &R->mix[1]},
        {"medium_path_1t", &R->medium[0]}, {"medium_path_2t", &R->medium[1]},
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; i++) {
        json_timing(f, rows[i].name, rows[i].t);
        fputc(',', f);
    }
    fprintf(f,
            "\"raw_mix\":{\"bounces_per_sample\":%.4f,\"shadows_per_sample\":%.4f,"
            "\"surface_points\":%zu}",
            R->bounces_per_sample, R->shadows_per_sample, R->n_pool);
    fprintf(f,
            ",\"ratio_integrator_raw\":{\"1t\":%.4f,\"2t\":%.4f,\"cpu_1t\":%.4f,"
            "\"cpu_2t\":%.4f,\"target\":0.70}",
            rate_ratio(&R->path[0], &R->mix[0], false), rate_ratio(&R->path[1], &R->mix[1], false),
            rate_ratio(&R->path[0], &R->mix[0], true), rate_ratio(&R->path[1], &R->mix[1], true));
    fprintf(f,
            ",\"speedup_2t\":{\"primary\":%.4f,\"raw_mix\":%.4f,\"path\":%.4f,"
            "\"medium_path\":%.4f,\"target\":1.90}",
            best_s(&R->prim[0]) / best_s(&R->prim[1]), best_s(&R->mix[0]) / best_s(&R->mix[1]),
            best_s(&R->path[0]) / best_s(&R->path[1]),
            best_s(&R->medium[0]) / best_s(&R->medium[1]));
    const grid_stats_t *g = &R->grid.grid_with;
    fprintf(f, ",\"skips\":{");
    json_skip(f, &R->grid);
    fprintf(f,
            ",\"grid\":{\"cells\":%zu,\"build_s\":%.6f,\"empty_frac\":%.4f,"
            "\"mean_majorant\":%.4f,\"one_cell_majorant\":%.4f,\"mean_sigma_t\":%.5f,"
            "\"nonzero_frac\":%.4f,\"thinned\":%s,\"mean_lookup_majorant\":%.5f,"
            "\"lookups_per_sample\":%.3f,\"one_cell_lookups_per_sample\":%.3f},",
            g->cells, R->grid.build_with_s, g->empty_frac, g->mean_maj,
            R->grid.grid_without.max_maj, g->mean_sigma_t, g->nonzero_frac,
            g->thinned ? "true" : "false", g->mean_lookup, g->lookups_per_sample,
            R->grid.grid_without.lookups_per_sample);
    json_skip(f, &R->grid_blobs);
    fputc(',', f);
    json_skip(f, &R->closed_form);
    fputc(',', f);
    json_skip(f, &R->empty);
    fprintf(f, "}}\n");
}

/* ---- main ------------------------------------------------------------------------------- */

static int parse_scale(int argc, char **argv)
{
    int scale = XS_BENCH_SCALE;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--scale") == 0 && i + 1 < argc)
            scale = atoi(argv[++i]);
        else if (strncmp(argv[i], "--scale=", 8) == 0)
            scale = atoi(argv[i] + 8);
        else {
            fprintf(stderr, "usage: %s [--scale N]\n", argv[0]);
            return -1;
        }
    }
    if (scale < 1 || scale > 1000) {
        fprintf(stderr, "bench_render: --scale must be 1..1000\n");
        return -1;
    }
    return scale;
}

int main(int argc, char **argv)
{
    int scale = parse_scale(argc, argv);
    if (scale < 0)
        return 2;
    setvbuf(stdout, NULL, _IOLBF, 0);
    char cpu[256], load[64], load_end[64];
    cpu_model(cpu, sizeof cpu);
    load_average(load, sizeof load);
    int nproc = xs_cpu_count();
    double t_start = now_seconds();
    printf("xsfarm render benchmark: nproc %d, cpu \"%s\", bench_scale %d, best of %d runs, "
           "load average %s\n",
           nproc, cpu, scale, RUNS, load);
#ifndef __OPTIMIZE__
    printf("warning: built without optimisation; these figures say little about releases\n");
#endif
    if (nproc < MAX_THREADS)
        printf("warning: %d CPU online; the 2-thread figures share it\n", nproc);
    printf("%-38s%9s   %9s   %9s   |    best  cpu%% |     cpu |\n", "", "run 1", "run 2", "run 3");

    results_t R;
    memset(&R, 0, sizeof R);
    int rc = -1;
    xs_image_t *img = NULL;
    bench_world_t probe; /* every variant has ROOM's film */
    if (bench_world_open(&probe, NULL, INTEG_TRACKING, 0) == 0) {
        img = new_target(probe.scene);
        bench_world_close(&probe);
    }
    if (img)
        rc = bench_throughput(scale, &R, img);
    if (!rc) {
        print_throughput_summary(&R);
        rc = bench_skips(scale, nproc, &R, img);
    }
    if (!rc) {
        double total = now_seconds() - t_start;
        load_average(load_end, sizeof load_end);
        printf("\ntotal %.1f s, load average at the end %s\n", total, load_end);
        if (contended_runs)
            printf("* %d runs got less than %.0f%% of their threads' CPU time: other processes "
                   "were running,\n  so those timings, and any speedup made from them, "
                   "understate this machine\n",
                   contended_runs, 100.0 * CONTENDED_BELOW);
        print_json(scale, nproc, cpu, load, load_end, total, &R);
    }
    xs_image_free(img);
    if (rc)
        fprintf(stderr, "bench_render: failed\n");
    return rc ? 1 : 0;
}
