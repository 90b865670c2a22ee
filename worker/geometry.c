/*
 * Embree scene construction and ray queries (see geometry.h).
 *
 * Shapes are grouped by kind so that large scenes do not become thousands of Embree
 * geometries: all spheres form one SPHERE_POINT geometry, all quads (shapes and quad lights)
 * one QUAD geometry, each mesh one TRIANGLE geometry. Per-primitive tables map a hit back to
 * its material and light. Embree works in float on the scene rebased on the camera's eye; hit
 * points are recomputed in double from the ray and projected back onto the surface (the exact
 * sphere, the quad's plane, the plane of the float triangle), which keeps secondary rays from
 * starting inside the surface they left (see geometry.h on precision).
 */
#include "worker/geometry.h"

#include <embree3/rtcore.h>
#include <float.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "workmeter.h"

enum { KIND_SPHERES, KIND_QUADS, KIND_MESH };

typedef struct geom_info {
    int kind;
    int material;           /* meshes: the shape's material */
    int *prim_material;     /* spheres, quads */
    int *prim_light;        /* quads */
    int *prim_shape;        /* spheres, quads: scene shape index or -1 */
    int shape;              /* meshes: scene shape index */
    double *spheres;        /* spheres: cx, cy, cz, r per primitive */
    xs_v3 *quad_normal;     /* quads: unit normal edge_u x edge_v */
    xs_v3 *quad_origin;     /* quads: a corner, world space, for putting hits back on the plane */
    xs_mesh_t mesh;         /* meshes */
    xs_v3 mesh_lo, mesh_hi; /* meshes: world bounds of the vertices */
} geom_info_t;

struct xs_geom {
    RTCDevice device;
    RTCScene scene;
    geom_info_t *info;
    unsigned n_info;
    xs_v3 lo, hi;
    xs_v3 base; /* the camera's eye: Embree's coordinates are world minus base */
    double eps_abs;
    size_t n_triangles, n_degenerate;
    _Atomic uint64_t bad_rays;
    char embree_error[256];
    char warning[320]; /* the first shape single precision cannot hold, or empty */
};

static void embree_error_cb(void *user, enum RTCError code, const char *str)
{
    xs_geom_t *g = user;
    if (g && !g->embree_error[0])
        snprintf(g->embree_error, sizeof g->embree_error, "Embree error %d: %s", (int)code,
                 str ? str : "");
}

static void grow_bounds(xs_geom_t *g, xs_v3 lo, xs_v3 hi)
{
    g->lo = xs_v3_min(g->lo, lo);
    g->hi = xs_v3_max(g->hi, hi);
}

static int add_info(xs_geom_t *g, unsigned id, geom_info_t **out)
{
    if (id >= g->n_info) {
        unsigned n = id + 1;
        geom_info_t *p = realloc(g->info, n * sizeof *p);
        if (!p)
            return XS_ENOMEM;
        memset(p + g->n_info, 0, (n - g->n_info) * sizeof *p);
        g->info = p;
        g->n_info = n;
    }
    *out = &g->info[id];
    return 0;
}

static int check_embree(xs_geom_t *g, xs_error_t *err, const char *what)
{
    enum RTCError e = rtcGetDeviceError(g->device);
    if (e == RTC_ERROR_NONE && !g->embree_error[0])
        return 0;
    return xs_error_set(err, XS_EEMBREE, NULL, "%s: %s", what,
                        g->embree_error[0] ? g->embree_error : "unknown Embree error");
}

