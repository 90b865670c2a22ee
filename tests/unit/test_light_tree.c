/*
 * The light BVH (worker/light_tree.c) behind xs_lights_pick_at / xs_lights_prob_at for
 * scenes with many lights. A scene of 90 point lights, 10 spots, quad lights facing up and
 * down, emissive spheres and quads, a directional and an environment light over a floor:
 *   - at random points the pmf over all entries sums to 1 (or to 1 minus the mass the tree
 *     gives up where no light can reach, which pick_at then reports as probability 0) and
 *     matches the frequencies of pick_at over uniform u (chi-square, a 6-sigma bound);
 *   - the probability pick_at reports is bit for bit the one prob_at gives;
 *   - every light whose sample contributes at a point (xs_light_sample_entry) has a positive
 *     probability there, also just inside a spot's cone and just in front of a one-sided quad;
 *   - every node's bound (AABB, merged cone) gives a positive importance wherever a light
 *     below it can reach, on a tree of 600 tilted spots and 200 one-sided quads, and does cull;
 *   - a rendered image with the tree (16 spp) agrees with one made with the tree switched off
 *     (the global power-and-uniform rule, what scenes with over 64 lights used before; 128
 *     spp, its noise being larger) per 4x4 region within 4 standard errors (SE from 8
 *     replicates), and the same comparison catches lights 5% brighter.
 */
#include <math.h>
#include <stdint.h>

#include "tests/unit/scene_util.h"
#include "tests/unit/xs_test.h"
#include "worker/light_tree.h"

#define W 24
#define H 18

static uint64_t rng_state = 0x9e3779b97f4a7c15ull;
static double urand(void)
{
    rng_state = rng_state * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(rng_state >> 11) * 0x1.0p-53;
}

/* Appends printf output to buf (of size cap) at *len. */
#define CAT(...) (*len += (size_t)snprintf(buf + *len, cap - *len, __VA_ARGS__))

/* The many-light scene; `bright` scales every light's emission. */
static char *many_lights_json(int seed, double bright)
{
    size_t cap = 1 << 16, l = 0, *len = &l;
    char *buf = malloc(cap);
    if (!buf)
        return NULL;
    uint64_t keep = rng_state;
    rng_state = 12345; /* the same lights for every seed */
    CAT("{\"film\": {\"width\": %d, \"height\": %d, \"seed\": %d},"
        " \"camera\": {\"eye\": [0, 14, 16], \"look_at\": [0, 0, 0], \"fov_deg\": 60},"
        " \"materials\": {\"floor\": {\"type\": \"diffuse\", \"albedo\": [0.7, 0.7, 0.7]},"
        "  \"lamp\": {\"type\": \"emissive\", \"radiance\": [%g, %g, %g]}},"
        " \"shapes\": [{\"type\": \"quad\", \"origin\": [-20, 0, -20], \"edge_u\": [0, 0, 40],"
        "   \"edge_v\": [40, 0, 0], \"material\": \"floor\"},"
        "  {\"type\": \"sphere\", \"center\": [3, 1, 2], \"radius\": 0.4, \"material\": \"lamp\"},"
        "  {\"type\": \"sphere\", \"center\": [-6, 2, -4], \"radius\": 0.3, \"material\": "
        "\"lamp\"},"
        "  {\"type\": \"quad\", \"origin\": [-2, 0.5, 5], \"edge_u\": [1, 0, 0],"
        "   \"edge_v\": [0, 1, 0], \"material\": \"lamp\"},"
        "  {\"type\": \"quad\", \"origin\": [7, 0.2, -7], \"edge_u\": [0, 0.8, 0],"
        "   \"edge_v\": [0, 0, 1.2], \"material\": \"lamp\"}],"
        " \"lights\": [",
        W, H, seed, 4 * bright, 3 * bright, 2 * bright);
    for (int i = 0; i < 90; i++) {
        double x = -18 + 36 * urand(), z = -18 + 36 * urand(), y = 0.3 + 3 * urand();
        double I = bright * (0.5 + 4 * urand());
        CAT("{\"type\": \"point\", \"position\": [%.4f, %.4f, %.4f], \"intensity\": [%g, %g, %g]},",
            x, y, z, I, 0.8 * I, 0.6 * I);
    }
    for (int i = 0; i < 10; i++) {
        double x = -15 + 30 * urand(), z = -15 + 30 * urand();
        CAT("{\"type\": \"spot\", \"position\": [%.4f, 4, %.4f], \"direction\": [%.3f, -1, %.3f],"
            " \"intensity\": [%g, %g, %g], \"cone_deg\": %g, \"falloff_deg\": 5},",
            x, z, urand() - 0.5, urand() - 0.5, 30 * bright, 30 * bright, 25 * bright,
            15 + 30 * urand());
    }
    /* Quad lights: three facing down, one facing up (it lights nothing on the floor). */
    CAT("{\"type\": \"quad\", \"origin\": [-4, 3, -4], \"edge_u\": [1, 0, 0],"
        " \"edge_v\": [0, 0, 1], \"radiance\": [%g, %g, %g]},",
        5 * bright, 5 * bright, 5 * bright);
    CAT("{\"type\": \"quad\", \"origin\": [6, 2.5, 4], \"edge_u\": [0.5, 0, 0],"
        " \"edge_v\": [0, 0, 2], \"radiance\": [%g, %g, %g]},",
        8 * bright, 6 * bright, 4 * bright);
    CAT("{\"type\": \"quad\", \"origin\": [-10, 1.5, 8], \"edge_u\": [2, 0, 0],"
        " \"edge_v\": [0, 0, 0.5], \"radiance\": [%g, %g, %g]},",
        3 * bright, 4 * bright, 6 * bright);
    CAT("{\"type\": \"quad\", \"origin\": [0, 2, -10], \"edge_u\": [0, 0, 1],"
        " \"edge_v\": [1, 0, 0], \"radiance\": [%g, %g, %g]},",
        9 * bright, 9 * bright, 9 * bright);
    CAT("{\"type\": \"directional\", \"direction\": [0.3, -1, 0.2], \"irradiance\": [%g, %g, %g]},",
        0.05 * bright, 0.05 * bright, 0.05 * bright);
    CAT("{\"type\": \"environment\", \"radiance\": [%g, %g, %g]}],", 0.01 * bright, 0.01 * bright,
        0.02 * bright);
    CAT(" \"integrator\": {\"max_depth\": 2, \"rr_depth\": 3}}");
    rng_state = keep;
    return buf;
}

