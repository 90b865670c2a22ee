#!/usr/bin/env bash
# A node lost while it runs a tile, on a private 3-node Slurm (deploy/slurm/cluster-up.sh,
# SlurmdTimeout 10 s): tile 1's first attempt sleeps; once it runs, everything in its node's
# network namespace (slurmd, slurmstepd, the task) is killed with SIGKILL, as a node crash
# would. Slurm marks the node DOWN after SlurmdTimeout and ends the task NODE_FAIL; the tile is
# resubmitted on another node, the job equals `xsworker render` bit for bit, and the daemon's
# log names the node that failed.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
. "$(dirname "$0")/slurm_nodes_lib.sh"
nodes_start 'if [ -e "$ctl/sleep-$t" ]; then rm -f "$ctl/sleep-$t"; sleep 120; fi'
echo 120 >"$TMP/ctl/sleep-1"

start_slurm_xsd --workers 3 --worker "$TMP/wrap.sh"
id=$(submit "$GOLD")
tile1_running() { squeue -h -t R -o '%i %N' | grep -q '^[0-9]*_1 '; }
check "tile 1's task runs" wait_until 60 tile1_running
node=$(squeue -h -t R -o '%i %N' | awk '$1 ~ /_1$/ { print $2 }')
echo "tile 1 runs on $node: killing its slurmd and task ($(node_pids "$node" | wc -l) processes)"
t_kill=$SECONDS
for p in $(node_pids "$node"); do kill -KILL "$p" 2>/dev/null; done
down() { case "$(node_state "$node")" in down*) return 0 ;; esac; return 1; }
check "$node goes down: $(node_state "$node")" wait_until 60 down
echo "$node down $((SECONDS - t_kill)) s after the kill"
wait_state "$id" done 120
echo "job done $((SECONDS - t_kill)) s after the kill"
fetch_result "$id" "$TMP/down.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/down.exr" "job whose node went down"
tiles=$(api GET "/v1/jobs/$id/tiles")
check "tile 1 took 2 attempts: $tiles" test "$(printf '%s' "$tiles" | jget tiles.1.attempts)" = 2
again=$(awk '$2 == 1 { print $3 }' "$TMP/ctl/runs" | tail -1)
check "tile 1's second run was on another node than $node: $again" test -n "$again" -a "$again" != "$node"
check "the daemon's log names the failed node: $(grep 'tile 1:' "$XSD_LOG")" \
    grep -q "tile 1: .* ended NODE_FAIL on $node" "$XSD_LOG"
api GET "/v1/jobs/$id/log?tile=1" >"$TMP/t1.log"
check "tile 1's log says the task ended NODE_FAIL on $node" grep -q "ended NODE_FAIL on $node" "$TMP/t1.log"
check "nothing in squeue at the end: $(slurm_jobs)" wait_until 15 slurm_empty
stop_xsd
echo "job and checks took $((SECONDS - t0)) s"
finish
