/*
 * The XS-map combination and the per-pixel sample allocation (see xsmap.h for the rules).
 */
#include "proto/xsmap.h"

#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

void xs_sampling_weights(const xs_sampling_t *s, double *wx, double *ws)
{
    switch (s->mode) {
    case XS_MODE_X:
        *wx = 1.0, *ws = 0.0;
        break;
    case XS_MODE_S:
        *wx = 0.0, *ws = 1.0;
        break;
    default:
        *wx = s->wx, *ws = s->ws;
        break;
    }
}

double xs_combine(double x, double s, double wx, double ws, xs_op_t op)
{
    double v = op == XS_OP_MUL ? pow(fmax(x, 0.0), wx) * pow(fmax(s, 0.0), ws) : wx * x + ws * s;
    if (!(v > 0))
        return 0.0;
    return v < 1.0 ? v : 1.0;
}

int xs_spp_from_xs(double xs, int min_spp, int max_spp)
{
    double v = ceil(xs * (double)max_spp);
    if (!(v >= min_spp))
        v = min_spp;
    if (v > max_spp)
        v = max_spp;
    return (int)v;
}

void xs_spp_map(const xs_sampling_t *s, const float *X, const float *S, size_t n, float *xs_out,
                uint16_t *spp_out)
{
    double wx, ws;
    xs_sampling_weights(s, &wx, &ws);
    for (size_t i = 0; i < n; i++) {
        if (s->mode == XS_MODE_GOLD) {
            if (xs_out)
                xs_out[i] = 1.0f;
            spp_out[i] = (uint16_t)s->max_spp;
            continue;
        }
        double v = xs_combine(X[i], S[i], wx, ws, s->op);
        if (xs_out)
            xs_out[i] = (float)v;
        double u = (float)v;
        if (s->spp_gamma > 0 && s->spp_gamma != 1.0)
            u = pow(u, s->spp_gamma);
        spp_out[i] = (uint16_t)xs_spp_from_xs(u, s->min_spp, s->max_spp);
    }
}

typedef struct rem {
    double frac;
    size_t index;
} rem_t;

static int cmp_rem(const void *a, const void *b)
{
    const rem_t *x = a, *y = b;
    if (x->frac != y->frac)
        return x->frac > y->frac ? -1 : 1;
    return x->index < y->index ? -1 : (x->index > y->index);
}

uint64_t xs_adaptive_allocate(const xs_sampling_t *s, const float *XS, const float *rel_var,
                              int width, int height, int n0, uint64_t budget, uint16_t *spp_out)
{
    size_t n = (size_t)width * (size_t)height;
    int cap = s->max_spp - n0;
    for (size_t i = 0; i < n; i++)
        spp_out[i] = (uint16_t)n0;
    uint64_t pilot = (uint64_t)n0 * n;
    if (cap <= 0 || budget <= pilot)
        return pilot;
    double *w = malloc(n * sizeof *w);
    double *share = calloc(n, sizeof *share);
    rem_t *rems = malloc(n * sizeof *rems);
    unsigned char *capped = calloc(n, 1);
    if (!w || !share || !rems || !capped) {
        free(w), free(share), free(rems), free(capped);
        return pilot;
    }
    for (size_t i = 0; i < n; i++) {
        double v = (double)XS[i] * (double)rel_var[i];
        w[i] = v > 0 && isfinite(v) ? v : 0.0;
    }
    /* Water-filling: share the remaining budget in proportion to w among uncapped pixels;
     * pixels that would exceed the cap are fixed at it and the rest re-shared. If every
     * weight is zero, share uniformly. */
    double left = (double)(budget - pilot);
    if (left > (double)cap * (double)n)
        left = (double)cap * (double)n;
    for (int round = 0; round < 64 && left > 0.5; round++) {
        double wsum = 0;
        size_t free_px = 0;
        for (size_t i = 0; i < n; i++)
            if (!capped[i]) {
                wsum += w[i];
                free_px++;
            }
        if (!free_px)
            break;
        bool any_capped = false;
        double given = 0;
        for (size_t i = 0; i < n; i++) {
            if (capped[i])
                continue;
            double add = wsum > 0 ? left * w[i] / wsum : left / (double)free_px;
            if (share[i] + add >= cap) {
                given += cap - share[i];
                share[i] = cap;
                capped[i] = 1;
                any_capped = true;
            } else {
                share[i] += add;
                given += add;
            }
        }
        left -= given;
        if (!any_capped)
            break;
    }
    /* Exact integer total: floors, then one more to the largest remainders. */
    uint64_t target = budget - pilot;
    if (target > (uint64_t)cap * n)
        target = (uint64_t)cap * n;
    uint64_t floors = 0;
    for (size_t i = 0; i < n; i++) {
        double f = floor(share[i] + 1e-9);
        if (f > cap)
            f = cap;
        spp_out[i] = (uint16_t)(n0 + (int)f);
        floors += (uint64_t)f;
        rems[i].frac = spp_out[i] - n0 < cap ? share[i] - f : -1.0;
        rems[i].index = i;
    }
    uint64_t extra = target > floors ? target - floors : 0;
    qsort(rems, n, sizeof *rems, cmp_rem);
    for (size_t k = 0; k < n && extra > 0; k++) {
        size_t i = rems[k].index;
        if (spp_out[i] - n0 < cap) {
            spp_out[i]++;
            extra--;
        }
    }
    uint64_t total = 0;
    for (size_t i = 0; i < n; i++)
        total += spp_out[i];
    free(w), free(share), free(rems), free(capped);
    return total;
}

void xs_spp_map_mode(const xs_sampling_t *s, const float *X, const float *S, const float *rel_var,
                     int pilot_spp, int width, int height, float *xs_out, uint16_t *spp_out)
{
    size_t n = (size_t)width * (size_t)height;
    xs_sampling_t base = *s;
    if (base.mode == XS_MODE_XS_ADAPTIVE)
        base.mode = XS_MODE_XS;
    xs_spp_map(&base, X, S, n, xs_out, spp_out);
    if (s->mode != XS_MODE_XS_ADAPTIVE)
        return;
    uint64_t budget = s->budget;
    if (!budget)
        for (size_t i = 0; i < n; i++)
            budget += spp_out[i];
    int n0 = pilot_spp < 0 ? 2 : pilot_spp;
    if (n0 > s->max_spp)
        n0 = s->max_spp;
    xs_adaptive_allocate(s, xs_out, rel_var, width, height, n0, budget, spp_out);
}
