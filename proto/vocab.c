/*
 * The farm's vocabulary (see vocab.h): the name tables expanded from the X-macros, and one
 * lookup each way over them.
 */
#include "proto/vocab.h"

#include <stdio.h>
#include <string.h>

#define XS_VOCAB_NAME_(name, str) str,

const char *const xs_job_state_names[XS_JOB_N_STATES + 1] = {XS_JOB_STATE_MAP(XS_VOCAB_NAME_) NULL};
const char *const xs_tile_state_names[XS_TILE_N_STATES + 1] = {XS_TILE_STATE_MAP(XS_VOCAB_NAME_)
                                                                   NULL};
const char *const xs_mode_names[XS_N_MODES + 1] = {XS_MODE_MAP(XS_VOCAB_NAME_) NULL};
const char *const xs_op_names[XS_N_OPS + 1] = {XS_OP_MAP(XS_VOCAB_NAME_) NULL};
static const char *const batch_op_names[XS_BATCH_N_OPS + 1] = {XS_BATCH_OP_MAP(XS_VOCAB_NAME_)
                                                                   NULL};

/* names[v] for v in [0, n), else NULL. */
static const char *name_of(const char *const *names, int n, int v)
{
    return v >= 0 && v < n ? names[v] : NULL;
}

/* The index of name in names[0 .. n), or -1. */
static int parse(const char *const *names, int n, const char *name)
{
    for (int i = 0; name && i < n; i++)
        if (!strcmp(name, names[i]))
            return i;
    return -1;
}

const char *xs_job_state_name(int state)
{
    return name_of(xs_job_state_names, XS_JOB_N_STATES, state);
}

const char *xs_tile_state_name(int state)
{
    return name_of(xs_tile_state_names, XS_TILE_N_STATES, state);
}

const char *xs_mode_name(int mode)
{
    return name_of(xs_mode_names, XS_N_MODES, mode);
}

const char *xs_op_name(int op)
{
    return name_of(xs_op_names, XS_N_OPS, op);
}

const char *xs_batch_op_name(int op)
{
    return name_of(batch_op_names, XS_BATCH_N_OPS, op);
}

int xs_job_state_parse(const char *name)
{
    return parse(xs_job_state_names, XS_JOB_N_STATES, name);
}

int xs_tile_state_parse(const char *name)
{
    return parse(xs_tile_state_names, XS_TILE_N_STATES, name);
}

int xs_mode_parse(const char *name)
{
    return parse(xs_mode_names, XS_N_MODES, name);
}

int xs_op_parse(const char *name)
{
    return parse(xs_op_names, XS_N_OPS, name);
}

int xs_batch_op_parse(const char *name)
{
    return parse(batch_op_names, XS_BATCH_N_OPS, name);
}

char *xs_vocab_join(char *buf, size_t n, const char *const *names, const char *sep)
{
    size_t len = 0;
    if (n)
        buf[0] = '\0';
    for (int i = 0; names[i] && len < n; i++) {
        int k = snprintf(buf + len, n - len, "%s%s", i ? sep : "", names[i]);
        if (k < 0)
            break;
        len += (size_t)k;
    }
    return buf;
}
