/*
 * Unit tests for proto/exr.c: bit-exact round trips of float images (full frame and a tile
 * whose data window is offset inside the display window), attributes, channel names that the
 * file stores in sorted order, the atomic write (no temp file left, clean failure in a missing
 * directory), files in layouts our writer never produces (tiled, HALF and UINT channels,
 * uncompressed) written here with the core API directly, and damaged input: missing,
 * truncated, garbage, mutated and oversized files must all give an error, never a crash.
 */
#include "proto/exr.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdint.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <openexr.h>

#include "tests/unit/xs_test.h"

static char tmpdir[256];

static void tmp_path(char *buf, size_t n, const char *name)
{
    snprintf(buf, n, "%s/%s", tmpdir, name);
}

/* A deterministic pattern with awkward floats (negative zero, denormals, huge, inf, NaN) so
 * that any lossy step would show. */
static float pattern(int c, int x, int y)
{
    uint32_t h = (uint32_t)(c * 7919 + x * 104729 + y * 1299709);
    h ^= h >> 13;
    h *= 0x5bd1e995u;
    h ^= h >> 15;
    switch (h % 8) {
    case 0:
        return -0.0f;
    case 1:
        return 1e-42f; /* denormal */
    case 2:
        return 3.0e38f;
    case 3:
        return (h & 256) ? INFINITY : NAN;
    default:
        return (float)((int)(h % 20001) - 10000) / 37.0f;
    }
}

static xs_image_t *make_image(int w, int h, int x0, int y0, int x1, int y1,
                              const char *const *names, int n)
{
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(w, h, x0, y0, x1, y1, &img), 0);
    if (!img)
        return NULL;
    for (int c = 0; c < n; c++) {
        XS_CHECK_INT(xs_image_add_channel(img, names[c]), c);
        for (int y = y0; y < y1; y++)
            for (int x = x0; x < x1; x++)
                *xs_image_at(img, c, x, y) = pattern(c, x, y);
    }
    return img;
}

/* Every channel of a is in b with the same name and bit-identical pixels. */
static void check_same_pixels(const xs_image_t *a, const xs_image_t *b)
{
    XS_CHECK_INT(b->width, a->width);
    XS_CHECK_INT(b->height, a->height);
    XS_CHECK_INT(b->x0, a->x0);
    XS_CHECK_INT(b->y0, a->y0);
    XS_CHECK_INT(b->x1, a->x1);
    XS_CHECK_INT(b->y1, a->y1);
    XS_CHECK_INT(b->n_channels, a->n_channels);
    for (int c = 0; c < a->n_channels; c++) {
        int k = xs_image_channel(b, a->names[c]);
        XS_CHECK(k >= 0);
        if (k < 0)
            continue;
        int same = memcmp(a->data[c], b->data[k], xs_image_pixels(a) * sizeof(float)) == 0;
        if (!same)
            fprintf(stderr, "channel %s differs\n", a->names[c]);
        XS_CHECK(same);
    }
}

static void test_roundtrip_full(void)
{
    /* Insertion order is not name order; 23 rows is not a multiple of ZIP's 16. */
    const char *names[] = {"R", "G", "B", "xs.X", "spp", "depth"};
    xs_image_t *img = make_image(37, 23, 0, 0, 37, 23, names, 6);
    char path[512];
    tmp_path(path, sizeof(path), "full.exr");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);

    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_exr_read(path, &back, &err), 0);
    if (back) {
        check_same_pixels(img, back);
        /* The file, and so the image read back, lists channels sorted by name. */
        const char *sorted[] = {"B", "G", "R", "depth", "spp", "xs.X"};
        for (int c = 0; c < back->n_channels && c < 6; c++)
            XS_CHECK_STR(back->names[c], sorted[c]);
    }
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);
}

static void test_roundtrip_window(void)
{
    const char *names[] = {"R", "G", "B", "xs.X", "spp", "depth"};
    xs_image_t *img = make_image(64, 48, 13, 7, 40, 29, names, 6);
    char path[512];
    tmp_path(path, sizeof(path), "tile.exr");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_exr_read(path, &back, &err), 0);
    if (back) {
        check_same_pixels(img, back);
        XS_CHECK_NEAR(*xs_image_at(back, xs_image_channel(back, "spp"), 39, 28), pattern(4, 39, 28),
                      0);
    }
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);

    /* A one-pixel data window in the far corner. */
    img = make_image(64, 48, 63, 47, 64, 48, names, 1);
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    XS_CHECK_INT(xs_exr_read(path, &back, &err), 0);
    if (back)
        check_same_pixels(img, back);
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);
}

