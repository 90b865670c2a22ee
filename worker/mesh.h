/*
 * Triangle meshes from PLY and OBJ files, imported through assimp's C API (assimp/cimport.h),
 * flattened into one vertex and index array in world space (the shape's transform applied:
 * scale, then rotate about x, y, z in that order, then translate).
 *
 * Loading refuses, with an error that names the field and the file: a missing or unreadable
 * file, a file assimp cannot parse, a mesh with no triangles, non-finite vertices, more than
 * XS_MESH_MAX_TRIANGLES triangles or vertices (allocation bombs in tiny files are checked
 * against the file size before anything is allocated where the format allows). Degenerate
 * triangles (zero area) are kept out of the index array and counted.
 */
#ifndef XS_WORKER_MESH_H
#define XS_WORKER_MESH_H

#include <stddef.h>
#include <stdint.h>

#include "proto/scene.h"
#include "worker/xform.h"

#define XS_MESH_MAX_TRIANGLES (1u << 26)

typedef struct xs_mesh {
    float *positions;  /* 3 floats per vertex, world space minus the load's base */
    float *normals;    /* 3 floats per vertex (unit), or NULL if the file had none */
    uint32_t *indices; /* 3 per triangle */
    size_t n_vertices;
    size_t n_triangles;
    size_t n_degenerate; /* dropped triangles */
} xs_mesh_t;

/* Loads `path` (already confined by the scene parser) with transform t. The positions are
 * stored relative to `base` (subtracted in double before rounding to float, so that a mesh far
 * from the world origin keeps its precision; geometry.c passes the camera's eye). `field` names
 * the scene field for errors, e.g. "shapes[2].file". */
int xs_mesh_load(const char *path, const xs_transform_t *t, xs_vec3_t base, const char *field,
                 xs_mesh_t *out, xs_error_t *err);
void xs_mesh_close(xs_mesh_t *m);

#endif
