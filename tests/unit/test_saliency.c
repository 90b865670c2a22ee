/*
 * Unit tests of worker/saliency.c, the Itti-Koch-Niebur 1998 model, on synthetic pictures
 * whose answer is known from the paper's pop-out experiments: one red disc among green ones,
 * one tilted bar among vertical ones, a bright square on a dark field. They also check the
 * model's structure (42 feature maps, level sizes), the N(.) operator on its own, the ranges
 * of the maps, thread-count independence, argument errors, and `xsworker saliency` end to
 * end. The time of a 512x512 computation on one thread is printed, not asserted.
 */
#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "proto/exr.h"
#include "proto/png.h"
#include "tests/unit/xs_test.h"
#include "worker/cli.h"
#include "worker/saliency.h"
#include "worker/saliency_internal.h"

/* ---- Synthetic pictures. ------------------------------------------------------------------ */

typedef struct picture {
    int w, h;
    float *r, *g, *b;
} picture_t;

static picture_t picture_new(int w, int h, float r, float g, float b)
{
    picture_t p = {.w = w, .h = h};
    size_t n = (size_t)w * h;
    p.r = malloc(n * sizeof *p.r);
    p.g = malloc(n * sizeof *p.g);
    p.b = malloc(n * sizeof *p.b);
    if (!p.r || !p.g || !p.b) {
        fprintf(stderr, "out of memory\n");
        exit(1);
    }
    for (size_t i = 0; i < n; i++) {
        p.r[i] = r;
        p.g[i] = g;
        p.b[i] = b;
    }
    return p;
}

static void picture_free(picture_t *p)
{
    free(p->r);
    free(p->g);
    free(p->b);
}

static void put(picture_t *p, int x, int y, float r, float g, float b)
{
    if (x < 0 || y < 0 || x >= p->w || y >= p->h)
        return;
    size_t i = (size_t)y * p->w + x;
    p->r[i] = r;
    p->g[i] = g;
    p->b[i] = b;
}

static void disc(picture_t *p, double cx, double cy, double radius, float r, float g, float b)
{
    for (int y = (int)(cy - radius) - 1; y <= (int)(cy + radius) + 1; y++)
        for (int x = (int)(cx - radius) - 1; x <= (int)(cx + radius) + 1; x++)
            if ((x + 0.5 - cx) * (x + 0.5 - cx) + (y + 0.5 - cy) * (y + 0.5 - cy) <=
                radius * radius)
                put(p, x, y, r, g, b);
}

/* A bar of the given length and width centred on (cx, cy), at angle degrees counter-clockwise
 * from horizontal as displayed (rows go down, hence the minus sign on y). */
static void bar(picture_t *p, double cx, double cy, double length, double width, double angle,
                float v)
{
    double a = angle * M_PI / 180.0, ux = cos(a), uy = -sin(a);
    int reach = (int)(length / 2 + width) + 1;
    for (int y = (int)cy - reach; y <= (int)cy + reach; y++)
        for (int x = (int)cx - reach; x <= (int)cx + reach; x++) {
            double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
            double along = dx * ux + dy * uy, across = -dx * uy + dy * ux;
            if (fabs(along) <= length / 2 && fabs(across) <= width / 2)
                put(p, x, y, v, v, v);
        }
}

static void rect(picture_t *p, int x0, int y0, int x1, int y1, float r, float g, float b)
{
    for (int y = y0; y < y1; y++)
        for (int x = x0; x < x1; x++)
            put(p, x, y, r, g, b);
}

static int compute(const picture_t *p, int threads, xs_saliency_t *sal, xs_saliency__stats_t *st)
{
    xs_error_t err = {0};
    int rc = xs_saliency__compute(p->r, p->g, p->b, p->w, p->h, threads, sal, st, &err);
    if (rc)
        fprintf(stderr, "xs_saliency__compute: %s\n", err.message);
    return rc;
}

static size_t argmax(const float *m, size_t n)
{
    size_t at = 0;
    for (size_t i = 1; i < n; i++)
        if (m[i] > m[at])
            at = i;
    return at;
}

/* Distance from the map's maximum to (cx, cy), in pixels. */
static double peak_distance(const float *m, int w, int h, double cx, double cy)
{
    size_t at = argmax(m, (size_t)w * h);
    double x = (double)(at % w) + 0.5, y = (double)(at / w) + 0.5;
    return hypot(x - cx, y - cy);
}

