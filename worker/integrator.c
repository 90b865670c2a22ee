/*
 * The volumetric path tracer (see integrator.h).
 *
 * A path alternates: trace to the next surface; in media, sample a free flight along the
 * segment (or, on the last segment a path may take, only attenuate it); at a vertex, add
 * direct light and continue. Direct light at a vertex x for a light sample y is
 *     beta * f(x) * Le(y) * T(x, y) * G / p_light * w_light,
 * and a continuation that reaches an emitter adds beta * Le * w_bsdf, with w the power
 * heuristic between the light's and the BSDF's (or phase function's) solid-angle pdfs.
 */
#include "integrator.h"

#include "bsdf.h"
#include "phase.h"
#include "sampling.h"

/* Equiangular sampling of a point light at c over t in [a, b] of the ray o + t d. */
typedef struct equi {
    double delta, dist, th_a, th_b;
    bool ok;
} equi_t;

static equi_t equi_setup(xs_v3 o, xs_v3 d, double a, double b, xs_v3 c)
{
    equi_t e = {0};
    xs_v3 oc = xs_v3_sub(c, o);
    e.delta = xs_v3_dot(oc, d);
    e.dist = xs_v3_len(xs_v3_sub(oc, xs_v3_scale(d, e.delta)));
    if (!(e.dist > 1e-9 * (1.0 + fabs(e.delta))) || !(b > a) || !isfinite(b))
        return e;
    e.th_a = atan((a - e.delta) / e.dist);
    e.th_b = atan((b - e.delta) / e.dist);
    e.ok = e.th_b > e.th_a;
    return e;
}

static double equi_pdf(const equi_t *e, double t)
{
    double x = t - e->delta;
    return e->dist / ((e->th_b - e->th_a) * (e->dist * e->dist + x * x));
}

static double equi_sample(const equi_t *e, double u, double *pdf)
{
    double t = e->delta + e->dist * tan(e->th_a + u * (e->th_b - e->th_a));
    *pdf = equi_pdf(e, t);
    return t;
}

/* The ray segment a medium vertex was sampled on, for the equiangular MIS weight. */
typedef struct segment {
    xs_v3 o, d;
    double tmax;
    xs_v3 beta; /* throughput at the segment's start: fixes the distance pdf */
} segment_t;

/* Power heuristic over three strategies: the weight of the one with density a. */
static double mis3(double a, double b, double c)
{
    if (!(a > 0))
        return 0.0;
    if (isinf(a))
        return 1.0;
    if (isinf(b) || isinf(c))
        return 0.0;
    double a2 = a * a;
    return a2 / (a2 + b * b + c * c);
}

/* The density with which a medium vertex x continues in direction wi, given the phase
 * function's value ph there: phase sampling alone, or mixed with the glow strategy. */
static double medium_dir_pdf(const xs_world_t *w, xs_v3 x, double ph, xs_v3 wi)
{
    if (!w->glow.n)
        return ph;
    return XS_GLOW_ALPHA * xs_glow_pdf(&w->glow, x, wi) + (1.0 - XS_GLOW_ALPHA) * ph;
}

/* The continuation from a medium vertex at x: a direction (*wi), *beta weighted by the phase
 * function over the density it was drawn with, which is returned. */
static double medium_continue(const xs_world_t *w, const xs_coeffs_t *c, xs_v3 x, xs_v3 wo,
                              xs_sampler_t *s, xs_v3 *wi, xs_v3 *beta)
{
    if (!w->glow.n)
        return xs_coeffs_phase_sample(c, wo, s, wi);
    double u = xs_sample_1d(s), u1 = xs_sample_1d(s), u2 = xs_sample_1d(s);
    double ph;
    if (u < XS_GLOW_ALPHA) {
        if (!xs_glow_sample(&w->glow, x, u / XS_GLOW_ALPHA, u1, u2, wi))
            return 0.0;
        ph = xs_coeffs_phase_eval(c, wo, *wi);
    } else {
        ph = xs_coeffs_phase_sample(c, wo, s, wi);
    }
    double pdf = medium_dir_pdf(w, x, ph, *wi);
    if (!(pdf > 0) || !(ph > 0)) {
        *beta = xs_v3_splat(0.0);
        return 0.0;
    }
    *beta = xs_v3_scale(*beta, ph / pdf);
    return pdf;
}

