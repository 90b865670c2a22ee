#!/usr/bin/env bash
# xsworker prepass and the selective modes end to end: maps and PNGs written; rendering with
# --maps from a separate prepass equals rendering in one go, bit for bit, also by tiles; x and s
# equal xs with weights (1,0) and (0,1); gold equals xs with XS = 1 everywhere; xs-adaptive
# spends the budget xs would; --reuse-depth refuses another camera; the maps are the same on
# 1 and 2 threads.
. "$(dirname "$0")/lib.sh"

write_scene() { # write_scene FILE EYE_X SIGMA_S
cat >"$1" <<JSON
{"film": {"width": 36, "height": 24, "seed": 4},
 "camera": {"eye": [$2, 1.3, 5], "look_at": [0, 0.9, 0], "fov_deg": 45},
 "materials": {"floor": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]},
   "red": {"type": "diffuse", "albedo": [0.8, 0.1, 0.1]},
   "lamp": {"type": "emissive", "radiance": [8, 7, 5]}},
 "shapes": [{"type": "quad", "origin": [-4, 0, -4], "edge_u": [8, 0, 0], "edge_v": [0, 0, 8], "material": "floor"},
   {"type": "sphere", "center": [-0.8, 0.6, 0], "radius": 0.6, "material": "red"},
   {"type": "sphere", "center": [1.5, 2, -1], "radius": 0.2, "material": "lamp"}],
 "lights": [{"type": "spot", "position": [-1.5, 3.5, 1.5], "direction": [0.35, -1, -0.3],
   "intensity": [60, 55, 45], "cone_deg": 18, "falloff_deg": 4},
   {"type": "environment", "radiance": [0.05, 0.05, 0.08]}],
 "media": [{"bounds": {"min": [-4, 0, -3], "max": [4, 4, 4]},
   "sigma_a": [0.01, 0.01, 0.01], "sigma_s": [$3, $3, $3], "g": 0.3,
   "density": {"type": "noise", "octaves": 3, "frequency": 0.7, "amplitude": 0.6, "offset": 0.5, "seed": 7}}],
 "integrator": {"max_depth": 3, "rr_depth": 2}}
JSON
}
write_scene "$TMP/scene.json" 0 0.25
write_scene "$TMP/denser.json" 0 0.6
write_scene "$TMP/moved.json" 0.3 0.25

W="$XSWORKER"
expect_ok "prepass" "$W" prepass "$TMP/scene.json" -o "$TMP/maps.exr" --png-dir "$TMP/png" --quiet
for f in x s xs i c o depth snapshot estimate; do
    [ -s "$TMP/png/$f.png" ] || fail "prepass --png-dir did not write $f.png"
done
"$EXRTOOL" stat "$TMP/maps.exr" >"$TMP/maps.txt"
for ch in depth xs.X xs.S xs.XS xs.I xs.C xs.O xs.cost snapshot.R estimate.G; do
    grep -q "^channel $ch " "$TMP/maps.txt" || fail "maps lack channel $ch"
done
grep -q "^attr xs.hash_camera " "$TMP/maps.txt" || fail "maps lack the camera hash"
grep -q "^attr xs.cost_model " "$TMP/maps.txt" || fail "maps lack the cost model"

# The maps, measured cost included, do not depend on the thread count: every channel bit for
# bit and every attribute but the timings (issue 17).
for t in 1 2; do
    expect_ok "prepass --threads $t" "$W" prepass "$TMP/scene.json" -o "$TMP/maps_t$t.exr" \
        --threads "$t" --pilot-spp 2 --quiet
    "$EXRTOOL" stat "$TMP/maps_t$t.exr" | grep -v '_seconds ' >"$TMP/maps_t$t.txt"
done
expect_ok "prepass 1 thread equals 2" "$EXRTOOL" same "$TMP/maps_t1.exr" "$TMP/maps_t2.exr"
expect_ok "prepass 2 threads equals 1" "$EXRTOOL" same "$TMP/maps_t2.exr" "$TMP/maps_t1.exr"
cmp -s "$TMP/maps_t1.txt" "$TMP/maps_t2.txt" ||
    fail "prepass attributes differ between 1 and 2 threads: $(diff "$TMP/maps_t1.txt" "$TMP/maps_t2.txt" | head -5)"

R() { "$W" render "$TMP/scene.json" --max-spp 4 --quiet "$@"; }
expect_ok "xs in one go" R --mode xs -o "$TMP/xs_direct.exr"
expect_ok "xs with --maps" R --mode xs --maps "$TMP/maps.exr" -o "$TMP/xs_maps.exr"
expect_ok "--maps equals in one go" "$EXRTOOL" same "$TMP/xs_direct.exr" "$TMP/xs_maps.exr"
for tile in 0,0,20,11 20,0,36,11 0,11,36,24; do
    expect_ok "xs tile $tile" R --mode xs --maps "$TMP/maps.exr" --tile "$tile" -o "$TMP/t.exr"
    expect_ok "xs tile $tile equals the frame" "$EXRTOOL" same "$TMP/xs_maps.exr" "$TMP/t.exr"
