/*
 * The scene: the in-memory form of SCENE.md's "Scene" JSON, shared by the worker (which
 * renders it) and the daemon (which validates jobs and hashes scenes but never renders).
 *
 * xs_scene_parse turns JSON text into an xs_scene_t and checks every field: finite numbers,
 * ranges, known names, references between objects, and file paths confined to the scene
 * root. On failure it fills xs_error_t with the exact field path, e.g.
 * "media[0].sigma_s[1]: must be finite and >= 0", and returns a negative code.
 * Parsing does no rendering and reads no asset file beyond checking that it exists and is a
 * regular file inside the root (mesh and grid contents are read by the worker).
 *
 * All strings and arrays inside an xs_scene_t are owned by it; xs_scene_free releases them.
 */
#ifndef XS_PROTO_SCENE_H
#define XS_PROTO_SCENE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/error.h"

/* Limits the parser enforces; the daemon may impose tighter ones. */
#define XS_SCENE_MAX_DIM 16384      /* film width and height */
#define XS_SCENE_MAX_OBJECTS 100000 /* materials, shapes, lights, media, blobs each */
#define XS_SCENE_MAX_DEPTH 1000000  /* integrator.max_depth and rr_depth */
#define XS_SCENE_MAX_OCTAVES 16     /* density.octaves */

typedef struct xs_vec3 {
    double x, y, z;
} xs_vec3_t;

typedef struct xs_film {
    int width, height;
    uint64_t seed;
} xs_film_t;

typedef struct xs_camera {
    xs_vec3_t eye, look_at, up;
    double fov_deg; /* vertical, in (0, 180) */
} xs_camera_t;

typedef enum xs_material_type {
    XS_MAT_DIFFUSE,    /* albedo */
    XS_MAT_CONDUCTOR,  /* albedo (reflectance at normal incidence), roughness in [0,1] */
    XS_MAT_DIELECTRIC, /* ior, roughness ignored (smooth glass), albedo = transmission tint */
    XS_MAT_PLASTIC,    /* albedo (diffuse base), roughness, ior of the clear coat */
    XS_MAT_EMISSIVE,   /* radiance; black, non-scattering surface that emits on both sides */
} xs_material_type_t;

typedef struct xs_material {
    char *name;
    xs_material_type_t type;
    xs_vec3_t albedo;   /* default (0.8, 0.8, 0.8); dielectric default (1, 1, 1) */
    double roughness;   /* default 0 for conductor, 0.2 for plastic */
    double ior;         /* default 1.5 */
    xs_vec3_t radiance; /* emissive only */
} xs_material_t;

typedef enum xs_shape_type {
    XS_SHAPE_SPHERE,
    XS_SHAPE_QUAD,
    XS_SHAPE_MESH,
} xs_shape_type_t;

/* Applied to mesh vertices in this order: scale, rotate about x then y then z, translate. */
typedef struct xs_transform {
    xs_vec3_t scale;      /* "scale": a number or [sx, sy, sz]; default 1 */
    xs_vec3_t rotate_deg; /* default 0 */
    xs_vec3_t translate;  /* default 0 */
} xs_transform_t;

typedef struct xs_shape {
    xs_shape_type_t type;
    int material; /* index into xs_scene_t.materials */
    /* sphere */
    xs_vec3_t center;
    double radius; /* > 0 */
    /* quad */
    xs_vec3_t origin, edge_u, edge_v;
    /* mesh */
    char *file; /* absolute, resolved path inside the scene root */
    xs_transform_t transform;
} xs_shape_t;

typedef enum xs_light_type {
    XS_LIGHT_POINT,
    XS_LIGHT_SPOT,
    XS_LIGHT_QUAD,
    XS_LIGHT_DIRECTIONAL,
    XS_LIGHT_ENVIRONMENT,
} xs_light_type_t;

