/*
 * Residual ratio tracking over a control grid; see residual.h.
 */
#include "residual.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>

#include "worker/workmeter.h"

/* Cells are grown by this fraction of their size when bounding (as majorant.c does). */
#define CELL_PAD 1e-3

/* Candidate resolutions along the domain's longest axis, coarse to fine. */
static const int LEVELS[] = {1, 2, 4, 8, 16, 24, 32, 48, 64};
#define N_LEVELS (sizeof LEVELS / sizeof LEVELS[0])

/* Modelled build time all candidate levels may take together, in ns. Every process that
 * renders the scene builds them, so this stays well under the majorant grids' budget. */
#define BUILD_NS 4e7

/* Cost model, ns (fixed figures, so that the choice depends on the scene only): a DDA cell
 * crossing, a collision's uniform, logarithm and bookkeeping besides the density lookups, and
 * what a unit of residual rate costs in variance, as the render time that would buy the same
 * noise back (chosen among 300, 1000 and 4000 by noise per CPU second on the paper scenes, with
 * a control midway between the bounds: 4000 picked grids too fine for balls_a's fog, 300 too
 * coarse for statue's blobs). */
#define CROSSING_NS 15.0
#define COLLISION_NS 33.0
#define VARIANCE_NS 1000.0

/* Russian roulette below this transmittance, as ratio tracking does. */
#define RR_BELOW 0.1

typedef struct level {
    xs_majorant_grid_t mu;
    float *control;
    double mean_mu, mean_control;
} level_t;

static double axis(xs_v3 v, int a)
{
    return a == 0 ? v.x : a == 1 ? v.y : v.z;
}

static float float_up(double d)
{
    float f = (float)d;
    if ((double)f < d)
        f = nextafterf(f, INFINITY);
    return f;
}

static void level_close(level_t *l)
{
    free(l->mu.sigma);
    free(l->control);
    *l = (level_t){0};
}

/* Whether medium m is its own control: a closed-form line integral everywhere in its box. */
static bool is_analytic(const xs_medium_rt_t *m)
{
    if (m->empty)
        return false;
    if (m->constant)
        return true;
    return m->xf ? xs_density_has_line_integral(m->density, m->llo, m->lhi)
                 : xs_density_has_line_integral(m->density, m->lo, m->hi);
}

/* Bounds of medium m's density over the cell [clo, chi] (already clipped to the domain):
 * *lo is 0 unless the medium fills the whole cell. False when it does not reach the cell. */
static bool medium_bounds(const xs_medium_rt_t *m, xs_v3 clo, xs_v3 chi, double *lo, double *hi)
{
    xs_v3 qlo = xs_v3_max(clo, m->lo), qhi = xs_v3_min(chi, m->hi);
    if (!(qlo.x <= qhi.x && qlo.y <= qhi.y && qlo.z <= qhi.z))
        return false;
    bool fills = !m->xf && clo.x >= m->lo.x && clo.y >= m->lo.y && clo.z >= m->lo.z &&
                 chi.x <= m->hi.x && chi.y <= m->hi.y && chi.z <= m->hi.z;
    if (m->xf) {
        xs_affine_box(&m->to_local, qlo, qhi, &qlo, &qhi);
        qlo = xs_v3_max(qlo, m->llo);
        qhi = xs_v3_min(qhi, m->lhi);
        if (!(qlo.x <= qhi.x && qlo.y <= qhi.y && qlo.z <= qhi.z))
            return false;
    }
    *hi = xs_density_bound(m->density, qlo, qhi, 1);
    *lo = fills ? fmin(*hi, xs_density_min_in_box(m->density, qlo, qhi)) : 0.0;
    return true;
}

static size_t dims_of(xs_v3 lo, xs_v3 hi, int res, int n[3])
{
    double ext[3] = {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z};
    double longest = fmax(ext[0], fmax(ext[1], ext[2]));
    size_t total = 1;
    for (int a = 0; a < 3; a++) {
        double c = ceil((double)res * (ext[a] / longest));
        n[a] = !(c >= 1) ? 1 : c > res ? res : (int)c;
        total *= (size_t)n[a];
    }
    return total;
}

