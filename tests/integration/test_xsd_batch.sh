#!/usr/bin/env bash
# Batches through a real xsd with real workers: a 5-step density sweep (scene_path base) and a
# 5-frame camera path (inline base) submitted with `xsclient batch`, every frame bit-identical
# to `xsworker render` of its own scene (built here with jsontool, not by the daemon's code);
# the sweep's prepass traced the geometry once and reused the depth buffer for the other four
# frames, even with all five frames started at once (max-jobs 5); the batch's state and
# counts; `xsclient batch --wait` exit codes (0 done, 1 cancelled or refused by the queue,
# 2 bad file, 3 no daemon); bad batch files answered with the field of the batch document
# that is wrong, and nothing stored; DELETE /v1/batches/{id} cancels every job; a batch
# survives kill -9 of the daemon and ends with the same bits after the restart.
. "$(dirname "$0")/xsd_lib.sh"

X="$XSCLIENT"
export XSFARM_SERVER="unix:$SOCK"
W=16
H=12
SPP=2

# metric NAME: a counter's value from /metrics.
metric() { api GET /metrics | sed -n "s/^$1 \\([0-9]*\\)$/\\1/p"; }

# frame_scene SRC PATH VALUE OUT: SRC at the batch's film size with PATH set to VALUE.
frame_scene() {
    "$JSONTOOL" set film.width "$W" <"$1" | "$JSONTOOL" set film.height "$H" |
        "$JSONTOOL" set "$2" "$3" >"$4" || fail "jsontool set $2 $3"
}

start_xsd --workers 2 --max-jobs 5 || exit 1

# ---- a density sweep on a scene_path base: five frames started together ----
cat >"$TMP/sweep.json" <<JSON
{"name": "fog", "base": {"scene_path": "scene.json", "render": {"mode": "xs", "max_spp": $SPP},
                         "film": {"width": $W, "height": $H}},
 "sweep": {"field": "scene.media[0].density.base", "values": [0.25, 0.5, 1, 1.5, 2]}}
JSON
mkdir -p "$TMP/sweep-out"
traced0=$(metric xsfarm_prepass_depth_traced_total)
reused0=$(metric xsfarm_prepass_depth_reused_total)
expect_ok "xsclient batch --wait -o DIR (sweep)" "$X" batch "$TMP/sweep.json" --wait -o "$TMP/sweep-out"
SWEEP=$(head -n 1 "$TMP/out")
check "stdout: the batch id, then 5 job ids: $(cat "$TMP/out")" \
    test "$(grep -c '^j-' "$TMP/out")" = 5 -a "${SWEEP#b-}" != "$SWEEP"
check "--wait ends with the batch done: $(cat "$TMP/err")" grep -q "done: 5/5 jobs done" "$TMP/err"
traced=$(($(metric xsfarm_prepass_depth_traced_total) - traced0))
reused=$(($(metric xsfarm_prepass_depth_reused_total) - reused0))
check "the sweep's prepass traced the geometry once (got $traced)" test "$traced" = 1
check "the other four frames reused the depth buffer (got $reused)" test "$reused" = 4
k=0
for v in 0.25 0.5 1 1.5 2; do
    frame_scene "$ROOT/scene.json" media.0.density.base "$v" "$TMP/sweep-$k.json"
    reference "$TMP/sweep-$k.json" xs "$SPP" "$TMP/ref-sweep-$k.exr"
    same_bits "$TMP/ref-sweep-$k.exr" "$TMP/sweep-out/fog-000$k.exr" "sweep frame $k (density base $v)"
    k=$((k + 1))
done
check "frames differ from each other" test "$(cksum <"$TMP/sweep-out/fog-0000.exr")" != \
    "$(cksum <"$TMP/sweep-out/fog-0004.exr")"
waited=0
for j in $(grep "^j-" "$TMP/out"); do
    api GET "/v1/jobs/$j/log" | grep -q "xsd: waiting for job" && waited=$((waited + 1))
