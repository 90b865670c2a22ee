/*
 * Participating media estimators (see medium.h for the model and the choice between the
 * piecewise-constant and the tracking estimators).
 */
#include "medium.h"

#include <stdlib.h>
#include <string.h>

#include "phase.h"
#include "residual.h"

#define PC_MAX_MEDIA 16        /* closed form only for up to this many homogeneous media */
#define MARCH_MAX_STEPS 100000 /* a marched ray never takes more steps than this */
/* Costs of tracking's steps in ns, for choosing the majorant grids (see xs_media_init). */
#define TRACK_DRAW_NS 25.0  /* a tentative collision: a uniform and a logarithm */
#define TRACK_THIN_NS 12.0  /* thinning it: the fine lookup and a uniform */
#define TRACK_EVENT_NS 20.0 /* a kept collision besides the density: coefficients, event */

/* ---- setup ------------------------------------------------------------------------------ */

int xs_media_init(xs_media_t *M, const xs_scene_t *s, xs_v3 scene_lo, xs_v3 scene_hi,
                  const xs_media_opts_t *opts, xs_error_t *err)
{
    memset(M, 0, sizeof *M);
    if (!s->n_media)
        return 0;
    M->m = calloc(s->n_media, sizeof *M->m);
    if (!M->m)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for media");
    M->n = s->n_media;
    xs_v3 pad = xs_v3_splat(0.05 * xs_v3_len(xs_v3_sub(scene_hi, scene_lo)) + 1e-6);
    xs_v3 fill_lo = xs_v3_sub(scene_lo, pad), fill_hi = xs_v3_add(scene_hi, pad);
    M->lo = xs_v3_splat(INFINITY);
    M->hi = xs_v3_splat(-INFINITY);
    bool all_constant = true;
    for (size_t i = 0; i < s->n_media; i++) {
        const xs_medium_t *src = &s->media[i];
        xs_medium_rt_t *m = &M->m[i];
        m->lo = src->bounded ? src->bmin : fill_lo;
        m->hi = src->bounded ? src->bmax : fill_hi;
        m->sigma_a = src->sigma_a;
        m->sigma_s = src->sigma_s;
        m->sigma_a_le = xs_v3_mul(src->sigma_a, src->emission);
        m->g = xs_phase_clamp_g(src->g);
        int rc = xs_density_field_new(&src->density, &m->density, err);
        if (rc) {
            xs_media_close(M);
            return rc;
        }
        m->constant = xs_density_is_constant(m->density, &m->value);
        all_constant &= m->constant;
        xs_affine_t to_world = {0};
        if (src->has_transform) {
            to_world = xs_affine_of(&src->transform);
            if (!xs_affine_inverse(&to_world, &m->to_local)) {
                xs_media_close(M);
                return xs_error_set(err, XS_EINVALID_FIELD, NULL,
                                    "media[%zu].transform: the map is singular", i);
            }
            m->xf = true;
        }
        /* A density with finite support (a grid, small blobs) bounds the medium: clipped to
         * the given box, or, without one, the support itself, wherever it lies (in the
         * medium's frame when a transform places it). */
        xs_v3 slo, shi;
        bool support = xs_density_support(m->density, &slo, &shi);
        /* Unbounded, transformed, no support: the local box around the scene's fill box,
         * which the world box below clips back to the fill box. */
        bool fill = m->xf && !src->bounded && !support;
        if (fill)
            xs_affine_box(&m->to_local, fill_lo, fill_hi, &m->lo, &m->hi);
        if (support) {
            m->lo = src->bounded ? xs_v3_max(m->lo, slo) : slo;
            m->hi = src->bounded ? xs_v3_min(m->hi, shi) : shi;
        }
        if (m->xf) {
            m->llo = m->lo;
            m->lhi = m->hi;
            xs_affine_box(&to_world, m->llo, m->lhi, &m->lo, &m->hi);
            if (fill) {
                m->lo = xs_v3_max(m->lo, fill_lo);
                m->hi = xs_v3_min(m->hi, fill_hi);
            }
        }
        /* A grid entirely outside its medium's bounds leaves nothing: the medium is dropped
         * from every query rather than given an inverted box. */
        m->empty = !(m->lo.x <= m->hi.x && m->lo.y <= m->hi.y && m->lo.z <= m->hi.z);
        if (m->empty)
            continue;
        if (!xs_v3_is_zero(m->sigma_a_le))
            M->emissive = true;
        M->lo = xs_v3_min(M->lo, m->lo);
        M->hi = xs_v3_max(M->hi, m->hi);
    }
    if (!(M->lo.x <= M->hi.x)) {
        /* Every medium is empty: the scene renders as if it had none. */
        xs_media_close(M);
        return 0;
    }
    M->marching = s->integrator.method == XS_METHOD_MARCHING;
    M->step = s->integrator.step;
    M->pc = M->marching || (all_constant && M->n <= PC_MAX_MEDIA);
    M->homogeneous = all_constant && M->n <= PC_MAX_MEDIA;
    /* The grid serves tracking and the prepass's deterministic quadrature (X-map), so every
     * scene that is not closed-form homogeneous gets one. */
    if (!M->homogeneous) {
        xs_majorant_source_t *src = calloc(M->n, sizeof *src);
        if (!src) {
            xs_media_close(M);
            return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for the majorant grid");
        }
        for (size_t i = 0; i < M->n; i++) {
            if (M->m[i].empty)
                continue; /* sigma_t_max 0: contributes nothing */
            src[i].lo = M->m[i].lo;
            src[i].hi = M->m[i].hi;
            src[i].sigma_t_max = xs_v3_maxc(xs_v3_add(M->m[i].sigma_a, M->m[i].sigma_s));
            src[i].density = M->m[i].density;
            if (M->m[i].xf) {
                src[i].to_local = &M->m[i].to_local;
                src[i].llo = M->m[i].llo;
                src[i].lhi = M->m[i].lhi;
            }
        }
        int rc;
        if (opts && opts->grid_res > 0) {
            rc = xs_majorant_grid_init(&M->grid, M->lo, M->hi, opts->grid_res, src, M->n, err);
        } else {
            /* The grids of least modelled cost (majorant_auto.c), with the costs of this
             * code's tracking steps measured on it: a tentative collision's uniform and
             * logarithm, the thinning lookup and uniform, and for a kept collision the
             * coefficients, the event choice and one density lookup per medium. */
            xs_majorant_model_t model = {
                .draw_ns = TRACK_DRAW_NS, .thin_ns = TRACK_THIN_NS, .density_ns = TRACK_EVENT_NS};
            for (size_t i = 0; i < M->n; i++)
                if (!M->m[i].empty) {
                    model.density_ns += xs_density_eval_cost_ns(M->m[i].density);
                    model.bound_ns += xs_density_bound_cost_ns(M->m[i].density);
                }
            rc = xs_majorant_grid_init_auto(&M->grid, &M->fine, M->lo, M->hi, src, M->n, &model,
                                            &M->grid_choice, err);
            M->has_fine = M->fine.sigma != NULL;
        }
        free(src);
        if (rc) {
            xs_media_close(M);
            return rc;
        }
        M->has_grid = true;
    }
    if (!M->pc) {
        M->residual = calloc(1, sizeof *M->residual);
        int rc = M->residual
                     ? xs_residual_init(M->residual, M, err)
                     : xs_error_set(err, XS_ENOMEM, NULL, "out of memory for the control grid");
        if (rc) {
            xs_media_close(M);
            return rc;
        }
    }
    return 0;
}

