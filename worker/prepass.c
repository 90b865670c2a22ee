/*
 * The XS-map prepass (see prepass.h for what each map is and how F is defined).
 */
#include "prepass.h"

#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../proto/png.h"
#include "../proto/xsmap.h"
#include "cost.h"
#include "parallel.h"
#include "render.h"
#include "saliency.h"
#include "snapshot.h"

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- airlight ------------------------------------------------------------------------ */

static xs_v3 fluence_at(const xs_lights_t *L, xs_v3 c)
{
    xs_v3 sum = {0, 0, 0};
    for (size_t i = 0; i < L->n; i++) {
        const xs_light_entry_t *e = &L->e[i];
        switch (e->kind) {
        case XS_LK_POINT:
        case XS_LK_SPOT: {
            xs_v3 d = xs_v3_sub(c, e->position);
            double r2 = xs_v3_dot(d, d);
            if (!(r2 > 0))
                break;
            double k = 1.0 / r2;
            if (e->kind == XS_LK_SPOT)
                k *= xs_light_spot_factor(e, xs_v3_scale(d, 1.0 / sqrt(r2)));
            sum = xs_v3_madd(sum, e->intensity, k);
            break;
        }
        case XS_LK_DIRECTIONAL:
            sum = xs_v3_add(sum, e->irradiance);
            break;
        case XS_LK_ENVIRONMENT:
            sum = xs_v3_madd(sum, e->radiance, 4.0 * XS_PI);
            break;
        case XS_LK_QUAD: {
            xs_v3 mid = xs_v3_add(e->origin, xs_v3_scale(xs_v3_add(e->edge_u, e->edge_v), 0.5));
            xs_v3 d = xs_v3_sub(c, mid);
            double r2 = xs_v3_dot(d, d);
            double cosl = r2 > 0 ? fabs(xs_v3_dot(d, e->normal)) / sqrt(r2) : 0;
            double omega = r2 > 0 ? fmin(2.0 * XS_PI, e->area * cosl / r2) : 2.0 * XS_PI;
            sum = xs_v3_madd(sum, e->radiance, omega);
            break;
        }
        case XS_LK_SPHERE: {
            double d = xs_v3_len(xs_v3_sub(c, e->position));
            double omega =
                d > e->radius
                    ? 2.0 * XS_PI * (1.0 - sqrt(fmax(0.0, 1.0 - (e->radius / d) * (e->radius / d))))
                    : 4.0 * XS_PI;
            sum = xs_v3_madd(sum, e->radiance, omega);
            break;
        }
        }
    }
    return sum;
}

static xs_v3 airlight(const xs_world_t *w)
{
    const xs_media_t *M = &w->media;
    xs_v3 F = {0, 0, 0};
    double wsum = 0;
    for (size_t i = 0; i < M->n; i++) {
        const xs_medium_rt_t *m = &M->m[i];
        double rho = 0;
        for (int k = 0; k < 64; k++) {
            xs_v3 f = {((k & 3) + 0.5) / 4.0, (((k >> 2) & 3) + 0.5) / 4.0, ((k >> 4) + 0.5) / 4.0};
            /* Over the medium's own box: the local one when a transform places it. */
            xs_v3 lo = m->xf ? m->llo : m->lo, hi = m->xf ? m->lhi : m->hi;
            xs_v3 p = xs_v3_add(lo, xs_v3_mul(f, xs_v3_sub(hi, lo)));
            rho += m->empty ? 0.0 : m->constant ? m->value : xs_density_eval(m->density, p);
        }
        rho /= 64.0;
        xs_v3 st = xs_v3_add(m->sigma_a, m->sigma_s);
        double wi = xs_v3_avg(st) * rho;
        if (!(wi > 0))
            continue;
        xs_v3 albedo = {st.x > 0 ? m->sigma_s.x / st.x : 0, st.y > 0 ? m->sigma_s.y / st.y : 0,
                        st.z > 0 ? m->sigma_s.z / st.z : 0};
        xs_v3 c = xs_v3_scale(xs_v3_add(m->lo, m->hi), 0.5);
        xs_v3 Fi = xs_v3_scale(xs_v3_mul(albedo, fluence_at(&w->lights, c)), 1.0 / (4.0 * XS_PI));
        F = xs_v3_madd(F, Fi, wi);
        wsum += wi;
    }
    return wsum > 0 ? xs_v3_scale(F, 1.0 / wsum) : F;
}

