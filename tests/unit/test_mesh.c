/*
 * Tests of worker/mesh.c: PLY (ascii and binary little endian) and OBJ files written into a
 * fresh temporary folder at run time, loaded through xs_mesh_load and checked for geometry
 * (vertex positions after a hand-computed transform, total area, winding), degenerate
 * triangles, normals, and for the errors users see: a missing file, garbage, and allocation
 * bombs that must be refused before assimp allocates anything.
 */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "tests/unit/xs_test.h"
#include "worker/mesh.h"
#include "worker/vec.h"

static char tmp_dir[256];

/* Writes bytes to tmp_dir/name; returns the path in a static rotating buffer. */
static const char *write_file(const char *name, const void *data, size_t len)
{
    static char paths[8][512];
    static int next;
    char *path = paths[next++ % 8];
    snprintf(path, 512, "%s/%s", tmp_dir, name);
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(data, 1, len, f) != len || fclose(f) != 0) {
        fprintf(stderr, "cannot write %s: %s\n", path, strerror(errno));
        exit(1);
    }
    return path;
}

static const char *write_text(const char *name, const char *text)
{
    return write_file(name, text, strlen(text));
}

static int load(const char *path, const xs_transform_t *t, xs_mesh_t *m, xs_error_t *err)
{
    memset(err, 0, sizeof *err);
    return xs_mesh_load(path, t, (xs_vec3_t){0, 0, 0}, "shapes[3].file", m, err);
}

static xs_vec3_t vertex(const xs_mesh_t *m, size_t i)
{
    return (xs_vec3_t){m->positions[3 * i], m->positions[3 * i + 1], m->positions[3 * i + 2]};
}

static double total_area(const xs_mesh_t *m)
{
    double a = 0;
    for (size_t t = 0; t < m->n_triangles; t++) {
        xs_vec3_t p0 = vertex(m, m->indices[3 * t]), p1 = vertex(m, m->indices[3 * t + 1]),
                  p2 = vertex(m, m->indices[3 * t + 2]);
        a += 0.5 * xs_v3_len(xs_v3_cross(xs_v3_sub(p1, p0), xs_v3_sub(p2, p0)));
    }
    return a;
}

/* Signed volume by the divergence theorem: positive when a closed mesh winds outward. */
static double signed_volume(const xs_mesh_t *m)
{
    double v = 0;
    for (size_t t = 0; t < m->n_triangles; t++) {
        xs_vec3_t p0 = vertex(m, m->indices[3 * t]), p1 = vertex(m, m->indices[3 * t + 1]),
                  p2 = vertex(m, m->indices[3 * t + 2]);
        v += xs_v3_dot(p0, xs_v3_cross(p1, p2)) / 6.0;
    }
    return v;
}

/* Does some vertex of m lie within 1e-5 of p? */
static int has_vertex(const xs_mesh_t *m, xs_vec3_t p)
{
    for (size_t i = 0; i < m->n_vertices; i++)
        if (xs_v3_len(xs_v3_sub(vertex(m, i), p)) < 1e-5)
            return 1;
    fprintf(stderr, "no vertex at (%g, %g, %g)\n", p.x, p.y, p.z);
    return 0;
}

/* The unit cube [0,1]^3 wound outward: 8 corners, 12 triangles. Corner i has x = i&1,
 * y = (i>>1)&1, z = (i>>2)&1. */
static const int cube_tris[12][3] = {
    {0, 2, 1}, {1, 2, 3}, /* z = 0, normal -z */
    {4, 5, 6}, {5, 7, 6}, /* z = 1, normal +z */
    {0, 1, 4}, {1, 5, 4}, /* y = 0, normal -y */
    {2, 6, 3}, {3, 6, 7}, /* y = 1, normal +y */
    {0, 4, 2}, {2, 4, 6}, /* x = 0, normal -x */
    {1, 3, 5}, {3, 7, 5}, /* x = 1, normal +x */
};

