#!/usr/bin/env bash
# xsd end to end: jobs submitted over the Unix socket (inline scene and scene_path) and over
# TCP with a bearer token finish, and their results equal `xsworker render` of the same scene
# and mode bit for bit, for 1, 2 and 3 workers (light-tracing shares included); the prepass cache is used on the second run;
# /v1/health and /metrics answer, the latter as valid Prometheus text; SIGTERM exits 0.
. "$(dirname "$0")/xsd_lib.sh"

reference "$ROOT/scene.json" gold 4 "$TMP/ref-gold.exr"
reference "$ROOT/scene.json" xs 4 "$TMP/ref-xs.exr"
reference "$ROOT/scene.json" xs-adaptive 4 "$TMP/ref-xsa.exr"
"$JSONTOOL" set materials.red '{"type": "conductor", "albedo": [0.9, 0.9, 0.9], "roughness": 0.1}' \
    <"$ROOT/scene.json" >"$ROOT/chrome.json"
reference "$ROOT/chrome.json" xs 4 "$TMP/ref-chrome.exr"
INLINE=$(python3 -c 'import json,sys; print(json.dumps({"scene": json.load(open(sys.argv[1])), "render": {"mode": "xs", "max_spp": 4}}))' "$ROOT/scene.json")

for w in 1 2 3; do
    start_xsd --workers "$w" || break
    g=$(submit '{"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 4}}')
    x=$(submit "$INLINE")
    a=$(submit '{"scene_path": "scene.json", "render": {"mode": "xs-adaptive", "max_spp": 4}}')
    for id in $g $x $a; do wait_state "$id" done 60; done
    fetch_result "$g" "$TMP/g$w.exr"
    fetch_result "$x" "$TMP/x$w.exr"
    fetch_result "$a" "$TMP/a$w.exr"
    same_bits "$TMP/ref-gold.exr" "$TMP/g$w.exr" "gold, $w workers"
    same_bits "$TMP/ref-xs.exr" "$TMP/x$w.exr" "xs (inline scene), $w workers"
    same_bits "$TMP/ref-xsa.exr" "$TMP/a$w.exr" "xs-adaptive, $w workers"
    # The chrome variant's sphere under the point light makes light tracing carry caustics:
    # several tiles, each share traced by the tile holding its anchor, added by the stitcher.
    c=$(submit '{"scene_path": "chrome.json", "render": {"mode": "xs", "max_spp": 4}}')
    wait_state "$c" done 60
    fetch_result "$c" "$TMP/c$w.exr"
    same_bits "$TMP/ref-chrome.exr" "$TMP/c$w.exr" "chrome (light tracing), $w workers"
    ls "$STATE"/jobs/"$c"/tiles/tile-*.light-*.exr >/dev/null 2>&1 ||
        fail "chrome, $w workers: no light-tracing shares beside the tiles"
    "$EXRTOOL" stat "$TMP/c$w.exr" | grep -q "attr xs.light_paths" ||
        fail "chrome, $w workers: the result has no light tracing"
    job=$(api GET "/v1/jobs/$x")
    check "tiles done = total with $w workers: $job" \
        test "$(printf '%s' "$job" | jget tiles.done)" = "$(printf '%s' "$job" | jget tiles.total)"
    check "samples done = total: $job" \
        test "$(printf '%s' "$job" | jget samples.done)" = "$(printf '%s' "$job" | jget samples.total)"
    "$EXRTOOL" stat "$TMP/x$w.exr" >"$TMP/stat"
    check "result carries xs.job_id $x" grep -q "attr xs.job_id $x" "$TMP/stat"
    check "result carries xs.mode" grep -q "attr xs.mode xs" "$TMP/stat"
    api GET "/v1/jobs/$x/maps" >/dev/null
    check "maps of an xs job: 200" test "$(status)" = 200
    api GET "/v1/jobs/$g/maps" >/dev/null
    check "maps of a gold job: 404" test "$(status)" = 404
    stop_xsd
done
check "second runs take the prepass from the cache" grep -q "prepass maps from the cache" "$XSD_LOG"

