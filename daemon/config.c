/*
 * Settings of xsd (see config.h): one table of options serves the command line and the
 * config file, so a setting has the same name, type and range in both. Loading runs in two
 * passes: the command line is scanned for --config first, the file is applied, then the
 * command line again, so flags override the file. Defaults are filled last, for what neither
 * set, and the result is checked as a whole (token rules, paths).
 */
#include "daemon/config.h"
#include "daemon/web.h"
#include "proto/args.h"

#include <arpa/inet.h>
#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* AddressSanitizer reserves terabytes of address space for its shadow memory, so its builds
 * cannot limit it. */
#if defined(__SANITIZE_ADDRESS__)
#define XS_DEFAULT_WORKER_AS 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define XS_DEFAULT_WORKER_AS 0
#endif
#endif
#ifndef XS_DEFAULT_WORKER_AS
#define XS_DEFAULT_WORKER_AS ((size_t)16 << 30)
#endif

/* A setting: its option row (proto/args.h; dest left NULL) and where it lives in xs_config_t.
 * bind_opts points the rows at one config. */
typedef struct opt {
    xs_args_opt_t arg;
    size_t offset;
} opt_t;

#define OFF(f) offsetof(xs_config_t, f)
/* A row of the table: name without "--" (the config file's key), type, field, range, help. */
#define OPT(name, type, field, min, max, help)                                                     \
    {                                                                                              \
        {"--" name, NULL, type, NULL, min, max, type == XS_ARGS_BOOL ? NULL : "V", help},          \
            OFF(field)                                                                             \
    }

