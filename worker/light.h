/*
 * Light sampling for next-event estimation. The scene's lights, plus every emissive sphere
 * and quad shape, become one flat table of entries (all environment lights merged into one,
 * since they add up to one constant radiance at infinity). One entry is chosen per estimate.
 * With up to XS_LIGHTS_TREE_MIN entries the choice is made *at the shading point*: 90% in
 * proportion to each light's unoccluded irradiance estimate there (so the street lamp next to
 * a point wins over the ones down the road), 10% by the global rule (half in proportion to
 * estimated power, half uniformly); scenes with that few lights keep this O(n) rule bit for
 * bit. With more entries a light BVH (light_tree.h) chooses among the bounded lights at the
 * shading point in O(log n), the infinite ones apart with a fixed probability. Either way no
 * light that can contribute is ever given probability zero, so the estimate stays unbiased,
 * and xs_lights_prob_at returns exactly the probability xs_lights_pick_at used.
 *
 *   point, spot   delta lights: radiant intensity I, so the incident value is I / r^2;
 *                 a spot's intensity falls off smoothly over the outer falloff_deg of its cone
 *   quad          area light; a rectangle is sampled uniformly by the solid angle it subtends
 *                 (sph_rect.h) where that is large enough to matter, other quads and far
 *                 rectangles uniformly by area; a quad *light* emits on the side of
 *                 edge_u x edge_v only, an emissive quad *shape* on both sides
 *   sphere        an emissive sphere shape, sampled uniformly in the cone it subtends
 *   directional   delta in direction: irradiance E on a surface facing it
 *   environment   constant radiance from every direction, sampled uniformly over the sphere
 *
 * Emissive meshes are not in the table: they are found by the paths that hit them (with MIS
 * weight 1), which is correct but noisier.
 *
 * A sample's value is Li / pdf for area and environment lights and the incident value for
 * delta lights, so that contribution = f * value either way; pdf is the solid-angle density
 * including the selection probability (INFINITY for deltas), for MIS.
 */
#ifndef XS_WORKER_LIGHT_H
#define XS_WORKER_LIGHT_H

#include <stdbool.h>
#include <stddef.h>

#include "proto/scene.h"
#include "worker/vec.h"

typedef enum xs_light_kind {
    XS_LK_POINT,
    XS_LK_SPOT,
    XS_LK_QUAD,
    XS_LK_SPHERE,
    XS_LK_DIRECTIONAL,
    XS_LK_ENVIRONMENT,
} xs_light_kind_t;

typedef struct xs_light_entry {
    xs_light_kind_t kind;
    xs_v3 position, axis; /* point, spot (axis: unit spot direction); sphere centre */
    xs_v3 intensity;
    double cos_outer, cos_inner;
    xs_v3 origin, edge_u, edge_v, normal; /* quad */
    double area;
    bool two_sided;  /* quad shapes */
    bool rect;       /* quad with orthogonal edges: sampled by solid angle (sph_rect.h) */
    double radius;   /* sphere */
    xs_v3 radiance;  /* quad, sphere, environment */
    xs_v3 direction; /* directional: direction light travels */
    xs_v3 irradiance;
    double select_pdf; /* global probability of choosing this entry */
    double power;      /* estimated emitted power (luminance), for the local rule */
} xs_light_entry_t;

/* Above this many entries the light tree replaces the local rule. Measured with
 * tests/bench/many_lights.sh --lamps N (a road of N spot lamps, 160x90, CPU time to equal
 * relMSE at 16 and 64 spp): with one light per leaf the tree needed 1.2-1.6x the local rule's
 * time at 8 to 64 lamps; with 16-light leaves it breaks even at 64 (1.0-1.2x faster) and is
 * 1.1x faster at 100, where the global rule it replaces is 10-16x slower. So scenes up to 64
 * entries keep the local rule, bit for bit. */
#ifndef XS_LIGHTS_TREE_MIN /* overridable only to measure the threshold */
#define XS_LIGHTS_TREE_MIN 64
#endif

struct xs_light_tree;

typedef struct xs_lights {
    xs_light_entry_t *e;
    size_t n;
    double *cdf;                /* n + 1 values, cdf[0] = 0, cdf[n] = 1 */
    int env;                    /* entry of the merged environment, or -1 */
    int *of_light;              /* scene light index -> entry (quad lights), or -1 */
    int *of_shape;              /* scene shape index -> entry (emissive spheres, quads), or -1 */
    bool has_point;             /* any point or spot light */
    bool has_area;              /* any quad light, emissive quad or emissive sphere */
    struct xs_light_tree *tree; /* with more than XS_LIGHTS_TREE_MIN entries, else NULL */
} xs_lights_t;

typedef struct xs_light_sample {
    xs_v3 wi;    /* unit, from the shading point towards the light */
    double dist; /* distance to the sampled point; INFINITY for directional/environment */
    xs_v3 y;     /* the sampled point (point, spot, quad, sphere) */
    xs_v3 ny;    /* unit normal of the emitter's surface at y; zero for point-like lights */
    xs_v3 value; /* Li / pdf (area, environment) or incident value (delta) */
    double pdf;  /* solid angle, times the selection probability; INFINITY for deltas */
    bool delta;
    int entry;
} xs_light_sample_t;