static void map_range(const float *m, size_t n, float *lo, float *hi)
{
    *lo = *hi = m[0];
    for (size_t i = 1; i < n; i++) {
        if (m[i] < *lo)
            *lo = m[i];
        if (m[i] > *hi)
            *hi = m[i];
    }
}

/* Every map is finite and inside [0, 1]. */
static void check_ranges(const xs_saliency_t *sal)
{
    const float *maps[4] = {sal->s, sal->i, sal->c, sal->o};
    size_t n = (size_t)sal->width * sal->height;
    for (int k = 0; k < 4; k++) {
        size_t bad = 0;
        for (size_t i = 0; i < n; i++)
            bad += !(maps[k][i] >= 0.0f && maps[k][i] <= 1.0f);
        XS_CHECK_INT(bad, 0);
    }
}

/* ---- Pop-out. ----------------------------------------------------------------------------- */

/*
 * The arrays below fill the whole picture with one period per 64 pixels, so that only the odd
 * item differs from the rest. (An array with an empty margin has an outline, and in this
 * model the outline of a texture is salient too: its corners can beat the odd item.)
 */

/* Colour pop-out: a red disc among 63 green discs of equal intensity, on black. */
static void test_red_disc(void)
{
    picture_t p = picture_new(512, 512, 0, 0, 0);
    double radius = 14, red_x = 0, red_y = 0;
    for (int j = 0; j < 8; j++)
        for (int i = 0; i < 8; i++) {
            double cx = 32 + 64 * i, cy = 32 + 64 * j;
            if (i == 5 && j == 2) {
                red_x = cx, red_y = cy;
                disc(&p, cx, cy, radius, 1, 0, 0);
            } else {
                disc(&p, cx, cy, radius, 0, 1, 0);
            }
        }
    xs_saliency_t sal = {0};
    xs_saliency__stats_t st;
    XS_CHECK_INT(compute(&p, 1, &sal, &st), 0);
    double d = peak_distance(sal.s, 512, 512, red_x, red_y);
    fprintf(stderr,
            "  red disc: S peak %.1f px from the red disc's centre (radius %.0f); "
            "weights I %.3g C %.3g O %.3g\n",
            d, radius, st.weight_i, st.weight_c, st.weight_o);
    XS_CHECK(d <= radius);
    XS_CHECK(peak_distance(sal.c, 512, 512, red_x, red_y) <= radius);
    /* Colour is the channel that tells the red disc apart. */
    XS_CHECK(st.weight_c > st.weight_i);
    XS_CHECK(st.weight_c > st.weight_o);
    check_ranges(&sal);
    xs_saliency_close(&sal);
    picture_free(&p);
}

/* Orientation pop-out: one bar at 45 degrees among 63 vertical ones, white on black. */
static void test_tilted_bar(void)
{
    picture_t p = picture_new(512, 512, 0, 0, 0);
    double odd_x = 0, odd_y = 0;
    for (int j = 0; j < 8; j++)
        for (int i = 0; i < 8; i++) {
            double cx = 32 + 64 * i, cy = 32 + 64 * j;
            bool odd = i == 2 && j == 5;
            if (odd)
                odd_x = cx, odd_y = cy;
            bar(&p, cx, cy, 40, 8, odd ? 45 : 90, 1.0f);
        }
    xs_saliency_t sal = {0};
    xs_saliency__stats_t st;
    XS_CHECK_INT(compute(&p, 1, &sal, &st), 0);
    double d = peak_distance(sal.s, 512, 512, odd_x, odd_y);
    fprintf(stderr,
            "  tilted bar: S peak %.1f px from the odd bar's centre (half length 20); "
            "weights I %.3g C %.3g O %.3g\n",
            d, st.weight_i, st.weight_c, st.weight_o);
    XS_CHECK(d <= 20);
    XS_CHECK(peak_distance(sal.o, 512, 512, odd_x, odd_y) <= 20);
    /* White bars: no colour at all. */
    float lo, hi;
    map_range(sal.c, (size_t)512 * 512, &lo, &hi);
    XS_CHECK_INT(hi == 0.0f, 1);
    check_ranges(&sal);
    xs_saliency_close(&sal);
    picture_free(&p);
}

