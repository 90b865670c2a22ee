/*
 * Per-tile timeouts (see tile_timeout.h): one pass over the job's tiles for the slowest
 * seconds per unit of weight, then the clamp.
 */
#include "daemon/tile_timeout.h"

#include <math.h>
#include <stdio.h>

#include "daemon/store.h"

static double area(const xs_farm_tile_t *t)
{
    return (double)(t->x1 - t->x0) * (double)(t->y1 - t->y0);
}

void xs_tile_timeout(const xs_config_t *cfg, const xs_farm_tile_t *tiles, int n, int t,
                     xs_tile_timeout_t *out)
{
    double ceiling = cfg->tile_timeout;
    double floor_s = cfg->tile_timeout_floor < ceiling ? cfg->tile_timeout_floor : ceiling;
    *out = (xs_tile_timeout_t){.seconds = ceiling};
    bool by_cost = true;
    for (int i = 0; i < n; i++)
        if (!(tiles[i].cost > 0) || !isfinite(tiles[i].cost))
            by_cost = false;
    double slowest = 0; /* seconds per unit of weight */
    for (int i = 0; i < n; i++) {
        const xs_farm_tile_t *f = &tiles[i];
        double w = by_cost ? f->cost : area(f);
        if (f->state != XS_STORE_TILE_DONE || !(f->seconds > 0) || !(w > 0))
            continue;
        if (f->seconds / w > slowest)
            slowest = f->seconds / w;
    }
    if (!(slowest > 0))
        return;
    int retries = tiles[t].attempts > 1 ? tiles[t].attempts - 1 : 0;
    out->measured = true;
    out->factor = cfg->tile_timeout_factor * ldexp(1.0, retries > 30 ? 30 : retries);
    out->predicted = (by_cost ? tiles[t].cost : area(&tiles[t])) * slowest;
    double s = out->factor * out->predicted;
    out->seconds = s < floor_s ? floor_s : s > ceiling ? ceiling : s;
}

void xs_tile_timeout_describe(const xs_tile_timeout_t *tt, char *buf, size_t n)
{
    if (!tt->measured)
        snprintf(buf, n, "%.3g s (tile-timeout: no tile of this job has finished yet)",
                 tt->seconds);
    else
        snprintf(buf, n,
                 "%.3g s (%g x %.3g s predicted from the slowest finished tile of this job, "
                 "within %s)",
                 tt->seconds, tt->factor, tt->predicted, "tile-timeout-floor..tile-timeout");
}