static int build_spheres(xs_geom_t *g, const xs_scene_t *s, xs_error_t *err)
{
    size_t n = 0;
    for (size_t i = 0; i < s->n_shapes; i++)
        n += s->shapes[i].type == XS_SHAPE_SPHERE;
    if (!n)
        return 0;
    RTCGeometry geo = rtcNewGeometry(g->device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
    float *v = rtcSetNewGeometryBuffer(geo, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4,
                                       4 * sizeof(float), n);
    if (!v) {
        rtcReleaseGeometry(geo);
        return check_embree(g, err, "allocating spheres");
    }
    unsigned id = rtcAttachGeometry(g->scene, geo);
    rtcReleaseGeometry(geo);
    geom_info_t *info;
    int rc = add_info(g, id, &info);
    if (rc)
        return xs_error_set(err, rc, NULL, "out of memory");
    info->kind = KIND_SPHERES;
    info->prim_material = malloc(n * sizeof(int));
    info->prim_shape = malloc(n * sizeof(int));
    info->spheres = malloc(n * 4 * sizeof(double));
    if (!info->prim_material || !info->prim_shape || !info->spheres)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for %zu spheres", n);
    size_t k = 0;
    for (size_t i = 0; i < s->n_shapes; i++) {
        const xs_shape_t *sh = &s->shapes[i];
        if (sh->type != XS_SHAPE_SPHERE)
            continue;
        v[4 * k + 0] = (float)(sh->center.x - g->base.x);
        v[4 * k + 1] = (float)(sh->center.y - g->base.y);
        v[4 * k + 2] = (float)(sh->center.z - g->base.z);
        v[4 * k + 3] = (float)sh->radius;
        info->spheres[4 * k + 0] = sh->center.x;
        info->spheres[4 * k + 1] = sh->center.y;
        info->spheres[4 * k + 2] = sh->center.z;
        info->spheres[4 * k + 3] = sh->radius;
        info->prim_material[k] = sh->material;
        info->prim_shape[k] = (int)i;
        xs_v3 r = xs_v3_splat(sh->radius);
        grow_bounds(g, xs_v3_sub(sh->center, r), xs_v3_add(sh->center, r));
        k++;
    }
    rtcCommitGeometry(geo);
    return check_embree(g, err, "building spheres");
}

static int build_quads(xs_geom_t *g, const xs_scene_t *s, xs_error_t *err)
{
    size_t n = 0;
    for (size_t i = 0; i < s->n_shapes; i++)
        n += s->shapes[i].type == XS_SHAPE_QUAD;
    for (size_t i = 0; i < s->n_lights; i++)
        n += s->lights[i].type == XS_LIGHT_QUAD;
    if (!n)
        return 0;
    RTCGeometry geo = rtcNewGeometry(g->device, RTC_GEOMETRY_TYPE_QUAD);
    float *v = rtcSetNewGeometryBuffer(geo, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                       3 * sizeof(float), 4 * n);
    unsigned *idx = rtcSetNewGeometryBuffer(geo, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4,
                                            4 * sizeof(unsigned), n);
    if (!v || !idx) {
        rtcReleaseGeometry(geo);
        return check_embree(g, err, "allocating quads");
    }
    unsigned id = rtcAttachGeometry(g->scene, geo);
    rtcReleaseGeometry(geo);
    geom_info_t *info;
    int rc = add_info(g, id, &info);
    if (rc)
        return xs_error_set(err, rc, NULL, "out of memory");
    info->kind = KIND_QUADS;
    info->prim_material = malloc(n * sizeof(int));
    info->prim_light = malloc(n * sizeof(int));
    info->prim_shape = malloc(n * sizeof(int));
    info->quad_normal = malloc(n * sizeof(xs_v3));
    info->quad_origin = malloc(n * sizeof(xs_v3));
    if (!info->prim_material || !info->prim_light || !info->prim_shape || !info->quad_normal ||
        !info->quad_origin)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory for %zu quads", n);
    size_t k = 0;
    for (size_t pass = 0; pass < 2; pass++) {
        size_t count = pass == 0 ? s->n_shapes : s->n_lights;
        for (size_t i = 0; i < count; i++) {
            xs_v3 o, eu, ev;
            int mat = -1, light = -1, shape = -1;
            if (pass == 0) {
                const xs_shape_t *sh = &s->shapes[i];
                if (sh->type != XS_SHAPE_QUAD)
                    continue;
                o = sh->origin, eu = sh->edge_u, ev = sh->edge_v, mat = sh->material;
                shape = (int)i;
            } else {
                const xs_light_t *l = &s->lights[i];
                if (l->type != XS_LIGHT_QUAD)
                    continue;
                o = l->origin, eu = l->edge_u, ev = l->edge_v, light = (int)i;
            }
            xs_v3 c[4] = {o, xs_v3_add(o, eu), xs_v3_add(xs_v3_add(o, eu), ev), xs_v3_add(o, ev)};
            for (int j = 0; j < 4; j++) {
                v[3 * (4 * k + j) + 0] = (float)(c[j].x - g->base.x);
                v[3 * (4 * k + j) + 1] = (float)(c[j].y - g->base.y);
                v[3 * (4 * k + j) + 2] = (float)(c[j].z - g->base.z);
                idx[4 * k + j] = (unsigned)(4 * k + j);
                grow_bounds(g, c[j], c[j]);
            }
            info->prim_material[k] = mat;
            info->prim_light[k] = light;
            info->prim_shape[k] = shape;
            info->quad_normal[k] = xs_v3_norm(xs_v3_cross(eu, ev));
            info->quad_origin[k] = o;
            k++;
        }
    }
    rtcCommitGeometry(geo);
    return check_embree(g, err, "building quads");
}

static int build_mesh(xs_geom_t *g, const xs_shape_t *sh, size_t shape_index, xs_error_t *err)
{
    char field[64];
    snprintf(field, sizeof field, "shapes[%zu].file", shape_index);
    xs_mesh_t mesh;
    int rc = xs_mesh_load(sh->file, &sh->transform, g->base, field, &mesh, err);
    if (rc)
        return rc;
    RTCGeometry geo = rtcNewGeometry(g->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    /* Embree reads vertex buffers with 16-byte loads: the shared buffer needs one float of
     * padding past the end, so copy into an Embree-owned buffer instead of sharing. */
    float *v = rtcSetNewGeometryBuffer(geo, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                       3 * sizeof(float), mesh.n_vertices);
    unsigned *idx = rtcSetNewGeometryBuffer(geo, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                            3 * sizeof(unsigned), mesh.n_triangles);
    if (!v || !idx) {
        rtcReleaseGeometry(geo);
        xs_mesh_close(&mesh);
        return check_embree(g, err, "allocating a mesh");
    }
    memcpy(v, mesh.positions, mesh.n_vertices * 3 * sizeof(float));
    memcpy(idx, mesh.indices, mesh.n_triangles * 3 * sizeof(unsigned));
    xs_v3 mlo = xs_v3_splat(INFINITY), mhi = xs_v3_splat(-INFINITY);
    for (size_t i = 0; i < mesh.n_vertices; i++) {
        xs_v3 p = {mesh.positions[3 * i] + g->base.x, mesh.positions[3 * i + 1] + g->base.y,
                   mesh.positions[3 * i + 2] + g->base.z};
        grow_bounds(g, p, p);
        mlo = xs_v3_min(mlo, p);
        mhi = xs_v3_max(mhi, p);
    }
    rtcCommitGeometry(geo);
    unsigned id = rtcAttachGeometry(g->scene, geo);
    rtcReleaseGeometry(geo);
    geom_info_t *info;
    rc = add_info(g, id, &info);
    if (rc) {
        xs_mesh_close(&mesh);
        return xs_error_set(err, rc, NULL, "out of memory");
    }
    info->kind = KIND_MESH;
    info->material = sh->material;
    info->shape = (int)shape_index;
    info->mesh = mesh;
    info->mesh_lo = mlo;
    info->mesh_hi = mhi;
    g->n_triangles += mesh.n_triangles;
    g->n_degenerate += mesh.n_degenerate;
    return check_embree(g, err, "building a mesh");
}

/* Warns (once, for the first shape) when the error bound at a shape's farthest point from the
 * camera is over 10% of the shape's size: there single precision cannot hold the shape, and
 * its image would be wrong (offset rays skipping it, leaks, a blocky silhouette). The bound
 * carries a tenfold margin over the float error itself, so below 10% the shape is resolved
 * to better than 1% and renders as it does near the camera. */
static void precision_case(xs_geom_t *g, const char *what, size_t i, const char *kind, xs_v3 far,
                           double size)
{
    if (g->warning[0] || !(size > 0))
        return;
    double e = xs_geom_error(g, far);
    if (e <= 0.1 * size)
        return;
    snprintf(g->warning, sizeof g->warning,
             "%s[%zu] (%s %.3g across) lies %.3g units from the camera, where single-precision "
             "geometry and ray offsets are only good to %.3g units (%.0f%% of its size): it "
             "will not render correctly; bring the camera and the scene closer together or "
             "make it larger",
             what, i, kind, size, xs_v3_len(xs_v3_sub(far, g->base)), e, 100.0 * e / size);
}

static xs_v3 farther(xs_v3 base, xs_v3 a, xs_v3 b)
{
    return xs_v3_len(xs_v3_sub(a, base)) >= xs_v3_len(xs_v3_sub(b, base)) ? a : b;
}

/* A quad (shape or light): checked at its corner farthest from the camera, for its shorter
 * edge. */
static void precision_quad(xs_geom_t *g, const char *what, size_t i, const char *kind, xs_v3 o,
                           xs_v3 u, xs_v3 v)
{
    xs_v3 far = farther(g->base, farther(g->base, o, xs_v3_add(o, u)),
                        farther(g->base, xs_v3_add(o, v), xs_v3_add(xs_v3_add(o, u), v)));
    precision_case(g, what, i, kind, far, fmin(xs_v3_len(u), xs_v3_len(v)));
}

static void check_precision(xs_geom_t *g, const xs_scene_t *s)
{
    for (size_t i = 0; i < s->n_shapes; i++) {
        const xs_shape_t *sh = &s->shapes[i];
        if (sh->type == XS_SHAPE_SPHERE) {
            xs_v3 dir = xs_v3_sub(sh->center, g->base);
            double len = xs_v3_len(dir);
            xs_v3 far = len > 0 ? xs_v3_madd(sh->center, dir, sh->radius / len) : sh->center;
            precision_case(g, "shapes", i, "a sphere", far, 2 * sh->radius);
        } else if (sh->type == XS_SHAPE_QUAD) {
            precision_quad(g, "shapes", i, "a quad", sh->origin, sh->edge_u, sh->edge_v);
        }
    }
    for (size_t i = 0; i < s->n_lights; i++)
        if (s->lights[i].type == XS_LIGHT_QUAD)
            precision_quad(g, "lights", i, "a quad light", s->lights[i].origin, s->lights[i].edge_u,
                           s->lights[i].edge_v);
    /* Meshes: a typical triangle's size, the bounding box diagonal over sqrt(triangles). */
    for (unsigned k = 0; k < g->n_info; k++) {
        const geom_info_t *info = &g->info[k];
        if (info->kind != KIND_MESH || !info->mesh.n_triangles)
            continue;
        const xs_mesh_t *m = &info->mesh;
        xs_v3 lo = xs_v3_splat(INFINITY), hi = xs_v3_splat(-INFINITY);
        for (size_t i = 0; i < m->n_vertices; i++) {
            xs_v3 p =
                xs_v3_make(m->positions[3 * i], m->positions[3 * i + 1], m->positions[3 * i + 2]);
            lo = xs_v3_min(lo, p);
            hi = xs_v3_max(hi, p);
        }
        xs_v3 reach = {fmax(fabs(lo.x), fabs(hi.x)), fmax(fabs(lo.y), fabs(hi.y)),
                       fmax(fabs(lo.z), fabs(hi.z))};
        xs_v3 far = xs_v3_add(g->base, reach);
        double size = xs_v3_len(xs_v3_sub(hi, lo)) / sqrt((double)m->n_triangles);
        precision_case(g, "shapes", (size_t)info->shape, "a mesh with triangles about", far, size);
    }
}

int xs_geom_new(const xs_scene_t *s, xs_geom_t **out, xs_error_t *err)
{
    *out = NULL;
    xs_geom_t *g = calloc(1, sizeof *g);
    if (!g)
        return xs_error_set(err, XS_ENOMEM, NULL, "out of memory");
    g->lo = xs_v3_splat(INFINITY);
    g->hi = xs_v3_splat(-INFINITY);
    g->base = s->camera.eye;
    g->device = rtcNewDevice(NULL);
    if (!g->device) {
        free(g);
        return xs_error_set(err, XS_EEMBREE, NULL, "cannot create the Embree device (error %d)",
                            (int)rtcGetDeviceError(NULL));
    }
    rtcSetDeviceErrorFunction(g->device, embree_error_cb, g);
    g->scene = rtcNewScene(g->device);
    rtcSetSceneFlags(g->scene, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(g->scene, RTC_BUILD_QUALITY_HIGH);

    int rc = build_spheres(g, s, err);
    if (!rc)
        rc = build_quads(g, s, err);
    for (size_t i = 0; !rc && i < s->n_shapes; i++)
        if (s->shapes[i].type == XS_SHAPE_MESH)
            rc = build_mesh(g, &s->shapes[i], i, err);
    if (!rc) {
        rtcCommitScene(g->scene);
        rc = check_embree(g, err, "committing the scene");
    }
    if (rc) {
        xs_geom_free(g);
        return rc;
    }
    double diag = g->lo.x <= g->hi.x ? xs_v3_len(xs_v3_sub(g->hi, g->lo)) : 1.0;
    g->eps_abs = 1e-7 * (diag > 0 ? diag : 1.0);
    check_precision(g, s);
    *out = g;
    return 0;
}

void xs_geom_free(xs_geom_t *g)
{
    if (!g)
        return;
    for (unsigned i = 0; i < g->n_info; i++) {
        free(g->info[i].prim_material);
        free(g->info[i].prim_light);
        free(g->info[i].prim_shape);
        free(g->info[i].spheres);
        free(g->info[i].quad_normal);
        free(g->info[i].quad_origin);
        xs_mesh_close(&g->info[i].mesh);
    }
    free(g->info);
    if (g->scene)
        rtcReleaseScene(g->scene);
    if (g->device)
        rtcReleaseDevice(g->device);
    free(g);
}

/* p moved along the unit normal n onto the plane through c. */
static xs_v3 on_plane(xs_v3 p, xs_v3 c, xs_v3 n)
{
    return xs_v3_madd(p, n, -xs_v3_dot(xs_v3_sub(p, c), n));
}

static bool ray_ok(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax)
{
    if (xs_v3_finite(o) && xs_v3_finite(d) && !xs_v3_is_zero(d) && !isnan(tmin) && !isnan(tmax) &&
        tmin < tmax)
        return true;
    if (!(tmin >= tmax)) /* an empty interval is not a bad ray */
        atomic_fetch_add_explicit(&((xs_geom_t *)g)->bad_rays, 1, memory_order_relaxed);
    return false;
}

static void fill_ray(const xs_geom_t *g, struct RTCRay *r, xs_v3 o, xs_v3 d, double tmin,
                     double tmax)
{
    r->org_x = (float)(o.x - g->base.x);
    r->org_y = (float)(o.y - g->base.y);
    r->org_z = (float)(o.z - g->base.z);
    r->dir_x = (float)d.x;
    r->dir_y = (float)d.y;
    r->dir_z = (float)d.z;
    r->tnear = (float)fmax(tmin, 0.0);
    r->tfar = tmax >= FLT_MAX ? INFINITY : (float)tmax;
    r->time = 0;
    r->mask = 0xffffffffu;
    r->id = 0;
    r->flags = 0;
}

bool xs_geom_intersect(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax,
                       xs_hit_t *hit)
{
    if (!ray_ok(g, o, d, tmin, tmax))
        return false;
    xs_work_here()->isect++;
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRayHit rh;
    fill_ray(g, &rh.ray, o, d, tmin, tmax);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(g->scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID)
        return false;

    const geom_info_t *info = &g->info[rh.hit.geomID];
    unsigned prim = rh.hit.primID;
    hit->t = rh.ray.tfar;
    hit->p = xs_v3_madd(o, d, hit->t);
    hit->geom_id = rh.hit.geomID;
    hit->prim_id = prim;
    hit->light = -1;
    switch (info->kind) {
    case KIND_SPHERES: {
        const double *sp = &info->spheres[4 * prim];
        xs_v3 c = {sp[0], sp[1], sp[2]};
        xs_v3 n = xs_v3_norm(xs_v3_sub(hit->p, c));
        hit->ng = hit->ns = n;
        hit->p = xs_v3_madd(c, n, sp[3]);
        hit->material = info->prim_material[prim];
        hit->shape = info->prim_shape[prim];
        break;
    }
    case KIND_QUADS:
        hit->ng = hit->ns = info->quad_normal[prim];
        hit->p = on_plane(hit->p, info->quad_origin[prim], hit->ng);
        hit->material = info->prim_material[prim];
        hit->light = info->prim_light[prim];
        hit->shape = info->prim_shape[prim];
        break;
    default: {
        const xs_mesh_t *m = &info->mesh;
        const uint32_t *tri = &m->indices[3 * prim];
        xs_v3 c[3];
        for (int j = 0; j < 3; j++) {
            const float *pp = &m->positions[3 * tri[j]];
            c[j] = xs_v3_add(g->base, xs_v3_make(pp[0], pp[1], pp[2]));
        }
        /* The normal of the float triangle, in double; Embree's Ng gives the side. */
        xs_v3 ng = xs_v3_norm(xs_v3_cross(xs_v3_sub(c[1], c[0]), xs_v3_sub(c[2], c[0])));
        if (xs_v3_dot(ng, xs_v3_make(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z)) < 0)
            ng = xs_v3_neg(ng);
        if (xs_v3_finite(ng) && !xs_v3_is_zero(ng))
            hit->p = on_plane(hit->p, c[0], ng);
        else
            ng = xs_v3_norm(xs_v3_make(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z));
        hit->ng = ng;
        hit->ns = ng;
        hit->material = info->material;
        hit->shape = info->shape;
        if (m->normals) {
            double u = rh.hit.u, v = rh.hit.v, w = 1.0 - u - v;
            xs_v3 n = {0, 0, 0};
            const double bw[3] = {w, u, v};
            for (int j = 0; j < 3; j++) {
                const float *nn = &m->normals[3 * tri[j]];
                n = xs_v3_madd(n, xs_v3_make(nn[0], nn[1], nn[2]), bw[j]);
            }
            n = xs_v3_norm(n);
            if (xs_v3_finite(n) && !xs_v3_is_zero(n))
                hit->ns = xs_v3_dot(n, ng) < 0 ? xs_v3_neg(n) : n;
        }
        break;
    }
    }
    return true;
}

bool xs_geom_occluded(const xs_geom_t *g, xs_v3 o, xs_v3 d, double tmin, double tmax)
{
    if (!ray_ok(g, o, d, tmin, tmax))
        return false;
    xs_work_here()->occl++;
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay r;
    fill_ray(g, &r, o, d, tmin, tmax);
    rtcOccluded1(g->scene, &ctx, &r);
    return r.tfar == -INFINITY;
}

void xs_geom_bounds(const xs_geom_t *g, xs_v3 *lo, xs_v3 *hi)
{
    *lo = g->lo;
    *hi = g->hi;
}

double xs_geom_error(const xs_geom_t *g, xs_v3 p)
{
    xs_v3 r = xs_v3_sub(p, g->base);
    double mag = fmax(fabs(r.x), fmax(fabs(r.y), fabs(r.z)));
    return XS_GEOM_ERR_REL * mag + g->eps_abs;
}

xs_v3 xs_geom_offset(const xs_geom_t *g, xs_v3 p, xs_v3 n, xs_v3 w)
{
    double eps = xs_geom_error(g, p);
    return xs_v3_madd(p, n, xs_v3_dot(n, w) < 0 ? -eps : eps);
}

bool xs_geom_segment(const xs_geom_t *g, xs_v3 p, xs_v3 np, xs_v3 q, xs_v3 nq, xs_geom_seg_t *seg)
{
    xs_v3 pq = xs_v3_sub(q, p);
    xs_v3 o = xs_v3_is_zero(np) ? p : xs_geom_offset(g, p, np, pq);
    xs_v3 e = xs_v3_is_zero(nq) ? q : xs_geom_offset(g, q, nq, xs_v3_neg(pq));
    xs_v3 d = xs_v3_sub(e, o);
    double len = xs_v3_len(d);
    if (!(len > 0) || !isfinite(len))
        return false;
    seg->o = o;
    seg->d = xs_v3_scale(d, 1.0 / len);
    seg->tmax = len * (1.0 - XS_GEOM_ERR_REL);
    return true;
}

void xs_geom_ray_out(const xs_geom_t *g, xs_v3 p, xs_v3 np, xs_v3 w, xs_geom_seg_t *seg)
{
    seg->o = xs_v3_is_zero(np) ? p : xs_geom_offset(g, p, np, w);
    seg->d = w;
    seg->tmax = INFINITY;
}

const char *xs_geom_warning(const xs_geom_t *g)
{
    return g->warning[0] ? g->warning : NULL;
}

uint64_t xs_geom_bad_rays(const xs_geom_t *g)
{
    return atomic_load_explicit(&((xs_geom_t *)g)->bad_rays, memory_order_relaxed);
}

void xs_geom_stats(const xs_geom_t *g, size_t *n_triangles, size_t *n_degenerate)
{
    *n_triangles = g->n_triangles;
    *n_degenerate = g->n_degenerate;
}

bool xs_geom_mesh_bounds(const xs_geom_t *g, int shape, xs_v3 *lo, xs_v3 *hi)
{
    for (unsigned i = 0; i < g->n_info; i++)
        if (g->info[i].kind == KIND_MESH && g->info[i].shape == shape) {
            /* The float vertices are within their rounding of these; pad by the error bound. */
            xs_v3 e = xs_v3_splat(xs_geom_error(g, g->info[i].mesh_hi) +
                                  xs_geom_error(g, g->info[i].mesh_lo));
            *lo = xs_v3_sub(g->info[i].mesh_lo, e);
            *hi = xs_v3_add(g->info[i].mesh_hi, e);
            return true;
        }
    return false;
}
