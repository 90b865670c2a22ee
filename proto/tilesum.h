/*
 * Checksums of finished tile files, so that a tile damaged on disk after it was written (bit
 * rot, a careless hand, a half-restored backup) is found and rendered again instead of being
 * stitched. EXR validation alone misses damage to most header attributes and to bytes that
 * still decompress.
 *
 * The worker that wrote TILE.exr writes TILE.exr.sum next to it before it reports the tile
 * done: one line "xs-tilesum-1 fnv1a64 HEX SIZE" (FNV-1a, 64 bits, over the whole file, and
 * the file's size), written atomically (temporary name, fsync, rename). The daemon checks
 * the pair whenever it is about to trust a tile: on restart and before stitching. A tile
 * without a .sum, or whose bytes do not match it, is unsound. FNV-1a is not cryptographic:
 * it guards against accidents, not against someone who can write the state folder.
 */
#ifndef XS_PROTO_TILESUM_H
#define XS_PROTO_TILESUM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/error.h"

/* The FNV-1a 64 hash and size of a file's bytes. 0, or a negative errno with err naming it. */
int xs_tilesum_file(const char *path, uint64_t *hash, uint64_t *size, xs_error_t *err);

/* Writes path + ".sum" for the file at path. 0 or a negative code with err naming the file. */
int xs_tilesum_write(const char *path, xs_error_t *err);

/* True when path + ".sum" exists and matches path's bytes; otherwise false with why (a
 * sentence naming the file) filled. */
bool xs_tilesum_verify(const char *path, char *why, size_t why_len);

#endif
