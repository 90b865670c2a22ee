/*
 * A minimal assertion kit for xsfarm's C tests. Each check prints the expression and both
 * values on failure (libuv's test/task.h style) and counts; XS_TEST_MAIN's program exits 1 if
 * any check failed, 77 if the test skipped itself (with a reason), 0 otherwise.
 */
#ifndef XS_TEST_H
#define XS_TEST_H

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int xs_test_failures;
static int xs_test_checks;

#define XS_CHECK(cond)                                                                             \
    do {                                                                                           \
        xs_test_checks++;                                                                          \
        if (!(cond)) {                                                                             \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);               \
            xs_test_failures++;                                                                    \
        }                                                                                          \
    } while (0)

#define XS_CHECK_INT(a, b)                                                                         \
    do {                                                                                           \
        long long xs_a_ = (long long)(a), xs_b_ = (long long)(b);                                  \
        xs_test_checks++;                                                                          \
        if (xs_a_ != xs_b_) {                                                                      \
            fprintf(stderr, "%s:%d: %s == %s failed: %lld != %lld\n", __FILE__, __LINE__, #a, #b,  \
                    xs_a_, xs_b_);                                                                 \
            xs_test_failures++;                                                                    \
        }                                                                                          \
    } while (0)

/* |a - b| <= tol */
#define XS_CHECK_NEAR(a, b, tol)                                                                   \
    do {                                                                                           \
        double xs_a_ = (double)(a), xs_b_ = (double)(b), xs_t_ = (double)(tol);                    \
        xs_test_checks++;                                                                          \
        if (!(fabs(xs_a_ - xs_b_) <= xs_t_)) {                                                     \
            fprintf(stderr, "%s:%d: %s ~ %s failed: %.9g vs %.9g (diff %.3g > tol %.3g)\n",        \
                    __FILE__, __LINE__, #a, #b, xs_a_, xs_b_, fabs(xs_a_ - xs_b_), xs_t_);         \
            xs_test_failures++;                                                                    \
        }                                                                                          \
    } while (0)

#define XS_CHECK_STR(a, b)                                                                         \
    do {                                                                                           \
        const char *xs_a_ = (a), *xs_b_ = (b);                                                     \
        xs_test_checks++;                                                                          \
        if (!xs_a_ || !xs_b_ || strcmp(xs_a_, xs_b_) != 0) {                                       \
            fprintf(stderr, "%s:%d: %s == %s failed: \"%s\" != \"%s\"\n", __FILE__, __LINE__, #a,  \
                    #b, xs_a_ ? xs_a_ : "(null)", xs_b_ ? xs_b_ : "(null)");                       \
            xs_test_failures++;                                                                    \
        }                                                                                          \
    } while (0)

/* haystack contains needle */
#define XS_CHECK_CONTAINS(hay, needle)                                                             \
    do {                                                                                           \
        const char *xs_h_ = (hay), *xs_n_ = (needle);                                              \
        xs_test_checks++;                                                                          \
        if (!xs_h_ || !strstr(xs_h_, xs_n_)) {                                                     \
            fprintf(stderr, "%s:%d: \"%s\" does not contain \"%s\"\n", __FILE__, __LINE__,         \
                    xs_h_ ? xs_h_ : "(null)", xs_n_);                                              \
            xs_test_failures++;                                                                    \
        }                                                                                          \
    } while (0)

#define XS_SKIP(...)                                                                               \
    do {                                                                                           \
        fprintf(stderr, "SKIP: " __VA_ARGS__);                                                     \
        fprintf(stderr, "\n");                                                                     \
        exit(77);                                                                                  \
    } while (0)

/* Runs a test function and reports it. */
#define XS_RUN(fn)                                                                                 \
    do {                                                                                           \
        int xs_before_ = xs_test_failures;                                                         \
        fn();                                                                                      \
        fprintf(stderr, "%s %s\n", xs_test_failures == xs_before_ ? "ok  " : "FAIL", #fn);         \
    } while (0)

/* The number of entries in a folder, "." and ".." aside; -1 when it cannot be read. The
 * atomic-write tests count them to find temporary files left behind. */
static inline int xs_test_dir_entries(const char *dir)
{
    DIR *d = opendir(dir);
    int n = 0;
    if (!d)
        return -1;
    for (struct dirent *e; (e = readdir(d));)
        n += strcmp(e->d_name, ".") && strcmp(e->d_name, "..");
    closedir(d);
    return n;
}

static inline int xs_test_finish(void)
{
    fprintf(stderr, "%d checks, %d failed\n", xs_test_checks, xs_test_failures);
    return xs_test_failures ? 1 : 0;
}

#endif
