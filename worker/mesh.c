/*
 * Triangle meshes for the worker: a PLY or OBJ file is imported once per process, before
 * rendering, through assimp's C API and flattened into one world-space vertex and index array
 * (worker/mesh.h). worker/geometry.c calls xs_mesh_load once per mesh shape.
 *
 * Assimp trusts the counts a file declares: its PLY reader allocates header-declared element
 * counts and data-declared list lengths before it reads a single value, so a 200-byte file can
 * ask for tens of gigabytes. Before assimp sees a PLY file, this module therefore walks it the
 * way assimp will (the header, then every element instance of the data, line by line for ascii
 * and byte by byte for binary) and refuses any declared size the remaining bytes cannot hold.
 * The invariant it keeps: assimp only ever allocates in proportion to the bytes of the file.
 * OBJ has no declared counts; it is capped at 2 GiB and its triangle count is estimated first.
 * Assimp reads the file through our own aiFileIO, which serves exactly that one file (a
 * stray `mtllib` cannot make it open anything else) and the exact bytes that were checked.
 *
 * Output invariants: every position is finite; normals are unit length or absent; triangles
 * are non-degenerate and wound consistently with the normals even under a mirroring transform.
 */
#include "worker/mesh.h"

#include <assert.h>
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include <assimp/cfileio.h>
#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "worker/vec.h"

#define MESH_OBJ_MAX_BYTES (UINT64_C(2) << 30) /* OBJ files above 2 GiB are refused */
#define MESH_WINDOW_BYTES (1u << 20)           /* read-ahead window of the pre-scan */
#define PLY_MAX_LINE (1u << 20)                /* longest ascii PLY line we let assimp read */
#define PLY_MAX_PROPS 1024                     /* properties per element */
#define PLY_MAX_ELEMS 5                        /* vertex, face, tristrips, edge, material */

/* ---------------------------------------------------------------------------------------- */
/* The source file: one descriptor shared by the pre-scan and by assimp's reads.            */

typedef struct mesh_src {
    const char *path;
    int fd;
    uint64_t size; /* bytes of the real file */
    bool pad;      /* serve one '\n' after the last byte (see mesh_src_set_pad) */
    int err;       /* errno of the first failed read, or 0 */
    bool shrunk;   /* the file got shorter while we were reading it */
    unsigned char *win;
    uint64_t win_base;
    size_t win_len;
} mesh_src_t;

static uint64_t src_vsize(const mesh_src_t *s)
{
    return s->size + (s->pad ? 1 : 0);
}

/* Reads up to n bytes of the served view at pos; returns how many were read. */
static size_t src_pread(mesh_src_t *s, void *buf, size_t n, uint64_t pos)
{
    unsigned char *out = buf;
    size_t got = 0;
    while (got < n && pos + got < s->size) {
        uint64_t left = s->size - (pos + got);
        size_t want = n - got < left ? n - got : (size_t)left;
        ssize_t r = pread(s->fd, out + got, want, (off_t)(pos + got));
        if (r < 0) {
            if (errno == EINTR)
                continue;
            if (!s->err)
                s->err = errno;
            return got;
        }
        if (r == 0) {
            s->shrunk = true;
            return got;
        }
        got += (size_t)r;
    }
    if (got < n && s->pad && pos + got == s->size)
        out[got++] = '\n';
    return got;
}

static int src_byte_slow(mesh_src_t *s, uint64_t pos)
{
    if (pos >= src_vsize(s))
        return -1;
    s->win_base = pos;
    s->win_len = src_pread(s, s->win, MESH_WINDOW_BYTES, pos);
    return s->win_len ? s->win[0] : -1;
}

/* The byte at pos of the served view, or -1 past its end or on a read error. */
static inline int src_byte(mesh_src_t *s, uint64_t pos)
{
    if (pos - s->win_base < s->win_len)
        return s->win[pos - s->win_base];
    return src_byte_slow(s, pos);
}

/* A text file whose last line has no line end makes assimp's IOStreamBuffer hand its parser
 * that line followed by stale bytes of an earlier, longer line. Serving one '\n' after such a
 * file removes the case; it changes nothing a parser would read as data. */
static void mesh_src_set_pad(mesh_src_t *s)
{
    s->pad = s->size > 0 && src_byte(s, s->size - 1) != '\n';
    s->win_len = 0;
}