done
"$EXRTOOL" stat "$TMP/xs_maps.exr" >"$TMP/xs.txt"
for ch in xs.X xs.S xs.XS spp depth; do
    grep -q "^channel $ch " "$TMP/xs.txt" || fail "xs render lacks channel $ch"
done

expect_ok "x" R --mode x --maps "$TMP/maps.exr" -o "$TMP/x.exr"
expect_ok "xs 1,0" R --mode xs --weights 1,0 --maps "$TMP/maps.exr" -o "$TMP/x10.exr"
expect_ok "x equals xs(1,0)" "$EXRTOOL" same "$TMP/x.exr" "$TMP/x10.exr"
expect_ok "s" R --mode s --maps "$TMP/maps.exr" -o "$TMP/s.exr"
expect_ok "xs 0,1" R --mode xs --weights 0,1 --maps "$TMP/maps.exr" -o "$TMP/s01.exr"
expect_ok "s equals xs(0,1)" "$EXRTOOL" same "$TMP/s.exr" "$TMP/s01.exr"
expect_ok "gold" R --mode gold -o "$TMP/gold.exr"
# --spp-gamma 1 is the default rule, bit for bit; a larger gamma spends fewer samples.
expect_ok "xs gamma 1" R --mode xs --spp-gamma 1 --maps "$TMP/maps.exr" -o "$TMP/xsg1.exr"
expect_ok "gamma 1 is the default" "$EXRTOOL" same "$TMP/xsg1.exr" "$TMP/xs_maps.exr"
expect_ok "xs gamma 2" R --mode xs --spp-gamma 2 --maps "$TMP/maps.exr" -o "$TMP/xsg2.exr"
expect_ok "xs saturated" R --mode xs --weights 1000000,1000000 --maps "$TMP/maps.exr" -o "$TMP/xs22.exr"
expect_ok "gold equals uniform max_spp" "$EXRTOOL" same "$TMP/xs22.exr" "$TMP/gold.exr"

# xs spends fewer samples than gold; xs-adaptive spends exactly what xs spends.
spp_mean() { "$EXRTOOL" stat "$1" | awk '$1 == "channel" && $2 == "spp" {print $3}'; }
xs_spp=$(spp_mean "$TMP/xs_maps.exr")
gold_spp=$(spp_mean "$TMP/gold.exr")
awk -v a="$xs_spp" -v b="$gold_spp" 'BEGIN {exit !(a < b)}' || fail "xs spp $xs_spp not below gold $gold_spp"
g2_spp=$(spp_mean "$TMP/xsg2.exr")
awk -v a="$g2_spp" -v b="$xs_spp" 'BEGIN {exit !(a < b)}' || fail "--spp-gamma 2 spent $g2_spp spp, not below xs $xs_spp"
expect_ok "xs-adaptive" R --mode xs-adaptive -o "$TMP/ad.exr"
ad_spp=$(spp_mean "$TMP/ad.exr")
awk -v a="$xs_spp" -v b="$ad_spp" 'BEGIN {exit !(a - b < 1e-6 && b - a < 1e-6)}' ||
    fail "xs-adaptive spent $ad_spp spp per pixel, xs $xs_spp"
expect_exit 2 "pilot" "xs-adaptive tile without pilot" R --mode xs-adaptive --maps "$TMP/maps.exr" --tile 0,0,8,8 -o "$TMP/t.exr"
expect_ok "prepass with pilot" "$W" prepass "$TMP/scene.json" -o "$TMP/maps_pilot.exr" --pilot-spp 2 --quiet
expect_ok "xs-adaptive frame" R --mode xs-adaptive --maps "$TMP/maps_pilot.exr" -o "$TMP/adf.exr"
expect_ok "xs-adaptive tile" R --mode xs-adaptive --maps "$TMP/maps_pilot.exr" --tile 5,3,30,20 -o "$TMP/adt.exr"
expect_ok "xs-adaptive tile equals the frame" "$EXRTOOL" same "$TMP/adf.exr" "$TMP/adt.exr"
# The in-process pilot (2 spp) and a separate prepass --pilot-spp 2 give the same bits: the
# render continues from the pilot's stored means either way.
expect_ok "xs-adaptive in process equals prepass + maps" "$EXRTOOL" same "$TMP/ad.exr" "$TMP/adf.exr"

# --reuse-depth: a medium change is accepted and equals a fresh prepass; a camera change is not.
expect_ok "fresh denser" "$W" prepass "$TMP/denser.json" -o "$TMP/dense_fresh.exr" --quiet
expect_ok "reused denser" "$W" prepass "$TMP/denser.json" --reuse-depth "$TMP/maps.exr" -o "$TMP/dense_reuse.exr" --quiet
expect_ok "reuse equals fresh" "$EXRTOOL" same "$TMP/dense_fresh.exr" "$TMP/dense_reuse.exr"
expect_exit 2 "camera" "reuse refuses a moved camera" "$W" prepass "$TMP/moved.json" --reuse-depth "$TMP/maps.exr" -o "$TMP/no.exr"
expect_exit 2 "camera" "render refuses maps of another camera" "$W" render "$TMP/moved.json" --mode xs --maps "$TMP/maps.exr" -o "$TMP/no.exr"
[ ! -e "$TMP/no.exr" ] || fail "a refused prepass wrote its output"

finish
