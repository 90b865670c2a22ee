/*
 * Participating media at render time: every medium of the scene with its box, coefficients
 * and density field, combined into one field sigma(x) = sum of the media that contain x
 * (SCENE.md: overlapping media add). Media boxes are handled analytically, not as Embree
 * geometry, so medium boundaries never cost a ray and cannot leak.
 *
 * Two families of estimators, chosen once per scene:
 *
 *   piecewise constant ("pc"): the ray is cut into intervals over which sigma is constant,
 *     either exactly (every medium homogeneous: intervals between box boundaries, closed-form
 *     transmittance e^-tau and closed-form distance sampling) or by the paper's fixed-step
 *     ray marching (integrator.method = marching: sigma at each step's midpoint). Distance
 *     sampling inverts the scattering optical depth of one RGB channel chosen in proportion
 *     to the path throughput, weighted by the one-sample MIS over the three channels, with
 *     absorption as a weight (so pure absorbers give exact, noiseless transmittance). The distance
 * pdf is known, so equiangular sampling of point and spot lights (Kulla & Fajardo 2012) is combined
 * with it by MIS.
 *
 *   tracking: heterogeneous media with method = tracking. Free flight is spectral delta
 *     tracking (Kutz et al. 2017, the history-aware variant with throughput-weighted event
 *     probabilities) and emission is ratio tracking, both over the majorant grid walked
 *     by 3D-DDA, so empty cells are skipped and thin ones cost few lookups; when the grid
 *     choice (majorant.h) adds a fine grid, each tentative collision is first thinned by it,
 *     and the density is looked up only at those it keeps. Both are unbiased. Transmittance
 *     is residual ratio tracking over a control grid of its own (residual.h).
 *
 * A medium without bounds fills the scene's box: all geometry, the camera and positional
 * lights, padded by 5% of its diagonal on every side; beyond it is vacuum, and rays escaping
 * it see the environment. A density with finite support (a NanoVDB grid, small blobs) is
 * bounded by that support instead (intersected with the medium's box when it has one).
 * A medium with a transform has its box and density in its own frame: its region is the
 * image of the box (an oriented box), clipped exactly in that frame, and the majorant grid
 * bounds it by the world box around that image. Optical depth is kept as tau (never only e^-tau)
 * until the end, and every division by a pdf is guarded.
 */
#ifndef XS_WORKER_MEDIUM_H
#define XS_WORKER_MEDIUM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "worker/density.h"
#include "worker/majorant.h"
#include "worker/rng.h"
#include "worker/vec.h"
#include "worker/xform.h"

#define XS_PHASE_MIX 4 /* overlapping media whose phase functions are mixed exactly */

typedef struct xs_medium_rt {
    xs_v3 lo, hi;
    xs_v3 sigma_a, sigma_s; /* per unit density */
    xs_v3 sigma_a_le;       /* sigma_a * emission radiance, per unit density */
    double g;
    xs_density_field_t *density;
    bool constant;
    bool empty;   /* its density's support misses its box: ignored everywhere */
    double value; /* density when constant */
    /* Placed by a transform: lo/hi box its world image; the exact region is the local box
     * llo/lhi, and the density is evaluated at to_local(x). */
    bool xf;
    xs_affine_t to_local;
    xs_v3 llo, lhi;
} xs_medium_rt_t;

/* Coefficients at a point. The phase function there is the mixture of the HG lobes of the
 * media present, weighted by their scattering (luminance of sigma_s). */
typedef struct xs_coeffs {
    xs_v3 sigma_a, sigma_s;
    xs_v3 sigma_a_le;
    int n_phase;
    double phase_g[XS_PHASE_MIX];
    double phase_w[XS_PHASE_MIX]; /* sum to 1 */
} xs_coeffs_t;

typedef struct xs_media_opts {
    int grid_res; /* majorant cells along the longest axis; 0 = chosen by the cost model
                     (xs_majorant_grid_init_auto); 1 = one cell */
} xs_media_opts_t;

typedef struct xs_media {
    size_t n;
    xs_medium_rt_t *m;
    xs_v3 lo, hi;     /* domain: union of the media boxes */
    bool pc;          /* piecewise-constant estimators (closed form or marching) */
    bool homogeneous; /* every medium constant (and few enough for closed forms) */
    bool marching;
    double step;
    bool emissive;
    bool has_grid;
    xs_majorant_grid_t grid;
    bool has_fine;                    /* tracking thins the walk's collisions by a finer grid */
    xs_majorant_grid_t fine;          /* that grid (same box, nested in grid's cells) */
    xs_majorant_choice_t grid_choice; /* what the choice of grids compared (grid_res 0) */
    struct xs_residual *residual;     /* tracking: the control grid the transmittance uses
                                         (residual.h), owned; NULL otherwise */
} xs_media_t;

