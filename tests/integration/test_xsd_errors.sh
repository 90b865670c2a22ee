#!/usr/bin/env bash
# Bad input to xsd: each refused with its status and docs/API.md's JSON error, naming the
# field where there is one: malformed JSON, wrong types, NaN and infinity, unknown mode, width
# 0 or 100000, both or neither of scene and scene_path, scene_path with .. or absolute, a body
# over the limit, a head over the limit, a slow-loris head, a full queue, a missing and a wrong
# token on TCP, an unknown job id, an unknown route, a wrong method. Start-up refuses a
# non-loopback address without a token, a token file others can read, an unknown backend and
# a slurm.conf that does not exist.
. "$(dirname "$0")/xsd_lib.sh"

# expect_error STATUS CODE FIELD WHAT METHOD PATH [CURL ARGS...]
expect_error() {
    local st=$1 code=$2 field=$3 what=$4
    shift 4
    api "$@" >"$TMP/err.json"
    CHECKS=$((CHECKS + 1))
    local got
    got="$(status) $(jget error.code <"$TMP/err.json") $(jget error.field <"$TMP/err.json")"
    if [ "$got" != "$st $code $field" ]; then
        fail "$what: got '$got', wanted '$st $code $field': $(cat "$TMP/err.json")"
    fi
}
post() { printf '%s' "$1" >"$TMP/post.json"; }

"$XSD" --socket "$SOCK" --state "$STATE" --listen 127.0.0.1:0 --token-file /dev/null >"$TMP/out" 2>&1
check "a token file that is not a regular file is refused" grep -q "token-file.*not a regular file" "$TMP/out"
printf 'secret-token-123\n' >"$TMP/token"
chmod 644 "$TMP/token"
"$XSD" --socket "$SOCK" --state "$STATE" --listen 127.0.0.1:0 --token-file "$TMP/token" \
    >"$TMP/out" 2>&1
check "a token file readable by others is refused (exit 2)" test $? -eq 2
check "... with a message saying so" grep -q "readable or writable by group or others" "$TMP/out"
chmod 600 "$TMP/token"
"$XSD" --socket "$SOCK" --state "$STATE" --listen 0.0.0.0:0 >"$TMP/out" 2>&1
check "a non-loopback address without a token is refused (exit 2)" test $? -eq 2
check "... with a message saying so" grep -q "refusing to listen on the non-loopback address" "$TMP/out"
"$XSD" --socket "$SOCK" --state "$STATE" --backend pbs >"$TMP/out" 2>&1
check "an unknown backend is refused (exit 2)" test $? -eq 2
check "... naming the choices" grep -q -- "--backend: must be local or slurm, got 'pbs'" "$TMP/out"
"$XSD" --socket "$SOCK" --state "$STATE" --backend slurm --slurm-conf "$TMP/none.conf" >"$TMP/out" 2>&1
check "a missing slurm.conf is refused (exit 2)" test $? -eq 2
check "... naming the flag and the file" grep -q -- "--slurm-conf: $TMP/none.conf" "$TMP/out"
"$XSD" --socket "$SOCK" --state "$STATE" --workers 0 >"$TMP/out" 2>&1
check "--workers 0 is refused" grep -q -- "--workers: must be an integer in 1..1024" "$TMP/out"
printf 'workers = 2\nbogus = 1\n' >"$TMP/bad.conf"
"$XSD" --config "$TMP/bad.conf" >"$TMP/out" 2>&1
check "a config file with an unknown key is refused, naming the line" grep -q "bad.conf:2: unknown setting 'bogus'" "$TMP/out"

start_xsd --workers 1 --max-body 4096 --max-header 2048 --header-timeout 0.5 --max-queue 2 \
    --listen 127.0.0.1:0 --token-file "$TMP/token"
