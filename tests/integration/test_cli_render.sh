#!/usr/bin/env bash
# xsworker render end to end: EXR and PNG written, header attributes present, and the
# invariant that a frame equals the union of uneven --tile renders bit for bit, and 1 thread
# equals 2.
. "$(dirname "$0")/lib.sh"

cat >"$TMP/scene.json" <<'JSON'
{"film": {"width": 41, "height": 27, "seed": 3},
 "camera": {"eye": [0, 1.4, 5.5], "look_at": [0, 1.0, 0], "fov_deg": 45},
 "materials": {"floor": {"type": "diffuse", "albedo": [0.55, 0.55, 0.55]},
   "red": {"type": "diffuse", "albedo": [0.8, 0.12, 0.1]},
   "chrome": {"type": "conductor", "albedo": [0.9, 0.9, 0.9], "roughness": 0.15}},
 "shapes": [{"type": "quad", "origin": [-4, 0, -4], "edge_u": [8, 0, 0], "edge_v": [0, 0, 8], "material": "floor"},
   {"type": "sphere", "center": [-0.9, 0.7, 0], "radius": 0.7, "material": "red"},
   {"type": "sphere", "center": [0.9, 0.6, 0.5], "radius": 0.6, "material": "chrome"}],
 "lights": [{"type": "spot", "position": [-1.5, 3.5, 1.5], "direction": [0.35, -1, -0.3],
   "intensity": [60, 55, 45], "cone_deg": 18, "falloff_deg": 4},
   {"type": "environment", "radiance": [0.05, 0.05, 0.08]}],
 "media": [{"bounds": {"min": [-4, 0, -3], "max": [4, 4, 4]},
   "sigma_a": [0.01, 0.01, 0.01], "sigma_s": [0.25, 0.25, 0.25], "g": 0.3,
   "density": {"type": "noise", "octaves": 3, "frequency": 0.7, "amplitude": 0.6, "offset": 0.5, "seed": 7}}],
 "integrator": {"max_depth": 4, "rr_depth": 2}}
JSON

# Arrays, so that a checkout or temporary folder whose path has spaces still works.
R=("$XSWORKER" render "$TMP/scene.json" --mode gold --max-spp 3 --quiet)
expect_ok "full frame, 2 threads" "${R[@]}" --threads 2 -o "$TMP/full.exr" --png "$TMP/full.png"
[ -s "$TMP/full.png" ] || fail "no PNG preview written"
head -c 8 "$TMP/full.png" | od -An -c | grep -q "P   N   G" || fail "PNG signature missing"

expect_ok "stat" "$EXRTOOL" stat "$TMP/full.exr"
for want in "window 0 0 41 27 display 41 27" "channel R" "channel G" "channel B" "channel spp 3 3 3" \
            "attr xs.mode gold" "attr xs.estimator production" "attr xs.max_spp 3" \
            "attr xs.scene_hash" "attr xs.render_seconds"; do
    grep -qF "$want" "$TMP/out" || fail "full.exr: missing \"$want\" in: $(cat "$TMP/out")"
done
mean=$(awk '$1 == "channel" && $2 == "G" {print $3}' "$TMP/out")
awk -v m="$mean" 'BEGIN {exit !(m > 0.005)}' || fail "image is black (mean G $mean)"

expect_ok "full frame, 1 thread" "${R[@]}" --threads 1 -o "$TMP/one.exr"
expect_ok "1 thread == 2 threads" "$EXRTOOL" same "$TMP/full.exr" "$TMP/one.exr"

# The chrome sphere under the spot light makes light tracing carry caustics (worker/
# lighttrace.h): a tile holds the camera paths' part, the tiles whose rectangles hold a share's
# anchor write that share beside them, and pasting the tiles and adding the shares
# (exrtool stitch, as the daemon does) gives the frame bit for bit.
"$EXRTOOL" stat "$TMP/full.exr" | grep -q "attr xs.light_paths 3321" ||
    fail "the frame has no light tracing: $("$EXRTOOL" stat "$TMP/full.exr" | grep light)"
i=0
tiles=()
for tile in 0,0,17,9 17,0,41,9 0,9,3,27 3,9,40,27 40,9,41,27; do
    i=$((i + 1))
    expect_ok "tile $tile" "${R[@]}" --threads 1 --tile "$tile" -o "$TMP/tile$i.exr"
    tiles+=("$TMP/tile$i.exr")