/* ---- hashes -------------------------------------------------------------------------- */

static void hash_str(uint64_t h, char out[17])
{
    snprintf(out, 17, "%016" PRIx64, h);
}

static const struct {
    const char *attr, *what;
    uint64_t (*fn)(const xs_scene_t *);
} hash_checks[] = {
    {"xs.hash_geometry", "geometry", xs_scene_hash_geometry},
    {"xs.hash_camera", "camera or film", xs_scene_hash_camera},
    {"xs.hash_lights", "lights", xs_scene_hash_lights},
};

int xs_prepass_check(const xs_scene_t *scene, const xs_image_t *maps, xs_error_t *err)
{
    if (maps->width != scene->film.width || maps->height != scene->film.height || maps->x0 != 0 ||
        maps->y0 != 0 || maps->x1 != maps->width || maps->y1 != maps->height)
        return xs_error_set(err, XS_ECONFLICT, "maps",
                            "the maps are %dx%d (window [%d,%d)x[%d,%d)), the scene's film is "
                            "%dx%d",
                            maps->width, maps->height, maps->x0, maps->x1, maps->y0, maps->y1,
                            scene->film.width, scene->film.height);
    for (size_t i = 0; i < sizeof hash_checks / sizeof *hash_checks; i++) {
        const xs_image_attr_t *a = xs_image_get_attr(maps, hash_checks[i].attr);
        char want[17];
        hash_str(hash_checks[i].fn(scene), want);
        if (!a || a->type != XS_ATTR_STRING)
            return xs_error_set(err, XS_ECONFLICT, "maps",
                                "the maps have no %s attribute: not made by xsworker prepass",
                                hash_checks[i].attr);
        if (strcmp(a->s, want))
            return xs_error_set(err, XS_ECONFLICT, "maps",
                                "the maps were made for another %s (%s %s, this scene %s)",
                                hash_checks[i].what, hash_checks[i].attr, a->s, want);
    }
    const char *need[] = {XS_CH_DEPTH, "snapshot.R", "snapshot.G", "snapshot.B"};
    for (size_t i = 0; i < sizeof need / sizeof *need; i++)
        if (xs_image_channel(maps, need[i]) < 0)
            return xs_error_set(err, XS_ECONFLICT, "maps", "the maps lack the %s channel", need[i]);
    return 0;
}

/* ---- stages -------------------------------------------------------------------------- */

typedef struct stage {
    const xs_world_t *w;
    xs_image_t *img;
    int c_depth, c_x, c_snap[3];
    _Atomic uint64_t steps;
} stage_t;

/* Depth and snapshot of one row (skipped when reused). */
static void row_snapshot(void *arg, int y)
{
    stage_t *st = arg;
    xs_image_t *img = st->img;
    for (int x = 0; x < img->width; x++) {
        double depth;
        xs_v3 snap = xs_snapshot_pixel(st->w, x, y, &depth);
        *xs_image_at(img, st->c_depth, x, y) = (float)depth;
        *xs_image_at(img, st->c_snap[0], x, y) = (float)snap.x;
        *xs_image_at(img, st->c_snap[1], x, y) = (float)snap.y;
        *xs_image_at(img, st->c_snap[2], x, y) = (float)snap.z;
    }
}

/* X of one row, from the depth as stored (float), so that a reuse of the same depth buffer
 * gives the same bits as a fresh prepass. */
static void row_x(void *arg, int y)
{
    stage_t *st = arg;
    const xs_world_t *w = st->w;
    xs_image_t *img = st->img;
    uint64_t steps = 0;
    for (int x = 0; x < img->width; x++) {
        double depth = *xs_image_at(img, st->c_depth, x, y);
        double X = 1.0;
        if (xs_media_any(&w->media)) {
            xs_v3 d = xs_camera_dir(&w->camera, x + 0.5, y + 0.5);
            xs_v3 tau = xs_media_tau_quadrature(&w->media, w->camera.eye, d,
                                                isfinite(depth) ? depth : INFINITY, &steps);
            X = xs_luminance(xs_v3_exp_neg(tau));
        }
        *xs_image_at(img, st->c_x, x, y) = (float)X;
    }
    atomic_fetch_add(&st->steps, steps);
}

