/*
 * Bottom-up saliency after Itti, Koch and Niebur, "A model of saliency-based visual attention
 * for rapid scene analysis", IEEE PAMI 20(11), 1998: the S of the paper's XS-map (section 4.2,
 * DESIGN.md section 4). The prepass and `xsworker saliency` call it on a tone-mapped image; it
 * is a pure function of the pixels (no I/O, no global state), and its result does not depend
 * on the thread count.
 *
 * The model, in the order the code runs it (saliency.c has the details and the sources of
 * every parameter):
 *   1. Intensity I = (r + g + b) / 3. Where I >= 1/10 of the image's maximum intensity, r, g
 *      and b are divided by I; elsewhere they are 0. The broadly tuned channels
 *      R = r - (g+b)/2, G = g - (r+b)/2, B = b - (r+g)/2, Y = (r+g)/2 - |r-g|/2 - b have their
 *      negative values set to 0.
 *   2. Dyadic Gaussian pyramids with 9 levels (0 = full resolution .. 8 = 1:256) for I, R - G
 *      and B - Y: each level is the previous one filtered with the separable 6-tap kernel
 *      [1 5 10 10 5 1] / 32 and decimated by 2 (edges reflected). A level is
 *      max(1, floor(previous / 2)) pixels wide and high, so an image too small for 9 levels
 *      (64x64 reaches 1x1 at level 6) keeps 1-pixel levels down to level 8.
 *   3. Orientation: the modulus of a complex (quadrature) Gabor filter applied to intensity
 *      levels 2..8 at 0, 45, 90 and 135 degrees (the bar orientation the filter prefers,
 *      counter-clockwise from horizontal as the image is displayed): period 7 px, isotropic
 *      Gaussian envelope of standard deviation 7/3 px, 13 taps, zero mean.
 *   4. 42 feature maps at the centre scales c in {2,3,4} with surrounds s = c + 3 and c + 4:
 *      |I(c) - I(s)|, |RG(c) - RG(s)|, |BY(c) - BY(s)| and |O_theta(c) - O_theta(s)|, the
 *      surround bilinearly interpolated to the centre's grid (6 + 12 + 24 maps).
 *   5. The normalisation N: rescale to [0, 1], multiply by (1 - m)^2 where m is the mean of the
 *      local maxima other than the global one (saliency_internal.h states it exactly).
 *   6. Conspicuity maps at scale 4 by across-scale addition (each N(feature map) reduced to
 *      scale 4 with the pyramid filter and summed): I = sum N(I(c,s)); C = sum N(RG(c,s)) +
 *      N(BY(c,s)); O = sum over theta of N(sum N(O_theta(c,s))).
 *   7. S = (N(I) + N(C) + N(O)) / 3 at scale 4, bilinearly upsampled to full resolution and
 *      rescaled to [0, 1].
 */
#ifndef XS_WORKER_SALIENCY_H
#define XS_WORKER_SALIENCY_H

#include "proto/error.h"

/*
 * The result: four full-resolution maps of width * height floats, row-major, each in [0, 1].
 *   s  the saliency map S of step 7.
 *   i, c, o  the conspicuity maps of step 6 (the across-scale sums before their last N). N of
 *      a map is the map rescaled to [0, 1] times its weight (1 - m)^2, so these show where each
 *      channel is conspicuous, not how much it weighs in S.
 * Each map is made at scale 4, min-max rescaled there, (x - min) / (max - min), bilinearly
 * upsampled (full-resolution pixel x samples the scale-4 map at (x + 0.5) / 16 - 0.5, clamped
 * to the map) and min-max rescaled once more, so its minimum is exactly 0 and its maximum
 * exactly 1. A map whose range max - min is at most 1e-5 at scale 4 is flat and comes out as
 * all zeros: a constant image gives s = i = c = o = 0 everywhere, a grey image (r = g = b)
 * gives c = 0 everywhere.
 */
typedef struct xs_saliency {
    int width, height;
    float *s, *i, *c, *o;
} xs_saliency_t;

/*
 * Computes the saliency of an image. r, g, b: planar row-major arrays of width * height
 * display values, i.e. tone-mapped and sRGB-encoded as they would be shown on screen, in
 * [0, 1]; values outside are clamped and NaN counts as 0. width and height: 1..65536.
 * threads: how many threads may work (<= 0: one per online CPU); more than 7 are never used.
 *
 * On success *out holds four new maps (free them with xs_saliency_close). On failure *out is
 * left empty, so closing it is still safe. Errors: XS_EINVALID_FIELD for a bad size or a NULL
 * pointer, XS_ENOMEM.
 */
int xs_saliency_compute(const float *r, const float *g, const float *b, int width, int height,
                        int threads, xs_saliency_t *out, xs_error_t *err);

/* Frees the maps and zeroes the struct; NULL and an empty struct are fine. */
void xs_saliency_close(xs_saliency_t *sal);

#endif
