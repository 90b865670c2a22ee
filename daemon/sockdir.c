/* Is the socket's folder safe from other users (sockdir.h)? The rule is proto/sockdir_rule.c,
 * shared with xsclient; this turns its verdict into an xs_error_t. */
#include "daemon/sockdir.h"

#include "proto/sockdir_rule.h"

int xs_sockdir_check(const char *socket_path, const char *field, xs_error_t *err)
{
    xs_sockdir_t s;
    xs_sockdir_verdict_t v = xs_sockdir_inspect(socket_path, XS_SOCKDIR_OWNED, &s);
    if (v == XS_SOCKDIR_OK)
        return 0;
    char why[XS_ERROR_MESSAGE_MAX];
    xs_sockdir_describe(&s, why, sizeof why);
    return xs_error_set(err, v == XS_SOCKDIR_ERRNO ? -s.sys_errno : XS_EUSAGE, field, "%s", why);
}
