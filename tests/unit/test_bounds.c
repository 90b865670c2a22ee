/*
 * Per-cell density bounds (worker/density.c, noise.c, grid.c) and the grids built from them
 * (worker/majorant_auto.c): every bound must be at least the density everywhere in its box, for
 * every density type, and tight.
 *
 * "Everywhere" is checked as hard as a test can without the proof: in random boxes of the sizes
 * majorant cells have, the density is evaluated on a 7 x 7 x 7 lattice (corners and faces
 * included) and at random points, and then a compass search (a derivative-free local
 * optimiser: try a step along each axis both ways, move when the density grows, halve the
 * steps when it does not) climbs from the three best points to a local maximum. Every value
 * seen must be <= the bound, bit for bit. That the search adds power is itself checked: a
 * "bound" taken as the largest density at 27 points of the box (the sampled heuristic the
 * bounds replace) must be caught exceeded in many boxes, some of them only by the search.
 *
 * Tightness: the exact bounds (constant, height_exp, linear) must equal the largest value
 * found; one-octave noise (exact per octave) must be within 1e-9 of it; several octaves and
 * overlapping blobs (split until within 2% of the field's scale) must on average be within
 * 3% of the scale of it. The grids: the walked and the thinning grid of
 * xs_majorant_grid_init_auto must bound sigma_t at dense random points and at the local
 * maxima of sampled cells, and on the benchmark's sparse noise fog (tests/bench/bench_render.c,
 * MEDIUM_NOISE) the mean majorant that tracking's density lookups see, over the mean sigma_t,
 * must be at most 3 (issue 17; it was 25 with the lattice bounds).
 *
 * Grids need OpenVDB's tools (tests/data/make_grids.sh); without them those cases are skipped
 * and the program exits 77 after everything else passed.
 */
#include <stdint.h>
#include <sys/wait.h>
#include <unistd.h>

#include "tests/unit/xs_test.h"

#include "worker/density.h"
#include "worker/majorant.h"
#include "worker/rng.h"

static uint64_t rng_state = 0xb0a4d5c0ffee1234ull;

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

static double get(xs_vec3_t v, int a)
{
    return a == 0 ? v.x : a == 1 ? v.y : v.z;
}

static void set(xs_vec3_t *v, int a, double x)
{
    if (a == 0)
        v->x = x;
    else if (a == 1)
        v->y = x;
    else
        v->z = x;
}

/* ---- the search ---------------------------------------------------------------------------- */

/* Something to maximise over a box: a density field, or sigma_t of several sources. */
typedef double (*value_fn)(const void *ctx, xs_vec3_t p);

typedef struct search {
    double max;     /* largest value seen */
    xs_vec3_t at;   /* where */
    double lattice; /* largest on the lattice and the random points, before climbing */
    long evals;
} search_t;

static void seen(search_t *s, double v, xs_vec3_t p)
{
    s->evals++;
    if (v > s->max) {
        s->max = v;
        s->at = p;
    }
}

/* Compass search from p inside [lo, hi]: steps of 1/8 of the box, halved when no move helps,
 * until they are below 1e-10 of the box or 600 evaluations were spent. */
static void climb(value_fn fn, const void *ctx, xs_vec3_t lo, xs_vec3_t hi, xs_vec3_t p,
                  search_t *s)
{
    double step[3], v = fn(ctx, p);
    for (int a = 0; a < 3; a++)
        step[a] = (get(hi, a) - get(lo, a)) / 8;
    for (int it = 0; it < 600; it++) {
        bool moved = false;
        for (int a = 0; a < 3 && !moved; a++)
            for (int sign = -1; sign <= 1 && !moved; sign += 2) {
                if (step[a] <= 0)
                    continue;
                xs_vec3_t q = p;
                double x = get(p, a) + sign * step[a];
                set(&q, a, fmin(fmax(x, get(lo, a)), get(hi, a)));
                double w = fn(ctx, q);
                seen(s, w, q);
                if (w > v) {
                    v = w;
                    p = q;
                    moved = true;
                }
            }
        if (!moved) {
            double largest = 0;
            for (int a = 0; a < 3; a++) {
                step[a] *= 0.5;
                largest = fmax(largest, step[a] / (get(hi, a) - get(lo, a) + 1e-300));
            }
            if (largest < 1e-10)
                break;
        }
    }
}

/* Fraction u of the way from lo to hi on each axis, inside [lo, hi] whatever the rounding
 * (u = 1 is hi exactly). */