static int open_scene(xs_tw_t *t, int seed, double bright)
{
    char *json = many_lights_json(seed, bright);
    int rc = json ? xs_tw_open(t, json) : -1;
    free(json);
    return rc;
}

/* A random point in the box around the lights, a bit above the floor. */
static xs_v3 random_point(void)
{
    return xs_v3_make(-22 + 44 * urand(), 0.01 + 5 * urand(), -22 + 44 * urand());
}

/* (a), (b): pmf sums, frequencies, and pick's probability against prob_at. */
static void test_pmf(void)
{
    xs_tw_t t;
    XS_CHECK(open_scene(&t, 1, 1.0) == 0);
    if (!t.world)
        return;
    const xs_lights_t *L = &t.world->lights;
    XS_CHECK(L->tree != NULL);
    XS_CHECK_INT(L->n, 90 + 10 + 4 + 4 + 2);
    if (!L->tree)
        goto done;
    enum { POINTS = 24, DRAWS = 200000 };
    size_t n = L->n;
    long *count = calloc(n + 1, sizeof *count); /* count[n]: pick gave probability 0 */
    double *pmf = calloc(n + 1, sizeof *pmf);
    long mismatches = 0, worst_df = 0;
    double worst_sum_err = 0, worst_chi = 0;
    bool chi_ok = true;
    for (int k = 0; k < POINTS && count && pmf; k++) {
        xs_v3 p = random_point();
        double sum = 0;
        for (size_t i = 0; i < n; i++) {
            pmf[i] = xs_lights_prob_at(L, p, i);
            XS_CHECK(pmf[i] >= 0 && pmf[i] <= 1);
            sum += pmf[i];
            count[i] = 0;
        }
        count[n] = 0;
        for (long j = 0; j < DRAWS; j++) {
            double q;
            size_t e = xs_lights_pick_at(L, p, urand(), &q);
            if (!(q > 0)) {
                count[n]++;
                continue;
            }
            count[e]++;
            if (q != xs_lights_prob_at(L, p, e))
                mismatches++;
        }
        /* The mass pick gives up (no light reachable below a node) is 1 - sum. */
        pmf[n] = fmax(0.0, 1.0 - sum);
        XS_CHECK(sum <= 1.0 + 1e-9);
        if (count[n] == 0)
            worst_sum_err = fmax(worst_sum_err, fabs(sum - 1.0));
        /* Chi-square over the categories, those expected fewer than 5 times pooled. */
        double chi = 0, pool_e = 0, pool_o = 0;
        long df = -1;
        for (size_t i = 0; i <= n; i++) {
            double ex = pmf[i] * DRAWS;
            if (ex < 5) {
                pool_e += ex;
                pool_o += (double)count[i];
                if (ex == 0 && count[i] > 0)
                    chi_ok = false; /* drawn though its probability is 0 */
                continue;
            }
            chi += (count[i] - ex) * (count[i] - ex) / ex;
            df++;
        }
        if (pool_e > 0) {
            chi += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
            df++;
        }
        if (df > 0 && chi > df + 6.0 * sqrt(2.0 * df))
            chi_ok = false;
        if (df > 0 && chi / df > worst_chi) {
            worst_chi = chi / df;
            worst_df = df;
        }
    }
    printf("  pmf sums: worst |sum - 1| %.3g; worst chi^2/df %.3f (df %ld); pick/prob "
           "mismatches %ld\n",
           worst_sum_err, worst_chi, worst_df, mismatches);
    XS_CHECK(worst_sum_err <= 1e-9);
    XS_CHECK(chi_ok);
    XS_CHECK_INT(mismatches, 0);
    free(count);
    free(pmf);
done:
    xs_tw_close(&t);
}