/* The error for a failed read (errno) or a file that shrank under us, or 0. */
static int src_read_error(const mesh_src_t *s, const char *field, xs_error_t *err)
{
    if (s->err)
        return xs_error_set(err, XS_EBAD_FILE, field, "cannot read '%s': %s", s->path,
                            strerror(s->err));
    if (s->shrunk)
        return xs_error_set(err, XS_EBAD_FILE, field, "'%s' changed while it was being read",
                            s->path);
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
/* PLY pre-scan. It models assimp 5.2's PLY reader (PlyParser.cpp, IOStreamBuffer.h,         */
/* fast_atof.h) closely enough to see every count assimp will allocate from, and refuses     */
/* what it cannot model. It is a check, not a parser: values are skipped, never stored.      */

enum { PLY_ASCII, PLY_BIN_LE, PLY_BIN_BE };
enum { PLY_KIND_UINT, PLY_KIND_SINT, PLY_KIND_REAL };

typedef struct ply_type {
    const char *name;
    uint8_t size;
    uint8_t kind;
} ply_type_t;

static const ply_type_t ply_types[] = {
    {"char", 1, PLY_KIND_SINT},    {"int8", 1, PLY_KIND_SINT},    {"uchar", 1, PLY_KIND_UINT},
    {"uint8", 1, PLY_KIND_UINT},   {"short", 2, PLY_KIND_SINT},   {"int16", 2, PLY_KIND_SINT},
    {"ushort", 2, PLY_KIND_UINT},  {"uint16", 2, PLY_KIND_UINT},  {"int", 4, PLY_KIND_SINT},
    {"int32", 4, PLY_KIND_SINT},   {"uint", 4, PLY_KIND_UINT},    {"uint32", 4, PLY_KIND_UINT},
    {"float", 4, PLY_KIND_REAL},   {"float32", 4, PLY_KIND_REAL}, {"double", 8, PLY_KIND_REAL},
    {"float64", 8, PLY_KIND_REAL},
};

typedef struct ply_prop {
    const ply_type_t *type;       /* the value's type; the items' type for a list */
    const ply_type_t *count_type; /* the list length's type, NULL for a scalar */
    bool is_index;                /* the vertex index list of a face or tristrips element */
} ply_prop_t;

typedef struct ply_elem {
    char name[16];
    uint64_t count;
    size_t first_prop, n_props;
    bool has_list;
    uint64_t fixed_bytes; /* binary bytes per instance, list items not included */
} ply_elem_t;

typedef struct ply_scan {
    mesh_src_t *src;
    const char *field;
    xs_error_t *err;
    int format;
    uint64_t pos;     /* next byte of the line reader */
    uint64_t line_no; /* lines read so far, for messages */
    ply_elem_t elems[PLY_MAX_ELEMS];
    size_t n_elems;
    ply_prop_t *props;
    size_t n_props, cap_props;
    char *line; /* NUL-terminated copy of a header line */
    size_t line_cap;
    uint64_t tris; /* triangles the face lists will give after triangulation */
} ply_scan_t;

typedef struct ply_line {
    uint64_t start, end; /* [start, end) holds no line-end byte */
    bool terminated;
} ply_line_t;

#define PLY_FAIL(sc, code, ...) xs_error_set((sc)->err, (code), (sc)->field, __VA_ARGS__)

static bool ply_is_eol(int ch)
{
    return ch == '\r' || ch == '\n' || ch == '\0' || ch == '\f';
}
static bool ply_is_space(int ch)
{
    return ch == ' ' || ch == '\t';
}
static bool ply_is_digit(int ch)
{
    return ch >= '0' && ch <= '9';
}

/* The next line the way IOStreamBuffer::getNextLine cuts it: if the reader stands on a line
 * end, everything up to and including the next '\n' is skipped unseen; the line then runs to
 * the first line-end byte, and the reader moves one byte past that. Returns 1 with a line, 0
 * at the end of the file, or a negative code. */
static int ply_next_line(ply_scan_t *sc, ply_line_t *ln)
{
    mesh_src_t *s = sc->src;
    uint64_t end = src_vsize(s), p = sc->pos;
    if (p >= end)
        return 0;
    int ch = src_byte(s, p);
    if (ch >= 0 && ply_is_eol(ch)) {
        /* Assimp skips to the next '\n' without looking and without refilling its block, so
         * only a short run of line-end bytes is safe to skip. */
        int run = 0;
        while (ch != '\n') {
            if (ch < 0 || !ply_is_eol(ch) || ++run > 8)
                return PLY_FAIL(sc, XS_EBAD_FILE,
                                "'%s' line %" PRIu64
                                ": unsupported line ending (use \\n or \\r\\n)",
                                s->path, sc->line_no + 1);
            ch = src_byte(s, ++p);
        }
        if (++p >= end) {
            sc->pos = p;
            return 0;
        }
    }
    uint64_t start = p;
    while (p < end) {
        ch = src_byte(s, p);
        if (ch < 0)
            break;
        if (ply_is_eol(ch))
            break;
        if (++p - start > PLY_MAX_LINE)
            return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 " is longer than %u bytes",
                            s->path, sc->line_no + 1, PLY_MAX_LINE);
    }
    if (ch < 0 && p < end) {
        int rc = src_read_error(s, sc->field, sc->err);
        return rc ? rc : PLY_FAIL(sc, XS_EIO, "cannot read '%s'", s->path);
    }
    ln->start = start;
    ln->end = p;
    ln->terminated = p < end;
    sc->pos = p < end ? p + 1 : p;
    sc->line_no++;
    return 1;
}

/* Copies a line into sc->line as a C string (header lines only). */
static int ply_copy_line(ply_scan_t *sc, const ply_line_t *ln)
{
    size_t n = (size_t)(ln->end - ln->start);
    if (n + 1 > sc->line_cap) {
        char *p = realloc(sc->line, n + 1);
        if (!p)
            return PLY_FAIL(sc, XS_ENOMEM, "out of memory reading the header of '%s'",
                            sc->src->path);
        sc->line = p;
        sc->line_cap = n + 1;
    }
    if (src_pread(sc->src, sc->line, n, ln->start) != n) {
        int rc = src_read_error(sc->src, sc->field, sc->err);
        return rc ? rc : PLY_FAIL(sc, XS_EIO, "cannot read '%s'", sc->src->path);
    }
    sc->line[n] = '\0'; /* a NUL ends a line, so none is inside it */
    return 0;
}

/* Splits sc->line on spaces and tabs into at most max tokens; returns how many. */
static int ply_tokens(char *line, char **tok, int max)
{
    int n = 0;
    char *p = line;
    while (*p && n < max) {
        while (*p == ' ' || *p == '\t')
            p++;
        if (!*p)
            break;
        tok[n++] = p;
        while (*p && *p != ' ' && *p != '\t')
            p++;
        if (*p)
            *p++ = '\0';
    }
    return n;
}

static const ply_type_t *ply_find_type(const char *name)
{
    for (size_t i = 0; i < sizeof ply_types / sizeof ply_types[0]; i++)
        if (strcmp(ply_types[i].name, name) == 0)
            return &ply_types[i];
    return NULL;
}

static int ply_add_element(ply_scan_t *sc, char **tok, int n_tok)
{
    static const char *const known[] = {"vertex", "face", "tristrips", "edge", "material"};
    const char *path = sc->src->path;
    if (n_tok < 3)
        return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 ": element without a count", path,
                        sc->line_no);
    bool ok = false;
    for (size_t i = 0; i < sizeof known / sizeof known[0]; i++)
        ok |= strcmp(tok[1], known[i]) == 0;
    if (!ok)
        /* Assimp mis-reads the count of elements it does not know, so their data would be
         * read as something else; a mesh needs none of them. */
        return PLY_FAIL(sc, XS_EBAD_FILE,
                        "'%s' line %" PRIu64 ": unsupported PLY element '%.32s' (vertex, face, "
                        "tristrips, edge and material are read)",
                        path, sc->line_no, tok[1]);
    for (size_t i = 0; i < sc->n_elems; i++)
        if (strcmp(sc->elems[i].name, tok[1]) == 0)
            return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 ": element '%s' declared twice",
                            path, sc->line_no, tok[1]);
    uint64_t count = 0;
    for (const char *d = tok[2]; *d; d++) {
        if (!ply_is_digit(*d) || count > UINT32_MAX)
            return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 ": bad element count '%.32s'",
                            path, sc->line_no, tok[2]);
        count = count * 10 + (uint64_t)(*d - '0');
    }
    if (count > UINT32_MAX)
        return PLY_FAIL(sc, XS_ETOO_LARGE, "'%s' line %" PRIu64 ": element count %s is too large",
                        path, sc->line_no, tok[2]);
    assert(sc->n_elems < PLY_MAX_ELEMS);
    ply_elem_t *e = &sc->elems[sc->n_elems++];
    memset(e, 0, sizeof *e);
    snprintf(e->name, sizeof e->name, "%s", tok[1]);
    e->count = count;
    e->first_prop = sc->n_props;
    return 0;
}

