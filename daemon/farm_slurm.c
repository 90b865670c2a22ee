/*
 * Slurm array tasks for one job (see farm_slurm.h). Every Slurm command is a child (child.c)
 * whose output is collected into a cmd_t and handed to a completion function; disk work runs
 * in the thread pool or through uv_fs_*. `ops` counts everything in flight; the farm closes
 * only when it is zero, so no callback ever sees a freed farm.
 */
#include "daemon/farm_slurm.h"

#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "daemon/child.h"
#include "daemon/slurm_files.h"
#include "daemon/slurm_util.h"
#include "daemon/stitch.h"
#include "daemon/store.h"
#include "proto/buf.h"

#define LOG_READ_MAX ((size_t)1 << 20) /* bytes of a task's log imported (its tail) */
#define TAIL_MAX 600                   /* bytes of the log's tail quoted in an error */
#define DONE_WAIT_POLLS 10             /* polls to wait for done tiles' tasks to end */
#define STOP_WAIT_MS 30000             /* how long to wait for cancelled tasks to go */
#define RECANCEL_MS 5000               /* scancel again this often meanwhile */
#define CMD_ERR_MAX 2048
#define BAD_NODE_TILES 2  /* tiles failed on one node before no task of the job goes there */
#define MAX_NODE_FAILS 64 /* nodes whose failures are counted */
#define EXCL_MAX 600

typedef struct stile {
    int64_t array;                /* the array of the current attempt, 0 when none */
    int task;                     /* the attempt's index in that array (SLURM_ARRAY_TASK_ID) */
    char node[128];               /* where the current attempt runs or ran */
    char excluded[EXCL_MAX - 88]; /* nodes this tile failed on, comma-separated */
    int n_excluded;
    char end_state[32];
    uint64_t gen;    /* f->gen when the attempt's sbatch returned */
    bool ended;      /* the current attempt's task has ended */
    bool checking;   /* the tile file is being checked */
    bool harvesting; /* the task's log is being read */
    bool harvested;
    bool submitting; /* in an sbatch in flight */
} stile_t;

/* One submitted array: task i renders tiles[i]. */
typedef struct sarray {
    int64_t id;
    int *tiles;
    size_t n;
    char excl[EXCL_MAX]; /* its --exclude list, "" for none */
} sarray_t;

/* Tasks of the job that failed on one node. */
typedef struct node_fail {
    char node[128];
    int tiles;
} node_fail_t;

typedef struct slurm_farm {
    xs_farm_t base; /* first: farm.h's handle */
    xs_farm_opts_t o;
    xs_farm_cbs_t cbs;
    void *ctx;
    char *dir, *pub, *name, *uid;
    stile_t *st;
    uv_timer_t timer;
    int ops;
    bool ready, ticking, stopping, released, all_done_sent;
    bool cancel_sent, closing;
    int stop_polls, done_polls, sbatch_failures;
    uint64_t t_cancel, t_recancel; /* uv_now of the first and the latest scancel */
    int n_nodes;                   /* nodes of the partition, 0 when unknown */
    int running;                   /* tasks running at the last poll */
    int n_harvesting;              /* task logs being read */
    uint64_t gen;     /* counts sbatch answers: a squeue sees the arrays submitted before it */
    bool *present;    /* tile files seen by the last scandir */
    sarray_t *arrays; /* every array submitted, in order: index -> tile */
    size_t n_arrays, cap_arrays;
    int max_array; /* most tasks in one array: slurm-max-array, capped by MaxArraySize */
    bool cut;      /* some group did not fit in one array: pace further arrays */
    /* A node on which BAD_NODE_TILES tiles failed gets no further task of the job (while
     * another node is left): new arrays exclude it, pending tasks are updated to. */
    node_fail_t fails[MAX_NODE_FAILS];
    int n_fails;
    char bad[EXCL_MAX];
    int n_bad;
} slurm_farm_t;

typedef struct cmd cmd_t;
typedef void (*cmd_done_fn)(slurm_farm_t *f, cmd_t *c, int64_t status, int sig);
struct cmd {
    slurm_farm_t *f;
    xs_buf_t out, err;
    cmd_done_fn done;
    int *tiles; /* sbatch: the tiles it submits */
    size_t n_tiles;
    uint64_t gen;        /* f->gen when it was spawned */
    char excl[EXCL_MAX]; /* sbatch: its --exclude list */
    int n_bad;           /* sbatch: f->n_bad when it was spawned */
};

static void tick(slurm_farm_t *f);
static void maybe_close(slurm_farm_t *f);
static void submit_queued(slurm_farm_t *f);
static void check_all_done(slurm_farm_t *f, bool from_poll);
static int spawn_scancel(slurm_farm_t *f, cmd_done_fn done);
static void scancel_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig);

/* --- logging --- */

