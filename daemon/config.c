/*
 * Settings of xsd (see config.h): one table of options serves the command line and the
 * config file, so a setting has the same name, type and range in both. Loading runs in two
 * passes: the command line is scanned for --config first, the file is applied, then the
 * command line again, so flags override the file. Defaults are filled last, for what neither
 * set, and the result is checked as a whole (token rules, paths).
 */
#include "daemon/config.h"
#include "daemon/web.h"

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

typedef enum opt_type { OPT_STRING, OPT_INT, OPT_DOUBLE, OPT_SIZE, OPT_FLAG } opt_type_t;

typedef struct opt {
    const char *name; /* without the leading "--"; the config file key */
    opt_type_t type;
    size_t offset;
    double min, max;
    const char *help;
} opt_t;

#define OFF(f) offsetof(xs_config_t, f)

static const opt_t opts[] = {
    {"socket", OPT_STRING, OFF(socket_path), 0, 0, "Unix socket path, or `none`"},
    {"listen", OPT_STRING, OFF(listen), 0, 0, "also listen on TCP HOST:PORT"},
    {"token-file", OPT_STRING, OFF(token_file), 0, 0, "bearer token for TCP (mode 0600)"},
    {"state", OPT_STRING, OFF(state_dir), 0, 0, "state folder (jobs, cache, database)"},
    {"scene-root", OPT_STRING, OFF(scene_root), 0, 0, "folder scene paths are confined to"},
    {"workers", OPT_INT, OFF(workers), 1, 1024, "worker processes per job (default: cores)"},
    {"max-jobs", OPT_INT, OFF(max_jobs), 1, 1024, "jobs rendering at once (default 1)"},
    {"backend", OPT_STRING, OFF(backend), 0, 0, "farm backend: local or slurm"},
    {"slurm-dir", OPT_STRING, OFF(slurm_dir), 0, 0, "slurm: shared folder for job folders"},
    {"slurm-partition", OPT_STRING, OFF(slurm_partition), 0, 0, "slurm: sbatch --partition"},
    {"slurm-conf", OPT_STRING, OFF(slurm_conf), 0, 0, "slurm: slurm.conf (sets SLURM_CONF)"},
    {"slurm-sbatch-args", OPT_STRING, OFF(slurm_sbatch_args), 0, 0,
     "slurm: extra sbatch arguments (space-split)"},
    {"slurm-poll", OPT_DOUBLE, OFF(slurm_poll), 0.05, 3600, "slurm: seconds between polls (1)"},
    {"slurm-cpus", OPT_INT, OFF(slurm_cpus), 1, 1024, "slurm: CPUs per array task (1)"},
    {"slurm-max-array", OPT_INT, OFF(slurm_max_array), 1, 100000,
     "slurm: most tasks in one sbatch --array (1000; also capped by MaxArraySize)"},
    {"worker", OPT_STRING, OFF(worker_path), 0, 0, "the xsworker binary"},
    {"tile-timeout", OPT_DOUBLE, OFF(tile_timeout), 0.1, 1e7,
     "most seconds per tile, the ceiling of its own timeout (600)"},
    {"tile-timeout-floor", OPT_DOUBLE, OFF(tile_timeout_floor), 0.1, 1e7,
     "least seconds per tile (10)"},
    {"tile-timeout-factor", OPT_DOUBLE, OFF(tile_timeout_factor), 1, 1000,
     "a tile's timeout: this x its predicted seconds (4)"},
    {"tile-attempts", OPT_INT, OFF(tile_attempts), 1, 100, "attempts per tile (3)"},
    {"prepass-timeout", OPT_DOUBLE, OFF(prepass_timeout), 0.1, 1e7, "prepass seconds (3600)"},
    {"worker-start-timeout", OPT_DOUBLE, OFF(worker_start_timeout), 0.1, 1e7,
     "seconds for a worker to load the scene (300)"},
    {"compare-timeout", OPT_DOUBLE, OFF(compare_timeout), 0.1, 1e7,
     "seconds for GET /v1/compare (120)"},
    {"max-body", OPT_SIZE, OFF(max_body), 1024, 1e12, "request body bytes (64 MiB)"},
    {"max-header", OPT_SIZE, OFF(max_header), 1024, 1e9, "request head bytes (64 KiB)"},
    {"header-timeout", OPT_DOUBLE, OFF(header_timeout), 0.01, 1e6, "seconds to send a head (10)"},
    {"idle-timeout", OPT_DOUBLE, OFF(idle_timeout), 0.01, 1e6, "idle keep-alive seconds (60)"},
    {"max-write-queue", OPT_SIZE, OFF(max_write_queue), 4096, 1e12,
     "bytes queued to one connection (256 MiB)"},
    {"max-connections", OPT_INT, OFF(max_connections), 1, 1000000, "open connections (1024)"},
    {"max-dim", OPT_INT, OFF(max_dim), 1, 16384, "film width and height (16384)"},
    {"max-spp", OPT_INT, OFF(max_spp), 1, 65535, "render.max_spp (65535)"},
    {"max-queue", OPT_INT, OFF(max_queue), 1, 100000000, "unfinished jobs (10000)"},
    {"max-batch-jobs", OPT_INT, OFF(max_batch_jobs), 1, 100000, "jobs in one batch (1000)"},
    {"worker-nice", OPT_INT, OFF(worker_nice), 0, 19, "nice steps for workers (10)"},
    {"worker-max-memory", OPT_SIZE, OFF(worker_max_memory), 0, 1e15,
     "address space per worker (16G; 0 = none)"},
    {"worker-cpu-seconds", OPT_DOUBLE, OFF(worker_cpu_seconds), 0, 1e9,
     "CPU seconds per worker (604800; 0 = none)"},
    {"worker-max-files", OPT_INT, OFF(worker_max_files), 0, 1000000,
     "open files per worker (256; 0 = none)"},
    {"worker-max-file-size", OPT_SIZE, OFF(worker_max_file_size), 0, 1e15,
     "bytes per file a worker writes (0 = none)"},
    {"worker-user", OPT_STRING, OFF(worker_user), 0, 0,
     "run workers as this user (xsd as root)"},
    {"drain-seconds", OPT_DOUBLE, OFF(drain_seconds), 0, 1e7,
     "on SIGTERM, let running tiles finish this long (0)"},
    {"lag-ms", OPT_DOUBLE, OFF(lag_ms), 0, 1e6, "log loop turns over this (20; 0 = off)"},
    {"web-root", OPT_STRING, OFF(web_root), 0, 0, "the web page's files (default: installed)"},
    {"bench-dir", OPT_STRING, OFF(bench_dir), 0, 0, "benchmark CSVs the page may plot"},
    {"quiet", OPT_FLAG, OFF(quiet), 0, 0, "log only warnings and errors"},
};

