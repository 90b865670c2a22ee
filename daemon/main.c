/*
 * xsd: the render-farm daemon. A thin main over daemon/: load the settings (config.c), run
 * the daemon (daemon.c). Exit codes: 0 after a clean shutdown, 1 when it cannot start or
 * failed, 2 for bad usage.
 */
#include <stdio.h>

#include "daemon/config.h"
#include "daemon/daemon.h"
#include "daemon/isolation.h"

int main(int argc, char **argv)
{
    if (xs_isolation_is_exec(argc, argv))
        return xs_isolation_exec_main(argc, argv);
    xs_config_t cfg;
    xs_error_t err = {0};
    bool exit_now = false;
    if (xs_config_load(&cfg, argc, argv, &exit_now, &err) ||
        (!exit_now && xs_isolation_init(&cfg, &err))) {
        fprintf(stderr, "xsd: %s\n", err.message);
        xs_config_free(&cfg);
        return 2;
    }
    int rc = exit_now ? 0 : xs_daemon_run(&cfg);
    xs_config_free(&cfg);
    return rc;
}