void xs_media_close(xs_media_t *M)
{
    for (size_t i = 0; i < M->n; i++)
        xs_density_field_free(M->m[i].density);
    free(M->m);
    if (M->has_grid)
        xs_majorant_grid_close(&M->grid);
    xs_majorant_grid_close(&M->fine);
    xs_residual_close(M->residual);
    free(M->residual);
    memset(M, 0, sizeof *M);
}

/* ---- coefficients and phase ------------------------------------------------------------- */

static inline bool in_box(xs_v3 p, xs_v3 lo, xs_v3 hi)
{
    return p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z;
}

double xs_medium_density_at(const xs_medium_rt_t *m, xs_v3 p)
{
    if (m->empty || !in_box(p, m->lo, m->hi))
        return 0.0;
    if (m->xf) {
        p = xs_affine_apply(&m->to_local, p);
        if (!in_box(p, m->llo, m->lhi))
            return 0.0;
    }
    return m->constant ? m->value : xs_density_eval(m->density, p);
}

void xs_media_coeffs(const xs_media_t *M, xs_v3 p, xs_coeffs_t *c)
{
    c->sigma_a = c->sigma_s = c->sigma_a_le = xs_v3_splat(0.0);
    c->n_phase = 0;
    double wsum = 0;
    for (size_t i = 0; i < M->n; i++) {
        const xs_medium_rt_t *m = &M->m[i];
        double rho = xs_medium_density_at(m, p);
        if (!(rho > 0))
            continue;
        c->sigma_a = xs_v3_madd(c->sigma_a, m->sigma_a, rho);
        c->sigma_s = xs_v3_madd(c->sigma_s, m->sigma_s, rho);
        c->sigma_a_le = xs_v3_madd(c->sigma_a_le, m->sigma_a_le, rho);
        double w = xs_luminance(m->sigma_s) * rho;
        if (!(w > 0))
            continue;
        wsum += w;
        int k = 0;
        while (k < c->n_phase && c->phase_g[k] != m->g)
            k++;
        if (k == c->n_phase) {
            if (c->n_phase < XS_PHASE_MIX) {
                c->n_phase++;
                c->phase_g[k] = m->g;
                c->phase_w[k] = 0;
            } else {
                k = XS_PHASE_MIX - 1; /* more lobes than we mix: merged into the last */
            }
        }
        c->phase_w[k] += w;
    }
    if (wsum > 0)
        for (int k = 0; k < c->n_phase; k++)
            c->phase_w[k] /= wsum;
}

