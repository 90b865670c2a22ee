/*
 * Unit tests for the majorant grid and its DDA (worker/majorant.c).
 *
 * The DDA is checked on hand-filled grids (random majorants with long runs of zeros and
 * repeats) against rays chosen to be hard: origins inside and outside, zero direction
 * components, rays lying in a face plane, rays through cell edges and corners exactly, tiny and
 * huge direction scales, and every kind of tmin/tmax clipping. For each ray the segments must
 * tile [max(tmin, t_enter), min(tmax, t_exit)] exactly, increase strictly, never repeat a
 * majorant in consecutive segments, and agree with xs_majorant_at inside each segment.
 *
 * The build is checked for conservativeness: sigma_t_max * density of every source containing
 * a point never exceeds the majorant at that point, over dense random points and along rays,
 * for several density types at once (grids too when OpenVDB's tools exist; otherwise the
 * program exits 77 after everything else passed).
 */
#include <float.h>
#include <stdint.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "tests/unit/xs_test.h"

#include "worker/density.h"
#include "worker/majorant.h"
#include "worker/rng.h"

static uint64_t rng_state = 0x0ddba11cafef00dull;

/* splitmix64: rng.h's mixer over a Weyl sequence. */
static uint64_t rng_u64(void)
{
    return xs_mix64(rng_state += 0x9e3779b97f4a7c15ull);
}

static double rng01(void)
{
    return (double)(rng_u64() >> 11) * 0x1p-53;
}

static double rng_range(double a, double b)
{
    return a + (b - a) * rng01();
}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

static double comp(xs_vec3_t v, int a)
{
    return a == 0 ? v.x : a == 1 ? v.y : v.z;
}

static xs_vec3_t ray_at(xs_vec3_t o, xs_vec3_t d, double t)
{
    /* As the integrator computes it; an axis with d = 0 stays exactly at o. */
    return (xs_vec3_t){o.x + t * d.x, o.y + t * d.y, o.z + t * d.z};
}

/* ---------------------------------------------------------------------------------------- */
/* DDA on hand-filled grids                                                                  */

/* A grid with exactly representable boundaries (cells of 0.25 or 0.5) and random majorants:
 * half the cells 0, the rest from a few values, so runs and merges happen. */
static void fill_grid(xs_majorant_grid_t *g, xs_vec3_t lo, int nx, int ny, int nz, double cell)
{
    *g = (xs_majorant_grid_t){0};
    g->lo = lo;
    g->n[0] = nx;
    g->n[1] = ny;
    g->n[2] = nz;
    g->cell = (xs_vec3_t){cell, cell, cell};
    g->hi = (xs_vec3_t){lo.x + nx * cell, lo.y + ny * cell, lo.z + nz * cell};
    size_t n = (size_t)nx * ny * nz;
    g->sigma = malloc(n * sizeof *g->sigma);
    const float values[] = {0.5f, 1.0f, 2.5f};
    g->max_sigma = 0;
    for (size_t i = 0; i < n; i++) {
        /* Correlated along x so that runs of equal values exist. */
        if (i > 0 && rng_u64() % 3 == 0)
            g->sigma[i] = g->sigma[i - 1];
        else
            g->sigma[i] = (rng_u64() & 1) ? 0.0f : values[rng_u64() % 3];
        g->max_sigma = fmax(g->max_sigma, g->sigma[i]);
    }
}

/* The clipped interval the walk must cover, computed independently by slabs. */
static bool expected_interval(const xs_majorant_grid_t *g, xs_vec3_t o, xs_vec3_t d, double tmin,
                              double tmax, double *t0, double *t1)
{
    double te = -INFINITY, tx = INFINITY;
    for (int a = 0; a < 3; a++) {
        double oa = comp(o, a), da = comp(d, a), l = comp(g->lo, a), h = comp(g->hi, a);
        if (da == 0) {
            if (oa < l || oa > h)
                return false;
            continue;
        }
        double ta = (l - oa) / da, tb = (h - oa) / da;
        te = fmax(te, fmin(ta, tb));
        tx = fmin(tx, fmax(ta, tb));
    }
    *t0 = fmax(tmin, te);
    *t1 = fmin(tmax, tx);
    return *t0 < *t1 && isfinite(*t0);
}

typedef struct walk_stats {
    long rays, hits, segments, sampled, mismatches, failures;
} walk_stats_t;