static void test_roundtrip_tall(void)
{
    /* 1093 rows from y = 5: 69 ZIP chunks, so several batches on the encoding threads and
     * a short last chunk. */
    const char *names[] = {"R", "G", "B", "spp"};
    xs_image_t *img = make_image(40, 1100, 3, 5, 37, 1098, names, 4);
    char path[512];
    tmp_path(path, sizeof(path), "tall.exr");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_exr_read(path, &back, &err), 0);
    if (back)
        check_same_pixels(img, back);
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);
}

static void test_attrs(void)
{
    const char *names[] = {"Y"};
    xs_image_t *img = make_image(8, 8, 0, 0, 8, 8, names, 1);
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.job", "job-42 \"quoted\" ünïcode"), 0);
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.mode", "ref"), 0);
    XS_CHECK_INT(xs_image_set_attr_double(img, "xs.seconds", 12.375e-3), 0);
    XS_CHECK_INT(xs_image_set_attr_int(img, "xs.spp", 1024), 0);
    XS_CHECK_INT(xs_image_set_attr_int(img, "xs.neg", -7), 0);
    XS_CHECK_INT(xs_image_set_attr_int(img, "xs.big", (int64_t)1 << 40), 0);
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.empty", ""), 0);
    XS_CHECK_INT(xs_image_set_attr_string(img, "xs.a.rather.long.attribute.name.over.31", "x"), 0);
    char path[512];
    tmp_path(path, sizeof(path), "attrs.exr");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_exr_read(path, &back, &err), 0);
    if (back) {
        const xs_image_attr_t *a = xs_image_get_attr(back, "xs.job");
        XS_CHECK(a && a->type == XS_ATTR_STRING);
        XS_CHECK_STR(a ? a->s : NULL, "job-42 \"quoted\" ünïcode");
        a = xs_image_get_attr(back, "xs.mode");
        XS_CHECK_STR(a ? a->s : NULL, "ref");
        a = xs_image_get_attr(back, "xs.seconds");
        XS_CHECK(a && a->type == XS_ATTR_DOUBLE);
        XS_CHECK(a && a->d == 12.375e-3);
        a = xs_image_get_attr(back, "xs.spp");
        XS_CHECK(a && a->type == XS_ATTR_INT);
        XS_CHECK_INT(a ? a->i : 0, 1024);
        a = xs_image_get_attr(back, "xs.neg");
        XS_CHECK_INT(a ? a->i : 0, -7);
        /* Too big for an EXR int: stored as a double, exactly. */
        a = xs_image_get_attr(back, "xs.big");
        XS_CHECK(a && a->type == XS_ATTR_DOUBLE);
        XS_CHECK(a && a->d == 1099511627776.0);
        a = xs_image_get_attr(back, "xs.empty");
        XS_CHECK_STR(a ? a->s : NULL, "");
        a = xs_image_get_attr(back, "xs.a.rather.long.attribute.name.over.31");
        XS_CHECK_STR(a ? a->s : NULL, "x");
        /* The header attributes OpenEXR manages itself are not image attributes. */
        XS_CHECK(xs_image_get_attr(back, "pixelAspectRatio") == NULL);
        XS_CHECK(xs_image_get_attr(back, "compression") == NULL);
        XS_CHECK_INT(back->n_attrs, img->n_attrs);
        check_same_pixels(img, back);
    }
    /* What we read back can be written again. */
    if (back)
        XS_CHECK_INT(xs_exr_write(path, back, &err), 0);
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);
}

static void test_long_channel_names(void)
{
    const char *names[] = {"a.channel.name.longer.than.31.characters", "b"};
    xs_image_t *img = make_image(5, 3, 0, 0, 5, 3, names, 2);
    char path[512];
    tmp_path(path, sizeof(path), "long.exr");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_exr_read(path, &back, &err), 0);
    if (back)
        check_same_pixels(img, back);
    xs_image_free(back);
    xs_image_free(img);
    unlink(path);
}

