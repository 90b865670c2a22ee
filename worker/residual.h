/*
 * Transmittance of tracked media by residual ratio tracking (Novák, Selle and Jarosz 2014).
 *
 * Ratio tracking estimates T = exp(-int sigma_t) as a product of (1 - sigma_t(x_i) / mu) over
 * the points of a Poisson process of rate mu. Its relative variance is exp(int sigma_t^2 / mu)
 * - 1: against a tight majorant (mu close to sigma_t) that is e^tau - 1, which is what made
 * shadow rays through thick fog noisy once the majorants got tight. Splitting sigma_t into a
 * control c <= sigma_t, integrated in closed form, and a residual sigma_t - c, tracked at a
 * rate mu that bounds it, gives
 *     T = exp(-int c) * prod (1 - (sigma_t(x_i) - c) / mu),
 * unbiased for any control (the Poisson estimator's mean does not depend on it), with relative
 * variance exp(int (sigma_t - c)^2 / mu) - 1 and int mu expected density lookups. Each factor
 * lies in [0, 1] where the bounds hold, so an estimate never exceeds exp(-int c) <= 1. (A
 * control midway between the bounds halves the rate and the variance's exponent, but its
 * factors reach 2, and their products made fireflies: balls_a at 8 spp had a pixel 12x the
 * reference's brightest.)
 *
 * Media whose density has a closed-form line integral (constant, height_exp, linear: density.h)
 * are their own control: their optical depth is computed exactly, they never need a lookup
 * and add no variance. For the others, the control grid: per cell, c (RGB) a lower bound of
 * sigma_t over the cell (xs_density_min_in_box) and mu its distance to an upper bound
 * (xs_density_bound), so that both the collisions and the variance scale with how much the
 * density varies inside a cell rather than with how much there is. The resolution is chosen
 * once per scene by a fixed cost model (no timing, so every process gets the same grid): a
 * DDA crossing per cell against mu's density lookups and the variance they bring.
 *
 * Built once per scene, immutable afterwards, shared by threads.
 */
#ifndef XS_WORKER_RESIDUAL_H
#define XS_WORKER_RESIDUAL_H

#include "worker/medium.h"

typedef struct xs_residual {
    bool *analytic;        /* per medium: its optical depth is integrated in closed form */
    bool tracked;          /* some medium is not: the grid below is walked */
    int level;             /* cells along the domain's longest axis */
    xs_majorant_grid_t mu; /* per cell: the residual rate (the DDA walks it) */
    float *control;        /* per cell: the control extinction, RGB (3 floats, cell order) */
    double mean_mu;        /* over the cells */
    double mean_control;   /* over the cells, the channels' mean */
} xs_residual_t;

/* Builds the control grid for tracked media M (M->pc false), over M's domain. */
int xs_residual_init(xs_residual_t *r, const xs_media_t *M, xs_error_t *err);
void xs_residual_close(xs_residual_t *r);

/* Transmittance along o + t d (d unit), t in [0, tmax]; one uniform for the first collision,
 * then one per collision and per Russian roulette decision, as ratio tracking draws them. */
xs_v3 xs_residual_transmittance(const xs_residual_t *r, const xs_media_t *M, xs_v3 o, xs_v3 d,
                                double tmax, xs_sampler_t *s);

#endif
