/*
 * A test helper for the invariance tests (not installed). It edits scene JSON (SCENE.md) so
 * that the image must not change, and computes the analytic answers of two small scenes:
 *
 *   scenetool transform [--translate X,Y,Z] [--rotate-deg AX,AY,AZ] [--scale S] [--inverse]
 *                       [--seed N] [--width W --height H] < SCENE.json > OUT.json
 *       applies the similarity x -> S.R.x + t to the whole scene, R = Rz.Ry.Rx (rotate about
 *       x, then y, then z, as a mesh transform), with every quantity that carries a length
 *       adjusted so the image stays the same: lengths x S, sigma_a and sigma_s x 1/S, point and
 *       spot intensities x S^2 (their irradiance falls with distance squared), radiances and
 *       directional irradiance unchanged, directions rotated only. --inverse applies the
 *       inverse map instead (so "transform F" then "transform F --inverse" is the identity).
 *       A medium's geometry is mapped directly where its parameters allow it (bounds as
 *       points, blob centres, height_exp's y0 and falloff, linear's offset and gradient) and
 *       otherwise (any rotation of bounds, noise and grid densities, a medium that already
 *       has one) composed onto media[i].transform, which maps the medium's local frame to
 *       the world. --seed and --width/--height override the film's fields; --drop-media
 *       removes the media (to test the surfaces and lights alone).
 *   scenetool diff A.json B.json [--tol T]
 *       exit 0 iff the two scenes hold the same numbers within T (default 1e-9) relative to
 *       max(1, |a|, |b|), after filling in the defaults the transform may make explicit
 *       (camera.up, integrator.step, identity transforms) and comparing rotations as
 *       matrices, not Euler angles; prints the first differences.
 *   scenetool quad-irradiance P N O U V
 *       irradiance at point P with normal N (x,y,z each) from a quad light of unit radiance
 *       at origin O with edges U, V, which emits on the side of U x V: Lambert's polygon
 *       formula, E = 1/2 sum_i theta_i (N . G_i), G_i the unit normal of the plane through P
 *       and edge i, oriented so that a light in front of the surface gives E > 0; 0 when P
 *       is behind the light.
 *   scenetool sphere-irradiance P N C R
 *       irradiance at P (normal N) from a sphere of unit radiance, centre C, radius R, entirely
 *       above P's horizon: E = pi (R/d)^2 cos(theta), d = |C - P|.
 *   scenetool selftest
 *       checks the Euler decomposition round trip and the inverse of a similarity.
 *
 * Exit status: 0, 1 (a difference, a failed self-test or a scene it cannot transform, with a
 * message naming the field), 2 bad usage.
 */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define DEG (M_PI / 180.0)

/* x -> s.R.x + t */
typedef struct sim {
    double s;
    double r[3][3];
    double t[3];
} sim_t;

/* ------------------------------------------------------------------------------------------
 * Small linear algebra.
 */

static void mat_mul(double out[3][3], const double a[3][3], const double b[3][3])
{
    double m[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            m[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
    memcpy(out, m, sizeof m);
}

static void mat_apply(const double m[3][3], const double v[3], double out[3])
{
    double o[3];
    for (int i = 0; i < 3; i++)
        o[i] = m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2];
    memcpy(out, o, sizeof o);
}

/* R = Rz(c) . Ry(b) . Rx(a) for angles (a, b, c) in degrees, as worker/mesh.c builds it. */
static void euler_to_mat(const double deg[3], double m[3][3])
{
    double sa = sin(deg[0] * DEG), ca = cos(deg[0] * DEG);
    double sb = sin(deg[1] * DEG), cb = cos(deg[1] * DEG);
    double sc = sin(deg[2] * DEG), cc = cos(deg[2] * DEG);
    const double rx[3][3] = {{1, 0, 0}, {0, ca, -sa}, {0, sa, ca}};
    const double ry[3][3] = {{cb, 0, sb}, {0, 1, 0}, {-sb, 0, cb}};
    const double rz[3][3] = {{cc, -sc, 0}, {sc, cc, 0}, {0, 0, 1}};
    mat_mul(m, ry, rx);
    mat_mul(m, rz, m);
}

/* The inverse of euler_to_mat for a rotation matrix. Row 2 of Rz.Ry.Rx is
 * (-sin b, sin a cos b, cos a cos b) and column 0 is cos b (cos c, sin c, .), so b comes from
 * m[2][0] and a, c from atan2 of the rest; at cos b = 0 (gimbal lock) only a - c or a + c is
 * defined, and a = 0 is chosen, where m[0][1] = -sin c and m[1][1] = cos c. */
static void mat_to_euler(const double m[3][3], double deg[3])
{
    double cb = hypot(m[0][0], m[1][0]);
    double b = atan2(-m[2][0], cb), a, c;
    if (cb > 1e-12) {
        a = atan2(m[2][1], m[2][2]);
        c = atan2(m[1][0], m[0][0]);
    } else {
        a = 0;
        c = atan2(-m[0][1], m[1][1]);
    }
    deg[0] = a / DEG;
    deg[1] = b / DEG;
    deg[2] = c / DEG;
}

static void sim_point(const sim_t *m, const double p[3], double out[3])
{
    double q[3];
    mat_apply(m->r, p, q);
    for (int i = 0; i < 3; i++)
        out[i] = m->s * q[i] + m->t[i];
}

static void sim_vector(const sim_t *m, const double v[3], double out[3])
{
    double q[3];
    mat_apply(m->r, v, q);
    for (int i = 0; i < 3; i++)
        out[i] = m->s * q[i];
}

/* x -> (1/s) R^T (x - t) */
static sim_t sim_inverse(const sim_t *m)
{
    sim_t inv = {.s = 1.0 / m->s};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            inv.r[i][j] = m->r[j][i];
    double rt[3];
    mat_apply(inv.r, m->t, rt);
    for (int i = 0; i < 3; i++)
        inv.t[i] = -inv.s * rt[i];
    return inv;
}

static bool sim_has_rotation(const sim_t *m)
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            if (m->r[i][j] != (i == j ? 1.0 : 0.0))
                return true;
    return false;
}