static xs_vec3_t box_point(xs_vec3_t lo, xs_vec3_t hi, const double u[3])
{
    xs_vec3_t p;
    for (int a = 0; a < 3; a++) {
        double l = get(lo, a), h = get(hi, a);
        set(&p, a, u[a] >= 1 ? h : fmin(fmax(l + (h - l) * u[a], l), h));
    }
    return p;
}

/* Extra candidates a case may add to the search (see noise_planes). */
typedef struct extra {
    double freq; /* > 0: the points where the lattice planes of this frequency meet the box */
} extra_t;

static const extra_t *search_extra;

/* The largest value of fn that a 7^3 lattice, 64 random points and three climbs find. */
static search_t search_max(value_fn fn, const void *ctx, xs_vec3_t lo, xs_vec3_t hi)
{
    search_t s = {.max = -INFINITY};
    enum { L = 7, TOP = 3 };
    xs_vec3_t best[TOP];
    double best_v[TOP] = {-INFINITY, -INFINITY, -INFINITY};
    for (int i = 0; i < L * L * L + 64; i++) {
        double u[3];
        if (i < L * L * L) {
            int c[3] = {i % L, i / L % L, i / (L * L)};
            for (int a = 0; a < 3; a++)
                u[a] = (double)c[a] / (L - 1);
        } else {
            for (int a = 0; a < 3; a++)
                u[a] = rng01();
        }
        xs_vec3_t p = box_point(lo, hi, u);
        double v = fn(ctx, p);
        seen(&s, v, p);
        for (int k = 0; k < TOP; k++)
            if (v > best_v[k]) {
                for (int m = TOP - 1; m > k; m--) {
                    best_v[m] = best_v[m - 1];
                    best[m] = best[m - 1];
                }
                best_v[k] = v;
                best[k] = p;
                break;
            }
    }
    if (search_extra && search_extra->freq > 0) {
        /* Every point whose coordinates are the box's ends or lattice planes k / freq inside
         * it (up to 6 per axis): where one octave of value noise has its extremes. */
        double c[3][8];
        int n[3];
        for (int a = 0; a < 3; a++) {
            double l = get(lo, a), h = get(hi, a), f = search_extra->freq;
            n[a] = 0;
            c[a][n[a]++] = l;
            for (double k = floor(l * f) + 1; k / f < h && n[a] < 7; k++)
                c[a][n[a]++] = k / f;
            c[a][n[a]++] = h;
        }
        for (int i = 0; i < n[0]; i++)
            for (int j = 0; j < n[1]; j++)
                for (int k = 0; k < n[2]; k++) {
                    xs_vec3_t p = {c[0][i], c[1][j], c[2][k]};
                    seen(&s, fn(ctx, p), p);
                }
    }
    s.lattice = s.max;
    for (int k = 0; k < TOP; k++)
        if (best_v[k] > -INFINITY)
            climb(fn, ctx, lo, hi, best[k], &s);
    return s;
}

static double field_value(const void *ctx, xs_vec3_t p)
{
    return xs_density_eval(ctx, p);
}

/* A box of the sizes majorant cells have (min_size to max_size a side, log-uniform per axis),
 * centred in [-range, range]^3 around c. */
static void random_cell(xs_vec3_t c, double range, double min_size, double max_size, xs_vec3_t *lo,
                        xs_vec3_t *hi)
{
    for (int a = 0; a < 3; a++) {
        double size = min_size * pow(max_size / min_size, rng01());
        double m = get(c, a) + rng_range(-range, range);
        set(lo, a, m - 0.5 * size);
        set(hi, a, m + 0.5 * size);
    }
}

/* ---- one density ----------------------------------------------------------------------------- */

typedef enum tight_kind { TIGHT_EXACT, TIGHT_OCTAVE, TIGHT_SPLIT, TIGHT_NONE } tight_kind_t;

typedef struct field_case {
    const char *name;
    xs_density_t desc;
    tight_kind_t tight;
    double scale; /* of the field, for the tightness figures */
    xs_vec3_t centre;
    double range;
    double min_size, max_size; /* of the boxes (0: 0.01 to 4 units) */
} field_case_t;

static xs_density_field_t *make(const xs_density_t *d)
{
    xs_density_field_t *f = NULL;
    xs_error_t err = {0};
    if (xs_density_field_new(d, &f, &err)) {
        fprintf(stderr, "field: %s\n", err.message);
        return NULL;
    }
    return f;
}

