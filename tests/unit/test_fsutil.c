/*
 * Unit tests for proto/fsutil.c, the atomic write every xsfarm writer goes through.
 *
 * The system calls are wrapped (the executable is linked with -Wl,--wrap=write,fsync,close,
 * rename; see meson.build), so the test sees the order in which xs_write_atomic makes them
 * and can make any of them fail. What a power cut keeps is judged from that order, with the
 * rules of POSIX file systems: bytes written to a file are durable only once the file is
 * fsynced, and a rename only once its folder is fsynced. A killed process is a weaker fault
 * (the page cache survives it); tests/integration/test_xsd_crash_writes.sh covers that one
 * with a real daemon.
 *
 * Also: the content and the mode of the written file, that a failure at each step leaves the
 * old file untouched and no temporary file behind, error messages naming the path and the
 * step, the streaming form (open, write, commit, abort), and the test hook
 * XS_TEST_KILL_AFTER_WRITE in a child process.
 */
#include "proto/fsutil.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdbool.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "tests/unit/xs_test.h"

/* ---- The wrapped system calls ---- */

ssize_t __real_write(int fd, const void *buf, size_t n);
int __real_fsync(int fd);
int __real_close(int fd);
int __real_rename(const char *from, const char *to);
ssize_t __wrap_write(int fd, const void *buf, size_t n);
int __wrap_fsync(int fd);
int __wrap_close(int fd);
int __wrap_rename(const char *from, const char *to);

enum ev_kind { EV_WRITE, EV_FSYNC_FILE, EV_FSYNC_DIR, EV_CLOSE, EV_RENAME };

typedef struct event {
    enum ev_kind kind;
    char path[1024]; /* the file or folder; for a rename, the target */
    char from[1024]; /* a rename's source */
} event_t;

#define MAX_EVENTS 256
static event_t events[MAX_EVENTS];
static int n_events;
static bool recording;
/* The call to fail with fail_errno, or -1; for EV_FSYNC_* the fsync of that kind. */
static int fail_kind = -1, fail_errno;

static void fd_path(int fd, char *out, size_t n)
{
    char link[64];
    snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
    ssize_t k = readlink(link, out, n - 1);
    out[k < 0 ? 0 : k] = '\0';
}

static int record(enum ev_kind kind, int fd, const char *from, const char *to)
{
    if (!recording || n_events >= MAX_EVENTS)
        return 0;
    event_t *e = &events[n_events++];
    e->kind = kind;
    e->from[0] = '\0';
    if (fd >= 0)
        fd_path(fd, e->path, sizeof e->path);
    else
        snprintf(e->path, sizeof e->path, "%s", to ? to : "");
    if (from)
        snprintf(e->from, sizeof e->from, "%s", from);
    if ((int)kind != fail_kind)
        return 0;
    errno = fail_errno;
    return -1;
}

ssize_t __wrap_write(int fd, const void *buf, size_t n)
{
    if (fd > 2 && record(EV_WRITE, fd, NULL, NULL))
        return -1;
    return __real_write(fd, buf, n);
}

int __wrap_fsync(int fd)
{
    struct stat st;
    bool dir = fstat(fd, &st) == 0 && S_ISDIR(st.st_mode);
    if (record(dir ? EV_FSYNC_DIR : EV_FSYNC_FILE, fd, NULL, NULL))
        return -1;
    return __real_fsync(fd);
}

int __wrap_close(int fd)
{
    struct stat st;
    /* Folders are opened only to be synced; their close says nothing. */
    bool dir = fstat(fd, &st) == 0 && S_ISDIR(st.st_mode);
    if (!dir && record(EV_CLOSE, fd, NULL, NULL)) {
        __real_close(fd);
        return -1;
    }
    return __real_close(fd);
}

int __wrap_rename(const char *from, const char *to)
{
    char absf[600], abst[600], cwd[256];
    if (!getcwd(cwd, sizeof cwd))
        cwd[0] = '\0';
    snprintf(absf, sizeof absf, "%s%s%s", from[0] == '/' ? "" : cwd, from[0] == '/' ? "" : "/",
             from);
    snprintf(abst, sizeof abst, "%s%s%s", to[0] == '/' ? "" : cwd, to[0] == '/' ? "" : "/", to);
    if (record(EV_RENAME, -1, absf, abst))
        return -1;
    return __real_rename(from, to);
}

static void start_recording(int kind, int e)
{
    n_events = 0;
    fail_kind = kind;
    fail_errno = e;
    recording = true;
}

static void stop_recording(void)
{
    recording = false;
    fail_kind = -1;
}

/* ---- Helpers ---- */

static char tmpdir[256];

static void tmp_path(char *buf, size_t n, const char *name)
{
    snprintf(buf, n, "%s/%s", tmpdir, name);
}