static const opt_t opts[] = {
    OPT("socket", XS_ARGS_COPY, socket_path, 0, 0, "Unix socket path, or `none`"),
    OPT("listen", XS_ARGS_COPY, listen, 0, 0, "also listen on TCP HOST:PORT"),
    OPT("token-file", XS_ARGS_COPY, token_file, 0, 0, "bearer token for TCP (mode 0600)"),
    OPT("state", XS_ARGS_COPY, state_dir, 0, 0, "state folder (jobs, cache, database)"),
    OPT("scene-root", XS_ARGS_COPY, scene_root, 0, 0, "folder scene paths are confined to"),
    OPT("workers", XS_ARGS_INT, workers, 1, 1024, "worker processes per job (default: cores)"),
    OPT("max-jobs", XS_ARGS_INT, max_jobs, 1, 1024, "jobs rendering at once (default 1)"),
    OPT("backend", XS_ARGS_COPY, backend, 0, 0, "farm backend: local or slurm"),
    OPT("slurm-dir", XS_ARGS_COPY, slurm_dir, 0, 0, "slurm: shared folder for job folders"),
    OPT("slurm-partition", XS_ARGS_COPY, slurm_partition, 0, 0, "slurm: sbatch --partition"),
    OPT("slurm-conf", XS_ARGS_COPY, slurm_conf, 0, 0, "slurm: slurm.conf (sets SLURM_CONF)"),
    OPT("slurm-sbatch-args", XS_ARGS_COPY, slurm_sbatch_args, 0, 0,
        "slurm: extra sbatch arguments (space-split)"),
    OPT("slurm-poll", XS_ARGS_DOUBLE, slurm_poll, 0.05, 3600, "slurm: seconds between polls (1)"),
    OPT("slurm-cpus", XS_ARGS_INT, slurm_cpus, 1, 1024, "slurm: CPUs per array task (1)"),
    OPT("slurm-max-array", XS_ARGS_INT, slurm_max_array, 1, 100000,
        "slurm: most tasks in one sbatch --array (1000; also capped by MaxArraySize)"),
    OPT("worker", XS_ARGS_COPY, worker_path, 0, 0, "the xsworker binary"),
    OPT("tile-timeout", XS_ARGS_DOUBLE, tile_timeout, 0.1, 1e7,
        "most seconds per tile, the ceiling of its own timeout (600)"),
    OPT("tile-timeout-floor", XS_ARGS_DOUBLE, tile_timeout_floor, 0.1, 1e7,
        "least seconds per tile (10)"),
    OPT("tile-timeout-factor", XS_ARGS_DOUBLE, tile_timeout_factor, 1, 1000,
        "a tile's timeout: this x its predicted seconds (4)"),
    OPT("tile-attempts", XS_ARGS_INT, tile_attempts, 1, 100, "attempts per tile (3)"),
    OPT("prepass-timeout", XS_ARGS_DOUBLE, prepass_timeout, 0.1, 1e7, "prepass seconds (3600)"),
    OPT("worker-start-timeout", XS_ARGS_DOUBLE, worker_start_timeout, 0.1, 1e7,
        "seconds for a worker to load the scene (300)"),
    OPT("compare-timeout", XS_ARGS_DOUBLE, compare_timeout, 0.1, 1e7,
        "seconds for GET /v1/compare (120)"),
    OPT("max-body", XS_ARGS_BYTES, max_body, 1024, 1e12, "request body bytes (64 MiB)"),
    OPT("max-header", XS_ARGS_BYTES, max_header, 1024, 1e9, "request head bytes (64 KiB)"),
    OPT("header-timeout", XS_ARGS_DOUBLE, header_timeout, 0.01, 1e6, "seconds to send a head (10)"),
    OPT("idle-timeout", XS_ARGS_DOUBLE, idle_timeout, 0.01, 1e6, "idle keep-alive seconds (60)"),
    OPT("max-write-queue", XS_ARGS_BYTES, max_write_queue, 4096, 1e12,
        "bytes queued to one connection (256 MiB)"),
    OPT("max-connections", XS_ARGS_INT, max_connections, 1, 1000000, "open connections (1024)"),
    OPT("max-dim", XS_ARGS_INT, max_dim, 1, 16384, "film width and height (16384)"),
    OPT("max-spp", XS_ARGS_INT, max_spp, 1, 65535, "render.max_spp (65535)"),
    OPT("max-queue", XS_ARGS_INT, max_queue, 1, 100000000, "unfinished jobs (10000)"),
    OPT("max-batch-jobs", XS_ARGS_INT, max_batch_jobs, 1, 100000, "jobs in one batch (1000)"),
    OPT("worker-nice", XS_ARGS_INT, worker_nice, 0, 19, "nice steps for workers (10)"),
    OPT("worker-max-memory", XS_ARGS_BYTES, worker_max_memory, 0, 1e15,
        "address space per worker (16G; 0 = none)"),
    OPT("worker-cpu-seconds", XS_ARGS_DOUBLE, worker_cpu_seconds, 0, 1e9,
        "CPU seconds per worker (604800; 0 = none)"),
    OPT("worker-max-files", XS_ARGS_INT, worker_max_files, 0, 1000000,
        "open files per worker (256; 0 = none)"),
    OPT("worker-max-file-size", XS_ARGS_BYTES, worker_max_file_size, 0, 1e15,
        "bytes per file a worker writes (0 = none)"),
    OPT("worker-user", XS_ARGS_COPY, worker_user, 0, 0, "run workers as this user (xsd as root)"),
    OPT("drain-seconds", XS_ARGS_DOUBLE, drain_seconds, 0, 1e7,
        "on SIGTERM, let running tiles finish this long (0)"),
    OPT("lag-ms", XS_ARGS_DOUBLE, lag_ms, 0, 1e6, "log loop turns over this (20; 0 = off)"),
    OPT("web-root", XS_ARGS_COPY, web_root, 0, 0, "the web page's files (default: installed)"),
    OPT("bench-dir", XS_ARGS_COPY, bench_dir, 0, 0, "benchmark CSVs the page may plot"),
    OPT("quiet", XS_ARGS_BOOL, quiet, 0, 0, "log only warnings and errors"),
};

#define N_OPTS (sizeof opts / sizeof *opts)