/* The density with which a surface vertex at x with a BSDF that is not a delta continues in
 * direction wi, given the BSDF's sampling density pdf_b there. */
static double surface_dir_pdf(const xs_world_t *w, xs_v3 x, double pdf_b, xs_v3 wi)
{
    if (!w->glow.n)
        return pdf_b;
    return XS_GLOW_ALPHA * xs_glow_pdf(&w->glow, x, wi) + (1.0 - XS_GLOW_ALPHA) * pdf_b;
}

/* The continuation from a surface vertex at x: BSDF sampling with (u1, u2, u3), mixed with the
 * glow strategy unless the BSDF is a delta. Fills *bs as xs_bsdf_sample does (weight over the
 * density the direction was drawn with, pdf that density). */
static bool surface_continue(const xs_world_t *w, const xs_bsdf_t *b, xs_v3 x, xs_v3 wo, double u1,
                             double u2, double u3, xs_sampler_t *s, xs_bsdf_sample_t *bs)
{
    if (!w->glow.n || xs_bsdf_is_delta(b))
        return xs_bsdf_sample(b, wo, u1, u2, u3, bs);
    double u = xs_sample_1d(s), g1 = xs_sample_1d(s), g2 = xs_sample_1d(s);
    if (u < XS_GLOW_ALPHA) {
        if (!xs_glow_sample(&w->glow, x, u / XS_GLOW_ALPHA, g1, g2, &bs->wi))
            return false;
        bs->delta = false;
    } else {
        if (!xs_bsdf_sample(b, wo, u1, u2, u3, bs))
            return false;
        if (bs->delta) { /* a delta lobe of a mixed BSDF: the glow never makes it */
            bs->weight = xs_v3_scale(bs->weight, 1.0 / (1.0 - XS_GLOW_ALPHA));
            return true;
        }
    }
    double pdf_b;
    xs_v3 f = xs_bsdf_eval(b, wo, bs->wi, &pdf_b);
    double pdf = surface_dir_pdf(w, x, pdf_b, bs->wi);
    if (!(pdf > 0) || xs_v3_is_zero(f))
        return false;
    bs->weight = xs_v3_scale(f, 1.0 / pdf);
    bs->pdf = pdf;
    return true;
}

/*
 * Area lights in media: three strategies make the same path o -> x (scattering at t on the
 * segment) -> y (a point of area light i):
 *   E  equiangular: light i chosen for the segment (q_ray), y on it (p_A), t towards y (p_e);
 *   D  distance sampling of t (pdf_d), then next-event estimation at x (its solid-angle pdf,
 *      selection included);
 *   P  distance sampling of t, then the phase function's direction hits y.
 * Divided by pdf_d(t) |cos_y| / r^2, D's and P's densities are their solid-angle pdfs at x;
 * this returns E's in the same units, q_ray p_A p_e r^2 / (|cos_y| pdf_d), 0 where E cannot
 * make the path. pdf_d is the one the point-light weights use (exact in piecewise-constant
 * media, the tracking stand-in otherwise), so the three weights sum to one.
 */
static double equi_area_density(const xs_world_t *w, const segment_t *seg, double t, double pdf_d,
                                size_t i, xs_v3 y, xs_v3 ny)
{
    const xs_lights_t *L = &w->lights;
    const xs_light_entry_t *e = &L->e[i];
    double a, b;
    if (!(pdf_d > 0) || !xs_light_is_area(e) ||
        !xs_media_clip(&w->media, seg->o, seg->d, 0.0, seg->tmax, &a, &b))
        return 0.0;
    double q = xs_lights_prob_for_ray(L, seg->o, seg->d, a, b, i);
    double ca = a, cb = b;
    if (!(q > 0) || !xs_light_clip_ray(e, seg->o, seg->d, &ca, &cb) || t < ca || t > cb)
        return 0.0;
    double pa = xs_light_area_pdf(e, seg->o, seg->d, ca, cb, y);
    equi_t eq = equi_setup(seg->o, seg->d, ca, cb, y);
    if (!(pa > 0) || !eq.ok)
        return 0.0;
    xs_v3 v = xs_v3_sub(y, xs_v3_madd(seg->o, seg->d, t));
    double r2 = xs_v3_dot(v, v);
    double cos_y = fabs(xs_v3_dot(v, ny)) / sqrt(r2);
    if (!(cos_y > 0) || !(r2 > 0))
        return 0.0;
    return q * pa * equi_pdf(&eq, t) * r2 / (cos_y * pdf_d);
}

