/*
 * The prepass benchmark (issue "The XS-map"): for every scene in scenes/, the cost of the
 * prepass broken down (depth + snapshot, X, saliency, estimate + combine) as a fraction of the
 * gold render of the same scene (16 spp, 2 threads), and how much --reuse-depth saves after a
 * medium change; then the saliency model alone on a 512x512 image on one thread.
 * Targets (printed, never asserted): prepass under 5% of gold; saliency under 50 ms.
 *
 *   bench_prepass [--scale N] [SCENES_DIR]
 */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../../proto/scene.h"
#include "../../worker/prepass.h"
#include "../../worker/render.h"
#include "../../worker/saliency.h"
#include "../../worker/world.h"

#ifndef XS_BENCH_SCALE
#define XS_BENCH_SCALE 1
#endif
#ifndef XS_SCENES_DIR
#define XS_SCENES_DIR "scenes"
#endif

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static double best_of(double a, double b)
{
    return a < b ? a : b;
}

static void bench_scene(const char *path, int spp)
{
    xs_error_t err = {0};
    xs_scene_t *sc = NULL;
    xs_world_t *w = NULL;
    if (xs_scene_load_file(path, NULL, &sc, &err) || xs_world_new(sc, NULL, &w, &err)) {
        printf("  %-28s skipped: %s\n", path, err.message);
        xs_scene_free(sc);
        return;
    }
    int W = sc->film.width, H = sc->film.height;
    /* Gold render, 2 threads. */
    xs_image_t *img = NULL;
    xs_image_new(W, H, 0, 0, W, H, &img);
    xs_image_add_channel(img, "R");
    xs_image_add_channel(img, "G");
    xs_image_add_channel(img, "B");
    xs_render_opts_t ro = {.x0 = 0, .y0 = 0, .x1 = W, .y1 = H, .threads = 2, .spp = spp};
    xs_render_stats_t rs = {0};
    xs_render(w, &ro, img, &rs, &err);
    /* Prepass, best of two, 2 threads, then a reuse after a medium change (same scene). */
    xs_prepass_stats_t best = {0}, ps, reuse_st;
    xs_image_t *maps = NULL, *maps2 = NULL;
    for (int rep = 0; rep < 2; rep++) {
        xs_image_free(maps);
        maps = NULL;
        xs_prepass_run(w, NULL, 2, &maps, &ps, &err);
        if (rep == 0 || ps.t_total < best.t_total)
            best = ps;
    }
    double t_reuse = 0;
    if (maps) {
        xs_prepass_run(w, maps, 2, &maps2, &reuse_st, &err);
        t_reuse = reuse_st.t_total;
    }
    const char *name = strrchr(path, '/') ? strrchr(path, '/') + 1 : path;
    double gold = rs.seconds;
    printf("  %-14s %4dx%-4d gold %7.2f s | prepass %6.3f s = %5.2f%% of gold %s | "
           "depth+snapshot %6.3f  X %6.3f  saliency %6.3f  combine %6.3f | reuse %6.3f s (%.1fx)\n",
           name, W, H, gold, best.t_total, 100.0 * best.t_total / gold,
           best.t_total < 0.05 * gold ? "(target <5%: met)" : "(target <5%: MISSED)",
           best.t_snapshot, best.t_depth_x, best.t_saliency, best.t_combine, t_reuse,
           t_reuse > 0 ? best.t_total / t_reuse : 0.0);
    printf("{\"bench\":\"prepass\",\"scene\":\"%s\",\"gold_s\":%.4f,\"prepass_s\":%.4f,"
           "\"fraction\":%.5f,\"depth_snapshot_s\":%.4f,\"x_s\":%.4f,\"saliency_s\":%.4f,"
           "\"combine_s\":%.4f,\"reuse_s\":%.4f}\n",
           name, gold, best.t_total, best.t_total / gold, best.t_snapshot, best.t_depth_x,
           best.t_saliency, best.t_combine, t_reuse);
    xs_image_free(maps);
    xs_image_free(maps2);
    xs_image_free(img);
    xs_world_free(w);
    xs_scene_free(sc);
}

static void bench_saliency(void)
{
    enum { N = 512 };
    float *rgb = malloc(3 * N * N * sizeof *rgb);
    uint64_t h = 88172645463325252ull;
    for (int i = 0; i < 3 * N * N; i++) {
        h ^= h << 13, h ^= h >> 7, h ^= h << 17;
        int x = (i % (N * N)) % N, y = (i % (N * N)) / N;
        rgb[i] = (float)(0.5 + 0.3 * sin(x * 0.05 + (i / (N * N))) * cos(y * 0.03) +
                         0.1 * (double)(h >> 40) / (double)(1 << 24));
    }
    double best = 1e9;
    for (int rep = 0; rep < 7; rep++) {
        xs_saliency_t s = {0};
        xs_error_t err = {0};
        double t0 = now();
        xs_saliency_compute(rgb, rgb + N * N, rgb + 2 * N * N, N, N, 1, &s, &err);
        best = best_of(best, now() - t0);
        xs_saliency_close(&s);
    }
    printf("  saliency 512x512, 1 thread: %.1f ms (best of 7) %s\n", best * 1e3,
           best < 0.05 ? "(target <50 ms: met)" : "(target <50 ms: MISSED)");
    printf("{\"bench\":\"saliency\",\"size\":512,\"threads\":1,\"ms\":%.3f}\n", best * 1e3);
    free(rgb);
}

int main(int argc, char **argv)
{
    int scale = XS_BENCH_SCALE;
    const char *dir = XS_SCENES_DIR;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--scale") && i + 1 < argc)
            scale = atoi(argv[++i]);
        else
            dir = argv[i];
    }
    if (scale < 1)
        scale = 1;
    printf("xsfarm prepass benchmark: scenes in %s, gold at %d spp on 2 threads\n", dir,
           16 * scale);
    DIR *d = opendir(dir);
    if (!d) {
        perror(dir);
        return 1;
    }
    char *names[256];
    int n = 0;
    for (struct dirent *e; (e = readdir(d)) && n < 256;) {
        size_t l = strlen(e->d_name);
        if (l > 5 && !strcmp(e->d_name + l - 5, ".json"))
            names[n++] = strdup(e->d_name);
    }
    closedir(d);
    qsort(names, (size_t)n, sizeof *names, cmp_str);
    for (int i = 0; i < n; i++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        bench_scene(path, 16 * scale);
        free(names[i]);
    }
    bench_saliency();
    return 0;
}
