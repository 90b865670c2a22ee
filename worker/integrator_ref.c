/*
 * The reference estimator (integrator.estimator = "reference"): a brute-force volumetric path
 * tracer that estimates the same quantity as xs_integrate's production estimator with as
 * little cleverness as possible, so that the two can be compared on scenes that have no
 * closed form (issue 13). It shares with production only the BSDFs, the phase function, the
 * lights' own evaluation, the medium coefficients at a point and the geometry queries; every
 * sampling decision is made here.
 *
 *   - Next-event estimation only for delta lights (point, spot, directional), every one of
 *     them at every vertex: no light selection and no MIS. Everything else that emits (quad
 *     lights, emissive spheres, quads and meshes, the environment, emissive media) is found by
 *     the BSDF or phase sample that continues the path (or the camera ray), with weight 1.
 *   - Media: delta tracking for free flight and ratio tracking for the shadow rays, both
 *     against ONE scalar majorant for the whole media domain (xs_ref_majorant: the sum over
 *     media of max-channel sigma_t times the density's own conservative bound over the
 *     medium's whole box, in its own frame if a transform places it). No majorant grid, no
 *     closed forms, no equiangular sampling, no ray marching: with integrator.method =
 *     "marching" this still tracks the true density, so it is the unbiased answer that
 *     marching approximates, not marching's own answer.
 *   - Collision events (absorption, scattering, null) are chosen with fixed probabilities
 *     avg(sigma_x) / sum (no dependence on the path throughput) and weighted by
 *     sigma_x / (mu P_x) per channel; an absorption ends the path and collects the medium's
 *     emission sigma_a Le / (mu P_a). That is the textbook null-collision estimator of the
 *     integral form of the RTE, unbiased whenever mu >= sigma_t in every channel.
 *   - The opt-in regularisation (integrator.sample_clamp_*, filter_glossy) is production's
 *     alone and biased: the reference ignores it and stays the unbiased answer.
 *   - Russian roulette as production does it (after the vertex's direct light, from rr_depth,
 *     survival min(0.95, max beta)): unbiased.
 *
 * The path-length convention is production's, exactly: max_depth counts vertices (surface
 * bounces and real scattering events); from the vertex numbered max_depth the path still
 * takes one more segment, along which a real collision ends it (the track-length estimate of
 * its transmittance) and absorption collects emission, and whose end adds the emitter it
 * reaches. So both estimators count light that reaches the camera after at most max_depth
 * vertices, and nothing else.
 *
 * The invariant: for every pixel the expected value equals production's (without its opt-in
 * regularisation), which holds as long as the majorant bounds sigma_t everywhere
 * (tests/unit/test_estimators.c checks both).
 *
 * Every random number is xs_sample_1d: the counter stream of this pixel sample, drawn in the
 * order the path needs them, so the image is a pure function of (scene, pixel, sample) and
 * does not depend on tiles or threads. The stratified dimensions (xs_sample_dim) are not used
 * here, except for the pixel position that render.c draws before the path starts.
 */
#include "worker/integrator.h"

#include "worker/bsdf.h"
#include "worker/phase.h"

/* ---- media ------------------------------------------------------------------------------- */

double xs_ref_majorant(const xs_media_t *M)
{
    double mu = 0;
    for (size_t i = 0; i < M->n; i++) {
        const xs_medium_rt_t *m = &M->m[i];
        if (m->empty)
            continue;
        double sigma_t = xs_v3_maxc(xs_v3_add(m->sigma_a, m->sigma_s));
        /* The density's own bound over the box it is evaluated in: the world box, or for a
         * medium placed by a transform its box in its own frame (medium.h). Grown by a hair,
         * as the majorant grid grows its cells, so a point that rounding puts just outside
         * is still covered. */
        xs_v3 lo = m->xf ? m->llo : m->lo, hi = m->xf ? m->lhi : m->hi;
        xs_v3 pad = xs_v3_scale(xs_v3_sub(hi, lo), 1e-6);
        double rho =
            m->constant ? m->value
                        : xs_density_max_in_box(m->density, xs_v3_sub(lo, pad), xs_v3_add(hi, pad));
        mu += sigma_t * rho;
    }
    /* Slack for the renderer summing sigma_a + sigma_s over media in another order. */
    return mu * (1.0 + 1e-9);
}

/* Exponential step at rate mu. */
static double step(xs_sampler_t *s, double mu)
{
    return -log1p(-xs_sample_1d(s)) / mu;
}

typedef enum ref_event { REF_PASSED, REF_SCATTERED, REF_ABSORBED } ref_event_t;

/*
 * Delta tracking along o + t d, t in [0, tmax]. Multiplies *beta by the collision weights and,
 * on absorption, adds the emission collected there (times beta) to *L. On scattering, *t_out
 * and *c get the point and its coefficients.
 */
