#!/usr/bin/env bash
# Every shipped scene (scenes/*.json) loads and renders in every mode: each is copied with its
# film scaled to 64 pixels on the longest side (next to a copy of scenes/assets, so statue.json
# still finds assets/bunny.ply) and rendered by `xsworker render` at 4 spp. The image must be
# finite, non-negative and not black, its PNG preview the EXR's tone map, and the sample counts
# those README.md and proto/xsmap.h promise for the mode. 64 pixels, not fewer: below that the
# saliency pyramid's scale 4 is a single pixel and S is flat (worker/saliency.h).
. "$(dirname "$0")/lib.sh"

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
SPP=4
mkdir -p "$TMP/scenes"
cp -r "$SRC/scenes/assets" "$TMP/scenes/"

# check WHAT CMD...: one check (as in xsd_lib.sh).
check() {
    local what=$1
    shift
    CHECKS=$((CHECKS + 1))
    "$@" || fail "$what"
}

# stat_field FILE KIND NAME COLUMN: one number from `exrtool stat` (KIND channel or attr).
stat_field() { awk -v k="$2" -v n="$3" -v c="$4" '$1 == k && $2 == n {print $c}' "$1"; }

n_scenes=0
for scene in "$SRC"/scenes/*.json; do
    name=$(basename "$scene" .json)
    n_scenes=$((n_scenes + 1))
    w0=$("$JSONTOOL" get film.width <"$scene")
    h0=$("$JSONTOOL" get film.height <"$scene")
    if [ -z "$w0" ] || [ -z "$h0" ]; then
        fail "$name: no film.width/height"
        continue
    fi
    long=$((w0 > h0 ? w0 : h0))
    w=$(((w0 * 64 + long / 2) / long))
    h=$(((h0 * 64 + long / 2) / long))
    "$JSONTOOL" set film.width "$w" <"$scene" | "$JSONTOOL" set film.height "$h" \
        >"$TMP/scenes/$name.json" || fail "$name: cannot scale the film"
    npix=$((w * h))
    xs_samples=
    for mode in gold xs x s xs-adaptive; do
        out="$TMP/$name.$mode"
        expect_ok "$name --mode $mode renders" "$XSWORKER" render "$TMP/scenes/$name.json" \
            --mode "$mode" --max-spp "$SPP" -o "$out.exr" --png "$out.png" --quiet
        [ -s "$out.exr" ] || continue
        CHECKS=$((CHECKS + 1))
        "$EXRTOOL" image "$out.exr" >"$out.image" 2>&1 ||
            fail "$name --mode $mode: not a finite, non-negative, lit image: $(cat "$out.image")"
        CHECKS=$((CHECKS + 1))
        "$EXRTOOL" preview "$out.exr" "$out.png" 0 >"$out.preview" 2>&1 ||
            fail "$name --mode $mode: PNG is not the EXR's tone map: $(cat "$out.preview")"
        "$EXRTOOL" stat "$out.exr" >"$out.stat"
        check "$name --mode $mode: ${w}x${h} frame" grep -qx "window 0 0 $w $h display $w $h" "$out.stat"
        check "$name --mode $mode: xs.mode $mode" grep -qx "attr xs.mode $mode" "$out.stat"
        check "$name --mode $mode: no non-finite samples" \
            grep -qx "attr xs.nonfinite_samples 0" "$out.stat"
        samples=$(stat_field "$out.stat" attr xs.samples 3)
        spp_mean=$(stat_field "$out.stat" channel spp 3)
        spp_min=$(stat_field "$out.stat" channel spp 4)
        spp_max=$(stat_field "$out.stat" channel spp 5)
        # The spp channel adds up to the samples the header reports.
        check "$name --mode $mode: spp channel sums to xs.samples ($spp_mean x $npix vs $samples)" \
            awk -v m="$spp_mean" -v n="$npix" -v s="$samples" 'BEGIN {exit !(m * n > s - 0.5 && m * n < s + 0.5)}'
        case $mode in
        gold)
            check "$name gold: $SPP spp everywhere (spp $spp_min..$spp_max)" \
                test "$spp_min $spp_max $samples" = "$SPP $SPP $((SPP * npix))"
            ;;
        *)
            check "$name $mode: spp within 1..$SPP ($spp_min..$spp_max)" \
                awk -v a="$spp_min" -v b="$spp_max" -v s="$SPP" 'BEGIN {exit !(a >= 1 && b <= s)}'
            # The maps are stored, in range, and S is not flat (its maximum is exactly 1).
            for ch in xs.X xs.S xs.XS; do
                lo=$(stat_field "$out.stat" channel "$ch" 4)
                hi=$(stat_field "$out.stat" channel "$ch" 5)
                check "$name $mode: $ch in [0, 1] ($lo..$hi)" \
                    awk -v a="$lo" -v b="$hi" 'BEGIN {exit !(a != "" && a >= 0 && b <= 1)}'
            done
            check "$name $mode: S reaches 1" test "$(stat_field "$out.stat" channel xs.S 5)" = 1
            ;;
        esac
        case $mode in
        xs) xs_samples=$samples ;;
        xs-adaptive)
            # xs's total, but never below the pilot's 2 samples per pixel (proto/xsmap.h).
            want=$((xs_samples > 2 * npix ? xs_samples : 2 * npix))
            check "$name xs-adaptive: $want samples (xs spent $xs_samples), got $samples" \
                test "$samples" = "$want"
            ;;
        esac
    done
done
check "five shipped scenes (found $n_scenes)" test "$n_scenes" -ge 5
finish
