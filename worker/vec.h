/*
 * Small 3-vector math for the renderer. Double precision throughout: the renderer's cost is in
 * ray traversal and medium lookups, not in this arithmetic, and doubles keep optical depths
 * and scene scales from 1e-3 to 1e5 well conditioned. Converted to float only at Embree.
 */
#ifndef XS_WORKER_VEC_H
#define XS_WORKER_VEC_H

#include <math.h>

#include "proto/scene.h"

typedef xs_vec3_t xs_v3;

static inline xs_v3 xs_v3_make(double x, double y, double z)
{
    return (xs_v3){x, y, z};
}
static inline xs_v3 xs_v3_splat(double s)
{
    return (xs_v3){s, s, s};
}
static inline xs_v3 xs_v3_add(xs_v3 a, xs_v3 b)
{
    return (xs_v3){a.x + b.x, a.y + b.y, a.z + b.z};
}
static inline xs_v3 xs_v3_sub(xs_v3 a, xs_v3 b)
{
    return (xs_v3){a.x - b.x, a.y - b.y, a.z - b.z};
}
static inline xs_v3 xs_v3_mul(xs_v3 a, xs_v3 b)
{
    return (xs_v3){a.x * b.x, a.y * b.y, a.z * b.z};
}
static inline xs_v3 xs_v3_scale(xs_v3 a, double s)
{
    return (xs_v3){a.x * s, a.y * s, a.z * s};
}
static inline xs_v3 xs_v3_madd(xs_v3 a, xs_v3 b, double s)
{
    return (xs_v3){a.x + b.x * s, a.y + b.y * s, a.z + b.z * s};
}
static inline double xs_v3_dot(xs_v3 a, xs_v3 b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
static inline xs_v3 xs_v3_cross(xs_v3 a, xs_v3 b)
{
    return (xs_v3){a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
static inline double xs_v3_len(xs_v3 a)
{
    return sqrt(xs_v3_dot(a, a));
}
static inline xs_v3 xs_v3_norm(xs_v3 a)
{
    double l = xs_v3_len(a);
    return l > 0 ? xs_v3_scale(a, 1.0 / l) : a;
}
static inline xs_v3 xs_v3_neg(xs_v3 a)
{
    return (xs_v3){-a.x, -a.y, -a.z};
}
static inline xs_v3 xs_v3_min(xs_v3 a, xs_v3 b)
{
    return (xs_v3){fmin(a.x, b.x), fmin(a.y, b.y), fmin(a.z, b.z)};
}
static inline xs_v3 xs_v3_max(xs_v3 a, xs_v3 b)
{
    return (xs_v3){fmax(a.x, b.x), fmax(a.y, b.y), fmax(a.z, b.z)};
}
static inline double xs_v3_maxc(xs_v3 a)
{
    return fmax(a.x, fmax(a.y, a.z));
}
static inline double xs_v3_minc(xs_v3 a)
{
    return fmin(a.x, fmin(a.y, a.z));
}
static inline double xs_v3_avg(xs_v3 a)
{
    return (a.x + a.y + a.z) * (1.0 / 3.0);
}
static inline double xs_v3_get(xs_v3 a, int i)
{
    return i == 0 ? a.x : (i == 1 ? a.y : a.z);
}
static inline int xs_v3_finite(xs_v3 a)
{
    return isfinite(a.x) && isfinite(a.y) && isfinite(a.z);
}
static inline int xs_v3_is_zero(xs_v3 a)
{
    return a.x == 0 && a.y == 0 && a.z == 0;
}
static inline xs_v3 xs_v3_exp_neg(xs_v3 tau)
{
    return (xs_v3){exp(-tau.x), exp(-tau.y), exp(-tau.z)};
}

/* Rec.709 luminance. */
static inline double xs_luminance(xs_v3 c)
{
    return 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
}

/* An orthonormal basis around unit n (Duff et al. 2017, "Building an orthonormal basis,
 * revisited"). */
static inline void xs_v3_basis(xs_v3 n, xs_v3 *t, xs_v3 *b)
{
    double sign = copysign(1.0, n.z);
    double a = -1.0 / (sign + n.z);
    double bb = n.x * n.y * a;
    *t = (xs_v3){1.0 + sign * n.x * n.x * a, sign * bb, -sign * n.x};
    *b = (xs_v3){bb, sign + n.y * n.y * a, -n.y};
}

#ifndef XS_PI
#define XS_PI 3.14159265358979323846
#endif

#endif