static int dir_entries(void)
{
    return xs_test_dir_entries(tmpdir);
}

static void test_atomic(void)
{
    const char *names[] = {"R", "G", "B"};
    xs_image_t *img = make_image(16, 16, 0, 0, 16, 16, names, 3);
    char path[512];
    tmp_path(path, sizeof(path), "atomic.exr");
    XS_CHECK_INT(dir_entries(), 0);
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    XS_CHECK_INT(dir_entries(), 1);
    /* Replacing an existing file. */
    *xs_image_at(img, 0, 3, 3) = 99.0f;
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    XS_CHECK_INT(dir_entries(), 1);
    xs_image_t *back = NULL;
    XS_CHECK_INT(xs_exr_read(path, &back, &err), 0);
    if (back)
        XS_CHECK_NEAR(*xs_image_at(back, xs_image_channel(back, "R"), 3, 3), 99.0, 0);
    xs_image_free(back);
    unlink(path);

    /* A failed write leaves nothing behind, and the message names the path. */
    char bad[600];
    snprintf(bad, sizeof(bad), "%s/no/such/dir/x.exr", tmpdir);
    xs_error_t e2 = {0};
    XS_CHECK_INT(xs_exr_write(bad, img, &e2), -ENOENT);
    XS_CHECK_INT(e2.code, -ENOENT);
    XS_CHECK_CONTAINS(e2.message, "/no/such/dir/x.exr");
    XS_CHECK_INT(dir_entries(), 0);

    /* Writing over a directory fails at the rename; the temp file is removed. */
    char sub[512];
    tmp_path(sub, sizeof(sub), "adir");
    XS_CHECK_INT(mkdir(sub, 0755), 0);
    xs_error_t e3 = {0};
    XS_CHECK(xs_exr_write(sub, img, &e3) < 0);
    XS_CHECK_CONTAINS(e3.message, "adir");
    XS_CHECK_INT(dir_entries(), 1);
    rmdir(sub);
    xs_image_free(img);
}

static void test_write_fails_midway(void)
{
    /* A file size limit makes the write fail part way through, as a full disk would. */
    const char *names[] = {"R", "G", "B"};
    xs_image_t *img = make_image(200, 200, 0, 0, 200, 200, names, 3);
    char path[512];
    tmp_path(path, sizeof(path), "full-disk.exr");
    struct rlimit old, lim;
    XS_CHECK_INT(getrlimit(RLIMIT_FSIZE, &old), 0);
    lim.rlim_cur = 20000;
    lim.rlim_max = old.rlim_max;
    void (*prev)(int) = signal(SIGXFSZ, SIG_IGN);
    XS_CHECK_INT(setrlimit(RLIMIT_FSIZE, &lim), 0);
    xs_error_t err = {0};
    int rc = xs_exr_write(path, img, &err);
    XS_CHECK_INT(setrlimit(RLIMIT_FSIZE, &old), 0);
    signal(SIGXFSZ, prev);
    XS_CHECK_INT(rc, -EFBIG);
    XS_CHECK_CONTAINS(err.message, "full-disk.exr");
    XS_CHECK_INT(dir_entries(), 0);
    xs_image_free(img);
}

static void test_write_rejects(void)
{
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(4, 4, 0, 0, 4, 4, &img), 0);
    char path[512];
    tmp_path(path, sizeof(path), "reject.exr");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_image_add_channel(img, "R"), 0);
    XS_CHECK_INT(xs_image_set_attr_double(img, "pixelAspectRatio", 2.0), 0);
    xs_error_t e2 = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &e2), XS_EINVALID_FIELD);
    XS_CHECK_CONTAINS(e2.message, "pixelAspectRatio");
    XS_CHECK_INT(dir_entries(), 0);
    xs_image_free(img);
}