/* Transmittance from x (on a surface of geometric normal n, or a medium vertex if n is zero)
 * towards a light sample, 0 if occluded. The segment is offset at both ends (geometry.h), so
 * neither x's surface nor the emitter's own can block it, wherever the scene sits. */
static xs_v3 shadow(const xs_world_t *w, xs_v3 x, xs_v3 n, const xs_light_sample_t *ls,
                    xs_sampler_t *s, xs_path_stats_t *st)
{
    xs_geom_seg_t seg;
    if (!xs_world_light_segment(w, x, n, ls, &seg))
        return xs_v3_splat(0.0);
    st->rays++;
    if (xs_geom_occluded(w->geom, seg.o, seg.d, 0.0, seg.tmax))
        return xs_v3_splat(0.0);
    return xs_media_transmittance(&w->media, seg.o, seg.d, seg.tmax, s);
}

/* Direct light at a medium vertex. */
static xs_v3 nee_medium(const xs_world_t *w, const xs_flight_t *f, xs_v3 wo, const segment_t *seg,
                        xs_sampler_t *s, xs_path_stats_t *st)
{
    double u0 = xs_sample_dim(s, XS_DIM_NEE_PICK), u1 = xs_sample_dim(s, XS_DIM_NEE_UV),
           u2 = xs_sample_dim(s, XS_DIM_NEE_UV + 1);
    xs_light_sample_t ls;
    if (!xs_lights_sample(&w->lights, f->p, u0, u1, u2, &ls))
        return xs_v3_splat(0.0);
    double ph = xs_coeffs_phase_eval(&f->c, wo, ls.wi);
    if (!(ph > 0))
        return xs_v3_splat(0.0);
    double mis = 1.0;
    const xs_light_entry_t *e = &w->lights.e[ls.entry];
    if (!ls.delta) {
        double pe = 0;
        if (w->equiangular && xs_light_is_area(e)) {
            double pdf_d = w->media.pc
                               ? f->pdf_t
                               : xs_media_track_pdf_hat(&w->media, seg->o, seg->d, f->t, &f->c);
            pe = equi_area_density(w, seg, f->t, pdf_d, (size_t)ls.entry, ls.y, ls.ny);
        }
        double pc = medium_dir_pdf(w, f->p, ph, ls.wi);
        mis = pe > 0 ? mis3(ls.pdf, pc, pe) : xs_mis_power(ls.pdf, pc);
    } else if (w->equiangular && xs_light_is_point_like(e)) {
        double a, b, ca, cb;
        if (xs_media_clip(&w->media, seg->o, seg->d, 0.0, seg->tmax, &a, &b) &&
            (ca = a, cb = b, xs_light_clip_ray(e, seg->o, seg->d, &ca, &cb))) {
            /* The equiangular density of this light on the segment, over the same interval
             * the equiangular strategy samples (0 outside it). */
            equi_t eq = equi_setup(seg->o, seg->d, ca, cb, e->position);
            bool inside = f->t >= ca && f->t <= cb;
            if (eq.ok) {
                double pdf_d = w->media.pc
                                   ? f->pdf_t
                                   : xs_media_track_pdf_hat(&w->media, seg->o, seg->d, f->t, &f->c);
                double q_vertex = xs_lights_prob_at(&w->lights, f->p, (size_t)ls.entry);
                double q_ray =
                    xs_lights_prob_for_ray(&w->lights, seg->o, seg->d, a, b, (size_t)ls.entry);
                mis = xs_mis_power(pdf_d * q_vertex, inside ? q_ray * equi_pdf(&eq, f->t) : 0.0);
            }
        }
    }
    if (!(mis > 0))
        return xs_v3_splat(0.0);
    /* sigma_s is already in beta: free flight weighted the scattering event by it. */
    xs_v3 T = shadow(w, f->p, xs_v3_splat(0.0), &ls, s, st);
    return xs_v3_scale(xs_v3_mul(ls.value, T), ph * mis);
}

