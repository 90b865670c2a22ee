# Helpers for the integration tests of xsd (sourced after lib.sh): test scenes, starting and
# stopping a real daemon on a Unix socket under $TMP (and TCP on loopback), API calls through
# curl, JSON field extraction, and waiting for a job's state. Every daemon started here is
# stopped on exit, by its own pid.
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

SOCK="$TMP/xsd.sock"
STATE="$TMP/state"
ROOT="$TMP/root"
XSD_LOG="$TMP/xsd.log"
XSD_PID=
mkdir -p "$ROOT"

xsd_cleanup() {
    if [ -n "$XSD_PID" ] && kill -0 "$XSD_PID" 2>/dev/null; then
        kill -KILL "$XSD_PID" 2>/dev/null
        wait "$XSD_PID" 2>/dev/null
    fi
    rm -rf "$TMP"
}
trap xsd_cleanup EXIT

# The test scene (tests/data/fog_sphere.json): 32x24, a sphere on a floor in height fog. Film
# overrides change its cost.
write_scene() {
    cp "$(dirname "${BASH_SOURCE[0]}")/../data/fog_sphere.json" "$ROOT/${1:-scene}.json"
}
write_scene scene

# write_junk_scene NAME: $ROOT/NAME.json, the test scene with a mesh that does not parse
# (assets/junk.ply), so a job on it fails when its worker loads the scene.
write_junk_scene() {
    mkdir -p "$ROOT/assets"
    printf 'ply\nformat ascii 1.0\nelement vertex 3\nthis is not a mesh\n' >"$ROOT/assets/junk.ply"
    "$JSONTOOL" set shapes.1 '{"type": "mesh", "file": "assets/junk.ply", "material": "red"}' \
        <"$ROOT/scene.json" >"$ROOT/$1.json"
}

# start_xsd [FLAGS...]: starts the daemon and waits until /v1/health answers.
start_xsd() {
    "$XSD" --socket "$SOCK" --state "$STATE" --scene-root "$ROOT" "$@" >>"$XSD_LOG" 2>&1 &
    XSD_PID=$!
    local i
    for i in $(seq 200); do
        if curl -s --max-time 2 --unix-socket "$SOCK" http://xsd/v1/health >/dev/null 2>&1; then
            return 0
        fi
        kill -0 "$XSD_PID" 2>/dev/null || break
        sleep 0.05
    done
    fail "xsd did not start: $(tail -5 "$XSD_LOG")"
    return 1
}

# stop_xsd: SIGTERM, then the exit status must be 0.
stop_xsd() {
    CHECKS=$((CHECKS + 1))
    kill -TERM "$XSD_PID"
    wait "$XSD_PID"
    local rc=$?
    [ "$rc" -eq 0 ] || fail "xsd exited $rc after SIGTERM: $(tail -5 "$XSD_LOG")"
    XSD_PID=
}

# api METHOD PATH [CURL ARGS...]: the body on stdout, the status in $TMP/status.
api() {
    local method=$1 path=$2
    shift 2
    curl -s --max-time 60 --unix-socket "$SOCK" -X "$method" -o "$TMP/body" \
        -w '%{http_code}' "$@" "http://xsd$path" >"$TMP/status"
    cat "$TMP/body"
}

status() { cat "$TMP/status"; }

# jget FIELD[.SUB...]: a field of the JSON on stdin ("" when absent, "null" for null).
jget() { "$JSONTOOL" get "$1" 2>/dev/null; }

# job_state ID: the job's state, read with sed rather than a Python, which takes a second to
# start on a machine whose cores the workers keep busy.
job_state() {
    api GET "/v1/jobs/$1" | sed -n 's/^{"id":"[^"]*","name":[^,]*,"state":"\([a-z]*\)".*/\1/p'
}

# submit JSON: prints the new job's id (and checks 201).
submit() {
    local body
    body=$(api POST /v1/jobs -H 'Content-Type: application/json' --data-binary "$1")
    CHECKS=$((CHECKS + 1))
    [ "$(status)" = 201 ] || fail "submit answered $(status): $body"
    printf '%s' "$body" | sed -n 's/.*"id":"\([^"]*\)".*/\1/p'
}

# wait_state ID STATE [SECONDS]: waits for the job to reach STATE (fails on another final one).
wait_state() {
    local id=$1 want=$2 limit=${3:-60} i state=
    CHECKS=$((CHECKS + 1))
    for i in $(seq $((limit * 20))); do
        state=$(job_state "$id")
        [ "$state" = "$want" ] && return 0
        case "$state" in
        done | failed | cancelled)
            fail "job $id ended $state, wanted $want: $(api GET "/v1/jobs/$id")"
            return 1
            ;;
        esac
        sleep 0.05
    done
    fail "job $id is still $state after ${limit}s, wanted $want"
    return 1
}

# wait_until SECONDS CMD...: polls CMD until it succeeds.
wait_until() {
    local limit=$1 i
    shift
    for i in $(seq $((limit * 20))); do
        "$@" && return 0
        sleep 0.05
    done
    return 1
}

# reference SCENE MODE SPP OUT: what `xsworker render` makes of the scene.
reference() {
    "$XSWORKER" render "$1" --mode "$2" --max-spp "$3" -o "$4" --quiet ||
        fail "xsworker render $1 --mode $2 failed"
}

# same_bits REF RESULT WHAT: every channel of both images identical, both ways.
same_bits() {
    CHECKS=$((CHECKS + 1))
    if ! "$EXRTOOL" same "$1" "$2" >"$TMP/same.out" 2>&1 ||
        ! "$EXRTOOL" same "$2" "$1" >>"$TMP/same.out" 2>&1; then
        fail "$3: not bit-identical to xsworker render: $(cat "$TMP/same.out")"
    fi
}

# fetch_result ID OUT
fetch_result() {
    api GET "/v1/jobs/$1/result" >/dev/null
    CHECKS=$((CHECKS + 1))
    [ "$(status)" = 200 ] || fail "result of $1 answered $(status)"
    cp "$TMP/body" "$2"
}

# check WHAT CONDITION-CMD...: one check.
check() {
    local what=$1
    shift
    CHECKS=$((CHECKS + 1))
    "$@" || fail "$what"
}