/* ------------------------------------------------------------------------------------------
 * cJSON access. Every failure names the field; the tool never skips what it does not know.
 */

static char where[256];

__attribute__((format(printf, 1, 2))) static int fail(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "scenetool: %s: ", where);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    return -1;
}

static cJSON *field(const cJSON *obj, const char *key)
{
    return cJSON_GetObjectItemCaseSensitive(obj, key);
}

/* Reads obj[key] as three numbers; false (and a message) when it is not that. */
static int get3(const cJSON *obj, const char *key, double v[3])
{
    const cJSON *a = field(obj, key);
    if (!cJSON_IsArray(a) || cJSON_GetArraySize(a) != 3)
        return fail("%s: not an array of 3 numbers", key);
    for (int i = 0; i < 3; i++) {
        const cJSON *n = cJSON_GetArrayItem(a, i);
        if (!cJSON_IsNumber(n))
            return fail("%s[%d]: not a number", key, i);
        v[i] = n->valuedouble;
    }
    return 0;
}

static cJSON *array3(const double v[3])
{
    cJSON *a = cJSON_CreateArray();
    for (int i = 0; a && i < 3; i++)
        cJSON_AddItemToArray(a, cJSON_CreateNumber(v[i]));
    return a;
}

/* Sets obj[key] to three numbers, replacing or adding it. */
static void set3(cJSON *obj, const char *key, const double v[3])
{
    cJSON *a = array3(v);
    if (field(obj, key))
        cJSON_ReplaceItemInObjectCaseSensitive(obj, key, a);
    else
        cJSON_AddItemToObject(obj, key, a);
}

static void set_num(cJSON *obj, const char *key, double v)
{
    cJSON *n = cJSON_CreateNumber(v);
    if (field(obj, key))
        cJSON_ReplaceItemInObjectCaseSensitive(obj, key, n);
    else
        cJSON_AddItemToObject(obj, key, n);
}

/* obj[key] if it is a number, else dflt; a present non-number is an error. */
static int get_num(const cJSON *obj, const char *key, double dflt, double *out)
{
    const cJSON *n = field(obj, key);
    if (!n) {
        *out = dflt;
        return 0;
    }
    if (!cJSON_IsNumber(n))
        return fail("%s: not a number", key);
    *out = n->valuedouble;
    return 0;
}

static int map_point(cJSON *obj, const char *key, const sim_t *m)
{
    double v[3];
    if (get3(obj, key, v))
        return -1;
    sim_point(m, v, v);
    set3(obj, key, v);
    return 0;
}

/* A length-carrying vector (an edge): rotated and scaled. */
static int map_vector(cJSON *obj, const char *key, const sim_t *m)
{
    double v[3];
    if (get3(obj, key, v))
        return -1;
    sim_vector(m, v, v);
    set3(obj, key, v);
    return 0;
}

/* A direction: rotated only. */
static int map_direction(cJSON *obj, const char *key, const sim_t *m)
{
    double v[3];
    if (get3(obj, key, v))
        return -1;
    mat_apply(m->r, v, v);
    set3(obj, key, v);
    return 0;
}

static int scale3(cJSON *obj, const char *key, double k)
{
    double v[3];
    if (get3(obj, key, v))
        return -1;
    for (int i = 0; i < 3; i++)
        v[i] *= k;
    set3(obj, key, v);
    return 0;
}