done
# The five start together (max-jobs 5): the later ones find the first still tracing.
check "later frames waited for the first frame's prepass (waited: $waited)" test "$waited" -ge 1
b=$(api GET "/v1/batches/$SWEEP")
check "GET /v1/batches/$SWEEP: 200" test "$(status)" = 200
check "batch state done: $b" test "$(printf '%s' "$b" | jget state)" = done
check "batch counts 5 done" test "$(printf '%s' "$b" | jget counts.done)" = 5
check "batch progress 1" test "$(printf '%s' "$b" | jget progress)" = 1
check "jobs in batch order" test "$(printf '%s' "$b" | jget jobs.3.name)" = fog-0003
expect_ok "xsclient status $SWEEP" "$X" status "$SWEEP"
check "status shows the batch and its jobs: $(cat "$TMP/out")" grep -q "fog-0004" "$TMP/out"
j3=$(printf '%s' "$b" | jget jobs.3.id)
check "a job names its batch" test "$(api GET "/v1/jobs/$j3" | jget batch)" = "$SWEEP"
check "a job knows its place" test "$(api GET "/v1/jobs/$j3" | jget batch_index)" = 3

# ---- a camera path on an inline base ----
SCENE=$(cat "$ROOT/scene.json")
cat >"$TMP/cam.json" <<JSON
{"name": "fly", "base": {"scene": $SCENE, "render": {"mode": "xs", "max_spp": $SPP},
                         "film": {"width": $W, "height": $H}},
 "camera_path": {"frames": 5, "from": {"eye": [0, 1.3, 5], "fov_deg": 46},
                 "to": {"eye": [1, 1.3, 5], "fov_deg": 50}}}
JSON
mkdir -p "$TMP/cam-out"
traced0=$(metric xsfarm_prepass_depth_traced_total)
expect_ok "xsclient batch --wait -o DIR (camera path)" "$X" batch "$TMP/cam.json" -o "$TMP/cam-out"
traced=$(($(metric xsfarm_prepass_depth_traced_total) - traced0))
check "each camera traces the geometry anew (got $traced)" test "$traced" = 5
for k in 0 1 2 3 4; do
    x=$(awk -v k="$k" 'BEGIN { printf "%.2f", k / 4 }')
    fov=$((46 + k))
    "$JSONTOOL" set camera.eye "[$x, 1.3, 5]" <"$ROOT/scene.json" >"$TMP/cam-src.json"
    frame_scene "$TMP/cam-src.json" camera.fov_deg "$fov" "$TMP/cam-$k.json"
    reference "$TMP/cam-$k.json" xs "$SPP" "$TMP/ref-cam-$k.exr"
    same_bits "$TMP/ref-cam-$k.exr" "$TMP/cam-out/fly-000$k.exr" "camera frame $k (eye x $x)"
done

# ---- bad batch files: the field of the batch document, nothing stored ----
n_jobs() { api GET /v1/jobs | grep -o '"id":"j-' | wc -l; }
n_batches() { api GET /v1/batches | grep -o '"id":"b-' | wc -l; }
jobs0=$(n_jobs)
batches0=$(n_batches)
sed 's/\[0.25, 0.5, 1, 1.5, 2\]/[0.25, 0.5, -1, 1.5, 2]/' "$TMP/sweep.json" >"$TMP/bad-sweep.json"
expect_exit 2 "sweep.values[2]" "a bad sweep value names its element" \
    "$X" batch "$TMP/bad-sweep.json"
check "the message says which frame: $(cat "$TMP/err")" grep -q "frame 2: scene.media\[0\].density.base" "$TMP/err"
J='{"scene_path": "scene.json", "film": {"width": 8, "height": 6}}'
printf '{"jobs": [%s, %s, %s, {"scene_path": "scene.json", "film": {"width": 0}}]}' "$J" "$J" "$J" \
    >"$TMP/bad-jobs.json"
expect_exit 2 "jobs[3].film.width" "a bad job of a batch names its index" \
    "$X" batch "$TMP/bad-jobs.json"
