/*
 * Light table and light sampling (see light.h).
 */
#include "worker/light.h"

#include <stdlib.h>
#include <string.h>

#include "worker/light_tree.h"
#include "worker/sampling.h"
#include "worker/sph_rect.h"

static double entry_power(const xs_light_entry_t *e, double scene_radius)
{
    switch (e->kind) {
    case XS_LK_POINT:
        return 4.0 * XS_PI * xs_luminance(e->intensity);
    case XS_LK_SPOT:
        return 2.0 * XS_PI * (1.0 - 0.5 * (e->cos_inner + e->cos_outer)) *
               xs_luminance(e->intensity);
    case XS_LK_QUAD:
        return (e->two_sided ? 2.0 : 1.0) * XS_PI * e->area * xs_luminance(e->radiance);
    case XS_LK_SPHERE:
        return 4.0 * XS_PI * XS_PI * e->radius * e->radius * xs_luminance(e->radiance);
    case XS_LK_DIRECTIONAL:
        return XS_PI * scene_radius * scene_radius * xs_luminance(e->irradiance);
    case XS_LK_ENVIRONMENT:
        return 4.0 * XS_PI * XS_PI * scene_radius * scene_radius * xs_luminance(e->radiance);
    }
    return 0;
}

static xs_light_entry_t *push(xs_lights_t *L)
{
    return &L->e[L->n++];
}

static void set_quad(xs_light_entry_t *e, xs_v3 o, xs_v3 eu, xs_v3 ev, xs_v3 radiance,
                     bool two_sided)
{
    e->kind = XS_LK_QUAD;
    e->origin = o;
    e->edge_u = eu;
    e->edge_v = ev;
    xs_v3 c = xs_v3_cross(eu, ev);
    e->area = xs_v3_len(c);
    e->normal = xs_v3_norm(c);
    e->radiance = radiance;
    e->two_sided = two_sided;
    e->rect = fabs(xs_v3_dot(eu, ev)) <= 1e-9 * xs_v3_len(eu) * xs_v3_len(ev);
}

