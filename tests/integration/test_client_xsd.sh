#!/usr/bin/env bash
# xsclient against a real xsd: submit prints only the id and --wait -o writes a result equal to
# `xsworker render` bit for bit; status, list, logs, fetch --png, priority, pause/resume and
# cancel work; a bad job is refused with exit 2 and the field named; an unknown id is exit 2;
# no daemon is exit 3.
. "$(dirname "$0")/xsd_lib.sh"

C() { "$XSCLIENT" --server "unix:$SOCK" "$@"; }
reference "$ROOT/scene.json" xs 4 "$TMP/ref.exr"
start_xsd --workers 2 || { finish; exit 1; }

CHECKS=$((CHECKS + 1))
id=$(C submit "$ROOT/scene.json" --mode xs --max-spp 4 --name client-test 2>"$TMP/err")
[[ "$id" =~ ^j-[0-9]+$ ]] || fail "submit printed \"$id\", not only an id: $(cat "$TMP/err")"
expect_ok "wait -o" C wait "$id" -o "$TMP/out.exr"
same_bits "$TMP/ref.exr" "$TMP/out.exr" "xsclient wait -o"
expect_ok "status" C status "$id"
grep -q "done" "$TMP/out" || fail "status does not say done: $(cat "$TMP/out")"
expect_ok "status --json" C --json status "$id"
[ "$(jget state <"$TMP/out")" = done ] || fail "status --json: $(cat "$TMP/out")"
expect_ok "list" C list --state done
grep -q "$id" "$TMP/out" || fail "list --state done lacks $id: $(cat "$TMP/out")"
expect_ok "logs" C logs "$id"
grep -q "== tile" "$TMP/out" || fail "logs has no tile headers"
expect_ok "fetch --png" C fetch "$id" --png "$TMP/prev.png" -o "$TMP/again.exr"
head -c 8 "$TMP/prev.png" | od -An -c | grep -q "P   N   G" || fail "fetch --png wrote no PNG"
same_bits "$TMP/out.exr" "$TMP/again.exr" "fetch -o"

# submit --wait in one go.
expect_ok "submit --wait -o" C submit "$ROOT/scene.json" --mode xs --max-spp 4 --wait -o "$TMP/one.exr"
same_bits "$TMP/ref.exr" "$TMP/one.exr" "submit --wait -o"

# Progress names the stage before the tiles exist: "prepass: computing the XS-map", never
# "0/0 tiles". The job waits behind a gold one (no prepass), so the client is following it
# when its prepass starts, and a film size of its own keeps the prepass out of the cache.
blocker=$(C submit "$ROOT/scene.json" --mode gold --max-spp 16 --width 64 --height 48)
expect_ok "submit --wait behind another job" C submit "$ROOT/scene.json" --mode xs --max-spp 4 \
    --width 40 --height 30 --wait
CHECKS=$((CHECKS + 1))
grep -Eq '^j-[0-9]+ prepass: computing the XS-map' "$TMP/err" ||
    fail "submit --wait does not show the prepass stage: $(cat "$TMP/err")"
CHECKS=$((CHECKS + 1))
! grep -q '0/0 tiles' "$TMP/err" || fail "submit --wait shows 0/0 tiles: $(cat "$TMP/err")"
CHECKS=$((CHECKS + 1))
grep -Eq '^j-[0-9]+ done: [0-9]+/[0-9]+ tiles, 100%' "$TMP/err" ||
    fail "submit --wait does not end with the tiles done: $(cat "$TMP/err")"
C --json status "$blocker" >"$TMP/st" 2>/dev/null
[ "$(jget state <"$TMP/st")" = done ] || fail "the job ahead is not done: $(cat "$TMP/st")"

# Control of a job that takes a while: pause, priority, resume, cancel.
slow=$(C submit "$ROOT/scene.json" --mode gold --max-spp 64 --width 96 --height 72)
expect_ok "priority" C priority "$slow" 7
expect_ok "pause" C pause "$slow"
expect_ok "resume" C resume "$slow"
expect_ok "cancel" C cancel "$slow"
C --json status "$slow" >"$TMP/st" 2>/dev/null
[ "$(jget state <"$TMP/st")" = cancelled ] || fail "cancelled job is $(cat "$TMP/st")"
[ "$(jget priority <"$TMP/st")" = 7 ] || fail "priority not changed: $(cat "$TMP/st")"

# Errors.
echo '{"film": {"width": 0, "height": 8}, "camera": {"eye": [0,0,5], "look_at": [0,0,0], "fov_deg": 40}}' >"$TMP/bad.json"
expect_exit 2 "film.width" "bad scene refused" C submit "$TMP/bad.json"
expect_exit 2 "j-999999" "unknown id" C status j-999999
stop_xsd
expect_exit 3 "cannot reach" "no daemon" C status "$id"

finish
