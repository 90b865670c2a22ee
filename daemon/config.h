/*
 * The daemon's settings: SCENE.md's `xsd` flags, the `--config FILE` file that holds the same
 * settings as `key = value` lines, the limits of docs/API.md, and the defaults that apply when
 * neither says anything.
 *
 * main.c calls xs_config_load once, before the event loop exists, so this module may read
 * files and the environment with ordinary blocking calls. The invariant it keeps: a config
 * that xs_config_load returned 0 for is complete and consistent (every path absolute, every
 * number in range, a token present whenever the TCP address is not loopback, the token file
 * private to its owner); nothing downstream re-checks it. Flags on the command line win over
 * the file, whatever their order.
 */
#ifndef XS_DAEMON_CONFIG_H
#define XS_DAEMON_CONFIG_H

#include <stdbool.h>
#include <stddef.h>

#include "proto/error.h"

typedef struct xs_config {
    char *socket_path; /* Unix socket; NULL when disabled with `--socket none` */
    char *listen;      /* "HOST:PORT" as given, or NULL: no TCP */
    char *listen_host; /* numeric address parsed from listen */
    int listen_port;
    bool listen_loopback;
    char *token_file;
    char *token; /* the bearer token read from token_file, or NULL */
    char *state_dir;
    char *scene_root; /* real path */
    char *worker_path;
    char *config_file;
    int workers;  /* worker processes per job */
    int max_jobs; /* jobs rendering at once */
    char *backend;
    char *web_root;  /* the page's static files (web.h); real path */
    char *bench_dir; /* benchmark CSVs served to the page, or NULL */

    /* backend = slurm (daemon/farm_slurm.h) */
    char *slurm_dir;         /* shared folder the job folders live in (default: STATE) */
    char *slurm_partition;   /* sbatch --partition, or NULL */
    char *slurm_conf;        /* exported as SLURM_CONF for the Slurm commands, or NULL */
    char *slurm_sbatch_args; /* extra sbatch arguments, split at spaces, or NULL */
    double slurm_poll;       /* seconds between squeue polls */
    int slurm_cpus;          /* CPUs (and render threads) per array task */
    int slurm_max_array;     /* most tasks in one array (also capped by Slurm's MaxArraySize) */

    /* A tile's timeout (tile_timeout.h): clamp(factor x its predicted seconds, floor,
     * tile_timeout), tile_timeout alone until a tile of the job has finished. */
    double tile_timeout; /* the ceiling: seconds a tile may take before its worker is killed */
    double tile_timeout_floor;
    double tile_timeout_factor;
    double drain_seconds; /* SIGTERM: seconds running tiles may take to finish (daemon.h) */
    int tile_attempts;    /* attempts of one tile before the job fails */
    double prepass_timeout;
    double worker_start_timeout; /* seconds from spawn to the worker's ready line */
    double compare_timeout;      /* seconds xsworker compare may take for GET /v1/compare */

    size_t max_body;        /* bytes */
    size_t max_header;      /* bytes */
    double header_timeout;  /* seconds to receive a request's head */
    double idle_timeout;    /* seconds a keep-alive connection may sit idle */
    size_t max_write_queue; /* bytes queued to one connection before it is cut */
    int max_connections;
    int max_dim;
    int max_spp;
    int max_queue;
    int max_batch_jobs; /* jobs one batch may expand to (proto/batch.h) */

    int worker_nice; /* nice steps added to worker and prepass processes */
    /* Limits of worker and prepass processes, 0 = none (isolation.h). */
    size_t worker_max_memory;    /* bytes of address space */
    size_t worker_max_file_size; /* bytes per file written */
    double worker_cpu_seconds;
    int worker_max_files;
    char *worker_user; /* run workers as this account (xsd as root); NULL: as xsd */
    double lag_ms;     /* log loop turns longer than this; 0 = off */
    bool quiet;
} xs_config_t;

/*
 * Fills cfg from argv (argv[0] is the program) and the file named by --config. On failure
 * returns a negative code with a message in err naming the flag or the file's line. On
 * success with *exit_now set, the caller prints nothing more and exits 0 (--help, --version).
 */
int xs_config_load(xs_config_t *cfg, int argc, char **argv, bool *exit_now, xs_error_t *err);

/* Frees every string of cfg. */
void xs_config_free(xs_config_t *cfg);

#endif