/* Walks one ray and checks everything; returns false (and prints) on a failure. */
static bool check_ray(const xs_majorant_grid_t *g, xs_vec3_t o, xs_vec3_t d, double tmin,
                      double tmax, walk_stats_t *st)
{
    st->rays++;
    double e0, e1;
    bool want = expected_interval(g, o, d, tmin, tmax, &e0, &e1);
    xs_dda_t w;
    bool got = xs_dda_init(&w, g, o, d, tmin, tmax);
    if (got != want) {
        if (st->failures++ < 10)
            fprintf(stderr,
                    "init %d, expected %d: o (%.17g %.17g %.17g) d (%.17g %.17g %.17g) "
                    "t [%g %g]\n",
                    got, want, o.x, o.y, o.z, d.x, d.y, d.z, tmin, tmax);
        return false;
    }
    if (!got)
        return true;
    st->hits++;
    double prev_t1 = e0, prev_sigma = -1, t0, t1, sigma;
    long limit = g->n[0] + g->n[1] + g->n[2] + 4, count = 0;
    bool ok = true;
    const double cell_min = fmin(g->cell.x, fmin(g->cell.y, g->cell.z));
    const double dlen = sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    while (xs_dda_next(&w, &t0, &t1, &sigma)) {
        if (++count > limit) {
            ok = false;
            fprintf(stderr, "walk does not end (%ld segments)\n", count);
            break;
        }
        if (t0 != prev_t1 || !(t1 > t0) || sigma == prev_sigma || !(sigma >= 0)) {
            ok = false;
            if (st->failures < 10)
                fprintf(stderr, "segment %ld [%.17g, %.17g) sigma %g after t1 %.17g sigma %g\n",
                        count, t0, t1, sigma, prev_t1, prev_sigma);
        }
        /* Inside a segment (away from its ends by far more than rounding) every point's
         * majorant is the segment's. The fractions avoid simple binary ones: a ray along a
         * lattice diagonal meets cell corners at exactly those, and at a corner
         * xs_majorant_at picks a cell the ray only touches. */
        if ((t1 - t0) * dlen > 1e-6 * cell_min && isfinite(t1)) {
            for (int k = 0; k < 4; k++) {
                double u = k < 3 ? 0.2371 + 0.2741 * k : rng_range(0.01, 0.99);
                xs_vec3_t p = ray_at(o, d, t0 + u * (t1 - t0));
                st->sampled++;
                if (xs_majorant_at(g, p) != sigma) {
                    st->mismatches++;
                    if (st->mismatches < 5)
                        fprintf(stderr,
                                "at (%.17g %.17g %.17g) = %g, segment sigma %g; ray o "
                                "(%.17g %.17g %.17g) d (%.17g %.17g %.17g) seg [%.17g %.17g]\n",
                                p.x, p.y, p.z, xs_majorant_at(g, p), sigma, o.x, o.y, o.z, d.x, d.y,
                                d.z, t0, t1);
                }
            }
        }
        prev_t1 = t1;
        prev_sigma = sigma;
    }
    st->segments += count;
    if (prev_t1 != e1) {
        ok = false;
        if (st->failures < 10)
            fprintf(stderr, "walk ends at %.17g, expected %.17g\n", prev_t1, e1);
    }
    if (xs_dda_next(&w, &t0, &t1, &sigma)) {
        ok = false;
        fprintf(stderr, "walk yields after its end\n");
    }
    if (!ok) {
        st->failures++;
        if (st->failures < 10)
            fprintf(stderr, "  ray o (%.17g %.17g %.17g) d (%.17g %.17g %.17g) t [%g %g]\n", o.x,
                    o.y, o.z, d.x, d.y, d.z, tmin, tmax);
    }
    return ok;
}

static xs_vec3_t random_dir(void)
{
    for (;;) {
        xs_vec3_t d = {rng_range(-1, 1), rng_range(-1, 1), rng_range(-1, 1)};
        double l = d.x * d.x + d.y * d.y + d.z * d.z;
        if (l > 1e-6 && l <= 1)
            return d;
    }
}

static double lattice_coord(const xs_majorant_grid_t *g, int a)
{
    return comp(g->lo, a) + (double)(rng_u64() % (uint64_t)(g->n[a] + 1)) * comp(g->cell, a);
}

