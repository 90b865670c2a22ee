/*
 * The Henyey-Greenstein phase function, p(cos) = (1 - g^2) / (4 pi (1 + g^2 - 2 g cos)^1.5),
 * where cos is the cosine between the direction light travelled before scattering and the
 * direction it travels after. In path terms, with wo pointing back to the previous vertex and
 * wi towards the next one (both away from the scattering point), light travels along -wi and
 * then along wo, so cos = -dot(wi, wo).
 *
 * Sampling inverts the CDF exactly; it is a perfect importance sample, so its weight is 1.
 * |g| is clamped to 0.999 where the formula stays well conditioned in double precision,
 * and |g| < 1e-4 is treated as isotropic.
 */
#ifndef XS_WORKER_PHASE_H
#define XS_WORKER_PHASE_H

#include "worker/sampling.h"
#include "worker/vec.h"

#define XS_PHASE_G_MAX 0.999

static inline double xs_phase_clamp_g(double g)
{
    return fmax(-XS_PHASE_G_MAX, fmin(XS_PHASE_G_MAX, g));
}

/* Density of scattering by angle theta with cos(theta) = cos_theta (solid angle measure). */
static inline double xs_phase_hg(double g, double cos_theta)
{
    if (fabs(g) < 1e-4)
        return 1.0 / (4.0 * XS_PI);
    double denom = 1.0 + g * g - 2.0 * g * cos_theta;
    return (1.0 - g * g) / (4.0 * XS_PI * denom * sqrt(denom));
}

/* Phase value for path directions wo (to previous vertex) and wi (to next vertex). */
static inline double xs_phase_eval(double g, xs_v3 wo, xs_v3 wi)
{
    return xs_phase_hg(g, -xs_v3_dot(wi, wo));
}

/* Samples wi given wo; returns the pdf (= phase value). */
static inline double xs_phase_sample(double g, xs_v3 wo, double u1, double u2, xs_v3 *wi)
{
    double cos_theta;
    if (fabs(g) < 1e-4) {
        cos_theta = 1.0 - 2.0 * u1;
    } else {
        double sq = (1.0 - g * g) / (1.0 + g - 2.0 * g * u1);
        cos_theta = (1.0 + g * g - sq * sq) / (2.0 * g);
        cos_theta = fmax(-1.0, fmin(1.0, cos_theta));
    }
    double sin_theta = sqrt(fmax(0.0, 1.0 - cos_theta * cos_theta));
    double phi = 2.0 * XS_PI * u2;
    /* cos = dot(-wi, wo) = dot(wi, -wo): the angle is measured from the direction the path
     * was travelling, -wo, so forward scattering (g > 0) continues the path straight on. */
    xs_v3 fwd = xs_v3_neg(wo), t, b;
    xs_v3_basis(fwd, &t, &b);
    *wi = xs_frame_to_world(xs_v3_make(sin_theta * cos(phi), sin_theta * sin(phi), cos_theta), t, b,
                            fwd);
    return xs_phase_hg(g, cos_theta);
}

#endif
