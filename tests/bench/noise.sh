#!/usr/bin/env bash
# Noise per second (issue 14) as a benchmark: the renderer against the one of the commit before
# the issue's work (BASE, built here from git unless given), on the same machine in one run.
# Figures, not tests: it exits 0 unless a command fails (1) or an option is wrong (2).
#
#   1. scenes/sample.json as shipped, unbiased settings, 16 spp: relMSE against a converged
#      reference (another seed) and the brightest pixel against the reference's brightest
#      (targets: relMSE <= 0.1, brightest <= 3x the reference's).
#   2. the same with the opt-in regularisation (sample_clamp_indirect, filter_glossy): the
#      brightest pixel against the reference's (target <= 1.5x) and the bias it costs: the mean
#      of a high-spp regularised render against the reference, per channel, and its worst 4x4
#      region (exrtool regions).
#   3. the four paper scenes, gold: relMSE against a converged reference at equal CPU time
#      (BASE's 16-spp time; log-log interpolation between measured spp points) and the ratio
#      (target >= 2x), and ꟻLIP of the new 16-spp gold against the reference (target <= 0.08).
#   4. a fog room lit by one quad light (homogeneous fog, sigma_s 0.15, sigma_a 0.02, g 0.5):
#      relMSE at 16 spp per sample and per CPU second, BASE against new.
#
# Timing is CPU time (user + system of the xsworker process, bash's `time`), which the load of
# a shared machine disturbs less than the wall clock. References are rendered by the new
# renderer with the film seed offset by 1000 (both renderers are unbiased; a shared seed would
# flatter the renders it judges).
#
# usage: noise.sh [--quick] [--base XSWORKER] [--base-commit C] [--out DIR] [--only "1 2 3 4"]
set -uo pipefail

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
BUILD=${XS_BUILD_ROOT:-$SRC/build}
XSWORKER=${XSWORKER:-$BUILD/worker/xsworker}
EXRTOOL=${EXRTOOL:-$BUILD/tests/integration/exrtool}
base=
base_commit=d073576 # the last commit before issue 14's changes (regularisation and after)
quick=0
out=
only="1 2 3 4"

die() {
    echo "noise: $*" >&2
    exit 1
}
usage() {
    sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
}
while [ $# -gt 0 ]; do
    case $1 in
    --quick) quick=1 ;;
    --base) base=${2:?}; shift ;;
    --base-commit) base_commit=${2:?}; shift ;;
    --out) out=${2:?}; shift ;;
    --only) only=${2:?}; shift ;;
    -h | --help) usage ;;
    *) echo "noise: unknown option $1" >&2; usage ;;
    esac
    shift
done
out=${out:-$BUILD/bench-noise}
mkdir -p "$out" || die "cannot create $out"
out=$(cd "$out" && pwd)
[ -x "$XSWORKER" ] || die "no xsworker at $XSWORKER"
[ -x "$EXRTOOL" ] || die "no exrtool at $EXRTOOL"
command -v python3 >/dev/null || die "python3 is needed to edit the scenes"

# The baseline: given, or built from base_commit in a worktree under the output folder.
if [ -z "$base" ]; then
    wt=$out/base-src
    if [ ! -x "$wt/build/worker/xsworker" ]; then
        git -C "$SRC" rev-parse --verify -q "$base_commit^{commit}" >/dev/null ||
            die "no commit $base_commit in $SRC (give --base XSWORKER)"
        rm -rf "$wt"
        git -C "$SRC" worktree add --detach "$wt" "$base_commit" >"$out/base-build.log" 2>&1 ||
            die "git worktree failed: $(tail -3 "$out/base-build.log")"
        { meson setup "$wt/build" "$wt" --buildtype=release && ninja -C "$wt/build" worker/xsworker; } \
            >>"$out/base-build.log" 2>&1 || die "building $base_commit failed: see $out/base-build.log"
    fi
    base=$wt/build/worker/xsworker
fi
[ -x "$base" ] || die "no baseline xsworker at $base"

if [ $quick = 1 ]; then
    scale=0.5 ref_spp=256 sample_ref=512 points="4 8 16 32"
else
    scale=1 ref_spp=1024 sample_ref=1024 points="4 8 16 32"
fi
report=$out/results.md
: >"$report"
say() { echo "$*" | tee -a "$report"; }

# edit SRC DST PY: writes DST, the scene SRC after the Python statements PY on the dict s.
# edit SRC DST PYTHON: the scene with PYTHON applied to it (as s), its mesh files made
# absolute so that the copy still finds them (renders pass --scene-root /).
edit() {
    python3 - "$1" "$2" "$3" <<'EOF' || die "cannot edit $1"
import json, os, sys
s = json.load(open(sys.argv[1]))
for sh in s.get("shapes", []):
    if "file" in sh:
        sh["file"] = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(sys.argv[1])),
                                                   sh["file"]))
exec(sys.argv[3])
json.dump(s, open(sys.argv[2], "w"))
EOF
}

