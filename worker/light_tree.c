/*
 * The light BVH (see light_tree.h): bounds of single lights, their unions, the importance of
 * a bound seen from a point, the build (binned over the three axes by the surface area and
 * orientation heuristic of Conty Estevez and Kulla 2018, section 4.4), and the stochastic
 * descent that picks a light and the walk that gives its probability back.
 *
 * A bound's `power` is 4 pi times the largest radiant intensity (luminance) the lights below
 * send in any direction: 4 pi I for point and spot lights, 4 pi L A for a quad, 4 pi L pi r^2
 * for a sphere. Then power * cos(theta') / d^2 is 4 pi times an estimate of the irradiance at
 * p for every kind alike (a spot is not underweighted by its narrow cone, whose angular
 * cut-off the cone term already applies, and a quad not by the cosine the cone term has).
 */
#include "worker/light_tree.h"

#include <stdlib.h>
#include <string.h>

#include "worker/light.h"

/* Angular slack before a cone test may call a light unreachable: covers the rounding of the
 * axes merged by cone_union and of the cosines below, so the zero stays a proof. */
#define CONE_MARGIN 1e-5
/* The distance clamp: d^2 >= (D2_CLAMP * r)^2 for a box of bounding radius r. Half the
 * radius measured a little better than the whole one on the road benchmark (relMSE 7.4e-4
 * against 8.8e-4 at 64 spp, 64 lamps): a point inside a large cluster is not made to see all
 * of it as far away. */
#define D2_CLAMP 0.5
#define N_BUCKETS 12
#define MAX_SAOH_DEPTH 40 /* below that, split by count: paths stay under 64 bits */

static double clamp1(double x)
{
    return fmin(1.0, fmax(-1.0, x));
}

bool xs_light_tree_entry_bounds(const xs_light_entry_t *e, xs_light_bounds_t *b)
{
    *b = (xs_light_bounds_t){.axis = {0, 0, 1}, .theta_o = XS_PI, .theta_e = 0.5 * XS_PI};
    double intensity = 0; /* largest radiant intensity, luminance */
    switch (e->kind) {
    case XS_LK_POINT:
    case XS_LK_SPOT:
        b->lo = b->hi = e->position;
        intensity = xs_luminance(e->intensity);
        if (e->kind == XS_LK_SPOT) {
            b->axis = e->axis;
            b->theta_o = 0;
            b->theta_e = acos(clamp1(e->cos_outer));
        }
        break;
    case XS_LK_QUAD: {
        xs_v3 c[4] = {e->origin, xs_v3_add(e->origin, e->edge_u), xs_v3_add(e->origin, e->edge_v),
                      xs_v3_add(e->origin, xs_v3_add(e->edge_u, e->edge_v))};
        b->lo = b->hi = c[0];
        for (int i = 1; i < 4; i++) {
            b->lo = xs_v3_min(b->lo, c[i]);
            b->hi = xs_v3_max(b->hi, c[i]);
        }
        intensity = xs_luminance(e->radiance) * e->area;
        b->axis = e->normal;
        b->theta_o = 0;
        b->two_sided = e->two_sided;
        break;
    }
    case XS_LK_SPHERE:
        b->lo = xs_v3_sub(e->position, xs_v3_splat(e->radius));
        b->hi = xs_v3_add(e->position, xs_v3_splat(e->radius));
        intensity = xs_luminance(e->radiance) * XS_PI * e->radius * e->radius;
        break;
    case XS_LK_DIRECTIONAL:
    case XS_LK_ENVIRONMENT:
        return false;
    }
    b->power = 4.0 * XS_PI * intensity;
    return b->power > 0 && isfinite(b->power) && xs_v3_finite(b->lo) && xs_v3_finite(b->hi);
}

/* The smallest cone (in the sense of Conty Estevez and Kulla's union) holding the directions
 * of cones a and b, each given by a unit axis and half-angle. */