/* n_boxes random boxes: of the case's sizes, with the tightness checked, or (wide) of 0.01 to 4
 * units a side, with conservativeness only. */
static void check_field(const field_case_t *c, int n_boxes, bool wide)
{
    xs_density_field_t *f = make(&c->desc);
    XS_CHECK(f != NULL);
    if (!f)
        return;
    long violations = 0, evals = 0;
    double gap_sum = 0, gap_max = 0;
    for (int b = 0; b < n_boxes; b++) {
        xs_vec3_t lo, hi;
        random_cell(c->centre, c->range, wide || !(c->min_size > 0) ? 0.01 : c->min_size,
                    wide || !(c->max_size > 0) ? 4 : c->max_size, &lo, &hi);
        double bound = xs_density_max_in_box(f, lo, hi);
        extra_t planes = {c->tight == TIGHT_OCTAVE ? c->desc.frequency : 0};
        search_extra = &planes;
        search_t s = search_max(field_value, f, lo, hi);
        search_extra = NULL;
        evals += s.evals;
        if (!(s.max <= bound)) {
            if (violations++ < 5)
                fprintf(stderr,
                        "%s: density %.17g at (%.17g, %.17g, %.17g) above the bound %.17g of "
                        "[(%g %g %g), (%g %g %g)]\n",
                        c->name, s.max, s.at.x, s.at.y, s.at.z, bound, lo.x, lo.y, lo.z, hi.x, hi.y,
                        hi.z);
        }
        double gap = (bound - s.max) / c->scale;
        gap_sum += gap;
        gap_max = fmax(gap_max, gap);
    }
    double gap_mean = gap_sum / n_boxes;
    printf("  %-28s %-5s %4d boxes, %7ld evaluations: (bound - max found) / scale: mean %.4f, "
           "max %.4f\n",
           c->name, wide ? "wide" : "cells", n_boxes, evals, gap_mean, gap_max);
    XS_CHECK_INT(violations, 0);
    switch (wide ? TIGHT_NONE : c->tight) {
    case TIGHT_EXACT:
        XS_CHECK(gap_max == 0);
        break;
    case TIGHT_OCTAVE:
        XS_CHECK(gap_max <= 1e-9);
        break;
    case TIGHT_SPLIT:
        XS_CHECK(gap_mean <= 0.03);
        break;
    case TIGHT_NONE:
        break;
    }
    xs_density_field_free(f);
}

static xs_blob_t blobs[] = {{{0.5, 0.5, 0.5}, 0.4, 3.0}, {{0.9, 0.3, 0.6}, 0.5, 2.0},
                            {{-1, 0.2, 0.8}, 0.15, 8.0}, {{1.2, -0.7, -0.3}, 0.6, 1.0},
                            {{0.1, 0.1, 0.1}, 1.2, 0.5}, {{-0.4, 0.6, 0.2}, 0.3, 4.0}};

static const field_case_t cases[] = {
    {"constant", {.type = XS_DENSITY_CONSTANT, .value = 0.7}, TIGHT_EXACT, 0.7, {0, 0, 0}, 5, 0, 0},
    {"height_exp, falloff > 0",
     {.type = XS_DENSITY_HEIGHT_EXP, .base = 1.5, .falloff = 1.2, .y0 = -1},
     TIGHT_EXACT,
     1.5,
     {0, 0, 0},
     3,
     0,
     0},
    {"height_exp, falloff < 0",
     {.type = XS_DENSITY_HEIGHT_EXP, .base = 0.3, .falloff = -0.4, .y0 = 2},
     TIGHT_EXACT,
     0.3,
     {0, 0, 0},
     3,
     0,
     0},
    {"linear",
     {.type = XS_DENSITY_LINEAR, .offset = 0.5, .gradient = {0.4, -0.3, 0.7}},
     TIGHT_EXACT,
     1.0,
     {0, 0, 0},
     3,
     0,
     0},
    {"noise, 1 octave",
     {.type = XS_DENSITY_NOISE,
      .octaves = 1,
      .frequency = 1.1,
      .amplitude = 1,
      .offset = 0.3,
      .seed = 3},
     TIGHT_OCTAVE,
     1.0,
     {0, 0, 0},
     6,
     0,
     0},
    {"noise, 4 octaves (balls_a)",
     {.type = XS_DENSITY_NOISE,
      .octaves = 4,
      .frequency = 0.45,
      .amplitude = 1,
      .offset = 0.35,
      .seed = 7},
     TIGHT_SPLIT,
     1.0,
     {0, 2, 2},
     6,
     0.01,
     0.3},
    {"noise, 4 octaves, sparse",
     {.type = XS_DENSITY_NOISE,
      .octaves = 4,
      .frequency = 0.7,
      .amplitude = 1.5,
      .offset = -0.25,
      .seed = 11},
     TIGHT_SPLIT,
     1.5,
     {0, 1.5, 0},
     4,
     0.01,
     0.2},
    {"noise, 7 octaves, amp < 0",
     {.type = XS_DENSITY_NOISE,
      .octaves = 7,
      .frequency = 3.0,
      .amplitude = -2.0,
      .offset = 0.8,
      .seed = 99},
     TIGHT_SPLIT,
     2.0,
     {0, 0, 0},
     3,
     0.002,
     0.02},
    {"blobs, overlapping",
     {.type = XS_DENSITY_BLOBS, .blobs = blobs, .n_blobs = 6},
     TIGHT_SPLIT,
     8.0,
     {0.3, 0.2, 0.3},
     1.5,
     0.01,
     0.5},
};

