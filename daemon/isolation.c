/*
 * Limits and user of xsd's children (see isolation.h). The settings live in one static
 * struct filled once at startup (xs_isolation_init, before the loop and before any spawn);
 * after that it is only read, from the loop thread (wrap) and the pool (prepare_dir).
 */
#include "daemon/isolation.h"

#include <errno.h>
#include <grp.h>
#include <inttypes.h>
#include <limits.h>
#include <pwd.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

static struct {
    bool on;
    char self[PATH_MAX];
    unsigned long long as, fsize, cpu, nofile; /* 0 = no limit */
    bool drop;
    uid_t uid;
    gid_t gid;
} iso;

/* xsd's own open-file limit must hold max-connections sockets plus its files and pipes:
 * the soft limit goes up to what that needs, as far as the hard limit allows (the default
 * soft limit of 1024 would make the 1000th connection fail with EMFILE). */
static void raise_own_nofile(const xs_config_t *cfg)
{
    struct rlimit r;
    if (getrlimit(RLIMIT_NOFILE, &r))
        return;
    rlim_t want = (rlim_t)cfg->max_connections + 64 + 8 * (rlim_t)cfg->workers;
    if (r.rlim_cur != RLIM_INFINITY && r.rlim_cur < want) {
        r.rlim_cur = r.rlim_max == RLIM_INFINITY || r.rlim_max > want ? want : r.rlim_max;
        if (setrlimit(RLIMIT_NOFILE, &r) == 0 && r.rlim_cur < want)
            fprintf(stderr,
                    "xsd: warning: open-file limit %llu (hard) is below the %llu that "
                    "max-connections %d needs\n",
                    (unsigned long long)r.rlim_cur, (unsigned long long)want, cfg->max_connections);
    }
}

int xs_isolation_init(const xs_config_t *cfg, xs_error_t *err)
{
    ssize_t n = readlink("/proc/self/exe", iso.self, sizeof iso.self - 1);
    if (n <= 0)
        return xs_error_set(err, XS_EUSAGE, "--worker-max-memory",
                            "cannot find xsd's own binary (/proc/self/exe) to start workers "
                            "through: %s",
                            strerror(errno));
    iso.self[n] = 0;
    iso.as = cfg->worker_max_memory;
    iso.fsize = cfg->worker_max_file_size;
    iso.cpu = (unsigned long long)cfg->worker_cpu_seconds;
    iso.nofile = (unsigned long long)cfg->worker_max_files;
    iso.drop = false;
    if (cfg->worker_user) {
        errno = 0;
        struct passwd *pw = getpwnam(cfg->worker_user);
        if (!pw)
            return xs_error_set(err, XS_EUSAGE, "--worker-user", "no such user '%s'%s%s",
                                cfg->worker_user, errno ? ": " : "", errno ? strerror(errno) : "");
        if (geteuid() != 0 && pw->pw_uid != geteuid())
            return xs_error_set(err, XS_EUSAGE, "--worker-user",
                                "running workers as '%s' needs xsd to run as root",
                                cfg->worker_user);
        if (pw->pw_uid == 0)
            return xs_error_set(err, XS_EUSAGE, "--worker-user",
                                "'%s' is root: give an unprivileged account", cfg->worker_user);
        iso.drop = geteuid() == 0;
        iso.uid = pw->pw_uid;
        iso.gid = pw->pw_gid;
    } else if (geteuid() == 0 && !cfg->quiet) {
        fprintf(stderr, "xsd: warning: running as root and workers run as root too; "
                        "set worker-user to an unprivileged account\n");
    }
    raise_own_nofile(cfg);
    iso.on = true;
    return 0;
}

bool xs_isolation_active(void)
{
    return iso.on;
}

char **xs_isolation_wrap(const char *file, char *const *args)
{
    size_t n_args = 0, bytes = 0;
    while (args[n_args])
        bytes += strlen(args[n_args++]) + 1;
    enum { N_FIXED = 9 }; /* self, mode, six settings, "--" */
    char fixed[6][48];
    snprintf(fixed[0], sizeof fixed[0], "as=%llu", iso.as);
    snprintf(fixed[1], sizeof fixed[1], "cpu=%llu", iso.cpu);
    snprintf(fixed[2], sizeof fixed[2], "nofile=%llu", iso.nofile);
    snprintf(fixed[3], sizeof fixed[3], "fsize=%llu", iso.fsize);
    snprintf(fixed[4], sizeof fixed[4], "uid=%lld", iso.drop ? (long long)iso.uid : -1LL);
    snprintf(fixed[5], sizeof fixed[5], "gid=%lld", iso.drop ? (long long)iso.gid : -1LL);
    bytes += strlen(iso.self) + 1 + strlen("--exec-worker") + 1 + 3 + strlen(file) + 1;
    for (int i = 0; i < 6; i++)
        bytes += strlen(fixed[i]) + 1;
    size_t n_ptr = N_FIXED + 1 + n_args + 1;
    char **v = malloc(n_ptr * sizeof *v + bytes);
    if (!v)
        return NULL;
    char *p = (char *)(v + n_ptr);
    size_t k = 0;
#define PUT(s)                                                                                     \
    do {                                                                                           \
        size_t len_ = strlen(s) + 1;                                                               \
        memcpy(p, (s), len_);                                                                      \
        v[k++] = p;                                                                                \
        p += len_;                                                                                 \
    } while (0)
    PUT(iso.self);
    PUT("--exec-worker");
    for (int i = 0; i < 6; i++)
        PUT(fixed[i]);
    PUT("--");
    PUT(file);
    for (size_t i = 0; i < n_args; i++)
        PUT(args[i]);
#undef PUT
    v[k] = NULL;
    return v;
}

