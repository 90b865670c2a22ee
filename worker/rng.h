/*
 * Counter-based random numbers: every random decision in the renderer is a pure function of
 * (scene seed, pixel x, pixel y, sample index, dimension). Nothing is carried between pixels
 * or threads, so any tiling, any thread count and any retry of a tile produce the same bits.
 *
 * A sampler holds the key of one pixel sample and a dimension counter; each draw hashes
 * (key, dimension) with a 64-bit finaliser and advances the counter. Paths consume
 * dimensions in a fixed order, so one sample can be replayed alone for debugging.
 *
 * Stratified dimensions. A sampler made for a pixel sample (xs_sampler_init_pixel) also
 * serves the decisions every path makes at fixed places (pixel position, and per vertex the
 * equiangular pick and distance, the free-flight channel and distance, the light choice and
 * point, roulette, the scattering direction and lobe: the XS_DIM_* layout below) from a
 * per-pixel scrambled Sobol sequence instead of independent numbers: sample i of a pixel is
 * point i of the sequence. Dimensions come in pairs (2j, 2j+1), each pair the first two Sobol
 * dimensions with the sample index shuffled and the values scrambled by a hash-based nested
 * uniform (Owen) scramble keyed by (pixel, pair) - the "padded 2D" construction of Burley,
 * "Practical Hash-based Owen Scrambling" (JCGT 2020), written from its description. Every
 * point of an Owen-scrambled sequence is uniform on the unit cube, so estimates stay
 * unbiased; the first 2^k samples of a pixel stratify every pair over 2^k cells, which is
 * what lowers the noise at a given spp. Draws whose count varies from path to path (tracking
 * collisions, ratio tracking, shadow rays) keep the independent counter stream. Everything is
 * still a pure function of (seed, stream, x, y, sample index, dimension).
 *
 * A sampler made from a bare key (xs_sampler_init) has no sequence: xs_sample_dim then draws
 * from the counter stream in call order, exactly as xs_sample_1d.
 */
#ifndef XS_WORKER_RNG_H
#define XS_WORKER_RNG_H

#include <stdint.h>

/* A strong 64-bit mixing function (the finaliser of splitmix64's output stage). */
static inline uint64_t xs_mix64(uint64_t z)
{
    z ^= z >> 30;
    z *= 0xbf58476d1ce4e5b9ull;
    z ^= z >> 27;
    z *= 0x94d049bb133111ebull;
    z ^= z >> 31;
    return z;
}

typedef struct xs_sampler {
    uint64_t key;   /* this sample's key: the counter stream */
    uint32_t dim;   /* counter stream position */
    uint64_t pixel; /* the pixel's scramble key (only with a sequence) */
    uint32_t index; /* sample index within the pixel */
    uint32_t base;  /* first stratified dimension of the current path vertex */
    int seq;        /* 1: stratified dimensions from the scrambled sequence */
    /* The last pair's scramble key and shuffled sample index (xs_sample_dim), shared by its
     * two dimensions: pair_id is the pair number plus one, 0 for none yet. */
    uint32_t pair_id, pair_index;
    uint64_t pair_key;
} xs_sampler_t;

/* The stratified dimension layout: the pixel position first, then XS_DIM_PER_VERTEX per path
 * vertex (offsets below, relative to xs_dim_vertex(depth)); vertices from XS_DIM_MAX_VERTEX on
 * use the counter stream. */
#define XS_DIM_PIXEL 0 /* x, y */
#define XS_DIM_EQUI 0  /* light pick, distance (equiangular) */
#define XS_DIM_FLIGHT_CHANNEL 2
#define XS_DIM_FLIGHT_DIST 3
#define XS_DIM_NEE_UV 4 /* point on the light: 4, 5 */
#define XS_DIM_NEE_PICK 6
#define XS_DIM_RR 7
#define XS_DIM_DIR 8 /* scattering direction: 8, 9 */
#define XS_DIM_LOBE 10
#define XS_DIM_EQUI_AREA 11 /* point on an area light for equiangular sampling (u; v: stream) */
#define XS_DIM_PER_VERTEX 12
#define XS_DIM_MAX_VERTEX 8

static inline uint32_t xs_dim_vertex(int depth)
{
    return 2u + (uint32_t)XS_DIM_PER_VERTEX * (uint32_t)depth;
}

/* Key of one pixel sample; `stream` separates independent uses (render, prepass, ...). */
static inline uint64_t xs_rng_key(uint64_t seed, uint32_t stream, uint32_t x, uint32_t y,
                                  uint32_t sample)
{
    uint64_t h = xs_mix64(seed ^ 0x9e3779b97f4a7c15ull);
    h = xs_mix64(h ^ (((uint64_t)stream << 32) | x));
    h = xs_mix64(h ^ (((uint64_t)y << 32) | sample));
    return h;
}

static inline void xs_sampler_init(xs_sampler_t *s, uint64_t key)
{
    s->key = key;
    s->dim = 0;
    s->pixel = 0;
    s->index = 0;
    s->base = 0;
    s->seq = 0;
    s->pair_id = 0;
}

