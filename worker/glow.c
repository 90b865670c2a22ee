/*
 * The glow strategy; see glow.h.
 */
#include "glow.h"

#include <math.h>

#include "sampling.h"

/* Whether p lies in the media's domain, where a light can have a glow. */
static bool in_media(const xs_media_t *M, xs_v3 p)
{
    return M->n && p.x >= M->lo.x && p.x <= M->hi.x && p.y >= M->lo.y && p.y <= M->hi.y &&
           p.z >= M->lo.z && p.z <= M->hi.z;
}

void xs_glow_init(xs_glow_t *g, const xs_lights_t *L, const xs_media_t *M)
{
    *g = (xs_glow_t){0};
    if (!M || !M->n)
        return;
    int n = 0;
    for (size_t i = 0; i < L->n; i++)
        if (xs_light_is_point_like(&L->e[i]))
            n++;
    if (n < 1 || n > XS_GLOW_MAX)
        return;
    for (size_t i = 0; i < L->n; i++) {
        const xs_light_entry_t *e = &L->e[i];
        double wgt = xs_luminance(e->intensity);
        if (!xs_light_is_point_like(e) || !(wgt > 0) || !isfinite(wgt) || !in_media(M, e->position))
            continue;
        g->pos[g->n] = e->position;
        g->weight[g->n] = wgt;
        g->n++;
    }
}

/* The lights' choice probabilities from x (unnormalised weights and their sum). */
static double choice(const xs_glow_t *g, xs_v3 x, double q[XS_GLOW_MAX])
{
    double sum = 0;
    for (int i = 0; i < g->n; i++) {
        double r = xs_v3_len(xs_v3_sub(g->pos[i], x));
        q[i] = r > 0 ? g->weight[i] / r : 0.0;
        sum += q[i];
    }
    return sum;
}

double xs_glow_pdf(const xs_glow_t *g, xs_v3 x, xs_v3 wi)
{
    double q[XS_GLOW_MAX];
    double sum = choice(g, x, q);
    if (!(sum > 0) || !isfinite(sum))
        return 0.0;
    double pdf = 0;
    for (int i = 0; i < g->n; i++) {
        if (!(q[i] > 0))
            continue;
        xs_v3 a = xs_v3_norm(xs_v3_sub(g->pos[i], x));
        double s = xs_v3_len(xs_v3_cross(a, wi)), c = xs_v3_dot(a, wi);
        double theta = atan2(s, c);
        if (theta > XS_GLOW_CAP || !(s > 0))
            continue;
        pdf += q[i] / (2.0 * XS_PI * XS_GLOW_CAP * s);
    }
    return pdf / sum;
}

bool xs_glow_sample(const xs_glow_t *g, xs_v3 x, double u0, double u1, double u2, xs_v3 *wi)
{
    double q[XS_GLOW_MAX];
    double sum = choice(g, x, q);
    if (!(sum > 0) || !isfinite(sum))
        return false;
    int k = 0;
    double acc = q[0], target = u0 * sum;
    while (k + 1 < g->n && target >= acc)
        acc += q[++k];
    if (!(q[k] > 0))
        return false;
    xs_v3 a = xs_v3_norm(xs_v3_sub(g->pos[k], x));
    double theta = u1 * XS_GLOW_CAP, phi = 2.0 * XS_PI * u2;
    xs_v3 t, b;
    xs_v3_basis(a, &t, &b);
    double st = sin(theta);
    *wi = xs_v3_norm(
        xs_frame_to_world(xs_v3_make(st * cos(phi), st * sin(phi), cos(theta)), t, b, a));
    return true;
}