static ref_event_t delta_track(const xs_world_t *w, xs_v3 o, xs_v3 d, double tmax, xs_v3 *beta,
                               xs_v3 *L, xs_sampler_t *s, double *t_out, xs_coeffs_t *c)
{
    const xs_media_t *M = &w->media;
    const double mu = w->ref_majorant;
    double t, t_end;
    if (!(mu > 0) || !xs_media_clip(M, o, d, 0.0, tmax, &t, &t_end))
        return REF_PASSED;
    for (;;) {
        t += step(s, mu);
        if (!(t < t_end))
            return REF_PASSED;
        xs_media_coeffs(M, xs_v3_madd(o, d, t), c);
        xs_v3 sigma_n = xs_v3_max(xs_v3_sub(xs_v3_splat(mu), xs_v3_add(c->sigma_a, c->sigma_s)),
                                  xs_v3_splat(0.0));
        double pa = xs_v3_avg(c->sigma_a), ps = xs_v3_avg(c->sigma_s), pn = xs_v3_avg(sigma_n);
        double sum = pa + ps + pn;
        double u = xs_sample_1d(s) * sum;
        if (u < pa) {
            /* (sigma_a Le / mu) / (pa / sum) */
            *L = xs_v3_add(*L, xs_v3_mul(*beta, xs_v3_scale(c->sigma_a_le, sum / (mu * pa))));
            return REF_ABSORBED;
        }
        if (u < pa + ps) {
            *beta = xs_v3_mul(*beta, xs_v3_scale(c->sigma_s, sum / (mu * ps)));
            *t_out = t;
            return REF_SCATTERED;
        }
        if (!(pn > 0))
            return REF_ABSORBED; /* rounding put u at the top of the range: nothing left */
        *beta = xs_v3_mul(*beta, xs_v3_scale(sigma_n, sum / (mu * pn)));
    }
}

/* Ratio tracking: an unbiased estimate of the transmittance of o + t d, t in [0, tmax]. */
static xs_v3 ratio_track(const xs_world_t *w, xs_v3 o, xs_v3 d, double tmax, xs_sampler_t *s)
{
    const double mu = w->ref_majorant;
    xs_v3 T = {1, 1, 1};
    double t, t_end;
    if (!(mu > 0) || !xs_media_clip(&w->media, o, d, 0.0, tmax, &t, &t_end))
        return T;
    for (;;) {
        t += step(s, mu);
        if (!(t < t_end))
            return T;
        xs_coeffs_t c;
        xs_media_coeffs(&w->media, xs_v3_madd(o, d, t), &c);
        xs_v3 ratio =
            xs_v3_sub(xs_v3_splat(1.0), xs_v3_scale(xs_v3_add(c.sigma_a, c.sigma_s), 1.0 / mu));
        T = xs_v3_mul(T, xs_v3_max(ratio, xs_v3_splat(0.0)));
        if (xs_v3_is_zero(T))
            return T;
    }
}

/* ---- direct light from delta lights ------------------------------------------------------ */

/* Visibility times transmittance from x (on a surface of geometric normal n, or a free point if
 * n is zero) to the sampled light, along the same offset segment production's shadow rays use
 * (geometry.h): a geometry query, not an estimator. */
static xs_v3 shadow(const xs_world_t *w, xs_v3 x, xs_v3 n, const xs_light_sample_t *ls,
                    xs_sampler_t *s, xs_path_stats_t *st)
{
    xs_geom_seg_t seg;
    if (!xs_world_light_segment(w, x, n, ls, &seg))
        return xs_v3_splat(0.0);
    st->rays++;
    if (xs_geom_occluded(w->geom, seg.o, seg.d, 0.0, seg.tmax))
        return xs_v3_splat(0.0);
    return ratio_track(w, seg.o, seg.d, seg.tmax, s);
}

static bool is_delta_light(const xs_light_entry_t *e)
{
    return e->kind == XS_LK_POINT || e->kind == XS_LK_SPOT || e->kind == XS_LK_DIRECTIONAL;
}

/* Sum over every delta light of phase * Li * T at medium point p. */
static xs_v3 direct_medium(const xs_world_t *w, xs_v3 p, const xs_coeffs_t *c, xs_v3 wo,
                           xs_sampler_t *s, xs_path_stats_t *st)
{
    xs_v3 sum = {0, 0, 0};
    for (size_t i = 0; i < w->lights.n; i++) {
        xs_light_sample_t ls;
        if (!is_delta_light(&w->lights.e[i]) ||
            !xs_light_sample_entry(&w->lights, i, p, 0.5, 0.5, &ls))
            continue;
        double ph = xs_coeffs_phase_eval(c, wo, ls.wi);
        if (!(ph > 0))
            continue;
        xs_v3 T = shadow(w, p, xs_v3_splat(0.0), &ls, s, st);
        sum = xs_v3_add(sum, xs_v3_scale(xs_v3_mul(ls.value, T), ph));
    }
    return sum;
}