/* The distance strategy's density at t for a throughput beta at the segment's start, and the
 * coefficients and transmittance there (as equiangular() computes them for point lights). */
static double scatter_at(const xs_world_t *w, xs_v3 o, xs_v3 d, double tmax, double t, xs_v3 beta,
                         xs_sampler_t *s, xs_coeffs_t *c, xs_v3 *T)
{
    const xs_media_t *M = &w->media;
    if (M->pc) {
        xs_v3 tau_s;
        *T = xs_v3_exp_neg(xs_media_pc_tau(M, o, d, tmax, t, &tau_s, c));
        return xs_v3_is_zero(c->sigma_s) ? 0.0 : xs_media_pc_pdf(beta, tau_s, c);
    }
    xs_media_coeffs(M, xs_v3_madd(o, d, t), c);
    if (xs_v3_is_zero(c->sigma_s))
        return 0.0;
    double pdf_d = xs_media_track_pdf_hat(M, o, d, t, c);
    *T = xs_media_transmittance(M, o, d, t, s);
    return pdf_d;
}

/* Strategy E for area light i (see equi_area_density), already chosen with probability q_ray
 * for the light-clipped interval [a, b] of the segment. */
static xs_v3 equiangular_area(const xs_world_t *w, xs_v3 o, xs_v3 d, double tmax, xs_v3 beta,
                              size_t i, double q_ray, double a, double b, double u_t,
                              xs_sampler_t *s, xs_path_stats_t *st)
{
    const xs_lights_t *L = &w->lights;
    const xs_light_entry_t *e = &L->e[i];
    double u1 = xs_sample_dim(s, XS_DIM_EQUI_AREA), u2 = xs_sample_1d(s);
    xs_v3 y, ny;
    double pa = xs_light_area_sample(e, o, d, a, b, u1, u2, &y, &ny);
    equi_t eq = equi_setup(o, d, a, b, y);
    if (!(pa > 0) || !eq.ok)
        return xs_v3_splat(0.0);
    double pdf_e;
    double t = equi_sample(&eq, u_t, &pdf_e);
    if (!(pdf_e > 0) || !(t >= a && t <= b))
        return xs_v3_splat(0.0);
    xs_coeffs_t c;
    xs_v3 T = {0, 0, 0};
    double pdf_d = scatter_at(w, o, d, tmax, t, beta, s, &c, &T);
    if (!(pdf_d > 0) || xs_v3_maxc(T) <= 0)
        return xs_v3_splat(0.0);
    xs_v3 x = xs_v3_madd(o, d, t);
    xs_light_sample_t ls = {.y = y, .ny = ny, .entry = (int)i};
    xs_v3 v = xs_v3_sub(y, x);
    double r2 = xs_v3_dot(v, v);
    ls.dist = sqrt(r2);
    if (!(ls.dist > 0))
        return xs_v3_splat(0.0);
    ls.wi = xs_v3_scale(v, 1.0 / ls.dist);
    double pdf_l;
    xs_v3 le = xs_lights_hit_le(L, (int)i, x, ls.wi, ls.dist, ny, &pdf_l);
    double cos_y = -xs_v3_dot(ls.wi, ny);
    if (e->kind == XS_LK_QUAD && e->two_sided)
        cos_y = fabs(cos_y);
    double ph = xs_coeffs_phase_eval(&c, xs_v3_neg(d), ls.wi);
    if (!(cos_y > 0) || xs_v3_is_zero(le) || !(ph > 0))
        return xs_v3_splat(0.0);
    double pe = q_ray * pa * pdf_e * r2 / (cos_y * pdf_d);
    double mis = mis3(pe, pdf_l, medium_dir_pdf(w, x, ph, ls.wi));
    if (!(mis > 0))
        return xs_v3_splat(0.0);
    xs_v3 Tl = shadow(w, x, xs_v3_splat(0.0), &ls, s, st);
    /* sigma_s T ph Le Tl G over q_ray p_A p_e, G = cos_y / r^2. */
    xs_v3 v3 = xs_v3_mul(xs_v3_mul(c.sigma_s, T), xs_v3_mul(le, Tl));
    return xs_v3_scale(v3, ph * mis * cos_y / (r2 * q_ray * pa * pdf_e));
}

