/*
 * Fractal value noise with exact box bounds; see noise.h for the contract.
 *
 * Lattice values come from a 32-bit hash of a linear combination of the lattice coordinates
 * (wrapped to 32 bits) and a per-octave key, finished by a strong bijective mixer
 * (Wellons' "lowbias32"). Two lattice points share a hash input only if their offset solves
 * a*PX + b*PY + c*PZ = 0 mod 2^32, which takes offsets of thousands of cells: far beyond
 * anything a viewer can correlate. The hash's top bits map to
 * [-1, 1) exactly (an integer times a power of two), so lattice values are platform independent.
 *
 * The bound is exact per octave (the proof, with its rounding analysis, is at xs_fbm_bound):
 * eval and bound apply the same monotone IEEE operations to the coordinates (multiply by the
 * octave frequency, clamp, floor), and the only slack is a 1e-12 margin per octave that absorbs
 * the rounding of the fade and the three lerps.
 *
 * Eval is the hot path (~30 cycles an octave with AVX2): it is vectorised with GCC vector
 * extensions and cloned for AVX2, but computes bit for bit what the scalar definition does
 * (the unit test checks this against a literal scalar implementation).
 */
/* No contraction of a * b + c into FMA, even where a build enables FMA (-march=native):
 * that would change the noise's last bits between machines. */
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

#include "worker/noise.h"

#include <math.h>
#include <string.h>

/* Keeps lattice coordinates inside int32 range. 2^30 lattice cells is far beyond any scene
 * (fine octaves of a 1e5-unit scene stay below 1e9), and out there the noise is still defined,
 * just no longer smooth. eval and bound clamp identically. */
#define NOISE_COORD_LIMIT 0x1p30

/* Covers the rounding of the trilinear blend (a few ulps of 1). */
#define NOISE_BOUND_MARGIN 1e-12

/* Odd multipliers for the lattice coordinates (large, unrelated, full 32 bits). */
#define HASH_PX 0x8da6b343u
#define HASH_PY 0xd8163841u
#define HASH_PZ 0xcb1ab31fu