int xs_lights_init(xs_lights_t *L, const xs_scene_t *s, xs_v3 scene_lo, xs_v3 scene_hi,
                   xs_error_t *err)
{
    *L = (xs_lights_t){.env = -1};
    size_t cap = s->n_lights + s->n_shapes + 1;
    L->e = calloc(cap, sizeof *L->e);
    L->cdf = calloc(cap + 1, sizeof *L->cdf);
    L->of_light = malloc((s->n_lights + 1) * sizeof *L->of_light);
    L->of_shape = malloc((s->n_shapes + 1) * sizeof *L->of_shape);
    if (!L->e || !L->cdf || !L->of_light || !L->of_shape) {
        xs_lights_close(L);
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for lights");
    }
    for (size_t i = 0; i < s->n_lights; i++) {
        const xs_light_t *l = &s->lights[i];
        L->of_light[i] = -1;
        if (l->type == XS_LIGHT_ENVIRONMENT && L->env >= 0) {
            L->e[L->env].radiance = xs_v3_add(L->e[L->env].radiance, l->radiance);
            continue;
        }
        if (l->type == XS_LIGHT_QUAD)
            L->of_light[i] = (int)L->n;
        xs_light_entry_t *e = push(L);
        switch (l->type) {
        case XS_LIGHT_SPOT:
            e->kind = XS_LK_SPOT;
            e->axis = xs_v3_norm(l->direction);
            e->cos_outer = cos(l->cone_deg * XS_PI / 180.0);
            e->cos_inner = cos((l->cone_deg - l->falloff_deg) * XS_PI / 180.0);
            e->position = l->position;
            e->intensity = l->intensity;
            L->has_point = true;
            break;
        case XS_LIGHT_POINT:
            e->kind = XS_LK_POINT;
            e->position = l->position;
            e->intensity = l->intensity;
            L->has_point = true;
            break;
        case XS_LIGHT_QUAD:
            set_quad(e, l->origin, l->edge_u, l->edge_v, l->radiance, false);
            break;
        case XS_LIGHT_DIRECTIONAL:
            e->kind = XS_LK_DIRECTIONAL;
            e->direction = xs_v3_norm(l->direction);
            e->irradiance = l->irradiance;
            break;
        case XS_LIGHT_ENVIRONMENT:
            e->kind = XS_LK_ENVIRONMENT;
            e->radiance = l->radiance;
            L->env = (int)(L->n - 1);
            break;
        }
    }
    for (size_t i = 0; i < s->n_shapes; i++) {
        const xs_shape_t *sh = &s->shapes[i];
        const xs_material_t *m = &s->materials[sh->material];
        L->of_shape[i] = -1;
        if (m->type != XS_MAT_EMISSIVE || xs_luminance(m->radiance) <= 0)
            continue;
        if (sh->type == XS_SHAPE_SPHERE) {
            L->of_shape[i] = (int)L->n;
            xs_light_entry_t *e = push(L);
            e->kind = XS_LK_SPHERE;
            e->position = sh->center;
            e->radius = sh->radius;
            e->radiance = m->radiance;
        } else if (sh->type == XS_SHAPE_QUAD) {
            L->of_shape[i] = (int)L->n;
            set_quad(push(L), sh->origin, sh->edge_u, sh->edge_v, m->radiance, true);
        }
    }
    for (size_t i = 0; i < L->n; i++)
        L->has_area |= xs_light_is_area(&L->e[i]);
    /* Selection: half by power, half uniform. */
    double radius = 0.5 * xs_v3_len(xs_v3_sub(scene_hi, scene_lo));
    if (!(radius > 0) || !isfinite(radius))
        radius = 1.0;
    double total = 0;
    for (size_t i = 0; i < L->n; i++)
        total += fmax(0.0, entry_power(&L->e[i], radius));
    for (size_t i = 0; i < L->n; i++) {
        double p = fmax(0.0, entry_power(&L->e[i], radius));
        L->e[i].power = isfinite(p) ? p : 0.0;
        double by_power = total > 0 && isfinite(total) ? p / total : 1.0 / (double)L->n;
        L->e[i].select_pdf = 0.5 * by_power + 0.5 / (double)L->n;
        L->cdf[i + 1] = L->cdf[i] + L->e[i].select_pdf;
    }
    if (L->n)
        L->cdf[L->n] = 1.0;
    if (L->n > XS_LIGHTS_TREE_MIN) {
        L->tree = malloc(sizeof *L->tree);
        if (!L->tree || xs_light_tree_init(L->tree, L->e, L->n)) {
            free(L->tree);
            L->tree = NULL;
            xs_lights_close(L);
            return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for the light tree");
        }
    }
    return 0;
}

void xs_lights_close(xs_lights_t *L)
{
    free(L->e);
    free(L->cdf);
    free(L->of_light);
    free(L->of_shape);
    if (L->tree)
        xs_light_tree_close(L->tree);
    free(L->tree);
    memset(L, 0, sizeof *L);
    L->env = -1;
}