static int ply_add_property(ply_scan_t *sc, char **tok, int n_tok)
{
    const char *path = sc->src->path;
    ply_elem_t *e = &sc->elems[sc->n_elems - 1];
    ply_prop_t prop = {0};
    const char *name;
    if (n_tok >= 2 && strcmp(tok[1], "list") == 0) {
        if (n_tok < 5)
            return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 ": incomplete list property",
                            path, sc->line_no);
        prop.count_type = ply_find_type(tok[2]);
        prop.type = ply_find_type(tok[3]);
        name = tok[4];
        if (!prop.count_type || !prop.type)
            return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 ": unknown PLY type '%.32s'",
                            path, sc->line_no, prop.count_type ? tok[3] : tok[2]);
        if (prop.count_type->kind == PLY_KIND_REAL)
            return PLY_FAIL(sc, XS_EBAD_FILE,
                            "'%s' line %" PRIu64 ": a list length must have an integer type", path,
                            sc->line_no);
        e->has_list = true;
        e->fixed_bytes += prop.count_type->size;
    } else {
        if (n_tok < 3)
            return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 ": incomplete property", path,
                            sc->line_no);
        prop.type = ply_find_type(tok[1]);
        name = tok[2];
        if (!prop.type)
            return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 ": unknown PLY type '%.32s'",
                            path, sc->line_no, tok[1]);
        e->fixed_bytes += prop.type->size;
    }
    prop.is_index = prop.count_type &&
                    (strcmp(e->name, "face") == 0 || strcmp(e->name, "tristrips") == 0) &&
                    (strcmp(name, "vertex_indices") == 0 || strcmp(name, "vertex_index") == 0);
    if (e->n_props >= PLY_MAX_PROPS)
        return PLY_FAIL(sc, XS_ETOO_LARGE, "'%s': element '%s' has more than %d properties", path,
                        e->name, PLY_MAX_PROPS);
    if (sc->n_props == sc->cap_props) {
        size_t cap = sc->cap_props ? 2 * sc->cap_props : 16;
        ply_prop_t *p = realloc(sc->props, cap * sizeof *p);
        if (!p)
            return PLY_FAIL(sc, XS_ENOMEM, "out of memory reading the header of '%s'", path);
        sc->props = p;
        sc->cap_props = cap;
    }
    sc->props[sc->n_props++] = prop;
    e->n_props++;
    return 0;
}

/* Reads the header up to and including the end_header line; sc->pos is then where assimp
 * starts reading element data. */
static int ply_parse_header(ply_scan_t *sc)
{
    const char *path = sc->src->path;
    ply_line_t ln;
    char *tok[6];
    char magic[3];
    if (src_pread(sc->src, magic, 3, 0) != 3 || strncasecmp(magic, "ply", 3) != 0)
        return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' is not a PLY file (no 'ply' magic)", path);
    int rc = ply_next_line(sc, &ln);
    if (rc <= 0)
        return rc < 0 ? rc : PLY_FAIL(sc, XS_EBAD_FILE, "'%s': PLY header ends early", path);

    if ((rc = ply_next_line(sc, &ln)) <= 0 || (rc = ply_copy_line(sc, &ln)) < 0)
        return rc < 0 ? rc : PLY_FAIL(sc, XS_EBAD_FILE, "'%s': PLY header ends early", path);
    int n = ply_tokens(sc->line, tok, 3);
    if (n < 2 || strcmp(tok[0], "format") != 0)
        return PLY_FAIL(sc, XS_EBAD_FILE, "'%s': the second line of a PLY file must be 'format'",
                        path);
    if (strcmp(tok[1], "ascii") == 0)
        sc->format = PLY_ASCII;
    else if (strcmp(tok[1], "binary_little_endian") == 0)
        sc->format = PLY_BIN_LE;
    else if (strcmp(tok[1], "binary_big_endian") == 0)
        sc->format = PLY_BIN_BE;
    else
        return PLY_FAIL(sc, XS_EBAD_FILE, "'%s': unknown PLY format '%.32s'", path, tok[1]);

    /* Assimp attaches to an element only the property lines that follow it directly
     * (comments may come between); any other line ends the list, and it silently drops
     * property lines after that. Such lines are refused instead of being mis-laid-out. */
    bool attach = false;
    for (;;) {
        if ((rc = ply_next_line(sc, &ln)) < 0)
            return rc;
        if (rc == 0)
            return PLY_FAIL(sc, XS_EBAD_FILE, "'%s': PLY header has no end_header", path);
        if ((rc = ply_copy_line(sc, &ln)) < 0)
            return rc;
        n = ply_tokens(sc->line, tok, 6);
        if (n == 0) {
            attach = false;
        } else if (strcmp(tok[0], "comment") == 0) {
            /* keeps attach */
        } else if (strcmp(tok[0], "element") == 0) {
            if (sc->n_elems == PLY_MAX_ELEMS)
                return PLY_FAIL(sc, XS_EBAD_FILE, "'%s': too many PLY elements", path);
            if ((rc = ply_add_element(sc, tok, n)) < 0)
                return rc;
            attach = true;
        } else if (strcmp(tok[0], "property") == 0) {
            if (!attach)
                return PLY_FAIL(sc, XS_EBAD_FILE,
                                "'%s' line %" PRIu64 ": property outside an element", path,
                                sc->line_no);
            if ((rc = ply_add_property(sc, tok, n)) < 0)
                return rc;
        } else if (strcmp(tok[0], "end_header") == 0) {
            if (!ln.terminated)
                return PLY_FAIL(sc, XS_EBAD_FILE, "'%s': PLY file ends inside its header", path);
            return 0;
        } else {
            attach = false; /* obj_info and unknown lines */
        }
    }
}

/* Declared counts against the bytes that follow the header, before anything else. */
static int ply_check_counts(ply_scan_t *sc)
{
    const char *path = sc->src->path;
    uint64_t avail = src_vsize(sc->src) - sc->pos, need = 0;
    for (size_t i = 0; i < sc->n_elems; i++) {
        const ply_elem_t *e = &sc->elems[i];
        /* Smallest instance: its fixed binary size, or in ascii one character and one
         * separator per property (one line end for an element without properties). */
        uint64_t min = sc->format == PLY_ASCII ? (e->n_props ? 2 * e->n_props : 1)
                                               : (e->fixed_bytes ? e->fixed_bytes : 1);
        need += e->count * min; /* <= 2^32 * 2^13 per element: no overflow */
        uint64_t slack = sc->format == PLY_ASCII ? 1 : 0; /* last line end may be missing */
        if (need > avail + slack)
            return PLY_FAIL(sc, XS_ETOO_LARGE,
                            "'%s' declares %" PRIu64 " '%s' elements (at least %" PRIu64
                            " bytes with those before it) but only %" PRIu64
                            " bytes follow its header",
                            path, e->count, e->name, need, avail);
        if (strcmp(e->name, "vertex") == 0 && e->count > XS_MESH_MAX_TRIANGLES)
            return PLY_FAIL(sc, XS_ETOO_LARGE,
                            "'%s' declares %" PRIu64 " vertices, more than the limit of %u", path,
                            e->count, XS_MESH_MAX_TRIANGLES);
    }
    return 0;
}

