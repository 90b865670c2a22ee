/*
 * Unit tests for proto/scene.c: SCENE.md's example parses to the right values, defaults are
 * the documented ones, every kind of bad input is rejected with the exact field and code,
 * file paths stay inside the scene root, and the three hashes ignore formatting but notice
 * the parts of the scene each one covers.
 *
 * The scene folder (with a real tiny PLY mesh, a stand-in grid file and a symlink that points
 * out of the folder) is built under a fresh mkdtemp directory and removed at the end. JSON in
 * this file is written with single quotes, which dq() turns into double quotes, so that the
 * many small test scenes stay readable.
 */
#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/error.h"
#include "proto/scene.h"
#include "tests/unit/xs_test.h"

/* Real path of the mkdtemp folder and of the scene folder inside it. Kept well below
 * PATH_MAX so every name built from them fits a PATH_MAX buffer. */
static char tmp_dir[1024];
static char scene_dir[1100];

static const char tiny_ply[] = "ply\n"
                               "format ascii 1.0\n"
                               "element vertex 3\n"
                               "property float x\n"
                               "property float y\n"
                               "property float z\n"
                               "element face 1\n"
                               "property list uchar int vertex_indices\n"
                               "end_header\n"
                               "0 0 0\n"
                               "1 0 0\n"
                               "0 1 0\n"
                               "3 0 1 2\n";

/* SCENE.md's example scene, verbatim apart from the quotes. */
static const char example_scene[] =
    "{\n"
    "  'film':   {'width': 512, 'height': 384, 'seed': 1},\n"
    "  'camera': {'eye': [0, 1.5, 6], 'look_at': [0, 1, 0], 'up': [0, 1, 0], 'fov_deg': 40},\n"
    "  'materials': {\n"
    "    'floor':  {'type': 'diffuse',   'albedo': [0.6, 0.6, 0.6]},\n"
    "    'red':    {'type': 'diffuse',   'albedo': [0.8, 0.1, 0.1]},\n"
    "    'chrome': {'type': 'conductor', 'albedo': [0.9, 0.9, 0.9], 'roughness': 0.1},\n"
    "    'glass':  {'type': 'dielectric', 'ior': 1.5},\n"
    "    'lamp':   {'type': 'emissive',  'radiance': [20, 18, 15]}\n"
    "  },\n"
    "  'shapes': [\n"
    "    {'type': 'sphere', 'center': [0, 1, 0], 'radius': 1, 'material': 'red'},\n"
    "    {'type': 'quad', 'origin': [-5, 0, -5], 'edge_u': [10, 0, 0], 'edge_v': [0, 0, 10], "
    "'material': 'floor'},\n"
    "    {'type': 'mesh', 'file': 'assets/bunny.ply', 'material': 'floor',\n"
    "     'transform': {'scale': 8, 'rotate_deg': [0, 30, 0], 'translate': [2, 0, 0]}}\n"
    "  ],\n"
    "  'lights': [\n"
    "    {'type': 'point', 'position': [0, 4, 0], 'intensity': [50, 50, 50]},\n"
    "    {'type': 'spot', 'position': [0, 4, 0], 'direction': [0, -1, 0], 'intensity': [80, 80, "
    "80],\n"
    "     'cone_deg': 25, 'falloff_deg': 5},\n"
    "    {'type': 'quad', 'origin': [-1, 3.9, -1], 'edge_u': [2, 0, 0], 'edge_v': [0, 0, 2], "
    "'radiance': [10, 10, 10]},\n"
    "    {'type': 'directional', 'direction': [0.3, -1, 0.2], 'irradiance': [2, 2, 2]},\n"
    "    {'type': 'environment', 'radiance': [0.05, 0.05, 0.08]}\n"
    "  ],\n"
    "  'media': [\n"
    "    {'bounds': {'min': [-5, 0, -5], 'max': [5, 3, 5]},\n"
    "     'sigma_a': [0.02, 0.02, 0.02], 'sigma_s': [0.3, 0.3, 0.3], 'g': 0.4,\n"
    "     'emission': [0, 0, 0],\n"
    "     'density': {'type': 'noise', 'octaves': 4, 'frequency': 0.6, 'amplitude': 1.0,\n"
    "                 'offset': 0.2, 'seed': 7}}\n"
    "  ],\n"
    "  'integrator': {'max_depth': 8, 'rr_depth': 3, 'method': 'tracking', 'step': 0.05}\n"
    "}\n";

/* The same scene as example_scene: other whitespace, other key order (materials too), other
 * spellings of the same numbers, and defaults left out or spelled out. */
static const char example_permuted[] =
    "{'integrator':{'method':'tracking','rr_depth':3,'max_depth':8},"
    "'media':[{'density':{'seed':7,'offset':2e-1,'amplitude':1,'frequency':0.60,'octaves':4,"
    "'type':'noise'},'emission':[0,0,0],'g':0.4,'sigma_s':[0.3,0.3,0.3],"
    "'sigma_a':[0.02,0.02,0.02],'bounds':{'max':[5,3,5],'min':[-5,0,-5]}}],"
    "'lights':[{'intensity':[50,50,50],'position':[0,4,0],'type':'point'},"
    "{'falloff_deg':5,'cone_deg':25,'intensity':[80,80,80],'direction':[0,-2,0],"
    "'position':[0,4,0],'type':'spot'},"
    "{'radiance':[10,10,10],'edge_v':[0,0,2],'edge_u':[2,0,0],'origin':[-1,3.9,-1],"
    "'type':'quad'},"
    "{'irradiance':[2,2,2],'direction':[0.6,-2,0.4],'type':'directional'},"
    "{'radiance':[0.05,0.05,0.08],'type':'environment'}],"
    "'shapes':[{'material':'red','radius':1.0,'center':[0,1,0],'type':'sphere'},"
    "{'material':'floor','edge_v':[0,0,10],'edge_u':[10,0,0],'origin':[-5,0,-5],'type':'quad'},"
    "{'transform':{'translate':[2,0,0],'rotate_deg':[0,30,0],'scale':[8,8,8]},"
    "'material':'floor','file':'./assets/../assets/bunny.ply','type':'mesh'}],"
    "'materials':{'lamp':{'radiance':[20,18,15],'type':'emissive'},"
    "'glass':{'type':'dielectric'},"
    "'chrome':{'roughness':0.1,'albedo':[0.9,0.9,0.9],'type':'conductor'},"
    "'red':{'albedo':[0.8,0.1,0.1],'type':'diffuse'},"
    "'floor':{'albedo':[0.6,0.6,0.6],'type':'diffuse'}},"
    "'camera':{'fov_deg':40,'look_at':[0,1,0],'eye':[0,1.5,6]},"
    "'film':{'seed':1,'height':384,'width':512}}";

/* The smallest valid scene parts, for building test scenes. */
#define FILM "'film':{'width':8,'height':6}"
#define CAM "'camera':{'eye':[0,0,5],'look_at':[0,0,0],'fov_deg':40}"
#define BASE FILM "," CAM
#define MATS "'materials':{'red':{'type':'diffuse'}}"
#define SPHERE(extra) "{'type':'sphere','center':[0,0,0],'radius':1,'material':'red'" extra "}"

/* ------------------------------------------------------------------------------------------
 * Helpers.
 */

/* A new copy of s with every single quote turned into a double quote. */
static char *dq(const char *s)
{
    char *t = strdup(s);
    if (!t)
        abort();
    for (char *p = t; *p; p++) {
        if (*p == '\'')
            *p = '"';
    }
    return t;
}

/* A new copy of text with the first `from` replaced by `to`; aborts if `from` is absent,
 * since a test that changes nothing would pass for the wrong reason. */
static char *replace_once(const char *text, const char *from, const char *to)
{
    const char *at = strstr(text, from);
    if (!at) {
        fprintf(stderr, "replace_once: \"%s\" not found\n", from);
        abort();
    }
    size_t head = (size_t)(at - text), lf = strlen(from), lt = strlen(to);
    char *out = malloc(strlen(text) - lf + lt + 1);
    if (!out)
        abort();
    memcpy(out, text, head);
    memcpy(out + head, to, lt);
    strcpy(out + head + lt, at + lf);
    return out;
}

static void write_bytes(const char *path, const char *data, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(data, 1, n, f) != n || fclose(f) != 0) {
        fprintf(stderr, "cannot write %s: %s\n", path, strerror(errno));
        exit(1);
    }
}

static void write_text(const char *path, const char *text)
{
    write_bytes(path, text, strlen(text));
}

static const char *in_tmp(char buf[PATH_MAX], const char *name)
{
    snprintf(buf, PATH_MAX, "%s/%s", tmp_dir, name);
    return buf;
}

