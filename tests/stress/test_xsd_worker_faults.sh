#!/usr/bin/env bash
# Worker faults at random: while six jobs render, a worker chosen at random is sent SIGKILL
# or SIGSEGV every fraction of a second, and now and then one that is rendering a tile is
# stopped with SIGSTOP (it hangs: the daemon must kill it at the tile timeout and render the
# tile elsewhere). Every job must end done, bit-identical to `xsworker render`; the tiles of
# the hung workers say they timed out. XS_FAULT_SEED (random) repeats a run.
. "$(dirname "$0")/stress_lib.sh"

seed=${XS_FAULT_SEED:-$$}
RANDOM=$seed
echo "worker faults: seed $seed"
sed 's/"width": 16, "height": 12/"width": 48, "height": 32/' "$ROOT/tiny.json" >"$ROOT/small.json"
reference "$ROOT/small.json" gold 512 "$TMP/ref.exr"

start_xsd --workers 2 --tile-timeout 2 --tile-attempts 30 --lag-ms 0
ids=()
for k in 1 2 3 4 5 6; do
    ids+=("$(submit '{"scene_path": "small.json", "render": {"mode": "gold", "max_spp": 512}}')")
done

# workers: pids of the daemon's `xsworker serve` children.
workers() {
    local p
    for p in $(pgrep -P "$XSD_PID"); do
        tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null | grep -q " serve " && echo "$p"
    done
}
# rendering_worker: the pid of a worker that has a tile now (from the job's tile list).
rendering_worker() {
    local id
    for id in "${ids[@]}"; do
        api GET "/v1/jobs/$id/tiles" | python3 -c '
import json, sys
t = [x["pid"] for x in json.load(sys.stdin)["tiles"] if x["state"] == "rendering" and x.get("pid")]
print(t[0]) if t else sys.exit(1)' && return 0
    done
    return 1
}
# holds_tile PID: the worker has a tile in the rendering state now.
holds_tile() {
    local id
    for id in "${ids[@]}"; do
        api GET "/v1/jobs/$id/tiles" | python3 -c '
import json, sys
pid = int(sys.argv[1])
sys.exit(0 if any(x["state"] == "rendering" and x.get("pid") == pid
                  for x in json.load(sys.stdin)["tiles"]) else 1)' "$1" && return 0
    done
    return 1
}
unfinished() {
    api GET '/v1/jobs?state=queued&state=rendering&state=stitching&state=prepass&limit=100' |
        grep -o '"id":"' | wc -l
}

n_kill=0 n_segv=0 n_stop=0 stopped=" "
while [ "$(unfinished)" -gt 0 ] && [ $((n_kill + n_segv + n_stop)) -lt 24 ]; do
    sleep "0.$((2 + RANDOM % 6))"
    if [ $((RANDOM % 6)) = 0 ] && [ "$n_stop" -lt 3 ]; then
        v=$(rendering_worker) || continue
        kill -STOP "$v" 2>/dev/null || continue
        # The worker may have finished that tile between the look and the stop: it is a hung
        # tile only if the worker still holds one now (stopped, it cannot finish it any more).
        # The pause lets xsd read a "done" line the worker wrote just before it was stopped.
        sleep 0.3
        if holds_tile "$v"; then
            n_stop=$((n_stop + 1)) && echo "SIGSTOP $v" && stopped+=" $v "
        else
            kill -CONT "$v" 2>/dev/null
        fi
        continue
    fi
    # Stopped workers are left to the tile timeout.
    mapfile -t ws < <(workers | while read -r p; do [[ $stopped == *" $p "* ]] || echo "$p"; done)
    [ "${#ws[@]}" -gt 0 ] || continue
    v=${ws[$((RANDOM % ${#ws[@]}))]}
    if [ $((RANDOM % 2)) = 0 ]; then
        kill -KILL "$v" 2>/dev/null && n_kill=$((n_kill + 1)) && echo "SIGKILL $v"
    else
        kill -SEGV "$v" 2>/dev/null && n_segv=$((n_segv + 1)) && echo "SIGSEGV $v"
    fi
done
echo "faults sent: SIGKILL $n_kill, SIGSEGV $n_segv, SIGSTOP $n_stop"
check "at least 6 faults were sent before the jobs ended ($((n_kill + n_segv + n_stop)))" \
    test $((n_kill + n_segv + n_stop)) -ge 6
lost=0
for id in "${ids[@]}"; do
    wait_state "$id" done 180 || { lost=$((lost + 1)); continue; }
    fetch_result "$id" "$TMP/got.exr"
    same_bits "$TMP/ref.exr" "$TMP/got.exr" "job $id under worker faults"
done
restarts=0
for id in "${ids[@]}"; do
    r=$(api GET "/v1/jobs/$id" | jget worker_restarts)
    restarts=$((restarts + ${r:-0}))
done
check "the jobs count the restarted workers ($restarts >= $((n_kill + n_segv)))" \
    test "$restarts" -ge $((n_kill + n_segv))
if [ "$n_stop" -gt 0 ]; then
    timeouts=$(grep -c "did not finish within the tile timeout of 2 s" "$XSD_LOG")
    check "each hung worker's tile timed out ($timeouts of $n_stop)" test "$timeouts" -ge "$n_stop"
fi
check "no stopped worker is left behind" test -z "$(ps -o stat= -p "$(workers | tr '\n' ',' | sed 's/,$//')" 2>/dev/null | grep T)"
count fault worker_sigkill "$n_kill"
count fault worker_sigsegv "$n_segv"
count fault worker_sigstop_timeout "$n_stop"
count jobs accepted ${#ids[@]}
count jobs lost "$lost"
stop_xsd
finish