/* Intensity: a bright square on a dark field. */
static void test_bright_square(void)
{
    picture_t p = picture_new(512, 384, 0.1f, 0.1f, 0.1f);
    int x0 = 300, y0 = 120, side = 48;
    rect(&p, x0, y0, x0 + side, y0 + side, 0.9f, 0.9f, 0.9f);
    xs_saliency_t sal = {0};
    xs_saliency__stats_t st;
    XS_CHECK_INT(compute(&p, 1, &sal, &st), 0);
    size_t at = argmax(sal.s, (size_t)p.w * p.h);
    int x = (int)(at % p.w), y = (int)(at / p.w);
    fprintf(stderr, "  bright square: S peak at (%d, %d), square [%d, %d) x [%d, %d)\n", x, y, x0,
            x0 + side, y0, y0 + side);
    XS_CHECK(x >= x0 && x < x0 + side && y >= y0 && y < y0 + side);
    at = argmax(sal.i, (size_t)p.w * p.h);
    x = (int)(at % p.w), y = (int)(at / p.w);
    XS_CHECK(x >= x0 && x < x0 + side && y >= y0 && y < y0 + side);
    check_ranges(&sal);
    xs_saliency_close(&sal);
    picture_free(&p);
}

/* ---- Degenerate and grey pictures, ranges. ------------------------------------------------ */

static void test_constant(void)
{
    picture_t p = picture_new(200, 150, 0.5f, 0.3f, 0.2f);
    xs_saliency_t sal = {0};
    XS_CHECK_INT(compute(&p, 1, &sal, NULL), 0);
    XS_CHECK_INT(sal.width, 200);
    XS_CHECK_INT(sal.height, 150);
    const float *maps[4] = {sal.s, sal.i, sal.c, sal.o};
    for (int k = 0; k < 4; k++) {
        float lo, hi;
        map_range(maps[k], (size_t)200 * 150, &lo, &hi);
        /* A constant image is flat in every channel: all zeros, as documented. */
        XS_CHECK_NEAR(lo, 0.0, 0.0);
        XS_CHECK_NEAR(hi, 0.0, 0.0);
    }
    xs_saliency_close(&sal);
    picture_free(&p);
}

/* A grey picture with varied intensity: r = g = b gives R = G = B = Y = 0 exactly. */
static void test_grey(void)
{
    picture_t p = picture_new(320, 240, 0, 0, 0);
    for (int y = 0; y < p.h; y++)
        for (int x = 0; x < p.w; x++) {
            float v = 0.2f + 0.6f * (float)x / (float)p.w;
            put(&p, x, y, v, v, v);
        }
    rect(&p, 40, 40, 100, 90, 1, 1, 1);
    disc(&p, 220, 160, 30, 0.05f, 0.05f, 0.05f);
    bar(&p, 250, 60, 60, 6, 30, 0.95f);
    xs_saliency_t sal = {0};
    XS_CHECK_INT(compute(&p, 1, &sal, NULL), 0);
    float lo, hi;
    map_range(sal.c, (size_t)p.w * p.h, &lo, &hi);
    XS_CHECK_NEAR(lo, 0.0, 0.0);
    XS_CHECK_NEAR(hi, 0.0, 0.0);
    map_range(sal.i, (size_t)p.w * p.h, &lo, &hi);
    XS_CHECK_NEAR(hi, 1.0, 1e-6);
    check_ranges(&sal);
    xs_saliency_close(&sal);
    picture_free(&p);
}

/* A busy picture: every map stays in [0, 1] and S spans it. Out-of-range and NaN inputs are
 * clamped. */
static void test_ranges(void)
{
    picture_t p = picture_new(300, 200, 0, 0, 0);
    uint32_t seed = 12345;
    size_t n = (size_t)p.w * p.h;
    for (size_t i = 0; i < n; i++) {
        seed = seed * 1664525u + 1013904223u;
        p.r[i] = (float)(seed >> 8) / 16777216.0f;
        seed = seed * 1664525u + 1013904223u;
        p.g[i] = (float)(seed >> 8) / 16777216.0f;
        seed = seed * 1664525u + 1013904223u;
        p.b[i] = (float)(seed >> 8) / 16777216.0f;
    }
    disc(&p, 150, 100, 40, 1, 1, 0);
    p.r[0] = NAN;
    p.g[1] = 7.0f;
    p.b[2] = -3.0f;
    xs_saliency_t sal = {0};
    XS_CHECK_INT(compute(&p, 1, &sal, NULL), 0);
    check_ranges(&sal);
    float lo, hi;
    map_range(sal.s, n, &lo, &hi);
    XS_CHECK_NEAR(lo, 0.0, 1e-6);
    XS_CHECK_NEAR(hi, 1.0, 1e-6);
    xs_saliency_close(&sal);
    picture_free(&p);
}