done
ls "$TMP"/tile4.light-*.exr >/dev/null 2>&1 || fail "tile 3,9,40,27 wrote no light shares"
[ "$(ls "$TMP"/tile*.light-*.exr | wc -l)" = 4 ] || fail "not 4 light shares: $(ls "$TMP")"
expect_ok "stitch the tiles" "$EXRTOOL" stitch "$TMP/stitched.exr" "${tiles[@]}"
expect_ok "tiles + shares equal the frame" "$EXRTOOL" same "$TMP/full.exr" "$TMP/stitched.exr"
# Without the shares a tile is not the frame: light tracing is not a no-op here.
expect_exit 1 "values differ" "camera part alone differs" "$EXRTOOL" same "$TMP/full.exr" "$TMP/tile4.exr"
"$EXRTOOL" stat "$TMP/tile2.exr" | grep -qF "window 17 0 41 9 display 41 27" ||
    fail "tile data window wrong: $("$EXRTOOL" stat "$TMP/tile2.exr" | head -1)"

# Rendering the same frame twice gives the same bits.
expect_ok "again" "${R[@]}" --threads 2 -o "$TMP/again.exr"
expect_ok "deterministic" "$EXRTOOL" same "$TMP/full.exr" "$TMP/again.exr"

# Opt-in regularisation is recorded in the header, is absent by default, and a regularised
# frame is still the union of its tiles.
grep -q "xs.sample_clamp\|xs.filter_glossy" "$TMP/out" && fail "regularisation attributes without regularisation"
sed 's/"integrator": {"max_depth": 4, "rr_depth": 2}/"integrator": {"max_depth": 4, "rr_depth": 2, "sample_clamp_direct": 4, "sample_clamp_indirect": 1, "filter_glossy": 0.5}/' \
    "$TMP/scene.json" >"$TMP/reg.json"
grep -q filter_glossy "$TMP/reg.json" || fail "could not write the regularised scene"
RR=("$XSWORKER" render "$TMP/reg.json" --mode gold --max-spp 3 --quiet)
expect_ok "regularised frame" "${RR[@]}" --threads 2 -o "$TMP/reg.exr"
expect_ok "stat regularised" "$EXRTOOL" stat "$TMP/reg.exr"
for want in "attr xs.sample_clamp_direct 4" "attr xs.sample_clamp_indirect 1" "attr xs.filter_glossy 0.5"; do
    grep -qF "$want" "$TMP/out" || fail "reg.exr: missing \"$want\" in: $(cat "$TMP/out")"
done
rtiles=()
for tile in 0,0,41,9 0,9,3,27 3,9,40,27 40,9,41,27; do
    expect_ok "regularised tile $tile" "${RR[@]}" --threads 1 --tile "$tile" -o "$TMP/reg-$tile.exr"
    rtiles+=("$TMP/reg-$tile.exr")
done
expect_ok "stitch the regularised tiles" "$EXRTOOL" stitch "$TMP/regstitched.exr" "${rtiles[@]}"
expect_ok "regularised tiles equal the frame" "$EXRTOOL" same "$TMP/reg.exr" "$TMP/regstitched.exr"

# The reference estimator (integrator.estimator) keeps the same invariant: its frame is the
# union of its tiles and 1 thread equals 2, and the EXR says which estimator made it.
sed 's/"integrator": {/"integrator": {"estimator": "reference", /' "$TMP/scene.json" >"$TMP/ref.json"
RF=("$XSWORKER" render "$TMP/ref.json" --mode gold --max-spp 3 --quiet)
expect_ok "reference, full frame, 2 threads" "${RF[@]}" --threads 2 -o "$TMP/ref_full.exr"
expect_ok "reference, stat" "$EXRTOOL" stat "$TMP/ref_full.exr"
grep -qx "attr xs.estimator reference" "$TMP/out" || fail "ref_full.exr: no xs.estimator reference"
hash_p=$("$EXRTOOL" stat "$TMP/full.exr" | awk '$2 == "xs.scene_hash" {print $3}')
hash_r=$(awk '$2 == "xs.scene_hash" {print $3}' "$TMP/out")
[ -n "$hash_r" ] && [ "$hash_p" != "$hash_r" ] || fail "the estimator does not change xs.scene_hash ($hash_p, $hash_r)"
expect_ok "reference, 1 thread" "${RF[@]}" --threads 1 -o "$TMP/ref_one.exr"
expect_ok "reference, 1 thread == 2 threads" "$EXRTOOL" same "$TMP/ref_full.exr" "$TMP/ref_one.exr"
for tile in 0,0,17,9 17,0,41,9 0,9,3,27 3,9,40,27 40,9,41,27; do
    expect_ok "reference, tile $tile" "${RF[@]}" --threads 1 --tile "$tile" -o "$TMP/ref_tile.exr"
    expect_ok "reference, tile $tile equals the frame" "$EXRTOOL" same "$TMP/ref_full.exr" "$TMP/ref_tile.exr"
done
if "$EXRTOOL" same "$TMP/full.exr" "$TMP/ref_full.exr" 2>/dev/null; then
    fail "the reference estimator rendered production's bits"
fi

finish
