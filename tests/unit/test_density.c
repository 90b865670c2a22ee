/*
 * Unit tests for the density fields (worker/density.c, noise.c, grid.c).
 *
 * The property everything else relies on is that xs_density_max_in_box is conservative, so
 * every density type is checked by dense random sampling (random interior points, the corners
 * and points on the faces) in many random boxes of very different sizes. Exactness is checked
 * where the bound is exact (constant, height_exp, linear), values against their formulas, and
 * the noise for determinism, range and its lattice structure.
 *
 * The grid tests build .nvdb files with tests/data/make_grids.sh into a temporary folder; when
 * OpenVDB's tools are missing those tests are skipped and the program exits 77 (after running
 * everything else) so the skip is visible.
 */
/* The scalar noise reference below must round like worker/noise.c: no FMA contraction. */
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <stdint.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "tests/unit/xs_test.h"

#include "worker/density.h"
#include "worker/grid.h"
#include "worker/noise.h"
#include "worker/rng.h"

/* Pinned noise values (seed 7, 4 octaves, frequency 0.6): the noise is a pure function of
 * integer hashing and IEEE arithmetic, so these must hold on every platform and build. */
#define XS_NOISE_GOLDEN 0x1.4de945e3f7c5cp-7    /* fbm(0.25, -1.5, 3.125) */
#define XS_NOISE_GOLDEN_LATTICE 0x1.5f7b4aa8p-1 /* octave 0 lattice value at (0, 0, 0) */

/* ---------------------------------------------------------------------------------------- */
/* Helpers                                                                                   */

static uint64_t rng_state = 0x1234567887654321ull;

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

static xs_vec3_t rng_point(xs_vec3_t lo, xs_vec3_t hi)
{
    return (xs_vec3_t){rng_range(lo.x, hi.x), rng_range(lo.y, hi.y), rng_range(lo.z, hi.z)};
}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

/* A random box around a random centre in [-range, range]^3 with sizes spread over several
 * orders of magnitude (down to nearly flat, occasionally exactly flat on one axis). */
static void random_box(double range, double max_size, xs_vec3_t *lo, xs_vec3_t *hi)
{
    xs_vec3_t c = rng_point((xs_vec3_t){-range, -range, -range}, (xs_vec3_t){range, range, range});
    double s[3];
    for (int a = 0; a < 3; a++) {
        s[a] = max_size * pow(10.0, -4.0 * rng01());
        if (rng_u64() % 16 == 0)
            s[a] = 0;
    }
    *lo = (xs_vec3_t){c.x - s[0] * 0.5, c.y - s[1] * 0.5, c.z - s[2] * 0.5};
    *hi = (xs_vec3_t){c.x + s[0] * 0.5, c.y + s[1] * 0.5, c.z + s[2] * 0.5};
}