static int ply_add_triangles(ply_scan_t *sc, uint32_t n_indices)
{
    if (n_indices >= 3)
        sc->tris += n_indices - 2;
    if (sc->tris > XS_MESH_MAX_TRIANGLES)
        return PLY_FAIL(sc, XS_ETOO_LARGE, "'%s' has more than %u triangles", sc->src->path,
                        XS_MESH_MAX_TRIANGLES);
    return 0;
}

/* Character at p of an ascii line; the line end reads as the '\n' assimp puts there. */
static inline int ply_ch(ply_scan_t *sc, const ply_line_t *ln, uint64_t p)
{
    return p < ln->end ? src_byte(sc->src, p) : '\n';
}

static uint64_t ply_skip_spaces(ply_scan_t *sc, const ply_line_t *ln, uint64_t p)
{
    while (p < ln->end && ply_is_space(ply_ch(sc, ln, p)))
        p++;
    return p;
}

/* strtoul10: decimal digits, wrapping modulo 2^32 like assimp's unsigned int. */
static uint64_t ply_scan_u32(ply_scan_t *sc, const ply_line_t *ln, uint64_t p, uint32_t *value)
{
    uint32_t v = 0;
    int ch;
    while (ply_is_digit(ch = ply_ch(sc, ln, p))) {
        v = v * 10u + (uint32_t)(ch - '0');
        p++;
    }
    *value = v;
    return p;
}

/* strtol10 followed by assimp's conversion to unsigned int (two's complement). */
static uint64_t ply_scan_s32(ply_scan_t *sc, const ply_line_t *ln, uint64_t p, uint32_t *value)
{
    int ch = ply_ch(sc, ln, p);
    bool neg = ch == '-';
    if (neg || ch == '+')
        p++;
    p = ply_scan_u32(sc, ln, p, value);
    if (neg)
        *value = 0u - *value;
    return p;
}

/* strtoul10_64 without a digit limit: returns false if it would throw (no digit); on
 * overflow (its own test, new < old) assimp leaves the position unchanged. */
static bool ply_scan_u64(ply_scan_t *sc, const ply_line_t *ln, uint64_t *pp)
{
    uint64_t p = *pp, v = 0;
    int ch = ply_ch(sc, ln, p);
    if (!ply_is_digit(ch))
        return false;
    while (ply_is_digit(ch = ply_ch(sc, ln, p))) {
        uint64_t nv = v * 10u + (uint64_t)(ch - '0');
        if (nv < v)
            return true; /* position stays */
        v = nv;
        p++;
    }
    *pp = p;
    return true;
}

static bool ply_match_ci(ply_scan_t *sc, const ply_line_t *ln, uint64_t p, const char *word)
{
    for (; *word; word++, p++) {
        int ch = ply_ch(sc, ln, p);
        if (ch < 'A' || (ch | 0x20) != *word)
            return false;
    }
    return true;
}

/* fast_atoreal_move: where assimp's real-number parser stops, or false where it throws. */
static bool ply_scan_real(ply_scan_t *sc, const ply_line_t *ln, uint64_t *pp)
{
    uint64_t p = *pp;
    int ch = ply_ch(sc, ln, p);
    if (ch == '-' || ch == '+')
        ch = ply_ch(sc, ln, ++p);
    if (ply_match_ci(sc, ln, p, "nan")) {
        *pp = p + 3;
        return true;
    }
    if (ply_match_ci(sc, ln, p, "inf")) {
        p += 3;
        *pp = ply_match_ci(sc, ln, p, "inity") ? p + 5 : p;
        return true;
    }
    bool dot = ch == '.' || ch == ',';
    if (!ply_is_digit(ch) && !(dot && ply_is_digit(ply_ch(sc, ln, p + 1))))
        return false;
    if (!dot) {
        uint64_t q = p;
        ply_scan_u64(sc, ln, &q);
        if (q == p) { /* overflow: assimp returns right here */
            *pp = p;
            return true;
        }
        p = q;
    }
    ch = ply_ch(sc, ln, p);
    if ((ch == '.' || ch == ',') && ply_is_digit(ply_ch(sc, ln, p + 1))) {
        p++; /* at most 15 digits are used, the rest are skipped: all are consumed */
        while (ply_is_digit(ply_ch(sc, ln, p)))
            p++;
    } else if (ch == '.') {
        p++;
    }
    ch = ply_ch(sc, ln, p);
    if (ch == 'e' || ch == 'E') {
        ch = ply_ch(sc, ln, ++p);
        if (ch == '-' || ch == '+')
            p++;
        if (!ply_scan_u64(sc, ln, &p))
            return false;
    }
    *pp = p;
    return true;
}

static int ply_skip_value(ply_scan_t *sc, const ply_line_t *ln, uint64_t *pp,
                          const ply_type_t *type)
{
    uint32_t ignored;
    switch (type->kind) {
    case PLY_KIND_UINT:
        *pp = ply_scan_u32(sc, ln, *pp, &ignored);
        return 0;
    case PLY_KIND_SINT:
        *pp = ply_scan_s32(sc, ln, *pp, &ignored);
        return 0;
    default:
        if (ply_scan_real(sc, ln, pp))
            return 0;
        return PLY_FAIL(sc, XS_EBAD_FILE, "'%s' line %" PRIu64 ": a value is not a number",
                        sc->src->path, sc->line_no);
    }
}

static int ply_few_values(ply_scan_t *sc, const ply_elem_t *e, uint64_t i)
{
    return PLY_FAIL(sc, XS_EBAD_FILE,
                    "'%s' line %" PRIu64 ": '%s' element %" PRIu64 " has fewer values than its "
                    "%zu properties",
                    sc->src->path, sc->line_no, e->name, i, e->n_props);
}

/* Ascii data: one line per element instance, values parsed as assimp parses them, so that a
 * list length is read exactly where assimp reads it. */
