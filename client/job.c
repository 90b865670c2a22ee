/*
 * The client's reading of the daemon's job object (docs/API.md, "Jobs"): the fields people
 * see in status, list and the progress bar, copied out of the JSON into plain C.
 *
 * Merging copies only what is present, so the same code reads a whole job, an event that
 * carries part of one, or an answer from an older daemon that lacks some fields; whatever was
 * never sent stays "unknown" (-1 or an empty string) and is left out when printed.
 */
#include "client/internal.h"

#include <string.h>

void xsc_job_init(xsc_job_t *job)
{
    memset(job, 0, sizeof *job);
    job->priority = XSC_JOB_NO_PRIORITY;
    job->width = job->height = job->max_spp = job->min_spp = -1;
    job->workers = job->worker_restarts = -1;
    job->weights[0] = job->weights[1] = -1;
    job->tiles_total = job->tiles_done = job->tiles_failed = -1;
    job->tiles_rendering = job->tiles_queued = -1;
    job->samples_total = job->samples_done = -1;
    job->samples_per_second = job->eta_seconds = -1;
    job->created = job->started = job->finished = -1;
    job->t_queued = job->t_prepass = job->t_rendering = job->t_stitching = -1;
}

static void get_str(const cJSON *obj, const char *key, char *dst, size_t cap)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (cJSON_IsString(v))
        snprintf(dst, cap, "%s", v->valuestring);
}

/* A number, or -1 for an explicit null; absent keys leave *dst alone. */
static void get_num(const cJSON *obj, const char *key, double *dst)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (cJSON_IsNumber(v))
        *dst = v->valuedouble;
    else if (cJSON_IsNull(v))
        *dst = -1;
}

static void get_long(const cJSON *obj, const char *key, long *dst)
{
    double d = (double)*dst;
    get_num(obj, key, &d);
    *dst = (long)d;
}

/* The job's error is null, a sentence, or an error object like the API's errors. */
static void get_error(const cJSON *obj, xsc_job_t *job)
{
    const cJSON *e = cJSON_GetObjectItemCaseSensitive(obj, "error");
    if (!e)
        return;
    job->error[0] = '\0';
    if (cJSON_IsString(e)) {
        snprintf(job->error, sizeof job->error, "%s", e->valuestring);
    } else if (cJSON_IsObject(e)) {
        const cJSON *m = cJSON_GetObjectItemCaseSensitive(e, "message");
        const cJSON *c = cJSON_GetObjectItemCaseSensitive(e, "code");
        if (cJSON_IsString(m))
            snprintf(job->error, sizeof job->error, "%s", m->valuestring);
        else if (cJSON_IsString(c))
            snprintf(job->error, sizeof job->error, "%s", c->valuestring);
    }
}

void xsc_job_merge_progress(xsc_job_t *job, const cJSON *obj)
{
    const cJSON *tiles = cJSON_GetObjectItemCaseSensitive(obj, "tiles");
    if (cJSON_IsObject(tiles)) {
        get_long(tiles, "total", &job->tiles_total);
        get_long(tiles, "done", &job->tiles_done);
        get_long(tiles, "failed", &job->tiles_failed);
        get_long(tiles, "rendering", &job->tiles_rendering);
        get_long(tiles, "queued", &job->tiles_queued);
    }
    const cJSON *samples = cJSON_GetObjectItemCaseSensitive(obj, "samples");
    if (cJSON_IsObject(samples)) {
        get_num(samples, "total", &job->samples_total);
        get_num(samples, "done", &job->samples_done);
    }
    get_num(obj, "samples_per_second", &job->samples_per_second);
    get_num(obj, "eta_seconds", &job->eta_seconds);
}

void xsc_job_merge(xsc_job_t *job, const cJSON *obj)
{
    if (!cJSON_IsObject(obj))
        return;
    get_str(obj, "id", job->id, sizeof job->id);
    get_str(obj, "name", job->name, sizeof job->name);
    get_str(obj, "state", job->state, sizeof job->state);
    get_str(obj, "mode", job->mode, sizeof job->mode);
    get_str(obj, "op", job->op, sizeof job->op);
    const cJSON *prio = cJSON_GetObjectItemCaseSensitive(obj, "priority");
    if (cJSON_IsNumber(prio))
        job->priority = (long)prio->valuedouble;
    get_long(obj, "width", &job->width);
    get_long(obj, "height", &job->height);
    get_long(obj, "max_spp", &job->max_spp);
    get_long(obj, "min_spp", &job->min_spp);
    get_long(obj, "workers", &job->workers);
    get_long(obj, "worker_restarts", &job->worker_restarts);
    const cJSON *w = cJSON_GetObjectItemCaseSensitive(obj, "weights");
    if (cJSON_IsArray(w) && cJSON_GetArraySize(w) == 2) {
        const cJSON *w0 = cJSON_GetArrayItem(w, 0), *w1 = cJSON_GetArrayItem(w, 1);
        if (cJSON_IsNumber(w0) && cJSON_IsNumber(w1)) {
            job->weights[0] = w0->valuedouble;
            job->weights[1] = w1->valuedouble;
        }
    }
    xsc_job_merge_progress(job, obj);
    get_num(obj, "created", &job->created);
    get_num(obj, "started", &job->started);
    get_num(obj, "finished", &job->finished);
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(obj, "timings");
    if (cJSON_IsObject(t)) {
        get_num(t, "queued", &job->t_queued);
        get_num(t, "prepass", &job->t_prepass);
        get_num(t, "rendering", &job->t_rendering);
        get_num(t, "stitching", &job->t_stitching);
    }
    get_error(obj, job);
}

bool xsc_job_state_final(const char *state)
{
    return xs_job_state_final(xs_job_state_parse(state));
}

double xsc_job_fraction(const xsc_job_t *job)
{
    if (xs_job_state_parse(job->state) == XS_JOB_DONE)
        return 1;
    double f = -1;
    if (job->samples_total > 0 && job->samples_done >= 0)
        f = job->samples_done / job->samples_total;
    else if (job->tiles_total > 0 && job->tiles_done >= 0)
        f = (double)job->tiles_done / (double)job->tiles_total;
    return f < 0 ? -1 : f > 1 ? 1 : f;
}
