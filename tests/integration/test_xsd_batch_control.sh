#!/usr/bin/env bash
# Controls of a whole batch through a real xsd with real workers: `xsclient priority b-...`
# changes every unfinished job; `xsclient pause b-...` while one frame renders pauses every
# job and leaves no worker running, and nothing renders while paused; `xsclient resume b-...`
# lets all three finish done, bit-identical to `xsworker render` of each frame's scene; the
# answers count the jobs changed; 409 when no job applies (pause of a paused batch, retry of
# one that did not fail); retry of a batch with a failed frame re-queues that frame only;
# 404 naming the id for an unknown batch; a bad priority body names its field.
. "$(dirname "$0")/xsd_lib.sh"

X="$XSCLIENT"
export XSFARM_SERVER="unix:$SOCK"
SPP=1024
SEEDS="31 32 33"

start_xsd --workers 2 --max-jobs 1 || exit 1
printf '{"name": "ctl", "base": {"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": %d}}, "sweep": {"field": "film.seed", "values": [31, 32, 33]}}' \
    "$SPP" >"$TMP/ctl.json"
expect_ok "batch of three seeds" "$X" batch "$TMP/ctl.json"
B=$(head -n 1 "$TMP/out")
JOBS=$(grep '^j-' "$TMP/out")
check "batch id and three jobs: $(cat "$TMP/out")" test "${B#b-}" != "$B" -a "$(echo "$JOBS" | wc -l)" = 3

# ---- priority of every unfinished job ----
expect_ok "xsclient priority $B 7" "$X" priority "$B" 7
check "priority prints the count: $(cat "$TMP/out")" grep -q "(3 jobs changed)" "$TMP/out"
for j in $JOBS; do
    check "job $j has priority 7" test "$(api GET "/v1/jobs/$j" | jget priority)" = 7
done
api PATCH "/v1/batches/$B" --data-binary '{"priority": 2}' >"$TMP/p.json"
check "PATCH /v1/batches/$B: 200 $(cat "$TMP/p.json")" test "$(status)" = 200
check "... changed 3" test "$(jget changed <"$TMP/p.json")" = 3
check "... the batch object" test "$(jget id <"$TMP/p.json")" = "$B"
for j in $JOBS; do
    check "job $j has priority 2" test "$(api GET "/v1/jobs/$j" | jget priority)" = 2
done
api PATCH "/v1/batches/$B" --data-binary '{"priority": 1.5}' >"$TMP/p.json"
check "a bad priority: 400 $(cat "$TMP/p.json")" test "$(status)" = 400
check "... field priority" test "$(jget error.field <"$TMP/p.json")" = priority
check "... priorities unchanged" test "$(api GET "/v1/jobs/$(echo "$JOBS" | head -n 1)" | jget priority)" = 2

# ---- pause while a frame renders ----
rendering() {
    local b
    b=$(api GET "/v1/batches/$B")
    test "$(printf '%s' "$b" | jget tiles.done)" -ge 1 && test "$(printf '%s' "$b" | jget counts.done)" = 0
}
check "a tile of the first frame finishes: $(api GET "/v1/batches/$B")" wait_until 120 rendering
expect_ok "xsclient pause $B" "$X" pause "$B"
check "pause prints the batch paused: $(cat "$TMP/out")" grep -q "^$B paused.*(3 jobs changed)" "$TMP/out"
b=$(api GET "/v1/batches/$B")
check "batch state paused: $b" test "$(printf '%s' "$b" | jget state)" = paused
check "every job paused" test "$(printf '%s' "$b" | jget counts.paused)" = 3
no_workers() { test "$(api GET /v1/health | jget workers)" = 0; }
check "pause stops every worker" wait_until 10 no_workers
done_at_pause=$(api GET "/v1/batches/$B" | jget tiles.done)
sleep 1
check "nothing renders while paused" test "$(api GET "/v1/batches/$B" | jget tiles.done)" = "$done_at_pause"
check "still no worker" no_workers
api POST "/v1/batches/$B/pause" >"$TMP/p.json"
check "pausing a paused batch: 409 $(cat "$TMP/p.json")" test "$(status)" = 409
check "... says no job applies" grep -q "no queued, prepass or rendering job to pause" "$TMP/p.json"
expect_exit 1 "no failed job" "xsclient retry of a batch without failures: exit 1" "$X" retry "$B"

# ---- resume: all finish, the same bits ----
expect_ok "xsclient resume $B" "$X" resume "$B"
check "resume counts 3: $(cat "$TMP/out")" grep -q "(3 jobs changed)" "$TMP/out"
api POST "/v1/batches/$B/resume" >/dev/null
check "resuming it again: 409" test "$(status)" = 409
k=0
for v in $SEEDS; do
    "$JSONTOOL" set film.seed "$v" <"$ROOT/scene.json" >"$TMP/seed-$v.json"
    reference "$TMP/seed-$v.json" gold "$SPP" "$TMP/ref-$k.exr"
    k=$((k + 1))
done
mkdir -p "$TMP/out-dir"
expect_ok "xsclient wait $B -o DIR after resume" "$X" wait "$B" -o "$TMP/out-dir"
b=$(api GET "/v1/batches/$B")
check "batch done: $b" test "$(printf '%s' "$b" | jget state)" = done
check "three done" test "$(printf '%s' "$b" | jget counts.done)" = 3
for k in 0 1 2; do
    same_bits "$TMP/ref-$k.exr" "$TMP/out-dir/ctl-000$k.exr" "frame $k paused and resumed"
done
api PATCH "/v1/batches/$B" --data-binary '{"priority": 9}' >/dev/null
check "priority of a finished batch: 409" test "$(status)" = 409

# ---- retry: only the failed frame goes back ----
write_junk_scene junk
printf '{"name": "two", "base": {"scene_path": "scene.json", "film": {"width": 8, "height": 6}, "render": {"mode": "gold", "max_spp": 1}}, "sweep": {"field": "scene_path", "values": ["scene.json", "junk.json"]}}' \
    >"$TMP/two.json"
expect_exit 1 "failed" "a batch with a failing frame" "$X" batch "$TMP/two.json" --wait
TWO=$(head -n 1 "$TMP/out")
failed_again() { test "$(api GET "/v1/batches/$TWO" | jget state)" = failed; }
api POST "/v1/batches/$TWO/retry" >"$TMP/r.json"
check "retry of $TWO: 200 $(cat "$TMP/r.json")" test "$(status)" = 200
check "... changed 1 (the failed frame only)" test "$(jget changed <"$TMP/r.json")" = 1
check "the junk frame fails again" wait_until 60 failed_again
b=$(api GET "/v1/batches/$TWO")
check "the good frame stayed done: $b" test "$(printf '%s' "$b" | jget jobs.0.state)" = done

# ---- unknown batch ids ----
for p in pause resume retry; do
    api POST "/v1/batches/b-999999/$p" >"$TMP/e.json"
    check "$p of an unknown batch: 404" test "$(status)" = 404
    check "... naming the id: $(cat "$TMP/e.json")" grep -q "b-999999" "$TMP/e.json"
done
api PATCH /v1/batches/b-999999 --data-binary '{"priority": 3}' >"$TMP/e.json"
check "priority of an unknown batch: 404" test "$(status)" = 404
check "... naming the id: $(cat "$TMP/e.json")" grep -q "b-999999" "$TMP/e.json"
expect_exit 2 "b-999999" "xsclient pause of an unknown batch names it" "$X" pause b-999999
expect_exit 2 "b-999999" "xsclient priority of an unknown batch names it" "$X" priority b-999999 4
check "no worker left behind" no_workers
stop_xsd
finish
