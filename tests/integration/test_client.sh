#!/usr/bin/env bash
# xsclient against a fake xsd (fake_xsd.py: the daemon's HTTP API over a Unix socket or TCP,
# recording every request): what the client sends for each command and flag, what it prints,
# and its exit codes (0 ok, 1 job failed or refused, 2 bad input, 3 no daemon). The real
# daemon's tests run the client against xsd itself.
. "$(dirname "$0")/lib.sh"

HERE=$(cd "$(dirname "$0")" && pwd)
FAKE="$HERE/fake_xsd.py"
REC="$TMP/requests.jsonl"
SOCK="$TMP/xsd.sock"
PIDS=()
trap 'for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null; done; rm -rf "$TMP"' EXIT

command -v python3 >/dev/null || { echo "SKIP: python3 is needed for the fake daemon"; exit 77; }

# start_fake READY-FILE ARGS...: a fake daemon in the background; waits until READY-FILE
# (its socket, or the file it writes its port to) exists.
start_fake() {
    local ready=$1; shift
    python3 "$FAKE" --record "$REC" "$@" &
    PIDS+=($!)
    for _ in $(seq 200); do
        if [ -e "$ready" ]; then return 0; fi
        sleep 0.05
    done
    echo "the fake daemon did not start" >&2
    exit 1
}

# last_request: the last request the fake recorded, as JSON.
last_request() { tail -n 1 "$REC"; }

# check_json DESCRIPTION PYTHON-EXPR: evaluates EXPR with r = the last request, b = its body
# parsed; fails when it is false.
check_json() {
    CHECKS=$((CHECKS + 1))
    if ! last_request | python3 -c '
import json, sys
r = json.loads(sys.stdin.read())
b = json.loads(r["body"]) if r["body"] else None
ok = eval(sys.argv[1])
if not ok:
    print("request was:", json.dumps(r), file=sys.stderr)
sys.exit(0 if ok else 1)' "$2"; then
        fail "$1: $2"
    fi
}

# check_out DESCRIPTION EXPECTED: stdout of the last expect_* equals EXPECTED.
check_out() {
    CHECKS=$((CHECKS + 1))
    [ "$(cat "$TMP/out")" = "$2" ] || fail "$1: stdout was \"$(cat "$TMP/out")\", wanted \"$2\""
}

# check_err DESCRIPTION NEEDLE: stderr of the last expect_* contains NEEDLE.
check_err() {
    CHECKS=$((CHECKS + 1))
    grep -qF -- "$2" "$TMP/err" || fail "$1: stderr lacks \"$2\": $(cat "$TMP/err")"
}

X="$XSCLIENT"
export XSFARM_SERVER="unix:$SOCK"
unset XSFARM_TOKEN_FILE

printf '{"film": {"width": 8, "height": 8},\n "camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "fov_deg": 40}}\n' >"$TMP/scene.json"
cp "$TMP/scene.json" "$TMP/fail.json"
printf '{"film": {"width": 8,\n  "height": }\n' >"$TMP/broken.json"

# ---- no daemon: exit 3 with how to start one ----
expect_exit 3 "cannot reach the daemon at unix:$SOCK (is xsd running? start it with: xsd" \
    "no daemon" "$X" status j-000001
expect_exit 3 "cannot reach the daemon at unix:$TMP/none.sock" "--server beats the environment" \
    "$X" --server "unix:$TMP/none.sock" list
# The default socket is the daemon's default.
expect_exit 3 "unix:$TMP/xdg/xsfarm/xsd.sock" "default socket under XDG_RUNTIME_DIR" \
    env -u XSFARM_SERVER XDG_RUNTIME_DIR="$TMP/xdg" "$X" list
expect_exit 3 "unix:/tmp/xsfarm-$(id -u)/xsd.sock" "default socket without XDG_RUNTIME_DIR" \
    env -u XSFARM_SERVER -u XDG_RUNTIME_DIR "$X" list
check_err "the default socket's hint is plain xsd" "start it with: xsd)"

