/*
 * Surface scattering for the five material types of SCENE.md. All directions are unit vectors
 * pointing away from the surface point: wo towards where the light goes (the previous path
 * vertex), wi towards where it comes from. f() includes no cosine; sample() returns the
 * weight f * |cos(wi, n)| / pdf directly, which stays finite where f and pdf both blow up.
 *
 *   diffuse     Lambertian, f = albedo / pi
 *   conductor   roughness 0: perfect mirror; else GGX (alpha = roughness^2) with Smith
 *               height-correlated masking, Schlick Fresnel tinted by albedo
 *   dielectric  smooth glass: Fresnel-weighted choice of mirror reflection or refraction
 *   plastic     GGX dielectric coat (ior) over a Lambertian base, energy split by the coat's
 *               Fresnel at both directions
 *   emissive    emits on both sides, scatters nothing
 */
#ifndef XS_WORKER_BSDF_H
#define XS_WORKER_BSDF_H

#include <stdbool.h>

#include "proto/scene.h"
#include "worker/vec.h"

typedef struct xs_bsdf {
    const xs_material_t *mat;
    xs_v3 n;       /* shading normal flipped to the side of wo */
    xs_v3 ng;      /* geometric normal flipped to the side of wo */
    xs_v3 t, b;    /* tangent frame around n */
    bool entering; /* dielectric: wo is on the outside (the side the original normal faces) */
    double alpha;  /* GGX roughness */
    bool mirror;   /* a conductor of roughness 0 (a delta lobe), unless blurred */
} xs_bsdf_t;

typedef struct xs_bsdf_sample {
    xs_v3 wi;
    xs_v3 weight; /* f * |cos| / pdf */
    double pdf;   /* solid angle; INFINITY for a delta lobe */
    bool delta;
} xs_bsdf_sample_t;

/* Sets up the BSDF at a hit: n_shading and n_geom as the geometry reports them (unit). */
void xs_bsdf_init(xs_bsdf_t *b, const xs_material_t *mat, xs_v3 n_shading, xs_v3 n_geom, xs_v3 wo);

/* Filter glossy (opt-in regularisation, biased): roughens a conductor's or plastic's glossy
 * lobe to at least GGX alpha `alpha_min` (a mirror becomes a rough conductor). Other
 * materials are unchanged. */
void xs_bsdf_blur(xs_bsdf_t *b, double alpha_min);

/* True if every lobe is a delta (no light sampling is useful). */
bool xs_bsdf_is_delta(const xs_bsdf_t *b);

/* f(wo, wi) * |cos(wi, n)| and the pdf of sampling wi; both 0 for delta lobes. */
xs_v3 xs_bsdf_eval(const xs_bsdf_t *b, xs_v3 wo, xs_v3 wi, double *pdf);

/* Samples wi given wo with three uniforms. Returns false if no direction was produced. */
bool xs_bsdf_sample(const xs_bsdf_t *b, xs_v3 wo, double u1, double u2, double u3,
                    xs_bsdf_sample_t *out);

#endif