static void random_ray(const xs_majorant_grid_t *g, int kind, xs_vec3_t *o, xs_vec3_t *d,
                       double *tmin, double *tmax)
{
    xs_vec3_t lo = g->lo, hi = g->hi;
    xs_vec3_t ext = {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z};
    xs_vec3_t inside = {rng_range(lo.x, hi.x), rng_range(lo.y, hi.y), rng_range(lo.z, hi.z)};
    xs_vec3_t around = {rng_range(lo.x - ext.x, hi.x + ext.x),
                        rng_range(lo.y - ext.y, hi.y + ext.y),
                        rng_range(lo.z - ext.z, hi.z + ext.z)};
    *d = random_dir();
    switch (kind) {
    case 0: /* inside, random direction */
        *o = inside;
        break;
    case 1: /* outside, aimed at a point inside */
        *o = around;
        *d = (xs_vec3_t){inside.x - around.x, inside.y - around.y, inside.z - around.z};
        break;
    case 2: { /* axis-aligned */
        *o = rng_u64() & 1 ? inside : around;
        int a = (int)(rng_u64() % 3);
        double s = rng_u64() & 1 ? 1 : -1;
        *d = (xs_vec3_t){a == 0 ? s : 0, a == 1 ? s : 0, a == 2 ? s : 0};
        if (rng_u64() & 1) { /* along a lattice line: on cell edges */
            if (a != 0)
                o->x = lattice_coord(g, 0);
            if (a != 1)
                o->y = lattice_coord(g, 1);
            if (a != 2)
                o->z = lattice_coord(g, 2);
        }
        break;
    }
    case 3: { /* one zero component, origin in a lattice plane of that axis (grazing a face) */
        *o = rng_u64() & 1 ? inside : around;
        int a = (int)(rng_u64() % 3);
        if (a == 0) {
            d->x = 0;
            o->x = rng_u64() & 1 ? lattice_coord(g, 0) : (rng_u64() & 1 ? lo.x : hi.x);
        } else if (a == 1) {
            d->y = 0;
            o->y = rng_u64() & 1 ? lattice_coord(g, 1) : (rng_u64() & 1 ? lo.y : hi.y);
        } else {
            d->z = 0;
            o->z = rng_u64() & 1 ? lattice_coord(g, 2) : (rng_u64() & 1 ? lo.z : hi.z);
        }
        break;
    }
    case 4: { /* from a lattice vertex along a lattice diagonal: through edges and corners */
        *o = (xs_vec3_t){lattice_coord(g, 0), lattice_coord(g, 1), lattice_coord(g, 2)};
        double c = comp(g->cell, 0);
        int kx = (int)(rng_u64() % 3) - 1, ky = (int)(rng_u64() % 3) - 1,
            kz = (int)(rng_u64() % 3) - 1;
        if (kx == 0 && ky == 0 && kz == 0)
            kx = 1;
        int m = 1 + (int)(rng_u64() % 2);
        *d = (xs_vec3_t){kx * c * m, ky * c, kz * c};
        if (rng_u64() % 4 == 0) { /* start outside on the same line */
            *o = (xs_vec3_t){o->x - 20 * d->x, o->y - 20 * d->y, o->z - 20 * d->z};
        }
        break;
    }
    case 5: /* tiny and huge direction scales, tiny components */
        *o = rng_u64() & 1 ? inside : around;
        *d = (xs_vec3_t){d->x * pow(10, rng_range(-8, 8)), d->y, d->z * 1e-300};
        break;
    default: /* random origin anywhere, random direction */
        *o = around;
        break;
    }
    switch (rng_u64() % 5) {
    case 0:
        *tmin = 0;
        *tmax = INFINITY;
        break;
    case 1:
        *tmin = -INFINITY;
        *tmax = INFINITY;
        break;
    case 2: { /* a sub-range of the overlap */
        double e0, e1;
        if (expected_interval(g, *o, *d, -INFINITY, INFINITY, &e0, &e1) && isfinite(e1)) {
            double a = rng_range(e0, e1), b = rng_range(e0, e1);
            *tmin = fmin(a, b);
            *tmax = fmax(a, b);
        } else {
            *tmin = 0;
            *tmax = 1;
        }
        break;
    }
    case 3:
        *tmin = rng_range(-1, 1);
        *tmax = *tmin + rng_range(0, 3);
        break;
    default:
        *tmin = 0;
        *tmax = rng_range(0, 10);
        break;
    }
}