static void cone_union(xs_v3 a, double ta, xs_v3 b, double tb, xs_v3 *axis, double *theta)
{
    if (tb > ta) {
        xs_v3 s = a;
        a = b;
        b = s;
        double st = ta;
        ta = tb;
        tb = st;
    }
    double td = atan2(xs_v3_len(xs_v3_cross(a, b)), xs_v3_dot(a, b)); /* angle between axes */
    if (fmin(td + tb, XS_PI) <= ta) {
        *axis = a;
        *theta = ta;
        return;
    }
    double to = 0.5 * (ta + td + tb);
    xs_v3 w = xs_v3_sub(b, xs_v3_scale(a, xs_v3_dot(a, b))); /* b's part normal to a */
    double wl = xs_v3_len(w);
    if (to >= XS_PI || !(wl > 1e-12)) {
        *axis = a;
        *theta = XS_PI;
        return;
    }
    double tr = to - ta; /* rotate a towards b by this much */
    *axis = xs_v3_norm(xs_v3_add(xs_v3_scale(a, cos(tr)), xs_v3_scale(w, sin(tr) / wl)));
    *theta = to;
}

static void bounds_union(const xs_light_bounds_t *a, const xs_light_bounds_t *b,
                         xs_light_bounds_t *out)
{
    xs_light_bounds_t r;
    r.lo = xs_v3_min(a->lo, b->lo);
    r.hi = xs_v3_max(a->hi, b->hi);
    r.power = a->power + b->power;
    cone_union(a->axis, a->theta_o, b->axis, b->theta_o, &r.axis, &r.theta_o);
    r.theta_e = fmax(a->theta_e, b->theta_e);
    r.two_sided = a->two_sided || b->two_sided;
    *out = r;
}

double xs_light_tree_importance(const xs_light_bounds_t *b, xs_v3 p)
{
    xs_v3 pc = xs_v3_scale(xs_v3_add(b->lo, b->hi), 0.5);
    xs_v3 v = xs_v3_sub(p, pc);
    double d2 = xs_v3_dot(v, v);
    double r = 0.5 * xs_v3_len(xs_v3_sub(b->hi, b->lo)); /* bounding sphere of the box */
    double cos_p = 1.0; /* cos(theta'), theta' the angle from p to the emission cone */
    if (b->theta_o + b->theta_e + CONE_MARGIN < XS_PI && d2 > r * r) {
        double dist = sqrt(d2);
        double cos_t = xs_v3_dot(b->axis, v) / dist;
        if (b->two_sided)
            cos_t = fabs(cos_t);
        cos_t = clamp1(cos_t);
        double sin_t = sqrt(fmax(0.0, 1.0 - cos_t * cos_t));
        double cos_o = cos(b->theta_o), sin_o = sin(b->theta_o);
        /* theta - theta_o, as 0 when negative */
        double cos_x = 1.0, sin_x = 0.0;
        if (cos_t < cos_o) {
            cos_x = cos_t * cos_o + sin_t * sin_o;
            sin_x = sin_t * cos_o - cos_t * sin_o;
        }
        /* minus theta_b, the half-angle the bounding sphere subtends at p */
        double sin_b = r / dist, cos_b = sqrt(fmax(0.0, 1.0 - sin_b * sin_b));
        if (cos_x < cos_b)
            cos_p = cos_x * cos_b + sin_x * sin_b;
        if (cos_p <= cos(b->theta_e + CONE_MARGIN))
            return 0.0; /* outside every emission cone below: provably dark */
        /* Past theta_e's cosine lobe edge, within the margin: keep a small positive share. */
        cos_p = fmax(cos_p, 1e-3);
    }
    double imp = b->power * cos_p / fmax(fmax(d2, D2_CLAMP * D2_CLAMP * r * r), 1e-12);
    return isfinite(imp) && imp > 0 ? imp : (b->power > 0 ? 1e300 : 0.0);
}

