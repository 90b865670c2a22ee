/*
 * NanoVDB float grids: .nvdb parsing, whole-tree validation, trilinear lookup, box bounds.
 * See grid.h for the contract.
 *
 * The file is untrusted input (users upload scenes, and the fuzzer will feed it garbage), so
 * nothing in it is believed before it is checked: every header field is range checked against
 * the bytes actually present, and before a grid is accepted its whole tree is walked once. That
 * walk checks every child offset the lookup code could ever follow (each must land exactly on a
 * node of the next level inside the buffer, and no node may be reached twice, which also keeps
 * the walk linear in the file size), rejects non-finite values, and records per node the max of
 * its (clamped) values. Those maxima answer box bounds without touching every voxel, and the
 * walk also yields the index box of the positive values, i.e. the field's support.
 *
 * Lookups go through PNanoVDB's read accessor with PNANOVDB_BUF_BOUNDS_CHECK on: a read
 * outside the grid's buffer returns 0 instead of touching memory, a second line of defence
 * behind the validation.
 *
 * Layout facts used here (NanoVDB 32.x, float grids, from PNanoVDB.h's constant table): a
 * root tile is 32 bytes (key, child offset, state, value at +20), the root itself 64 bytes
 * with the background at +28; an upper node is 270400 bytes with its child mask at +4128 and
 * 32^3 table entries of 8 bytes at +8256; a lower node 33856 bytes, mask at +544, 16^3 entries
 * at +1088; a leaf 2144 bytes with 8^3 floats at +96. Child offsets are relative to the parent.
 */
#define PNANOVDB_C
#define PNANOVDB_BUF_BOUNDS_CHECK
#include <nanovdb/PNanoVDB.h>

#include "worker/grid.h"

#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define FLOAT_TYPE PNANOVDB_GRID_TYPE_FLOAT

/* Float-grid node layout (offsets and sizes in bytes). */
#define ROOT_SIZE 64u
#define ROOT_OFF_BACKGROUND 28u
#define TILE_SIZE 32u
#define TILE_OFF_KEY 0u
#define TILE_OFF_CHILD 8u
#define TILE_OFF_VALUE 20u
#define UPPER_SIZE 270400u
#define UPPER_OFF_CHILD_MASK 4128u
#define UPPER_OFF_TABLE 8256u
#define LOWER_SIZE 33856u
#define LOWER_OFF_CHILD_MASK 544u
#define LOWER_OFF_TABLE 1088u
#define LEAF_SIZE 2144u
#define LEAF_OFF_VALUES 96u

/* .nvdb segment format (nanovdb/util/IO.h): Header, then per grid a MetaData + name. */
#define SEG_HEADER_SIZE 16u
#define SEG_META_SIZE 176u
#define CODEC_NONE 0u
#define CODEC_END 3u

/* Root tiles are searched linearly on every lookup. A root tile spans 4096^3 voxels and an
 * upper node is 264 KiB, so a real grid under the file size limit has a few thousand at the
 * very most; more is garbage that would only make every lookup crawl. */
#define MAX_ROOT_TILES 65536u

/* Index coordinates beyond this read the background (keeps i + 1 inside int32). */
#define GRID_INDEX_LIMIT 2147483000.0

/* Covers the rounding of the trilinear blend of non-negative values (a few ulps). */
#define GRID_BOUND_MARGIN (1.0 + 1e-12)

typedef struct root_tile {
    int32_t origin[3];
    int32_t upper; /* index of the upper node, or -1 for a constant tile */
    float value;   /* constant tiles: the value, clamped to >= 0 */
} root_tile_t;

struct xs_grid {
    uint32_t *words; /* the grid buffer, owned, 16-byte aligned */
    uint64_t size;   /* bytes of the grid */
    pnanovdb_buf_t buf;
    pnanovdb_root_handle_t root;

    double mat[9], inv[9], vec[3]; /* index -> world: world = mat * index + vec */

    uint64_t upper_first, lower_first, leaf_first; /* byte address of node 0 of each level */
    uint32_t n_upper, n_lower, n_leaf;
    float *upper_max, *lower_max, *leaf_max; /* clamped max over each node; -1 = not reached */
    root_tile_t *tiles;
    uint32_t n_tiles;

    float background; /* clamped */
    float max_value;  /* clamped, over everything including the background */
    bool has_positive;
    int64_t pos_lo[3], pos_hi[3]; /* index bbox of the positive voxels and tiles */
    xs_grid_info_t info;
};

/* Context of the validation walk. */
typedef struct walk {
    xs_grid_t *g;
    const char *name;
    xs_error_t *err;
} walk_t;

/* ---------------------------------------------------------------------------------------- */
/* Small readers                                                                             */

static inline pnanovdb_address_t addr_of(uint64_t byte)
{
    pnanovdb_address_t a = {byte};
    return a;
}

static inline uint32_t rd_u32(const xs_grid_t *g, uint64_t byte)
{
    return pnanovdb_read_uint32(g->buf, addr_of(byte));
}

static inline uint64_t rd_u64(const xs_grid_t *g, uint64_t byte)
{
    return pnanovdb_read_uint64(g->buf, addr_of(byte));
}

static inline float rd_f32(const xs_grid_t *g, uint64_t byte)
{
    return pnanovdb_read_float(g->buf, addr_of(byte));
}

static inline double rd_f64(const xs_grid_t *g, uint64_t byte)
{
    return pnanovdb_read_double(g->buf, addr_of(byte));
}

/* Little-endian fields of the (unaligned) file header. */
static uint64_t le_u64(const uint8_t *p)
{
    uint64_t v = 0;
    for (int i = 7; i >= 0; i--)
        v = (v << 8) | p[i];
    return v;
}