size_t xs_lights_pick(const xs_lights_t *L, double u)
{
    size_t lo = 0, hi = L->n; /* find i with cdf[i] <= u < cdf[i+1] */
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (L->cdf[mid] <= u)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

double xs_light_local_weight(const xs_light_entry_t *e, xs_v3 p)
{
    switch (e->kind) {
    case XS_LK_POINT:
    case XS_LK_SPOT: {
        xs_v3 d = xs_v3_sub(p, e->position);
        double r2 = xs_v3_dot(d, d);
        double k = e->kind == XS_LK_SPOT && r2 > 0
                       ? xs_light_spot_factor(e, xs_v3_scale(d, 1.0 / sqrt(r2)))
                       : 1.0;
        return xs_luminance(e->intensity) * k / fmax(r2, 1e-12);
    }
    case XS_LK_QUAD: {
        xs_v3 c = xs_v3_add(e->origin, xs_v3_scale(xs_v3_add(e->edge_u, e->edge_v), 0.5));
        xs_v3 d = xs_v3_sub(p, c);
        double r2 = xs_v3_dot(d, d);
        double cosl = r2 > 0 ? xs_v3_dot(d, e->normal) / sqrt(r2) : 1.0;
        if (e->two_sided)
            cosl = fabs(cosl);
        if (cosl <= 0 && r2 > e->area)
            return 0.0; /* well behind a one-sided light */
        /* Solid angle, capped at a hemisphere so points right at the light stay finite. */
        double omega = fmin(2.0 * XS_PI, e->area * fmax(cosl, 0.05) / fmax(r2, 1e-12));
        return xs_luminance(e->radiance) * omega;
    }
    case XS_LK_SPHERE: {
        double r2 = xs_v3_dot(xs_v3_sub(p, e->position), xs_v3_sub(p, e->position));
        double omega = fmin(2.0 * XS_PI, XS_PI * e->radius * e->radius / fmax(r2, 1e-12));
        return xs_luminance(e->radiance) * omega;
    }
    case XS_LK_DIRECTIONAL:
        return xs_luminance(e->irradiance);
    case XS_LK_ENVIRONMENT:
        return XS_PI * xs_luminance(e->radiance);
    }
    return 0.0;
}

#define LOCAL_SHARE 0.9

/* Local probabilities at p into w (n entries); returns false to use the global rule. */
static bool local_probs(const xs_lights_t *L, xs_v3 p, double *w)
{
    if (L->n > XS_LIGHTS_TREE_MIN || L->n < 2)
        return false;
    double sum = 0;
    for (size_t i = 0; i < L->n; i++) {
        w[i] = xs_light_local_weight(&L->e[i], p);
        if (!(w[i] >= 0) || !isfinite(w[i]))
            w[i] = 0;
        sum += w[i];
    }
    if (!(sum > 0))
        return false;
    for (size_t i = 0; i < L->n; i++)
        w[i] = LOCAL_SHARE * w[i] / sum + (1.0 - LOCAL_SHARE) * L->e[i].select_pdf;
    return true;
}

size_t xs_lights_pick_at(const xs_lights_t *L, xs_v3 p, double u, double *prob)
{
    if (L->tree)
        return xs_light_tree_pick(L->tree, p, u, prob);
    double w[XS_LIGHTS_TREE_MIN];
    if (!local_probs(L, p, w)) {
        size_t i = xs_lights_pick(L, u);
        *prob = L->e[i].select_pdf;
        return i;
    }
    double acc = 0;
    size_t i = 0;
    for (; i + 1 < L->n; i++) {
        acc += w[i];
        if (u < acc)
            break;
    }
    *prob = w[i];
    return i;
}

double xs_lights_prob_at(const xs_lights_t *L, xs_v3 p, size_t entry)
{
    if (L->tree)
        return xs_light_tree_prob(L->tree, p, entry);
    double w[XS_LIGHTS_TREE_MIN];
    if (!local_probs(L, p, w))
        return L->e[entry].select_pdf;
    return w[entry];
}

static bool in_cone(const xs_light_entry_t *e, xs_v3 x)
{
    xs_v3 v = xs_v3_sub(x, e->position);
    double l = xs_v3_len(v);
    return l > 0 && xs_v3_dot(v, e->axis) >= e->cos_outer * l;
}

bool xs_light_clip_ray(const xs_light_entry_t *e, xs_v3 o, xs_v3 d, double *a, double *b)
{
    if (e->kind == XS_LK_QUAD && !e->two_sided) {
        /* The half-space in front of a one-sided quad light: s(t) = s0 + t ds > 0. */
        double s0 = xs_v3_dot(xs_v3_sub(o, e->origin), e->normal), ds = xs_v3_dot(d, e->normal);
        if (ds == 0) {
            if (!(s0 > 0))
                return false;
        } else if (ds > 0) {
            *a = fmax(*a, -s0 / ds);
        } else {
            *b = fmin(*b, -s0 / ds);
        }
        return *b > *a;
    }
    if (e->kind != XS_LK_SPOT)
        return *b > *a;
    if (!(*b > *a) || !isfinite(*a) || !isfinite(*b))
        return false;
    /* Boundary candidates: roots of ((v.axis)^2 - c^2 |v|^2) along the ray, and where the ray
     * crosses the plane through the apex normal to the axis; between consecutive candidates
     * membership cannot change, so testing midpoints finds the (single) inside interval. */
    double c2 = e->cos_outer * e->cos_outer;
    xs_v3 co = xs_v3_sub(o, e->position);
    double da = xs_v3_dot(d, e->axis), ca = xs_v3_dot(co, e->axis);
    double A = da * da - c2, B = 2.0 * (da * ca - c2 * xs_v3_dot(d, co));
    double C = ca * ca - c2 * xs_v3_dot(co, co);
    double cand[5];
    int n = 0;
    cand[n++] = *a;
    if (fabs(A) > 1e-12) {
        double disc = B * B - 4.0 * A * C;
        if (disc >= 0) {
            double sq = sqrt(disc);
            double q = -0.5 * (B + copysign(sq, B));
            double r1 = q / A, r2 = q != 0 ? C / q : r1;
            if (r1 > *a && r1 < *b)
                cand[n++] = r1;
            if (r2 > *a && r2 < *b)
                cand[n++] = r2;
        }
    } else if (fabs(B) > 1e-12) {
        double r = -C / B;
        if (r > *a && r < *b)
            cand[n++] = r;
    }
    if (fabs(da) > 1e-12) {
        double th = -ca / da;
        if (th > *a && th < *b)
            cand[n++] = th;
    }
    cand[n++] = *b;
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && cand[j] < cand[j - 1]; j--) {
            double t = cand[j];
            cand[j] = cand[j - 1];
            cand[j - 1] = t;
        }
    double lo = INFINITY, hi = -INFINITY;
    for (int i = 0; i + 1 < n; i++) {
        if (!(cand[i + 1] > cand[i]))
            continue;
        if (in_cone(e, xs_v3_madd(o, d, 0.5 * (cand[i] + cand[i + 1])))) {
            lo = fmin(lo, cand[i]);
            hi = fmax(hi, cand[i + 1]);
        }
    }
    if (!(hi > lo))
        return false;
    *a = lo;
    *b = hi;
    return true;
}

