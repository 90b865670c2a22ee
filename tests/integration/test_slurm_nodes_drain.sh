#!/usr/bin/env bash
# A batch of 20 small frames (a 20-step density sweep, 16x12 at 2 spp in xs mode) spread over a
# private 3-node Slurm (deploy/slurm/cluster-up.sh), three jobs at a time, with one node drained
# (`scontrol update nodename=X state=drain reason=test`) once 5 frames are done: the node takes
# no task started after the drain, the others finish the batch, and every frame equals
# `xsworker render` of its own scene bit for bit.
. "$(dirname "$0")/xsd_lib.sh"
. "$(dirname "$0")/slurm_lib.sh"
. "$(dirname "$0")/slurm_nodes_lib.sh"
cluster_up 3
t0=$SECONDS
W=16
H=12
SPP=2
values=$(seq 0.1 0.1 2.0 | tr '\n' ' ')
set -- $values
[ $# -eq 20 ] || { fail "20 sweep values, got $#"; finish; exit 1; }

slurm_wrap "$RECORD_RUN"
start_slurm_xsd --workers 1 --max-jobs 3 --worker "$TMP/wrap.sh"
body="{\"name\": \"fog\", \"base\": {\"scene_path\": \"scene.json\", \"render\": {\"mode\": \"xs\", \"max_spp\": $SPP},
      \"film\": {\"width\": $W, \"height\": $H}},
      \"sweep\": {\"field\": \"scene.media[0].density.base\", \"values\": [$(echo $values | tr ' ' ',')]}}"
batch=$(api POST /v1/batches -H 'Content-Type: application/json' --data-binary "$body")
check "batch: 201: $batch" test "$(status)" = 201
bid=$(printf '%s' "$batch" | jget id)

# The references meanwhile (the daemon's work is on the nodes).
k=0
for v in $values; do
    "$JSONTOOL" set film.width "$W" <"$ROOT/scene.json" | "$JSONTOOL" set film.height "$H" |
        "$JSONTOOL" set media.0.density.base "$v" >"$TMP/frame-$k.json" || fail "jsontool set $v"
    reference "$TMP/frame-$k.json" xs "$SPP" "$TMP/ref-$k.exr"
    k=$((k + 1))
done

batch_done() { api GET "/v1/batches/$bid" | jget counts.done; }
five_done() { [ "$(batch_done)" -ge 5 ] 2>/dev/null; }
check "5 frames done" wait_until 120 five_done
drained=xsn2
check "scontrol drains $drained" scontrol update nodename="$drained" state=drain reason=test
t_drain=$(date +%s.%N)
echo "$drained drained with $(batch_done) of 20 frames done: $(node_state "$drained")"
all_done() { [ "$(api GET "/v1/batches/$bid" | jget state)" = done ]; }
check "the batch ends done: $(api GET "/v1/batches/$bid" | jget counts)" wait_until 240 all_done
echo "batch done $((SECONDS - t0)) s after submission; $drained is $(node_state "$drained")"

batch=$(api GET "/v1/batches/$bid")
for k in $(seq 0 19); do
    j=$(printf '%s' "$batch" | jget "jobs.$k.id")
    fetch_result "$j" "$TMP/frame-$k.exr"
    same_bits "$TMP/ref-$k.exr" "$TMP/frame-$k.exr" "frame $k (density base $(printf '%s' "$batch" | jget "jobs.$k.batch_index"))"
done
before=$(awk -v d="$t_drain" -v n="$drained" '$3 == n && $4 < d' "$TMP/ctl/runs" | wc -l)
# A task the scheduler placed just before the drain may start a moment after it: 2 s of grace.
after=$(awk -v d="$t_drain" -v n="$drained" '$3 == n && $4 > d + 2' "$TMP/ctl/runs" | wc -l)
echo "tasks per node: $(awk '{ print $3 }' "$TMP/ctl/runs" | sort | uniq -c | tr -s ' \n' ' '); on $drained: $before before the drain, $after after"
check "$drained ran tasks before the drain" test "$before" -gt 0
check "$drained started no task after the drain" test "$after" -eq 0
for n in xsn1 xsn3; do
    check "$n ran tasks after the drain" test "$(awk -v d="$t_drain" -v n="$n" '$3 == n && $4 > d' "$TMP/ctl/runs" | wc -l)" -gt 0
done
check "$drained is drained: $(node_state "$drained")" test "$(node_state "$drained")" = drained
check "nothing in squeue at the end: $(slurm_jobs)" wait_until 15 slurm_empty
stop_xsd
echo "batch and checks took $((SECONDS - t0)) s"
finish
