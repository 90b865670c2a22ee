/*
 * Helpers shared by the metric files (metrics.c, metric_flip.c, metric_vdp.c) and by nothing
 * else: clamping and Rec. 709 luminance. Their filters are filter.h's, with clamp-to-edge
 * borders.
 */
#ifndef XS_WORKER_METRICS_INTERNAL_H
#define XS_WORKER_METRICS_INTERNAL_H

#include <stddef.h>

static inline double xs_metric__clamp01(double v)
{
    return v < 0.0 ? 0.0 : v > 1.0 ? 1.0 : v;
}

/* Relative luminance of linear sRGB / Rec. 709 primaries (IEC 61966-2-1, the Y row of the
 * sRGB-to-XYZ matrix, rounded as usual). */
static inline double xs_metric__luminance(double r, double g, double b)
{
    return 0.2126 * r + 0.7152 * g + 0.0722 * b;
}

#endif
