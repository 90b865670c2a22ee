/*
 * The majorant grid and its 3D-DDA; see majorant.h for the contract.
 *
 * Build: each cell's majorant is the sum over sources of sigma_t_max times the density bound
 * over the cell (grown by a small fraction of a cell on every side, so points that rounding
 * puts on the wrong side of a cell face are still covered) intersected with the source box,
 * stored as the next float up.
 *
 * Walk (Amanatides & Woo 1987, with the robustness a renderer needs): the ray is clipped to the
 * grid box by slabs, once; segments then run from that entry to that exit with no gaps, because
 * each segment starts where the previous one ended and the last one ends at the exit exactly.
 * Cell boundaries are computed from their index (lo + k * cell), not by accumulating t_delta,
 * so there is no drift. Every crossing at the same t (an edge or a corner) is taken in one step,
 * and every step moves one cell index monotonically in the ray's direction, so a walk takes at
 * most n[0] + n[1] + n[2] steps whatever the rounding: it cannot loop. Runs of cells with the
 * same majorant (0 in particular) are merged into one segment.
 */
#include "worker/majorant.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>

#include "worker/vec.h"
#include "worker/workmeter.h"

/* Cells are grown by this fraction of their size when bounding the density. */
#define CELL_PAD 1e-3

/* Relative slack before rounding to float, for sigma_t sums the renderer rounds differently. */
#define SUM_SLACK (1.0 + 16 * DBL_EPSILON)

/* Upper limit on cells, against absurd max_res values (256^3 floats = 64 MiB). */
#define MAX_CELLS ((size_t)1 << 27)

static double axis(xs_vec3_t v, int a)
{
    return a == 0 ? v.x : a == 1 ? v.y : v.z;
}

static xs_vec3_t vec_from(const double v[3])
{
    return (xs_vec3_t){v[0], v[1], v[2]};
}

/* Next float >= d (d >= 0 and finite). */
static float float_up(double d)
{
    float f = (float)d;
    if ((double)f < d)
        f = nextafterf(f, INFINITY);
    return f;
}

static bool box_finite(xs_vec3_t lo, xs_vec3_t hi)
{
    return isfinite(lo.x) && isfinite(lo.y) && isfinite(lo.z) && isfinite(hi.x) && isfinite(hi.y) &&
           isfinite(hi.z);
}

static int check_sources(const xs_majorant_source_t *src, size_t n_src, xs_error_t *err)
{
    for (size_t s = 0; s < n_src; s++) {
        const xs_majorant_source_t *m = &src[s];
        bool nan_box = isnan(m->lo.x) || isnan(m->lo.y) || isnan(m->lo.z) || isnan(m->hi.x) ||
                       isnan(m->hi.y) || isnan(m->hi.z);
        if (nan_box || !(isfinite(m->sigma_t_max) && m->sigma_t_max >= 0) || !m->density)
            return xs_error_set(err, XS_EINVALID_FIELD, "majorant",
                                "source %zu: needs a box, a finite sigma_t_max >= 0 and a "
                                "density",
                                s);
    }
    return 0;
}

/* The majorant of one cell [clo, chi] (already grown by the pad): the sum over the sources of
 * sigma_t_max times the density bound over the cell clipped to the source's box. */
static double cell_majorant(const double clo[3], const double chi[3],
                            const xs_majorant_source_t *src, size_t n_src, int max_bounds)
{
    double sum = 0;
    for (size_t s = 0; s < n_src; s++) {
        const xs_majorant_source_t *m = &src[s];
        if (m->sigma_t_max == 0)
            continue;
        double blo[3], bhi[3];
        bool overlap = true;
        for (int a = 0; a < 3; a++) {
            blo[a] = fmax(clo[a], axis(m->lo, a));
            bhi[a] = fmin(chi[a], axis(m->hi, a));
            overlap = overlap && blo[a] <= bhi[a];
        }
        if (!overlap)
            continue;
        xs_vec3_t qlo = vec_from(blo), qhi = vec_from(bhi);
        if (m->to_local) {
            /* The cell's image in the medium's frame, boxed: a superset, so the bound stays
             * conservative. */
            xs_affine_box(m->to_local, qlo, qhi, &qlo, &qhi);
            qlo = xs_v3_max(qlo, m->llo);
            qhi = xs_v3_min(qhi, m->lhi);
            if (!(qlo.x <= qhi.x && qlo.y <= qhi.y && qlo.z <= qhi.z))
                continue;
        }
        sum += m->sigma_t_max * xs_density_bound(m->density, qlo, qhi, max_bounds);
    }
    return sum;
}