static void test_read_missing(void)
{
    char path[512];
    tmp_path(path, sizeof(path), "does-not-exist.exr");
    xs_error_t err = {0};
    xs_image_t *img = (xs_image_t *)&err; /* must be reset to NULL */
    XS_CHECK_INT(xs_exr_read(path, &img, &err), -ENOENT);
    XS_CHECK(img == NULL);
    XS_CHECK_CONTAINS(err.message, "does-not-exist.exr");

    xs_error_t e2 = {0};
    XS_CHECK_INT(xs_exr_read(tmpdir, &img, &e2), XS_EBAD_FILE);
    XS_CHECK(img == NULL);
}

static int write_bytes(const char *path, const void *buf, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    size_t done = fwrite(buf, 1, n, f);
    return fclose(f) == 0 && done == n ? 0 : -1;
}

static unsigned char *read_bytes(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *buf = malloc(len > 0 ? (size_t)len : 1);
    *n = buf ? fread(buf, 1, (size_t)len, f) : 0;
    fclose(f);
    return buf;
}

/* Reads a damaged file: either a clean error with no image, or (for damage the format cannot
 * detect) a well-formed image. Never a crash, which the ASan build checks. */
static int read_damaged(const char *path)
{
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    int rc = xs_exr_read(path, &img, &err);
    if (rc < 0) {
        XS_CHECK(img == NULL);
        XS_CHECK(err.code == rc);
        XS_CHECK(err.message[0] != '\0');
    } else {
        XS_CHECK(img != NULL);
        XS_CHECK(img && img->n_channels >= 1);
    }
    xs_image_free(img);
    return rc;
}

static void test_truncated_and_garbage(void)
{
    const char *names[] = {"R", "G", "B", "depth"};
    xs_image_t *img = make_image(40, 40, 2, 3, 38, 37, names, 4);
    char path[512], bad[512];
    tmp_path(path, sizeof(path), "good.exr");
    tmp_path(bad, sizeof(bad), "bad.exr");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    size_t n = 0;
    unsigned char *bytes = read_bytes(path, &n);
    XS_CHECK(bytes && n > 400);
    if (!bytes) {
        xs_image_free(img);
        return;
    }

    /* Every truncation must fail: each chunk's data runs to the end of the file. */
    int failures = 0, tries = 0;
    for (size_t len = 0; len < n; len += (len < 400 ? 1 : 97)) {
        XS_CHECK_INT(write_bytes(bad, bytes, len), 0);
        failures += read_damaged(bad) < 0;
        tries++;
    }
    XS_CHECK_INT(write_bytes(bad, bytes, n - 1), 0);
    failures += read_damaged(bad) < 0;
    tries++;
    XS_CHECK_INT(failures, tries);

    /* Garbage, and garbage behind a valid magic number. */
    unsigned char junk[4096];
    uint32_t s = 12345;
    for (size_t k = 0; k < sizeof(junk); k++) {
        s = s * 1664525u + 1013904223u;
        junk[k] = (unsigned char)(s >> 24);
    }
    XS_CHECK_INT(write_bytes(bad, junk, sizeof(junk)), 0);
    XS_CHECK(read_damaged(bad) < 0);
    memcpy(junk, bytes, 8);
    XS_CHECK_INT(write_bytes(bad, junk, sizeof(junk)), 0);
    XS_CHECK(read_damaged(bad) < 0);
    XS_CHECK_INT(write_bytes(bad, "", 0), 0);
    XS_CHECK(read_damaged(bad) < 0);

    /* Random byte mutations of the good file: no crash, whatever the result. */
    unsigned char *m = malloc(n);
    for (int round = 0; round < 300 && m; round++) {
        memcpy(m, bytes, n);
        int flips = 1 + round % 4;
        for (int f = 0; f < flips; f++) {
            s = s * 1664525u + 1013904223u;
            /* Most rounds hit the header, where the interesting parsing is. */
            size_t at = (round % 3) ? (s >> 8) % 400 : (s >> 8) % n;
            s = s * 1664525u + 1013904223u;
            m[at] = (unsigned char)(s >> 24);
        }
        XS_CHECK_INT(write_bytes(bad, m, n), 0);
        read_damaged(bad);
    }
    free(m);
    free(bytes);
    unlink(bad);
    unlink(path);
    xs_image_free(img);
}

/* Finds the value of header attribute `name` in an EXR's bytes (a naive search is enough for
 * files we just wrote). */