static uint32_t le_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static uint16_t le_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | p[1] << 8);
}

static const char *grid_type_name(uint32_t t)
{
    static const char *const names[] = {"unknown", "float", "double", "int16", "int32",
                                        "int64",   "vec3f", "vec3d",  "mask",  "half",
                                        "uint32",  "bool",  "rgba8",  "fp4",   "fp8",
                                        "fp16",    "fpN",   "vec4f",  "vec4d", "index"};
    return t < sizeof names / sizeof names[0] ? names[t] : "invalid";
}

static const char *codec_name(uint32_t c)
{
    return c == 1 ? "ZIP" : c == 2 ? "BLOSC" : "unknown";
}

static inline float clamp0(float v)
{
    return v > 0 ? v : 0;
}

/* max of two finite floats (fmaxf is a library call unless math is finite-only). */
static inline float maxf(float a, float b)
{
    return b > a ? b : a;
}

/* ---------------------------------------------------------------------------------------- */
/* Locating the grid in the file                                                             */

/*
 * Finds the first float grid of an uncompressed .nvdb byte string: *off and *len get its
 * buffer. Walks segments (a file may hold several, each with its own header) and checks every
 * size against the bytes present before using it.
 */
static int locate_grid(const uint8_t *data, size_t len, const char *name, size_t *off, size_t *glen,
                       xs_error_t *err)
{
    size_t pos = 0;
    uint32_t first_type = UINT32_MAX;
    while (pos < len) {
        if (len - pos < SEG_HEADER_SIZE)
            return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: truncated NanoVDB header", name);
        const uint8_t *h = data + pos;
        uint64_t magic = le_u64(h);
        if (magic != PNANOVDB_MAGIC_NUMBER) {
            if (magic == __builtin_bswap64(PNANOVDB_MAGIC_NUMBER))
                return xs_error_set(err, XS_EBAD_FILE, NULL,
                                    "%s: NanoVDB file of the wrong byte order", name);
            return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: %s", name,
                                pos == 0 ? "not a NanoVDB file (bad magic number)"
                                         : "corrupt NanoVDB file (bad segment magic number)");
        }
        uint32_t version = le_u32(h + 8);
        uint32_t major = pnanovdb_version_get_major(version);
        if (major != PNANOVDB_MAJOR_VERSION_NUMBER)
            return xs_error_set(
                err, XS_EBAD_FILE, NULL, "%s: NanoVDB file version %u.%u.%u, this build reads %u.x",
                name, major, pnanovdb_version_get_minor(version),
                pnanovdb_version_get_patch(version), (unsigned)PNANOVDB_MAJOR_VERSION_NUMBER);
        uint32_t count = le_u16(h + 12), codec = le_u16(h + 14);
        if (count == 0)
            return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: NanoVDB segment with no grids", name);
        if (codec >= CODEC_END)
            return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: unknown NanoVDB codec %u", name,
                                codec);
        if (codec != CODEC_NONE)
            return xs_error_set(err, XS_EUNSUPPORTED, NULL,
                                "%s: %s-compressed NanoVDB files are not supported; "
                                "convert without -z/-b (nanovdb_convert) or codec=none",
                                name, codec_name(codec));

        /* Pass 1: metadata records; the grid buffers follow all of them. */
        size_t meta = pos + SEG_HEADER_SIZE;
        for (uint32_t i = 0; i < count; i++) {
            if (len - meta < SEG_META_SIZE)
                return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: truncated NanoVDB metadata",
                                    name);
            uint32_t name_size = le_u32(data + meta + 136);
            if (len - meta - SEG_META_SIZE < name_size)
                return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: truncated NanoVDB grid name",
                                    name);
            meta += SEG_META_SIZE + name_size;
        }
        /* Pass 2: the buffers. */
        size_t body = meta;
        meta = pos + SEG_HEADER_SIZE;
        for (uint32_t i = 0; i < count; i++) {
            const uint8_t *m = data + meta;
            uint64_t grid_size = le_u64(m), file_size = le_u64(m + 8);
            uint32_t type = le_u32(m + 32);
            meta += SEG_META_SIZE + le_u32(m + 136);
            if (file_size != grid_size)
                return xs_error_set(err, XS_EBAD_FILE, NULL,
                                    "%s: corrupt NanoVDB metadata (grid size %llu, stored %llu)",
                                    name, (unsigned long long)grid_size,
                                    (unsigned long long)file_size);
            if (grid_size > len - body)
                return xs_error_set(err, XS_EBAD_FILE, NULL,
                                    "%s: truncated NanoVDB grid (%llu bytes claimed, %zu present)",
                                    name, (unsigned long long)grid_size, len - body);
            if (first_type == UINT32_MAX)
                first_type = type;
            if (type == FLOAT_TYPE) {
                *off = body;
                *glen = (size_t)grid_size;
                return 0;
            }
            body += (size_t)grid_size;
        }
        pos = body;
    }
    return xs_error_set(err, XS_EBAD_FILE, NULL,
                        "%s: no float grid in the NanoVDB file (its first grid is %s)", name,
                        grid_type_name(first_type));
}

/* ---------------------------------------------------------------------------------------- */
/* Validation walk                                                                           */

static int corrupt(walk_t *w, const char *what)
{
    return xs_error_set(w->err, XS_EBAD_FILE, NULL, "%s: corrupt NanoVDB grid (%s)", w->name, what);
}

/* Index of the node a child offset points at, or -1 if it is not exactly a node of the level
 * whose nodes start at `first`. */
static int64_t node_index(uint64_t parent, int64_t child_off, uint64_t first, uint32_t node_size,
                          uint32_t count)
{
    uint64_t a = parent + (uint64_t)child_off; /* wraps harmlessly for garbage */
    if (a < first)
        return -1;
    uint64_t d = a - first;
    if (d % node_size != 0 || d / node_size >= count)
        return -1;
    return (int64_t)(d / node_size);
}