/* Sum over every delta light of f * |cos| * Li * T at surface point p. */
static xs_v3 direct_surface(const xs_world_t *w, const xs_bsdf_t *b, xs_v3 p, xs_v3 wo,
                            xs_sampler_t *s, xs_path_stats_t *st)
{
    xs_v3 sum = {0, 0, 0};
    for (size_t i = 0; i < w->lights.n; i++) {
        xs_light_sample_t ls;
        if (!is_delta_light(&w->lights.e[i]) ||
            !xs_light_sample_entry(&w->lights, i, p, 0.5, 0.5, &ls))
            continue;
        double pdf_unused;
        xs_v3 f = xs_bsdf_eval(b, wo, ls.wi, &pdf_unused);
        if (xs_v3_is_zero(f))
            continue;
        xs_v3 T = shadow(w, p, b->ng, &ls, s, st);
        sum = xs_v3_add(sum, xs_v3_mul(xs_v3_mul(f, ls.value), T));
    }
    return sum;
}

/* ---- the path ---------------------------------------------------------------------------- */

/* A direction from the mixture of HG lobes at c: the lobe by its weight, then the lobe's exact
 * sample. The mixture's value over its pdf is 1, so the throughput does not change. */
static xs_v3 sample_phase(const xs_coeffs_t *c, xs_v3 wo, xs_sampler_t *s)
{
    double u_lobe = xs_sample_1d(s), u1 = xs_sample_1d(s), u2 = xs_sample_1d(s);
    double g = 0.0;
    if (c->n_phase > 0) {
        int k = 0;
        double acc = c->phase_w[0];
        while (k + 1 < c->n_phase && u_lobe >= acc)
            acc += c->phase_w[++k];
        g = c->phase_g[k];
    }
    xs_v3 wi;
    xs_phase_sample(g, wo, u1, u2, &wi);
    return wi;
}

/* Production's roulette rule with this estimator's own uniform. */
static bool survive(xs_v3 *beta, int depth, int rr_depth, xs_sampler_t *s)
{
    if (depth < rr_depth)
        return true;
    double q = fmin(0.95, xs_v3_maxc(*beta));
    if (!(q > 0) || xs_sample_1d(s) >= q)
        return false;
    *beta = xs_v3_scale(*beta, 1.0 / q);
    return true;
}

xs_v3 xs_integrate_ref(const xs_world_t *w, xs_v3 o, xs_v3 d, xs_sampler_t *s, xs_path_stats_t *st)
{
    const xs_scene_t *sc = w->scene;
    const int max_depth = sc->integrator.max_depth, rr_depth = sc->integrator.rr_depth;
    xs_v3 L = {0, 0, 0}, beta = {1, 1, 1};
    int depth = 0; /* vertices so far */

    for (;;) {
        xs_hit_t hit;
        st->rays++;
        bool found = xs_geom_intersect(w->geom, o, d, 0.0, INFINITY, &hit);
        double tmax = found ? hit.t : INFINITY;

        if (xs_media_any(&w->media)) {
            double t;
            xs_coeffs_t c;
            ref_event_t ev = delta_track(w, o, d, tmax, &beta, &L, s, &t, &c);
            if (ev == REF_ABSORBED)
                break;
            if (ev == REF_SCATTERED) {
                if (depth >= max_depth)
                    break; /* a real collision on the last segment: it transmits nothing */
                depth++;
                xs_v3 p = xs_v3_madd(o, d, t), wo = xs_v3_neg(d);
                L = xs_v3_add(L, xs_v3_mul(beta, direct_medium(w, p, &c, wo, s, st)));
                if (!survive(&beta, depth, rr_depth, s))
                    break;
                o = p;
                d = sample_phase(&c, wo, s);
                continue;
            }
        }
        if (xs_v3_maxc(beta) <= 0)
            break;

        /* The segment reached its end: an emitter there adds its radiance, weight 1. */
        if (!found) {
            double pdf_unused;
            L = xs_v3_add(L, xs_v3_mul(beta, xs_lights_env_le(&w->lights, o, &pdf_unused)));
            break;
        }
        if (hit.light >= 0) {
            double pdf_unused;
            int entry = w->lights.of_light[hit.light];
            xs_v3 le = xs_lights_hit_le(&w->lights, entry, o, d, hit.t, hit.ng, &pdf_unused);
            L = xs_v3_add(L, xs_v3_mul(beta, le));
            break;
        }
        const xs_material_t *mat = &sc->materials[hit.material];
        if (mat->type == XS_MAT_EMISSIVE) {
            L = xs_v3_add(L, xs_v3_mul(beta, mat->radiance));
            break;
        }
        if (depth >= max_depth)
            break;
        depth++;
        xs_v3 wo = xs_v3_neg(d);
        xs_bsdf_t b;
        xs_bsdf_init(&b, mat, hit.ns, hit.ng, wo);
        L = xs_v3_add(L, xs_v3_mul(beta, direct_surface(w, &b, hit.p, wo, s, st)));
        if (!survive(&beta, depth, rr_depth, s))
            break;
        double u1 = xs_sample_1d(s), u2 = xs_sample_1d(s), u3 = xs_sample_1d(s);
        xs_bsdf_sample_t bs;
        if (!xs_bsdf_sample(&b, wo, u1, u2, u3, &bs))
            break;
        beta = xs_v3_mul(beta, bs.weight);
        if (xs_v3_maxc(beta) <= 0)
            break;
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