static void setup(void)
{
    const char *base = getenv("TMPDIR");
    char templ[PATH_MAX];
    snprintf(templ, sizeof templ, "%s/xs_test_scene.XXXXXX", base && base[0] ? base : "/tmp");
    char *real = mkdtemp(templ) ? realpath(templ, NULL) : NULL;
    if (!real || strlen(real) >= sizeof tmp_dir) {
        fprintf(stderr, "mkdtemp: %s\n", real ? "path too long" : strerror(errno));
        exit(1);
    }
    memcpy(tmp_dir, real, strlen(real) + 1);
    free(real);
    snprintf(scene_dir, sizeof scene_dir, "%s/scene", tmp_dir);

    char p[PATH_MAX], q[PATH_MAX];
    int ok = mkdir(scene_dir, 0755) == 0 && mkdir(in_tmp(p, "scene/assets"), 0755) == 0 &&
             mkdir(in_tmp(p, "scene/sub"), 0755) == 0;
    write_text(in_tmp(p, "scene/assets/bunny.ply"), tiny_ply);
    write_text(in_tmp(p, "scene/assets/cloud.nvdb"), "not really a grid, only its bytes matter");
    write_text(in_tmp(p, "outside.ply"), tiny_ply);
    ok = ok && symlink(in_tmp(q, "outside.ply"), in_tmp(p, "scene/assets/evil.ply")) == 0;
    ok = ok && symlink("scene", in_tmp(p, "scene_link")) == 0;
    if (!ok) {
        fprintf(stderr, "setup: %s\n", strerror(errno));
        exit(1);
    }
}

static int rm_entry(const char *path, const struct stat *st, int flag, struct FTW *ftw)
{
    (void)st;
    (void)flag;
    (void)ftw;
    return remove(path);
}

static void teardown(void)
{
    nftw(tmp_dir, rm_entry, 16, FTW_DEPTH | FTW_PHYS);
}

/* Parses single-quoted JSON against the scene folder; reports and returns NULL on failure. */
static xs_scene_t *parse_ok(const char *sq_json)
{
    char *json = dq(sq_json);
    xs_error_t err = {0};
    xs_scene_t *s = NULL;
    int rc = xs_scene_parse(json, strlen(json), scene_dir, NULL, &s, &err);
    XS_CHECK_INT(rc, 0);
    if (rc)
        fprintf(stderr, "  unexpected error: %s\n  in: %.300s\n", err.message, json);
    XS_CHECK(rc != 0 || s != NULL);
    free(json);
    return s;
}

/* Parses JSON text (already double-quoted) and checks the code, the field and that the
 * message is "<field>: ...<part>...". */
static void expect_bad_text(const char *json, size_t len, int code, const char *field,
                            const char *part)
{
    xs_error_t err = {0};
    xs_scene_t *s = (xs_scene_t *)&err; /* must be reset to NULL */
    int before = xs_test_failures;
    int rc = xs_scene_parse(json, len, scene_dir, NULL, &s, &err);
    XS_CHECK_INT(rc, code);
    XS_CHECK_INT(err.code, code);
    XS_CHECK(s == NULL);
    if (s && s != (xs_scene_t *)&err)
        xs_scene_free(s); /* wrongly accepted: still no leak */
    XS_CHECK_STR(err.field, field);
    if (field[0]) {
        char prefix[XS_ERROR_FIELD_MAX + 4];
        snprintf(prefix, sizeof prefix, "%s: ", field);
        XS_CHECK(strncmp(err.message, prefix, strlen(prefix)) == 0);
    }
    XS_CHECK_CONTAINS(err.message, part);
    if (xs_test_failures != before)
        fprintf(stderr, "  got %s: \"%s\"\n  in: %.300s\n", xs_err_name(rc), err.message, json);
}

static void expect_bad(const char *sq_json, int code, const char *field, const char *part)
{
    char *json = dq(sq_json);
    expect_bad_text(json, strlen(json), code, field, part);
    free(json);
}

static bool vec_eq(xs_vec3_t a, double x, double y, double z)
{
    return fabs(a.x - x) < 1e-12 && fabs(a.y - y) < 1e-12 && fabs(a.z - z) < 1e-12;
}

/* ------------------------------------------------------------------------------------------
 * Valid scenes.
 */

/* SCENE.md's example, loaded from a file: every value lands where it should. */
static void test_full_example(void)
{
    char path[PATH_MAX], want[PATH_MAX];
    char *json = dq(example_scene);
    snprintf(path, sizeof path, "%s/scene.json", scene_dir);
    write_text(path, json);
    free(json);

    xs_error_t err = {0};
    xs_scene_t *s = NULL;
    int rc = xs_scene_load_file(path, NULL, &s, &err);
    XS_CHECK_INT(rc, 0);
    if (rc) {
        fprintf(stderr, "  %s\n", err.message);
        return;
    }
    XS_CHECK_STR(s->base_dir, scene_dir);
    XS_CHECK_STR(s->root, scene_dir);

    XS_CHECK_INT(s->film.width, 512);
    XS_CHECK_INT(s->film.height, 384);
    XS_CHECK_INT(s->film.seed, 1);
    XS_CHECK(vec_eq(s->camera.eye, 0, 1.5, 6));
    XS_CHECK(vec_eq(s->camera.look_at, 0, 1, 0));
    XS_CHECK(vec_eq(s->camera.up, 0, 1, 0));
    XS_CHECK_NEAR(s->camera.fov_deg, 40, 0);

    /* Materials keep document order. */
    XS_CHECK_INT(s->n_materials, 5);
    int floor_i = xs_scene_find_material(s, "floor"), red = xs_scene_find_material(s, "red");
    int chrome = xs_scene_find_material(s, "chrome"), glass = xs_scene_find_material(s, "glass");
    int lamp = xs_scene_find_material(s, "lamp");
    XS_CHECK_INT(floor_i, 0);
    XS_CHECK_INT(red, 1);
    XS_CHECK_INT(chrome, 2);
    XS_CHECK_INT(glass, 3);
    XS_CHECK_INT(lamp, 4);
    XS_CHECK_INT(xs_scene_find_material(s, "Red"), -1);
    XS_CHECK_INT(xs_scene_find_material(s, NULL), -1);
    XS_CHECK_INT(xs_scene_find_material(NULL, "red"), -1);
    XS_CHECK_STR(s->materials[0].name, "floor");
    XS_CHECK_INT(s->materials[0].type, XS_MAT_DIFFUSE);
    XS_CHECK(vec_eq(s->materials[0].albedo, 0.6, 0.6, 0.6));
    XS_CHECK(vec_eq(s->materials[1].albedo, 0.8, 0.1, 0.1));
    XS_CHECK_INT(s->materials[2].type, XS_MAT_CONDUCTOR);
    XS_CHECK(vec_eq(s->materials[2].albedo, 0.9, 0.9, 0.9));
    XS_CHECK_NEAR(s->materials[2].roughness, 0.1, 0);
    XS_CHECK_INT(s->materials[3].type, XS_MAT_DIELECTRIC);
    XS_CHECK_NEAR(s->materials[3].ior, 1.5, 0);
    XS_CHECK(vec_eq(s->materials[3].albedo, 1, 1, 1)); /* dielectric default tint */
    XS_CHECK_NEAR(s->materials[3].roughness, 0, 0);
    XS_CHECK_INT(s->materials[4].type, XS_MAT_EMISSIVE);
    XS_CHECK(vec_eq(s->materials[4].radiance, 20, 18, 15));

    XS_CHECK_INT(s->n_shapes, 3);
    const xs_shape_t *sh = s->shapes;
    XS_CHECK_INT(sh[0].type, XS_SHAPE_SPHERE);
    XS_CHECK(vec_eq(sh[0].center, 0, 1, 0));
    XS_CHECK_NEAR(sh[0].radius, 1, 0);
    XS_CHECK_INT(sh[0].material, red);
    XS_CHECK(sh[0].file == NULL);
    XS_CHECK_INT(sh[1].type, XS_SHAPE_QUAD);
    XS_CHECK(vec_eq(sh[1].origin, -5, 0, -5));
    XS_CHECK(vec_eq(sh[1].edge_u, 10, 0, 0));
    XS_CHECK(vec_eq(sh[1].edge_v, 0, 0, 10));
    XS_CHECK_INT(sh[1].material, floor_i);
    XS_CHECK_INT(sh[2].type, XS_SHAPE_MESH);
    snprintf(want, sizeof want, "%s/assets/bunny.ply", scene_dir);
    XS_CHECK_STR(sh[2].file, want);
    XS_CHECK_INT(sh[2].material, floor_i);
    XS_CHECK(vec_eq(sh[2].transform.scale, 8, 8, 8));
    XS_CHECK(vec_eq(sh[2].transform.rotate_deg, 0, 30, 0));
    XS_CHECK(vec_eq(sh[2].transform.translate, 2, 0, 0));
    /* Shapes without a transform carry the identity. */
    XS_CHECK(vec_eq(sh[0].transform.scale, 1, 1, 1));
    XS_CHECK(vec_eq(sh[0].transform.translate, 0, 0, 0));

    XS_CHECK_INT(s->n_lights, 5);
    const xs_light_t *l = s->lights;
    XS_CHECK_INT(l[0].type, XS_LIGHT_POINT);
    XS_CHECK(vec_eq(l[0].position, 0, 4, 0));
    XS_CHECK(vec_eq(l[0].intensity, 50, 50, 50));
    XS_CHECK_INT(l[1].type, XS_LIGHT_SPOT);
    XS_CHECK(vec_eq(l[1].direction, 0, -1, 0));
    XS_CHECK(vec_eq(l[1].intensity, 80, 80, 80));
    XS_CHECK_NEAR(l[1].cone_deg, 25, 0);
    XS_CHECK_NEAR(l[1].falloff_deg, 5, 0);
    XS_CHECK_INT(l[2].type, XS_LIGHT_QUAD);
    XS_CHECK(vec_eq(l[2].origin, -1, 3.9, -1));
    XS_CHECK(vec_eq(l[2].edge_u, 2, 0, 0));
    XS_CHECK(vec_eq(l[2].edge_v, 0, 0, 2));
    XS_CHECK(vec_eq(l[2].radiance, 10, 10, 10));
    XS_CHECK_INT(l[3].type, XS_LIGHT_DIRECTIONAL);
    double n = sqrt(0.3 * 0.3 + 1 + 0.2 * 0.2);
    XS_CHECK(vec_eq(l[3].direction, 0.3 / n, -1 / n, 0.2 / n)); /* normalised on parse */
    XS_CHECK(vec_eq(l[3].irradiance, 2, 2, 2));
    XS_CHECK_INT(l[4].type, XS_LIGHT_ENVIRONMENT);
    XS_CHECK(vec_eq(l[4].radiance, 0.05, 0.05, 0.08));

    XS_CHECK_INT(s->n_media, 1);
    const xs_medium_t *m = s->media;
    XS_CHECK(m->bounded);
    XS_CHECK(vec_eq(m->bmin, -5, 0, -5));
    XS_CHECK(vec_eq(m->bmax, 5, 3, 5));
    XS_CHECK(vec_eq(m->sigma_a, 0.02, 0.02, 0.02));
    XS_CHECK(vec_eq(m->sigma_s, 0.3, 0.3, 0.3));
    XS_CHECK(vec_eq(m->emission, 0, 0, 0));
    XS_CHECK_NEAR(m->g, 0.4, 0);
    XS_CHECK_INT(m->density.type, XS_DENSITY_NOISE);
    XS_CHECK_INT(m->density.octaves, 4);
    XS_CHECK_NEAR(m->density.frequency, 0.6, 0);
    XS_CHECK_NEAR(m->density.amplitude, 1.0, 0);
    XS_CHECK_NEAR(m->density.offset, 0.2, 0);
    XS_CHECK_INT(m->density.seed, 7);

    XS_CHECK_INT(s->integrator.max_depth, 8);
    XS_CHECK_INT(s->integrator.rr_depth, 3);
    XS_CHECK_INT(s->integrator.method, XS_METHOD_TRACKING);
    XS_CHECK_NEAR(s->integrator.step, 0.05, 0);
    XS_CHECK_INT(s->integrator.estimator, XS_ESTIMATOR_PRODUCTION);
    xs_scene_free(s);

    /* A folder reached through a symlink still yields real paths. */
    snprintf(path, sizeof path, "%s/scene_link/scene.json", tmp_dir);
    s = NULL;
    XS_CHECK_INT(xs_scene_load_file(path, NULL, &s, NULL), 0);
    if (s) {
        XS_CHECK_STR(s->base_dir, scene_dir);
        XS_CHECK_STR(s->shapes[2].file, want);
    }
    xs_scene_free(s);
}