static void note_positive(xs_grid_t *g, const int64_t o[3], int64_t dim)
{
    for (int a = 0; a < 3; a++) {
        if (!g->has_positive || o[a] < g->pos_lo[a])
            g->pos_lo[a] = o[a];
        if (!g->has_positive || o[a] + dim - 1 > g->pos_hi[a])
            g->pos_hi[a] = o[a] + dim - 1;
    }
    g->has_positive = true;
}

static int walk_leaf(walk_t *w, uint32_t idx, const int64_t o[3])
{
    xs_grid_t *g = w->g;
    uint64_t base = g->leaf_first + (uint64_t)idx * LEAF_SIZE + LEAF_OFF_VALUES;
    float m = 0;
    for (uint32_t n = 0; n < 512; n++) {
        float v = rd_f32(g, base + 4u * n);
        if (!isfinite(v))
            return corrupt(w, "non-finite voxel value");
        if (v > 0) {
            int64_t c[3] = {o[0] + (n >> 6), o[1] + ((n >> 3) & 7), o[2] + (n & 7)};
            note_positive(g, c, 1);
            m = fmaxf(m, v);
        }
    }
    g->leaf_max[idx] = m;
    return 0;
}

static int walk_lower(walk_t *w, uint32_t idx, const int64_t o[3])
{
    xs_grid_t *g = w->g;
    uint64_t node = g->lower_first + (uint64_t)idx * LOWER_SIZE;
    float m = 0;
    uint32_t mask = 0;
    for (uint32_t n = 0; n < 4096; n++) {
        if ((n & 31) == 0)
            mask = rd_u32(g, node + LOWER_OFF_CHILD_MASK + 4u * (n >> 5));
        uint64_t entry = node + LOWER_OFF_TABLE + 8u * n;
        int64_t c[3] = {o[0] + 8 * (int64_t)(n >> 8), o[1] + 8 * (int64_t)((n >> 4) & 15),
                        o[2] + 8 * (int64_t)(n & 15)};
        if (mask >> (n & 31) & 1) {
            int64_t leaf =
                node_index(node, (int64_t)rd_u64(g, entry), g->leaf_first, LEAF_SIZE, g->n_leaf);
            if (leaf < 0)
                return corrupt(w, "bad leaf offset");
            if (g->leaf_max[leaf] >= 0)
                return corrupt(w, "leaf node with two parents");
            int rc = walk_leaf(w, (uint32_t)leaf, c);
            if (rc < 0)
                return rc;
            m = fmaxf(m, g->leaf_max[leaf]);
        } else {
            float v = rd_f32(g, entry);
            if (!isfinite(v))
                return corrupt(w, "non-finite tile value");
            if (v > 0) {
                note_positive(g, c, 8);
                m = fmaxf(m, v);
            }
        }
    }
    g->lower_max[idx] = m;
    return 0;
}

static int walk_upper(walk_t *w, uint32_t idx, const int64_t o[3])
{
    xs_grid_t *g = w->g;
    uint64_t node = g->upper_first + (uint64_t)idx * UPPER_SIZE;
    float m = 0;
    uint32_t mask = 0;
    for (uint32_t n = 0; n < 32768; n++) {
        if ((n & 31) == 0)
            mask = rd_u32(g, node + UPPER_OFF_CHILD_MASK + 4u * (n >> 5));
        uint64_t entry = node + UPPER_OFF_TABLE + 8u * n;
        int64_t c[3] = {o[0] + 128 * (int64_t)(n >> 10), o[1] + 128 * (int64_t)((n >> 5) & 31),
                        o[2] + 128 * (int64_t)(n & 31)};
        if (mask >> (n & 31) & 1) {
            int64_t lower =
                node_index(node, (int64_t)rd_u64(g, entry), g->lower_first, LOWER_SIZE, g->n_lower);
            if (lower < 0)
                return corrupt(w, "bad lower node offset");
            if (g->lower_max[lower] >= 0)
                return corrupt(w, "lower node with two parents");
            int rc = walk_lower(w, (uint32_t)lower, c);
            if (rc < 0)
                return rc;
            m = fmaxf(m, g->lower_max[lower]);
        } else {
            float v = rd_f32(g, entry);
            if (!isfinite(v))
                return corrupt(w, "non-finite tile value");
            if (v > 0) {
                note_positive(g, c, 128);
                m = fmaxf(m, v);
            }
        }
    }
    g->upper_max[idx] = m;
    return 0;
}

/* Checks that `count` nodes of `size` bytes starting at tree-relative `off` fit the buffer. */
static bool level_fits(const xs_grid_t *g, uint64_t tree, uint64_t off, uint32_t count,
                       uint32_t size, uint64_t *first)
{
    *first = tree + off;
    if (count == 0)
        return true;
    if (off > g->size || tree + off > g->size || (tree + off) % 8 != 0)
        return false;
    return (uint64_t)count <= (g->size - *first) / size;
}

static float *new_max_table(uint32_t n)
{
    float *t = malloc((n ? n : 1) * sizeof *t);
    if (t)
        for (uint32_t i = 0; i < n; i++)
            t[i] = -1.0f;
    return t;
}