static inline uint32_t mix32(uint32_t x)
{
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

static uint64_t splitmix64(uint64_t x)
{
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

/* Hash to [-1, 1): h * 2^-31 - 1 is exact in double for every 32-bit h. */
static inline double hash_to_value(uint32_t h)
{
    return (double)h * 0x1p-31 - 1.0;
}

/* Written as comparisons rather than fmin/fmax (library calls without -ffinite-math-only);
 * a NaN coordinate lands on the lower limit. */
static inline double clamp_coord(double x)
{
    x = x >= -NOISE_COORD_LIMIT ? x : -NOISE_COORD_LIMIT;
    return x <= NOISE_COORD_LIMIT ? x : NOISE_COORD_LIMIT;
}

/* floor of a clamped coordinate: truncate, then step down for negative fractions. */
static inline int32_t floor_i32(double x)
{
    int32_t i = (int32_t)x;
    return i - (int32_t)(x < (double)i);
}

static inline double lattice(uint32_t key, int64_t ix, int64_t iy, int64_t iz)
{
    uint32_t h = (uint32_t)ix * HASH_PX + (uint32_t)iy * HASH_PY + (uint32_t)iz * HASH_PZ + key;
    return hash_to_value(mix32(h));
}

/* Value noise is written with GCC vector extensions (below); these are its lane types. */
typedef double v4d __attribute__((vector_size(32)));
typedef double v2d __attribute__((vector_size(16)));
typedef int64_t v4l __attribute__((vector_size(32)));
typedef int32_t v4i __attribute__((vector_size(16)));
typedef uint32_t v8u __attribute__((vector_size(32)));
typedef int32_t v8i __attribute__((vector_size(32)));

/* Lanes 0-3: dz = 0 corners (000, 010, 100, 110); lanes 4-7: the same with dz = 1. */
static const v8u corner_offset = {
    0u,      HASH_PY,           HASH_PX,           HASH_PX + HASH_PY,
    HASH_PZ, HASH_PY + HASH_PZ, HASH_PX + HASH_PZ, HASH_PX + HASH_PY + HASH_PZ};

/* mask ? a : b per lane (C has no vector ?:). A macro: vector arguments would change the
 * psABI of a function, even a static one. */
#define SELECT4(mask, a, b) ((v4d)(((mask) & (v4l)(a)) | (~(mask) & (v4l)(b))))

/* Quintic fade 6t^5 - 15t^4 + 10t^3 (Perlin 2002): C2 across cells, increasing on [0, 1] from
 * 0 to 1. Rounding can push it a hair above 1 near t = 1, hence the clamp. The scalar form, for
 * the bound; value_noise computes the same expression lane by lane. */
static inline double fade(double t)
{
    double w = t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
    return w <= 1.0 ? w : 1.0;
}

/*
 * The blend of the lattice cell with lowest corner (ix, iy, iz) at fade weights (wx, wy, wz):
 * the 8 corner hashes as one 8-lane integer vector, the lerps as 4- and 2-lane double vectors,
 *
 *   v00 = lerp(v000, v001, wz) ... ; lerp(lerp(v00, v01, wy), lerp(v10, v11, wy), wx)
 *
 * lane by lane, exactly as the scalar definition rounds (contraction is off, above). The hash
 * is linear before mixing, so each corner's input is the base corner's plus a constant offset.
 */
static inline double blend(uint32_t key, int32_t ix, int32_t iy, int32_t iz, double wx, double wy,
                           double wz)
{
    uint32_t base = (uint32_t)ix * HASH_PX + (uint32_t)iy * HASH_PY + (uint32_t)iz * HASH_PZ + key;
    v8u h = base + corner_offset;
    h ^= h >> 16;
    h *= 0x7feb352du;
    h ^= h >> 15;
    h *= 0x846ca68bu;
    h ^= h >> 16;
    /* h * 2^-31 - 1 == (int32)(h ^ 2^31) * 2^-31, both exact. */
    v8i s = (v8i)(h ^ 0x80000000u);
    v4i s0, s1;
    memcpy(&s0, &s, sizeof s0); /* the two halves; compiles to a lane extract */
    memcpy(&s1, (const char *)&s + sizeof s0, sizeof s1);
    v4d a = __builtin_convertvector(s0, v4d) * 0x1p-31;
    v4d b = __builtin_convertvector(s1, v4d) * 0x1p-31;
    v4d c = a + wz * (b - a); /* (v00, v01, v10, v11) */
    v2d d = {c[0], c[2]}, e = {c[1], c[3]};
    v2d f = d + wy * (e - d); /* (v0, v1) */
    return f[0] + wx * (f[1] - f[0]);
}

/* One octave of value noise at lattice-space point (x, y, z): clamp, floor and fade on all
 * three axes at once, then the blend. */
static inline double value_noise(uint32_t key, double x, double y, double z)
{
    const v4d lim = {NOISE_COORD_LIMIT, NOISE_COORD_LIMIT, NOISE_COORD_LIMIT, NOISE_COORD_LIMIT};
    v4d p = {x, y, z, 0.0};
    p = SELECT4(p >= -lim, p, -lim);
    p = SELECT4(p <= lim, p, lim);
    const v4d one = {1.0, 1.0, 1.0, 1.0};
    /* floor: truncate, then step down where truncation went up (negative fractions). */
    v4d fi = __builtin_convertvector(__builtin_convertvector(p, v4i), v4d);
    fi -= (v4d)((p < fi) & (v4l)one);
    v4i i = __builtin_convertvector(fi, v4i);
    v4d t = p - fi;
    v4d w = t * t * t * (t * (t * 6.0 - 15.0) + 10.0); /* fade(), lane by lane */
    w = SELECT4(w <= one, w, one);
    return blend(key, i[0], i[1], i[2], w[0], w[1], w[2]);
}

void xs_fbm_init(xs_fbm_t *n, int octaves, double frequency, uint64_t seed)
{
    if (octaves < 1)
        octaves = 1;
    if (octaves > XS_FBM_MAX_OCTAVES)
        octaves = XS_FBM_MAX_OCTAVES;
    n->octaves = octaves;

    double gain_sum = 0, gain = 1;
    for (int o = 0; o < octaves; o++, gain *= 0.5)
        gain_sum += gain;
    gain = 1;
    double freq = frequency;
    for (int o = 0; o < XS_FBM_MAX_OCTAVES; o++) {
        n->freq[o] = freq;
        n->weight[o] = o < octaves ? gain / gain_sum : 0;
        n->seed[o] =
            (uint32_t)(splitmix64(seed ^ ((uint64_t)(o + 1) * 0xd1b54a32d192ed03ull)) >> 32);
        freq *= 2.0; /* lacunarity 2 */
        gain *= 0.5; /* gain 0.5 */
    }
}

double xs_fbm_lattice(const xs_fbm_t *n, int octave, int64_t ix, int64_t iy, int64_t iz)
{
    return lattice(n->seed[octave], ix, iy, iz);
}

/* Cloned for AVX2 where the CPU has it (picked once at load time by the dynamic linker). */
__attribute__((target_clones("avx2", "default"))) double xs_fbm_eval(const xs_fbm_t *n, xs_vec3_t p)
{
    double sum = 0;
    for (int o = 0; o < n->octaves; o++) {
        double f = n->freq[o];
        sum += n->weight[o] * value_noise(n->seed[o], p.x * f, p.y * f, p.z * f);
    }
    return sum;
}

/*
 * The bound: one octave's exact extreme over a box, from the vertices of its pieces.
 *
 * Claim. Let B = [a, b] be a box in one octave's lattice space (world coordinates times the
 * octave frequency). The integer planes cut B into pieces, one per lattice cell C that B
 * overlaps: the box [max(a, i), min(b, i + 1)] for the cell with lowest corner i. Then the
 * maximum of the octave's noise N over B is the largest value of N at a vertex of a piece
 * (evaluated with the corner values of the piece's cell), and likewise the minimum.
 *
 * Proof. In C, N(x) = sum over corners c of v_c * prod_axis (c_axis ? w(t_axis) : 1 -
 * w(t_axis)), with t = x - i in [0, 1] and w the fade. Substitute s_axis = w(t_axis): w is
 * continuous and increasing on [0, 1], so t in [t0, t1] maps onto s in [w(t0), w(t1)], and the
 * extremes of N over the piece are those of M(s) = sum_c v_c prod (c ? s : 1 - s) over the box
 * S = prod [w(t0_axis), w(t1_axis)]. M is affine in each s_axis when the other two are fixed;
 * an affine function of one variable is largest at an end of an interval, so from any point of
 * S, moving s_x to the better end of its interval, then s_y, then s_z, never decreases M and
 * ends at a vertex of S. The vertices of S are the images of the piece's vertices. So the max
 * of N over each piece is at one of its vertices, and the max over B is the max over all the
 * pieces. Every vertex lies in B, so the value is attained: the bound is exact, not merely
 * conservative. "Does not increase" in place of "does not decrease" gives the minimum. []
 *
 * Rounding. The renderer evaluates fl(N), not N, at fl(p * f). (1) Multiplying by f > 0,
 * clamping and floor are monotone in IEEE arithmetic, so a world point in [lo, hi] lands in
 * [fl(lo * f), fl(hi * f)], the box used here, and t = x - floor(x) is exact. A point on an
 * integer plane is evaluated by the cell above it (t = 0), its piece vertex by the cell below
 * (t = 1); N is continuous there (the weights agree), so both see the same exact value.
 * (2) Anywhere in a cell, |fl(N) - N| <= delta: the computed fade differs from w(t) by at most
 * ~12 ulps of 1 (six roundings on magnitudes below 16), which moves a lerp between values in
 * [-1, 1] by at most 2 * 12 * 2^-53; each lerp adds three roundings of magnitude <= 2
 * (6 * 2^-53), and a lerp passes an error in its inputs through with gain 1 (it is a convex
 * combination). Three nested levels give delta <= 3 * 30 * 2^-53 < 1e-14. The vertices are
 * evaluated by the same lerps, so fl(N)(p) <= N(p) + delta <= max of N over the vertices +
 * delta <= max of the computed vertex values + 2 delta. NOISE_BOUND_MARGIN (1e-12 per octave)
 * covers 2 delta fifty times over. (3) fBm sums weight_o * value_o in octave order with
 * weights > 0; replacing each value by an upper bound can only raise every rounded product and
 * partial sum (rounding is monotone), so the sum of the per-octave bounds bounds fl(fBm).
 *
 * The sum of per-octave maxima is not the maximum of the sum (octaves peak in different
 * places); density.c narrows that gap by splitting the box. A box that overlaps more than
 * XS_FBM_BOUND_MAX_CELLS lattice cells of an octave takes the octave's global range [-1, 1]
 * instead (N is a convex combination of lattice values, which lie in [-1, 1)), still a bound.
 */

/* One axis of a bound query: the lattice cells [c0, c0 + n) the interval [a, b] overlaps. */
typedef struct axis_span {
    int32_t c0;
    int64_t n;
    double a, b;
} axis_span_t;

static inline void axis_span(double lo, double hi, double f, axis_span_t *s)
{
    s->a = clamp_coord(lo * f);
    s->b = clamp_coord(hi * f);
    s->c0 = floor_i32(s->a);
    int32_t c1 = floor_i32(s->b);
    /* A b on an integer plane adds no piece above it: the cell below already has that face. */
    if ((double)c1 == s->b && c1 > s->c0)
        c1--;
    s->n = (int64_t)c1 - s->c0 + 1;
}

/* Fade weights at the two ends of the piece of [a, b] in cell c. */
static inline void piece_weights(const axis_span_t *s, int32_t c, double w[2])
{
    double lo = s->a > (double)c ? s->a : (double)c;
    double hi = s->b < (double)c + 1.0 ? s->b : (double)c + 1.0;
    w[0] = fade(lo - (double)c);
    w[1] = fade(hi - (double)c);
}

/* Extremes of the octave over one piece: the 8 vertex values of cell (ix, iy, iz) at the
 * weights wx[], wy[], wz[], lerped in the order value_noise uses (z, then y, then x). */
static inline void piece_extremes(uint32_t key, int32_t ix, int32_t iy, int32_t iz,
                                  const double wx[2], const double wy[2], const double wz[2],
                                  double *mx, double *mn)
{
    uint32_t base = (uint32_t)ix * HASH_PX + (uint32_t)iy * HASH_PY + (uint32_t)iz * HASH_PZ + key;
    v8u h = base + corner_offset;
    h ^= h >> 16;
    h *= 0x7feb352du;
    h ^= h >> 15;
    h *= 0x846ca68bu;
    h ^= h >> 16;
    v8i s = (v8i)(h ^ 0x80000000u);
    v4i s0, s1;
    memcpy(&s0, &s, sizeof s0);
    memcpy(&s1, (const char *)&s + sizeof s0, sizeof s1);
    v4d a = __builtin_convertvector(s0, v4d) * 0x1p-31;
    v4d b = __builtin_convertvector(s1, v4d) * 0x1p-31;
    for (int kz = 0; kz < 2; kz++) {
        v4d c = a + wz[kz] * (b - a);
        v2d d = {c[0], c[2]}, e = {c[1], c[3]};
        for (int ky = 0; ky < 2; ky++) {
            v2d f = d + wy[ky] * (e - d);
            for (int kx = 0; kx < 2; kx++) {
                double v = f[0] + wx[kx] * (f[1] - f[0]);
                *mx = v > *mx ? v : *mx;
                *mn = v < *mn ? v : *mn;
            }
        }
    }
}

/* Pieces per axis whose fade weights are computed once up front; wider spans compute them as
 * they go. */
#define SPAN_CACHE 8

/* Octave o's extreme over the world box [a, b] (a <= b componentwise), without the margin. */
static double octave_extreme(const xs_fbm_t *n, int o, xs_vec3_t a, xs_vec3_t b, bool upper)
{
    axis_span_t sx, sy, sz;
    double f = n->freq[o];
    axis_span(a.x, b.x, f, &sx);
    axis_span(a.y, b.y, f, &sy);
    axis_span(a.z, b.z, f, &sz);
    if (sx.n > XS_FBM_BOUND_MAX_CELLS || sy.n > XS_FBM_BOUND_MAX_CELLS ||
        sz.n > XS_FBM_BOUND_MAX_CELLS || sx.n * sy.n * sz.n > XS_FBM_BOUND_MAX_CELLS)
        return upper ? 1.0 : -1.0;
    double wy_c[SPAN_CACHE][2], wz_c[SPAN_CACHE][2];
    for (int64_t j = 0; j < sy.n && j < SPAN_CACHE; j++)
        piece_weights(&sy, sy.c0 + (int32_t)j, wy_c[j]);
    for (int64_t k = 0; k < sz.n && k < SPAN_CACHE; k++)
        piece_weights(&sz, sz.c0 + (int32_t)k, wz_c[k]);
    uint32_t key = n->seed[o];
    double mx = -INFINITY, mn = INFINITY;
    for (int64_t i = 0; i < sx.n; i++) {
        double wx[2];
        int32_t cx = sx.c0 + (int32_t)i;
        piece_weights(&sx, cx, wx);
        for (int64_t j = 0; j < sy.n; j++) {
            double wy_s[2];
            int32_t cy = sy.c0 + (int32_t)j;
            const double *wy = wy_c[j < SPAN_CACHE ? j : 0];
            if (j >= SPAN_CACHE) {
                piece_weights(&sy, cy, wy_s);
                wy = wy_s;
            }
            for (int64_t k = 0; k < sz.n; k++) {
                double wz_s[2];
                int32_t cz = sz.c0 + (int32_t)k;
                const double *wz = wz_c[k < SPAN_CACHE ? k : 0];
                if (k >= SPAN_CACHE) {
                    piece_weights(&sz, cz, wz_s);
                    wz = wz_s;
                }
                piece_extremes(key, cx, cy, cz, wx, wy, wz, &mx, &mn);
            }
        }
    }
    return upper ? mx : mn;
}

/* Cloned for AVX2 like eval (the vertex lerps vectorise). */
__attribute__((target_clones("avx2", "default"))) double
xs_fbm_bound(const xs_fbm_t *n, xs_vec3_t lo, xs_vec3_t hi, bool upper)
{
    xs_vec3_t a = {fmin(lo.x, hi.x), fmin(lo.y, hi.y), fmin(lo.z, hi.z)};
    xs_vec3_t b = {fmax(lo.x, hi.x), fmax(lo.y, hi.y), fmax(lo.z, hi.z)};
    double sum = 0;
    for (int o = 0; o < n->octaves; o++) {
        double ext = octave_extreme(n, o, a, b, upper);
        ext += upper ? NOISE_BOUND_MARGIN : -NOISE_BOUND_MARGIN;
        sum += n->weight[o] * ext;
    }
    return sum;
}