/* The smallest valid scene and the defaults of everything it leaves out. */
static void test_defaults(void)
{
    xs_scene_t *s = parse_ok("{" BASE "}");
    if (!s)
        return;
    XS_CHECK_INT(s->film.width, 8);
    XS_CHECK_INT(s->film.height, 6);
    XS_CHECK_INT(s->film.seed, 0);
    XS_CHECK(vec_eq(s->camera.up, 0, 1, 0));
    XS_CHECK_INT(s->n_materials, 0);
    XS_CHECK_INT(s->n_shapes, 0);
    XS_CHECK_INT(s->n_lights, 0);
    XS_CHECK_INT(s->n_media, 0);
    XS_CHECK(s->materials == NULL && s->shapes == NULL && s->lights == NULL && !s->media);
    XS_CHECK_INT(s->integrator.max_depth, 8);
    XS_CHECK_INT(s->integrator.rr_depth, 3);
    XS_CHECK_INT(s->integrator.method, XS_METHOD_TRACKING);
    XS_CHECK_NEAR(s->integrator.step, 0.05, 0);
    XS_CHECK_STR(s->root, scene_dir);
    xs_scene_free(s);

    /* Material defaults per type. */
    s = parse_ok("{" BASE ",'materials':{'d':{'type':'diffuse'},'c':{'type':'conductor'},"
                 "'g':{'type':'dielectric'},'p':{'type':'plastic'},"
                 "'e':{'type':'emissive','radiance':[1,2,3]}}}");
    if (s) {
        XS_CHECK_INT(s->n_materials, 5);
        XS_CHECK(vec_eq(s->materials[0].albedo, 0.8, 0.8, 0.8));
        XS_CHECK(vec_eq(s->materials[1].albedo, 0.8, 0.8, 0.8));
        XS_CHECK_NEAR(s->materials[1].roughness, 0, 0);
        XS_CHECK(vec_eq(s->materials[2].albedo, 1, 1, 1));
        XS_CHECK_NEAR(s->materials[2].ior, 1.5, 0);
        XS_CHECK_INT(s->materials[3].type, XS_MAT_PLASTIC);
        XS_CHECK(vec_eq(s->materials[3].albedo, 0.8, 0.8, 0.8));
        XS_CHECK_NEAR(s->materials[3].roughness, 0.2, 0);
        XS_CHECK_NEAR(s->materials[3].ior, 1.5, 0);
        XS_CHECK(vec_eq(s->materials[4].radiance, 1, 2, 3));
    }
    xs_scene_free(s);

    /* Medium defaults: unbounded, zero coefficients, isotropic, constant density 1. */
    s = parse_ok("{" BASE ",'media':[{},{'density':{'type':'height_exp'}},"
                 "{'density':{'type':'noise'}},{'density':{'type':'grid','file':"
                 "'assets/cloud.nvdb'}},{'density':{'type':'blobs','blobs':[{'center':[1,2,3],"
                 "'radius':0.5}]}},{'density':{'type':'linear','gradient':[0,-1,0]}}]}");
    if (s) {
        const xs_medium_t *m = s->media;
        XS_CHECK_INT(s->n_media, 6);
        XS_CHECK(!m[0].bounded);
        XS_CHECK(vec_eq(m[0].sigma_a, 0, 0, 0) && vec_eq(m[0].sigma_s, 0, 0, 0));
        XS_CHECK(vec_eq(m[0].emission, 0, 0, 0));
        XS_CHECK_NEAR(m[0].g, 0, 0);
        XS_CHECK_INT(m[0].density.type, XS_DENSITY_CONSTANT);
        XS_CHECK_NEAR(m[0].density.value, 1, 0);
        XS_CHECK_INT(m[1].density.type, XS_DENSITY_HEIGHT_EXP);
        XS_CHECK_NEAR(m[1].density.base, 1, 0);
        XS_CHECK_NEAR(m[1].density.falloff, 1, 0);
        XS_CHECK_NEAR(m[1].density.y0, 0, 0);
        XS_CHECK_INT(m[2].density.octaves, 4);
        XS_CHECK_NEAR(m[2].density.frequency, 1, 0);
        XS_CHECK_NEAR(m[2].density.amplitude, 1, 0);
        XS_CHECK_NEAR(m[2].density.offset, 0, 0);
        XS_CHECK_INT(m[2].density.seed, 0);
        char want[PATH_MAX];
        snprintf(want, sizeof want, "%s/assets/cloud.nvdb", scene_dir);
        XS_CHECK_INT(m[3].density.type, XS_DENSITY_GRID);
        XS_CHECK_STR(m[3].density.file, want);
        XS_CHECK_NEAR(m[3].density.scale, 1, 0);
        XS_CHECK_INT(m[4].density.n_blobs, 1);
        XS_CHECK(vec_eq(m[4].density.blobs[0].center, 1, 2, 3));
        XS_CHECK_NEAR(m[4].density.blobs[0].radius, 0.5, 0);
        XS_CHECK_NEAR(m[4].density.blobs[0].density, 1, 0);
        XS_CHECK(vec_eq(m[5].density.gradient, 0, -1, 0));
        XS_CHECK_NEAR(m[5].density.offset, 0, 0);
    }
    xs_scene_free(s);

    /* Spot falloff defaults to a hard edge; scale may be a vector. */
    s = parse_ok("{" BASE "," MATS ",'lights':[{'type':'spot','position':[0,0,0],"
                 "'direction':[0,0,-3],'intensity':[1,1,1],'cone_deg':90}],'shapes':[{'type':"
                 "'mesh','file':'assets/bunny.ply','material':'red','transform':{'scale':"
                 "[1,2,3]}}],'integrator':{'method':'marching','step':0.5,'max_depth':1,"
                 "'rr_depth':0,'estimator':'reference'}}");
    if (s) {
        XS_CHECK_NEAR(s->lights[0].falloff_deg, 0, 0);
        XS_CHECK(vec_eq(s->lights[0].direction, 0, 0, -1));
        XS_CHECK(vec_eq(s->shapes[0].transform.scale, 1, 2, 3));
        XS_CHECK(vec_eq(s->shapes[0].transform.rotate_deg, 0, 0, 0));
        XS_CHECK_INT(s->integrator.method, XS_METHOD_MARCHING);
        XS_CHECK_NEAR(s->integrator.step, 0.5, 0);
        XS_CHECK_INT(s->integrator.max_depth, 1);
        XS_CHECK_INT(s->integrator.rr_depth, 0);
        XS_CHECK_INT(s->integrator.estimator, XS_ESTIMATOR_REFERENCE);
        XS_CHECK(!strcmp(xs_estimator_name(s->integrator.estimator), "reference"));
    }
    xs_scene_free(s);

    /* Directions normalise without overflow or underflow at the ends of the double range. */
    s = parse_ok("{" BASE ",'lights':[{'type':'directional','direction':[0,-1e300,1e300],"
                 "'irradiance':[1,1,1]},{'type':'directional','direction':[1e-300,0,0],"
                 "'irradiance':[1,1,1]}]}");
    if (s) {
        XS_CHECK(vec_eq(s->lights[0].direction, 0, -sqrt(0.5), sqrt(0.5)));
        XS_CHECK(vec_eq(s->lights[1].direction, 1, 0, 0));
    }
    xs_scene_free(s);
}