double xs_coeffs_phase_eval(const xs_coeffs_t *c, xs_v3 wo, xs_v3 wi)
{
    if (c->n_phase == 0)
        return xs_phase_eval(0.0, wo, wi);
    double p = 0;
    for (int k = 0; k < c->n_phase; k++)
        p += c->phase_w[k] * xs_phase_eval(c->phase_g[k], wo, wi);
    return p;
}

double xs_coeffs_phase_sample(const xs_coeffs_t *c, xs_v3 wo, xs_sampler_t *s, xs_v3 *wi)
{
    double u0 = xs_sample_dim(s, XS_DIM_LOBE), u1 = xs_sample_dim(s, XS_DIM_DIR),
           u2 = xs_sample_dim(s, XS_DIM_DIR + 1);
    if (c->n_phase <= 1)
        return xs_phase_sample(c->n_phase ? c->phase_g[0] : 0.0, wo, u1, u2, wi);
    int k = 0;
    double acc = c->phase_w[0];
    while (k + 1 < c->n_phase && u0 >= acc)
        acc += c->phase_w[++k];
    xs_phase_sample(c->phase_g[k], wo, u1, u2, wi);
    return xs_coeffs_phase_eval(c, wo, *wi);
}

/* ---- ray / box ------------------------------------------------------------------------- */

static bool clip_box(xs_v3 lo, xs_v3 hi, xs_v3 o, xs_v3 d, double tmin, double tmax, double *t0,
                     double *t1)
{
    double a = tmin, b = tmax;
    for (int i = 0; i < 3; i++) {
        double oi = xs_v3_get(o, i), di = xs_v3_get(d, i);
        double l = xs_v3_get(lo, i), h = xs_v3_get(hi, i);
        if (di == 0) {
            if (oi < l || oi > h)
                return false;
            continue;
        }
        double inv = 1.0 / di;
        double ta = (l - oi) * inv, tb = (h - oi) * inv;
        if (ta > tb) {
            double t = ta;
            ta = tb;
            tb = t;
        }
        if (ta > a)
            a = ta;
        if (tb < b)
            b = tb;
        if (a > b)
            return false;
    }
    *t0 = a;
    *t1 = b;
    return a < b;
}

/* o + t d against one medium's region: its world box, and for a transformed medium the
 * local box too, with the ray mapped into its frame (same t: the map is affine). */
bool xs_medium_clip(const xs_medium_rt_t *m, xs_v3 o, xs_v3 d, double tmin, double tmax, double *t0,
                    double *t1)
{
    if (m->empty || !clip_box(m->lo, m->hi, o, d, tmin, tmax, t0, t1))
        return false;
    if (!m->xf)
        return true;
    xs_v3 lo = xs_affine_apply(&m->to_local, o);
    xs_v3 ld = xs_mat3_apply(m->to_local.m, d);
    return clip_box(m->llo, m->lhi, lo, ld, *t0, *t1, t0, t1);
}