/* The control and rate of one cell [clo, chi], from the media that are not analytic. */
static double cell_control(const xs_media_t *M, const bool *analytic, xs_v3 clo, xs_v3 chi,
                           float control[3])
{
    xs_v3 slo = {0, 0, 0}, shi = {0, 0, 0}; /* sigma_t bounds per channel */
    for (size_t m = 0; m < M->n; m++) {
        const xs_medium_rt_t *md = &M->m[m];
        double dlo, dhi;
        if (md->empty || analytic[m] || !medium_bounds(md, clo, chi, &dlo, &dhi))
            continue;
        xs_v3 st = xs_v3_add(md->sigma_a, md->sigma_s);
        slo = xs_v3_madd(slo, st, dlo);
        shi = xs_v3_madd(shi, st, dhi);
    }
    double mu = 0;
    for (int a = 0; a < 3; a++) {
        double l = axis(slo, a), h = axis(shi, a);
        /* The lower bound as stored, rounded down, so the control never exceeds sigma_t. */
        float cf = (float)l;
        if ((double)cf > l)
            cf = nextafterf(cf, 0.0f);
        control[a] = cf;
        mu = fmax(mu, h - (double)cf);
    }
    return mu * (1.0 + 16 * DBL_EPSILON);
}

/* One level: the grid over the box [lo, hi] with n cells per axis. */
static int level_build(level_t *l, const xs_media_t *M, const bool *analytic, xs_v3 lo, xs_v3 hi,
                       const int n[3], xs_error_t *err)
{
    *l = (level_t){0};
    xs_majorant_grid_t *g = &l->mu;
    size_t total = (size_t)n[0] * (size_t)n[1] * (size_t)n[2];
    g->lo = lo;
    g->hi = hi;
    for (int a = 0; a < 3; a++)
        g->n[a] = n[a];
    g->cell = (xs_v3){(hi.x - lo.x) / n[0], (hi.y - lo.y) / n[1], (hi.z - lo.z) / n[2]};
    g->inv_cell = (xs_v3){1.0 / g->cell.x, 1.0 / g->cell.y, 1.0 / g->cell.z};
    g->sigma = malloc(total * sizeof *g->sigma);
    l->control = malloc(3 * total * sizeof *l->control);
    if (!g->sigma || !l->control) {
        level_close(l);
        return xs_error_set(err, XS_ENOMEM, "media", "out of memory for the control grid");
    }
    double sum_mu = 0, sum_c = 0;
    size_t idx = 0;
    for (int k = 0; k < n[2]; k++)
        for (int j = 0; j < n[1]; j++)
            for (int i = 0; i < n[0]; i++, idx++) {
                const double c[3] = {i, j, k};
                double clo[3], chi[3];
                for (int a = 0; a < 3; a++) {
                    clo[a] = axis(lo, a) + (c[a] - CELL_PAD) * axis(g->cell, a);
                    chi[a] = axis(lo, a) + (c[a] + 1 + CELL_PAD) * axis(g->cell, a);
                }
                /* Clipped to the box: no tracked medium lies beyond it. */
                xs_v3 lo3 = xs_v3_max((xs_v3){clo[0], clo[1], clo[2]}, lo);
                xs_v3 hi3 = xs_v3_min((xs_v3){chi[0], chi[1], chi[2]}, hi);
                float *cf = &l->control[3 * idx];
                double mu = cell_control(M, analytic, lo3, hi3, cf);
                if (!(mu <= FLT_MAX)) {
                    level_close(l);
                    return xs_error_set(err, XS_EINVALID_FIELD, "media",
                                        "sigma_t * density exceeds the float range");
                }
                g->sigma[idx] = float_up(mu);
                g->max_sigma = fmax(g->max_sigma, g->sigma[idx]);
                sum_mu += g->sigma[idx];
                sum_c += ((double)cf[0] + cf[1] + cf[2]) / 3.0;
            }
    l->mean_mu = sum_mu / (double)total;
    l->mean_control = sum_c / (double)total;
    return 0;
}

/* Modelled ns per unit of ray length through the level's cells. */
static double level_cost(const level_t *l, double lookup_ns)
{
    const xs_majorant_grid_t *g = &l->mu;
    /* A direction uniform on the sphere crosses |d_a| / cell_a cells of axis a per unit
     * length, 1/2 on average; a one-cell grid has no crossing inside the domain. */
    double crossings = 0;
    if (g->n[0] * g->n[1] * g->n[2] > 1)
        crossings = 0.5 * (g->inv_cell.x + g->inv_cell.y + g->inv_cell.z);
    return CROSSING_NS * crossings + l->mean_mu * (COLLISION_NS + lookup_ns + VARIANCE_NS);
}