static void test_dda_random(void)
{
    const struct {
        xs_vec3_t lo;
        int n[3];
        double cell;
    } grids[] = {
        {{-1, -2, 0.5}, {8, 16, 4}, 0.25},
        {{0, 0, 0}, {1, 1, 1}, 0.5},
        {{-3, -3, -3}, {24, 24, 24}, 0.25},
        {{10, -5, 2}, {1, 7, 33}, 0.5},
    };
    walk_stats_t st = {0};
    for (size_t k = 0; k < sizeof grids / sizeof grids[0]; k++) {
        xs_majorant_grid_t g;
        fill_grid(&g, grids[k].lo, grids[k].n[0], grids[k].n[1], grids[k].n[2], grids[k].cell);
        for (int i = 0; i < 30000; i++) {
            xs_vec3_t o, d;
            double tmin, tmax;
            random_ray(&g, i % 7, &o, &d, &tmin, &tmax);
            check_ray(&g, o, d, tmin, tmax, &st);
        }
        xs_majorant_grid_close(&g);
    }
    fprintf(stderr, "  %ld rays, %ld hit, %ld segments, %ld points sampled, %ld mismatches\n",
            st.rays, st.hits, st.segments, st.sampled, st.mismatches);
    XS_CHECK_INT(st.failures, 0);
    XS_CHECK_INT(st.mismatches, 0);
    XS_CHECK(st.hits > st.rays / 3);
}

static void test_dda_cases(void)
{
    xs_majorant_grid_t g;
    fill_grid(&g, (xs_vec3_t){0, 0, 0}, 4, 4, 4, 0.25);
    for (size_t i = 0; i < 64; i++)
        g.sigma[i] = (float)(i % 3); /* 0, 1, 2, 0, ... along x */
    g.max_sigma = 2;
    walk_stats_t st = {0};
    xs_dda_t w;
    double t0, t1, s;

    /* Along x through the middle of a row: cells alternate, no merges except zero runs. */
    XS_CHECK(xs_dda_init(&w, &g, (xs_vec3_t){-1, 0.1, 0.1}, (xs_vec3_t){1, 0, 0}, 0, INFINITY));
    XS_CHECK(xs_dda_next(&w, &t0, &t1, &s));
    XS_CHECK(t0 == 1.0 && t1 == 1.25 && s == 0);
    XS_CHECK(xs_dda_next(&w, &t0, &t1, &s));
    XS_CHECK(t0 == 1.25 && t1 == 1.5 && s == 1);
    XS_CHECK(xs_dda_next(&w, &t0, &t1, &s));
    XS_CHECK(t0 == 1.5 && t1 == 1.75 && s == 2);
    XS_CHECK(xs_dda_next(&w, &t0, &t1, &s));
    XS_CHECK(t0 == 1.75 && t1 == 2.0 && s == 0);
    XS_CHECK(!xs_dda_next(&w, &t0, &t1, &s));
    XS_CHECK(!xs_dda_next(&w, &t0, &t1, &s));

    /* Missing rays, rays clipped away, a point-sized overlap, a zero direction. */
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){-1, 2, 0.1}, (xs_vec3_t){1, 0, 0}, 0, INFINITY));
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){-1, 0.1, 0.1}, (xs_vec3_t){1, 0, 0}, 0, 0.5));
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){-1, 0.1, 0.1}, (xs_vec3_t){-1, 0, 0}, 0, INFINITY));
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){-1, 0, 0.1}, (xs_vec3_t){1, -1, 0}, 0, INFINITY));
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){0.5, 0.5, 0.5}, (xs_vec3_t){1, 0, 0}, 2, 1));
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){0.5, 0.5, 0.5}, (xs_vec3_t){NAN, 0, 0}, 0, 1));
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){0.5, 0.5, 0.5}, (xs_vec3_t){1, 0, 0}, NAN, 1));
    /* Touching the box at an edge only: zero length, no walk. */
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){-0.5, 0.5, 0.5}, (xs_vec3_t){1, 1, 0}, 0, 9));
    XS_CHECK(!xs_dda_init(&w, &g, (xs_vec3_t){-1, 0, 0.1}, (xs_vec3_t){1, 1, 0}, 0, 9));
    /* A zero direction inside: one segment, the cell at the origin, over [tmin, tmax]. */
    XS_CHECK(check_ray(&g, (xs_vec3_t){0.3, 0.6, 0.9}, (xs_vec3_t){0, 0, 0}, 0, 5, &st));
    XS_CHECK(xs_dda_init(&w, &g, (xs_vec3_t){0.3, 0.6, 0.9}, (xs_vec3_t){0, 0, 0}, 0, 5));
    XS_CHECK(xs_dda_next(&w, &t0, &t1, &s) && t0 == 0 && t1 == 5);
    XS_CHECK(s == xs_majorant_at(&g, (xs_vec3_t){0.3, 0.6, 0.9}));
    XS_CHECK(!xs_dda_next(&w, &t0, &t1, &s));
    /* Exactly through the grid's corners and along its outer edges and faces. */
    XS_CHECK(check_ray(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1, 1}, -INFINITY, INFINITY, &st));
    XS_CHECK(check_ray(&g, (xs_vec3_t){1, 1, 1}, (xs_vec3_t){-1, -1, -1}, 0, INFINITY, &st));
    XS_CHECK(check_ray(&g, (xs_vec3_t){0, 0, -3}, (xs_vec3_t){0, 0, 1}, 0, INFINITY, &st));
    XS_CHECK(check_ray(&g, (xs_vec3_t){1, 1, 5}, (xs_vec3_t){0, 0, -2}, 0, INFINITY, &st));
    XS_CHECK(check_ray(&g, (xs_vec3_t){0.5, 1, -1}, (xs_vec3_t){0, 0, 1}, 0, INFINITY, &st));
    XS_CHECK(check_ray(&g, (xs_vec3_t){-1, 0.25, 0.75}, (xs_vec3_t){3, 0, 0}, 0, INFINITY, &st));
    XS_CHECK(check_ray(&g, (xs_vec3_t){-0.25, -0.25, 0.5}, (xs_vec3_t){1, 1, 0}, 0, 9, &st));
    XS_CHECK(check_ray(&g, (xs_vec3_t){0.125, 0.125, 0.125}, (xs_vec3_t){1e-300, 1, 0}, 0, INFINITY,
                       &st));
    XS_CHECK_INT(st.failures, 0);
    XS_CHECK_INT(st.mismatches, 0);

    /* Merging: an all-zero grid is one segment whatever the ray. */
    for (size_t i = 0; i < 64; i++)
        g.sigma[i] = 0;
    XS_CHECK(
        xs_dda_init(&w, &g, (xs_vec3_t){-1, -0.9, -0.8}, (xs_vec3_t){1, 1.1, 1.2}, 0, INFINITY));
    int n = 0;
    while (xs_dda_next(&w, &t0, &t1, &s))
        n++;
    XS_CHECK_INT(n, 1);
    xs_majorant_grid_close(&g);
    xs_majorant_grid_close(&g); /* closing twice is harmless */
}

