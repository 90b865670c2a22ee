#!/usr/bin/env bash
# The validation scenes shipped in scenes/validation, rendered by xsworker as a user would,
# against their analytic answers:
#   slab.json           a purely absorbing slab of thickness 2 with sigma_a (0.5, 1, 2) in
#                       front of a white environment: every pixel is e^-(1, 2, 4) (closed form;
#                       the 1-degree field of view lengthens the path by at most 2e-5).
#   slab_tracking.json  the same optical depth as a linear density 1 + 0.5 z, which the
#                       integrator must estimate by tracking: the mean over pixels is
#                       e^-(1, 2, 4) within 4 standard errors, and the spread is not zero (it is
#                       a stochastic estimate, not the closed form).
#   furnace.json        a white furnace: a non-absorbing medium (albedo 1, g 0.6, noise density)
#                       in a uniform environment of radiance 1 leaves radiance 1 everywhere.
# The prepass of the slab gives X = luminance(e^-tau) in every pixel, S = 0 and XS = X / 2.
# Each scene again with "estimator": "reference" (worker/integrator_ref.c) gives the same
# answers: the slabs by delta tracking against one majorant (within 4 standard errors, and
# tight enough that a 2% bias would fail), the furnace exactly (no absorption, weight 1).
. "$(dirname "$0")/lib.sh"
V="$XS_SOURCE_ROOT/scenes/validation"

# check_channel FILE CHANNEL WANT TOL_KIND TOL: TOL_KIND abs (|mean-want| <= TOL, and min and max
# too) or se (|mean-want| <= TOL standard errors of the mean over pixels).
check_channel() {
    local file=$1 ch=$2 want=$3 kind=$4 tol=$5
    CHECKS=$((CHECKS + 1))
    if ! "$EXRTOOL" stat "$file" >"$TMP/stat" 2>"$TMP/err"; then
        fail "exrtool stat $file: $(cat "$TMP/err")"
        return
    fi
    local line
    line=$(awk -v c="$ch" '$1 == "channel" && $2 == c' "$TMP/stat")
    [ -n "$line" ] || { fail "$file: no channel $ch"; return; }
    awk -v l="$line" -v w="$want" -v k="$kind" -v t="$tol" 'BEGIN {
        split(l, f, " "); mean = f[3]; lo = f[4]; hi = f[5]; sd = f[6]
        d = mean - w; if (d < 0) d = -d
        if (k == "abs") {
            dl = lo - w; if (dl < 0) dl = -dl
            dh = hi - w; if (dh < 0) dh = -dh
            exit !(d <= t && dl <= t && dh <= t)
        }
        exit !(d <= t * sd)
    }' || fail "$(basename "$file") $ch: got \"$line\" (mean min max sd), want $want ($kind $tol)"
}

px=$((32 * 32))
expect_ok "render slab.json" "$XSWORKER" render "$V/slab.json" -o "$TMP/slab.exr" --mode gold --max-spp 4 --quiet
check_channel "$TMP/slab.exr" R 0.36787944 abs 1e-4
check_channel "$TMP/slab.exr" G 0.13533528 abs 1e-4
check_channel "$TMP/slab.exr" B 0.01831564 abs 1e-5

expect_ok "render slab_tracking.json" "$XSWORKER" render "$V/slab_tracking.json" -o "$TMP/track.exr" \
    --mode gold --max-spp 256 --quiet
# The standard error of the mean is sd / sqrt(pixels): 4 standard errors = 4 / 32 sd.
check_channel "$TMP/track.exr" R 0.36787944 se 0.125
check_channel "$TMP/track.exr" G 0.13533528 se 0.125
check_channel "$TMP/track.exr" B 0.01831564 se 0.125
sd=$(awk '$1 == "channel" && $2 == "G" {print $6}' "$TMP/stat")
CHECKS=$((CHECKS + 1))
awk -v s="$sd" 'BEGIN {exit !(s > 1e-4)}' || fail "slab_tracking: no spread ($sd): not a tracking estimate"
# ...and the bound above is tight enough to mean something: a 2% bias would fail it.
CHECKS=$((CHECKS + 1))
awk -v s="$sd" 'BEGIN {exit !(0.125 * s < 0.02 * 0.13533528)}' \
    || fail "slab_tracking: 4 standard errors ($sd / 8) are too wide to detect a 2% bias"

