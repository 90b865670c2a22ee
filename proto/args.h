/*
 * The command line of xsd, xsworker and xsclient: one parser over a table of options, so an
 * option is spelled, typed, checked and explained the same way in all three binaries.
 *
 * A table row names an option ("--max-spp", optionally a short alias "-o"), the type of its
 * value, where the value goes and one line of help. xs_args_parse walks argv once, in order:
 *   --opt VALUE and --opt=VALUE    (a short alias takes only the first form: -o OUT.exr)
 *   --flag                         a boolean; --flag=true|false|yes|no|1|0 also works
 *   --                             ends the options: everything after it is positional
 *   -h, --help                     stops at once and returns XS_ARGS_HELP (see xs_args_help)
 * Anything else that starts with '-' (and is not "-" alone, which names stdin or stdout) is
 * an unknown option. Each value is converted and range-checked as it is read.
 *
 * Errors are XS_EUSAGE with err->field the option as the user spelled it and a message a
 * user can act on, the same wording in every binary (the caller prefixes its own name):
 *   unknown flag --frob (see xsworker render --help)
 *   --max-spp: needs a value
 *   --max-spp: must be an integer in 1..65535, got "lots"
 *   --timeout: must be a number in 0.001..86400, got "soon"
 *   --max-body: must be a byte count (e.g. 65536, 64K, 64M) in 1024..1000000000000, got "x"
 *   --quiet: must be true or false, got "maybe"
 *   --state: given more than 32 times
 *   unexpected argument "extra" (see xsd --help)
 * Pure: no I/O except xs_args_help's, no allocation except XS_ARGS_COPY's copies.
 */
#ifndef XS_PROTO_ARGS_H
#define XS_PROTO_ARGS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

#include "proto/error.h"

/* xs_args_parse's answer when -h or --help was given: print xs_args_help, exit 0. */
#define XS_ARGS_HELP 1

typedef enum xs_args_type {
    XS_ARGS_BOOL,   /* bool *: true, or the value given with '=' */
    XS_ARGS_STRING, /* const char **: the value, borrowed from argv */
    XS_ARGS_COPY,   /* char **: a malloc'd copy of the value (the old one freed); not empty */
    XS_ARGS_LIST,   /* xs_args_list_t *: every value given, in order (the option may repeat) */
    XS_ARGS_INT,    /* int *: an integer in [min, max] */
    XS_ARGS_DOUBLE, /* double *: a finite number in [min, max] */
    XS_ARGS_BYTES,  /* size_t *: a whole byte count in [min, max]: 65536, 64K, 64M, 1G, 2GiB */
} xs_args_type_t;

#define XS_ARGS_LIST_MAX 32
typedef struct xs_args_list {
    const char *v[XS_ARGS_LIST_MAX]; /* borrowed from argv */
    int n;
} xs_args_list_t;

typedef struct xs_args_opt {
    const char *name;  /* "--max-spp"; NULL ends a table */
    const char *alias; /* "-o", or NULL */
    xs_args_type_t type;
    void *dest;          /* of the type's kind above; borrowed, written as options are read */
    double min, max;     /* XS_ARGS_INT, _DOUBLE and _BYTES */
    const char *metavar; /* the value's name in the help ("N", "FILE"); NULL: "V" */
    const char *help;    /* one line for xs_args_help; NULL: not listed */
} xs_args_opt_t;

enum {
    /* "-5" is a positional argument, not an option (`xsclient priority ID -5`). */
    XS_ARGS_NEGATIVE_POSITIONAL = 1 << 0,
    /* The first positional argument ends the options: it and everything after it are
     * positional, to be parsed by a subcommand (`xsclient --json status ID`). */
    XS_ARGS_STOP_AT_POSITIONAL = 1 << 1,
};

typedef struct xs_args_spec {
    const char *prog;          /* "xsworker render": in the help and in the hints of errors */
    const char *synopsis;      /* what the usage line shows after prog: "SCENE -o OUT.exr [...]" */
    const xs_args_opt_t *opts; /* ended by a row whose name is NULL; may be NULL */
    const xs_args_opt_t *more; /* a second table (xsclient's global flags), or NULL */
    const char *more_title;    /* its heading in the help: "global flags" */
    const char *notes;         /* text printed after the options in the help, or NULL */
    int max_pos;               /* most positional arguments; < 0: no limit */
    unsigned flags;            /* XS_ARGS_NEGATIVE_POSITIONAL | XS_ARGS_STOP_AT_POSITIONAL */
} xs_args_spec_t;

/*
 * Parses argv[1 .. argc) against spec (argv[0] is the program or subcommand name and is
 * skipped). Positional arguments are stored, borrowed, in pos (room for argc entries) and
 * counted in *npos. Returns 0, XS_ARGS_HELP, or XS_EUSAGE with err filled (see above; values
 * read before the error have been stored). The caller checks how few positionals it needs.
 */
int xs_args_parse(const xs_args_spec_t *spec, int argc, char **argv, const char **pos, int *npos,
                  xs_error_t *err);

/* Stores one value into o's destination, as xs_args_parse does; where names it in the error
 * ("--workers", or "xsd.conf:3" for a config file line). value NULL is allowed for
 * XS_ARGS_BOOL only (true). 0, XS_EUSAGE or XS_ENOMEM. */
int xs_args_set(const xs_args_opt_t *o, const char *value, const char *where, xs_error_t *err);

/* The row whose name (or alias) is name, in opts then more (either may be NULL), or NULL. */
const xs_args_opt_t *xs_args_find(const xs_args_opt_t *opts, const xs_args_opt_t *more,
                                  const char *name);

/* Prints "usage: PROG SYNOPSIS", one line per option with help, more's under its title, and
 * the notes. */
void xs_args_help(const xs_args_spec_t *spec, FILE *fp);

/* Strict conversions for values that are not a table row's (a positional priority, a list
 * of weights). what names the value in the error, as `where` above. */
int xs_args_long(const char *what, const char *s, long lo, long hi, long *out, xs_error_t *err);
/* Exactly n comma-separated finite numbers: "0.5,0.5". */
int xs_args_doubles(const char *what, const char *s, double *out, int n, xs_error_t *err);
/* Exactly n comma-separated integers, each in [lo, hi]: "0,0,64,64". */
int xs_args_ints(const char *what, const char *s, int *out, int n, long lo, long hi,
                 xs_error_t *err);

#endif
