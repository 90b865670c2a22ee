/*
 * `xsworker compare REF.exr TEST.exr [--json] [--map DIFF.png] [--vdp-map P.png]`: reads two
 * renders, prints every metric of worker/metrics.h (DESIGN.md section 6), optionally writes the
 * LDR-ꟻLIP error map and the VDP detection-probability map as heat PNGs.
 *
 * Both files need R, G, B channels and the same display and data windows (a data window
 * smaller than the display window is fine; only it is compared). Bad usage, unreadable files,
 * missing channels and mismatched sizes exit 2 with a message; a failure after the inputs were
 * accepted (out of memory, a PNG that cannot be written) exits 1. Non-finite pixel values are
 * counted, reported on stderr and compared as 0.
 */
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/exr.h"
#include "proto/png.h"
#include "worker/cli.h"
#include "worker/cli_util.h"
#include "worker/metrics.h"

typedef struct compare_args {
    const char *ref, *test, *map, *vdp_map;
    bool json;
} compare_args_t;

/* 0, XS_ARGS_HELP after printing the help, or -1 after printing the error. */
static int parse_compare_args(int argc, char **argv, compare_args_t *a)
{
    *a = (compare_args_t){0};
    const xs_args_opt_t opts[] = {
        {"--json", NULL, XS_ARGS_BOOL, &a->json, 0, 0, NULL,
         "one JSON object on stdout (psnr is null for identical images)"},
        {"--map", NULL, XS_ARGS_STRING, &a->map, 0, 0, "P.png",
         "the LDR-FLIP error map as a heat PNG (0..1)"},
        {"--vdp-map", NULL, XS_ARGS_STRING, &a->vdp_map, 0, 0, "P.png",
         "the VDP detection probability map as a heat PNG (0..1)"},
        {0},
    };
    char notes[512];
    snprintf(notes, sizeof notes,
             "Prints MSE, RMSE, relMSE, PSNR, SSIM, LDR- and HDR-FLIP, the fraction of pixels\n"
             "in error for FLIP (> %g) and for the squared error (> %g), and Daly's VDP\n"
             "(fraction of pixels with detection probability > %g).\n",
             XS_FLIP_ERROR_THRESHOLD, XS_SQ_ERROR_THRESHOLD, XS_VDP_DETECTION_THRESHOLD);
    const xs_args_spec_t spec = {.prog = "xsworker compare",
                                 .synopsis = "REF.exr TEST.exr [OPTION]...",
                                 .opts = opts,
                                 .notes = notes,
                                 .max_pos = -1};
    const char *pos[argc > 0 ? argc : 1];
    int npos = 0;
    int rc = xs_cli_args(&spec, argc, argv, pos, &npos);
    if (rc)
        return rc;
    if (npos > 2)
        return xs_cli_fail("compare: more than two images given (\"%s\")", pos[2]);
    if (npos < 2)
        return xs_cli_fail("compare: needs two images, REF.exr TEST.exr (see xsworker compare "
                           "--help)");
    a->ref = pos[0];
    a->test = pos[1];
    return 0;
}

/* Reads path and points v at its RGB channels. Exit code on failure (message printed). */
static int load(const char *path, xs_image_t **img, xs_rgb_view_t *v)
{
    xs_error_t err = {0};
    int code = xs_exr_read(path, img, &err);
    if (code) {
        xs_cli_fail("compare: %s", err.message[0] ? err.message : xs_strerror(code));
        return xs_cli_is_input_error(code) ? XS_EXIT_USAGE : XS_EXIT_FAILED;
    }
    if (xs_rgb_view_from_image(*img, v, &err)) {
        xs_cli_fail("compare: %s: %s", path, err.message);
        return XS_EXIT_USAGE;
    }
    /* Replace NaN and infinities (the view's arrays are the image's own). */
    size_t n = xs_image_pixels(*img), bad = 0;
    float *c[3] = {(float *)v->r, (float *)v->g, (float *)v->b};
    for (int k = 0; k < 3; k++)
        for (size_t i = 0; i < n; i++)
            if (!isfinite(c[k][i])) {
                c[k][i] = 0.0f;
                bad++;
            }
    if (bad)
        fprintf(stderr,
                "xsworker: compare: warning: %s has %zu non-finite R/G/B values, "
                "compared as 0\n",
                path, bad);
    return XS_EXIT_OK;
}

static void describe(char *buf, size_t len, const xs_image_t *img)
{
    if (img->x0 == 0 && img->y0 == 0 && img->x1 == img->width && img->y1 == img->height)
        snprintf(buf, len, "%dx%d", img->width, img->height);
    else
        snprintf(buf, len, "%dx%d (data window %dx%d at %d,%d)", img->width, img->height,
                 img->x1 - img->x0, img->y1 - img->y0, img->x0, img->y0);
}

static int write_map(const char *path, const float *map, int w, int h)
{
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    int rc = xs_image_new(w, h, 0, 0, w, h, &img);
    if (!rc && (rc = xs_image_add_channel(img, "Y")) >= 0) {
        memcpy(img->data[rc], map, (size_t)w * (size_t)h * sizeof *map);
        rc = xs_png_write_heat(path, img, rc, 1.0, &err);
    }
    if (rc < 0)
        xs_cli_fail("compare: %s", err.message[0] ? err.message : xs_strerror(rc));
    xs_image_free(img);
    return rc < 0 ? -1 : 0;
}

