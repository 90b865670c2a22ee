/* Map PNGs and comparisons for the web page (see views.h). */
#include "daemon/views.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "daemon/child.h"
#include "daemon/daemon.h"
#include "daemon/reply.h"
#include "daemon/web.h"
#include "proto/buf.h"
#include "proto/exr.h"
#include "proto/png.h"

typedef struct map_spec {
    const char *name, *channel, *source;
    bool heat;
} map_spec_t;

static const map_spec_t maps[] = {
    {"x", "xs.X", "maps.exr", false},   {"s", "xs.S", "maps.exr", true},
    {"xs", "xs.XS", "maps.exr", true},  {"depth", "depth", "maps.exr", false},
    {"spp", "spp", "result.exr", true},
};

typedef struct map_req {
    uv_work_t work;
    xs_conn_t *conn;
    const map_spec_t *spec;
    char dir[4200];
    int max_spp;
    char *png;
    size_t len;
    int rc;
    char error[600];
} map_req_t;

static void map_work(uv_work_t *w)
{
    map_req_t *m = w->data;
    char src[4300], png[4300];
    snprintf(src, sizeof src, "%s/%s", m->dir, m->spec->source);
    snprintf(png, sizeof png, "%s/map-%s.png", m->dir, m->spec->name);
    struct stat s_src, s_png;
    if (stat(src, &s_src)) {
        m->rc = XS_ENOT_FOUND;
        snprintf(m->error, sizeof m->error, "%s is not there (yet)", m->spec->source);
        return;
    }
    bool fresh = !stat(png, &s_png) && (s_png.st_mtim.tv_sec > s_src.st_mtim.tv_sec ||
                                        (s_png.st_mtim.tv_sec == s_src.st_mtim.tv_sec &&
                                         s_png.st_mtim.tv_nsec >= s_src.st_mtim.tv_nsec));
    if (fresh && !xs_buf_read_file(png, &m->png, &m->len))
        return;
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    if ((m->rc = xs_exr_read(src, &img, &err))) {
        snprintf(m->error, sizeof m->error, "%s", err.message);
        return;
    }
    int ch = xs_image_channel(img, m->spec->channel);
    if (ch < 0) {
        xs_image_free(img);
        m->rc = XS_ENOT_FOUND;
        snprintf(m->error, sizeof m->error, "%s has no channel %s", m->spec->source,
                 m->spec->channel);
        return;
    }
    double maxv = 1.0;
    if (!strcmp(m->spec->name, "depth")) {
        maxv = 0;
        for (size_t k = 0; k < xs_image_pixels(img); k++)
            if (isfinite(img->data[ch][k]) && img->data[ch][k] > maxv)
                maxv = img->data[ch][k];
        if (maxv <= 0)
            maxv = 1;
    } else if (!strcmp(m->spec->name, "spp")) {
        maxv = m->max_spp > 0 ? m->max_spp : 1;
    }
    /* The write is atomic with a temporary name of its own (fsutil.h), so requests for the
     * same map may race: each reads back a whole file. */
    m->rc = m->spec->heat ? xs_png_write_heat(png, img, ch, maxv, &err)
                          : xs_png_write_grey(png, img, ch, maxv, &err);
    xs_image_free(img);
    if (m->rc) {
        snprintf(m->error, sizeof m->error, "%s", err.message);
        return;
    }
    if ((m->rc = xs_buf_read_file(png, &m->png, &m->len)))
        snprintf(m->error, sizeof m->error, "cannot read the map back");
}

static void map_after(uv_work_t *w, int status)
{
    map_req_t *m = w->data;
    int rc = status ? XS_EINTERNAL : m->rc;
    if (rc)
        xs_conn_fail(m->conn, rc, "name", "map %s: %s", m->spec->name,
                     m->error[0] ? m->error : "cannot make it");
    else
        xs_conn_respond(m->conn, 200, "image/png", m->png, m->len, NULL);
    xs_conn_unref(m->conn);
    free(m->png);
    free(m);
}