/* ---------------------------------------------------------------------------------------- */
/* Building                                                                                  */

static xs_density_field_t *field(const xs_density_t *d)
{
    xs_density_field_t *f = NULL;
    xs_error_t err = {0};
    int rc = xs_density_field_new(d, &f, &err);
    if (rc != 0)
        fprintf(stderr, "field: %s\n", err.message);
    XS_CHECK_INT(rc, 0);
    return f;
}

static void test_build_basic(void)
{
    xs_density_t cd = {.type = XS_DENSITY_CONSTANT, .value = 2.0};
    xs_density_field_t *c = field(&cd);
    if (!c)
        return;
    xs_majorant_grid_t g;
    xs_error_t err = {0};

    /* Resolution: max_res on the longest axis, the others in proportion, at least 1. */
    xs_majorant_source_t src = {
        .lo = {-5, -2.5, -1.25}, .hi = {5, 2.5, 1.25}, .sigma_t_max = 0.3, .density = c};
    XS_CHECK_INT(xs_majorant_grid_init(&g, src.lo, src.hi, 64, &src, 1, &err), 0);
    XS_CHECK(g.n[0] == 64 && g.n[1] == 32 && g.n[2] == 16);
    XS_CHECK_NEAR(g.cell.x, 10.0 / 64, 1e-15);
    size_t cells = (size_t)g.n[0] * g.n[1] * g.n[2];
    bool all_same = true;
    for (size_t i = 0; i < cells; i++)
        all_same = all_same && g.sigma[i] == g.sigma[0];
    XS_CHECK(all_same);
    /* Rounded up: the float is >= the double product, and only just. */
    XS_CHECK((double)g.sigma[0] >= 0.3 * 2.0);
    XS_CHECK((double)g.sigma[0] <= 0.6 * (1 + 1e-6));
    XS_CHECK(g.max_sigma == g.sigma[0]);
    /* A constant medium filling the grid is a single segment along any ray. */
    xs_dda_t w;
    double t0, t1, s;
    XS_CHECK(
        xs_dda_init(&w, &g, (xs_vec3_t){-9, -1, 0.3}, (xs_vec3_t){1, 0.2, -0.05}, 0, INFINITY));
    int n = 0;
    while (xs_dda_next(&w, &t0, &t1, &s))
        n++;
    XS_CHECK_INT(n, 1);
    xs_majorant_grid_close(&g);

    XS_CHECK_INT(
        xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1e-3, 1}, 10, &src, 1, &err),
        0);
    XS_CHECK(g.n[0] == 10 && g.n[1] == 1 && g.n[2] == 10);
    xs_majorant_grid_close(&g);

    /* A medium in the middle of a bigger grid: cells clear of it (beyond the rounding pad)
     * are exactly 0, cells inside it carry sigma_t * density. */
    xs_majorant_source_t mid = {
        .lo = {-1, -1, -1}, .hi = {1, 1, 1}, .sigma_t_max = 0.3, .density = c};
    XS_CHECK_INT(
        xs_majorant_grid_init(&g, (xs_vec3_t){-2, -2, -2}, (xs_vec3_t){2, 2, 2}, 8, &mid, 1, &err),
        0);
    int wrong = 0;
    for (int k = 0; k < 8; k++)
        for (int j = 0; j < 8; j++)
            for (int i = 0; i < 8; i++) {
                float v = g.sigma[(k * 8 + j) * 8 + i];
                bool inside = i >= 2 && i < 6 && j >= 2 && j < 6 && k >= 2 && k < 6;
                bool clear = i < 1 || i > 6 || j < 1 || j > 6 || k < 1 || k > 6;
                if (inside && !((double)v >= 0.6))
                    wrong++;
                if (clear && v != 0)
                    wrong++;
            }
    XS_CHECK_INT(wrong, 0);
    XS_CHECK(xs_majorant_at(&g, (xs_vec3_t){0, 0, 0}) >= 0.6);
    XS_CHECK(xs_majorant_at(&g, (xs_vec3_t){-1.9, 1.9, 0}) == 0);
    XS_CHECK(xs_majorant_at(&g, (xs_vec3_t){2.5, 0, 0}) == 0);          /* outside the grid */
    XS_CHECK(xs_majorant_at(&g, (xs_vec3_t){2, 2, 2}) == g.sigma[511]); /* the far corner */
    xs_majorant_grid_close(&g);

    /* Sources outside the grid are ignored; an unbounded source is clipped to the grid. */
    xs_majorant_source_t far = {
        .lo = {10, 10, 10}, .hi = {11, 11, 11}, .sigma_t_max = 5.0, .density = c};
    XS_CHECK_INT(
        xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1, 1}, 4, &far, 1, &err), 0);
    XS_CHECK(g.max_sigma == 0);
    xs_majorant_grid_close(&g);
    xs_majorant_source_t all = {.lo = {-INFINITY, -INFINITY, -INFINITY},
                                .hi = {INFINITY, INFINITY, INFINITY},
                                .sigma_t_max = 0.1,
                                .density = c};
    XS_CHECK_INT(
        xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1, 1}, 4, &all, 1, &err), 0);
    XS_CHECK((double)g.max_sigma >= 0.2 && g.max_sigma < 0.2001);
    xs_majorant_grid_close(&g);

    /* Bad input is an error, not a crash. */
    xs_majorant_source_t nan_src = {
        .lo = {0, 0, 0}, .hi = {1, 1, 1}, .sigma_t_max = NAN, .density = c};
    XS_CHECK(xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1, 1}, 4, &nan_src, 1,
                                   &err) < 0);
    XS_CHECK(g.sigma == NULL);
    XS_CHECK(xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){0, 1, 1}, 4, &src, 1,
                                   &err) < 0);
    XS_CHECK(xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1, 1}, 0, &src, 1,
                                   &err) < 0);
    XS_CHECK(xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1, 1}, 100000, &src, 1,
                                   &err) < 0);
    xs_majorant_source_t huge = {
        .lo = {0, 0, 0}, .hi = {1, 1, 1}, .sigma_t_max = 1e300, .density = c};
    err = (xs_error_t){0};
    XS_CHECK(xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1, 1}, 2, &huge, 1,
                                   &err) < 0);
    XS_CHECK(err.message[0] != '\0');
    XS_CHECK(xs_majorant_grid_init(&g, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1, 1}, 2, NULL, 0,
                                   &err) == 0);
    XS_CHECK(g.max_sigma == 0);
    xs_majorant_grid_close(&g);
    xs_density_field_free(c);
}