static const char *cube_ascii_ply(void)
{
    static char text[2048];
    int n = snprintf(text, sizeof text,
                     "ply\nformat ascii 1.0\ncomment a unit cube\nelement vertex 8\n"
                     "property float x\nproperty float y\nproperty float z\n"
                     "element face 12\nproperty list uchar int vertex_indices\nend_header\n");
    for (int i = 0; i < 8; i++)
        n += snprintf(text + n, sizeof text - (size_t)n, "%d %d %d\n", i & 1, (i >> 1) & 1,
                      (i >> 2) & 1);
    for (int t = 0; t < 12; t++)
        n += snprintf(text + n, sizeof text - (size_t)n, "3 %d %d %d\n", cube_tris[t][0],
                      cube_tris[t][1], cube_tris[t][2]);
    return write_text("cube_ascii.ply", text);
}

static void put_u32le(unsigned char **p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        *(*p)++ = (unsigned char)(v >> (8 * i));
}

static void put_f32le(unsigned char **p, float f)
{
    uint32_t v;
    memcpy(&v, &f, 4);
    put_u32le(p, v);
}

static const char *cube_binary_ply(void)
{
    static unsigned char buf[2048];
    const char *header = "ply\nformat binary_little_endian 1.0\nelement vertex 8\n"
                         "property float x\nproperty float y\nproperty float z\n"
                         "element face 12\nproperty list uchar int vertex_indices\nend_header\n";
    unsigned char *p = buf;
    memcpy(p, header, strlen(header));
    p += strlen(header);
    for (int i = 0; i < 8; i++) {
        put_f32le(&p, (float)(i & 1));
        put_f32le(&p, (float)((i >> 1) & 1));
        put_f32le(&p, (float)((i >> 2) & 1));
    }
    for (int t = 0; t < 12; t++) {
        *p++ = 3;
        for (int k = 0; k < 3; k++)
            put_u32le(&p, (uint32_t)cube_tris[t][k]);
    }
    return write_file("cube_binary.ply", buf, (size_t)(p - buf));
}

/* scale 2, rotate 90 degrees about y, translate (1, 2, 3) */
static const xs_transform_t xf = {{2, 2, 2}, {0, 90, 0}, {1, 2, 3}};

/* Corners of the unit cube under xf, by hand: scale gives (2x, 2y, 2z); rotating 90 degrees
 * about y maps (x, y, z) to (z, y, -x); then add (1, 2, 3). */
static void check_cube_under_xf(const xs_mesh_t *m)
{
    XS_CHECK_INT(m->n_triangles, 12);
    XS_CHECK_INT(m->n_degenerate, 0);
    XS_CHECK(has_vertex(m, (xs_vec3_t){1, 2, 3})); /* (0,0,0) */
    XS_CHECK(has_vertex(m, (xs_vec3_t){1, 2, 1})); /* (1,0,0) -> (2,0,0) -> (0,0,-2) */
    XS_CHECK(has_vertex(m, (xs_vec3_t){3, 2, 3})); /* (0,0,1) -> (0,0,2) -> (2,0,0) */
    XS_CHECK(has_vertex(m, (xs_vec3_t){1, 4, 3})); /* (0,1,0) -> (0,2,0) */
    XS_CHECK(has_vertex(m, (xs_vec3_t){3, 4, 1})); /* (1,1,1) -> (2,2,2) -> (2,2,-2) */
    XS_CHECK_NEAR(total_area(m), 6 * 4.0, 1e-9);   /* six faces of side 2 */
    XS_CHECK_NEAR(signed_volume(m), 8.0, 1e-9);    /* outward winding kept */
    double lo[3] = {1e9, 1e9, 1e9}, hi[3] = {-1e9, -1e9, -1e9};
    for (size_t i = 0; i < 3 * m->n_vertices; i++) {
        lo[i % 3] = fmin(lo[i % 3], m->positions[i]);
        hi[i % 3] = fmax(hi[i % 3], m->positions[i]);
    }
    XS_CHECK_NEAR(lo[0], 1, 0);
    XS_CHECK_NEAR(hi[0], 3, 0);
    XS_CHECK_NEAR(lo[1], 2, 0);
    XS_CHECK_NEAR(hi[1], 4, 0);
    XS_CHECK_NEAR(lo[2], 1, 0);
    XS_CHECK_NEAR(hi[2], 3, 0);
}

