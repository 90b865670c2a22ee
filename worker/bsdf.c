/*
 * The surface BSDFs (see bsdf.h). Everything is evaluated in the local shading frame with
 * the normal along +z and wo above the surface (z > 0): xs_bsdf_init flips the normals to
 * the side of wo, so reflection means wi.z > 0 and transmission wi.z < 0.
 *
 * GGX follows Walter et al. 2007 for D and Heitz 2014 for height-correlated Smith masking;
 * directions are sampled from the distribution of visible normals (Heitz 2018), whose pdf is
 * G1(wo) D(h) / (4 cos_o) for the reflected direction, so the sample weight of a rough
 * conductor reduces to F * G2 / G1(wo).
 */
#include "worker/bsdf.h"

#include "worker/sampling.h"

void xs_bsdf_init(xs_bsdf_t *b, const xs_material_t *mat, xs_v3 n_shading, xs_v3 n_geom, xs_v3 wo)
{
    b->mat = mat;
    b->entering = xs_v3_dot(wo, n_geom) > 0;
    b->ng = b->entering ? n_geom : xs_v3_neg(n_geom);
    b->n = xs_v3_dot(n_shading, b->ng) < 0 ? xs_v3_neg(n_shading) : n_shading;
    xs_v3_basis(b->n, &b->t, &b->b);
    double r = mat ? mat->roughness : 0.0;
    b->alpha = fmax(r * r, 1e-4);
    b->mirror = mat && mat->type == XS_MAT_CONDUCTOR && mat->roughness <= 0.0;
}

void xs_bsdf_blur(xs_bsdf_t *b, double alpha_min)
{
    if (!b->mat || !(alpha_min > 0) ||
        (b->mat->type != XS_MAT_CONDUCTOR && b->mat->type != XS_MAT_PLASTIC))
        return;
    if (b->mirror || b->alpha < alpha_min) {
        b->alpha = fmax(b->alpha, alpha_min);
        b->mirror = false;
    }
}

bool xs_bsdf_is_delta(const xs_bsdf_t *b)
{
    if (!b->mat)
        return false;
    switch (b->mat->type) {
    case XS_MAT_DIELECTRIC:
        return true;
    case XS_MAT_CONDUCTOR:
        return b->mirror;
    default:
        return false;
    }
}

/* Unpolarised Fresnel reflectance of a dielectric interface; cos_i > 0 on the side with
 * index eta_i, eta = eta_t / eta_i. Returns 1 for total internal reflection. */
static double fresnel_dielectric(double cos_i, double eta, double *cos_t_out)
{
    double sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if (sin2_t >= 1.0) {
        *cos_t_out = 0;
        return 1.0;
    }
    double cos_t = sqrt(1.0 - sin2_t);
    double rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    double rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    *cos_t_out = cos_t;
    return 0.5 * (rs * rs + rp * rp);
}

static double fresnel_coat(double cos_i, double ior)
{
    double ct;
    return fresnel_dielectric(fmax(cos_i, 0.0), ior, &ct);
}

static xs_v3 schlick(xs_v3 f0, double cos_i)
{
    double m = 1.0 - fmin(fmax(cos_i, 0.0), 1.0);
    double m5 = m * m * m * m * m;
    return xs_v3_add(f0, xs_v3_scale(xs_v3_sub(xs_v3_splat(1.0), f0), m5));
}

static double ggx_d(double alpha, xs_v3 h)
{
    if (h.z <= 0)
        return 0.0;
    double a2 = alpha * alpha, c2 = h.z * h.z;
    double d = c2 * (a2 - 1.0) + 1.0;
    return a2 / (XS_PI * d * d);
}

static double ggx_lambda(double alpha, xs_v3 w)
{
    double c2 = w.z * w.z, s2 = fmax(0.0, 1.0 - c2);
    if (c2 <= 0)
        return INFINITY;
    double t2 = s2 / c2;
    return 0.5 * (-1.0 + sqrt(1.0 + alpha * alpha * t2));
}

static double ggx_g1(double alpha, xs_v3 w)
{
    return 1.0 / (1.0 + ggx_lambda(alpha, w));
}

