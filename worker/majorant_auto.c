/*
 * Choosing the majorant grids (see xs_majorant_grid_init_auto in majorant.h).
 *
 * Tracking walks one grid by DDA and draws tentative collisions from its majorant. A finer
 * walk grid has tighter cells, so fewer collisions, but a ray crosses more cells and each
 * crossing is a DDA step. Thinning by a fine grid decouples the two: the walk may stay coarse
 * (down to one cell, no DDA steps at all), each of its collisions costs a uniform, a logarithm
 * and one fine lookup, and only the share the fine majorant keeps pays for density lookups.
 * The cost of a unit of ray length is modelled as
 *
 *   walked alone:  crossing_ns * X + (draw_ns + density_ns) * mean(walk)
 *   thinned:       crossing_ns * X + (draw_ns + thin_ns) * mean(walk)
 *                                  + density_ns * mean(min(walk, fine))
 *
 * with X the crossings of a ray of isotropic direction (E|d_a| = 1/2 on each axis, so
 * sum_a n_a / (2 ext_a) per unit length, 0 for one cell) and mean() the mean majorant over a
 * grid's cells (all of one volume): the expected collisions per unit length of a ray through it.
 * The model ranks candidates; it does not predict render time.
 *
 * The candidates are nested levels: level 0 has about 4 cells along the longest axis and each
 * next level halves every axis whose cells are at least 3/4 of the longest cell side, so cells
 * stay close to cubes and a level's cells are unions of 1, 2, 4 or 8 cells of the next. All
 * levels up to AUTO_MAX_CELLS cells (fewer when bounding a cell is dear: the modelled build time
 * stays under AUTO_BUILD_NS) are built, fine to coarse tightening: each level's majorant
 * becomes the smaller of its own bound and the largest majorant of the cells of the next level
 * it is made of (both bound the density over the cell, so the smaller one does too). The
 * one-cell grid is pooled from level 0 the same way. The finest level is the thinning grid.
 *
 * Pooling covers a coarse cell grown by CELL_PAD of a fine cell on each side instead of a
 * coarse one; the pad only has to cover rounding in the walk's point-to-cell attribution
 * (relative errors near 1e-16), which both are far above.
 *
 * The choice depends on the scene only (fixed constants, no timing), so every process that
 * builds the same scene gets the same grids, and images stay independent of how they were
 * rendered.
 */
#include "worker/majorant.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Cells of level 0 along the longest axis. */
#define AUTO_BASE_RES 4

/* No level with more cells than this is built (2^17: about 0.04-0.15 s for fBm noise, and a
 * fine grid of 512 KiB). */
#define AUTO_MAX_CELLS ((size_t)1 << 17)

/* Modelled build time the levels may take together, in ns (bound_ns per cell of all levels;
 * the finest holds about 7/8 of them): keeps scenes of many blobs from building for seconds. */
#define AUTO_BUILD_NS 2e8

/* Levels of at most this many cells bound their cells with splitting (xs_density_bound with
 * XS_DENSITY_BOUND_FULL raw bounds); finer levels with the raw bound alone, which their small
 * cells make tight (and which is about 10 times cheaper for fBm noise). */
#define AUTO_SPLIT_CELLS 2048

/* An axis is refined with the next level while its cells are at least this share of the
 * longest cell side. */
#define AUTO_REFINE_SHARE 0.75

/* Default cost of one cell crossing of the DDA, in ns (test_majorant's DDA timing on this code:
 * about 11 ns a crossing in a run, 20 when the majorant changes at every crossing). */
#define AUTO_CROSSING_NS 15.0

static size_t cells_of(const int n[3])
{
    return (size_t)n[0] * (size_t)n[1] * (size_t)n[2];
}

static double mean_of(const xs_majorant_grid_t *g)
{
    size_t cells = cells_of(g->n);
    double sum = 0;
    for (size_t i = 0; i < cells; i++)
        sum += g->sigma[i];
    return sum / (double)cells;
}

static double crossings_of(const xs_majorant_grid_t *g, const double ext[3])
{
    double x = 0;
    if (cells_of(g->n) > 1)
        for (int a = 0; a < 3; a++)
            x += 0.5 * g->n[a] / ext[a];
    return x;
}

/* Index of the cell of grid n that contains cell (i, j, k) of the nested grid m. */
static size_t parent_of(const int n[3], const int m[3], int i, int j, int k)
{
    size_t pi = (size_t)(i / (m[0] / n[0])), pj = (size_t)(j / (m[1] / n[1])),
           pk = (size_t)(k / (m[2] / n[2]));
    return (pk * (size_t)n[1] + pj) * (size_t)n[0] + pi;
}

/* Mean over the fine cells of min(fine, walk cell containing it). */
static double mean_thinned(const xs_majorant_grid_t *walk, const xs_majorant_grid_t *fine)
{
    const int *m = fine->n;
    double sum = 0;
    size_t f = 0;
    for (int k = 0; k < m[2]; k++)
        for (int j = 0; j < m[1]; j++)
            for (int i = 0; i < m[0]; i++, f++) {
                float w = walk->sigma[parent_of(walk->n, m, i, j, k)], v = fine->sigma[f];
                sum += v < w ? v : w;
            }
    return sum / (double)cells_of(m);
}

