#!/usr/bin/env bash
# kill -9 of the daemon while tasks run on three nodes, on a private 3-node Slurm
# (deploy/slurm/cluster-up.sh): tiles 0-2 render at once, the rest sleep on their first attempt,
# so three tasks are running, one per node, when xsd is killed. The restarted daemon cancels the
# dead one's array, keeps the tiles on disk (never rendered again: each accepted tile ran once),
# resubmits the rest, and the job equals `xsworker render` bit for bit.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
. "$(dirname "$0")/slurm_nodes_lib.sh"
nodes_start 'if [ -e "$ctl/sleep-$t" ]; then sleep "$(cat "$ctl/sleep-$t")"; fi'
for t in $(seq 3 11); do echo 60 >"$TMP/ctl/sleep-$t"; done

start_slurm_xsd --workers 3 --worker "$TMP/wrap.sh"
id=$(submit "$GOLD")
three_nodes() {
    [ "$(api GET "/v1/jobs/$id" | jget tiles.done)" -ge 3 ] 2>/dev/null && [ "$(tasks_on_nodes)" -eq 3 ]
}
check "tiles 0-2 done and tasks running on three nodes: $(squeue -h -t R -o '%i %N' | tr '\n' ' ')" \
    wait_until 60 three_nodes
tiles=$(api GET "/v1/jobs/$id/tiles")
accepted=
for t in $(seq 0 11); do
    [ "$(printf '%s' "$tiles" | jget "tiles.$t.state")" = done ] && accepted="$accepted $t"
done
echo "accepted before the kill:$accepted; running: $(squeue -h -t R -o '%i %N' | tr '\n' ' ')"
slurm_kill9_resume "$id" 120 "job resumed after kill -9 with tasks on three nodes" \
    --workers 3 --worker "$TMP/wrap.sh"

api GET "/v1/jobs/$id/log" >"$TMP/restart.log"
check "the resumed job kept the finished tiles" \
    grep -q "xsd: resuming: [3-9][0-9]* of 12 tiles already on disk are kept" "$TMP/restart.log"
tiles=$(api GET "/v1/jobs/$id/tiles")
for t in $accepted; do
    n=$(awk -v t="$t" '$2 == t' "$TMP/ctl/runs" | wc -l)
    check "accepted tile $t was rendered once ($n runs)" test "$n" -eq 1
    check "accepted tile $t has 1 attempt: $tiles" test "$(printf '%s' "$tiles" | jget "tiles.$t.attempts")" = 1
done
for t in $(seq 0 11); do
    check "tile $t is done" test "$(printf '%s' "$tiles" | jget "tiles.$t.state")" = done
done
echo "tasks per node: $(awk '{ print $3 }' "$TMP/ctl/runs" | sort | uniq -c | tr -s ' \n' ' ')"
check "nothing in squeue at the end: $(slurm_jobs)" wait_until 15 slurm_empty
stop_xsd
echo "job and checks took $((SECONDS - t0)) s"
finish