# cpu_render BIN SCENE OUT SPP: renders gold; prints the CPU seconds.
cpu_render() {
    local TIMEFORMAT='%U %S' t
    t=$({ time "$1" render "$2" -o "$3" --mode gold --max-spp "$4" --threads 2 --scene-root / --quiet \
        >/dev/null 2>"$3.log"; } 2>&1) || { cat "$3.log" >&2; die "render failed: $2"; }
    awk '{printf "%.3f", $1 + $2}' <<<"$t"
}

# metric REF TEST NAME: one number of xsworker compare --json.
metric() {
    "$XSWORKER" compare "$1" "$2" --json | tr ',{}' '\n\n\n' |
        awk -F: -v k="\"$3\"" '$1 == k {print $2 + 0; exit}'
}

# brightest EXR: the largest R, G or B value.
brightest() {
    "$EXRTOOL" stat "$1" | awk '$1 == "channel" && ($2 == "R" || $2 == "G" || $2 == "B") {
        if ($5 > m) m = $5} END {printf "%.4g", m}'
}

# scaled SCENE DST SEEDADD: the scene at the run's film scale, seed offset.
scaled() {
    edit "$1" "$2" "f = s['film']; f['width'] = max(8, round(f['width'] * $scale)); f['height'] = max(8, round(f['height'] * $scale)); f['seed'] = f.get('seed', 1) + $3"
}

say "# Noise per second: $(git -C "$SRC" rev-parse --short HEAD 2>/dev/null) against $base_commit"
say ""
say "$(date -u '+%Y-%m-%d %H:%M UTC'); $(nproc) cores; load $(cut -d' ' -f1-3 /proc/loadavg); quick=$quick"

if [[ " $only " == *" 1 "* || " $only " == *" 2 "* ]]; then
    d=$out/sample
    mkdir -p "$d"
    edit "$SRC/scenes/sample.json" "$d/ref.json" "s['film']['seed'] = s['film'].get('seed', 1) + 1000"
    [ -s "$d/ref.exr" ] || cpu_render "$XSWORKER" "$d/ref.json" "$d/ref.exr" "$sample_ref" >/dev/null
    ref_max=$(brightest "$d/ref.exr")
fi

if [[ " $only " == *" 1 "* ]]; then
    say ""
    say "## 1. sample.json, unbiased, 16 spp (reference: $sample_ref spp, brightest $ref_max)"
    say ""
    say "| renderer | cpu s | relMSE | brightest | brightest / reference's |"
    say "|---|---:|---:|---:|---:|"
    for who in base new; do
        bin=$XSWORKER
        [ $who = base ] && bin=$base
        c=$(cpu_render "$bin" "$SRC/scenes/sample.json" "$d/$who.exr" 16)
        r=$(metric "$d/ref.exr" "$d/$who.exr" relmse)
        m=$(brightest "$d/$who.exr")
        say "| $who | $c | $r | $m | $(awk -v a="$m" -v b="$ref_max" 'BEGIN {printf "%.2f", a / b}') |"
    done
fi

if [[ " $only " == *" 2 "* ]]; then
    reg="i = s.setdefault('integrator', {}); i['sample_clamp_indirect'] = 1; i['filter_glossy'] = 1"
    edit "$SRC/scenes/sample.json" "$d/reg.json" "$reg"
    edit "$d/reg.json" "$d/reg_hi.json" "s['film']['seed'] = s['film'].get('seed', 1) + 7"
    say ""
    say "## 2. sample.json regularised (sample_clamp_indirect 1, filter_glossy 1)"
    say ""
    c=$(cpu_render "$XSWORKER" "$d/reg.json" "$d/reg.exr" 16)
    m=$(brightest "$d/reg.exr")
    cpu_render "$XSWORKER" "$d/reg_hi.json" "$d/reg_hi.exr" 256 >/dev/null
    say "- 16 spp: brightest $m, $(awk -v a="$m" -v b="$ref_max" 'BEGIN {printf "%.2f", a / b}')x the reference's (target <= 1.5); relMSE $(metric "$d/ref.exr" "$d/reg.exr" relmse); cpu $c s"
    means() { "$EXRTOOL" stat "$1" | awk '$1 == "channel" && $2 ~ /^[RGB]$/ {printf "%s %s ", $2, $3}'; }
    say "- bias at 256 spp, mean per channel: regularised: $(means "$d/reg_hi.exr"); reference: $(means "$d/ref.exr")"
    say "- per region (regularised against the reference; z and relative difference of the worst cells):"
    "$EXRTOOL" regions "$d/ref.exr" "$d/reg_hi.exr" 2>&1 | tail -6 | sed 's/^/    /' | tee -a "$report"
fi