int xs_residual_init(xs_residual_t *r, const xs_media_t *M, xs_error_t *err)
{
    *r = (xs_residual_t){0};
    r->analytic = calloc(M->n ? M->n : 1, sizeof *r->analytic);
    if (!r->analytic)
        return xs_error_set(err, XS_ENOMEM, "media", "out of memory for the control grid");
    double lookup_ns = 0, bound_ns = 0;
    /* The grid covers the tracked media only: the analytic ones need no cells. */
    xs_v3 lo = {INFINITY, INFINITY, INFINITY}, hi = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t m = 0; m < M->n; m++) {
        r->analytic[m] = is_analytic(&M->m[m]);
        if (!M->m[m].empty && !r->analytic[m]) {
            r->tracked = true;
            lo = xs_v3_min(lo, M->m[m].lo);
            hi = xs_v3_max(hi, M->m[m].hi);
            lookup_ns += xs_density_eval_cost_ns(M->m[m].density);
            bound_ns += 2.0 * xs_density_bound_cost_ns(M->m[m].density);
        }
    }
    if (!r->tracked)
        return 0;
    if (!(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z)) { /* a flat box: the whole domain */
        lo = M->lo;
        hi = M->hi;
    }
    level_t best = {0};
    double spent = 0, best_cost = INFINITY;
    for (size_t i = 0; i < N_LEVELS; i++) {
        int n[3];
        spent += (double)dims_of(lo, hi, LEVELS[i], n) * (bound_ns + 10.0);
        if (i > 0 && spent > BUILD_NS)
            break;
        level_t cand;
        int rc = level_build(&cand, M, r->analytic, lo, hi, n, err);
        if (rc) {
            level_close(&best);
            xs_residual_close(r);
            return rc;
        }
        double cost = level_cost(&cand, lookup_ns);
        if (cost < best_cost) {
            best_cost = cost;
            level_close(&best);
            best = cand;
            r->level = LEVELS[i];
        } else {
            level_close(&cand);
        }
    }
    r->mu = best.mu;
    r->control = best.control;
    r->mean_mu = best.mean_mu;
    r->mean_control = best.mean_control;
    return 0;
}

void xs_residual_close(xs_residual_t *r)
{
    if (!r)
        return;
    free(r->analytic);
    free(r->mu.sigma);
    free(r->control);
    *r = (xs_residual_t){0};
}

/* The analytic media's optical depth along the segment, per channel. */
static xs_v3 analytic_tau(const xs_residual_t *r, const xs_media_t *M, xs_v3 o, xs_v3 d,
                          double tmax)
{
    xs_v3 tau = {0, 0, 0};
    for (size_t m = 0; m < M->n; m++) {
        const xs_medium_rt_t *md = &M->m[m];
        double t0, t1, depth;
        if (!r->analytic[m] || !xs_medium_clip(md, o, d, 0.0, tmax, &t0, &t1))
            continue;
        if (md->constant) {
            depth = md->value * (t1 - t0);
        } else {
            xs_v3 lo = o, ld = d;
            if (md->xf) {
                lo = xs_affine_apply(&md->to_local, o);
                ld = xs_mat3_apply(md->to_local.m, d);
            }
            if (!xs_density_line_integral(md->density, lo, ld, t0, t1, &depth))
                depth = 0; /* unreachable: is_analytic checked the whole box */
        }
        tau = xs_v3_madd(tau, xs_v3_add(md->sigma_a, md->sigma_s), depth);
    }
    return tau;
}

/* sigma_t at p of the media that are tracked. */
static xs_v3 tracked_sigma_t(const xs_residual_t *r, const xs_media_t *M, xs_v3 p)
{
    xs_v3 st = {0, 0, 0};
    for (size_t m = 0; m < M->n; m++) {
        const xs_medium_rt_t *md = &M->m[m];
        if (r->analytic[m])
            continue;
        double rho = xs_medium_density_at(md, p);
        if (rho > 0)
            st = xs_v3_madd(st, xs_v3_add(md->sigma_a, md->sigma_s), rho);
    }
    return st;
}

/*
 * The walk over the control grid's cells: Amanatides and Woo's incremental 3D-DDA, crossing
 * parameters accumulated by t_delta. Cheaper than majorant.c's exact walk (no division per
 * crossing), and exactness does not matter here: the estimator is unbiased for any piecewise
 * control as long as each stretch uses one cell's control and rate for both its closed-form
 * part and its collisions, and the bounds were taken over cells grown by CELL_PAD, far more
 * than the walk's rounding drift. Every step moves one index by one towards the exit, so a
 * walk takes at most n[0] + n[1] + n[2] steps.
 */
typedef struct walk {
    int cell[3], step[3], n[3];
    double t_next[3], t_delta[3];
    double t, t_end;
} walk_t;

