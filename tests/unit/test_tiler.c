/*
 * Unit tests for daemon/tiler.c: importance-balanced bisection and the equal-area grid. Every
 * result is checked for the invariants of tiler.h (exact partition through a coverage count,
 * minimum size, per-tile cost equal to its pixels' sum, dispatch order), and the bisection
 * for balance on a bright corner and on smooth random maps (every tile within 10% of the
 * mean, the farm's requirement), for even tiling of an all-zero map, for termination on a
 * single spike, for K beyond what the frame holds, for tiny frames, for large frames that
 * use the block table, and for determinism. The balance tests print max / mean and
 * min / mean of the tile costs for each case.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "daemon/tiler.h"
#include "tests/unit/xs_test.h"

static float *map_new(int w, int h, float v)
{
    float *m = malloc((size_t)w * (size_t)h * sizeof *m);
    for (size_t i = 0; i < (size_t)w * (size_t)h; i++)
        m[i] = v;
    return m;
}

/* A deterministic pseudo-random map in [0, 1). */
static float *map_random(int w, int h, uint32_t seed)
{
    float *m = malloc((size_t)w * (size_t)h * sizeof *m);
    for (size_t i = 0; i < (size_t)w * (size_t)h; i++) {
        seed = seed * 1664525u + 1013904223u;
        m[i] = (float)(seed >> 8) / 16777216.0f;
    }
    return m;
}

static double rect_sum(const float *m, int w, const xs_tile_rect_t *t)
{
    double s = 0.0;
    for (int y = t->y0; y < t->y1; y++) {
        for (int x = t->x0; x < t->x1; x++) {
            float v = m[(size_t)y * w + x];
            s += v > 0.0f ? v : 0.0;
        }
    }
    return s;
}

/* The invariants every tiling must keep. cost NULL: tile costs are areas. */
static void check_tiling(const xs_tile_rect_t *tiles, size_t n, int w, int h, int min_size,
                         const float *cost)
{
    XS_CHECK(n >= 1);
    unsigned char *cover = calloc((size_t)w * (size_t)h, 1);
    int bad_bounds = 0, bad_size = 0, bad_cost = 0, bad_order = 0;
    int min_w = w < min_size ? w : min_size, min_h = h < min_size ? h : min_size;
    for (size_t i = 0; i < n; i++) {
        const xs_tile_rect_t *t = &tiles[i];
        if (t->x0 < 0 || t->y0 < 0 || t->x1 > w || t->y1 > h || t->x1 <= t->x0 || t->y1 <= t->y0) {
            bad_bounds++;
            continue;
        }
        if (t->x1 - t->x0 < min_w || t->y1 - t->y0 < min_h)
            bad_size++;
        for (int y = t->y0; y < t->y1; y++) {
            for (int x = t->x0; x < t->x1; x++)
                cover[(size_t)y * w + x]++;
        }
        double want = cost ? rect_sum(cost, w, t) : (double)(t->x1 - t->x0) * (t->y1 - t->y0);
        if (!(fabs(t->cost - want) <= 1e-9 * (fabs(want) + 1.0)))
            bad_cost++;
        if (i > 0) {
            const xs_tile_rect_t *p = &tiles[i - 1];
            if (p->cost < t->cost ||
                (p->cost == t->cost && (p->y0 > t->y0 || (p->y0 == t->y0 && p->x0 > t->x0))))
                bad_order++;
        }
    }
    size_t not_once = 0;
    for (size_t i = 0; i < (size_t)w * (size_t)h; i++)
        not_once += cover[i] != 1;
    free(cover);
    XS_CHECK_INT(bad_bounds, 0);
    XS_CHECK_INT(bad_size, 0);
    XS_CHECK_INT(not_once, 0);
    XS_CHECK_INT(bad_cost, 0);
    XS_CHECK_INT(bad_order, 0);
}

