/*
 * Light tracing for caustics (see lighttrace.h).
 *
 * Throughput convention: after the emission sample, beta = I(w) / p(w), and at a surface point
 * x reached by the light path, E[beta g(x, wi)] is the integral of L_i |cos| g over the
 * surfaces and incident directions (for a point light: I / r^2 |cos_x| per unit area). The
 * camera's measurement of pixel j, for a pinhole at the eye whose film is the plane at
 * distance 1 along the view axis, is
 *     I_j = (1 / A_pix) * integral over the pixel of L dA_film
 *         = integral of W_j(w) L(eye <- w) dw,     W_j = 1 / (A_pix cos^3 theta),
 * theta the angle to the view axis, A_pix a pixel's area on that plane. Turning the
 * direction into the area of the point seen (dw = |cos_x| dA / r^2), a light path vertex x
 * adds beta * f(x; wi -> eye) |cos_x| * T * W_j / r^2 to pixel j (for a medium vertex, the
 * phase function instead of f |cos|; sigma_s is in beta), divided by the number of paths.
 */
#include "lighttrace.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bsdf.h"
#include "render.h"
#include "sampling.h"
#include "world.h"

bool xs_lt_material_glossy(const xs_material_t *m)
{
    switch (m->type) {
    case XS_MAT_CONDUCTOR:
        return m->roughness <= XS_LT_GLOSSY_ROUGHNESS;
    case XS_MAT_DIELECTRIC:
        return true;
    case XS_MAT_PLASTIC: /* a diffuse base under a coat of a few percent: the path tracer's */
        return false;
    default:
        return false;
    }
}

/* Bounding sphere of a glossy shape; false if it has none (a mesh that did not load). */
static bool shape_sphere(const xs_scene_t *sc, const xs_geom_t *g, size_t i, xs_v3 *c, double *r)
{
    const xs_shape_t *sh = &sc->shapes[i];
    switch (sh->type) {
    case XS_SHAPE_SPHERE:
        *c = sh->center;
        *r = sh->radius;
        break;
    case XS_SHAPE_QUAD: {
        xs_v3 u = sh->edge_u, v = sh->edge_v;
        *c = xs_v3_add(sh->origin, xs_v3_scale(xs_v3_add(u, v), 0.5));
        *r = 0.5 * fmax(xs_v3_len(xs_v3_add(u, v)), xs_v3_len(xs_v3_sub(u, v)));
        break;
    }
    case XS_SHAPE_MESH: {
        xs_v3 lo, hi;
        if (!xs_geom_mesh_bounds(g, (int)i, &lo, &hi))
            return false;
        *c = xs_v3_scale(xs_v3_add(lo, hi), 0.5);
        *r = 0.5 * xs_v3_len(xs_v3_sub(hi, lo));
        break;
    }
    default:
        return false;
    }
    /* Pad by the geometry's error bound so rounding cannot put a hit outside the cone. */
    *r += 4.0 * xs_geom_error(g, *c) + 1e-9 * *r;
    return true;
}

/* Half-angle of a spot's cone (the outer edge, where its intensity reaches 0). */
static double spot_half_angle(const xs_light_entry_t *e)
{
    return acos(fmax(-1.0, fmin(1.0, e->cos_outer)));
}

/* The cone from point p around a sphere: unit axis and 1 - cos of its half-angle, computed
 * without cancellation for small cones; 2 (every direction) from inside the sphere. */
static double cone_from(xs_v3 p, xs_v3 c, double r, xs_v3 *axis)
{
    xs_v3 v = xs_v3_sub(c, p);
    double d = xs_v3_len(v);
    if (!(d > r)) {
        *axis = xs_v3_make(0, 0, 1);
        return 2.0;
    }
    *axis = xs_v3_scale(v, 1.0 / d);
    double s2 = (r / d) * (r / d);
    return s2 / (1.0 + sqrt(fmax(0.0, 1.0 - s2)));
}

/* True if unit w lies in the cone (axis, omc): 1 - cos = |w - axis|^2 / 2, stable near 0. */
static bool in_cone(xs_v3 w, xs_v3 axis, double omc)
{
    if (omc >= 2.0)
        return true;
    xs_v3 d = xs_v3_sub(w, axis);
    return 0.5 * xs_v3_dot(d, d) <= omc;
}

