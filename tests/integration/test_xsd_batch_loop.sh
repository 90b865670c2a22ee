#!/usr/bin/env bash
# The batch reads stay off the daemon's loop: with a 1000-job batch stored (paused, so nothing
# renders), GET /v1/batches/{id} (every job's object), GET /v1/batches (the summaries) and
# the batch controls are read in the thread pool on the store's read connection. Checked
# three ways while 48 such requests are hammered: (1) the loop-lag watchdog (--lag-ms 40)
# counts at most 8 slow loop turns (reads on the loop thread made 23-25 turns of 56-276 ms
# here; the pool version 0-2, preempted by the loaded machine); (2) a GET /v1/health sent meanwhile is answered within 1 s
# (worst with loop reads: 187-344 ms; pool: 10-133 ms, 273 under ASan: too noisy for a tight
# bound); (3) the pool-read counter on /metrics grew
# by one per batch request. The answers are still whole: 1000 jobs in batch order, the
# counts; a PATCH {priority} of the batch reads its jobs' states in the pool too, a chunk at a
# time; a SIGTERM with reads in flight answers each whole or 503 and exits 0.
. "$(dirname "$0")/xsd_lib.sh"

N=1000
GETS=${GETS:-24}
LAG_MS=${LAG_MS:-40}

metric() { api GET /metrics | sed -n "s/^$1 \\([0-9]*\\)$/\\1/p"; }