/* The equiangular importance of a point-like light for a segment: I * dtheta / D, over the
 * part of the segment the light can reach. */
/* Where equiangular sampling aims for a light, and the radiant intensity it weighs it by: a
 * point or spot light itself; an area light's centre, with its largest intensity (L A for a
 * quad, L pi r^2 for a sphere). */
static bool equi_target(const xs_light_entry_t *e, xs_v3 *c, double *I)
{
    switch (e->kind) {
    case XS_LK_POINT:
    case XS_LK_SPOT:
        *c = e->position;
        *I = xs_luminance(e->intensity);
        return true;
    case XS_LK_QUAD:
        *c = xs_v3_add(e->origin, xs_v3_scale(xs_v3_add(e->edge_u, e->edge_v), 0.5));
        *I = xs_luminance(e->radiance) * e->area;
        return true;
    case XS_LK_SPHERE:
        *c = e->position;
        *I = xs_luminance(e->radiance) * XS_PI * e->radius * e->radius;
        return true;
    default:
        return false;
    }
}

/* Area lights take part only in scenes without point or spot lights. Measured on
 * scenes/sample.json (a spot, a quad light and an emissive sphere in noise fog): with them,
 * every segment outside the spot's cone paid for an equiangular sample of a dim area light,
 * 1.73x the CPU time per sample, for relMSE 1.04 instead of 1.08 at 16 spp; in a fog room lit
 * by one quad light they give relMSE 0.046 instead of 0.121 for 1.85x the time. */
