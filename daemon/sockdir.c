/* Is the socket's folder safe from other users (sockdir.h)? */
#include "sockdir.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int xs_sockdir_check(const char *socket_path, const char *field, xs_error_t *err)
{
    char dir[PATH_MAX];
    snprintf(dir, sizeof dir, "%s", socket_path);
    char *slash = strrchr(dir, '/');
    if (!slash)
        snprintf(dir, sizeof dir, ".");
    else if (slash == dir)
        dir[1] = 0;
    else
        *slash = 0;
    struct stat st;
    if (lstat(dir, &st))
        return xs_error_set(err, -errno, field, "%s: %s", dir, strerror(errno));
    if (!S_ISDIR(st.st_mode))
        return xs_error_set(err, XS_EUSAGE, field,
                            "%s, the socket's folder, is not a folder (a symlink?); remove it "
                            "or choose another socket",
                            dir);
    uid_t me = geteuid();
    if (st.st_uid != me && st.st_uid != 0)
        return xs_error_set(err, XS_EUSAGE, field,
                            "%s, the socket's folder, belongs to uid %u, not to this user %u: "
                            "that user could put their own socket in its place; remove it or "
                            "choose another socket (XDG_RUNTIME_DIR)",
                            dir, (unsigned)st.st_uid, (unsigned)me);
    /* A group-writable folder passes: with user private groups (umask 002) every folder is. */
    if ((st.st_mode & 002) && !(st.st_mode & S_ISVTX))
        return xs_error_set(err, XS_EUSAGE, field,
                            "%s, the socket's folder, is writable by everyone (mode %03o): "
                            "anyone could replace the socket; run chmod o-w %s",
                            dir, (unsigned)(st.st_mode & 0777), dir);
    return 0;
}
