#!/bin/bash
# bench.sh: xsworker against Blender's Cycles (issue 13) on the scenes of scenes/. For each
# scene both renderers render two independent seeds "to convergence"; regions prints the
# ratio xsfarm/Cycles per channel and per 4x4 region with its standard error (from the two
# seeds of each), and each renderer renders seed 3 at 1/16 and 1/4 of its converged spp to
# find, by a log-log fit of relMSE against render time, the time it needs to reach relMSE 0.001
# against the common reference (Cycles' converged pair). Render times are the renderers' own
# (xs.render_seconds; Cycles' render_time), so Blender's start-up is not counted.
# Table: build/bench-cycles/results.md. Run by `ninja -C build bench-cycles`; exits 77
# without blender. Env: XSWORKER, REGIONS, EXRTOOL, XS_SOURCE_ROOT, XS_BUILD_ROOT;
# BENCH_CYCLES_SCENES="a b" limits the scenes, BENCH_CYCLES_SPP_SCALE scales every spp,
# BENCH_CYCLES_RELMSE sets the relMSE target (default 0.001).
set -u
if ! command -v blender >/dev/null 2>&1; then
    echo "bench-cycles: blender is not installed (apt-get install blender); skipped" >&2
    exit 77
fi
SRC=${XS_SOURCE_ROOT:?}
OUT=${XS_BUILD_ROOT:?}/bench-cycles
HERE=$SRC/tests/bench/cycles
THREADS=${BENCH_CYCLES_THREADS:-2}
SCALE=${BENCH_CYCLES_SPP_SCALE:-1}
TARGET=${BENCH_CYCLES_RELMSE:-0.001}
mkdir -p "$OUT"

# scene  cycles_spp  xsworker_spp   (converged: region SE under ~0.5%)
TABLE="point 256 256
spot 256 256
quad_light 256 256
directional 256 256
environment 256 256
emissive_sphere 256 256
emissive_quad 1024 1024
conductor 256 256
mesh 256 256
fog_room 768 1024
fog_const_spot 1024 1024
blobs_point 128 1024
height_exp 128 1024
linear 192 1024"

die() { echo "bench-cycles: $*" >&2; exit 1; }

# seeded_copy SCENE SEED OUT.json: the scene with film.seed set and file paths made absolute.
seeded_copy() {
    python3 - "$1" "$2" "$3" <<'EOF' || die "cannot copy $1"
import json, os, sys
src, seed, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
s = json.load(open(src))
s["film"]["seed"] = seed
for sh in s.get("shapes", []):
    if "file" in sh:
        sh["file"] = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(src)), sh["file"]))
json.dump(s, open(out, "w"))
EOF
}

cycles() { # SCENE OUT SPP SEED
    blender -b --factory-startup --python-exit-code 1 --python "$HERE/xs2blender.py" -- \
        "$1" "$2" --spp "$3" --seed "$4" --threads "$THREADS" >"$2.log" 2>&1 ||
        die "blender failed on $1 (log $2.log)"
}
xsw() { # SCENE OUT SPP SEED
    seeded_copy "$1" "$4" "$2.json"
    "$XSWORKER" render "$2.json" -o "$2" --mode gold --max-spp "$3" --threads "$THREADS" \
        --scene-root / --quiet || die "xsworker failed on $1"
}
seconds() { # EXR: the renderer's own render time
    "$EXRTOOL" stat "$1" | awk '
        $1 == "attr" && $2 == "xs.render_seconds" { print $3; found = 1 }
        $1 == "attr" && $2 == "RenderTime" { n = split($3, p, ":"); t = 0
            for (i = 1; i <= n; i++) t = t * 60 + p[i]; rt = t }
        END { if (!found) print rt }'
}
# t_at TIME1 RELMSE1 TIME2 RELMSE2: time at relMSE $TARGET by a log-log fit; "~" marks an
# extrapolation (both points already below it, assuming relMSE ~ 1/time); n/r: not reached
# (relMSE does not fall: a bias against the reference larger than the target).
t_at() {
    awk -v t1="$1" -v m1="$2" -v t2="$3" -v m2="$4" -v T="$TARGET" 'BEGIN {
        if (m2 <= T && m1 <= T) { printf "~%.3g", t1 * m1 / T; exit }
        if (!(m2 < m1) || t2 <= t1) { print "n/r"; exit }
        b = (log(m2) - log(m1)) / (log(t2) - log(t1))
        if (b > -0.5) { print "n/r"; exit }
        printf "%.3g", exp(log(t1) + (log(T) - log(m1)) / b) }'
}