static double ray_weight(const xs_lights_t *L, const xs_light_entry_t *e, xs_v3 o, xs_v3 d,
                         double a, double b)
{
    xs_v3 c;
    double I;
    if ((L->has_point && xs_light_is_area(e)) || !equi_target(e, &c, &I) ||
        !xs_light_clip_ray(e, o, d, &a, &b) || !isfinite(b))
        return 0.0;
    xs_v3 oc = xs_v3_sub(c, o);
    double delta = xs_v3_dot(oc, d);
    double D = xs_v3_len(xs_v3_sub(oc, xs_v3_scale(d, delta)));
    if (!(D > 1e-9 * (1.0 + fabs(delta))))
        return 0.0; /* the light is on the ray's line: equiangular sampling does not apply */
    double dth = atan((b - delta) / D) - atan((a - delta) / D);
    return I * dth / D;
}

int xs_lights_pick_for_ray(const xs_lights_t *L, xs_v3 o, xs_v3 d, double a, double b, double u,
                           double *prob)
{
    double sum = 0;
    for (size_t i = 0; i < L->n; i++)
        sum += ray_weight(L, &L->e[i], o, d, a, b);
    if (!(sum > 0) || !isfinite(sum))
        return -1;
    double target = u * sum, acc = 0;
    int last = -1;
    for (size_t i = 0; i < L->n; i++) {
        double wi = ray_weight(L, &L->e[i], o, d, a, b);
        if (wi <= 0)
            continue;
        last = (int)i;
        acc += wi;
        if (target < acc) {
            *prob = wi / sum;
            return (int)i;
        }
    }
    *prob = ray_weight(L, &L->e[last], o, d, a, b) / sum;
    return last;
}

double xs_lights_prob_for_ray(const xs_lights_t *L, xs_v3 o, xs_v3 d, double a, double b,
                              size_t entry)
{
    double sum = 0;
    for (size_t i = 0; i < L->n; i++)
        sum += ray_weight(L, &L->e[i], o, d, a, b);
    if (!(sum > 0) || !isfinite(sum))
        return 0.0;
    return ray_weight(L, &L->e[entry], o, d, a, b) / sum;
}

/* The sphere's hemisphere equiangular sampling draws from: the one facing the point of the
 * segment [a, b] nearest its centre. */
static xs_v3 sphere_axis(const xs_light_entry_t *e, xs_v3 o, xs_v3 d, double a, double b)
{
    double t = fmin(fmax(xs_v3_dot(xs_v3_sub(e->position, o), d), a), b);
    xs_v3 v = xs_v3_sub(xs_v3_madd(o, d, t), e->position);
    double len = xs_v3_len(v);
    return len > 0 ? xs_v3_scale(v, 1.0 / len) : xs_v3_neg(d);
}

double xs_light_area_sample(const xs_light_entry_t *e, xs_v3 o, xs_v3 d, double a, double b,
                            double u1, double u2, xs_v3 *y, xs_v3 *ny)
{
    if (e->kind == XS_LK_QUAD) {
        if (!(e->area > 0))
            return 0.0;
        *y =
            xs_v3_add(e->origin, xs_v3_add(xs_v3_scale(e->edge_u, u1), xs_v3_scale(e->edge_v, u2)));
        *ny = e->normal;
        return 1.0 / e->area;
    }
    if (e->kind == XS_LK_SPHERE) {
        xs_v3 axis = sphere_axis(e, o, d, a, b), t, bt;
        xs_v3_basis(axis, &t, &bt);
        double z = u1, r = sqrt(fmax(0.0, 1.0 - z * z)), phi = 2.0 * XS_PI * u2;
        *ny = xs_frame_to_world(xs_v3_make(r * cos(phi), r * sin(phi), z), t, bt, axis);
        *y = xs_v3_madd(e->position, *ny, e->radius);
        return 1.0 / (2.0 * XS_PI * e->radius * e->radius);
    }
    return 0.0;
}

