/*
 * Names shared between the files of xsclient (client/), and nowhere else.
 *
 * The pieces, bottom up: http_client.h moves bytes; api.c turns one call to xsd into an
 * answer or an exit code with a message; job.c reads the daemon's job object; show.c and
 * progress.c print jobs for people; follow.c watches a job until it ends; commands.c holds
 * the subcommands; cli.c parses the global flags and dispatches.
 *
 * Exit codes are the user contract of SCENE.md: 0 success, 1 the job failed (or the daemon
 * refused an operation on an existing job), 2 bad usage or input, 3 the daemon could not be
 * reached. Every function below that returns an exit code has already printed why.
 */
#ifndef XSC_INTERNAL_H
#define XSC_INTERNAL_H

#include <limits.h>
#include <stdbool.h>
#include <stdio.h>

#include <cjson/cJSON.h>

#include "client/http_client.h"
#include "proto/args.h"

#define XSC_VERSION "0.1.0"

/* Exit codes: XS_EXIT_* of proto/vocab.h, the same in all three binaries. */
#include "proto/vocab.h"

/* Everything a command needs to talk to the daemon, from the global flags and environment. */
typedef struct xsc_ctx {
    const char *server_arg;   /* --server, borrowed from argv */
    const char *token_file;   /* --token-file, borrowed from argv */
    const char *timeout_arg;  /* --timeout, borrowed from argv */
    bool json;                /* --json */
    int timeout_ms;           /* --timeout, default 30 s */
    xsc_http_target_t target; /* resolved by xsc_args_parse */
    bool default_target;      /* neither --server nor XSFARM_SERVER: the daemon's default */
    char *auth;               /* "Authorization: Bearer ..." or NULL */
} xsc_ctx_t;

