/*
 * The farm's vocabulary: job states, tile states, render modes, XS operators, batch
 * operations and exit codes, each one X-macro table of (enum name, wire string) from which
 * the enum, the names and the parsers are made, so the three binaries cannot disagree on them.
 *
 * The wire strings are what the API sends and takes, what the job store keeps in its
 * columns, what render.json, the EXR attribute xs.mode and the command-line flags say: they
 * never change, and an enum is never stored or sent as a number. Code compares enums;
 * strings appear only where text crosses an edge (JSON, SQL, argv), and are read there once
 * with xs_*_parse.
 *
 * libc only, in the wire library (proto_wire_dep) that all three binaries link.
 */
#ifndef XS_PROTO_VOCAB_H
#define XS_PROTO_VOCAB_H

#include <stddef.h>

/* Job states, in the order of the store's counts and timings arrays. The state machine (which
 * moves are allowed) is the store's: daemon/store.h. */
#define XS_JOB_STATE_MAP(XX)                                                                       \
    XX(QUEUED, "queued")                                                                           \
    XX(PREPASS, "prepass")                                                                         \
    XX(RENDERING, "rendering")                                                                     \
    XX(STITCHING, "stitching")                                                                     \
    XX(PAUSED, "paused")                                                                           \
    XX(DONE, "done")                                                                               \
    XX(FAILED, "failed")                                                                           \
    XX(CANCELLED, "cancelled")

#define XS_TILE_STATE_MAP(XX)                                                                      \
    XX(QUEUED, "queued")                                                                           \
    XX(RENDERING, "rendering")                                                                     \
    XX(DONE, "done")                                                                               \
    XX(FAILED, "failed")

/* Render modes (README "Modes"; the sampling rule of each is proto/xsmap.h's). */
#define XS_MODE_MAP(XX)                                                                            \
    XX(GOLD, "gold")               /* max_spp everywhere */                                        \
    XX(XS, "xs")                   /* spp from the XS-map */                                       \
    XX(X, "x")                     /* spp from the X-map alone */                                  \
    XX(S, "s")                     /* spp from the saliency map alone */                           \
    XX(XS_ADAPTIVE, "xs-adaptive") /* XS with a pilot pass */

/* How X and S combine into XS. */
#define XS_OP_MAP(XX)                                                                              \
    XX(ADD, "add") /* wx X + ws S */                                                               \
    XX(MUL, "mul") /* X^wx S^ws */

/* What DELETE, POST .../pause, .../resume, .../retry and PATCH {"priority": P} do to each
 * job of a batch (daemon/batch.h). */
#define XS_BATCH_OP_MAP(XX)                                                                        \
    XX(CANCEL, "cancel")                                                                           \
    XX(PAUSE, "pause")                                                                             \
    XX(RESUME, "resume")                                                                           \
    XX(RETRY, "retry")                                                                             \
    XX(PRIORITY, "priority")

/* Exit codes of xsd, xsworker and xsclient: XX(name, code, meaning). */
#define XS_EXIT_MAP(XX)                                                                            \
    XX(OK, 0, "success")                                                                           \
    XX(FAILED, 1, "the job or render failed")                                                      \
    XX(USAGE, 2, "bad usage or input")                                                             \
    XX(UNREACHABLE, 3, "the daemon cannot be reached, or its socket folder is unsafe")

/* Each kind is a typed enum (so a switch over it is checked for every value) and a count. */
#define XS_VOCAB_ONE_(...) +1

typedef enum xs_job_state {
#define XS_JOB_STATE_ENUM_(name, str) XS_JOB_##name,
    XS_JOB_STATE_MAP(XS_JOB_STATE_ENUM_)
#undef XS_JOB_STATE_ENUM_
} xs_job_state_t;
enum { XS_JOB_N_STATES = 0 XS_JOB_STATE_MAP(XS_VOCAB_ONE_) };

typedef enum xs_tile_state {
#define XS_TILE_STATE_ENUM_(name, str) XS_TILE_##name,
    XS_TILE_STATE_MAP(XS_TILE_STATE_ENUM_)
#undef XS_TILE_STATE_ENUM_
} xs_tile_state_t;
enum { XS_TILE_N_STATES = 0 XS_TILE_STATE_MAP(XS_VOCAB_ONE_) };

typedef enum xs_mode {
#define XS_MODE_ENUM_(name, str) XS_MODE_##name,
    XS_MODE_MAP(XS_MODE_ENUM_)
#undef XS_MODE_ENUM_
} xs_mode_t;
enum { XS_N_MODES = 0 XS_MODE_MAP(XS_VOCAB_ONE_) };

typedef enum xs_op {
#define XS_OP_ENUM_(name, str) XS_OP_##name,
    XS_OP_MAP(XS_OP_ENUM_)
#undef XS_OP_ENUM_
} xs_op_t;
enum { XS_N_OPS = 0 XS_OP_MAP(XS_VOCAB_ONE_) };

typedef enum xs_batch_op {
#define XS_BATCH_OP_ENUM_(name, str) XS_BATCH_##name,
    XS_BATCH_OP_MAP(XS_BATCH_OP_ENUM_)
#undef XS_BATCH_OP_ENUM_
} xs_batch_op_t;
enum { XS_BATCH_N_OPS = 0 XS_BATCH_OP_MAP(XS_VOCAB_ONE_) };

enum {
#define XS_EXIT_ENUM_(name, code, what) XS_EXIT_##name = (code),
    XS_EXIT_MAP(XS_EXIT_ENUM_)
#undef XS_EXIT_ENUM_
};

/* The wire string of a value, or NULL when it is out of range. */
const char *xs_job_state_name(int state);
const char *xs_tile_state_name(int state);
const char *xs_mode_name(int mode);
const char *xs_op_name(int op);
const char *xs_batch_op_name(int op);

/* The value of a wire string (exact, case-sensitive), or -1 for anything else, NULL
 * included. */
int xs_job_state_parse(const char *name);
int xs_tile_state_parse(const char *name);
int xs_mode_parse(const char *name);
int xs_op_parse(const char *name);
int xs_batch_op_parse(const char *name);

/* The wire strings of a kind in enum order, NULL-terminated (for error messages that list
 * the allowed values and for the JSON field reader's enum fields). */
extern const char *const xs_job_state_names[XS_JOB_N_STATES + 1];
extern const char *const xs_tile_state_names[XS_TILE_N_STATES + 1];
extern const char *const xs_mode_names[XS_N_MODES + 1];
extern const char *const xs_op_names[XS_N_OPS + 1];

/* Writes names[0], sep, names[1] ... (a NULL-terminated list such as xs_mode_names) into
 * buf, cut to n bytes; returns buf. */
char *xs_vocab_join(char *buf, size_t n, const char *const *names, const char *sep);

/* Is the job state final (done, failed, cancelled)? */
static inline int xs_job_state_final(int state)
{
    return state == XS_JOB_DONE || state == XS_JOB_FAILED || state == XS_JOB_CANCELLED;
}

#endif