/* Grids from tests/data/make_grids.sh, when the tools exist. */
static char grid_dir[256];
static int grid_state; /* 0 not tried, 1 ready, -1 unavailable */

static bool grids_ready(void)
{
    if (grid_state != 0)
        return grid_state > 0;
    grid_state = -1;
    char script[1024];
    const char *root = getenv("XS_SOURCE_ROOT");
    if (root && root[0]) {
        snprintf(script, sizeof script, "%s/tests/data/make_grids.sh", root);
    } else {
        snprintf(script, sizeof script, "%s", XS_TEST_DATA);
        char *cut = strstr(script, "/unit/data");
        if (cut)
            snprintf(cut, sizeof script - (size_t)(cut - script), "/data/make_grids.sh");
    }
    snprintf(grid_dir, sizeof grid_dir, "/tmp/xs-test-majorant-XXXXXX");
    if (!mkdtemp(grid_dir))
        return false;
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "sh '%s' '%s'", script, grid_dir);
    int rc = system(cmd);
    int status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    if (status != 0 && status != 77)
        XS_CHECK_INT(status, 0);
    grid_state = status == 0 ? 1 : -1;
    return grid_state > 0;
}

static void grids_cleanup(void)
{
    if (grid_dir[0] && strncmp(grid_dir, "/tmp/xs-test-majorant-", 22) == 0) {
        char cmd[512];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", grid_dir);
        if (system(cmd) != 0)
            fprintf(stderr, "could not remove %s\n", grid_dir);
    }
}

