#!/usr/bin/env bash
# Durability of xsd: kill -9 of the daemon while a job renders, then a new daemon on the same
# state folder. Every accepted job is still there; the rendering job completes with the same
# bits as `xsworker render`; tiles finished before the kill are not rendered again (each has
# exactly one attempt header in its log), except one whose file was damaged while the daemon
# was down, which is found unsound and rendered again; a queued job submitted before the kill
# runs too. The scene's sphere is chrome, so light tracing's shares (written beside the tiles
# that carry them) must survive the restart too.
. "$(dirname "$0")/xsd_lib.sh"

"$JSONTOOL" set materials.red '{"type": "conductor", "albedo": [0.9, 0.9, 0.9], "roughness": 0.1}' \
    <"$ROOT/scene.json" >"$ROOT/chrome.json"
reference "$ROOT/chrome.json" gold 2048 "$TMP/ref-slow.exr"
reference "$ROOT/chrome.json" xs 4 "$TMP/ref-xs.exr"

start_xsd --workers 2
id=$(submit '{"scene_path": "chrome.json", "render": {"mode": "gold", "max_spp": 2048}}')
queued=$(submit '{"scene_path": "chrome.json", "render": {"mode": "xs", "max_spp": 4}}')
two_done() {
    local n
    n=$(api GET "/v1/jobs/$id" | jget tiles.done)
    [ -n "$n" ] && [ "$n" -ge 2 ]
}
check "two tiles finish" wait_until 60 two_done
api GET "/v1/jobs/$id/tiles" >"$TMP/before.json"
kill -KILL "$XSD_PID"
wait "$XSD_PID" 2>/dev/null
XSD_PID=
python3 -c 'import json,sys; print(" ".join(str(t["id"]) for t in json.load(open(sys.argv[1]))["tiles"] if t["state"] == "done"))' \
    "$TMP/before.json" >"$TMP/done_before"
total=$(python3 -c 'import json,sys; print(len(json.load(open(sys.argv[1]))["tiles"]))' "$TMP/before.json")
n_before=$(wc -w <"$TMP/done_before")
check "some but not all tiles were done at the kill ($n_before of $total)" test "$n_before" -lt "$total"
# Damage one finished tile's file while the daemon is down: it must be found unsound and
# rendered again rather than stitched.
set -- $(cat "$TMP/done_before")
broken=$1
shift
printf '%s\n' "$@" >"$TMP/done_before"
tfile=$(printf '%s/jobs/%s/tiles/tile-%04d.exr' "$STATE" "$id" "$broken")
check "the tile file exists" test -s "$tfile"
head -c 100 "$tfile" >"$TMP/trunc" && cp "$TMP/trunc" "$tfile"
n_before=$((n_before - 1))

start_xsd --workers 2
job=$(api GET "/v1/jobs/$id")
check "the job is still there after kill -9: $job" test "$(printf '%s' "$job" | jget id)" = "$id"
wait_state "$id" done 60
wait_state "$queued" done 60
fetch_result "$id" "$TMP/resumed.exr"
same_bits "$TMP/ref-slow.exr" "$TMP/resumed.exr" "job resumed after kill -9 of xsd"
"$EXRTOOL" stat "$TMP/resumed.exr" | grep -q "attr xs.light_paths" ||
    fail "the resumed job has no light tracing"
fetch_result "$queued" "$TMP/queued.exr"
same_bits "$TMP/ref-xs.exr" "$TMP/queued.exr" "job queued before kill -9 of xsd"
for t in $(cat "$TMP/done_before"); do
    n=$(api GET "/v1/jobs/$id/log?tile=$t" | grep -c "^== tile $t (attempt")
    check "tile $t, done before the kill, was rendered once (headers: $n)" test "$n" = 1
done
n=$(api GET "/v1/jobs/$id/log?tile=$broken" | grep -c "^== tile $broken (attempt")
check "the damaged tile $broken was rendered again (headers: $n)" test "$n" = 2
check "the daemon reports the kept tiles" grep -q "resuming with [0-9]* of $total tiles kept" "$XSD_LOG"
kept=$(sed -n "s/.*job $id: resuming with \([0-9]*\) of.*/\1/p" "$XSD_LOG" | tail -1)
check "at least the $n_before tiles done before the kill were kept (kept $kept)" test "${kept:-0}" -ge "$n_before"
stop_xsd

# A clean restart finds nothing to do and the same jobs.
start_xsd --workers 2
list=$(api GET "/v1/jobs?state=done")
check "both jobs are listed done after a clean restart" \
    test "$(printf '%s' "$list" | python3 -c 'import json,sys; print(len(json.load(sys.stdin)["jobs"]))')" = 2
stop_xsd
finish