static unsigned char *find_attr(unsigned char *bytes, size_t n, const char *name)
{
    size_t len = strlen(name) + 1;
    for (size_t k = 8; k + len < n; k++) {
        if (memcmp(bytes + k, name, len) == 0) {
            unsigned char *p = bytes + k + len;
            p += strlen((char *)p) + 1; /* type name */
            return p + 4;               /* size */
        }
    }
    return NULL;
}

static void put_i32(unsigned char *p, int32_t v)
{
    uint32_t u = (uint32_t)v;
    for (int k = 0; k < 4; k++)
        p[k] = (unsigned char)(u >> (8 * k));
}

static void test_header_windows(void)
{
    const char *names[] = {"R"};
    xs_image_t *img = make_image(16, 16, 0, 0, 16, 16, names, 1);
    char path[512], bad[512];
    tmp_path(path, sizeof(path), "small.exr");
    tmp_path(bad, sizeof(bad), "huge.exr");
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    size_t n = 0;
    unsigned char *bytes = read_bytes(path, &n);
    unsigned char *dw = bytes ? find_attr(bytes, n, "dataWindow") : NULL;
    unsigned char *disp = bytes ? find_attr(bytes, n, "displayWindow") : NULL;
    XS_CHECK(dw && disp);
    if (dw && disp) {
        /* 20000 x 20000 is 4e8 pixels, over the 2^28 limit, yet each side is allowed. */
        put_i32(dw + 8, 19999);
        put_i32(dw + 12, 19999);
        put_i32(disp + 8, 19999);
        put_i32(disp + 12, 19999);
        XS_CHECK_INT(write_bytes(bad, bytes, n), 0);
        xs_image_t *back = NULL;
        xs_error_t e2 = {0};
        XS_CHECK_INT(xs_exr_read(bad, &back, &e2), XS_ETOO_LARGE);
        XS_CHECK_CONTAINS(e2.message, "huge.exr");
        XS_CHECK(back == NULL);

        /* Each side over 65536 as well. */
        put_i32(dw + 8, 69999);
        put_i32(dw + 12, 69999);
        put_i32(disp + 8, 69999);
        put_i32(disp + 12, 69999);
        XS_CHECK_INT(write_bytes(bad, bytes, n), 0);
        XS_CHECK_INT(read_damaged(bad), XS_ETOO_LARGE);
        /* A display window over 65536 wide around a small data window. */
        put_i32(dw + 8, 15);
        put_i32(dw + 12, 15);
        put_i32(disp + 12, 15);
        XS_CHECK_INT(write_bytes(bad, bytes, n), 0);
        XS_CHECK_INT(read_damaged(bad), XS_ETOO_LARGE);

        /* A data window outside the display window. */
        put_i32(dw + 8, 15);
        put_i32(dw + 12, 15);
        put_i32(disp + 8, 7);
        put_i32(disp + 12, 7);
        XS_CHECK_INT(write_bytes(bad, bytes, n), 0);
        xs_error_t e3 = {0};
        XS_CHECK_INT(xs_exr_read(bad, &back, &e3), XS_EUNSUPPORTED);

        /* A display window away from the origin: both windows move so that it starts at
         * (0, 0) and the data window keeps its place inside it. */
        put_i32(dw + 8, 15);
        put_i32(dw + 12, 15);
        put_i32(disp + 0, -4);
        put_i32(disp + 4, -3);
        put_i32(disp + 8, 15);
        put_i32(disp + 12, 15);
        XS_CHECK_INT(write_bytes(bad, bytes, n), 0);
        xs_error_t e4 = {0};
        XS_CHECK_INT(xs_exr_read(bad, &back, &e4), 0);
        if (back) {
            XS_CHECK_INT(back->width, 20);
            XS_CHECK_INT(back->height, 19);
            XS_CHECK_INT(back->x0, 4);
            XS_CHECK_INT(back->y0, 3);
            XS_CHECK_INT(back->x1, 20);
            XS_CHECK_INT(back->y1, 19);
            XS_CHECK(memcmp(back->data[0], img->data[0], 256 * sizeof(float)) == 0);
        }
        xs_image_free(back);
        put_i32(disp + 0, 0);
        put_i32(disp + 4, 0);

        /* An inverted data window. */
        put_i32(dw + 0, 10);
        put_i32(dw + 8, 5);
        put_i32(disp + 8, 15);
        put_i32(disp + 12, 15);
        XS_CHECK_INT(write_bytes(bad, bytes, n), 0);
        XS_CHECK(read_damaged(bad) < 0);
    }
    free(bytes);
    unlink(bad);
    unlink(path);
    xs_image_free(img);
}

