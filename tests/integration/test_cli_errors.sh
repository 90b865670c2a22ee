#!/usr/bin/env bash
# Bad input to xsworker render: every case exits 2 with a message naming the field or flag,
# and writes no output file.
. "$(dirname "$0")/lib.sh"

base='"film": {"width": 8, "height": 8}, "camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "fov_deg": 40}'
mat='"materials": {"m": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}}'

scene() { # scene NAME JSON-BODY
    printf '{%s}\n' "$2" >"$TMP/$1.json"
}

run_bad() { # run_bad NAME NEEDLE
    expect_exit 2 "$2" "$1" "$XSWORKER" render "$TMP/$1.json" --mode gold -o "$TMP/$1.exr" --quiet
    [ ! -e "$TMP/$1.exr" ] || fail "$1: wrote an output file despite the error"
}

scene nan "$base, \"media\": [{\"sigma_a\": [0, 0, 0], \"sigma_s\": [1, 1e999, 1]}]"
run_bad nan "media[0].sigma_s[1]: must be finite and >= 0"

scene radius "$base, $mat, \"shapes\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": -1, \"material\": \"m\"}]"
run_bad radius "shapes[0].radius"

scene density "$base, \"media\": [{\"sigma_a\": [0, 0, 0], \"sigma_s\": [1, 1, 1], \"density\": {\"type\": \"constant\", \"value\": -2}}]"
run_bad density "media[0].density.value"

scene material "$base, $mat, \"shapes\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, \"material\": \"gold\"}]"
run_bad material "shapes[0].material"

scene nomesh "$base, $mat, \"shapes\": [{\"type\": \"mesh\", \"file\": \"missing.ply\", \"material\": \"m\"}]"
run_bad nomesh "shapes[0].file"

printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\ngarbage\n' >"$TMP/corrupt.ply"
scene corrupt "$base, $mat, \"shapes\": [{\"type\": \"mesh\", \"file\": \"corrupt.ply\", \"material\": \"m\"}]"
run_bad corrupt "shapes[0].file"

scene escape "$base, $mat, \"shapes\": [{\"type\": \"mesh\", \"file\": \"../../etc/passwd\", \"material\": \"m\"}]"
run_bad escape "shapes[0].file"

scene huge '"film": {"width": 100000, "height": 8}, "camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "fov_deg": 40}'
run_bad huge "film.width"

scene string '"film": {"width": "wide", "height": 8}, "camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "fov_deg": 40}'
run_bad string "film.width"

printf '{"film": {"width": 8,' >"$TMP/truncated.json"
run_bad truncated "JSON"

scene ok "$base"
expect_exit 2 "-o" "no output" "$XSWORKER" render "$TMP/ok.json" --mode gold
expect_exit 2 "--frobnicate" "unknown flag" "$XSWORKER" render "$TMP/ok.json" -o "$TMP/x.exr" --frobnicate
expect_exit 2 "--tile" "tile outside" "$XSWORKER" render "$TMP/ok.json" --mode gold -o "$TMP/x.exr" --tile 0,0,9,8
expect_exit 2 "--max-spp" "bad spp" "$XSWORKER" render "$TMP/ok.json" -o "$TMP/x.exr" --max-spp 0
expect_exit 2 "--spp-gamma" "bad spp gamma" "$XSWORKER" render "$TMP/ok.json" -o "$TMP/x.exr" --spp-gamma 0
expect_exit 2 "--mode" "bad mode" "$XSWORKER" render "$TMP/ok.json" -o "$TMP/x.exr" --mode fast
expect_exit 2 "nope.json" "missing scene" "$XSWORKER" render "$TMP/nope.json" --mode gold -o "$TMP/x.exr"
expect_exit 2 "unknown command" "unknown command" "$XSWORKER" frobnicate
expect_ok "a good scene renders" "$XSWORKER" render "$TMP/ok.json" --mode gold -o "$TMP/ok.exr" --quiet

finish
