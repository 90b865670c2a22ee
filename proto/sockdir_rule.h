/*
 * Whether the folder of a Unix socket is safe to trust, the one rule xsd (daemon/sockdir.h,
 * before it listens) and xsclient (client/http_client.c, once connected, before it sends
 * anything) both apply. Whoever can write a socket's folder can unlink the socket and bind
 * their own in its place, and the client would then send its jobs and token to them. libc
 * only, in the wire library.
 *
 * Every check sees the socket path's folder (its last '/'; "." when there is none):
 * - always: not writable by everyone, unless sticky (as /tmp is: there only a file's owner
 *   can remove it). Group-writable passes: with user private groups (umask 002) every folder
 *   a user makes is one.
 * - XS_SOCKDIR_OWNED (xsd's rule, and xsclient's for the default address, whose
 *   /tmp/xsfarm-$UID anyone can create first): the folder itself, not a symlink to one
 *   (lstat), owned by this user or by root. Without it the folder is stat'ed (symlinks
 *   followed) and may be anyone's, as /run/xsfarm is the xsfarm user's.
 * - XS_SOCKDIR_SOCKET_OWNER (xsclient's rule for an explicit address): in a sticky folder
 *   everyone may write, the socket itself must be this user's or root's, since anyone may
 *   have taken the name first.
 */
#ifndef XS_PROTO_SOCKDIR_RULE_H
#define XS_PROTO_SOCKDIR_RULE_H

#include <limits.h>
#include <stddef.h>

enum {
    XS_SOCKDIR_OWNED = 1,
    XS_SOCKDIR_SOCKET_OWNER = 2,
};

typedef enum xs_sockdir_verdict {
    XS_SOCKDIR_OK = 0,
    XS_SOCKDIR_ERRNO,          /* the folder (or socket) could not be stat'ed: sys_errno */
    XS_SOCKDIR_NOT_FOLDER,     /* a symlink (with XS_SOCKDIR_OWNED) or not a folder */
    XS_SOCKDIR_FOREIGN,        /* the folder belongs to uid, not to me nor root */
    XS_SOCKDIR_WORLD_WRITABLE, /* mode has o+w and no sticky bit */
    XS_SOCKDIR_FOREIGN_SOCKET, /* in a sticky world-writable folder, the socket is uid's */
} xs_sockdir_verdict_t;

typedef struct xs_sockdir {
    char dir[PATH_MAX]; /* the folder looked at */
    const char *socket; /* the socket path given */
    xs_sockdir_verdict_t verdict;
    int sys_errno;          /* XS_SOCKDIR_ERRNO */
    unsigned uid, me, mode; /* the owner looked at, this user, the folder's mode & 07777 */
} xs_sockdir_t;

/* Applies the rules (XS_SOCKDIR_* flags) to socket_path's folder; fills *out and returns its
 * verdict. */
xs_sockdir_verdict_t xs_sockdir_inspect(const char *socket_path, unsigned rules, xs_sockdir_t *out);

/* The sentence for a verdict other than OK: the folder, what is wrong with it and what to
 * do ("/tmp/xsfarm-0, the socket's folder, belongs to uid 65534, not to this user 0: ...").
 * Returns buf. */
char *xs_sockdir_describe(const xs_sockdir_t *s, char *buf, size_t cap);

#endif
