#!/usr/bin/env bash
# The reference estimator's cost against production's (integrator.estimator, README
# "xsworker"): for each scene, the time per sample of both (xs.render_seconds / xs.samples of a
# short gold render, same thread count), then the relMSE of each at equal time against a long
# production render (the error of a render given the time production takes for SPP samples).
# The reference is expected to be noisier at equal time: it finds area lights by chance.
#   tests/bench/estimators.sh BUILD_DIR [OUT_DIR]   (environment: SPP, GOLD_SPP, THREADS)
# Not part of any test run; a few minutes on two cores with the defaults.
set -euo pipefail
BUILD=${1:?usage: estimators.sh BUILD_DIR [OUT_DIR]}
OUT=${2:-$BUILD/bench-estimators}
SPP=${SPP:-64}
GOLD_SPP=${GOLD_SPP:-4096}
THREADS=${THREADS:-2}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
X=$BUILD/worker/xsworker
E=$BUILD/tests/integration/exrtool
J=$BUILD/tests/integration/jsontool
mkdir -p "$OUT"

# scene NAME FILE WIDTH HEIGHT: the scene at that size, as $OUT/NAME.json and NAME_ref.json.
scene() {
    local name=$1 file=$2 w=$3 h=$4 film
    film=$("$J" get film <"$file")
    film=$(echo "$film" | "$J" set width "$w" | "$J" set height "$h")
    "$J" set film "$film" <"$file" >"$OUT/$name.json"
    local integ
    integ=$("$J" get integrator <"$OUT/$name.json")
    integ=$(echo "$integ" | sed 's/^{/{"estimator":"reference",/')
    "$J" set integrator "$integ" <"$OUT/$name.json" >"$OUT/${name}_ref.json"
}

attr() { "$E" stat "$1" | awk -v a="$2" '$1 == "attr" && $2 == a {print $3}'; }

render() { # SCENE OUT SPP
    "$X" render "$1" -o "$2" --mode gold --max-spp "$3" --threads "$THREADS" --quiet
}

relmse() { "$X" compare "$1" "$2" --json | "$J" get relmse; }

scene sample "$ROOT/scenes/sample.json" 96 72
scene blobs "$ROOT/tests/bench/estimators_blobs.json" 96 72

printf '%-8s %14s %14s %8s %12s %12s %12s\n' scene "prod us/spl" "ref us/spl" "ref spp" \
    "relMSE prod" "relMSE ref" "ratio"
for name in sample blobs; do
    s="$OUT/$name"
    [ -f "$s.gold.exr" ] || render "$s.json" "$s.gold.exr" "$GOLD_SPP"
    render "$s.json" "$s.prod.exr" "$SPP"
    render "${s}_ref.json" "$s.probe.exr" "$SPP"
    tp=$(awk -v t="$(attr "$s.prod.exr" xs.render_seconds)" -v n="$(attr "$s.prod.exr" xs.samples)" \
        'BEGIN {print t / n}')
    tr=$(awk -v t="$(attr "$s.probe.exr" xs.render_seconds)" -v n="$(attr "$s.probe.exr" xs.samples)" \
        'BEGIN {print t / n}')
    # Equal time: the reference gets the samples it can trace in production's time.
    spp_ref=$(awk -v s="$SPP" -v a="$tp" -v b="$tr" 'BEGIN {n = int(s * a / b + 0.5); print n < 1 ? 1 : n}')
    render "${s}_ref.json" "$s.ref.exr" "$spp_ref"
    ep=$(relmse "$s.gold.exr" "$s.prod.exr")
    er=$(relmse "$s.gold.exr" "$s.ref.exr")
    printf '%-8s %14.3f %14.3f %8d %12.5f %12.5f %12.2f\n' "$name" "$(awk -v t="$tp" 'BEGIN {print t * 1e6}')" \
        "$(awk -v t="$tr" 'BEGIN {print t * 1e6}')" "$spp_ref" "$ep" "$er" \
        "$(awk -v a="$ep" -v b="$er" 'BEGIN {print b / a}')"
done