bool xs_media_clip(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmin, double tmax, double *t0,
                   double *t1)
{
    if (!M->n)
        return false;
    return clip_box(M->lo, M->hi, o, d, tmin, tmax, t0, t1);
}

/* ---- piecewise-constant segments -------------------------------------------------------- */

typedef struct pc_iter {
    const xs_media_t *M;
    xs_v3 o, d;
    double ta, tb, step;
    long k, n_steps;
    double bp[2 * PC_MAX_MEDIA + 2];
    int n_bp, i_bp;
    bool marching;
} pc_iter_t;

static bool pc_init_mode(pc_iter_t *it, const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax,
                         bool marching)
{
    it->M = M;
    it->o = o;
    it->d = d;
    it->marching = marching;
    if (!xs_media_clip(M, o, d, 0.0, tmax, &it->ta, &it->tb))
        return false;
    if (marching) {
        double len = it->tb - it->ta;
        it->step = M->step;
        if (len / it->step > MARCH_MAX_STEPS)
            it->step = len / MARCH_MAX_STEPS;
        it->n_steps = (long)ceil(len / it->step);
        if (it->n_steps < 1)
            it->n_steps = 1;
        it->k = 0;
        return true;
    }
    int n = 0;
    it->bp[n++] = it->ta;
    for (size_t i = 0; i < M->n; i++) {
        double a, b;
        if (!xs_medium_clip(&M->m[i], o, d, it->ta, it->tb, &a, &b))
            continue;
        if (a > it->ta)
            it->bp[n++] = a;
        if (b < it->tb)
            it->bp[n++] = b;
    }
    it->bp[n++] = it->tb;
    for (int i = 1; i < n; i++) { /* insertion sort: n is tiny */
        double v = it->bp[i];
        int j = i - 1;
        while (j >= 0 && it->bp[j] > v) {
            it->bp[j + 1] = it->bp[j];
            j--;
        }
        it->bp[j + 1] = v;
    }
    it->n_bp = n;
    it->i_bp = 0;
    return true;
}

static bool pc_init(pc_iter_t *it, const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax)
{
    return pc_init_mode(it, M, o, d, tmax, M->marching);
}

/* Box intervals with their exact constant coefficients (homogeneous media only). */
static bool pc_init_exact(pc_iter_t *it, const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax)
{
    return pc_init_mode(it, M, o, d, tmax, false);
}

static bool pc_next(pc_iter_t *it, double *t0, double *t1, xs_coeffs_t *c)
{
    if (it->marching) {
        if (it->k >= it->n_steps)
            return false;
        *t0 = it->ta + (double)it->k * it->step;
        *t1 = it->k + 1 == it->n_steps ? it->tb : fmin(it->tb, *t0 + it->step);
        it->k++;
    } else {
        for (;;) {
            if (it->i_bp + 1 >= it->n_bp)
                return false;
            *t0 = it->bp[it->i_bp];
            *t1 = it->bp[it->i_bp + 1];
            it->i_bp++;
            if (*t1 > *t0)
                break;
        }
    }
    xs_media_coeffs(it->M, xs_v3_madd(it->o, it->d, 0.5 * (*t0 + *t1)), c);
    return true;
}

/* Channel probabilities for distance sampling: proportional to the throughput. */
static void channel_probs(xs_v3 beta, double P[3])
{
    double b[3] = {fmax(beta.x, 0), fmax(beta.y, 0), fmax(beta.z, 0)};
    double sum = b[0] + b[1] + b[2];
    for (int i = 0; i < 3; i++)
        P[i] = sum > 0 ? b[i] / sum : 1.0 / 3.0;
}

double xs_media_pc_pdf(xs_v3 beta, xs_v3 tau_s, const xs_coeffs_t *c)
{
    double P[3];
    channel_probs(beta, P);
    double pdf = 0;
    for (int i = 0; i < 3; i++)
        pdf += P[i] * xs_v3_get(c->sigma_s, i) * exp(-xs_v3_get(tau_s, i));
    return pdf;
}