/* sigma_t at p: the sum over sources whose box contains p (as worker/medium.c does it). */
static double sigma_t_at(const xs_majorant_source_t *src, size_t n, xs_vec3_t p)
{
    double s = 0;
    for (size_t i = 0; i < n; i++)
        if (p.x >= src[i].lo.x && p.x <= src[i].hi.x && p.y >= src[i].lo.y && p.y <= src[i].hi.y &&
            p.z >= src[i].lo.z && p.z <= src[i].hi.z)
            s += src[i].sigma_t_max * xs_density_eval(src[i].density, p);
    return s;
}

static void test_build_conservative(void)
{
    xs_blob_t blobs[] = {
        {{0.5, 0.5, 0.5}, 0.4, 3.0}, {{-1, 0.2, 0.8}, 0.15, 8.0}, {{1.2, -0.7, -0.3}, 0.6, 1.0}};
    xs_density_t descs[] = {
        {.type = XS_DENSITY_NOISE,
         .octaves = 4,
         .frequency = 1.3,
         .amplitude = 1.0,
         .offset = 0.2,
         .seed = 7},
        {.type = XS_DENSITY_BLOBS, .blobs = blobs, .n_blobs = 3},
        {.type = XS_DENSITY_HEIGHT_EXP, .base = 1.5, .falloff = 1.2, .y0 = -1},
        {.type = XS_DENSITY_LINEAR, .offset = 0.5, .gradient = {0.4, -0.3, 0.7}},
        {.type = XS_DENSITY_NOISE,
         .octaves = 7,
         .frequency = 3.0,
         .amplitude = -2.0,
         .offset = 0.8,
         .seed = 99},
        {.type = XS_DENSITY_GRID, .scale = 4.0},
    };
    char grid_path[512];
    size_t n_desc = 5;
    if (grids_ready()) {
        snprintf(grid_path, sizeof grid_path, "%s/sphere_fog.nvdb", grid_dir);
        descs[5].file = grid_path;
        n_desc = 6;
    }
    xs_density_field_t *f[6] = {0};
    for (size_t i = 0; i < n_desc; i++)
        if (!(f[i] = field(&descs[i])))
            goto out;
    xs_majorant_source_t src[6] = {
        {.lo = {-2, -2, -2}, .hi = {2, 2, 2}, .sigma_t_max = 0.7, .density = f[0]},
        {.lo = {-1.5, -1, -1}, .hi = {2, 1.5, 1.5}, .sigma_t_max = 1.3, .density = f[1]},
        {.lo = {-2, -2, -2}, .hi = {0.3, 0.7, 2}, .sigma_t_max = 0.4, .density = f[2]},
        {.lo = {-0.77, -1.31, -0.5}, .hi = {1.9, 0.5, 1.1}, .sigma_t_max = 2.0, .density = f[3]},
        {.lo = {-1, -1, -1}, .hi = {1, 1, 1}, .sigma_t_max = 0.25, .density = f[4]},
        {.lo = {-0.5, -0.7, -1.3}, .hi = {1.6, 1.4, 0.8}, .sigma_t_max = 0.5, .density = f[5]},
    };
    xs_majorant_grid_t g;
    xs_error_t err = {0};
    const int res[] = {1, 7, 32};
    for (size_t r = 0; r < sizeof res / sizeof res[0]; r++) {
        double t_build = now_ns();
        XS_CHECK_INT(xs_majorant_grid_init(&g, (xs_vec3_t){-2, -2, -2}, (xs_vec3_t){2, 2, 2},
                                           res[r], src, n_desc, &err),
                     0);
        t_build = now_ns() - t_build;
        if (!g.sigma)
            continue;
        /* Dense random points, and points on cell faces. */
        int violations = 0;
        for (int i = 0; i < 200000; i++) {
            xs_vec3_t p = {rng_range(-2, 2), rng_range(-2, 2), rng_range(-2, 2)};
            if (i % 4 == 0) {
                int k = (int)(rng_u64() % (unsigned)(g.n[0] + 1));
                p.x = -2 + k * g.cell.x;
            }
            double st = sigma_t_at(src, n_desc, p), m = xs_majorant_at(&g, p);
            if (st > m) {
                if (violations++ < 5)
                    fprintf(stderr, "sigma_t %.17g > majorant %.17g at (%g %g %g), res %d\n", st, m,
                            p.x, p.y, p.z, res[r]);
            }
        }
        XS_CHECK_INT(violations, 0);
        /* Along rays: every point of a segment is below the segment's majorant. */
        int ray_violations = 0;
        long segs = 0;
        for (int i = 0; i < 3000; i++) {
            xs_vec3_t o = {rng_range(-4, 4), rng_range(-4, 4), rng_range(-4, 4)};
            xs_vec3_t d = random_dir();
            xs_dda_t w;
            if (!xs_dda_init(&w, &g, o, d, 0, INFINITY))
                continue;
            double t0, t1, s;
            while (xs_dda_next(&w, &t0, &t1, &s)) {
                segs++;
                for (int k = 0; k < 6; k++) {
                    xs_vec3_t p = ray_at(o, d, rng_range(t0, t1));
                    if (sigma_t_at(src, n_desc, p) > s)
                        ray_violations++;
                }
            }
        }
        XS_CHECK_INT(ray_violations, 0);
        /* max_sigma is the max cell. */
        float mx = 0;
        size_t cells = (size_t)g.n[0] * g.n[1] * g.n[2];
        for (size_t i = 0; i < cells; i++)
            mx = fmaxf(mx, g.sigma[i]);
        XS_CHECK(g.max_sigma == mx);
        fprintf(stderr, "  res %d (%zu cells, %zu sources): built in %.1f ms, %ld segments\n",
                res[r], cells, n_desc, t_build / 1e6, segs);
        xs_majorant_grid_close(&g);
    }
out:
    for (size_t i = 0; i < 6; i++)
        xs_density_field_free(f[i]);
}

