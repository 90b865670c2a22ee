#!/usr/bin/env bash
# A node whose worker always crashes, on a private 3-node Slurm (deploy/slurm/cluster-up.sh):
# every task that lands on xsn2 exits 3 before rendering (a wrapper given as --worker that
# checks its own hostname). Each such tile is resubmitted with --exclude=xsn2 and renders on
# another node; no tile needs a third attempt, the job equals `xsworker render` bit for bit,
# and the daemon's log and the tile's log name the node the task failed on. Once two tiles
# failed there, xsn2 gets no further task of the job (the pending ones are updated with
# scontrol), as the daemon's and the job's logs say.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
. "$(dirname "$0")/slurm_nodes_lib.sh"
nodes_start 'if [ "$(hostname)" = xsn2 ]; then echo "wrap: the worker crashes on $(hostname)" >&2; exit 3; fi'

check "srun -N3 hostname names three nodes: $(srun -N3 hostname 2>&1 | sort | tr '\n' ' ')" \
    test "$(timeout 60 srun -N3 hostname | sort -u | tr '\n' ' ')" = "xsn1 xsn2 xsn3 "

start_slurm_xsd --workers 3 --worker "$TMP/wrap.sh"
id=$(submit "$GOLD")
wait_state "$id" done 120
fetch_result "$id" "$TMP/crash.exr"
same_bits "$TMP/ref-gold.exr" "$TMP/crash.exr" "job with a crashing node"

runs=$(cat "$TMP/ctl/runs")
failed=$(awk '$3 == "xsn2" { print $2 }' "$TMP/ctl/runs" | sort -n | tr '\n' ' ')
echo "tasks per node: $(awk '{ print $3 }' "$TMP/ctl/runs" | sort | uniq -c | tr -s ' \n' ' '); crashed on xsn2: tiles $failed"
check "some task ran on xsn2 (and crashed): $runs" test -n "$failed"
for n in xsn1 xsn3; do
    check "some task ran on $n" grep -q " $n " "$TMP/ctl/runs"
done
tiles=$(api GET "/v1/jobs/$id/tiles")
for t in $failed; do
    n_xsn2=$(awk -v t="$t" '$2 == t && $3 == "xsn2"' "$TMP/ctl/runs" | wc -l)
    check "tile $t ran on xsn2 once, then was excluded from it ($n_xsn2 runs there)" test "$n_xsn2" -eq 1
    check "tile $t took 2 attempts: $tiles" test "$(printf '%s' "$tiles" | jget "tiles.$t.attempts")" = 2
    api GET "/v1/jobs/$id/log?tile=$t" >"$TMP/t.log"
    check "tile $t's log: the task ended FAILED on xsn2" grep -q "ended FAILED on xsn2 without writing its tile" "$TMP/t.log"
    check "tile $t's log has the crash's own words" grep -q "wrap: the worker crashes on xsn2" "$TMP/t.log"
done
check "the daemon's log names the node" grep -q "ended FAILED on xsn2" "$XSD_LOG"
check "after two failed tiles xsn2 takes no further task of the job: $(grep 'node xsn2' "$XSD_LOG")" \
    grep -q "node xsn2 failed 2 tiles of the job (the latest tile [0-9]*): no further task of the job goes there" "$XSD_LOG"
api GET "/v1/jobs/$id/log" >"$TMP/job.log"
check "the job's log says so too" grep -q "xsd: node xsn2 failed 2 tiles of the job" "$TMP/job.log"
check "nothing in squeue at the end: $(slurm_jobs)" wait_until 15 slurm_empty
stop_xsd
echo "job and checks took $((SECONDS - t0)) s"
finish
