/*
 * Small helpers shared by the xsworker subcommands: reading the options (proto/args.h) and the
 * one way errors are printed ("xsworker: ..." on stderr). Each subcommand gets its argv with
 * argv[0] its own name.
 */
#ifndef XS_WORKER_CLI_UTIL_H
#define XS_WORKER_CLI_UTIL_H

#include <stdbool.h>

#include "proto/args.h"

/* Prints "xsworker: <message>\n" to stderr and returns -1. */
int xs_cli_fail(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* Parses a subcommand's argv (argv[0] its name: "render") with proto/args.h. 0; XS_ARGS_HELP
 * after printing the help on stdout; or -1 after printing "xsworker: render: <error>". */
int xs_cli_args(const xs_args_spec_t *spec, int argc, char **argv, const char **pos, int *npos);
/* The same for a subcommand of at most one positional argument (what: "scene"), in *first
 * (NULL when none was given). */
int xs_cli_args_one(const xs_args_spec_t *spec, int argc, char **argv, const char *what,
                    const char **first);

/* Prints the world's precision warning (geometry.h), if any, as "xsworker: warning: ...". */
struct xs_world;
void xs_cli_warn_world(const struct xs_world *w);

/* True for codes that mean the input was bad (exit 2) rather than the render failing. */
int xs_cli_is_input_error(int code);

int xs_cli_render(int argc, char **argv);
int xs_cli_saliency(int argc, char **argv);
int xs_cli_prepass(int argc, char **argv);
int xs_cli_serve(int argc, char **argv);
int xs_cli_compare(int argc, char **argv);

#endif