/* A file in a layout xs_exr_write never produces, written with the core API directly. */
typedef struct core_layout {
    exr_storage_t storage;
    exr_compression_t compression;
    int width, height;        /* display window from (0, 0) */
    int x0, y0, x1, y1;       /* data window, half-open */
    int tile;                 /* tile side for EXR_STORAGE_TILED */
    int n;                    /* channels */
    const char *const *names; /* sorted, as the file will store them */
    const exr_pixel_type_t *types;
} core_layout_t;

/* Value of channel c at (x, y) for the fixtures: exact in HALF and in UINT. */
static float fixture_value(int c, int x, int y)
{
    return (float)(c * 1000 + x * 10 + y);
}

static void fill_chunk(const core_layout_t *l, const exr_chunk_info_t *ci, int px, int py,
                       exr_encode_pipeline_t *pipe, void **bufs)
{
    for (int c = 0; c < pipe->channel_count; c++) {
        exr_coding_channel_info_t *ch = &pipe->channels[c];
        int k = 0;
        while (k < l->n && strcmp(l->names[k], ch->channel_name) != 0)
            k++;
        size_t count = (size_t)ci->width * (size_t)ci->height;
        free(bufs[c]);
        bufs[c] = malloc(count * 4);
        for (int y = 0; y < ci->height; y++) {
            for (int x = 0; x < ci->width; x++) {
                float v = fixture_value(k, l->x0 + px + x, l->y0 + py + y);
                size_t at = (size_t)y * (size_t)ci->width + (size_t)x;
                if (l->types[k] == EXR_PIXEL_UINT)
                    ((uint32_t *)bufs[c])[at] = (uint32_t)v;
                else
                    ((float *)bufs[c])[at] = v;
            }
        }
        /* UINT goes in as uint32; HALF and FLOAT channels are converted from float. */
        ch->user_data_type = l->types[k] == EXR_PIXEL_UINT ? EXR_PIXEL_UINT : EXR_PIXEL_FLOAT;
        ch->user_bytes_per_element = 4;
        ch->user_pixel_stride = 4;
        ch->user_line_stride = 4 * ci->width;
        ch->encode_from_ptr = bufs[c];
    }
}