/* Keys starting with "_" or "comment" are notes, anywhere, even among material names. */
static void test_notes(void)
{
    xs_scene_t *s =
        parse_ok("{'_about':'a test','comment':['x',{'y':1}],'comments':null,"
                 "'film':{'width':8,'height':6,'_why':'small'},"
                 "'camera':{'eye':[0,0,5],'look_at':[0,0,0],'fov_deg':40,'comment_fov':'wide'},"
                 "'materials':{'_note':'all matte','red':{'type':'diffuse','_n':1}},"
                 "'shapes':[" SPHERE(",'comment':'ball'") "],'_brackets':'[[[[{{{{'}");
    if (s) {
        XS_CHECK_INT(s->n_materials, 1);
        XS_CHECK_STR(s->materials[0].name, "red");
        XS_CHECK_INT(s->n_shapes, 1);
    }
    xs_scene_free(s);
}

/* ------------------------------------------------------------------------------------------
 * Invalid scenes: each gives the exact code and field.
 */

typedef struct bad_case {
    const char *json; /* single-quoted */
    int code;
    const char *field;
    const char *part; /* a piece of the message after "field: " */
} bad_case_t;

static const bad_case_t bad_cases[] = {
    /* Non-finite numbers: 1e999 is what JSON has instead of Inf. */
    {"{" BASE ",'media':[{'sigma_s':[0.3,1e999,0.3]}]}", XS_EINVALID_FIELD, "media[0].sigma_s[1]",
     "must be finite and >= 0, got inf"},
    {"{" BASE ",'media':[{'sigma_a':[-1e999,0,0]}]}", XS_EINVALID_FIELD, "media[0].sigma_a[0]",
     "must be finite and >= 0, got -inf"},
    {"{'film':{'width':1e999,'height':6}," CAM "}", XS_EINVALID_FIELD, "film.width",
     "must be an integer in 1..16384, got inf"},
    {"{" BASE "," MATS ",'shapes':[" SPHERE("") ",{'type':'sphere','center':[0,0,0],"
                                                "'radius':1e999,'material':'red'}]}",
     XS_EINVALID_FIELD, "shapes[1].radius", "must be finite and > 0, got inf"},
    {"{" BASE ",'lights':[{'type':'point','position':[1e400,0,0],'intensity':[1,1,1]}]}",
     XS_EINVALID_FIELD, "lights[0].position[0]", "must be a finite number, got inf"},

    /* Negative or zero sizes and densities. */
    {"{" BASE "," MATS ",'shapes':[" SPHERE("") ",{'type':'sphere','center':[0,0,0],"
                                                "'radius':-1,'material':'red'}]}",
     XS_EINVALID_FIELD, "shapes[1].radius", "must be finite and > 0, got -1"},
    {"{" BASE "," MATS ",'shapes':[{'type':'sphere','center':[0,0,0],'radius':0,"
     "'material':'red'}]}",
     XS_EINVALID_FIELD, "shapes[0].radius", "must be finite and > 0, got 0"},
    {"{" BASE ",'media':[{'density':{'type':'constant','value':-0.5}}]}", XS_EINVALID_FIELD,
     "media[0].density.value", "must be finite and >= 0, got -0.5"},
    {"{" BASE ",'media':[{},{'density':{'type':'blobs','blobs':[{'center':[0,0,0],'radius':1},"
     "{'center':[0,0,0],'radius':1,'density':-2}]}}]}",
     XS_EINVALID_FIELD, "media[1].density.blobs[1].density", "must be finite and >= 0, got -2"},
    {"{" BASE ",'media':[{'density':{'type':'height_exp','base':-1}}]}", XS_EINVALID_FIELD,
     "media[0].density.base", "must be finite and >= 0"},
    {"{" BASE ",'media':[{'density':{'type':'grid','file':'assets/cloud.nvdb','scale':-1}}]}",
     XS_EINVALID_FIELD, "media[0].density.scale", "must be finite and >= 0"},
    {"{" BASE ",'media':[{'density':{'type':'blobs','blobs':[{'center':[0,0,0],'radius':0}]}}]}",
     XS_EINVALID_FIELD, "media[0].density.blobs[0].radius", "must be finite and > 0, got 0"},
    {"{" BASE ",'media':[{'emission':[0,-1,0]}]}", XS_EINVALID_FIELD, "media[0].emission[1]",
     "must be finite and >= 0"},
    {"{" BASE ",'lights':[{'type':'point','position':[0,0,0],'intensity':[1,-1,1]}]}",
     XS_EINVALID_FIELD, "lights[0].intensity[1]", "must be finite and >= 0, got -1"},

    /* Materials and references to them. */
    {"{" BASE "," MATS ",'shapes':[{'type':'sphere','center':[0,0,0],'radius':1,"
     "'material':'blue'}]}",
     XS_EINVALID_FIELD, "shapes[0].material", "unknown material \"blue\""},
    {"{" BASE ",'shapes':[" SPHERE("") "]}", XS_EINVALID_FIELD, "shapes[0].material",
     "unknown material \"red\" (the scene defines no materials)"},
    {"{" BASE "," MATS ",'shapes':[{'type':'sphere','center':[0,0,0],'radius':1}]}",
     XS_EMISSING_FIELD, "shapes[0].material", "is required"},
    {"{" BASE "," MATS ",'shapes':[{'type':'sphere','center':[0,0,0],'radius':1,'material':3}]}",
     XS_EINVALID_FIELD, "shapes[0].material", "must be a string, got 3"},
    {"{" BASE ",'materials':{'red':{'type':'metal'}}}", XS_EINVALID_FIELD, "materials.red.type",
     "unknown material type \"metal\" (expected diffuse, conductor, dielectric, plastic, "
     "emissive)"},
    {"{" BASE ",'materials':{'red':{'albedo':[1,1,1]}}}", XS_EMISSING_FIELD, "materials.red.type",
     "is required"},
    {"{" BASE ",'materials':{'red':{'type':1}}}", XS_EINVALID_FIELD, "materials.red.type",
     "must be a string, got 1"},
    {"{" BASE ",'materials':{'red':{'type':'diffuse','albedo':[1.5,0,0]}}}", XS_EINVALID_FIELD,
     "materials.red.albedo[0]", "must be finite and in [0, 1], got 1.5"},
    {"{" BASE ",'materials':{'m':{'type':'conductor','roughness':2}}}", XS_EINVALID_FIELD,
     "materials.m.roughness", "must be finite and in [0, 1], got 2"},
    {"{" BASE ",'materials':{'g':{'type':'dielectric','ior':0}}}", XS_EINVALID_FIELD,
     "materials.g.ior", "must be finite and > 0, got 0"},
    {"{" BASE ",'materials':{'lamp':{'type':'emissive'}}}", XS_EMISSING_FIELD,
     "materials.lamp.radiance", "is required"},
    {"{" BASE ",'materials':{'red':{'type':'diffuse'},'red':{'type':'plastic'}}}",
     XS_EINVALID_FIELD, "materials.red", "is defined more than once"},
    {"{" BASE ",'materials':{'':{'type':'diffuse'}}}", XS_EINVALID_FIELD, "materials",
     "a material name must not be empty"},
    {"{" BASE ",'materials':[]}", XS_EINVALID_FIELD, "materials",
     "must be an object, got an array"},
    {"{" BASE ",'materials':{'red':'diffuse'}}", XS_EINVALID_FIELD, "materials.red",
     "must be an object, got a string"},

    /* Film limits. */
    {"{'film':{'width':100000,'height':6}," CAM "}", XS_ETOO_LARGE, "film.width",
     "must be an integer in 1..16384, got 100000"},
    {"{'film':{'width':8,'height':16385}," CAM "}", XS_ETOO_LARGE, "film.height",
     "must be an integer in 1..16384, got 16385"},
    {"{'film':{'width':0,'height':6}," CAM "}", XS_EINVALID_FIELD, "film.width",
     "must be an integer in 1..16384, got 0"},
    {"{'film':{'width':8,'height':2.5}," CAM "}", XS_EINVALID_FIELD, "film.height",
     "must be an integer in 1..16384, got 2.5"},
    {"{'film':{'width':8,'height':6,'seed':-1}," CAM "}", XS_EINVALID_FIELD, "film.seed",
     "must be an integer in 0..9007199254740991, got -1"},
    {"{'film':{'width':8}," CAM "}", XS_EMISSING_FIELD, "film.height", "is required"},

    /* Wrong JSON types. */
    {"{'film':{'width':'512','height':6}," CAM "}", XS_EINVALID_FIELD, "film.width",
     "must be an integer in 1..16384, got a string"},
    {"{" BASE "," MATS ",'shapes':[{'type':'sphere','center':[0,0,0],'radius':'1',"
     "'material':'red'}]}",
     XS_EINVALID_FIELD, "shapes[0].radius", "must be finite and > 0, got a string"},
    {"{'film':{'width':8,'height':6},'camera':{'eye':[0,'1',5],'look_at':[0,0,0],"
     "'fov_deg':40}}",
     XS_EINVALID_FIELD, "camera.eye[1]", "must be a finite number, got a string"},
    {"{'film':{'width':8,'height':6},'camera':{'eye':[0,1],'look_at':[0,0,0],'fov_deg':40}}",
     XS_EINVALID_FIELD, "camera.eye", "must be an array of 3 numbers, got 2 elements"},
    {"{'film':{'width':8,'height':6},'camera':{'eye':[0,0,5],'look_at':3,'fov_deg':40}}",
     XS_EINVALID_FIELD, "camera.look_at", "must be an array of 3 numbers, got 3"},
    {"{'film':{'width':8,'height':6},'camera':{'eye':[0,0,5],'look_at':[0,0,0],"
     "'fov_deg':true}}",
     XS_EINVALID_FIELD, "camera.fov_deg", "got a boolean"},
    {"{'film':{'width':null,'height':6}," CAM "}", XS_EINVALID_FIELD, "film.width", "got null"},
    {"{'film':[8,6]," CAM "}", XS_EINVALID_FIELD, "film", "must be an object, got an array"},
    {"{" BASE ",'shapes':{}}", XS_EINVALID_FIELD, "shapes", "must be an array, got an object"},
    {"{" BASE ",'shapes':[1]}", XS_EINVALID_FIELD, "shapes[0]", "must be an object, got 1"},
    {"[]", XS_EINVALID_FIELD, "", "the scene must be a JSON object"},
    {"{" BASE ",'media':[{'density':{'type':'noise','octaves':'4'}}]}", XS_EINVALID_FIELD,
     "media[0].density.octaves", "must be an integer in 1..16, got a string"},

    /* Unknown and repeated keys. */
    {"{" BASE ",'shapez':[]}", XS_EUNKNOWN_FIELD, "shapez",
     "unknown field (expected one of: film, camera, materials, shapes, lights, media, "
     "integrator)"},
    {"{'Film':{'width':8,'height':6}," CAM "}", XS_EUNKNOWN_FIELD, "Film", "unknown field"},
    {"{'film':{'widht':8,'height':6}," CAM "}", XS_EUNKNOWN_FIELD, "film.widht",
     "unknown field (expected one of: width, height, seed)"},
    {"{" BASE "," MATS ",'shapes':[" SPHERE(",'edge_u':[1,0,0]") "]}", XS_EUNKNOWN_FIELD,
     "shapes[0].edge_u",
     "unknown field for a sphere (expected one of: type, center, radius, material)"},
    {"{" BASE ",'materials':{'red':{'type':'diffuse','ior':1.5}}}", XS_EUNKNOWN_FIELD,
     "materials.red.ior", "unknown field for a diffuse material"},
    {"{" BASE ",'lights':[{'type':'point','position':[0,0,0],'intensity':[1,1,1],"
     "'radius':1}]}",
     XS_EUNKNOWN_FIELD, "lights[0].radius", "unknown field for a point light"},
    {"{" BASE ",'media':[{'density':{'type':'constant','valu':2}}]}", XS_EUNKNOWN_FIELD,
     "media[0].density.valu", "unknown field for a constant density"},
    {"{" BASE ",'media':[{'sigma':[1,1,1]}]}", XS_EUNKNOWN_FIELD, "media[0].sigma",
     "unknown field for a medium"},
    {"{" BASE ",'integrator':{'spp':4}}", XS_EUNKNOWN_FIELD, "integrator.spp",
     "unknown field (expected one of: max_depth, rr_depth, method, step, sample_clamp_direct, "
     "sample_clamp_indirect, filter_glossy, estimator, light_tracing, light_paths)"},
    {"{" BASE ",'integrator':{'light_tracing':'on'}}", XS_EINVALID_FIELD,
     "integrator.light_tracing", "unknown integrator light_tracing \"on\" (expected auto, off)"},
    {"{" BASE ",'integrator':{'light_paths':0}}", XS_EINVALID_FIELD, "integrator.light_paths",
     "must be finite and in (0, 64], got 0"},
    {"{" BASE ",'integrator':{'light_paths':100}}", XS_EINVALID_FIELD, "integrator.light_paths",
     "must be finite and in (0, 64], got 100"},
    {"{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'assets/bunny.ply','material':'red',"
     "'transform':{'rotate':[0,1,0]}}]}",
     XS_EUNKNOWN_FIELD, "shapes[0].transform.rotate", "unknown field"},
    {"{'film':{'width':8,'width':9,'height':6}," CAM "}", XS_EINVALID_FIELD, "film.width",
     "is given more than once"},

    /* Required sections. */
    {"{" CAM "}", XS_EMISSING_FIELD, "film", "is required"},
    {"{" FILM "}", XS_EMISSING_FIELD, "camera", "is required"},
    {"{" FILM ",'camera':{'eye':[0,0,5],'look_at':[0,0,0]}}", XS_EMISSING_FIELD, "camera.fov_deg",
     "is required"},
    {"{" BASE "," MATS ",'shapes':[{'center':[0,0,0],'radius':1,'material':'red'}]}",
     XS_EMISSING_FIELD, "shapes[0].type", "is required"},

    /* Camera geometry. */
    {"{" FILM ",'camera':{'eye':[0,0,5],'look_at':[0,0,0],'fov_deg':180}}", XS_EINVALID_FIELD,
     "camera.fov_deg", "must be finite and in (0, 180), got 180"},
    {"{" FILM ",'camera':{'eye':[0,0,5],'look_at':[0,0,0],'fov_deg':0}}", XS_EINVALID_FIELD,
     "camera.fov_deg", "must be finite and in (0, 180), got 0"},
    {"{" FILM ",'camera':{'eye':[1,2,3],'look_at':[1,2,3],'fov_deg':40}}", XS_EINVALID_FIELD,
     "camera.look_at", "must differ from camera.eye"},
    {"{" FILM ",'camera':{'eye':[0,5,0],'look_at':[0,0,0],'fov_deg':40}}", XS_EINVALID_FIELD,
     "camera.up", "must not be parallel to the view direction"},
    {"{" FILM ",'camera':{'eye':[0,0,5],'look_at':[0,0,0],'up':[0,0,0],'fov_deg':40}}",
     XS_EINVALID_FIELD, "camera.up", "must be non-zero"},

    /* Lights. */
    {"{" BASE ",'lights':[{'type':'area'}]}", XS_EINVALID_FIELD, "lights[0].type",
     "unknown light type \"area\" (expected point, spot, quad, directional, environment)"},
    {"{" BASE ",'lights':[{'type':'spot','position':[0,0,0],'direction':[0,-1,0],"
     "'intensity':[1,1,1],'cone_deg':0}]}",
     XS_EINVALID_FIELD, "lights[0].cone_deg", "must be finite and in (0, 90], got 0"},
    {"{" BASE ",'lights':[{'type':'spot','position':[0,0,0],'direction':[0,-1,0],"
     "'intensity':[1,1,1],'cone_deg':91}]}",
     XS_EINVALID_FIELD, "lights[0].cone_deg", "must be finite and in (0, 90], got 91"},
    {"{" BASE ",'lights':[{'type':'spot','position':[0,0,0],'direction':[0,-1,0],"
     "'intensity':[1,1,1],'cone_deg':25,'falloff_deg':30}]}",
     XS_EINVALID_FIELD, "lights[0].falloff_deg", "must be <= cone_deg (25), got 30"},
    {"{" BASE ",'lights':[{'type':'spot','position':[0,0,0],'direction':[0,-1,0],"
     "'intensity':[1,1,1],'cone_deg':25,'falloff_deg':-1}]}",
     XS_EINVALID_FIELD, "lights[0].falloff_deg", "must be finite and >= 0, got -1"},
    {"{" BASE ",'lights':[{'type':'spot','position':[0,0,0],'direction':[0,0,0],"
     "'intensity':[1,1,1],'cone_deg':25}]}",
     XS_EINVALID_FIELD, "lights[0].direction", "must be non-zero"},
    {"{" BASE ",'lights':[{'type':'environment','radiance':[1,1,1]},{'type':'directional',"
     "'direction':[0,0,0],'irradiance':[1,1,1]}]}",
     XS_EINVALID_FIELD, "lights[1].direction", "must be non-zero"},
    {"{" BASE ",'lights':[{'type':'quad','origin':[0,0,0],'edge_u':[1,0,0],'edge_v':[0,0,0],"
     "'radiance':[1,1,1]}]}",
     XS_EINVALID_FIELD, "lights[0].edge_v", "must be non-zero"},
    {"{" BASE ",'lights':[{'type':'environment'}]}", XS_EMISSING_FIELD, "lights[0].radiance",
     "is required"},

    /* Quads. */
    {"{" BASE "," MATS ",'shapes':[{'type':'quad','origin':[0,0,0],'edge_u':[0,0,0],"
     "'edge_v':[0,0,1],'material':'red'}]}",
     XS_EINVALID_FIELD, "shapes[0].edge_u", "must be non-zero"},
    {"{" BASE "," MATS ",'shapes':[{'type':'quad','origin':[0,0,0],'edge_u':[1,2,3],"
     "'edge_v':[-2,-4,-6],'material':'red'}]}",
     XS_EINVALID_FIELD, "shapes[0].edge_v", "must not be parallel to edge_u"},
    {"{" BASE "," MATS ",'shapes':[{'type':'cube','material':'red'}]}", XS_EINVALID_FIELD,
     "shapes[0].type", "unknown shape type \"cube\" (expected sphere, quad, mesh)"},

    /* Mesh transforms. */
    {"{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'assets/bunny.ply','material':'red',"
     "'transform':{'scale':0}}]}",
     XS_EINVALID_FIELD, "shapes[0].transform.scale", "must be finite and > 0, got 0"},
    {"{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'assets/bunny.ply','material':'red',"
     "'transform':{'scale':-2}}]}",
     XS_EINVALID_FIELD, "shapes[0].transform.scale", "must be finite and > 0, got -2"},
    {"{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'assets/bunny.ply','material':'red',"
     "'transform':{'scale':[1,-2,1]}}]}",
     XS_EINVALID_FIELD, "shapes[0].transform.scale[1]", "must be finite and > 0, got -2"},
    {"{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'assets/bunny.ply','material':'red',"
     "'transform':{'scale':'big'}}]}",
     XS_EINVALID_FIELD, "shapes[0].transform.scale", "got a string"},
    {"{" BASE "," MATS ",'shapes':[{'type':'mesh','material':'red'}]}", XS_EMISSING_FIELD,
     "shapes[0].file", "is required"},

    /* Media. */
    {"{" BASE ",'media':[{'bounds':{'min':[-1,3,-1],'max':[1,3,1]}}]}", XS_EINVALID_FIELD,
     "media[0].bounds.max[1]", "must be > min[1] (3) on the y axis, got 3"},
    {"{" BASE ",'media':[{'bounds':{'min':[0,0,0]}}]}", XS_EMISSING_FIELD, "media[0].bounds.max",
     "is required"},
    {"{" BASE ",'media':[{'g':1}]}", XS_EINVALID_FIELD, "media[0].g",
     "must be finite and in (-1, 1), got 1"},
    {"{" BASE ",'media':[{'g':-1}]}", XS_EINVALID_FIELD, "media[0].g",
     "must be finite and in (-1, 1), got -1"},
    {"{" BASE ",'media':[{'density':{'type':'fog'}}]}", XS_EINVALID_FIELD, "media[0].density.type",
     "unknown density type \"fog\" (expected constant, height_exp, linear, noise, blobs, grid)"},
    {"{" BASE ",'media':[{'density':{'value':2}}]}", XS_EMISSING_FIELD, "media[0].density.type",
     "is required"},
    {"{" BASE ",'media':[{'density':{'type':'noise','octaves':17}}]}", XS_ETOO_LARGE,
     "media[0].density.octaves", "must be an integer in 1..16, got 17"},
    {"{" BASE ",'media':[{'density':{'type':'noise','octaves':0}}]}", XS_EINVALID_FIELD,
     "media[0].density.octaves", "must be an integer in 1..16, got 0"},
    {"{" BASE ",'media':[{'density':{'type':'noise','frequency':0}}]}", XS_EINVALID_FIELD,
     "media[0].density.frequency", "must be finite and > 0, got 0"},
    {"{" BASE ",'media':[{'density':{'type':'blobs','blobs':[]}}]}", XS_EINVALID_FIELD,
     "media[0].density.blobs", "must be a non-empty array"},
    {"{" BASE ",'media':[{'density':{'type':'blobs'}}]}", XS_EMISSING_FIELD,
     "media[0].density.blobs", "is required"},
    {"{" BASE ",'media':[{'density':{'type':'grid'}}]}", XS_EMISSING_FIELD, "media[0].density.file",
     "is required"},
    {"{" BASE ",'media':[{'density':{'type':'linear'}}]}", XS_EMISSING_FIELD,
     "media[0].density.gradient", "is required"},

    /* Integrator. */
    {"{" BASE ",'integrator':{'method':'euler'}}", XS_EINVALID_FIELD, "integrator.method",
     "unknown integrator method \"euler\" (expected tracking, marching)"},
    {"{" BASE ",'integrator':{'estimator':'brute'}}", XS_EINVALID_FIELD, "integrator.estimator",
     "unknown integrator estimator \"brute\" (expected production, reference)"},
    {"{" BASE ",'integrator':{'estimator':1}}", XS_EINVALID_FIELD, "integrator.estimator",
     "must be a string"},
    {"{" BASE ",'integrator':{'max_depth':0}}", XS_EINVALID_FIELD, "integrator.max_depth",
     "must be an integer in 1..1000000, got 0"},
    {"{" BASE ",'integrator':{'max_depth':2000000}}", XS_ETOO_LARGE, "integrator.max_depth",
     "must be an integer in 1..1000000, got 2000000"},
    {"{" BASE ",'integrator':{'rr_depth':-1}}", XS_EINVALID_FIELD, "integrator.rr_depth",
     "must be an integer in 0..1000000, got -1"},
    {"{" BASE ",'integrator':{'step':0}}", XS_EINVALID_FIELD, "integrator.step",
     "must be finite and > 0, got 0"},

    /* Broken JSON. */
    {"{'film':{'width':5 'height':3}}", XS_EBAD_JSON, "", "invalid JSON at line 1, column 20"},
    {"{" BASE "} trailing", XS_EBAD_JSON, "", "invalid JSON at line 1, column"},
    {"", XS_EBAD_JSON, "", "invalid JSON at line 1, column 1 (unexpected end of text)"},
    {"   \n  ", XS_EBAD_JSON, "", "invalid JSON at line 2, column 3 (unexpected end of text)"},
};