/* scene_lo/hi: the box unbounded media fill (before padding). */
int xs_media_init(xs_media_t *M, const xs_scene_t *scene, xs_v3 scene_lo, xs_v3 scene_hi,
                  const xs_media_opts_t *opts, xs_error_t *err);
void xs_media_close(xs_media_t *M);

static inline bool xs_media_any(const xs_media_t *M)
{
    return M->n > 0;
}

void xs_media_coeffs(const xs_media_t *M, xs_v3 p, xs_coeffs_t *c);

/* One medium's density at world point p (0 outside its region). */
double xs_medium_density_at(const xs_medium_rt_t *m, xs_v3 p);

/* Mixture phase function value and sampling at a point's coefficients. */
double xs_coeffs_phase_eval(const xs_coeffs_t *c, xs_v3 wo, xs_v3 wi);
double xs_coeffs_phase_sample(const xs_coeffs_t *c, xs_v3 wo, xs_sampler_t *s, xs_v3 *wi);

/* Clips o + t d, t in [tmin, tmax], to one medium's region (its box, and for a transformed
 * medium its local box in its own frame). False if the ray misses it or it is empty. */
bool xs_medium_clip(const xs_medium_rt_t *m, xs_v3 o, xs_v3 d, double tmin, double tmax, double *t0,
                    double *t1);

/* Clips o + t d (d unit), t in [tmin, tmax], to the media domain. */
bool xs_media_clip(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmin, double tmax, double *t0,
                   double *t1);

typedef struct xs_flight {
    bool scattered; /* a real scattering event at t */
    bool absorbed;  /* the path ended in the medium (tracking only) */
    double t;
    xs_v3 p;
    xs_coeffs_t c; /* coefficients at the scattering point */
    double pdf_t;  /* pc only: density of the scattering distance (for MIS) */
} xs_flight_t;

/*
 * Free flight along o + t d (d unit) up to tmax (INFINITY allowed). Updates *beta by the
 * estimator's weight (transmittance and scattering albedo over their pdfs) and adds emitted
 * radiance collected on the way, already multiplied by the incoming beta, to *L.
 */
void xs_media_free_flight(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_v3 *beta, xs_v3 *L,
                          xs_sampler_t *s, xs_flight_t *f);

/* Transmittance along o + t d, t in [0, tmax]: exact or quadrature in pc mode, residual ratio
 * tracking (residual.h) otherwise. */
xs_v3 xs_media_transmittance(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_sampler_t *s);

/* Emitted radiance along the segment, attenuated to its start (used where a path ends its
 * last segment by transmittance instead of free flight). pc: exact/quadrature; tracking: one
 * sample of the collision estimator. */
xs_v3 xs_media_emission(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_sampler_t *s);

/* pc only: optical depth (extinction, and scattering in *tau_s) from o to o + t d and the
 * coefficients at that point, for the ray segment [0, tmax] that free flight walked (tmax
 * fixes the marching steps). Coefficients are zero if t lies outside every medium. */
xs_v3 xs_media_pc_tau(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, double t, xs_v3 *tau_s,
                      xs_coeffs_t *c_at_t);

/* pc only: density of scattering at distance t along the ray for a throughput beta, given the
 * scattering optical depth tau_s(t) and the coefficients there; matches free flight. */
double xs_media_pc_pdf(xs_v3 beta, xs_v3 tau_s, const xs_coeffs_t *c);

/* Tracking only: a deterministic stand-in for the density of delta tracking's scattering
 * distance, avg(sigma_s(t)) * exp(-tau_majorant(t)), used as the distance strategy's pdf in
 * the MIS weights with equiangular sampling. Any deterministic function gives weights that
 * sum to one, so the estimate stays unbiased; this one follows the real density closely where
 * the majorant is tight. */
double xs_media_track_pdf_hat(const xs_media_t *M, xs_v3 o, xs_v3 d, double t,
                              const xs_coeffs_t *c);

/* Optical depth of the majorant along o + t d, t in [0, tmax]: the expected number of
 * tentative collisions tracking pays there (the closed-form optical depth when there is no
 * grid). The prepass uses it to estimate what a sample costs. */
double xs_media_majorant_depth(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax);

/* Deterministic optical depth along o + t d, t in [0, tmax], for the X-map: exact for
 * homogeneous media, midpoint quadrature over the majorant grid otherwise. *steps (if given)
 * is increased by the number of evaluations, so tests can see that nothing was marched. */
xs_v3 xs_media_tau_quadrature(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, uint64_t *steps);

#endif