int xs_majorant_grid_build(xs_majorant_grid_t *g, xs_vec3_t lo, xs_vec3_t hi, const int n[3],
                           const xs_majorant_source_t *src, size_t n_src, int max_bounds,
                           xs_error_t *err)
{
    *g = (xs_majorant_grid_t){0};
    if (!box_finite(lo, hi) || !(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z))
        return xs_error_set(err, XS_EINVALID_FIELD, "majorant",
                            "grid box must be finite with "
                            "lo < hi on every axis");
    int rc = check_sources(src, n_src, err);
    if (rc)
        return rc;
    size_t total = 1;
    for (int a = 0; a < 3; a++) {
        if (n[a] < 1)
            return xs_error_set(err, XS_EINVALID_FIELD, "majorant", "cells per axis must be >= 1");
        total *= (size_t)n[a];
        if (total > MAX_CELLS)
            return xs_error_set(err, XS_ETOO_LARGE, "majorant", "grid of more than %zu cells",
                                MAX_CELLS);
        g->n[a] = n[a];
    }
    double ext[3] = {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z};
    g->lo = lo;
    g->hi = hi;
    g->cell = (xs_vec3_t){ext[0] / g->n[0], ext[1] / g->n[1], ext[2] / g->n[2]};
    g->inv_cell = (xs_vec3_t){1.0 / g->cell.x, 1.0 / g->cell.y, 1.0 / g->cell.z};
    g->sigma = malloc(total * sizeof *g->sigma);
    if (!g->sigma)
        return xs_error_set(err, XS_ENOMEM, "majorant", "out of memory");

    const double cs[3] = {g->cell.x, g->cell.y, g->cell.z};
    const double gl[3] = {lo.x, lo.y, lo.z};
    double max_sigma = 0;
    size_t idx = 0;
    for (int k = 0; k < g->n[2]; k++)
        for (int j = 0; j < g->n[1]; j++)
            for (int i = 0; i < g->n[0]; i++, idx++) {
                int c[3] = {i, j, k};
                double clo[3], chi[3];
                for (int a = 0; a < 3; a++) {
                    clo[a] = gl[a] + ((double)c[a] - CELL_PAD) * cs[a];
                    chi[a] = gl[a] + ((double)c[a] + 1 + CELL_PAD) * cs[a];
                }
                double sum = cell_majorant(clo, chi, src, n_src, max_bounds) * SUM_SLACK;
                if (!(sum <= FLT_MAX)) {
                    xs_majorant_grid_close(g);
                    return xs_error_set(err, XS_EINVALID_FIELD, "majorant",
                                        "sigma_t * density exceeds the float range");
                }
                float f = float_up(sum);
                g->sigma[idx] = f;
                max_sigma = fmax(max_sigma, f);
            }
    g->max_sigma = max_sigma;
    return 0;
}

int xs_majorant_grid_init_dims(xs_majorant_grid_t *g, xs_vec3_t lo, xs_vec3_t hi, const int n[3],
                               const xs_majorant_source_t *src, size_t n_src, xs_error_t *err)
{
    return xs_majorant_grid_build(g, lo, hi, n, src, n_src, XS_DENSITY_BOUND_FULL, err);
}