static bool lt_entry(const xs_light_entry_t *e)
{
    return xs_light_is_point_like(e) || xs_light_is_area(e);
}

/* Centre of an entry, for the selection weights. */
static xs_v3 entry_centre(const xs_light_entry_t *e)
{
    if (e->kind == XS_LK_QUAD)
        return xs_v3_add(e->origin, xs_v3_scale(xs_v3_add(e->edge_u, e->edge_v), 0.5));
    return e->position;
}

/* False if the light cannot reach the sphere (c, r) at all: outside a spot's cone, behind a
 * one-sided quad light. */
static bool can_light(const xs_light_entry_t *e, xs_v3 c, double r)
{
    if (e->kind == XS_LK_SPOT) {
        xs_v3 axis;
        double omc = cone_from(e->position, c, r, &axis);
        if (omc >= 2.0)
            return true;
        double a = acos(fmax(-1.0, fmin(1.0, xs_v3_dot(e->axis, axis))));
        return a < spot_half_angle(e) + acos(fmax(-1.0, 1.0 - omc));
    }
    if (e->kind == XS_LK_QUAD && !e->two_sided)
        return xs_v3_dot(xs_v3_sub(c, e->origin), e->normal) > -r;
    return true;
}

int xs_lt_init(xs_lt_t *lt, const xs_scene_t *sc, const xs_geom_t *g, const xs_lights_t *L,
               xs_error_t *err)
{
    memset(lt, 0, sizeof *lt);
    const xs_integrator_t *in = &sc->integrator;
    if (in->light_tracing == XS_LIGHT_TRACING_OFF || in->estimator != XS_ESTIMATOR_PRODUCTION ||
        !(L->has_point || L->has_area))
        return 0;
    size_t n_glossy = 0;
    for (size_t i = 0; i < sc->n_shapes; i++)
        if (xs_lt_material_glossy(&sc->materials[sc->shapes[i].material]))
            n_glossy++;
    if (!n_glossy)
        return 0;
    size_t cap = n_glossy * L->n;
    lt->cones = calloc(cap, sizeof *lt->cones);
    double *w = calloc(cap, sizeof *w);
    if (!lt->cones || !w) {
        free(w);
        xs_lt_close(lt);
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for light tracing");
    }
    double total = 0, all = 0;
    for (size_t e = 0; e < L->n; e++) {
        const xs_light_entry_t *le = &L->e[e];
        if (!lt_entry(le))
            continue;
        all += xs_light_is_point_like(le) ? 4.0 * XS_PI * xs_luminance(le->intensity) : le->power;
        for (size_t i = 0; i < sc->n_shapes; i++) {
            if (!xs_lt_material_glossy(&sc->materials[sc->shapes[i].material]))
                continue;
            xs_lt_cone_t k = {.entry = (int)e};
            if (!shape_sphere(sc, g, i, &k.centre, &k.radius) || !can_light(le, k.centre, k.radius))
                continue;
            xs_v3 axis;
            double omc = cone_from(entry_centre(le), k.centre, k.radius, &axis);
            double power =
                xs_light_is_point_like(le) ? 4.0 * XS_PI * xs_luminance(le->intensity) : le->power;
            double weight = power * omc / 2.0; /* the power's share in the cone's solid angle */
            if (!(weight > 0) || !isfinite(weight))
                continue;
            lt->cones[lt->n_cones] = k;
            w[lt->n_cones++] = weight;
            total += weight;
        }
    }
    if (!lt->n_cones || !(total > 0)) {
        free(w);
        xs_lt_close(lt);
        return 0;
    }
    lt->cdf = malloc((lt->n_cones + 1) * sizeof *lt->cdf);
    if (!lt->cdf) {
        free(w);
        xs_lt_close(lt);
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for light tracing");
    }
    lt->cdf[0] = 0;
    for (size_t k = 0; k < lt->n_cones; k++)
        lt->cdf[k + 1] = lt->cdf[k] + w[k] / total;
    lt->cdf[lt->n_cones] = 1.0;
    free(w);
    lt->on = true;
    lt->eye = sc->camera.eye;
    double r_near = XS_LT_NEAR * xs_v3_len(xs_v3_sub(sc->camera.look_at, sc->camera.eye));
    lt->near2 = r_near * r_near;
    lt->glossy_share = all > 0 ? fmin(1.0, total / all) : 1.0;
    return 0;
}