static int core_write(const char *path, const core_layout_t *l)
{
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    exr_context_t ctx = NULL;
    int part = 0, ok = 1;
    void *bufs[64] = {0};
    exr_encode_pipeline_t pipe = EXR_ENCODE_PIPELINE_INITIALIZER;
    int have_pipe = 0;
    exr_attr_box2i_t disp, dw;
    disp.min.x = 0;
    disp.min.y = 0;
    disp.max.x = l->width - 1;
    disp.max.y = l->height - 1;
    dw.min.x = l->x0;
    dw.min.y = l->y0;
    dw.max.x = l->x1 - 1;
    dw.max.y = l->y1 - 1;
    exr_attr_v2f_t center;
    center.x = center.y = 0.0f;

    ok = ok && exr_start_write(&ctx, path, EXR_WRITE_FILE_DIRECTLY, &init) == 0;
    ok = ok && exr_add_part(ctx, NULL, l->storage, &part) == 0;
    ok = ok && exr_initialize_required_attr(ctx, part, &disp, &dw, 1.0f, &center, 1.0f,
                                            EXR_LINEORDER_INCREASING_Y, l->compression) == 0;
    if (ok && l->storage == EXR_STORAGE_TILED)
        ok = exr_set_tile_descriptor(ctx, part, (uint32_t)l->tile, (uint32_t)l->tile,
                                     EXR_TILE_ONE_LEVEL, EXR_TILE_ROUND_DOWN) == 0;
    for (int c = 0; ok && c < l->n; c++)
        ok = exr_add_channel(ctx, part, l->names[c], l->types[c], EXR_PERCEPTUALLY_LINEAR, 1, 1) ==
             0;
    ok = ok && exr_attr_set_float(ctx, part, "xs.float", 0.25f) == 0;
    ok = ok && exr_write_header(ctx) == 0;

    int w = l->x1 - l->x0, h = l->y1 - l->y0;
    int32_t lines = 1;
    if (ok && l->storage == EXR_STORAGE_SCANLINE)
        ok = exr_get_scanlines_per_chunk(ctx, part, &lines) == 0;
    int step_y = l->storage == EXR_STORAGE_TILED ? l->tile : lines;
    int step_x = l->storage == EXR_STORAGE_TILED ? l->tile : w;
    for (int py = 0; ok && py < h; py += step_y) {
        for (int px = 0; ok && px < w; px += step_x) {
            exr_chunk_info_t ci;
            if (l->storage == EXR_STORAGE_TILED)
                ok = exr_write_tile_chunk_info(ctx, part, px / l->tile, py / l->tile, 0, 0, &ci) ==
                     0;
            else
                ok = exr_write_scanline_chunk_info(ctx, part, l->y0 + py, &ci) == 0;
            if (!ok)
                break;
            if (!have_pipe) {
                ok = exr_encoding_initialize(ctx, part, &ci, &pipe) == 0;
                have_pipe = ok;
            } else {
                ok = exr_encoding_update(ctx, part, &ci, &pipe) == 0;
            }
            if (!ok)
                break;
            fill_chunk(l, &ci, px, py, &pipe, bufs);
            if (px == 0 && py == 0)
                ok = exr_encoding_choose_default_routines(ctx, part, &pipe) == 0;
            ok = ok && exr_encoding_run(ctx, part, &pipe) == 0;
        }
    }
    if (have_pipe)
        exr_encoding_destroy(ctx, &pipe);
    if (ctx && exr_finish(&ctx) != 0)
        ok = 0;
    for (int c = 0; c < 64; c++)
        free(bufs[c]);
    return ok ? 0 : -1;
}

static void check_fixture(const char *path, const core_layout_t *l)
{
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_read(path, &img, &err), 0);
    if (err.code)
        fprintf(stderr, "  %s\n", err.message);
    if (!img)
        return;
    XS_CHECK_INT(img->width, l->width);
    XS_CHECK_INT(img->height, l->height);
    XS_CHECK_INT(img->x0, l->x0);
    XS_CHECK_INT(img->y0, l->y0);
    XS_CHECK_INT(img->x1, l->x1);
    XS_CHECK_INT(img->y1, l->y1);
    XS_CHECK_INT(img->n_channels, l->n);
    int bad = 0;
    for (int c = 0; c < img->n_channels && c < l->n; c++) {
        XS_CHECK_STR(img->names[c], l->names[c]);
        for (int y = img->y0; y < img->y1; y++)
            for (int x = img->x0; x < img->x1; x++)
                bad += *xs_image_at(img, c, x, y) != fixture_value(c, x, y);
    }
    XS_CHECK_INT(bad, 0);
    const xs_image_attr_t *a = xs_image_get_attr(img, "xs.float");
    XS_CHECK(a && a->type == XS_ATTR_DOUBLE);
    XS_CHECK_NEAR(a ? a->d : 0, 0.25, 0);
    xs_image_free(img);
}

static void test_foreign_layouts(void)
{
    const char *names[] = {"A", "h", "u"};
    const exr_pixel_type_t types[] = {EXR_PIXEL_FLOAT, EXR_PIXEL_HALF, EXR_PIXEL_UINT};
    char path[512];
    tmp_path(path, sizeof(path), "foreign.exr");

    /* Tiles that do not divide the data window, which is offset in the display window. */
    core_layout_t tiled = {
        EXR_STORAGE_TILED, EXR_COMPRESSION_ZIP, 64, 48, 13, 7, 40, 29, 8, 3, names, types};
    XS_CHECK_INT(core_write(path, &tiled), 0);
    check_fixture(path, &tiled);
    tiled.compression = EXR_COMPRESSION_NONE;
    tiled.tile = 32;
    XS_CHECK_INT(core_write(path, &tiled), 0);
    check_fixture(path, &tiled);

    core_layout_t scan = {
        EXR_STORAGE_SCANLINE, EXR_COMPRESSION_NONE, 30, 20, 0, 0, 30, 20, 0, 3, names, types};
    XS_CHECK_INT(core_write(path, &scan), 0);
    check_fixture(path, &scan);
    scan.compression = EXR_COMPRESSION_PIZ;
    scan.x0 = 3;
    scan.y1 = 17;
    XS_CHECK_INT(core_write(path, &scan), 0);
    check_fixture(path, &scan);
    unlink(path);
}