# ---- usage errors are caught before any request: exit 2 ----
expect_exit 2 "unknown command" "unknown command" "$X" frobnicate
expect_exit 2 "--max-spp" "bad --max-spp" "$X" submit "$TMP/scene.json" --max-spp lots
expect_exit 2 "--weights" "bad --weights" "$X" submit "$TMP/scene.json" --weights 0.5
expect_exit 2 "line 2, column 13" "broken scene JSON" "$X" submit "$TMP/broken.json"
expect_exit 2 "nope.json" "missing scene file" "$X" submit "$TMP/nope.json"
expect_exit 2 "not both" "SCENE and --scene-path" "$X" submit "$TMP/scene.json" --scene-path a.json
expect_exit 2 "--server" "bad --server" "$X" --server ftp://x list
expect_exit 2 "-o" "fetch without -o" "$X" fetch j-000001
expect_exit 2 "unknown flag --frob" "unknown flag" "$X" list --frob
expect_ok "--help" "$X" --help
CHECKS=$((CHECKS + 1))
grep -q "^usage: xsclient" "$TMP/out" || fail "--help prints the usage on stdout"

start_fake "$SOCK" --socket "$SOCK"

# ---- submit: only the id on stdout, and the JSON matches the flags ----
expect_ok "submit" "$X" submit "$TMP/scene.json" --mode x --max-spp 32 --min-spp 2 \
    --weights 0.3,0.7 --op mul --priority -5 --name balls --width 64 --height 48
check_out "submit prints only the id" "j-000001"
check_json "submit posts a job" 'r["method"] == "POST" and r["path"] == "/v1/jobs"'
check_json "render flags" 'b["render"] == {"mode": "x", "max_spp": 32, "min_spp": 2, "weights": [0.3, 0.7], "op": "mul"}'
check_json "film, priority, name" 'b["film"] == {"width": 64, "height": 48} and b["priority"] == -5 and b["name"] == "balls"'
check_json "the scene goes inline" 'b["scene"] == json.load(open("'"$TMP/scene.json"'")) and "scene_path" not in b'
check_json "JSON content type" 'r["headers"]["content-type"] == "application/json"'
check_json "no token over the Unix socket" '"authorization" not in r["headers"]'

expect_ok "submit with defaults" "$X" submit "$TMP/scene.json"
check_json "no flags, no render or film" '"render" not in b and "film" not in b and "priority" not in b'
check_json "the name defaults to the file name" 'b["name"] == "scene"'

expect_ok "submit --scene-path" "$X" submit --scene-path balls_a.json --name sp
check_json "--scene-path sends scene_path" 'b["scene_path"] == "balls_a.json" and "scene" not in b'

expect_ok "submit --json" "$X" --json submit "$TMP/scene.json"
check_out "submit --json prints the answer" '{"id": "j-000004", "state": "queued"}'

# ---- the daemon's errors ----
expect_exit 2 "xsclient: film.width: must be an integer in 1..16384, got 0" "400 → exit 2" \
    "$X" submit "$TMP/scene.json" --width 0
check_out "nothing on stdout after a 400" ""
expect_exit 2 "render.mode: unknown mode" "the field is named when the message lacks it" \
    "$X" submit "$TMP/scene.json" --mode fast
expect_exit 2 "xsclient: no such job j-000099" "404 → exit 2" "$X" status j-000099
expect_exit 2 "no such job j-000099" "404 on wait" "$X" wait j-000099
expect_exit 2 "no such job j-000099" "404 on cancel" "$X" cancel j-000099

# ---- status, list ----
expect_ok "status" "$X" status j-000001
CHECKS=$((CHECKS + 1))
grep -q "state     queued" "$TMP/out" || fail "status shows the state: $(cat "$TMP/out")"
expect_ok "status --json" "$X" status j-000001 --json
CHECKS=$((CHECKS + 1))
python3 -c 'import json,sys; j=json.load(open(sys.argv[1])); sys.exit(j["id"] != "j-000001")' \
    "$TMP/out" || fail "status --json prints the job's JSON: $(cat "$TMP/out")"
