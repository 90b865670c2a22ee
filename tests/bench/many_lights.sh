#!/usr/bin/env bash
# Light selection for many lights (issue 14) as a benchmark: a night road with 100 street
# lamps, rendered with the previous xsworker (built from git: no light tree, so with over 64
# entries every light is chosen by the global half-power, half-uniform rule) and with the
# current one (the light BVH, worker/light_tree.c), each at several spp, against a converged
# reference rendered by the current binary with an independent seed. It prints each render's
# CPU time (user + system of the process, /usr/bin/time) and relMSE (`xsworker compare
# --json`), then the CPU time each selection needs to reach the same relMSE (log-log
# interpolation along its own curve) and their ratio. The target of the issue is a ratio of at
# least 5. Figures, not a test: it exits 0 unless a command fails.
#
# The scene (written by this script): a straight road 300 units long, grass beside it, 50
# spot lamps on each side every 6 units at 8 units' height, tilted over the road, a camera at
# driver height looking down the road. No environment or fog: all light is the lamps'.
#
#   XSWORKER=... XSWORKER_OLD=... bash tests/bench/many_lights.sh [--old-rev REV] [--out DIR]
#            [--spp-old "4 16 64"] [--spp-new "1 4 16"] [--ref-spp N] [--width W] [--lamps N]
#
# Without XSWORKER_OLD the previous binary is built from REV (default: the parent of the commit
# that added worker/light_tree.c) in a `git archive` export under the output folder.
set -euo pipefail

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
BUILD=${XS_BUILD_ROOT:-$SRC/build}
XSWORKER=${XSWORKER:-$BUILD/worker/xsworker}
OLD=${XSWORKER_OLD:-}
out=$BUILD/bench-lights
old_rev=
spp_old="4 16 64 256"
spp_new="1 2 4 16 64"
ref_spp=2048
width=320
lamps=100
threads=1

while [ $# -gt 0 ]; do
    case $1 in
    --old-rev) old_rev=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --spp-old) spp_old=$2; shift 2 ;;
    --spp-new) spp_new=$2; shift 2 ;;
    --ref-spp) ref_spp=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --lamps) lamps=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    -h | --help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "many_lights.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
mkdir -p "$out"
height=$((width * 9 / 16))

if [ -z "$OLD" ]; then
    if [ -z "$old_rev" ]; then
        first=$(git -C "$SRC" log --diff-filter=A --format=%H -- worker/light_tree.c | tail -n 1)
        old_rev=$(git -C "$SRC" rev-parse "$first^")
    fi
    old_rev=$(git -C "$SRC" rev-parse "$old_rev")
    wt=$out/old-src
    if [ ! -x "$wt/build/worker/xsworker" ] || [ "$(cat "$wt/REV" 2>/dev/null)" != "$old_rev" ]; then
        # An exported tree, not a worktree: nothing is registered in the repository.
        rm -rf "$wt"
        mkdir -p "$wt"
        git -C "$SRC" archive --format=tar "$old_rev" | tar -x -C "$wt"
        meson setup "$wt/build" "$wt" --buildtype=release >/dev/null
        ninja -C "$wt/build" worker/xsworker >/dev/null
        echo "$old_rev" >"$wt/REV"
    fi
    OLD=$wt/build/worker/xsworker
fi
echo "old: $OLD${old_rev:+ ($old_rev)}"
echo "new: $XSWORKER"