static int ply_walk_ascii(ply_scan_t *sc)
{
    for (size_t ei = 0; ei < sc->n_elems; ei++) {
        const ply_elem_t *e = &sc->elems[ei];
        for (uint64_t i = 0; i < e->count; i++) {
            ply_line_t ln;
            int rc = ply_next_line(sc, &ln);
            if (rc < 0)
                return rc;
            if (rc == 0)
                /* Assimp would re-parse its last line for every missing instance. */
                return PLY_FAIL(sc, XS_EBAD_FILE,
                                "'%s' ends after %" PRIu64 " of its %" PRIu64 " '%s' elements",
                                sc->src->path, i, e->count, e->name);
            uint64_t p = ln.start;
            for (size_t k = 0; k < e->n_props; k++) {
                const ply_prop_t *prop = &sc->props[e->first_prop + k];
                /* Assimp would read past the line's end into stale buffer bytes. */
                if ((p = ply_skip_spaces(sc, &ln, p)) >= ln.end)
                    return ply_few_values(sc, e, i);
                if (!prop->count_type) {
                    if ((rc = ply_skip_value(sc, &ln, &p, prop->type)) < 0)
                        return rc;
                    continue;
                }
                uint32_t n;
                p = prop->count_type->kind == PLY_KIND_SINT ? ply_scan_s32(sc, &ln, p, &n)
                                                            : ply_scan_u32(sc, &ln, p, &n);
                /* Assimp resizes the list to n before it reads one item. */
                if (n > ln.end - p)
                    return PLY_FAIL(sc, XS_ETOO_LARGE,
                                    "'%s' line %" PRIu64 ": a list declares %" PRIu32
                                    " values, more than its line holds",
                                    sc->src->path, sc->line_no, n);
                for (uint32_t j = 0; j < n; j++) {
                    if ((p = ply_skip_spaces(sc, &ln, p)) >= ln.end)
                        return ply_few_values(sc, e, i);
                    if ((rc = ply_skip_value(sc, &ln, &p, prop->type)) < 0)
                        return rc;
                }
                if (prop->is_index && (rc = ply_add_triangles(sc, n)) < 0)
                    return rc;
            }
        }
    }
    return src_read_error(sc->src, sc->field, sc->err);
}

/* A list length as assimp converts it: signed types sign-extend, then become unsigned. */
static uint32_t ply_list_length(const unsigned char *b, const ply_type_t *t, bool big_endian)
{
    uint32_t v = 0;
    for (unsigned i = 0; i < t->size; i++)
        v |= (uint32_t)b[big_endian ? i : t->size - 1 - i] << (8 * (t->size - 1 - i));
    if (t->kind == PLY_KIND_SINT && t->size < 4 && (v >> (8 * t->size - 1)))
        v |= ~UINT32_C(0) << (8 * t->size);
    return v;
}

static int ply_truncated(ply_scan_t *sc)
{
    int rc = src_read_error(sc->src, sc->field, sc->err);
    return rc ? rc
              : PLY_FAIL(sc, XS_EBAD_FILE, "'%s': binary PLY data ends before its last element",
                         sc->src->path);
}

/* Binary data: fixed-size values are skipped; every list length is read and checked
 * against the bytes that remain. */
static int ply_walk_binary(ply_scan_t *sc)
{
    mesh_src_t *s = sc->src;
    const uint64_t end = src_vsize(s);
    const bool be = sc->format == PLY_BIN_BE;
    uint64_t p = sc->pos;
    for (size_t ei = 0; ei < sc->n_elems; ei++) {
        const ply_elem_t *e = &sc->elems[ei];
        if (!e->has_list) {
            uint64_t bytes = e->count * e->fixed_bytes;
            if (bytes > end - p)
                return ply_truncated(sc);
            p += bytes;
            continue;
        }
        for (uint64_t i = 0; i < e->count; i++) {
            for (size_t k = 0; k < e->n_props; k++) {
                const ply_prop_t *prop = &sc->props[e->first_prop + k];
                if (!prop->count_type) {
                    if (prop->type->size > end - p)
                        return ply_truncated(sc);
                    p += prop->type->size;
                    continue;
                }
                unsigned char b[4];
                unsigned cs = prop->count_type->size;
                if (cs > end - p)
                    return ply_truncated(sc);
                for (unsigned j = 0; j < cs; j++) {
                    int ch = src_byte(s, p + j);
                    if (ch < 0)
                        return ply_truncated(sc);
                    b[j] = (unsigned char)ch;
                }
                p += cs;
                uint32_t n = ply_list_length(b, prop->count_type, be);
                if ((uint64_t)n * prop->type->size > end - p)
                    return PLY_FAIL(sc, XS_ETOO_LARGE,
                                    "'%s': '%s' element %" PRIu64 " declares a list of %" PRIu32
                                    " values but only %" PRIu64 " bytes remain",
                                    s->path, e->name, i, n, end - p);
                p += (uint64_t)n * prop->type->size;
                int rc;
                if (prop->is_index && (rc = ply_add_triangles(sc, n)) < 0)
                    return rc;
            }
        }
    }
    return src_read_error(s, sc->field, sc->err);
}

static int ply_prescan(mesh_src_t *src, const char *field, xs_error_t *err)
{
    ply_scan_t sc = {.src = src, .field = field, .err = err};
    int rc = ply_parse_header(&sc);
    if (rc == 0) {
        if (sc.format == PLY_ASCII)
            mesh_src_set_pad(src);
        rc = ply_check_counts(&sc);
    }
    if (rc == 0)
        rc = sc.format == PLY_ASCII ? ply_walk_ascii(&sc) : ply_walk_binary(&sc);
    free(sc.props);
    free(sc.line);
    return rc;
}

/* ---------------------------------------------------------------------------------------- */
/* OBJ pre-scan: no declared counts to check, but the triangles the face lines will make     */
/* after triangulation are counted so that an over-limit file is refused before assimp       */
/* builds it. Lines continued with a backslash are followed.                                 */

static int obj_prescan(mesh_src_t *s, const char *field, xs_error_t *err)
{
    const uint64_t end = src_vsize(s);
    uint64_t tris = 0, p = 0;
    while (p < end) {
        int ch;
        while (p < end && ply_is_space(ch = src_byte(s, p)))
            p++;
        bool face = p + 1 < end && src_byte(s, p) == 'f' && ply_is_space(src_byte(s, p + 1));
        uint64_t corners = 0;
        bool in_token = false;
        while (p < end && (ch = src_byte(s, p)) != '\n') {
            if (ch == '\\' && p + 1 < end &&
                (src_byte(s, p + 1) == '\n' ||
                 (src_byte(s, p + 1) == '\r' && p + 2 < end && src_byte(s, p + 2) == '\n'))) {
                p += src_byte(s, p + 1) == '\n' ? 2 : 3; /* continued line */
                in_token = false;
                continue;
            }
            bool sep = ply_is_space(ch) || ch == '\r';
            if (face && !sep && !in_token)
                corners++;
            in_token = !sep;
            p++;
        }
        p++;
        if (face && corners >= 4) /* the 'f' itself was counted */
            tris += corners - 3;
        if (tris > XS_MESH_MAX_TRIANGLES)
            return xs_error_set(err, XS_ETOO_LARGE, field, "'%s' has more than %u triangles",
                                s->path, XS_MESH_MAX_TRIANGLES);
    }
    return src_read_error(s, field, err);
}