static void tlogf(slurm_farm_t *f, int tile, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void tlogf(slurm_farm_t *f, int tile, const char *fmt, ...)
{
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (n > 0)
        xs_joblog_append(f->o.log, f->o.job_id, f->dir, tile, buf,
                         (size_t)n < sizeof buf ? (size_t)n : sizeof buf - 1);
}

/* --- commands --- */

static void cmd_free(cmd_t *c)
{
    xs_buf_free(&c->out);
    xs_buf_free(&c->err);
    free(c->tiles);
    free(c);
}

static void cmd_on_stdout(xs_child_t *ch, void *arg, const char *line, size_t len)
{
    (void)ch;
    cmd_t *c = arg;
    xs_buf_append(&c->out, line, len);
    xs_buf_append(&c->out, "\n", 1);
}

static void cmd_on_stderr(xs_child_t *ch, void *arg, const char *line, size_t len)
{
    (void)ch;
    cmd_t *c = arg;
    if (c->err.len < CMD_ERR_MAX) {
        if (c->err.len)
            xs_buf_append(&c->err, " ", 1);
        xs_buf_append(&c->err, line, len);
    }
}

static void cmd_on_exit(xs_child_t *ch, void *arg, int64_t status, int sig)
{
    (void)ch;
    cmd_t *c = arg;
    slurm_farm_t *f = c->f;
    f->ops--;
    c->done(f, c, status, sig);
    cmd_free(c);
    maybe_close(f);
}

/* Runs argv[0] (found on PATH) with argv; done runs when it has exited. The cmd is handed
 * over (freed here on failure). */
static int run_cmd(slurm_farm_t *f, char **argv, cmd_t *c, cmd_done_fn done)
{
    c->f = f;
    c->done = done;
    c->gen = f->gen;
    xs_child_cbs_t cbs = {
        .on_stdout = cmd_on_stdout, .on_stderr = cmd_on_stderr, .on_exit = cmd_on_exit};
    xs_child_t *ch;
    int rc = xs_child_spawn_tool(f->o.loop, argv[0], argv, &cbs, c, &ch);
    if (rc) {
        fprintf(stderr, "xsd: job %s: cannot run %s: %s\n", f->pub, argv[0], uv_strerror(rc));
        cmd_free(c);
        return rc;
    }
    f->ops++;
    return 0;
}

static const char *cmd_error(const cmd_t *c, int64_t status, int sig, char *buf, size_t n)
{
    if (sig)
        snprintf(buf, n, "killed by signal %d", sig);
    else
        snprintf(buf, n, "exit status %lld%s%s", (long long)status, c->err.len ? ": " : "",
                 c->err.len ? c->err.data : "");
    return buf;
}

/* --- closing --- */

static void on_timer_closed(uv_handle_t *h)
{
    slurm_farm_t *f = h->data;
    void (*cb)(void *) = f->cbs.closed;
    void *ctx = f->ctx;
    free(f->st);
    free(f->present);
    for (size_t i = 0; i < f->n_arrays; i++)
        free(f->arrays[i].tiles);
    free(f->arrays);
    free(f->dir);
    free(f->pub);
    free(f->name);
    free(f->uid);
    free(f);
    if (cb)
        cb(ctx);
}

static void final_close(slurm_farm_t *f)
{
    f->closing = true;
    uv_timer_stop(&f->timer);
    uv_close((uv_handle_t *)&f->timer, on_timer_closed);
}

static void stop_poll(slurm_farm_t *f);

static void on_stop_timer(uv_timer_t *t)
{
    stop_poll(t->data);
}

static void stop_poll_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig)
{
    int active = 0;
    if (!status && !sig && c->out.data)
        for (char *line = strtok(c->out.data, "\n"); line; line = strtok(NULL, "\n")) {
            xs_slurm_rec_t r;
            if (!xs_slurm_parse_squeue(line, &r) && xs_slurm_state_active(r.state))
                active++;
        }
    uint64_t now = uv_now(f->o.loop);
    f->stop_polls++;
    if ((status || sig) || !active || now - f->t_cancel >= STOP_WAIT_MS) {
        if (active)
            fprintf(stderr, "xsd: job %s: %d Slurm tasks still listed %.0f s after scancel\n",
                    f->pub, active, (double)(now - f->t_cancel) / 1000);
        final_close(f);
        return;
    }
    /* Tasks being killed show COMPLETING until their processes are gone (KillWait). */
    if (now - f->t_recancel >= RECANCEL_MS) {
        f->t_recancel = now;
        spawn_scancel(f, scancel_done);
    }
    uv_timer_start(&f->timer, on_stop_timer, (uint64_t)(f->o.cfg->slurm_poll * 1000), 0);
}

static int spawn_squeue(slurm_farm_t *f, cmd_done_fn done)
{
    char name[160], user[64];
    snprintf(name, sizeof name, "--name=%s", f->name);
    snprintf(user, sizeof user, "--user=%s", f->uid);
    char *argv[] = {"squeue", "-h", "-t", "all", name, user, "-o", XS_SLURM_SQUEUE_FORMAT, NULL};
    cmd_t *c = calloc(1, sizeof *c);
    return c ? run_cmd(f, argv, c, done) : UV_ENOMEM;
}

static void stop_poll(slurm_farm_t *f)
{
    /* The closing path: a squeue we are waiting for holds ops, so maybe_close returns. */
    if (spawn_squeue(f, stop_poll_done))
        final_close(f);
}

static void scancel_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig)
{
    if (status || sig) {
        char e[CMD_ERR_MAX + 64];
        fprintf(stderr, "xsd: job %s: scancel failed: %s\n", f->pub,
                cmd_error(c, status, sig, e, sizeof e));
    }
}

static int spawn_scancel(slurm_farm_t *f, cmd_done_fn done)
{
    char name[160], user[64];
    snprintf(name, sizeof name, "--name=%s", f->name);
    snprintf(user, sizeof user, "--user=%s", f->uid);
    char *argv[] = {"scancel", name, user, NULL};
    cmd_t *c = calloc(1, sizeof *c);
    return c ? run_cmd(f, argv, c, done) : UV_ENOMEM;
}

static void maybe_close(slurm_farm_t *f)
{
    if (f->closing || f->ops || !(f->stopping || f->released))
        return;
    if (!f->cancel_sent) {
        /* Nothing of ours is in flight: cancel whatever the cluster still runs for this job,
         * then wait until squeue lists none of it. After all_done with every task seen ended
         * there is nothing to cancel: close at once (jobs.c may start a new farm for the same
         * job if stitching finds a bad tile, and its tasks carry the same name). */
        f->cancel_sent = true;
        bool all_ended = f->released;
        for (int t = 0; all_ended && t < f->o.n_tiles; t++)
            all_ended = !f->st[t].array || f->st[t].ended;
        if (all_ended) {
            final_close(f);
            return;
        }
        uv_timer_stop(&f->timer);
        f->t_cancel = f->t_recancel = uv_now(f->o.loop);
        if (spawn_scancel(f, scancel_done))
            final_close(f);
        return;
    }
    if (f->stop_polls == 0 && !uv_is_active((uv_handle_t *)&f->timer)) {
        f->stop_polls = 1;
        stop_poll(f);
    }
}

/* --- tile outcomes --- */

