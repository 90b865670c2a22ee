/*
 * Everything the integrator needs about one scene, built once per process from an
 * xs_scene_t and then shared read-only by all render threads: Embree geometry, the light
 * table, the media with their majorant grid, and the camera basis.
 */
#ifndef XS_WORKER_WORLD_H
#define XS_WORKER_WORLD_H

#include "proto/scene.h"
#include "worker/geometry.h"
#include "worker/glow.h"
#include "worker/light.h"
#include "worker/lighttrace.h"
#include "worker/medium.h"

typedef struct xs_camera_rt {
    xs_v3 eye, forward, right, up;
    double tan_half_fov, aspect;
    int width, height;
} xs_camera_rt_t;

typedef struct xs_world_opts {
    xs_media_opts_t media;
    int no_equiangular; /* benchmarks and tests: disable equiangular sampling */
    int no_glow;        /* benchmarks and tests: disable the glow strategy (glow.h) */
} xs_world_opts_t;

typedef struct xs_world {
    const xs_scene_t *scene; /* borrowed: must outlive the world */
    xs_geom_t *geom;
    xs_lights_t lights;
    xs_media_t media;
    xs_camera_rt_t camera;
    bool equiangular;    /* media and point/spot lights present */
    double ref_majorant; /* the reference estimator's global majorant (integrator_ref.c) */
    xs_lt_t lt;          /* light tracing of caustics (lighttrace.h) */
    xs_glow_t glow;      /* directions towards point lights' glow in media (glow.h) */
} xs_world_t;

int xs_world_new(const xs_scene_t *scene, const xs_world_opts_t *opts, xs_world_t **out,
                 xs_error_t *err);
void xs_world_free(xs_world_t *w);

/* The shadow segment from x (on a surface of geometric normal n, or a free point if n is
 * zero) to a light sample: between the two points, offset at both ends (xs_geom_segment), or
 * out to infinity for directional and environment samples. False if it is empty. */
bool xs_world_light_segment(const xs_world_t *w, xs_v3 x, xs_v3 n, const xs_light_sample_t *ls,
                            xs_geom_seg_t *seg);

/* Primary ray through film position (fx, fy) in pixels (row 0 at the top): unit direction. */
static inline xs_v3 xs_camera_dir(const xs_camera_rt_t *c, double fx, double fy)
{
    double sx = (2.0 * fx / c->width - 1.0) * c->tan_half_fov * c->aspect;
    double sy = (1.0 - 2.0 * fy / c->height) * c->tan_half_fov;
    return xs_v3_norm(
        xs_v3_add(c->forward, xs_v3_add(xs_v3_scale(c->right, sx), xs_v3_scale(c->up, sy))));
}

#endif