/* Whether entry i's sample contributes at p for some of a few sample positions. */
static bool contributes(const xs_lights_t *L, size_t i, xs_v3 p)
{
    static const double uv[5][2] = {
        {0.5, 0.5}, {0.01, 0.01}, {0.99, 0.01}, {0.01, 0.99}, {0.99, 0.99}};
    for (int k = 0; k < 5; k++) {
        xs_light_sample_t s;
        if (xs_light_sample_entry(L, i, p, uv[k][0], uv[k][1], &s) && xs_v3_maxc(s.value) > 0)
            return true;
    }
    return false;
}

/* (c): a light that contributes never has probability 0. */
static void test_no_zero(void)
{
    xs_tw_t t;
    XS_CHECK(open_scene(&t, 1, 1.0) == 0);
    if (!t.world)
        return;
    const xs_lights_t *L = &t.world->lights;
    long checked = 0, zero = 0, dark = 0, dark_zero = 0;
    for (int k = 0; k < 400; k++) {
        xs_v3 p = random_point();
        for (size_t i = 0; i < L->n; i++) {
            bool c = contributes(L, i, p);
            double q = xs_lights_prob_at(L, p, i);
            checked += c;
            zero += c && !(q > 0);
            dark += !c;
            dark_zero += !c && !(q > 0);
        }
    }
    /* Near the edges: just inside each spot's cone, just in front of each one-sided quad. */
    for (size_t i = 0; i < L->n; i++) {
        const xs_light_entry_t *e = &L->e[i];
        for (int k = 0; k < 50; k++) {
            xs_v3 p;
            if (e->kind == XS_LK_SPOT) {
                xs_v3 tu, tv;
                xs_v3_basis(e->axis, &tu, &tv);
                double c = e->cos_outer + 1e-6 * (1 - e->cos_outer), s = sqrt(1 - c * c);
                double phi = 2 * XS_PI * urand(), r = 0.1 + 30 * urand();
                xs_v3 dir =
                    xs_v3_add(xs_v3_scale(e->axis, c), xs_v3_add(xs_v3_scale(tu, s * cos(phi)),
                                                                 xs_v3_scale(tv, s * sin(phi))));
                p = xs_v3_madd(e->position, dir, r);
            } else if (e->kind == XS_LK_QUAD && !e->two_sided) {
                xs_v3 tu, tv;
                xs_v3_basis(e->normal, &tu, &tv);
                double a = 30 * (urand() - 0.5), b = 30 * (urand() - 0.5);
                p = xs_v3_madd(
                    xs_v3_add(e->origin, xs_v3_add(xs_v3_scale(tu, a), xs_v3_scale(tv, b))),
                    e->normal, 1e-3 * (1 + urand()));
            } else {
                break;
            }
            for (size_t j = 0; j < L->n; j++) {
                bool c = contributes(L, j, p);
                checked += c;
                zero += c && !(xs_lights_prob_at(L, p, j) > 0);
            }
        }
    }
    printf("  %ld (point, light) pairs that contribute: %ld with probability 0; %ld dark pairs, "
           "%ld of them culled\n",
           checked, zero, dark, dark_zero);
    XS_CHECK(checked > 10000);
    XS_CHECK_INT(zero, 0);
    XS_CHECK(dark_zero > 0); /* the cone tests do cull something */
    xs_tw_close(&t);
}