/* Prints "xsclient: <message>" on stderr; returns XS_EXIT_USAGE. */
int xsc_usage_error(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
/* Prints "xsclient: <message>" on stderr; returns nothing. */
void xsc_say(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* ---- cli.c: flags ---- */

/* Parses one command's arguments (argv[0] is the command's name) with proto/args.h: its own
 * flags (a table ended by a zero row) and the global flags wherever they appear. A "-5" is a
 * positional argument (`xsclient priority ID -5`). Positional arguments are stored in *pos (a
 * malloc'd array of borrowed pointers, caller frees, also on failure) and counted in *npos,
 * which must lie in [min_pos, max_pos] (max_pos < 0: no limit). Then resolves the server and
 * the token. Returns 0 to go on, XSC_ARGS_HELP after printing the command's help for --help,
 * or an exit code. */
#define XSC_ARGS_HELP (-1)
int xsc_args_parse(xsc_ctx_t *ctx, int argc, char **argv, const xs_args_opt_t *flags,
                   const char *usage, int min_pos, int max_pos, const char ***pos, int *npos);

/* Strict number parsing for flag values (proto/args.h's wording); on failure prints
 * "xsclient: --flag: ..." and returns XS_EXIT_USAGE. */
int xsc_parse_int(const char *flag, const char *s, long lo, long hi, long *out);
int xsc_parse_doubles(const char *flag, const char *s, double *out, int n);

/* ---- api.c: one call to the daemon ---- */

typedef struct xsc_call {
    const char *method;
    const char *path;         /* already escaped (see xsc_api_job_path) */
    const char *body;         /* JSON, or NULL */
    xsc_http_body_cb on_body; /* for streamed 2xx bodies, or NULL */
    void *ud;
    int timeout_ms;     /* 0: the context's timeout; < 0: none */
    const char *job_id; /* the job this call is about, for messages; may be NULL */
} xsc_call_t;

/* Sends the call. 0 when an answer came (any status, in *resp), else a negative errno with
 * nothing printed, so that callers who retry can stay quiet, or the positive value on_body
 * stopped the transfer with. */
int xsc_api_send(const xsc_ctx_t *ctx, const xsc_call_t *call, xsc_http_response_t *resp);

/* Prints why the daemon could not be reached (err from xsc_api_send); returns 3. */
int xsc_api_unreachable(const xsc_ctx_t *ctx, int err, const xsc_http_response_t *resp);

/* Prints the error answer in resp the way a user can act on it and returns its exit code:
 * 400/413 → 2 with the server's message (which names the field), 404 → 2 ("no such job ID"
 * when the call names a job; but 1 with the daemon's message when the job exists and only the
 * thing under it does not, like a gold job's maps: this asks the daemon), 401 → 2 with a hint
 * about the token, 409/429/5xx → 1, 503 → 3. */
int xsc_api_error(const xsc_ctx_t *ctx, const xsc_call_t *call, const xsc_http_response_t *resp);

/* The daemon's sentence for an error answer, "field: message" style (or what came, when it
 * is not the daemon's JSON), into buf. */
void xsc_api_error_message(const xsc_http_response_t *resp, char *buf, size_t cap);

/* Send, then: a transport failure → xsc_api_unreachable; a non-2xx → xsc_api_error; a 2xx
 * with a JSON body → 0 with *out (caller deletes; may be NULL when out is NULL). When raw is
 * not NULL it receives the body text as sent (caller frees). */
int xsc_api_json(xsc_ctx_t *ctx, const xsc_call_t *call, cJSON **out, char **raw);

/* "/v1/jobs/<escaped id><suffix>" into buf. 0, or XS_EXIT_USAGE for an empty or huge id. */
int xsc_api_job_path(char *buf, size_t cap, const char *id, const char *suffix);

/* ---- job.c: the daemon's job object ---- */

typedef struct xsc_job {
    char id[64];
    char name[256];
    char state[32];
    char mode[32];
    char op[16];
    char error[1024];
    long priority; /* any value is valid; XSC_JOB_NO_PRIORITY when unknown */
    long width, height, max_spp, min_spp, workers, worker_restarts;
    double weights[2];
    long tiles_total, tiles_done, tiles_failed, tiles_rendering, tiles_queued;
    double samples_total, samples_done;
    double samples_per_second, eta_seconds;               /* < 0: unknown */
    double created, started, finished;                    /* < 0: not yet (null) */
    double t_queued, t_prepass, t_rendering, t_stitching; /* < 0: unknown */
} xsc_job_t;

#define XSC_JOB_NO_PRIORITY LONG_MIN

/* Everything unknown: numbers -1 (priority XSC_JOB_NO_PRIORITY), strings empty. */
void xsc_job_init(xsc_job_t *job);
/* Copies every field present in obj (a job object, or a part of one) into job. */
void xsc_job_merge(xsc_job_t *job, const cJSON *obj);
/* Only the progress fields (tiles, samples, rate, ETA), for tile events whose "state" is the
 * tile's, not the job's. */
void xsc_job_merge_progress(xsc_job_t *job, const cJSON *obj);
/* done, failed or cancelled. */
bool xsc_job_state_final(const char *state);
/* Fraction done in [0, 1] from samples (or tiles when samples are unknown), or -1. */
double xsc_job_fraction(const xsc_job_t *job);

/* ---- show.c: jobs for people ---- */

/* "850 ms", "12.3 s", "4 min 05 s", "2 h 03 min". */
void xsc_fmt_duration(char *buf, size_t cap, double seconds);
/* "0:42", "12:05", "1:02:03" (ETA style). */
void xsc_fmt_clock(char *buf, size_t cap, double seconds);
/* "950", "123.5k", "12.3M", "1.2G". */
void xsc_fmt_count(char *buf, size_t cap, double v);
/* A Unix time as local "2025-12-12 01:40:00", or "-" when < 0. */
void xsc_fmt_time(char *buf, size_t cap, double t);

/* The multi-line summary of `xsclient status`. */
void xsc_show_status(FILE *fp, const xsc_job_t *job);
/* The table of `xsclient list`: a header, then one row per job. */
void xsc_show_list_header(FILE *fp);
void xsc_show_list_row(FILE *fp, const xsc_job_t *job);

/* ---- progress.c: progress while waiting ---- */

typedef struct xsc_progress {
    FILE *fp;
    bool tty;            /* redraw one line in place; else print a line per change */
    bool drawn;          /* a bar is on screen and the cursor is at its end */
    char last_state[32]; /* what the last plain line said, to print only changes */
    long last_done, last_failed, last_total;
} xsc_progress_t;

/* fp is the stream to draw on (stderr); a terminal gets a bar, anything else plain lines. */
void xsc_progress_init(xsc_progress_t *p, FILE *fp);
void xsc_progress_update(xsc_progress_t *p, const xsc_job_t *job);
/* Prints a message on a line of its own, clearing the bar first. */
void xsc_progress_note(xsc_progress_t *p, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
/* Takes the bar off the screen (before an error message); the next update redraws it. */
void xsc_progress_clear(xsc_progress_t *p);
/* The job reached a final state: a last update, and on a terminal the bar's line is ended so
 * that it stays on screen. */
void xsc_progress_end(xsc_progress_t *p, const xsc_job_t *job);

/* ---- follow.c: watching a job until it ends ---- */

/* Follows job id until it is done, failed or cancelled, drawing on prog (may be NULL), and
 * leaves the last known job in *job. Streams /events, falls back to polling when the daemon
 * has no event stream, and rides out a daemon restart for up to the context's timeout.
 * Returns 0 when the job reached a final state (whatever it is), else an exit code. */
int xsc_follow(xsc_ctx_t *ctx, const char *id, xsc_progress_t *prog, xsc_job_t *job);

/* ---- commands.c ---- */

typedef int (*xsc_command_fn)(xsc_ctx_t *ctx, int argc, char **argv);

typedef struct xsc_command {
    const char *name;
    xsc_command_fn run;
    const char *usage; /* the arguments after the name */
    const char *help;  /* one line */
} xsc_command_t;

/* The subcommands, ended by a zero entry. */
extern const xsc_command_t xsc_commands[];

/* ---- commands.c: pieces the commands share ---- */

/* The flags a job is made of, as given (strings, validated in xsc_build_job). */
typedef struct xsc_job_flags {
    const char *mode, *op, *name, *max_spp, *min_spp, *weights, *priority, *width, *height;
} xsc_job_flags_t;

/* The job flags, shared by submit and batch (clang-format would mangle the table). */
/* clang-format off */
#define XSC_JOB_FLAGS(jf)                                                                  \
    {"--mode", NULL, XS_ARGS_STRING, &(jf).mode, 0, 0, "M", "gold|xs|x|s|xs-adaptive"},   \
    {"--op", NULL, XS_ARGS_STRING, &(jf).op, 0, 0, "OP", "add|mul"},                      \
    {"--max-spp", NULL, XS_ARGS_STRING, &(jf).max_spp, 0, 0, "N", "most samples"},        \
    {"--min-spp", NULL, XS_ARGS_STRING, &(jf).min_spp, 0, 0, "N", "least samples"},       \
    {"--weights", NULL, XS_ARGS_STRING, &(jf).weights, 0, 0, "WX,WS", "XS weights"},      \
    {"--priority", NULL, XS_ARGS_STRING, &(jf).priority, 0, 0, "P", "higher runs first"}, \
    {"--width", NULL, XS_ARGS_STRING, &(jf).width, 0, 0, "W", "film width"},              \
    {"--height", NULL, XS_ARGS_STRING, &(jf).height, 0, 0, "H", "film height"}
/* clang-format on */

#define XSC_JOB_USAGE                                                                              \
    "[--mode gold|xs|x|s|xs-adaptive] [--max-spp N] [--min-spp N] [--weights WX,WS] "              \
    "[--op add|mul] [--priority P] [--width W] [--height H]"

/* Reads a whole file ("-" is stdin). 0 or an exit code. */
int xsc_read_file(const char *file, char **text, size_t *len);
/* The body of POST /v1/jobs: the scene inline from scene_file, or scene_path for the daemon
 * to read; render and film only as far as flags were given. 0 or an exit code. */
int xsc_build_job(const xsc_job_flags_t *jf, const char *scene_file, const char *scene_path,
                  char **body);
/* Prints a JSON answer as the daemon sent it, ending the line. */
void xsc_print_raw(const char *raw);
/* Fails early, before a long wait, when OUT could never be written. */
int xsc_check_output(const char *flag, const char *out);
/* GET /v1/jobs/ID<suffix> into out ("-" for stdout), written whole or not at all. */
int xsc_download(xsc_ctx_t *ctx, const char *id, const char *suffix, const char *out);

/* ---- cmd_batch.c ---- */

#define XSC_BATCH_USAGE "FILE... " XSC_JOB_USAGE " [--name N] [--wait] [-o DIR]"
int xsc_cmd_batch(xsc_ctx_t *ctx, int argc, char **argv);
/* Waits for batch id to end (progress on stderr); 0 when every job is done (then, with dir,
 * each result is written to DIR/NAME.exr), 1 naming each job that is not, or an exit code. */
int xsc_batch_follow(xsc_ctx_t *ctx, const char *id, const char *dir);
/* method (GET: status, DELETE: cancel, POST with suffix /pause, /resume, /retry, PATCH with a
 * priority body) on batch id, then its summary and jobs (or the JSON) printed. */
int xsc_batch_op(xsc_ctx_t *ctx, const char *id, const char *method, const char *suffix,
                 const char *body);

#endif
