/*
 * The row-parallel loop (see parallel.h).
 */
#include "worker/parallel.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>

#include "worker/render.h"

typedef struct loop {
    xs_row_fn fn;
    void *ctx;
    int n;
    _Atomic int next;
} loop_t;

static void *loop_main(void *arg)
{
    loop_t *l = arg;
    for (int r; (r = atomic_fetch_add(&l->next, 1)) < l->n;)
        l->fn(l->ctx, r);
    return NULL;
}

void xs_parallel_rows(int n_rows, int threads, xs_row_fn fn, void *ctx)
{
    loop_t l = {.fn = fn, .ctx = ctx, .n = n_rows};
    int n = threads > 0 ? threads : xs_cpu_count();
    if (n > n_rows)
        n = n_rows;
    pthread_t *t = n > 1 ? calloc((size_t)(n - 1), sizeof *t) : NULL;
    int started = 0;
    if (t)
        for (; started < n - 1; started++)
            if (pthread_create(&t[started], NULL, loop_main, &l) != 0)
                break;
    loop_main(&l); /* this thread helps too (and does everything if none started) */
    for (int i = 0; i < started; i++)
        pthread_join(t[i], NULL);
    free(t);
}
