/*
 * Tests of daemon/tile_timeout.h, the per-tile timeout: before any tile of the job has
 * finished the ceiling (tile-timeout) applies; after, the timeout is factor x the tile's cost
 * x the slowest seconds per unit of cost among finished tiles, clamped to [floor, ceiling];
 * each retry doubles the factor; a floor above the ceiling gives way to it; tiles without a
 * cost are weighed by their area; unfinished tiles and tiles without a render time do not
 * count as measurements.
 */
#include <stdio.h>
#include <string.h>

#include "daemon/config.h"
#include "daemon/farm.h"
#include "daemon/store.h"
#include "daemon/tile_timeout.h"
#include "tests/unit/xs_test.h"

static xs_farm_tile_t tile(int w, int h, double cost, int state, double seconds, int attempts)
{
    return (xs_farm_tile_t){.x0 = 0,
                            .y0 = 0,
                            .x1 = w,
                            .y1 = h,
                            .cost = cost,
                            .state = state,
                            .seconds = seconds,
                            .attempts = attempts};
}

static void test_timeouts(void)
{
    xs_config_t cfg = {.tile_timeout = 600, .tile_timeout_floor = 10, .tile_timeout_factor = 4};
    xs_farm_tile_t t[4] = {
        tile(32, 32, 4000, XS_STORE_TILE_RENDERING, 0, 1),
        tile(32, 32, 4000, XS_STORE_TILE_QUEUED, 0, 0),
        tile(16, 16, 1000, XS_STORE_TILE_QUEUED, 0, 0),
        tile(8, 8, 100, XS_STORE_TILE_QUEUED, 0, 0),
    };
    xs_tile_timeout_t tt;
    char text[300];

    /* Nothing finished: the ceiling. */
    t[1].state = XS_STORE_TILE_RENDERING;
    t[1].attempts = 1;
    xs_tile_timeout(&cfg, t, 4, 1, &tt);
    XS_CHECK(!tt.measured);
    XS_CHECK_NEAR(tt.seconds, 600, 1e-9);
    xs_tile_timeout_describe(&tt, text, sizeof text);
    XS_CHECK_CONTAINS(text, "600 s (tile-timeout: no tile of this job has finished yet)");

    /* Tile 0 took 20 s for 4000 units, tile 1 30 s (the slowest: 7.5 ms a unit). */
    t[0].state = XS_STORE_TILE_DONE;
    t[0].seconds = 20;
    t[1].state = XS_STORE_TILE_DONE;
    t[1].seconds = 30;
    t[2].state = XS_STORE_TILE_RENDERING;
    t[2].attempts = 1;
    xs_tile_timeout(&cfg, t, 4, 2, &tt);
    XS_CHECK(tt.measured);
    XS_CHECK_NEAR(tt.predicted, 7.5, 1e-9);
    XS_CHECK_NEAR(tt.seconds, 30, 1e-9); /* 4 x 7.5 */
    xs_tile_timeout_describe(&tt, text, sizeof text);
    XS_CHECK_CONTAINS(text, "30 s (4 x 7.5 s predicted from the slowest finished tile");

    /* The third attempt: factor 16. */
    t[2].attempts = 3;
    xs_tile_timeout(&cfg, t, 4, 2, &tt);
    XS_CHECK_NEAR(tt.factor, 16, 1e-9);
    XS_CHECK_NEAR(tt.seconds, 120, 1e-9);

    /* A small tile: 4 x 0.75 s is under the floor. */
    t[3].attempts = 1;
    xs_tile_timeout(&cfg, t, 4, 3, &tt);
    XS_CHECK_NEAR(tt.predicted, 0.75, 1e-9);
    XS_CHECK_NEAR(tt.seconds, 10, 1e-9);

    /* The ceiling caps a slow prediction; a floor above the ceiling gives way to it. */
    t[0].seconds = 2000;
    xs_tile_timeout(&cfg, t, 4, 2, &tt);
    XS_CHECK_NEAR(tt.seconds, 600, 1e-9);
    t[0].seconds = 20;
    cfg.tile_timeout = 5;
    xs_tile_timeout(&cfg, t, 4, 3, &tt);
    XS_CHECK_NEAR(tt.seconds, 5, 1e-9);
    cfg.tile_timeout = 600;

    /* A tile with no cost: all are weighed by area (1024 px took 30 s at worst). */
    t[3].cost = 0;
    cfg.tile_timeout_floor = 0.1;
    xs_tile_timeout(&cfg, t, 4, 3, &tt);
    XS_CHECK_NEAR(tt.predicted, 30.0 * 64 / 1024, 1e-9);
    XS_CHECK_NEAR(tt.seconds, 4 * 30.0 * 64 / 1024, 1e-9);

    /* Done tiles without a render time are no measurement. */
    t[0].seconds = t[1].seconds = 0;
    xs_tile_timeout(&cfg, t, 4, 3, &tt);
    XS_CHECK(!tt.measured);
    XS_CHECK_NEAR(tt.seconds, 600, 1e-9);
}

int main(void)
{
    XS_RUN(test_timeouts);
    return xs_test_finish();
}
