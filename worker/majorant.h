/*
 * The majorant grid: a coarse regular grid over the media's domain storing, per cell, one
 * scalar sigma_maj >= sigma_t(x, channel) for every point x in the cell and every RGB
 * channel (the max over channels), so that null-collision weights (1 - sigma_t/sigma_maj)
 * are in [0, 1]. Delta tracking and ratio tracking walk it with a 3D-DDA (Amanatides & Woo
 * 1987), sampling each cell with its own majorant, so empty cells cost one DDA step and thin
 * cells few lookups.
 *
 * The renderer's grids come from xs_majorant_grid_init_auto (majorant_auto.c): the resolution
 * of least modelled cost among nested levels, walked alone or, usually, coarse (down to one
 * cell) with its collisions thinned by the finest level (see xs_majorant_model_t), so that
 * the density is looked up only about (fine majorant / sigma_t) times per real collision
 * without paying a DDA step per fine cell.
 *
 * Built once per scene, immutable afterwards, shared by threads.
 */
#ifndef XS_WORKER_MAJORANT_H
#define XS_WORKER_MAJORANT_H

#include <stdbool.h>
#include <stddef.h>

#include "worker/density.h"
#include "worker/xform.h"

/* One contribution to the majorant: a medium's box, its max-channel sigma_t (sigma_a +
 * sigma_s) and its density field (borrowed for the build only). */
typedef struct xs_majorant_source {
    xs_vec3_t lo, hi; /* world box (for a transformed medium, the box around its image) */
    double sigma_t_max;
    const xs_density_field_t *density;
    /* A medium placed by a transform: world -> local map and its box in the local frame,
     * where the density is defined; NULL for media in world coordinates. */
    const xs_affine_t *to_local;
    xs_vec3_t llo, lhi;
} xs_majorant_source_t;

typedef struct xs_majorant_grid {
    xs_vec3_t lo, hi;   /* grid box */
    int n[3];           /* cells per axis, >= 1 */
    xs_vec3_t cell;     /* cell size per axis */
    float *sigma;       /* n[0]*n[1]*n[2] majorants, x fastest; rounded up to float */
    double max_sigma;   /* max over all cells */
    xs_vec3_t inv_cell; /* 1 / cell, for xs_majorant_lookup (set by the init functions) */
} xs_majorant_grid_t;

/*
 * Builds the grid over [lo, hi] with at most max_res cells along the longest axis (others in
 * proportion, at least 1). Each cell's value = sum over sources overlapping the cell of
 * sigma_t_max * density bound over (cell intersect source box), rounded up when stored as
 * float. Sources outside [lo, hi] are ignored.
 */
int xs_majorant_grid_init(xs_majorant_grid_t *g, xs_vec3_t lo, xs_vec3_t hi, int max_res,
                          const xs_majorant_source_t *src, size_t n_src, xs_error_t *err);

/* The same with n[0] x n[1] x n[2] cells (each >= 1). */
int xs_majorant_grid_init_dims(xs_majorant_grid_t *g, xs_vec3_t lo, xs_vec3_t hi, const int n[3],
                               const xs_majorant_source_t *src, size_t n_src, xs_error_t *err);

/* The same with each density bound limited to max_bounds raw bounds (xs_density_bound). */
int xs_majorant_grid_build(xs_majorant_grid_t *g, xs_vec3_t lo, xs_vec3_t hi, const int n[3],
                           const xs_majorant_source_t *src, size_t n_src, int max_bounds,
                           xs_error_t *err);
void xs_majorant_grid_close(xs_majorant_grid_t *g);

/*
 * What tracking pays, for choosing grids (majorant_auto.c has the model). Tracking walks one
 * grid by DDA and draws tentative collisions from its majorant; with a second, finer grid it
 * thins them (Lewis and Shedler 1979): a tentative collision at x with walk majorant mu is kept
 * with probability mu_f / mu, where mu_f = min(mu, fine majorant at x), and then tracked with
 * majorant mu_f; the kept ones form exactly the Poisson process of rate mu_f, and only they
 * pay for a density lookup.
 */
typedef struct xs_majorant_model {
    double crossing_ns; /* one cell crossed by the DDA; 0 takes the measured default */
    double draw_ns;     /* one tentative collision of the walk: a uniform and a logarithm */
    double thin_ns;     /* the fine lookup and a uniform, per tentative collision */
    double density_ns;  /* a kept collision: the density lookups and the event */
    double bound_ns;    /* bounding the density over one cell (all sources), for the build */
} xs_majorant_model_t;

