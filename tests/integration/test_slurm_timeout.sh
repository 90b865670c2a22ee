#!/usr/bin/env bash
# Slurm's own time limit under the Slurm backend, on a private single-node Slurm: xsd submits
# every array with --time = worker-start-timeout + tile-timeout, and nothing in the daemon
# times a task out by itself (the Slurm backend has no per-task timer), so a task that hangs is
# ended by slurmctld with state TIMEOUT. The test checks that such a tile's log says
# "ended TIMEOUT" with Slurm's own "DUE TO TIME LIMIT" line, that the tile is resubmitted in a
# second array, and that the job ends done, bit-identical to `xsworker render`.
#
# Why it takes about 60-95 s and cannot take less: Slurm keeps time limits in whole minutes
# (sbatch rounds --time=0:02 up to 1:00), OverTimeLimit only adds minutes (its default, 0, is
# the least), and slurmctld checks limits every PERIODIC_TIMEOUT = 30 s, a compile-time
# constant of Slurm 22.05 with no slurm.conf setting. So the hung task ends between 60 and 90 s
# after it started; KillWait (5 s in slurm-up.sh) matters only to a task that ignores SIGTERM,
# and the wrapper's sleep does not.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
slurm_up

slurm_gold_ref

# A worker wrapper that hangs on tile 1's first attempt (far past any limit), then runs the
# real worker.
slurm_wrap '
if [ -e "$ctl/hang-$t" ]; then rm -f "$ctl/hang-$t"; echo "wrap: tile $t hangs" >&2; sleep 600; fi'
touch "$TMP/ctl/hang-1"

# --time = 1 + 1 s: sbatch gets --time=0:02, which Slurm rounds up to its least, one minute.
start_slurm_xsd --workers 2 --worker "$TMP/wrap.sh" --worker-start-timeout 1 --tile-timeout 1
id=$(submit "$GOLD")
t_submit=$(date +%s)
hung_task() { squeue -h -t R -o '%i' | grep -q '_1$'; }
check "tile 1's task is running" wait_until 60 hung_task
task=$(squeue -h -t R -o '%i' | grep '_1$' | head -1)
check "tile 1's task runs under a one-minute limit: $(squeue -h -j "$task" -o '%l')" \
    test "$(squeue -h -j "$task" -o '%l')" = 1:00

# The task ends by Slurm's limit, and only by it: TIMEOUT, not CANCELLED (no scancel from xsd).
timed_out() { [ "$(squeue -h -t all -j "$task" -o '%T' 2>/dev/null)" = TIMEOUT ]; }
check "task $task ended TIMEOUT: $(squeue -h -t all -j "$task" -o '%T' 2>&1)" wait_until 120 timed_out
t_timeout=$(date +%s)
echo "task $task: TIMEOUT $((t_timeout - t_submit)) s after the submission" \
    "(Slurm start $(squeue -h -t all -j "$task" -o '%S'), end $(squeue -h -t all -j "$task" -o '%e'))"

wait_state "$id" done 90
t_done=$(date +%s)
echo "job done $((t_done - t_submit)) s after the submission"
fetch_result "$id" "$TMP/timeout.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/timeout.exr" "job whose tile 1 hit Slurm's time limit once"

tiles=$(api GET "/v1/jobs/$id/tiles")
check "tile 1 took 2 attempts: $tiles" test "$(printf '%s' "$tiles" | jget tiles.1.attempts)" = 2
check "tile 0 took 1 attempt" test "$(printf '%s' "$tiles" | jget tiles.0.attempts)" = 1
api GET "/v1/jobs/$id/log?tile=1" >"$TMP/t1.log"
check "tile 1's log says the task ended TIMEOUT: $(grep 'xsd:' "$TMP/t1.log")" \
    grep -q "Slurm task $task ended TIMEOUT on .* without writing its tile" "$TMP/t1.log"
check "tile 1's log has Slurm's own time-limit line" grep -q "DUE TO TIME LIMIT" "$TMP/t1.log"
check "tile 1's log has the hang's own words" grep -q "wrap: tile 1 hangs" "$TMP/t1.log"
check "tile 1's log has a second attempt" grep -q "== tile 1 (attempt 2) ==" "$TMP/t1.log"
arrays=$(find "$TMP/shared/jobs/$id/slurm/logs" -name '*_*.log' -printf '%f\n' | sed 's/_.*//' | sort -u | wc -l)
check "the retry went in a second array: $arrays arrays" test "$arrays" -eq 2
# Every task ended COMPLETED or TIMEOUT, in a list that still holds the timed-out one (an
# empty or failed squeue would otherwise pass).
ended=$(squeue -h -t all -o '%i %T')
check "no task ended CANCELLED (xsd never cut the hung task short): $ended" \
    test -n "$(printf '%s\n' "$ended" | grep "^$task TIMEOUT\$")" \
    -a -z "$(printf '%s\n' "$ended" | grep -v -e ' COMPLETED$' -e ' TIMEOUT$')"
check "nothing in squeue at the end: $(slurm_jobs)" wait_until 15 slurm_empty
stop_xsd
finish