static double ggx_g2(double alpha, xs_v3 wo, xs_v3 wi)
{
    return 1.0 / (1.0 + ggx_lambda(alpha, wo) + ggx_lambda(alpha, wi));
}

/* Visible-normal sampling for an isotropic GGX, wo.z > 0 (Heitz 2018). */
static xs_v3 ggx_sample_vn(double alpha, xs_v3 wo, double u1, double u2)
{
    xs_v3 vh = xs_v3_norm(xs_v3_make(alpha * wo.x, alpha * wo.y, wo.z));
    double len2 = vh.x * vh.x + vh.y * vh.y;
    xs_v3 t1 =
        len2 > 0 ? xs_v3_scale(xs_v3_make(-vh.y, vh.x, 0), 1.0 / sqrt(len2)) : xs_v3_make(1, 0, 0);
    xs_v3 t2 = xs_v3_cross(vh, t1);
    double r = sqrt(u1), phi = 2.0 * XS_PI * u2;
    double p1 = r * cos(phi), p2 = r * sin(phi);
    double s = 0.5 * (1.0 + vh.z);
    p2 = (1.0 - s) * sqrt(fmax(0.0, 1.0 - p1 * p1)) + s * p2;
    double p3 = sqrt(fmax(0.0, 1.0 - p1 * p1 - p2 * p2));
    xs_v3 nh = xs_v3_add(xs_v3_add(xs_v3_scale(t1, p1), xs_v3_scale(t2, p2)), xs_v3_scale(vh, p3));
    return xs_v3_norm(xs_v3_make(alpha * nh.x, alpha * nh.y, fmax(1e-9, nh.z)));
}

/* pdf of the reflected direction under visible-normal sampling. */
static double ggx_pdf_reflect(double alpha, xs_v3 wo, xs_v3 h)
{
    if (wo.z <= 0)
        return 0.0;
    return ggx_g1(alpha, wo) * ggx_d(alpha, h) / (4.0 * wo.z);
}

static xs_v3 reflect_z(xs_v3 w, xs_v3 h)
{
    return xs_v3_sub(xs_v3_scale(h, 2.0 * xs_v3_dot(w, h)), w);
}

static double plastic_spec_prob(const xs_material_t *m, double cos_o)
{
    double f = fresnel_coat(cos_o, m->ior);
    double d = (1.0 - f) * xs_v3_avg(m->albedo);
    double p = f + d > 0 ? f / (f + d) : 1.0;
    return fmin(fmax(p, 0.1), 0.9);
}

xs_v3 xs_bsdf_eval(const xs_bsdf_t *b, xs_v3 wo_w, xs_v3 wi_w, double *pdf)
{
    *pdf = 0;
    const xs_material_t *m = b->mat;
    xs_v3 zero = {0, 0, 0};
    if (!m || xs_bsdf_is_delta(b) || m->type == XS_MAT_EMISSIVE)
        return zero;
    /* Reflection only: wi must be above both the shading and the geometric surface. */
    if (xs_v3_dot(wi_w, b->ng) <= 0)
        return zero;
    xs_v3 wo = xs_frame_to_local(wo_w, b->t, b->b, b->n);
    xs_v3 wi = xs_frame_to_local(wi_w, b->t, b->b, b->n);
    if (wo.z <= 0 || wi.z <= 0)
        return zero;
    switch (m->type) {
    case XS_MAT_DIFFUSE:
        *pdf = wi.z / XS_PI;
        return xs_v3_scale(m->albedo, wi.z / XS_PI);
    case XS_MAT_CONDUCTOR: {
        xs_v3 h = xs_v3_norm(xs_v3_add(wo, wi));
        double d = ggx_d(b->alpha, h);
        xs_v3 f = schlick(m->albedo, xs_v3_dot(wo, h));
        *pdf = ggx_pdf_reflect(b->alpha, wo, h);
        return xs_v3_scale(f, d * ggx_g2(b->alpha, wo, wi) / (4.0 * wo.z));
    }
    case XS_MAT_PLASTIC: {
        xs_v3 h = xs_v3_norm(xs_v3_add(wo, wi));
        double fh = fresnel_coat(xs_v3_dot(wo, h), m->ior);
        double spec = ggx_d(b->alpha, h) * ggx_g2(b->alpha, wo, wi) * fh / (4.0 * wo.z);
        double kd = (1.0 - fresnel_coat(wo.z, m->ior)) * (1.0 - fresnel_coat(wi.z, m->ior));
        double ps = plastic_spec_prob(m, wo.z);
        *pdf = ps * ggx_pdf_reflect(b->alpha, wo, h) + (1.0 - ps) * wi.z / XS_PI;
        return xs_v3_add(xs_v3_splat(spec), xs_v3_scale(m->albedo, kd * wi.z / XS_PI));
    }
    default:
        return zero;
    }
}

