/*
 * Light tracing for caustics: light from point, spot and area lights that reaches diffuse
 * surfaces and media through glossy vertices (the chrome sphere's reflected spot on the floor).
 *
 * A camera path with next-event estimation finds such light only when a continuation happens
 * to hit the narrow highlight, which is what makes fireflies; a path started at the light and
 * reflected by the glossy lobe finds it with a weight that barely varies. The two estimators
 * split the paths between them exactly (a partition of path space, no MIS needed):
 *
 *   Write a path camera -> x1 -> ... -> xk -> light. It belongs to light tracing when the
 *   light is a point, spot or area light (quad lights, emissive spheres and quads: every
 *   entry of light.h's table but directional and environment lights), xk (the vertex next to
 *   the light) is glossy, and x1 (the vertex the camera sees) is not: a diffuse surface or a
 *   scattering event in a medium, unless that event is next to the eye
 *   (xs_lt_near_camera). Every other path belongs to the path tracer.
 *
 * So at glossy vertices of paths whose first vertex was not glossy, the path tracer skips
 * next-event estimation of those lights and the light of those emitters its continuation
 * hits (xs_lt_light_tracings), and the light tracer emits
 * only towards glossy shapes, stops unless the first thing the light meets is a glossy surface,
 * and connects to the camera only from non-glossy vertices. Paths through mirrors and glass
 * (delta vertices, which next-event estimation could never connect to a point light) were
 * missing altogether before; they belong to light tracing now.
 *
 * "Glossy" is a property of the material alone (xs_lt_material_glossy): conductors of
 * roughness at most XS_LT_GLOSSY_ROUGHNESS, and dielectrics. Plastics are not: their diffuse
 * base under a thin coat lights the room as a diffuse surface does, which the path tracer
 * handles better.
 *
 * Emission: a light and a glossy shape are chosen together (in proportion to the light's power
 * times the solid angle of the shape's bounding sphere seen from the light's centre), then a
 * point on the light (area lights: uniform over the quad or the sphere), then a direction
 * uniformly in the cone from there around the bounding sphere; the density of a direction
 * sums over every cone of that light that contains it, so overlapping shapes stay unbiased.
 *
 * Budget and determinism. A frame's light paths number n = integrator.light_paths times its
 * camera samples times min(1, share / XS_LT_FULL_SHARE), share the part of the lights' power
 * that heads for glossy shapes (at least XS_LT_MIN_PATHS, or the camera samples if fewer;
 * xs_lt_paths); path j draws its random numbers from (seed, stream XS_LT_STREAM, j). They
 * are split into XS_LT_SHARES fixed shares of consecutive indices. A share's splats are summed
 * as fixed-point integers (2^-XS_LT_FIXED_BITS units), which is exact and so independent of
 * the thread count and of the order paths finish, then divided into a float image. A frame is
 * camera image + share 0 + ... + share 3 in that order (proto/lightsum.h), so it is the same
 * bits whether one process rendered everything or the shares came from the farm's tiles.
 * Share s is traced by whoever renders the tile holding its anchor pixel
 * (xs_lightsum_anchor), which the tiling's partition of the frame makes exactly one tile.
 */
#ifndef XS_WORKER_LIGHTTRACE_H
#define XS_WORKER_LIGHTTRACE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/image.h"
#include "proto/lightsum.h"
#include "proto/scene.h"
#include "worker/vec.h"

#define XS_LT_GLOSSY_ROUGHNESS 0.3
#define XS_LT_STREAM 0x4c54u /* "LT": the light paths' random stream */
#define XS_LT_FIXED_BITS 36
#define XS_LT_FULL_SHARE 0.01  /* share of the light towards glossy shapes for a full budget */
#define XS_LT_MIN_PATHS 4096.0 /* fewest light paths of a frame (or its camera samples) */
#define XS_LT_SHARES XS_LIGHTSUM_SHARES
#define XS_LT_NEAR 0.1 /* of the framing distance: see xs_lt_near_camera */

struct xs_world;
struct xs_lights;
struct xs_geom;

