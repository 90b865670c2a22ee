#!/usr/bin/env bash
# A node frozen while it runs a tile, on a private 3-node Slurm (deploy/slurm/cluster-up.sh,
# SlurmdTimeout 10 s): once tile 1's task runs, every process of its node (slurmd, slurmstepd,
# the task) gets SIGSTOP. Slurm hears nothing from the node past SlurmdTimeout, marks it DOWN
# and ends the task NODE_FAIL; the tile is resubmitted on another node and the job equals
# `xsworker render` bit for bit, with the daemon's log naming the node. Then SIGCONT: the node
# comes back (ReturnToService=2) and the frozen task is gone, the result unchanged.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
. "$(dirname "$0")/slurm_nodes_lib.sh"
nodes_start 'if [ -e "$ctl/sleep-$t" ]; then rm -f "$ctl/sleep-$t"; sleep 5; fi'
echo 5 >"$TMP/ctl/sleep-1"

start_slurm_xsd --workers 3 --worker "$TMP/wrap.sh"
id=$(submit "$GOLD")
tile1_running() { squeue -h -t R -o '%i %N' | grep -q '^[0-9]*_1 '; }
check "tile 1's task runs" wait_until 60 tile1_running
node=$(squeue -h -t R -o '%i %N' | awk '$1 ~ /_1$/ { print $2 }')
frozen=$(node_pids "$node" | tr '\n' ' ')
echo "tile 1 runs on $node: SIGSTOP to its slurmd, slurmstepd and task ($frozen)"
t_stop=$SECONDS
for p in $frozen; do kill -STOP "$p" 2>/dev/null; done
wait_state "$id" done 120
echo "job done $((SECONDS - t_stop)) s after the freeze; $node is $(node_state "$node")"
fetch_result "$id" "$TMP/freeze.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/freeze.exr" "job whose node froze"
check "the daemon's log names the frozen node: $(grep 'tile 1:' "$XSD_LOG")" \
    grep -q "tile 1: .* ended NODE_FAIL on $node" "$XSD_LOG"
again=$(awk '$2 == 1 { print $3 }' "$TMP/ctl/runs" | tail -1)
check "tile 1's second run was on another node than $node: $again" test -n "$again" -a "$again" != "$node"
tiles=$(api GET "/v1/jobs/$id/tiles")
check "tile 1 took 2 attempts: $tiles" test "$(printf '%s' "$tiles" | jget tiles.1.attempts)" = 2

# Thawed: the node answers again and returns to service; the result stays as it was.
for p in $frozen; do kill -CONT "$p" 2>/dev/null; done
back() { case "$(node_state "$node")" in idle | mixed | allocated) return 0 ;; esac; return 1; }
check "$node is back in service after SIGCONT: $(node_state "$node")" wait_until 60 back
check "nothing in squeue at the end: $(slurm_jobs)" wait_until 30 slurm_empty
fetch_result "$id" "$TMP/freeze2.exr"
same_bits "$TMP/freeze.exr" "$TMP/freeze2.exr" "the result after the node thawed"
stop_xsd
echo "job and checks took $((SECONDS - t0)) s"
finish