typedef struct xs_light {
    xs_light_type_t type;
    xs_vec3_t position;   /* point, spot */
    xs_vec3_t direction;  /* spot (axis), directional (direction light travels); unit */
    xs_vec3_t intensity;  /* point, spot: W/sr */
    double cone_deg;      /* spot: half-angle of the cone, (0, 90] */
    double falloff_deg;   /* spot: width of the smooth edge inside the cone, [0, cone_deg] */
    xs_vec3_t origin;     /* quad */
    xs_vec3_t edge_u;     /* quad */
    xs_vec3_t edge_v;     /* quad; emits on the side of edge_u x edge_v */
    xs_vec3_t radiance;   /* quad, environment: W/(sr m^2) */
    xs_vec3_t irradiance; /* directional: W/m^2 */
} xs_light_t;

typedef enum xs_density_type {
    XS_DENSITY_CONSTANT,   /* value */
    XS_DENSITY_HEIGHT_EXP, /* base * exp(-falloff * (y - y0)) */
    XS_DENSITY_LINEAR,     /* max(0, offset + dot(gradient, x)) */
    XS_DENSITY_NOISE,      /* max(0, offset + amplitude * fbm(frequency * x)) */
    XS_DENSITY_BLOBS,      /* sum density * exp(-|x - c|^2 / r^2) */
    XS_DENSITY_GRID,       /* NanoVDB float grid, trilinear, times scale */
} xs_density_type_t;

typedef struct xs_blob {
    xs_vec3_t center;
    double radius;  /* > 0 */
    double density; /* >= 0 */
} xs_blob_t;

typedef struct xs_density {
    xs_density_type_t type;
    double value;                /* constant, >= 0; default 1 */
    double base, falloff, y0;    /* height_exp: base >= 0; falloff any finite */
    double offset;               /* linear, noise */
    xs_vec3_t gradient;          /* linear */
    int octaves;                 /* noise: 1..XS_SCENE_MAX_OCTAVES, default 4 */
    double frequency, amplitude; /* noise: frequency > 0 */
    uint64_t seed;               /* noise */
    xs_blob_t *blobs;            /* blobs */
    size_t n_blobs;
    char *file;   /* grid: absolute, resolved path inside the scene root */
    double scale; /* grid: density multiplier, >= 0, default 1 */
} xs_density_t;

typedef struct xs_medium {
    bool bounded;
    xs_vec3_t bmin, bmax;                 /* when bounded: bmin < bmax on every axis */
    xs_vec3_t sigma_a, sigma_s, emission; /* >= 0 each */
    double g;             /* Henyey-Greenstein, (-1, 1); the worker clamps to |g| <= 0.99 */
    xs_density_t density; /* default: constant 1 */
    /* "transform" (as a mesh's): places the medium's local frame, where its bounds and
     * density are given, in the world; sigma stays per world unit. */
    bool has_transform;
    xs_transform_t transform;
} xs_medium_t;

typedef enum xs_method {
    XS_METHOD_TRACKING,
    XS_METHOD_MARCHING,
} xs_method_t;

/* Which path tracer renders the scene: the production one (MIS, equiangular sampling, light
 * selection, majorant grid) or the brute-force reference that must agree with it in
 * expectation (worker/integrator_ref.c). */
typedef enum xs_estimator {
    XS_ESTIMATOR_PRODUCTION,
    XS_ESTIMATOR_REFERENCE,
} xs_estimator_t;

/* integrator.light_tracing: light tracing of caustics (worker/lighttrace.h). */
typedef enum xs_light_tracing {
    XS_LIGHT_TRACING_AUTO, /* on wherever point or spot lights can reach a glossy shape */
    XS_LIGHT_TRACING_OFF,
} xs_light_tracing_t;

typedef struct xs_integrator {
    int max_depth; /* >= 1; default 8 */
    int rr_depth;  /* >= 0; default 3 */
    xs_method_t method;
    double step; /* marching step, > 0; default 0.05 */
    /* Opt-in regularisation (biased; 0 = off, the default), named as in Cycles: the largest
     * RGB component one light contribution may have, for paths of at most one vertex
     * (direct) and longer ones (indirect); and how much glossy lobes are roughened after
     * diffuse or rough bounces (worker/integrator.h). */
    double sample_clamp_direct, sample_clamp_indirect;
    double filter_glossy;
    xs_estimator_t estimator;         /* default production */
    xs_light_tracing_t light_tracing; /* default auto */
    double light_paths;               /* light paths per camera sample, > 0; default 1 */
} xs_integrator_t;

