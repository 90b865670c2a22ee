/*
 * Loop-turn timing (see looplag.h). A turn runs from one prepare callback to the next: the
 * part between prepare and check is the poll (waiting plus I/O callbacks), the part between
 * check and the next prepare is check, close, timer and idle callbacks. The idle-time metric
 * counts only the waiting, so busy = (now - t_prepare) - (idle_now - idle_prepare).
 */
#include "daemon/looplag.h"

#include <stdio.h>
#include <string.h>

static void on_check(uv_check_t *h)
{
    xs_looplag_t *lag = h->data;
    lag->t_check = uv_hrtime();
}

static void on_prepare(uv_prepare_t *h)
{
    xs_looplag_t *lag = h->data;
    uint64_t now = uv_hrtime();
    uint64_t idle = uv_metrics_idle_time(h->loop);
    if (lag->t_prepare) {
        uint64_t wall = now - lag->t_prepare;
        uint64_t waited = idle - lag->idle_prepare;
        uint64_t busy = wall > waited ? wall - waited : 0;
        if (busy > lag->threshold_ns) {
            uint64_t after_poll = lag->t_check > lag->t_prepare ? now - lag->t_check : 0;
            lag->turns_over++;
            if (busy > lag->worst_ns)
                lag->worst_ns = busy;
            fprintf(stderr,
                    "xsd: loop lag: one turn ran callbacks for %.1f ms (limit %.0f ms; "
                    "%.1f ms after the poll); %llu such turns so far\n",
                    (double)busy / 1e6, (double)lag->threshold_ns / 1e6, (double)after_poll / 1e6,
                    (unsigned long long)lag->turns_over);
        }
    }
    lag->t_prepare = now;
    lag->idle_prepare = idle;
}

int xs_looplag_start(xs_looplag_t *lag, uv_loop_t *loop, double threshold_ms)
{
    memset(lag, 0, sizeof *lag);
    if (threshold_ms <= 0)
        return 0;
    lag->threshold_ns = (uint64_t)(threshold_ms * 1e6);
    int rc = uv_prepare_init(loop, &lag->prepare);
    if (rc)
        return rc;
    lag->open_handles = 1;
    if ((rc = uv_check_init(loop, &lag->check)))
        return rc;
    lag->open_handles = 2;
    lag->prepare.data = lag->check.data = lag;
    uv_prepare_start(&lag->prepare, on_prepare);
    uv_check_start(&lag->check, on_check);
    uv_unref((uv_handle_t *)&lag->prepare);
    uv_unref((uv_handle_t *)&lag->check);
    return 0;
}

void xs_looplag_close(xs_looplag_t *lag)
{
    if (lag->open_handles >= 1 && !uv_is_closing((uv_handle_t *)&lag->prepare))
        uv_close((uv_handle_t *)&lag->prepare, NULL);
    if (lag->open_handles >= 2 && !uv_is_closing((uv_handle_t *)&lag->check))
        uv_close((uv_handle_t *)&lag->check, NULL);
}
