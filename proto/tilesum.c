/*
 * Tile checksums (see tilesum.h).
 */
#include "proto/tilesum.h"

#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "proto/fsutil.h"

#define FNV_OFFSET 0xcbf29ce484222325ull
#define FNV_PRIME 0x100000001b3ull

int xs_tilesum_file(const char *path, uint64_t *hash, uint64_t *size, xs_error_t *err)
{
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return xs_errno_fail(err, path, "cannot open", errno);
    uint64_t h = FNV_OFFSET, n = 0;
    unsigned char buf[65536];
    for (;;) {
        ssize_t got = read(fd, buf, sizeof buf);
        if (got < 0) {
            if (errno == EINTR)
                continue;
            int e = errno;
            close(fd);
            return xs_errno_fail(err, path, "cannot read", e);
        }
        if (got == 0)
            break;
        for (ssize_t i = 0; i < got; i++) {
            h ^= buf[i];
            h *= FNV_PRIME;
        }
        n += (uint64_t)got;
    }
    close(fd);
    *hash = h;
    *size = n;
    return 0;
}

int xs_tilesum_write(const char *path, xs_error_t *err)
{
    uint64_t h, n;
    int rc = xs_tilesum_file(path, &h, &n, err);
    if (rc)
        return rc;
    char sum[4200], line[128];
    if (snprintf(sum, sizeof sum, "%s.sum", path) >= (int)sizeof sum)
        return xs_error_set(err, XS_EINTERNAL, NULL, "%s: path too long", path);
    int len =
        snprintf(line, sizeof line, "xs-tilesum-1 fnv1a64 %016" PRIx64 " %" PRIu64 "\n", h, n);
    return xs_write_atomic(sum, line, (size_t)len, 0644, err);
}

bool xs_tilesum_verify(const char *path, char *why, size_t why_len)
{
    char sum[4200];
    snprintf(sum, sizeof sum, "%s.sum", path);
    FILE *f = fopen(sum, "r");
    if (!f) {
        snprintf(why, why_len, "%s: no checksum file (%s)", sum, strerror(errno));
        return false;
    }
    char line[128] = {0};
    bool got = fgets(line, sizeof line, f) != NULL;
    fclose(f);
    uint64_t want_h, want_n;
    if (!got ||
        sscanf(line, "xs-tilesum-1 fnv1a64 %16" SCNx64 " %" SCNu64, &want_h, &want_n) != 2) {
        snprintf(why, why_len, "%s: not a tile checksum line", sum);
        return false;
    }
    uint64_t h, n;
    xs_error_t err = {0};
    if (xs_tilesum_file(path, &h, &n, &err)) {
        snprintf(why, why_len, "%s", err.message);
        return false;
    }
    if (n != want_n || h != want_h) {
        snprintf(why, why_len,
                 "%s: the file does not match its checksum (%" PRIu64 " bytes, fnv1a64 %016" PRIx64
                 "; recorded %" PRIu64 " bytes, %016" PRIx64 ")",
                 path, n, h, want_n, want_h);
        return false;
    }
    return true;
}