static void fail_tile(slurm_farm_t *f, int t, const char *msg)
{
    xs_farm_tile_t *tile = &f->o.tiles[t];
    stile_t *s = &f->st[t];
    bool final = tile->attempts >= f->o.cfg->tile_attempts;
    tile->state = final ? XS_STORE_TILE_FAILED : XS_STORE_TILE_QUEUED;
    s->array = 0;
    if (f->cbs.worker_restarted)
        f->cbs.worker_restarted(f->ctx, 0, msg);
    if (f->cbs.tile_failed)
        f->cbs.tile_failed(f->ctx, t, msg, final);
    if (final)
        xs_farm_stop(&f->base);
}

/* --- nodes that fail the job's tasks --- */

/* The exclude list for tiles that failed on `tile_excl` (count n): those nodes and the job's
 * bad ones, as long as some node of the partition stays allowed. Returns the count. */
static int exclude_list(const slurm_farm_t *f, const char *tile_excl, int n, char *out, size_t cap)
{
    snprintf(out, cap, "%s", tile_excl);
    char bad[EXCL_MAX];
    snprintf(bad, sizeof bad, "%s", f->bad);
    for (char *save, *node = strtok_r(bad, ",", &save); node; node = strtok_r(NULL, ",", &save))
        if (f->n_nodes > n + 1)
            n += xs_slurm_add_node(out, cap, node);
    return n;
}

static void update_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig)
{
    /* Fails for the tasks already running ("no longer pending"): only pending ones change. */
    (void)f, (void)c, (void)status, (void)sig;
}

/* The pending tasks of array i exclude the job's bad nodes too. */
static void update_array(slurm_farm_t *f, size_t i)
{
    const sarray_t *arr = &f->arrays[i];
    char list[EXCL_MAX], job[64], exc[EXCL_MAX + 32];
    int n = 0;
    for (const char *p = arr->excl; *p; p++)
        n += *p == ',';
    exclude_list(f, arr->excl, arr->excl[0] ? n + 1 : 0, list, sizeof list);
    if (!strcmp(list, arr->excl))
        return;
    snprintf(job, sizeof job, "JobId=%lld", (long long)arr->id);
    snprintf(exc, sizeof exc, "ExcNodeList=%s", list);
    char *argv[] = {"scontrol", "update", job, exc, NULL};
    cmd_t *c = calloc(1, sizeof *c);
    if (c)
        run_cmd(f, argv, c, update_done);
}

/* A task of tile t ended `state` on node without its tile: at BAD_NODE_TILES such tiles the
 * node is the job's bad. Only ends that may be the node's doing count: not TIMEOUT (a slow
 * tile), CANCELLED (someone's scancel) or OUT_OF_MEMORY (the scene's size). */
static void node_failed(slurm_farm_t *f, int t, const char *node, const char *state)
{
    if (!node[0] ||
        (strcmp(state, "FAILED") && strcmp(state, "NODE_FAIL") && strcmp(state, "BOOT_FAIL")))
        return;
    node_fail_t *nf = NULL;
    for (int i = 0; i < f->n_fails && !nf; i++)
        if (!strcmp(f->fails[i].node, node))
            nf = &f->fails[i];
    if (!nf) {
        if (f->n_fails == MAX_NODE_FAILS)
            return;
        nf = &f->fails[f->n_fails++];
        snprintf(nf->node, sizeof nf->node, "%s", node);
        nf->tiles = 0;
    }
    if (++nf->tiles != BAD_NODE_TILES || f->n_nodes <= f->n_bad + 1 ||
        !xs_slurm_add_node(f->bad, sizeof f->bad, node))
        return;
    f->n_bad++;
    char msg[400];
    snprintf(msg, sizeof msg,
             "node %s failed %d tiles of the job (the latest tile %d): no further task of the "
             "job goes there",
             node, nf->tiles, t);
    tlogf(f, XS_JOBLOG_WORKERS, "xsd: %s\n", msg);
    fprintf(stderr, "xsd: job %s: %s\n", f->pub, msg);
    for (size_t i = 0; i < f->n_arrays; i++) {
        bool live = false;
        for (size_t k = 0; k < f->arrays[i].n && !live; k++) {
            const stile_t *s = &f->st[f->arrays[i].tiles[k]];
            live = s->array == f->arrays[i].id && s->task == (int)k && !s->ended;
        }
        if (live)
            update_array(f, i);
    }
}

/* --- harvesting a task's log --- */

typedef struct harvest {
    uv_work_t work;
    slurm_farm_t *f;
    int tile;
    int64_t array;
    bool failure;
    char path[4200];
    char *text;
    size_t len;
    int err;
} harvest_t;

static void harvest_work(uv_work_t *w)
{
    harvest_t *h = w->data;
    h->err = xs_slurm_read_tail(h->path, LOG_READ_MAX, &h->text, &h->len);
}

static void harvest_after(uv_work_t *w, int status)
{
    harvest_t *h = w->data;
    slurm_farm_t *f = h->f;
    f->ops--;
    f->n_harvesting--;
    stile_t *s = &f->st[h->tile];
    s->harvesting = false;
    if (!f->stopping && s->array == h->array) {
        s->harvested = true;
        if (h->len)
            xs_joblog_append(f->o.log, f->o.job_id, f->dir, h->tile, h->text, h->len);
        else
            tlogf(f, h->tile, "xsd: the task left no output in %s%s%s\n", h->path,
                  h->err ? ": " : "", h->err ? strerror(h->err) : "");
        xs_farm_tile_t *tile = &f->o.tiles[h->tile];
        if (h->failure && !status && tile->state == XS_STORE_TILE_RENDERING && !s->checking &&
            !(f->present && f->present[h->tile])) {
            char tail[TAIL_MAX + 200], msg[1200];
            xs_slurm_log_tail(h->text ? h->text : "", h->len, TAIL_MAX, tail, sizeof tail);
            snprintf(msg, sizeof msg,
                     "tile %d: Slurm task %lld_%d ended %s%s%s without writing its tile%s%s",
                     h->tile, (long long)h->array, s->task, s->end_state, s->node[0] ? " on " : "",
                     s->node, tail[0] ? "; its log ends: " : "", tail);
            tlogf(f, h->tile, "xsd: %s\n", msg);
            fprintf(stderr, "xsd: job %s: %s\n", f->pub, msg);
            s->n_excluded += xs_slurm_add_node(s->excluded, sizeof s->excluded, s->node);
            node_failed(f, h->tile, s->node, s->end_state);
            fail_tile(f, h->tile, msg);
        }
    }
    free(h->text);
    free(h);
    /* Tiles that failed in the same poll go back in one array: submit after the last read. */
    if (!f->stopping && !f->n_harvesting)
        submit_queued(f);
    if (!f->stopping && !f->released)
        check_all_done(f, false);
    maybe_close(f);
}