static void test_dda_speed(void)
{
    xs_majorant_grid_t g;
    fill_grid(&g, (xs_vec3_t){-4, -4, -4}, 32, 32, 32, 0.25);
    enum { N = 200000 };
    long segs = 0;
    double t = now_ns();
    for (int i = 0; i < N; i++) {
        xs_vec3_t o = {rng_range(-4, 4), rng_range(-4, 4), rng_range(-4, 4)};
        xs_vec3_t d = random_dir();
        xs_dda_t w;
        if (!xs_dda_init(&w, &g, o, d, 0, INFINITY))
            continue;
        double t0, t1, s;
        while (xs_dda_next(&w, &t0, &t1, &s))
            segs++;
    }
    t = now_ns() - t;
    fprintf(stderr, "  DDA: %.1f ns per ray, %.1f ns per segment (32^3 grid)\n", t / N,
            t / (double)segs);
    xs_majorant_grid_close(&g);
}

int main(void)
{
    XS_RUN(test_dda_cases);
    XS_RUN(test_dda_random);
    XS_RUN(test_build_basic);
    XS_RUN(test_build_conservative);
    XS_RUN(test_dda_speed);
    grids_cleanup();
    int rc = xs_test_finish();
    if (rc == 0 && grid_state < 0) {
        fprintf(stderr, "SKIP: the grid source was not tested: vdb_tool or nanovdb_convert "
                        "missing (libopenvdb-tools, libnanovdb-tools)\n");
        return 77;
    }
    return rc;
}