/* A sample of [lo, hi]: a corner, a point on a face, or an interior point. */
static xs_vec3_t box_sample(xs_vec3_t lo, xs_vec3_t hi, int i)
{
    if (i < 8)
        return (xs_vec3_t){(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z};
    xs_vec3_t p = rng_point(lo, hi);
    if (i % 5 == 0) {
        int a = (int)(rng_u64() % 3);
        double v = (rng_u64() & 1) ? (a == 0   ? hi.x
                                      : a == 1 ? hi.y
                                               : hi.z)
                                   : (a == 0   ? lo.x
                                      : a == 1 ? lo.y
                                               : lo.z);
        if (a == 0)
            p.x = v;
        else if (a == 1)
            p.y = v;
        else
            p.z = v;
    }
    return p;
}

/*
 * Checks xs_density_max_in_box >= xs_density_eval at n_samples points of each of n_boxes
 * random boxes. Returns the number of violations (each one also printed, up to a few).
 */
static int check_conservative_at(const char *what, const xs_density_field_t *f, int n_boxes,
                                 int n_samples, xs_vec3_t centre, double range, double max_size)
{
    int bad = 0;
    for (int b = 0; b < n_boxes; b++) {
        xs_vec3_t lo, hi;
        random_box(range, max_size, &lo, &hi);
        lo = (xs_vec3_t){lo.x + centre.x, lo.y + centre.y, lo.z + centre.z};
        hi = (xs_vec3_t){hi.x + centre.x, hi.y + centre.y, hi.z + centre.z};
        double bound = xs_density_max_in_box(f, lo, hi);
        if (!(bound >= 0) || !isfinite(bound)) {
            if (bad++ < 5)
                fprintf(stderr, "%s: bound %g not finite and >= 0\n", what, bound);
            continue;
        }
        for (int i = 0; i < n_samples; i++) {
            xs_vec3_t p = box_sample(lo, hi, i);
            double v = xs_density_eval(f, p);
            if (!(v >= 0) || !isfinite(v) || v > bound) {
                if (bad++ < 5)
                    fprintf(stderr,
                            "%s: density %.17g at (%.17g, %.17g, %.17g) vs bound %.17g over "
                            "[(%g %g %g), (%g %g %g)]\n",
                            what, v, p.x, p.y, p.z, bound, lo.x, lo.y, lo.z, hi.x, hi.y, hi.z);
            }
        }
    }
    return bad;
}

static int check_conservative(const char *what, const xs_density_field_t *f, int n_boxes,
                              int n_samples, double range, double max_size)
{
    return check_conservative_at(what, f, n_boxes, n_samples, (xs_vec3_t){0, 0, 0}, range,
                                 max_size);
}

static xs_density_field_t *make_field(const xs_density_t *d)
{
    xs_density_field_t *f = NULL;
    xs_error_t err = {0};
    int rc = xs_density_field_new(d, &f, &err);
    if (rc != 0)
        fprintf(stderr, "xs_density_field_new: %d %s\n", rc, err.message);
    XS_CHECK_INT(rc, 0);
    return f;
}

/* ---------------------------------------------------------------------------------------- */
/* Analytic fields                                                                           */

static void test_constant(void)
{
    xs_density_t d = {.type = XS_DENSITY_CONSTANT, .value = 0.7};
    xs_density_field_t *f = make_field(&d);
    if (!f)
        return;
    for (int i = 0; i < 100; i++) {
        xs_vec3_t p = rng_point((xs_vec3_t){-1e3, -1e3, -1e3}, (xs_vec3_t){1e3, 1e3, 1e3});
        XS_CHECK(xs_density_eval(f, p) == 0.7);
        xs_vec3_t lo, hi;
        random_box(100, 10, &lo, &hi);
        XS_CHECK(xs_density_max_in_box(f, lo, hi) == 0.7); /* exact */
    }
    double v = 0;
    XS_CHECK(xs_density_is_constant(f, &v));
    XS_CHECK(v == 0.7);
    xs_vec3_t lo, hi;
    XS_CHECK(!xs_density_support(f, &lo, &hi));
    xs_density_field_free(f);

    /* A zero field is zero everywhere; it reports no support box (see density.c). */
    d.value = 0;
    f = make_field(&d);
    XS_CHECK(f && !xs_density_support(f, &lo, &hi));
    XS_CHECK(f && xs_density_max_in_box(f, (xs_vec3_t){-1, -1, -1}, (xs_vec3_t){1, 1, 1}) == 0);
    xs_density_field_free(f);
    xs_density_field_free(NULL);
}

static void test_height_exp(void)
{
    const double falloffs[] = {0.5, -0.3, 0.0, 4.0};
    for (size_t t = 0; t < sizeof falloffs / sizeof falloffs[0]; t++) {
        xs_density_t d = {
            .type = XS_DENSITY_HEIGHT_EXP, .base = 2.0, .falloff = falloffs[t], .y0 = 1.0};
        xs_density_field_t *f = make_field(&d);
        if (!f)
            return;
        XS_CHECK(!xs_density_is_constant(f, NULL));
        for (int i = 0; i < 200; i++) {
            xs_vec3_t p = rng_point((xs_vec3_t){-5, -5, -5}, (xs_vec3_t){5, 5, 5});
            double want = 2.0 * exp(-falloffs[t] * (p.y - 1.0));
            XS_CHECK_NEAR(xs_density_eval(f, p), want, 1e-14 * want);
        }
        /* Exact: the bound is the value at the box's bottom (falloff >= 0) or top. */
        for (int i = 0; i < 200; i++) {
            xs_vec3_t lo, hi;
            random_box(5, 4, &lo, &hi);
            xs_vec3_t extreme = falloffs[t] >= 0 ? lo : hi;
            XS_CHECK(xs_density_max_in_box(f, lo, hi) == xs_density_eval(f, extreme));
        }
        XS_CHECK_INT(check_conservative("height_exp", f, 300, 300, 5, 4), 0);
        xs_density_field_free(f);
    }

    /* Very large exponents stay finite. */
    xs_density_t d = {.type = XS_DENSITY_HEIGHT_EXP, .base = 1e10, .falloff = -10, .y0 = 0};
    xs_density_field_t *f = make_field(&d);
    if (f) {
        double v = xs_density_eval(f, (xs_vec3_t){0, 1e6, 0});
        XS_CHECK(isfinite(v) && v > 0);
        XS_CHECK(isfinite(xs_density_max_in_box(f, (xs_vec3_t){0, 0, 0}, (xs_vec3_t){1, 1e6, 1})));
        xs_density_field_free(f);
    }
}

static void test_linear(void)
{
    xs_density_t d = {.type = XS_DENSITY_LINEAR, .offset = 0.2, .gradient = {0.3, -0.5, 0.1}};
    xs_density_field_t *f = make_field(&d);
    if (!f)
        return;
    for (int i = 0; i < 200; i++) {
        xs_vec3_t p = rng_point((xs_vec3_t){-5, -5, -5}, (xs_vec3_t){5, 5, 5});
        double want = fmax(0, 0.2 + 0.3 * p.x - 0.5 * p.y + 0.1 * p.z);
        XS_CHECK_NEAR(xs_density_eval(f, p), want, 1e-14);
    }
    /* Exact: the bound is the value at the corner the gradient points to. */
    for (int i = 0; i < 200; i++) {
        xs_vec3_t lo, hi;
        random_box(5, 4, &lo, &hi);
        XS_CHECK(xs_density_max_in_box(f, lo, hi) ==
                 xs_density_eval(f, (xs_vec3_t){hi.x, lo.y, hi.z}));
    }
    XS_CHECK_INT(check_conservative("linear", f, 300, 300, 5, 4), 0);
    xs_vec3_t lo, hi;
    XS_CHECK(!xs_density_support(f, &lo, &hi));
    xs_density_field_free(f);
}

static void test_blobs(void)
{
    xs_blob_t blobs[] = {
        {{0, 0, 0}, 1.0, 1.0},
        {{1.5, 0.5, -0.5}, 0.3, 4.0},
        {{-2, 1, 0.5}, 0.05, 10.0},
        {{3, 3, 3}, 0.5, 0.0}, /* contributes nothing */
    };
    xs_density_t d = {.type = XS_DENSITY_BLOBS, .blobs = blobs, .n_blobs = 4};
    xs_density_field_t *f = make_field(&d);
    if (!f)
        return;
    for (int i = 0; i < 500; i++) {
        xs_vec3_t p = rng_point((xs_vec3_t){-3, -2, -2}, (xs_vec3_t){3, 2, 2});
        double want = 0;
        for (int b = 0; b < 4; b++) {
            double dx = p.x - blobs[b].center.x, dy = p.y - blobs[b].center.y,
                   dz = p.z - blobs[b].center.z;
            double q = (dx * dx + dy * dy + dz * dz) / (blobs[b].radius * blobs[b].radius);
            if (q < 16)
                want += blobs[b].density * exp(-q);
        }
        XS_CHECK_NEAR(xs_density_eval(f, p), want, 1e-12 * (1 + want));
    }
    /* At a centre the bound of a box around it includes that blob's full density. */
    XS_CHECK(xs_density_max_in_box(f, (xs_vec3_t){-2.01, 0.99, 0.49},
                                   (xs_vec3_t){-1.99, 1.01, 0.51}) >= 10.0);
    XS_CHECK_INT(check_conservative("blobs", f, 400, 300, 3, 3), 0);
    XS_CHECK_INT(check_conservative("blobs-small", f, 400, 100, 2.5, 0.1), 0);

    /* Support: outside it the density is exactly 0. */
    xs_vec3_t lo, hi;
    XS_CHECK(xs_density_support(f, &lo, &hi));
    XS_CHECK(lo.x <= -4 && lo.y <= -4 && lo.z <= -4 && hi.x >= 4 && hi.y >= 4 && hi.z >= 4);
    XS_CHECK(hi.x < 4.01 && hi.y < 4.01 && hi.z < 4.01); /* not the empty blob at (3,3,3) */
    int outside_nonzero = 0;
    for (int i = 0; i < 20000; i++) {
        xs_vec3_t p = rng_point((xs_vec3_t){lo.x - 3, lo.y - 3, lo.z - 3},
                                (xs_vec3_t){hi.x + 3, hi.y + 3, hi.z + 3});
        bool inside =
            p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z;
        if (!inside && xs_density_eval(f, p) != 0)
            outside_nonzero++;
    }
    XS_CHECK_INT(outside_nonzero, 0);
    xs_density_field_free(f);

    xs_density_t none = {.type = XS_DENSITY_BLOBS};
    f = make_field(&none);
    XS_CHECK(f && xs_density_eval(f, (xs_vec3_t){0, 0, 0}) == 0);
    XS_CHECK(f && !xs_density_support(f, &lo, &hi));
    xs_density_field_free(f);
}

/* Unbounded and huge boxes give a bound that is not NaN and still covers samples. */
static void test_unbounded_boxes(void)
{
    xs_blob_t blob = {{1, 2, 3}, 0.5, 2.0};
    xs_density_t descs[] = {
        {.type = XS_DENSITY_CONSTANT, .value = 0.3},
        {.type = XS_DENSITY_HEIGHT_EXP, .base = 2, .falloff = 0, .y0 = 1},
        {.type = XS_DENSITY_HEIGHT_EXP, .base = 2, .falloff = 0.7, .y0 = 1},
        {.type = XS_DENSITY_HEIGHT_EXP, .base = 2, .falloff = -0.7, .y0 = 1},
        {.type = XS_DENSITY_LINEAR, .offset = 0.5, .gradient = {0, 0.5, 0}},
        {.type = XS_DENSITY_LINEAR, .offset = 0.5, .gradient = {0, 0, 0}},
        {.type = XS_DENSITY_NOISE, .octaves = 3, .frequency = 1, .amplitude = 1, .offset = 0.1},
        {.type = XS_DENSITY_BLOBS, .blobs = &blob, .n_blobs = 1},
    };
    const xs_vec3_t inf = {INFINITY, INFINITY, INFINITY}, ninf = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < sizeof descs / sizeof descs[0]; i++) {
        xs_density_field_t *f = make_field(&descs[i]);
        if (!f)
            continue;
        double all = xs_density_max_in_box(f, ninf, inf);
        double half = xs_density_max_in_box(f, (xs_vec3_t){-INFINITY, 0, -INFINITY},
                                            (xs_vec3_t){INFINITY, 1, INFINITY});
        XS_CHECK(!isnan(all) && all >= 0);
        XS_CHECK(!isnan(half) && half >= 0);
        for (int k = 0; k < 1000; k++) {
            xs_vec3_t p = rng_point((xs_vec3_t){-1e3, -1e3, -1e3}, (xs_vec3_t){1e3, 1e3, 1e3});
            XS_CHECK(xs_density_eval(f, p) <= all);
            p.y = rng01();
            XS_CHECK(xs_density_eval(f, p) <= half);
        }
        xs_density_field_free(f);
    }
}