api POST /v1/batches --data-binary '{"base": {"scene_path": "scene.json"}, "camera_path": {"frames": 2, "from": {"eye": [0, 0.9, 0]}, "to": {"eye": [0, 1, 5]}}}' >"$TMP/body.json"
check "a camera path onto look_at: 400 $(cat "$TMP/body.json")" test "$(status)" = 400
check "... field camera_path" test "$(jget error.field <"$TMP/body.json")" = camera_path
api POST /v1/batches --data-binary '{"jobs": [{"scene_path": "nope.json"}]}' >"$TMP/body.json"
check "a missing scene file: field jobs[0].scene_path" \
    test "$(jget error.field <"$TMP/body.json")" = "jobs[0].scene_path"
check "no bad batch stored a job" test "$(n_jobs)" = "$jobs0"
check "no bad batch stored a batch" test "$(n_batches)" = "$batches0"
api GET /v1/batches/b-999999 >/dev/null
check "unknown batch: 404" test "$(status)" = 404
api GET /v1/batches/b-1 >/dev/null
check "non-canonical batch id: 404" test "$(status)" = 404
expect_exit 3 "cannot reach the daemon" "no daemon: exit 3" \
    "$X" --server "unix:$TMP/none.sock" batch "$TMP/sweep.json"
stop_xsd

# ---- limits: the queue bound counts the whole batch; max-batch-jobs ----
start_xsd --workers 1 --max-jobs 1 --max-queue 4 --max-batch-jobs 5 || exit 1
jobs0=$(n_jobs)
expect_exit 1 "queue" "a batch the queue cannot hold: 429, exit 1" "$X" batch "$TMP/sweep.json"
check "429 says how much room there is: $(cat "$TMP/err")" grep -q "room for 4 more jobs" "$TMP/err"
check "a refused batch prints no id: $(cat "$TMP/out")" test ! -s "$TMP/out"
api POST /v1/batches --data-binary @"$TMP/sweep.json" >"$TMP/body.json"
check "POST /v1/batches of it: 429 queue_full ($(status) $(cat "$TMP/body.json"))" \
    test "$(status) $(jget error.code <"$TMP/body.json")" = "429 queue_full"
check "a refused batch stored no job" test "$(n_jobs)" = "$jobs0"
printf '{"base": {"scene_path": "scene.json"}, "sweep": {"field": "film.seed", "from": 1, "to": 6, "steps": 6}}' \
    >"$TMP/six.json"
expect_exit 2 "1..5" "more frames than max-batch-jobs: exit 2" "$X" batch "$TMP/six.json"

# ---- cancel: DELETE /v1/batches/{id}; --wait exits 1 ----
# Frames of 1024 spp (about 8 s each here): cancelled within a second, none may finish first
# ("0/3 jobs done" below); at 64 spp the first could finish before the cancel under load.
printf '{"base": {"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 1024}}, "sweep": {"field": "film.seed", "values": [1, 2, 3]}}' \
    >"$TMP/slow.json"
"$X" batch "$TMP/slow.json" --wait >"$TMP/slow.out" 2>"$TMP/slow.err" &
WPID=$!
wait_until 20 grep -q '^b-' "$TMP/slow.out"
SLOW=$(head -n 1 "$TMP/slow.out")
expect_ok "xsclient cancel $SLOW (DELETE /v1/batches/$SLOW)" "$X" cancel "$SLOW"
check "cancel prints the batch: $(cat "$TMP/out")" grep -q "^$SLOW cancelled: 0/3 jobs done" "$TMP/out"
wait "$WPID"
wrc=$?
check "batch --wait of a cancelled batch exits 1, got $wrc ($(cat "$TMP/slow.err"))" test "$wrc" = 1
check "--wait says why" grep -q "batch $SLOW cancelled" "$TMP/slow.err"
b=$(api GET "/v1/batches/$SLOW")
check "batch state cancelled: $b" test "$(printf '%s' "$b" | jget state)" = cancelled
check "every job cancelled" test "$(printf '%s' "$b" | jget counts.cancelled)" = 3
api DELETE "/v1/batches/$SLOW" >/dev/null
check "cancelling it again: 409" test "$(status)" = 409
expect_exit 1 "no unfinished job" "xsclient cancel of a finished batch: exit 1" "$X" cancel "$SLOW"
check "no worker left behind" test "$(api GET /v1/health | jget workers)" = 0