static void test_fields(void)
{
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        check_field(&cases[i], 150, true);
        check_field(&cases[i], cases[i].tight == TIGHT_EXACT ? 100 : 300, false);
    }
}

/* ---- the check has power ----------------------------------------------------------------- */

/* The sampled heuristic: the largest density at the 27 points of a 3^3 lattice of the box. */
static double sampled_max(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi)
{
    double m = 0;
    for (int i = 0; i < 27; i++) {
        int c[3] = {i % 3, i / 3 % 3, i / 9};
        double u[3] = {0.5 * c[0], 0.5 * c[1], 0.5 * c[2]};
        m = fmax(m, xs_density_eval(f, box_point(lo, hi, u)));
    }
    return m;
}

static void test_catches_small_bounds(void)
{
    const field_case_t *c = &cases[5]; /* balls_a's noise */
    xs_density_field_t *f = make(&c->desc);
    XS_CHECK(f != NULL);
    if (!f)
        return;
    int n = 300, caught = 0, by_climb = 0;
    for (int b = 0; b < n; b++) {
        xs_vec3_t lo, hi;
        random_cell(c->centre, c->range, 0.01, 4, &lo, &hi);
        double fake = sampled_max(f, lo, hi);
        search_t s = search_max(field_value, f, lo, hi);
        caught += s.max > fake;
        by_climb += s.max > fake && !(s.lattice > fake);
    }
    printf("  a 27-point sampled max as the bound: exceeded in %d of %d boxes (%d found only by "
           "the climb)\n",
           caught, n, by_climb);
    XS_CHECK(caught > n / 4);
    XS_CHECK(by_climb > 0);
    xs_density_field_free(f);
}

/* ---- grids ------------------------------------------------------------------------------- */

static char grid_dir[256];

static bool grids_ready(void)
{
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
    snprintf(grid_dir, sizeof grid_dir, "/tmp/xs-test-bounds-XXXXXX");
    if (!mkdtemp(grid_dir)) {
        grid_dir[0] = 0;
        return false;
    }
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "sh '%s' '%s'", script, grid_dir);
    int rc = system(cmd);
    int status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    if (status != 0 && status != 77)
        XS_CHECK_INT(status, 0);
    return status == 0;
}

static void grids_cleanup(void)
{
    if (grid_dir[0] && strncmp(grid_dir, "/tmp/xs-test-bounds-", 20) == 0) {
        char cmd[512];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", grid_dir);
        if (system(cmd) != 0)
            fprintf(stderr, "could not remove %s\n", grid_dir);
    }
}

static bool have_grids;

static void test_voxel_grids(void)
{
    if (!have_grids) {
        printf("  skipped: no OpenVDB tools to build the grids\n");
        return;
    }
    const char *files[] = {"sphere_fog.nvdb", "rotated_fog.nvdb", "moved_fog.nvdb"};
    const xs_vec3_t centres[] = {{0.5, 0.25, -0.3}, {1.5, 2, 3}, {3, 1, -2}};
    for (int i = 0; i < 3; i++) {
        char path[512], name[64];
        snprintf(path, sizeof path, "%s/%s", grid_dir, files[i]);
        snprintf(name, sizeof name, "grid %s", files[i]);
        field_case_t c = {name,       {.type = XS_DENSITY_GRID, .file = path, .scale = 2.0},
                          TIGHT_NONE, 2.0,
                          centres[i], 1.5,
                          0,          0};
        check_field(&c, 200, true);
    }
}

