/*
 * Density fields of SCENE.md: point evaluation for the render loop and conservative box bounds
 * for the majorant grid. See density.h for the contract.
 *
 * Each bound is built from the same IEEE operations as the evaluation, applied to the point of
 * the box that maximises the field (the corner for linear and height_exp, the closest point
 * for each blob, the vertices of the pieces per lattice cell for each noise octave, the voxels
 * for grids). Because IEEE rounding is monotone, "this point maximises the exact expression"
 * carries over to "its rounded value is >= every rounded point value", so the bounds are
 * conservative bit for bit rather than up to an epsilon; the constant, linear and height_exp
 * bounds are even exact, and so is each noise octave's. Noise and grids add a ~1e-12 margin
 * for their interpolation rounding (noise.c, grid.c). Sums of per-term maxima (octaves, blobs)
 * are then narrowed by splitting the box (tight_max below).
 *
 * Blobs are truncated at 4 radii (the tail there is e^-16 ~ 1e-7 of the peak), which is what
 * gives them the finite support density.h promises; eval and bound truncate identically.
 */
#include "worker/density.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>

#include "worker/grid.h"
#include "worker/noise.h"
#include "worker/workmeter.h"

/* exp() argument cap for height_exp, so fog that grows with height stays finite. */
#define HEIGHT_EXP_MAX_EXPONENT 700.0

/* Blobs contribute only where |x - c|^2 / r^2 < this (4 radii). */
#define BLOB_CUTOFF_Q 16.0

typedef struct blob {
    double cx, cy, cz;
    double inv_r2;
    double density;
    double radius;
} blob_t;

struct xs_density_field {
    xs_density_type_t type;
    double value;                 /* constant */
    double base, neg_falloff, y0; /* height_exp: base * exp(neg_falloff * (y - y0)) */
    double offset;                /* linear, noise */
    xs_vec3_t gradient;           /* linear */
    double amplitude;             /* noise */
    xs_fbm_t fbm;                 /* noise */
    blob_t *blobs;                /* blobs */
    size_t n_blobs;
    xs_grid_t *grid;    /* grid */
    double scale;       /* grid */
    double scale_tight; /* > 0: bounds are refined by splitting, to within a fraction of this */
    uint64_t cost_q;    /* xs_density_eval_cost_ns in quarter ns, for the work meter */
};

/* ---------------------------------------------------------------------------------------- */
/* Construction                                                                              */

static int bad(xs_error_t *err, const char *field, const char *what)
{
    return xs_error_set(err, XS_EINVALID_FIELD, field, "%s", what);
}

static bool finite3(xs_vec3_t v)
{
    return isfinite(v.x) && isfinite(v.y) && isfinite(v.z);
}

/* The scene parser validates all of this already; the field checks again because a bad value
 * here would make bounds wrong silently, and user input must never reach an assert. */
