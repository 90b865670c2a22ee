/*
 * The `xsworker` command line (SCENE.md "Commands"). main.c is a thin wrapper so tests can
 * call the same entry point in-process.
 */
#ifndef XS_WORKER_CLI_H
#define XS_WORKER_CLI_H

/* Exit codes: XS_EXIT_*, shared by all three binaries (proto/vocab.h). */
#include "proto/vocab.h"

int xs_worker_main(int argc, char **argv);

#endif