expect_ok "render furnace.json" "$XSWORKER" render "$V/furnace.json" -o "$TMP/furnace.exr" \
    --mode gold --max-spp 128 --quiet
check_channel "$TMP/furnace.exr" G 1 se 0.25  # 4 standard errors over 16 x 16 pixels
CHECKS=$((CHECKS + 1))
awk '$1 == "channel" && $2 == "G" {exit !($3 > 0.99 && $3 < 1.01 && $6 / 16 < 0.004)}' "$TMP/stat" \
    || fail "furnace: mean G not within 1% of 1 or too noisy to tell: $(grep 'channel G' "$TMP/stat")"

# reference_scene NAME: the validation scene with the reference estimator, in $TMP/ref_NAME.json.
reference_scene() {
    sed 's/"integrator": {/"integrator": {"estimator": "reference", /' "$V/$1.json" >"$TMP/ref_$1.json"
    CHECKS=$((CHECKS + 1))
    grep -q '"estimator": "reference"' "$TMP/ref_$1.json" || fail "$1.json: no integrator object to edit"
}
for scene in slab slab_tracking; do
    reference_scene "$scene"
    expect_ok "render $scene.json, reference estimator" "$XSWORKER" render "$TMP/ref_$scene.json" \
        -o "$TMP/ref_$scene.exr" --mode gold --max-spp 1024 --quiet
    check_channel "$TMP/ref_$scene.exr" R 0.36787944 se 0.125
    check_channel "$TMP/ref_$scene.exr" G 0.13533528 se 0.125
    check_channel "$TMP/ref_$scene.exr" B 0.01831564 se 0.125
    sd=$(awk '$1 == "channel" && $2 == "G" {print $6}' "$TMP/stat")
    CHECKS=$((CHECKS + 1))
    awk -v s="$sd" 'BEGIN {exit !(s > 1e-4 && 0.125 * s < 0.02 * 0.13533528)}' \
        || fail "$scene reference: G spread $sd is not a tracking estimate tight enough for 2%"
    CHECKS=$((CHECKS + 1))
    grep -qx "attr xs.estimator reference" "$TMP/stat" || fail "$scene reference: no xs.estimator reference"
done
reference_scene furnace
expect_ok "render furnace.json, reference estimator" "$XSWORKER" render "$TMP/ref_furnace.json" \
    -o "$TMP/ref_furnace.exr" --mode gold --max-spp 128 --quiet
check_channel "$TMP/ref_furnace.exr" R 1 se 0.25
check_channel "$TMP/ref_furnace.exr" G 1 se 0.25
check_channel "$TMP/ref_furnace.exr" B 1 se 0.25
CHECKS=$((CHECKS + 1))
awk '$1 == "channel" && $2 == "G" {exit !($3 > 0.99 && $3 < 1.01 && $6 / 16 < 0.004)}' "$TMP/stat" \
    || fail "furnace reference: mean G not within 1% of 1 or too noisy: $(grep 'channel G' "$TMP/stat")"

expect_ok "prepass slab.json" "$XSWORKER" prepass "$V/slab.json" -o "$TMP/maps.exr"
# X = 0.2126 e^-1 + 0.7152 e^-2 + 0.0722 e^-4
check_channel "$TMP/maps.exr" xs.X 0.17636813 abs 1e-4
# A flat image has no saliency, so XS = 0.5 X + 0.5 S = X / 2.
check_channel "$TMP/maps.exr" xs.S 0 abs 0
check_channel "$TMP/maps.exr" xs.XS 0.08818407 abs 5e-5

[ "$FAILS" -eq 0 ] || { echo "$FAILS of $CHECKS checks failed" >&2; exit 1; }
echo "validation scenes: $CHECKS checks passed ($px pixels per slab)"