/* 3x3 inverse by cofactors; false if singular or not finite. */
static bool invert3(const double m[9], double inv[9])
{
    double c0 = m[4] * m[8] - m[5] * m[7];
    double c1 = m[5] * m[6] - m[3] * m[8];
    double c2 = m[3] * m[7] - m[4] * m[6];
    double det = m[0] * c0 + m[1] * c1 + m[2] * c2;
    if (!(fabs(det) > 0) || !isfinite(det))
        return false;
    double r = 1.0 / det;
    inv[0] = c0 * r;
    inv[1] = (m[2] * m[7] - m[1] * m[8]) * r;
    inv[2] = (m[1] * m[5] - m[2] * m[4]) * r;
    inv[3] = c1 * r;
    inv[4] = (m[0] * m[8] - m[2] * m[6]) * r;
    inv[5] = (m[2] * m[3] - m[0] * m[5]) * r;
    inv[6] = c2 * r;
    inv[7] = (m[1] * m[6] - m[0] * m[7]) * r;
    inv[8] = (m[0] * m[4] - m[1] * m[3]) * r;
    for (int i = 0; i < 9; i++)
        if (!isfinite(inv[i]))
            return false;
    return true;
}

xs_vec3_t xs_grid_index_to_world(const xs_grid_t *g, double x, double y, double z)
{
    const double *m = g->mat;
    return (xs_vec3_t){m[0] * x + m[1] * y + m[2] * z + g->vec[0],
                       m[3] * x + m[4] * y + m[5] * z + g->vec[1],
                       m[6] * x + m[7] * y + m[8] * z + g->vec[2]};
}

static void fill_info(xs_grid_t *g)
{
    xs_grid_info_t *in = &g->info;
    /* The short name field is 256 bytes inside the (already size-checked) grid header. */
    memcpy(in->name, (const char *)g->words + PNANOVDB_GRID_OFF_GRID_NAME, sizeof in->name - 1);
    in->name[sizeof in->name - 1] = '\0';
    in->background = g->background;
    in->max_value = g->max_value;
    in->active_voxels = rd_u64(g, PNANOVDB_GRID_SIZE + PNANOVDB_TREE_OFF_VOXEL_COUNT);
    in->voxel_size = (xs_vec3_t){rd_f64(g, PNANOVDB_GRID_OFF_VOXEL_SIZE),
                                 rd_f64(g, PNANOVDB_GRID_OFF_VOXEL_SIZE + 8),
                                 rd_f64(g, PNANOVDB_GRID_OFF_VOXEL_SIZE + 16)};
    in->world_lo = (xs_vec3_t){rd_f64(g, PNANOVDB_GRID_OFF_WORLD_BBOX),
                               rd_f64(g, PNANOVDB_GRID_OFF_WORLD_BBOX + 8),
                               rd_f64(g, PNANOVDB_GRID_OFF_WORLD_BBOX + 16)};
    in->world_hi = (xs_vec3_t){rd_f64(g, PNANOVDB_GRID_OFF_WORLD_BBOX + 24),
                               rd_f64(g, PNANOVDB_GRID_OFF_WORLD_BBOX + 32),
                               rd_f64(g, PNANOVDB_GRID_OFF_WORLD_BBOX + 40)};
    uint64_t root = g->root.address.byte_offset;
    for (int a = 0; a < 3; a++) {
        in->root_lo[a] = (int32_t)rd_u32(g, root + PNANOVDB_ROOT_OFF_BBOX_MIN + 4u * a);
        in->root_hi[a] = (int32_t)rd_u32(g, root + PNANOVDB_ROOT_OFF_BBOX_MAX + 4u * a);
    }
    in->has_positive = g->has_positive;
    for (int a = 0; a < 3; a++) {
        in->index_lo[a] = g->has_positive ? (int32_t)g->pos_lo[a] : 0;
        in->index_hi[a] = g->has_positive ? (int32_t)g->pos_hi[a] : -1;
    }
}

/*
 * Validates the grid at the start of `words` (owned: freed on failure) and builds the grid.
 */
