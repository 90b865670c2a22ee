/*
 * Field paths into JSON documents (see jsonpath.h). A path is walked one step at a time: a
 * step is a key (of an object) or an index (of an array); the spelling check and the walk
 * share one tokenizer, so a path that passes the check is walked exactly as it reads.
 */
#include "proto/jsonpath.h"

#include <cjson/cJSON.h>
#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct step {
    bool index;    /* [N] rather than a key */
    long n;        /* the index */
    char key[128]; /* the key */
} step_t;

static bool key_char(char c)
{
    return isalnum((unsigned char)c) || c == '_' || c == '-';
}

/* Reads the step at *p (after the first, keys follow a '.'); 1 with a step, 0 at the end,
 * -1 for a spelling error with a reason in why. */
static int next_step(const char **p, bool first, step_t *st, const char **why)
{
    const char *s = *p;
    if (!*s)
        return 0;
    if (*s == '[') {
        if (first) {
            *why = "must start with a key";
            return -1;
        }
        s++;
        if (!isdigit((unsigned char)*s)) {
            *why = "an index must be a whole number in brackets, like [0]";
            return -1;
        }
        long n = 0;
        while (isdigit((unsigned char)*s)) {
            n = n * 10 + (*s++ - '0');
            if (n > 100000000) {
                *why = "an index is too large";
                return -1;
            }
        }
        if (*s != ']') {
            *why = "an index must be a whole number in brackets, like [0]";
            return -1;
        }
        st->index = true;
        st->n = n;
        *p = s + 1;
        return 1;
    }
    if (!first) {
        if (*s != '.') {
            *why = "keys are separated by '.'";
            return -1;
        }
        s++;
    }
    size_t len = 0;
    while (key_char(s[len]))
        len++;
    if (len == 0) {
        *why = "a key must be letters, digits, '_' or '-'";
        return -1;
    }
    if (len >= sizeof st->key) {
        *why = "a key is too long";
        return -1;
    }
    st->index = false;
    memcpy(st->key, s, len);
    st->key[len] = 0;
    *p = s + len;
    return 1;
}

int xs_jsonpath_check(const char *path, const char *field, xs_error_t *err)
{
    if (!path || !path[0])
        return xs_error_set(err, XS_EINVALID_FIELD, field, "must be a non-empty field path");
    if (strlen(path) > XS_JSONPATH_MAX)
        return xs_error_set(err, XS_EINVALID_FIELD, field, "a field path is at most %d bytes",
                            XS_JSONPATH_MAX);
    const char *p = path, *why = NULL;
    step_t st;
    int r;
    bool first = true;
    while ((r = next_step(&p, first, &st, &why)) == 1)
        first = false;
    if (r < 0)
        return xs_error_set(err, XS_EINVALID_FIELD, field,
                            "\"%.200s\" is not a field path (%s; e.g. scene.media[0].sigma_s)",
                            path, why);
    return 0;
}

const void *xs_jsonpath_get(const void *root, const char *path)
{
    const cJSON *node = root;
    const char *p = path, *why = NULL;
    step_t st;
    bool first = true;
    int r;
    while (node && (r = next_step(&p, first, &st, &why)) == 1) {
        first = false;
        if (st.index)
            node = cJSON_IsArray(node) ? cJSON_GetArrayItem(node, (int)st.n) : NULL;
        else
            node = cJSON_IsObject(node) ? cJSON_GetObjectItemCaseSensitive(node, st.key) : NULL;
    }
    return node && !why ? node : NULL;
}

int xs_jsonpath_set(void *root, const char *path, const void *value, const char *field,
                    xs_error_t *err)
{
    int rc = xs_jsonpath_check(path, field, err);
    if (rc)
        return rc;
    cJSON *node = root, *copy = NULL;
    const char *p = path, *why = NULL;
    char done[XS_JSONPATH_MAX + 1] = ""; /* the part of the path walked so far */
    step_t st;
    bool first = true;
    while (next_step(&p, first, &st, &why) == 1) {
        bool last = *p == 0;
        size_t dl = strlen(done);
        if (st.index)
            snprintf(done + dl, sizeof done - dl, "[%ld]", st.n);
        else
            snprintf(done + dl, sizeof done - dl, "%s%s", first ? "" : ".", st.key);
        first = false;
        cJSON *child;
        if (st.index) {
            int size = cJSON_IsArray(node) ? cJSON_GetArraySize(node) : -1;
            if (size < 0)
                return xs_error_set(err, XS_EINVALID_FIELD, field,
                                    "\"%s\": %s is not an array in the job", path, done);
            if (st.n >= size)
                return xs_error_set(err, XS_EINVALID_FIELD, field,
                                    "\"%s\": %s does not exist (the array has %d elements)", path,
                                    done, size);
            child = cJSON_GetArrayItem(node, (int)st.n);
            if (last) {
                if (!(copy = cJSON_Duplicate(value, true)) ||
                    !cJSON_ReplaceItemInArray(node, (int)st.n, copy))
                    goto nomem;
                return 0;
            }
        } else {
            if (!cJSON_IsObject(node))
                return xs_error_set(err, XS_EINVALID_FIELD, field,
                                    "\"%s\": %s is inside something that is not an object", path,
                                    done);
            child = cJSON_GetObjectItemCaseSensitive(node, st.key);
            if (last) {
                if (!(copy = cJSON_Duplicate(value, true)))
                    goto nomem;
                bool ok = child ? cJSON_ReplaceItemInObjectCaseSensitive(node, st.key, copy)
                                : cJSON_AddItemToObject(node, st.key, copy);
                if (!ok)
                    goto nomem;
                return 0;
            }
            if (!child && !(child = cJSON_AddObjectToObject(node, st.key)))
                goto nomem;
        }
        node = child;
    }
    return xs_error_set(err, XS_EINTERNAL, field, "\"%s\": nothing to set", path);
nomem:
    cJSON_Delete(copy);
    return xs_error_set(err, XS_ENOMEM, field, "out of memory");
}

bool xs_jsonpath_covers(const char *path, const char *field)
{
    size_t n = strlen(path);
    return !strncmp(path, field, n) && (field[n] == 0 || field[n] == '.' || field[n] == '[');
}