/* Sample `sample` of pixel (x, y), with the stratified dimensions. */
static inline void xs_sampler_init_pixel(xs_sampler_t *s, uint64_t seed, uint32_t stream,
                                         uint32_t x, uint32_t y, uint32_t sample)
{
    xs_sampler_init(s, xs_rng_key(seed, stream, x, y, sample));
    s->pixel = xs_mix64(xs_rng_key(seed, stream, x, y, 0) ^ 0x243f6a8885a308d3ull);
    s->index = sample;
    s->seq = 1;
}

/* Sets the vertex whose stratified dimensions xs_sample_dim addresses. */
static inline void xs_sampler_at_vertex(xs_sampler_t *s, int depth)
{
    s->base = xs_dim_vertex(depth);
}

/* Uniform double in [0, 1): 53 random bits. */
static inline double xs_sample_1d(xs_sampler_t *s)
{
    uint64_t h = xs_mix64(s->key + 0x9e3779b97f4a7c15ull * (uint64_t)(++s->dim));
    return (double)(h >> 11) * 0x1.0p-53;
}

static inline uint32_t xs_reverse32(uint32_t v)
{
    v = ((v >> 1) & 0x55555555u) | ((v & 0x55555555u) << 1);
    v = ((v >> 2) & 0x33333333u) | ((v & 0x33333333u) << 2);
    v = ((v >> 4) & 0x0f0f0f0fu) | ((v & 0x0f0f0f0fu) << 4);
    v = ((v >> 8) & 0x00ff00ffu) | ((v & 0x00ff00ffu) << 8);
    return (v >> 16) | (v << 16);
}

/*
 * A nested uniform scramble of the 32-bit fraction v keyed by `key`: in bit-reversed order
 * (most significant digit lowest), adding a constant, multiplying by an odd number and
 * xoring with a multiple by an even number each change a bit only as a function of itself and
 * the bits below it, and each is a bijection, so each digit of the result is a key-dependent
 * permutation of that digit chosen by the digits above it: Owen's scramble, hashed.
 */
static inline uint32_t xs_owen32(uint32_t v, uint64_t key)
{
    uint64_t h1 = xs_mix64(key), h2 = xs_mix64(h1 ^ 0x6a09e667f3bcc909ull);
    v = xs_reverse32(v);
    v += (uint32_t)h1;
    v ^= v * ((uint32_t)(h1 >> 32) & ~1u);
    v *= (uint32_t)h2 | 1u;
    v ^= v * 0x9e3779b8u;
    v += (uint32_t)(h2 >> 32);
    v ^= v * 0x6c8e9cf4u;
    return xs_reverse32(v);
}

/* The second Sobol dimension (primitive polynomial x + 1, all m_k such that v_k = v_{k-1} xor
 * v_{k-1} / 2) of index i, as a 32-bit fraction; the first is xs_reverse32(i). Its direction
 * numbers are Pascal's triangle mod 2: fraction bit j (j = 0 the highest) is the xor of the
 * index bits k with C(k, j) odd, i.e. (Lucas) those k whose binary digits include j's. That
 * sum over supersets takes five shift-xor steps, one per bit of j, instead of a loop over the
 * 32 bits of i (this runs for every stratified draw). */
static inline uint32_t xs_sobol1(uint32_t i)
{
    i ^= (i >> 1) & 0x55555555u;
    i ^= (i >> 2) & 0x33333333u;
    i ^= (i >> 4) & 0x0f0f0f0fu;
    i ^= (i >> 8) & 0x00ff00ffu;
    i ^= (i >> 16) & 0x0000ffffu;
    return xs_reverse32(i);
}

/* Stratified dimension `base + off` of this sample (see the top of this file). */
static inline double xs_sample_dim(xs_sampler_t *s, uint32_t off)
{
    uint32_t d = s->base + off;
    if (!s->seq || d >= xs_dim_vertex(XS_DIM_MAX_VERTEX))
        return xs_sample_1d(s);
    uint32_t pid = (d >> 1) + 1;
    if (s->pair_id != pid) {
        s->pair_id = pid;
        s->pair_key = xs_mix64(s->pixel ^ (0xd1b54a32d192ed03ull * (uint64_t)pid));
        s->pair_index = xs_owen32(s->index, s->pair_key);
    }
    uint32_t i = s->pair_index;
    uint32_t v = (d & 1u) ? xs_sobol1(i) : xs_reverse32(i);
    v = xs_owen32(v, s->pair_key ^ (0x8cb92ba72f3d8dd7ull * (uint64_t)((d & 1u) + 1)));
    /* 32 stratified bits and 21 more random ones below them. */
    uint64_t low = xs_mix64(s->key ^ (0xa0761d6478bd642full * (uint64_t)(d + 1))) >> 43;
    return (double)(((uint64_t)v << 21) | low) * 0x1.0p-53;
}

#endif
