#!/usr/bin/env bash
# Invariance (issue 13, part 1): a scene moved as a whole must render the same image.
#
# Every shipped scene (scenes/*.json) and every validation scene (scenes/validation/*.json),
# at 64x48 pixels in gold mode, is rendered as written (seed 1) and after each similarity
# below (seed 2, so the two noises are independent), applied by `scenetool transform`, which
# also scales what carries a length (sigma x 1/s, point and spot intensity x s^2, the marching
# step x s) so that the image must not change:
#     t10     translate (10, 0.5, -3)
#     t1e3    translate (1e3, -7e2, 4e2)
#     t1e5    translate (1e5, 3e4, -6e4)
#     rot     rotate (37, -61, 113) degrees (about x, then y, then z)
#     s0.01   scale 0.01
#     s250    scale 250
#     all     rotate (37, -61, 113), scale 250, translate (1e3, -7e2, 4e2)
# (all of them on sample.json and the validation scenes; t1e5, rot and all on balls_a,
# balls_b, road and statue, the slowest), and `exrtool regions --z 5` compares the two: per
# channel and per cell of a 4x4 grid, and over the whole image, the mean difference must be
# within 5 standard errors (or under 0.5% of the mean). False alarms: 51 tests per comparison,
# 40 comparisons, each test 5.7e-7 two-sided under normality, so about 0.12% that a correct
# renderer fails this script by chance (at exrtool's default of 4 standard errors it would be
# 13%: 0.3% per comparison, times 40). The seeds are fixed, so a given build passes or fails
# every time. Each line of the summary says how small a difference the median cell resolves
# (10-20% on the shipped scenes, the whole image about a quarter of that with 16 times the
# pixels; 0.5-6% on the validation scenes; 64x48 when this was written); a lost light or a misplaced medium gives |z| of 10 to 30.
# At 1e5 units single precision has 1/128-unit steps: there the renderer may instead refuse
# the scene, or render it with a warning, as long as stderr says "precision"; a silently
# different (dark) image fails. Anywhere else a precision message the original scene does not
# get is a failure too (road.json gets one as written: its far lane marks).
#
# The analytic regression scenes of the issue: a white floor under a 1.5 x 1.5 quad light of
# radiance 1 at height 3.8, direct light only, seen straight down at floor points z = 0, 1.5
# and 2.5; the pixel value is albedo/pi x E, E from Lambert's polygon formula (scenetool
# quad-irradiance, checked here to give the issue's 0.04399, 0.02694, 0.01666), within 4
# standard errors or 1%, at the origin and translated by 10 and 1e5 along x. The same for an
# emissive sphere (radius 0.2, radiance 10) 2.2 above the floor point: E = pi L (r/d)^2.
#
# sample.json and balls_a.json without their media, translated by 10, the same way: the
# shipped quad lights on their own.
# A sphere 0.02 across seen from 3e5 units, which single precision cannot hold: a warning that
# names the precision on stderr and in the EXR header, not a silent image.
# And the farm's invariants on a moved scene (translated by 1e3 and rotated): the --tile renders
# of two tilings, stitched with their light-tracing shares, are bit-identical to the full frame,
# and --threads 1 to --threads 2.
# scenetool's own checks run first: its self-test, and "transform then --inverse" giving every
# scene's numbers back within 1e-9.
set -euo pipefail
. "$(dirname "$0")/lib.sh"
set -euo pipefail

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
: "${XSWORKER:?}" "${EXRTOOL:?}" "${SCENETOOL:?}"
START=$SECONDS
# A folder name with a space: every path below must be quoted.
WORK="$TMP/invariance work"
mkdir -p "$WORK/assets"
cp "$SRC/scenes/assets/bunny.ply" "$WORK/assets/"
W=64
H=48
PI=3.14159265358979

# check WHAT CMD...: one check; the command's output is shown when it fails.
check() {
    local what=$1
    shift
    CHECKS=$((CHECKS + 1))
    if ! "$@" >"$TMP/check.out" 2>&1; then
        fail "$what"
        sed 's/^/    /' "$TMP/check.out" >&2
        return 1
    fi
}

# render SCENE OUT SPP [ARGS...]: gold render on 2 threads; sets RC and leaves stderr in OUT.err.
render() {
    local scene=$1 out=$2 spp=$3
    shift 3
    RC=0
    "$XSWORKER" render "$scene" -o "$out" --mode gold --max-spp "$spp" --threads 2 --quiet "$@" \
        >/dev/null 2>"$out.err" || RC=$?
}