/* Equiangular estimate of single scattering of a point or spot light along a segment. The
 * caller multiplies by the throughput; beta is the throughput at the segment's start. In
 * piecewise-constant media the distance pdf is exact and the transmittance closed form or
 * quadrature; under tracking, the transmittance is ratio tracking and the distance pdf in the
 * MIS weight its deterministic stand-in (medium.h). */
static xs_v3 equiangular(const xs_world_t *w, xs_v3 o, xs_v3 d, double tmax, xs_v3 beta,
                         xs_sampler_t *s, xs_path_stats_t *st)
{
    double u_pick = xs_sample_dim(s, XS_DIM_EQUI), u_t = xs_sample_dim(s, XS_DIM_EQUI + 1);
    const xs_lights_t *L = &w->lights;
    const xs_media_t *M = &w->media;
    double a, b;
    if (!xs_media_clip(M, o, d, 0.0, tmax, &a, &b))
        return xs_v3_splat(0.0);
    double q_ray;
    int li = xs_lights_pick_for_ray(L, o, d, a, b, u_pick, &q_ray);
    if (li < 0 || !(q_ray > 0))
        return xs_v3_splat(0.0);
    size_t i = (size_t)li;
    const xs_light_entry_t *e = &L->e[i];
    if (!xs_light_clip_ray(e, o, d, &a, &b))
        return xs_v3_splat(0.0);
    if (xs_light_is_area(e))
        return equiangular_area(w, o, d, tmax, beta, i, q_ray, a, b, u_t, s, st);
    equi_t eq = equi_setup(o, d, a, b, e->position);
    if (!eq.ok)
        return xs_v3_splat(0.0);
    double pdf_e;
    double t = equi_sample(&eq, u_t, &pdf_e);
    if (!(pdf_e > 0) || !(t >= a && t <= b))
        return xs_v3_splat(0.0);
    xs_v3 x = xs_v3_madd(o, d, t);
    xs_coeffs_t c;
    xs_v3 T, tau_s;
    double pdf_d;
    if (M->pc) {
        T = xs_v3_exp_neg(xs_media_pc_tau(M, o, d, tmax, t, &tau_s, &c));
        if (xs_v3_is_zero(c.sigma_s))
            return xs_v3_splat(0.0);
        pdf_d = xs_media_pc_pdf(beta, tau_s, &c);
    } else {
        xs_media_coeffs(M, x, &c);
        if (xs_v3_is_zero(c.sigma_s))
            return xs_v3_splat(0.0);
        pdf_d = xs_media_track_pdf_hat(M, o, d, t, &c);
        T = xs_media_transmittance(M, o, d, t, s);
    }
    xs_light_sample_t ls;
    if (!xs_light_sample_entry(L, i, x, 0.5, 0.5, &ls))
        return xs_v3_splat(0.0);
    double ph = xs_coeffs_phase_eval(&c, xs_v3_neg(d), ls.wi);
    /* The two strategies for light i at t: equiangular (ray-aware choice of the light, then
     * t) and distance sampling (t, then the light chosen at the vertex). */
    double mis = xs_mis_power(q_ray * pdf_e, pdf_d * xs_lights_prob_at(L, x, i));
    if (!(ph > 0) || !(mis > 0) || xs_v3_maxc(T) <= 0)
        return xs_v3_splat(0.0);
    xs_v3 Tl = shadow(w, x, xs_v3_splat(0.0), &ls, s, st);
    xs_v3 v = xs_v3_mul(xs_v3_mul(c.sigma_s, T), xs_v3_mul(ls.value, Tl));
    return xs_v3_scale(v, ph * mis / (pdf_e * q_ray));
}

/* Direct light at a surface vertex. lt_glossy: the vertex is glossy and the path's first
 * vertex was not, so point and spot lights are light tracing's here (lighttrace.h). */
