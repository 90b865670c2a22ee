/*
 * The work meter (see workmeter.h). A thread registers once, by setting a pthread key whose
 * destructor, run when the thread exits, adds its counters to the process-wide total.
 */
#include "workmeter.h"

#include <pthread.h>
#include <stdatomic.h>

__thread xs_work_t xs_work_tls __attribute__((tls_model("initial-exec")));
__thread bool xs_work_tls_registered __attribute__((tls_model("initial-exec")));

static pthread_once_t once = PTHREAD_ONCE_INIT;
static pthread_key_t key;
static bool key_ok;
static _Atomic uint64_t total[5];

static void on_exit_thread(void *p)
{
    (void)p;
    /* Key destructors run before the thread's TLS is released: the counters are still ours. */
    const xs_work_t *w = &xs_work_tls;
    atomic_fetch_add(&total[0], w->isect);
    atomic_fetch_add(&total[1], w->occl);
    atomic_fetch_add(&total[2], w->dda);
    atomic_fetch_add(&total[3], w->density);
    atomic_fetch_add(&total[4], w->density_q);
}

static void make_key(void)
{
    key_ok = pthread_key_create(&key, on_exit_thread) == 0;
}

void xs_work__register(void)
{
    xs_work_tls_registered = true;
    pthread_once(&once, make_key);
    if (key_ok)
        pthread_setspecific(key, &xs_work_tls); /* any non-NULL value arms the destructor */
}

void xs_work_exited(xs_work_t *out)
{
    out->isect = atomic_load(&total[0]);
    out->occl = atomic_load(&total[1]);
    out->dda = atomic_load(&total[2]);
    out->density = atomic_load(&total[3]);
    out->density_q = atomic_load(&total[4]);
}