void xs_lt_close(xs_lt_t *lt)
{
    free(lt->cones);
    free(lt->cdf);
    memset(lt, 0, sizeof *lt);
}

bool xs_lt_light_tracings(const xs_world_t *w, int entry)
{
    return w->lt.on && entry >= 0 && lt_entry(&w->lights.e[entry]);
}

uint64_t xs_lt_paths(const xs_world_t *w, uint64_t camera_samples)
{
    if (!w->lt.on)
        return 0;
    /* As many light paths as camera samples once XS_LT_FULL_SHARE of the light heads for
     * glossy shapes, fewer in proportion below that: caustics carry about that share of the
     * light, and light paths spent on a sliver of it cost more time than the noise they take
     * away (balls_b.json, 0.007% of its light towards its metal spheres: 1.5x the CPU time for
     * 12% less relMSE with one path per sample). */
    double share = fmin(1.0, w->lt.glossy_share / XS_LT_FULL_SHARE);
    double n = w->scene->integrator.light_paths * (double)camera_samples * share;
    double floor_n = fmin((double)camera_samples, XS_LT_MIN_PATHS);
    return n >= floor_n ? (uint64_t)llround(n) : (uint64_t)fmax(1.0, floor_n);
}

/* ---- emission ---------------------------------------------------------------------------- */

/* Density of direction d from point p of light entry `entry` under the cone mixture
 * (selection of the light and target included). */
static double emit_pdf(const xs_lt_t *lt, int entry, xs_v3 p, xs_v3 d)
{
    double pdf = 0;
    for (size_t k = 0; k < lt->n_cones; k++) {
        const xs_lt_cone_t *c = &lt->cones[k];
        if (c->entry != entry)
            continue;
        xs_v3 axis;
        double omc = cone_from(p, c->centre, c->radius, &axis);
        if (omc > 0 && in_cone(d, axis, omc))
            pdf += (lt->cdf[k + 1] - lt->cdf[k]) / (2.0 * XS_PI * omc);
    }
    return pdf;
}

static size_t pick_cone(const xs_lt_t *lt, double u)
{
    size_t lo = 0, hi = lt->n_cones - 1;
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (u < lt->cdf[mid + 1])
            hi = mid;
        else
            lo = mid + 1;
    }
    return lo;
}

/* A point of a light for emission: the position of a point light, or uniform over an area
 * light's surface with its normal and area density. */
static void emit_point(const xs_light_entry_t *e, double u1, double u2, xs_v3 *y, xs_v3 *ny,
                       double *pdf_a)
{
    switch (e->kind) {
    case XS_LK_QUAD:
        *y =
            xs_v3_add(e->origin, xs_v3_add(xs_v3_scale(e->edge_u, u1), xs_v3_scale(e->edge_v, u2)));
        *ny = e->normal;
        *pdf_a = e->area > 0 ? 1.0 / e->area : 0.0;
        break;
    case XS_LK_SPHERE:
        *ny = xs_sample_uniform_sphere(u1, u2);
        *y = xs_v3_madd(e->position, *ny, e->radius);
        *pdf_a = 1.0 / (4.0 * XS_PI * e->radius * e->radius);
        break;
    default:
        *y = e->position;
        *ny = xs_v3_splat(0.0);
        *pdf_a = 1.0;
        break;
    }
}

/* Radiance (or intensity, for point lights) leaving the emission point in unit direction d,
 * times the cosine at an area light's surface. */