/* Every row, pointed at cfg, then --config and --version, then the end. */
static void bind_opts(xs_config_t *cfg, bool *version, xs_args_opt_t out[N_OPTS + 3])
{
    out[0] = (xs_args_opt_t){"--config", NULL, XS_ARGS_COPY, &cfg->config_file,
                             0,          0,    "FILE",       "`key = value` lines, keys as below"};
    for (size_t i = 0; i < N_OPTS; i++) {
        out[i + 1] = opts[i].arg;
        out[i + 1].dest = (char *)cfg + opts[i].offset;
    }
    out[N_OPTS + 1] = (xs_args_opt_t){"--version", NULL, XS_ARGS_BOOL, version, 0, 0, NULL, NULL};
    out[N_OPTS + 2] = (xs_args_opt_t){0};
}

static xs_args_spec_t spec_of(const xs_args_opt_t *table)
{
    return (xs_args_spec_t){.prog = "xsd",
                            .synopsis = "[--config FILE] [OPTION VALUE]...",
                            .opts = table,
                            .max_pos = 0};
}

static char *trim(char *s)
{
    while (isspace((unsigned char)*s))
        s++;
    size_t n = strlen(s);
    while (n && isspace((unsigned char)s[n - 1]))
        s[--n] = 0;
    return s;
}

static int load_file(xs_config_t *cfg, const char *path, xs_error_t *err)
{
    bool version = false;
    xs_args_opt_t table[N_OPTS + 3];
    bind_opts(cfg, &version, table);
    FILE *f = fopen(path, "r");
    if (!f)
        return xs_error_set(err, -errno, "--config", "cannot open %s: %s", path, strerror(errno));
    char line[8192], where[512];
    int lineno = 0, rc = 0;
    while (!rc && fgets(line, sizeof line, f)) {
        lineno++;
        snprintf(where, sizeof where, "%s:%d", path, lineno);
        char *s = trim(line);
        if (!*s || *s == '#')
            continue;
        char *eq = strchr(s, '=');
        char *key = s, *val = NULL;
        if (eq) {
            *eq = 0;
            val = trim(eq + 1);
        }
        key = trim(key);
        if (!strcmp(key, "config")) {
            rc = xs_error_set(err, XS_EUSAGE, where, "a config file cannot name another one");
            break;
        }
        char name[160];
        snprintf(name, sizeof name, "--%s", key);
        const xs_args_opt_t *o = xs_args_find(table + 1, NULL, name); /* not --config */
        if (!o || o->dest == (void *)&version)
            rc = xs_error_set(err, XS_EUSAGE, where, "unknown setting '%s'", key);
        else if (!val && o->type != XS_ARGS_BOOL)
            rc = xs_error_set(err, XS_EUSAGE, where, "expected `%s = VALUE`", key);
        else
            rc = xs_args_set(o, val, where, err);
    }
    fclose(f);
    return rc;
}

/* One pass over argv into cfg. 0 with *exit_now set after printing the help or the version. */
static int parse_args(xs_config_t *cfg, int argc, char **argv, bool *exit_now, xs_error_t *err)
{
    bool version = false;
    xs_args_opt_t table[N_OPTS + 3];
    bind_opts(cfg, &version, table);
    xs_args_spec_t spec = spec_of(table);
    const char *pos[1];
    int npos = 0;
    int rc = xs_args_parse(&spec, argc, argv, pos, &npos, err);
    if (rc == XS_ARGS_HELP) {
        xs_args_help(&spec, stdout);
        *exit_now = true;
        return 0;
    }
    if (!rc && version) {
        puts("xsd 0.1.0");
        *exit_now = true;
    }
    return rc;
}

/* The slurm backend runs these through PATH: refuse to start without them. */
static int find_slurm_commands(xs_error_t *err)
{
    const char *cmds[] = {"sbatch", "squeue", "scancel", "sinfo"};
    const char *path = getenv("PATH");
    for (size_t i = 0; i < sizeof cmds / sizeof *cmds; i++) {
        bool found = false;
        for (const char *p = path ? path : ""; !found && *p;) {
            size_t n = strcspn(p, ":");
            char buf[PATH_MAX];
            snprintf(buf, sizeof buf, "%.*s/%s", (int)n, p, cmds[i]);
            found = n && !access(buf, X_OK);
            p += n + (p[n] == ':');
        }
        if (!found)
            return xs_error_set(err, XS_EUSAGE, "--backend",
                                "slurm needs sbatch, squeue, scancel and sinfo on PATH; %s "
                                "is not found (install slurm-client)",
                                cmds[i]);
    }
    return 0;
}