#define N_OPTS (sizeof opts / sizeof *opts)

const char *xs_config_usage(void)
{
    static char text[8192];
    if (text[0])
        return text;
    size_t n = (size_t)snprintf(text, sizeof text,
                                "usage: xsd [--config FILE] [OPTION VALUE]...\n"
                                "  --config FILE            `key = value` lines, keys as below\n");
    for (size_t i = 0; i < N_OPTS && n < sizeof text; i++) {
        char left[64];
        snprintf(left, sizeof left, "--%s%s", opts[i].name,
                 opts[i].type == OPT_FLAG ? "" : " V");
        n += (size_t)snprintf(text + n, sizeof text - n, "  %-24s %s\n", left, opts[i].help);
    }
    return text;
}

static const opt_t *opt_find(const char *name)
{
    for (size_t i = 0; i < N_OPTS; i++)
        if (!strcmp(opts[i].name, name))
            return &opts[i];
    return NULL;
}

/* Parses "64M", "1k", "1048576" (binary multiples) into *out. */
static int parse_size(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || errno || !isfinite(v))
        return -1;
    switch (toupper((unsigned char)*end)) {
    case 'K': v *= 1024.0; end++; break;
    case 'M': v *= 1024.0 * 1024.0; end++; break;
    case 'G': v *= 1024.0 * 1024.0 * 1024.0; end++; break;
    default: break;
    }
    if (toupper((unsigned char)*end) == 'I' && toupper((unsigned char)end[1]) == 'B')
        end += 2;
    else if (toupper((unsigned char)*end) == 'B')
        end++;
    if (*end)
        return -1;
    *out = v;
    return 0;
}