static int dir_entries(void)
{
    return xs_test_dir_entries(tmpdir);
}

/* The whole file as a string ("" when it cannot be read). */
static const char *slurp(const char *path)
{
    static char buf[65536];
    FILE *f = fopen(path, "rb");
    size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
    if (f)
        fclose(f);
    buf[n] = '\0';
    return buf;
}

static void dirname_of(const char *path, char *out, size_t n)
{
    snprintf(out, n, "%s", path);
    char *slash = strrchr(out, '/');
    if (slash)
        *slash = '\0';
}

/*
 * What a power cut at any point of the recorded calls could leave at `path`, judged by the
 * rules above: is the file there with all its bytes once the call returned? True when the
 * file holding the bytes was fsynced after its last write and before a rename gave it the
 * final name in the same folder, and that folder was fsynced after the rename.
 */
static bool durable_after(const char *path)
{
    char dir[1024];
    dirname_of(path, dir, sizeof dir);
    int ren = -1;
    for (int i = 0; i < n_events; i++)
        if (events[i].kind == EV_RENAME && !strcmp(events[i].path, path))
            ren = i;
    if (ren < 0)
        return false;
    const char *tmp = events[ren].from;
    char tdir[1024];
    dirname_of(tmp, tdir, sizeof tdir);
    if (strcmp(tdir, dir))
        return false; /* a rename across folders is not atomic */
    int last_write = -1, synced = -1;
    for (int i = 0; i < ren; i++) {
        if (strcmp(events[i].path, tmp))
            continue;
        if (events[i].kind == EV_WRITE)
            last_write = i;
        if (events[i].kind == EV_FSYNC_FILE)
            synced = i;
    }
    if (last_write < 0 || synced < last_write)
        return false;
    for (int i = ren + 1; i < n_events; i++)
        if (events[i].kind == EV_FSYNC_DIR && !strcmp(events[i].path, dir))
            return true;
    return false;
}

/* ---- Tests ---- */

static void test_writes_whole_file(void)
{
    char path[512];
    tmp_path(path, sizeof path, "a.json");
    xs_error_t err = {0};
    start_recording(-1, 0);
    int rc = xs_write_atomic(path, "{\"a\":1}\n", 8, 0644, &err);
    stop_recording();
    XS_CHECK_INT(rc, 0);
    XS_CHECK_STR(slurp(path), "{\"a\":1}\n");
    XS_CHECK(durable_after(path));
    XS_CHECK_INT(dir_entries(), 1);
    struct stat st;
    XS_CHECK_INT(stat(path, &st), 0);
    mode_t mask = umask(0);
    umask(mask);
    XS_CHECK_INT(st.st_mode & 0777, 0644 & ~mask);
    /* Replacing keeps no trace of the old content. */
    XS_CHECK_INT(xs_write_atomic(path, "x", 1, 0644, NULL), 0);
    XS_CHECK_STR(slurp(path), "x");
    /* An empty file is a file too. */
    XS_CHECK_INT(xs_write_atomic(path, "", 0, 0644, NULL), 0);
    XS_CHECK_STR(slurp(path), "");
    XS_CHECK_INT(dir_entries(), 1);
    unlink(path);
}

static void test_order_is_durable(void)
{
    /* The judge itself: a write without the final fsyncs is not durable. */
    char path[512];
    tmp_path(path, sizeof path, "judge.txt");
    n_events = 0;
    events[n_events++] = (event_t){.kind = EV_WRITE, .path = "/x/f.tmp"};
    events[n_events] = (event_t){.kind = EV_RENAME};
    snprintf(events[n_events].path, sizeof events[n_events].path, "%s", path);
    snprintf(events[n_events].from, sizeof events[n_events].from, "%s.tmp", path);
    n_events++;
    XS_CHECK(!durable_after(path));

    /* A large write, in the streaming form, is durable in the same way. */
    static char big[1 << 20];
    for (size_t i = 0; i < sizeof big; i++)
        big[i] = (char)('a' + i % 26);
    xs_atomic_t a;
    start_recording(-1, 0);
    int rc = xs_atomic_open(&a, path, 0600, NULL);
    for (int k = 0; rc == 0 && k < 4; k++)
        rc = xs_atomic_write(&a, big, sizeof big / 4, NULL);
    if (rc == 0)
        rc = xs_atomic_commit(&a, NULL);
    stop_recording();
    XS_CHECK_INT(rc, 0);
    XS_CHECK(durable_after(path));
    XS_CHECK_INT(a.fd, -1);
    struct stat st;
    XS_CHECK_INT(stat(path, &st), 0);
    XS_CHECK_INT(st.st_size, (long long)(sizeof big / 4) * 4);
    /* Aborting after a commit does nothing. */
    xs_atomic_abort(&a);
    XS_CHECK_INT(stat(path, &st), 0);
    unlink(path);
    XS_CHECK_INT(dir_entries(), 0);
}