static int check_desc(const xs_density_t *d, xs_error_t *err)
{
    switch (d->type) {
    case XS_DENSITY_CONSTANT:
        if (!(isfinite(d->value) && d->value >= 0))
            return bad(err, "density.value", "must be finite and >= 0");
        return 0;
    case XS_DENSITY_HEIGHT_EXP:
        if (!(isfinite(d->base) && d->base >= 0))
            return bad(err, "density.base", "must be finite and >= 0");
        if (!isfinite(d->falloff))
            return bad(err, "density.falloff", "must be finite");
        if (!isfinite(d->y0))
            return bad(err, "density.y0", "must be finite");
        return 0;
    case XS_DENSITY_LINEAR:
        if (!isfinite(d->offset))
            return bad(err, "density.offset", "must be finite");
        if (!finite3(d->gradient))
            return bad(err, "density.gradient", "must be finite");
        return 0;
    case XS_DENSITY_NOISE:
        if (d->octaves < 1 || d->octaves > XS_SCENE_MAX_OCTAVES || d->octaves > XS_FBM_MAX_OCTAVES)
            return xs_error_set(err, XS_EINVALID_FIELD, "density.octaves", "must be 1..%d",
                                XS_SCENE_MAX_OCTAVES);
        if (!(isfinite(d->frequency) && d->frequency > 0))
            return bad(err, "density.frequency", "must be finite and > 0");
        if (!isfinite(d->amplitude))
            return bad(err, "density.amplitude", "must be finite");
        if (!isfinite(d->offset))
            return bad(err, "density.offset", "must be finite");
        return 0;
    case XS_DENSITY_BLOBS:
        if (d->n_blobs > 0 && !d->blobs)
            return bad(err, "density.blobs", "missing");
        for (size_t i = 0; i < d->n_blobs; i++) {
            const xs_blob_t *b = &d->blobs[i];
            if (!finite3(b->center))
                return xs_error_set(err, XS_EINVALID_FIELD, "density.blobs",
                                    "[%zu].center: "
                                    "must be finite",
                                    i);
            if (!(isfinite(b->radius) && b->radius > 0 && isfinite(1.0 / (b->radius * b->radius))))
                return xs_error_set(err, XS_EINVALID_FIELD, "density.blobs",
                                    "[%zu].radius: must be finite and > 0", i);
            if (!(isfinite(b->density) && b->density >= 0))
                return xs_error_set(err, XS_EINVALID_FIELD, "density.blobs",
                                    "[%zu].density: must be finite and >= 0", i);
        }
        return 0;
    case XS_DENSITY_GRID:
        if (!d->file || !d->file[0])
            return bad(err, "density.file", "missing");
        if (!(isfinite(d->scale) && d->scale >= 0))
            return bad(err, "density.scale", "must be finite and >= 0");
        return 0;
    }
    return bad(err, "density.type", "unknown density type");
}

int xs_density_field_new(const xs_density_t *desc, xs_density_field_t **out, xs_error_t *err)
{
    *out = NULL;
    int rc = check_desc(desc, err);
    if (rc < 0)
        return rc;
    xs_density_field_t *f = calloc(1, sizeof *f);
    if (!f)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    f->type = desc->type;
    switch (desc->type) {
    case XS_DENSITY_CONSTANT:
        f->value = desc->value;
        break;
    case XS_DENSITY_HEIGHT_EXP:
        f->base = desc->base;
        f->neg_falloff = -desc->falloff;
        f->y0 = desc->y0;
        break;
    case XS_DENSITY_LINEAR:
        f->offset = desc->offset;
        f->gradient = desc->gradient;
        break;
    case XS_DENSITY_NOISE:
        f->offset = desc->offset;
        f->amplitude = desc->amplitude;
        xs_fbm_init(&f->fbm, desc->octaves, desc->frequency, desc->seed);
        /* One octave's bound is exact already. */
        f->scale_tight = desc->octaves > 1 ? fabs(desc->amplitude) : 0;
        break;
    case XS_DENSITY_BLOBS:
        if (desc->n_blobs > 0) {
            f->blobs = malloc(desc->n_blobs * sizeof *f->blobs);
            if (!f->blobs) {
                free(f);
                return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
            }
        }
        for (size_t i = 0; i < desc->n_blobs; i++) {
            const xs_blob_t *b = &desc->blobs[i];
            if (b->density == 0)
                continue; /* contributes nothing, not even to the support */
            f->blobs[f->n_blobs++] =
                (blob_t){b->center.x, b->center.y, b->center.z, 1.0 / (b->radius * b->radius),
                         b->density,  b->radius};
            f->scale_tight = fmax(f->scale_tight, b->density);
        }
        if (f->n_blobs < 2)
            f->scale_tight = 0; /* one blob's bound is exact already */
        break;
    case XS_DENSITY_GRID:
        f->scale = desc->scale;
        rc = xs_grid_load(desc->file, &f->grid, err);
        if (rc < 0) {
            free(f);
            return rc;
        }
        break;
    }
    f->cost_q = (uint64_t)llround(4.0 * xs_density_eval_cost_ns(f));
    *out = f;
    return 0;
}