/* ---- Structure. --------------------------------------------------------------------------- */

static void test_structure(void)
{
    picture_t p = picture_new(512, 512, 0.2f, 0.4f, 0.6f);
    disc(&p, 100, 300, 30, 1, 0, 0);
    xs_saliency_t sal = {0};
    xs_saliency__stats_t st;
    XS_CHECK_INT(compute(&p, 1, &sal, &st), 0);
    XS_CHECK_INT(st.feature_maps, 42);
    XS_CHECK_INT(st.intensity_maps, 6);
    XS_CHECK_INT(st.color_maps, 12);
    XS_CHECK_INT(st.orientation_maps, 24);
    for (int l = 0; l < XS_SALIENCY_LEVELS; l++) {
        XS_CHECK_INT(st.level_w[l], 512 >> l);
        XS_CHECK_INT(st.level_h[l], 512 >> l);
    }
    xs_saliency_close(&sal);
    picture_free(&p);
}

/* Images too small for nine levels keep 1-pixel levels and still give valid maps. */
static void test_small(void)
{
    static const int sizes[][2] = {{64, 64}, {1, 1}, {5, 3}, {1000, 7}, {2, 300}, {17, 33}};
    for (size_t k = 0; k < sizeof sizes / sizeof *sizes; k++) {
        int w = sizes[k][0], h = sizes[k][1];
        picture_t p = picture_new(w, h, 0.1f, 0.1f, 0.1f);
        rect(&p, w / 4, h / 4, w / 2 + 1, h / 2 + 1, 1, 0.5f, 0);
        xs_saliency_t sal = {0};
        xs_saliency__stats_t st;
        XS_CHECK_INT(compute(&p, 1, &sal, &st), 0);
        XS_CHECK_INT(st.feature_maps, 42);
        for (int l = 1; l < XS_SALIENCY_LEVELS; l++) {
            int ew = st.level_w[l - 1] / 2, eh = st.level_h[l - 1] / 2;
            XS_CHECK_INT(st.level_w[l], ew > 0 ? ew : 1);
            XS_CHECK_INT(st.level_h[l], eh > 0 ? eh : 1);
        }
        if (w == 64) {
            XS_CHECK_INT(st.level_w[5], 2);
            XS_CHECK_INT(st.level_w[6], 1);
            XS_CHECK_INT(st.level_w[8], 1);
        }
        check_ranges(&sal);
        xs_saliency_close(&sal);
        picture_free(&p);
    }
}

/* Threads only share out independent tasks: the maps are bit-identical. */
static void test_threads(void)
{
    picture_t p = picture_new(333, 222, 0.3f, 0.3f, 0.3f);
    disc(&p, 80, 80, 25, 1, 0, 0);
    bar(&p, 250, 150, 60, 8, 45, 1);
    rect(&p, 150, 20, 200, 60, 0, 0, 1);
    xs_saliency_t one = {0}, many = {0};
    xs_saliency__stats_t st1, st4;
    XS_CHECK_INT(compute(&p, 1, &one, &st1), 0);
    XS_CHECK_INT(compute(&p, 4, &many, &st4), 0);
    XS_CHECK_INT(st1.threads, 1);
    XS_CHECK(st4.threads >= 1 && st4.threads <= 4);
    size_t bytes = (size_t)333 * 222 * sizeof(float);
    XS_CHECK_INT(memcmp(one.s, many.s, bytes), 0);
    XS_CHECK_INT(memcmp(one.i, many.i, bytes), 0);
    XS_CHECK_INT(memcmp(one.c, many.c, bytes), 0);
    XS_CHECK_INT(memcmp(one.o, many.o, bytes), 0);
    xs_saliency_t all = {0};
    XS_CHECK_INT(compute(&p, 0, &all, NULL), 0);
    XS_CHECK_INT(memcmp(one.s, all.s, bytes), 0);
    xs_saliency_close(&all);
    xs_saliency_close(&one);
    xs_saliency_close(&many);
    picture_free(&p);
}