static void harvest(slurm_farm_t *f, int t, bool failure)
{
    stile_t *s = &f->st[t];
    harvest_t *h = calloc(1, sizeof *h);
    if (!h)
        return;
    h->f = f;
    h->tile = t;
    h->array = s->array;
    h->failure = failure;
    h->work.data = h;
    snprintf(h->path, sizeof h->path, "%s/slurm/logs/%lld_%d.log", f->dir, (long long)s->array,
             s->task);
    if (uv_queue_work(f->o.loop, &h->work, harvest_work, harvest_after)) {
        free(h);
        return;
    }
    s->harvesting = true;
    f->n_harvesting++;
    f->ops++;
}

/* --- checking tile files --- */

typedef struct check {
    slurm_farm_t *f;
    int *tiles;
    int64_t *arrays;
    size_t n;
} check_t;

static void on_unlinked(uv_fs_t *req)
{
    slurm_farm_t *f = req->data;
    uv_fs_req_cleanup(req);
    free(req);
    f->ops--;
    maybe_close(f);
}

static void on_checked(void *ctx, const bool *sound, const int64_t *samples, const double *seconds,
                       size_t n)
{
    check_t *k = ctx;
    slurm_farm_t *f = k->f;
    f->ops--;
    for (size_t i = 0; i < k->n; i++) {
        int t = k->tiles[i];
        stile_t *s = &f->st[t];
        xs_farm_tile_t *tile = &f->o.tiles[t];
        s->checking = false;
        if (f->stopping || (size_t)t >= n || s->array != k->arrays[i] ||
            tile->state != XS_STORE_TILE_RENDERING)
            continue;
        if (sound[t]) {
            tile->state = XS_STORE_TILE_DONE;
            tile->samples = samples[t];
            tile->seconds = seconds[t];
            if (f->cbs.tile_done)
                f->cbs.tile_done(f->ctx, t, tile->samples, tile->seconds);
        } else {
            char msg[300];
            snprintf(msg, sizeof msg,
                     "tile %d: the file Slurm task %lld_%d wrote is unreadable or not its tile", t,
                     (long long)s->array, s->task);
            tlogf(f, t, "xsd: %s\n", msg);
            uv_fs_t *req = malloc(sizeof *req);
            char path[4200];
            snprintf(path, sizeof path, "%s/tiles/tile-%04d.exr", f->dir, t);
            if (req) {
                req->data = f;
                if (!uv_fs_unlink(f->o.loop, req, path, on_unlinked))
                    f->ops++;
                else
                    free(req);
            }
            if (f->present)
                f->present[t] = false;
            fail_tile(f, t, msg);
        }
        if (f->stopping)
            break;
    }
    free(k->tiles);
    free(k->arrays);
    free(k);
    if (!f->stopping)
        submit_queued(f);
    if (!f->stopping && !f->released)
        check_all_done(f, false);
    maybe_close(f);
}

static void check_tiles(slurm_farm_t *f, int *list, size_t n)
{
    check_t *k = calloc(1, sizeof *k);
    xs_stitch_tile_t *tiles = calloc((size_t)f->o.n_tiles, sizeof *tiles);
    int64_t *arrays = calloc(n, sizeof *arrays);
    if (!k || !tiles || !arrays)
        goto fail;
    for (int t = 0; t < f->o.n_tiles; t++)
        tiles[t] = (xs_stitch_tile_t){f->o.tiles[t].x0, f->o.tiles[t].y0, f->o.tiles[t].x1,
                                      f->o.tiles[t].y1, false};
    for (size_t i = 0; i < n; i++) {
        tiles[list[i]].use = true;
        arrays[i] = f->st[list[i]].array;
    }
    k->f = f;
    k->tiles = list;
    k->arrays = arrays;
    k->n = n;
    xs_stitch_opts_t o = {.job_dir = f->dir,
                          .job_public_id = f->pub,
                          .width = f->o.width,
                          .height = f->o.height,
                          .gold = f->o.gold,
                          .tiles = tiles,
                          .n = (size_t)f->o.n_tiles};
    if (xs_stitch_check(f->o.loop, &o, on_checked, k))
        goto fail;
    free(tiles);
    for (size_t i = 0; i < n; i++)
        f->st[list[i]].checking = true;
    f->ops++;
    return;
fail:
    free(k);
    free(tiles);
    free(arrays);
    free(list);
}

/* --- submitting --- */

