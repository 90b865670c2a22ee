/*
 * The work meter: per-thread counters of the renderer's costly operations, so that the
 * prepass can measure what a sample costs by counting the work it does (prepass.h: the cost
 * channel) instead of guessing it from the medium or timing it with a clock, which would make
 * the cost map, and with it the job's tiles, change from run to run.
 *
 * The counters are incremented by the operations themselves: xs_geom_intersect and
 * xs_geom_occluded (one per ray that reaches Embree), xs_dda_next (one per majorant-grid
 * segment yielded) and xs_density_eval (one per lookup, and the field's modelled cost in
 * quarter nanoseconds, xs_density_eval_cost_ns). They only count: no result, random number or
 * decision depends on them. Each thread owns its counters (initial-exec TLS: an increment is a
 * plain add), so counting costs no synchronisation and the difference of a thread's counters
 * around a piece of work is exactly that work's count, whatever other threads do.
 *
 * Work done on threads the caller does not run (the light tracer starts its own) is reached
 * through xs_work_exited: a thread's counters are added to a process-wide total when it
 * exits, so the total's difference around "start threads, join them" is their work, provided
 * no other counted thread exits meanwhile (the prepass runs its stages one after another).
 */
#ifndef XS_WORKER_WORKMETER_H
#define XS_WORKER_WORKMETER_H

#include <stdbool.h>
#include <stdint.h>

typedef struct xs_work {
    uint64_t isect;     /* closest-hit rays */
    uint64_t occl;      /* shadow (any-hit) rays */
    uint64_t dda;       /* majorant-grid segments walked */
    uint64_t density;   /* density lookups */
    uint64_t density_q; /* their modelled cost, in units of 1/4 ns */
} xs_work_t;

extern __thread xs_work_t xs_work_tls __attribute__((tls_model("initial-exec")));
extern __thread bool xs_work_tls_registered __attribute__((tls_model("initial-exec")));

/* Arranges for this thread's counters to join the process total when it exits. */
void xs_work__register(void);

/* This thread's counters (registered on first use). */
static inline xs_work_t *xs_work_here(void)
{
    if (__builtin_expect(!xs_work_tls_registered, 0))
        xs_work__register();
    return &xs_work_tls;
}

/* The sum of the counters of every thread that has exited so far. */
void xs_work_exited(xs_work_t *out);

/* d = b - a, field by field. */
static inline void xs_work_diff(const xs_work_t *b, const xs_work_t *a, xs_work_t *d)
{
    d->isect = b->isect - a->isect;
    d->occl = b->occl - a->occl;
    d->dda = b->dda - a->dda;
    d->density = b->density - a->density;
    d->density_q = b->density_q - a->density_q;
}

#endif
