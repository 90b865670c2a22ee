#!/usr/bin/env bash
# The farm's worker protocol: xsworker serve reads assignments on stdin, answers with JSON
# lines, and writes tiles that equal `xsworker render --tile` bit for bit; bad lines are
# refused without stopping the worker. The one-shot mode (`--tile N --tiles FILE`, what a Slurm
# array task runs) writes the same bits for the same tile and refuses bad tables.
. "$(dirname "$0")/lib.sh"

J="$TMP/job"
mkdir -p "$J"
# tests/data/fog_sphere.json at 30x20.
python3 - "$(dirname "$0")/../data/fog_sphere.json" "$J/scene.json" <<'PY'
import json, sys
scene = json.load(open(sys.argv[1]))
scene["film"].update(width=30, height=20)
json.dump(scene, open(sys.argv[2], "w"))
PY
echo '{"mode": "xs", "max_spp": 4, "min_spp": 1, "weights": [0.5, 0.5], "op": "add"}' >"$J/render.json"
expect_ok "prepass" "$XSWORKER" prepass "$J/scene.json" -o "$J/maps.exr" --quiet

printf '%s\n' '{"tile":0,"rect":[0,0,17,9],"attempt":1}' 'not json' \
    '{"tile":1,"rect":[17,0,30,20],"attempt":1}' '{"tile":2,"rect":[0,9,17,20],"attempt":2}' \
    '{"tile":3,"rect":[0,0,31,20],"attempt":1}' >"$TMP/in"
CHECKS=$((CHECKS + 1))
"$XSWORKER" serve --job "$J" --threads 1 <"$TMP/in" >"$TMP/out" 2>"$TMP/log" || fail "serve exited $?"
head -1 "$TMP/out" | grep -q '"event":"ready"' || fail "no ready line first: $(head -1 "$TMP/out")"
for t in 0 1 2; do
    grep -q "\"event\":\"done\",\"tile\":$t," "$TMP/out" || fail "no done line for tile $t"
done
grep -q '"event":"error","tile":-1' "$TMP/out" || fail "malformed line not refused"
grep -q '"event":"error","tile":3' "$TMP/out" || fail "out-of-film tile not refused"
grep -q "tile 1 done" "$TMP/log" || fail "no log line on stderr"

i=0
for rect in 0,0,17,9 17,0,30,20 0,9,17,20; do
    expect_ok "render --tile $rect" "$XSWORKER" render "$J/scene.json" --mode xs --max-spp 4 \
        --maps "$J/maps.exr" --tile "$rect" -o "$TMP/ref$i.exr" --quiet
    expect_ok "served tile $i equals render --tile" "$EXRTOOL" same "$TMP/ref$i.exr" "$J/tiles/tile-000$i.exr"
    i=$((i + 1))
done
ls "$J/tiles" | grep -q tmp && fail "a temporary tile file was left behind"

# One-shot mode: same tiles, from a table, one process each.
mkdir -p "$TMP/one"
cp "$J/scene.json" "$J/render.json" "$J/maps.exr" "$TMP/one/"
printf '# tile x0 y0 x1 y1\n0 0 0 17 9\n1 17 0 30 20\n2 0 9 17 20\n' >"$TMP/tiles.tsv"
for t in 0 1 2; do
    expect_ok "one-shot tile $t" "$XSWORKER" serve --job "$TMP/one" --threads 1 --tiles "$TMP/tiles.tsv" --tile "$t"
    grep -q "\"event\":\"done\",\"tile\":$t," "$TMP/out" || fail "one-shot tile $t: no done line: $(cat "$TMP/out")"
    expect_ok "one-shot tile $t equals render --tile" "$EXRTOOL" same "$TMP/ref$t.exr" "$TMP/one/tiles/tile-000$t.exr"
done
expect_exit 2 "has no tile 7" "one-shot: a tile missing from the table" \
    "$XSWORKER" serve --job "$TMP/one" --tiles "$TMP/tiles.tsv" --tile 7
printf '0 0 0 17\n' >"$TMP/bad.tsv"
expect_exit 2 "bad.tsv:1: expected" "one-shot: a malformed table line" \
    "$XSWORKER" serve --job "$TMP/one" --tiles "$TMP/bad.tsv" --tile 0
expect_exit 2 "--tile and --tiles go together" "one-shot: --tile without --tiles" \
    "$XSWORKER" serve --job "$TMP/one" --tile 0
printf '0 0 0 31 20\n' >"$TMP/out.tsv"
expect_exit 1 "tile 0 failed" "one-shot: a rectangle outside the film fails the task (exit 1)" \
    "$XSWORKER" serve --job "$TMP/one" --tiles "$TMP/out.tsv" --tile 0

finish