/* The k-th smallest of v[0..n) (Hoare's selection; reorders v), in expected linear time. */
static float select_kth(float *v, size_t n, size_t k)
{
    size_t lo = 0, hi = n - 1;
    while (lo < hi) {
        float pivot = v[lo + (hi - lo) / 2];
        size_t i = lo, j = hi;
        while (i <= j) {
            while (v[i] < pivot)
                i++;
            while (v[j] > pivot)
                j--;
            if (i <= j) {
                float t = v[i];
                v[i] = v[j];
                v[j] = t;
                i++;
                if (j == 0)
                    break;
                j--;
            }
        }
        if (k <= j)
            hi = j;
        else if (k >= i)
            lo = i;
        else
            return v[k];
    }
    return v[k];
}

static int add_channels(xs_image_t *img, const char *const *names, size_t n, xs_error_t *err)
{
    for (size_t i = 0; i < n; i++)
        if (xs_image_channel(img, names[i]) < 0 && xs_image_add_channel(img, names[i]) < 0)
            return xs_error_set(err, XS_ENOMEM, NULL, "cannot add channel %s", names[i]);
    return 0;
}

static int copy_channel(xs_image_t *dst, const xs_image_t *src, const char *name)
{
    int cs = xs_image_channel(src, name), cd = xs_image_channel(dst, name);
    if (cs < 0 || cd < 0)
        return -1;
    memcpy(dst->data[cd], src->data[cs], xs_image_pixels(dst) * sizeof(float));
    return 0;
}