# stat_field FILE CHANNEL COLUMN: 3 mean, 4 min, 5 max, 6 sd over pixels (exrtool stat).
stat_field() { "$EXRTOOL" stat "$1" | awk -v n="$2" -v c="$3" '$1 == "channel" && $2 == n {print $c}'; }

RESULTS=()
note() { RESULTS+=("$1"); }

# ---- scenetool itself ------------------------------------------------------------------------

check "scenetool selftest" "$SCENETOOL" selftest || true
SCENES=("$SRC"/scenes/*.json "$SRC"/scenes/validation/*.json)
MOVE=(--rotate-deg 37,-61,113 --scale 250 --translate 1e5,3e4,-6e4)
for scene in "${SCENES[@]}"; do
    name=$(basename "$scene" .json)
    if "$SCENETOOL" transform "${MOVE[@]}" <"$scene" >"$WORK/fwd.json" &&
        "$SCENETOOL" transform "${MOVE[@]}" --inverse <"$WORK/fwd.json" >"$WORK/back.json"; then
        check "$name: transform then --inverse gives the scene back within 1e-9" \
            "$SCENETOOL" diff "$scene" "$WORK/back.json" --tol 1e-9 || true
        CHECKS=$((CHECKS + 1))
        if "$SCENETOOL" diff "$scene" "$WORK/fwd.json" >/dev/null 2>&1; then
            fail "$name: scenetool diff sees no difference between the scene and its transform"
        fi
    else
        CHECKS=$((CHECKS + 1))
        fail "$name: scenetool transform failed"
    fi
done

# quad_radiance Z: the analytic pixel value at floor point (0, 0, Z) under the regression light.
QL_O=-0.75,3.8,-1.5
QL_U=1.5,0,0
QL_V=0,0,1.5
quad_radiance() {
    local e
    e=$("$SCENETOOL" quad-irradiance "0,0,$1" 0,1,0 "$QL_O" "$QL_U" "$QL_V")
    awk -v e="$e" -v pi="$PI" 'BEGIN {printf "%.9g\n", e / pi}'
}
declare -A QL_WANT=([0]=0.04399 [1.5]=0.02694 [2.5]=0.01666)
for z in 0 1.5 2.5; do
    got=$(quad_radiance "$z")
    CHECKS=$((CHECKS + 1))
    awk -v g="$got" -v w="${QL_WANT[$z]}" 'BEGIN {exit !(sprintf("%.4g", g) == w)}' ||
        fail "Lambert's formula at z = $z gives $got, the issue quotes ${QL_WANT[$z]}"
done

# ---- analytic regression scenes --------------------------------------------------------------

# floor_scene Z SHAPES LIGHTS: a white floor seen straight down at (0, 0, Z) from height 1
# through a 2-degree, 8x8-pixel camera, direct light only, with more shapes and lights (JSON
# array elements, each after a comma).
floor_scene() {
    cat <<EOF
{
  "film": {"width": 8, "height": 8, "seed": 1},
  "camera": {"eye": [0, 1, $1], "look_at": [0, 0, $1], "up": [0, 0, -1], "fov_deg": 2},
  "materials": {"white": {"type": "diffuse", "albedo": [1, 1, 1]},
                "lamp": {"type": "emissive", "radiance": [10, 10, 10]}},
  "shapes": [
    {"type": "quad", "origin": [-3, 0, -3], "edge_u": [6, 0, 0], "edge_v": [0, 0, 8],
     "material": "white"}$2
  ],
  "lights": [{"type": "environment", "radiance": [0, 0, 0]}$3],
  "integrator": {"max_depth": 1}
}
EOF
}

# check_value WHAT EXR WANT: the mean of R within max(4 standard errors, 1%) of WANT; a
# precision message on stderr is accepted instead when MAY_WARN is 1.
check_value() {
    local what=$1 exr=$2 want=$3
    CHECKS=$((CHECKS + 1))
    if grep -qi precision "$exr.err"; then
        if [ "$MAY_WARN" = 1 ]; then
            note "$what: renderer says: $(head -c 200 "$exr.err" | tr '\n' ' ')"
            return 0
        fi
        fail "$what: precision message where none is due: $(cat "$exr.err")"
        return 1
    fi
    if [ "$RC" -ne 0 ]; then
        fail "$what: render exit $RC: $(cat "$exr.err")"
        return 1
    fi
    local mean sd
    mean=$(stat_field "$exr" R 3)
    sd=$(stat_field "$exr" R 6)
    if ! awk -v m="$mean" -v s="$sd" -v w="$want" 'BEGIN {
            d = m - w; if (d < 0) d = -d; t = 4 * s / 8; if (t < 0.01 * w) t = 0.01 * w
            exit !(d <= t) }'; then
        fail "$what: mean R $mean (sd $sd over 64 pixels), want $want"
        note "$what: FAIL ($mean, want $want)"
        return 1
    fi
    note "$what: ok ($mean, want $want)"
}

# The light emits on the side of edge_u x edge_v = (0, -2.25, 0): downwards, onto the floor.
QUAD_LIGHT=", {\"type\": \"quad\", \"origin\": [$QL_O], \"edge_u\": [$QL_U], \"edge_v\": [$QL_V],
     \"radiance\": [1, 1, 1]}"
SPHERE=', {"type": "sphere", "center": [0, 2.2, 0], "radius": 0.2, "material": "lamp"}'
quad_scene() { floor_scene "$1" "" "$QUAD_LIGHT"; }
sphere_scene() { floor_scene 0 "$SPHERE" ""; }

for z in 0 1.5 2.5; do
    want=$(quad_radiance "$z")
    quad_scene "$z" >"$WORK/quad_$z.json"
    for move in 0 10 1e5; do
        MAY_WARN=0
        [ "$move" = 1e5 ] && MAY_WARN=1
        "$SCENETOOL" transform --translate "$move,0,0" <"$WORK/quad_$z.json" >"$WORK/quad_${z}_$move.json"
        render "$WORK/quad_${z}_$move.json" "$WORK/quad_${z}_$move.exr" 256
        check_value "quad light, floor z=$z, moved by $move in x" "$WORK/quad_${z}_$move.exr" "$want" || true
    done
done
e=$("$SCENETOOL" sphere-irradiance 0,0,0 0,1,0 0,2.2,0 0.2)
want=$(awk -v e="$e" -v pi="$PI" 'BEGIN {printf "%.9g\n", 10 * e / pi}')
CHECKS=$((CHECKS + 1))
awk -v w="$want" 'BEGIN {d = w - 10 * (0.2 / 2.2)^2; exit !(d < 1e-9 && d > -1e-9)}' ||
    fail "sphere irradiance: $want is not L (r/d)^2 = $(awk 'BEGIN {print 10 * (0.2 / 2.2)^2}')"
sphere_scene >"$WORK/sphere.json"
for move in 0 20 1e5; do
    MAY_WARN=0
    [ "$move" = 1e5 ] && MAY_WARN=1
    "$SCENETOOL" transform --translate "$move,0,0" <"$WORK/sphere.json" >"$WORK/sphere_$move.json"
    render "$WORK/sphere_$move.json" "$WORK/sphere_$move.exr" 256
    check_value "emissive sphere, moved by $move in x" "$WORK/sphere_$move.exr" "$want" || true
done

# Where single precision cannot hold a shape, the renderer must say so: a sphere 0.02 across
# seen from 3e5 units (float steps of 0.03 there) renders with a warning on stderr that names
# the precision, and the same in the EXR's xs.warning, never silently.
cat >"$WORK/far.json" <<EOF
{
  "film": {"width": 8, "height": 8, "seed": 1},
  "camera": {"eye": [0, 0, 3e5], "look_at": [0, 0, 0], "fov_deg": 1e-5},
  "materials": {"lamp": {"type": "emissive", "radiance": [1, 1, 1]}},
  "shapes": [{"type": "sphere", "center": [0, 0, 0], "radius": 0.01, "material": "lamp"}],
  "integrator": {"max_depth": 1}
}
EOF
render "$WORK/far.json" "$WORK/far.exr" 4
CHECKS=$((CHECKS + 1))
if ! grep -qi precision "$WORK/far.exr.err"; then
    fail "a 0.02-unit sphere 3e5 units away: no precision message (exit $RC): $(cat "$WORK/far.exr.err")"
    note "far sphere: FAIL (no precision message)"
elif [ "$RC" -eq 0 ] && ! "$EXRTOOL" stat "$WORK/far.exr" | grep -qi '^attr xs.warning .*precision'; then
    fail "a 0.02-unit sphere 3e5 units away: the warning is not in the EXR's xs.warning"
    note "far sphere: FAIL (no xs.warning)"
else
    note "far sphere: the renderer says: $(head -c 160 "$WORK/far.exr.err" | tr '\n' ' ')"
fi

# ---- the scenes, moved -----------------------------------------------------------------------

declare -A TRANSFORM=(
    [t10]="--translate 10,0.5,-3"
    [t1e3]="--translate 1e3,-7e2,4e2"
    [t1e5]="--translate 1e5,3e4,-6e4"
    [rot]="--rotate-deg 37,-61,113"
    [s0.01]="--scale 0.01"
    [s250]="--scale 250"
    [all]="--rotate-deg 37,-61,113 --scale 250 --translate 1e3,-7e2,4e2"
)
# transforms_for NAME: every transform on sample.json (quad and spot lights, an emissive
# sphere, a noise medium) and on the three validation scenes; on the other shipped scenes (the
# slowest) the far translation, the rotation, and everything at once (which composes statue's
# mesh transform and every medium's).
transforms_for() {
    case $1 in
    sample | furnace | slab | slab_tracking) echo t10 t1e3 t1e5 rot s0.01 s250 all ;;
    *) echo t1e5 rot all ;;
    esac
}

# spp_for NAME: the moved renders' samples per pixel (the original gets twice as many, which
# it shares with all of them: the variance of A - B is var/N_A + var/N_B), so that the whole
# script costs about a CPU minute.
spp_for() {
    case $1 in
    slab) echo 4 ;;
    sample) echo 128 ;;
    slab_tracking) echo 256 ;;
    balls_b) echo 48 ;;
    *) echo 64 ;;
    esac
}

for scene in "${SCENES[@]}"; do
    name=$(basename "$scene" .json)
    spp=$(spp_for "$name")
    "$SCENETOOL" transform --seed 1 --width "$W" --height "$H" <"$scene" >"$WORK/$name.ref.json"
    render "$WORK/$name.ref.json" "$WORK/$name.ref.exr" $((2 * spp))
    CHECKS=$((CHECKS + 1))
    if [ "$RC" -ne 0 ]; then
        fail "$name: the reference render failed (exit $RC): $(cat "$WORK/$name.ref.exr.err")"
        continue
    fi
    for t in $(transforms_for "$name"); do
        what="$name $t"
        out="$WORK/$name.$t"
        read -r -a args <<<"${TRANSFORM[$t]}"
        CHECKS=$((CHECKS + 1))
        if ! "$SCENETOOL" transform "${args[@]}" --seed 2 --width "$W" --height "$H" \
            <"$scene" >"$out.json" 2>"$out.st.err"; then
            fail "$what: scenetool: $(cat "$out.st.err")"
            note "$what: FAIL (scenetool)"
            continue
        fi
        render "$out.json" "$out.exr" "$spp"
        # A precision warning the original has too is the scene's, not the transform's.
        if grep -qi precision "$out.exr.err" && ! grep -qi precision "$WORK/$name.ref.exr.err"; then
            if [ "$t" = t1e5 ]; then
                note "$what: precision message accepted (exit $RC): $(head -c 160 "$out.exr.err" | tr '\n' ' ')"
            else
                fail "$what: precision message where none is due: $(cat "$out.exr.err")"
                note "$what: FAIL (precision message)"
            fi
            continue
        fi
        if [ "$RC" -ne 0 ]; then
            fail "$what: render exit $RC: $(head -c 300 "$out.exr.err")"
            note "$what: FAIL (render exit $RC)"
            continue
        fi
        if "$EXRTOOL" regions "$WORK/$name.ref.exr" "$out.exr" --z 5 >"$out.regions" 2>&1; then
            note "$what: ok ($(head -1 "$out.regions" | sed 's/.*worst/worst/'))"
        else
            fail "$what: the image changed"
            sed 's/^/    /' "$out.regions" >&2
            note "$what: FAIL ($(head -1 "$out.regions"))"
        fi
    done
done

# The surfaces and lights alone: sample and balls_a without their media (which dim the floor
# and need media[i].transform to move), translated by 10: the shipped quad lights must light
# the moved room as they light the original.
for name in sample balls_a; do
    what="$name without media t10"
    "$SCENETOOL" transform --drop-media --seed 1 --width "$W" --height "$H" \
        <"$SRC/scenes/$name.json" >"$WORK/$name.bare.json"
    "$SCENETOOL" transform --drop-media --translate 10,0.5,-3 --seed 2 --width "$W" --height "$H" \
        <"$SRC/scenes/$name.json" >"$WORK/$name.bare.t10.json"
    render "$WORK/$name.bare.json" "$WORK/$name.bare.exr" 128
    rc_ref=$RC
    render "$WORK/$name.bare.t10.json" "$WORK/$name.bare.t10.exr" 64
    CHECKS=$((CHECKS + 1))
    if [ "$rc_ref" -ne 0 ] || [ "$RC" -ne 0 ]; then
        fail "$what: render exit $rc_ref / $RC: $(cat "$WORK/$name.bare.exr.err" "$WORK/$name.bare.t10.exr.err")"
        note "$what: FAIL (render exit $rc_ref / $RC)"
    elif "$EXRTOOL" regions "$WORK/$name.bare.exr" "$WORK/$name.bare.t10.exr" --z 5 \
        >"$WORK/$name.bare.regions" 2>&1; then
        note "$what: ok ($(head -1 "$WORK/$name.bare.regions" | sed 's/.*worst/worst/'))"
    else
        fail "$what: the image changed"
        sed 's/^/    /' "$WORK/$name.bare.regions" >&2
        note "$what: FAIL ($(head -1 "$WORK/$name.bare.regions"))"
    fi
done

# exrtool regions itself: an image agrees with itself, and two different scenes do not.
if [ -f "$WORK/balls_a.ref.exr" ] && [ -f "$WORK/balls_b.ref.exr" ]; then
    check "exrtool regions: an image agrees with itself" \
        "$EXRTOOL" regions "$WORK/balls_a.ref.exr" "$WORK/balls_a.ref.exr" || true
    CHECKS=$((CHECKS + 1))
    if "$EXRTOOL" regions "$WORK/balls_a.ref.exr" "$WORK/balls_b.ref.exr" >/dev/null 2>&1; then
        fail "exrtool regions: balls_a and balls_b pass as the same image"
    fi
fi

# ---- tiles and threads on a moved scene ------------------------------------------------------

for name in sample statue; do
    "$SCENETOOL" transform --translate 1e3,-7e2,4e2 --rotate-deg 37,-61,113 --width "$W" \
        --height "$H" <"$SRC/scenes/$name.json" >"$WORK/$name.moved.json"
    full="$WORK/$name.full.exr"
    render "$WORK/$name.moved.json" "$full" 8
    CHECKS=$((CHECKS + 1))
    if [ "$RC" -ne 0 ]; then
        fail "$name moved: the full-frame render failed (exit $RC): $(cat "$full.err")"
        note "$name moved: tiles/threads FAIL (render exit $RC)"
        continue
    fi
    ok=1
    # Two tilings of the frame; each tile's light-tracing shares land beside it, and pasting
    # the tiles and adding the shares (exrtool stitch, as the daemon does) is the frame.
    for tiling in "0,0,24,20 24,0,64,20 0,20,64,48" \
                  "0,0,64,7 0,7,13,48 13,7,51,33 51,7,64,48 13,33,51,48"; do
        rm -f "$WORK/$name".tile*.exr
        files=()
        k=0
        for tile in $tiling; do
            k=$((k + 1))
            render "$WORK/$name.moved.json" "$WORK/$name.tile$k.exr" 8 --tile "$tile"
            if [ "$RC" -ne 0 ]; then
                CHECKS=$((CHECKS + 1))
                fail "$name moved: tile $tile: exit $RC: $(cat "$WORK/$name.tile$k.exr.err")"
                ok=0
                continue
            fi
            files+=("$WORK/$name.tile$k.exr")
        done
        check "$name moved: tiles $tiling stitch" \
            "$EXRTOOL" stitch "$WORK/$name.stitched.exr" "${files[@]}" || ok=0
        check "$name moved: tiles $tiling are bit-identical to the full frame" \
            "$EXRTOOL" same "$full" "$WORK/$name.stitched.exr" || ok=0
    done
    RC=0
    "$XSWORKER" render "$WORK/$name.moved.json" -o "$WORK/$name.t1.exr" --mode gold --max-spp 8 \
        --threads 1 --quiet 2>"$WORK/$name.t1.err" || RC=$?
    if [ "$RC" -ne 0 ]; then
        CHECKS=$((CHECKS + 1))
        fail "$name moved: --threads 1: exit $RC: $(cat "$WORK/$name.t1.err")"
        ok=0
    else
        check "$name moved: --threads 1 is bit-identical to --threads 2" \
            "$EXRTOOL" same "$full" "$WORK/$name.t1.exr" || ok=0
    fi
    note "$name moved: tiles and threads $([ "$ok" = 1 ] && echo ok || echo FAIL)"
done

echo "invariance results:"
printf '  %s\n' "${RESULTS[@]}"
echo "$((SECONDS - START)) s"
finish