static void test_invalid(void)
{
    struct {
        xs_density_t d;
        const char *field;
    } cases[] = {
        {{.type = XS_DENSITY_CONSTANT, .value = -1}, "density.value"},
        {{.type = XS_DENSITY_CONSTANT, .value = NAN}, "density.value"},
        {{.type = XS_DENSITY_HEIGHT_EXP, .base = 1, .falloff = INFINITY}, "density.falloff"},
        {{.type = XS_DENSITY_LINEAR, .gradient = {0, NAN, 0}}, "density.gradient"},
        {{.type = XS_DENSITY_NOISE, .octaves = 0, .frequency = 1}, "density.octaves"},
        {{.type = XS_DENSITY_NOISE, .octaves = 17, .frequency = 1}, "density.octaves"},
        {{.type = XS_DENSITY_NOISE, .octaves = 4, .frequency = 0}, "density.frequency"},
        {{.type = XS_DENSITY_GRID, .scale = 1}, "density.file"},
        {{.type = XS_DENSITY_GRID, .file = "x.nvdb", .scale = -1}, "density.scale"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        xs_density_field_t *f = (xs_density_field_t *)&cases[i];
        xs_error_t err = {0};
        XS_CHECK_INT(xs_density_field_new(&cases[i].d, &f, &err), XS_EINVALID_FIELD);
        XS_CHECK(f == NULL);
        XS_CHECK_STR(err.field, cases[i].field);
    }
    xs_blob_t bad_blob = {{0, 0, 0}, 0.0, 1.0};
    xs_density_t d = {.type = XS_DENSITY_BLOBS, .blobs = &bad_blob, .n_blobs = 1};
    xs_density_field_t *f = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_density_field_new(&d, &f, &err), XS_EINVALID_FIELD);
    XS_CHECK_CONTAINS(err.message, "radius");
}

/* ---------------------------------------------------------------------------------------- */
/* Noise                                                                                     */

/*
 * The noise's definition written out literally, scalar, to check the vectorised eval against
 * (bit for bit). Must stay in step with worker/noise.c: clamp to +-2^30, floor, quintic fade,
 * lowbias32 of ix*PX + iy*PY + iz*PZ + key, value h * 2^-31 - 1, lerp z then y then x.
 */
