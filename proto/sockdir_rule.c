/* Is a Unix socket's folder safe to trust (sockdir_rule.h)? */
#include "proto/sockdir_rule.h"

#include <errno.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static xs_sockdir_verdict_t verdict(xs_sockdir_t *s, xs_sockdir_verdict_t v)
{
    s->verdict = v;
    return v;
}

xs_sockdir_verdict_t xs_sockdir_inspect(const char *socket_path, unsigned rules, xs_sockdir_t *s)
{
    memset(s, 0, sizeof *s);
    s->socket = socket_path;
    s->me = (unsigned)geteuid();
    snprintf(s->dir, sizeof s->dir, "%s", socket_path);
    char *slash = strrchr(s->dir, '/');
    if (!slash)
        snprintf(s->dir, sizeof s->dir, ".");
    else if (slash == s->dir)
        s->dir[1] = '\0';
    else
        *slash = '\0';

    bool owned = rules & XS_SOCKDIR_OWNED;
    struct stat st;
    if (owned ? lstat(s->dir, &st) : stat(s->dir, &st)) {
        s->sys_errno = errno;
        return verdict(s, XS_SOCKDIR_ERRNO);
    }
    s->uid = (unsigned)st.st_uid;
    s->mode = (unsigned)(st.st_mode & 07777);
    if (!S_ISDIR(st.st_mode))
        return verdict(s, XS_SOCKDIR_NOT_FOLDER);
    if (owned && s->uid != s->me && s->uid != 0)
        return verdict(s, XS_SOCKDIR_FOREIGN);
    if (!(st.st_mode & S_IWOTH))
        return verdict(s, XS_SOCKDIR_OK);
    if (!(st.st_mode & S_ISVTX))
        return verdict(s, XS_SOCKDIR_WORLD_WRITABLE);
    if (rules & XS_SOCKDIR_SOCKET_OWNER) {
        if (lstat(socket_path, &st)) {
            s->sys_errno = errno;
            return verdict(s, XS_SOCKDIR_ERRNO);
        }
        if (st.st_uid != s->me && st.st_uid != 0) {
            s->uid = (unsigned)st.st_uid;
            return verdict(s, XS_SOCKDIR_FOREIGN_SOCKET);
        }
    }
    return verdict(s, XS_SOCKDIR_OK);
}

char *xs_sockdir_describe(const xs_sockdir_t *s, char *buf, size_t cap)
{
    switch (s->verdict) {
    case XS_SOCKDIR_OK:
        snprintf(buf, cap, "%s, the socket's folder, is safe", s->dir);
        break;
    case XS_SOCKDIR_ERRNO:
        snprintf(buf, cap, "%s: %s", s->dir, strerror(s->sys_errno));
        break;
    case XS_SOCKDIR_NOT_FOLDER:
        snprintf(buf, cap,
                 "%s, the socket's folder, is not a folder (a symlink?); remove it or choose "
                 "another socket",
                 s->dir);
        break;
    case XS_SOCKDIR_FOREIGN:
        snprintf(buf, cap,
                 "%s, the socket's folder, belongs to uid %u, not to this user %u: that user "
                 "could put their own socket in its place; remove it or choose another socket "
                 "(XDG_RUNTIME_DIR)",
                 s->dir, s->uid, s->me);
        break;
    case XS_SOCKDIR_WORLD_WRITABLE:
        snprintf(buf, cap,
                 "%s, the socket's folder, is writable by everyone (mode %03o): anyone could "
                 "replace the socket; run chmod o-w %s",
                 s->dir, s->mode & 0777, s->dir);
        break;
    case XS_SOCKDIR_FOREIGN_SOCKET:
        snprintf(buf, cap,
                 "%s belongs to uid %u, not to this user %u, in %s, a folder everyone may "
                 "write: anyone could have taken that name first; give xsd a --socket in a "
                 "folder of your own",
                 s->socket, s->uid, s->me, s->dir);
        break;
    }
    return buf;
}