/* ---------------------------------------------------------------------------------------- */
/* The aiFileIO assimp reads through: only the checked file, read-only, served from our     */
/* descriptor; each open gets its own position.                                              */

typedef struct mesh_handle {
    struct aiFile file;
    mesh_src_t *src;
    uint64_t pos;
} mesh_handle_t;

static mesh_handle_t *handle_of(struct aiFile *f)
{
    return (mesh_handle_t *)(void *)f->UserData;
}

static size_t io_read(struct aiFile *f, char *buf, size_t size, size_t count)
{
    mesh_handle_t *h = handle_of(f);
    if (size == 0 || count == 0)
        return 0;
    uint64_t left = src_vsize(h->src) - h->pos;
    size_t want = count > SIZE_MAX / size ? SIZE_MAX / size * size : size * count;
    if (want > left)
        want = (size_t)left;
    size_t got = src_pread(h->src, buf, want, h->pos);
    h->pos += got;
    return got / size;
}

static size_t io_write(struct aiFile *f, const char *buf, size_t size, size_t count)
{
    (void)f, (void)buf, (void)size, (void)count;
    return 0;
}

static size_t io_tell(struct aiFile *f)
{
    return (size_t)handle_of(f)->pos;
}
static size_t io_size(struct aiFile *f)
{
    return (size_t)src_vsize(handle_of(f)->src);
}
static void io_flush(struct aiFile *f)
{
    (void)f;
}

/* Offsets relative to the current position or the end arrive as size_t and mean signed
 * values, as in assimp's own DefaultIOStream (fseek with a long). */
static enum aiReturn io_seek(struct aiFile *f, size_t offset, enum aiOrigin origin)
{
    mesh_handle_t *h = handle_of(f);
    int64_t size = (int64_t)src_vsize(h->src), base;
    switch (origin) {
    case aiOrigin_SET:
        base = 0;
        break;
    case aiOrigin_CUR:
        base = (int64_t)h->pos;
        break;
    case aiOrigin_END:
        base = size;
        break;
    default:
        return aiReturn_FAILURE;
    }
    int64_t off = origin == aiOrigin_SET ? (offset > (size_t)INT64_MAX ? -1 : (int64_t)offset)
                                         : (int64_t)offset;
    if (off < -base || off > size - base)
        return aiReturn_FAILURE;
    h->pos = (uint64_t)(base + off);
    return aiReturn_SUCCESS;
}

static struct aiFile *io_open(struct aiFileIO *io, const char *name, const char *mode)
{
    mesh_src_t *src = (mesh_src_t *)(void *)io->UserData;
    if (!name || !mode || strcmp(name, src->path) != 0 || strpbrk(mode, "wa+"))
        return NULL;
    mesh_handle_t *h = calloc(1, sizeof *h);
    if (!h)
        return NULL;
    h->src = src;
    h->file.ReadProc = io_read;
    h->file.WriteProc = io_write;
    h->file.TellProc = io_tell;
    h->file.FileSizeProc = io_size;
    h->file.SeekProc = io_seek;
    h->file.FlushProc = io_flush;
    h->file.UserData = (char *)(void *)h;
    return &h->file;
}

static void io_close(struct aiFileIO *io, struct aiFile *f)
{
    (void)io;
    if (f)
        free(handle_of(f));
}

/* ---------------------------------------------------------------------------------------- */
/* Flattening the imported scene.                                                            */

typedef struct mesh_ref {
    const struct aiMesh *mesh;
    xs_affine_t node; /* the node's transform to the file's root */
} mesh_ref_t;

typedef struct mesh_refs {
    mesh_ref_t *v;
    size_t n, cap;
} mesh_refs_t;

static int refs_push(mesh_refs_t *r, const struct aiMesh *mesh, const xs_affine_t *node)
{
    if (r->n == r->cap) {
        size_t cap = r->cap ? 2 * r->cap : 8;
        mesh_ref_t *v = realloc(r->v, cap * sizeof *v);
        if (!v)
            return -1;
        r->v = v;
        r->cap = cap;
    }
    r->v[r->n++] = (mesh_ref_t){mesh, *node};
    return 0;
}

/* Every (mesh, node transform) the node tree references, depth first, without recursion so
 * that no file can make the stack deep. A node's transform is applied as affine: the
 * formats read here have no projective node matrices. */
static int collect_refs(const struct aiScene *sc, mesh_refs_t *refs, const char *field,
                        const char *path, xs_error_t *err)
{
    typedef struct {
        const struct aiNode *node;
        xs_affine_t parent;
    } item_t;
    item_t *stack = NULL;
    size_t n = 0, cap = 0;
    int rc = 0;
    xs_affine_t id = xs_affine_of(NULL);
    if (!sc->mRootNode)
        return 0;
    stack = malloc(16 * sizeof *stack);
    if (!stack)
        goto nomem;
    cap = 16;
    stack[n++] = (item_t){sc->mRootNode, id};
    while (n) {
        item_t it = stack[--n];
        const struct aiMatrix4x4 *l = &it.node->mTransformation;
        const double lm[3][3] = {
            {l->a1, l->a2, l->a3}, {l->b1, l->b2, l->b3}, {l->c1, l->c2, l->c3}};
        xs_affine_t g;
        xs_mat3_mul(g.m, it.parent.m, lm);
        xs_vec3_t lt = xs_mat3_apply(it.parent.m, (xs_vec3_t){l->a4, l->b4, l->c4});
        g.t[0] = lt.x + it.parent.t[0];
        g.t[1] = lt.y + it.parent.t[1];
        g.t[2] = lt.z + it.parent.t[2];
        for (unsigned i = 0; i < it.node->mNumMeshes; i++) {
            unsigned mi = it.node->mMeshes[i];
            if (mi >= sc->mNumMeshes || !sc->mMeshes[mi]) {
                rc = xs_error_set(err, XS_EBAD_FILE, field, "'%s': a node names a missing mesh",
                                  path);
                goto out;
            }
            if (refs_push(refs, sc->mMeshes[mi], &g) < 0)
                goto nomem;
        }
        for (unsigned i = it.node->mNumChildren; i-- > 0;) {
            if (n == cap) {
                item_t *s2 = realloc(stack, 2 * cap * sizeof *s2);
                if (!s2)
                    goto nomem;
                stack = s2;
                cap *= 2;
            }
            stack[n++] = (item_t){it.node->mChildren[i], g};
        }
    }
out:
    free(stack);
    return rc;
nomem:
    free(stack);
    return xs_error_set(err, XS_ENOMEM, field, "out of memory loading '%s'", path);
}