void xs_density_field_free(xs_density_field_t *f)
{
    if (!f)
        return;
    xs_grid_free(f->grid);
    free(f->blobs);
    free(f);
}

/* ---------------------------------------------------------------------------------------- */
/* Evaluation (hot path)                                                                     */

/* Comparisons, not fmin: fmin is a library call unless math is compiled finite-only. */
static inline double height_exp_at(const xs_density_field_t *f, double y)
{
    double e = f->neg_falloff * (y - f->y0);
    double v = f->base * exp(e < HEIGHT_EXP_MAX_EXPONENT ? e : HEIGHT_EXP_MAX_EXPONENT);
    return v < DBL_MAX ? v : DBL_MAX;
}

static inline double linear_at(const xs_density_field_t *f, double x, double y, double z)
{
    double v = f->offset + f->gradient.x * x + f->gradient.y * y + f->gradient.z * z;
    return v > 0 ? v : 0;
}

static inline double noise_from_fbm(const xs_density_field_t *f, double fbm)
{
    double v = f->offset + f->amplitude * fbm;
    return v > 0 ? v : 0;
}

/* One blob's contribution at offset (dx, dy, dz) from its centre. Eval passes the point's
 * offset, the bound the closest box point's: componentwise no larger, so q is no larger. */
static inline double blob_term(const blob_t *b, double dx, double dy, double dz)
{
    double q = (dx * dx + dy * dy + dz * dz) * b->inv_r2;
    return q < BLOB_CUTOFF_Q ? b->density * exp(-q) : 0.0;
}

static double blobs_at(const xs_density_field_t *f, xs_vec3_t p)
{
    double sum = 0;
    for (size_t i = 0; i < f->n_blobs; i++) {
        const blob_t *b = &f->blobs[i];
        sum += blob_term(b, p.x - b->cx, p.y - b->cy, p.z - b->cz);
    }
    return sum;
}