double xs_light_area_pdf(const xs_light_entry_t *e, xs_v3 o, xs_v3 d, double a, double b, xs_v3 y)
{
    if (e->kind == XS_LK_QUAD)
        return e->area > 0 ? 1.0 / e->area : 0.0;
    if (e->kind == XS_LK_SPHERE) {
        xs_v3 n = xs_v3_sub(y, e->position);
        if (xs_v3_dot(n, sphere_axis(e, o, d, a, b)) < 0)
            return 0.0;
        return 1.0 / (2.0 * XS_PI * e->radius * e->radius);
    }
    return 0.0;
}

double xs_light_spot_factor(const xs_light_entry_t *e, xs_v3 dir_from_light)
{
    double c = xs_v3_dot(dir_from_light, e->axis);
    if (c >= e->cos_inner)
        return 1.0;
    if (c <= e->cos_outer)
        return 0.0;
    double x = (c - e->cos_outer) / (e->cos_inner - e->cos_outer);
    return x * x * (3.0 - 2.0 * x);
}

/* 1 - cos(theta_max) of the cone a sphere of radius r subtends at distance d > r, computed
 * without cancellation for small r / d. */
static double cone_one_minus_cos(double r, double d)
{
    double s2 = (r / d) * (r / d);
    return s2 / (1.0 + sqrt(fmax(0.0, 1.0 - s2)));
}

bool xs_light_sample_entry(const xs_lights_t *L, size_t i, xs_v3 p, double u1, double u2,
                           xs_light_sample_t *s)
{
    const xs_light_entry_t *e = &L->e[i];
    s->entry = (int)i;
    switch (e->kind) {
    case XS_LK_POINT:
    case XS_LK_SPOT: {
        xs_v3 d = xs_v3_sub(e->position, p);
        double r2 = xs_v3_dot(d, d);
        if (!(r2 > 0))
            return false;
        s->dist = sqrt(r2);
        s->wi = xs_v3_scale(d, 1.0 / s->dist);
        double k = 1.0 / r2;
        if (e->kind == XS_LK_SPOT)
            k *= xs_light_spot_factor(e, xs_v3_neg(s->wi));
        if (!(k > 0) || !isfinite(k))
            return false;
        s->value = xs_v3_scale(e->intensity, k);
        s->pdf = INFINITY;
        s->delta = true;
        s->y = e->position;
        s->ny = xs_v3_splat(0.0);
        return true;
    }
    case XS_LK_QUAD: {
        xs_sph_rect_t sr;
        bool solid = e->rect && xs_sph_rect_init(&sr, e->origin, e->edge_u, e->edge_v, p);
        xs_v3 y = solid ? xs_sph_rect_sample(&sr, u1, u2)
                        : xs_v3_add(e->origin, xs_v3_add(xs_v3_scale(e->edge_u, u1),
                                                         xs_v3_scale(e->edge_v, u2)));
        xs_v3 d = xs_v3_sub(y, p);
        double r2 = xs_v3_dot(d, d);
        if (!(r2 > 0))
            return false;
        s->dist = sqrt(r2);
        s->wi = xs_v3_scale(d, 1.0 / s->dist);
        double cos_l = -xs_v3_dot(s->wi, e->normal);
        if (e->two_sided)
            cos_l = fabs(cos_l);
        if (cos_l <= 0 || !(e->area > 0))
            return false;
        s->pdf = solid ? 1.0 / sr.S : r2 / (e->area * cos_l);
        s->value = xs_v3_scale(e->radiance, 1.0 / s->pdf);
        s->delta = false;
        s->y = y;
        s->ny = e->normal;
        return true;
    }
    case XS_LK_SPHERE: {
        xs_v3 oc = xs_v3_sub(e->position, p);
        double d = xs_v3_len(oc);
        if (!(d > e->radius * (1.0 + 1e-9)))
            return false; /* inside (or on) the sphere: left to the paths that hit it */
        xs_v3 axis = xs_v3_scale(oc, 1.0 / d), t, b;
        xs_v3_basis(axis, &t, &b);
        double omc = cone_one_minus_cos(e->radius, d);
        double one_minus = u1 * omc; /* 1 - cos(theta), uniform over the cone */
        double cos_t = 1.0 - one_minus;
        double sin_t = sqrt(fmax(0.0, one_minus * (2.0 - one_minus)));
        double phi = 2.0 * XS_PI * u2;
        s->wi =
            xs_frame_to_world(xs_v3_make(sin_t * cos(phi), sin_t * sin(phi), cos_t), t, b, axis);
        /* Distance to the near intersection along wi. */
        double disc = e->radius * e->radius - d * d * sin_t * sin_t;
        s->dist = d * cos_t - sqrt(fmax(0.0, disc));
        if (!(s->dist > 0))
            return false;
        s->pdf = 1.0 / (2.0 * XS_PI * omc);
        s->value = xs_v3_scale(e->radiance, 1.0 / s->pdf);
        s->delta = false;
        s->y = xs_v3_madd(p, s->wi, s->dist);
        s->ny = xs_v3_norm(xs_v3_sub(s->y, e->position));
        return true;
    }
    case XS_LK_DIRECTIONAL:
        s->wi = xs_v3_neg(e->direction);
        s->dist = INFINITY;
        s->y = s->ny = xs_v3_splat(0.0);
        s->value = e->irradiance;
        s->pdf = INFINITY;
        s->delta = true;
        return true;
    case XS_LK_ENVIRONMENT:
        s->wi = xs_sample_uniform_sphere(u1, u2);
        s->dist = INFINITY;
        s->y = s->ny = xs_v3_splat(0.0);
        s->pdf = 1.0 / (4.0 * XS_PI);
        s->value = xs_v3_scale(e->radiance, 4.0 * XS_PI);
        s->delta = false;
        return true;
    }
    return false;
}