static bool is_triangle(const struct aiFace *f)
{
    return f->mNumIndices == 3 && f->mIndices;
}

static int flatten(const struct aiScene *sc, const xs_transform_t *t, xs_vec3_t base,
                   const char *field, const char *path, xs_mesh_t *out, xs_error_t *err)
{
    mesh_refs_t refs = {0};
    int rc = collect_refs(sc, &refs, field, path, err);
    if (rc < 0)
        goto out;

    /* Pass 1: sizes and whether every mesh has normals. */
    size_t n_verts = 0, n_tris = 0;
    bool normals = refs.n > 0;
    for (size_t r = 0; r < refs.n; r++) {
        const struct aiMesh *m = refs.v[r].mesh;
        size_t tris = 0;
        if (m->mNumFaces && !m->mFaces) {
            rc = xs_error_set(err, XS_EBAD_FILE, field, "'%s': a mesh has no face data", path);
            goto out;
        }
        for (unsigned f = 0; f < m->mNumFaces; f++)
            tris += is_triangle(&m->mFaces[f]);
        if (!tris)
            continue;
        if (!m->mVertices) {
            rc = xs_error_set(err, XS_EBAD_FILE, field, "'%s': a mesh has no vertices", path);
            goto out;
        }
        n_tris += tris;
        n_verts += m->mNumVertices;
        normals = normals && m->mNormals;
        if (n_tris > XS_MESH_MAX_TRIANGLES || n_verts > XS_MESH_MAX_TRIANGLES) {
            rc = xs_error_set(err, XS_ETOO_LARGE, field, "'%s' has more than %u %s", path,
                              XS_MESH_MAX_TRIANGLES,
                              n_tris > XS_MESH_MAX_TRIANGLES ? "triangles" : "vertices");
            goto out;
        }
    }
    if (n_tris == 0) {
        rc = xs_error_set(err, XS_EBAD_FILE, field, "'%s' contains no triangles", path);
        goto out;
    }

    /* One float of padding after each vertex array: Embree reads vertices with 16-byte
     * loads, so a shared buffer must be readable 4 bytes past its last vertex. */
    out->positions = malloc((3 * n_verts + 1) * sizeof(float));
    out->normals = normals ? malloc((3 * n_verts + 1) * sizeof(float)) : NULL;
    out->indices = malloc(3 * n_tris * sizeof(uint32_t));
    if (!out->positions || (normals && !out->normals) || !out->indices) {
        rc = xs_error_set(err, XS_ENOMEM, field, "out of memory loading '%s'", path);
        goto out;
    }
    out->positions[3 * n_verts] = 0;
    if (out->normals)
        out->normals[3 * n_verts] = 0;

    /* Pass 2: vertices to world space, triangles checked and wound. */
    const xs_affine_t shape = xs_affine_of(t);
    double shape_n[3][3];
    xs_mat3_normal(shape_n, shape.m);
    const double shape_det = xs_mat3_det(shape.m);
    size_t first = 0, tri_out = 0;
    for (size_t r = 0; r < refs.n; r++) {
        const struct aiMesh *m = refs.v[r].mesh;
        const xs_affine_t *node = &refs.v[r].node;
        bool any = false;
        for (unsigned f = 0; f < m->mNumFaces && !any; f++)
            any = is_triangle(&m->mFaces[f]);
        if (!any)
            continue;
        double node_n[3][3];
        xs_mat3_normal(node_n, node->m);
        /* A mirroring transform turns the winding around; swapping two corners keeps the
         * geometric normal on the side the file's winding (and normals) meant. */
        const bool flip = xs_mat3_det(node->m) * shape_det < 0;
        for (unsigned v = 0; v < m->mNumVertices; v++) {
            const struct aiVector3D *a = &m->mVertices[v];
            xs_vec3_t w =
                xs_affine_apply(&shape, xs_affine_apply(node, (xs_vec3_t){a->x, a->y, a->z}));
            float *dst = &out->positions[3 * (first + v)];
            dst[0] = (float)(w.x - base.x), dst[1] = (float)(w.y - base.y);
            dst[2] = (float)(w.z - base.z);
            if (!isfinite(dst[0]) || !isfinite(dst[1]) || !isfinite(dst[2])) {
                rc = xs_error_set(err, XS_EBAD_FILE, field,
                                  "'%s': vertex %u is not finite (%g, %g, %g) after the transform",
                                  path, v, w.x, w.y, w.z);
                goto out;
            }
            if (out->normals) {
                const struct aiVector3D *an = &m->mNormals[v];
                xs_vec3_t n =
                    xs_mat3_apply(shape_n, xs_mat3_apply(node_n, (xs_vec3_t){an->x, an->y, an->z}));
                double len = xs_v3_len(n);
                if (!(len > 0) || !isfinite(len)) {
                    /* An unusable normal: fall back to geometric normals for the mesh. */
                    free(out->normals);
                    out->normals = NULL;
                } else {
                    float *dn = &out->normals[3 * (first + v)];
                    dn[0] = (float)(n.x / len), dn[1] = (float)(n.y / len),
                    dn[2] = (float)(n.z / len);
                }
            }
        }
        for (unsigned f = 0; f < m->mNumFaces; f++) {
            const struct aiFace *face = &m->mFaces[f];
            if (!is_triangle(face))
                continue; /* points and lines are not surfaces */
            uint32_t idx[3];
            for (int k = 0; k < 3; k++) {
                if (face->mIndices[k] >= m->mNumVertices) {
                    rc = xs_error_set(err, XS_EBAD_FILE, field,
                                      "'%s': face %u names vertex %u of %u", path, f,
                                      face->mIndices[k], m->mNumVertices);
                    goto out;
                }
                idx[k] = (uint32_t)(first + face->mIndices[k]);
            }
            if (flip) {
                uint32_t tmp = idx[1];
                idx[1] = idx[2];
                idx[2] = tmp;
            }
            /* Degenerate in the float positions the renderer will intersect. */
            const float *p0 = &out->positions[3 * (size_t)idx[0]];
            const float *p1 = &out->positions[3 * (size_t)idx[1]];
            const float *p2 = &out->positions[3 * (size_t)idx[2]];
            xs_vec3_t e1 = {(double)p1[0] - p0[0], (double)p1[1] - p0[1], (double)p1[2] - p0[2]};
            xs_vec3_t e2 = {(double)p2[0] - p0[0], (double)p2[1] - p0[1], (double)p2[2] - p0[2]};
            double area2 = xs_v3_len(xs_v3_cross(e1, e2));
            if (!(area2 > 0) || !isfinite(area2)) {
                out->n_degenerate++;
                continue;
            }
            memcpy(&out->indices[3 * tri_out++], idx, sizeof idx);
        }
        first += m->mNumVertices;
    }
    if (tri_out == 0) {
        rc = xs_error_set(err, XS_EBAD_FILE, field,
                          "'%s' contains no triangles (all %zu are degenerate)", path,
                          out->n_degenerate);
        goto out;
    }
    if (tri_out < n_tris) {
        uint32_t *shrunk = realloc(out->indices, 3 * tri_out * sizeof(uint32_t));
        if (shrunk)
            out->indices = shrunk;
    }
    out->n_vertices = n_verts;
    out->n_triangles = tri_out;
out:
    free(refs.v);
    return rc;
}

