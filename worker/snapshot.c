/*
 * The deterministic direct-light snapshot (see snapshot.h).
 */
#include "worker/snapshot.h"

#include "worker/bsdf.h"
#include "worker/rng.h"
#include "worker/sampling.h"

#define SNAPSHOT_AREA_SAMPLES 1
#define SNAPSHOT_SPECULAR_BOUNCES 4

static xs_v3 direct_all(const xs_world_t *w, const xs_bsdf_t *b, xs_v3 p, xs_v3 wo, xs_sampler_t *s)
{
    const xs_lights_t *L = &w->lights;
    xs_v3 sum = {0, 0, 0};
    for (size_t i = 0; i < L->n; i++) {
        const xs_light_entry_t *e = &L->e[i];
        bool delta =
            e->kind == XS_LK_POINT || e->kind == XS_LK_SPOT || e->kind == XS_LK_DIRECTIONAL;
        int n = delta ? 1 : SNAPSHOT_AREA_SAMPLES;
        xs_v3 acc = {0, 0, 0};
        for (int k = 0; k < n; k++) {
            double u1 = xs_sample_1d(s), u2 = xs_sample_1d(s);
            xs_light_sample_t ls;
            if (!xs_light_sample_entry(L, i, p, u1, u2, &ls))
                continue;
            double pdf;
            xs_v3 f = xs_bsdf_eval(b, wo, ls.wi, &pdf);
            if (xs_v3_is_zero(f))
                continue;
            xs_geom_seg_t seg;
            if (!xs_world_light_segment(w, p, b->ng, &ls, &seg))
                continue;
            if (xs_geom_occluded(w->geom, seg.o, seg.d, 0.0, seg.tmax))
                continue;
            acc = xs_v3_add(acc, xs_v3_mul(f, ls.value));
        }
        sum = xs_v3_add(sum, xs_v3_scale(acc, 1.0 / n));
    }
    return sum;
}

xs_v3 xs_snapshot_pixel(const xs_world_t *w, int x, int y, double *depth)
{
    xs_sampler_t s;
    xs_sampler_init(&s, xs_rng_key(w->scene->film.seed, 1, (uint32_t)x, (uint32_t)y, 0));
    xs_v3 o = w->camera.eye;
    xs_v3 d = xs_camera_dir(&w->camera, x + 0.5, y + 0.5);
    xs_v3 weight = {1, 1, 1};
    *depth = INFINITY;
    for (int bounce = 0; bounce <= SNAPSHOT_SPECULAR_BOUNCES; bounce++) {
        xs_hit_t hit;
        if (!xs_geom_intersect(w->geom, o, d, 0.0, INFINITY, &hit)) {
            double pdf;
            return xs_v3_mul(weight, xs_lights_env_le(&w->lights, o, &pdf));
        }
        if (bounce == 0)
            *depth = hit.t;
        if (hit.light >= 0) {
            double pdf;
            int entry = w->lights.of_light[hit.light];
            return xs_v3_mul(weight,
                             xs_lights_hit_le(&w->lights, entry, o, d, hit.t, hit.ng, &pdf));
        }
        const xs_material_t *m = &w->scene->materials[hit.material];
        if (m->type == XS_MAT_EMISSIVE)
            return xs_v3_mul(weight, m->radiance);
        xs_v3 wo = xs_v3_neg(d);
        xs_bsdf_t b;
        xs_bsdf_init(&b, m, hit.ns, hit.ng, wo);
        if (!xs_bsdf_is_delta(&b))
            return xs_v3_mul(weight, direct_all(w, &b, hit.p, wo, &s));
        /* A perfect mirror or glass: follow the more likely branch, deterministically. For
         * glass, u = 0.5 picks reflection where the Fresnel reflectance exceeds one half. */
        xs_bsdf_sample_t bs;
        if (!xs_bsdf_sample(&b, wo, 0.5, 0.5, 0.5, &bs))
            return xs_v3_splat(0.0);
        weight = xs_v3_mul(weight, bs.weight);
        o = xs_geom_offset(w->geom, hit.p, hit.ng, bs.wi);
        d = bs.wi;
    }
    return xs_v3_splat(0.0);
}