static void test_bad_inputs(void)
{
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
        const bad_case_t *bc = &bad_cases[i];
        expect_bad(bc->json, bc->code, bc->field, bc->part);
    }
}

/* Files: missing, leaving the folder, or escaping through a symlink. */
static void test_bad_paths(void)
{
    char msg[PATH_MAX * 2];
    snprintf(msg, sizeof msg, "%s/assets/missing.ply: No such file or directory", scene_dir);
    expect_bad("{" BASE "," MATS
               ",'shapes':[" SPHERE("") ",{'type':'mesh','file':"
                                        "'assets/missing.ply','material':'red'}]}",
               XS_EBAD_FILE, "shapes[1].file", msg);

    snprintf(msg, sizeof msg, "\"../outside.ply\" leaves the scene root %s", scene_dir);
    expect_bad("{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'../outside.ply',"
               "'material':'red'}]}",
               XS_EBAD_PATH, "shapes[0].file", msg);

    snprintf(msg, sizeof msg, "\"../../../../../../etc/passwd\" leaves the scene root %s",
             scene_dir);
    expect_bad("{" BASE "," MATS ",'shapes':[{'type':'mesh','file':"
               "'../../../../../../etc/passwd','material':'red'}]}",
               XS_EBAD_PATH, "shapes[0].file", msg);

    snprintf(msg, sizeof msg, "\"assets/evil.ply\" leaves the scene root %s", scene_dir);
    expect_bad("{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'assets/evil.ply',"
               "'material':'red'}]}",
               XS_EBAD_PATH, "shapes[0].file", msg);

    snprintf(msg, sizeof msg, "%s/assets: not a regular file", scene_dir);
    expect_bad("{" BASE ",'media':[{'density':{'type':'grid','file':'assets'}}]}", XS_EBAD_FILE,
               "media[0].density.file", msg);
    snprintf(msg, sizeof msg, "%s/none.nvdb: No such file or directory", scene_dir);
    expect_bad("{" BASE ",'media':[{'density':{'type':'grid','file':'none.nvdb'}}]}", XS_EBAD_FILE,
               "media[0].density.file", msg);
    snprintf(msg, sizeof msg, "\"/etc/hostname\" leaves the scene root %s", scene_dir);
    expect_bad("{" BASE ",'media':[{'density':{'type':'grid','file':'/etc/hostname'}}]}",
               XS_EBAD_PATH, "media[0].density.file", msg);
    expect_bad("{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'','material':'red'}]}",
               XS_EINVALID_FIELD, "shapes[0].file", "must be a non-empty path");

    /* An absolute path inside the root is accepted. */
    char json[PATH_MAX * 2], want[PATH_MAX];
    snprintf(want, sizeof want, "%s/assets/bunny.ply", scene_dir);
    snprintf(json, sizeof json,
             "{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'%s','material':'red'}]}", want);
    xs_scene_t *s = parse_ok(json);
    if (s)
        XS_CHECK_STR(s->shapes[0].file, want);
    xs_scene_free(s);

    /* With neither folder nor root, a scene may not name files at all. */
    char *text = dq("{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'assets/bunny.ply',"
                    "'material':'red'}]}");
    xs_error_t err = {0};
    s = NULL;
    XS_CHECK_INT(xs_scene_parse(text, strlen(text), NULL, NULL, &s, &err), XS_EBAD_PATH);
    XS_CHECK_STR(err.field, "shapes[0].file");
    XS_CHECK(s == NULL);
    /* With only a root, relative paths resolve against it. */
    XS_CHECK_INT(xs_scene_parse(text, strlen(text), NULL, scene_dir, &s, NULL), 0);
    if (s) {
        XS_CHECK_STR(s->shapes[0].file, want);
        XS_CHECK_STR(s->base_dir, scene_dir);
    }
    xs_scene_free(s);
    free(text);
}