static uint32_t ref_mix(uint32_t x)
{
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

static double ref_value(uint32_t key, int32_t x, int32_t y, int32_t z)
{
    uint32_t h =
        (uint32_t)x * 0x8da6b343u + (uint32_t)y * 0xd8163841u + (uint32_t)z * 0xcb1ab31fu + key;
    return (double)ref_mix(h) * 0x1p-31 - 1.0;
}

static double ref_lerp(double a, double b, double w)
{
    return a + w * (b - a);
}

static double ref_octave(uint32_t key, double x, double y, double z)
{
    double c[3] = {x, y, z}, w[3];
    int32_t i[3];
    for (int a = 0; a < 3; a++) {
        double v = c[a] >= -0x1p30 ? c[a] : -0x1p30;
        v = v <= 0x1p30 ? v : 0x1p30;
        double f = floor(v);
        i[a] = (int32_t)f;
        double t = v - f;
        double q = t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
        w[a] = q <= 1.0 ? q : 1.0;
    }
    double v[2][2][2];
    for (int dx = 0; dx < 2; dx++)
        for (int dy = 0; dy < 2; dy++)
            for (int dz = 0; dz < 2; dz++)
                v[dx][dy][dz] = ref_value(key, i[0] + dx, i[1] + dy, i[2] + dz);
    double v00 = ref_lerp(v[0][0][0], v[0][0][1], w[2]),
           v01 = ref_lerp(v[0][1][0], v[0][1][1], w[2]);
    double v10 = ref_lerp(v[1][0][0], v[1][0][1], w[2]),
           v11 = ref_lerp(v[1][1][0], v[1][1][1], w[2]);
    return ref_lerp(ref_lerp(v00, v01, w[1]), ref_lerp(v10, v11, w[1]), w[0]);
}

static double ref_fbm(const xs_fbm_t *n, xs_vec3_t p)
{
    double sum = 0;
    for (int o = 0; o < n->octaves; o++) {
        double f = n->freq[o];
        sum += n->weight[o] * ref_octave(n->seed[o], p.x * f, p.y * f, p.z * f);
    }
    return sum;
}

static void test_noise_reference(void)
{
    xs_fbm_t n;
    xs_fbm_init(&n, 6, 0.37, 0xfeedface12345678ull);
    int differ = 0;
    for (int i = 0; i < 100000; i++) {
        double scale = pow(10.0, rng_range(-3, 9));
        xs_vec3_t p = {rng_range(-scale, scale), rng_range(-scale, scale),
                       rng_range(-scale, scale)};
        if (i % 10 == 0)
            p.y = floor(p.y); /* lattice planes */
        differ += xs_fbm_eval(&n, p) != ref_fbm(&n, p);
    }
    XS_CHECK_INT(differ, 0);
    /* Octave weights: 0.5^o normalised, frequencies doubling. */
    XS_CHECK(n.octaves == 6 && n.freq[0] == 0.37 && n.freq[5] == 0.37 * 32);
    double wsum = 0;
    for (int o = 0; o < 6; o++)
        wsum += n.weight[o];
    XS_CHECK_NEAR(wsum, 1.0, 1e-15);
    XS_CHECK_NEAR(n.weight[1] / n.weight[0], 0.5, 1e-15);
}

static void test_noise_values(void)
{
    xs_fbm_t n;
    xs_fbm_init(&n, 1, 1.0, 7);
    /* On lattice points one octave is exactly the lattice value. */
    for (int i = 0; i < 200; i++) {
        int64_t x = (int64_t)(rng_u64() % 2001) - 1000, y = (int64_t)(rng_u64() % 2001) - 1000,
                z = (int64_t)(rng_u64() % 2001) - 1000;
        double v = xs_fbm_eval(&n, (xs_vec3_t){(double)x, (double)y, (double)z});
        XS_CHECK(v == xs_fbm_lattice(&n, 0, x, y, z));
    }
    /* Inside a cell the value lies between the corner values. */
    for (int i = 0; i < 2000; i++) {
        xs_vec3_t p = rng_point((xs_vec3_t){-50, -50, -50}, (xs_vec3_t){50, 50, 50});
        int64_t x = (int64_t)floor(p.x), y = (int64_t)floor(p.y), z = (int64_t)floor(p.z);
        double mn = 2, mx = -2;
        for (int c = 0; c < 8; c++) {
            double l = xs_fbm_lattice(&n, 0, x + (c & 1), y + (c >> 1 & 1), z + (c >> 2 & 1));
            mn = fmin(mn, l);
            mx = fmax(mx, l);
        }
        double v = xs_fbm_eval(&n, p);
        XS_CHECK(v >= mn - 1e-15 && v <= mx + 1e-15);
    }

    /* Determinism and seed dependence; a golden value pins the hash across platforms and
     * refactors (integer hashing and IEEE arithmetic only, so it must never change). */
    xs_fbm_t a, b, c;
    xs_fbm_init(&a, 4, 0.6, 7);
    xs_fbm_init(&b, 4, 0.6, 7);
    xs_fbm_init(&c, 4, 0.6, 8);
    int same = 0, differ = 0;
    for (int i = 0; i < 1000; i++) {
        xs_vec3_t p = rng_point((xs_vec3_t){-20, -20, -20}, (xs_vec3_t){20, 20, 20});
        same += xs_fbm_eval(&a, p) == xs_fbm_eval(&b, p);
        differ += xs_fbm_eval(&a, p) != xs_fbm_eval(&c, p);
    }
    XS_CHECK_INT(same, 1000);
    XS_CHECK(differ > 990);
    double golden = xs_fbm_eval(&a, (xs_vec3_t){0.25, -1.5, 3.125});
    fprintf(stderr, "  golden fbm(0.25, -1.5, 3.125) = %a (%.17g)\n", golden, golden);
    XS_CHECK(golden == XS_NOISE_GOLDEN);
    XS_CHECK(xs_fbm_lattice(&a, 0, 0, 0, 0) == XS_NOISE_GOLDEN_LATTICE);

    /* Range and rough statistics: in [-1, 1], mean near 0, not degenerate. */
    double sum = 0, sum2 = 0, mn = 2, mx = -2;
    const int count = 200000;
    for (int i = 0; i < count; i++) {
        xs_vec3_t p = rng_point((xs_vec3_t){-100, -100, -100}, (xs_vec3_t){100, 100, 100});
        double v = xs_fbm_eval(&a, p);
        sum += v;
        sum2 += v * v;
        mn = fmin(mn, v);
        mx = fmax(mx, v);
    }
    double mean = sum / count, sd = sqrt(sum2 / count - mean * mean);
    fprintf(stderr, "  fbm over 200k points: mean %.4f sd %.4f range [%.4f, %.4f]\n", mean, sd, mn,
            mx);
    XS_CHECK(mn >= -1 && mx <= 1);
    XS_CHECK(fabs(mean) < 0.02);
    XS_CHECK(sd > 0.15 && sd < 0.6);

    /* Huge and non-finite coordinates do not crash and stay in range. */
    const double odd[] = {1e300, -1e300, 1e17, -4.5e15, INFINITY, -INFINITY, NAN};
    for (size_t i = 0; i < sizeof odd / sizeof odd[0]; i++) {
        double v = xs_fbm_eval(&a, (xs_vec3_t){odd[i], 0.5, -odd[i]});
        XS_CHECK(v >= -1 && v <= 1);
    }
}

static void test_noise_bounds(void)
{
    /* fBm bounds alone, both directions, box sizes from a fraction of a cell to far beyond the
     * lattice-point limit (where the global fallback is used). */
    xs_fbm_t n;
    xs_fbm_init(&n, 5, 0.8, 12345);
    int bad = 0;
    for (int b = 0; b < 400; b++) {
        xs_vec3_t lo, hi;
        random_box(30, b < 300 ? 6 : 60, &lo, &hi);
        double up = xs_fbm_bound(&n, lo, hi, true), dn = xs_fbm_bound(&n, lo, hi, false);
        XS_CHECK(dn <= up);
        for (int i = 0; i < 300; i++) {
            double v = xs_fbm_eval(&n, box_sample(lo, hi, i));
            if (v > up || v < dn)
                bad++;
        }
    }
    XS_CHECK_INT(bad, 0);
    /* A point-sized box: the bound is within the spread of the lattice values around it. */
    xs_vec3_t p = {0.3, 0.7, -0.2};
    XS_CHECK(xs_fbm_bound(&n, p, p, true) >= xs_fbm_eval(&n, p));
    XS_CHECK(xs_fbm_bound(&n, p, p, true) <= 1.0 + 1e-9);

    /* Through the density: positive and negative amplitude, octave counts 1..16. */
    const struct {
        int octaves;
        double freq, amp, offset;
        uint64_t seed;
    } cfg[] = {{4, 0.6, 1.0, 0.2, 7},  {1, 1.0, 2.0, -0.5, 1}, {8, 0.3, -1.5, 0.5, 99},
               {16, 2.0, 0.7, 0.1, 3}, {3, 10.0, 1.0, 0.0, 0}, {4, 0.6, -1.0, 1.0, 42}};
    for (size_t c = 0; c < sizeof cfg / sizeof cfg[0]; c++) {
        xs_density_t d = {.type = XS_DENSITY_NOISE,
                          .octaves = cfg[c].octaves,
                          .frequency = cfg[c].freq,
                          .amplitude = cfg[c].amp,
                          .offset = cfg[c].offset,
                          .seed = cfg[c].seed};
        xs_density_field_t *f = make_field(&d);
        if (!f)
            continue;
        char what[64];
        snprintf(what, sizeof what, "noise[%zu]", c);
        XS_CHECK_INT(check_conservative(what, f, 300, 300, 10, 5), 0);
        XS_CHECK_INT(check_conservative(what, f, 100, 100, 10, 0.05), 0);
        XS_CHECK_INT(check_conservative(what, f, 20, 200, 1000, 500), 0);
        /* Never above the global bound offset + |amplitude|. */
        double global = fmax(0, cfg[c].offset + fabs(cfg[c].amp));
        XS_CHECK(xs_density_max_in_box(f, (xs_vec3_t){-1e6, -1e6, -1e6},
                                       (xs_vec3_t){1e6, 1e6, 1e6}) <= global * (1 + 1e-9));
        xs_density_field_free(f);
    }

    /* A field that is 0 everywhere: bounds are exactly 0, and no support box is claimed. */
    xs_density_t z = {.type = XS_DENSITY_NOISE,
                      .octaves = 2,
                      .frequency = 1,
                      .amplitude = 0.5,
                      .offset = -0.6,
                      .seed = 1};
    xs_density_field_t *f = make_field(&z);
    xs_vec3_t lo, hi;
    XS_CHECK(f && !xs_density_support(f, &lo, &hi));
    XS_CHECK(f && xs_density_max_in_box(f, (xs_vec3_t){-9, -9, -9}, (xs_vec3_t){9, 9, 9}) == 0);
    xs_density_field_free(f);
}

/* Nanoseconds per xs_density_eval along a path through [lo, hi]: the best of 20 rounds, so a
 * loaded machine (CI, shared boxes) shows the cost of the code rather than of the neighbours. */
static double eval_ns(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi, double *sink)
{
    enum { ROUNDS = 20, N = 50000 };
    double best = INFINITY;
    for (int r = 0; r < ROUNDS; r++) {
        double t0 = now_ns();
        for (uint64_t i = 0; i < N; i++) {
            xs_vec3_t p = {lo.x + (hi.x - lo.x) * (double)((i * 7919 + (uint64_t)r) % 1000) * 1e-3,
                           lo.y + (hi.y - lo.y) * (double)((i * 104729) % 997) * (1.0 / 997),
                           lo.z + (hi.z - lo.z) * (double)((i * 1299709) % 991) * (1.0 / 991)};
            *sink += xs_density_eval(f, p);
        }
        double ns = (now_ns() - t0) / N;
        best = ns < best ? ns : best;
    }
    return best;
}

static void test_speed(void)
{
    xs_blob_t blobs[8];
    for (int i = 0; i < 8; i++)
        blobs[i] = (xs_blob_t){{i * 0.5 - 2, 0, 0}, 0.7, 1.0};
    struct {
        const char *name;
        xs_density_t d;
    } cases[] = {
        {"constant", {.type = XS_DENSITY_CONSTANT, .value = 1}},
        {"height_exp", {.type = XS_DENSITY_HEIGHT_EXP, .base = 1, .falloff = 0.5}},
        {"noise, 1 octave",
         {.type = XS_DENSITY_NOISE,
          .octaves = 1,
          .frequency = 0.6,
          .amplitude = 1,
          .offset = 0.2,
          .seed = 7}},
        {"noise, 4 octaves",
         {.type = XS_DENSITY_NOISE,
          .octaves = 4,
          .frequency = 0.6,
          .amplitude = 1,
          .offset = 0.2,
          .seed = 7}},
        {"noise, 8 octaves",
         {.type = XS_DENSITY_NOISE,
          .octaves = 8,
          .frequency = 0.6,
          .amplitude = 1,
          .offset = 0.2,
          .seed = 7}},
        {"blobs, 8", {.type = XS_DENSITY_BLOBS, .blobs = blobs, .n_blobs = 8}},
    };
    double sink = 0;
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        xs_density_field_t *f = make_field(&cases[i].d);
        if (!f)
            continue;
        double ns = eval_ns(f, (xs_vec3_t){-5, -3, -4}, (xs_vec3_t){5, 3, 4}, &sink);
        fprintf(stderr, "  eval %-18s %7.1f ns\n", cases[i].name, ns);
#if defined(__OPTIMIZE__) && !defined(__SANITIZE_ADDRESS__)
        XS_CHECK(ns < 2000); /* a sanity ceiling only */
#endif
        xs_density_field_free(f);
    }
    fprintf(stderr, "  (checksum %.3f)\n", sink);
}

