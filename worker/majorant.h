/*
 * The majorant grid: a coarse regular grid over the media's domain storing, per cell, one
 * scalar sigma_maj >= sigma_t(x, channel) for every point x in the cell and every RGB
 * channel (the max over channels), so that null-collision weights (1 - sigma_t/sigma_maj)
 * are in [0, 1]. Delta tracking and ratio tracking walk it with a 3D-DDA (Amanatides & Woo
 * 1987), sampling each cell with its own majorant, so empty cells cost one DDA step and thin
 * cells few lookups.
 *
 * Built once per scene, immutable afterwards, shared by threads.
 */
#ifndef XS_WORKER_MAJORANT_H
#define XS_WORKER_MAJORANT_H

#include <stdbool.h>
#include <stddef.h>

#include "density.h"
#include "xform.h"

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
    xs_vec3_t lo, hi;       /* grid box */
    int n[3];               /* cells per axis, >= 1 */
    xs_vec3_t cell;         /* cell size per axis */
    float *sigma;           /* n[0]*n[1]*n[2] majorants, x fastest; rounded up to float */
    double max_sigma;       /* max over all cells */
} xs_majorant_grid_t;

/*
 * Builds the grid over [lo, hi] with at most max_res cells along the longest axis (others in
 * proportion, at least 1). Each cell's value = sum over sources overlapping the cell of
 * sigma_t_max * density bound over (cell intersect source box), rounded up when stored as
 * float. Sources outside [lo, hi] are ignored.
 */
int xs_majorant_grid_init(xs_majorant_grid_t *g, xs_vec3_t lo, xs_vec3_t hi, int max_res,
                          const xs_majorant_source_t *src, size_t n_src, xs_error_t *err);
void xs_majorant_grid_close(xs_majorant_grid_t *g);

/* A DDA walk of a ray over the grid. */
typedef struct xs_dda {
    const xs_majorant_grid_t *g;
    int cell[3];
    int step[3];
    double t_next[3];   /* ray parameter where the next cell boundary on each axis is crossed */
    double t_delta[3];  /* ray parameter per cell on each axis (inf for a zero component) */
    double t;           /* start of the current cell */
    double t_end;       /* end of the ray's overlap with the grid, clipped to tmax */
    bool done;
    double o[3], d[3];  /* the ray: crossings are computed from cell boundaries, not
                           accumulated from t_delta, so they cannot drift */
} xs_dda_t;

/*
 * Starts a walk of o + t d, t in [tmin, tmax] (d need not be unit). Returns false if the
 * ray misses the grid box in that range.
 */
bool xs_dda_init(xs_dda_t *w, const xs_majorant_grid_t *g, xs_vec3_t o, xs_vec3_t d,
                 double tmin, double tmax);

/*
 * Yields the next segment [*t0, *t1) with majorant *sigma, in increasing t. Adjacent cells
 * with majorant 0 are merged into one segment, so empty space costs one call. Returns false
 * when the walk is over.
 */
bool xs_dda_next(xs_dda_t *w, double *t0, double *t1, double *sigma);

/* Majorant of the cell containing p (0 outside the grid). For tests and debugging. */
double xs_majorant_at(const xs_majorant_grid_t *g, xs_vec3_t p);

#endif
