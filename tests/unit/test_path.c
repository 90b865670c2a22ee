/*
 * Unit tests for proto/path.c (xs_path_confine). Each run builds its own folder tree under a
 * fresh mkdtemp directory: a scene root with files, a sub-folder, a directory, symlinks that
 * stay inside and that leave, and a sibling folder whose name extends the root's name (to
 * catch prefix matches that ignore component boundaries). The tree is removed at the end.
 */
#include <errno.h>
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

/* Real path of the mkdtemp folder; kept well below PATH_MAX so that every name built from
 * it fits the PATH_MAX buffers below (and the compiler can see that it does). */
static char tmp_dir[1024];
static char root_dir[1100];

static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    if (!f) {
        fprintf(stderr, "cannot write %s: %s\n", path, strerror(errno));
        exit(1);
    }
    fputs(text, f);
    fclose(f);
}

/* Joins tmp_dir and a relative name into a static-sized buffer. */
static const char *in_tmp(char buf[PATH_MAX], const char *name)
{
    snprintf(buf, PATH_MAX, "%s/%s", tmp_dir, name);
    return buf;
}

static void setup(void)
{
    const char *base = getenv("TMPDIR");
    char templ[PATH_MAX];
    snprintf(templ, sizeof templ, "%s/xs_test_path.XXXXXX", base && base[0] ? base : "/tmp");
    char *real = mkdtemp(templ) ? realpath(templ, NULL) : NULL;
    if (!real || strlen(real) >= sizeof tmp_dir) {
        fprintf(stderr, "mkdtemp: %s\n", real ? "path too long" : strerror(errno));
        exit(1);
    }
    memcpy(tmp_dir, real, strlen(real) + 1);
    free(real);
    char p[PATH_MAX], q[PATH_MAX];
    snprintf(root_dir, sizeof root_dir, "%s/r", tmp_dir);
    int ok = mkdir(root_dir, 0755) == 0 && mkdir(in_tmp(p, "r/sub"), 0755) == 0 &&
             mkdir(in_tmp(p, "r/dir"), 0755) == 0 && mkdir(in_tmp(p, "rb"), 0755) == 0;
    write_text(in_tmp(p, "r/a.ply"), "ply\n");
    write_text(in_tmp(p, "r/sub/b.ply"), "ply\n");
    write_text(in_tmp(p, "rb/f.ply"), "ply\n");
    write_text(in_tmp(p, "outside.txt"), "secret\n");
    ok = ok && symlink(in_tmp(q, "outside.txt"), in_tmp(p, "r/link_out")) == 0;
    ok = ok && symlink("a.ply", in_tmp(p, "r/link_in")) == 0;
    ok = ok && symlink("../..", in_tmp(p, "r/sub/up2")) == 0;
    ok = ok && symlink("/nonexistent-xs-dir/file", in_tmp(p, "r/dangling")) == 0;
    ok = ok && symlink("r", in_tmp(p, "rootlink")) == 0;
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

/* Runs xs_path_confine and checks it succeeded with the expected absolute path. */
static void expect_ok(const char *base, const char *root, const char *rel, const char *want)
{
    xs_error_t err = {0};
    char *abs = NULL;
    int rc = xs_path_confine(base, root, rel, "f", &abs, &err);
    XS_CHECK_INT(rc, 0);
    XS_CHECK_INT(err.code, 0);
    XS_CHECK_STR(abs, want);
    if (rc)
        fprintf(stderr, "  (rel \"%s\": %s)\n", rel, err.message);
    free(abs);
}

/* Runs xs_path_confine and checks the code and the exact message. */
static void expect_err(const char *base, const char *root, const char *rel, int code,
                       const char *message)
{
    xs_error_t err = {0};
    char *abs = (char *)"sentinel";
    int rc = xs_path_confine(base, root, rel, "f", &abs, &err);
    XS_CHECK_INT(rc, code);
    XS_CHECK_INT(err.code, code);
    XS_CHECK(abs == NULL);
    XS_CHECK_STR(err.field, "f");
    XS_CHECK_STR(err.message, message);
}

static void test_inside(void)
{
    char want[PATH_MAX], base[PATH_MAX];
    snprintf(want, sizeof want, "%s/a.ply", root_dir);
    expect_ok(root_dir, root_dir, "a.ply", want);
    expect_ok(root_dir, root_dir, "./sub/../a.ply", want);
    expect_ok(root_dir, root_dir, "sub//..//a.ply", want);
    expect_ok(root_dir, NULL, "a.ply", want);  /* root defaults to base_dir */
    expect_ok(root_dir, root_dir, want, want); /* absolute, but inside */
    expect_ok(NULL, root_dir, want, want);     /* absolute needs no base */

    /* Relative to a sub-folder, climbing back up is fine while it stays in the root. */
    snprintf(base, sizeof base, "%s/sub", root_dir);
    expect_ok(base, root_dir, "../a.ply", want);
    snprintf(want, sizeof want, "%s/sub/b.ply", root_dir);
    expect_ok(base, root_dir, "b.ply", want);

    /* The result is the real path: symlinks inside the root resolve to their targets. */
    snprintf(want, sizeof want, "%s/a.ply", root_dir);
    expect_ok(root_dir, root_dir, "link_in", want);

    /* The root itself may be reached through a symlink. */
    char link_root[PATH_MAX];
    in_tmp(link_root, "rootlink");
    expect_ok(link_root, link_root, "a.ply", want);

    /* The whole file system as root: anything that exists is inside. */
    snprintf(want, sizeof want, "%s/outside.txt", tmp_dir);
    expect_ok("/", "/", want + 1, want);

    /* The output pointer is optional. */
    XS_CHECK_INT(xs_path_confine(root_dir, root_dir, "a.ply", "f", NULL, NULL), 0);
}

static void test_leaves_root(void)
{
    char msg[PATH_MAX * 2], p[PATH_MAX], base[PATH_MAX];
    snprintf(msg, sizeof msg, "f: \"../../etc/passwd\" leaves the scene root %s", root_dir);
    expect_err(root_dir, root_dir, "../../etc/passwd", XS_EBAD_PATH, msg);

    /* Leaving is reported as leaving even when the target does not exist. */
    snprintf(msg, sizeof msg, "f: \"../nope/x.ply\" leaves the scene root %s", root_dir);
    expect_err(root_dir, root_dir, "../nope/x.ply", XS_EBAD_PATH, msg);

    /* An existing file next to the root. */
    snprintf(msg, sizeof msg, "f: \"../outside.txt\" leaves the scene root %s", root_dir);
    expect_err(root_dir, root_dir, "../outside.txt", XS_EBAD_PATH, msg);

    /* A symlink inside the root that points outside it. */
    snprintf(msg, sizeof msg, "f: \"link_out\" leaves the scene root %s", root_dir);
    expect_err(root_dir, root_dir, "link_out", XS_EBAD_PATH, msg);

    /* A symlinked folder that climbs out, followed by a path that looks harmless. */
    snprintf(msg, sizeof msg, "f: \"sub/up2/outside.txt\" leaves the scene root %s", root_dir);
    expect_err(root_dir, root_dir, "sub/up2/outside.txt", XS_EBAD_PATH, msg);

    /* /x/rb is not inside /x/r although the strings share a prefix. */
    snprintf(msg, sizeof msg, "f: \"../rb/f.ply\" leaves the scene root %s", root_dir);
    expect_err(root_dir, root_dir, "../rb/f.ply", XS_EBAD_PATH, msg);
    in_tmp(p, "rb/f.ply");
    snprintf(msg, sizeof msg, "f: \"%s\" leaves the scene root %s", p, root_dir);
    expect_err(root_dir, root_dir, p, XS_EBAD_PATH, msg);

    /* Absolute paths outside the root. */
    snprintf(msg, sizeof msg, "f: \"/etc/passwd\" leaves the scene root %s", root_dir);
    expect_err(root_dir, root_dir, "/etc/passwd", XS_EBAD_PATH, msg);

    /* A base folder outside the root does not let relative paths out either. */
    snprintf(base, sizeof base, "%s/rb", tmp_dir);
    snprintf(msg, sizeof msg, "f: \"f.ply\" leaves the scene root %s", root_dir);
    expect_err(base, root_dir, "f.ply", XS_EBAD_PATH, msg);
}

static void test_bad_file(void)
{
    char msg[PATH_MAX * 2];
    snprintf(msg, sizeof msg, "f: %s/m.ply: No such file or directory", root_dir);
    expect_err(root_dir, root_dir, "m.ply", XS_EBAD_FILE, msg);
    snprintf(msg, sizeof msg, "f: %s/sub/none/m.ply: No such file or directory", root_dir);
    expect_err(root_dir, root_dir, "sub/./none/m.ply", XS_EBAD_FILE, msg);
    snprintf(msg, sizeof msg, "f: %s/a.ply/x: Not a directory", root_dir);
    expect_err(root_dir, root_dir, "a.ply/x", XS_EBAD_FILE, msg);
    snprintf(msg, sizeof msg, "f: %s/dir: not a regular file", root_dir);
    expect_err(root_dir, root_dir, "dir", XS_EBAD_FILE, msg);
    snprintf(msg, sizeof msg, "f: %s/dangling: No such file or directory", root_dir);
    expect_err(root_dir, root_dir, "dangling", XS_EBAD_FILE, msg);

    /* A missing root is a bad file too, named as the root. */
    char missing_root[PATH_MAX];
    in_tmp(missing_root, "no-such-root");
    snprintf(msg, sizeof msg, "f: scene root %s: No such file or directory", missing_root);
    expect_err(missing_root, missing_root, "a.ply", XS_EBAD_FILE, msg);
}

static void test_bad_arguments(void)
{
    expect_err(root_dir, root_dir, "", XS_EINVALID_FIELD, "f: must be a non-empty path");
    expect_err(root_dir, root_dir, NULL, XS_EINVALID_FIELD, "f: must be a non-empty path");
    expect_err(NULL, root_dir, "a.ply", XS_EBAD_PATH,
               "f: \"a.ply\": a relative path needs a scene folder");
    expect_err(NULL, NULL, "a.ply", XS_EBAD_PATH, "f: \"a.ply\": no scene root to resolve it in");
}

int main(void)
{
    setup();
    XS_RUN(test_inside);
    XS_RUN(test_leaves_root);
    XS_RUN(test_bad_file);
    XS_RUN(test_bad_arguments);
    teardown();
    return xs_test_finish();
}