/* The spread of the tiles' costs: max / mean and min / mean. */
static void cost_spread(const xs_tile_rect_t *tiles, size_t n, double *max_ratio, double *min_ratio)
{
    double total = 0.0, hi = 0.0, lo = INFINITY;
    for (size_t i = 0; i < n; i++) {
        total += tiles[i].cost;
        hi = fmax(hi, tiles[i].cost);
        lo = fmin(lo, tiles[i].cost);
    }
    double mean = total / (double)n;
    *max_ratio = hi / mean;
    *min_ratio = lo / mean;
}

/* The design's example: a 32 x 32 corner a hundred times costlier than the rest. Every K the
 * farm uses must give tiles within 10% of the mean; K = 12 (3 workers) is the case the old
 * costliest-first halving failed (tiles of cost c and c / 2, max / mean 1.49), and K = 24
 * needs the lookahead of region_split (the plain k / 2 shares give max / mean 1.50). */
static void test_bright_corner(void)
{
    int w = 256, h = 256;
    float *m = map_new(w, h, 1.0f);
    for (int y = 0; y < 32; y++) {
        for (int x = 0; x < 32; x++)
            m[y * w + x] = 100.0f;
    }
    static const int ks[] = {4, 8, 12, 16, 24};
    for (size_t i = 0; i < sizeof ks / sizeof ks[0]; i++) {
        xs_tile_rect_t *t = NULL;
        size_t n = 0;
        XS_CHECK_INT(xs_tiler_split(m, w, h, ks[i], 8, &t, &n, NULL), 0);
        XS_CHECK_INT(n, ks[i]);
        check_tiling(t, n, w, h, 8, m);
        double hi, lo;
        cost_spread(t, n, &hi, &lo);
        XS_CHECK_NEAR(hi, 1.0, 0.10);
        XS_CHECK_NEAR(lo, 1.0, 0.10);
        fprintf(stderr, "  bright corner, K = %2d: max/mean %.3f, min/mean %.3f\n", ks[i], hi, lo);
        free(t);
    }
    free(m);
}

/* The equal-area grid puts the whole corner into one tile: it is the worse baseline. */
static void test_bright_corner_baseline(void)
{
    int w = 256, h = 256;
    float *m = map_new(w, h, 1.0f);
    for (int y = 0; y < 32; y++) {
        for (int x = 0; x < 32; x++)
            m[y * w + x] = 100.0f;
    }
    xs_tile_rect_t *t = NULL, *g = NULL;
    size_t n = 0, ng = 0;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_tiler_split(m, w, h, 16, 8, &t, &n, &err), 0);
    XS_CHECK_INT(n, 16);
    double total = 0.0;
    for (size_t i = 0; i < n; i++)
        total += t[i].cost;
    XS_CHECK_NEAR(total, 65536.0 - 1024.0 + 102400.0, 1e-6);

    XS_CHECK_INT(xs_tiler_equal_area(m, w, h, 16, 8, &g, &ng, &err), 0);
    XS_CHECK_INT(ng, 16);
    check_tiling(g, ng, w, h, 8, m);
    XS_CHECK(g[0].cost > 2.0 * t[0].cost);
    double hi, lo;
    cost_spread(g, ng, &hi, &lo);
    fprintf(stderr, "  bright corner, K = 16, equal-area grid: max/mean %.3f, min/mean %.3f\n", hi,
            lo);
    free(g);
    free(t);
    free(m);
}