int xs_prepass_run(const xs_world_t *w, const xs_image_t *reuse, int threads, xs_image_t **out,
                   xs_prepass_stats_t *stats, xs_error_t *err)
{
    *out = NULL;
    const xs_scene_t *sc = w->scene;
    int W = sc->film.width, H = sc->film.height;
    size_t n = (size_t)W * H;
    xs_prepass_stats_t local = {0};
    xs_prepass_stats_t *ps = stats ? stats : &local;
    memset(ps, 0, sizeof *ps);
    double t_start = now();

    if (reuse) {
        int rc = xs_prepass_check(sc, reuse, err);
        if (rc)
            return rc;
    }
    xs_image_t *img = NULL;
    int rc = xs_image_new(W, H, 0, 0, W, H, &img);
    if (rc)
        return xs_error_set(err, rc, NULL, "cannot allocate %dx%d maps", W, H);
    static const char *const names[] = {XS_CH_DEPTH,  XS_CH_X,      XS_CH_S,      XS_CH_XS,
                                        XS_CH_I,      XS_CH_C,      XS_CH_O,      XS_CH_COST,
                                        "snapshot.R", "snapshot.G", "snapshot.B", "estimate.R",
                                        "estimate.G", "estimate.B"};
    if ((rc = add_channels(img, names, sizeof names / sizeof *names, err)))
        goto fail;
    if (reuse) {
        copy_channel(img, reuse, XS_CH_DEPTH);
        copy_channel(img, reuse, "snapshot.R");
        copy_channel(img, reuse, "snapshot.G");
        copy_channel(img, reuse, "snapshot.B");
    }

    /* Depth, snapshot and X. */
    stage_t st = {.w = w, .img = img};
    st.c_depth = xs_image_channel(img, XS_CH_DEPTH);
    st.c_x = xs_image_channel(img, XS_CH_X);
    st.c_snap[0] = xs_image_channel(img, "snapshot.R");
    st.c_snap[1] = xs_image_channel(img, "snapshot.G");
    st.c_snap[2] = xs_image_channel(img, "snapshot.B");
    double t0 = now();
    if (!reuse)
        xs_parallel_rows(H, threads, row_snapshot, &st);
    ps->t_snapshot = now() - t0;
    t0 = now();
    xs_parallel_rows(H, threads, row_x, &st);
    ps->t_depth_x = now() - t0;
    ps->quadrature_steps = atomic_load(&st.steps);
    ps->primary_rays = reuse ? 0 : n;

    /* The measured cost of a sample (cost.h). */
    t0 = now();
    if ((rc = xs_cost_measure(w, img, threads, false, err)))
        goto fail;
    ps->t_cost = now() - t0;

    /* Estimate E = X snapshot + (1 - X) F, then tone-mapped display values for saliency. */
    t0 = now();
    xs_v3 F = airlight(w);
    float *X = img->data[st.c_x];
    float *E[3], *snap[3];
    for (int c = 0; c < 3; c++) {
        static const char *en[3] = {"estimate.R", "estimate.G", "estimate.B"};
        E[c] = img->data[xs_image_channel(img, en[c])];
        snap[c] = img->data[st.c_snap[c]];
    }
    const double Fc[3] = {F.x, F.y, F.z};
    float *lum = malloc(n * sizeof *lum);
    float *disp = malloc(3 * n * sizeof *disp);
    if (!lum || !disp) {
        free(lum);
        free(disp);
        rc = xs_error_set(err, XS_ENOMEM, NULL, "out of memory for the estimate");
        goto fail;
    }
    for (size_t i = 0; i < n; i++) {
        for (int c = 0; c < 3; c++)
            E[c][i] = (float)(X[i] * snap[c][i] + (1.0 - X[i]) * Fc[c]);
        lum[i] = (float)xs_luminance(xs_v3_make(E[0][i], E[1][i], E[2][i]));
    }
    double white = select_kth(lum, n, (size_t)(0.99 * (double)(n - 1)));
    if (!(white > 0))
        white = 1.0;
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < 3; c++)
            disp[c * n + i] = (float)xs_srgb_encode(fmin(1.0, fmax(0.0, E[c][i] / white)));
    free(lum);
    double t_est = now() - t0;

    /* Saliency. */
    t0 = now();
    xs_saliency_t sal = {0};
    rc = xs_saliency_compute(disp, disp + n, disp + 2 * n, W, H, threads, &sal, err);
    free(disp);
    if (rc)
        goto fail;
    memcpy(img->data[xs_image_channel(img, XS_CH_S)], sal.s, n * sizeof(float));
    memcpy(img->data[xs_image_channel(img, XS_CH_I)], sal.i, n * sizeof(float));
    memcpy(img->data[xs_image_channel(img, XS_CH_C)], sal.c, n * sizeof(float));
    memcpy(img->data[xs_image_channel(img, XS_CH_O)], sal.o, n * sizeof(float));
    xs_saliency_close(&sal);
    ps->t_saliency = now() - t0;

    /* The paper's XS-map. */
    t0 = now();
    float *S = img->data[xs_image_channel(img, XS_CH_S)];
    float *XS = img->data[xs_image_channel(img, XS_CH_XS)];
    for (size_t i = 0; i < n; i++)
        XS[i] = (float)xs_combine(X[i], S[i], 0.5, 0.5, XS_OP_ADD);
    ps->t_combine = now() - t0 + t_est;

    char h[17];
    for (size_t i = 0; i < sizeof hash_checks / sizeof *hash_checks; i++) {
        hash_str(hash_checks[i].fn(sc), h);
        xs_image_set_attr_string(img, hash_checks[i].attr, h);
    }
    hash_str(xs_scene_hash(sc), h);
    xs_image_set_attr_string(img, "xs.hash_scene", h);
    char fbuf[96];
    snprintf(fbuf, sizeof fbuf, "%.6g %.6g %.6g", F.x, F.y, F.z);
    xs_image_set_attr_string(img, "xs.airlight", fbuf);
    xs_image_set_attr_int(img, "xs.quadrature_steps", (int64_t)ps->quadrature_steps);
    ps->t_total = now() - t_start;
    xs_image_set_attr_double(img, "xs.prepass_seconds", ps->t_total);
    *out = img;
    return 0;
fail:
    xs_image_free(img);
    return rc;
}

/* ---- xs-adaptive pilot ----------------------------------------------------------------- */

typedef struct pilot {
    const xs_world_t *w;
    int n0, W;
    float *var, *mean[3];
} pilot_t;