expect_ok "list" "$X" list --state queued --state done --limit 5
check_json "list filters" 'r["path"] == "/v1/jobs?state=queued&state=done&limit=5"'
CHECKS=$((CHECKS + 1))
[ "$(grep -c '^j-' "$TMP/out")" -eq 4 ] || fail "list shows the 4 queued jobs: $(cat "$TMP/out")"

# ---- wait: plain progress lines when stderr is not a terminal ----
expect_ok "wait" "$X" wait j-000001 -o "$TMP/w.exr"
check_err "wait starts with the state" "j-000001 queued"
check_err "wait shows tiles" "j-000001 rendering: 2/4 tiles, 50%"
check_err "wait ends done" "j-000001 done: 4/4 tiles, 100%"
check_out "wait prints nothing on stdout" ""
CHECKS=$((CHECKS + 1))
[ "$(grep -c 'rendering: 2/4 tiles' "$TMP/err")" -eq 1 ] || fail "one line per step: $(cat "$TMP/err")"
CHECKS=$((CHECKS + 1))
printf '\166\057\061\001FAKE-EXR j-000001' | cmp -s - "$TMP/w.exr" || fail "wait -o writes the result"

expect_ok "wait --json" "$X" wait j-000001 --json
CHECKS=$((CHECKS + 1))
python3 -c 'import json,sys; j=json.load(open(sys.argv[1])); sys.exit(j["state"] != "done")' \
    "$TMP/out" || fail "wait --json prints the final job: $(cat "$TMP/out")"

# submit --wait: the id first, then the outcome as the exit code
expect_ok "submit --wait -o" "$X" submit "$TMP/scene.json" --wait -o "$TMP/s.exr"
check_out "submit --wait prints only the id" "j-000005"
check_err "submit --wait shows progress" "j-000005 done"
CHECKS=$((CHECKS + 1))
printf '\166\057\061\001FAKE-EXR j-000005' | cmp -s - "$TMP/s.exr" || fail "submit -o writes the result"
expect_exit 1 "job j-000006 failed: tile 2: the worker crashed: boom" "a failed job → exit 1" \
    "$X" submit "$TMP/fail.json" --wait -o "$TMP/f.exr"
check_out "a failed job still printed its id" "j-000006"
CHECKS=$((CHECKS + 1))
[ ! -e "$TMP/f.exr" ] || fail "a failed job writes no output"
expect_exit 2 "cannot write into" "-o into a missing folder, before submitting" \
    "$X" submit "$TMP/scene.json" --wait -o "$TMP/no/such/dir/x.exr"

# A daemon without an event stream is polled.
expect_ok "wait by polling" "$X" submit --scene-path x.json --name noevents --wait
check_err "polling reaches done" "done: 4/4 tiles"

# ---- fetch ----
expect_ok "fetch" "$X" fetch j-000001 -o "$TMP/f1.exr" --png "$TMP/f1.png"
CHECKS=$((CHECKS + 1))
printf '\166\057\061\001FAKE-EXR j-000001' | cmp -s - "$TMP/f1.exr" || fail "fetch writes the result"
CHECKS=$((CHECKS + 1))
printf '\211PNG FAKE j-000001' | cmp -s - "$TMP/f1.png" || fail "fetch --png writes the preview"
expect_ok "fetch --maps" "$X" fetch j-000001 --maps -o "$TMP/m.exr"
check_json "--maps asks for the maps" 'r["path"] == "/v1/jobs/j-000001/maps"'
expect_ok "fetch -o -" "$X" fetch j-000001 -o -
check_out "fetch -o - writes to stdout" "$(printf '\166\057\061\001FAKE-EXR j-000001')"
expect_exit 1 "j-000002: the result is ready when the job is done" "fetch before done → 409 → exit 1" \
    "$X" fetch j-000002 -o "$TMP/early.exr"