static xs_v3 emitted(const xs_light_entry_t *e, xs_v3 ny, xs_v3 d)
{
    switch (e->kind) {
    case XS_LK_POINT:
        return e->intensity;
    case XS_LK_SPOT:
        return xs_v3_scale(e->intensity, xs_light_spot_factor(e, d));
    case XS_LK_QUAD: {
        double c = xs_v3_dot(d, ny);
        if (e->two_sided)
            c = fabs(c);
        return c > 0 ? xs_v3_scale(e->radiance, c) : xs_v3_splat(0.0);
    }
    case XS_LK_SPHERE: {
        double c = xs_v3_dot(d, ny);
        return c > 0 ? xs_v3_scale(e->radiance, c) : xs_v3_splat(0.0);
    }
    default:
        return xs_v3_splat(0.0);
    }
}

/* ---- the film ---------------------------------------------------------------------------- */

typedef struct share_job {
    const xs_world_t *w;
    uint64_t first, count; /* path indices of the share */
    uint64_t n_paths;      /* of the whole frame */
    double inv_n;
    double inv_pix_area;  /* 1 / A_pix */
    _Atomic int64_t *acc; /* 3 per pixel, fixed point */
    _Atomic uint64_t next_chunk;
    _Atomic uint64_t splats, rays, dropped;
} share_job_t;

#define CHUNK 1024

/* Adds a vertex's contribution towards the eye: c = beta * f|cos| (or phase) at x, before the
 * camera's factors. */
static void splat(share_job_t *j, xs_v3 x, xs_v3 ng, xs_v3 c, xs_sampler_t *s, uint64_t *rays,
                  uint64_t *splats, uint64_t *dropped)
{
    const xs_world_t *w = j->w;
    const xs_camera_rt_t *cam = &w->camera;
    xs_v3 v = xs_v3_sub(x, cam->eye);
    double r2 = xs_v3_dot(v, v);
    if (!(r2 > 0))
        return;
    double r = sqrt(r2);
    xs_v3 dir = xs_v3_scale(v, 1.0 / r); /* from the eye to x */
    double cz = xs_v3_dot(dir, cam->forward);
    if (!(cz > 0))
        return;
    double sx = xs_v3_dot(dir, cam->right) / cz, sy = xs_v3_dot(dir, cam->up) / cz;
    double fx = (sx / (cam->tan_half_fov * cam->aspect) + 1.0) * 0.5 * cam->width;
    double fy = (1.0 - sy / cam->tan_half_fov) * 0.5 * cam->height;
    if (!(fx >= 0 && fx < cam->width && fy >= 0 && fy < cam->height))
        return;
    int px = (int)fx, py = (int)fy;
    if (px >= cam->width || py >= cam->height)
        return;
    xs_geom_seg_t seg;
    if (!xs_geom_segment(w->geom, x, ng, cam->eye, xs_v3_splat(0.0), &seg))
        return;
    (*rays)++;
    if (xs_geom_occluded(w->geom, seg.o, seg.d, 0.0, seg.tmax))
        return;
    xs_v3 T = xs_media_any(&w->media) ? xs_media_transmittance(&w->media, seg.o, seg.d, seg.tmax, s)
                                      : xs_v3_splat(1.0);
    double we = j->inv_pix_area / (cz * cz * cz);
    xs_v3 val = xs_v3_scale(xs_v3_mul(c, T), we / r2 * j->inv_n);
    const double scale = ldexp(1.0, XS_LT_FIXED_BITS), limit = ldexp(1.0, 58);
    double q[3] = {val.x * scale, val.y * scale, val.z * scale};
    for (int k = 0; k < 3; k++)
        if (!(q[k] >= 0 && q[k] < limit)) {
            (*dropped)++;
            return;
        }
    if (q[0] == 0 && q[1] == 0 && q[2] == 0)
        return;
    size_t idx = 3 * ((size_t)py * (size_t)cam->width + (size_t)px);
    for (int k = 0; k < 3; k++)
        atomic_fetch_add_explicit(&j->acc[idx + k], (int64_t)llrint(q[k]), memory_order_relaxed);
    (*splats)++;
}

/* |wo.ns| |wi.ng| / (|wo.ng| |wi.ns|): the adjoint BSDF's correction for shading normals
 * (Veach 1997, section 5.3), wo towards the light side, wi the other direction. */