/* Surface area and orientation measure M_Omega of a cone (Conty Estevez and Kulla, eq. 1). */
static double cone_measure(double theta_o, double theta_e)
{
    double tw = fmin(theta_o + theta_e, XS_PI);
    return 2.0 * XS_PI * (1.0 - cos(theta_o)) +
           0.5 * XS_PI *
               (2.0 * tw * sin(theta_o) - cos(theta_o - 2.0 * tw) - 2.0 * theta_o * sin(theta_o) +
                cos(theta_o));
}

/* A box's surface area, with a floor from its edge lengths so that flat and line-like boxes
 * (lamps in a row) still compare by size. */
static double box_area(xs_v3 lo, xs_v3 hi)
{
    xs_v3 d = xs_v3_sub(hi, lo);
    double s = d.x + d.y + d.z;
    return 2.0 * (d.x * d.y + d.y * d.z + d.z * d.x) + 1e-2 * s * s;
}

static double saoh(const xs_light_bounds_t *b)
{
    return b->power * cone_measure(b->theta_o, b->theta_e) * box_area(b->lo, b->hi);
}

typedef struct build_item {
    size_t entry;
    xs_light_bounds_t b;
    xs_v3 centroid;
} build_item_t;

typedef struct builder {
    xs_light_tree_t *t;
    build_item_t *items;
    size_t n_order;
} builder_t;

static double item_key(const build_item_t *it, int axis)
{
    return xs_v3_get(it->centroid, axis);
}

/* Splits items[lo, hi) into [lo, mid) and [mid, hi); returns mid. */
static size_t split(build_item_t *items, size_t lo, size_t hi, int depth)
{
    xs_v3 clo = items[lo].centroid, chi = clo;
    xs_light_bounds_t all = items[lo].b;
    for (size_t i = lo + 1; i < hi; i++) {
        clo = xs_v3_min(clo, items[i].centroid);
        chi = xs_v3_max(chi, items[i].centroid);
        bounds_union(&all, &items[i].b, &all);
    }
    xs_v3 ext = xs_v3_sub(chi, clo);
    double max_ext = xs_v3_maxc(ext);
    int best_axis = -1, best_k = 0;
    double best_cost = INFINITY;
    for (int axis = 0; axis < 3 && depth < MAX_SAOH_DEPTH; axis++) {
        double e = xs_v3_get(ext, axis), c0 = xs_v3_get(clo, axis);
        if (!(e > 0))
            continue;
        xs_light_bounds_t bk[N_BUCKETS];
        bool used[N_BUCKETS] = {false};
        for (size_t i = lo; i < hi; i++) {
            int k = (int)((item_key(&items[i], axis) - c0) / e * N_BUCKETS);
            k = k < 0 ? 0 : (k >= N_BUCKETS ? N_BUCKETS - 1 : k);
            if (used[k])
                bounds_union(&bk[k], &items[i].b, &bk[k]);
            else
                bk[k] = items[i].b;
            used[k] = true;
        }
        for (int k = 1; k < N_BUCKETS; k++) {
            xs_light_bounds_t l, r;
            bool hl = false, hr = false;
            for (int j = 0; j < k; j++)
                if (used[j]) {
                    if (hl)
                        bounds_union(&l, &bk[j], &l);
                    else
                        l = bk[j];
                    hl = true;
                }
            for (int j = k; j < N_BUCKETS; j++)
                if (used[j]) {
                    if (hr)
                        bounds_union(&r, &bk[j], &r);
                    else
                        r = bk[j];
                    hr = true;
                }
            if (!hl || !hr)
                continue;
            double cost = (max_ext / e) * (saoh(&l) + saoh(&r));
            if (cost < best_cost) {
                best_cost = cost;
                best_axis = axis;
                best_k = k;
            }
        }
    }
    if (best_axis >= 0) {
        double e = xs_v3_get(ext, best_axis), c0 = xs_v3_get(clo, best_axis);
        size_t mid = lo;
        for (size_t i = lo; i < hi; i++) {
            int k = (int)((item_key(&items[i], best_axis) - c0) / e * N_BUCKETS);
            k = k < 0 ? 0 : (k >= N_BUCKETS ? N_BUCKETS - 1 : k);
            if (k < best_k) {
                build_item_t s = items[i];
                items[i] = items[mid];
                items[mid] = s;
                mid++;
            }
        }
        if (mid > lo && mid < hi)
            return mid;
    }
    return lo + (hi - lo) / 2; /* coincident centroids, or too deep: by count */
}