static void test_errors(void)
{
    float px[4] = {0.5f, 0.5f, 0.5f, 0.5f};
    xs_saliency_t sal = {.width = 99};
    xs_error_t err = {0};
    XS_CHECK_INT(xs_saliency_compute(px, px, NULL, 2, 2, 1, &sal, &err), XS_EINVALID_FIELD);
    XS_CHECK(sal.s == NULL && sal.width == 0);
    xs_error_clear(&err);
    XS_CHECK_INT(xs_saliency_compute(px, px, px, 0, 2, 1, &sal, &err), XS_EINVALID_FIELD);
    XS_CHECK_CONTAINS(err.message, "0x2");
    xs_error_clear(&err);
    XS_CHECK_INT(xs_saliency_compute(px, px, px, 70000, 1, 1, &sal, &err), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_saliency_compute(px, px, px, 2, 2, 1, NULL, NULL), XS_EINVALID_FIELD);
    xs_saliency_close(NULL);
    xs_saliency_close(&sal);
    XS_CHECK_INT(xs_saliency_compute(px, px, px, 2, 2, 1, &sal, NULL), 0);
    xs_saliency_close(&sal);
    xs_saliency_close(&sal);
}

/* ---- N(.) --------------------------------------------------------------------------------- */

static void add_bump(float *m, int w, int h, double cx, double cy, double sigma, double amp)
{
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
            m[(size_t)y * w + x] += (float)(amp * exp(-d2 / (2 * sigma * sigma)));
        }
}

static void test_normalize(void)
{
    enum { W = 64, H = 64 };
    static float one[W * H], many[W * H];
    memset(one, 0, sizeof one);
    memset(many, 0, sizeof many);
    /* One strong peak with a few weak ones, against sixteen equal peaks. */
    add_bump(one, W, H, 20, 40, 3, 1.0);
    add_bump(one, W, H, 50, 10, 3, 0.2);
    add_bump(one, W, H, 45, 50, 3, 0.15);
    for (int j = 0; j < 4; j++)
        for (int i = 0; i < 4; i++)
            add_bump(many, W, H, 8 + 16 * i, 8 + 16 * j, 3, 1.0);
    float w_one = xs_saliency__normalize(one, W, H);
    float w_many = xs_saliency__normalize(many, W, H);
    float lo, hi_one, hi_many;
    map_range(one, W * H, &lo, &hi_one);
    map_range(many, W * H, &lo, &hi_many);
    fprintf(stderr, "  N: weight %.4f for one peak, %.2g for sixteen equal peaks\n", w_one, w_many);
    XS_CHECK(w_one > 0.6f);
    XS_CHECK(w_many < 1e-3f);
    XS_CHECK(hi_one > 100 * hi_many);
    XS_CHECK_NEAR(hi_one, w_one, 1e-6);

    /* Exact weights: the global peak 1 at one pixel, a 2x2 plateau at 0.5 (counted once) and
     * a single pixel at 0.8: mean of the other maxima 0.65, weight 0.35^2. */
    static float m[8 * 8];
    memset(m, 0, sizeof m);
    m[1 * 8 + 1] = 1.0f;
    m[5 * 8 + 5] = m[5 * 8 + 6] = m[6 * 8 + 5] = m[6 * 8 + 6] = 0.5f;
    m[1 * 8 + 6] = 0.8f;
    XS_CHECK_NEAR(xs_saliency__normalize(m, 8, 8), 0.35 * 0.35, 1e-6);
    XS_CHECK_NEAR(m[1 * 8 + 1], 0.35 * 0.35, 1e-6);
    /* Maxima at or below 1/10 of the range are ignored; a lone peak keeps weight 1. */
    memset(m, 0, sizeof m);
    m[3 * 8 + 3] = 2.0f;
    m[7 * 8 + 0] = 0.2f;
    XS_CHECK_NEAR(xs_saliency__normalize(m, 8, 8), 1.0, 0.0);
    XS_CHECK_NEAR(m[3 * 8 + 3], 1.0, 0.0);
    /* The range is rescaled first: an offset does not matter. */
    for (int i = 0; i < 64; i++)
        m[i] = 5.0f;
    m[2 * 8 + 2] = 6.0f;
    m[6 * 8 + 6] = 5.5f;
    XS_CHECK_NEAR(xs_saliency__normalize(m, 8, 8), 0.25, 1e-6);
    /* Two equal peaks cancel each other; a flat map gives zeros and weight 0. */
    memset(m, 0, sizeof m);
    m[1 * 8 + 1] = m[6 * 8 + 6] = 1.0f;
    XS_CHECK_NEAR(xs_saliency__normalize(m, 8, 8), 0.0, 0.0);
    for (int i = 0; i < 64; i++)
        m[i] = 0.25f + (i % 2) * 1e-6f;
    XS_CHECK_NEAR(xs_saliency__normalize(m, 8, 8), 0.0, 0.0);
    map_range(m, 64, &lo, &hi_one);
    XS_CHECK_NEAR(hi_one, 0.0, 0.0);
}

