/*
 * The snapshot: a fast ray-traced image with direct light only and no medium (paper §4.1,
 * figure 4 left). Deterministic: the pixel-centre ray; perfect mirrors and glass followed
 * along their more likely branch for up to 4 bounces; at the first non-specular surface, the
 * sum over every light of its direct contribution, delta lights exactly and area lights and
 * the environment with one sample each from the counter-based generator (stream 1). Shadow
 * rays test geometry only.
 */
#ifndef XS_WORKER_SNAPSHOT_H
#define XS_WORKER_SNAPSHOT_H

#include "worker/world.h"

/* Snapshot radiance of pixel (x, y); *depth gets the primary hit distance (+inf if none). */
xs_v3 xs_snapshot_pixel(const xs_world_t *w, int x, int y, double *depth);

#endif