/* Builds the subtree over items[lo, hi) at depth with path bits; returns its node index. */
static size_t build(builder_t *B, size_t lo, size_t hi, int depth, uint64_t bits)
{
    xs_light_tree_t *t = B->t;
    size_t me = t->n_nodes++;
    xs_light_tree_node_t *n = &t->nodes[me];
    if (hi - lo <= XS_LIGHT_TREE_LEAF_MAX) {
        n->b = B->items[lo].b;
        n->second = -1;
        n->first = (int32_t)B->n_order;
        n->count = (int32_t)(hi - lo);
        for (size_t k = lo; k < hi; k++) {
            size_t e = B->items[k].entry;
            if (k > lo)
                bounds_union(&n->b, &B->items[k].b, &n->b);
            t->order[B->n_order++] = e;
            t->bits[e] = bits;
            t->depth[e] = (uint8_t)depth;
        }
        return me;
    }
    size_t mid = split(B->items, lo, hi, depth);
    size_t first = build(B, lo, mid, depth + 1, bits);
    size_t second = build(B, mid, hi, depth + 1, bits | (uint64_t)1 << depth);
    n = &t->nodes[me];
    n->count = 0;
    n->first = -1;
    n->second = (int32_t)second;
    bounds_union(&t->nodes[first].b, &t->nodes[second].b, &n->b);
    return me;
}

int xs_light_tree_init(xs_light_tree_t *t, const xs_light_entry_t *e, size_t n)
{
    memset(t, 0, sizeof *t);
    t->e = e;
    t->n_entries = n;
    t->bits = calloc(n + 1, sizeof *t->bits);
    t->depth = malloc(n + 1);
    t->inf = malloc((n + 1) * sizeof *t->inf);
    t->nodes = malloc((2 * n + 1) * sizeof *t->nodes);
    t->order = malloc((n + 1) * sizeof *t->order);
    build_item_t *items = malloc((n + 1) * sizeof *items);
    if (!t->bits || !t->depth || !t->inf || !t->nodes || !t->order || !items ||
        n > ((size_t)1 << 23)) {
        free(items);
        xs_light_tree_close(t);
        return -1;
    }
    memset(t->depth, 0xff, n + 1);
    size_t m = 0;
    for (size_t i = 0; i < n; i++) {
        if (e[i].kind == XS_LK_DIRECTIONAL || e[i].kind == XS_LK_ENVIRONMENT) {
            t->inf[t->n_inf++] = i;
            continue;
        }
        build_item_t *it = &items[m];
        if (!xs_light_tree_entry_bounds(&e[i], &it->b))
            continue; /* emits nothing */
        it->entry = i;
        it->centroid = xs_v3_scale(xs_v3_add(it->b.lo, it->b.hi), 0.5);
        m++;
    }
    if (m) {
        builder_t B = {t, items, 0};
        build(&B, 0, m, 0, 0);
    }
    free(items);
    if (t->n_inf)
        t->p_inf = (double)t->n_inf / (double)(t->n_inf + (m ? 1 : 0));
    return 0;
}

void xs_light_tree_close(xs_light_tree_t *t)
{
    free(t->nodes);
    free(t->order);
    free(t->bits);
    free(t->depth);
    free(t->inf);
    memset(t, 0, sizeof *t);
}

/* A light's weight in its leaf: its own irradiance estimate (xs_light_local_weight), times
 * 4 pi to match the bounds' scale. */
static double leaf_weight(const xs_light_tree_t *t, size_t entry, xs_v3 p)
{
    double w = 4.0 * XS_PI * xs_light_local_weight(&t->e[entry], p);
    return isfinite(w) && w > 0 ? w : (w > 0 ? 1e300 : 0.0);
}