# The road scene, with film seed $1.
write_scene() {
    local seed=$1 file=$2 per_side=$((lamps / 2))
    {
        printf '{"_comment": "many_lights.sh: a night road with %d spot lamps",\n' "$lamps"
        printf ' "film": {"width": %d, "height": %d, "seed": %d},\n' "$width" "$height" "$seed"
        printf ' "camera": {"eye": [-1.5, 1.3, 6], "look_at": [0.5, 1.5, -60], "up": [0, 1, 0], "fov_deg": 45},\n'
        printf ' "materials": {"asphalt": {"type": "diffuse", "albedo": [0.12, 0.12, 0.13]},\n'
        printf '   "grass": {"type": "diffuse", "albedo": [0.1, 0.25, 0.08]},\n'
        printf '   "pole": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}},\n'
        printf ' "shapes": [{"type": "quad", "origin": [-5, 0, 10], "edge_u": [10, 0, 0], "edge_v": [0, 0, -310], "material": "asphalt"},\n'
        printf '   {"type": "quad", "origin": [-40, -0.01, 10], "edge_u": [80, 0, 0], "edge_v": [0, 0, -310], "material": "grass"}'
        local i side x z k=0
        for side in -1 1; do
            for ((i = 0; i < per_side; i++)); do
                x=$((side * 6))
                z=$((-i * 6 - 3 * (side + 1) / 2))
                printf ',\n   {"type": "sphere", "center": [%d, 4, %d], "radius": 0.15, "material": "pole"}' "$x" "$z"
            done
        done
        printf '],\n "lights": ['
        for side in -1 1; do
            for ((i = 0; i < per_side; i++)); do
                x=$((side * 6))
                z=$((-i * 6 - 3 * (side + 1) / 2))
                [ $k -gt 0 ] && printf ','
                printf '\n   {"type": "spot", "position": [%d, 8, %d], "direction": [%d, -1, 0], "intensity": [%d, %d, %d], "cone_deg": 55, "falloff_deg": 10}' \
                    "$x" "$z" "$((-side))" 300 $((250 + (i % 3) * 20)) 180
                k=$((k + 1))
            done
        done
        printf '\n ],\n "integrator": {"max_depth": 3, "rr_depth": 3}}\n'
    } >"$file"
}

write_scene 7 "$out/road_lamps.json"
write_scene 1007 "$out/road_lamps_ref.json"

# Renders with binary $1 at spp $2 into $3; prints "cpu_seconds".
render() {
    local bin=$1 spp=$2 exr=$3 scene=${4:-$out/road_lamps.json}
    /usr/bin/time -f '%U %S' -o "$exr.time" "$bin" render "$scene" -o "$exr" --mode gold \
        --max-spp "$spp" --threads "$threads" --quiet
    awk '{printf "%.3f\n", $1 + $2}' "$exr.time"
}

relmse() {
    "$XSWORKER" compare "$1" "$2" --json | tr ',{}' '\n\n\n' | awk -F: '/"relmse"/ {print $2 + 0}'
}

ref=$out/ref_${ref_spp}.exr
if [ ! -f "$ref" ]; then
    echo "reference: new binary, $ref_spp spp, ${width}x$height ..."
    t=$(render "$XSWORKER" "$ref_spp" "$ref" "$out/road_lamps_ref.json")
    echo "reference CPU ${t} s"
fi

csv=$out/many_lights.csv
echo "selection,spp,cpu_s,relmse" >"$csv"
printf '%-9s %6s %10s %12s\n' selection spp "CPU s" relMSE
for which in old new; do
    if [ $which = old ]; then bin=$OLD; list=$spp_old; else bin=$XSWORKER; list=$spp_new; fi
    for spp in $list; do
        exr=$out/${which}_$spp.exr
        t=$(render "$bin" "$spp" "$exr")
        r=$(relmse "$ref" "$exr")
        printf '%-9s %6d %10.3f %12.6g\n' $which "$spp" "$t" "$r"
        echo "$which,$spp,$t,$r" >>"$csv"
    done
done

# Time to reach a relMSE: log-log interpolation (or extrapolation from the nearest two points,
# relMSE ~ 1/time) along a selection's own points.
awk -F, '
NR > 1 { n[$1]++; t[$1, n[$1]] = $3; r[$1, n[$1]] = $4 }
function time_to(s, target,    i, a, b, la, lb) {
    for (i = 1; i < n[s]; i++)
        if (r[s, i + 1] <= target || i + 1 == n[s]) break
    a = i; b = i + 1
    if (n[s] == 1) return t[s, 1] * r[s, 1] / target
    la = log(r[s, a]); lb = log(r[s, b])
    if (la == lb) return t[s, a]
    return exp(log(t[s, a]) + (log(target) - la) * (log(t[s, b]) - log(t[s, a])) / (lb - la))
}
END {
    printf "\nCPU time to equal relMSE (targets: the old selection'"'"'s relMSE at each of its spp):\n"
    printf "%12s %12s %12s %8s\n", "relMSE", "old CPU s", "new CPU s", "ratio"
    for (i = 1; i <= n["old"]; i++) {
        target = r["old", i]
        tn = time_to("new", target)
        printf "%12.6g %12.3f %12.3f %8.2f\n", target, t["old", i], tn, t["old", i] / tn
    }
    printf "(new at its own spp: relMSE"
    for (i = 1; i <= n["new"]; i++) printf " %.4g", r["new", i]
    printf "; a new time outside its points is extrapolated with relMSE ~ 1/time)\n"
}' "$csv"
echo "csv: $csv"