/* scene_lo/hi bound the scene, for the power of directional and environment lights. */
int xs_lights_init(xs_lights_t *L, const xs_scene_t *scene, xs_v3 scene_lo, xs_v3 scene_hi,
                   xs_error_t *err);
void xs_lights_close(xs_lights_t *L);

/* Chooses an entry with u_pick (global rule). */
size_t xs_lights_pick(const xs_lights_t *L, double u_pick);

/* Chooses an entry for shading point p and returns it; *prob gets its probability. */
size_t xs_lights_pick_at(const xs_lights_t *L, xs_v3 p, double u_pick, double *prob);

/* Probability that xs_lights_pick_at(p) chooses entry. */
double xs_lights_prob_at(const xs_lights_t *L, xs_v3 p, size_t entry);

/* Among point, spot and area lights (quads, spheres), chooses one for equiangular sampling
 * along the ray o + t d, t in [a, b], in proportion to I * (angle the segment subtends) /
 * (distance to the line): the unattenuated single-scattering integral of each light along
 * the segment, an area light counted as a point at its centre of its largest intensity.
 * Area lights take part only when the scene has no point or spot light (light.c says why).
 * Returns -1 if no such light can contribute. */
int xs_lights_pick_for_ray(const xs_lights_t *L, xs_v3 o, xs_v3 d, double a, double b,
                           double u_pick, double *prob);
/* Probability that xs_lights_pick_for_ray chooses entry (0 for others). */
double xs_lights_prob_for_ray(const xs_lights_t *L, xs_v3 o, xs_v3 d, double a, double b,
                              size_t entry);

/* Picks a light for point p (local rule) and samples it. False if it contributes nothing. */
bool xs_lights_sample(const xs_lights_t *L, xs_v3 p, double u_pick, double u1, double u2,
                      xs_light_sample_t *s);

/* Samples one given entry; value and pdf do not include the selection probability. */
bool xs_light_sample_entry(const xs_lights_t *L, size_t entry, xs_v3 p, double u1, double u2,
                           xs_light_sample_t *s);

/* Radiance seen by a ray from p in unit direction w that hits emitter `entry` at distance t
 * with unit geometric normal ng, and the MIS pdf (local selection at p included) of having
 * sampled that direction from p. */
xs_v3 xs_lights_hit_le(const xs_lights_t *L, int entry, xs_v3 p, xs_v3 w, double t, xs_v3 ng,
                       double *pdf);

/* Radiance of the environment (0 if none) and the MIS pdf of sampling a direction of it from
 * point p. */
xs_v3 xs_lights_env_le(const xs_lights_t *L, xs_v3 p, double *pdf);

/* Unoccluded irradiance-like estimate of entry e at point p (luminance): the local rule's
 * weight, and the light tree's at its leaves. 0 only where e cannot light p (outside a spot's
 * cone, behind a one-sided quad's plane). */
double xs_light_local_weight(const xs_light_entry_t *e, xs_v3 p);

/* A spot's angular factor for the unit direction from the light to the point. */
double xs_light_spot_factor(const xs_light_entry_t *e, xs_v3 dir_from_light);

/* Narrows [*a, *b] of the ray o + t d (d unit) to the part a light can light: for a spot,
 * the ray's intersection with its cone (a single interval, the cone being convex for
 * half-angles up to 90 degrees); for a one-sided quad light, the half-space in front of it;
 * unchanged otherwise. False if nothing is left. */
bool xs_light_clip_ray(const xs_light_entry_t *e, xs_v3 o, xs_v3 d, double *a, double *b);

static inline bool xs_light_is_area(const xs_light_entry_t *e)
{
    return e->kind == XS_LK_QUAD || e->kind == XS_LK_SPHERE;
}

/* A point y (unit normal ny) on an area light for equiangular sampling along the segment
 * o + t d, t in [a, b] (the light-clipped interval): uniform over a quad, uniform over the
 * hemisphere of a sphere that faces the segment's point nearest its centre. Returns its area
 * density, 0 if the light is not an area light. xs_light_area_pdf gives that density for any
 * point of the light (0 where the sampler cannot land). Neither depends on where along the
 * segment the scattering is, which keeps equiangular sampling towards y exact. */
double xs_light_area_sample(const xs_light_entry_t *e, xs_v3 o, xs_v3 d, double a, double b,
                            double u1, double u2, xs_v3 *y, xs_v3 *ny);
double xs_light_area_pdf(const xs_light_entry_t *e, xs_v3 o, xs_v3 d, double a, double b, xs_v3 y);

static inline bool xs_light_is_point_like(const xs_light_entry_t *e)
{
    return e->kind == XS_LK_POINT || e->kind == XS_LK_SPOT;
}

#endif