static int scale_num(cJSON *obj, const char *key, double k)
{
    double v = 0;
    if (get_num(obj, key, 0, &v))
        return -1;
    set_num(obj, key, v * k);
    return 0;
}

static const char *type_of(const cJSON *obj)
{
    const cJSON *t = field(obj, "type");
    return cJSON_IsString(t) ? t->valuestring : "";
}

/* ------------------------------------------------------------------------------------------
 * Transforms: {"scale", "rotate_deg", "translate"}, x -> T + R0 . (scale * x).
 */

typedef struct xform {
    double scale[3];
    bool scale_is_vector;
    double rot[3][3];
    double t[3];
} xform_t;

static int xform_read(const cJSON *obj, xform_t *x)
{
    *x = (xform_t){.scale = {1, 1, 1}, .rot = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    if (!obj)
        return 0;
    if (!cJSON_IsObject(obj))
        return fail("transform: not an object");
    const cJSON *s = field(obj, "scale");
    if (cJSON_IsArray(s)) {
        if (get3(obj, "scale", x->scale))
            return -1;
        x->scale_is_vector = true;
    } else if (s) {
        if (!cJSON_IsNumber(s))
            return fail("transform.scale: not a number");
        x->scale[0] = x->scale[1] = x->scale[2] = s->valuedouble;
    }
    double deg[3] = {0, 0, 0};
    if (field(obj, "rotate_deg") && get3(obj, "rotate_deg", deg))
        return -1;
    double rot[3][3]; /* a local, not x->rot: GCC 12 with sanitizers misjudges the member */
    euler_to_mat(deg, rot);
    memcpy(x->rot, rot, sizeof rot);
    if (field(obj, "translate") && get3(obj, "translate", x->t))
        return -1;
    return 0;
}

/* m after x: scale m.s * scale, rotation m.R . R0, translation m(t0). */
static void xform_compose(const sim_t *m, xform_t *x)
{
    for (int i = 0; i < 3; i++)
        x->scale[i] *= m->s;
    mat_mul(x->rot, m->r, x->rot);
    sim_point(m, x->t, x->t);
}

static cJSON *xform_json(const xform_t *x)
{
    cJSON *o = cJSON_CreateObject();
    if (x->scale_is_vector)
        cJSON_AddItemToObject(o, "scale", array3(x->scale));
    else
        cJSON_AddNumberToObject(o, "scale", x->scale[0]);
    double deg[3];
    mat_to_euler(x->rot, deg);
    cJSON_AddItemToObject(o, "rotate_deg", array3(deg));
    cJSON_AddItemToObject(o, "translate", array3(x->t));
    return o;
}

static int compose_transform(cJSON *obj, const sim_t *m)
{
    xform_t x;
    if (xform_read(field(obj, "transform"), &x))
        return -1;
    xform_compose(m, &x);
    cJSON *t = xform_json(&x);
    if (field(obj, "transform"))
        cJSON_ReplaceItemInObjectCaseSensitive(obj, "transform", t);
    else
        cJSON_AddItemToObject(obj, "transform", t);
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * The scene, part by part.
 */

static int map_camera(cJSON *cam, const sim_t *m)
{
    if (!cJSON_IsObject(cam))
        return fail("not an object");
    if (map_point(cam, "eye", m) || map_point(cam, "look_at", m))
        return -1;
    double up[3] = {0, 1, 0};
    if (field(cam, "up") && get3(cam, "up", up))
        return -1;
    mat_apply(m->r, up, up);
    set3(cam, "up", up);
    return 0;
}

static int map_shape(cJSON *sh, const sim_t *m)
{
    const char *type = type_of(sh);
    if (!strcmp(type, "sphere"))
        return map_point(sh, "center", m) || scale_num(sh, "radius", m->s) ? -1 : 0;
    if (!strcmp(type, "quad"))
        return map_point(sh, "origin", m) || map_vector(sh, "edge_u", m) ||
                       map_vector(sh, "edge_v", m)
                   ? -1
                   : 0;
    if (!strcmp(type, "mesh"))
        return compose_transform(sh, m);
    return fail("unknown shape type \"%s\"", type);
}

static int map_light(cJSON *l, const sim_t *m)
{
    const char *type = type_of(l);
    if (!strcmp(type, "point"))
        return map_point(l, "position", m) || scale3(l, "intensity", m->s * m->s) ? -1 : 0;
    if (!strcmp(type, "spot"))
        return map_point(l, "position", m) || map_direction(l, "direction", m) ||
                       scale3(l, "intensity", m->s * m->s)
                   ? -1
                   : 0;
    if (!strcmp(type, "quad"))
        return map_point(l, "origin", m) || map_vector(l, "edge_u", m) || map_vector(l, "edge_v", m)
                   ? -1
                   : 0;
    if (!strcmp(type, "directional"))
        return map_direction(l, "direction", m);
    if (!strcmp(type, "environment"))
        return 0; /* uniform: the same from every direction */
    return fail("unknown light type \"%s\"", type);
}

/* Whether the medium's own parameters can take the map: every density is written in world
 * coordinates, so a translation and a uniform scale map onto them; a rotation can be taken
 * only by isotropic or linear fields and only without (axis-aligned) bounds. */
static bool medium_direct(const cJSON *med, const sim_t *m)
{
    if (field(med, "transform"))
        return false;
    const cJSON *d = field(med, "density");
    const char *type = d ? type_of(d) : "constant";
    if (!strcmp(type, "noise") || !strcmp(type, "grid"))
        return false;
    if (!sim_has_rotation(m))
        return true;
    if (field(med, "bounds"))
        return false;
    return !strcmp(type, "constant") || !strcmp(type, "blobs") || !strcmp(type, "linear");
}

/* density_new(x) = density(M^-1 x) for the densities medium_direct accepts. */
static int map_density_direct(cJSON *d, const sim_t *m)
{
    const char *type = type_of(d);
    if (!strcmp(type, "constant"))
        return 0;
    if (!strcmp(type, "height_exp")) {
        /* base e^(-f ((y - t_y)/s - y0)) = base e^(-(f/s) (y - (s y0 + t_y))), no rotation */
        double f = 0, y0 = 0;
        if (get_num(d, "falloff", 1, &f) || get_num(d, "y0", 0, &y0))
            return -1;
        set_num(d, "falloff", f / m->s);
        set_num(d, "y0", m->s * y0 + m->t[1]);
        return 0;
    }
    if (!strcmp(type, "linear")) {
        /* offset + g . (R^T (x - t) / s) = (offset - g' . t) + g' . x with g' = R g / s */
        double off = 0, g[3];
        if (get_num(d, "offset", 0, &off) || get3(d, "gradient", g))
            return -1;
        mat_apply(m->r, g, g);
        for (int i = 0; i < 3; i++)
            g[i] /= m->s;
        set_num(d, "offset", off - (g[0] * m->t[0] + g[1] * m->t[1] + g[2] * m->t[2]));
        set3(d, "gradient", g);
        return 0;
    }
    if (!strcmp(type, "blobs")) {
        cJSON *blobs = field(d, "blobs"), *b;
        if (!cJSON_IsArray(blobs))
            return fail("density.blobs: not an array");
        cJSON_ArrayForEach(b, blobs)
        {
            if (map_point(b, "center", m) || scale_num(b, "radius", m->s))
                return -1;
        }
        return 0;
    }
    return fail("density type \"%s\" cannot be mapped directly", type);
}

static int map_medium(cJSON *med, const sim_t *m)
{
    if (!cJSON_IsObject(med))
        return fail("not an object");
    /* Optical depth is sigma times length: lengths x s, so sigma x 1/s. */
    if ((field(med, "sigma_a") && scale3(med, "sigma_a", 1.0 / m->s)) ||
        (field(med, "sigma_s") && scale3(med, "sigma_s", 1.0 / m->s)))
        return -1;
    if (!medium_direct(med, m))
        return compose_transform(med, m);
    cJSON *b = field(med, "bounds");
    if (b && (map_point(b, "min", m) || map_point(b, "max", m)))
        return -1;
    cJSON *d = field(med, "density");
    return d ? map_density_direct(d, m) : 0;
}

#define FOR_EACH_IN(root, key, fn, m)                                                              \
    do {                                                                                           \
        cJSON *arr_ = field(root, key), *it_;                                                      \
        int i_ = 0;                                                                                \
        cJSON_ArrayForEach(it_, arr_)                                                              \
        {                                                                                          \
            snprintf(where, sizeof where, "%s[%d]", key, i_++);                                    \
            if (fn(it_, m))                                                                        \
                return -1;                                                                         \
        }                                                                                          \
    } while (0)

static int map_scene(cJSON *root, const sim_t *m)
{
    snprintf(where, sizeof where, "camera");
    if (map_camera(field(root, "camera"), m))
        return -1;
    FOR_EACH_IN(root, "shapes", map_shape, m);
    FOR_EACH_IN(root, "lights", map_light, m);
    FOR_EACH_IN(root, "media", map_medium, m);
    if (m->s != 1.0) {
        snprintf(where, sizeof where, "integrator");
        cJSON *in = field(root, "integrator");
        if (!in)
            cJSON_AddItemToObject(root, "integrator", in = cJSON_CreateObject());
        double step = 0;
        if (get_num(in, "step", 0.05, &step))
            return -1;
        set_num(in, "step", step * m->s);
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * Command line.
 */

static cJSON *read_json(FILE *f, const char *name)
{
    size_t cap = 1 << 16, len = 0, n;
    char *text = malloc(cap);
    while (text && (n = fread(text + len, 1, cap - len - 1, f)) > 0) {
        len += n;
        if (cap - len < 2) {
            char *grown = realloc(text, cap * 2);
            if (!grown) {
                free(text);
                text = NULL;
                break;
            }
            text = grown;
            cap *= 2;
        }
    }
    if (!text) {
        fprintf(stderr, "scenetool: out of memory reading %s\n", name);
        return NULL;
    }
    text[len] = 0;
    cJSON *doc = cJSON_Parse(text);
    free(text);
    if (!doc)
        fprintf(stderr, "scenetool: %s is not JSON\n", name);
    return doc;
}

static bool parse_vec(const char *s, double v[3])
{
    char *end;
    for (int i = 0; i < 3; i++) {
        v[i] = strtod(s, &end);
        if (end == s || !isfinite(v[i]))
            return false;
        if (i < 2 && *end != ',')
            return false;
        s = end + 1;
    }
    return *end == 0;
}

static bool parse_double(const char *s, double *v)
{
    char *end;
    *v = strtod(s, &end);
    return end != s && !*end && isfinite(*v);
}

static int usage(void)
{
    fprintf(
        stderr,
        "usage: scenetool transform [--translate X,Y,Z] [--rotate-deg AX,AY,AZ] [--scale S]\n"
        "                           [--inverse] [--seed N] [--width W --height H] [--drop-media]\n"
        "                           <IN >OUT\n"
        "       scenetool diff A.json B.json [--tol T]\n"
        "       scenetool quad-irradiance P N O U V\n"
        "       scenetool sphere-irradiance P N C R\n"
        "       scenetool selftest\n");
    return 2;
}

static int cmd_transform(int argc, char **argv)
{
    double t[3] = {0, 0, 0}, deg[3] = {0, 0, 0}, s = 1, seed = -1, w = -1, h = -1;
    bool inverse = false, drop_media = false;
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        bool ok = v != NULL;
        if (!strcmp(a, "--inverse")) {
            inverse = true;
            continue;
        } else if (!strcmp(a, "--drop-media")) {
            drop_media = true;
            continue;
        } else if (!strcmp(a, "--translate")) {
            ok = ok && parse_vec(v, t);
        } else if (!strcmp(a, "--rotate-deg")) {
            ok = ok && parse_vec(v, deg);
        } else if (!strcmp(a, "--scale")) {
            ok = ok && parse_double(v, &s) && s > 0;
        } else if (!strcmp(a, "--seed")) {
            ok = ok && parse_double(v, &seed) && seed >= 0 && seed == floor(seed);
        } else if (!strcmp(a, "--width")) {
            ok = ok && parse_double(v, &w) && w >= 1 && w == floor(w);
        } else if (!strcmp(a, "--height")) {
            ok = ok && parse_double(v, &h) && h >= 1 && h == floor(h);
        } else {
            fprintf(stderr, "scenetool: unknown option %s\n", a);
            return usage();
        }
        if (!ok) {
            fprintf(stderr, "scenetool: %s needs a valid value\n", a);
            return usage();
        }
        i++;
    }
    sim_t m = {.s = s, .t = {t[0], t[1], t[2]}};
    euler_to_mat(deg, m.r);
    if (inverse)
        m = sim_inverse(&m);

    cJSON *root = read_json(stdin, "stdin");
    if (!root)
        return 1;
    int rc = 1;
    if (!cJSON_IsObject(root)) {
        fprintf(stderr, "scenetool: the scene is not a JSON object\n");
        goto done;
    }
    /* The identity leaves the geometry as written (no identity transform on a medium), so
     * that "transform --seed N" alone only changes the film. */
    if (drop_media)
        cJSON_DeleteItemFromObjectCaseSensitive(root, "media");
    bool identity = m.s == 1 && !sim_has_rotation(&m) && !m.t[0] && !m.t[1] && !m.t[2];
    if (!identity && map_scene(root, &m))
        goto done;
    if (seed >= 0 || w > 0 || h > 0) {
        cJSON *film = field(root, "film");
        if (!film)
            cJSON_AddItemToObject(root, "film", film = cJSON_CreateObject());
        if (seed >= 0)
            set_num(film, "seed", seed);
        if (w > 0)
            set_num(film, "width", w);
        if (h > 0)
            set_num(film, "height", h);
    }
    char *text = cJSON_Print(root);
    if (text) {
        printf("%s\n", text);
        rc = 0;
    }
    free(text);
done:
    cJSON_Delete(root);
    return rc;
}

/* --- diff --- */

/* Fills obj[key] = value when absent (value is consumed). */
static void fill(cJSON *obj, const char *key, cJSON *value)
{
    if (cJSON_IsObject(obj) && !field(obj, key))
        cJSON_AddItemToObject(obj, key, value);
    else
        cJSON_Delete(value);
}

/* A transform in a comparable form: scale as three numbers, the rotation as its matrix. */
static int normalize_transform(cJSON *owner)
{
    xform_t x;
    if (xform_read(field(owner, "transform"), &x))
        return -1;
    cJSON *o = cJSON_CreateObject();
    cJSON_AddItemToObject(o, "scale", array3(x.scale));
    cJSON *rm = cJSON_CreateArray();
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            cJSON_AddItemToArray(rm, cJSON_CreateNumber(x.rot[i][j]));
    cJSON_AddItemToObject(o, "rotation_matrix", rm);
    cJSON_AddItemToObject(o, "translate", array3(x.t));
    if (field(owner, "transform"))
        cJSON_ReplaceItemInObjectCaseSensitive(owner, "transform", o);
    else
        cJSON_AddItemToObject(owner, "transform", o);
    return 0;
}

static int normalize(cJSON *root)
{
    const double up[3] = {0, 1, 0};
    fill(field(root, "camera"), "up", array3(up));
    fill(root, "integrator", cJSON_CreateObject());
    fill(field(root, "integrator"), "step", cJSON_CreateNumber(0.05));
    cJSON *it;
    cJSON_ArrayForEach(it, field(root, "shapes"))
    {
        if (!strcmp(type_of(it), "mesh") && normalize_transform(it))
            return -1;
    }
    cJSON_ArrayForEach(it, field(root, "media"))
    {
        if (normalize_transform(it))
            return -1;
    }
    return 0;
}

static int n_diffs;

static void diff_at(const cJSON *a, const cJSON *b, const char *path, double tol)
{
    if (n_diffs > 20)
        return;
    if (cJSON_IsNumber(a) && cJSON_IsNumber(b)) {
        double x = a->valuedouble, y = b->valuedouble;
        if (fabs(x - y) > tol * fmax(1.0, fmax(fabs(x), fabs(y))))
            printf("%s: %.17g vs %.17g\n", path, x, y), n_diffs++;
        return;
    }
    if ((a->type & 0xff) != (b->type & 0xff)) {
        printf("%s: different types\n", path), n_diffs++;
        return;
    }
    char sub[512];
    if (cJSON_IsArray(a)) {
        int n = cJSON_GetArraySize(a);
        if (n != cJSON_GetArraySize(b)) {
            printf("%s: %d vs %d elements\n", path, n, cJSON_GetArraySize(b)), n_diffs++;
            return;
        }
        for (int i = 0; i < n; i++) {
            snprintf(sub, sizeof sub, "%s[%d]", path, i);
            diff_at(cJSON_GetArrayItem(a, i), cJSON_GetArrayItem(b, i), sub, tol);
        }
    } else if (cJSON_IsObject(a)) {
        const cJSON *k;
        cJSON_ArrayForEach(k, a)
        {
            snprintf(sub, sizeof sub, "%s.%s", path, k->string);
            const cJSON *o = field(b, k->string);
            if (!o)
                printf("%s: only in the first\n", sub), n_diffs++;
            else
                diff_at(k, o, sub, tol);
        }
        cJSON_ArrayForEach(k, b)
        {
            if (!field(a, k->string))
                printf("%s.%s: only in the second\n", path, k->string), n_diffs++;
        }
    } else if (cJSON_IsString(a) && strcmp(a->valuestring, b->valuestring)) {
        printf("%s: \"%s\" vs \"%s\"\n", path, a->valuestring, b->valuestring), n_diffs++;
    }
}

static int cmd_diff(int argc, char **argv)
{
    double tol = 1e-9;
    if (argc == 6 && !strcmp(argv[4], "--tol")) {
        if (!parse_double(argv[5], &tol) || tol < 0)
            return usage();
    } else if (argc != 4) {
        return usage();
    }
    cJSON *doc[2] = {NULL, NULL};
    int rc = 1;
    for (int k = 0; k < 2; k++) {
        FILE *f = fopen(argv[2 + k], "rb");
        if (!f) {
            fprintf(stderr, "scenetool: cannot open %s\n", argv[2 + k]);
            goto done;
        }
        doc[k] = read_json(f, argv[2 + k]);
        fclose(f);
        snprintf(where, sizeof where, "%s", argv[2 + k]);
        if (!doc[k] || normalize(doc[k]))
            goto done;
    }
    n_diffs = 0;
    diff_at(doc[0], doc[1], "scene", tol);
    if (n_diffs)
        fprintf(stderr, "scenetool: %s and %s differ (%d shown)\n", argv[2], argv[3], n_diffs);
    rc = n_diffs ? 1 : 0;
done:
    cJSON_Delete(doc[0]);
    cJSON_Delete(doc[1]);
    return rc;
}

/* --- analytic irradiance --- */

static void cross(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static double norm(const double a[3])
{
    return sqrt(dot(a, a));
}

/* Lambert's formula for a convex polygon light of unit radiance (e.g. Arvo 1995, eq. 1):
 * E = 1/2 sum_i theta_i (n . g_i), theta_i the angle edge i subtends at p and g_i the unit
 * normal of the plane through p and edge i. With the vertices taken in the order o, o+u,
 * o+u+v, o+v, the winding is counter-clockwise about u x v, i.e. clockwise as seen from the
 * emitting side, where p is; so g_i = normalize(v_{i+1} x v_i) points into the light's solid
 * angle and E > 0 for a surface facing it. Valid when the light is wholly above p's horizon. */
static double quad_irradiance(const double p[3], const double n_in[3], const double o[3],
                              const double u[3], const double v[3])
{
    double n[3] = {n_in[0], n_in[1], n_in[2]}, nl[3], po[3];
    double ln = norm(n);
    for (int i = 0; i < 3; i++)
        n[i] /= ln, po[i] = p[i] - o[i];
    cross(u, v, nl);
    if (dot(po, nl) <= 0)
        return 0; /* behind the emitting side */
    double vert[4][3];
    for (int i = 0; i < 3; i++) {
        vert[0][i] = o[i] - p[i];
        vert[1][i] = o[i] + u[i] - p[i];
        vert[2][i] = o[i] + u[i] + v[i] - p[i];
        vert[3][i] = o[i] + v[i] - p[i];
    }
    double sum = 0;
    for (int k = 0; k < 4; k++) {
        const double *a = vert[k], *b = vert[(k + 1) % 4];
        double g[3];
        cross(b, a, g);
        double theta = atan2(norm(g), dot(a, b));
        double gl = norm(g);
        if (gl > 0)
            sum += theta * dot(n, g) / gl;
    }
    return 0.5 * sum;
}

static int cmd_irradiance(int argc, char **argv, bool quad)
{
    double p[3], n[3], a[3], b[3], c[3], r = 0;
    bool ok = argc == (quad ? 7 : 6) && parse_vec(argv[2], p) && parse_vec(argv[3], n) &&
              parse_vec(argv[4], a);
    if (ok && quad)
        ok = parse_vec(argv[5], b) && parse_vec(argv[6], c);
    else if (ok)
        ok = parse_double(argv[5], &r) && r > 0;
    if (!ok || !(norm(n) > 0))
        return usage();
    if (quad) {
        printf("%.9g\n", quad_irradiance(p, n, a, b, c));
        return 0;
    }
    double d[3] = {a[0] - p[0], a[1] - p[1], a[2] - p[2]};
    double dist = norm(d), cos_t = dot(d, n) / (dist * norm(n));
    /* The sphere must be wholly above the horizon: its angular radius below the elevation. */
    if (!(dist > r) || asin(r / dist) > M_PI / 2 - acos(fmin(1.0, fmax(-1.0, cos_t)))) {
        fprintf(stderr, "scenetool: the sphere is not wholly above the point's horizon\n");
        return 1;
    }
    printf("%.9g\n", M_PI * (r / dist) * (r / dist) * cos_t);
    return 0;
}

/* --- self-test --- */

static uint64_t rng_state = 0x9e3779b97f4a7c15u;

static double uniform(double lo, double hi)
{
    rng_state ^= rng_state << 13, rng_state ^= rng_state >> 7, rng_state ^= rng_state << 17;
    return lo + (hi - lo) * (double)(rng_state >> 11) / 9007199254740992.0;
}

static double mat_dist(const double a[3][3], const double b[3][3])
{
    double d = 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            d = fmax(d, fabs(a[i][j] - b[i][j]));
    return d;
}

static double angle_dist(double a, double b)
{
    double d = fmod(fabs(a - b), 360.0);
    return fmin(d, 360.0 - d);
}

static int cmd_selftest(void)
{
    int bad = 0;
    /* Angles away from gimbal lock come back as they were (modulo 360); at b = +-90 the
     * matrix does. */
    const double fixed[][3] = {{0, 0, 0},     {37, -61, 113}, {0, 25, 0},    {179, 89, -179},
                               {10, 90, 20},  {-30, -90, 45}, {90, 0, 0},    {0, 0, -90},
                               {180, 0, 180}, {45, 45, 45},   {-179.5, 1, 2}};
    for (int k = 0; k < 1000 + (int)(sizeof fixed / sizeof fixed[0]); k++) {
        double deg[3], back[3], m[3][3], m2[3][3];
        if (k < (int)(sizeof fixed / sizeof fixed[0]))
            memcpy(deg, fixed[k], sizeof deg);
        else
            deg[0] = uniform(-180, 180), deg[1] = uniform(-89.9, 89.9), deg[2] = uniform(-180, 180);
        euler_to_mat(deg, m);
        mat_to_euler(m, back);
        euler_to_mat(back, m2);
        bool lock = fabs(fabs(deg[1]) - 90) < 1e-9;
        double e = mat_dist(m, m2);
        double ea = lock ? 0
                         : fmax(angle_dist(deg[0], back[0]),
                                fmax(angle_dist(deg[1], back[1]), angle_dist(deg[2], back[2])));
        if (e > 1e-12 || ea > 1e-9) {
            printf("euler (%g, %g, %g) -> (%.17g, %.17g, %.17g): matrix off by %g, angles by %g\n",
                   deg[0], deg[1], deg[2], back[0], back[1], back[2], e, ea);
            bad++;
        }
    }
    /* A similarity after its inverse is the identity, on points far from the origin too. */
    for (int k = 0; k < 1000; k++) {
        double deg[3] = {uniform(-180, 180), uniform(-90, 90), uniform(-180, 180)};
        sim_t m = {.s = exp(uniform(-6, 6)),
                   .t = {uniform(-1e5, 1e5), uniform(-1e5, 1e5), uniform(-1e5, 1e5)}};
        euler_to_mat(deg, m.r);
        sim_t inv = sim_inverse(&m);
        double p[3] = {uniform(-1e3, 1e3), uniform(-1e3, 1e3), uniform(-1e3, 1e3)}, q[3];
        sim_point(&m, p, q);
        sim_point(&inv, q, q);
        double scale = fmax(1.0, fmax(norm(p), norm(m.t) / m.s));
        double e = fmax(fabs(q[0] - p[0]), fmax(fabs(q[1] - p[1]), fabs(q[2] - p[2]))) / scale;
        if (e > 1e-12) {
            printf("similarity %d: inverse off by %g (relative)\n", k, e);
            bad++;
        }
        /* Composing a transform with m and then with m^-1 gives it back. */
        xform_t x = {.scale = {2, 3, 4}, .t = {1, -2, 3}};
        double d0[3] = {uniform(-180, 180), uniform(-89, 89), uniform(-180, 180)};
        euler_to_mat(d0, x.rot);
        xform_t y = x;
        xform_compose(&m, &y);
        xform_compose(&inv, &y);
        double et = fmax(mat_dist(x.rot, y.rot), fabs(y.scale[2] - 4) / 4);
        for (int i = 0; i < 3; i++)
            et = fmax(et, fabs(y.t[i] - x.t[i]) / scale);
        if (et > 1e-9) {
            printf("transform compose %d: off by %g\n", k, et);
            bad++;
        }
    }
    /* Lambert's formula against the closed form for a small square far away: E ~ A cos / d^2,
     * and against a disk-like limit: a huge square right above gives E -> pi. */
    {
        const double p[3] = {0, 0, 0}, n[3] = {0, 1, 0};
        const double o[3] = {-0.005, 10, -0.005}, u[3] = {0.01, 0, 0}, v[3] = {0, 0, 0.01};
        double e_small = quad_irradiance(p, n, o, u, v), want = 1e-4 / 100;
        const double O[3] = {-1e4, 1, -1e4}, U[3] = {2e4, 0, 0}, V[3] = {0, 0, 2e4};
        double e_big = quad_irradiance(p, n, O, U, V);
        double e_back = quad_irradiance(p, n, o, v, u); /* emits upwards, away from p */
        if (fabs(e_small / want - 1) > 1e-6 || fabs(e_big / M_PI - 1) > 1e-3 || e_back != 0) {
            printf("quad irradiance: small %.9g (want %.9g), big %.9g (want pi), back %g\n",
                   e_small, want, e_big, e_back);
            bad++;
        }
    }
    printf("selftest: %d failures\n", bad);
    return bad ? 1 : 0;
}

int main(int argc, char **argv)
{
    if (argc >= 2 && !strcmp(argv[1], "transform"))
        return cmd_transform(argc, argv);
    if (argc >= 2 && !strcmp(argv[1], "diff"))
        return cmd_diff(argc, argv);
    if (argc >= 2 && !strcmp(argv[1], "quad-irradiance"))
        return cmd_irradiance(argc, argv, true);
    if (argc >= 2 && !strcmp(argv[1], "sphere-irradiance"))
        return cmd_irradiance(argc, argv, false);
    if (argc == 2 && !strcmp(argv[1], "selftest"))
        return cmd_selftest();
    return usage();
}
