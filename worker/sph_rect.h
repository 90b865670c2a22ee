/*
 * Sampling a rectangle by the solid angle it subtends at a point: the area-preserving map of
 * Urena, Fajardo and King, "An Area-Preserving Parametrization for Spherical Rectangles"
 * (EGSR 2013), written from the paper's description. Every direction towards the rectangle
 * gets the same density 1 / S, S its solid angle, where sampling the rectangle by area gives
 * r^2 / (A cos): near a large light (a ceiling panel seen from the room below it) that ratio
 * varies by orders of magnitude over the light, and so does the estimate.
 *
 * Far from the rectangle the two agree and the spherical construction loses precision (S is a
 * sum of angles near 2 pi minus 2 pi), so xs_sph_rect_init declines when the rectangle
 * subtends less than XS_SPH_RECT_MIN_SOLID (estimated from its centre): the caller then
 * samples by area. The decision depends on the point and the rectangle only, so sampling and
 * evaluating the density always agree.
 */
#ifndef XS_WORKER_SPH_RECT_H
#define XS_WORKER_SPH_RECT_H

#include <stdbool.h>

#include "worker/vec.h"

#define XS_SPH_RECT_MIN_SOLID 1e-3

typedef struct xs_sph_rect {
    xs_v3 o;       /* the reference point */
    xs_v3 x, y, z; /* rectangle frame: x along one edge, y the other, z towards o's side */
    double x0, y0, z0, x1, y1; /* the rectangle in that frame, relative to o (z0 < 0) */
    double b0, b1, k, S;       /* the construction's constants; S the solid angle */
} xs_sph_rect_t;

/* Sets up the rectangle corner + [0,1] eu + [0,1] ev (eu, ev orthogonal) seen from o; false
 * if it is too small there (see above) or o lies in its plane. */
bool xs_sph_rect_init(xs_sph_rect_t *r, xs_v3 corner, xs_v3 eu, xs_v3 ev, xs_v3 o);

/* The point of the rectangle for uniforms (u, v); its direction from o has density 1 / r->S. */
xs_v3 xs_sph_rect_sample(const xs_sph_rect_t *r, double u, double v);

#endif
