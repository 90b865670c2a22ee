/*
 * Confining user-supplied file paths to a folder.
 *
 * Scenes name asset files (meshes, density grids) by paths that a user typed, and the daemon
 * later accepts scene paths from the network; both go through xs_path_confine. The invariant
 * it keeps: a path it returns is the real path of an existing regular file (every symlink
 * resolved by the kernel through realpath) that lies inside the real path of the root, where
 * "inside" is a prefix match ending on a path component boundary, so /a/bc is not inside /a/b.
 *
 * A path that fails to resolve is still classified: if the part of it that does exist,
 * followed by the rest read literally, lands outside the root, the error is XS_EBAD_PATH
 * (the user tried to leave the folder); otherwise it is XS_EBAD_FILE (the file is missing).
 * That way "../../etc/passwd" is reported as escaping whether or not the target exists.
 */
#include "proto/error.h"
#include "proto/scene.h"

#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* True when the absolute, normalised path p is root itself or lies below it. */
static bool path_is_inside(const char *p, const char *root)
{
    size_t n = strlen(root);
    if (n == 1 && root[0] == '/')
        return p[0] == '/';
    return strncmp(p, root, n) == 0 && (p[n] == '\0' || p[n] == '/');
}

/* Joins a and b with one slash; returns a new string or NULL when out of memory. */
static char *path_join(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b);
    char *s = malloc(la + 1 + lb + 1);
    if (!s)
        return NULL;
    memcpy(s, a, la);
    s[la] = '/';
    memcpy(s + la + 1, b, lb + 1);
    return s;
}

/*
 * Lexically normalises an absolute path in place: repeated slashes and "." components go,
 * ".." removes the component before it (and stays at "/" at the top). This is only used to
 * describe and classify a path that does not exist, never to decide that a path is safe.
 */
static void path_normalise(char *p)
{
    char *out = p; /* p[0] is '/', which stays */
    const char *in = p;
    size_t len = 0; /* length of the normalised text written at out */

    while (*in) {
        while (*in == '/')
            in++;
        const char *start = in;
        while (*in && *in != '/')
            in++;
        size_t n = (size_t)(in - start);
        if (n == 0 || (n == 1 && start[0] == '.'))
            continue;
        if (n == 2 && start[0] == '.' && start[1] == '.') {
            /* Drops the last written component and the slash before it. */
            while (len > 0 && out[len - 1] != '/')
                len--;
            if (len > 0)
                len--;
            continue;
        }
        /* memmove because the source and the destination overlap in the same buffer. */
        out[len] = '/';
        memmove(out + len + 1, start, n);
        len += 1 + n;
    }
    if (len == 0)
        len = 1; /* the path was "/" or climbed to it */
    out[0] = '/';
    out[len] = '\0';
}

/*
 * For a path that realpath rejected, builds the clearest absolute description of it: the
 * real path of its longest existing prefix followed by the remaining components, normalised.
 * Returns a new string or NULL when out of memory (or when nothing of it resolves).
 */
static char *path_describe_missing(const char *joined)
{
    size_t end = strlen(joined);
    for (;;) {
        while (end > 1 && joined[end - 1] == '/')
            end--;
        size_t cut = end;
        while (cut > 0 && joined[cut - 1] != '/')
            cut--;
        /* joined[0..cut) is the prefix including its trailing slash, or empty. */
        char *prefix;
        if (cut == 0)
            prefix = strdup(".");
        else if (cut == 1)
            prefix = strdup("/");
        else
            prefix = strndup(joined, cut - 1);
        if (!prefix)
            return NULL;
        char *real = realpath(prefix, NULL);
        free(prefix);
        if (real) {
            char *full = path_join(real, joined + cut);
            free(real);
            if (full)
                path_normalise(full);
            return full;
        }
        if (cut <= 1)
            return NULL; /* not even "/" or "." resolves; give up describing */
        end = cut - 1;
    }
}

int xs_path_confine(const char *base_dir, const char *root, const char *rel, const char *field,
                    char **out_abs, xs_error_t *err)
{
    char *real_root = NULL, *joined = NULL, *resolved = NULL, *described = NULL;
    int rc = 0;

    if (out_abs)
        *out_abs = NULL;
    if (!rel || !rel[0])
        return xs_error_set(err, XS_EINVALID_FIELD, field, "must be a non-empty path");
    if (!root)
        root = base_dir;
    if (!root)
        return xs_error_set(err, XS_EBAD_PATH, field, "\"%s\": no scene root to resolve it in",
                            rel);
    if (rel[0] != '/' && !base_dir)
        return xs_error_set(err, XS_EBAD_PATH, field,
                            "\"%s\": a relative path needs a scene folder", rel);

    real_root = realpath(root, NULL);
    if (!real_root) {
        rc = xs_error_set(err, XS_EBAD_FILE, field, "scene root %s: %s", root, xs_strerror(-errno));
        goto out;
    }

    joined = rel[0] == '/' ? strdup(rel) : path_join(base_dir, rel);
    if (!joined) {
        rc = xs_error_set(err, XS_ENOMEM, field, "out of memory");
        goto out;
    }

    resolved = realpath(joined, NULL);
    if (!resolved) {
        int e = errno;
        if (e == ENOMEM) {
            rc = xs_error_set(err, XS_ENOMEM, field, "out of memory");
            goto out;
        }
        described = path_describe_missing(joined);
        const char *shown = described ? described : joined;
        if (described && !path_is_inside(described, real_root))
            rc = xs_error_set(err, XS_EBAD_PATH, field, "\"%s\" leaves the scene root %s", rel,
                              real_root);
        else
            rc = xs_error_set(err, XS_EBAD_FILE, field, "%s: %s", shown, xs_strerror(-e));
        goto out;
    }

    if (!path_is_inside(resolved, real_root)) {
        rc = xs_error_set(err, XS_EBAD_PATH, field, "\"%s\" leaves the scene root %s", rel,
                          real_root);
        goto out;
    }

    struct stat st;
    if (stat(resolved, &st) != 0) {
        rc = xs_error_set(err, XS_EBAD_FILE, field, "%s: %s", resolved, xs_strerror(-errno));
        goto out;
    }
    if (!S_ISREG(st.st_mode)) {
        rc = xs_error_set(err, XS_EBAD_FILE, field, "%s: not a regular file", resolved);
        goto out;
    }

    if (out_abs) {
        *out_abs = resolved;
        resolved = NULL;
    }

out:
    free(described);
    free(resolved);
    free(joined);
    free(real_root);
    return rc;
}