static int grid_build(uint32_t *words, size_t len, const char *name, xs_grid_t **out,
                      xs_error_t *err)
{
    xs_grid_t *g = calloc(1, sizeof *g);
    if (!g) {
        free(words);
        return xs_error_set(err, XS_ENOMEM, NULL, "%s: out of memory", name);
    }
    g->words = words;
    g->size = len;
    g->buf = pnanovdb_make_buf(words, len / 4);
    walk_t w = {g, name, err};
    int rc;

    if (len < PNANOVDB_GRID_SIZE + PNANOVDB_TREE_SIZE) {
        rc = corrupt(&w, "shorter than its header");
        goto fail;
    }
    if (rd_u64(g, PNANOVDB_GRID_OFF_MAGIC) != PNANOVDB_MAGIC_NUMBER) {
        rc = corrupt(&w, "bad grid magic number");
        goto fail;
    }
    uint32_t version = rd_u32(g, PNANOVDB_GRID_OFF_VERSION);
    if (pnanovdb_version_get_major(version) != PNANOVDB_MAJOR_VERSION_NUMBER) {
        rc = corrupt(&w, "unsupported grid version");
        goto fail;
    }
    uint32_t type = rd_u32(g, PNANOVDB_GRID_OFF_GRID_TYPE);
    if (type != FLOAT_TYPE) {
        rc = xs_error_set(err, XS_EBAD_FILE, NULL, "%s: NanoVDB grid of type %s, need float", name,
                          grid_type_name(type));
        goto fail;
    }
    uint64_t claimed = rd_u64(g, PNANOVDB_GRID_OFF_GRID_SIZE);
    if (claimed > len || claimed < PNANOVDB_GRID_SIZE + PNANOVDB_TREE_SIZE) {
        rc = corrupt(&w, "grid size does not match the file");
        goto fail;
    }
    g->size = claimed;
    g->buf = pnanovdb_make_buf(words, claimed / 4);

    /* The index-to-world map, in double precision. */
    for (int i = 0; i < 9; i++)
        g->mat[i] = rd_f64(g, PNANOVDB_GRID_OFF_MAP + PNANOVDB_MAP_OFF_MATD + 8u * i);
    for (int i = 0; i < 3; i++)
        g->vec[i] = rd_f64(g, PNANOVDB_GRID_OFF_MAP + PNANOVDB_MAP_OFF_VECD + 8u * i);
    bool finite_map = true;
    for (int i = 0; i < 9; i++)
        finite_map = finite_map && isfinite(g->mat[i]);
    for (int i = 0; i < 3; i++)
        finite_map = finite_map && isfinite(g->vec[i]);
    if (!finite_map || !invert3(g->mat, g->inv)) {
        rc = corrupt(&w, "singular or non-finite index-to-world map");
        goto fail;
    }

    /* Tree: node arrays of each level must fit. */
    uint64_t tree = PNANOVDB_GRID_SIZE;
    uint64_t off_leaf = rd_u64(g, tree + PNANOVDB_TREE_OFF_NODE_OFFSET_LEAF);
    uint64_t off_lower = rd_u64(g, tree + PNANOVDB_TREE_OFF_NODE_OFFSET_LOWER);
    uint64_t off_upper = rd_u64(g, tree + PNANOVDB_TREE_OFF_NODE_OFFSET_UPPER);
    uint64_t off_root = rd_u64(g, tree + PNANOVDB_TREE_OFF_NODE_OFFSET_ROOT);
    g->n_leaf = rd_u32(g, tree + PNANOVDB_TREE_OFF_NODE_COUNT_LEAF);
    g->n_lower = rd_u32(g, tree + PNANOVDB_TREE_OFF_NODE_COUNT_LOWER);
    g->n_upper = rd_u32(g, tree + PNANOVDB_TREE_OFF_NODE_COUNT_UPPER);
    if (!level_fits(g, tree, off_leaf, g->n_leaf, LEAF_SIZE, &g->leaf_first) ||
        !level_fits(g, tree, off_lower, g->n_lower, LOWER_SIZE, &g->lower_first) ||
        !level_fits(g, tree, off_upper, g->n_upper, UPPER_SIZE, &g->upper_first)) {
        rc = corrupt(&w, "node arrays outside the grid");
        goto fail;
    }
    uint64_t root;
    if (!level_fits(g, tree, off_root, 1, ROOT_SIZE, &root)) {
        rc = corrupt(&w, "root outside the grid");
        goto fail;
    }
    g->root.address = addr_of(root);
    g->n_tiles = rd_u32(g, root + PNANOVDB_ROOT_OFF_TABLE_SIZE);
    if ((uint64_t)g->n_tiles > (g->size - root - ROOT_SIZE) / TILE_SIZE) {
        rc = corrupt(&w, "root tile table outside the grid");
        goto fail;
    }
    if (g->n_tiles > MAX_ROOT_TILES) {
        rc = corrupt(&w, "too many root tiles");
        goto fail;
    }
    float bg = rd_f32(g, root + ROOT_OFF_BACKGROUND);
    if (!isfinite(bg)) {
        rc = corrupt(&w, "non-finite background");
        goto fail;
    }
    g->background = clamp0(bg);

    g->upper_max = new_max_table(g->n_upper);
    g->lower_max = new_max_table(g->n_lower);
    g->leaf_max = new_max_table(g->n_leaf);
    g->tiles = malloc((g->n_tiles ? g->n_tiles : 1) * sizeof *g->tiles);
    if (!g->upper_max || !g->lower_max || !g->leaf_max || !g->tiles) {
        rc = xs_error_set(err, XS_ENOMEM, NULL, "%s: out of memory", name);
        goto fail;
    }

    float m = g->background;
    for (uint32_t t = 0; t < g->n_tiles; t++) {
        uint64_t tile = root + ROOT_SIZE + (uint64_t)t * TILE_SIZE;
        uint64_t key = rd_u64(g, tile + TILE_OFF_KEY);
        /* 20 significant bits per axis (coordinate >> 12) in 21-bit fields: z, y, x. */
        uint64_t kz = key & 0x1fffff, ky = key >> 21 & 0x1fffff, kx = key >> 42;
        if (kx >> 20 || ky >> 20 || kz >> 20) {
            rc = corrupt(&w, "bad root tile key");
            goto fail;
        }
        root_tile_t *rt = &g->tiles[t];
        rt->origin[0] = (int32_t)(uint32_t)(kx << 12);
        rt->origin[1] = (int32_t)(uint32_t)(ky << 12);
        rt->origin[2] = (int32_t)(uint32_t)(kz << 12);
        int64_t o[3] = {rt->origin[0], rt->origin[1], rt->origin[2]};
        int64_t child = (int64_t)rd_u64(g, tile + TILE_OFF_CHILD);
        if (child == 0) {
            float v = rd_f32(g, tile + TILE_OFF_VALUE);
            if (!isfinite(v)) {
                rc = corrupt(&w, "non-finite root tile value");
                goto fail;
            }
            rt->upper = -1;
            rt->value = clamp0(v);
            if (v > 0)
                note_positive(g, o, 4096);
            m = fmaxf(m, rt->value);
            continue;
        }
        int64_t upper = node_index(root, child, g->upper_first, UPPER_SIZE, g->n_upper);
        if (upper < 0) {
            rc = corrupt(&w, "bad upper node offset");
            goto fail;
        }
        if (g->upper_max[upper] >= 0) {
            rc = corrupt(&w, "upper node with two parents");
            goto fail;
        }
        rc = walk_upper(&w, (uint32_t)upper, o);
        if (rc < 0)
            goto fail;
        rt->upper = (int32_t)upper;
        rt->value = 0;
        m = fmaxf(m, g->upper_max[upper]);
    }
    g->max_value = m;
    fill_info(g);
    *out = g;
    return 0;

fail:
    xs_grid_free(g);
    return rc;
}