# probe_health PID: times GET /v1/health over and over while PID runs; sets $worst (the
# slowest answer, ms) and $probes (how many were sent).
probe_health() {
    local t ms
    worst=0
    probes=0
    while kill -0 "$1" 2>/dev/null; do
        t=$(curl -s --max-time 60 --unix-socket "$SOCK" -o /dev/null -w '%{time_total}' http://xsd/v1/health)
        ms=$(awk -v t="$t" 'BEGIN { printf "%d", t * 1000 }')
        [ "$ms" -gt "$worst" ] && worst=$ms
        probes=$((probes + 1))
        sleep 0.01
    done
}

start_xsd --workers 1 --max-jobs 1 --lag-ms "$LAG_MS" --max-batch-jobs "$N" || exit 1

seeds=$(seq -s, 1 "$N")
printf '{"name": "big", "base": {"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 1}, "film": {"width": 4, "height": 4}}, "sweep": {"field": "film.seed", "values": [%s]}}' \
    "$seeds" >"$TMP/big.json"
api POST /v1/batches -H 'Content-Type: application/json' --data-binary "@$TMP/big.json" >"$TMP/sub.json"
check "a $N-job batch: 201 $(head -c 200 "$TMP/sub.json")" test "$(status)" = 201
B=$(jget id <"$TMP/sub.json")
api POST "/v1/batches/$B/pause" >"$TMP/p.json"
check "pause: 200 $(head -c 300 "$TMP/p.json")" test "$(status)" = 200
paused_ok() {
    local b
    b=$(api GET "/v1/batches?limit=1")
    test "$(printf '%s' "$b" | jget batches.0.counts.paused)" -ge $((N - 20))
}
check "the batch is paused: $(api GET "/v1/batches?limit=1" | head -c 400)" wait_until 60 paused_ok

# The answers are whole.
api GET "/v1/batches/$B" >"$TMP/b.json"
check "GET /v1/batches/$B: 200" test "$(status)" = 200
check "... $N jobs" test "$(jget jobs.$((N - 1)).batch_index <"$TMP/b.json")" = $((N - 1))
check "... in batch order" test "$(jget jobs.500.name <"$TMP/b.json")" = "big-0500"
check "... counts total $N" test "$(jget counts.total <"$TMP/b.json")" = "$N"

# ---- hammer the batch reads, probe the loop ----
lag0=$(metric xsfarm_loop_lag_turns_total)
reads0=$(metric xsfarm_store_pool_reads_total)
lag_lines0=$(grep -c "loop lag" "$XSD_LOG")
(
    for i in $(seq "$GETS"); do
        curl -s --max-time 60 --unix-socket "$SOCK" -o /dev/null "http://xsd/v1/batches/$B"
        curl -s --max-time 60 --unix-socket "$SOCK" -o /dev/null "http://xsd/v1/batches"
    done
) &
hammer=$!
probe_health "$hammer"
wait "$hammer"
lag=$(($(metric xsfarm_loop_lag_turns_total) - lag0))
reads=$(($(metric xsfarm_store_pool_reads_total) - reads0))
echo "# $((2 * GETS)) batch reads: $lag loop turns over ${LAG_MS} ms, worst health latency ${worst} ms over $probes probes, $reads pool reads"
grep "loop lag" "$XSD_LOG" | tail -n +$((lag_lines0 + 1)) | head -5 | sed 's/^/# /'
# Allowed: a few slow turns that the loaded machine makes by preempting the loop thread.
check "at most 8 loop turns over ${LAG_MS} ms during $((2 * GETS)) batch reads (got $lag)" test "$lag" -le 8
# curl's own start-up on the loaded machine dominates this figure (it overlaps between the
# old and the new code), so the bound only catches a gross stall; the lag count decides.
check "health answered within 1000 ms while batches were read (worst ${worst} ms over $probes probes)" \
    test "$probes" -ge 1 -a "$worst" -le 1000
check "every batch read ran in the pool ($reads of $((2 * GETS)))" test "${reads:-0}" -ge $((2 * GETS))

# ---- a batch control reads the job rows in the pool too ----
# PATCH {priority} also checks each job's state before it changes it (a job finished since it
# was collected keeps its priority): those reads go to the pool too, one per chunk of 32 jobs,
# while the loop only writes the priorities. Checked by the pool-read counter (the job list,
# one read per chunk, the summary) and by the loop-lag watchdog and health probes meanwhile.
reads0=$(metric xsfarm_store_pool_reads_total)
lag0=$(metric xsfarm_loop_lag_turns_total)
(
    curl -s --max-time 60 --unix-socket "$SOCK" -X PATCH -o "$TMP/p.json" -w '%{http_code}' \
        --data-binary '{"priority": 3}' "http://xsd/v1/batches/$B" >"$TMP/p.code"
) &
patch=$!
probe_health "$patch"
wait "$patch"
lag=$(($(metric xsfarm_loop_lag_turns_total) - lag0))
reads=$(($(metric xsfarm_store_pool_reads_total) - reads0))
changed=$(jget changed <"$TMP/p.json")
echo "# PATCH of $N jobs: changed $changed, $reads pool reads, $lag loop turns over ${LAG_MS} ms, worst health latency ${worst} ms over $probes probes"
check "PATCH priority: 200 $(head -c 300 "$TMP/p.json")" test "$(cat "$TMP/p.code")" = 200
check "... changed the unfinished jobs ($changed)" test "${changed:-0}" -ge $((N - 20))
chunks=$(((${changed:-0} + 31) / 32))
check "the control read its jobs, each chunk of 32 and the summary in the pool (pool reads: $reads, want $((chunks + 2)))" \
    test "${reads:-0}" -ge $((chunks + 2))
check "at most 4 loop turns over ${LAG_MS} ms during the PATCH (got $lag)" test "$lag" -le 4
check "health answered within 1000 ms during the PATCH (worst ${worst} ms)" test "$worst" -le 1000
# Job 20, not job 0: the first few jobs may be done before the pause came (--max-jobs 1 runs
# them in batch order; "changed" allows 20), and a finished job keeps its priority.
for k in 20 500 $((N - 1)); do
    j=$(jget jobs.$k <"$TMP/sub.json")
    check "job $k ($j) has priority 3" test "$(api GET "/v1/jobs/$j" | jget priority)" = 3
done

# ---- SIGTERM with reads in flight ----
# Each read in flight is answered whole (200, the batch) or refused (503, shutting down), and
# the daemon exits 0; none is cut off mid-answer (curl exit 18: the server used to close a
# connection whose answer was still being written). A read that connected only after the
# listener closed (curl exit 7) was never in flight.
for i in $(seq 12); do
    (
        curl -s --max-time 60 --unix-socket "$SOCK" -o "$TMP/late-$i.json" -w '%{http_code}' \
            "http://xsd/v1/batches/$B" >"$TMP/late-$i.code"
        echo $? >"$TMP/late-$i.rc"
    ) &
done
# SIGTERM once the first reads have connected: the rest queue up behind them in the pool.
in_flight() { test "$(metric xsfarm_http_connections)" -ge 3; }
check "reads connected" wait_until 10 in_flight
stop_xsd
wait
whole=0
refused=0
late=0
for i in $(seq 12); do
    CHECKS=$((CHECKS + 1))
    rc=$(cat "$TMP/late-$i.rc")
    code=$(cat "$TMP/late-$i.code")
    if [ "$rc" = 0 ] && [ "$code" = 200 ]; then
        check "late read $i: the whole batch" test "$(jget jobs.$((N - 1)).batch_index <"$TMP/late-$i.json")" = $((N - 1))
        whole=$((whole + 1))
    elif [ "$rc" = 0 ] && [ "$code" = 503 ]; then
        check "late read $i: 503 says shutting down: $(cat "$TMP/late-$i.json")" \
            test "$(jget error.code <"$TMP/late-$i.json")" = shutting_down
        refused=$((refused + 1))
    elif [ "$rc" = 7 ]; then
        late=$((late + 1))
    else
        fail "late read $i: curl exit $rc, status $code, $(wc -c <"$TMP/late-$i.json" 2>/dev/null) bytes"
    fi
done
echo "# reads in flight at SIGTERM: $whole whole, $refused refused (503), $late not connected"
check "reads were in flight at SIGTERM ($whole whole, $refused refused)" test $((whole + refused)) -ge 1
check "no sanitizer report in the daemon's log" sh -c "! grep -qE 'Sanitizer|runtime error' '$XSD_LOG'"
finish
