#!/usr/bin/env bash
# Faults under the Slurm backend, on a private single-node Slurm:
#  1. a task that crashes on a chosen tile (a wrapper given as --worker) is resubmitted in a new
#     array and the job still equals `xsworker render` bit for bit; the tile's log shows both
#     attempts and the first one's own last words; the task's worker runs under the local
#     workers' limits (worker-max-memory etc.);
#  2. `scancel` of one running array task: the tile is resubmitted, the job completes with the
#     same bits;
#  3. a tile that always fails ends the job `failed` after tile-attempts tries, with the task's
#     log in the error;
#  4. cancel and pause of a running job, and SIGTERM of the daemon, leave nothing in squeue
#     (resume after pause finishes the job with the same bits);
#  5. kill -9 of the daemon in mid-job: the restarted daemon cancels the stale array, keeps the
#     tiles on disk, resubmits the rest and gets the same bits.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
slurm_up

slurm_gold_ref

# A worker wrapper: behaviour per tile from files in $TMP/ctl (crash-N: exit 3 once;
# always-N: exit 3 every time; sleep-N: sleep that many seconds first, once; sleep-all).
slurm_wrap '
[ -e "$ctl/limits-$t" ] || cat /proc/self/limits >"$ctl/limits-$t"
if [ -e "$ctl/crash-$t" ]; then rm -f "$ctl/crash-$t"; echo "wrap: simulated crash on tile $t" >&2; exit 3; fi
if [ -e "$ctl/always-$t" ]; then echo "wrap: tile $t always fails here" >&2; exit 3; fi
if [ -e "$ctl/sleep-$t" ]; then s=$(cat "$ctl/sleep-$t"); rm -f "$ctl/sleep-$t"; sleep "$s"; fi
if [ -e "$ctl/sleep-all" ]; then sleep "$(cat "$ctl/sleep-all")"; fi'

start_slurm_xsd --workers 2 --worker "$TMP/wrap.sh" --worker-max-memory 6G --worker-cpu-seconds 3000 \
    --worker-max-files 300 --worker-max-file-size 900M

# 1. A crash on tile 1, once.
touch "$TMP/ctl/crash-1"
id=$(submit "$GOLD")
wait_state "$id" done 90
fetch_result "$id" "$TMP/crash.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/crash.exr" "job whose tile 1 crashed once under Slurm"
tiles=$(api GET "/v1/jobs/$id/tiles")
check "tile 1 took 2 attempts: $tiles" test "$(printf '%s' "$tiles" | jget tiles.1.attempts)" = 2
check "tile 0 took 1 attempt" test "$(printf '%s' "$tiles" | jget tiles.0.attempts)" = 1
api GET "/v1/jobs/$id/log?tile=1" >"$TMP/t1.log"
check "tile 1's log has both attempts" grep -q "== tile 1 (attempt 2) ==" "$TMP/t1.log"
check "tile 1's log has the crash's own words" grep -q "wrap: simulated crash on tile 1" "$TMP/t1.log"
check "tile 1's log says how the task ended" grep -q "ended FAILED on .* without writing its tile" "$TMP/t1.log"
arrays=$(find "$TMP/shared/jobs/$id/slurm/logs" -name '*_*.log' -printf '%f\n' | sed 's/_.*//' | sort -u | wc -l)
check "the retry went in a second array: $arrays arrays" test "$arrays" -eq 2
job=$(api GET "/v1/jobs/$id")
check "the failed task counts as a restart: $job" test "$(printf '%s' "$job" | jget worker_restarts)" -ge 1

# The task put the local workers' limits on its worker (what the wrapper saw, as the worker).
lim_of() { awk -v n="$1" 'index($0, n) == 1 { sub(n, ""); print $1, $2 }' "$TMP/ctl/limits-0"; }
check "a task's worker has the address-space limit: $(lim_of 'Max address space')" \
    test "$(lim_of 'Max address space')" = "6442450944 6442450944"
check "a task's worker has the CPU limit: $(lim_of 'Max cpu time')" \
    test "$(lim_of 'Max cpu time')" = "3000 3005"
check "a task's worker has the open-files limit: $(lim_of 'Max open files')" \
    test "$(lim_of 'Max open files')" = "300 300"
check "a task's worker has the file-size limit: $(lim_of 'Max file size')" \
    test "$(lim_of 'Max file size')" = "943718400 943718400"
check "a task's worker writes no core: $(lim_of 'Max core file size')" \
    test "$(lim_of 'Max core file size')" = "0 0"