static void test_transform_functions(void)
{
    xs_vec3_t p = xs_transform_point(&xf, (xs_vec3_t){1, 0, 0});
    XS_CHECK_NEAR(p.x, 1, 1e-12);
    XS_CHECK_NEAR(p.y, 2, 1e-12);
    XS_CHECK_NEAR(p.z, 1, 1e-12);
    p = xs_transform_point(&xf, (xs_vec3_t){1, 1, 1});
    XS_CHECK_NEAR(p.x, 3, 1e-12);
    XS_CHECK_NEAR(p.y, 4, 1e-12);
    XS_CHECK_NEAR(p.z, 1, 1e-12);

    /* Order: rotate about x first, then z. (0,1,0) -> x by 90 -> (0,0,1) -> z by 90 stays. */
    xs_transform_t xz = {{1, 1, 1}, {90, 0, 90}, {0, 0, 0}};
    p = xs_transform_point(&xz, (xs_vec3_t){0, 1, 0});
    XS_CHECK_NEAR(p.x, 0, 1e-12);
    XS_CHECK_NEAR(p.y, 0, 1e-12);
    XS_CHECK_NEAR(p.z, 1, 1e-12);
    /* (1,0,0) -> x leaves it -> z by 90 -> (0,1,0) */
    p = xs_transform_point(&xz, (xs_vec3_t){1, 0, 0});
    XS_CHECK_NEAR(p.x, 0, 1e-12);
    XS_CHECK_NEAR(p.y, 1, 1e-12);
    XS_CHECK_NEAR(p.z, 0, 1e-12);

    /* A 30 degree rotation about z against cos/sin directly. */
    xs_transform_t z30 = {{1, 1, 1}, {0, 0, 30}, {0, 0, 0}};
    p = xs_transform_point(&z30, (xs_vec3_t){1, 0, 0});
    XS_CHECK_NEAR(p.x, cos(XS_PI / 6), 1e-12);
    XS_CHECK_NEAR(p.y, sin(XS_PI / 6), 1e-12);

    /* Normals use the inverse transpose: stretching x by 2 maps the normal (1,1,0) of the
     * plane x + y = 0 to (1/2, 1, 0), the normal of the stretched plane x/2 + y = 0. */
    xs_transform_t sx = {{2, 1, 1}, {0, 0, 0}, {5, 5, 5}};
    xs_vec3_t n = xs_transform_normal(&sx, (xs_vec3_t){1, 1, 0});
    XS_CHECK_NEAR(n.x, 1 / sqrt(5), 1e-12);
    XS_CHECK_NEAR(n.y, 2 / sqrt(5), 1e-12);
    XS_CHECK_NEAR(n.z, 0, 1e-12);
    /* A stretched tangent stays perpendicular to the transformed normal. */
    xs_vec3_t t0 = xs_transform_point(&sx, (xs_vec3_t){0, 0, 0});
    xs_vec3_t t1 = xs_transform_point(&sx, (xs_vec3_t){1, -1, 0});
    XS_CHECK_NEAR(xs_v3_dot(n, xs_v3_sub(t1, t0)), 0, 1e-12);
    /* Rotation carries normals: +z about y by 90 becomes +x. */
    n = xs_transform_normal(&xf, (xs_vec3_t){0, 0, 1});
    XS_CHECK_NEAR(n.x, 1, 1e-12);
    XS_CHECK_NEAR(n.y, 0, 1e-12);
    XS_CHECK_NEAR(n.z, 0, 1e-12);
}

static void test_cube_ascii(void)
{
    xs_mesh_t m;
    xs_error_t err;
    XS_CHECK_INT(load(cube_ascii_ply(), &xf, &m, &err), 0);
    check_cube_under_xf(&m);
    XS_CHECK(m.normals == NULL); /* the file has none and none are invented */
    xs_mesh_close(&m);
    XS_CHECK(m.positions == NULL && m.n_triangles == 0);
    xs_mesh_close(NULL);
}