/* ---------------------------------------------------------------------------------------- */
/* Grids                                                                                     */

static char grid_dir[256];
static int grid_state; /* 0 not tried, 1 ready, -1 unavailable */
static const char *grid_skip_reason = "";

static const char *script_path(void)
{
    static char path[1024];
    const char *root = getenv("XS_SOURCE_ROOT");
    if (root && root[0]) {
        snprintf(path, sizeof path, "%s/tests/data/make_grids.sh", root);
        return path;
    }
    /* XS_TEST_DATA is <source>/tests/unit/data; the script lives in <source>/tests/data. */
    snprintf(path, sizeof path, "%s", XS_TEST_DATA);
    char *cut = strstr(path, "/unit/data");
    if (cut)
        snprintf(cut, sizeof path - (size_t)(cut - path), "/data/make_grids.sh");
    return path;
}

static bool grids_ready(void)
{
    if (grid_state != 0)
        return grid_state > 0;
    grid_state = -1;
    snprintf(grid_dir, sizeof grid_dir, "/tmp/xs-test-density-XXXXXX");
    if (!mkdtemp(grid_dir)) {
        grid_skip_reason = "cannot create a temporary folder";
        XS_CHECK(!"mkdtemp");
        return false;
    }
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "sh '%s' '%s'", script_path(), grid_dir);
    int rc = system(cmd);
    int status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    if (status == 77) {
        grid_skip_reason = "vdb_tool or nanovdb_convert missing (libopenvdb-tools, "
                           "libnanovdb-tools)";
        return false;
    }
    if (status != 0) {
        fprintf(stderr, "make_grids.sh failed (%d): %s\n", status, cmd);
        XS_CHECK_INT(status, 0);
        grid_skip_reason = "make_grids.sh failed";
        return false;
    }
    grid_state = 1;
    return true;
}

static void grids_cleanup(void)
{
    if (grid_dir[0] && strncmp(grid_dir, "/tmp/xs-test-density-", 21) == 0) {
        char cmd[512];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", grid_dir);
        if (system(cmd) != 0)
            fprintf(stderr, "could not remove %s\n", grid_dir);
    }
}

static const char *grid_file(const char *name)
{
    static char path[4][512];
    static int slot;
    slot = (slot + 1) % 4;
    snprintf(path[slot], sizeof path[slot], "%s/%s", grid_dir, name);
    return path[slot];
}

static xs_grid_t *load_grid(const char *name)
{
    xs_grid_t *g = NULL;
    xs_error_t err = {0};
    int rc = xs_grid_load(grid_file(name), &g, &err);
    if (rc != 0)
        fprintf(stderr, "load %s: %d %s\n", name, rc, err.message);
    XS_CHECK_INT(rc, 0);
    return g;
}

/* Density of a fog sphere (ls2fog: 1 deeper than the band, 0 outside): checks the core and the
 * outside at random directions. */
static void check_fog_sphere(const xs_grid_t *g, xs_vec3_t c, double core, double outside,
                             double far)
{
    int bad_core = 0, bad_out = 0;
    for (int i = 0; i < 3000; i++) {
        xs_vec3_t dir = {rng_range(-1, 1), rng_range(-1, 1), rng_range(-1, 1)};
        double l = sqrt(dir.x * dir.x + dir.y * dir.y + dir.z * dir.z);
        if (l < 1e-3 || l > 1)
            continue;
        double r_in = core * rng01(), r_out = outside + (far - outside) * rng01();
        xs_vec3_t pin = {c.x + dir.x / l * r_in, c.y + dir.y / l * r_in, c.z + dir.z / l * r_in};
        xs_vec3_t pout = {c.x + dir.x / l * r_out, c.y + dir.y / l * r_out,
                          c.z + dir.z / l * r_out};
        if (fabs(xs_grid_eval(g, pin) - 1.0) > 1e-6)
            bad_core++;
        if (xs_grid_eval(g, pout) != 0)
            bad_out++;
    }
    XS_CHECK_INT(bad_core, 0);
    XS_CHECK_INT(bad_out, 0);
}

