#!/usr/bin/env bash
# deploy/demo.sh, the end of the README's main command, run for real with this build: on a
# 64x48 copy of scenes/sample.json (and of statue.json, whose mesh resolves against the scene's
# folder) it must write OUT/NAME.exr, the same bits as `xsworker render --mode xs --max-spp 16`,
# and OUT/NAME.png, that image's tone map; xsd must have run on its defaults (socket under
# XDG_RUNTIME_DIR, queue under XDG_STATE_HOME, the scene's folder as scene root), pointed by
# demo.sh into a private OUT/xsd-demo.XXXXXX, beside a daemon of the "user" that runs on the
# user's own defaults and must neither be disturbed nor receive the job; and no process of
# the demo may outlive it, also when it is interrupted (Ctrl-C) in the middle of a render.
. "$(dirname "$0")/xsd_lib.sh"

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
BUILD=$(cd "$(dirname "$XSD")/.." && pwd)
DEMO="$SRC/deploy/demo.sh"
OUT="$TMP/out"
SCENES="$TMP/scenes"
mkdir -p "$SCENES" "$TMP/home"
cp -r "$SRC/scenes/assets" "$SCENES/"
for name in sample statue; do
    "$JSONTOOL" set film.width 64 <"$SRC/scenes/$name.json" | "$JSONTOOL" set film.height 48 \
        >"$SCENES/tiny_$name.json" || fail "cannot scale scenes/$name.json"
done

# The user's own environment: a daemon on its defaults there, and XSFARM_SERVER naming it.
export HOME="$TMP/home" XDG_RUNTIME_DIR="$TMP/user-run" XDG_STATE_HOME="$TMP/user-state"
export XSFARM_SERVER="unix:$XDG_RUNTIME_DIR/xsfarm/xsd.sock"
(cd "$SCENES" && exec "$XSD") >"$TMP/user-xsd.log" 2>&1 &
XSD_PID=$!
check "the user's daemon starts" wait_until 10 "$XSCLIENT" list

