/*
 * Affine transforms in double: the shape transform of SCENE.md (scale, then rotate about x,
 * then y, then z, then translate) as a matrix and an offset, used by mesh import and by media
 * placed with a transform. Rotations by multiples of 90 degrees are exact.
 */
#include "worker/xform.h"

#include <math.h>
#include <string.h>

#include "worker/vec.h"

/* Sine and cosine of an angle in degrees, exact at multiples of 90 so that axis-aligned
 * rotations keep axis-aligned geometry exactly axis-aligned. */
static void sincos_deg(double deg, double *s, double *c)
{
    double r = fmod(deg, 360.0);
    if (r < 0)
        r += 360.0;
    if (r == 0) {
        *s = 0, *c = 1;
    } else if (r == 90) {
        *s = 1, *c = 0;
    } else if (r == 180) {
        *s = 0, *c = -1;
    } else if (r == 270) {
        *s = -1, *c = 0;
    } else {
        double rad = r * (XS_PI / 180.0);
        *s = sin(rad);
        *c = cos(rad);
    }
}

void xs_mat3_mul(double out[3][3], const double a[3][3], const double b[3][3])
{
    double r[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
    memcpy(out, r, sizeof r);
}

double xs_mat3_det(const double m[3][3])
{
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

/* Cofactor matrix times the sign of the determinant: a positive multiple of the inverse
 * transpose where that exists, and still the right normal map where the matrix flattens
 * one axis (a zero scale). */
void xs_mat3_normal(double out[3][3], const double m[3][3])
{
    double c[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
            c[i][j] = m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1];
        }
    double sign = xs_mat3_det(m) < 0 ? -1.0 : 1.0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            out[i][j] = sign * c[i][j];
}

xs_vec3_t xs_mat3_apply(const double m[3][3], xs_vec3_t v)
{
    return (xs_vec3_t){m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
                       m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                       m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
}

xs_vec3_t xs_affine_apply(const xs_affine_t *a, xs_vec3_t p)
{
    xs_vec3_t q = xs_mat3_apply(a->m, p);
    return (xs_vec3_t){q.x + a->t[0], q.y + a->t[1], q.z + a->t[2]};
}

/* The shape transform as one affine map: translate * Rz * Ry * Rx * scale (SCENE.md order:
 * scale, then rotate about x, then y, then z, then translate). NULL is the identity. */
xs_affine_t xs_affine_of(const xs_transform_t *t)
{
    xs_affine_t a = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {0, 0, 0}};
    if (!t)
        return a;
    double sx, cx, sy, cy, sz, cz;
    sincos_deg(t->rotate_deg.x, &sx, &cx);
    sincos_deg(t->rotate_deg.y, &sy, &cy);
    sincos_deg(t->rotate_deg.z, &sz, &cz);
    const double rx[3][3] = {{1, 0, 0}, {0, cx, -sx}, {0, sx, cx}};
    const double ry[3][3] = {{cy, 0, sy}, {0, 1, 0}, {-sy, 0, cy}};
    const double rz[3][3] = {{cz, -sz, 0}, {sz, cz, 0}, {0, 0, 1}};
    const double s[3][3] = {{t->scale.x, 0, 0}, {0, t->scale.y, 0}, {0, 0, t->scale.z}};
    xs_mat3_mul(a.m, ry, rx);
    xs_mat3_mul(a.m, rz, a.m);
    xs_mat3_mul(a.m, a.m, s);
    a.t[0] = t->translate.x;
    a.t[1] = t->translate.y;
    a.t[2] = t->translate.z;
    return a;
}

xs_vec3_t xs_transform_point(const xs_transform_t *t, xs_vec3_t p)
{
    xs_affine_t a = xs_affine_of(t);
    return xs_affine_apply(&a, p);
}

xs_vec3_t xs_transform_normal(const xs_transform_t *t, xs_vec3_t n)
{
    xs_affine_t a = xs_affine_of(t);
    double nm[3][3];
    xs_mat3_normal(nm, a.m);
    return xs_v3_norm(xs_mat3_apply(nm, n));
}

bool xs_affine_inverse(const xs_affine_t *a, xs_affine_t *inv)
{
    double det = xs_mat3_det(a->m);
    if (!(fabs(det) > 0) || !isfinite(det))
        return false;
    /* The inverse is the transposed cofactor matrix over the determinant. */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            int i1 = (j + 1) % 3, i2 = (j + 2) % 3, j1 = (i + 1) % 3, j2 = (i + 2) % 3;
            inv->m[i][j] = (a->m[i1][j1] * a->m[i2][j2] - a->m[i1][j2] * a->m[i2][j1]) / det;
        }
    for (int i = 0; i < 3; i++)
        inv->t[i] = -(inv->m[i][0] * a->t[0] + inv->m[i][1] * a->t[1] + inv->m[i][2] * a->t[2]);
    return true;
}

void xs_affine_box(const xs_affine_t *a, xs_vec3_t lo, xs_vec3_t hi, xs_vec3_t *out_lo,
                   xs_vec3_t *out_hi)
{
    /* The image of a box is the box around its eight transformed corners. */
    *out_lo = (xs_vec3_t){INFINITY, INFINITY, INFINITY};
    *out_hi = (xs_vec3_t){-INFINITY, -INFINITY, -INFINITY};
    for (int k = 0; k < 8; k++) {
        xs_vec3_t c = {k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z};
        xs_vec3_t w = xs_affine_apply(a, c);
        *out_lo = xs_v3_min(*out_lo, w);
        *out_hi = xs_v3_max(*out_hi, w);
    }
}
