#!/usr/bin/env bash
# A job with more tiles than the cluster's MaxArraySize: a private Slurm with MaxArraySize=4
# (no array index above 3) and xsd --workers 3 (12 tiles). xsd learns the limit from
# `scontrol show config`, cuts the job into arrays of at most 4 tasks whose tasks take their
# tile from the script's arguments, and the result equals `xsworker render` bit for bit. One
# tile crashes once (the worker wrapper reads the tile the task script exports as XS_TILE):
# its retry runs in a later array under another index, and its log follows it there. Then a
# kill -9 of the daemon between arrays: the restarted one cancels the stale array, keeps the
# tiles on disk and submits the rest, again in arrays of at most 4.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
export XS_SLURM_MAX_ARRAY=4
slurm_up
check "slurm.conf has MaxArraySize=4" grep -q '^MaxArraySize=4$' "$SLURM_CONF"
check "sbatch refuses index 4 there" sh -c '! sbatch --wrap true --array=0-4 >/dev/null 2>&1'

slurm_gold_ref
slurm_wrap '
echo "wrap: array task $SLURM_ARRAY_TASK_ID renders tile $t" >&2
if [ -e "$ctl/sleep-$t" ]; then sleep "$(cat "$ctl/sleep-$t")"; fi
if [ -e "$ctl/crash-$t" ]; then rm -f "$ctl/crash-$t"; echo "wrap: simulated crash on tile $t" >&2; exit 3; fi'
touch "$TMP/ctl/crash-9"

start_slurm_xsd --workers 3 --worker "$TMP/wrap.sh"
id=$(submit "$GOLD")
wait_state "$id" done 100
fetch_result "$id" "$TMP/slurm-gold.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/slurm-gold.exr" "gold through Slurm arrays of 4 tasks"

job=$(api GET "/v1/jobs/$id")
total=$(printf '%s' "$job" | jget tiles.total)
check "more tiles than MaxArraySize: $total" test "${total:-0}" -gt 4
logs="$TMP/shared/jobs/$id/slurm/logs"
n_logs=$(find "$logs" -name '*_*.log' | wc -l)
check "one task per tile and attempt: $n_logs logs for $total tiles + 1 retry" \
    test "$n_logs" -eq $((total + 1))
arrays=$(find "$logs" -name '*_*.log' -printf '%f\n' | sed 's/_.*//' | sort -u | wc -l)
check "the job went in several arrays: $arrays" test "$arrays" -ge $(((total + 3) / 4))
big=$(find "$logs" -name '*_*.log' -printf '%f\n' | sed 's/^[0-9]*_\([0-9]*\)\.log$/\1/' | sort -n | tail -1)
check "no array index above 3: highest $big" test "${big:-9}" -le 3
api GET "/v1/jobs/$id/log" >"$TMP/all.log"
check "the daemon learned the limit" grep -q "at most 4 tasks per array" "$TMP/all.log"

# Every tile ran once as the task its log names (twice for tile 9), and that task's own
# output (the wrapper's line with the same index, the worker's with the same tile) follows.
for t in $(seq 0 $((total - 1))); do
    api GET "/v1/jobs/$id/log?tile=$t" >"$TMP/tile.log"
    task=$(sed -n 's/^xsd: Slurm task [0-9]*_\([0-9]*\), rect.*/\1/p' "$TMP/tile.log" | tail -1)
    check "tile $t log names its task ($task)" test -n "$task"
    check "tile $t: the task's log is its own" \
        grep -q "wrap: array task $task renders tile $t\$" "$TMP/tile.log"
    check "tile $t: the worker rendered tile $t" grep -q "xsworker\[[0-9]*\]: tile $t done:" "$TMP/tile.log"
done
api GET "/v1/jobs/$id/log?tile=9" >"$TMP/t9.log"
check "tile 9's log has both attempts" grep -q "== tile 9 (attempt 2) ==" "$TMP/t9.log"
check "tile 9's log has the crash" grep -q "wrap: simulated crash on tile 9" "$TMP/t9.log"
check "tile 9's first task ended FAILED" grep -q "ended FAILED on .* without writing its tile" "$TMP/t9.log"
tiles=$(api GET "/v1/jobs/$id/tiles")
check "tile 9 took 2 attempts: $tiles" test "$(printf '%s' "$tiles" | jget tiles.9.attempts)" = 2

check "squeue lists no task any more: $(slurm_jobs)" wait_until 10 slurm_empty
stop_xsd
check "nothing in squeue after SIGTERM" slurm_empty

# kill -9 with the first array's tiles (0-3) done and the next ones asleep.
for t in $(seq 4 $((total - 1))); do echo 60 >"$TMP/ctl/sleep-$t"; done
start_slurm_xsd --workers 3 --worker "$TMP/wrap.sh"
id2=$(submit "$GOLD")
four_done() { [ "$(api GET "/v1/jobs/$id2" | jget tiles.done)" -ge 4 ] 2>/dev/null; }
check "four tiles are done before the kill" wait_until 60 four_done
asleep() { [ -n "$(squeue -h -t R -o %i)" ]; }
check "a later array's tasks run" wait_until 30 asleep
slurm_kill9_resume "$id2" 100 "job resumed after kill -9 between arrays" --workers 3 --worker "$TMP/wrap.sh"
api GET "/v1/jobs/$id2/log" >"$TMP/restart.log"
check "the resumed job kept the finished tiles" \
    grep -q "xsd: resuming: [4-9][0-9]* of $total tiles already on disk are kept" "$TMP/restart.log"
tiles=$(api GET "/v1/jobs/$id2/tiles")
check "tile 0 was not rendered again: $tiles" test "$(printf '%s' "$tiles" | jget tiles.0.attempts)" = 1
logs="$TMP/shared/jobs/$id2/slurm/logs"
big=$(find "$logs" -name '*_*.log' -printf '%f\n' | sed 's/^[0-9]*_\([0-9]*\)\.log$/\1/' | sort -n | tail -1)
check "after the restart too, no array index above 3: highest $big" test "${big:-9}" -le 3
for t in $(seq 0 $((total - 1))); do
    api GET "/v1/jobs/$id2/log?tile=$t" >"$TMP/tile.log"
    task=$(sed -n 's/^xsd: Slurm task [0-9]*_\([0-9]*\), rect.*/\1/p' "$TMP/tile.log" | tail -1)
    check "resumed job, tile $t: its last task's log is its own ($task)" \
        grep -q "wrap: array task $task renders tile $t\$" "$TMP/tile.log"
done
check "nothing in squeue at the end: $(slurm_jobs)" wait_until 15 slurm_empty
stop_xsd
finish