static double shading_correction(xs_v3 ns, xs_v3 ng, xs_v3 wo, xs_v3 wi)
{
    double num = fabs(xs_v3_dot(wo, ns)) * fabs(xs_v3_dot(wi, ng));
    double den = fabs(xs_v3_dot(wo, ng)) * fabs(xs_v3_dot(wi, ns));
    return den > 0 ? num / den : 0.0;
}

static bool roulette(xs_v3 *beta, double beta0, int vertices, int rr_depth, xs_sampler_t *s)
{
    double u = xs_sample_1d(s);
    if (vertices < rr_depth)
        return true;
    double q = fmin(0.95, xs_v3_maxc(*beta) / beta0);
    if (!(q > 0) || u >= q)
        return false;
    *beta = xs_v3_scale(*beta, 1.0 / q);
    return true;
}

/* One light path. */
static void trace_path(share_job_t *j, uint64_t index, uint64_t *rays, uint64_t *splats,
                       uint64_t *dropped)
{
    const xs_world_t *w = j->w;
    const xs_scene_t *sc = w->scene;
    const xs_lt_t *lt = &w->lt;
    const xs_media_t *M = &w->media;
    const int max_depth = sc->integrator.max_depth, rr_depth = sc->integrator.rr_depth;
    xs_sampler_t s;
    xs_sampler_init(
        &s, xs_rng_key(sc->film.seed, XS_LT_STREAM, (uint32_t)index, (uint32_t)(index >> 32), 0));

    /* Emission towards a glossy shape. */
    const xs_lt_cone_t *cone = &lt->cones[pick_cone(lt, xs_sample_1d(&s))];
    const xs_light_entry_t *le = &w->lights.e[cone->entry];
    xs_v3 y, ny;
    double pdf_a;
    double a1 = xs_sample_1d(&s), a2 = xs_sample_1d(&s);
    emit_point(le, a1, a2, &y, &ny, &pdf_a);
    xs_v3 axis;
    double omc = cone_from(y, cone->centre, cone->radius, &axis);
    double u1 = xs_sample_1d(&s), u2 = xs_sample_1d(&s);
    double one_minus = u1 * omc, cos_t = 1.0 - one_minus;
    double sin_t = sqrt(fmax(0.0, one_minus * (2.0 - one_minus))), phi = 2.0 * XS_PI * u2;
    xs_v3 t, b;
    xs_v3_basis(axis, &t, &b);
    xs_v3 d = xs_v3_norm(
        xs_frame_to_world(xs_v3_make(sin_t * cos(phi), sin_t * sin(phi), cos_t), t, b, axis));
    double pdf = pdf_a * emit_pdf(lt, cone->entry, y, d);
    xs_v3 le_out = emitted(le, ny, d);
    if (!(pdf > 0) || !(xs_v3_maxc(le_out) > 0))
        return;
    xs_v3 beta = xs_v3_scale(le_out, 1.0 / pdf);
    double beta0 = xs_v3_maxc(beta);
    if (!(beta0 > 0) || !isfinite(beta0))
        return;
    xs_v3 o = xs_light_is_area(le) ? xs_geom_offset(w->geom, y, ny, d) : y;

    /* The first segment: light tracing's paths meet a glossy surface first. */
    xs_hit_t hit;
    (*rays)++;
    if (!xs_geom_intersect(w->geom, o, d, 0.0, INFINITY, &hit) || hit.light >= 0 ||
        !xs_lt_material_glossy(&sc->materials[hit.material]))
        return;
    if (xs_media_any(M)) {
        beta = xs_v3_mul(beta, xs_media_transmittance(M, o, d, hit.t, &s));
        if (xs_v3_maxc(beta) <= 0)
            return;
    }
    int vertices = 1;
    for (;;) {
        /* At a surface vertex `hit`, reached along d. */
        const xs_material_t *mat = &sc->materials[hit.material];
        xs_v3 wo = xs_v3_neg(d); /* towards where the light came from */
        xs_bsdf_t bs;
        xs_bsdf_init(&bs, mat, hit.ns, hit.ng, wo);
        if (!xs_lt_material_glossy(mat) && vertices > 1) {
            xs_v3 to_eye = xs_v3_norm(xs_v3_sub(w->camera.eye, hit.p));
            double pdf_b;
            xs_v3 f = xs_bsdf_eval(&bs, wo, to_eye, &pdf_b);
            if (!xs_v3_is_zero(f)) {
                f = xs_v3_scale(f, shading_correction(hit.ns, hit.ng, wo, to_eye));
                splat(j, hit.p, hit.ng, xs_v3_mul(beta, f), &s, rays, splats, dropped);
            }
        }
        if (vertices >= max_depth || !roulette(&beta, beta0, vertices, rr_depth, &s))
            return;
        double v1 = xs_sample_1d(&s), v2 = xs_sample_1d(&s), v3 = xs_sample_1d(&s);
        xs_bsdf_sample_t smp;
        if (!xs_bsdf_sample(&bs, wo, v1, v2, v3, &smp))
            return;
        xs_v3 weight = xs_v3_scale(smp.weight, shading_correction(hit.ns, hit.ng, wo, smp.wi));
        bool refracted = xs_v3_dot(smp.wi, hit.ng) * xs_v3_dot(wo, hit.ng) < 0;
        if (mat->type == XS_MAT_DIELECTRIC && refracted) {
            /* Refraction: the sample's weight carries radiance's 1/eta^2, which importance
             * (what a light path carries) does not. */
            double eta = bs.entering ? mat->ior : 1.0 / mat->ior;
            weight = xs_v3_scale(weight, eta * eta);
        }
        beta = xs_v3_mul(beta, weight);
        if (!(xs_v3_maxc(beta) > 0))
            return;
        xs_v3 ng = xs_v3_dot(hit.ng, smp.wi) >= 0 ? hit.ng : xs_v3_neg(hit.ng);
        o = xs_geom_offset(w->geom, hit.p, ng, smp.wi);
        d = smp.wi;

        /* Segments, with scattering events in media, up to the next surface. */
        for (;;) {
            (*rays)++;
            bool found = xs_geom_intersect(w->geom, o, d, 0.0, INFINITY, &hit);
            double tmax = found ? hit.t : INFINITY;
            if (xs_media_any(M)) {
                xs_flight_t fl;
                xs_v3 emitted = {0, 0, 0}; /* the medium's own emission is the camera's */
                xs_media_free_flight(M, o, d, tmax, &beta, &emitted, &s, &fl);
                if (fl.absorbed || !(xs_v3_maxc(beta) > 0))
                    return;
                if (fl.scattered) {
                    if (++vertices > max_depth)
                        return;
                    xs_v3 to_eye = xs_v3_norm(xs_v3_sub(w->camera.eye, fl.p));
                    double ph = xs_coeffs_phase_eval(&fl.c, to_eye, xs_v3_neg(d));
                    if (ph > 0 && !xs_lt_near_camera(lt, fl.p))
                        splat(j, fl.p, xs_v3_splat(0.0), xs_v3_scale(beta, ph), &s, rays, splats,
                              dropped);
                    if (vertices >= max_depth || !roulette(&beta, beta0, vertices, rr_depth, &s))
                        return;
                    xs_v3 wi;
                    xs_coeffs_phase_sample(&fl.c, xs_v3_neg(d), &s, &wi);
                    o = fl.p;
                    d = wi;
                    continue;
                }
            }
            if (!found || hit.light >= 0 || sc->materials[hit.material].type == XS_MAT_EMISSIVE)
                return;
            break;
        }
        if (++vertices > max_depth)
            return;
    }
}