# ---- a failing frame: the batch fails, --wait names the job (a sweep of scene_path) ----
write_junk_scene junk
printf '{"name": "two", "base": {"scene_path": "scene.json", "film": {"width": 8, "height": 6}, "render": {"mode": "gold", "max_spp": 1}}, "sweep": {"field": "scene_path", "values": ["scene.json", "junk.json"]}}' \
    >"$TMP/two.json"
expect_exit 1 "failed" "a batch with a failing frame: --wait exits 1" "$X" batch "$TMP/two.json" --wait
TWO=$(head -n 1 "$TMP/out")
check "--wait names the failed job: $(cat "$TMP/err")" grep -q "job j-[0-9]* failed" "$TMP/err"
b=$(api GET "/v1/batches/$TWO")
check "batch state failed: $b" test "$(printf '%s' "$b" | jget state)" = failed
check "one done, one failed" test "$(printf '%s' "$b" | jget counts.done)/$(printf '%s' "$b" | jget counts.failed)" = 1/1
check "the failed frame is the junk scene" test "$(printf '%s' "$b" | jget jobs.1.state)" = failed

# ---- kill -9 in the middle of a batch: the restarted daemon finishes it ----
# The first frame is cheap (8 spp), the other two cost 24 times as much (192 spp), so that the
# kill lands while they render: with three 8-spp frames, the last two could both finish between
# the poll that saw the first done and the kill on a loaded machine (the check after it failed
# 1 in 64 runs with other tests in parallel), and then the restart had nothing left to resume.
seed_frame() {
    printf '{"name": "seeds-%s", "scene_path": "scene.json", "film": {"seed": %s}, "render": {"mode": "gold", "max_spp": %s}}' \
        "$1" "$2" "$3"
}
printf '{"name": "seeds", "jobs": [%s, %s, %s]}' "$(seed_frame 0000 11 8)" "$(seed_frame 0001 12 192)" \
    "$(seed_frame 0002 13 192)" >"$TMP/seeds.json"
expect_ok "batch of three seeds" "$X" batch "$TMP/seeds.json"
SEEDS=$(head -n 1 "$TMP/out")
done_jobs() { test "$(api GET "/v1/batches/$SEEDS" | jget counts.done)" -ge 1; }
wait_until 60 done_jobs
# One read for the check and its message (two reads could see different counts).
n_done=$(api GET "/v1/batches/$SEEDS" | jget counts.done)
check "one frame done before the kill, and not all: $n_done" test "${n_done:-0}" -ge 1 -a "${n_done:-3}" -lt 3
kill -KILL "$XSD_PID"
wait "$XSD_PID" 2>/dev/null
XSD_PID=
start_xsd --workers 1 --max-jobs 1 || exit 1
mkdir -p "$TMP/seeds-out"
expect_ok "xsclient wait $SEEDS -o DIR after a restart" "$X" wait "$SEEDS" -o "$TMP/seeds-out"
for vs in 11:8 12:192 13:192; do
    v=${vs%%:*}
    "$JSONTOOL" set film.seed "$v" <"$ROOT/scene.json" >"$TMP/seed-$v.json"
    reference "$TMP/seed-$v.json" gold "${vs##*:}" "$TMP/ref-seed-$v.exr"
done
same_bits "$TMP/ref-seed-11.exr" "$TMP/seeds-out/seeds-0000.exr" "seed 11 after kill -9"
same_bits "$TMP/ref-seed-12.exr" "$TMP/seeds-out/seeds-0001.exr" "seed 12 after kill -9"
same_bits "$TMP/ref-seed-13.exr" "$TMP/seeds-out/seeds-0002.exr" "seed 13 after kill -9"
stop_xsd
finish