/* Per-pixel mean and variance of the mean over REPS replicates, RGB. */
typedef struct px_stats {
    double mean[3 * W * H], var[3 * W * H];
} px_stats_t;

#define REPS 8

static px_stats_t *render_reps(int seed, double bright, bool tree, int spp)
{
    px_stats_t *r = calloc(1, sizeof *r);
    for (int k = 0; r && k < REPS; k++) {
        xs_tw_t t;
        if (open_scene(&t, seed * 100 + k, bright)) {
            free(r);
            return NULL;
        }
        struct xs_light_tree *keep = t.world->lights.tree;
        if (!tree)
            t.world->lights.tree = NULL; /* the global rule */
        xs_path_stats_t st = {0};
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++) {
                xs_v3 L = xs_render_pixel(t.world, x, y, spp, 0, &st);
                double v[3] = {L.x, L.y, L.z};
                for (int c = 0; c < 3; c++) {
                    r->mean[3 * (y * W + x) + c] += v[c];
                    r->var[3 * (y * W + x) + c] += v[c] * v[c];
                }
            }
        t.world->lights.tree = keep;
        xs_tw_close(&t);
    }
    if (r)
        xs_reps_finish(r->mean, r->var, 3 * W * H, REPS);
    return r;
}

/* Largest |z| of a - b over the 4x4 regions and the whole image, per channel. */
static double worst_z(const px_stats_t *a, const px_stats_t *b)
{
    return xs_reps_worst_z(a->mean, a->var, b->mean, b->var, W, H);
}

/* (d): the tree changes the noise, not the image; and the comparison can fail. */
static void test_render(void)
{
    px_stats_t *a = render_reps(1, 1.0, true, 16);
    px_stats_t *b = render_reps(2, 1.0, false, 128);
    px_stats_t *c = render_reps(3, 1.05, true, 16);
    XS_CHECK(a && b && c);
    if (a && b && c) {
        double z = worst_z(a, b), zc = worst_z(c, b);
        double va = 0, vb = 0;
        for (int i = 0; i < 3 * W * H; i++) {
            va += a->var[i];
            vb += b->var[i];
        }
        /* b has 8 times a's samples: per sample, its variance is 8 vb. */
        printf("  tree (16 spp) against global rule (128 spp): worst |z| %.2f; 5%% brighter: "
               "%.2f; variance per sample, global / tree: %.2f\n",
               z, zc, 8 * vb / va);
        XS_CHECK(z <= 4.0);
        XS_CHECK(zc > 4.0);
        XS_CHECK(8 * vb > 2 * va); /* the tree is the better sampler here */
    }
    free(a);
    free(b);
    free(c);
}

/* The tree alone: a single light, and the importance's cone cut-off. */
static void test_bounds(void)
{
    xs_light_entry_t spot = {.kind = XS_LK_SPOT,
                             .position = {0, 0, 0},
                             .axis = {0, 0, 1},
                             .intensity = {1, 1, 1},
                             .cos_outer = cos(0.5)};
    xs_light_bounds_t b;
    XS_CHECK(xs_light_tree_entry_bounds(&spot, &b));
    XS_CHECK(xs_light_tree_importance(&b, xs_v3_make(0, sin(0.49), cos(0.49))) > 0);
    XS_CHECK(xs_light_tree_importance(&b, xs_v3_make(0, sin(0.52), cos(0.52))) == 0);
    xs_light_entry_t quad = {.kind = XS_LK_QUAD,
                             .origin = {0, 0, 0},
                             .edge_u = {1, 0, 0},
                             .edge_v = {0, 1, 0},
                             .normal = {0, 0, 1},
                             .area = 1,
                             .radiance = {1, 1, 1}};
    XS_CHECK(xs_light_tree_entry_bounds(&quad, &b));
    XS_CHECK(xs_light_tree_importance(&b, xs_v3_make(50, 0.5, 1e-4)) > 0);
    XS_CHECK(xs_light_tree_importance(&b, xs_v3_make(5, 0.5, -1)) == 0);
    quad.two_sided = true;
    XS_CHECK(xs_light_tree_entry_bounds(&quad, &b));
    XS_CHECK(xs_light_tree_importance(&b, xs_v3_make(5, 0.5, -1)) > 0);
    xs_light_tree_t t;
    XS_CHECK(xs_light_tree_init(&t, &spot, 1) == 0);
    double q;
    XS_CHECK_INT(xs_light_tree_pick(&t, xs_v3_make(0, 0, 3), 0.7, &q), 0);
    XS_CHECK_NEAR(q, 1.0, 0);
    xs_light_tree_pick(&t, xs_v3_make(0, 0, -3), 0.7, &q);
    XS_CHECK_NEAR(q, 0.0, 0);
    XS_CHECK_NEAR(xs_light_tree_prob(&t, xs_v3_make(0, 0, -3), 0), 0.0, 0);
    xs_light_tree_close(&t);
}