static xs_v3 nee_surface(const xs_world_t *w, const xs_bsdf_t *b, xs_v3 p, xs_v3 wo, bool lt_glossy,
                         xs_sampler_t *s, xs_path_stats_t *st)
{
    double u0 = xs_sample_dim(s, XS_DIM_NEE_PICK), u1 = xs_sample_dim(s, XS_DIM_NEE_UV),
           u2 = xs_sample_dim(s, XS_DIM_NEE_UV + 1);
    xs_light_sample_t ls;
    if (!xs_lights_sample(&w->lights, p, u0, u1, u2, &ls))
        return xs_v3_splat(0.0);
    if (lt_glossy && xs_lt_light_tracings(w, ls.entry))
        return xs_v3_splat(0.0);
    double pdf_b;
    xs_v3 f = xs_bsdf_eval(b, wo, ls.wi, &pdf_b);
    if (xs_v3_is_zero(f))
        return xs_v3_splat(0.0);
    double mis = ls.delta ? 1.0 : xs_mis_power(ls.pdf, surface_dir_pdf(w, p, pdf_b, ls.wi));
    xs_v3 T = shadow(w, p, b->ng, &ls, s, st);
    return xs_v3_scale(xs_v3_mul(xs_v3_mul(f, ls.value), T), mis);
}

/* Adds one light contribution c of a path with `vertices` scattering or surface vertices to L,
 * clamped (opt-in, biased) to the largest RGB component integrator.sample_clamp_direct
 * allows for paths of at most one vertex, or sample_clamp_indirect for longer ones, keeping
 * its colour. Clamps of 0 are off and leave the sum exactly as it would be without them. */
static void add_light(xs_v3 *L, xs_v3 c, int vertices, const xs_integrator_t *in)
{
    double limit = vertices <= 1 ? in->sample_clamp_direct : in->sample_clamp_indirect;
    if (limit > 0) {
        double m = xs_v3_maxc(c);
        if (m > limit)
            c = xs_v3_scale(c, limit / m);
    }
    *L = xs_v3_add(*L, c);
}

/* The medium vertex the current ray left, for strategy P's weight when the ray hits an area
 * light (equi_area_density). */
typedef struct medium_vertex {
    bool valid;
    segment_t seg;
    double t, pdf_t;
    xs_coeffs_t c;
} medium_vertex_t;

/* The MIS weight of a continuation from the path's last vertex (its direction's pdf prev_pdf)
 * that hits emitter `entry` at hit: against next-event estimation (pdf_l), and against
 * equiangular sampling of area lights when that vertex was a scattering event in a medium. */
static double hit_weight(const xs_world_t *w, const medium_vertex_t *mv, double prev_pdf,
                         double pdf_l, int entry, const xs_hit_t *hit)
{
    if (isinf(prev_pdf))
        return 1.0;
    if (mv->valid && w->equiangular) {
        double pdf_d = w->media.pc
                           ? mv->pdf_t
                           : xs_media_track_pdf_hat(&w->media, mv->seg.o, mv->seg.d, mv->t, &mv->c);
        double pe = equi_area_density(w, &mv->seg, mv->t, pdf_d, (size_t)entry, hit->p, hit->ng);
        if (pe > 0)
            return mis3(prev_pdf, pdf_l, pe);
    }
    return xs_mis_power(prev_pdf, pdf_l);
}

/* Where a ray ends, when that is on light: the weighted radiance it brings back (the MIS
 * weight applied; 0 for light tracing's paths), and true; false where it ends on a surface
 * that scatters. */
static bool ray_end_light(const xs_world_t *w, bool found, const xs_hit_t *hit, xs_v3 o, xs_v3 d,
                          const medium_vertex_t *mv, double prev_pdf, bool prev_lt, xs_v3 *out)
{
    *out = xs_v3_splat(0.0);
    if (!found) {
        double pdf_l;
        xs_v3 le = xs_lights_env_le(&w->lights, o, &pdf_l);
        double mis = isinf(prev_pdf) ? 1.0 : xs_mis_power(prev_pdf, pdf_l);
        *out = xs_v3_scale(le, mis);
        return true;
    }
    if (hit->light >= 0) {
        double pdf_l;
        int entry = w->lights.of_light[hit->light];
        if (prev_lt && xs_lt_light_tracings(w, entry))
            return true; /* light tracing's path (lighttrace.h) */
        xs_v3 le = xs_lights_hit_le(&w->lights, entry, o, d, hit->t, hit->ng, &pdf_l);
        *out = xs_v3_scale(le, hit_weight(w, mv, prev_pdf, pdf_l, entry, hit));
        return true;
    }
    const xs_material_t *mat = &w->scene->materials[hit->material];
    if (mat->type != XS_MAT_EMISSIVE)
        return false;
    /* Emissive spheres and quads are in the light table: MIS with light sampling. Emissive
     * meshes are not, and keep the full weight. */
    int entry = hit->shape >= 0 ? w->lights.of_shape[hit->shape] : -1;
    if (prev_lt && xs_lt_light_tracings(w, entry))
        return true;
    double mis = 1.0;
    if (entry >= 0 && !isinf(prev_pdf)) {
        double pdf_l;
        xs_lights_hit_le(&w->lights, entry, o, d, hit->t, hit->ng, &pdf_l);
        mis = hit_weight(w, mv, prev_pdf, pdf_l, entry, hit);
    }
    *out = xs_v3_scale(mat->radiance, mis);
    return true;
}

