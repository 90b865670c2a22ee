/*
 * Density fields of SCENE.md: constant, height_exp, linear, noise (fBm), blobs and NanoVDB
 * grids. A field is built once from its xs_density_t (grids are read from disk here) and is
 * then immutable and shared by all render threads.
 *
 * Besides point evaluation, every field answers a *conservative* bound over a box:
 * xs_density_max_in_box(f, lo, hi) >= density(x) for every x in the box. The majorant grid
 * is built from these bounds, so delta and ratio tracking stay unbiased; a bound that is too
 * low is a bug, a bound that is too high only costs speed.
 *
 * Densities are >= 0 everywhere and finite. The medium's bounding box is applied by the caller
 * (worker/medium.c), not here.
 */
#ifndef XS_WORKER_DENSITY_H
#define XS_WORKER_DENSITY_H

#include <stdbool.h>

#include "proto/scene.h"

typedef struct xs_density_field xs_density_field_t;

/* Builds a field. For grids this reads and validates the .nvdb file (a float grid, with a
 * size limit and a clear error for anything else). The desc pointer is not kept. */
int xs_density_field_new(const xs_density_t *desc, xs_density_field_t **out, xs_error_t *err);
void xs_density_field_free(xs_density_field_t *f);

/* Density at world point p. */
double xs_density_eval(const xs_density_field_t *f, xs_vec3_t p);

/* Conservative upper bound of the density over the closed box [lo, hi]: exact for constant,
 * height_exp and linear fields; for noise and several blobs refined by splitting the box until
 * it is within 2% of the field's scale of a value attained (density.c), with at most 16 raw
 * bounds; for grids the largest voxel the box can reach. */
double xs_density_max_in_box(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi);

/* The same with at most max_bounds raw bounds (below 3: the raw bound alone, no splitting;
 * XS_DENSITY_BOUND_FULL or more: as xs_density_max_in_box), for callers that bound many small
 * boxes and prefer speed to the last few percent. */
#define XS_DENSITY_BOUND_FULL 16
double xs_density_bound(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi, int max_bounds);

/* A lower bound of the density over the closed box [lo, hi] from the field's structure
 * (no splitting): exact for constant, height_exp and linear fields, the sum of each noise
 * octave's exact minimum or of each blob's value at its farthest box point, 0 for grids. The
 * residual ratio tracker's control (residual.h) is built from it; a bound that is too low
 * only costs noise there. */
double xs_density_min_in_box(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi);

/* True for fields whose integral along any segment inside the box [lo, hi] has a closed form
 * (xs_density_line_integral): constant, linear, and height_exp where it stays below its
 * exponent clamp. */
bool xs_density_has_line_integral(const xs_density_field_t *f, xs_vec3_t lo, xs_vec3_t hi);

/* The integral of the density along o + t d over [t0, t1] (d need not be unit; the result is
 * in units of t), in closed form. False where there is none (other fields, or a height_exp
 * segment that reaches the evaluation's exponent clamp): then *out is meaningless. */
bool xs_density_line_integral(const xs_density_field_t *f, xs_vec3_t o, xs_vec3_t d, double t0,
                              double t1, double *out);

/* What one xs_density_eval costs, in ns: a model from test_density's timings on this code,
 * for choosing the majorant grid's resolution (a fixed figure, so the choice is deterministic). */
double xs_density_eval_cost_ns(const xs_density_field_t *f);

/* The same for the raw bound of a majorant cell (xs_density_bound with max_bounds 1). */
double xs_density_bound_cost_ns(const xs_density_field_t *f);

/* True for a constant field (the renderer then uses closed forms); *value gets the constant. */
bool xs_density_is_constant(const xs_density_field_t *f, double *value);

/* Box outside which the density is 0 (a grid's world bounding box, blobs' 4-radius spheres
 * when every blob is small). Returns false if the field has no finite support. */
bool xs_density_support(const xs_density_field_t *f, xs_vec3_t *lo, xs_vec3_t *hi);

#endif