typedef struct sources {
    const xs_majorant_source_t *src;
    size_t n;
} sources_t;

/* sigma_t at p: the sum over sources whose box contains p (as worker/medium.c does it). */
static double sigma_t_at(const void *ctx, xs_vec3_t p)
{
    const sources_t *s = ctx;
    double sum = 0;
    for (size_t i = 0; i < s->n; i++) {
        const xs_majorant_source_t *m = &s->src[i];
        if (p.x >= m->lo.x && p.x <= m->hi.x && p.y >= m->lo.y && p.y <= m->hi.y &&
            p.z >= m->lo.z && p.z <= m->hi.z)
            sum += m->sigma_t_max * xs_density_eval(m->density, p);
    }
    return sum;
}

/* Bounds of one grid: dense random points, and the local maxima of n_cells random cells. */
static long check_grid(const char *what, const xs_majorant_grid_t *g, const sources_t *s,
                       bool lookup, int n_points, int n_cells)
{
    long bad = 0;
    for (int i = 0; i < n_points; i++) {
        double u[3] = {rng01(), rng01(), rng01()};
        xs_vec3_t p = box_point(g->lo, g->hi, u);
        double st = sigma_t_at(s, p);
        double m = lookup ? xs_majorant_lookup(g, p) : xs_majorant_at(g, p);
        if (st > m && bad++ < 5)
            fprintf(stderr, "%s: sigma_t %.17g above %.17g at (%g %g %g)\n", what, st, m, p.x, p.y,
                    p.z);
    }
    for (int c = 0; c < n_cells; c++) {
        int k[3] = {(int)(rng_u64() % (unsigned)g->n[0]), (int)(rng_u64() % (unsigned)g->n[1]),
                    (int)(rng_u64() % (unsigned)g->n[2])};
        xs_vec3_t lo = {g->lo.x + k[0] * g->cell.x, g->lo.y + k[1] * g->cell.y,
                        g->lo.z + k[2] * g->cell.z};
        xs_vec3_t hi = {lo.x + g->cell.x, lo.y + g->cell.y, lo.z + g->cell.z};
        float m = g->sigma[((size_t)k[2] * g->n[1] + k[1]) * g->n[0] + k[0]];
        search_t r = search_max(sigma_t_at, s, lo, hi);
        if (r.max > m && bad++ < 5)
            fprintf(stderr, "%s: cell (%d %d %d) majorant %.9g, sigma_t %.17g at (%g %g %g)\n",
                    what, k[0], k[1], k[2], m, r.max, r.at.x, r.at.y, r.at.z);
    }
    return bad;
}