bool xs_lights_sample(const xs_lights_t *L, xs_v3 p, double u_pick, double u1, double u2,
                      xs_light_sample_t *s)
{
    if (!L->n)
        return false;
    double q;
    size_t i = xs_lights_pick_at(L, p, u_pick, &q);
    if (!(q > 0) || !xs_light_sample_entry(L, i, p, u1, u2, s))
        return false;
    s->value = xs_v3_scale(s->value, 1.0 / q);
    if (!s->delta)
        s->pdf *= q;
    return true;
}

xs_v3 xs_lights_hit_le(const xs_lights_t *L, int entry, xs_v3 p, xs_v3 w, double t, xs_v3 ng,
                       double *pdf)
{
    *pdf = 0;
    const xs_light_entry_t *e = &L->e[entry];
    if (e->kind == XS_LK_QUAD) {
        double cos_l = -xs_v3_dot(w, e->normal);
        if (e->two_sided)
            cos_l = fabs(cos_l);
        if (cos_l <= 0)
            return xs_v3_splat(0.0);
        xs_sph_rect_t sr;
        bool solid = e->rect && xs_sph_rect_init(&sr, e->origin, e->edge_u, e->edge_v, p);
        *pdf = xs_lights_prob_at(L, p, (size_t)entry) *
               (solid ? 1.0 / sr.S : t * t / (e->area * cos_l));
        return e->radiance;
    }
    if (e->kind == XS_LK_SPHERE) {
        double d = xs_v3_len(xs_v3_sub(e->position, p));
        if (d > e->radius * (1.0 + 1e-9))
            *pdf = xs_lights_prob_at(L, p, (size_t)entry) /
                   (2.0 * XS_PI * cone_one_minus_cos(e->radius, d));
        (void)ng;
        return e->radiance;
    }
    return xs_v3_splat(0.0);
}

xs_v3 xs_lights_env_le(const xs_lights_t *L, xs_v3 p, double *pdf)
{
    if (L->env < 0) {
        *pdf = 0;
        return xs_v3_splat(0.0);
    }
    *pdf = xs_lights_prob_at(L, p, (size_t)L->env) / (4.0 * XS_PI);
    return L->e[L->env].radiance;
}
