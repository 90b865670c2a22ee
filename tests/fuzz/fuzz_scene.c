/*
 * libFuzzer target for the scene parser and validator (proto/scene.c, proto/path.c): one
 * input is one scene file, parsed with the scratch scene root (fuzz_support.h) as both its
 * folder and its root, so asset paths meet real files, folders and symlinks.
 *
 * An accepted scene is walked the way the renderer reads it, to check the invariants
 * scene.h states (material indices in range, radii positive, grid and mesh files absolute and
 * inside the root) and to let the sanitizers see every allocation.
 */
#include <math.h>
#include <string.h>

#include "proto/error.h"
#include "proto/scene.h"

#include "tests/fuzz/fuzz_support.h"

static int inside(const char *path, const char *root)
{
    size_t n = strlen(root);
    return path && strncmp(path, root, n) == 0 && path[n] == '/';
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *root = fuzz_scene_root();
    xs_scene_t *scene = NULL;
    xs_error_t err = {0};
    int rc = xs_scene_parse((const char *)data, size, root, root, &scene, &err);
    if (rc < 0) {
        FUZZ_CHECK(scene == NULL);
        FUZZ_CHECK(strnlen(err.message, sizeof err.message) < sizeof err.message);
        return 0;
    }
    FUZZ_CHECK(rc == 0 && scene != NULL);
    FUZZ_CHECK(scene->film.width >= 1 && scene->film.height >= 1);
    for (size_t i = 0; i < scene->n_shapes; i++) {
        const xs_shape_t *s = &scene->shapes[i];
        FUZZ_CHECK(s->material >= 0 && (size_t)s->material < scene->n_materials);
        if (s->type == XS_SHAPE_SPHERE)
            FUZZ_CHECK(s->radius > 0 && isfinite(s->radius));
        if (s->type == XS_SHAPE_MESH)
            FUZZ_CHECK(inside(s->file, root));
    }
    for (size_t i = 0; i < scene->n_materials; i++)
        FUZZ_CHECK(xs_scene_find_material(scene, scene->materials[i].name) >= 0);
    for (size_t i = 0; i < scene->n_media; i++) {
        const xs_medium_t *m = &scene->media[i];
        FUZZ_CHECK(m->g > -1 && m->g < 1);
        if (m->density.type == XS_DENSITY_GRID)
            FUZZ_CHECK(inside(m->density.file, root));
        if (m->density.type == XS_DENSITY_BLOBS)
            FUZZ_CHECK(m->density.n_blobs == 0 || m->density.blobs != NULL);
    }
    (void)xs_scene_hash(scene);
    (void)xs_scene_hash_geometry(scene);
    (void)xs_scene_hash_camera(scene);
    (void)xs_scene_hash_lights(scene);
    xs_scene_free(scene);
    return 0;
}
