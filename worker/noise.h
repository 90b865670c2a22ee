/*
 * Fractal value noise (fBm) for the `noise` density of SCENE.md, with exact box bounds.
 *
 * Each octave is *value* noise: pseudo-random values in [-1, 1) on the integer lattice, taken
 * from an integer hash of (ix, iy, iz, octave, seed), blended with quintic weights in [0, 1]
 * that sum to 1. Inside a lattice cell the noise is therefore a multilinear function of the
 * three fade weights, which is what lets xs_fbm_bound give each octave's exact extreme over any
 * box from the vertices of the box's pieces in the lattice cells (the proof is in noise.c), and
 * sum them, a bound that is provably conservative. fBm sums `octaves`
 * octaves at lacunarity 2 and gain 0.5 and divides by the sum of the gains, so it stays in
 * [-1, 1]. Everything is integer hashing and IEEE arithmetic, so a seed gives the same field
 * on every platform (no rand(), no tables built at start-up). Lattice coordinates are clamped
 * to +-2^30 cells, far outside any scene.
 *
 * Callers: worker/density.c (eval on the render hot path, bounds for the majorant grid).
 * An xs_fbm_t is immutable after xs_fbm_init and may be shared between threads.
 */
#ifndef XS_WORKER_NOISE_H
#define XS_WORKER_NOISE_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/scene.h"

#define XS_FBM_MAX_OCTAVES 16

/* Bound of a box that overlaps more lattice cells than this (per octave) falls back to the
 * octave's global range, so a bound query never costs more than this many cells an octave. */
#define XS_FBM_BOUND_MAX_CELLS 4096

typedef struct xs_fbm {
    int octaves;                       /* 1..XS_FBM_MAX_OCTAVES */
    double freq[XS_FBM_MAX_OCTAVES];   /* frequency * 2^o */
    double weight[XS_FBM_MAX_OCTAVES]; /* 0.5^o / sum of the gains */
    uint32_t seed[XS_FBM_MAX_OCTAVES]; /* per-octave hash key derived from (seed, o) */
} xs_fbm_t;

/* Sets up fBm(frequency * x) with the given octave count (clamped to 1..XS_FBM_MAX_OCTAVES;
 * the scene parser has already rejected anything outside) and seed. frequency must be > 0. */
void xs_fbm_init(xs_fbm_t *n, int octaves, double frequency, uint64_t seed);

/* fBm at world point p, in [-1, 1]. */
double xs_fbm_eval(const xs_fbm_t *n, xs_vec3_t p);

/* Conservative bound of fBm over the closed box [lo, hi] (world units): with upper, a value
 * >= xs_fbm_eval at every point of the box; otherwise a value <= every such point. It is the
 * sum over octaves of weight times the octave's exact extreme over the box (plus a 1e-12
 * rounding margin each), so it is tight when one octave dominates or the box is small against
 * the finest octave's lattice, and otherwise above the true extreme by up to the octaves'
 * disagreement about where it lies. */
double xs_fbm_bound(const xs_fbm_t *n, xs_vec3_t lo, xs_vec3_t hi, bool upper);

/* One octave's lattice value in [-1, 1), exposed for tests. */
double xs_fbm_lattice(const xs_fbm_t *n, int octave, int64_t ix, int64_t iy, int64_t iz);

#endif
