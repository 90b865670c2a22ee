/*
 * Solid-angle sampling of rectangles (see sph_rect.h).
 *
 * In the rectangle's frame with the reference point at the origin, the rectangle is
 * [x0, x1] x [y0, y1] in the plane z = z0 < 0. The four planes through the origin and its
 * edges have inner normals n0..n3; the spherical rectangle's interior angles are
 * g_i = acos(-n_i . n_{i+1}), and its area (the solid angle) is S = sum g_i - 2 pi. The map
 * first picks the x of the point so that the solid angle of the slab [x0, x] is u S (a closed
 * form in the angle au = u S + k), then y along that slab's spherical segment so that the
 * fraction of its solid angle is v, through the heights h = y / sqrt(x^2 + z0^2 + y^2).
 */
#include "worker/sph_rect.h"

bool xs_sph_rect_init(xs_sph_rect_t *r, xs_v3 corner, xs_v3 eu, xs_v3 ev, xs_v3 o)
{
    double lu = xs_v3_len(eu), lv = xs_v3_len(ev);
    if (!(lu > 0) || !(lv > 0))
        return false;
    r->o = o;
    r->x = xs_v3_scale(eu, 1.0 / lu);
    r->y = xs_v3_scale(ev, 1.0 / lv);
    r->z = xs_v3_cross(r->x, r->y);
    xs_v3 d = xs_v3_sub(corner, o);
    /* Too small to be worth it: the centre's solid angle estimate A |cos| / r^2. */
    xs_v3 c = xs_v3_add(d, xs_v3_scale(xs_v3_add(eu, ev), 0.5));
    double rc2 = xs_v3_dot(c, c);
    double est = rc2 > 0 ? lu * lv * fabs(xs_v3_dot(c, r->z)) / (rc2 * sqrt(rc2)) : 0;
    if (!(est >= XS_SPH_RECT_MIN_SOLID))
        return false;
    r->x0 = xs_v3_dot(d, r->x);
    r->y0 = xs_v3_dot(d, r->y);
    r->z0 = xs_v3_dot(d, r->z);
    if (r->z0 > 0) {
        r->z = xs_v3_neg(r->z);
        r->z0 = -r->z0;
    }
    if (!(r->z0 < 0))
        return false;
    r->x1 = r->x0 + lu;
    r->y1 = r->y0 + lv;
    double z0 = r->z0;
    /* Inner normals of the planes through o and the edges, in order around the rectangle. */
    xs_v3 n0 = xs_v3_norm(xs_v3_make(0, z0, -r->y0));
    xs_v3 n1 = xs_v3_norm(xs_v3_make(-z0, 0, r->x1));
    xs_v3 n2 = xs_v3_norm(xs_v3_make(0, -z0, r->y1));
    xs_v3 n3 = xs_v3_norm(xs_v3_make(z0, 0, -r->x0));
    double g0 = acos(fmax(-1.0, fmin(1.0, -xs_v3_dot(n0, n1))));
    double g1 = acos(fmax(-1.0, fmin(1.0, -xs_v3_dot(n1, n2))));
    double g2 = acos(fmax(-1.0, fmin(1.0, -xs_v3_dot(n2, n3))));
    double g3 = acos(fmax(-1.0, fmin(1.0, -xs_v3_dot(n3, n0))));
    r->b0 = n0.z;
    r->b1 = n2.z;
    r->k = 2.0 * XS_PI - g2 - g3;
    r->S = g0 + g1 - r->k;
    return r->S > 0 && isfinite(r->S);
}

xs_v3 xs_sph_rect_sample(const xs_sph_rect_t *r, double u, double v)
{
    double au = u * r->S + r->k;
    double fu = (cos(au) * r->b0 - r->b1) / sin(au);
    double cu = copysign(1.0, fu) / sqrt(fu * fu + r->b0 * r->b0);
    cu = fmax(-1.0, fmin(1.0, cu));
    double xu = -(cu * r->z0) / sqrt(fmax(1e-300, 1.0 - cu * cu));
    xu = fmax(r->x0, fmin(r->x1, xu));
    double dd = sqrt(xu * xu + r->z0 * r->z0);
    double h0 = r->y0 / sqrt(dd * dd + r->y0 * r->y0);
    double h1 = r->y1 / sqrt(dd * dd + r->y1 * r->y1);
    double hv = h0 + v * (h1 - h0), hv2 = hv * hv;
    double yv = hv2 < 1.0 - 1e-12 ? hv * dd / sqrt(1.0 - hv2) : r->y1;
    yv = fmax(r->y0, fmin(r->y1, yv));
    return xs_v3_add(r->o, xs_v3_add(xs_v3_add(xs_v3_scale(r->x, xu), xs_v3_scale(r->y, yv)),
                                     xs_v3_scale(r->z, r->z0)));
}
