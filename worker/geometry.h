/*
 * Scene geometry on Embree 3: one device per process, one scene committed once and then
 * shared read-only by all render threads. Spheres are RTC_GEOMETRY_TYPE_SPHERE_POINT, quads
 * RTC_GEOMETRY_TYPE_QUAD, meshes RTC_GEOMETRY_TYPE_TRIANGLE; quad lights are geometry too
 * (visible, opaque, emitting on one side). The scene is built in robust mode so that rays
 * along edges of closed meshes and through quad seams do not leak.
 *
 * Every ray is checked finite before it reaches Embree; a non-finite ray counts as a miss and
 * is counted in xs_geom_t.bad_rays so the renderer can report it.
 *
 * Precision. Embree works in single precision; everything else here is double. Embree sees
 * the scene rebased on the camera's eye (every vertex and ray origin has the eye subtracted in
 * double before it is rounded to float), so a scene far from the world origin is held exactly
 * as well as the same scene near it, and the float error of a point grows only with its
 * distance from the camera, where a pixel covers proportionally more anyway. Hit points are
 * recomputed in double and put back on the surface (the exact sphere; the plane of the quad or
 * of the float triangle), so their remaining error is the rounding of the geometry to float:
 * at most 2^-24 of the point's rebased coordinates per vertex, plus the error of Embree's own
 * float test. XS_GEOM_ERR_REL bounds all of it, relative to the largest rebased coordinate of
 * the point, with a tenfold margin; rays leave surfaces from points offset by that bound, and
 * rays between two points (xs_geom_segment) are offset at both ends by it and stop short of
 * the far end by it, so that neither end's own surface can occlude the segment.
 */
#ifndef XS_WORKER_GEOMETRY_H
#define XS_WORKER_GEOMETRY_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#include "proto/scene.h"
#include "worker/mesh.h"
#include "worker/vec.h"

typedef struct xs_hit {
    double t;
    xs_v3 p;      /* hit point, computed in double from the ray */
    xs_v3 ng;     /* unit geometric normal (facing is not adjusted) */
    xs_v3 ns;     /* unit shading normal, same hemisphere as ng */
    int material; /* material index, or -1 for a light's own surface */
    int light;    /* index into the scene's lights if the surface is a quad light, else -1 */
    int shape;    /* index into the scene's shapes, or -1 for a quad light */
    unsigned geom_id, prim_id;
} xs_hit_t;

typedef struct xs_geom xs_geom_t;

/* Builds the Embree scene from the scene's shapes and quad lights; loads meshes. */
int xs_geom_new(const xs_scene_t *scene, xs_geom_t **out, xs_error_t *err);
void xs_geom_free(xs_geom_t *g);

/* Closest hit of o + t d, t in (tmin, tmax). d need not be unit (t is in units of |d|). */
bool xs_geom_intersect(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax,
                       xs_hit_t *hit);
/* True if anything is hit in (tmin, tmax). */
bool xs_geom_occluded(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax);

/* Bounding box of all geometry (empty scene: lo > hi). */
void xs_geom_bounds(const xs_geom_t *g, xs_v3 *lo, xs_v3 *hi);

/* The float error of a surface point, relative to its largest coordinate as Embree sees it
 * (rebased on the camera): 2^-24 per rounding, about 30 roundings' worth for the vertices, the
 * ray origin and direction and Embree's watertight test, and a tenfold margin on that. */
#define XS_GEOM_ERR_REL 2e-5

/* The error bound of a surface point p: XS_GEOM_ERR_REL times its largest rebased coordinate,
 * plus an absolute floor of 1e-7 of the scene's diagonal. */
double xs_geom_error(const xs_geom_t *g, xs_v3 p);

/* A ray origin offset off a surface at p with unit normal n by the error bound, on the side of
 * direction w. */
xs_v3 xs_geom_offset(const xs_geom_t *g, xs_v3 p, xs_v3 n, xs_v3 w);

/* A segment between two points, for shadow rays and connections. */
typedef struct xs_geom_seg {
    xs_v3 o;     /* start, offset off the first point's surface */
    xs_v3 d;     /* unit direction */
    double tmax; /* length to test: up to the offset far end, less the error bound */
} xs_geom_seg_t;

/* The segment from p (on a surface of unit normal np, or a free point if np is zero) to q (on
 * a surface of unit normal nq, or a point light if nq is zero): both ends offset by their error
 * bounds towards each other's side, aimed from the offset start at the offset end and stopped
 * XS_GEOM_ERR_REL of its length short of it, so that neither p's nor q's own surface can
 * occlude it (pbrt-v4's SpawnRayTo, with this module's error bound). False if the segment is
 * empty (p and q too close to tell apart). */
bool xs_geom_segment(const xs_geom_t *g, xs_v3 p, xs_v3 np, xs_v3 q, xs_v3 nq, xs_geom_seg_t *seg);

/* A ray from p (surface normal np, or zero) in unit direction w to infinity. */
void xs_geom_ray_out(const xs_geom_t *g, xs_v3 p, xs_v3 np, xs_v3 w, xs_geom_seg_t *seg);

/* World bounds of mesh shape `shape` (scene shape index); false if it is not a loaded mesh. */
bool xs_geom_mesh_bounds(const xs_geom_t *g, int shape, xs_v3 *lo, xs_v3 *hi);

/* A message naming the first shape that single precision cannot hold where it is (its
 * error bound over 10% of its size), or NULL. The renderer still renders; callers print it. */
const char *xs_geom_warning(const xs_geom_t *g);

/* Number of rays refused for being non-finite so far. */
uint64_t xs_geom_bad_rays(const xs_geom_t *g);

/* Triangles and degenerate triangles dropped, over all meshes. */
void xs_geom_stats(const xs_geom_t *g, size_t *n_triangles, size_t *n_degenerate);

#endif