int xs_isolation_prepare_dir(const char *job_dir)
{
    if (!iso.drop)
        return 0;
    char path[PATH_MAX + 16];
    if (chown(job_dir, iso.uid, iso.gid))
        return -errno;
    snprintf(path, sizeof path, "%s/tiles", job_dir);
    if (chown(path, iso.uid, iso.gid) && errno != ENOENT)
        return -errno;
    return 0;
}

int xs_isolation_prepare_state(const char *state_dir, const char *jobs_dir)
{
    if (!iso.drop)
        return 0;
    struct stat st;
    if (stat(state_dir, &st) || chmod(state_dir, (st.st_mode & 07777) | 0111))
        return -errno;
    if (stat(jobs_dir, &st) || chmod(jobs_dir, (st.st_mode & 07777) | 0111))
        return -errno;
    return 0;
}

/* In the checking child: can this process reach path with mode (X_OK, R_OK | X_OK) through
 * folders it may enter? On failure "FIELD\tsentence" into msg and false. */
static bool reach(const char *field, const char *user, const char *path, int mode, const char *verb,
                  char *msg, size_t n)
{
    char prefix[PATH_MAX];
    size_t len = strlen(path);
    if (len >= sizeof prefix) {
        snprintf(msg, n, "%s\t%s: the path is too long to check", field, path);
        return false;
    }
    const char *bad = NULL, *bad_verb = NULL;
    int bad_errno = 0;
    /* Every folder on the way, "/", "/a", "/a/b", then the path itself with its own mode. */
    for (size_t i = 0; i < len && !bad; i++) {
        if (path[i] != '/' || (i && path[i - 1] == '/'))
            continue;
        size_t k = i ? i : 1;
        memcpy(prefix, path, k);
        prefix[k] = 0;
        if (access(prefix, X_OK)) {
            bad = prefix;
            bad_verb = "enter";
            bad_errno = errno;
        }
    }
    if (!bad && access(path, mode)) {
        bad = path;
        bad_verb = verb;
        bad_errno = errno;
    }
    if (!bad)
        return true;
    struct stat st;
    char how[128] = "";
    if (!stat(bad, &st)) {
        struct passwd *pw = getpwuid(st.st_uid);
        snprintf(how, sizeof how, " (mode %04o, owner %s)", (unsigned)(st.st_mode & 07777),
                 pw ? pw->pw_name : "?");
    }
    if (bad == path)
        snprintf(msg, n, "%s\tworker-user '%s' cannot %s %s%s: %s", field, user, bad_verb, bad, how,
                 strerror(bad_errno));
    else
        snprintf(msg, n, "%s\tworker-user '%s' cannot reach %s: it cannot %s the folder %s%s: %s",
                 field, user, path, bad_verb, bad, how, strerror(bad_errno));
    return false;
}

int xs_isolation_check_reach(const xs_config_t *cfg, const char *state_dir, const char *jobs_dir,
                             xs_error_t *err)
{
    if (!iso.drop || (cfg->backend && strcmp(cfg->backend, "local")))
        return 0;
    const char *user = cfg->worker_user;
    int fds[2];
    if (pipe(fds))
        return xs_error_set(err, -errno, "--worker-user", "cannot check what '%s' may reach: %s",
                            user, strerror(errno));
    fflush(NULL);
    pid_t pid = fork();
    if (pid < 0) {
        int e = errno;
        close(fds[0]);
        close(fds[1]);
        return xs_error_set(err, -e, "--worker-user", "cannot check what '%s' may reach: %s", user,
                            strerror(e));
    }
    if (pid == 0) {
        /* The child: the same drop as the wrapper (xs_isolation_exec_main), then looks. */
        close(fds[0]);
        char msg[2 * PATH_MAX + 512] = "";
        size_t n = sizeof msg;
        if (setgroups(0, NULL) || setgid(iso.gid) || setuid(iso.uid))
            snprintf(msg, n, "--worker-user\tcannot switch to '%s' (uid %lld): %s", user,
                     (long long)iso.uid, strerror(errno));
        else if (reach("--worker", user, cfg->worker_path, X_OK, "execute", msg, n) &&
                 reach("--state", user, state_dir, X_OK, "enter", msg, n) &&
                 reach("--state", user, jobs_dir, X_OK, "enter", msg, n))
            reach("--scene-root", user, cfg->scene_root, R_OK | X_OK, "read", msg, n);
        size_t len = strlen(msg), off = 0;
        while (off < len) {
            ssize_t w = write(fds[1], msg + off, len - off);
            if (w <= 0)
                break;
            off += (size_t)w;
        }
        _exit(0);
    }
    close(fds[1]);
    char msg[2 * PATH_MAX + 512];
    size_t got = 0;
    for (;;) {
        ssize_t r = read(fds[0], msg + got, sizeof msg - 1 - got);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0)
            break;
        got += (size_t)r;
        if (got >= sizeof msg - 1)
            break;
    }
    msg[got] = 0;
    close(fds[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR)
        ;
    if (!got && WIFEXITED(status) && WEXITSTATUS(status) == 0)
        return 0;
    if (!got)
        return xs_error_set(err, XS_EUSAGE, "--worker-user",
                            "the check of what '%s' may reach ended abnormally (status %d)", user,
                            status);
    char *tab = strchr(msg, '\t');
    const char *text = msg;
    if (tab) {
        *tab = 0;
        text = tab + 1;
    }
    return xs_error_set(err, XS_EUSAGE, tab ? msg : "--worker-user",
                        "%s; the workers run as '%s' and could not start: fix the permissions "
                        "or choose paths that user can reach",
                        text, user);
}