static bool sample_dielectric(const xs_bsdf_t *b, xs_v3 wo_w, double u, xs_bsdf_sample_t *s)
{
    const xs_material_t *m = b->mat;
    double cos_o = xs_v3_dot(wo_w, b->n);
    /* eta = eta_t / eta_i for light crossing from wo's side into wi's side. */
    double eta = b->entering ? m->ior : 1.0 / m->ior;
    double cos_t;
    double f = fresnel_dielectric(fabs(cos_o), eta, &cos_t);
    s->delta = true;
    s->pdf = INFINITY;
    if (u < f) {
        s->wi = xs_v3_sub(xs_v3_scale(b->n, 2.0 * cos_o), wo_w);
        s->weight = xs_v3_splat(1.0);
        return true;
    }
    /* Refraction: wi = -wo/eta + (cos_o/eta - cos_t) n, pointing into the other side. */
    s->wi = xs_v3_norm(
        xs_v3_add(xs_v3_scale(wo_w, -1.0 / eta), xs_v3_scale(b->n, cos_o / eta - cos_t)));
    /* Radiance is compressed into the denser medium: L_o = L_i * (eta_o / eta_i)^2, and
     * eta_o / eta_i = 1 / eta for the camera-to-light direction of our paths. */
    s->weight = xs_v3_scale(m->albedo, 1.0 / (eta * eta));
    return true;
}

bool xs_bsdf_sample(const xs_bsdf_t *b, xs_v3 wo_w, double u1, double u2, double u3,
                    xs_bsdf_sample_t *s)
{
    const xs_material_t *m = b->mat;
    if (!m || m->type == XS_MAT_EMISSIVE)
        return false;
    if (m->type == XS_MAT_DIELECTRIC)
        return sample_dielectric(b, wo_w, u1, s);
    xs_v3 wo = xs_frame_to_local(wo_w, b->t, b->b, b->n);
    if (wo.z <= 0)
        return false;
    s->delta = false;
    xs_v3 wi;
    switch (m->type) {
    case XS_MAT_DIFFUSE:
        wi = xs_sample_cosine_hemisphere(u1, u2);
        break;
    case XS_MAT_CONDUCTOR:
        if (b->mirror) {
            s->wi = xs_frame_to_world(xs_v3_make(-wo.x, -wo.y, wo.z), b->t, b->b, b->n);
            if (xs_v3_dot(s->wi, b->ng) <= 0)
                return false;
            s->delta = true;
            s->pdf = INFINITY;
            s->weight = schlick(m->albedo, wo.z);
            return true;
        }
        wi = reflect_z(wo, ggx_sample_vn(b->alpha, wo, u1, u2));
        break;
    case XS_MAT_PLASTIC:
        if (u3 < plastic_spec_prob(m, wo.z))
            wi = reflect_z(wo, ggx_sample_vn(b->alpha, wo, u1, u2));
        else
            wi = xs_sample_cosine_hemisphere(u1, u2);
        break;
    default:
        return false;
    }
    if (wi.z <= 0)
        return false;
    s->wi = xs_frame_to_world(wi, b->t, b->b, b->n);
    double pdf;
    xs_v3 fc = xs_bsdf_eval(b, wo_w, s->wi, &pdf);
    if (!(pdf > 0))
        return false;
    s->pdf = pdf;
    s->weight = xs_v3_scale(fc, 1.0 / pdf);
    return true;
}
