#!/usr/bin/env bash
# The README's first run: starts xsd with its built-in defaults, submits the scene through
# xsclient (with its default server address), waits for it with a progress bar, writes
# OUT/NAME.exr and the preview OUT/NAME.png, and stops the daemon.
#   deploy/demo.sh [BUILD_DIR] [SCENE]
# BUILD_DIR defaults to build/ and SCENE to scenes/sample.json of this repository; NAME is the
# scene's file name without .json, OUT is $XSFARM_DEMO_OUT, else out/ of this repository.
#
# xsd takes no flags here: its socket is $XDG_RUNTIME_DIR/xsfarm/xsd.sock, its queue and job
# folders $XDG_STATE_HOME/xsfarm, its scene root the folder it starts in (README.md). So that
# the demo never meets a daemon or a queue of the user's own, both variables point into a
# fresh OUT/xsd-demo.XXXXXX (kept afterwards, with the daemon's log) and xsd starts in the
# scene's folder; xsclient finds the same socket through the same XDG_RUNTIME_DIR.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
scene=${2:-$root/scenes/sample.json}
if [ ! -f "$scene" ]; then
    echo "demo.sh: no scene file $scene" >&2
    exit 2
fi
for exe in daemon/xsd client/xsclient worker/xsworker; do
    if [ ! -x "$build/$exe" ]; then
        echo "demo.sh: $build/$exe is missing: build first (ninja -C $build)" >&2
        exit 2
    fi
done
scene_dir=$(cd "$(dirname "$scene")" && pwd)
scene_file=$(basename "$scene")
name=$(basename "$scene" .json)
out=${XSFARM_DEMO_OUT:-$root/out}
mkdir -p "$out"
out=$(cd "$out" && pwd)
demo=$(mktemp -d "$out/xsd-demo.XXXXXX")

export XDG_STATE_HOME="$demo/state"
export XDG_RUNTIME_DIR="$demo/run"
run_tmp=
# A Unix socket path holds at most 107 bytes: under a deep OUT the runtime folder goes to /tmp.
if [ $((${#XDG_RUNTIME_DIR} + 16)) -gt 107 ]; then
    run_tmp=$(mktemp -d "${TMPDIR:-/tmp}/xsd-demo.XXXXXX")
    XDG_RUNTIME_DIR=$run_tmp
fi
mkdir -p -m 0700 "$XDG_RUNTIME_DIR"
unset XSFARM_SERVER XSFARM_TOKEN_FILE # xsclient would prefer them to the default socket

(cd "$scene_dir" && exec "$build/daemon/xsd") >"$demo/xsd.log" 2>&1 &
xsd_pid=$!
cleanup() {
    kill -TERM "$xsd_pid" 2>/dev/null || true
    wait "$xsd_pid" 2>/dev/null || true
    [ -z "$run_tmp" ] || rm -rf "$run_tmp"
}
trap cleanup EXIT
client() { "$build/client/xsclient" "$@"; }
ready=
for _ in $(seq 300); do
    if client list >/dev/null 2>&1; then
        ready=1
        break
    fi
    if ! kill -0 "$xsd_pid" 2>/dev/null; then
        echo "demo.sh: xsd exited at start: $(tail -5 "$demo/xsd.log")" >&2
        exit 1
    fi
    sleep 0.1
done
if [ -z "$ready" ]; then
    echo "demo.sh: xsd does not answer after 30 s: $(tail -5 "$demo/xsd.log")" >&2
    exit 1
fi
id=$(client submit --scene-path "$scene_file" --mode xs --max-spp 16 --name "$name")
echo "submitted $id" >&2
client wait "$id" -o "$out/$name.exr"
client fetch "$id" --png "$out/$name.png"
echo "wrote $out/$name.exr and $out/$name.png (daemon log: $demo/xsd.log)" >&2