/* A zero map carries no information, so it must tile like an area map: equal squares. */
static void test_all_zero(void)
{
    int w = 256, h = 256;
    float *m = map_new(w, h, 0.0f);
    xs_tile_rect_t *t = NULL;
    size_t n = 0;
    XS_CHECK_INT(xs_tiler_split(m, w, h, 16, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 16);
    check_tiling(t, n, w, h, 8, m);
    for (size_t i = 0; i < n; i++) {
        XS_CHECK_INT(t[i].x1 - t[i].x0, 64);
        XS_CHECK_INT(t[i].y1 - t[i].y0, 64);
        XS_CHECK_NEAR(t[i].cost, 0.0, 0.0);
    }
    /* Equal costs dispatch top-left first. */
    XS_CHECK_INT(t[0].x0, 0);
    XS_CHECK_INT(t[0].y0, 0);
    XS_CHECK_INT(t[n - 1].x0, 192);
    XS_CHECK_INT(t[n - 1].y0, 192);
    free(t);

    /* K that is no power of two, and odd sizes, still give equal areas: each split shares
     * the area in proportion to the tile counts, to within whole rows or columns. */
    static const struct {
        int w, h, k;
    } cases[] = {{256, 256, 7}, {256, 256, 12}, {256, 256, 24}, {203, 97, 7}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        int cw = cases[c].w, ch = cases[c].h;
        XS_CHECK_INT(xs_tiler_split(m, cw, ch, cases[c].k, 8, &t, &n, NULL), 0);
        XS_CHECK_INT(n, cases[c].k);
        check_tiling(t, n, cw, ch, 8, m);
        double mean = (double)cw * ch / (double)n, hi = 0.0, lo = INFINITY;
        for (size_t i = 0; i < n; i++) {
            double area = (double)(t[i].x1 - t[i].x0) * (double)(t[i].y1 - t[i].y0);
            hi = fmax(hi, area / mean);
            lo = fmin(lo, area / mean);
        }
        XS_CHECK_NEAR(hi, 1.0, 0.03);
        XS_CHECK_NEAR(lo, 1.0, 0.03);
        fprintf(stderr, "  all zero, %d x %d, K = %2d: area max/mean %.3f, min/mean %.3f\n", cw, ch,
                cases[c].k, hi, lo);
        free(t);
    }
    free(m);
}

/* A smooth map: the sum of a few Gaussian blobs of random centre, width (20 to 60 pixels) and
 * height, from a deterministic generator. Far from every blob the cost falls to zero. */
static float *map_blobs(int w, int h, int n_blobs, uint32_t seed)
{
    float *m = map_new(w, h, 0.0f);
    for (int b = 0; b < n_blobs; b++) {
        double u[4];
        for (int j = 0; j < 4; j++) {
            seed = seed * 1664525u + 1013904223u;
            u[j] = (double)(seed >> 8) / 16777216.0;
        }
        double cx = u[0] * w, cy = u[1] * h, sigma = 20.0 + 40.0 * u[2], height = 1.0 + 9.0 * u[3];
        for (int y = 0; y < h; y++) {
            for (int x = 0; x < w; x++) {
                double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
                m[(size_t)y * w + x] += (float)(height * exp(-d2 / (2.0 * sigma * sigma)));
            }
        }
    }
    return m;
}

/* Smooth maps are the common case: every tile within 10% of the mean, for K that are no
 * power of two. */
static void test_smooth_maps(void)
{
    int w = 320, h = 240;
    static const int ks[] = {7, 12, 20};
    for (uint32_t seed = 1; seed <= 4; seed++) {
        float *m = map_blobs(w, h, 2 + (int)seed % 3, seed);
        for (size_t i = 0; i < sizeof ks / sizeof ks[0]; i++) {
            xs_tile_rect_t *t = NULL;
            size_t n = 0;
            XS_CHECK_INT(xs_tiler_split(m, w, h, ks[i], 8, &t, &n, NULL), 0);
            XS_CHECK_INT(n, ks[i]);
            check_tiling(t, n, w, h, 8, m);
            double hi, lo;
            cost_spread(t, n, &hi, &lo);
            XS_CHECK_NEAR(hi, 1.0, 0.10);
            XS_CHECK_NEAR(lo, 1.0, 0.10);
            fprintf(stderr, "  blobs, seed %u, K = %2d: max/mean %.3f, min/mean %.3f\n", seed,
                    ks[i], hi, lo);
            free(t);
        }
        free(m);
    }
}

/* One bright pixel: no cut can balance it, so the tiler must still stop at exactly K tiles,
 * with the spike's tile dispatched first.
 *
 * The old costliest-first halving split the spike's region for as long as it could, so its
 * tile was always under 16 pixels wide; this test asserted that. The count-allocating
 * bisection instead gives each side of a cut a fixed number of tiles. With nothing but the
 * spike, every cut of its region is equally bad (one side holds all the cost), so the cut
 * goes through the middle, the empty side is cut by area, and the frame becomes the same
 * 4 x 4 grid of 64 x 64 tiles an all-zero map gives: the spike's tile costs 1000 whatever its
 * size, so none is better. Over a faint background the lookahead finds that the smallest
 * tile around the spike is the least costly worst tile, and the spike's tile shrinks to the
 * minimum size again. */
static void test_spike(void)
{
    int w = 256, h = 256, sx = 77, sy = 140;
    for (int background = 0; background <= 1; background++) {
        float *m = map_new(w, h, (float)background * 1e-3f);
        m[sy * w + sx] = 1000.0f;
        xs_tile_rect_t *t = NULL;
        size_t n = 0;
        XS_CHECK_INT(xs_tiler_split(m, w, h, 16, 8, &t, &n, NULL), 0);
        XS_CHECK_INT(n, 16);
        check_tiling(t, n, w, h, 8, m);
        XS_CHECK(t[0].x0 <= sx && sx < t[0].x1 && t[0].y0 <= sy && sy < t[0].y1);
        if (background) {
            XS_CHECK(t[0].x1 - t[0].x0 < 16);
            XS_CHECK(t[0].y1 - t[0].y0 < 16);
        } else {
            for (size_t i = 0; i < n; i++) {
                XS_CHECK_INT(t[i].x1 - t[i].x0, 64);
                XS_CHECK_INT(t[i].y1 - t[i].y0, 64);
            }
        }
        double hi, lo;
        cost_spread(t, n, &hi, &lo);
        fprintf(stderr, "  spike, background %g: max/mean %.3f, spike's tile %d x %d\n",
                background * 1e-3, hi, t[0].x1 - t[0].x0, t[0].y1 - t[0].y0);
        free(t);
        free(m);
    }

    /* A K that is no power of two stops at K as well. */
    float *s = map_new(w, h, 0.0f);
    s[sy * w + sx] = 1000.0f;
    xs_tile_rect_t *st = NULL;
    size_t sn = 0;
    XS_CHECK_INT(xs_tiler_split(s, w, h, 12, 8, &st, &sn, NULL), 0);
    XS_CHECK_INT(sn, 12);
    check_tiling(st, sn, w, h, 8, s);
    XS_CHECK(st[0].x0 <= sx && sx < st[0].x1 && st[0].y0 <= sy && sy < st[0].y1);
    free(st);
    free(s);

    /* A spike in the very corner pixel, and with many more tiles than needed. */
    float *m = map_new(64, 64, 0.0f);
    m[0] = 5.0f;
    xs_tile_rect_t *t = NULL;
    size_t n = 0;
    XS_CHECK_INT(xs_tiler_split(m, 64, 64, 1000, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 64);
    check_tiling(t, n, 64, 64, 8, m);
    XS_CHECK_INT(t[0].x0, 0);
    XS_CHECK_INT(t[0].y0, 0);
    XS_CHECK_NEAR(t[0].cost, 5.0, 0.0);
    free(t);
    free(m);
}

static void test_k_one(void)
{
    float *m = map_random(123, 45, 7);
    xs_tile_rect_t *t = NULL;
    size_t n = 0;
    XS_CHECK_INT(xs_tiler_split(m, 123, 45, 1, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 1);
    XS_CHECK_INT(t[0].x0, 0);
    XS_CHECK_INT(t[0].y0, 0);
    XS_CHECK_INT(t[0].x1, 123);
    XS_CHECK_INT(t[0].y1, 45);
    check_tiling(t, n, 123, 45, 8, m);
    free(t);
    XS_CHECK_INT(xs_tiler_equal_area(m, 123, 45, 1, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 1);
    check_tiling(t, n, 123, 45, 8, m);
    free(t);
    free(m);
}

/* Frames below the minimum size in one or both dimensions keep that dimension whole. */
static void test_small_frames(void)
{
    float *m = map_random(5, 100, 3);
    xs_tile_rect_t *t = NULL;
    size_t n = 0;

    XS_CHECK_INT(xs_tiler_split(m, 5, 3, 16, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 1);
    check_tiling(t, n, 5, 3, 8, m);
    free(t);

    XS_CHECK_INT(xs_tiler_split(m, 1, 1, 4, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 1);
    check_tiling(t, n, 1, 1, 8, m);
    free(t);

    /* 5 wide: every tile is 5 wide; 100 tall holds at most 12 tiles of 8 rows. (The old
     * costliest-first halving could stop anywhere from 6 to 12; the count-allocating
     * bisection never asks a region for more tiles than it holds, so it makes all 12.) */
    XS_CHECK_INT(xs_tiler_split(m, 5, 100, 16, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 12);
    check_tiling(t, n, 5, 100, 8, m);
    for (size_t i = 0; i < n; i++)
        XS_CHECK_INT(t[i].x1 - t[i].x0, 5);
    free(t);

    /* 15 x 6 cannot be cut at all with a minimum of 8. */
    XS_CHECK_INT(xs_tiler_split(m, 15, 6, 16, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 1);
    free(t);

    XS_CHECK_INT(xs_tiler_equal_area(m, 5, 100, 16, 8, &t, &n, NULL), 0);
    XS_CHECK(n >= 1 && n <= 12);
    check_tiling(t, n, 5, 100, 8, m);
    free(t);

    /* min_size 0 means the default of 8. */
    float *z = map_new(32, 32, 1.0f);
    XS_CHECK_INT(xs_tiler_split(z, 32, 32, 1000, 0, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 16);
    check_tiling(t, n, 32, 32, XS_TILER_MIN_SIZE, z);
    free(t);
    free(z);
    free(m);
}

/* A K beyond what the frame holds at the minimum size gives as many tiles as fit: the
 * grid's count, floor(w / min) x floor(h / min), on any map. */
static void test_too_many(void)
{
    static const struct {
        int w, h, min_size, fit;
    } cases[] = {{100, 60, 8, 12 * 7}, {203, 97, 8, 25 * 12}, {100, 60, 20, 5 * 3}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        int w = cases[c].w, h = cases[c].h;
        float *m = map_random(w, h, 11 + (uint32_t)c);
        for (int smooth = 0; smooth <= 1; smooth++) {
            float *cost = smooth ? map_blobs(w, h, 3, 5) : m;
            xs_tile_rect_t *t = NULL;
            size_t n = 0;
            XS_CHECK_INT(xs_tiler_split(cost, w, h, 100000, cases[c].min_size, &t, &n, NULL), 0);
            XS_CHECK_INT(n, cases[c].fit);
            check_tiling(t, n, w, h, cases[c].min_size, cost);
            free(t);
            if (smooth)
                free(cost);
        }
        free(m);
    }
}

/* Same input, same bytes out; and a general map keeps every invariant. */
static void test_determinism(void)
{
    int w = 300, h = 173;
    float *m = map_random(w, h, 42);
    xs_tile_rect_t *a = NULL, *b = NULL;
    size_t na = 0, nb = 0;
    XS_CHECK_INT(xs_tiler_split(m, w, h, 24, 8, &a, &na, NULL), 0);
    XS_CHECK_INT(xs_tiler_split(m, w, h, 24, 8, &b, &nb, NULL), 0);
    XS_CHECK_INT(na, 24);
    XS_CHECK_INT(nb, na);
    XS_CHECK(na == nb && memcmp(a, b, na * sizeof *a) == 0);
    check_tiling(a, na, w, h, 8, m);
    free(a);
    free(b);
    free(m);
}

/* Bad pixels count as zero, never poison the sums. */
static void test_bad_values(void)
{
    int w = 64, h = 64;
    float *m = map_new(w, h, 1.0f);
    m[5] = NAN;
    m[100] = -50.0f;
    m[2000] = INFINITY;
    xs_tile_rect_t *t = NULL;
    size_t n = 0;
    XS_CHECK_INT(xs_tiler_split(m, w, h, 8, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 8);
    for (size_t i = 0; i < n; i++)
        XS_CHECK(isfinite(t[i].cost) && t[i].cost >= 0.0);
    free(t);
    free(m);
}

/* A frame past the exact table size: cuts fall on block boundaries, everything else holds,
 * and a uniform map is still balanced to a fraction of a percent. */
static void test_large_frame(void)
{
    int w = 3001, h = 2000;
    float *m = map_new(w, h, 1.0f);
    xs_tile_rect_t *t = NULL;
    size_t n = 0;
    XS_CHECK_INT(xs_tiler_split(m, w, h, 64, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 64);
    check_tiling(t, n, w, h, 8, m);
    double mean = (double)w * h / (double)n;
    for (size_t i = 0; i < n; i++)
        XS_CHECK_NEAR(t[i].cost, mean, 0.01 * mean);
    free(t);
    free(m);

    /* Blocks of 3 x 3: a tile not at the frame's edge is whole blocks, so at least 42 pixels
     * for a minimum of 40, and a frame this size holds 100 x 97 tiles, not the 105 x 102 of
     * whole pixels; asking for more gives exactly those. */
    w = 4200;
    h = 4100;
    m = map_new(w, h, 1.0f);
    XS_CHECK_INT(xs_tiler_split(m, w, h, 100000, 40, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 100 * 97);
    check_tiling(t, n, w, h, 40, m);
    free(t);
    free(m);
}

static void test_equal_area(void)
{
    xs_tile_rect_t *t = NULL;
    size_t n = 0;
    XS_CHECK_INT(xs_tiler_equal_area(NULL, 256, 256, 16, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 16);
    check_tiling(t, n, 256, 256, 8, NULL);
    for (size_t i = 0; i < n; i++)
        XS_CHECK_NEAR(t[i].cost, 4096.0, 0.0);
    free(t);

    /* A 3:1 frame gets a 6 x 2 grid for K = 12. */
    XS_CHECK_INT(xs_tiler_equal_area(NULL, 300, 100, 12, 8, &t, &n, NULL), 0);
    XS_CHECK_INT(n, 12);
    check_tiling(t, n, 300, 100, 8, NULL);
    XS_CHECK_INT(t[0].x1 - t[0].x0, 50);
    XS_CHECK_INT(t[0].y1 - t[0].y0, 50);
    free(t);

    /* More tiles than the minimum size allows are capped. */
    XS_CHECK_INT(xs_tiler_equal_area(NULL, 40, 20, 1000, 8, &t, &n, NULL), 0);
    XS_CHECK(n <= 10);
    check_tiling(t, n, 40, 20, 8, NULL);
    free(t);
}

static void test_bad_args(void)
{
    float one = 1.0f;
    xs_tile_rect_t *t = (xs_tile_rect_t *)&one;
    size_t n = 99;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_tiler_split(NULL, 8, 8, 1, 8, &t, &n, &err), XS_EINVALID_FIELD);
    XS_CHECK(t == NULL && n == 0);
    XS_CHECK_STR(err.field, "cost");
    xs_error_clear(&err);
    XS_CHECK_INT(xs_tiler_split(&one, 0, 1, 1, 8, &t, &n, &err), XS_EINVALID_FIELD);
    XS_CHECK_STR(err.field, "width");
    xs_error_clear(&err);
    XS_CHECK_INT(xs_tiler_split(&one, 1, 1, 0, 8, &t, &n, &err), XS_EINVALID_FIELD);
    XS_CHECK_STR(err.field, "k");
    xs_error_clear(&err);
    XS_CHECK_INT(xs_tiler_equal_area(NULL, 1, -1, 1, 8, &t, &n, &err), XS_EINVALID_FIELD);
    XS_CHECK_STR(err.field, "height");
}

int main(void)
{
    XS_RUN(test_bright_corner);
    XS_RUN(test_bright_corner_baseline);
    XS_RUN(test_all_zero);
    XS_RUN(test_smooth_maps);
    XS_RUN(test_spike);
    XS_RUN(test_k_one);
    XS_RUN(test_too_many);
    XS_RUN(test_small_frames);
    XS_RUN(test_determinism);
    XS_RUN(test_bad_values);
    XS_RUN(test_large_frame);
    XS_RUN(test_equal_area);
    XS_RUN(test_bad_args);
    return xs_test_finish();
}
