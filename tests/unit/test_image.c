/*
 * Unit tests for proto/image.c: window validation in xs_image_new, channel rules (indices,
 * zero fill, unique and bounded names, the channel limit), pixel addressing inside an offset
 * data window, and attributes (types, replacement by name without growth or leaks, the
 * attribute limit). The ASan build turns any leak on a replace path into a failure.
 */
#include "proto/image.h"

#include "tests/unit/xs_test.h"

static void test_new_windows(void)
{
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(64, 48, 13, 7, 40, 29, &img), 0);
    XS_CHECK(img != NULL);
    if (img) {
        XS_CHECK_INT(img->width, 64);
        XS_CHECK_INT(img->height, 48);
        XS_CHECK_INT(img->x0, 13);
        XS_CHECK_INT(img->y1, 29);
        XS_CHECK_INT(img->n_channels, 0);
        XS_CHECK_INT(img->n_attrs, 0);
        XS_CHECK_INT(xs_image_pixels(img), 27 * 22);
    }
    xs_image_free(img);

    /* The extremes that are allowed. */
    XS_CHECK_INT(xs_image_new(1, 1, 0, 0, 1, 1, &img), 0);
    xs_image_free(img);
    XS_CHECK_INT(xs_image_new(65536, 65536, 65535, 0, 65536, 1, &img), 0);
    xs_image_free(img);

    const int bad[][6] = {
        {0, 10, 0, 0, 1, 1},     {10, 0, 0, 0, 1, 1},   {65537, 10, 0, 0, 1, 1},
        {10, 65537, 0, 0, 1, 1}, {-5, 10, 0, 0, 1, 1},  {10, 10, -1, 0, 5, 5},
        {10, 10, 0, -1, 5, 5},   {10, 10, 5, 0, 5, 5},  {10, 10, 0, 5, 5, 5},
        {10, 10, 6, 0, 5, 5},    {10, 10, 0, 0, 11, 5}, {10, 10, 0, 0, 5, 11},
    };
    for (size_t k = 0; k < sizeof(bad) / sizeof(bad[0]); k++) {
        img = (xs_image_t *)bad; /* must be reset */
        int rc =
            xs_image_new(bad[k][0], bad[k][1], bad[k][2], bad[k][3], bad[k][4], bad[k][5], &img);
        if (rc != XS_EINVALID_FIELD)
            fprintf(stderr, "  case %zu\n", k);
        XS_CHECK_INT(rc, XS_EINVALID_FIELD);
        XS_CHECK(img == NULL);
    }
}

static void test_channels(void)
{
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(16, 8, 2, 1, 10, 5, &img), 0);
    if (!img)
        return;
    XS_CHECK_INT(xs_image_add_channel(img, "R"), 0);
    XS_CHECK_INT(xs_image_add_channel(img, "xs.X"), 1);
    XS_CHECK_INT(xs_image_add_channel(img, "depth"), 2);
    XS_CHECK_INT(xs_image_add_channel(img, "R"), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_image_add_channel(img, ""), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_image_add_channel(img, NULL), XS_EINVALID_FIELD);
    XS_CHECK_INT(img->n_channels, 3);
    XS_CHECK_INT(xs_image_channel(img, "xs.X"), 1);
    XS_CHECK_INT(xs_image_channel(img, "depth"), 2);
    XS_CHECK_INT(xs_image_channel(img, "G"), -1);
    XS_CHECK_INT(xs_image_channel(img, "r"), -1);
    XS_CHECK_INT(xs_image_channel(img, NULL), -1);

    int zero = 1;
    for (size_t k = 0; k < xs_image_pixels(img); k++)
        zero &= img->data[1][k] == 0.0f;
    XS_CHECK(zero);

    /* Absolute coordinates: (2, 1) is the first pixel, (9, 4) the last. */
    *xs_image_at(img, 1, 2, 1) = 1.0f;
    *xs_image_at(img, 1, 3, 1) = 2.0f;
    *xs_image_at(img, 1, 2, 2) = 3.0f;
    *xs_image_at(img, 1, 9, 4) = 4.0f;
    XS_CHECK_NEAR(img->data[1][0], 1.0, 0);
    XS_CHECK_NEAR(img->data[1][1], 2.0, 0);
    XS_CHECK_NEAR(img->data[1][8], 3.0, 0);
    XS_CHECK_NEAR(img->data[1][31], 4.0, 0);

    char name[80];
    memset(name, 'n', sizeof(name));
    name[XS_IMAGE_NAME_MAX - 1] = '\0'; /* 63 characters: fits */
    XS_CHECK_INT(xs_image_add_channel(img, name), 3);
    name[XS_IMAGE_NAME_MAX - 1] = 'n';
    name[XS_IMAGE_NAME_MAX] = '\0'; /* 64: does not */
    XS_CHECK_INT(xs_image_add_channel(img, name), XS_ETOO_LARGE);

    for (int c = img->n_channels; c < XS_IMAGE_MAX_CHANNELS; c++) {
        snprintf(name, sizeof(name), "c%d", c);
        XS_CHECK_INT(xs_image_add_channel(img, name), c);
    }
    XS_CHECK_INT(xs_image_add_channel(img, "one.too.many"), XS_ETOO_LARGE);
    XS_CHECK_INT(img->n_channels, XS_IMAGE_MAX_CHANNELS);
    xs_image_free(img);
    xs_image_free(NULL);
}

