/*
 * A light BVH for choosing one of many lights at a shading point (the light tree of Conty
 * Estevez and Kulla, "Importance Sampling of Many Lights with Adaptive Tree Splitting", 2018,
 * as pbrt-v4's BVHLightSampler and Cycles use it; written here from the paper's description).
 *
 * Built once per world by light.c over the bounded entries of the light table (point, spot,
 * quad lights, emissive spheres and quads) of positive power, up to XS_LIGHT_TREE_LEAF_MAX
 * lights per leaf. Every node keeps a bound of what is below it: an AABB, a power (4 pi times
 * the largest luminance intensity, light_tree.c says why not entry_power), and an orientation
 * cone (axis, theta_o: the normals' spread, theta_e: how far past a normal light still
 * leaves), plus whether any light below is two-sided.
 *
 * Choosing for a point p: at each interior node both children get an importance as seen from
 * p - from the bound for an interior child (power * cos(theta') / d^2, d^2 clamped below by
 * the square of a quarter of the box's diagonal, theta' the angle from p to the cone after
 * removing theta_o and the angle the box subtends), the sum of its lights' own irradiance
 * estimates (xs_light_local_weight) for a leaf - and one uniform number, rescaled after each
 * choice, walks down to a leaf, where it chooses a light in proportion to those estimates.
 * Infinite entries (directional, environment) are chosen apart from the tree, with the fixed
 * probability n_inf / (n_inf + 1) shared uniformly, as pbrt-v4 does. Shading normals are not
 * used (medium vertices have none, and the light table's API takes a point only).
 *
 * Invariants: xs_light_tree_prob(p, entry) walks the stored bit path of `entry`'s leaf with
 * the very floating-point operations xs_light_tree_pick uses, so it returns exactly the
 * probability pick reports; an importance is 0 only where the bound proves no light below can
 * reach p (behind every one-sided quad, outside every spot cone, with a small angular margin),
 * so a light that can contribute at p always has a positive probability. The same u gives the
 * same path.
 */
#ifndef XS_WORKER_LIGHT_TREE_H
#define XS_WORKER_LIGHT_TREE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "worker/vec.h"

/* Lights per leaf. Chosen among them by their exact weights, a leaf of 16 measured best on
 * the 100-lamp road (tests/bench/many_lights.sh, 64 spp: relMSE 9.7e-4 with 1 light per leaf,
 * 7.3e-4 with 8, 5.3e-4 with 16, for about the same CPU time). */
#ifndef XS_LIGHT_TREE_LEAF_MAX
#define XS_LIGHT_TREE_LEAF_MAX 16
#endif

struct xs_light_entry;

/* What a node knows of the lights below it. */
typedef struct xs_light_bounds {
    xs_v3 lo, hi;   /* AABB */
    double power;   /* summed luminance power */
    xs_v3 axis;     /* unit cone axis */
    double theta_o; /* half-angle of the cone holding every emitter normal / spot axis */
    double theta_e; /* how far past theta_o emission reaches (pi/2 for cosine emitters) */
    int two_sided;
} xs_light_bounds_t;

typedef struct xs_light_tree_node {
    xs_light_bounds_t b;
    int32_t second; /* interior: index of the second child (the first is this + 1) */
    int32_t first;  /* leaf: its lights are order[first .. first + count) */
    int32_t count;  /* leaf: how many lights (1 .. XS_LIGHT_TREE_LEAF_MAX); 0 if interior */
} xs_light_tree_node_t;

typedef struct xs_light_tree {
    const struct xs_light_entry *e; /* borrowed: the light table, which outlives the tree */
    xs_light_tree_node_t *nodes;
    size_t n_nodes;
    size_t *order;  /* the tree's entries, leaf by leaf */
    uint64_t *bits; /* per table entry: its path from the root, bit d = side at depth d */
    uint8_t *depth; /* per table entry: path length; 0xff if the entry is not in the tree */
    size_t *inf;    /* the infinite entries */
    size_t n_inf;
    size_t n_entries; /* size of the light table */
    double p_inf;     /* probability of choosing an infinite entry */
} xs_light_tree_t;

/* Builds the tree over entries e[0..n-1] (at most 2^23, so that paths fit 64 bits). Returns
 * 0, or -1 when out of memory or over that size. */
int xs_light_tree_init(xs_light_tree_t *t, const struct xs_light_entry *e, size_t n);
void xs_light_tree_close(xs_light_tree_t *t);

/* The bound of one entry (false for infinite or powerless entries). */
bool xs_light_tree_entry_bounds(const struct xs_light_entry *e, xs_light_bounds_t *b);

/* Importance of a bound as seen from p (>= 0, finite). */
double xs_light_tree_importance(const xs_light_bounds_t *b, xs_v3 p);

/* Chooses an entry for point p with u in [0, 1); *prob gets its probability (0, and the
 * return value meaningless, if nothing can be chosen). */
size_t xs_light_tree_pick(const xs_light_tree_t *t, xs_v3 p, double u, double *prob);

/* The probability that xs_light_tree_pick(p) chooses entry. */
double xs_light_tree_prob(const xs_light_tree_t *t, xs_v3 p, size_t entry);

#endif