static void sbatch_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig)
{
    for (size_t i = 0; i < c->n_tiles; i++)
        f->st[c->tiles[i]].submitting = false;
    long long id = 0;
    if (!status && !sig && c->out.data)
        id = strtoll(c->out.data, NULL, 10);
    if (id <= 0) {
        char e[CMD_ERR_MAX + 64], msg[CMD_ERR_MAX + 200];
        cmd_error(c, status, sig, e, sizeof e);
        snprintf(msg, sizeof msg, "sbatch refused the job's array: %s", e);
        fprintf(stderr, "xsd: job %s: %s\n", f->pub, msg);
        if (f->stopping)
            return; /* the joblog may be closed already (daemon shutdown) */
        tlogf(f, XS_JOBLOG_WORKERS, "xsd: %s\n", msg);
        if (++f->sbatch_failures >= f->o.cfg->tile_attempts) {
            if (f->cbs.broken)
                f->cbs.broken(f->ctx, msg);
            xs_farm_stop(&f->base);
        }
        return; /* the tiles stay queued: the next poll submits them again */
    }
    f->sbatch_failures = 0;
    f->gen++;
    if (f->stopping)
        return; /* maybe_close's scancel --name takes the new array too */
    if (f->n_arrays == f->cap_arrays) {
        size_t cap = f->cap_arrays ? 2 * f->cap_arrays : 16;
        sarray_t *a = realloc(f->arrays, cap * sizeof *a);
        if (!a) {
            /* Without the index -> tile map its tasks cannot be followed: cancel, fail. */
            if (f->cbs.broken)
                f->cbs.broken(f->ctx, "out of memory recording a Slurm array");
            xs_farm_stop(&f->base);
            return;
        }
        f->arrays = a;
        f->cap_arrays = cap;
    }
    f->arrays[f->n_arrays] = (sarray_t){id, c->tiles, c->n_tiles, ""};
    snprintf(f->arrays[f->n_arrays].excl, sizeof f->arrays[f->n_arrays].excl, "%s", c->excl);
    f->n_arrays++;
    c->tiles = NULL;          /* the array's now; c->n_tiles still counts them */
    if (c->n_bad != f->n_bad) /* a node went bad while sbatch ran */
        update_array(f, f->n_arrays - 1);
    const int *tiles = f->arrays[f->n_arrays - 1].tiles;
    for (size_t i = 0; i < c->n_tiles; i++) {
        int t = tiles[i];
        xs_farm_tile_t *tile = &f->o.tiles[t];
        stile_t *s = &f->st[t];
        tile->attempts++;
        tile->state = XS_STORE_TILE_RENDERING;
        s->array = id;
        s->task = (int)i;
        s->gen = f->gen;
        s->ended = s->harvested = s->harvesting = false;
        s->node[0] = s->end_state[0] = 0;
        tlogf(f, t, "== tile %d (attempt %d) ==\nxsd: Slurm task %lld_%zu, rect [%d,%d)x[%d,%d)\n",
              t, tile->attempts, id, i, tile->x0, tile->x1, tile->y0, tile->y1);
        if (f->cbs.tile_started)
            f->cbs.tile_started(f->ctx, t, 0);
        if (f->stopping)
            return;
    }
}

/* Submits one array of the queued tiles that share tile `first`'s excluded nodes, at most
 * max_array of them (the rest wait for a later array). Task i of the array renders tiles[i]:
 * the tiles are the task script's arguments. */
static int submit_group(slurm_farm_t *f, int first)
{
    const xs_config_t *cfg = f->o.cfg;
    /* Exclude only while another node is left to run the tile. */
    const stile_t *s0 = &f->st[first];
    bool excl0 = s0->n_excluded && f->n_nodes > s0->n_excluded;
    int *tiles = malloc((size_t)f->o.n_tiles * sizeof *tiles);
    if (!tiles)
        return UV_ENOMEM;
    size_t n = 0;
    for (int t = first; t < f->o.n_tiles; t++) {
        stile_t *s = &f->st[t];
        if (f->o.tiles[t].state != XS_STORE_TILE_QUEUED || s->submitting)
            continue;
        bool excl = s->n_excluded && f->n_nodes > s->n_excluded;
        if (excl != excl0 || (excl && strcmp(s->excluded, s0->excluded)))
            continue;
        if (n == (size_t)f->max_array) {
            f->cut = true;
            break;
        }
        tiles[n++] = t;
    }
    if (!n) {
        free(tiles);
        return 0;
    }
    xs_buf_t arr = XS_BUF_INIT;
    char *targs = malloc(n * 12);
    int rc_arr = targs ? xs_buf_printf(&arr, "--array=0-%zu%%%d", n - 1, f->o.workers) : -1;
    if (rc_arr) {
        xs_buf_free(&arr);
        free(targs);
        free(tiles);
        return UV_ENOMEM;
    }
    double limit = cfg->worker_start_timeout + cfg->tile_timeout;
    long secs = (long)(limit + 0.999);
    char name[200], out[4300], chdir_[4300], cpus[64], tlim[64], part[300], excl[EXCL_MAX + 16],
        list[EXCL_MAX], script[4300];
    snprintf(name, sizeof name, "--job-name=%s", f->name);
    snprintf(out, sizeof out, "--output=%s/slurm/logs/%%A_%%a.log", f->dir);
    snprintf(chdir_, sizeof chdir_, "--chdir=%s/slurm", f->dir);
    snprintf(cpus, sizeof cpus, "--cpus-per-task=%d", cfg->slurm_cpus);
    snprintf(tlim, sizeof tlim, "--time=%ld:%02ld", secs / 60, secs % 60);
    snprintf(script, sizeof script, "%s/slurm/task.sh", f->dir);
    char **extra = NULL;
    int n_extra = xs_slurm_split_args(cfg->slurm_sbatch_args, &extra);
    char **argv = calloc((size_t)(n_extra > 0 ? n_extra : 0) + 16 + n, sizeof *argv);
    if (n_extra < 0 || !argv) {
        xs_slurm_free_args(extra);
        free(argv);
        xs_buf_free(&arr);
        free(targs);
        free(tiles);
        return UV_ENOMEM;
    }
    int a = 0;
    argv[a++] = "sbatch";
    argv[a++] = "--parsable";
    /* A task whose node fails must end (NODE_FAIL) for the farm to see it and resubmit the
     * tile elsewhere: with JobRequeue=1, Slurm's default, it would be requeued instead, held
     * pending for about two minutes and rerun under the same id, wherever, unseen. */
    argv[a++] = "--no-requeue";
    argv[a++] = name;
    argv[a++] = arr.data;
    argv[a++] = out;
    argv[a++] = chdir_;
    argv[a++] = cpus;
    argv[a++] = tlim;
    if (cfg->slurm_partition) {
        snprintf(part, sizeof part, "--partition=%s", cfg->slurm_partition);
        argv[a++] = part;
    }
    exclude_list(f, excl0 ? s0->excluded : "", excl0 ? s0->n_excluded : 0, list, sizeof list);
    if (list[0]) {
        snprintf(excl, sizeof excl, "--exclude=%s", list);
        argv[a++] = excl;
    }
    for (int i = 0; i < n_extra; i++)
        argv[a++] = extra[i];
    argv[a++] = script;
    for (size_t i = 0; i < n; i++) {
        snprintf(targs + 12 * i, 12, "%d", tiles[i]);
        argv[a++] = targs + 12 * i;
    }
    argv[a] = NULL;
    cmd_t *c = calloc(1, sizeof *c);
    int rc = UV_ENOMEM;
    if (c && (c->tiles = malloc(n * sizeof *c->tiles))) {
        memcpy(c->tiles, tiles, n * sizeof *tiles);
        c->n_tiles = n;
        snprintf(c->excl, sizeof c->excl, "%s", list);
        c->n_bad = f->n_bad;
        if (!(rc = run_cmd(f, argv, c, sbatch_done))) /* c is run_cmd's now */
            for (size_t i = 0; i < n; i++)
                f->st[tiles[i]].submitting = true;
    } else
        free(c);
    free(tiles);
    free(targs);
    xs_slurm_free_args(extra);
    free(argv);
    xs_buf_free(&arr);
    return rc;
}

