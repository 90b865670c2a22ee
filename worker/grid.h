/*
 * NanoVDB float grids as density fields: loading, validation, trilinear lookup and box bounds.
 *
 * A .nvdb file (NanoVDB's "segment" format: a 16-byte header, per-grid metadata, then the grid
 * buffers; see nanovdb/util/IO.h) is read whole, its first float grid is located and copied to
 * an aligned buffer, and every node of the tree is visited once before the grid is accepted:
 * every offset the lookup code (PNanoVDB.h) can follow must land on a node of the right level
 * inside the grid's buffer, no node may have two parents, and every value must be finite. The
 * buffer is additionally read with PNanoVDB's bounds checks on, so even a file that slipped
 * past validation could not make a lookup read outside it. This is the code the fuzzer drives.
 *
 * Values are placed by the grid's own index-to-world map; voxel (i, j, k) sits at index point
 * (i, j, k) and lookups blend the 8 surrounding voxels trilinearly. Points whose cells have no
 * voxels read the background value. Values below 0 are clamped to 0.
 *
 * Callers: worker/density.c. A grid is immutable after loading and shared between threads.
 */
#ifndef XS_WORKER_GRID_H
#define XS_WORKER_GRID_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/scene.h"

/* Largest .nvdb file accepted (NanoVDB's own reader uses the same chunk size). */
#define XS_GRID_MAX_FILE_BYTES ((size_t)1 << 30)

typedef struct xs_grid xs_grid_t;

/* Reads and validates a .nvdb file. Errors name the path: XS_EBAD_FILE for anything missing,
 * unreadable, corrupt or not a float grid, XS_EUNSUPPORTED for compressed files, XS_ETOO_LARGE
 * above XS_GRID_MAX_FILE_BYTES. */
int xs_grid_load(const char *path, xs_grid_t **out, xs_error_t *err);

/* The same from bytes in memory (borrowed for the call; the grid keeps its own copy). `name`
 * is used in error messages in place of a path. */
int xs_grid_parse(const void *data, size_t len, const char *name, xs_grid_t **out, xs_error_t *err);

void xs_grid_free(xs_grid_t *g);

/* Trilinear density at world point p, clamped to >= 0 (not yet multiplied by any scale). */
double xs_grid_eval(const xs_grid_t *g, xs_vec3_t p);

/* Conservative bound of xs_grid_eval over the closed world box [lo, hi]: the max over every
 * voxel whose trilinear footprint touches the box (the voxels it overlaps and the interpolation
 * support beyond, with a proven margin for the rounding of the world-to-index map) and, where
 * the box reaches it, the background. */
double xs_grid_max_in_box(const xs_grid_t *g, xs_vec3_t lo, xs_vec3_t hi);

/* World box outside which xs_grid_eval is 0: the footprint of every voxel and tile with a
 * positive value. False if the background is positive (the field never ends), and for a grid
 * with no positive value at all (0 everywhere: no box needed). */
bool xs_grid_support(const xs_grid_t *g, xs_vec3_t *lo, xs_vec3_t *hi);

/* Facts about the grid, for logs and tests. */
typedef struct xs_grid_info {
    char name[256];                   /* the grid's (short) name */
    double background;                /* clamped to >= 0 */
    double max_value;                 /* max over all voxels, tiles and the background, >= 0 */
    uint64_t active_voxels;           /* as recorded in the tree */
    xs_vec3_t voxel_size;             /* world units, as recorded in the grid */
    xs_vec3_t world_lo, world_hi;     /* the world bbox recorded in the grid (active values) */
    int32_t root_lo[3], root_hi[3];   /* index bbox recorded in the root (active values) */
    int32_t index_lo[3], index_hi[3]; /* index bbox of the positive values (inclusive) */
    bool has_positive;                /* false: every voxel and tile is <= 0 */
} xs_grid_info_t;

void xs_grid_get_info(const xs_grid_t *g, xs_grid_info_t *info);

/* The grid's index-to-world map applied to index point (x, y, z). */
xs_vec3_t xs_grid_index_to_world(const xs_grid_t *g, double x, double y, double z);

#endif