/* num_c e^-tnum_c / sum_k P_k den_k e^-tden_k, evaluated relative to the smallest optical
 * depth among the denominator's terms, so it stays finite when every exponential underflows. */
static xs_v3 stable_ratio(xs_v3 num, xs_v3 tnum, const double P[3], xs_v3 den, xs_v3 tden)
{
    double m = INFINITY;
    for (int i = 0; i < 3; i++)
        if (P[i] * xs_v3_get(den, i) > 0)
            m = fmin(m, xs_v3_get(tden, i));
    if (!isfinite(m))
        return xs_v3_splat(0.0);
    double d = 0;
    for (int i = 0; i < 3; i++)
        if (P[i] * xs_v3_get(den, i) > 0)
            d += P[i] * xs_v3_get(den, i) * exp(m - xs_v3_get(tden, i));
    double r[3];
    for (int i = 0; i < 3; i++) {
        double n = xs_v3_get(num, i);
        r[i] = n > 0 ? n * exp(fmin(700.0, m - xs_v3_get(tnum, i))) / d : 0.0;
    }
    return xs_v3_make(r[0], r[1], r[2]);
}

/* Emission of one constant segment, attenuated by tau at its start. */
static xs_v3 segment_emission(xs_v3 tau, xs_v3 sigma_t, xs_v3 sigma_a_le, double dt)
{
    xs_v3 e;
    for (int i = 0; i < 3; i++) {
        double st = xs_v3_get(sigma_t, i), le = xs_v3_get(sigma_a_le, i);
        double t0 = xs_v3_get(tau, i), v;
        if (le <= 0)
            v = 0;
        else if (st * dt < 1e-8)
            v = le * dt * exp(-t0);
        else
            v = le * (exp(-t0) - exp(-(t0 + st * dt))) / st;
        if (i == 0)
            e.x = v;
        else if (i == 1)
            e.y = v;
        else
            e.z = v;
    }
    return e;
}

/*
 * Distance sampling in piecewise-constant media. The scattering distance is sampled from the
 * *scattering* optical depth tau_s of one channel k (chosen with probability P_k in proportion
 * to the throughput), so the pdf is sum_k P_k sigma_s,k e^-tau_s,k; absorption enters the
 * weight as e^-tau_a instead of killing paths. A purely absorbing medium therefore never
 * scatters and its transmittance comes out exactly, without noise.
 */
static void pc_free_flight(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_v3 *beta,
                           xs_v3 *L, xs_sampler_t *s, xs_flight_t *f)
{
    double u_channel = xs_sample_dim(s, XS_DIM_FLIGHT_CHANNEL),
           u_dist = xs_sample_dim(s, XS_DIM_FLIGHT_DIST);
    pc_iter_t it;
    if (!pc_init(&it, M, o, d, tmax))
        return;
    double P[3];
    channel_probs(*beta, P);
    int k = u_channel < P[0] ? 0 : (u_channel < P[0] + P[1] ? 1 : 2);
    double target = -log1p(-u_dist);
    xs_v3 tau = {0, 0, 0}, tau_s = {0, 0, 0};
    xs_v3 beta_in = *beta;
    xs_coeffs_t c;
    double t0, t1;
    while (pc_next(&it, &t0, &t1, &c)) {
        xs_v3 st = xs_v3_add(c.sigma_a, c.sigma_s);
        double dt = t1 - t0;
        if (!f->scattered) {
            double sk = xs_v3_get(c.sigma_s, k), tk = xs_v3_get(tau_s, k);
            if (sk > 0 && tk + sk * dt >= target) {
                double ts = fmin(t1, fmax(t0, t0 + (target - tk) / sk));
                xs_v3 tau_at = xs_v3_madd(tau, st, ts - t0);
                xs_v3 tau_s_at = xs_v3_madd(tau_s, c.sigma_s, ts - t0);
                f->scattered = true;
                f->t = ts;
                f->p = xs_v3_madd(o, d, ts);
                f->c = c;
                f->pdf_t = xs_media_pc_pdf(beta_in, tau_s_at, &c);
                *beta = xs_v3_mul(*beta, stable_ratio(c.sigma_s, tau_at, P, c.sigma_s, tau_s_at));
                if (!M->emissive)
                    return;
                /* Emission is integrated over the whole segment, independently of where
                 * the scattering was sampled: keep walking. */
            }
        }
        if (M->emissive)
            *L = xs_v3_add(*L, xs_v3_mul(beta_in, segment_emission(tau, st, c.sigma_a_le, dt)));
        tau = xs_v3_madd(tau, st, dt);
        tau_s = xs_v3_madd(tau_s, c.sigma_s, dt);
    }
    if (!f->scattered)
        *beta = xs_v3_mul(*beta, stable_ratio(xs_v3_splat(1.0), tau, P, xs_v3_splat(1.0), tau_s));
}