/* Tasks submitted whose end has not been seen yet (pending, running, or in an sbatch). */
static int live_tasks(const slurm_farm_t *f)
{
    int live = 0;
    for (int t = 0; t < f->o.n_tiles; t++) {
        const stile_t *s = &f->st[t];
        live += s->submitting || (s->array && !s->ended);
    }
    return live;
}

static void submit_queued(slurm_farm_t *f)
{
    if (!f->ready || f->stopping || f->released)
        return;
    for (int t = 0; t < f->o.n_tiles; t++) {
        if (f->o.tiles[t].state != XS_STORE_TILE_QUEUED || f->st[t].submitting)
            continue;
        /* A job cut into several arrays keeps about `workers` tasks running: each array has
         * its own %workers throttle, so the next one goes only once the live ones are fewer
         * than workers (at the tail of the previous array). */
        if (f->cut && live_tasks(f) >= f->o.workers)
            return;
        int rc = submit_group(f, t);
        if (rc) {
            char msg[300];
            snprintf(msg, sizeof msg, "cannot run sbatch: %s", uv_strerror(rc));
            fprintf(stderr, "xsd: job %s: %s\n", f->pub, msg);
            if (f->cbs.broken)
                f->cbs.broken(f->ctx, msg);
            xs_farm_stop(&f->base);
            return;
        }
    }
}

/* --- the poll --- */

static void on_tick_timer(uv_timer_t *t)
{
    tick(t->data);
}

static void schedule_tick(slurm_farm_t *f)
{
    if (!f->stopping && !f->released && !f->closing)
        uv_timer_start(&f->timer, on_tick_timer, (uint64_t)(f->o.cfg->slurm_poll * 1000), 0);
}

/* All tiles done and their logs in (or DONE_WAIT_POLLS polls waited for them): all_done.
 * from_poll: called once per poll cycle, which counts the wait. */
static void check_all_done(slurm_farm_t *f, bool from_poll)
{
    for (int t = 0; t < f->o.n_tiles; t++)
        if (f->o.tiles[t].state != XS_STORE_TILE_DONE)
            return;
    /* Every tile is on disk; wait a few polls for the tasks to end so their logs are in. */
    bool logs = true;
    for (int t = 0; t < f->o.n_tiles; t++)
        if (f->st[t].array && !f->st[t].harvested)
            logs = false;
    if (!logs && (!from_poll || ++f->done_polls < DONE_WAIT_POLLS))
        return;
    f->released = true;
    uv_timer_stop(&f->timer);
    if (!f->all_done_sent) {
        f->all_done_sent = true;
        if (f->cbs.all_done)
            f->cbs.all_done(f->ctx);
    }
    maybe_close(f);
}

static void on_scandir(uv_fs_t *req)
{
    slurm_farm_t *f = req->data;
    f->ops--;
    f->ticking = false;
    bool ok = req->result >= 0;
    /* A tile counts as present once both its EXR and the checksum its worker writes after it
     * (proto/tilesum.h) are there: between the two renames the pair is not yet sound. */
    unsigned char *seen = ok && f->present ? calloc((size_t)f->o.n_tiles, 1) : NULL;
    if (seen) {
        memset(f->present, 0, (size_t)f->o.n_tiles * sizeof *f->present);
        uv_dirent_t ent;
        while (uv_fs_scandir_next(req, &ent) != UV_EOF) {
            int t;
            char tail;
            if (sscanf(ent.name, "tile-%d.ex%c", &t, &tail) == 2 && tail == 'r' && t >= 0 &&
                t < f->o.n_tiles && !strchr(ent.name, '~')) {
                char want[32];
                snprintf(want, sizeof want, "tile-%04d.exr", t);
                if (!strcmp(want, ent.name))
                    seen[t] |= 1;
                snprintf(want, sizeof want, "tile-%04d.exr.sum", t);
                if (!strcmp(want, ent.name))
                    seen[t] |= 2;
            }
        }
        for (int t = 0; t < f->o.n_tiles; t++)
            f->present[t] = seen[t] == 3;
        free(seen);
    } else if (ok && f->present) {
        ok = false; /* out of memory: try again at the next poll */
    }
    uv_fs_req_cleanup(req);
    free(req);
    if (f->stopping || f->released) {
        maybe_close(f);
        return;
    }
    if (ok) {
        int *list = malloc((size_t)f->o.n_tiles * sizeof *list);
        size_t n = 0;
        for (int t = 0; list && t < f->o.n_tiles; t++) {
            stile_t *s = &f->st[t];
            xs_farm_tile_t *tile = &f->o.tiles[t];
            if (tile->state == XS_STORE_TILE_RENDERING && f->present[t] && !s->checking)
                list[n++] = t;
            if (s->array && s->ended && !s->harvested && !s->harvesting)
                harvest(f, t,
                        tile->state == XS_STORE_TILE_RENDERING && !f->present[t] && !s->checking);
        }
        if (n)
            check_tiles(f, list, n);
        else
            free(list);
    }
    submit_queued(f);
    if (!f->stopping)
        check_all_done(f, true);
    schedule_tick(f);
    maybe_close(f);
}