static bool walk_init(walk_t *k, const xs_majorant_grid_t *g, xs_v3 o, xs_v3 d, double tmax)
{
    const double oo[3] = {o.x, o.y, o.z}, dd[3] = {d.x, d.y, d.z};
    double t0 = 0.0, t1 = tmax;
    for (int a = 0; a < 3; a++) {
        double lo = axis(g->lo, a), hi = axis(g->hi, a);
        if (dd[a] == 0) {
            if (!(oo[a] >= lo && oo[a] <= hi))
                return false;
            continue;
        }
        double inv = 1.0 / dd[a], ta = (lo - oo[a]) * inv, tb = (hi - oo[a]) * inv;
        if (ta > tb) {
            double x = ta;
            ta = tb;
            tb = x;
        }
        t0 = ta > t0 ? ta : t0;
        t1 = tb < t1 ? tb : t1;
    }
    if (!(t0 < t1) || !isfinite(t0))
        return false;
    for (int a = 0; a < 3; a++) {
        double lo = axis(g->lo, a), size = axis(g->cell, a);
        k->n[a] = g->n[a];
        double rel = (oo[a] + t0 * dd[a] - lo) / size;
        int c = !(rel >= 0) ? 0 : rel >= g->n[a] ? g->n[a] - 1 : (int)rel;
        k->cell[a] = c;
        if (dd[a] == 0) {
            k->step[a] = 0;
            k->t_next[a] = k->t_delta[a] = INFINITY;
            continue;
        }
        k->step[a] = dd[a] > 0 ? 1 : -1;
        k->t_delta[a] = size / fabs(dd[a]);
        double edge = lo + (double)(dd[a] > 0 ? c + 1 : c) * size;
        k->t_next[a] = (edge - oo[a]) / dd[a];
        if (k->t_next[a] < t0)
            k->t_next[a] = t0;
    }
    k->t = t0;
    k->t_end = t1;
    return true;
}

/* The next stretch [*ta, *tb) and its cell's index; false at the end. */
static inline bool walk_next(walk_t *k, double *ta, double *tb, size_t *idx)
{
    if (!(k->t < k->t_end))
        return false;
    int a = k->t_next[0] < k->t_next[1] ? 0 : 1;
    if (k->t_next[2] < k->t_next[a])
        a = 2;
    double end = k->t_next[a] < k->t_end ? k->t_next[a] : k->t_end;
    *idx = ((size_t)k->cell[2] * (size_t)k->n[1] + (size_t)k->cell[1]) * (size_t)k->n[0] +
           (size_t)k->cell[0];
    *ta = k->t;
    *tb = end;
    k->t = end;
    xs_work_here()->dda++; /* counted as a majorant segment is (workmeter.h) */
    int c = k->cell[a] + k->step[a];
    if (c < 0 || c >= k->n[a])
        k->t_end = end; /* left the grid */
    else {
        k->cell[a] = c;
        k->t_next[a] += k->t_delta[a];
    }
    return true;
}

xs_v3 xs_residual_transmittance(const xs_residual_t *r, const xs_media_t *M, xs_v3 o, xs_v3 d,
                                double tmax, xs_sampler_t *s)
{
    double u = xs_sample_1d(s);
    xs_v3 tau_c = analytic_tau(r, M, o, d, tmax); /* the control's optical depth so far */
    xs_v3 T = {1, 1, 1};                          /* the product of the residual's factors */
    walk_t w;
    if (!r->tracked || !walk_init(&w, &r->mu, o, d, tmax))
        return xs_v3_exp_neg(tau_c);
    double tau_left = -log1p(-u);
    double t0, t1;
    size_t cell;
    while (walk_next(&w, &t0, &t1, &cell)) {
        const float *cf = &r->control[3 * cell];
        xs_v3 c = {cf[0], cf[1], cf[2]};
        double mu = r->mu.sigma[cell];
        tau_c = xs_v3_madd(tau_c, c, t1 - t0);
        if (!(mu > 0))
            continue;
        bool collided = false;
        for (double t = t0;;) {
            double span = mu * (t1 - t);
            if (tau_left >= span) {
                tau_left -= span;
                break;
            }
            t += tau_left / mu;
            tau_left = -log1p(-xs_sample_1d(s));
            xs_v3 st = tracked_sigma_t(r, M, xs_v3_madd(o, d, t));
            xs_v3 f = xs_v3_sub(xs_v3_splat(1.0), xs_v3_scale(xs_v3_sub(st, c), 1.0 / mu));
            T = xs_v3_mul(T, xs_v3_max(f, xs_v3_splat(0.0)));
            collided = true;
        }
        if (!collided)
            continue;
        /* Russian roulette once the estimate so far is small: unbiased, bounded work. */
        double tm = xs_v3_maxc(xs_v3_mul(T, xs_v3_exp_neg(tau_c)));
        if (tm < RR_BELOW) {
            if (tm <= 0 || xs_sample_1d(s) >= tm)
                return xs_v3_splat(0.0);
            T = xs_v3_scale(T, 1.0 / tm);
        }
    }
    return xs_v3_mul(T, xs_v3_exp_neg(tau_c));
}
