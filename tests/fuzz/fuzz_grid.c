/*
 * libFuzzer target for NanoVDB grid loading (worker/grid.c): one input is one .nvdb file,
 * parsed from memory with xs_grid_parse, the same code xs_grid_load runs after reading the
 * file.
 *
 * An accepted grid is then used the way the renderer uses it, at points derived from the
 * grid's own boxes and from the last bytes of the input, and the bounds grid.h documents are
 * checked: a lookup never exceeds the bound of a box around the point, nor the grid's max,
 * and is 0 outside the support box.
 */
#include <math.h>
#include <string.h>

#include "proto/error.h"
#include "worker/grid.h"

#include "tests/fuzz/fuzz_support.h"

/* The rounding slack of the bounds (grid.c promises a conservative bound of the blend). */
static int at_most(double v, double bound)
{
    return v <= bound * (1.0 + 1e-9) + 1e-30;
}

static void check_point(const xs_grid_t *g, const xs_grid_info_t *info, xs_vec3_t p, bool has_box,
                        xs_vec3_t lo, xs_vec3_t hi)
{
    double v = xs_grid_eval(g, p);
    FUZZ_CHECK(v >= 0 && isfinite(v));
    FUZZ_CHECK(at_most(v, info->max_value));
    if (isfinite(p.x) && isfinite(p.y) && isfinite(p.z))
        FUZZ_CHECK(at_most(v, xs_grid_max_in_box(g, p, p)));
    if (has_box &&
        (p.x < lo.x || p.y < lo.y || p.z < lo.z || p.x > hi.x || p.y > hi.y || p.z > hi.z))
        FUZZ_CHECK(v == 0);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    xs_grid_t *g = NULL;
    xs_error_t err = {0};
    int rc = xs_grid_parse(data, size, "fuzz.nvdb", &g, &err);
    if (rc < 0) {
        FUZZ_CHECK(g == NULL);
        return 0;
    }
    FUZZ_CHECK(rc == 0 && g != NULL);
    xs_grid_info_t info;
    xs_grid_get_info(g, &info);
    FUZZ_CHECK(info.max_value >= 0 && isfinite(info.max_value));
    FUZZ_CHECK(info.background >= 0 && info.background <= info.max_value);

    xs_vec3_t lo = {0, 0, 0}, hi = {0, 0, 0};
    bool has_box = xs_grid_support(g, &lo, &hi);

    /* Index points: the corners and centre of the positive values' box, and one more whose
     * fractions come from the input's last bytes. */
    double box[2][3];
    for (int a = 0; a < 3; a++) {
        box[0][a] = info.has_positive ? info.index_lo[a] : 0;
        box[1][a] = info.has_positive ? info.index_hi[a] : 0;
    }
    for (int k = 0; k < 10; k++) {
        double ip[3];
        for (int a = 0; a < 3; a++) {
            double t;
            if (k < 8)
                t = (k >> a & 1) ? 1.0 : 0.0;
            else if (k == 8)
                t = 0.5;
            else
                t = size > 3 ? data[size - 1 - a] / 255.0 * 1.5 - 0.25 : 0.5;
            ip[a] = box[0][a] + t * (box[1][a] - box[0][a] + 1.0);
        }
        xs_vec3_t p = xs_grid_index_to_world(g, ip[0], ip[1], ip[2]);
        check_point(g, &info, p, has_box, lo, hi);
    }
    /* The world box the file records, which may be garbage: only the sanitizers judge. */
    (void)xs_grid_max_in_box(g, info.world_lo, info.world_hi);
    if (has_box)
        FUZZ_CHECK(at_most(xs_grid_max_in_box(g, lo, hi), info.max_value));
    xs_grid_free(g);
    return 0;
}