static void test_attrs(void)
{
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(4, 4, 0, 0, 4, 4, &img), 0);
    if (!img)
        return;
    XS_CHECK(xs_image_get_attr(img, "xs.job") == NULL);
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.job", "job-1"), 0);
    XS_CHECK_INT(xs_image_set_attr_double(img, "xs.seconds", 2.5), 0);
    XS_CHECK_INT(xs_image_set_attr_int(img, "xs.spp", -((int64_t)1 << 40)), 0);
    XS_CHECK_INT(img->n_attrs, 3);

    const xs_image_attr_t *a = xs_image_get_attr(img, "xs.job");
    XS_CHECK(a && a->type == XS_ATTR_STRING);
    XS_CHECK_STR(a ? a->s : NULL, "job-1");
    a = xs_image_get_attr(img, "xs.seconds");
    XS_CHECK(a && a->type == XS_ATTR_DOUBLE && a->d == 2.5);
    a = xs_image_get_attr(img, "xs.spp");
    XS_CHECK(a && a->type == XS_ATTR_INT);
    XS_CHECK_INT(a ? a->i : 0, -((int64_t)1 << 40));

    /* Replacing keeps one entry per name; string to string, string to int, int to string. */
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.job", "job-2"), 0);
    XS_CHECK_STR(xs_image_get_attr(img, "xs.job")->s, "job-2");
    XS_CHECK_INT(xs_image_set_attr_int(img, "xs.job", 7), 0);
    a = xs_image_get_attr(img, "xs.job");
    XS_CHECK(a && a->type == XS_ATTR_INT && a->i == 7 && a->s == NULL);
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.spp", "many"), 0);
    a = xs_image_get_attr(img, "xs.spp");
    XS_CHECK(a && a->type == XS_ATTR_STRING);
    XS_CHECK_STR(a ? a->s : NULL, "many");
    XS_CHECK_INT(xs_image_set_attr_double(img, "xs.spp", 1.0), 0);
    XS_CHECK_INT(img->n_attrs, 3);

    /* The value is copied. */
    char value[8] = "abc";
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.copy", value), 0);
    value[0] = 'X';
    XS_CHECK_STR(xs_image_get_attr(img, "xs.copy")->s, "abc");

    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.null", NULL), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_image_set_attr_int(img, "", 1), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_image_set_attr_double(img, NULL, 1), XS_EINVALID_FIELD);
    char name[80];
    memset(name, 'a', sizeof(name));
    name[XS_IMAGE_NAME_MAX] = '\0';
    XS_CHECK_INT(xs_image_set_attr_int(img, name, 1), XS_ETOO_LARGE);
    XS_CHECK(xs_image_get_attr(img, NULL) == NULL);

    while (img->n_attrs < XS_IMAGE_MAX_ATTRS) {
        snprintf(name, sizeof(name), "a%d", img->n_attrs);
        XS_CHECK_INT(xs_image_set_attr_string(img, name, name), 0);
    }
    XS_CHECK_INT(xs_image_set_attr_int(img, "full", 1), XS_ETOO_LARGE);
    /* A full table still takes replacements. */
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.copy", "def"), 0);
    XS_CHECK_STR(xs_image_get_attr(img, "xs.copy")->s, "def");
    XS_CHECK_INT(img->n_attrs, XS_IMAGE_MAX_ATTRS);
    xs_image_free(img);
}

int main(void)
{
    XS_RUN(test_new_windows);
    XS_RUN(test_channels);
    XS_RUN(test_attrs);
    return xs_test_finish();
}