if [[ " $only " == *" 3 "* ]]; then
    say ""
    say "## 3. Paper scenes, gold, equal CPU time (film scale $scale, reference $ref_spp spp)"
    say ""
    say "| scene | base relMSE @16 | base cpu @16 | new relMSE at that cpu | ratio | new ꟻLIP @16 vs ref |"
    say "|---|---:|---:|---:|---:|---:|"
    for sc in balls_a balls_b statue road; do
        d=$out/$sc
        mkdir -p "$d"
        scaled "$SRC/scenes/$sc.json" "$d/scene.json" 0
        scaled "$SRC/scenes/$sc.json" "$d/ref.json" 1000
        [ -s "$d/ref.exr" ] || cpu_render "$XSWORKER" "$d/ref.json" "$d/ref.exr" "$ref_spp" >/dev/null
        : >"$d/curve.csv"
        for who in base new; do
            bin=$XSWORKER
            [ $who = base ] && bin=$base
            for p in $points; do
                c=$(cpu_render "$bin" "$d/scene.json" "$d/$who-$p.exr" "$p")
                echo "$who $p $c $(metric "$d/ref.exr" "$d/$who-$p.exr" relmse)" >>"$d/curve.csv"
            done
        done
        flip=$(metric "$d/ref.exr" "$d/new-16.exr" flip_ldr)
        awk -v sc="$sc" -v flip="$flip" '
            $1 == "base" && $2 == 16 { bt = $3; br = $4 }
            $1 == "new" { n++; t[n] = $3; r[n] = $4 }
            END {
                # log-log interpolation (or extrapolation from the nearest pair) of new at bt
                best = 0
                for (i = 1; i < n; i++) if (t[i] <= bt) best = i
                if (best == 0) best = 1
                if (best >= n) best = n - 1
                a = best; b = best + 1
                s = (log(r[b]) - log(r[a])) / (log(t[b]) - log(t[a]))
                nr = exp(log(r[a]) + s * (log(bt) - log(t[a])))
                printf "| %s | %.4g | %.2f | %.4g | %.2fx | %s |\n", sc, br, bt, nr, br / nr, flip
            }' "$d/curve.csv" | tee -a "$report"
    done
    say ""
    say "(curve points per scene, \"renderer spp cpu relMSE\": $out/SCENE/curve.csv)"
fi

if [[ " $only " == *" 4 "* ]]; then
    d=$out/fogroom
    mkdir -p "$d"
    cat >"$d/room.json" <<'EOF'
{"film": {"width": 128, "height": 96, "seed": 1},
 "camera": {"eye": [0, 1.5, 3.8], "look_at": [0, 1.3, 0], "fov_deg": 55},
 "materials": {"w": {"type": "diffuse", "albedo": [0.7, 0.7, 0.7]}, "r": {"type": "diffuse", "albedo": [0.7, 0.2, 0.2]}},
 "shapes": [
  {"type": "quad", "origin": [-2, 0, -2], "edge_u": [4, 0, 0], "edge_v": [0, 0, 6], "material": "w"},
  {"type": "quad", "origin": [-2, 3, -2], "edge_u": [4, 0, 0], "edge_v": [0, 0, 6], "material": "w"},
  {"type": "quad", "origin": [-2, 0, -2], "edge_u": [4, 0, 0], "edge_v": [0, 3, 0], "material": "w"},
  {"type": "quad", "origin": [-2, 0, -2], "edge_u": [0, 0, 6], "edge_v": [0, 3, 0], "material": "r"},
  {"type": "quad", "origin": [2, 0, -2], "edge_u": [0, 0, 6], "edge_v": [0, 3, 0], "material": "w"},
  {"type": "sphere", "center": [0.5, 0.6, -0.5], "radius": 0.6, "material": "w"}],
 "lights": [{"type": "quad", "origin": [-0.5, 2.99, -0.5], "edge_u": [1, 0, 0], "edge_v": [0, 0, 1], "radiance": [8, 8, 8]}],
 "media": [{"bounds": {"min": [-2, 0, -2], "max": [2, 3, 4]}, "sigma_a": [0.02, 0.02, 0.02], "sigma_s": [0.15, 0.15, 0.15], "g": 0.5}],
 "integrator": {"max_depth": 6, "rr_depth": 3}}
EOF
    edit "$d/room.json" "$d/ref.json" "s['film']['seed'] = 1001"
    [ -s "$d/ref.exr" ] || cpu_render "$XSWORKER" "$d/ref.json" "$d/ref.exr" "$ref_spp" >/dev/null
    say ""
    say "## 4. Fog room, one quad light, 16 spp (reference $ref_spp spp)"
    say ""
    say "| renderer | cpu s | relMSE | relMSE x cpu (lower: less noise per second) |"
    say "|---|---:|---:|---:|"
    for who in base new; do
        bin=$XSWORKER
        [ $who = base ] && bin=$base
        c=$(cpu_render "$bin" "$d/room.json" "$d/$who.exr" 16)
        r=$(metric "$d/ref.exr" "$d/$who.exr" relmse)
        say "| $who | $c | $r | $(awk -v a="$c" -v b="$r" 'BEGIN {printf "%.4g", a * b}') |"
    done
    say ""
    say "(Cycles on the same room: tests/bench/cycles, \`ninja -C build bench-cycles\`.)"
fi
say ""
say "results: $report"