/* ---------------------------------------------------------------------------------------- */
/* Loading                                                                                   */

int xs_grid_parse(const void *data, size_t len, const char *name, xs_grid_t **out, xs_error_t *err)
{
    *out = NULL;
    if (!name)
        name = "(grid)";
    if (len > XS_GRID_MAX_FILE_BYTES)
        return xs_error_set(err, XS_ETOO_LARGE, NULL, "%s: larger than %zu bytes", name,
                            XS_GRID_MAX_FILE_BYTES);
    size_t off, glen;
    int rc = locate_grid(data, len, name, &off, &glen, err);
    if (rc < 0)
        return rc;
    uint32_t *words = malloc(glen ? glen : 1);
    if (!words)
        return xs_error_set(err, XS_ENOMEM, NULL, "%s: out of memory", name);
    memcpy(words, (const uint8_t *)data + off, glen);
    return grid_build(words, glen, name, out, err);
}

int xs_grid_load(const char *path, xs_grid_t **out, xs_error_t *err)
{
    *out = NULL;
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        int e = errno;
        return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: cannot open: %s", path, strerror(e));
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        close(fd);
        return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: not a regular file", path);
    }
    if ((uint64_t)st.st_size > XS_GRID_MAX_FILE_BYTES) {
        close(fd);
        return xs_error_set(err, XS_ETOO_LARGE, NULL,
                            "%s: NanoVDB file of %lld bytes, the limit is %zu", path,
                            (long long)st.st_size, XS_GRID_MAX_FILE_BYTES);
    }
    size_t len = (size_t)st.st_size;
    uint8_t *data = malloc(len ? len : 1);
    if (!data) {
        close(fd);
        return xs_error_set(err, XS_ENOMEM, NULL, "%s: out of memory", path);
    }
    size_t got = 0;
    int read_errno = 0;
    while (got < len) {
        ssize_t r = read(fd, data + got, len - got);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0)
            read_errno = errno;
        if (r <= 0)
            break;
        got += (size_t)r;
    }
    close(fd);
    if (got != len) {
        free(data);
        return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: read failed: %s", path,
                            read_errno ? strerror(read_errno) : "file shrank while reading");
    }

    size_t off, glen;
    int rc = locate_grid(data, len, path, &off, &glen, err);
    if (rc < 0) {
        free(data);
        return rc;
    }
    /* Move the grid to the start of the (malloc-aligned) buffer: PNanoVDB reads whole words. */
    memmove(data, data + off, glen);
    if (glen < len / 2) {
        uint8_t *shrunk = realloc(data, glen ? glen : 1);
        if (shrunk)
            data = shrunk;
    }
    return grid_build((uint32_t *)(void *)data, glen, path, out, err);
}

void xs_grid_free(xs_grid_t *g)
{
    if (!g)
        return;
    free(g->tiles);
    free(g->leaf_max);
    free(g->lower_max);
    free(g->upper_max);
    free(g->words);
    free(g);
}

void xs_grid_get_info(const xs_grid_t *g, xs_grid_info_t *info)
{
    *info = g->info;
}

/* ---------------------------------------------------------------------------------------- */
/* Lookup                                                                                    */

static inline int32_t floor_i32(double x)
{
    int32_t i = (int32_t)x;
    return i - (int32_t)(x < (double)i);
}

static inline double lerp(double a, double b, double w)
{
    return a + w * (b - a);
}

static inline double voxel(const xs_grid_t *g, pnanovdb_readaccessor_t *acc, int32_t i, int32_t j,
                           int32_t k)
{
    pnanovdb_coord_t c = {i, j, k};
    pnanovdb_address_t a = pnanovdb_readaccessor_get_value_address(FLOAT_TYPE, g->buf, acc, &c);
    return clamp0(pnanovdb_read_float(g->buf, a));
}

double xs_grid_eval(const xs_grid_t *g, xs_vec3_t p)
{
    double dx = p.x - g->vec[0], dy = p.y - g->vec[1], dz = p.z - g->vec[2];
    const double *m = g->inv;
    double x = m[0] * dx + m[1] * dy + m[2] * dz;
    double y = m[3] * dx + m[4] * dy + m[5] * dz;
    double z = m[6] * dx + m[7] * dy + m[8] * dz;
    if (!(fabs(x) < GRID_INDEX_LIMIT && fabs(y) < GRID_INDEX_LIMIT && fabs(z) < GRID_INDEX_LIMIT))
        return g->background;
    int32_t i = floor_i32(x), j = floor_i32(y), k = floor_i32(z);
    double u = x - (double)i, v = y - (double)j, w = z - (double)k;

    pnanovdb_readaccessor_t acc;
    pnanovdb_readaccessor_init(&acc, g->root);
    pnanovdb_coord_t c = {i, j, k};
    pnanovdb_uint32_t level;
    pnanovdb_address_t a =
        pnanovdb_readaccessor_get_value_address_and_level(FLOAT_TYPE, g->buf, &acc, &c, &level);
    double v000, v001, v010, v011, v100, v101, v110, v111;
    if (level == 0 && (i & 7) != 7 && (j & 7) != 7 && (k & 7) != 7) {
        /* All 8 corners in one leaf: values are laid out x-major, z fastest. */
        pnanovdb_buf_t b = g->buf;
        v000 = clamp0(pnanovdb_read_float(b, a));
        v001 = clamp0(pnanovdb_read_float(b, pnanovdb_address_offset(a, 4)));
        v010 = clamp0(pnanovdb_read_float(b, pnanovdb_address_offset(a, 32)));
        v011 = clamp0(pnanovdb_read_float(b, pnanovdb_address_offset(a, 36)));
        v100 = clamp0(pnanovdb_read_float(b, pnanovdb_address_offset(a, 256)));
        v101 = clamp0(pnanovdb_read_float(b, pnanovdb_address_offset(a, 260)));
        v110 = clamp0(pnanovdb_read_float(b, pnanovdb_address_offset(a, 288)));
        v111 = clamp0(pnanovdb_read_float(b, pnanovdb_address_offset(a, 292)));
    } else {
        v000 = clamp0(pnanovdb_read_float(g->buf, a));
        v001 = voxel(g, &acc, i, j, k + 1);
        v010 = voxel(g, &acc, i, j + 1, k);
        v011 = voxel(g, &acc, i, j + 1, k + 1);
        v100 = voxel(g, &acc, i + 1, j, k);
        v101 = voxel(g, &acc, i + 1, j, k + 1);
        v110 = voxel(g, &acc, i + 1, j + 1, k);
        v111 = voxel(g, &acc, i + 1, j + 1, k + 1);
    }
    double c00 = lerp(v000, v001, w), c01 = lerp(v010, v011, w);
    double c10 = lerp(v100, v101, w), c11 = lerp(v110, v111, w);
    double r = lerp(lerp(c00, c01, v), lerp(c10, c11, v), u);
    return r > 0 ? r : 0;
}

