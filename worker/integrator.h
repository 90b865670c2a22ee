/*
 * The volumetric path tracer: radiance arriving at the camera along one primary ray.
 *
 * Each vertex (a surface bounce or a real scattering event in a medium) estimates direct
 * light by next-event estimation, combined by MIS (power heuristic) with the BSDF or phase
 * sample that continues the path; emitters hit by the continuation are weighted accordingly.
 * In media, point, spot and area lights are also sampled by equiangular sampling along every
 * ray segment, MIS-combined with distance sampling; the continuation from a vertex mixes the
 * BSDF or phase sample with directions towards point and spot lights' glow (glow.h). Russian
 * roulette starts at integrator.rr_depth; max_depth counts vertices (1 = direct light only).
 *
 * All randomness comes from the sampler, whose dimensions are consumed in a fixed order.
 *
 * integrator.estimator = "reference" makes xs_integrate hand every path to xs_integrate_ref
 * (integrator_ref.c), a brute-force estimator of the same radiance: next-event estimation for
 * delta lights only (all of them), everything else found by the path, delta and ratio
 * tracking against one global majorant, no MIS, no equiangular sampling, no light selection.
 */
#ifndef XS_WORKER_INTEGRATOR_H
#define XS_WORKER_INTEGRATOR_H

#include <stdint.h>

#include "worker/rng.h"
#include "worker/world.h"

typedef struct xs_path_stats {
    uint64_t rays;
    uint64_t nonfinite; /* samples dropped because they were NaN or infinite */
} xs_path_stats_t;

/* Radiance along the ray from o in unit direction d. Never returns NaN or Inf. */
xs_v3 xs_integrate(const xs_world_t *w, xs_v3 o, xs_v3 d, xs_sampler_t *s, xs_path_stats_t *st);

/* The reference estimator of the same radiance (integrator_ref.c). Never returns NaN or Inf. */
xs_v3 xs_integrate_ref(const xs_world_t *w, xs_v3 o, xs_v3 d, xs_sampler_t *s, xs_path_stats_t *st);

/* The reference estimator's one majorant for the whole media domain: >= sigma_t(x) in every
 * channel at every point x of every medium (0 without media). */
double xs_ref_majorant(const xs_media_t *M);

#endif