static void test_grid_fog(void)
{
    if (!grids_ready())
        return;
    xs_grid_t *g = load_grid("sphere_fog.nvdb");
    if (!g)
        return;
    xs_grid_info_t in;
    xs_grid_get_info(g, &in);
    XS_CHECK_STR(in.name, "ls2fog_sphere");
    XS_CHECK(in.background == 0);
    XS_CHECK_NEAR(in.max_value, 1.0, 1e-6);
    XS_CHECK(in.has_positive);
    XS_CHECK_INT(in.active_voxels, 9200);
    XS_CHECK_NEAR(in.voxel_size.x, 2.0 / 26, 1e-3);

    /* Radius 1, band of 3 voxels (0.23) inside, and a point sees voxels up to a voxel
     * diagonal away (0.13): 1 below 1 - 0.23 - 0.13, 0 beyond 1 + 0.13. */
    check_fog_sphere(g, (xs_vec3_t){0.5, 0.25, -0.3}, 0.6, 1.15, 3.0);

    /* Trilinear on voxel centres: along an index axis between two voxel centres the value is
     * linear in the parameter, and at a voxel centre it is that voxel's value. */
    int nonlinear = 0;
    for (int i = 0; i < 2000; i++) {
        int ix = (int)(rng_u64() % 30) - 8, iy = (int)(rng_u64() % 30) - 11,
            iz = (int)(rng_u64() % 30) - 18;
        int axis = (int)(rng_u64() % 3);
        double e[3] = {axis == 0, axis == 1, axis == 2};
        double t = rng01();
        xs_vec3_t p0 = xs_grid_index_to_world(g, ix, iy, iz);
        xs_vec3_t p1 = xs_grid_index_to_world(g, ix + e[0], iy + e[1], iz + e[2]);
        xs_vec3_t pt = xs_grid_index_to_world(g, ix + t * e[0], iy + t * e[1], iz + t * e[2]);
        double v0 = xs_grid_eval(g, p0), v1 = xs_grid_eval(g, p1), vt = xs_grid_eval(g, pt);
        if (fabs(vt - (v0 + t * (v1 - v0))) > 1e-5)
            nonlinear++;
    }
    XS_CHECK_INT(nonlinear, 0);
    /* Across the middle of a cell the blend is bilinear, not linear: a diagonal is a
     * quadratic, so the midpoint of the diagonal is the mean of the 4 corners on that face. */
    int bad_face = 0;
    for (int i = 0; i < 2000; i++) {
        int ix = (int)(rng_u64() % 30) - 8, iy = (int)(rng_u64() % 30) - 11,
            iz = (int)(rng_u64() % 30) - 18;
        double c4 = xs_grid_eval(g, xs_grid_index_to_world(g, ix, iy, iz)) +
                    xs_grid_eval(g, xs_grid_index_to_world(g, ix + 1, iy, iz)) +
                    xs_grid_eval(g, xs_grid_index_to_world(g, ix, iy + 1, iz)) +
                    xs_grid_eval(g, xs_grid_index_to_world(g, ix + 1, iy + 1, iz));
        double mid = xs_grid_eval(g, xs_grid_index_to_world(g, ix + 0.5, iy + 0.5, iz));
        if (fabs(mid - c4 / 4) > 1e-5)
            bad_face++;
    }
    XS_CHECK_INT(bad_face, 0);

    /* Support: contains every positive sample, nothing positive outside. */
    xs_vec3_t lo, hi;
    XS_CHECK(xs_grid_support(g, &lo, &hi));
    XS_CHECK(lo.x < -0.45 && hi.x > 1.45 && lo.y < -0.7 && hi.y > 1.2 && lo.z < -1.25 &&
             hi.z > 0.65);
    XS_CHECK(lo.x > -1 && hi.x < 2 && lo.z > -2 && hi.z < 1.2);
    int outside = 0;
    for (int i = 0; i < 50000; i++) {
        xs_vec3_t p = rng_point((xs_vec3_t){-2, -2, -2.5}, (xs_vec3_t){3, 2.5, 2});
        bool in_box =
            p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z;
        if (!in_box && xs_grid_eval(g, p) != 0)
            outside++;
    }
    XS_CHECK_INT(outside, 0);

    /* Bounds: the whole grid is 1, far away 0, tight-ish in the core. */
    XS_CHECK_NEAR(xs_grid_max_in_box(g, (xs_vec3_t){-5, -5, -5}, (xs_vec3_t){5, 5, 5}), 1.0, 1e-6);
    XS_CHECK(xs_grid_max_in_box(g, (xs_vec3_t){10, 10, 10}, (xs_vec3_t){11, 11, 11}) == 0);
    XS_CHECK(xs_grid_max_in_box(g, (xs_vec3_t){-1e30, -1e30, -1e30},
                                (xs_vec3_t){1e30, 1e30, 1e30}) >= 1.0);
    XS_CHECK(xs_grid_max_in_box(g, (xs_vec3_t){-INFINITY, 0, 0}, (xs_vec3_t){0, 0, 0}) >= 1.0);
    xs_grid_free(g);
}

static void test_grid_bounds(void)
{
    if (!grids_ready())
        return;
    const char *names[] = {"sphere_fog.nvdb", "rotated_fog.nvdb", "sphere_ls.nvdb"};
    for (int k = 0; k < 3; k++) {
        xs_density_t d = {.type = XS_DENSITY_GRID,
                          .file = (char *)grid_file(names[k]),
                          .scale = k == 1 ? 2.5 : 1.0};
        xs_density_field_t *f = make_field(&d);
        if (!f)
            continue;
        char what[64];
        snprintf(what, sizeof what, "grid %s", names[k]);
        /* Boxes around each grid's own world box. */
        xs_vec3_t c = k == 0   ? (xs_vec3_t){0.5, 0.25, -0.3}
                      : k == 1 ? (xs_vec3_t){1.5, 2.1, 2.8}
                               : (xs_vec3_t){0, 0, 0};
        XS_CHECK_INT(check_conservative_at(what, f, 800, 300, c, 1.8, 1.0), 0);
        XS_CHECK_INT(check_conservative_at(what, f, 800, 100, c, 1.5, 0.05), 0);
        XS_CHECK_INT(check_conservative_at(what, f, 50, 2000, c, 3.0, 6.0), 0);
        xs_density_field_free(f);
    }
    /* Bounds near the surface are tighter than the global max somewhere (the query uses the
     * tree, not just the global max). */
    xs_grid_t *g = load_grid("sphere_fog.nvdb");
    if (g) {
        int below = 0;
        for (int i = 0; i < 200; i++) {
            xs_vec3_t lo, hi;
            random_box(1.5, 0.1, &lo, &hi);
            below += xs_grid_max_in_box(g, lo, hi) < 0.5;
        }
        XS_CHECK(below > 50);
        xs_grid_free(g);
    }
}

