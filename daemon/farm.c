/*
 * The backend switch of farm.h: the config names the backend, each backend's ops table does
 * the work.
 */
#include "daemon/farm.h"

#include <string.h>

#include "daemon/farm_local.h"
#include "daemon/farm_slurm.h"

int xs_farm_start(const xs_farm_opts_t *opts, const xs_farm_cbs_t *cbs, void *ctx, xs_farm_t **out)
{
    const xs_farm_ops_t *ops = &xs_farm_local_ops;
    if (opts->cfg->backend && !strcmp(opts->cfg->backend, "slurm"))
        ops = &xs_farm_slurm_ops;
    return ops->start(opts, cbs, ctx, out);
}

void xs_farm_stop(xs_farm_t *f)
{
    if (f)
        f->ops->stop(f);
}

int xs_farm_workers(const xs_farm_t *f)
{
    return f ? f->ops->workers(f) : 0;
}

void xs_farm_drain(xs_farm_t *f)
{
    if (f && f->ops->drain)
        f->ops->drain(f);
}

int xs_farm_busy(const xs_farm_t *f)
{
    return f && f->ops->busy ? f->ops->busy(f) : 0;
}