static void test_too_many_channels(void)
{
    char storage[33][16];
    const char *names[33];
    exr_pixel_type_t types[33];
    for (int c = 0; c < 33; c++) {
        snprintf(storage[c], sizeof(storage[c]), "c%02d", c);
        names[c] = storage[c];
        types[c] = EXR_PIXEL_HALF;
    }
    char path[512];
    tmp_path(path, sizeof(path), "wide.exr");
    core_layout_t l = {
        EXR_STORAGE_SCANLINE, EXR_COMPRESSION_ZIPS, 4, 4, 0, 0, 4, 4, 0, 33, names, types};
    XS_CHECK_INT(core_write(path, &l), 0);
    xs_image_t *img = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_exr_read(path, &img, &err), XS_ETOO_LARGE);
    XS_CHECK(img == NULL);
    XS_CHECK_CONTAINS(err.message, "wide.exr");
    unlink(path);
}

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

static void test_write_speed(void)
{
    /* A render-like frame: smooth radiance with noise, an spp count and a depth. */
    const char *names[] = {"R", "G", "B", "spp", "depth"};
    xs_image_t *img = NULL;
    XS_CHECK_INT(xs_image_new(512, 512, 0, 0, 512, 512, &img), 0);
    if (!img)
        return;
    uint32_t s = 1;
    for (int c = 0; c < 5; c++) {
        xs_image_add_channel(img, names[c]);
        for (int y = 0; y < 512; y++) {
            for (int x = 0; x < 512; x++) {
                s = s * 1664525u + 1013904223u;
                float noise = (float)(s >> 8) / 16777216.0f;
                float v = c < 3    ? (float)(x + y) / 1024.0f * (0.9f + 0.2f * noise)
                          : c == 3 ? 64.0f
                                   : 3.0f + (float)y / 100.0f;
                *xs_image_at(img, c, x, y) = v;
            }
        }
    }
    char path[512];
    tmp_path(path, sizeof(path), "speed.exr");
    xs_error_t err = {0};
    double t0 = now_ms();
    XS_CHECK_INT(xs_exr_write(path, img, &err), 0);
    double ms = now_ms() - t0;
    fprintf(stderr, "  512x512x5 write: %.1f ms\n", ms);
    /* Loose enough for sanitizer builds on a busy machine; the target is well under 100. */
    XS_CHECK(ms < 2000.0);
    xs_image_free(img);
    unlink(path);
}

int main(void)
{
    const char *base = getenv("TMPDIR");
    snprintf(tmpdir, sizeof(tmpdir), "%s/xs_test_exr.XXXXXX", base && *base ? base : "/tmp");
    if (!mkdtemp(tmpdir))
        XS_SKIP("cannot create a temporary directory under %s", tmpdir);

    XS_RUN(test_roundtrip_full);
    XS_RUN(test_roundtrip_window);
    XS_RUN(test_roundtrip_tall);
    XS_RUN(test_attrs);
    XS_RUN(test_long_channel_names);
    XS_RUN(test_atomic);
    XS_RUN(test_write_fails_midway);
    XS_RUN(test_write_rejects);
    XS_RUN(test_read_missing);
    XS_RUN(test_truncated_and_garbage);
    XS_RUN(test_header_windows);
    XS_RUN(test_foreign_layouts);
    XS_RUN(test_too_many_channels);
    XS_RUN(test_write_speed);

    /* Every test cleans up after itself, so this also proves no temp file was left. */
    XS_CHECK_INT(dir_entries(), 0);
    XS_CHECK_INT(rmdir(tmpdir), 0);
    return xs_test_finish();
}