xs_v3 xs_media_pc_tau(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, double t, xs_v3 *tau_s,
                      xs_coeffs_t *c_at_t)
{
    xs_v3 tau = {0, 0, 0};
    *tau_s = tau;
    memset(c_at_t, 0, sizeof *c_at_t);
    pc_iter_t it;
    if (!pc_init(&it, M, o, d, tmax))
        return tau;
    /* Walk the same segments free flight walks for this ray, so that tau(t) and the
     * coefficients at t are exactly those its sampling density was built from. */
    xs_coeffs_t c;
    double t0, t1;
    while (pc_next(&it, &t0, &t1, &c)) {
        if (t0 > t)
            break;
        xs_v3 st = xs_v3_add(c.sigma_a, c.sigma_s);
        double dt = fmin(t1, t) - t0;
        tau = xs_v3_madd(tau, st, dt);
        *tau_s = xs_v3_madd(*tau_s, c.sigma_s, dt);
        if (t1 >= t) {
            *c_at_t = c;
            break;
        }
    }
    return tau;
}

/* ---- tracking --------------------------------------------------------------------------- */

/*
 * Tentative collisions along the DDA walk: a Poisson process of rate sigma_maj(t). One
 * exponential optical depth is drawn per collision and spent across cells (not redrawn at every
 * cell boundary), so a ray through many cells costs one logarithm per collision, and cells with
 * a zero majorant cost nothing but the DDA step. Delta tracking and ratio tracking both walk
 * the collisions this iterator yields.
 *
 * With a fine grid (M->has_fine), the walk's collisions are thinned (Lewis and Shedler 1979):
 * one at x with walk majorant mu is kept with probability mu_f / mu, mu_f = min(mu, fine
 * majorant at x), and yielded with majorant mu_f. Thinning a Poisson process of rate mu by an
 * acceptance probability p(x) gives exactly the Poisson process of rate p(x) mu = mu_f(x), and
 * mu_f(x) >= sigma_t(x) because both grids bound sigma_t over the cell that holds x, so the
 * trackers see a valid majorant and stay unbiased; a dropped collision costs no density lookup.
 */
typedef struct collisions {
    xs_dda_t w;
    double t, t1, mu, tau_left;
    const xs_media_t *M;
    xs_v3 o, d;
} collisions_t;

/* u: the uniform of the first collision's optical depth (drawn even when the ray misses the
 * grid, so the draws that follow do not depend on it). */
static bool collisions_init(collisions_t *c, const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax,
                            double u)
{
    if (!xs_dda_init(&c->w, &M->grid, o, d, 0.0, tmax))
        return false;
    c->t = c->t1 = 0;
    c->mu = 0;
    c->tau_left = -log1p(-u);
    c->M = M;
    c->o = o;
    c->d = d;
    return true;
}

/* The next tentative collision: its distance, point and majorant there. */
static bool collisions_next(collisions_t *c, xs_sampler_t *s, double *t, xs_v3 *p, double *mu)
{
    for (;;) {
        if (c->mu > 0) {
            double span = c->mu * (c->t1 - c->t);
            if (c->tau_left < span) {
                c->t += c->tau_left / c->mu;
                c->tau_left = -log1p(-xs_sample_1d(s));
                *t = c->t;
                *p = xs_v3_madd(c->o, c->d, c->t);
                *mu = c->mu;
                if (!c->M->has_fine)
                    return true;
                double mf = xs_majorant_lookup(&c->M->fine, *p);
                if (mf >= c->mu)
                    return true;
                if (!(mf > 0) || xs_sample_1d(s) * c->mu >= mf)
                    continue; /* thinned away */
                *mu = mf;
                return true;
            }
            c->tau_left -= span;
        }
        double t0;
        if (!xs_dda_next(&c->w, &t0, &c->t1, &c->mu))
            return false;
        c->t = t0;
    }
}