static void test_cube_binary(void)
{
    xs_mesh_t m;
    xs_error_t err;
    XS_CHECK_INT(load(cube_binary_ply(), &xf, &m, &err), 0);
    check_cube_under_xf(&m);
    xs_mesh_close(&m);
}

static void test_mirror_keeps_winding(void)
{
    xs_transform_t mirror = {{-1, 1, 1}, {0, 0, 0}, {0, 0, 0}};
    xs_mesh_t m;
    xs_error_t err;
    XS_CHECK_INT(load(cube_ascii_ply(), &mirror, &m, &err), 0);
    XS_CHECK_INT(m.n_triangles, 12);
    XS_CHECK_NEAR(signed_volume(&m), 1.0, 1e-12);
    XS_CHECK(has_vertex(&m, (xs_vec3_t){-1, 1, 1}));
    xs_mesh_close(&m);
}

/* A unit quad in z = 0 as two triangles, plus one zero-area triangle through the midpoint of
 * an edge; every vertex carries the normal +z. */
static void test_quad_degenerate_normals(void)
{
    const char *path = write_text(
        "quad.ply", "ply\nformat ascii 1.0\nelement vertex 5\n"
                    "property float x\nproperty float y\nproperty float z\n"
                    "property float nx\nproperty float ny\nproperty float nz\n"
                    "element face 3\nproperty list uchar int vertex_indices\nend_header\n"
                    "0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\n0.5 0 0 0 0 1\n"
                    "3 0 1 2\n3 0 2 3\n3 0 1 4\n");
    xs_mesh_t m;
    xs_error_t err;
    XS_CHECK_INT(load(path, NULL, &m, &err), 0);
    XS_CHECK_INT(m.n_triangles, 2);
    XS_CHECK_INT(m.n_degenerate, 1);
    XS_CHECK_NEAR(total_area(&m), 1.0, 1e-12);
    XS_CHECK(m.normals != NULL);
    if (m.normals)
        for (size_t i = 0; i < m.n_vertices; i++)
            XS_CHECK_NEAR(m.normals[3 * i + 2], 1.0, 1e-7);
    xs_mesh_close(&m);

    /* Rotated 90 degrees about y, the normals point along +x. */
    xs_transform_t ry = {{3, 3, 3}, {0, 90, 0}, {0, 0, 0}};
    XS_CHECK_INT(load(path, &ry, &m, &err), 0);
    XS_CHECK_INT(m.n_degenerate, 1);
    XS_CHECK(m.normals != NULL);
    if (m.normals)
        for (size_t i = 0; i < m.n_vertices; i++) {
            XS_CHECK_NEAR(m.normals[3 * i + 0], 1.0, 1e-7);
            XS_CHECK_NEAR(m.normals[3 * i + 2], 0.0, 1e-7);
        }
    XS_CHECK_NEAR(total_area(&m), 9.0, 1e-9);
    xs_mesh_close(&m);

    /* A zero scale flattens everything: no triangle is left, and the error says why. */
    xs_transform_t flat = {{1, 0, 1}, {90, 0, 0}, {0, 0, 0}};
    XS_CHECK_INT(load(path, &flat, &m, &err), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "contains no triangles");
    XS_CHECK(m.positions == NULL);
}

static void test_obj_quads(void)
{
    /* The unit cube as six quads, wound outward, with a material library it must not open
     * and a face continued over two lines. */
    const char *path = write_text("cube.obj", "# cube\nmtllib ../../etc/none.mtl\n"
                                              "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
                                              "v 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n"
                                              "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\n"
                                              "f 3 7 8 4\nf 1 5 7 3\nf 2 4 \\\n8 6");
    xs_mesh_t m;
    xs_error_t err;
    XS_CHECK_INT(load(path, &xf, &m, &err), 0);
    if (err.code)
        fprintf(stderr, "  error: %s\n", err.message);
    check_cube_under_xf(&m);
    xs_mesh_close(&m);

    /* A pentagon is a fan of three triangles. */
    path = write_text("penta.obj", "v 0 0 0\nv 2 0 0\nv 3 1 0\nv 1 2 0\nv -1 1 0\n"
                                   "f 1 2 3 4 5\n");
    XS_CHECK_INT(load(path, NULL, &m, &err), 0);
    XS_CHECK_INT(m.n_triangles, 3);
    XS_CHECK_NEAR(total_area(&m), 5.0, 1e-9);
    xs_mesh_close(&m);
}