RES=$OUT/results.md
{
    echo "# bench-cycles: xsworker against Cycles ($(date -u +%Y-%m-%d), $(blender --version 2>/dev/null | head -1), $THREADS threads)"
    echo
    echo "ratio = xsworker/Cycles over the whole image per channel +- standard error; regions: 4x4 grid x 3 channels;"
    echo "out = regions off by more than 1% AND 3 SE; t(T) = render seconds to relMSE T=$TARGET against Cycles' converged pair (fit of 1/16 and 1/4 of the converged spp)."
    echo
    echo "| scene | ratio R | ratio G | ratio B | max abs(r-1) | max SE | out of 48 | Cycles spp / s | xs spp / s | Cycles t($TARGET) s | xs t($TARGET) s |"
    echo "|---|---|---|---|---|---|---|---|---|---|---|"
} >"$RES"
while read -r name cspp xspp; do
    if [ -n "${BENCH_CYCLES_SCENES:-}" ] && ! [[ " $BENCH_CYCLES_SCENES " == *" $name "* ]]; then
        continue
    fi
    cspp=$(( cspp * SCALE < 16 ? 16 : cspp * SCALE )); xspp=$(( xspp * SCALE < 16 ? 16 : xspp * SCALE ))
    sc=$HERE/scenes/$name.json
    d=$OUT/$name; mkdir -p "$d"
    echo "bench-cycles: $name (Cycles $cspp spp, xsworker $xspp spp x 2 seeds)" >&2
    for s in 1 2; do
        cycles "$sc" "$d/c$s.exr" "$cspp" "$s"
        xsw "$sc" "$d/x$s.exr" "$xspp" "$s"
    done
    "$REGIONS" --ref2 "$d/c2.exr" --test2 "$d/x2.exr" "$d/c1.exr" "$d/x1.exr" >"$d/regions.txt"
    sum=$("$REGIONS" --summary --ref2 "$d/c2.exr" --test2 "$d/x2.exr" "$d/c1.exr" "$d/x1.exr")
    ct=() cm=() xt=() xm=()
    for f in 16 4; do
        cycles "$sc" "$d/ct$f.exr" $(( cspp / f )) 3
        xsw "$sc" "$d/xt$f.exr" $(( xspp / f )) 3
        ct+=("$(seconds "$d/ct$f.exr")"); xt+=("$(seconds "$d/xt$f.exr")")
        cm+=("$("$REGIONS" --relmse --ref2 "$d/c2.exr" "$d/c1.exr" "$d/ct$f.exr")")
        xm+=("$("$REGIONS" --relmse --ref2 "$d/c2.exr" "$d/c1.exr" "$d/xt$f.exr")")
    done
    echo "timing $name cycles t=${ct[*]} relmse=${cm[*]}; xsworker t=${xt[*]} relmse=${xm[*]}" >>"$d/regions.txt"
    ctc=$(seconds "$d/c1.exr") xtc=$(seconds "$d/x1.exr")
    echo "$sum" | awk -v n="$name" -v cs="$cspp" -v xs="$xspp" -v ctc="$ctc" -v xtc="$xtc" \
        -v tc="$(t_at "${ct[0]}" "${cm[0]}" "${ct[1]}" "${cm[1]}")" \
        -v tx="$(t_at "${xt[0]}" "${xm[0]}" "${xt[1]}" "${xm[1]}")" '{
        printf "| %s | %.4f +- %.4f | %.4f +- %.4f | %.4f +- %.4f | %.4f | %.4f | %d | %d / %.3g | %d / %.3g | %s | %s |\n",
            n, $2, $3, $5, $6, $8, $9, $11, $13, $15, cs, ctc, xs, xtc, tc, tx }' >>"$RES"
    tail -1 "$RES" >&2
done <<<"$TABLE"
echo >>"$RES"
echo "Per-region tables and timings: $OUT/<scene>/regions.txt" >>"$RES"
cat "$RES"