static void track_free_flight(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_v3 *beta,
                              xs_v3 *L, xs_sampler_t *s, xs_flight_t *f)
{
    collisions_t it;
    if (!collisions_init(&it, M, o, d, tmax, xs_sample_dim(s, XS_DIM_FLIGHT_DIST)))
        return;
    double t, mu;
    xs_v3 p;
    while (collisions_next(&it, s, &t, &p, &mu)) {
        xs_coeffs_t c;
        xs_media_coeffs(M, p, &c);
        if (M->emissive)
            *L = xs_v3_add(*L, xs_v3_mul(*beta, xs_v3_scale(c.sigma_a_le, 1.0 / mu)));
        xs_v3 sn = xs_v3_sub(xs_v3_splat(mu), xs_v3_add(c.sigma_a, c.sigma_s));
        sn = xs_v3_max(sn, xs_v3_splat(0.0));
        /* Spectral tracking: event probabilities weighted by the throughput. */
        double pa = xs_v3_avg(xs_v3_mul(*beta, c.sigma_a));
        double ps = xs_v3_avg(xs_v3_mul(*beta, c.sigma_s));
        double pn = xs_v3_avg(xs_v3_mul(*beta, sn));
        double sum = pa + ps + pn;
        double u = xs_sample_1d(s) * sum;
        if (!(sum > 0) || u < pa) {
            f->absorbed = true;
            return;
        }
        if (u < pa + ps) {
            *beta = xs_v3_scale(xs_v3_mul(*beta, c.sigma_s), sum / (mu * ps));
            f->scattered = true;
            f->t = t;
            f->p = p;
            f->c = c;
            f->pdf_t = 0;
            return;
        }
        *beta = xs_v3_scale(xs_v3_mul(*beta, sn), sum / (mu * pn));
    }
}

static xs_v3 ratio_tracking(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_sampler_t *s,
                            xs_v3 *emission)
{
    xs_v3 T = {1, 1, 1};
    collisions_t it;
    if (!collisions_init(&it, M, o, d, tmax, xs_sample_1d(s)))
        return T;
    double t, mu;
    xs_v3 p;
    while (collisions_next(&it, s, &t, &p, &mu)) {
        xs_coeffs_t c;
        xs_media_coeffs(M, p, &c);
        if (emission)
            *emission = xs_v3_add(*emission, xs_v3_mul(T, xs_v3_scale(c.sigma_a_le, 1.0 / mu)));
        xs_v3 ratio =
            xs_v3_sub(xs_v3_splat(1.0), xs_v3_scale(xs_v3_add(c.sigma_a, c.sigma_s), 1.0 / mu));
        T = xs_v3_mul(T, xs_v3_max(ratio, xs_v3_splat(0.0)));
        /* Russian roulette once the transmittance is small: unbiased, bounded work. */
        double tm = xs_v3_maxc(T);
        if (tm < 0.1) {
            if (tm <= 0 || xs_sample_1d(s) >= tm)
                return xs_v3_splat(0.0);
            T = xs_v3_scale(T, 1.0 / tm);
        }
    }
    return T;
}

/* ---- public estimators ------------------------------------------------------------------ */

void xs_media_free_flight(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_v3 *beta, xs_v3 *L,
                          xs_sampler_t *s, xs_flight_t *f)
{
    f->scattered = false;
    f->absorbed = false;
    f->pdf_t = 0;
    if (!M->n)
        return;
    if (M->pc)
        pc_free_flight(M, o, d, tmax, beta, L, s, f);
    else
        track_free_flight(M, o, d, tmax, beta, L, s, f);
}

xs_v3 xs_media_transmittance(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_sampler_t *s)
{
    if (!M->n)
        return xs_v3_splat(1.0);
    if (!M->pc)
        return M->residual ? xs_residual_transmittance(M->residual, M, o, d, tmax, s)
                           : ratio_tracking(M, o, d, tmax, s, NULL);
    pc_iter_t it;
    xs_v3 tau = {0, 0, 0};
    if (pc_init(&it, M, o, d, tmax)) {
        xs_coeffs_t c;
        double t0, t1;
        while (pc_next(&it, &t0, &t1, &c))
            tau = xs_v3_madd(tau, xs_v3_add(c.sigma_a, c.sigma_s), t1 - t0);
    }
    return xs_v3_exp_neg(tau);
}