CHECKS=$((CHECKS + 1))
[ -z "$(ls "$TMP" | grep early)" ] || fail "a refused fetch leaves no file: $(ls "$TMP")"
expect_ok "submit gold" "$X" submit "$TMP/scene.json" --mode gold
GOLD=$(cat "$TMP/out")
expect_exit 1 "$GOLD: a gold job has no maps" "no maps for gold → exit 1" \
    "$X" fetch "$GOLD" --maps -o "$TMP/gm.exr"

# ---- job operations ----
expect_ok "pause" "$X" pause j-000002
check_out "pause prints the new state" "j-000002 paused"
check_json "pause is a POST" 'r["method"] == "POST" and r["path"] == "/v1/jobs/j-000002/pause" and r["headers"]["content-length"] == "0"'
expect_ok "resume" "$X" resume j-000002
check_out "resume prints the new state" "j-000002 queued"
expect_ok "retry" "$X" retry j-000002
check_json "retry" 'r["path"] == "/v1/jobs/j-000002/retry"'
expect_ok "priority" "$X" priority j-000002 -7
check_json "priority is a PATCH" 'r["method"] == "PATCH" and b == {"priority": -7}'
check_out "priority prints it" "j-000002 priority -7"
expect_ok "cancel" "$X" cancel j-000002
check_json "cancel is a DELETE" 'r["method"] == "DELETE" and r["path"] == "/v1/jobs/j-000002"'
check_out "cancel prints the state" "j-000002 cancelled"
expect_exit 1 "j-000001 is already done" "cancel a finished job → 409 → exit 1" "$X" cancel j-000001
expect_ok "cancel --json" "$X" cancel j-000003 --json
CHECKS=$((CHECKS + 1))
python3 -c 'import json,sys; j=json.load(open(sys.argv[1])); sys.exit(j["state"] != "cancelled")' \
    "$TMP/out" || fail "cancel --json prints the job"
expect_exit 2 "no such job a/b" "an id with a slash stays one path segment" "$X" status "a/b"
check_json "the slash is escaped" 'r["path"] == "/v1/jobs/a%2Fb"'

# ---- logs ----
expect_ok "logs" "$X" logs j-000001 --tile 2
check_out "logs prints the tile's log" "$(printf '== tile 2 (attempt 1) ==\nrendered tile 2 of j-000001')"
check_json "logs --tile" 'r["path"] == "/v1/jobs/j-000001/log?tile=2"'
# logs -f streams: the first line shows before the (2 s later) end of the body.
"$X" logs j-000001 -f >"$TMP/follow.out" 2>"$TMP/follow.err" &
LPID=$!
for _ in $(seq 60); do grep -q "first line" "$TMP/follow.out" && break; sleep 0.05; done
CHECKS=$((CHECKS + 1))
if ! grep -q "first line" "$TMP/follow.out" || grep -q "last line" "$TMP/follow.out"; then
    fail "logs -f shows lines as they come: $(cat "$TMP/follow.out")"
fi
wait "$LPID"
LRC=$?
CHECKS=$((CHECKS + 1))
[ "$LRC" -eq 0 ] && [ "$(head -n 1 "$TMP/follow.out")" = "first line" ] &&
    [ "$(tail -n 1 "$TMP/follow.out")" = "last line" ] && [ "$(wc -l <"$TMP/follow.out")" -eq 10 ] ||
    fail "logs -f prints the whole chunked body: $(cat "$TMP/follow.out" "$TMP/follow.err")"
check_json "logs -f asks to follow" 'r["path"] == "/v1/jobs/j-000001/log?follow=1"'

# ---- batch ----
N_BEFORE=$(wc -l <"$REC")
expect_exit 2 "nope.json" "batch checks every file before sending any" \
    "$X" batch "$TMP/scene.json" "$TMP/nope.json"
CHECKS=$((CHECKS + 1))
[ "$(wc -l <"$REC")" -eq "$N_BEFORE" ] || fail "a batch with a missing file sent something"
expect_ok "batch" "$X" batch "$TMP/scene.json" "$TMP/scene.json" --mode s
CHECKS=$((CHECKS + 1))
[ "$(wc -l <"$TMP/out")" -eq 3 ] && head -n 1 "$TMP/out" | grep -q '^b-[0-9]*$' &&
    ! tail -n +2 "$TMP/out" | grep -qv '^j-[0-9]*$' ||
    fail "batch prints the batch id, then one job id per line: $(cat "$TMP/out")"