static void test_grid_transforms(void)
{
    if (!grids_ready())
        return;
    /* Scaled by 2 and moved by (3, 1, -2): radius 2, voxel 0.4 (diagonal 0.69), band 1.2. */
    xs_grid_t *g = load_grid("moved_fog.nvdb");
    if (g) {
        check_fog_sphere(g, (xs_vec3_t){3, 1, -2}, 0.1, 2.7, 6);
        xs_grid_free(g);
    }

    /* Rotated: the map must agree with NanoVDB's own convention, which the recorded world
     * bbox shows (it is the AABB of the mapped corners of [root bbox min, max + 1]). */
    g = load_grid("rotated_fog.nvdb");
    if (g) {
        xs_grid_info_t in;
        xs_grid_get_info(g, &in);
        xs_vec3_t lo = {INFINITY, INFINITY, INFINITY}, hi = {-INFINITY, -INFINITY, -INFINITY};
        for (int c = 0; c < 8; c++) {
            xs_vec3_t p = xs_grid_index_to_world(g, (c & 1) ? in.root_hi[0] + 1 : in.root_lo[0],
                                                 (c & 2) ? in.root_hi[1] + 1 : in.root_lo[1],
                                                 (c & 4) ? in.root_hi[2] + 1 : in.root_lo[2]);
            lo = (xs_vec3_t){fmin(lo.x, p.x), fmin(lo.y, p.y), fmin(lo.z, p.z)};
            hi = (xs_vec3_t){fmax(hi.x, p.x), fmax(hi.y, p.y), fmax(hi.z, p.z)};
        }
        XS_CHECK_NEAR(lo.x, in.world_lo.x, 1e-9);
        XS_CHECK_NEAR(lo.y, in.world_lo.y, 1e-9);
        XS_CHECK_NEAR(lo.z, in.world_lo.z, 1e-9);
        XS_CHECK_NEAR(hi.x, in.world_hi.x, 1e-9);
        XS_CHECK_NEAR(hi.y, in.world_hi.y, 1e-9);
        XS_CHECK_NEAR(hi.z, in.world_hi.z, 1e-9);
        /* The sphere was centred at world (0.5, 0, 0) = index (4.5, 0, 0) before the move.
         * Radius 1, voxel 1/9 (diagonal 0.19), band 1/3. */
        xs_vec3_t c = xs_grid_index_to_world(g, 4.5, 0, 0);
        check_fog_sphere(g, c, 0.45, 1.2, 3);
        xs_grid_free(g);
    }
}

static void test_grid_level_set(void)
{
    if (!grids_ready())
        return;
    xs_grid_t *g = load_grid("sphere_ls.nvdb");
    if (!g)
        return;
    xs_grid_info_t in;
    xs_grid_get_info(g, &in);
    /* Background: 3 voxels of 0.2 outside the surface. */
    XS_CHECK_NEAR(in.background, 0.6, 1e-5);
    xs_vec3_t lo, hi;
    XS_CHECK(!xs_grid_support(g, &lo, &hi));
    XS_CHECK(xs_grid_eval(g, (xs_vec3_t){0, 0, 0}) == 0); /* negative inside: clamped */
    XS_CHECK_NEAR(xs_grid_eval(g, (xs_vec3_t){50, 0, 0}), 0.6, 1e-5);
    XS_CHECK_NEAR(xs_grid_eval(g, (xs_vec3_t){1e15, -3e14, 0}), 0.6, 1e-5);
    XS_CHECK(xs_grid_eval(g, (xs_vec3_t){NAN, 0, 0}) >= 0);
    XS_CHECK(xs_grid_max_in_box(g, (xs_vec3_t){40, 40, 40}, (xs_vec3_t){41, 41, 41}) >=
             in.background);
    /* Near the surface, r = 1.1: sdf ~ 0.1. */
    XS_CHECK_NEAR(xs_grid_eval(g, (xs_vec3_t){1.1, 0, 0}), 0.1, 0.03);
    xs_grid_free(g);
}

static void test_grid_errors(void)
{
    if (!grids_ready())
        return;
    struct {
        const char *file;
        int code;
        const char *needle;
    } cases[] = {
        {"sphere_zip.nvdb", XS_EUNSUPPORTED, "ZIP"},
        {"sphere_fp16.nvdb", XS_EBAD_FILE, "float"},
        {"gradient_vec3.nvdb", XS_EBAD_FILE, "float"},
        {"does_not_exist.nvdb", XS_EBAD_FILE, "cannot open"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const char *path = grid_file(cases[i].file);
        xs_grid_t *g = (xs_grid_t *)&cases[i];
        xs_error_t err = {0};
        XS_CHECK_INT(xs_grid_load(path, &g, &err), cases[i].code);
        XS_CHECK(g == NULL);
        XS_CHECK_CONTAINS(err.message, path);
        XS_CHECK_CONTAINS(err.message, cases[i].needle);
        /* The same through the density API. */
        xs_density_t d = {.type = XS_DENSITY_GRID, .file = (char *)path, .scale = 1};
        xs_density_field_t *f = NULL;
        xs_error_t err2 = {0};
        XS_CHECK_INT(xs_density_field_new(&d, &f, &err2), cases[i].code);
        XS_CHECK(f == NULL);
        XS_CHECK_CONTAINS(err2.message, path);
    }

    /* A folder, an empty file, a text file, an oversized (sparse) file. */
    xs_grid_t *g = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_grid_load(grid_dir, &g, &err), XS_EBAD_FILE);
    const char *empty = grid_file("empty.nvdb");
    int fd = open(empty, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    XS_CHECK(fd >= 0);
    if (fd >= 0)
        close(fd);
    err = (xs_error_t){0};
    XS_CHECK_INT(xs_grid_load(empty, &g, &err), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, empty);
    const char *text = grid_file("text.nvdb");
    FILE *fp = fopen(text, "w");
    if (fp) {
        fputs("this is not a grid, but it is long enough to hold a header or two\n", fp);
        fclose(fp);
    }
    err = (xs_error_t){0};
    XS_CHECK_INT(xs_grid_load(text, &g, &err), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "magic");
    const char *huge = grid_file("huge.nvdb");
    fd = open(huge, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
        XS_CHECK(ftruncate(fd, (off_t)XS_GRID_MAX_FILE_BYTES + 1) == 0);
        close(fd);
        err = (xs_error_t){0};
        XS_CHECK_INT(xs_grid_load(huge, &g, &err), XS_ETOO_LARGE);
        XS_CHECK_CONTAINS(err.message, huge);
        unlink(huge);
    }

    /* Several grids in one file: the first float grid is used. */
    xs_grid_t *multi = load_grid("multi.nvdb"), *single = load_grid("sphere_fog.nvdb");
    if (multi && single) {
        int differ = 0;
        for (int i = 0; i < 2000; i++) {
            xs_vec3_t p = rng_point((xs_vec3_t){-1, -1, -1.5}, (xs_vec3_t){2, 1.5, 1});
            differ += xs_grid_eval(multi, p) != xs_grid_eval(single, p);
        }
        XS_CHECK_INT(differ, 0);
    }
    xs_grid_free(multi);
    xs_grid_free(single);
}

/* Reads a whole file into memory. */
static uint8_t *slurp(const char *path, size_t *len)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return NULL;
    fseek(fp, 0, SEEK_END);
    long n = ftell(fp);
    fseek(fp, 0, SEEK_SET);
    uint8_t *b = malloc((size_t)n);
    if (b && fread(b, 1, (size_t)n, fp) != (size_t)n) {
        free(b);
        b = NULL;
    }
    fclose(fp);
    *len = (size_t)n;
    return b;
}