xs_v3 xs_media_emission(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, xs_sampler_t *s)
{
    xs_v3 e = {0, 0, 0};
    if (!M->n || !M->emissive)
        return e;
    if (!M->pc) {
        ratio_tracking(M, o, d, tmax, s, &e);
        return e;
    }
    pc_iter_t it;
    if (!pc_init(&it, M, o, d, tmax))
        return e;
    xs_v3 tau = {0, 0, 0};
    xs_coeffs_t c;
    double t0, t1;
    while (pc_next(&it, &t0, &t1, &c)) {
        xs_v3 st = xs_v3_add(c.sigma_a, c.sigma_s);
        e = xs_v3_add(e, segment_emission(tau, st, c.sigma_a_le, t1 - t0));
        tau = xs_v3_madd(tau, st, t1 - t0);
    }
    return e;
}

double xs_media_track_pdf_hat(const xs_media_t *M, xs_v3 o, xs_v3 d, double t, const xs_coeffs_t *c)
{
    double tau = 0;
    xs_dda_t w;
    if (M->has_grid && xs_dda_init(&w, &M->grid, o, d, 0.0, t)) {
        double t0, t1, mu;
        while (xs_dda_next(&w, &t0, &t1, &mu))
            tau += mu * (fmin(t1, t) - t0);
    }
    return xs_v3_avg(c->sigma_s) * exp(-tau);
}

/*
 * Deterministic optical depth for the X-map. Closed-form homogeneous media: exact, from the
 * box intervals. Otherwise: the midpoint rule over the majorant grid's segments, with a step of
 * at most two cells and at most 0.5 / sigma_maj (so each step carries little optical
 * depth), and nothing at all in cells whose majorant is 0, where the density is 0.
 */
xs_v3 xs_media_tau_quadrature(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax, uint64_t *steps)
{
    xs_v3 tau = {0, 0, 0};
    if (!M->n)
        return tau;
    if (M->homogeneous) {
        pc_iter_t it;
        if (!pc_init_exact(&it, M, o, d, tmax))
            return tau;
        xs_coeffs_t c;
        double t0, t1;
        while (pc_next(&it, &t0, &t1, &c)) {
            tau = xs_v3_madd(tau, xs_v3_add(c.sigma_a, c.sigma_s), t1 - t0);
            if (steps)
                (*steps)++;
        }
        return tau;
    }
    xs_dda_t w;
    if (!xs_dda_init(&w, &M->grid, o, d, 0.0, tmax))
        return tau;
    double cell = xs_v3_minc(M->grid.cell);
    double t0, t1, mu;
    while (xs_dda_next(&w, &t0, &t1, &mu)) {
        if (!(mu > 0))
            continue;
        double h = fmin(2.0 * cell, 0.5 / mu);
        double len = t1 - t0;
        long n = (long)ceil(len / h);
        if (n < 1)
            n = 1;
        if (n > MARCH_MAX_STEPS)
            n = MARCH_MAX_STEPS;
        double dt = len / (double)n;
        for (long k = 0; k < n; k++) {
            xs_coeffs_t c;
            xs_media_coeffs(M, xs_v3_madd(o, d, t0 + (k + 0.5) * dt), &c);
            tau = xs_v3_madd(tau, xs_v3_add(c.sigma_a, c.sigma_s), dt);
        }
        if (steps)
            *steps += (uint64_t)n;
    }
    return tau;
}

double xs_media_majorant_depth(const xs_media_t *M, xs_v3 o, xs_v3 d, double tmax)
{
    if (!M->n)
        return 0.0;
    if (!M->has_grid) {
        xs_v3 tau = xs_media_tau_quadrature(M, o, d, tmax, NULL);
        return xs_v3_maxc(tau);
    }
    double tau = 0;
    xs_dda_t w;
    if (xs_dda_init(&w, &M->grid, o, d, 0.0, tmax)) {
        double t0, t1, mu;
        while (xs_dda_next(&w, &t0, &t1, &mu))
            tau += mu * (t1 - t0);
    }
    return tau;
}