double xs_density_eval(const xs_density_field_t *f, xs_vec3_t p)
{
    xs_work_t *wk = xs_work_here();
    wk->density++;
    wk->density_q += f->cost_q;
    switch (f->type) {
    case XS_DENSITY_CONSTANT:
        return f->value;
    case XS_DENSITY_HEIGHT_EXP:
        return height_exp_at(f, p.y);
    case XS_DENSITY_LINEAR:
        return linear_at(f, p.x, p.y, p.z);
    case XS_DENSITY_NOISE:
        return noise_from_fbm(f, xs_fbm_eval(&f->fbm, p));
    case XS_DENSITY_BLOBS:
        return blobs_at(f, p);
    case XS_DENSITY_GRID:
        return f->scale * xs_grid_eval(f->grid, p);
    }
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
/* Bounds                                                                                    */

/* Signed distance component from c to the closest point of [lo, hi]. */
static inline double closest_delta(double c, double lo, double hi)
{
    return fmin(fmax(c, lo), hi) - c;
}

/* Bound over [a, b] (a <= b componentwise) from the field's own structure, before splitting. */
static double raw_max(const xs_density_field_t *f, xs_vec3_t a, xs_vec3_t b)
{
    switch (f->type) {
    case XS_DENSITY_CONSTANT:
        return f->value;
    case XS_DENSITY_HEIGHT_EXP:
        /* Monotone in y: the max is at the bottom for falloff > 0, else at the top. Without
         * falloff the field is constant (and 0 * -inf must not turn an unbounded box into NaN). */
        if (f->neg_falloff == 0)
            return height_exp_at(f, f->y0);
        return height_exp_at(f, f->neg_falloff < 0 ? a.y : b.y);
    case XS_DENSITY_LINEAR: {
        /* Linear: the max is at the corner picked by the gradient's signs; the same sum in the
         * same order as linear_at, with 0 for a zero component (boxes may be unbounded). */
        const xs_vec3_t g = f->gradient;
        double tx = g.x > 0 ? g.x * b.x : g.x < 0 ? g.x * a.x : 0;
        double ty = g.y > 0 ? g.y * b.y : g.y < 0 ? g.y * a.y : 0;
        double tz = g.z > 0 ? g.z * b.z : g.z < 0 ? g.z * a.z : 0;
        double v = f->offset + tx + ty + tz;
        return v > 0 ? v : 0;
    }
    case XS_DENSITY_NOISE:
        /* offset + amplitude * fbm is increasing in fbm for amplitude >= 0, else decreasing. */
        return noise_from_fbm(f, xs_fbm_bound(&f->fbm, a, b, f->amplitude >= 0));
    case XS_DENSITY_BLOBS: {
        double sum = 0;
        for (size_t i = 0; i < f->n_blobs; i++) {
            const blob_t *bl = &f->blobs[i];
            sum += blob_term(bl, closest_delta(bl->cx, a.x, b.x), closest_delta(bl->cy, a.y, b.y),
                             closest_delta(bl->cz, a.z, b.z));
        }
        return sum;
    }
    case XS_DENSITY_GRID:
        return f->scale * xs_grid_max_in_box(f->grid, a, b);
    }
    return 0;
}

/* Signed distance component from c to the farthest point of [lo, hi]. */
static inline double farthest_delta(double c, double lo, double hi)
{
    return c - lo > hi - c ? lo - c : hi - c;
}

double xs_density_min_in_box(const xs_density_field_t *f, xs_vec3_t a, xs_vec3_t b)
{
    switch (f->type) {
    case XS_DENSITY_CONSTANT:
        return f->value;
    case XS_DENSITY_HEIGHT_EXP:
        /* The other end of raw_max's: the top for falloff > 0, the bottom for < 0. */
        if (f->neg_falloff == 0)
            return height_exp_at(f, f->y0);
        return height_exp_at(f, f->neg_falloff < 0 ? b.y : a.y);
    case XS_DENSITY_LINEAR: {
        const xs_vec3_t g = f->gradient;
        double tx = g.x > 0 ? g.x * a.x : g.x < 0 ? g.x * b.x : 0;
        double ty = g.y > 0 ? g.y * a.y : g.y < 0 ? g.y * b.y : 0;
        double tz = g.z > 0 ? g.z * a.z : g.z < 0 ? g.z * b.z : 0;
        double v = f->offset + tx + ty + tz;
        return v > 0 && isfinite(v) ? v : 0;
    }
    case XS_DENSITY_NOISE:
        return noise_from_fbm(f, xs_fbm_bound(&f->fbm, a, b, f->amplitude < 0));
    case XS_DENSITY_BLOBS: {
        /* Each blob falls off with distance: its least value is at the farthest box point. */
        double sum = 0;
        for (size_t i = 0; i < f->n_blobs; i++) {
            const blob_t *bl = &f->blobs[i];
            sum += blob_term(bl, farthest_delta(bl->cx, a.x, b.x), farthest_delta(bl->cy, a.y, b.y),
                             farthest_delta(bl->cz, a.z, b.z));
        }
        return isfinite(sum) ? sum : 0;
    }
    case XS_DENSITY_GRID:
        return 0; /* voxels may be empty anywhere: no cheap lower bound */
    }
    return 0;
}

bool xs_density_has_line_integral(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi)
{
    if (f->type == XS_DENSITY_HEIGHT_EXP) {
        /* Below the evaluation's exponent clamp everywhere in the box (with a margin for
         * points that rounding puts a hair outside it). */
        double e0 = f->neg_falloff * (lo.y - f->y0), e1 = f->neg_falloff * (hi.y - f->y0);
        return fmax(e0, e1) < HEIGHT_EXP_MAX_EXPONENT - 10.0;
    }
    return f->type == XS_DENSITY_CONSTANT || f->type == XS_DENSITY_LINEAR;
}

bool xs_density_line_integral(const xs_density_field_t *f, xs_vec3_t o, xs_vec3_t d, double t0,
                              double t1, double *out)
{
    double len = t1 - t0;
    *out = 0;
    if (!(len > 0))
        return true;
    switch (f->type) {
    case XS_DENSITY_CONSTANT:
        *out = f->value * len;
        return true;
    case XS_DENSITY_HEIGHT_EXP: {
        /* base e^(e0 + k (t - t0)) over [t0, t1], with e0 the exponent at t0 and k its slope:
         * base e^e0 (e^(k len) - 1) / k, through expm1 so that a level ray (k -> 0) stays
         * exact. Only where the evaluation's exponent clamp is not reached on the segment. */
        double e0 = f->neg_falloff * (o.y + t0 * d.y - f->y0);
        double e1 = f->neg_falloff * (o.y + t1 * d.y - f->y0);
        if (!(fmax(e0, e1) < HEIGHT_EXP_MAX_EXPONENT))
            return false;
        double k = f->neg_falloff * d.y;
        double v = f->base * exp(e0);
        *out = k == 0 ? v * len : v * (expm1(k * len) / k);
        return isfinite(*out);
    }
    case XS_DENSITY_LINEAR: {
        /* max(0, A + B t): the part of the segment where it is positive, by the trapezoid. */
        double A = f->offset + f->gradient.x * o.x + f->gradient.y * o.y + f->gradient.z * o.z;
        double B = f->gradient.x * d.x + f->gradient.y * d.y + f->gradient.z * d.z;
        double a = t0, b = t1;
        if (B != 0) {
            double tz = -A / B;
            if (B > 0 && tz > a)
                a = fmin(tz, b);
            if (B < 0 && tz < b)
                b = fmax(tz, a);
        } else if (!(A > 0)) {
            return true;
        }
        if (b > a)
            *out = fmax(0.0, 0.5 * ((A + B * a) + (A + B * b)) * (b - a));
        return isfinite(*out);
    }
    default:
        return false;
    }
}

/*
 * Splitting: the noise bound is the sum of each octave's exact maximum and the blob bound the
 * sum of each blob's, and a sum of maxima exceeds the maximum of the sum where the terms peak
 * in different places. Both gaps shrink with the box, so the box is refined by branch and
 * bound: keep a set of sub-boxes that covers it, each with its raw bound; split the one with
 * the largest bound in two across its longest side; stop when that largest bound is within
 * TIGHT_TOL * scale of the largest density actually found (at the sub-boxes' centres), or when
 * TIGHT_MAX_BOUNDS raw bounds have been spent. The answer is the largest bound in the set.
 *
 * Why this is conservative whenever it stops: the sub-boxes are closed and cover the box (a
 * split at any m in [lo, hi] gives [lo, m] and [m, hi], whose union is [lo, hi] exactly), and
 * each raw bound is conservative over its sub-box, so every point of the box lies in some
 * sub-box whose bound is at least its density; the largest bound is therefore at least the
 * density everywhere. The centre values only decide when to stop, never the answer.
 *
 * And why it is tight: the answer is at most (a value attained in the box) + TIGHT_TOL * scale,
 * unless the budget ran out first (then it is still no larger than the raw bound).
 */
#define TIGHT_MAX_BOUNDS XS_DENSITY_BOUND_FULL /* raw bounds per query, at most (the first too) */
#define TIGHT_TOL 0.02     /* of the field's scale: |amplitude|, or the largest blob density */
#define TIGHT_MAX_BLOBS 64 /* more blobs near a box than this: the raw bound only */

typedef struct tight_box {
    xs_vec3_t a, b;
    double u;
} tight_box_t;

static double axis_of(xs_vec3_t v, int k)
{
    return k == 0 ? v.x : k == 1 ? v.y : v.z;
}

static void set_axis(xs_vec3_t *v, int k, double x)
{
    if (k == 0)
        v->x = x;
    else if (k == 1)
        v->y = x;
    else
        v->z = x;
}

/* What splitting evaluates: the field, and for blobs only those that reach the box (the
 * others are 0 everywhere in it, so leaving them out of sums changes no bit: x + 0 == x). */
typedef struct tight_ctx {
    const xs_density_field_t *f;
    int n_blobs;
    const blob_t *blobs[TIGHT_MAX_BLOBS];
} tight_ctx_t;

static double ctx_max(const tight_ctx_t *t, xs_vec3_t a, xs_vec3_t b)
{
    if (t->f->type != XS_DENSITY_BLOBS)
        return raw_max(t->f, a, b);
    double sum = 0;
    for (int i = 0; i < t->n_blobs; i++) {
        const blob_t *bl = t->blobs[i];
        sum += blob_term(bl, closest_delta(bl->cx, a.x, b.x), closest_delta(bl->cy, a.y, b.y),
                         closest_delta(bl->cz, a.z, b.z));
    }
    return sum;
}

static double ctx_eval(const tight_ctx_t *t, xs_vec3_t p)
{
    if (t->f->type != XS_DENSITY_BLOBS)
        return xs_density_eval(t->f, p);
    double sum = 0;
    for (int i = 0; i < t->n_blobs; i++) {
        const blob_t *bl = t->blobs[i];
        sum += blob_term(bl, p.x - bl->cx, p.y - bl->cy, p.z - bl->cz);
    }
    return sum;
}

static xs_vec3_t centre(xs_vec3_t a, xs_vec3_t b)
{
    return (xs_vec3_t){a.x + 0.5 * (b.x - a.x), a.y + 0.5 * (b.y - a.y), a.z + 0.5 * (b.z - a.z)};
}

static double tight_max(const xs_density_field_t *f, xs_vec3_t a, xs_vec3_t b, double u,
                        int max_bounds)
{
    const double lim = 1e300; /* midpoints and extents of larger boxes could overflow */
    if (!(fabs(a.x) < lim && fabs(a.y) < lim && fabs(a.z) < lim && fabs(b.x) < lim &&
          fabs(b.y) < lim && fabs(b.z) < lim))
        return u;
    tight_ctx_t t = {.f = f};
    if (f->type == XS_DENSITY_BLOBS) {
        for (size_t i = 0; i < f->n_blobs; i++) {
            const blob_t *bl = &f->blobs[i];
            if (blob_term(bl, closest_delta(bl->cx, a.x, b.x), closest_delta(bl->cy, a.y, b.y),
                          closest_delta(bl->cz, a.z, b.z)) == 0)
                continue;
            if (t.n_blobs == TIGHT_MAX_BLOBS)
                return u;
            t.blobs[t.n_blobs++] = bl;
        }
        if (t.n_blobs < 2)
            return u; /* one blob's bound is exact */
    }
    double tol = TIGHT_TOL * f->scale_tight;
    double best = ctx_eval(&t, centre(a, b));
    tight_box_t box[TIGHT_MAX_BOUNDS];
    int n = 1, spent = 1, top = 0;
    box[0] = (tight_box_t){a, b, u};
    while (box[top].u > best + tol && spent + 2 <= max_bounds) {
        tight_box_t p = box[top];
        xs_vec3_t e = {p.b.x - p.a.x, p.b.y - p.a.y, p.b.z - p.a.z};
        int k = e.x >= e.y && e.x >= e.z ? 0 : e.y >= e.z ? 1 : 2;
        double lo = axis_of(p.a, k), hi = axis_of(p.b, k), m = lo + 0.5 * (hi - lo);
        if (!(m > lo && m < hi))
            break; /* a point box: nothing left to split */
        tight_box_t h[2] = {p, p};
        set_axis(&h[0].b, k, m);
        set_axis(&h[1].a, k, m);
        for (int i = 0; i < 2; i++) {
            h[i].u = ctx_max(&t, h[i].a, h[i].b);
            double v = ctx_eval(&t, centre(h[i].a, h[i].b));
            best = v > best ? v : best;
        }
        spent += 2;
        box[top] = h[0];
        box[n++] = h[1];
        top = 0;
        for (int i = 1; i < n; i++)
            top = box[i].u > box[top].u ? i : top;
    }
    return box[top].u;
}

double xs_density_bound(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi, int max_bounds)
{
    xs_vec3_t a = {fmin(lo.x, hi.x), fmin(lo.y, hi.y), fmin(lo.z, hi.z)};
    xs_vec3_t b = {fmax(lo.x, hi.x), fmax(lo.y, hi.y), fmax(lo.z, hi.z)};
    double u = raw_max(f, a, b);
    if (!(f->scale_tight > 0) || !(u > 0) || max_bounds < 3)
        return u; /* exact already (constant, height, linear), voxels, or nothing to refine */
    return tight_max(f, a, b, u, max_bounds < TIGHT_MAX_BOUNDS ? max_bounds : TIGHT_MAX_BOUNDS);
}

double xs_density_max_in_box(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi)
{
    return xs_density_bound(f, lo, hi, TIGHT_MAX_BOUNDS);
}

double xs_density_eval_cost_ns(const xs_density_field_t *f)
{
    switch (f->type) {
    case XS_DENSITY_CONSTANT:
        return 3;
    case XS_DENSITY_HEIGHT_EXP:
        return 8;
    case XS_DENSITY_LINEAR:
        return 4;
    case XS_DENSITY_NOISE:
        return 25 + 12.5 * f->fbm.octaves;
    case XS_DENSITY_BLOBS:
        return 8 + 2.0 * (double)f->n_blobs;
    case XS_DENSITY_GRID:
        return 55;
    }
    return 50;
}

double xs_density_bound_cost_ns(const xs_density_field_t *f)
{
    switch (f->type) {
    case XS_DENSITY_CONSTANT:
        return 3;
    case XS_DENSITY_HEIGHT_EXP:
        return 10;
    case XS_DENSITY_LINEAR:
        return 5;
    case XS_DENSITY_NOISE:
        return 25 + 65.0 * f->fbm.octaves; /* a cell of majorant size overlaps 1-5 pieces */
    case XS_DENSITY_BLOBS:
        return 10 + 3.0 * (double)f->n_blobs;
    case XS_DENSITY_GRID:
        return 300; /* a tree walk over the voxels the cell reaches */
    }
    return 300;
}

bool xs_density_is_constant(const xs_density_field_t *f, double *value)
{
    if (f->type != XS_DENSITY_CONSTANT)
        return false;
    if (value)
        *value = f->value;
    return true;
}

/*
 * Fields that are 0 everywhere (a zero constant, zero blobs, noise whose offset + |amplitude|
 * is <= 0, an all-zero grid) report no support rather than an empty box: callers intersect the
 * support with the medium's box, and an empty box would turn that into an inverted one.
 */
bool xs_density_support(const xs_density_field_t *f, xs_vec3_t *lo, xs_vec3_t *hi)
{
    switch (f->type) {
    case XS_DENSITY_CONSTANT:
    case XS_DENSITY_HEIGHT_EXP:
    case XS_DENSITY_LINEAR:
    case XS_DENSITY_NOISE:
        return false; /* unbounded (or zero everywhere) */
    case XS_DENSITY_BLOBS: {
        if (f->n_blobs == 0)
            return false;
        xs_vec3_t l = {INFINITY, INFINITY, INFINITY}, h = {-INFINITY, -INFINITY, -INFINITY};
        for (size_t i = 0; i < f->n_blobs; i++) {
            const blob_t *b = &f->blobs[i];
            /* q < 16 means |x - c| < 4r; the 1e-6 slack covers rounding of q. */
            double r = 4.0 * b->radius * (1 + 1e-6);
            l = (xs_vec3_t){fmin(l.x, b->cx - r), fmin(l.y, b->cy - r), fmin(l.z, b->cz - r)};
            h = (xs_vec3_t){fmax(h.x, b->cx + r), fmax(h.y, b->cy + r), fmax(h.z, b->cz + r)};
        }
        *lo = l;
        *hi = h;
        return true;
    }
    case XS_DENSITY_GRID:
        return f->scale > 0 && xs_grid_support(f->grid, lo, hi);
    }
    return false;
}