bool xs_views_map_png(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                      char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)req;
    const char *idtext = caps[0], *file = caps[1];
    const map_spec_t *spec = NULL;
    char name[32];
    size_t n = strlen(file);
    if (n > 4 && n < sizeof name + 4 && !strcmp(file + n - 4, ".png")) {
        snprintf(name, sizeof name, "%.*s", (int)(n - 4), file);
        for (size_t i = 0; i < sizeof maps / sizeof *maps; i++)
            if (!strcmp(maps[i].name, name))
                spec = &maps[i];
    }
    if (!spec) {
        xs_conn_fail(c, XS_ENOT_FOUND, "name",
                     "no map %s (x.png, s.png, xs.png, depth.png, spp.png)", file);
        return false;
    }
    int64_t id;
    xs_store_job_t j;
    if (!xs_reply_get_job(d, c, idtext, "id", &id, &j))
        return false;
    bool gold = j.mode_id == XS_MODE_GOLD, done = j.state_id == XS_JOB_DONE;
    int max_spp = j.max_spp;
    xs_store_job_clear(&j);
    if (!strcmp(spec->source, "maps.exr") && gold) {
        xs_conn_fail(c, XS_ENOT_FOUND, "mode", "job %s renders in gold mode, which has no maps",
                     idtext);
        return false;
    }
    if (!strcmp(spec->source, "result.exr") && !done) {
        xs_conn_fail(c, XS_ECONFLICT, "state", "the spp map of %s exists once it is done", idtext);
        return false;
    }
    map_req_t *m = calloc(1, sizeof *m);
    if (!m) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    m->conn = c;
    m->spec = spec;
    m->max_spp = max_spp;
    xs_daemon_job_dir(d, id, m->dir, sizeof m->dir);
    m->work.data = m;
    if (uv_queue_work(d->loop, &m->work, map_work, map_after)) {
        free(m);
        xs_conn_fail(c, XS_EINTERNAL, NULL, "cannot queue the map");
        return false;
    }
    xs_conn_ref(c);
    return false;
}

/* --- compare --- */

typedef struct cmp_req {
    xs_daemon_t *d;
    xs_conn_t *conn;
    char a[XS_STORE_PUBLIC_ID_MAX], b[XS_STORE_PUBLIC_ID_MAX];
    xs_buf_t out;
    char last_err[512];
    double t0;
    xs_child_t *child; /* NULL once it exited */
    uv_timer_t timer;  /* compare-timeout: kills the child; closed (then r freed) on exit */
    bool timed_out;
} cmp_req_t;

static void cmp_free(uv_handle_t *h)
{
    cmp_req_t *r = h->data;
    xs_buf_free(&r->out);
    free(r);
}

static void cmp_timeout(uv_timer_t *t)
{
    cmp_req_t *r = t->data;
    if (r->child) {
        r->timed_out = true;
        xs_child_kill(r->child, SIGKILL);
    }
}

static void cmp_stdout(xs_child_t *ch, void *arg, const char *line, size_t len)
{
    (void)ch;
    cmp_req_t *r = arg;
    if (r->out.len < (1 << 20))
        xs_buf_append(&r->out, line, len);
}

static void cmp_stderr(xs_child_t *ch, void *arg, const char *line, size_t len)
{
    (void)ch;
    cmp_req_t *r = arg;
    if (len)
        snprintf(r->last_err, sizeof r->last_err, "%.*s", (int)len, line);
}

static void cmp_exit(xs_child_t *ch, void *arg, int64_t status, int sig)
{
    (void)ch;
    cmp_req_t *r = arg;
    r->child = NULL;
    uv_timer_stop(&r->timer);
    cJSON *metrics = NULL;
    if (!r->timed_out && !sig && status == 0 && r->out.len)
        metrics = cJSON_ParseWithLength(r->out.data, r->out.len);
    if (r->timed_out) {
        xs_conn_fail(r->conn, XS_ETIMEOUT, NULL,
                     "xsworker compare %s %s did not finish within %g s (compare-timeout); it "
                     "was killed",
                     r->a, r->b, r->d->cfg->compare_timeout);
    } else if (!metrics) {
        xs_conn_fail(r->conn, XS_EINTERNAL, NULL, "xsworker compare %s",
                     r->last_err[0] ? r->last_err
                     : sig          ? "was killed"
                                    : "gave no JSON");
    } else {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "a", r->a);
        cJSON_AddStringToObject(o, "b", r->b);
        cJSON_AddItemToObject(o, "metrics", metrics);
        cJSON_AddNumberToObject(o, "seconds", xs_now() - r->t0);
        char url[128];
        snprintf(url, sizeof url, "/v1/compare/map.png?a=%s&b=%s", r->a, r->b);
        cJSON_AddStringToObject(o, "map", url);
        xs_reply_json(r->conn, 200, o);
    }
    xs_conn_unref(r->conn);
    uv_close((uv_handle_t *)&r->timer, cmp_free);
}