/* Writes {"_s": "\"[[[...", "_n": [[...]]} with `arrays` nested arrays: depth arrays + 1. */
static size_t nested_note(char *buf, size_t size, int arrays)
{
    int n = snprintf(buf, size, "{\"_s\": \"\\\"[[[[[[[[[[{{{{\", \"_n\": ");
    size_t len = (size_t)n;
    for (int i = 0; i < arrays && len + 3 < size; i++)
        buf[len++] = '[';
    for (int i = 0; i < arrays && len + 3 < size; i++)
        buf[len++] = ']';
    buf[len++] = '}';
    buf[len] = '\0';
    return len;
}

/* 100000 levels of nesting are refused before cJSON recurses into them. */
static void test_deep_nesting(void)
{
    const size_t depth = 100000;
    char *deep = malloc(2 * depth + 1);
    if (!deep)
        abort();
    memset(deep, '[', depth);
    memset(deep + depth, ']', depth);
    deep[2 * depth] = '\0';
    expect_bad_text(deep, 2 * depth, XS_ETOO_LARGE, "",
                    "JSON nested deeper than 64 levels at line 1, column 65");
    /* Unbalanced, unterminated nesting is refused the same way. */
    expect_bad_text(deep, depth, XS_ETOO_LARGE, "", "nested deeper than 64 levels");
    memset(deep, '{', depth);
    expect_bad_text(deep, depth, XS_ETOO_LARGE, "", "nested deeper than 64 levels");
    free(deep);

    /* Exactly 64 levels pass the scan (then fail later for a missing film); 65 do not.
     * Brackets inside strings do not count, even after escaped quotes. */
    char text[512];
    size_t n = nested_note(text, sizeof text, 63);
    expect_bad_text(text, n, XS_EMISSING_FIELD, "film", "is required");
    n = nested_note(text, sizeof text, 64);
    expect_bad_text(text, n, XS_ETOO_LARGE, "", "nested deeper than 64 levels");
}