# Only the medium changes: the prepass reuses the cached depth buffer, and the image is still
# what xsworker render makes of the new scene.
sed 's/"sigma_s": \[0.2, 0.2, 0.2\]/"sigma_s": [0.5, 0.4, 0.3]/' "$ROOT/scene.json" >"$ROOT/thicker.json"
check "the medium was changed" test "$(cksum <"$ROOT/scene.json")" != "$(cksum <"$ROOT/thicker.json")"
reference "$ROOT/thicker.json" xs 4 "$TMP/ref-thicker.exr"
start_xsd --workers 2
id=$(submit '{"scene_path": "thicker.json", "render": {"mode": "xs", "max_spp": 4}}')
wait_state "$id" done 60
fetch_result "$id" "$TMP/thicker.exr"
same_bits "$TMP/ref-thicker.exr" "$TMP/thicker.exr" "changed medium, depth reused"
api GET "/v1/jobs/$id/log" >"$TMP/thicker.log"
check "the prepass reused the cached depth buffer" grep -q "reusing the cached depth buffer" "$TMP/thicker.log"
stop_xsd

# TCP on loopback with a token.
printf 'secret-token-123\n' >"$TMP/token"
chmod 600 "$TMP/token"
start_xsd --workers 2 --listen 127.0.0.1:0 --token-file "$TMP/token"
port=$(sed -n 's/.*tcp 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$XSD_LOG" | tail -1)
check "the TCP port is logged" test -n "$port"
body=$(curl -s -X POST -H 'Authorization: Bearer secret-token-123' -w '\n%{http_code}' \
    --data-binary '{"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 4}}' \
    "http://127.0.0.1:$port/v1/jobs")
check "TCP submit with the token: 201 ($body)" test "$(printf '%s' "$body" | tail -1)" = 201
id=$(printf '%s' "$body" | head -1 | jget id)
wait_state "$id" done 60
curl -s -H 'Authorization: Bearer secret-token-123' -o "$TMP/tcp.exr" \
    "http://127.0.0.1:$port/v1/jobs/$id/result"
same_bits "$TMP/ref-gold.exr" "$TMP/tcp.exr" "gold over TCP"

# Health and metrics.
h=$(api GET /v1/health)
check "health ok: $h" test "$(printf '%s' "$h" | jget status)" = ok
check "health has uptime: $h" test -n "$(printf '%s' "$h" | jget uptime_seconds)"
api GET /metrics >"$TMP/metrics"
check "metrics: 200" test "$(status)" = 200
# A small Prometheus text-format parser: every line is a comment (# HELP / # TYPE NAME KIND)
# or `name{label="value",...} number`; every sample's family has a TYPE line.
check "metrics parse as Prometheus text" awk '
    /^# HELP [a-zA-Z_:][a-zA-Z0-9_:]* / { next }
    /^# TYPE [a-zA-Z_:][a-zA-Z0-9_:]* (counter|gauge|histogram|summary|untyped)$/ { typed[$3] = 1; next }
    /^[a-zA-Z_:][a-zA-Z0-9_:]*(\{([a-zA-Z_][a-zA-Z0-9_]*="[^"]*",?)*\})? [-+]?([0-9.]+([eE][-+]?[0-9]+)?|NaN|\+Inf|-Inf)$/ {
        name = $1; sub(/\{.*/, "", name); base = name
        sub(/_(bucket|sum|count)$/, "", base)
        if (!(name in typed) && !(base in typed)) { print "untyped: " $0; bad = 1 }
        n++; next }
    { print "bad line: " $0; bad = 1 }
    END { exit bad || n < 10 }' "$TMP/metrics"
for m in 'xsfarm_jobs{state="done"}' xsfarm_queue_length xsfarm_tiles_rendered_total \
    xsfarm_worker_restarts_total xsfarm_samples_per_second \
    'xsfarm_http_requests_total{route="/v1/jobs",status="201"}' \
    'xsfarm_http_request_duration_seconds_bucket{le="+Inf"}'; do
    check "metrics have $m" grep -qF "$m " "$TMP/metrics"
done
check "fourteen done jobs counted" grep -q '^xsfarm_jobs{state="done"} 14$' "$TMP/metrics"
stop_xsd
check "the socket is removed at exit" test ! -e "$SOCK"
finish