int xs_majorant_grid_init(xs_majorant_grid_t *g, xs_vec3_t lo, xs_vec3_t hi, int max_res,
                          const xs_majorant_source_t *src, size_t n_src, xs_error_t *err)
{
    *g = (xs_majorant_grid_t){0};
    if (!box_finite(lo, hi) || !(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z))
        return xs_error_set(err, XS_EINVALID_FIELD, "majorant",
                            "grid box must be finite with "
                            "lo < hi on every axis");
    if (max_res < 1)
        return xs_error_set(err, XS_EINVALID_FIELD, "majorant", "max_res must be >= 1");
    double ext[3] = {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z};
    double longest = fmax(ext[0], fmax(ext[1], ext[2]));
    int n[3];
    size_t total = 1;
    for (int a = 0; a < 3; a++) {
        double c = ceil((double)max_res * (ext[a] / longest));
        n[a] = c < 1 ? 1 : c > max_res ? max_res : (int)c;
        total *= (size_t)n[a];
        if (total > MAX_CELLS)
            return xs_error_set(err, XS_ETOO_LARGE, "majorant",
                                "grid of more than %zu cells (max_res %d)", MAX_CELLS, max_res);
    }
    return xs_majorant_grid_init_dims(g, lo, hi, n, src, n_src, err);
}

void xs_majorant_grid_close(xs_majorant_grid_t *g)
{
    if (!g)
        return;
    free(g->sigma);
    g->sigma = NULL;
    g->max_sigma = 0;
}

/* ---------------------------------------------------------------------------------------- */
/* Point lookup                                                                              */

/* Cell index of coordinate x on axis a, clamped into the grid. */
static inline int cell_of(const xs_majorant_grid_t *g, int a, double x)
{
    double rel = (x - axis(g->lo, a)) / axis(g->cell, a);
    int n = g->n[a];
    if (!(rel >= 0))
        return 0;
    if (rel >= n)
        return n - 1;
    return (int)rel;
}

static inline float sigma_at(const xs_majorant_grid_t *g, const int c[3])
{
    return g
        ->sigma[((size_t)c[2] * (size_t)g->n[1] + (size_t)c[1]) * (size_t)g->n[0] + (size_t)c[0]];
}

double xs_majorant_at(const xs_majorant_grid_t *g, xs_vec3_t p)
{
    if (!(p.x >= g->lo.x && p.x <= g->hi.x && p.y >= g->lo.y && p.y <= g->hi.y && p.z >= g->lo.z &&
          p.z <= g->hi.z))
        return 0;
    int c[3] = {cell_of(g, 0, p.x), cell_of(g, 1, p.y), cell_of(g, 2, p.z)};
    return sigma_at(g, c);
}

/* ---------------------------------------------------------------------------------------- */
/* DDA                                                                                       */

/* Position of boundary k on axis a (k = n is the far face, exactly). */
static inline double boundary(const xs_majorant_grid_t *g, int a, int k)
{
    if (k >= g->n[a])
        return axis(g->hi, a);
    if (k <= 0)
        return axis(g->lo, a);
    return axis(g->lo, a) + (double)k * axis(g->cell, a);
}

/* Ray parameter of the next boundary on axis a, given the current cell. */
static inline double next_crossing(const xs_dda_t *w, int a)
{
    int k = w->step[a] > 0 ? w->cell[a] + 1 : w->cell[a];
    return (boundary(w->g, a, k) - w->o[a]) / w->d[a];
}

