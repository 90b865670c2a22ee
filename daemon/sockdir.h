/*
 * The folder of xsd's Unix socket must be one no other user can write to: whoever can write
 * the folder can unlink the socket and bind their own in its place, and xsclient would then
 * send its jobs (and tokens) to them. That matters most for the default without
 * XDG_RUNTIME_DIR, /tmp/xsfarm-$UID, a name anyone can create first.
 *
 * xs_sockdir_check applies proto/sockdir_rule.h with XS_SOCKDIR_OWNED (the rule xsclient
 * applies to its default address too): the folder must be a real folder (not a symlink)
 * owned by the calling user or by root, and not writable by everyone unless sticky (as /tmp
 * is: there only a file's owner can remove it). Group-writable folders pass: with user private
 * groups (umask 002) every folder a user makes is one. Otherwise XS_EUSAGE naming `field`, the
 * folder, its owner and mode, and what to do; a missing folder is -ENOENT (xsd calls this
 * after creating it).
 */
#ifndef XS_DAEMON_SOCKDIR_H
#define XS_DAEMON_SOCKDIR_H

#include "proto/error.h"

int xs_sockdir_check(const char *socket_path, const char *field, xs_error_t *err);

#endif