# 2. scancel of one running task (tile 2 sleeps on its first attempt).
echo 30 >"$TMP/ctl/sleep-2"
id=$(submit "$GOLD")
running_task() { squeue -h -t R -o '%i' | grep -q '_2$'; }
check "tile 2's task is running" wait_until 30 running_task
task=$(squeue -h -t R -o '%i' | grep '_2$' | head -1)
check "scancel of task '$task'" scancel "$task"
wait_state "$id" done 90
fetch_result "$id" "$TMP/scancel.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/scancel.exr" "job whose task $task was scancelled"
api GET "/v1/jobs/$id/log?tile=2" >"$TMP/t2.log"
check "tile 2's log: the task ended CANCELLED" grep -q "ended CANCELLED" "$TMP/t2.log"
check "tile 2's log has a second attempt" grep -q "== tile 2 (attempt 2) ==" "$TMP/t2.log"
rm -f "$TMP/ctl/sleep-2"

# 3. Tile 3 always fails: the job fails with the task's log in its error.
touch "$TMP/ctl/always-3"
id=$(submit "$GOLD")
wait_state "$id" failed 120
job=$(api GET "/v1/jobs/$id")
err=$(printf '%s' "$job" | jget error)
check "the error names tile 3: $err" grep -q "^tile 3: Slurm task [0-9]*_[0-9]* ended FAILED" <<<"$err"
check "the error quotes the task's log: $err" grep -q "wrap: tile 3 always fails here" <<<"$err"
check "the error counts the attempts: $err" grep -q "after 3 attempts" <<<"$err"
tiles=$(api GET "/v1/jobs/$id/tiles")
check "tile 3 is failed: $tiles" test "$(printf '%s' "$tiles" | jget tiles.3.state)" = failed
check "no task left after the failure: $(slurm_jobs)" wait_until 15 slurm_empty
rm -f "$TMP/ctl/always-3"

# 4. Cancel of a running job; then SIGTERM with a job running.
echo 60 >"$TMP/ctl/sleep-all"
id=$(submit "$GOLD")
some_running() { [ -n "$(squeue -h -t R -o '%i')" ]; }
check "the job's tasks run" wait_until 30 some_running
api DELETE "/v1/jobs/$id" >/dev/null
check "cancel: 200" test "$(status)" = 200
wait_state "$id" cancelled 10
check "nothing in squeue after cancel: $(slurm_jobs)" wait_until 35 slurm_empty
# Pause: the tasks go; resume: the job finishes with the same bits.
id=$(submit "$GOLD")
check "the paused job's tasks run" wait_until 30 some_running
api POST "/v1/jobs/$id/pause" >/dev/null
check "pause: 200" test "$(status)" = 200
check "nothing in squeue after pause: $(slurm_jobs)" wait_until 35 slurm_empty
rm -f "$TMP/ctl/sleep-all"
api POST "/v1/jobs/$id/resume" >/dev/null
check "resume: 200" test "$(status)" = 200
wait_state "$id" done 90
fetch_result "$id" "$TMP/resumed.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/resumed.exr" "job paused and resumed under Slurm"
echo 60 >"$TMP/ctl/sleep-all"
id=$(submit "$GOLD")
check "the next job's tasks run" wait_until 30 some_running
stop_xsd
check "nothing in squeue once xsd exited after SIGTERM: $(slurm_jobs)" slurm_empty

# 5. kill -9 of the daemon with tiles half done: tiles 0 and 1 fast, the rest slow. A new state
# folder, so the job stopped by SIGTERM above does not resume ahead of this one.
rm -f "$TMP/ctl/sleep-all"
STATE="$TMP/state5"
for t in $(seq 2 31); do echo 60 >"$TMP/ctl/sleep-$t"; done
start_slurm_xsd --workers 8 --worker "$TMP/wrap.sh"
id2=$(submit "$GOLD")
done_two() { [ "$(api GET "/v1/jobs/$id2" | jget tiles.done)" -ge 2 ] 2>/dev/null; }
check "two tiles are done before the kill" wait_until 60 done_two
slurm_kill9_resume "$id2" 120 "job resumed after kill -9 under Slurm" --workers 8 --worker "$TMP/wrap.sh"
api GET "/v1/jobs/$id2/log" >"$TMP/restart.log"
check "the resumed job kept the finished tiles" grep -q "xsd: resuming: [2-9][0-9]* of [0-9]* tiles already on disk are kept" "$TMP/restart.log"
tiles=$(api GET "/v1/jobs/$id2/tiles")
check "tile 0 was not rendered again: $tiles" test "$(printf '%s' "$tiles" | jget tiles.0.attempts)" = 1
check "nothing in squeue at the end: $(slurm_jobs)" wait_until 15 slurm_empty
stop_xsd
finish