/* Applies one setting; `where` names the flag or the file line for the error. */
static int opt_apply(xs_config_t *cfg, const opt_t *o, const char *val, const char *where,
                     xs_error_t *err)
{
    char *base = (char *)cfg;
    double v;
    char *end;
    switch (o->type) {
    case OPT_STRING: {
        char **slot = (char **)(base + o->offset);
        if (!*val)
            return xs_error_set(err, XS_EUSAGE, where, "needs a non-empty value");
        char *copy = strdup(val);
        if (!copy)
            return xs_error_set(err, XS_ENOMEM, where, "out of memory");
        free(*slot);
        *slot = copy;
        return 0;
    }
    case OPT_FLAG: {
        bool *slot = (bool *)(base + o->offset);
        if (!val || !strcmp(val, "true") || !strcmp(val, "1") || !strcmp(val, "yes"))
            *slot = true;
        else if (!strcmp(val, "false") || !strcmp(val, "0") || !strcmp(val, "no"))
            *slot = false;
        else
            return xs_error_set(err, XS_EUSAGE, where, "must be true or false, got '%s'", val);
        return 0;
    }
    case OPT_INT:
        errno = 0;
        v = strtod(val, &end);
        if (end == val || *end || errno || v != floor(v) || v < o->min || v > o->max)
            return xs_error_set(err, XS_EUSAGE, where, "must be an integer in %.0f..%.0f, got '%s'",
                                o->min, o->max, val);
        *(int *)(base + o->offset) = (int)v;
        return 0;
    case OPT_DOUBLE:
        errno = 0;
        v = strtod(val, &end);
        if (end == val || *end || errno || !isfinite(v) || v < o->min || v > o->max)
            return xs_error_set(err, XS_EUSAGE, where, "must be a number in %g..%g, got '%s'",
                                o->min, o->max, val);
        *(double *)(base + o->offset) = v;
        return 0;
    case OPT_SIZE:
        if (parse_size(val, &v) || v < o->min || v > o->max || v != floor(v))
            return xs_error_set(err, XS_EUSAGE, where,
                                "must be a byte count (e.g. 65536, 64K, 64M) in %.0f..%.0f, "
                                "got '%s'",
                                o->min, o->max, val);
        *(size_t *)(base + o->offset) = (size_t)v;
        return 0;
    }
    return XS_EINTERNAL;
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
    FILE *f = fopen(path, "r");
    if (!f)
        return xs_error_set(err, -errno, "--config", "cannot open %s: %s", path,
                            strerror(errno));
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
        const opt_t *o = opt_find(key);
        if (!o)
            rc = xs_error_set(err, XS_EUSAGE, where, "unknown setting '%s'", key);
        else if (!val && o->type != OPT_FLAG)
            rc = xs_error_set(err, XS_EUSAGE, where, "expected `%s = VALUE`", key);
        else
            rc = opt_apply(cfg, o, val, where, err);
    }
    fclose(f);
    return rc;
}

/* One pass over argv: with config_only it only records --config, otherwise applies the rest. */
static int parse_args(xs_config_t *cfg, int argc, char **argv, bool config_only, bool *exit_now,
                      xs_error_t *err)
{
    for (int i = 1; i < argc; i++) {
        const char *arg = argv[i];
        if (!strcmp(arg, "-h") || !strcmp(arg, "--help")) {
            if (!config_only) {
                fputs(xs_config_usage(), stdout);
                *exit_now = true;
            }
            return 0;
        }
        if (!strcmp(arg, "--version")) {
            if (!config_only) {
                puts("xsd 0.1.0");
                *exit_now = true;
            }
            return 0;
        }
        if (strncmp(arg, "--", 2))
            return xs_error_set(err, XS_EUSAGE, arg, "unexpected argument (see xsd --help)");
        char name[128];
        const char *val = NULL;
        const char *eq = strchr(arg + 2, '=');
        size_t n = eq ? (size_t)(eq - arg - 2) : strlen(arg + 2);
        if (n >= sizeof name)
            return xs_error_set(err, XS_EUSAGE, arg, "unknown option (see xsd --help)");
        memcpy(name, arg + 2, n);
        name[n] = 0;
        if (eq)
            val = eq + 1;
        if (!strcmp(name, "config")) {
            if (!val && i + 1 < argc)
                val = argv[++i];
            if (!val)
                return xs_error_set(err, XS_EUSAGE, "--config", "needs a value");
            if (config_only) {
                free(cfg->config_file);
                if (!(cfg->config_file = strdup(val)))
                    return XS_ENOMEM;
            }
            continue;
        }
        const opt_t *o = opt_find(name);
        if (!o)
            return xs_error_set(err, XS_EUSAGE, arg, "unknown option (see xsd --help)");
        if (!val && o->type != OPT_FLAG) {
            if (i + 1 >= argc)
                return xs_error_set(err, XS_EUSAGE, arg, "needs a value");
            val = argv[++i];
        }
        if (config_only)
            continue;
        char where[160];
        snprintf(where, sizeof where, "--%s", o->name);
        int rc = opt_apply(cfg, o, val, where, err);
        if (rc)
            return rc;
    }
    return 0;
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
        return xs_error_set(err, XS_EUSAGE, "--worker", "cannot find xsd's own path; give --worker");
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
    *exit_now = false;
    int rc = parse_args(cfg, argc, argv, true, exit_now, err);
    if (!rc && cfg->config_file)
        rc = load_file(cfg, cfg->config_file, err);
    if (!rc)
        rc = parse_args(cfg, argc, argv, false, exit_now, err);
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
        if (opts[i].type == OPT_STRING) {
            char **slot = (char **)((char *)cfg + opts[i].offset);
            free(*slot);
            *slot = NULL;
        }
    free(cfg->listen_host);
    free(cfg->token);
    free(cfg->config_file);
    cfg->listen_host = cfg->token = cfg->config_file = NULL;
}
