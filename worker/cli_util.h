/*
 * Small helpers shared by the xsworker subcommands: strict number parsing for flags and the
 * one way errors are printed ("xsworker: ..." on stderr).
 */
#ifndef XS_WORKER_CLI_UTIL_H
#define XS_WORKER_CLI_UTIL_H

#include <stdbool.h>

/* Prints "xsworker: <message>\n" to stderr and returns -1. */
int xs_cli_fail(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* Whole string is an integer in [lo, hi]: 0, else -1. */
int xs_cli_int(const char *s, long lo, long hi, int *out);
/* Exactly n comma-separated integers / finite doubles: 0, else -1. */
int xs_cli_ints(const char *s, int *out, int n);
int xs_cli_doubles(const char *s, double *out, int n);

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