/* Whether any light of the subtree at node i can reach p (its exact weight is positive);
 * checks on the way that every node's bound then has a positive importance. */
static bool subtree_reaches(const xs_light_tree_t *t, const xs_light_entry_t *e, size_t i, xs_v3 p,
                            long *missed, long *culled)
{
    const xs_light_tree_node_t *n = &t->nodes[i];
    bool any = false;
    if (n->count) {
        for (int32_t k = 0; k < n->count; k++)
            any |= xs_light_local_weight(&e[t->order[n->first + k]], p) > 0;
    } else {
        any |= subtree_reaches(t, e, i + 1, p, missed, culled);
        any |= subtree_reaches(t, e, (size_t)n->second, p, missed, culled);
    }
    double imp = xs_light_tree_importance(&n->b, p);
    *missed += any && !(imp > 0);
    *culled += !any && !(imp > 0);
    return any;
}

/* The cone and box bounds of interior nodes are conservative: 600 spots in tilted rows and
 * 200 one-sided quads facing three ways (no point lights, whose full cones would hide the
 * test), random points. */
static void test_bounds_conservative(void)
{
    enum { NS = 600, NQ = 200 };
    xs_light_entry_t *e = calloc(NS + NQ, sizeof *e);
    XS_CHECK(e != NULL);
    if (!e)
        return;
    for (int i = 0; i < NS; i++) {
        double side = i % 2 ? 1 : -1;
        e[i] = (xs_light_entry_t){
            .kind = XS_LK_SPOT,
            .position = {6 * side, 8, -(i / 2) * 1.0},
            .axis = xs_v3_norm(xs_v3_make(-side * urand(), -1, 0.3 * (urand() - 0.5))),
            .intensity = {1 + urand(), 1, 1},
            .cos_outer = cos(0.2 + urand())};
        e[i].cos_inner = e[i].cos_outer + 0.5 * (1 - e[i].cos_outer);
    }
    static const xs_v3 normals[3] = {{0, -1, 0}, {1, 0, 0}, {0, 0.6, 0.8}};
    for (int i = 0; i < NQ; i++) {
        xs_v3 nrm = normals[i % 3], tu, tv;
        xs_v3_basis(nrm, &tu, &tv);
        xs_light_entry_t *q = &e[NS + i];
        *q = (xs_light_entry_t){.kind = XS_LK_QUAD,
                                .origin = {40 * urand() - 20, 6 * urand(), -300 * urand()},
                                .edge_v = xs_v3_scale(tu, 0.5 + urand()),
                                .edge_u = xs_v3_scale(tv, 0.5 + urand()),
                                .radiance = {2, 2, 2}};
        xs_v3 c = xs_v3_cross(q->edge_u, q->edge_v);
        q->area = xs_v3_len(c);
        q->normal = xs_v3_norm(c);
    }
    xs_light_tree_t t;
    XS_CHECK(xs_light_tree_init(&t, e, NS + NQ) == 0);
    long missed = 0, culled = 0;
    for (int k = 0; k < 500; k++) {
        xs_v3 p = xs_v3_make(-30 + 60 * urand(), -5 + 20 * urand(), -320 + 340 * urand());
        subtree_reaches(&t, e, 0, p, &missed, &culled);
    }
    printf("  %zu nodes: %ld (point, node) pairs culled though a light below reaches the point, "
           "%ld culled rightly\n",
           t.n_nodes, missed, culled);
    XS_CHECK_INT(missed, 0);
    XS_CHECK(culled > 100);
    xs_light_tree_close(&t);
    free(e);
}

int main(void)
{
    XS_RUN(test_bounds_conservative);
    XS_RUN(test_bounds);
    XS_RUN(test_pmf);
    XS_RUN(test_no_zero);
    XS_RUN(test_render);
    return xs_test_finish();
}
