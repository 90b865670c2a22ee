/*
 * Pieces of the saliency model that only saliency.c and its unit test share: the N(.)
 * operator on its own, and a variant of xs_saliency_compute that reports what it built (how
 * many feature maps, the pyramid's level sizes, the weights of the last normalisation), so
 * the test can check the structure of the model and not only its output.
 */
#ifndef XS_WORKER_SALIENCY_INTERNAL_H
#define XS_WORKER_SALIENCY_INTERNAL_H

#include "worker/saliency.h"

#define XS_SALIENCY_LEVELS 9
/* The scale of the conspicuity maps and of S before upsampling. */
#define XS_SALIENCY_MAP_SCALE 4
/* Maps whose range max - min is at most this are flat (N gives all zeros). */
#define XS_SALIENCY_FLAT_EPS 1e-5f
/* Local maxima at or below this fraction of the rescaled range are not counted. */
#define XS_SALIENCY_PEAK_THRESHOLD 0.1f

/*
 * The N(.) operator of Itti et al. 1998, section 2.2, in place on a w x h map:
 *   1. Rescale linearly to [0, M] with M = 1: x -> (x - min) / (max - min). A flat map
 *      (max - min <= XS_SALIENCY_FLAT_EPS, or not finite) becomes all zeros and the weight is 0.
 *   2. The global maximum is the first pixel, in raster order, holding the largest value. The
 *      other local maxima are the pixels whose value is above XS_SALIENCY_PEAK_THRESHOLD and
 *      strictly greater than the neighbours already visited in raster order (west, north-west,
 *      north, north-east) and greater than or equal to the others (east, south-west, south,
 *      south-east), among the 8 neighbours that lie inside the map. The asymmetry counts a
 *      plateau once instead of once per pixel; map borders are not excluded.
 *   3. m = the mean of those other maxima (0 when there are none); the map is multiplied by
 *      (M - m)^2.
 * Returns the weight (M - m)^2 that was applied. A map with one strong peak keeps a weight near
 * 1; a map with many equal peaks gets a weight near 0.
 */
float xs_saliency__normalize(float *map, int w, int h);

typedef struct xs_saliency__stats {
    int feature_maps;                                 /* all feature maps built: 42 */
    int intensity_maps, color_maps, orientation_maps; /* 6, 12, 24 */
    int level_w[XS_SALIENCY_LEVELS], level_h[XS_SALIENCY_LEVELS];
    float weight_i, weight_c, weight_o; /* the (M - m)^2 of N(I), N(C), N(O) */
    int threads;                        /* threads that actually ran tasks, caller included */
} xs_saliency__stats_t;

/* xs_saliency_compute, also filling *stats (which may be NULL). */
int xs_saliency__compute(const float *r, const float *g, const float *b, int width, int height,
                         int threads, xs_saliency_t *out, xs_saliency__stats_t *stats,
                         xs_error_t *err);

#endif
