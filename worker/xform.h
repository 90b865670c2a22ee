/*
 * Affine transforms in double (see xform.c): SCENE.md's transform object as a 3x3 matrix and
 * an offset, world = m * local + t.
 */
#ifndef XS_WORKER_XFORM_H
#define XS_WORKER_XFORM_H

#include <stdbool.h>

#include "proto/scene.h"

typedef struct xs_affine {
    double m[3][3];
    double t[3];
} xs_affine_t;

/* translate * Rz * Ry * Rx * scale; NULL is the identity. */
xs_affine_t xs_affine_of(const xs_transform_t *t);
xs_vec3_t xs_affine_apply(const xs_affine_t *a, xs_vec3_t p);
/* The inverse map; false when the matrix is singular (a zero scale). */
bool xs_affine_inverse(const xs_affine_t *a, xs_affine_t *inv);
/* The axis-aligned box around the image of the box [lo, hi]. */
void xs_affine_box(const xs_affine_t *a, xs_vec3_t lo, xs_vec3_t hi, xs_vec3_t *out_lo,
                   xs_vec3_t *out_hi);

void xs_mat3_mul(double out[3][3], const double a[3][3], const double b[3][3]);
double xs_mat3_det(const double m[3][3]);
/* Cofactor matrix times the sign of the determinant (see xform.c). */
void xs_mat3_normal(double out[3][3], const double m[3][3]);
xs_vec3_t xs_mat3_apply(const double m[3][3], xs_vec3_t v);

/* Applies the shape transform to a point (also used for tests). */
xs_vec3_t xs_transform_point(const xs_transform_t *t, xs_vec3_t p);
/* Applies it to a normal (inverse transpose), result normalised. */
xs_vec3_t xs_transform_normal(const xs_transform_t *t, xs_vec3_t n);

#endif