port=$(sed -n 's/.*tcp 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$XSD_LOG" | tail -1)

J=(POST /v1/jobs --data-binary)
expect_error 400 bad_json "" "malformed JSON" "${J[@]}" '{"scene_path": "scene.json"'
expect_error 400 bad_json "" "NaN (not JSON)" "${J[@]}" '{"scene_path": "scene.json", "render": {"max_spp": NaN}}'
expect_error 400 invalid_field render.max_spp "a string for a number" "${J[@]}" \
    '{"scene_path": "scene.json", "render": {"max_spp": "16"}}'
expect_error 400 invalid_field "render.weights[0]" "an infinite weight" "${J[@]}" \
    '{"scene_path": "scene.json", "render": {"weights": [1e999, 0]}}'
expect_error 400 invalid_field render.mode "unknown mode" "${J[@]}" \
    '{"scene_path": "scene.json", "render": {"mode": "fast"}}'
expect_error 400 invalid_field film.width "width 0" "${J[@]}" \
    '{"scene_path": "scene.json", "film": {"width": 0}}'
expect_error 413 too_large film.width "width 100000" "${J[@]}" \
    '{"scene_path": "scene.json", "film": {"width": 100000}}'
expect_error 400 missing_field scene "neither scene nor scene_path" "${J[@]}" '{"render": {"mode": "gold"}}'
expect_error 400 invalid_field scene "both scene and scene_path" "${J[@]}" \
    '{"scene_path": "scene.json", "scene": {}}'
expect_error 400 bad_path scene_path "scene_path with .." "${J[@]}" '{"scene_path": "../scene.json"}'
expect_error 400 bad_path scene_path "absolute scene_path" "${J[@]}" '{"scene_path": "/etc/passwd"}'
expect_error 400 bad_file scene_path "missing scene file" "${J[@]}" '{"scene_path": "nope.json"}'
big="{\"scene_path\": \"scene.json\", \"name\": \"$(head -c 5000 /dev/zero | tr '\0' a)\"}"
expect_error 413 too_large body "a body over the limit" "${J[@]}" "$big"
expect_error 413 too_large headers "a head over the limit" GET /v1/health \
    -H "X-Padding: $(head -c 3000 /dev/zero | tr '\0' a)"
expect_error 404 not_found id "unknown job id" GET /v1/jobs/j-999999
expect_error 404 not_found id "malformed job id" GET /v1/jobs/bogus
expect_error 404 not_found id "unknown job id to cancel" DELETE /v1/jobs/j-999999
expect_error 404 not_found path "unknown route" GET /v2/nothing
expect_error 405 method_not_allowed method "wrong method" PUT /v1/jobs
expect_error 400 invalid_field priority "priority of the wrong type" PATCH /v1/jobs/j-000001 \
    --data-binary '{"priority": "high"}'
expect_error 400 unknown_field name "patching another field" PATCH /v1/jobs/j-000001 \
    --data-binary '{"name": "x"}'
expect_error 400 invalid_field limit "bad list limit" GET '/v1/jobs?limit=0'

# The queue holds two unfinished jobs: the third is refused with 429. Pause the first so
# nothing finishes meanwhile.
q1=$(submit '{"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 2048}}')
api POST "/v1/jobs/$q1/pause" >/dev/null
q2=$(submit '{"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 2048}}')
api POST "/v1/jobs/$q2/pause" >/dev/null
expect_error 429 queue_full "" "a full queue" "${J[@]}" '{"scene_path": "scene.json"}'
api DELETE "/v1/jobs/$q1" >/dev/null
api DELETE "/v1/jobs/$q2" >/dev/null

# TCP: the token is checked before anything else.
tcp() {
    curl -s --max-time 10 -o "$TMP/err.json" -w '%{http_code}' "$@" >"$TMP/status"
}
tcp "http://127.0.0.1:$port/v1/health"
check "TCP without a token: 401 naming authorization" \
    test "$(status) $(jget error.code <"$TMP/err.json") $(jget error.field <"$TMP/err.json")" = "401 unauthorized authorization"
tcp -H 'Authorization: Bearer wrong-token-456' "http://127.0.0.1:$port/v1/jobs/j-999999"
check "TCP with a wrong token: 401 (not 404)" \
    test "$(status) $(jget error.code <"$TMP/err.json")" = "401 unauthorized"
tcp -H 'Authorization: Bearer secret-token-123' "http://127.0.0.1:$port/v1/health"
check "TCP with the token: 200" test "$(status)" = 200

# Slow loris: a head that never completes is answered 408 and cut off after the header time.
python3 - "$SOCK" >"$TMP/loris" <<'EOF'
import socket, sys, time
s = socket.socket(socket.AF_UNIX)
s.connect(sys.argv[1])
s.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n")
t0 = time.time()
data = b""
s.settimeout(5)
try:
    while True:
        chunk = s.recv(4096)
        if not chunk:
            break
        data += chunk
except socket.timeout:
    pass
print("%.2f %s" % (time.time() - t0, data.split(b"\r\n")[0].decode()))
EOF
read -r secs line <"$TMP/loris"
check "slow loris: 408 ($line after $secs s)" grep -q "408" <<<"$line"
check "slow loris: cut off near the header timeout ($secs s)" python3 -c "import sys; sys.exit(not 0.3 < $secs < 3)"
h=$(api GET /v1/health)
check "the daemon still serves: $h" test "$(printf '%s' "$h" | jget status)" = ok

# Keep-alive and pipelining: two requests in one write get two answers in order.
python3 - "$SOCK" >"$TMP/pipe" <<'EOF'
import socket, sys
s = socket.socket(socket.AF_UNIX)
s.connect(sys.argv[1])
s.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\nGET /v2/none HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
data = b""
while True:
    chunk = s.recv(65536)
    if not chunk:
        break
    data += chunk
import re
print(" ".join(re.findall(r"HTTP/1\.1 (\d\d\d) ", data.decode())))
EOF
check "pipelined requests answered in order: $(cat "$TMP/pipe")" test "$(cat "$TMP/pipe")" = "200 404"
stop_xsd
finish
