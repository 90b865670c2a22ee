/*
 * Building the render-time world from a parsed scene (see world.h).
 */
#include "worker/world.h"

#include <stdlib.h>

#include "worker/integrator.h"

int xs_world_new(const xs_scene_t *s, const xs_world_opts_t *opts, xs_world_t **out,
                 xs_error_t *err)
{
    *out = NULL;
    xs_world_t *w = calloc(1, sizeof *w);
    if (!w)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    w->scene = s;
    int rc = xs_geom_new(s, &w->geom, err);
    if (rc)
        goto fail;

    /* The box an unbounded medium fills: geometry, camera and positional lights. */
    xs_v3 lo, hi;
    xs_geom_bounds(w->geom, &lo, &hi);
    lo = xs_v3_min(lo, s->camera.eye);
    hi = xs_v3_max(hi, s->camera.eye);
    for (size_t i = 0; i < s->n_lights; i++) {
        const xs_light_t *l = &s->lights[i];
        if (l->type == XS_LIGHT_POINT || l->type == XS_LIGHT_SPOT) {
            lo = xs_v3_min(lo, l->position);
            hi = xs_v3_max(hi, l->position);
        }
    }
    rc = xs_lights_init(&w->lights, s, lo, hi, err);
    if (rc)
        goto fail;
    rc = xs_media_init(&w->media, s, lo, hi, opts ? &opts->media : NULL, err);
    if (rc)
        goto fail;
    rc = xs_lt_init(&w->lt, s, w->geom, &w->lights, err);
    if (rc)
        goto fail;
    w->equiangular = w->media.n && (w->lights.has_point || w->lights.has_area) &&
                     !(opts && opts->no_equiangular);
    xs_glow_init(&w->glow, &w->lights, opts && opts->no_glow ? NULL : &w->media);
    if (s->integrator.estimator == XS_ESTIMATOR_REFERENCE) {
        /* Tracking against an infinite majorant would never advance. Media boxes are finite,
         * so the density bounds are too; this only guards against overflow. */
        w->ref_majorant = xs_ref_majorant(&w->media);
        if (!isfinite(w->ref_majorant)) {
            rc = xs_error_set(err, XS_EINVALID_FIELD, "integrator.estimator",
                              "the reference estimator needs a finite bound on the media's "
                              "extinction, got %g",
                              w->ref_majorant);
            goto fail;
        }
    }

    xs_camera_rt_t *c = &w->camera;
    c->eye = s->camera.eye;
    c->forward = xs_v3_norm(xs_v3_sub(s->camera.look_at, s->camera.eye));
    c->right = xs_v3_norm(xs_v3_cross(c->forward, s->camera.up));
    c->up = xs_v3_cross(c->right, c->forward);
    c->tan_half_fov = tan(0.5 * s->camera.fov_deg * XS_PI / 180.0);
    c->width = s->film.width;
    c->height = s->film.height;
    c->aspect = (double)s->film.width / (double)s->film.height;
    *out = w;
    return 0;
fail:
    xs_world_free(w);
    return rc;
}

void xs_world_free(xs_world_t *w)
{
    if (!w)
        return;
    xs_lt_close(&w->lt);
    xs_media_close(&w->media);
    xs_lights_close(&w->lights);
    xs_geom_free(w->geom);
    free(w);
}

bool xs_world_light_segment(const xs_world_t *w, xs_v3 x, xs_v3 n, const xs_light_sample_t *ls,
                            xs_geom_seg_t *seg)
{
    if (isfinite(ls->dist))
        return xs_geom_segment(w->geom, x, n, ls->y, ls->ny, seg);
    xs_geom_ray_out(w->geom, x, n, ls->wi, seg);
    return true;
}