/* A scene cut short anywhere is bad JSON with a position; the text need not end in NUL. */
static void test_truncated(void)
{
    char *full = dq(example_scene);
    size_t len = strlen(full);
    /* Every prefix that leaves an object open. */
    for (size_t cut = 0; cut < len - 2; cut += 7) {
        char *copy = malloc(cut + 1); /* no terminator: ASan catches any read past cut */
        if (!copy)
            abort();
        memcpy(copy, full, cut);
        xs_error_t err = {0};
        xs_scene_t *s = NULL;
        int rc = xs_scene_parse(copy, cut, scene_dir, NULL, &s, &err);
        XS_CHECK_INT(rc, XS_EBAD_JSON);
        XS_CHECK(s == NULL);
        XS_CHECK(strncmp(err.message, "invalid JSON at line ", 21) == 0);
        free(copy);
    }
    /* A cut in the middle of line 7 ("    'chrome': ...") reports the end of the text. */
    const char *chrome = strstr(full, "\"chrome\"");
    size_t cut = (size_t)(chrome - full) + 12;
    expect_bad_text(full, cut, XS_EBAD_JSON, "",
                    "invalid JSON at line 7, column 17 (unexpected end of text)");

    /* A NUL byte inside the given length is an error, not the end of the document. */
    char nul[] = "{\"film\": {\"width\": 8, \"height\": 6}}\0garbage";
    expect_bad_text(nul, sizeof nul - 1, XS_EBAD_JSON, "", "NUL byte");
    free(full);
}

/* Arrays longer than XS_SCENE_MAX_OBJECTS and files over 64 MiB are too large. */
static void test_limits(void)
{
    size_t n = XS_SCENE_MAX_OBJECTS + 1;
    const char head[] = "{\"film\":{\"width\":8,\"height\":6},\"camera\":{\"eye\":[0,0,5],"
                        "\"look_at\":[0,0,0],\"fov_deg\":40},\"lights\":[";
    size_t cap = sizeof head + n * 3 + 8, len = sizeof head - 1;
    char *text = malloc(cap);
    if (!text)
        abort();
    memcpy(text, head, len);
    for (size_t i = 0; i < n; i++) {
        memcpy(text + len, i ? ",{}" : "{}", i ? 3 : 2);
        len += i ? 3 : 2;
    }
    memcpy(text + len, "]}", 2);
    len += 2;
    expect_bad_text(text, len, XS_ETOO_LARGE, "lights", "has 100001 entries; the limit is 100000");
    free(text);

    /* A sparse file just over the limit is refused without reading it. */
    char path[PATH_MAX];
    in_tmp(path, "huge.json");
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    XS_CHECK(fd >= 0);
    if (fd >= 0) {
        XS_CHECK_INT(ftruncate(fd, ((off_t)64 << 20) + 1), 0);
        close(fd);
    }
    xs_error_t err = {0};
    xs_scene_t *s = (xs_scene_t *)&err;
    XS_CHECK_INT(xs_scene_load_file(path, NULL, &s, &err), XS_ETOO_LARGE);
    XS_CHECK(s == NULL);
    XS_CHECK_STR(err.field, path);
    XS_CHECK_CONTAINS(err.message, "is 67108865 bytes");
    unlink(path);
}

/* load_file: missing files, folders, and the root argument. */
static void test_load_file(void)
{
    char path[PATH_MAX], msg[PATH_MAX * 2];
    xs_error_t err = {0};
    xs_scene_t *s = NULL;
    in_tmp(path, "nope.json");
    XS_CHECK_INT(xs_scene_load_file(path, NULL, &s, &err), XS_EBAD_FILE);
    XS_CHECK_STR(err.field, path);
    snprintf(msg, sizeof msg, "%s: No such file or directory", path);
    XS_CHECK_STR(err.message, msg);

    xs_error_clear(&err);
    XS_CHECK_INT(xs_scene_load_file(scene_dir, NULL, &s, &err), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "not a regular file");

    /* A scene in a sub-folder reaching up to the shared assets: only allowed when the root
     * is the parent folder. */
    char *json = dq("{" BASE "," MATS ",'shapes':[{'type':'mesh','file':'../assets/bunny.ply',"
                    "'material':'red'}]}");
    snprintf(path, sizeof path, "%s/sub/s.json", scene_dir);
    write_text(path, json);
    free(json);

    char sub[PATH_MAX];
    snprintf(sub, sizeof sub, "%s/sub", scene_dir);
    xs_error_clear(&err);
    XS_CHECK_INT(xs_scene_load_file(path, NULL, &s, &err), XS_EBAD_PATH);
    XS_CHECK_STR(err.field, "shapes[0].file");
    snprintf(msg, sizeof msg, "shapes[0].file: \"../assets/bunny.ply\" leaves the scene root %s",
             sub);
    XS_CHECK_STR(err.message, msg);

    xs_error_clear(&err);
    XS_CHECK_INT(xs_scene_load_file(path, scene_dir, &s, &err), 0);
    if (s) {
        XS_CHECK_STR(s->base_dir, sub);
        XS_CHECK_STR(s->root, scene_dir);
        snprintf(msg, sizeof msg, "%s/assets/bunny.ply", scene_dir);
        XS_CHECK_STR(s->shapes[0].file, msg);
    }
    xs_scene_free(s);

    /* A bad scene file reports its JSON position. */
    snprintf(path, sizeof path, "%s/broken.json", scene_dir);
    write_text(path, "{\n  \"film\": {\"width\": 8,\n  \"height\": }\n}\n");
    xs_error_clear(&err);
    s = NULL;
    XS_CHECK_INT(xs_scene_load_file(path, NULL, &s, &err), XS_EBAD_JSON);
    XS_CHECK_STR(err.message, "invalid JSON at line 3, column 13");
    unlink(path);
}