/* A small in-test fuzzer: truncations and random corruptions of a real file must fail cleanly
 * or give a grid whose values are finite, >= 0 and within its own bounds (ASan builds catch any
 * read outside the buffer). */
static void test_grid_corrupt(void)
{
    if (!grids_ready())
        return;
    size_t len = 0;
    uint8_t *orig = slurp(grid_file("moved_fog.nvdb"), &len);
    XS_CHECK(orig != NULL);
    if (!orig)
        return;
    xs_grid_t *g = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_grid_parse(orig, len, "moved_fog", &g, &err), 0);
    xs_grid_free(g);

    /* Truncations at every interesting boundary and at random places. */
    size_t cuts[] = {0, 1, 15, 16, 100, 191, 192, 200, 800, 1000, 5000, len / 2, len - 1};
    for (size_t i = 0; i < sizeof cuts / sizeof cuts[0]; i++) {
        g = NULL;
        err = (xs_error_t){0};
        XS_CHECK_INT(xs_grid_parse(orig, cuts[i], "cut", &g, &err), XS_EBAD_FILE);
        XS_CHECK(g == NULL);
        XS_CHECK_CONTAINS(err.message, "cut");
    }

    /* Random corruption aimed at the structure: the file and grid headers, the tree header
     * (node offsets and counts), the root and its tiles (keys, child offsets), the first upper
     * node's child mask and table, and anywhere at all. Offsets come from the file itself. */
    uint8_t *buf = malloc(len);
    uint64_t name_size = 0, tree = 0, root = 0, upper = 0;
    memcpy(&name_size, orig + 16 + 136, 4);
    uint64_t grid = 16 + 176 + name_size;
    tree = grid + 672;
    memcpy(&root, orig + tree + 24, 8);
    root += tree;
    memcpy(&upper, orig + tree + 16, 8);
    upper += tree;
    XS_CHECK(root < len && upper < len);
    int accepted = 0, rejected = 0, bad_values = 0;
    for (int it = 0; it < 400; it++) {
        memcpy(buf, orig, len);
        int flips = 1 + (int)(rng_u64() % 6);
        for (int k = 0; k < flips; k++) {
            size_t at;
            switch (rng_u64() % 6) {
            case 0:
                at = rng_u64() % (tree + 64);
                break; /* headers, tree */
            case 1:
                at = tree + rng_u64() % 64;
                break; /* tree header */
            case 2:
                at = root + rng_u64() % (64 + 32 * 8);
                break; /* root and tiles */
            case 3:
                at = upper + 4128 + rng_u64() % 4096;
                break; /* upper child mask */
            case 4:
                at = upper + 8256 + rng_u64() % 262144;
                break; /* upper table */
            default:
                at = rng_u64() % len;
                break;
            }
            if (at >= len)
                at = len - 1;
            if (rng_u64() & 1)
                buf[at] ^= (uint8_t)(1u << (rng_u64() % 8));
            else
                buf[at] = (uint8_t)rng_u64();
        }
        g = NULL;
        err = (xs_error_t){0};
        int rc = xs_grid_parse(buf, len, "fuzz", &g, &err);
        if (rc != 0) {
            rejected++;
            XS_CHECK(g == NULL);
            XS_CHECK(rc == XS_EBAD_FILE || rc == XS_EUNSUPPORTED);
            continue;
        }
        accepted++;
        for (int s = 0; s < 200; s++) {
            xs_vec3_t lo, hi;
            random_box(6, 4, &lo, &hi);
            lo = (xs_vec3_t){lo.x + 3, lo.y + 1, lo.z - 2};
            hi = (xs_vec3_t){hi.x + 3, hi.y + 1, hi.z - 2};
            double bound = xs_grid_max_in_box(g, lo, hi);
            for (int q = 0; q < 10; q++) {
                double v = xs_grid_eval(g, box_sample(lo, hi, q));
                if (!(v >= 0 && isfinite(v) && v <= bound))
                    bad_values++;
            }
        }
        xs_vec3_t slo, shi;
        (void)xs_grid_support(g, &slo, &shi);
        xs_grid_free(g);
    }
    fprintf(stderr, "  corrupted grids: %d accepted, %d rejected\n", accepted, rejected);
    XS_CHECK_INT(bad_values, 0);
    XS_CHECK(rejected > 0);
    free(buf);
    free(orig);
}

static void test_grid_speed(void)
{
    if (!grids_ready())
        return;
    xs_density_t d = {
        .type = XS_DENSITY_GRID, .file = (char *)grid_file("sphere_fog.nvdb"), .scale = 1};
    xs_density_field_t *f = make_field(&d);
    if (!f)
        return;
    double sink = 0;
    double ns = eval_ns(f, (xs_vec3_t){-0.5, -0.7, -1.3}, (xs_vec3_t){1.5, 1.3, 0.7}, &sink);
    fprintf(stderr, "  eval %-18s %7.1f ns\n", "grid (trilinear)", ns);
    const double sizes[] = {0.06, 0.3, 3.0};
    for (int k = 0; k < 3; k++) {
        double best = INFINITY;
        for (int r = 0; r < 10; r++) {
            double t0 = now_ns();
            for (int i = 0; i < 1000; i++) {
                xs_vec3_t lo = {(i % 100) * 0.02 - 0.5, (i % 77) * 0.025 - 0.7,
                                (i % 53) * 0.04 - 1.3};
                xs_vec3_t hi = {lo.x + sizes[k], lo.y + sizes[k], lo.z + sizes[k]};
                sink += xs_density_max_in_box(f, lo, hi);
            }
            double t = (now_ns() - t0) / 1000;
            best = t < best ? t : best;
        }
        fprintf(stderr, "  grid max_in_box, box %.2f (%.0f voxels across): %.0f ns\n", sizes[k],
                sizes[k] * 13, best);
    }
    fprintf(stderr, "  (checksum %.3f)\n", sink);
    xs_density_field_free(f);
}

int main(void)
{
    XS_RUN(test_constant);
    XS_RUN(test_height_exp);
    XS_RUN(test_linear);
    XS_RUN(test_blobs);
    XS_RUN(test_unbounded_boxes);
    XS_RUN(test_invalid);
    XS_RUN(test_noise_reference);
    XS_RUN(test_noise_values);
    XS_RUN(test_noise_bounds);
    XS_RUN(test_speed);
    XS_RUN(test_grid_fog);
    XS_RUN(test_grid_bounds);
    XS_RUN(test_grid_transforms);
    XS_RUN(test_grid_level_set);
    XS_RUN(test_grid_errors);
    XS_RUN(test_grid_corrupt);
    XS_RUN(test_grid_speed);
    grids_cleanup();
    int rc = xs_test_finish();
    if (rc == 0 && grid_state < 0) {
        fprintf(stderr, "SKIP: grid tests: %s\n", grid_skip_reason);
        return 77;
    }
    return rc;
}