static void squeue_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig)
{
    if (f->stopping || f->released) {
        f->ticking = false;
        return;
    }
    if (status || sig) {
        char e[CMD_ERR_MAX + 64];
        fprintf(stderr, "xsd: job %s: squeue failed (tried again next poll): %s\n", f->pub,
                cmd_error(c, status, sig, e, sizeof e));
    } else {
        /* Match every submitted tile with its task's line; a task no line mentions is gone,
         * which means it ended. */
        bool *seen = calloc((size_t)f->o.n_tiles, sizeof *seen);
        int running = 0;
        for (char *line = c->out.data ? strtok(c->out.data, "\n") : NULL; line;
             line = strtok(NULL, "\n")) {
            xs_slurm_rec_t r;
            if (xs_slurm_parse_squeue(line, &r))
                continue;
            bool active = xs_slurm_state_active(r.state);
            if (!strcmp(r.state, "RUNNING"))
                running++;
            const sarray_t *arr = NULL; /* the latest arrays are the likeliest */
            for (size_t i = f->n_arrays; i-- > 0 && !arr;)
                if (f->arrays[i].id == r.array)
                    arr = &f->arrays[i];
            if (!arr)
                continue;
            char *end;
            long one = strtol(r.tasks, &end, 10);
            bool single = end != r.tasks && !*end;
            long lo = single ? one : 0, hi = single ? one + 1 : (long)arr->n;
            for (long i = lo < 0 ? 0 : lo; i < hi && i < (long)arr->n; i++) {
                int t = arr->tiles[i];
                stile_t *s = &f->st[t];
                if (s->array != r.array || s->task != i || s->ended ||
                    (!single && !xs_slurm_tasks_contain(r.tasks, (int)i)))
                    continue;
                if (seen)
                    seen[t] = true;
                if (r.node[0])
                    snprintf(s->node, sizeof s->node, "%s", r.node);
                if (!active) {
                    s->ended = true;
                    snprintf(s->end_state, sizeof s->end_state, "%s", r.state);
                }
            }
        }
        for (int t = 0; seen && t < f->o.n_tiles; t++) {
            stile_t *s = &f->st[t];
            if (s->array && !s->ended && !seen[t] && s->gen <= c->gen) {
                s->ended = true;
                snprintf(s->end_state, sizeof s->end_state, "(gone from squeue)");
            }
        }
        free(seen);
        f->running = running;
    }
    /* Tile files next: a file written before the task ended is always seen now. */
    uv_fs_t *req = malloc(sizeof *req);
    char path[4200];
    snprintf(path, sizeof path, "%s/tiles", f->dir);
    if (req) {
        req->data = f;
        if (!uv_fs_scandir(f->o.loop, req, path, 0, on_scandir)) {
            f->ops++;
            return;
        }
        free(req);
    }
    f->ticking = false;
    schedule_tick(f);
}

static void tick(slurm_farm_t *f)
{
    if (f->ticking || f->stopping || f->released)
        return;
    f->ticking = true;
    if (spawn_squeue(f, squeue_done)) {
        f->ticking = false;
        schedule_tick(f);
    }
}

/* --- starting --- */

static void scontrol_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig);
static void become_ready(slurm_farm_t *f, const char *note);

static void sinfo_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig)
{
    int n = 0;
    if (!status && !sig && c->out.data) {
        /* One node per line, possibly repeated (a node in several partitions). */
        xs_buf_t b = XS_BUF_INIT;
        for (char *line = strtok(c->out.data, "\n"); line; line = strtok(NULL, "\n")) {
            char key[200];
            snprintf(key, sizeof key, "\n%s\n", line);
            if (b.data && strstr(b.data, key))
                continue;
            xs_buf_printf(&b, "\n%s\n", line);
            n++;
        }
        xs_buf_free(&b);
    }
    f->n_nodes = n;
    if (f->stopping)
        return;
    /* MaxArraySize next: no array may have more tasks than that. */
    char *argv[] = {"scontrol", "show", "config", NULL};
    cmd_t *k = calloc(1, sizeof *k);
    if (!k || run_cmd(f, argv, k, scontrol_done))
        become_ready(f, "cannot run scontrol");
}

static void scontrol_done(slurm_farm_t *f, cmd_t *c, int64_t status, int sig)
{
    int max = !status && !sig && c->out.data ? xs_slurm_parse_max_array(c->out.data) : -1;
    char e[CMD_ERR_MAX + 64], note[CMD_ERR_MAX + 200] = "";
    if (max < 0)
        snprintf(note, sizeof note, "MaxArraySize unknown (scontrol show config: %s)",
                 status || sig ? cmd_error(c, status, sig, e, sizeof e) : "no such line");
    else if (max < f->max_array)
        f->max_array = max > 0 ? max : 1; /* 0 disables arrays: sbatch then says so */
    if (!f->stopping)
        become_ready(f, note[0] ? note : NULL);
}

static void become_ready(slurm_farm_t *f, const char *note)
{
    int n = f->n_nodes;
    tlogf(f, XS_JOBLOG_WORKERS,
          "xsd: Slurm backend: %d node%s in %s%s; job name %s; at most %d tasks per array%s%s\n", n,
          n == 1 ? "" : "s", f->o.cfg->slurm_partition ? "partition " : "the default partition",
          f->o.cfg->slurm_partition ? f->o.cfg->slurm_partition : "", f->name, f->max_array,
          note ? "; " : "", note ? note : "");
    f->ready = true;
    submit_queued(f);
    if (!f->stopping) {
        check_all_done(f, false);
        schedule_tick(f);
    }
}

static void stale_cancelled(slurm_farm_t *f, cmd_t *c, int64_t status, int sig)
{
    scancel_done(f, c, status, sig);
    if (f->stopping)
        return;
    char part[300];
    char *argv[] = {"sinfo", "-h", "-N", "-o", "%N", NULL, NULL};
    if (f->o.cfg->slurm_partition) {
        snprintf(part, sizeof part, "--partition=%s", f->o.cfg->slurm_partition);
        argv[5] = part;
    }
    cmd_t *k = calloc(1, sizeof *k);
    if (!k || run_cmd(f, argv, k, sinfo_done)) {
        if (f->cbs.broken)
            f->cbs.broken(f->ctx, "cannot run sinfo (is Slurm's client installed?)");
        xs_farm_stop(&f->base);
    }
}