#define XS_MAJORANT_LEVELS_MAX 16

/* What the choice saw: slot 0 is the one-cell grid, slot l + 1 level l (finest last). */
typedef struct xs_majorant_choice {
    int levels;                               /* slots filled */
    int n[XS_MAJORANT_LEVELS_MAX][3];         /* cells per axis */
    double mean[XS_MAJORANT_LEVELS_MAX];      /* mean majorant over the cells (after pooling) */
    double cost[XS_MAJORANT_LEVELS_MAX];      /* modelled ns per unit ray length, walked alone */
    double cost_thin[XS_MAJORANT_LEVELS_MAX]; /* the same thinned by the finest level */
    double mean_thin[XS_MAJORANT_LEVELS_MAX]; /* mean of min(walk, finest) over fine cells */
    int chosen;                               /* the slot that became the walk grid */
    bool thinned;                             /* and the finest level became the fine grid */
} xs_majorant_choice_t;

/*
 * Builds the grids over [lo, hi] of least modelled tracking cost. Candidates are nested levels
 * from about 4 cells along the longest axis to at most 2^17 cells (fewer where model->bound_ns
 * makes that more than about 0.2 s of building), each tightened by the next
 * (a cell's majorant is at most the largest of the finer cells it is made of), and the one-cell
 * grid; each may be walked alone or thinned by the finest level. *walk gets the walked grid;
 * *fine the thinning grid, or an empty one (sigma NULL) when walking alone is cheaper. choice
 * (may be NULL) gets what was compared. Deterministic: the same scene gives the same grids.
 */
int xs_majorant_grid_init_auto(xs_majorant_grid_t *walk, xs_majorant_grid_t *fine, xs_vec3_t lo,
                               xs_vec3_t hi, const xs_majorant_source_t *src, size_t n_src,
                               const xs_majorant_model_t *model, xs_majorant_choice_t *choice,
                               xs_error_t *err);

/* Majorant of the cell containing p, clamped into the grid (p outside it gets the nearest
 * cell): the thinning lookup, for grids made by the init functions. */
static inline double xs_majorant_lookup(const xs_majorant_grid_t *g, xs_vec3_t p)
{
    double r[3] = {(p.x - g->lo.x) * g->inv_cell.x, (p.y - g->lo.y) * g->inv_cell.y,
                   (p.z - g->lo.z) * g->inv_cell.z};
    size_t idx = 0, stride = 1;
    for (int a = 0; a < 3; a++) {
        int c = !(r[a] >= 0) ? 0 : r[a] >= g->n[a] ? g->n[a] - 1 : (int)r[a];
        idx += (size_t)c * stride;
        stride *= (size_t)g->n[a];
    }
    return g->sigma[idx];
}

/* A DDA walk of a ray over the grid. */
typedef struct xs_dda {
    const xs_majorant_grid_t *g;
    int cell[3];
    int step[3];
    double t_next[3];  /* ray parameter where the next cell boundary on each axis is crossed */
    double t_delta[3]; /* ray parameter per cell on each axis (inf for a zero component) */
    double t;          /* start of the current cell */
    double t_end;      /* end of the ray's overlap with the grid, clipped to tmax */
    bool done;
    double o[3], d[3]; /* the ray: crossings are computed from cell boundaries, not
                          accumulated from t_delta, so they cannot drift */
} xs_dda_t;

/*
 * Starts a walk of o + t d, t in [tmin, tmax] (d need not be unit). Returns false if the
 * ray misses the grid box in that range.
 */
bool xs_dda_init(xs_dda_t *w, const xs_majorant_grid_t *g, xs_vec3_t o, xs_vec3_t d, double tmin,
                 double tmax);

/*
 * Yields the next segment [*t0, *t1) with majorant *sigma, in increasing t. Adjacent cells
 * with majorant 0 are merged into one segment, so empty space costs one call. Returns false
 * when the walk is over.
 */
bool xs_dda_next(xs_dda_t *w, double *t0, double *t1, double *sigma);

/* Majorant of the cell containing p (0 outside the grid). For tests and debugging. */
double xs_majorant_at(const xs_majorant_grid_t *g, xs_vec3_t p);

#endif