/* One emission target: light entry `entry` towards a glossy shape's bounding sphere. Light
 * leaves a point light's position, or a point y of an area light, in the cone from there
 * around the sphere (the whole sphere of directions from inside it). */
typedef struct xs_lt_cone {
    int entry;
    xs_v3 centre; /* the bounding sphere */
    double radius;
} xs_lt_cone_t;

/* What light tracing needs about a scene; built with the world, read-only afterwards. */
typedef struct xs_lt {
    bool on;             /* point/spot lights that can reach a glossy shape, not disabled */
    xs_lt_cone_t *cones; /* n_cones, grouped by entry */
    size_t n_cones;
    double *cdf;         /* n_cones + 1 */
    double glossy_share; /* share of the lights' power in the cones (the budget's measure) */
    xs_v3 eye;
    double near2; /* squared radius around the eye where medium vertices stay the path
                     tracer's (xs_lt_near_camera) */
} xs_lt_t;

/* True if light reaching a surface of this material is light tracing's to carry. */
bool xs_lt_material_glossy(const xs_material_t *m);

/* Builds the emission targets. Off (no error) when integrator.light_tracing is "off", the
 * reference estimator is in use, or no point, spot or area light can light a glossy shape.
 *
 * The opt-in regularisation keeps its meaning beside it: the partition is by material, not by
 * lobe, so filter_glossy roughens the glossy vertices the path tracer keeps (those after a
 * glossy first vertex, and continuations), light tracing's paths use the true lobes, and no
 * path is counted twice or lost; the sample clamps apply to the path tracer's contributions
 * only (light-traced caustics have no fireflies to clamp). */
int xs_lt_init(xs_lt_t *lt, const xs_scene_t *scene, const struct xs_geom *geom,
               const struct xs_lights *lights, xs_error_t *err);
void xs_lt_close(xs_lt_t *lt);

/* The path tracer's half of the partition: true if light of light entry `entry` (-1: an
 * emitter outside the table) reaching a glossy vertex is light tracing's when the path's first
 * vertex was not glossy. */
bool xs_lt_light_tracings(const struct xs_world *w, int entry);

/* True for a point within XS_LT_NEAR of the camera's framing distance (eye to look_at) of the
 * eye. A scattering event there, as the vertex the camera sees, keeps its path with the path
 * tracer: a light path's connection to the camera weighs 1 / r^2, and the little volume next
 * to the eye is found by few light paths, which made balls_a's fireflies (its camera sits in
 * the fog). */
static inline bool xs_lt_near_camera(const xs_lt_t *lt, xs_v3 p)
{
    xs_v3 v = xs_v3_sub(p, lt->eye);
    return xs_v3_dot(v, v) < lt->near2;
}

/* Number of light paths of a frame with this many camera samples (0 when off); see above. */
uint64_t xs_lt_paths(const struct xs_world *w, uint64_t camera_samples);

typedef struct xs_lt_stats {
    uint64_t paths;  /* light paths traced */
    uint64_t splats; /* contributions that reached the film */
    uint64_t rays;
    uint64_t dropped; /* non-finite or out-of-range contributions (not added) */
    double seconds;
} xs_lt_stats_t;

/*
 * Traces share `share` of n_paths light paths on `threads` threads (<= 0: all CPUs) into a
 * new full-film image with channels R, G, B (each pixel: the share's part of the light
 * tracing estimate of its radiance, that is already divided by n_paths) and the attributes
 * xs.light_share, xs.light_paths.
 */
int xs_lt_trace_share(const struct xs_world *w, int share, uint64_t n_paths, int threads,
                      xs_image_t **out, xs_lt_stats_t *stats, xs_error_t *err);

/* Traces every share whose anchor lies in [x0, x1) x [y0, y1) into shares[s] (others NULL;
 * on error all NULL), adding their statistics to *stats (may be NULL). */
int xs_lt_trace_rect(const struct xs_world *w, int x0, int y0, int x1, int y1, uint64_t n_paths,
                     int threads, xs_image_t *shares[XS_LT_SHARES], xs_lt_stats_t *stats,
                     xs_error_t *err);

#endif