/* ---------------------------------------------------------------------------------------- */
/* Box bounds                                                                                */

/* Max over the voxels of an inclusive index range [a, b], walking the tree top-down and using a
 * node's precomputed max wherever the range covers the whole node. */
typedef struct range {
    int64_t a[3], b[3];
} range_t;

static inline bool range_covers(const range_t *r, const int64_t o[3], int64_t dim)
{
    for (int k = 0; k < 3; k++)
        if (r->a[k] > o[k] || r->b[k] < o[k] + dim - 1)
            return false;
    return true;
}

static inline bool range_misses(const range_t *r, const int64_t o[3], int64_t dim)
{
    for (int k = 0; k < 3; k++)
        if (r->b[k] < o[k] || r->a[k] > o[k] + dim - 1)
            return true;
    return false;
}

/* Child slots [lo[k], hi[k]] of a node with 2^log2_child-voxel children that the range touches. */
static inline void child_span(const range_t *r, const int64_t o[3], int64_t dim, int log2_child,
                              int64_t lo[3], int64_t hi[3])
{
    for (int k = 0; k < 3; k++) {
        int64_t a = r->a[k] - o[k], b = r->b[k] - o[k];
        lo[k] = (a < 0 ? 0 : a) >> log2_child;
        hi[k] = (b > dim - 1 ? dim - 1 : b) >> log2_child;
    }
}

static float query_leaf(const xs_grid_t *g, uint32_t idx, const int64_t o[3], const range_t *r)
{
    if (range_covers(r, o, 8))
        return g->leaf_max[idx];
    int64_t lo[3], hi[3];
    child_span(r, o, 8, 0, lo, hi);
    /* The leaf was checked to lie inside the buffer when the grid was loaded, so its 512
     * values can be read directly. */
    const uint8_t *vals =
        (const uint8_t *)g->words + g->leaf_first + (uint64_t)idx * LEAF_SIZE + LEAF_OFF_VALUES;
    float m = 0;
    for (int64_t x = lo[0]; x <= hi[0]; x++)
        for (int64_t y = lo[1]; y <= hi[1]; y++)
            for (int64_t z = lo[2]; z <= hi[2]; z++) {
                float v;
                memcpy(&v, vals + 4 * (x << 6 | y << 3 | z), sizeof v);
                m = v > m ? v : m;
            }
    return m;
}

static float query_lower(const xs_grid_t *g, uint32_t idx, const int64_t o[3], const range_t *r)
{
    if (range_covers(r, o, 128))
        return g->lower_max[idx];
    uint64_t node = g->lower_first + (uint64_t)idx * LOWER_SIZE;
    int64_t lo[3], hi[3];
    child_span(r, o, 128, 3, lo, hi);
    float m = 0;
    for (int64_t x = lo[0]; x <= hi[0]; x++)
        for (int64_t y = lo[1]; y <= hi[1]; y++)
            for (int64_t z = lo[2]; z <= hi[2]; z++) {
                uint32_t n = (uint32_t)(x << 8 | y << 4 | z);
                uint64_t entry = node + LOWER_OFF_TABLE + 8u * n;
                if (rd_u32(g, node + LOWER_OFF_CHILD_MASK + 4u * (n >> 5)) >> (n & 31) & 1) {
                    int64_t leaf = node_index(node, (int64_t)rd_u64(g, entry), g->leaf_first,
                                              LEAF_SIZE, g->n_leaf);
                    int64_t c[3] = {o[0] + 8 * x, o[1] + 8 * y, o[2] + 8 * z};
                    m = maxf(m, query_leaf(g, (uint32_t)leaf, c, r));
                } else {
                    m = maxf(m, rd_f32(g, entry));
                }
            }
    return m;
}

static float query_upper(const xs_grid_t *g, uint32_t idx, const int64_t o[3], const range_t *r)
{
    if (range_covers(r, o, 4096))
        return g->upper_max[idx];
    uint64_t node = g->upper_first + (uint64_t)idx * UPPER_SIZE;
    int64_t lo[3], hi[3];
    child_span(r, o, 4096, 7, lo, hi);
    float m = 0;
    for (int64_t x = lo[0]; x <= hi[0]; x++)
        for (int64_t y = lo[1]; y <= hi[1]; y++)
            for (int64_t z = lo[2]; z <= hi[2]; z++) {
                uint32_t n = (uint32_t)(x << 10 | y << 5 | z);
                uint64_t entry = node + UPPER_OFF_TABLE + 8u * n;
                if (rd_u32(g, node + UPPER_OFF_CHILD_MASK + 4u * (n >> 5)) >> (n & 31) & 1) {
                    int64_t lower = node_index(node, (int64_t)rd_u64(g, entry), g->lower_first,
                                               LOWER_SIZE, g->n_lower);
                    int64_t c[3] = {o[0] + 128 * x, o[1] + 128 * y, o[2] + 128 * z};
                    m = maxf(m, query_lower(g, (uint32_t)lower, c, r));
                } else {
                    m = maxf(m, rd_f32(g, entry));
                }
            }
    return m;
}