/* A node's importance at p: from its bound, or for a leaf the sum of its lights' weights
 * (exact where the bound is only an estimate, e.g. a spot's smooth edge), always summed in
 * leaf order so that pick and prob get the same bits. */
static double node_importance(const xs_light_tree_t *t, size_t i, xs_v3 p)
{
    const xs_light_tree_node_t *n = &t->nodes[i];
    if (!n->count)
        return xs_light_tree_importance(&n->b, p);
    double sum = 0;
    for (int32_t k = 0; k < n->count; k++)
        sum += leaf_weight(t, t->order[n->first + k], p);
    return sum;
}

/* Probability of the first child of interior node i at p; negative if neither child can
 * reach p. pick and prob share it, so both see the same bits. */
static double first_share(const xs_light_tree_t *t, size_t i, xs_v3 p)
{
    double i0 = node_importance(t, i + 1, p);
    double i1 = node_importance(t, (size_t)t->nodes[i].second, p);
    double sum = i0 + i1;
    if (!(sum > 0))
        return -1.0;
    return i0 / sum;
}

/* The largest double below 1: where a rescaled u is kept. */
#define ONE_MINUS_EPS 0x1.fffffffffffffp-1

size_t xs_light_tree_pick(const xs_light_tree_t *t, xs_v3 p, double u, double *prob)
{
    *prob = 0;
    if (t->n_inf && u < t->p_inf) {
        size_t k = (size_t)(u / t->p_inf * (double)t->n_inf);
        if (k >= t->n_inf)
            k = t->n_inf - 1;
        *prob = t->p_inf / (double)t->n_inf;
        return t->inf[k];
    }
    if (!t->n_nodes)
        return 0;
    double pmf = 1.0 - t->p_inf;
    u = fmin((u - t->p_inf) / (1.0 - t->p_inf), ONE_MINUS_EPS);
    size_t i = 0;
    while (!t->nodes[i].count) {
        double p0 = first_share(t, i, p);
        if (p0 < 0)
            return 0;
        if (u < p0) {
            u = fmin(u / p0, ONE_MINUS_EPS);
            pmf *= p0;
            i = i + 1;
        } else {
            u = fmin((u - p0) / (1.0 - p0), ONE_MINUS_EPS);
            pmf *= 1.0 - p0;
            i = (size_t)t->nodes[i].second;
        }
    }
    /* In the leaf, in proportion to the weights; a light of weight 0 is never taken. */
    const xs_light_tree_node_t *n = &t->nodes[i];
    double sum = node_importance(t, i, p);
    if (!(sum > 0))
        return 0; /* no light of the leaf can reach p */
    double target = u * sum, acc = 0;
    size_t chosen = 0;
    double w = 0;
    for (int32_t k = 0; k < n->count; k++) {
        double wk = leaf_weight(t, t->order[n->first + k], p);
        if (!(wk > 0))
            continue;
        chosen = t->order[n->first + k];
        w = wk;
        acc += wk;
        if (target < acc)
            break;
    }
    *prob = pmf * (w / sum);
    return chosen;
}

double xs_light_tree_prob(const xs_light_tree_t *t, xs_v3 p, size_t entry)
{
    if (entry >= t->n_entries)
        return 0.0;
    if (t->depth[entry] == 0xff) {
        for (size_t k = 0; k < t->n_inf; k++)
            if (t->inf[k] == entry)
                return t->p_inf / (double)t->n_inf;
        return 0.0;
    }
    double pmf = 1.0 - t->p_inf;
    size_t i = 0;
    uint64_t bits = t->bits[entry];
    for (int d = 0; d < t->depth[entry]; d++) {
        double p0 = first_share(t, i, p);
        if (p0 < 0)
            return 0.0;
        if ((bits >> d) & 1) {
            pmf *= 1.0 - p0;
            i = (size_t)t->nodes[i].second;
        } else {
            pmf *= p0;
            i = i + 1;
        }
    }
    double sum = node_importance(t, i, p);
    if (!(sum > 0))
        return 0.0;
    return pmf * (leaf_weight(t, entry, p) / sum);
}