check_json "batch posts one batch" 'r["path"] == "/v1/batches" and len(b["jobs"]) == 2'
check_json "batch applies the flags" 'b["jobs"][1]["render"] == {"mode": "s"} and "camera" in b["jobs"][0]["scene"]'
printf '{"base": {"scene_path": "s.json"}, "sweep": {"field": "scene.media[0].g", "values": [0, 0.5]}}\n' >"$TMP/sweep.json"
expect_ok "batch of one generator file" "$X" batch "$TMP/sweep.json" --max-spp 4 --name fog
check_json "a lone generator goes out as it is, flags in its base" \
    'b["base"]["render"] == {"max_spp": 4} and b["name"] == "fog" and b["sweep"]["values"] == [0, 0.5]'
CHECKS=$((CHECKS + 1))
[ "$(wc -l <"$TMP/out")" -eq 3 ] || fail "two frames, two job ids: $(cat "$TMP/out")"
expect_ok "batch of a scene on stdin" sh -c "\"\$0\" batch - --width 4 <\"\$1\"" "$X" "$TMP/scene.json"
check_json "a scene from stdin is one job with the flags" \
    'len(b["jobs"]) == 1 and b["jobs"][0]["film"] == {"width": 4} and "camera" in b["jobs"][0]["scene"]'
expect_exit 1 "failed" "batch --wait with a failing job → exit 1" \
    "$X" batch "$TMP/scene.json" "$TMP/fail.json" --wait
check_err "batch --wait reports the failed job" "the worker crashed"
check_err "batch --wait shows the batch's progress" "2 jobs done"
expect_ok "batch --wait, all done" "$X" batch "$TMP/scene.json" "$TMP/sweep.json" --wait
check_err "batch --wait ends done" "done: 3/3 jobs done"

# ---- a daemon that dies while we wait: retried for --timeout, then exit 3 ----
expect_exit 3 "cannot reach the daemon" "lost daemon → exit 3" \
    "$X" --timeout 1 submit --scene-path x.json --name vanish --wait
check_err "the loss is reported" "lost the daemon"

# ---- TCP with a token ----
rm -f "$REC"
start_fake "$TMP/port" --listen --port-file "$TMP/port" --token s3cret
PORT=$(cat "$TMP/port")
printf '  s3cret \n' >"$TMP/token"
printf 'wrong\n' >"$TMP/bad-token"
expect_ok "TCP with a token" "$X" --server "http://127.0.0.1:$PORT" --token-file "$TMP/token" \
    submit "$TMP/scene.json"
check_out "TCP submit prints the id" "j-000001"
check_json "the token is sent, trimmed" 'r["headers"]["authorization"] == "Bearer s3cret"'
check_json "the Host header names the server" 'r["headers"]["host"] == "127.0.0.1:'"$PORT"'"'
expect_ok "token from XSFARM_TOKEN_FILE" env XSFARM_TOKEN_FILE="$TMP/token" \
    "$X" --server "http://127.0.0.1:$PORT" status j-000001
expect_exit 2 "wants a token" "TCP without a token → 401 → exit 2" \
    "$X" --server "http://127.0.0.1:$PORT" status j-000001
expect_exit 2 "refused the token" "a wrong token → exit 2" \
    "$X" --server "http://127.0.0.1:$PORT" --token-file "$TMP/bad-token" status j-000001
expect_exit 2 "--token-file" "a missing token file → exit 2" \
    "$X" --server "http://127.0.0.1:$PORT" --token-file "$TMP/none" status j-000001
expect_ok "TCP wait" "$X" --server "http://127.0.0.1:$PORT" --token-file "$TMP/token" wait j-000001
check_err "TCP wait ends done" "j-000001 done"

finish