typedef struct prep {
    uv_work_t work;
    slurm_farm_t *f;
    char *tiles_tsv, *script;
    char error[4400];
} prep_t;

static void prep_work(uv_work_t *w)
{
    prep_t *p = w->data;
    xs_slurm_write_job_files(p->f->dir, p->tiles_tsv, p->script, p->error, sizeof p->error);
}

static void prep_after(uv_work_t *w, int status)
{
    prep_t *p = w->data;
    slurm_farm_t *f = p->f;
    f->ops--;
    char msg[4500];
    snprintf(msg, sizeof msg, "slurm: %s", status ? uv_strerror(status) : p->error);
    bool failed = status || p->error[0];
    free(p->tiles_tsv);
    free(p->script);
    free(p);
    if (!f->stopping) {
        if (failed) {
            fprintf(stderr, "xsd: job %s: %s\n", f->pub, msg);
            if (f->cbs.broken)
                f->cbs.broken(f->ctx, msg);
            xs_farm_stop(&f->base);
        } else if (spawn_scancel(f, stale_cancelled)) {
            /* Stale tasks of a previous daemon go first (a no-op on a fresh job). */
            if (f->cbs.broken)
                f->cbs.broken(f->ctx, "cannot run scancel (is Slurm's client installed?)");
            xs_farm_stop(&f->base);
        }
    }
    maybe_close(f);
}

static char *tiles_table(const slurm_farm_t *f)
{
    int(*rects)[4] = malloc((size_t)(f->o.n_tiles ? f->o.n_tiles : 1) * sizeof *rects);
    if (!rects)
        return NULL;
    for (int t = 0; t < f->o.n_tiles; t++) {
        const xs_farm_tile_t *tile = &f->o.tiles[t];
        rects[t][0] = tile->x0;
        rects[t][1] = tile->y0;
        rects[t][2] = tile->x1;
        rects[t][3] = tile->y1;
    }
    char *text = xs_slurm_tiles_table(rects, f->o.n_tiles);
    free(rects);
    return text;
}

static void slurm_stop(xs_farm_t *base);

static int slurm_start(const xs_farm_opts_t *opts, const xs_farm_cbs_t *cbs, void *ctx,
                       xs_farm_t **out)
{
    *out = NULL;
    slurm_farm_t *f = calloc(1, sizeof *f);
    if (!f)
        return UV_ENOMEM;
    f->base.ops = &xs_farm_slurm_ops;
    f->o = *opts;
    f->cbs = *cbs;
    f->ctx = ctx;
    char parent[4200], name[200], uid[32];
    snprintf(parent, sizeof parent, "%s", opts->job_dir);
    char *slash = strrchr(parent, '/');
    if (slash)
        *slash = 0;
    snprintf(name, sizeof name, "xs-%s-%08x", opts->job_public_id ? opts->job_public_id : "job",
             xs_slurm_hash(parent));
    snprintf(uid, sizeof uid, "%u", (unsigned)getuid());
    size_t n = (size_t)(opts->n_tiles > 0 ? opts->n_tiles : 1);
    f->dir = strdup(opts->job_dir);
    f->pub = strdup(opts->job_public_id ? opts->job_public_id : "?");
    f->name = strdup(name);
    f->uid = strdup(uid);
    f->st = calloc(n, sizeof *f->st);
    f->present = calloc(n, sizeof *f->present);
    prep_t *p = calloc(1, sizeof *p);
    if (p) {
        p->f = f;
        p->work.data = p;
        p->tiles_tsv = tiles_table(f);
        const xs_config_t *cfg = opts->cfg;
        xs_slurm_limits_t lim = {.as_bytes = cfg->worker_max_memory,
                                 .fsize_bytes = cfg->worker_max_file_size,
                                 .cpu_seconds = cfg->worker_cpu_seconds,
                                 .nofile = cfg->worker_max_files};
        p->script = f->dir ? xs_slurm_task_script(cfg->worker_path, f->dir, cfg->scene_root,
                                                  cfg->slurm_cpus, f->pub, &lim)
                           : NULL;
    }
    if (!f->dir || !f->pub || !f->name || !f->uid || !f->st || !f->present || !p || !p->tiles_tsv ||
        !p->script) {
        if (p) {
            free(p->tiles_tsv);
            free(p->script);
        }
        free(p);
        free(f->dir);
        free(f->pub);
        free(f->name);
        free(f->uid);
        free(f->st);
        free(f->present);
        free(f);
        return UV_ENOMEM;
    }
    f->o.job_dir = f->dir;
    f->o.job_public_id = f->pub;
    if (f->o.workers < 1)
        f->o.workers = 1;
    f->max_array = opts->cfg->slurm_max_array > 0 ? opts->cfg->slurm_max_array : 1000;
    uv_timer_init(f->o.loop, &f->timer);
    f->timer.data = f;
    int rc = uv_queue_work(f->o.loop, &p->work, prep_work, prep_after);
    if (rc) {
        free(p->tiles_tsv);
        free(p->script);
        free(p);
        f->stopping = true;
        f->cancel_sent = true;
        final_close(f); /* closed follows; the caller sees an error, so clear cbs first */
        f->cbs.closed = NULL;
        return rc;
    }
    f->ops++;
    *out = &f->base;
    return 0;
}

static void slurm_stop(xs_farm_t *base)
{
    slurm_farm_t *f = (slurm_farm_t *)base;
    if (!f || f->stopping)
        return;
    f->stopping = true;
    uv_timer_stop(&f->timer);
    for (int t = 0; t < f->o.n_tiles; t++) {
        xs_farm_tile_t *tile = &f->o.tiles[t];
        if (tile->state == XS_STORE_TILE_RENDERING) {
            tile->state = XS_STORE_TILE_QUEUED;
            if (tile->attempts > 0)
                tile->attempts--;
        }
    }
    maybe_close(f);
}

static int slurm_workers(const xs_farm_t *base)
{
    const slurm_farm_t *f = (const slurm_farm_t *)base;
    return f && !f->stopping ? f->running : 0;
}

const xs_farm_ops_t xs_farm_slurm_ops = {
    .name = "slurm", .start = slurm_start, .stop = slurm_stop, .workers = slurm_workers};