/* ---- Timing. ------------------------------------------------------------------------------ */

static double clock_ms(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

/* Wall time and this thread's CPU time (which excludes waiting for a busy CPU but includes
 * the kernel's work of mapping fresh pages). The first run also pays for growing the heap. */
static void test_timing(void)
{
    picture_t p = picture_new(512, 512, 0.2f, 0.3f, 0.4f);
    for (int k = 0; k < 40; k++)
        disc(&p, 30 + (k * 97) % 460, 30 + (k * 53) % 460, 5 + k % 17, (k % 3) / 2.0f,
             (k % 5) / 4.0f, (k % 7) / 6.0f);
    enum { RUNS = 5 };
    double wall[RUNS], cpu[RUNS];
    for (int k = 0; k < RUNS; k++) {
        xs_saliency_t sal = {0};
        double w0 = clock_ms(CLOCK_MONOTONIC), c0 = clock_ms(CLOCK_THREAD_CPUTIME_ID);
        XS_CHECK_INT(compute(&p, 1, &sal, NULL), 0);
        cpu[k] = clock_ms(CLOCK_THREAD_CPUTIME_ID) - c0;
        wall[k] = clock_ms(CLOCK_MONOTONIC) - w0;
        xs_saliency_close(&sal);
    }
    double best_wall = wall[0], best_cpu = cpu[0], sum_wall = 0;
    for (int k = 0; k < RUNS; k++) {
        best_wall = wall[k] < best_wall ? wall[k] : best_wall;
        best_cpu = cpu[k] < best_cpu ? cpu[k] : best_cpu;
        sum_wall += wall[k];
    }
    fprintf(stderr,
            "  timing: 512x512 on 1 thread: first %.2f ms, best %.2f ms, mean %.2f ms wall; "
            "best %.2f ms CPU (%d runs)\n",
            wall[0], best_wall, sum_wall / RUNS, best_cpu, RUNS);
    xs_saliency_t sal = {0};
    double w0 = clock_ms(CLOCK_MONOTONIC);
    XS_CHECK_INT(compute(&p, 4, &sal, NULL), 0);
    fprintf(stderr, "  timing: 512x512 on up to 4 threads: %.2f ms wall\n",
            clock_ms(CLOCK_MONOTONIC) - w0);
    xs_saliency_close(&sal);
    picture_free(&p);
}

/* ---- `xsworker saliency`. ----------------------------------------------------------------- */

static int run_cli(int argc, const char **argv)
{
    return xs_worker_main(argc, (char **)argv);
}

static void test_cli(void)
{
    char dir[] = "/tmp/xs_test_saliency_XXXXXX";
    if (!mkdtemp(dir)) {
        XS_CHECK(!"mkdtemp failed");
        return;
    }
    char png[256], exr_in[256], out[256], pngdir[256];
    snprintf(png, sizeof png, "%s/in.png", dir);
    snprintf(exr_in, sizeof exr_in, "%s/in.exr", dir);
    snprintf(out, sizeof out, "%s/s.exr", dir);
    snprintf(pngdir, sizeof pngdir, "%s/maps", dir);

    /* The red-disc picture as linear radiance: pure primaries are the same in both spaces. */
    picture_t p = picture_new(256, 256, 0, 0, 0);
    double red_x = 0, red_y = 0;
    for (int j = 0; j < 4; j++)
        for (int i = 0; i < 4; i++) {
            double cx = 32 + 64 * i, cy = 32 + 64 * j;
            bool red = i == 1 && j == 2;
            if (red)
                red_x = cx, red_y = cy;
            disc(&p, cx, cy, 14, red ? 1 : 0, red ? 0 : 1, 0);
        }
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_image_new(256, 256, 0, 0, 256, 256, &img), 0);
    const float *src[3] = {p.r, p.g, p.b};
    const char *names[3] = {"R", "G", "B"};
    for (int k = 0; k < 3; k++) {
        int c = xs_image_add_channel(img, names[k]);
        XS_CHECK_INT(c, k);
        memcpy(img->data[c], src[k], (size_t)256 * 256 * sizeof(float));
    }
    XS_CHECK_INT(xs_exr_write(exr_in, img, &err), 0);
    XS_CHECK_INT(xs_png_write_preview(png, img, 0, 1, 2, 0.0, &err), 0);
    xs_image_free(img);

    const char *inputs[2] = {exr_in, png};
    for (int k = 0; k < 2; k++) {
        const char *argv[] = {"xsworker", "saliency",  inputs[k], "-o",
                              out,        "--png-dir", pngdir,    "--quiet"};
        XS_CHECK_INT(run_cli(8, argv), 0);
        xs_image_t *maps = NULL;
        XS_CHECK_INT(xs_exr_read(out, &maps, &err), 0);
        if (!maps)
            continue;
        const char *ch[4] = {"xs.S", "xs.I", "xs.C", "xs.O"};
        for (int c = 0; c < 4; c++)
            XS_CHECK(xs_image_channel(maps, ch[c]) >= 0);
        int cs = xs_image_channel(maps, "xs.S");
        if (cs >= 0) {
            double d = peak_distance(maps->data[cs], 256, 256, red_x, red_y);
            fprintf(stderr, "  cli (%s): S peak %.1f px from the red disc\n", k ? "png" : "exr", d);
            XS_CHECK(d <= 14);
        }
        xs_image_free(maps);
    }
    const char *pngs[8] = {"S.png", "S_heat.png", "I.png", "I_heat.png",
                           "C.png", "C_heat.png", "O.png", "O_heat.png"};
    for (int k = 0; k < 8; k++) {
        char path[512];
        snprintf(path, sizeof path, "%s/%s", pngdir, pngs[k]);
        XS_CHECK_INT(access(path, R_OK), 0);
        unlink(path);
    }
    rmdir(pngdir);

    /* Usage errors and unreadable inputs exit 2. */
    char missing[256];
    snprintf(missing, sizeof missing, "%s/missing.png", dir);
    const char *a1[] = {"xsworker", "saliency", missing, "-o", out};
    XS_CHECK_INT(run_cli(5, a1), 2);
    const char *a2[] = {"xsworker", "saliency", png};
    XS_CHECK_INT(run_cli(3, a2), 2);
    const char *a3[] = {"xsworker", "saliency", png, "-o"};
    XS_CHECK_INT(run_cli(4, a3), 2);
    const char *a4[] = {"xsworker", "saliency", png, "-o", out, "--bogus"};
    XS_CHECK_INT(run_cli(6, a4), 2);
    const char *a5[] = {"xsworker", "saliency", png, "-o", out, "--threads", "zero"};
    XS_CHECK_INT(run_cli(7, a5), 2);
    const char *a6[] = {"xsworker", "saliency", dir, "-o", out};
    XS_CHECK_INT(run_cli(5, a6), 2);
    /* A file that is neither format. */
    char junk[256];
    snprintf(junk, sizeof junk, "%s/junk.png", dir);
    FILE *f = fopen(junk, "wb");
    if (f) {
        fputs("not an image at all", f);
        fclose(f);
    }
    const char *a7[] = {"xsworker", "saliency", junk, "-o", out};
    XS_CHECK_INT(run_cli(5, a7), 2);

    unlink(junk);
    unlink(out);
    unlink(png);
    unlink(exr_in);
    XS_CHECK_INT(rmdir(dir), 0);
    picture_free(&p);
}

int main(void)
{
    XS_RUN(test_normalize);
    XS_RUN(test_structure);
    XS_RUN(test_red_disc);
    XS_RUN(test_tilted_bar);
    XS_RUN(test_bright_square);
    XS_RUN(test_constant);
    XS_RUN(test_grey);
    XS_RUN(test_ranges);
    XS_RUN(test_small);
    XS_RUN(test_threads);
    XS_RUN(test_errors);
    XS_RUN(test_cli);
    XS_RUN(test_timing);
    return xs_test_finish();
}