bool xs_isolation_is_exec(int argc, char **argv)
{
    return argc > 1 && !strcmp(argv[1], "--exec-worker");
}

/* "name=VALUE" into *out; false when the argument is not that. */
static bool setting(const char *arg, const char *name, long long *out)
{
    size_t n = strlen(name);
    if (strncmp(arg, name, n) || arg[n] != '=')
        return false;
    char *end;
    errno = 0;
    long long v = strtoll(arg + n + 1, &end, 10);
    if (errno || end == arg + n + 1 || *end)
        return false;
    *out = v;
    return true;
}

static int limit(int resource, const char *what, unsigned long long soft, unsigned long long hard)
{
    struct rlimit cur;
    if (getrlimit(resource, &cur))
        return -1;
    /* A limit above the current hard one cannot be set without privilege; keep the lower. */
    if (cur.rlim_max != RLIM_INFINITY && hard > cur.rlim_max && geteuid() != 0)
        hard = cur.rlim_max;
    if (soft > hard)
        soft = hard;
    struct rlimit r = {.rlim_cur = (rlim_t)soft, .rlim_max = (rlim_t)hard};
    if (setrlimit(resource, &r)) {
        fprintf(stderr, "xsd --exec-worker: cannot set the %s limit to %llu: %s\n", what, soft,
                strerror(errno));
        return -1;
    }
    return 0;
}

int xs_isolation_exec_main(int argc, char **argv)
{
    const char *names[] = {"as", "cpu", "nofile", "fsize", "uid", "gid"};
    long long val[6];
    int i = 2;
    for (int k = 0; k < 6; k++, i++)
        if (i >= argc || !setting(argv[i], names[k], &val[k])) {
            fprintf(stderr,
                    "xsd --exec-worker: expected %s=N, got '%s' (this mode is for xsd "
                    "itself)\n",
                    names[k], i < argc ? argv[i] : "");
            return 127;
        }
    if (i + 2 > argc || strcmp(argv[i], "--")) {
        fprintf(stderr, "xsd --exec-worker: expected -- FILE ARGV...\n");
        return 127;
    }
    const char *file = argv[i + 1];
    char **child_argv = argv + i + 2;
    if (!child_argv[0])
        child_argv = argv + i + 1;
    if ((val[0] > 0 && limit(RLIMIT_AS, "address-space", (unsigned long long)val[0],
                             (unsigned long long)val[0])) ||
        (val[1] > 0 && limit(RLIMIT_CPU, "CPU-time", (unsigned long long)val[1],
                             (unsigned long long)val[1] + 5)) ||
        (val[2] > 0 && limit(RLIMIT_NOFILE, "open-files", (unsigned long long)val[2],
                             (unsigned long long)val[2])) ||
        (val[3] > 0 && limit(RLIMIT_FSIZE, "file-size", (unsigned long long)val[3],
                             (unsigned long long)val[3])) ||
        limit(RLIMIT_CORE, "core-size", 0, 0))
        return 127;
    /* A write past RLIMIT_FSIZE then fails with EFBIG, which the worker reports with the
     * file's name, instead of killing it silently. Ignored signals stay ignored across exec. */
    signal(SIGXFSZ, SIG_IGN);
    if (val[4] >= 0) {
        uid_t uid = (uid_t)val[4];
        gid_t gid = (gid_t)(val[5] >= 0 ? val[5] : val[4]);
        if (setgroups(0, NULL) || setgid(gid) || setuid(uid)) {
            fprintf(stderr, "xsd --exec-worker: cannot switch to uid %lld gid %lld: %s\n",
                    (long long)uid, (long long)gid, strerror(errno));
            return 127;
        }
        if (uid != 0 && setuid(0) == 0) {
            fprintf(stderr, "xsd --exec-worker: could regain root after dropping it\n");
            return 127;
        }
    }
    /* A bare name (the Slurm client commands) is looked up in PATH, as uv_spawn would. */
    execvp(file, child_argv);
    fprintf(stderr, "xsd: cannot run %s: %s\n", file, strerror(errno));
    return 127;
}