static bool roulette(xs_v3 *beta, int depth, int rr_depth, xs_sampler_t *s)
{
    double u = xs_sample_dim(s, XS_DIM_RR);
    if (depth < rr_depth)
        return true;
    double q = fmin(0.95, xs_v3_maxc(*beta));
    if (!(q > 0) || u >= q)
        return false;
    *beta = xs_v3_scale(*beta, 1.0 / q);
    return true;
}

xs_v3 xs_integrate(const xs_world_t *w, xs_v3 o, xs_v3 d, xs_sampler_t *s, xs_path_stats_t *st)
{
    if (w->scene->integrator.estimator == XS_ESTIMATOR_REFERENCE)
        return xs_integrate_ref(w, o, d, s, st);
    const xs_scene_t *sc = w->scene;
    const xs_media_t *M = &w->media;
    const xs_integrator_t *in = &sc->integrator;
    const int max_depth = in->max_depth, rr_depth = in->rr_depth;
    const bool clamping = in->sample_clamp_direct > 0 || in->sample_clamp_indirect > 0;
    xs_v3 L = {0, 0, 0}, beta = {1, 1, 1};
    double prev_pdf = INFINITY; /* pdf of the direction that produced the ray; inf = delta */
    double min_pdf = INFINITY;  /* smallest pdf of the path's non-delta bounces (filter glossy) */
    medium_vertex_t mv = {0};   /* the ray's origin, when it is a scattering event */
    int depth = 0;
    bool first_keeps = false; /* the first vertex keeps the path's light here, not light
                                 tracing's: a glossy surface, or scattering next to the eye
                                 (lighttrace.h) */
    bool prev_lt = false;     /* the ray left a glossy vertex of a path whose first was not */

    for (;;) {
        xs_hit_t hit;
        /* This segment's decisions use the stratified dimensions of vertex `depth`: the
         * equiangular and free-flight draws on the segment, then those of the vertex it
         * ends at (rng.h). */
        xs_sampler_at_vertex(s, depth);
        st->rays++;
        bool found = xs_geom_intersect(w->geom, o, d, 0.0, INFINITY, &hit);
        double tmax = found ? hit.t : INFINITY;
        bool last = depth >= max_depth;

        if (xs_media_any(M)) {
            if (last) {
                add_light(&L, xs_v3_mul(beta, xs_media_emission(M, o, d, tmax, s)), depth, in);
                beta = xs_v3_mul(beta, xs_media_transmittance(M, o, d, tmax, s));
            } else {
                segment_t seg = {o, d, tmax, beta};
                if (w->equiangular)
                    add_light(&L, xs_v3_mul(beta, equiangular(w, o, d, tmax, beta, s, st)),
                              depth + 1, in);
                /* A segment that ends on an emitter's surface brings its light back attenuated
                 * by a ratio-tracking estimate of the transmittance, whatever the free flight
                 * below decides: the same mean as counting it only when the flight gets
                 * through (probability T, weight 1), without that binary noise, which is what
                 * a lamp seen through fog shows at low spp. The flight then only decides
                 * whether the path scatters on the way. Not for rays that escape to the
                 * environment: there the light scattered in is about what the sky sends (a
                 * furnace: exactly), and the binary choice between the two is the quieter. */
                xs_v3 end_le;
                bool ends_lit =
                    found && ray_end_light(w, found, &hit, o, d, &mv, prev_pdf, prev_lt, &end_le);
                if (ends_lit && !xs_v3_is_zero(end_le))
                    add_light(&L,
                              xs_v3_mul(xs_v3_mul(beta, end_le),
                                        xs_media_transmittance(M, o, d, tmax, s)),
                              depth, in);
                xs_flight_t f;
                if (clamping) { /* the segment's emission as one contribution */
                    xs_v3 Le = {0, 0, 0};
                    xs_media_free_flight(M, o, d, tmax, &beta, &Le, s, &f);
                    add_light(&L, Le, depth, in);
                } else {
                    xs_media_free_flight(M, o, d, tmax, &beta, &L, s, &f);
                }
                if (f.absorbed)
                    break;
                if (ends_lit && !f.scattered)
                    break; /* its light is counted above */
                if (f.scattered) {
                    depth++;
                    if (depth == 1)
                        first_keeps = w->lt.on && xs_lt_near_camera(&w->lt, f.p);
                    xs_v3 wo = xs_v3_neg(d);
                    add_light(&L, xs_v3_mul(beta, nee_medium(w, &f, wo, &seg, s, st)), depth, in);
                    if (!roulette(&beta, depth, rr_depth, s))
                        break;
                    xs_v3 wi;
                    prev_pdf = medium_continue(w, &f.c, f.p, wo, s, &wi, &beta);
                    if (!(prev_pdf > 0) || xs_v3_maxc(beta) <= 0)
                        break;
                    min_pdf = fmin(min_pdf, prev_pdf);
                    mv = (medium_vertex_t){true, seg, f.t, f.pdf_t, f.c};
                    prev_lt = false;
                    o = f.p;
                    d = wi;
                    continue;
                }
            }
        }
        if (xs_v3_maxc(beta) <= 0)
            break;

        xs_v3 end_le;
        if (ray_end_light(w, found, &hit, o, d, &mv, prev_pdf, prev_lt, &end_le)) {
            add_light(&L, xs_v3_mul(beta, end_le), depth, in);
            break;
        }
        const xs_material_t *mat = &sc->materials[hit.material];
        if (last)
            break;
        depth++;
        xs_v3 wo = xs_v3_neg(d);
        xs_bsdf_t b;
        xs_bsdf_init(&b, mat, hit.ns, hit.ng, wo);
        if (in->filter_glossy > 0 && isfinite(min_pdf)) {
            /* Cycles' rule: after bounces whose smallest pdf is p, glossy lobes get at least
             * GGX alpha sqrt(1 - filter_glossy * p) / 2 (none once that product reaches 1). */
            double blur_pdf = in->filter_glossy * min_pdf;
            if (blur_pdf < 1.0)
                xs_bsdf_blur(&b, 0.5 * sqrt(1.0 - blur_pdf));
        }
        bool glossy = w->lt.on && xs_lt_material_glossy(mat);
        if (depth == 1)
            first_keeps = glossy;
        if (!xs_bsdf_is_delta(&b))
            add_light(&L,
                      xs_v3_mul(beta, nee_surface(w, &b, hit.p, wo, glossy && !first_keeps, s, st)),
                      depth, in);
        else
            (void)xs_sample_1d(s); /* keep the dimension layout of non-delta vertices close */
        if (!roulette(&beta, depth, rr_depth, s))
            break;
        double u1 = xs_sample_dim(s, XS_DIM_DIR), u2 = xs_sample_dim(s, XS_DIM_DIR + 1),
               u3 = xs_sample_dim(s, XS_DIM_LOBE);
        xs_bsdf_sample_t bs;
        if (!surface_continue(w, &b, hit.p, wo, u1, u2, u3, s, &bs))
            break;
        beta = xs_v3_mul(beta, bs.weight);
        if (xs_v3_maxc(beta) <= 0)
            break;
        prev_pdf = bs.delta ? INFINITY : bs.pdf;
        min_pdf = fmin(min_pdf, prev_pdf);
        mv.valid = false;
        prev_lt = glossy && !first_keeps;
        /* Offset along the geometric normal to the side the new direction leaves on. */
        xs_v3 ng = xs_v3_dot(hit.ng, bs.wi) >= 0 ? hit.ng : xs_v3_neg(hit.ng);
        o = xs_geom_offset(w->geom, hit.p, ng, bs.wi);
        d = bs.wi;
    }
    if (!xs_v3_finite(L)) {
        st->nonfinite++;
        return xs_v3_splat(0.0);
    }
    return L;
}