/* "production" or "reference". */
const char *xs_estimator_name(xs_estimator_t e);

typedef struct xs_scene {
    xs_film_t film;
    xs_camera_t camera;
    xs_material_t *materials;
    size_t n_materials;
    xs_shape_t *shapes;
    size_t n_shapes;
    xs_light_t *lights;
    size_t n_lights;
    xs_medium_t *media;
    size_t n_media;
    xs_integrator_t integrator;
    char *root;     /* absolute scene root every file must stay inside */
    char *base_dir; /* absolute folder relative paths resolve against */
} xs_scene_t;

/*
 * Parses and validates a scene.
 *   json, len  the text (need not be NUL-terminated)
 *   base_dir   folder that relative asset paths resolve against (the scene file's folder)
 *   root       folder no asset may leave (after resolving symlinks); NULL means base_dir
 * On success *out owns a new scene. On failure returns a negative code, *out is NULL and err
 * (if given) names the field.
 */
int xs_scene_parse(const char *json, size_t len, const char *base_dir, const char *root,
                   xs_scene_t **out, xs_error_t *err);

/* Reads a scene file and parses it with base_dir = its folder. root NULL: the file's folder. */
int xs_scene_load_file(const char *path, const char *root, xs_scene_t **out, xs_error_t *err);

/* Same validation on an already parsed cJSON object (used by the job parser). The cJSON
 * pointer is borrowed for the call; declared as void * so this header needs no cJSON. */
int xs_scene_from_json(const void *cjson_obj, const char *base_dir, const char *root,
                       xs_scene_t **out, xs_error_t *err);

void xs_scene_free(xs_scene_t *scene);

/* Index of a material by name, or -1. */
int xs_scene_find_material(const xs_scene_t *scene, const char *name);

/* 64-bit FNV-1a style hashes of the parts of the scene that determine each result:
 * geometry (shapes, materials, their files' bytes), camera + film, and everything. */
uint64_t xs_scene_hash_geometry(const xs_scene_t *scene);
uint64_t xs_scene_hash_camera(const xs_scene_t *scene);
uint64_t xs_scene_hash(const xs_scene_t *scene);
/* Lights only: with geometry and camera it fixes the prepass's depth buffer and snapshot. */
uint64_t xs_scene_hash_lights(const xs_scene_t *scene);

/* Parses untrusted JSON text: the depth and NUL checks, then cJSON with the error position as
 * "invalid JSON at line L, column C". *out is a new cJSON item (declared void * to keep cJSON
 * out of this header; free it with cJSON_Delete). */
int xs_json_parse_untrusted(const char *json, size_t len, int max_depth, void **out,
                            xs_error_t *err);

/* For messages: what a JSON value is ("a string", "null", or the number itself), for
 * "..., got X"; json_item is a cJSON item. Returns buf or a static string. */
const char *xs_json_describe(char buf[48], const void *json_item);
/* Formats a NULL-terminated list of names as "a, b, c" into buf; returns buf. */
const char *xs_join_names(char *buf, size_t size, const char *const names[]);

/* Refuses a \u0000 escape inside a JSON string (cJSON would silently cut the string there,
 * so "a.ply\u0000x" would name a.ply): XS_EBAD_JSON with the line and column. */
int xs_json_nul_check(const char *text, size_t len, xs_error_t *err);

/*
 * Resolves `rel` (relative to base_dir, or absolute) and checks that the real path (symlinks
 * resolved) is a regular file inside root. On success *out_abs is a new malloc'd string.
 * `field` names the JSON field for the error message.
 */
int xs_path_confine(const char *base_dir, const char *root, const char *rel, const char *field,
                    char **out_abs, xs_error_t *err);

/*
 * Checks untrusted JSON text before cJSON parses it (cJSON recurses once per nesting level
 * and stops at a NUL byte): nesting deeper than max_depth is XS_ETOO_LARGE, a NUL byte is
 * XS_EBAD_JSON, each with its line and column. Brackets inside strings do not count.
 */
int xs_json_depth_check(const char *json, size_t len, int max_depth, xs_error_t *err);

#endif
