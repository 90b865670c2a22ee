/*
 * Directions towards the glow of point and spot lights in media.
 *
 * Fog around a point light is lit by I / r^2: a line that passes at distance D from the light
 * collects in-scattered light proportional to I / D along it. Equiangular sampling integrates
 * that line well, but which lines a path follows is decided at the vertex before, by the phase
 * function or the BSDF, and seen from there the glow is a bright point: a direction theta off
 * the light's carries about I / (r theta). Its square has a logarithmically diverging integral
 * over directions, so a continuation that happens to pass close to the light makes a speckle
 * (statue at 256 spp: white dots all over the dark fog; they go when equiangular sampling is
 * limited to camera segments, and with them most of the light of the second bounce).
 *
 * The glow strategy samples the continuation's direction with density 1 / (2 pi Theta sin theta)
 * in a cap of half-angle Theta around the direction to a light (theta uniform in [0, Theta]),
 * which is 1 / theta near the light: the profile of the glow, so the weight stays bounded. The
 * light is chosen in proportion to its luminous intensity over its distance. At a medium vertex
 * it is mixed with phase-function sampling, at a surface with BSDF sampling unless the BSDF is
 * a delta (one-sample MIS, balance heuristic): the direction comes from the glow strategy with
 * probability XS_GLOW_ALPHA, and the path is weighted by the phase function or BSDF over the
 * mixture density, which is also the density next-event estimation and equiangular sampling of
 * area lights weigh themselves against. Unbiased for any choice of
 * Theta and the mixture, and exactly the old sampling where the scene has no point or spot light
 * in a medium.
 */
#ifndef XS_WORKER_GLOW_H
#define XS_WORKER_GLOW_H

#include <stdbool.h>

#include "worker/light.h"
#include "worker/medium.h"
#include "worker/vec.h"

#define XS_GLOW_MAX 8      /* point and spot lights the strategy serves (more: off) */
#define XS_GLOW_ALPHA 0.15 /* probability of the glow strategy at a medium vertex */
#define XS_GLOW_CAP 0.35   /* Theta, radians */

typedef struct xs_glow {
    int n; /* lights served; 0: off */
    xs_v3 pos[XS_GLOW_MAX];
    double weight[XS_GLOW_MAX]; /* luminance of the intensity (a spot's on its axis) */
} xs_glow_t;

/* Serves the point and spot lights inside the media's domain; off unless the scene has 1 to
 * XS_GLOW_MAX point or spot lights (M NULL: off). */
void xs_glow_init(xs_glow_t *g, const xs_lights_t *L, const xs_media_t *M);

/* The strategy's solid-angle density of unit direction wi from x. */
double xs_glow_pdf(const xs_glow_t *g, xs_v3 x, xs_v3 wi);

/* A direction from x: u0 picks the light, (u1, u2) the direction in its cap. False if x is at
 * a light's position. */
bool xs_glow_sample(const xs_glow_t *g, xs_v3 x, double u0, double u1, double u2, xs_v3 *wi);

#endif