/* A failure at `kind` leaves the old file as it was and nothing else, with a message. */
static void fail_at(int kind, const char *word, bool replaced)
{
    char path[512];
    tmp_path(path, sizeof path, "old.txt");
    XS_CHECK_INT(xs_write_atomic(path, "old", 3, 0644, NULL), 0);
    xs_error_t err = {0};
    start_recording(kind, EIO);
    int rc = xs_write_atomic(path, "new", 3, 0644, &err);
    stop_recording();
    XS_CHECK_INT(rc, -EIO);
    XS_CHECK_INT(err.code, -EIO);
    XS_CHECK_CONTAINS(err.message, path);
    XS_CHECK_CONTAINS(err.message, word);
    XS_CHECK_CONTAINS(err.message, strerror(EIO));
    XS_CHECK_STR(slurp(path), replaced ? "new" : "old");
    XS_CHECK_INT(dir_entries(), 1);
    unlink(path);
}

static void test_failures(void)
{
    fail_at(EV_WRITE, ": write: ", false);
    fail_at(EV_FSYNC_FILE, ": fsync: ", false);
    fail_at(EV_CLOSE, ": close: ", false);
    fail_at(EV_RENAME, ": rename: ", false);
    /* The file is in place, but its rename may not survive a crash: the caller hears. */
    fail_at(EV_FSYNC_DIR, ": syncing the directory: ", true);

    xs_error_t err = {0};
    XS_CHECK_INT(xs_write_atomic("/nonexistent-xs-dir/f", "x", 1, 0644, &err), -ENOENT);
    XS_CHECK_CONTAINS(err.message, "/nonexistent-xs-dir/f.tmp.");
    XS_CHECK_CONTAINS(err.message, ": cannot create: ");

    char longp[PATH_MAX + 16];
    memset(longp, 'a', sizeof longp - 1);
    longp[sizeof longp - 1] = '\0';
    xs_error_clear(&err);
    XS_CHECK_INT(xs_write_atomic(longp, "x", 1, 0644, &err), -ENAMETOOLONG);
    XS_CHECK_INT(err.code, -ENAMETOOLONG);

    /* An aborted write leaves nothing. */
    char path[512];
    tmp_path(path, sizeof path, "aborted.txt");
    xs_atomic_t a;
    XS_CHECK_INT(xs_atomic_open(&a, path, 0644, NULL), 0);
    XS_CHECK_INT(xs_atomic_write(&a, "partial", 7, NULL), 0);
    xs_atomic_abort(&a);
    xs_atomic_abort(&a);
    XS_CHECK_INT(dir_entries(), 0);
}

/* Runs xs_write_atomic(path) in a child with XS_TEST_KILL_AFTER_WRITE=value; its status. */
static int child_write(const char *path, const char *value)
{
    fflush(stderr);
    pid_t pid = fork();
    if (pid == 0) {
        if (value)
            setenv("XS_TEST_KILL_AFTER_WRITE", value, 1);
        else
            unsetenv("XS_TEST_KILL_AFTER_WRITE");
        _exit(xs_write_atomic(path, "complete\n", 9, 0644, NULL) ? 3 : 0);
    }
    int status = 0;
    waitpid(pid, &status, 0);
    return status;
}

static void test_kill_hook(void)
{
    char path[512];
    tmp_path(path, sizeof path, "job.json");
    int st = child_write(path, "job.json");
    XS_CHECK(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL);
    XS_CHECK_STR(slurp(path), "complete\n");
    XS_CHECK_INT(dir_entries(), 1);
    unlink(path);
    /* Inert when unset, empty or not part of the path. */
    const char *inert[] = {NULL, "", "render.json"};
    for (int i = 0; i < 3; i++) {
        st = child_write(path, inert[i]);
        XS_CHECK(WIFEXITED(st) && WEXITSTATUS(st) == 0);
        XS_CHECK_STR(slurp(path), "complete\n");
        unlink(path);
    }
}

int main(void)
{
    snprintf(tmpdir, sizeof tmpdir, "/tmp/xs_test_fsutil.XXXXXX");
    if (!mkdtemp(tmpdir))
        XS_SKIP("cannot make a temporary folder: %s", strerror(errno));
    unsetenv("XS_TEST_KILL_AFTER_WRITE");
    XS_RUN(test_writes_whole_file);
    XS_RUN(test_order_is_durable);
    XS_RUN(test_failures);
    XS_RUN(test_kill_hook);
    rmdir(tmpdir);
    return xs_test_finish();
}