/* Reads ?a=&b= and checks both jobs are done with the same film; answers errors itself. */
static bool compare_args(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req, int64_t *ia,
                         int64_t *ib)
{
    const char *a = NULL, *b = NULL;
    for (size_t i = 0; i < req->n_query; i++) {
        const xs_http_kv_t *q = &req->query[i];
        if (!strcmp(q->key, "a"))
            a = q->value;
        else if (!strcmp(q->key, "b"))
            b = q->value;
        else {
            xs_conn_fail(c, XS_EUNKNOWN_FIELD, q->key, "unknown query parameter (a, b)");
            return false;
        }
    }
    if (!a || !b) {
        xs_conn_fail(c, XS_EMISSING_FIELD, a ? "b" : "a", "give ?a=REFERENCE_ID&b=TEST_ID");
        return false;
    }
    xs_store_job_t ja, jb;
    if (!xs_reply_get_job(d, c, a, "a", ia, &ja))
        return false;
    if (!xs_reply_get_job(d, c, b, "b", ib, &jb)) {
        xs_store_job_clear(&ja);
        return false;
    }
    bool ok = false;
    if (ja.state_id != XS_JOB_DONE || jb.state_id != XS_JOB_DONE)
        xs_conn_fail(c, XS_ECONFLICT, ja.state_id != XS_JOB_DONE ? "a" : "b",
                     "both jobs must be done (%s is %s, %s is %s)", a, ja.state, b, jb.state);
    else if (ja.width != jb.width || ja.height != jb.height)
        xs_conn_fail(c, XS_EINVALID_FIELD, "b",
                     "the films differ: %s is %dx%d, %s is %dx%d (compare renders of one scene)", a,
                     ja.width, ja.height, b, jb.width, jb.height);
    else
        ok = true;
    xs_store_job_clear(&ja);
    xs_store_job_clear(&jb);
    return ok;
}

bool xs_views_compare(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                      char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    int64_t ia, ib;
    if (!compare_args(d, c, req, &ia, &ib))
        return false;
    cmp_req_t *r = calloc(1, sizeof *r);
    if (!r) {
        xs_conn_fail(c, XS_ENOMEM, NULL, "out of memory");
        return false;
    }
    r->d = d;
    r->conn = c;
    r->t0 = xs_now();
    r->out = (xs_buf_t)XS_BUF_INIT;
    xs_store_public_id(ia, r->a);
    xs_store_public_id(ib, r->b);
    char pa[4300], pb[4300], map[4400];
    xs_daemon_job_dir(d, ia, pa, sizeof pa);
    xs_daemon_job_dir(d, ib, pb, sizeof pb);
    snprintf(map, sizeof map, "%s/compare-%s.png", pb, r->a);
    strcat(pa, "/result.exr");
    strcat(pb, "/result.exr");
    char *args[] = {"xsworker", "compare", pa, pb, "--json", "--map", map, NULL};
    xs_child_cbs_t cbs = {cmp_stdout, cmp_stderr, cmp_exit};
    int rc = xs_child_spawn(d->loop, d->cfg->worker_path, args, false, &cbs, r, &r->child);
    if (rc) {
        free(r);
        xs_conn_fail(c, XS_EINTERNAL, NULL, "cannot start xsworker compare: %s", uv_strerror(rc));
        return false;
    }
    xs_child_renice(r->child, d->cfg->worker_nice);
    uv_timer_init(d->loop, &r->timer);
    r->timer.data = r;
    uv_timer_start(&r->timer, cmp_timeout, (uint64_t)(d->cfg->compare_timeout * 1000), 0);
    xs_conn_ref(c);
    return false;
}

bool xs_views_compare_map(xs_daemon_t *d, xs_conn_t *c, xs_http_request_t *req,
                          char caps[][XS_HTTP_SEGMENT_MAX])
{
    (void)caps;
    int64_t ia, ib;
    if (!compare_args(d, c, req, &ia, &ib))
        return false;
    char pa[XS_STORE_PUBLIC_ID_MAX], pb[XS_STORE_PUBLIC_ID_MAX], rel[128];
    xs_store_public_id(ia, pa);
    xs_store_public_id(ib, pb);
    snprintf(rel, sizeof rel, "%s/compare-%s.png", pb, pa);
    return xs_web_send_confined(d, c, req, d->jobs_dir, rel, NULL);
}