static void test_auto_grids(void)
{
    xs_density_t descs[] = {cases[6].desc, cases[8].desc, cases[1].desc, cases[3].desc,
                            cases[7].desc};
    xs_density_field_t *f[5] = {0};
    for (int i = 0; i < 5; i++)
        if (!(f[i] = make(&descs[i])))
            goto out;
    const xs_majorant_source_t all[5] = {
        {.lo = {-2, -2, -2}, .hi = {2, 2, 2}, .sigma_t_max = 0.7, .density = f[0]},
        {.lo = {-1.5, -1, -1}, .hi = {2, 1.5, 1.5}, .sigma_t_max = 1.3, .density = f[1]},
        {.lo = {-2, -2, -2}, .hi = {0.3, 0.7, 2}, .sigma_t_max = 0.4, .density = f[2]},
        {.lo = {-0.77, -1.31, -0.5}, .hi = {1.9, 0.5, 1.1}, .sigma_t_max = 2.0, .density = f[3]},
        {.lo = {-1, -1, -1}, .hi = {1, 1, 1}, .sigma_t_max = 0.25, .density = f[4]},
    };
    /* Each source alone, and all of them overlapping; a long thin domain too. */
    const struct {
        size_t first, n;
        xs_vec3_t lo, hi;
    } sets[] = {{0, 1, {-2, -2, -2}, {2, 2, 2}},     {1, 1, {-1.5, -1, -1}, {2, 1.5, 1.5}},
                {2, 1, {-2, -2, -2}, {0.3, 0.7, 2}}, {3, 1, {-0.77, -1.31, -0.5}, {1.9, 0.5, 1.1}},
                {0, 5, {-2, -2, -2}, {2, 2, 2}},     {0, 1, {-2, -0.1, -2}, {2, 0.1, 2}}};
    for (size_t k = 0; k < sizeof sets / sizeof sets[0]; k++) {
        sources_t s = {all + sets[k].first, sets[k].n};
        xs_majorant_source_t thin = all[0];
        if (k == 5) {
            thin.lo = sets[k].lo;
            thin.hi = sets[k].hi;
            s.src = &thin;
        }
        /* Walking cheap: the model picks a fine walk; thinning cheap: a coarse walk, thinned. */
        const xs_majorant_model_t models[] = {
            {.crossing_ns = 1, .draw_ns = 25, .density_ns = 80},
            {.crossing_ns = 40, .draw_ns = 5, .thin_ns = 1, .density_ns = 80}};
        for (int m = 0; m < 2; m++) {
            xs_majorant_grid_t walk, fine;
            xs_majorant_choice_t ch;
            xs_error_t err = {0};
            XS_CHECK_INT(xs_majorant_grid_init_auto(&walk, &fine, sets[k].lo, sets[k].hi, s.src,
                                                    s.n, &models[m], &ch, &err),
                         0);
            if (!walk.sigma)
                continue;
            char what[96];
            snprintf(what, sizeof what, "set %zu model %d walk (%d %d %d)", k, m, walk.n[0],
                     walk.n[1], walk.n[2]);
            long bad = check_grid(what, &walk, &s, false, 20000, 40);
            if (fine.sigma) {
                snprintf(what, sizeof what, "set %zu model %d fine (%d %d %d)", k, m, fine.n[0],
                         fine.n[1], fine.n[2]);
                bad += check_grid(what, &fine, &s, true, 20000, 40);
            }
            printf("  set %zu, model %d: walk %d x %d x %d, %s, %ld bad\n", k, m, walk.n[0],
                   walk.n[1], walk.n[2], fine.sigma ? "thinned" : "alone", bad);
            XS_CHECK_INT(bad, 0);
            xs_majorant_grid_close(&walk);
            xs_majorant_grid_close(&fine);
        }
    }
out:
    for (int i = 0; i < 5; i++)
        xs_density_field_free(f[i]);
}

/* The benchmark's sparse noise fog: mean majorant of the density lookups over mean sigma_t. */
static void test_bench_fog_ratio(void)
{
    xs_density_field_t *f = make(&cases[6].desc);
    XS_CHECK(f != NULL);
    if (!f)
        return;
    xs_vec3_t lo = {-3, 0, -4}, hi = {3, 3, 4};
    const double sigma_t = 0.85;
    xs_majorant_source_t src = {.lo = lo, .hi = hi, .sigma_t_max = sigma_t, .density = f};
    /* The renderer's model (worker/medium.c: draw 25, thin 12, event 20 + the lookup). */
    xs_majorant_model_t model = {.draw_ns = 25,
                                 .thin_ns = 12,
                                 .density_ns = 20 + xs_density_eval_cost_ns(f),
                                 .bound_ns = xs_density_bound_cost_ns(f)};
    xs_majorant_grid_t walk, fine;
    xs_majorant_choice_t ch;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_majorant_grid_init_auto(&walk, &fine, lo, hi, &src, 1, &model, &ch, &err), 0);
    double mean_st = 0;
    const int n = 200000;
    for (int i = 0; i < n; i++) {
        xs_vec3_t p = {rng_range(lo.x, hi.x), rng_range(lo.y, hi.y), rng_range(lo.z, hi.z)};
        mean_st += sigma_t * xs_density_eval(f, p);
    }
    mean_st /= n;
    double lookups = ch.thinned ? ch.mean_thin[ch.chosen] : ch.mean[ch.chosen];
    printf("  bench fog: walk %d x %d x %d (%s), mean majorant of the lookups %.4f, mean sigma_t "
           "%.4f: ratio %.2f (one cell: %.2f)\n",
           walk.n[0], walk.n[1], walk.n[2], ch.thinned ? "thinned" : "alone", lookups, mean_st,
           lookups / mean_st, ch.mean[0] / mean_st);
    XS_CHECK(lookups / mean_st <= 3.0);
    xs_majorant_grid_close(&walk);
    xs_majorant_grid_close(&fine);
    xs_density_field_free(f);
}

int main(void)
{
    have_grids = grids_ready();
    XS_RUN(test_fields);
    XS_RUN(test_catches_small_bounds);
    XS_RUN(test_voxel_grids);
    XS_RUN(test_auto_grids);
    XS_RUN(test_bench_fog_ratio);
    grids_cleanup();
    int rc = xs_test_finish();
    return rc == 0 && !have_grids ? 77 : rc;
}