/* A JSON number, or null for the infinite PSNR of identical images. */
static void json_num(const char *key, double v, bool last)
{
    if (isfinite(v))
        printf("\"%s\":%.9g%s", key, v, last ? "" : ",");
    else
        printf("\"%s\":null%s", key, last ? "" : ",");
}

static void print_json(const xs_metrics_t *m)
{
    printf("{");
    json_num("mse", m->mse, false);
    json_num("rmse", m->rmse, false);
    json_num("relmse", m->relmse, false);
    json_num("psnr", m->psnr, false);
    json_num("ssim", m->ssim, false);
    json_num("flip_ldr", m->flip_ldr, false);
    json_num("flip_hdr", m->flip_hdr, false);
    json_num("flip_pixels_over", m->flip_pixels_over, false);
    json_num("sq_pixels_over", m->sq_pixels_over, false);
    json_num("vdp_mean", m->vdp_mean, false);
    json_num("vdp_pixels_over_075", m->vdp_pixels_over_075, false);
    printf("\"width\":%d,\"height\":%d}\n", m->width, m->height);
}

static void print_human(const compare_args_t *a, const xs_metrics_t *m,
                        const xs_metrics_options_t *o)
{
    printf("reference  %s\ntest       %s\nsize       %d x %d\n", a->ref, a->test, m->width,
           m->height);
    printf("MSE        %.6g\nRMSE       %.6g\nrelMSE     %.6g\n", m->mse, m->rmse, m->relmse);
    if (isfinite(m->psnr))
        printf("PSNR       %.3f dB (peak 1, clamped to [0,1])\n", m->psnr);
    else
        printf("PSNR       inf (identical after clamping)\n");
    printf("SSIM       %.6f\n", m->ssim);
    printf("FLIP LDR   %.6f (%.0f pixels per degree)\n", m->flip_ldr, o->flip_ppd);
    printf("FLIP HDR   %.6f (%d exposures, %.2f to %.2f stops)\n", m->flip_hdr,
           m->flip_hdr_info.n_exposures, m->flip_hdr_info.start_exposure,
           m->flip_hdr_info.stop_exposure);
    printf("pixels with FLIP > %g          %.4f %%\n", o->flip_threshold,
           100.0 * m->flip_pixels_over);
    printf("pixels with squared error > %g %.4f %%\n", o->sq_threshold, 100.0 * m->sq_pixels_over);
    printf("VDP: pixels with P > %g        %.4f %% (mean P %.6f, %.1f pixels per degree)\n",
           XS_VDP_DETECTION_THRESHOLD, 100.0 * m->vdp_pixels_over_075, m->vdp_mean, o->vdp.ppd);
}

int xs_cli_compare(int argc, char **argv)
{
    compare_args_t a;
    int prc = parse_compare_args(argc, argv, &a);
    if (prc)
        return prc == XS_ARGS_HELP ? XS_EXIT_OK : XS_EXIT_USAGE;

    int rc;
    xs_image_t *ref = NULL, *test = NULL;
    float *flip_map = NULL, *vdp_map = NULL;
    xs_rgb_view_t vr, vt;
    if ((rc = load(a.ref, &ref, &vr)) || (rc = load(a.test, &test, &vt)))
        goto done;
    if (ref->width != test->width || ref->height != test->height || ref->x0 != test->x0 ||
        ref->y0 != test->y0 || ref->x1 != test->x1 || ref->y1 != test->y1) {
        char sr[96], st[96];
        describe(sr, sizeof sr, ref);
        describe(st, sizeof st, test);
        xs_cli_fail("compare: the images differ in size: %s is %s, %s is %s", a.ref, sr, a.test,
                    st);
        rc = XS_EXIT_USAGE;
        goto done;
    }

    rc = XS_EXIT_FAILED;
    size_t n = xs_image_pixels(ref);
    if ((a.map && !(flip_map = malloc(n * sizeof *flip_map))) ||
        (a.vdp_map && !(vdp_map = malloc(n * sizeof *vdp_map)))) {
        xs_cli_fail("compare: out of memory");
        goto done;
    }
    xs_metrics_options_t opt;
    xs_metrics_options_default(&opt);
    xs_metrics_t m;
    if (xs_metrics_compute(&vr, &vt, &opt, &m, flip_map, vdp_map) < 0) {
        xs_cli_fail("compare: out of memory computing the metrics of %dx%d images", vr.width,
                    vr.height);
        goto done;
    }
    if (a.json)
        print_json(&m);
    else
        print_human(&a, &m, &opt);
    if (fflush(stdout)) {
        xs_cli_fail("compare: cannot write to stdout");
        goto done;
    }
    if (a.map && write_map(a.map, flip_map, vr.width, vr.height))
        goto done;
    if (a.vdp_map && write_map(a.vdp_map, vdp_map, vr.width, vr.height))
        goto done;
    rc = XS_EXIT_OK;
done:
    free(vdp_map);
    free(flip_map);
    xs_image_free(test);
    xs_image_free(ref);
    return rc;
}