/* The job parser's entry point: a cJSON tree that is borrowed, not consumed. */
static void test_from_json(void)
{
    char *text = dq("{" BASE "," MATS ",'shapes':[" SPHERE("") "]}");
    cJSON *doc = cJSON_Parse(text);
    XS_CHECK(doc != NULL);
    xs_scene_t *s = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_scene_from_json(doc, scene_dir, NULL, &s, &err), 0);
    if (s) {
        XS_CHECK_INT(s->n_shapes, 1);
        XS_CHECK_INT(s->shapes[0].material, 0);
    }
    xs_scene_free(s);
    cJSON_Delete(doc);
    free(text);

    cJSON *num = cJSON_CreateNumber(3);
    s = (xs_scene_t *)&err;
    XS_CHECK_INT(xs_scene_from_json(num, scene_dir, NULL, &s, &err), XS_EINVALID_FIELD);
    XS_CHECK(s == NULL);
    cJSON_Delete(num);
    XS_CHECK_INT(xs_scene_from_json(NULL, NULL, NULL, &s, NULL), XS_EINVALID_FIELD);

    /* A base folder that does not exist is reported as such. */
    char missing[PATH_MAX];
    in_tmp(missing, "no-such-folder");
    text = dq("{" BASE "}");
    xs_error_clear(&err);
    XS_CHECK_INT(xs_scene_parse(text, strlen(text), missing, NULL, &s, &err), XS_EBAD_FILE);
    XS_CHECK_CONTAINS(err.message, "no-such-folder: No such file or directory");
    free(text);
    xs_scene_free(NULL);
}

/* ------------------------------------------------------------------------------------------
 * Hashes.
 */

typedef struct hashes {
    uint64_t all, geometry, camera;
} hashes_t;

/* Hashes of a single-quoted scene; all zero (and a failed check) if it does not parse. */
static hashes_t hash_of(const char *sq_json)
{
    hashes_t h = {0, 0, 0};
    xs_scene_t *s = parse_ok(sq_json);
    if (s) {
        h.all = xs_scene_hash(s);
        h.geometry = xs_scene_hash_geometry(s);
        h.camera = xs_scene_hash_camera(s);
    }
    xs_scene_free(s);
    return h;
}

/* Hashes of example_scene with one piece of text replaced. */
static hashes_t hash_edit(const char *from, const char *to)
{
    char *text = replace_once(example_scene, from, to);
    hashes_t h = hash_of(text);
    free(text);
    return h;
}

static void test_hashes(void)
{
    hashes_t a = hash_of(example_scene);
    XS_CHECK(a.all != 0 && a.geometry != 0 && a.camera != 0);
    XS_CHECK(a.all != a.geometry && a.all != a.camera && a.geometry != a.camera);

    /* Formatting, key order, number spelling, unnormalised directions and explicit defaults
     * do not matter. */
    hashes_t b = hash_of(example_permuted);
    XS_CHECK(a.all == b.all);
    XS_CHECK(a.geometry == b.geometry);
    XS_CHECK(a.camera == b.camera);

    /* A medium changes the full hash only. */
    hashes_t h = hash_edit("'sigma_s': [0.3, 0.3, 0.3]", "'sigma_s': [0.3, 0.3, 0.31]");
    XS_CHECK(h.all != a.all);
    XS_CHECK(h.geometry == a.geometry);
    XS_CHECK(h.camera == a.camera);
    h = hash_edit("'seed': 7", "'seed': 8");
    XS_CHECK(h.all != a.all && h.geometry == a.geometry && h.camera == a.camera);
    h = hash_edit("'bounds': {'min': [-5, 0, -5], 'max': [5, 3, 5]},", "");
    XS_CHECK(h.all != a.all && h.geometry == a.geometry && h.camera == a.camera);

    /* Lights, the film seed and the integrator likewise. */
    h = hash_edit("'intensity': [50, 50, 50]", "'intensity': [50, 50, 51]");
    XS_CHECK(h.all != a.all && h.geometry == a.geometry && h.camera == a.camera);
    h = hash_edit("'seed': 1", "'seed': 2");
    XS_CHECK(h.all != a.all && h.geometry == a.geometry && h.camera == a.camera);
    h = hash_edit("'max_depth': 8", "'max_depth': 9");
    XS_CHECK(h.all != a.all && h.geometry == a.geometry && h.camera == a.camera);
    /* The marching step only matters when marching. */
    h = hash_edit("'step': 0.05", "'step': 0.1");
    XS_CHECK(h.all == a.all);
    hashes_t m1 = hash_edit("'tracking'", "'marching'");
    char *marching = replace_once(example_scene, "'tracking'", "'marching'");
    char *marching2 = replace_once(marching, "'step': 0.05", "'step': 0.1");
    hashes_t m2 = hash_of(marching2);
    XS_CHECK(m1.all != a.all && m2.all != m1.all && m2.geometry == m1.geometry);
    free(marching2);
    free(marching);
    /* The estimator changes the full hash; naming the default changes nothing. */
    h = hash_edit("'method': 'tracking'", "'method': 'tracking', 'estimator': 'reference'");
    XS_CHECK(h.all != a.all && h.geometry == a.geometry && h.camera == a.camera);
    h = hash_edit("'method': 'tracking'", "'method': 'tracking', 'estimator': 'production'");
    XS_CHECK(h.all == a.all);

    /* The camera and the film size change the camera hash, not the geometry. */
    h = hash_edit("'fov_deg': 40", "'fov_deg': 41");
    XS_CHECK(h.all != a.all && h.camera != a.camera && h.geometry == a.geometry);
    h = hash_edit("'width': 512", "'width': 640");
    XS_CHECK(h.all != a.all && h.camera != a.camera && h.geometry == a.geometry);

    /* Shapes and materials change the geometry hash, not the camera. */
    h = hash_edit("'radius': 1", "'radius': 1.5");
    XS_CHECK(h.all != a.all && h.geometry != a.geometry && h.camera == a.camera);
    h = hash_edit("'albedo': [0.8, 0.1, 0.1]", "'albedo': [0.8, 0.1, 0.2]");
    XS_CHECK(h.all != a.all && h.geometry != a.geometry && h.camera == a.camera);
    h = hash_edit("'material': 'red'", "'material': 'floor'");
    XS_CHECK(h.all != a.all && h.geometry != a.geometry && h.camera == a.camera);
    h = hash_edit("'translate': [2, 0, 0]", "'translate': [2, 0, 1]");
    XS_CHECK(h.geometry != a.geometry);

    /* The mesh's bytes count, wherever the file lives. */
    char path[PATH_MAX], copy[PATH_MAX];
    snprintf(path, sizeof path, "%s/assets/bunny.ply", scene_dir);
    snprintf(copy, sizeof copy, "%s/assets/copy.ply", scene_dir);
    write_text(copy, tiny_ply);
    h = hash_edit("assets/bunny.ply", "assets/copy.ply");
    XS_CHECK(h.all == a.all && h.geometry == a.geometry);
    write_text(path, "ply\nformat ascii 1.0\nelement vertex 0\nend_header\n");
    h = hash_of(example_scene);
    XS_CHECK(h.all != a.all && h.geometry != a.geometry && h.camera == a.camera);
    write_text(path, tiny_ply);
    h = hash_of(example_scene);
    XS_CHECK(h.all == a.all && h.geometry == a.geometry);
    unlink(copy);

    /* Grid bytes are part of the full hash, not the geometry. */
    const char grid_scene[] = "{" BASE ",'media':[{'density':{'type':'grid',"
                              "'file':'assets/cloud.nvdb'}}]}";
    hashes_t g1 = hash_of(grid_scene);
    snprintf(path, sizeof path, "%s/assets/cloud.nvdb", scene_dir);
    write_text(path, "other grid bytes");
    hashes_t g2 = hash_of(grid_scene);
    XS_CHECK(g1.all != g2.all && g1.geometry == g2.geometry && g1.camera == g2.camera);

    XS_CHECK_INT(xs_scene_hash(NULL), 0);
    XS_CHECK_INT(xs_scene_hash_geometry(NULL), 0);
    XS_CHECK_INT(xs_scene_hash_camera(NULL), 0);
}

static void test_nul_escape(void)
{
    const char *js = "{\"film\": {\"width\": 8, \"height\": 8}, \"camera\": {\"eye\": [0, 0, 5],"
                     " \"look_at\": [0, 0, 0], \"fov_deg\": 40}, \"materials\": {\"m\": {\"type\":"
                     " \"diffuse\"}}, \"shapes\": [{\"type\": \"mesh\", \"file\":"
                     " \"a.ply\\u0000x\", \"material\": \"m\"}]}";
    xs_scene_t *s = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_scene_parse(js, strlen(js), "/tmp", "/tmp", &s, &err), XS_EBAD_JSON);
    XS_CHECK_CONTAINS(err.message, "\\u0000");
    XS_CHECK(s == NULL);
}

int main(void)
{
    setup();
    XS_RUN(test_full_example);
    XS_RUN(test_defaults);
    XS_RUN(test_notes);
    XS_RUN(test_bad_inputs);
    XS_RUN(test_bad_paths);
    XS_RUN(test_deep_nesting);
    XS_RUN(test_nul_escape);
    XS_RUN(test_truncated);
    XS_RUN(test_limits);
    XS_RUN(test_load_file);
    XS_RUN(test_from_json);
    XS_RUN(test_hashes);
    teardown();
    return xs_test_finish();
}