static void *share_main(void *arg)
{
    share_job_t *j = arg;
    uint64_t rays = 0, splats = 0, dropped = 0;
    for (;;) {
        uint64_t c = atomic_fetch_add(&j->next_chunk, 1);
        uint64_t a = c * CHUNK;
        if (a >= j->count)
            break;
        uint64_t b = a + CHUNK < j->count ? a + CHUNK : j->count;
        for (uint64_t i = a; i < b; i++)
            trace_path(j, j->first + i, &rays, &splats, &dropped);
    }
    atomic_fetch_add(&j->rays, rays);
    atomic_fetch_add(&j->splats, splats);
    atomic_fetch_add(&j->dropped, dropped);
    return NULL;
}

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int xs_lt_trace_share(const xs_world_t *w, int share, uint64_t n_paths, int threads,
                      xs_image_t **out, xs_lt_stats_t *stats, xs_error_t *err)
{
    *out = NULL;
    if (share < 0 || share >= XS_LT_SHARES)
        return xs_error_set(err, XS_EINTERNAL, NULL, "light share %d out of range", share);
    int W = w->camera.width, H = w->camera.height;
    xs_image_t *img = NULL;
    int rc = xs_image_new(W, H, 0, 0, W, H, &img);
    if (rc)
        return xs_error_set(err, rc, NULL, "cannot allocate a %dx%d light share", W, H);
    static const char *const ch[3] = {"R", "G", "B"};
    int c[3];
    for (int k = 0; k < 3; k++)
        if ((c[k] = xs_image_add_channel(img, ch[k])) < 0) {
            xs_image_free(img);
            return xs_error_set(err, XS_ENOMEM, NULL, "cannot add channel %s", ch[k]);
        }
    xs_image_set_attr_int(img, "xs.light_share", share);
    xs_image_set_attr_int(img, "xs.light_paths", (int64_t)n_paths);
    size_t np = (size_t)W * (size_t)H;
    share_job_t j = {.w = w, .n_paths = n_paths};
    j.first = n_paths * (uint64_t)share / XS_LT_SHARES;
    j.count = n_paths * (uint64_t)(share + 1) / XS_LT_SHARES - j.first;
    j.inv_n = n_paths ? 1.0 / (double)n_paths : 0.0;
    double pw = 2.0 * w->camera.tan_half_fov * w->camera.aspect / W,
           ph = 2.0 * w->camera.tan_half_fov / H;
    j.inv_pix_area = 1.0 / (pw * ph);
    double t0 = now_seconds();
    if (w->lt.on && j.count > 0) {
        j.acc = calloc(3 * np, sizeof *j.acc);
        if (!j.acc) {
            xs_image_free(img);
            return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for a light share");
        }
        int n = threads > 0 ? threads : xs_cpu_count();
        pthread_t *tids = calloc((size_t)n, sizeof *tids);
        int started = 0;
        if (tids)
            for (; started < n; started++)
                if (pthread_create(&tids[started], NULL, share_main, &j) != 0)
                    break;
        if (started == 0)
            share_main(&j);
        for (int i = 0; i < started; i++)
            pthread_join(tids[i], NULL);
        free(tids);
        const double unit = ldexp(1.0, -XS_LT_FIXED_BITS);
        for (size_t i = 0; i < np; i++)
            for (int k = 0; k < 3; k++)
                img->data[c[k]][i] = (float)((double)atomic_load(&j.acc[3 * i + k]) * unit);
        free(j.acc);
    }
    if (stats) {
        stats->paths = j.count;
        stats->splats = atomic_load(&j.splats);
        stats->rays = atomic_load(&j.rays);
        stats->dropped = atomic_load(&j.dropped);
        stats->seconds = now_seconds() - t0;
    }
    *out = img;
    return 0;
}

int xs_lt_trace_rect(const xs_world_t *w, int x0, int y0, int x1, int y1, uint64_t n_paths,
                     int threads, xs_image_t *shares[XS_LT_SHARES], xs_lt_stats_t *stats,
                     xs_error_t *err)
{
    int W = w->camera.width, H = w->camera.height, rc = 0;
    for (int k = 0; k < XS_LT_SHARES; k++)
        shares[k] = NULL;
    for (int k = 0; k < XS_LT_SHARES && !rc; k++) {
        if (!xs_lightsum_carries(W, H, k, x0, y0, x1, y1))
            continue;
        xs_lt_stats_t ls = {0};
        rc = xs_lt_trace_share(w, k, n_paths, threads, &shares[k], &ls, err);
        if (stats) {
            stats->paths += ls.paths;
            stats->splats += ls.splats;
            stats->rays += ls.rays;
            stats->dropped += ls.dropped;
            stats->seconds += ls.seconds;
        }
    }
    if (rc)
        for (int k = 0; k < XS_LT_SHARES; k++) {
            xs_image_free(shares[k]);
            shares[k] = NULL;
        }
    return rc;
}
