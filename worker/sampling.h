/*
 * Warping uniform samples to directions and points, with their densities, and the multiple
 * importance sampling heuristic. Directions are in a local frame with the normal along +z
 * unless the name says otherwise.
 */
#ifndef XS_WORKER_SAMPLING_H
#define XS_WORKER_SAMPLING_H

#include "worker/vec.h"

static inline xs_v3 xs_sample_cosine_hemisphere(double u1, double u2)
{
    double r = sqrt(u1), phi = 2.0 * XS_PI * u2;
    return xs_v3_make(r * cos(phi), r * sin(phi), sqrt(fmax(0.0, 1.0 - u1)));
}

static inline xs_v3 xs_sample_uniform_sphere(double u1, double u2)
{
    double z = 1.0 - 2.0 * u1, r = sqrt(fmax(0.0, 1.0 - z * z)), phi = 2.0 * XS_PI * u2;
    return xs_v3_make(r * cos(phi), r * sin(phi), z);
}

/* Power heuristic with beta = 2 (Veach 1997, eq. 9.13), safe for zero and infinite pdfs. */
static inline double xs_mis_power(double pdf_a, double pdf_b)
{
    if (!(pdf_a > 0))
        return 0.0;
    if (isinf(pdf_a))
        return 1.0;
    double a = pdf_a * pdf_a, b = pdf_b * pdf_b;
    return a / (a + b);
}

/* Local frame helpers: to world from a frame (t, b, n) and back. */
static inline xs_v3 xs_frame_to_world(xs_v3 v, xs_v3 t, xs_v3 b, xs_v3 n)
{
    return xs_v3_add(xs_v3_add(xs_v3_scale(t, v.x), xs_v3_scale(b, v.y)), xs_v3_scale(n, v.z));
}
static inline xs_v3 xs_frame_to_local(xs_v3 v, xs_v3 t, xs_v3 b, xs_v3 n)
{
    return xs_v3_make(xs_v3_dot(v, t), xs_v3_dot(v, b), xs_v3_dot(v, n));
}

#endif