/*
 * The pilot's noise weight of a pixel from the mean and variance of its samples' luminance:
 * c^(2/3), where c = sqrt(var) * g(mean) is the standard deviation one sample leaves on the
 * display, g the slope of the display encoding the image metrics see (LDR-ꟻLIP clamps to
 * [0, 1]; gamma 1/2.2 stands in for the perceptual encoding): g(m) = m^(1/2.2 - 1) / 2.2 for m
 * in [0.01, 1], its value at 0.01 below, and fading as 1/m^2 above 1 where clamping hides noise.
 * Spending n(p) samples in proportion to c^(2/3) is what minimises sum_p c(p) / sqrt(n(p)),
 * the mean display error, for a fixed total (Lagrange); xs-adaptive multiplies it by XS.
 */
static double noise_weight(double mean, double var)
{
    double m = fmin(fmax(mean, 0.01), 1.0);
    double g = pow(m, 1.0 / 2.2 - 1.0) / 2.2;
    if (mean > 1.0)
        g /= mean * mean;
    double c = sqrt(var) * g;
    return pow(c, 2.0 / 3.0);
}

static void row_pilot(void *arg, int y)
{
    pilot_t *p = arg;
    xs_path_stats_t st = {0};
    for (int x = 0; x < p->W; x++) {
        double s1 = 0, s2 = 0, rgb[3] = {0, 0, 0};
        for (int i = 0; i < p->n0; i++) {
            /* The same samples the render will take first (stream 0, indices 0..n0-1). */
            xs_v3 L = xs_render_sample(p->w, x, y, i, 0, &st);
            double l = xs_luminance(L);
            s1 += l;
            s2 += l * l;
            rgb[0] += L.x;
            rgb[1] += L.y;
            rgb[2] += L.z;
        }
        for (int c = 0; c < 3; c++)
            p->mean[c][(size_t)y * p->W + x] = (float)(rgb[c] / p->n0);
        double mean = s1 / p->n0;
        double var = p->n0 > 1 ? fmax(0.0, (s2 - p->n0 * mean * mean) / (p->n0 - 1)) : 0.0;
        p->var[(size_t)y * p->W + x] = (float)noise_weight(mean, var);
    }
}

/* Index of channel name in maps, added if missing; a negative code (err set) when it cannot
 * be added. */
static int pilot_channel(xs_image_t *maps, const char *name, xs_error_t *err)
{
    int c = xs_image_channel(maps, name);
    if (c < 0)
        c = xs_image_add_channel(maps, name);
    return c >= 0 ? c : xs_error_set(err, XS_ENOMEM, NULL, "cannot add channel %s", name);
}

int xs_prepass_pilot(const xs_world_t *w, xs_image_t *maps, int n0, int threads, xs_error_t *err)
{
    int W = maps->width, H = maps->height;
    size_t n = (size_t)W * H;
    float *raw = malloc(n * sizeof *raw);
    if (!raw)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for the pilot pass");
    double t0 = now();
    pilot_t p = {.w = w, .n0 = n0, .W = W, .var = raw};
    static const char *const mean_names[3] = {XS_CH_PILOT_R, XS_CH_PILOT_G, XS_CH_PILOT_B};
    for (int k = 0; k < 3; k++) {
        int cm = pilot_channel(maps, mean_names[k], err);
        if (cm < 0) {
            free(raw);
            return cm;
        }
        p.mean[k] = maps->data[cm];
    }
    xs_parallel_rows(H, threads, row_pilot, &p);
    int c = pilot_channel(maps, XS_CH_VAR, err);
    if (c < 0) {
        free(raw);
        return c;
    }
    float *out = maps->data[c];
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double sum = 0;
            int k = 0;
            for (int dy = -1; dy <= 1; dy++)
                for (int dx = -1; dx <= 1; dx++) {
                    int xx = x + dx, yy = y + dy;
                    if (xx < 0 || yy < 0 || xx >= W || yy >= H)
                        continue;
                    sum += raw[(size_t)yy * W + xx];
                    k++;
                }
            out[(size_t)y * W + x] = (float)(sum / k);
        }
    free(raw);
    xs_image_set_attr_int(maps, "xs.pilot_spp", n0);
    xs_image_set_attr_double(maps, "xs.pilot_seconds", now() - t0);
    return 0;
}