# demo_procs DIR: pids of live processes whose command line or environment names DIR (the
# demo's daemon carries it in XDG_STATE_HOME, its workers in --job). One grep over /proc; its
# pattern writes the dot of DIR as [.], so the grep's own command line does not match.
demo_procs() {
    local pat f pid
    pat=$(printf '%s' "$1" | sed 's/[.]/[.]/g')
    for f in $(grep -l -- "$pat" /proc/[0-9]*/cmdline /proc/[0-9]*/environ 2>/dev/null); do
        pid=${f#/proc/}
        pid=${pid%%/*}
        [ "$(awk '{print $3}' "/proc/$pid/stat" 2>/dev/null)" = Z ] || echo "$pid"
    done | sort -u
}

# run_demo NAME: deploy/demo.sh BUILD SCENE with OUT as its output folder.
run_demo() {
    XSFARM_DEMO_OUT="$OUT" bash "$DEMO" "$BUILD" "$SCENES/$1.json" >"$TMP/demo.out" 2>"$TMP/demo.err"
}

for name in tiny_sample tiny_statue; do
    before=$(ls -d "$OUT"/xsd-demo.* 2>/dev/null)
    run_demo "$name"
    rc=$?
    check "demo.sh $name: exit $rc, $(tail -3 "$TMP/demo.err")" test "$rc" = 0
    demo=$(ls -d "$OUT"/xsd-demo.* 2>/dev/null | grep -vxF -- "$before" | head -1)
    check "demo.sh $name made its private folder under OUT" test -n "$demo" -a -d "$demo"
    [ -n "$demo" ] || continue
    reference "$SCENES/$name.json" xs 16 "$TMP/$name.ref.exr"
    same_bits "$TMP/$name.ref.exr" "$OUT/$name.exr" "demo.sh $name: OUT/$name.exr"
    CHECKS=$((CHECKS + 1))
    "$EXRTOOL" image "$OUT/$name.exr" >"$TMP/image" 2>&1 ||
        fail "demo.sh $name: EXR not finite, non-negative and lit: $(cat "$TMP/image")"
    CHECKS=$((CHECKS + 1))
    "$EXRTOOL" preview "$OUT/$name.exr" "$OUT/$name.png" 0 >"$TMP/preview" 2>&1 ||
        fail "demo.sh $name: PNG is not the EXR's preview: $(cat "$TMP/preview")"
    # xsd ran on its defaults, inside the demo's folder.
    log="$demo/xsd.log"
    check "demo.sh $name: socket at the default under the demo's XDG_RUNTIME_DIR: $(grep listening "$log")" \
        grep -qF "listening on unix:$demo/run/xsfarm/xsd.sock;" "$log"
    check "demo.sh $name: queue at the default under the demo's XDG_STATE_HOME" \
        test -s "$demo/state/xsfarm/xsd.db"
    check "demo.sh $name: scene root is the scene's folder" grep -qF "scene root $SCENES" "$log"
    check "demo.sh $name: xsd stopped cleanly" grep -qx "xsd: stopped" "$log"
    check "demo.sh $name: the socket is gone" test ! -e "$demo/run/xsfarm/xsd.sock"
    left=$(demo_procs "$demo")
    check "demo.sh $name: no process of the demo left (pids: $left)" test -z "$left"
    for pid in $left; do kill -KILL "$pid" 2>/dev/null; done
done

# The user's daemon saw none of it.
check "the user's daemon still runs" kill -0 "$XSD_PID"
"$XSCLIENT" list --json >"$TMP/user-list" 2>&1
rc=$? # an error message holds no demo job either
check "xsclient list of the user's daemon: exit $rc $(head -c 300 "$TMP/user-list")" test "$rc" = 0
check "the user's queue holds no demo job: $(cat "$TMP/user-list")" test -z "$(grep -F tiny_ "$TMP/user-list")"

# Ctrl-C in the middle of a render: the demo's process group gets SIGINT; afterwards nothing of
# it may run. The full-size sample scene takes seconds here, long enough to be caught rendering.
cp "$SRC/scenes/sample.json" "$SCENES/full_sample.json"
before=$(ls -d "$OUT"/xsd-demo.* 2>/dev/null)
XSFARM_DEMO_OUT="$OUT" setsid bash "$DEMO" "$BUILD" "$SCENES/full_sample.json" \
    >"$TMP/demo.out" 2>"$TMP/demo.err" &
demo_pid=$!
new_demo() { ls -d "$OUT"/xsd-demo.* 2>/dev/null | grep -vxF -- "$before" | head -1; }
rendering() {
    local d
    kill -0 "$demo_pid" 2>/dev/null || return 0 # finished (or failed) already
    d=$(new_demo)
    [ -n "$d" ] && [ -S "$d/run/xsfarm/xsd.sock" ] &&
        curl -s --max-time 2 --unix-socket "$d/run/xsfarm/xsd.sock" http://xsd/v1/jobs |
        grep -q '"state":"rendering"'
}
wait_until 60 rendering
caught=$?
if ! kill -0 "$demo_pid" 2>/dev/null; then
    wait "$demo_pid"
    echo "note: the full-size demo ended (exit $?) before it could be interrupted; not tested"
elif [ "$caught" = 0 ]; then
    demo=$(new_demo)
    kill -INT -- "-$demo_pid"
    wait "$demo_pid"
    rc=$?
    check "interrupted demo.sh exits non-zero (exit $rc)" test "$rc" -ne 0
    for _ in $(seq 100); do
        [ -z "$(demo_procs "$demo")" ] && break
        sleep 0.1
    done
    left=$(demo_procs "$demo")
    check "interrupted demo.sh: no process of the demo left (pids: $left)" test -z "$left"
    for pid in $left; do kill -KILL "$pid" 2>/dev/null; done
    check "interrupted demo.sh: the socket is gone" test ! -e "$demo/run/xsfarm/xsd.sock"
else
    fail "the full-size demo never reached rendering: $(tail -3 "$TMP/demo.err")"
    kill -TERM -- "-$demo_pid" 2>/dev/null
    wait "$demo_pid"
fi
stop_xsd
finish
