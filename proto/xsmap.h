/*
 * From maps to samples: the XS-map (DESIGN.md §4) and the per-pixel sample counts of each
 * rendering mode.
 *
 *   XS = op(wx X, ws S):  add: XS = wx X + ws S
 *                         mul: XS = X^wx * S^ws   (weights as exponents, so (1, 1, mul) is
 *                              X * S, "saliency modulated by the decay of light")
 *   both clamped to [0, 1].
 *   spp(p) = clamp(ceil(XS(p) * max_spp), min_spp, max_spp);  gold: max_spp everywhere.
 *   That linear rule is the paper's ("the maximum number of rays per pixel ... weighted by the
 *   corresponding value in the XS-map") and the default. Optionally spp_gamma g != 1 uses
 *   XS(p)^g in its place (g > 1 spends less on mid-grey XS, g < 1 more); the XS map itself is
 *   unchanged, and xs-adaptive's budget is what xs spends under the same rule.
 *   Modes x and s are xs with weights (1, 0) and (0, 1).
 *
 * xs-adaptive (beyond the paper): a pilot pass of n0 = max(min_spp, 2) samples per pixel gives
 * each pixel's noise weight v(p) = c^(2/3), c the standard deviation one sample leaves on the
 * display (luminance through the slope of a gamma-2.2 encoding of [0, 1]; worker/prepass.c),
 * smoothed over 3x3 pixels: spp in proportion to c^(2/3) minimises the mean display error
 * sum c / sqrt(spp) for a fixed total. The render keeps the pilot's samples.
 * The budget is the total that `xs` would spend, sum_p spp_xs(p), unless given. Every pixel
 * keeps its n0 pilot samples; the rest of the budget is shared in proportion to
 * w(p) = XS(p) * v(p), capped at max_spp per pixel (water-filling: what a capped pixel cannot
 * take goes to the others), and rounded so the total is exact: floors first, then one more
 * sample to the pixels with the largest remainders (ties by pixel index).
 */
#ifndef XS_WORKER_XSMAP_H
#define XS_WORKER_XSMAP_H

#include <stddef.h>
#include <stdint.h>

#include "proto/error.h"
#include "proto/vocab.h"

/* The version of the prepass's cost model (worker/cost.h) that the maps' xs.cost channel and
 * attributes follow, stored as xs.cost_model; bumped whenever the model or its weights change,
 * so the daemon recomputes cached maps of another (daemon/prepass.c). */
#define XS_COST_MODEL 2

typedef struct xs_sampling {
    xs_mode_t mode;
    int max_spp, min_spp;
    double wx, ws;
    xs_op_t op;
    uint64_t budget;  /* xs-adaptive: total samples; 0 = what xs would spend */
    double spp_gamma; /* spp from XS^spp_gamma; 0 or 1: the paper's linear rule */
} xs_sampling_t;

/* The weights a mode actually uses (x and s override the given ones). */
void xs_sampling_weights(const xs_sampling_t *s, double *wx, double *ws);

/* XS of one pixel. */
double xs_combine(double x, double s, double wx, double ws, xs_op_t op);

/* spp of one pixel from its XS value. */
int xs_spp_from_xs(double xs, int min_spp, int max_spp);

/* Fills xs_out (may be NULL) and spp_out (n pixels) for modes gold, xs, x and s. X and S may
 * be NULL for gold. */
void xs_spp_map(const xs_sampling_t *s, const float *X, const float *S, size_t n, float *xs_out,
                uint16_t *spp_out);

/*
 * xs-adaptive allocation over a width x height image. XS: the XS-map; rel_var: per-pixel
 * noise weight from the pilot (already smoothed); n0 pilot samples per pixel. Writes the
 * final sample count per pixel (including the pilot) and returns the total allocated.
 */
uint64_t xs_adaptive_allocate(const xs_sampling_t *s, const float *XS, const float *rel_var,
                              int width, int height, int n0, uint64_t budget, uint16_t *spp_out);

/*
 * The spp map of any mode (the one place the daemon's tiling and the worker's tiles get it
 * from): xs_spp_map for gold, xs, x and s; for xs-adaptive the XS-map and spp of mode xs, then
 * xs_adaptive_allocate of s->budget (0: the total mode xs gives) over rel_var, with pilot_spp
 * pilot samples per pixel (the maps' xs.pilot_spp; 2 when negative, at most max_spp).
 * xs_out may be NULL except for xs-adaptive.
 */
void xs_spp_map_mode(const xs_sampling_t *s, const float *X, const float *S, const float *rel_var,
                     int pilot_spp, int width, int height, float *xs_out, uint16_t *spp_out);

#endif
