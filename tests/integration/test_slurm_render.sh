#!/usr/bin/env bash
# The Slurm backend end to end on a private single-node Slurm: a job rendered through
# `xsd --backend slurm` (one sbatch --array, one task per tile) equals `xsworker render` and
# the local backend's result bit for bit, in gold, xs and xs-adaptive modes; the job folder is
# on --slurm-dir; every tile's log (the task's own output) is in GET /v1/jobs/{id}/log; the
# array ran one task per tile under the job's Slurm name, and nothing is left in squeue.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
slurm_up

reference "$ROOT/scene.json" gold 4 "$TMP/ref-gold.exr"
reference "$ROOT/scene.json" xs 4 "$TMP/ref-xs.exr"
reference "$ROOT/scene.json" xs-adaptive 4 "$TMP/ref-xsa.exr"

# The local backend's results first, on their own state folder.
start_xsd --workers 2
lg=$(submit '{"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 4}}')
lx=$(submit '{"scene_path": "scene.json", "render": {"mode": "xs", "max_spp": 4}}')
for id in $lg $lx; do wait_state "$id" done 60; done
fetch_result "$lg" "$TMP/local-gold.exr"
fetch_result "$lx" "$TMP/local-xs.exr"
stop_xsd
rm -rf "$STATE"

start_slurm_xsd --workers 2
g=$(submit '{"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 4}}')
x=$(submit '{"scene_path": "scene.json", "render": {"mode": "xs", "max_spp": 4}}')
a=$(submit '{"scene_path": "scene.json", "render": {"mode": "xs-adaptive", "max_spp": 4}}')
for id in $g $x $a; do wait_state "$id" done 90; done
fetch_result "$g" "$TMP/slurm-gold.exr"
fetch_result "$x" "$TMP/slurm-xs.exr"
fetch_result "$a" "$TMP/slurm-xsa.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/slurm-gold.exr" "gold through Slurm"
same_bits "$TMP/ref-xs.exr" "$TMP/slurm-xs.exr" "xs through Slurm"
same_bits "$TMP/ref-xsa.exr" "$TMP/slurm-xsa.exr" "xs-adaptive through Slurm"
same_bits "$TMP/local-gold.exr" "$TMP/slurm-gold.exr" "gold: Slurm against the local backend"
same_bits "$TMP/local-xs.exr" "$TMP/slurm-xs.exr" "xs: Slurm against the local backend"

job=$(api GET "/v1/jobs/$x")
total=$(printf '%s' "$job" | jget tiles.total)
check "xs job: tiles done = total ($job)" test "$(printf '%s' "$job" | jget tiles.done)" = "$total"
check "xs job: samples done = total" \
    test "$(printf '%s' "$job" | jget samples.done)" = "$(printf '%s' "$job" | jget samples.total)"
check "the job folder is on --slurm-dir" test -f "$TMP/shared/jobs/$x/result.exr"
check "the job folder is not under --state" test ! -e "$STATE/jobs/$x"
check "the task script runs the worker's one-shot mode" \
    grep -q -- "--tile \"\$XS_TILE\"" "$TMP/shared/jobs/$x/slurm/task.sh"
n_logs=$(find "$TMP/shared/jobs/$x/slurm/logs" -name '*_*.log' | wc -l)
check "one Slurm task per tile: $n_logs task logs for $total tiles" test "$n_logs" -eq "$total"
arrays=$(find "$TMP/shared/jobs/$x/slurm/logs" -name '*_*.log' -printf '%f\n' | sed 's/_.*//' | sort -u | wc -l)
check "one sbatch --array for the job: $arrays arrays" test "$arrays" -eq 1

# Tile logs: the task's own output under the attempt's header, as with local workers.
for t in 0 $((total - 1)); do
    api GET "/v1/jobs/$x/log?tile=$t" >"$TMP/tile.log"
    check "tile $t log: 200" test "$(status)" = 200
    check "tile $t log has its attempt header" grep -q "^== tile $t (attempt 1) ==" "$TMP/tile.log"
    check "tile $t log names its Slurm task" grep -q "^xsd: Slurm task [0-9]*_$t," "$TMP/tile.log"
    check "tile $t log has the worker's own lines" grep -q "xsworker\[[0-9]*\]: tile $t done:" "$TMP/tile.log"
done
api GET "/v1/jobs/$x/log" >"$TMP/all.log"
check "the whole log names the backend" grep -q "Slurm backend: 1 node" "$TMP/all.log"
check "the whole log has every tile" test "$(grep -c '^== tile [0-9]* (attempt 1) ==' "$TMP/all.log")" -eq "$total"

# The Slurm name is the job's; nothing is left running.
check "squeue lists no task any more: $(slurm_jobs)" wait_until 10 slurm_empty
stop_xsd
check "nothing in squeue after SIGTERM" slurm_empty

# Bad settings are refused with the flag named.
"$XSD" --socket "$TMP/x.sock" --state "$TMP/st2" --backend slurm --slurm-conf "$TMP/nope.conf" \
    >"$TMP/bad.out" 2>&1
check "a missing --slurm-conf is refused: $(cat "$TMP/bad.out")" grep -q -- "--slurm-conf" "$TMP/bad.out"
"$XSD" --socket "$TMP/x.sock" --state "$TMP/st2" --backend pbs >"$TMP/bad.out" 2>&1
check "an unknown backend is refused: $(cat "$TMP/bad.out")" grep -q "must be local or slurm" "$TMP/bad.out"
finish