/* Level 0's cells per axis. */
static void base_dims(const double ext[3], int n[3])
{
    double longest = fmax(ext[0], fmax(ext[1], ext[2]));
    for (int a = 0; a < 3; a++) {
        long c = lround(AUTO_BASE_RES * (ext[a] / longest));
        n[a] = c < 1 ? 1 : (int)c;
    }
}

/* The next level's cells per axis. */
static void next_dims(const double ext[3], const int n[3], int next[3])
{
    double longest_cell = 0;
    for (int a = 0; a < 3; a++)
        longest_cell = fmax(longest_cell, ext[a] / n[a]);
    for (int a = 0; a < 3; a++)
        next[a] = ext[a] / n[a] >= AUTO_REFINE_SHARE * longest_cell ? 2 * n[a] : n[a];
}

/* coarse = min(coarse, max over the cells of the nested grid fine that it is made of). */
static void pool_into(xs_majorant_grid_t *coarse, const xs_majorant_grid_t *fine)
{
    const int *m = fine->n;
    size_t cells = cells_of(coarse->n);
    float *mx = calloc(cells, sizeof *mx);
    if (!mx)
        return; /* tightening is optional: the coarse bounds stand */
    size_t f = 0;
    for (int k = 0; k < m[2]; k++)
        for (int j = 0; j < m[1]; j++)
            for (int i = 0; i < m[0]; i++, f++) {
                size_t c = parent_of(coarse->n, m, i, j, k);
                mx[c] = fine->sigma[f] > mx[c] ? fine->sigma[f] : mx[c];
            }
    double max_sigma = 0;
    for (size_t c = 0; c < cells; c++) {
        coarse->sigma[c] = mx[c] < coarse->sigma[c] ? mx[c] : coarse->sigma[c];
        max_sigma = coarse->sigma[c] > max_sigma ? coarse->sigma[c] : max_sigma;
    }
    coarse->max_sigma = max_sigma;
    free(mx);
}

int xs_majorant_grid_init_auto(xs_majorant_grid_t *walk, xs_majorant_grid_t *fine, xs_vec3_t lo,
                               xs_vec3_t hi, const xs_majorant_source_t *src, size_t n_src,
                               const xs_majorant_model_t *model, xs_majorant_choice_t *choice,
                               xs_error_t *err)
{
    *walk = (xs_majorant_grid_t){0};
    *fine = (xs_majorant_grid_t){0};
    xs_majorant_choice_t local;
    if (!choice)
        choice = &local;
    *choice = (xs_majorant_choice_t){0};
    const double ext[3] = {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z};

    /* Slot 0: one cell; slots 1..: levels 0.. up to the cell limit. */
    xs_majorant_grid_t g[XS_MAJORANT_LEVELS_MAX] = {0};
    int n_slots = 0, rc = 0;
    int dims[3] = {1, 1, 1};
    while (n_slots < XS_MAJORANT_LEVELS_MAX) {
        /* Coarse levels are few cells, and pooling cannot make them as tight as splitting
         * does; fine levels are tight from their size, and many. */
        int effort = cells_of(dims) <= AUTO_SPLIT_CELLS ? XS_DENSITY_BOUND_FULL : 1;
        rc = xs_majorant_grid_build(&g[n_slots], lo, hi, dims, src, n_src, effort, err);
        if (rc)
            goto fail;
        n_slots++;
        int next[3];
        if (n_slots == 1)
            base_dims(ext, next);
        else
            next_dims(ext, dims, next);
        if (cells_of(next) > AUTO_MAX_CELLS || cells_of(next) == cells_of(dims) ||
            (double)cells_of(next) * (8.0 / 7.0) * model->bound_ns > AUTO_BUILD_NS)
            break;
        memcpy(dims, next, sizeof dims);
    }
    for (int l = n_slots - 2; l >= 0; l--)
        pool_into(&g[l], &g[l + 1]);

    const double crossing_ns = model->crossing_ns > 0 ? model->crossing_ns : AUTO_CROSSING_NS;
    const xs_majorant_grid_t *finest = &g[n_slots - 1];
    int best = 0;
    bool best_thin = false;
    double best_cost = INFINITY;
    for (int l = 0; l < n_slots; l++) {
        double x = crossings_of(&g[l], ext), mean = mean_of(&g[l]);
        double plain = crossing_ns * x + (model->draw_ns + model->density_ns) * mean;
        double thin = INFINITY, mean_t = mean;
        if (l < n_slots - 1) {
            mean_t = mean_thinned(&g[l], finest);
            thin = crossing_ns * x + (model->draw_ns + model->thin_ns) * mean +
                   model->density_ns * mean_t;
        }
        memcpy(choice->n[l], g[l].n, sizeof g[l].n);
        choice->mean[l] = mean;
        choice->cost[l] = plain;
        choice->cost_thin[l] = thin;
        choice->mean_thin[l] = mean_t;
        if (plain < best_cost) {
            best_cost = plain;
            best = l;
            best_thin = false;
        }
        if (thin < best_cost) {
            best_cost = thin;
            best = l;
            best_thin = true;
        }
    }
    choice->levels = n_slots;
    choice->chosen = best;
    choice->thinned = best_thin;
    *walk = g[best];
    g[best].sigma = NULL;
    if (best_thin) {
        *fine = g[n_slots - 1];
        g[n_slots - 1].sigma = NULL;
    }
fail:
    for (int l = 0; l < n_slots; l++)
        xs_majorant_grid_close(&g[l]);
    return rc;
}