static int set_default(char **slot, const char *fmt, const char *a)
{
    if (*slot)
        return 0;
    char buf[PATH_MAX];
    snprintf(buf, sizeof buf, fmt, a);
    return (*slot = strdup(buf)) ? 0 : XS_ENOMEM;
}

/* Makes *slot an absolute path (relative to the current directory), without requiring it to
 * exist. */
static int make_absolute(char **slot)
{
    if (!*slot || (*slot)[0] == '/')
        return 0;
    char cwd[PATH_MAX], buf[PATH_MAX * 2];
    if (!getcwd(cwd, sizeof cwd))
        return -errno;
    snprintf(buf, sizeof buf, "%s/%s", cwd, *slot);
    char *copy = strdup(buf);
    if (!copy)
        return XS_ENOMEM;
    free(*slot);
    *slot = copy;
    return 0;
}

static int find_worker(xs_config_t *cfg, xs_error_t *err)
{
    if (cfg->worker_path) {
        if (make_absolute(&cfg->worker_path))
            return XS_ENOMEM;
        if (access(cfg->worker_path, X_OK))
            return xs_error_set(err, XS_EUSAGE, "--worker", "%s is not an executable: %s",
                                cfg->worker_path, strerror(errno));
        return 0;
    }
    char self[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0)
        return xs_error_set(err, XS_EUSAGE, "--worker",
                            "cannot find xsd's own path; give --worker");
    self[n] = 0;
    char *slash = strrchr(self, '/');
    if (slash)
        *slash = 0;
    const char *candidates[] = {"%s/xsworker", "%s/../worker/xsworker"};
    for (size_t i = 0; i < 2; i++) {
        char path[PATH_MAX + 32];
        snprintf(path, sizeof path, candidates[i], self);
        char real[PATH_MAX];
        if (!access(path, X_OK) && realpath(path, real))
            return (cfg->worker_path = strdup(real)) ? 0 : XS_ENOMEM;
    }
    return xs_error_set(err, XS_EUSAGE, "--worker",
                        "no xsworker next to %s (looked in %s and %s/../worker); give --worker",
                        self, self, self);
}

static int load_token(xs_config_t *cfg, xs_error_t *err)
{
    if (!cfg->token_file)
        return 0;
    struct stat st;
    if (stat(cfg->token_file, &st))
        return xs_error_set(err, -errno, "--token-file", "%s: %s", cfg->token_file,
                            strerror(errno));
    if (!S_ISREG(st.st_mode))
        return xs_error_set(err, XS_EUSAGE, "--token-file", "%s is not a regular file",
                            cfg->token_file);
    if (st.st_mode & 077)
        return xs_error_set(err, XS_EUSAGE, "--token-file",
                            "%s is readable or writable by group or others (mode %03o); "
                            "run chmod 600 %s",
                            cfg->token_file, (unsigned)(st.st_mode & 0777), cfg->token_file);
    FILE *f = fopen(cfg->token_file, "r");
    if (!f)
        return xs_error_set(err, -errno, "--token-file", "%s: %s", cfg->token_file,
                            strerror(errno));
    char buf[1024];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    char *t = trim(buf);
    if (strlen(t) < 8 || strcspn(t, " \t\r\n") != strlen(t))
        return xs_error_set(err, XS_EUSAGE, "--token-file",
                            "%s must hold one token of at least 8 characters, no spaces",
                            cfg->token_file);
    return (cfg->token = strdup(t)) ? 0 : XS_ENOMEM;
}

