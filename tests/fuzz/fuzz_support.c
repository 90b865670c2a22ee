/*
 * Helpers for the fuzz targets; see fuzz_support.h. Everything here runs once per process or
 * is cheap enough to run once per input (the memory file is rewritten, never reopened).
 */
#include "tests/fuzz/fuzz_support.h"

#include <errno.h>
#include <ftw.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

void fuzz_fail(const char *file, int line, const char *what)
{
    fprintf(stderr, "%s:%d: fuzz check failed: %s\n", file, line, what);
    abort();
}

static char root_path[PATH_MAX];

static int remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    (void)sb;
    (void)flag;
    (void)ftw;
    remove(path);
    return 0;
}

static void remove_root(void)
{
    if (root_path[0])
        nftw(root_path, remove_entry, 16, FTW_DEPTH | FTW_PHYS);
}

/* root_path/rel into path (PATH_MAX bytes). */
static void entry_path(char *path, const char *rel)
{
    int n = snprintf(path, PATH_MAX, "%s/%s", root_path, rel);
    if (n < 0 || n >= PATH_MAX) {
        fprintf(stderr, "fuzz: scene root path too long\n");
        abort();
    }
}

static void put_file(const char *rel, const char *text)
{
    char path[PATH_MAX];
    entry_path(path, rel);
    FILE *f = fopen(path, "wb");
    if (!f || fputs(text, f) < 0 || fclose(f) != 0) {
        fprintf(stderr, "fuzz: cannot write %s: %s\n", path, strerror(errno));
        abort();
    }
}

static void put_dir(const char *rel)
{
    char path[PATH_MAX];
    entry_path(path, rel);
    if (mkdir(path, 0755) != 0) {
        fprintf(stderr, "fuzz: cannot create %s: %s\n", path, strerror(errno));
        abort();
    }
}

static void put_link(const char *rel, const char *target)
{
    char path[PATH_MAX];
    entry_path(path, rel);
    if (symlink(target, path) != 0) {
        fprintf(stderr, "fuzz: cannot link %s: %s\n", path, strerror(errno));
        abort();
    }
}

static const char small_scene[] =
    "{\"film\":{\"width\":8,\"height\":6,\"seed\":3},"
    "\"camera\":{\"eye\":[0,1,5],\"look_at\":[0,1,0],\"fov_deg\":40},"
    "\"materials\":{\"red\":{\"type\":\"diffuse\",\"albedo\":[0.8,0.1,0.1]}},"
    "\"shapes\":[{\"type\":\"sphere\",\"center\":[0,1,0],\"radius\":1,\"material\":\"red\"}],"
    "\"lights\":[{\"type\":\"point\",\"position\":[0,4,0],\"intensity\":[50,50,50]}],"
    "\"media\":[{\"bounds\":{\"min\":[-2,0,-2],\"max\":[2,2,2]},\"sigma_a\":[0.1,0.1,0.1],"
    "\"sigma_s\":[0.2,0.2,0.2],\"density\":{\"type\":\"grid\",\"file\":\"assets/fog.nvdb\"}}]}\n";

static const char mesh_scene[] =
    "{\"film\":{\"width\":4,\"height\":4},"
    "\"camera\":{\"eye\":[0,0,3],\"look_at\":[0,0,0],\"fov_deg\":50},"
    "\"materials\":{\"m\":{\"type\":\"plastic\",\"albedo\":[0.5,0.5,0.5]}},"
    "\"shapes\":[{\"type\":\"mesh\",\"file\":\"../assets/tri.ply\",\"material\":\"m\","
    "\"transform\":{\"scale\":2,\"rotate_deg\":[0,90,0],\"translate\":[0,0,-1]}}],"
    "\"lights\":[{\"type\":\"environment\",\"radiance\":[1,1,1]}]}\n";

static const char tri_ply[] = "ply\nformat ascii 1.0\nelement vertex 3\n"
                              "property float x\nproperty float y\nproperty float z\n"
                              "element face 1\nproperty list uchar int vertex_indices\n"
                              "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";

const char *fuzz_scene_root(void)
{
    if (root_path[0])
        return root_path;
    const char *tmp = getenv("TMPDIR");
    snprintf(root_path, sizeof root_path, "%s/xs-fuzz-root.XXXXXX", tmp && *tmp ? tmp : "/tmp");
    if (!mkdtemp(root_path)) {
        fprintf(stderr, "fuzz: cannot create a scene root: %s\n", strerror(errno));
        abort();
    }
    /* mkdtemp's answer may go through a symlink (TMPDIR=/tmp -> /private/tmp): the parsers
     * compare real paths, so hand them the real one. */
    char real[PATH_MAX];
    if (realpath(root_path, real))
        snprintf(root_path, sizeof root_path, "%s", real);
    atexit(remove_root);
    put_file("balls_a.json", small_scene);
    put_dir("sub");
    put_file("sub/room.json", mesh_scene);
    put_file("sub/broken.json", "{\"film\":");
    put_dir("assets");
    put_file("assets/tri.ply", tri_ply);
    put_file("assets/fog.nvdb", "NanoVDB0");
    put_dir("assets/dir");
    put_link("passwd", "/etc/passwd");
    put_link("loop", "loop");
    return root_path;
}

const char *fuzz_memfile(const uint8_t *data, size_t size)
{
    static int fd = -1;
    static char path[64];
    if (fd < 0) {
        fd = memfd_create("xs-fuzz-input", MFD_CLOEXEC);
        if (fd < 0) {
            fprintf(stderr, "fuzz: memfd_create: %s\n", strerror(errno));
            abort();
        }
        snprintf(path, sizeof path, "/proc/self/fd/%d", fd);
    }
    if (ftruncate(fd, 0) != 0) {
        fprintf(stderr, "fuzz: ftruncate: %s\n", strerror(errno));
        abort();
    }
    size_t done = 0;
    while (done < size) {
        ssize_t n = pwrite(fd, data + done, size - done, (off_t)done);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            fprintf(stderr, "fuzz: writing the memory file: %s\n", strerror(errno));
            abort();
        }
        done += (size_t)n;
    }
    return path;
}