/* The raw import against what post-processing and flatten rely on: vertex arrays where
 * vertices are counted, finite positions, faces with indices that exist, and at least one
 * polygon. */
static int check_raw(const struct aiScene *sc, const char *field, const char *path, xs_error_t *err)
{
    size_t polygons = 0;
    for (unsigned i = 0; i < sc->mNumMeshes; i++) {
        const struct aiMesh *m = sc->mMeshes[i];
        if (!m)
            return xs_error_set(err, XS_EBAD_FILE, field, "'%s': mesh %u is missing", path, i);
        if ((m->mNumVertices && !m->mVertices) || (m->mNumFaces && !m->mFaces))
            return xs_error_set(err, XS_EBAD_FILE, field, "'%s': mesh %u has no data", path, i);
        for (unsigned v = 0; v < m->mNumVertices; v++) {
            const struct aiVector3D *a = &m->mVertices[v];
            if (!isfinite(a->x) || !isfinite(a->y) || !isfinite(a->z))
                return xs_error_set(err, XS_EBAD_FILE, field,
                                    "'%s': vertex %u is not finite (%g, %g, %g)", path, v,
                                    (double)a->x, (double)a->y, (double)a->z);
        }
        for (unsigned f = 0; f < m->mNumFaces; f++) {
            const struct aiFace *face = &m->mFaces[f];
            if (!face->mNumIndices || !face->mIndices)
                return xs_error_set(err, XS_EBAD_FILE, field, "'%s': face %u has no vertices", path,
                                    f);
            for (unsigned k = 0; k < face->mNumIndices; k++)
                if (face->mIndices[k] >= m->mNumVertices)
                    return xs_error_set(err, XS_EBAD_FILE, field,
                                        "'%s': face %u names vertex %u, but there are %u", path, f,
                                        face->mIndices[k], m->mNumVertices);
            polygons += face->mNumIndices >= 3;
        }
    }
    if (!polygons)
        return xs_error_set(err, XS_EBAD_FILE, field, "'%s' contains no triangles", path);
    return 0;
}

/* ---------------------------------------------------------------------------------------- */

static bool has_suffix_ci(const char *s, const char *suffix)
{
    size_t n = strlen(s), k = strlen(suffix);
    return n >= k && strcasecmp(s + n - k, suffix) == 0;
}

int xs_mesh_load(const char *path, const xs_transform_t *t, xs_vec3_t base, const char *field,
                 xs_mesh_t *out, xs_error_t *err)
{
    assert(path && out);
    memset(out, 0, sizeof *out);
    const bool ply = has_suffix_ci(path, ".ply");
    if (!ply && !has_suffix_ci(path, ".obj"))
        return xs_error_set(err, XS_EUNSUPPORTED, field,
                            "'%s': only .ply and .obj meshes are supported", path);

    mesh_src_t src = {.path = path, .fd = -1};
    const struct aiScene *scene = NULL;
    int rc = 0;
    /* O_NONBLOCK: a FIFO put in the file's place must not hang the worker. */
    src.fd = open(path, O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
    if (src.fd < 0)
        return xs_error_set(err, XS_EBAD_FILE, field, "cannot open '%s': %s", path,
                            strerror(errno));
    struct stat st;
    if (fstat(src.fd, &st) != 0) {
        rc = xs_error_set(err, XS_EBAD_FILE, field, "cannot stat '%s': %s", path, strerror(errno));
        goto out;
    }
    if (!S_ISREG(st.st_mode)) {
        rc = xs_error_set(err, XS_EBAD_FILE, field, "'%s' is not a regular file", path);
        goto out;
    }
    if (st.st_size == 0) {
        rc = xs_error_set(err, XS_EBAD_FILE, field, "'%s' is empty", path);
        goto out;
    }
    src.size = (uint64_t)st.st_size;
    if (!ply && src.size > MESH_OBJ_MAX_BYTES) {
        rc = xs_error_set(err, XS_ETOO_LARGE, field,
                          "'%s' is %" PRIu64 " bytes, more than the 2 GiB allowed for OBJ", path,
                          src.size);
        goto out;
    }
    src.win = malloc(MESH_WINDOW_BYTES);
    if (!src.win) {
        rc = xs_error_set(err, XS_ENOMEM, field, "out of memory loading '%s'", path);
        goto out;
    }
    if (ply) {
        rc = ply_prescan(&src, field, err);
    } else {
        mesh_src_set_pad(&src);
        rc = obj_prescan(&src, field, err);
    }
    free(src.win);
    src.win = NULL;
    src.win_len = 0;
    if (rc < 0)
        goto out;

    /* Assimp's steps trust the imported data (JoinIdenticalVertices merges a NaN vertex into
     * another, Triangulate follows indices unchecked), so the raw import is checked first and
     * only then post-processed. Nothing here invents geometry: no normal generation, no
     * smoothing, no fixing. */
    struct aiFileIO io = {
        .OpenProc = io_open, .CloseProc = io_close, .UserData = (char *)(void *)&src};
    scene = aiImportFileEx(path, 0, &io);
    if (!scene) {
        rc = src_read_error(&src, field, err);
        if (!rc)
            rc = xs_error_set(err, XS_EBAD_FILE, field, "cannot import '%s': %s", path,
                              aiGetErrorString());
        goto out;
    }
    if ((rc = check_raw(scene, field, path, err)) < 0)
        goto out;
    const struct aiScene *done =
        aiApplyPostProcessing(scene, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices);
    if (!done) {
        scene = NULL; /* assimp released it; its C API keeps no message for this case */
        rc = xs_error_set(err, XS_EBAD_FILE, field, "assimp could not triangulate '%s'", path);
        goto out;
    }
    scene = done;
    rc = flatten(scene, t, base, field, path, out, err);
out:
    if (scene)
        aiReleaseImport(scene);
    free(src.win);
    if (src.fd >= 0)
        close(src.fd);
    if (rc < 0)
        xs_mesh_close(out);
    return rc;
}

void xs_mesh_close(xs_mesh_t *m)
{
    if (!m)
        return;
    free(m->positions);
    free(m->normals);
    free(m->indices);
    memset(m, 0, sizeof *m);
}