static int parse_listen(xs_config_t *cfg, xs_error_t *err)
{
    if (!cfg->listen)
        return 0;
    const char *s = cfg->listen;
    char host[256];
    const char *port;
    if (s[0] == '[') {
        const char *close = strchr(s, ']');
        if (!close || close[1] != ':' || (size_t)(close - s - 1) >= sizeof host)
            return xs_error_set(err, XS_EUSAGE, "--listen", "expected [IPV6]:PORT, got '%s'", s);
        memcpy(host, s + 1, (size_t)(close - s - 1));
        host[close - s - 1] = 0;
        port = close + 2;
    } else {
        const char *colon = strrchr(s, ':');
        if (!colon || (size_t)(colon - s) >= sizeof host)
            return xs_error_set(err, XS_EUSAGE, "--listen", "expected HOST:PORT, got '%s'", s);
        memcpy(host, s, (size_t)(colon - s));
        host[colon - s] = 0;
        port = colon + 1;
    }
    char *end;
    long p = strtol(port, &end, 10);
    if (end == port || *end || p < 0 || p > 65535)
        return xs_error_set(err, XS_EUSAGE, "--listen", "port must be 0..65535, got '%s'", port);
    if (!strcmp(host, "localhost") || !host[0])
        snprintf(host, sizeof host, "127.0.0.1");
    unsigned char addr[16];
    bool loopback;
    if (inet_pton(AF_INET, host, addr) == 1)
        loopback = addr[0] == 127;
    else if (inet_pton(AF_INET6, host, addr) == 1) {
        static const unsigned char one[16] = {[15] = 1};
        loopback = !memcmp(addr, one, 16);
    } else
        return xs_error_set(err, XS_EUSAGE, "--listen",
                            "'%s' is not a numeric IPv4 or IPv6 address (or localhost)", host);
    cfg->listen_port = (int)p;
    cfg->listen_loopback = loopback;
    return (cfg->listen_host = strdup(host)) ? 0 : XS_ENOMEM;
}

