/*
 * The prepass of the XS-map method (paper section 4, DESIGN.md §4), run once per job before
 * rendering, never in the daemon:
 *
 *   depth     distance along the pixel-centre primary ray to the first surface (+inf: none)
 *   X         transmittance e^-tau from the eye to that depth (or through the media to
 *             infinity), Rec.709 luminance of the RGB transmittance; exact for homogeneous
 *             media, deterministic midpoint quadrature otherwise; exactly 1, computed without
 *             any quadrature, when the scene has no medium
 *   snapshot  direct light only, no medium, deterministic (snapshot.h)
 *   estimate  E = X * snapshot + (1 - X) * F with the airlight colour F (below)
 *   S         Itti-Koch-Niebur saliency of the tone-mapped estimate, with conspicuity maps
 *   XS        0.5 X + 0.5 S (the paper's XS-map; renders recombine with their own weights)
 *   cost      modelled CPU nanoseconds of one camera sample at the pixel, measured by the
 *             cost pilot (cost.h): the work the pixel's first sample does, counted, with
 *             fixed weights; with the attributes it sets (xs.cost_model, the per-pixel and
 *             light-path costs), what the farm's tiler balances
 *
 * The airlight F is the radiance an optically thick medium would show if lit, unshadowed, by
 * every light as seen from its box centre c, with single scattering by an isotropic phase
 * function: F = sum_i w_i * albedo_i * sum_lights E_l(c_i) / (4 pi), where albedo_i =
 * sigma_s / sigma_t per channel, w_i is medium i's share of the total extinction (sigma_t
 * times its mean density over a 4x4x4 grid of points in its box), and E_l is the light's
 * fluence at c: I / r^2 (times the spot factor) for point and spot lights, E for directional,
 * 4 pi L for the environment, L times the solid angle (at most 2 pi) for area lights.
 * The tone mapping for saliency divides E by its 99th-percentile luminance, clamps to [0, 1]
 * and applies the sRGB curve.
 *
 * With a previous prepass (reuse), depth and snapshot are taken from it and X onwards
 * recomputed without primary rays: valid only for the same geometry, camera, film and
 * lights, which is checked through the hashes stored in the maps. The cost pilot does trace
 * paths (a medium change changes what samples cost).
 */
#ifndef XS_WORKER_PREPASS_H
#define XS_WORKER_PREPASS_H

#include <stdint.h>

#include "proto/image.h"
#include "worker/world.h"

/* Channel names in MAPS.exr. */
#define XS_CH_DEPTH "depth"
#define XS_CH_X "xs.X"
#define XS_CH_S "xs.S"
#define XS_CH_XS "xs.XS"
#define XS_CH_I "xs.I"
#define XS_CH_C "xs.C"
#define XS_CH_O "xs.O"
#define XS_CH_COST "xs.cost"
#define XS_CH_VAR "xs.var"
#define XS_CH_PILOT_R "xs.pilot.R"
#define XS_CH_PILOT_G "xs.pilot.G"
#define XS_CH_PILOT_B "xs.pilot.B"

typedef struct xs_prepass_stats {
    /* seconds: depth and snapshot (one primary ray each pixel), X, saliency, estimate and XS */
    double t_snapshot, t_depth_x, t_saliency, t_combine, t_total;
    double t_cost;             /* the cost pilot (cost.h) */
    uint64_t quadrature_steps; /* medium evaluations spent on the X-map */
    uint64_t primary_rays;     /* 0 when depth was reused */
} xs_prepass_stats_t;

/*
 * Runs the prepass. reuse: a previous MAPS image (borrowed) or NULL. On success *out is a new
 * full-frame image with the channels above plus snapshot.R/G/B and estimate.R/G/B, and the
 * attributes xs.hash_geometry, xs.hash_camera, xs.hash_lights, xs.hash_scene, xs.airlight.
 */
int xs_prepass_run(const xs_world_t *w, const xs_image_t *reuse, int threads, xs_image_t **out,
                   xs_prepass_stats_t *stats, xs_error_t *err);

/* Checks that maps were made for this scene's geometry, camera, film and lights; on mismatch
 * returns XS_ECONFLICT naming what differs. */
int xs_prepass_check(const xs_scene_t *scene, const xs_image_t *maps, xs_error_t *err);

/*
 * The pilot pass of xs-adaptive: n0 samples per pixel over the whole frame (samples 0..n0-1,
 * the ones the render takes first); adds channel xs.var (the pixel's noise weight c^(2/3), c the
 * display-domain standard deviation of one sample, 3x3-smoothed: prepass.c) and
 * xs.pilot.R/G/B, the mean of those samples, which the render then continues from instead of
 * tracing them again (render.h: prefix).
 */
int xs_prepass_pilot(const xs_world_t *w, xs_image_t *maps, int n0, int threads, xs_error_t *err);

#endif