static float query_range(const xs_grid_t *g, const range_t *r)
{
    float m = g->background;
    for (uint32_t t = 0; t < g->n_tiles; t++) {
        const root_tile_t *rt = &g->tiles[t];
        int64_t o[3] = {rt->origin[0], rt->origin[1], rt->origin[2]};
        if (range_misses(r, o, 4096))
            continue;
        if (rt->upper < 0)
            m = maxf(m, rt->value);
        else
            m = maxf(m, query_upper(g, (uint32_t)rt->upper, o, r));
    }
    return m;
}

double xs_grid_max_in_box(const xs_grid_t *g, xs_vec3_t lo, xs_vec3_t hi)
{
    if (!(isfinite(lo.x) && isfinite(lo.y) && isfinite(lo.z) && isfinite(hi.x) && isfinite(hi.y) &&
          isfinite(hi.z)))
        return g->max_value * GRID_BOUND_MARGIN; /* unbounded (or NaN) box: everything */
    /* Index-space AABB of the box's 8 corners (the map is affine, so this contains the box). */
    double amin[3] = {INFINITY, INFINITY, INFINITY}, amax[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int c = 0; c < 8; c++) {
        double px = (c & 1) ? hi.x : lo.x, py = (c & 2) ? hi.y : lo.y, pz = (c & 4) ? hi.z : lo.z;
        double dx = px - g->vec[0], dy = py - g->vec[1], dz = pz - g->vec[2];
        for (int k = 0; k < 3; k++) {
            const double *m = g->inv + 3 * k;
            double x = m[0] * dx + m[1] * dy + m[2] * dz;
            amin[k] = x < amin[k] ? x : amin[k]; /* comparisons: fmin is a library call */
            amax[k] = x > amax[k] ? x : amax[k];
        }
    }
    /*
     * Rounding of the world-to-index map. Exactly, the index coordinate x_k(p) = sum_i m_ki *
     * (p_i - vec_i) is affine, so over the box it lies between its values at the corners. The
     * computed value (one subtraction, three products, two sums) is within 4u * sum_i |m_ki| *
     * |p_i - vec_i| of the exact one (u = 2^-53), at a point of the box as at a corner, so a
     * point's computed x_k lies in [amin - 2E, amax + 2E] with E = 4u * sum_i |m_ki| *
     * (max(|lo_i|, |hi_i|) + |vec_i|). slack below is 2E = 4 * DBL_EPSILON * sum, times 8 to
     * spare. (The old bound took a whole voxel on each side instead, which for majorant cells a
     * few voxels wide more than doubled the voxels it covered.)
     */
    const double extent[3] = {fmax(fabs(lo.x), fabs(hi.x)) + fabs(g->vec[0]),
                              fmax(fabs(lo.y), fabs(hi.y)) + fabs(g->vec[1]),
                              fmax(fabs(lo.z), fabs(hi.z)) + fabs(g->vec[2])};
    range_t r;
    for (int k = 0; k < 3; k++) {
        if (!isfinite(amin[k]) || !isfinite(amax[k]))
            return g->max_value * GRID_BOUND_MARGIN;
        const double *m = g->inv + 3 * k;
        double slack = 32 * DBL_EPSILON *
                       (fabs(m[0]) * extent[0] + fabs(m[1]) * extent[1] + fabs(m[2]) * extent[2]);
        /* Clamp far boxes into int64 range; beyond the int32 domain only the background and
         * the (unreachable) far tiles remain, and over-covering them is conservative. */
        double a = fmin(fmax(amin[k] - slack, -0x1p40), 0x1p40);
        double b = fmin(fmax(amax[k] + slack, -0x1p40), 0x1p40);
        /* A point at index coordinate x blends voxels floor(x) and floor(x) + 1: the voxels the
         * box overlaps and the interpolation support one voxel beyond on the upper side. */
        r.a[k] = (int64_t)floor(a);
        r.b[k] = (int64_t)floor(b) + 1;
    }
    return (double)query_range(g, &r) * GRID_BOUND_MARGIN;
}

bool xs_grid_support(const xs_grid_t *g, xs_vec3_t *lo, xs_vec3_t *hi)
{
    if (g->background > 0 || !g->has_positive)
        return false;
    /* Voxel i influences index coordinates (i - 1, i + 1); one voxel more for rounding. */
    double a[3], b[3];
    for (int k = 0; k < 3; k++) {
        a[k] = (double)g->pos_lo[k] - 2.0;
        b[k] = (double)g->pos_hi[k] + 2.0;
    }
    xs_vec3_t l = {INFINITY, INFINITY, INFINITY}, h = {-INFINITY, -INFINITY, -INFINITY};
    for (int c = 0; c < 8; c++) {
        xs_vec3_t p = xs_grid_index_to_world(g, (c & 1) ? b[0] : a[0], (c & 2) ? b[1] : a[1],
                                             (c & 4) ? b[2] : a[2]);
        l = (xs_vec3_t){fmin(l.x, p.x), fmin(l.y, p.y), fmin(l.z, p.z)};
        h = (xs_vec3_t){fmax(h.x, p.x), fmax(h.y, p.y), fmax(h.z, p.z)};
    }
    *lo = l;
    *hi = h;
    return true;
}