int xs_config_load(xs_config_t *cfg, int argc, char **argv, bool *exit_now, xs_error_t *err)
{
    /* Numeric defaults first: options only ever overwrite them. */
    *cfg = (xs_config_t){.max_jobs = 1,
                         .tile_timeout = 600,
                         .tile_timeout_floor = 10,
                         .tile_timeout_factor = 4,
                         .tile_attempts = 3,
                         .prepass_timeout = 3600,
                         .worker_start_timeout = 300,
                         .compare_timeout = 120,
                         .max_body = (size_t)64 << 20,
                         .max_header = (size_t)64 << 10,
                         .header_timeout = 10,
                         .idle_timeout = 60,
                         .max_write_queue = (size_t)256 << 20,
                         .max_connections = 1024,
                         .max_dim = 16384,
                         .max_spp = 65535,
                         .max_queue = 10000,
                         .max_batch_jobs = 1000,
                         .worker_nice = 10,
                         .worker_max_memory = XS_DEFAULT_WORKER_AS,
                         .worker_cpu_seconds = 604800,
                         .worker_max_files = 256,
                         .lag_ms = 20,
                         .slurm_poll = 1,
                         .slurm_cpus = 1,
                         .slurm_max_array = 1000};
    /* The command line once into a scratch config, for --config (and to stop early at --help
     * or a bad flag), then the file, then the command line again so that flags win. */
    *exit_now = false;
    xs_config_t first = {0};
    int rc = parse_args(&first, argc, argv, exit_now, err);
    if (!rc && !*exit_now && first.config_file) {
        cfg->config_file = first.config_file;
        first.config_file = NULL;
        rc = load_file(cfg, cfg->config_file, err);
    }
    xs_config_free(&first);
    if (!rc && !*exit_now)
        rc = parse_args(cfg, argc, argv, exit_now, err);
    if (rc || *exit_now)
        return rc;

    const char *home = getenv("HOME");
    const char *xdg_state = getenv("XDG_STATE_HOME");
    const char *xdg_run = getenv("XDG_RUNTIME_DIR");
    char uidbuf[32];
    snprintf(uidbuf, sizeof uidbuf, "%u", (unsigned)getuid());
    if (xdg_run && *xdg_run)
        rc = set_default(&cfg->socket_path, "%s/xsfarm/xsd.sock", xdg_run);
    else
        rc = set_default(&cfg->socket_path, "/tmp/xsfarm-%s/xsd.sock", uidbuf);
    if (!rc) {
        if (xdg_state && *xdg_state)
            rc = set_default(&cfg->state_dir, "%s/xsfarm", xdg_state);
        else if (home && *home)
            rc = set_default(&cfg->state_dir, "%s/.local/state/xsfarm", home);
        else
            rc = set_default(&cfg->state_dir, "/tmp/xsfarm-%s/state", uidbuf);
    }
    if (!rc)
        rc = set_default(&cfg->scene_root, "%s", ".");
    if (!rc)
        rc = set_default(&cfg->backend, "%s", "local");
    if (rc)
        return xs_error_set(err, rc, NULL, "out of memory");
    if (!strcmp(cfg->socket_path, "none")) {
        free(cfg->socket_path);
        cfg->socket_path = NULL;
    }
    if (strcmp(cfg->backend, "local") && strcmp(cfg->backend, "slurm"))
        return xs_error_set(err, XS_EUSAGE, "--backend", "must be local or slurm, got '%s'",
                            cfg->backend);
    if ((rc = make_absolute(&cfg->slurm_dir)) || (rc = make_absolute(&cfg->slurm_conf)))
        return xs_error_set(err, rc, NULL, "cannot make paths absolute");
    if (cfg->slurm_conf) {
        if (access(cfg->slurm_conf, R_OK))
            return xs_error_set(err, XS_EUSAGE, "--slurm-conf", "%s: %s", cfg->slurm_conf,
                                strerror(errno));
        setenv("SLURM_CONF", cfg->slurm_conf, 1); /* read by sbatch, squeue, scancel */
    }
    if (!strcmp(cfg->backend, "slurm") && (rc = find_slurm_commands(err)))
        return rc;
    if (!cfg->workers) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        cfg->workers = n > 0 ? (int)(n > 1024 ? 1024 : n) : 1;
    }

    if ((rc = make_absolute(&cfg->state_dir)) || (rc = make_absolute(&cfg->socket_path)) ||
        (rc = make_absolute(&cfg->token_file)))
        return xs_error_set(err, rc, NULL, "cannot make paths absolute");
    char real[PATH_MAX];
    if (!realpath(cfg->scene_root, real))
        return xs_error_set(err, -errno, "--scene-root", "%s: %s", cfg->scene_root,
                            strerror(errno));
    free(cfg->scene_root);
    if (!(cfg->scene_root = strdup(real)))
        return XS_ENOMEM;
    struct stat st;
    if (stat(real, &st) || !S_ISDIR(st.st_mode))
        return xs_error_set(err, XS_EUSAGE, "--scene-root", "%s is not a folder", real);

    if ((rc = parse_listen(cfg, err)) || (rc = load_token(cfg, err)))
        return rc;
    if (cfg->listen && !cfg->listen_loopback && !cfg->token)
        return xs_error_set(err, XS_EUSAGE, "--listen",
                            "refusing to listen on the non-loopback address %s without a "
                            "bearer token: give --token-file",
                            cfg->listen_host);
    if (!cfg->socket_path && !cfg->listen)
        return xs_error_set(err, XS_EUSAGE, "--socket",
                            "with --socket none, --listen HOST:PORT is needed");
    if ((rc = xs_web_config(&cfg->web_root, &cfg->bench_dir, err)))
        return rc;
    return find_worker(cfg, err);
}

void xs_config_free(xs_config_t *cfg)
{
    if (!cfg)
        return;
    for (size_t i = 0; i < N_OPTS; i++)
        if (opts[i].arg.type == XS_ARGS_COPY) {
            char **slot = (char **)((char *)cfg + opts[i].offset);
            free(*slot);
            *slot = NULL;
        }
    free(cfg->listen_host);
    free(cfg->token);
    free(cfg->config_file);
    cfg->listen_host = cfg->token = cfg->config_file = NULL;
}
