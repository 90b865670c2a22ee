/*
 * Field paths into JSON documents: "scene.media[0].density.value", "render.max_spp". A path
 * is keys separated by dots, each key optionally followed by array indices in brackets; keys
 * are letters, digits, '_' and '-'. The batch expander (batch.c) uses them to say which field
 * of a job a sweep changes, and error messages use the same spelling, so a user can copy a
 * field name from an error into a sweep and back.
 *
 * xs_jsonpath_set replaces the value at the path (a copy of the given value). Missing object
 * keys along the way are created (as objects, the last one as the value), so a sweep may set
 * a field the base job left to its default; an array index must exist, and a key or index
 * applied to the wrong kind of value is an error. Pure functions: no I/O.
 */
#ifndef XS_PROTO_JSONPATH_H
#define XS_PROTO_JSONPATH_H

#include <stdbool.h>

#include "proto/error.h"

#define XS_JSONPATH_MAX 256 /* bytes of a path */

/* Checks the spelling of a path. field names the JSON field holding it, for the error. */
int xs_jsonpath_check(const char *path, const char *field, xs_error_t *err);

/* The value at path inside root (cJSON items, declared void * like scene.h), or NULL. */
const void *xs_jsonpath_get(const void *root, const char *path);

/* Sets the value at path inside root to a deep copy of value. field names the JSON field
 * holding the path, for errors (XS_EINVALID_FIELD, or XS_ENOMEM). */
int xs_jsonpath_set(void *root, const char *path, const void *value, const char *field,
                    xs_error_t *err);

/* True when field lies at or under path ("a.b" is under "a", "a[2].c" under "a[2]", "ab" is
 * not under "a"). */
bool xs_jsonpath_covers(const char *path, const char *field);

#endif