bool xs_dda_init(xs_dda_t *w, const xs_majorant_grid_t *g, xs_vec3_t o, xs_vec3_t d, double tmin,
                 double tmax)
{
    w->g = g;
    w->done = true;
    if (!g->sigma || isnan(tmin) || isnan(tmax))
        return false;
    const double oo[3] = {o.x, o.y, o.z}, dd[3] = {d.x, d.y, d.z};
    double t_enter = -INFINITY, t_exit = INFINITY;
    for (int a = 0; a < 3; a++) {
        double l = axis(g->lo, a), h = axis(g->hi, a);
        if (!isfinite(oo[a]) || !isfinite(dd[a]))
            return false;
        if (dd[a] == 0) {
            if (oo[a] < l || oo[a] > h)
                return false;
            continue;
        }
        double t0 = (l - oo[a]) / dd[a], t1 = (h - oo[a]) / dd[a];
        if (t0 > t1) {
            double tt = t0;
            t0 = t1;
            t1 = tt;
        }
        t_enter = t0 > t_enter ? t0 : t_enter; /* never NaN here: o, d finite, d != 0 */
        t_exit = t1 < t_exit ? t1 : t_exit;
    }
    double t_start = tmin > t_enter ? tmin : t_enter, t_end = tmax < t_exit ? tmax : t_exit;
    if (!(t_start < t_end) || !isfinite(t_start))
        return false;

    for (int a = 0; a < 3; a++) {
        w->o[a] = oo[a];
        w->d[a] = dd[a];
    }
    for (int a = 0; a < 3; a++) {
        /* The entry point; an axis the ray does not move along keeps its origin exactly. */
        double p = dd[a] == 0 ? oo[a] : oo[a] + t_start * dd[a];
        w->cell[a] = cell_of(g, a, p);
        if (dd[a] == 0) {
            w->step[a] = 0;
            w->t_next[a] = INFINITY;
            w->t_delta[a] = INFINITY;
            continue;
        }
        w->step[a] = dd[a] > 0 ? 1 : -1;
        w->t_delta[a] = axis(g->cell, a) / fabs(dd[a]);
        w->t_next[a] = next_crossing(w, a);
        /* Rounding can put the entry point a hair before a boundary the ray has already
         * crossed at t_start; move on until the next crossing lies ahead. */
        while (w->t_next[a] <= t_start) {
            int c = w->cell[a] + w->step[a];
            if (c < 0 || c >= g->n[a])
                break;
            w->cell[a] = c;
            w->t_next[a] = next_crossing(w, a);
        }
    }
    w->t = t_start;
    w->t_end = t_end;
    w->done = false;
    return true;
}

/* Moves into the next cell along axis a; false if that leaves the grid. */
static inline bool advance(xs_dda_t *w, int a)
{
    int c = w->cell[a] + w->step[a];
    if (c < 0 || c >= w->g->n[a])
        return false;
    w->cell[a] = c;
    w->t_next[a] = next_crossing(w, a);
    return true;
}

static inline double min3(const double v[3])
{
    double m = v[0] < v[1] ? v[0] : v[1];
    return v[2] < m ? v[2] : m;
}

bool xs_dda_next(xs_dda_t *w, double *t0, double *t1, double *sigma)
{
    const xs_majorant_grid_t *g = w->g;
    uint64_t cells = 0; /* the cells this call enters, for the work meter */
    while (!w->done) {
        double start = w->t, end;
        float s = sigma_at(g, w->cell);
        for (;;) {
            cells++;
            double tn = min3(w->t_next);
            if (tn >= w->t_end) {
                end = w->t_end;
                w->done = true;
                break;
            }
            /* Cross every boundary at tn at once (edges, corners), and any that rounding put
             * at or before tn; each pass advances at least one axis, so this terminates. */
            bool inside = true;
            do {
                for (int a = 0; a < 3 && inside; a++)
                    if (w->t_next[a] <= tn)
                        inside = advance(w, a);
            } while (inside && min3(w->t_next) <= tn);
            if (!inside) {
                /* Left through a face: that is the exit, up to rounding; end exactly there. */
                end = w->t_end;
                w->done = true;
                break;
            }
            if (sigma_at(g, w->cell) != s) {
                end = tn;
                break;
            }
        }
        w->t = end;
        if (end > start) {
            *t0 = start;
            *t1 = end;
            *sigma = s;
            xs_work_here()->dda += cells;
            return true;
        }
    }
    xs_work_here()->dda += cells;
    return false;
}