static void test_crlf_and_unterminated(void)
{
    const char *path = write_text("crlf.ply", "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\n"
                                              "property float x\r\nproperty float y\r\n"
                                              "property float z\r\nelement face 1\r\n"
                                              "property list uchar int vertex_indices\r\n"
                                              "end_header\r\n0 0 0\r\n4 0 0\r\n0 3 0\r\n"
                                              "3 0 1 2");
    xs_mesh_t m;
    xs_error_t err;
    XS_CHECK_INT(load(path, NULL, &m, &err), 0);
    if (err.code)
        fprintf(stderr, "  error: %s\n", err.message);
    XS_CHECK_INT(m.n_triangles, 1);
    XS_CHECK_NEAR(total_area(&m), 6.0, 1e-12);
    xs_mesh_close(&m);
}

static void test_errors(void)
{
    xs_mesh_t m;
    xs_error_t err;
    char path[512];

    snprintf(path, sizeof path, "%s/missing.ply", tmp_dir);
    XS_CHECK_INT(load(path, NULL, &m, &err), XS_EBAD_FILE);
    XS_CHECK_STR(err.field, "shapes[3].file");
    XS_CHECK_CONTAINS(err.message, "shapes[3].file: ");
    XS_CHECK_CONTAINS(err.message, "missing.ply");
    XS_CHECK_CONTAINS(err.message, strerror(ENOENT));
    XS_CHECK(m.positions == NULL && m.indices == NULL);

    XS_CHECK_INT(load(tmp_dir, NULL, &m, &err), XS_EUNSUPPORTED); /* a folder, no suffix */
    snprintf(path, sizeof path, "%s/dir.obj", tmp_dir);
    XS_CHECK_INT(mkdir(path, 0700), 0);
    XS_CHECK_INT(load(path, NULL, &m, &err), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "not a regular file");

    XS_CHECK_INT(load(write_text("model.stl", "solid x\n"), NULL, &m, &err), XS_EUNSUPPORTED);
    XS_CHECK_STR(err.field, "shapes[3].file");

    unsigned char noise[600];
    uint32_t x = 12345;
    for (size_t i = 0; i < sizeof noise; i++) {
        x = x * 1664525u + 1013904223u;
        noise[i] = (unsigned char)(x >> 24);
    }
    XS_CHECK_INT(load(write_file("noise.ply", noise, sizeof noise), NULL, &m, &err), XS_EBAD_FILE);
    XS_CHECK_STR(err.field, "shapes[3].file");
    XS_CHECK_CONTAINS(err.message, "noise.ply");
    XS_CHECK_INT(load(write_file("noise.obj", noise, sizeof noise), NULL, &m, &err), XS_EBAD_FILE);
    XS_CHECK_STR(err.field, "shapes[3].file");
    fprintf(stderr, "  (garbage obj: %s)\n", err.message);
    XS_CHECK_INT(load(write_text("empty.obj", ""), NULL, &m, &err), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "empty");

    /* Valid files without a single triangle. */
    XS_CHECK_INT(load(write_text("points.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"
                                               "property float x\nproperty float y\n"
                                               "property float z\nend_header\n"
                                               "0 0 0\n1 0 0\n0 1 0\n"),
                      NULL, &m, &err),
                 XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "contains no triangles");
    XS_CHECK_INT(
        load(write_text("lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n"), NULL, &m, &err),
        XS_EBAD_FILE);
    fprintf(stderr, "  (lines obj: %s)\n", err.message);

    /* A non-finite vertex. */
    XS_CHECK_INT(load(write_text("nan.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"
                                            "property float x\nproperty float y\n"
                                            "property float z\nelement face 1\n"
                                            "property list uchar int vertex_indices\n"
                                            "end_header\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"),
                      NULL, &m, &err),
                 XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "not finite");
    /* Finite in the file, infinite after the transform. */
    xs_transform_t huge = {{1e300, 1e300, 1e300}, {0, 0, 0}, {0, 0, 0}};
    XS_CHECK_INT(load(cube_ascii_ply(), &huge, &m, &err), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "not finite");

    /* Face index past the vertices. */
    XS_CHECK_INT(load(write_text("badidx.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"
                                               "property float x\nproperty float y\n"
                                               "property float z\nelement face 1\n"
                                               "property list uchar int vertex_indices\n"
                                               "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"),
                      NULL, &m, &err),
                 XS_EBAD_FILE);
    fprintf(stderr, "  (bad index: %s)\n", err.message);
    /* Data that ends before the header's counts. */
    XS_CHECK_INT(load(write_text("short.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"
                                              "property float x\nproperty float y\n"
                                              "property float z\nelement face 1\n"
                                              "property list uchar int vertex_indices\n"
                                              "end_header\n0 0 0\n1 0 0\n0 1 0 0 0 0 0 0 0 0 "
                                              "0\n"),
                      NULL, &m, &err),
                 XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "ends after");
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Pads a header with data lines to exactly `size` bytes. */
static const char *bomb_file(const char *name, const char *header, const char *filler, size_t size)
{
    static char buf[4096];
    size_t n = strlen(header);
    memcpy(buf, header, n);
    while (n + strlen(filler) <= size) {
        memcpy(buf + n, filler, strlen(filler));
        n += strlen(filler);
    }
    while (n < size)
        buf[n++] = '\n';
    return write_file(name, buf, n);
}

static void test_bombs(void)
{
    xs_mesh_t m;
    xs_error_t err;
    const char *path = bomb_file("bomb.ply",
                                 "ply\nformat ascii 1.0\nelement vertex 2147483647\n"
                                 "property float x\nproperty float y\nproperty float z\n"
                                 "element face 1\nproperty list uchar int vertex_indices\n"
                                 "end_header\n",
                                 "0 0 0\n", 200);
    double t0 = now_s();
    XS_CHECK_INT(load(path, NULL, &m, &err), XS_ETOO_LARGE);
    XS_CHECK(now_s() - t0 < 0.5);
    XS_CHECK_STR(err.field, "shapes[3].file");
    XS_CHECK_CONTAINS(err.message, "2147483647");
    XS_CHECK(m.positions == NULL);

    /* The same in binary, and a face count bomb. */
    path = bomb_file("bomb_bin.ply",
                     "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                     "property float x\nproperty float y\nproperty float z\n"
                     "element face 2147483647\nproperty list uchar int vertex_indices\n"
                     "end_header\n",
                     "\1\2\3\4", 200);
    t0 = now_s();
    XS_CHECK_INT(load(path, NULL, &m, &err), XS_ETOO_LARGE);
    XS_CHECK(now_s() - t0 < 0.5);

    /* Not a header count but a list length in the data: assimp resizes the list first. */
    unsigned char buf[512], *p = buf;
    const char *hdr = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                      "property float x\nproperty float y\nproperty float z\n"
                      "element face 1\nproperty list uint int vertex_indices\nend_header\n";
    memcpy(p, hdr, strlen(hdr));
    p += strlen(hdr);
    for (int i = 0; i < 9; i++)
        put_f32le(&p, (float)(i == 3 || i == 7));
    put_u32le(&p, 0xFFFFFFFFu);
    put_u32le(&p, 0), put_u32le(&p, 1), put_u32le(&p, 2);
    XS_CHECK_INT(load(write_file("listbomb.ply", buf, (size_t)(p - buf)), NULL, &m, &err),
                 XS_ETOO_LARGE);
    XS_CHECK_CONTAINS(err.message, "4294967295");
    /* A signed length of -1 is the same request. */
    const char *ascii_list = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                             "property float y\nproperty float z\nelement face 1\n"
                             "property list int int vertex_indices\nend_header\n"
                             "0 0 0\n1 0 0\n0 1 0\n-1 0 1 2\n";
    XS_CHECK_INT(load(write_text("listbomb.ply", ascii_list), NULL, &m, &err), XS_ETOO_LARGE);
    /* Assimp's real parser stops at an overflowing integer and leaves the digits for the next
     * value: here the list length. */
    const char *overflow = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                           "property float y\nproperty float z\nelement face 1\n"
                           "property float quality\n"
                           "property list uint int vertex_indices\nend_header\n"
                           "0 0 0\n1 0 0\n0 1 0\n99999999999999999999999 0 1 2\n";
    XS_CHECK_INT(load(write_text("overflow.ply", overflow), NULL, &m, &err), XS_ETOO_LARGE);

    /* The same file with an honest list still loads (the walk is not just refusing). */
    const char *honest = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                         "property float y\nproperty float z\nelement face 1\n"
                         "property float quality\n"
                         "property list uint int vertex_indices\nend_header\n"
                         "0 0 0\n1 0 0\n0 1 0\n0.5 3 0 1 2\n";
    XS_CHECK_INT(load(write_text("honest.ply", honest), NULL, &m, &err), 0);
    XS_CHECK_INT(m.n_triangles, 1);
    xs_mesh_close(&m);
}

/* Limits that need large files, made sparse so they cost no disk: an OBJ over 2 GiB, and a
 * binary PLY whose one face lists 2^26 + 3 indices (2^26 + 1 triangles, one over the limit).
 * Both are refused from sizes and counts alone, without reading the data. */
static void test_limits(void)
{
    xs_mesh_t m;
    xs_error_t err;
    const char *path = write_text("big.obj", "v 0 0 0\n");
    XS_CHECK_INT(truncate(path, (off_t)(UINT64_C(2) << 30) + 1), 0);
    double t0 = now_s();
    XS_CHECK_INT(load(path, NULL, &m, &err), XS_ETOO_LARGE);
    XS_CHECK_CONTAINS(err.message, "2 GiB");
    XS_CHECK(now_s() - t0 < 0.5);
    XS_CHECK_INT(unlink(path), 0);

    unsigned char buf[512], *p = buf;
    const char *hdr = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                      "property float x\nproperty float y\nproperty float z\n"
                      "element face 1\nproperty list uint int vertex_indices\nend_header\n";
    memcpy(p, hdr, strlen(hdr));
    p += strlen(hdr);
    for (int i = 0; i < 9; i++)
        put_f32le(&p, (float)(i == 3 || i == 7));
    const uint32_t n = XS_MESH_MAX_TRIANGLES + 3;
    put_u32le(&p, n);
    path = write_file("many.ply", buf, (size_t)(p - buf));
    XS_CHECK_INT(truncate(path, (off_t)(p - buf) + 4 * (off_t)n), 0);
    t0 = now_s();
    XS_CHECK_INT(load(path, NULL, &m, &err), XS_ETOO_LARGE);
    XS_CHECK_CONTAINS(err.message, "triangles");
    XS_CHECK(now_s() - t0 < 0.5);
    XS_CHECK_INT(unlink(path), 0);
}

static void cleanup(void)
{
    char cmd[512];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmp_dir);
    if (system(cmd) != 0)
        fprintf(stderr, "could not remove %s\n", tmp_dir);
}

int main(void)
{
    const char *base = getenv("TMPDIR");
    snprintf(tmp_dir, sizeof tmp_dir, "%s/xs_mesh_XXXXXX", base && *base ? base : "/tmp");
    if (!mkdtemp(tmp_dir))
        XS_SKIP("cannot create a temporary folder: %s", strerror(errno));
    XS_RUN(test_transform_functions);
    XS_RUN(test_cube_ascii);
    XS_RUN(test_cube_binary);
    XS_RUN(test_mirror_keeps_winding);
    XS_RUN(test_quad_degenerate_normals);
    XS_RUN(test_obj_quads);
    XS_RUN(test_crlf_and_unterminated);
    XS_RUN(test_errors);
    XS_RUN(test_bombs);
    XS_RUN(test_limits);
    cleanup();
    return xs_test_finish();
}
