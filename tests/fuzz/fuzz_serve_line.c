/*
 * libFuzzer target for the worker's tile-protocol line parser (worker/serve_proto.c): one
 * input is one line as `xsworker serve` reads it with fgets, i.e. at most SERVE_LINE_MAX - 1
 * bytes up to the first NUL. An accepted line must give numbers in the documented ranges.
 */
#include <stdlib.h>
#include <string.h>

#include "worker/serve_proto.h"

#include "tests/fuzz/fuzz_support.h"

/* cli_serve.c's line buffer. */
#define LINE_MAX_BYTES 65536

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size >= LINE_MAX_BYTES)
        size = LINE_MAX_BYTES - 1;
    char *line = malloc(size + 1);
    FUZZ_CHECK(line != NULL);
    memcpy(line, data, size);
    line[size] = '\0';
    int tile = -1, rect[4] = {-1, -1, -1, -1}, attempt = -1;
    if (xs_serve_parse_assignment(line, &tile, rect, &attempt) == 0) {
        FUZZ_CHECK(tile >= 0 && tile < 10000000);
        FUZZ_CHECK(attempt >= 0 && attempt <= 1000000);
        for (int i = 0; i < 4; i++)
            FUZZ_CHECK(rect[i] >= 0 && rect[i] <= 1000000);
    }
    free(line);
    return 0;
}
