#!/usr/bin/env bash
# The paper's experiment (issue 7; Anson et al., sections 5 and 6) as a benchmark.
#
# For each test scene: a converged reference, then gold (16 spp everywhere) and the selective
# modes xs, x, s and xs-adaptive (max 16 spp), timed with the prepass included and compared
# against gold and against the reference (the paper's figure 5 and tables 1-2); run time against
# error curves (uniform sampling at 1, 2, 4 ... 64 spp, xs and xs-adaptive at max 1 ... 64); and
# the prepass maps as PNGs (the paper's figures 2 and 3). It drives the real binaries
# (`xsworker prepass`, `render`, `compare`) and writes Markdown, CSV and PNG under the build
# folder. The targets it prints at the end are figures, not tests: it exits 0 unless a command
# fails or an option is wrong (2).
#
# Run it through meson (tests/bench/meson.build): `ninja -C build bench-paper` (quick),
# `ninja -C build bench-paper-full`, or `meson test -C build --benchmark --suite bench -v`.
# Directly: `bash tests/bench/paper.sh --help`; `--tables-only` redoes the analysis of a finished
# run without rendering.
#
# Timing: every time is the wall clock of whole processes, so it includes loading the scene,
# building the BVH and writing the EXR. The selective modes are one `xsworker render` each that
# runs the prepass (and xs-adaptive's pilot, whose samples the render then keeps) in process
# before rendering: their time includes it. Gold needs no prepass. The CPU column is user +
# system time of the same processes (bash's `time`, i.e. getrusage of the child), which moves
# less than the wall clock when other work shares the machine: the speedups are given both
# ways. A separate `xsworker prepass` per scene (not part of any timed render) gives the maps'
# statistics and the PNGs.
#
# Seeds: the reference is rendered from a copy of the scene whose film seed is offset by 1000,
# so its noise is independent of every image it judges (a reference with the same seed would
# share its first samples with them and flatter them). "gold2" is a second gold render with the
# seed offset by 1: how far gold2 is from gold is how far two equally good renders differ, the
# floor under every "against gold" figure.
set -uo pipefail

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
BUILD=${XS_BUILD_ROOT:-$SRC/build}
XSWORKER=${XSWORKER:-$BUILD/worker/xsworker}
EXRTOOL=${EXRTOOL:-$BUILD/tests/integration/exrtool}

mode=full
scale=
ref_spp=
points=
scenes="balls_a balls_b statue road"
threads=2
out=
fresh=0
estimate_only=0
tables_only=0
xs_args= # extra `xsworker render` options of the selective modes (e.g. --op mul)
max_depth= # override of every scene's integrator.max_depth (empty: the scene's own)
table_spp=16 # the paper's 16 rays per pixel for gold and the ceiling of the selective modes

usage() {
    cat <<'EOF'
usage: paper.sh [--quick | --full] [--scale F] [--ref-spp N] [--points "1 2 4 ..."]
                [--scenes "balls_a balls_b statue road"] [--threads N] [--out DIR]
                [--xs-args "OPTIONS"] [--max-depth N] [--fresh] [--estimate] [--tables-only]

  --full       (default) the scenes at their own resolution, a 256-spp reference, curve
               points 1 2 4 8 16 32 64 spp
  --quick      half resolution (a film override in a copy of each scene), a 64-spp
               reference, curve points 1 2 4 8 16 32: a few minutes on two cores
  --scale F    multiply the film's width and height by F (after --quick/--full)
  --ref-spp N  samples per pixel of the converged reference (the issue suggests 1024;
               the estimate printed before the run says what that would cost here)
  --points L   curve points (max spp); at least two, the two smallest also probe the cost
  --scenes L   scene names in scenes/ (sample is the quick extra one)
  --threads N  render and prepass threads (2)
  --out DIR    where results go (BUILD/bench-paper/quick, .../full or .../scale-F)
  --xs-args O  extra xsworker render options for xs, x, s and xs-adaptive, e.g. "--op mul"
               or "--weights 0.7,0.3" (default: none, the paper's XS(0.5, 0.5, +)); give
               such a run its own --out
  --max-depth N  set every scene copy's integrator.max_depth to N (1: direct light and
               single scattering only), for all renders including the reference; own --out
  --fresh      render the reference again even if one of the same scene copy and spp is
               cached in DIR (the cache does not know the renderer: use it after changing it)
  --estimate   probe each scene, print the expected duration and stop
  --tables-only  render nothing: rebuild the analysis, tables and plots from the CSV files
               a finished run left in DIR (the same options as that run are read back)

Environment: XSWORKER (xsworker binary), EXRTOOL (optional, map statistics),
XS_SOURCE_ROOT, XS_BUILD_ROOT; meson sets all four.
EOF
}

die() {
    echo "paper.sh: $*" >&2
    exit 1
}

bad_usage() {
    echo "paper.sh: $*" >&2
    exit 2
}

while [ $# -gt 0 ]; do
    opt=$1
    case $opt in
    --quick | --full) mode=${opt#--} ;;
    --fresh) fresh=1 ;;
    --estimate) estimate_only=1 ;;
    --tables-only) tables_only=1 ;;
    -h | --help) usage; exit 0 ;;
    --scale | --ref-spp | --points | --scenes | --threads | --out | --xs-args | --max-depth)
        [ $# -ge 2 ] || bad_usage "$opt needs a value"
        case $opt in
        --scale) scale=$2 ;;
        --ref-spp) ref_spp=$2 ;;
        --points) points=$2 ;;
        --scenes) scenes=$2 ;;
        --threads) threads=$2 ;;
        --out) out=$2 ;;
        --xs-args) xs_args=$2 ;;
        --max-depth) max_depth=$2 ;;
        esac
        shift
        ;;
    *) bad_usage "unknown option $opt (--help lists them)" ;;
    esac
    shift
done

if [ "$mode" = quick ]; then
    : "${scale:=0.5}" "${ref_spp:=64}" "${points:=1 2 4 8 16 32}"
else
    : "${scale:=1}" "${ref_spp:=256}" "${points:=1 2 4 8 16 32 64}"
fi

is_uint() { case $1 in '' | *[!0-9]*) return 1 ;; *) [ "$1" -ge 1 ] ;; esac; }
echo "$scale" | grep -Eq '^[0-9]*\.?[0-9]+$' &&
    awk -v s="$scale" 'BEGIN { exit !(s > 0 && s <= 4) }' ||
    bad_usage "--scale must be a number in (0, 4], got \"$scale\""
is_uint "$ref_spp" || bad_usage "--ref-spp must be a positive integer, got \"$ref_spp\""
is_uint "$threads" || bad_usage "--threads must be a positive integer, got \"$threads\""
[ -z "$max_depth" ] || is_uint "$max_depth" ||
    bad_usage "--max-depth must be a positive integer, got \"$max_depth\""
for p in $points; do
    is_uint "$p" || bad_usage "--points must be positive integers, got \"$p\""
done
points=$(printf '%s\n' $points | sort -n | uniq | tr '\n' ' ')
points=${points% }
set -- $points
[ $# -ge 2 ] || bad_usage "--points needs at least two values, got \"$points\""
probe1=$1 probe2=$2
[ -n "${scenes// /}" ] || bad_usage "--scenes names no scene"
for s in $scenes; do
    [ -f "$SRC/scenes/$s.json" ] || bad_usage "--scenes: no scenes/$s.json"
done

if [ -z "$out" ]; then
    case "$mode:$scale" in
    quick:0.5) label=quick ;;
    full:1) label=full ;;
    *) label=scale-$scale ;;
    esac
    out=$BUILD/bench-paper/$label
fi
[ -x "$XSWORKER" ] || die "no xsworker at $XSWORKER (build first, or set XSWORKER)"
[ -x "$EXRTOOL" ] || EXRTOOL=
have_gnuplot=1
command -v gnuplot >/dev/null || have_gnuplot=0
mkdir -p "$out" || die "cannot create $out"
out=$(cd "$out" && pwd)

# ---- helpers ----

# timed BASE CMD...: runs CMD with its output in BASE.log and "wall user sys" seconds in
# BASE.time; a failing command ends the benchmark and shows its log.
timed() {
    local base=$1
    shift
    local TIMEFORMAT='%R %U %S'
    if ! { time "$@" >"$base.log" 2>&1; } 2>"$base.time"; then
        cat "$base.log" >&2
        die "failed: $*"
    fi
}

# json_edit SRC DST OBJECT CREATE EDIT...: writes DST (may be SRC), the scene SRC with keys of
# its object OBJECT edited, on the JSON text, which keeps the rest of the file byte for byte:
# "film" and "integrator" are objects of numbers without nested braces in every scene
# (SCENE.md), whatever the layout. Each EDIT is KEY=scale:F (the value times F, rounded, at
# least 8; nothing when the key is missing), KEY=add:N (plus N) or KEY=set:N (N); add and set
# put "KEY": N first in the object when the key is missing. CREATE 1 appends OBJECT to a scene
# without one, 0 refuses it.
json_edit() {
    local src=$1 dst=$2 obj=$3 create=$4
    shift 4
    awk -v obj="$obj" -v create="$create" -v edits="$*" '
    function edit(body, key, how, arg,    i, rest, v, nv) {
        i = index(body, "\"" key "\"")
        if (i == 0)
            return how == "scale" ? body : "\"" key "\": " arg (body ~ /[^ \t\n]/ ? ", " : "") body
        rest = substr(body, i)
        if (!match(rest, /-?[0-9]+/)) {
            print key " is not a number" > "/dev/stderr"
            exit 1
        }
        v = substr(rest, RSTART, RLENGTH) + 0
        if (how == "add")
            nv = v + arg
        else if (how == "set")
            nv = arg
        else {
            nv = int(v * arg + 0.5)
            if (nv < 8)
                nv = 8
        }
        return substr(body, 1, i - 1) substr(rest, 1, RSTART - 1) nv substr(rest, RSTART + RLENGTH)
    }
    function apply(body,    n, e, k, kv, oa) {
        n = split(edits, e, " ")
        for (k = 1; k <= n; k++) {
            split(e[k], kv, "=")
            split(kv[2], oa, ":")
            body = edit(body, kv[1], oa[1], oa[2])
        }
        return body
    }
    { buf = buf $0 "\n" }
    END {
        i = index(buf, "\"" obj "\"")
        if (i == 0) {
            c = 0
            for (k = length(buf); create && k > 0; k--)
                if (substr(buf, k, 1) == "}") { c = k; break }
            if (c == 0) { print "no \"" obj "\" object" > "/dev/stderr"; exit 1 }
            printf "%s, \"%s\": {%s}\n}\n", substr(buf, 1, c - 1), obj, apply("")
            exit 0
        }
        rest = substr(buf, i)
        o = index(rest, "{")
        c = index(rest, "}")
        body = apply(substr(rest, o + 1, c - o - 1))
        printf "%s%s%s", substr(buf, 1, i + o - 1), body, substr(rest, c)
    }' "$src" >"$dst.tmp" && mv "$dst.tmp" "$dst" || die "cannot edit the $obj of $src"
}

# film_copy SRC DST SCALE SEED_OFFSET: DST is SRC with the film's width and height multiplied
# by SCALE and its seed offset.
film_copy() {
    json_edit "$1" "$2" film 0 width=scale:"$3" height=scale:"$3" seed=add:"$4"
}

# depth_copy FILE DEPTH: sets integrator.max_depth of the scene FILE to DEPTH in place.
depth_copy() {
    json_edit "$1" "$1" integrator 1 max_depth=set:"$2"
}

# film_size SCENE: prints "width height" of a scene's film.
film_size() {
    awk '{ buf = buf $0 " " }
    END {
        rest = substr(buf, index(buf, "\"film\""))
        rest = substr(rest, 1, index(rest, "}"))
        w = rest; sub(/.*"width"[^0-9]*/, "", w); sub(/[^0-9].*/, "", w)
        h = rest; sub(/.*"height"[^0-9]*/, "", h); sub(/[^0-9].*/, "", h)
        print w, h
    }' "$1"
}

# render DIR TAG SCENE_FILE MODE SPP [EXTRA...]: renders into DIR/r/TAG.exr unless done before in
# this run, and writes DIR/r/TAG.info: "wall cpu render_loop_s samples mean_spp prepass_s".
# The selective modes run their prepass (and xs-adaptive its pilot) inside the same process,
# as `xsworker render --mode xs` does without --maps, so wall and cpu include them and the
# one scene load; prepass_s is what the process reports for them.
render() {
    local dir=$1 tag=$2 scene=$3 m=$4 spp=$5
    shift 5
    local base=$dir/r/$tag
    [ -f "$base.info" ] && return 0
    local sel=()
    # shellcheck disable=SC2206 # word splitting of the user's option string is intended
    [ "$m" = gold ] || sel=($xs_args)
    timed "$base" "$XSWORKER" render "$dir/$scene" --mode "$m" --max-spp "$spp" \
        --threads "$threads" "${sel[@]}" -o "$base.exr" "$@"
    awk -v t="$(cat "$base.time")" -v px="$(cat "$dir/pixels")" '
        / samples in / { for (i = 1; i <= NF; i++) if ($i == "samples") { n = $(i - 1); s = $(i + 2) } }
        / prepass .* pilot .*in process/ { for (i = 1; i <= NF; i++) { if ($i == "prepass") p += $(i + 1); if ($i == "pilot") p += $(i + 1) } }
        END {
            split(t, a, " ")
            if (n == "") { print "no sample count in the render log" > "/dev/stderr"; exit 1 }
            printf "%.3f %.3f %s %s %.4f %.3f\n", a[1], a[2] + a[3], s, n, n / px, p + 0
        }' "$base.log" >"$base.info" || die "cannot read $base.log"
    printf '  %-8s %-12s %4s spp  %7.2f s\n' "${dir##*/}" "$m" "$spp" "$(cut -d' ' -f1 "$base.info")"
}

# compare DIR REF TEST NAME [EXTRA...]: `xsworker compare --json` of two EXRs of DIR/r into
# DIR/c/NAME.json (kept for the run), and its wall time into DIR/c/NAME.time.
compare() {
    local dir=$1 ref=$2 test=$3 name=$4
    shift 4
    [ -f "$dir/c/$name.json" ] && return 0
    timed "$dir/c/$name" "$XSWORKER" compare "$dir/r/$ref.exr" "$dir/r/$test.exr" --json "$@"
    mv "$dir/c/$name.log" "$dir/c/$name.json"
}

# The metric columns of every CSV, in the order of `compare --json`'s keys below.
METRIC_COLS=mse,relmse,psnr,ssim,flip_ldr,flip_hdr,flip_px,sq_px,vdp_mean,vdp_px
METRIC_KEYS="mse relmse psnr ssim flip_ldr flip_hdr flip_pixels_over sq_pixels_over vdp_mean vdp_pixels_over_075"

# metrics JSON: the metric columns of one compare as a CSV fragment.
metrics() {
    awk -v keys="$METRIC_KEYS" '
        { line = line $0 }
        END {
            gsub(/[{}" ]/, "", line)
            n = split(line, kv, ",")
            for (i = 1; i <= n; i++) { split(kv[i], p, ":"); v[p[1]] = p[2] }
            m = split(keys, k, " ")
            for (j = 1; j <= m; j++) printf "%s%s", (j > 1 ? "," : ""), v[k[j]]
            print ""
        }' "$1"
}

# mapstat MAPS CHANNEL FIELD: mean (FIELD 3), min (4) or max (5) of a channel, from exrtool.
mapstat() {
    [ -n "$EXRTOOL" ] || { echo; return; }
    "$EXRTOOL" stat "$1" | awk -v c="$2" -v f="$3" '$1 == "channel" && $2 == c { print $f }'
}

info_field() { cut -d' ' -f"$2" "$1"; }

fmt_time() {
    awk -v s="$1" 'BEGIN { if (s >= 90) printf "%.1f min", s / 60; else printf "%.0f s", s }'
}

# ---- 1. scene copies and probes ----

# Sections 1 and 2 render; they end by writing DIR/run.env, which --tables-only reads back.
run_experiment() {
run_start=$(date +%s)
load_start=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null)
echo "paper: $mode run, film scale $scale, reference $ref_spp spp, curve points $points," \
    "$threads threads; scenes: $scenes"
echo "paper: results in $out (load average now $load_start on $(nproc) cores)"

for s in $scenes; do
    dir=$out/$s
    mkdir -p "$dir/r" "$dir/c" || die "cannot create $dir"
    rm -f "$dir"/r/* "$dir"/c/*
    # Assets are named relative to the scene file and must stay inside its folder, so the copy
    # gets its own copy of them (a symlink would resolve outside the folder and be refused).
    rm -rf "$dir/assets"
    [ -d "$SRC/scenes/assets" ] && cp -r "$SRC/scenes/assets" "$dir/assets"
    film_copy "$SRC/scenes/$s.json" "$dir/scene.json" "$scale" 0
    film_copy "$SRC/scenes/$s.json" "$dir/gold2.json" "$scale" 1
    film_copy "$SRC/scenes/$s.json" "$dir/ref.json" "$scale" 1000
    if [ -n "$max_depth" ]; then
        for f in scene gold2 ref; do depth_copy "$dir/$f.json" "$max_depth"; done
    fi
    set -- $(film_size "$dir/scene.json")
    echo $(($1 * $2)) >"$dir/pixels"
    echo "$1x$2" >"$dir/size"

    timed "$dir/prepass" "$XSWORKER" prepass "$dir/scene.json" -o "$dir/maps.exr" \
        --threads "$threads" --quiet
    render "$dir" "gold-$probe1" scene.json gold "$probe1"
    render "$dir" "gold-$probe2" scene.json gold "$probe2"
    compare "$dir" "gold-$probe2" "gold-$probe1" "probe"
done

# The cost model behind the estimate: a render of N spp takes a + b N seconds (a: start-up,
# scene and BVH; b: one sample per pixel), fitted to the two probes; a selective render spends
# about mean(XS) of gold's samples; a compare costs what the probe's did.
estimate_total=0
ref1024_total=0
echo
echo "paper: estimate from the probes (model a + b*spp per render):"
for s in $scenes; do
    dir=$out/$s
    t1=$(info_field "$dir/r/gold-$probe1.info" 1)
    t2=$(info_field "$dir/r/gold-$probe2.info" 1)
    pre=$(cut -d' ' -f1 "$dir/prepass.time")
    cmp_s=$(cut -d' ' -f1 "$dir/c/probe.time")
    fxs=$(mapstat "$dir/maps.exr" xs.XS 3)
    ref_cached=0
    if [ "$fresh" = 0 ] && [ -f "$dir/ref-$ref_spp.info" ] && cmp -s "$dir/ref.json" "$dir/ref-$ref_spp.json"; then
        ref_cached=1
    fi
    est_out=$(awk -v t1="$t1" -v t2="$t2" -v n1="$probe1" -v n2="$probe2" -v pre="$pre" \
        -v c="$cmp_s" -v f="${fxs:-0.6}" -v R="$ref_spp" -v cached="$ref_cached" -v pts="$points" \
        -v T="$table_spp" -v name="$s" '
        function cost(n) { return a + b * n }
        function sel(n,    m) { m = f * n + 0.5; return pre + cost(m < 1 ? 1 : m) }
        BEGIN {
            b = (t2 - t1) / (n2 - n1); if (b < 1e-3) b = 1e-3
            a = t1 - b * n1; if (a < 0) a = 0
            e = cached ? 0 : cost(R)
            np = split(pts, p, " "); has_t = 0
            for (i = 1; i <= np; i++) {
                if (p[i] != n1 && p[i] != n2) e += cost(p[i])
                e += 2 * sel(p[i])
                if (p[i] == T) has_t = 1
            }
            e += 2 * sel(T) + cost(T) + pre # x, s, gold2 and the prepass that writes the PNGs
            if (!has_t) e += cost(T) + 2 * sel(T)
            e += (3 * np + 11) * c
            printf "  %-8s a %.2f s + b %.3f s/spp; prepass %.2f s; compare %.2f s; mean XS %.2f; reference %s; all %.0f s\n",
                name, a, b, pre, c, f, cached ? "cached" : sprintf("%.0f s", cost(R)), e
            printf "%.0f %.0f\n", e, cost(1024)
        }')
    echo "$est_out" | sed '$d'
    read -r est ref1024 <<<"$(echo "$est_out" | tail -n 1)"
    estimate_total=$((estimate_total + est))
    ref1024_total=$((ref1024_total + ref1024))
    echo "$s $ref1024" >>"$out/ref1024.tmp"
done
echo "paper: expected duration of the rest of the run: about $(fmt_time "$estimate_total")" \
    "(the probes took $(fmt_time $(($(date +%s) - run_start))))"
echo "paper: a 1024-spp reference (the issue's suggestion) would cost about" \
    "$(fmt_time "$ref1024_total") for these scenes at this scale on $threads threads"
mv "$out/ref1024.tmp" "$out/ref1024.txt"
[ "$estimate_only" = 1 ] && exit 0

# ---- 2. per scene: reference, curves, table renders, compares ----

printf 'scene,mode,max_spp,wall_s,cpu_s,prepass_s,render_loop_s,samples,mean_spp,speedup\n' >"$out/timing.csv"
printf 'scene,mode,against,%s\n' "$METRIC_COLS" >"$out/metrics.csv"
printf 'scene,method,max_spp,wall_s,cpu_s,samples,mean_spp,%s\n' "$METRIC_COLS" >"$out/curves.csv"
printf 'scene,width,height,pixels,mean_x,mean_s,mean_xs,min_xs,prepass_s,prepass_cpu_s\n' >"$out/maps.csv"

for s in $scenes; do
    dir=$out/$s
    echo
    echo "paper: $s ($(cat "$dir/size"))"
    if [ "$fresh" = 0 ] && [ -f "$dir/ref-$ref_spp.info" ] && cmp -s "$dir/ref.json" "$dir/ref-$ref_spp.json"; then
        echo "  $s reference: cached $ref_spp-spp render of the same scene copy, from an earlier run" \
            "(--fresh renders it again)"
    else
        rm -f "$dir/ref-$ref_spp".*
        render "$dir" "ref-$ref_spp" ref.json gold "$ref_spp" --png "$dir/ref.png"
        for x in exr info log time; do mv "$dir/r/ref-$ref_spp.$x" "$dir/ref-$ref_spp.$x"; done
        cp "$dir/ref.json" "$dir/ref-$ref_spp.json"
    fi
    ln -sf "../ref-$ref_spp.exr" "$dir/r/ref.exr"
    cp "$dir/ref-$ref_spp.info" "$dir/r/ref.info"

    "$XSWORKER" prepass "$dir/scene.json" -o "$dir/maps-png.exr" --threads "$threads" \
        --png-dir "$dir/maps" --quiet || die "prepass --png-dir failed for $s"
    rm -f "$dir/maps-png.exr"

    for n in $points; do
        png=()
        [ "$n" = "$table_spp" ] && png=(--png "$dir/gold.png")
        render "$dir" "gold-$n" scene.json gold "$n" "${png[@]}"
        for m in xs xs-adaptive; do
            png=()
            [ "$n" = "$table_spp" ] && png=(--png "$dir/$m.png")
            render "$dir" "$m-$n" scene.json "$m" "$n" "${png[@]}"
        done
    done
    T=$table_spp
    render "$dir" "gold-$T" scene.json gold "$T" --png "$dir/gold.png"
    render "$dir" "gold2-$T" gold2.json gold "$T" --png "$dir/gold2.png"
    for m in xs x s xs-adaptive; do
        render "$dir" "$m-$T" scene.json "$m" "$T" --png "$dir/$m.png"
    done

    for n in $points; do
        for m in gold xs xs-adaptive; do
            compare "$dir" ref "$m-$n" "$m-$n-ref"
            set -- $(cat "$dir/r/$m-$n.info")
            printf '%s,%s,%s,%s,%s,%s,%s,%s\n' "$s" "$m" "$n" "$1" "$2" "$4" "$5" \
                "$(metrics "$dir/c/$m-$n-ref.json")" >>"$out/curves.csv"
        done
    done
    for m in gold gold2 xs x s xs-adaptive; do
        extra=()
        [ "$m" = xs ] && extra=(--map "$dir/xs-flip-ref.png" --vdp-map "$dir/xs-vdp-ref.png")
        compare "$dir" ref "$m-$T" "$m-$T-ref" "${extra[@]}"
        printf '%s,%s,reference,%s\n' "$s" "$m" "$(metrics "$dir/c/$m-$T-ref.json")" >>"$out/metrics.csv"
        [ "$m" = gold ] && continue
        [ "$m" = xs ] && extra=(--map "$dir/xs-flip-gold.png" --vdp-map "$dir/xs-vdp-gold.png")
        compare "$dir" "gold-$T" "$m-$T" "$m-$T-gold" "${extra[@]}"
        printf '%s,%s,gold,%s\n' "$s" "$m" "$(metrics "$dir/c/$m-$T-gold.json")" >>"$out/metrics.csv"
    done

    gold_wall=$(info_field "$dir/r/gold-$T.info" 1)
    for m in ref gold gold2 xs x s xs-adaptive; do
        tag=$m-$T
        spp=$T
        [ "$m" = ref ] && tag=ref spp=$ref_spp
        set -- $(cat "$dir/r/$tag.info")
        printf '%s,%s,%s,%s,%s,%s,%s,%s,%s,%s\n' "$s" "$m" "$spp" "$1" "$2" "$6" "$3" "$4" "$5" \
            "$(awk -v g="$gold_wall" -v w="$1" 'BEGIN { printf "%.3f", g / w }')" >>"$out/timing.csv"
    done
    read -r pw pu ps <"$dir/prepass.time"
    read -r W H < <(film_size "$dir/scene.json")
    printf '%s,%s,%s,%s,%s,%s,%s,%s,%s,%s\n' "$s" "$W" "$H" "$(cat "$dir/pixels")" \
        "$(mapstat "$dir/maps.exr" xs.X 3)" "$(mapstat "$dir/maps.exr" xs.S 3)" \
        "$(mapstat "$dir/maps.exr" xs.XS 3)" "$(mapstat "$dir/maps.exr" xs.XS 4)" "$pw" \
        "$(awk -v u="$pu" -v s="$ps" 'BEGIN { printf "%.3f", u + s }')" >>"$out/maps.csv"
done

total_s=$(($(date +%s) - run_start))
load_end=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null)
rev=$(git -C "$SRC" rev-parse --short HEAD 2>/dev/null || echo unknown)
for v in mode scale ref_spp points scenes threads table_spp xs_args max_depth load_start load_end total_s rev; do
    printf '%s=%q\n' "$v" "${!v}"
done >"$out/run.env"
}

if [ "$tables_only" = 1 ]; then
    [ -f "$out/run.env" ] || die "--tables-only: no finished run in $out (run.env is missing)"
    # shellcheck disable=SC1091 # written by run_experiment above
    . "$out/run.env"
    : "${rev:=unknown}"
else
    run_experiment
fi

# ---- 3. equal-time comparison against the uniform curve ----

# For each selective curve point (cost t, error e), the uniform curve's error at the same cost,
# interpolated between its two neighbouring points linearly in log cost and log error (a straight
# segment on the log-log plot, which is what the plot draws). Points outside the uniform curve's
# range are not compared. ratio = e / e_uniform; below 1 the selective method wins.
# The cost is the wall clock (the paper's measure and the targets'), CPU seconds (which other
# work on the machine disturbs less), or the mean samples per pixel (no overhead at all: what
# the allocation of samples alone does). The error is mean LDR-ꟻLIP (the targets') or relMSE
# (what xs-adaptive's variance rule aims at).
equal_cost() {
    awk -F, -v clock="$1" -v metric="$2" '
    NR == 1 { for (i = 1; i <= NF; i++) c[$i] = i
              col = (clock == "wall" ? "wall_s" : (clock == "cpu" ? "cpu_s" : "mean_spp")); next }
    { key = $1 SUBSEP $2; n[key]++; t[key, n[key]] = $(c[col]); e[key, n[key]] = $(c[metric])
      spp[key, n[key]] = $(c["max_spp"]); if (!($1 in seen)) { seen[$1] = 1; order[++ns] = $1 } }
    END {
        for (si = 1; si <= ns; si++) {
            s = order[si]; u = s SUBSEP "gold"; nu = n[u]
            # the uniform points sorted by cost (insertion sort; a handful of points)
            for (i = 1; i <= nu; i++) { ut[i] = t[u, i]; ue[i] = e[u, i] }
            for (i = 2; i <= nu; i++) for (j = i; j > 1 && ut[j - 1] > ut[j]; j--) {
                x = ut[j]; ut[j] = ut[j - 1]; ut[j - 1] = x; x = ue[j]; ue[j] = ue[j - 1]; ue[j - 1] = x }
            split("xs xs-adaptive", ms, " ")
            for (mi = 1; mi <= 2; mi++) {
                k = s SUBSEP ms[mi]
                for (i = 1; i <= n[k]; i++) {
                    tt = t[k, i]; ee = e[k, i]
                    if (tt < ut[1] || tt > ut[nu]) {
                        printf "%s,%s,%s,%s,%s,%s,%s,,,outside\n", s, ms[mi], metric, clock, spp[k, i], tt, ee
                        continue
                    }
                    for (j = 1; j < nu && ut[j + 1] < tt; j++) ;
                    if (j == nu || ut[j + 1] == ut[j]) eu = ue[j]
                    else {
                        w = (log(tt) - log(ut[j])) / (log(ut[j + 1]) - log(ut[j]))
                        eu = exp(log(ue[j]) + w * (log(ue[j + 1]) - log(ue[j])))
                    }
                    r = ee / eu
                    printf "%s,%s,%s,%s,%s,%s,%s,%.6g,%.4f,%s\n", s, ms[mi], metric, clock, spp[k, i], tt, ee,
                        eu, r, (r <= 1 ? "better" : "worse")
                }
            }
        }
    }' "$out/curves.csv"
}
{
    echo "scene,method,metric,cost,max_spp,cost_value,error,uniform_error,ratio,verdict"
    for metric in flip_ldr relmse; do
        for clock in wall cpu spp; do
            equal_cost "$clock" "$metric"
        done
    done
} >"$out/equal_time.csv"

# ---- 4. plots ----

if [ "$have_gnuplot" = 1 ]; then
    for s in $scenes; do
        dir=$out/$s
        awk -F, -v s="$s" -v d="$dir" 'NR > 1 && $1 == s { print $4, $12, $9, $3, $5 > (d "/curve-" $2 ".dat") }' "$out/curves.csv"
        for m in x s; do
            awk -F, -v s="$s" -v m="$m" '
                FILENAME ~ /timing\.csv$/ && $1 == s && $2 == m { w = $4; c = $5 }
                FILENAME ~ /metrics\.csv$/ && $1 == s && $2 == m && $3 == "reference" { f = $8; r = $5 }
                END { print w, f, r, 0, c }' "$out/timing.csv" "$out/metrics.csv" >"$dir/curve-$m.dat"
        done
        gnuplot <<EOF || echo "paper: gnuplot failed for $s (the CSV is still there)" >&2
set terminal pngcairo size 1200,900 font ",10" noenhanced
set output "$dir/curve.png"
set logscale xy
set grid
set key top right
set multiplot layout 2,2 title "$s ($(cat "$dir/size")): error against the $ref_spp-spp reference over time ($threads threads; selective modes include the prepass)"
do for [clk in "wall cpu"] {
    tc = (clk eq "wall") ? 1 : 5
    set xlabel (clk eq "wall") ? "seconds, wall clock" : "seconds, CPU (user + system)"
    set ylabel "mean LDR-FLIP"
    plot "$dir/curve-gold.dat" using (column(tc)):2 with linespoints pt 7 title "uniform (gold) $points spp", \
         "$dir/curve-xs.dat" using (column(tc)):2 with linespoints pt 5 title "xs, max $points", \
         "$dir/curve-xs-adaptive.dat" using (column(tc)):2 with linespoints pt 9 title "xs-adaptive, max $points", \
         "$dir/curve-x.dat" using (column(tc)):2 with points pt 4 ps 1.5 lc rgb "#b8860b" title "x, max $table_spp", \
         "$dir/curve-s.dat" using (column(tc)):2 with points pt 6 ps 1.5 lc rgb "#c03030" title "s, max $table_spp"
    set ylabel "relMSE"
    plot "$dir/curve-gold.dat" using (column(tc)):3 with linespoints pt 7 title "uniform (gold)", \
         "$dir/curve-xs.dat" using (column(tc)):3 with linespoints pt 5 title "xs", \
         "$dir/curve-xs-adaptive.dat" using (column(tc)):3 with linespoints pt 9 title "xs-adaptive", \
         "$dir/curve-x.dat" using (column(tc)):3 with points pt 4 ps 1.5 lc rgb "#b8860b" title "x", \
         "$dir/curve-s.dat" using (column(tc)):3 with points pt 6 ps 1.5 lc rgb "#c03030" title "s"
}
unset multiplot
EOF
        awk -F, -v s="$s" 'NR == 1 || $1 == s' "$out/curves.csv" >"$dir/curve.csv"
    done
else
    echo "paper: gnuplot not found (deploy/install-deps.sh installs gnuplot-nox); no plots" >&2
fi

# ---- 5. tables ----

{
    echo "# The paper's experiment: $mode run"
    echo
    echo "Film scale $scale, reference $ref_spp spp (seed offset 1000), gold and selective modes at" \
        "max $table_spp spp (selective options: ${xs_args:-none, i.e. XS(0.5, 0.5, +) as in the paper})${max_depth:+, integrator.max_depth of every scene set to $max_depth}, curve points $points, $threads threads; $(nproc) cores" \
        "($(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | cut -d: -f2- | sed 's/^ //')), load average" \
        "$load_start at the start and $load_end at the end; source $rev; the run took $(fmt_time "$total_s")." \
        "Films: $(awk -F, 'NR > 1 { printf "%s%s %sx%s", (NR > 2 ? ", " : ""), $1, $2, $3 }' "$out/maps.csv")."
    echo "Times are wall-clock seconds of whole processes (cpu: user + system of the child," \
        "getrusage); selective modes run their prepass and pilot in the same process and include" \
        "them. VDP is the percentage of pixels with detection probability" \
        "> 0.75; ꟻLIP is mean LDR-ꟻLIP; \"ꟻLIP px\" and \"sq px\" are the paper's table 2 percentages" \
        "of pixels in error (ꟻLIP > 0.1, squared error > 0.01; worker/metrics.h). gold2 is gold" \
        "with another seed."
    echo
    echo "## Summary: the issue's targets, per scene"
    echo
    echo "xs at max $table_spp spp against gold ($table_spp spp everywhere). Speedup by wall clock and by" \
        "CPU time (user + system of the process; less disturbed by other work on the machine)." \
        "Sample bound: gold's samples over xs's, the speedup if time were samples alone." \
        "Floor: ꟻLIP of gold2 (gold with another seed) against gold, how far two equally good" \
        "renders are apart; ref vs gold: ꟻLIP of the $ref_spp-spp reference against gold, what" \
        "a (nearly) converged image scores against gold. xs-adaptive against uniform at equal" \
        "cost: geometric mean of the ꟻLIP ratios over the curve points inside the uniform curve's" \
        "range (below 1: better) and the worst one."
    echo
    awk -F, '
        FILENAME ~ /timing\.csv$/ && FNR > 1 { if (!($1 in seen)) { seen[$1] = 1; so[++ns] = $1 }
            wall[$1, $2] = $4; cpu[$1, $2] = $5; smp[$1, $2] = $8 }
        FILENAME ~ /metrics\.csv$/ && FNR > 1 { f[$1, $2, $3] = $8 }
        FILENAME ~ /equal_time\.csv$/ && FNR > 1 && $2 == "xs-adaptive" && $3 == "flip_ldr" && $10 != "outside" {
            k = $1 SUBSEP $4; n[k]++; lr[k] += log($9); if ($9 > wr[k]) wr[k] = $9; if ($9 <= 1) win[k]++ }
        function eq(s, c,    k) { k = s SUBSEP c
            return n[k] ? sprintf("%.3f (worst %.3f, %d/%d better)", exp(lr[k] / n[k]), wr[k], win[k], n[k]) : "-" }
        END {
            print "| scene | speedup wall | speedup cpu | sample bound | ꟻLIP xs vs gold | floor: gold2 vs gold | ref vs gold | ꟻLIP xs vs ref | xs-adaptive/uniform, equal cpu | equal wall | equal spp |"
            print "|---|---:|---:|---:|---:|---:|---:|---:|---|---|---|"
            for (i = 1; i <= ns; i++) {
                s = so[i]
                printf "| %s | %.2fx | %.2fx | %.2fx | %.4f | %.4f | %.4f | %.4f | %s | %s | %s |\n", s,
                    wall[s, "gold"] / wall[s, "xs"], cpu[s, "gold"] / cpu[s, "xs"], smp[s, "gold"] / smp[s, "xs"],
                    f[s, "xs", "gold"], f[s, "gold2", "gold"], f[s, "gold", "reference"], f[s, "xs", "reference"],
                    eq(s, "cpu"), eq(s, "wall"), eq(s, "spp")
            }
        }' "$out/timing.csv" "$out/metrics.csv" "$out/equal_time.csv"
    echo
    echo "## Figure 5: time and speedup over gold"
    echo
    awk -F, 'NR == 1 { next }
        $2 == "gold" { gc[$1] = $5 }
        { if (!h++) { print "| scene | mode | max spp | mean spp | time s | cpu s | of it prepass (+ pilot) s | render loop s | speedup | cpu speedup |"
                      print "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|" }
          row[++n] = $0 }
        END {
            for (i = 1; i <= n; i++) {
                split(row[i], f, ",")
                sp = (f[2] == "gold" ? "1" : (f[2] == "ref" ? "-" : sprintf("%.2fx", f[10])))
                cs = (f[2] == "gold" ? "1" : (f[2] == "ref" ? "-" : sprintf("%.2fx", gc[f[1]] / f[5])))
                printf "| %s | %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %s | %s |\n", f[1], f[2], f[3], f[9],
                    f[4], f[5], f[6], f[7], sp, cs
            }
        }' "$out/timing.csv"
    echo
    awk -F, -v R="$ref_spp" 'NR > 1 && $2 == "ref" { t += $4; line = line sprintf("%s%s %.0f s", (line == "" ? "" : ", "), $1, $4) }
        END { printf "Reference budget: %s spp (%s; %.1f min in all). The issue suggests 1024 spp: scaling these" \
                  " measured times by 1024/%s, that would take %.1f min here.\n", R, line, t / 60, R, t * 1024 / R / 60 }' \
        "$out/timing.csv"
    for against in gold reference; do
        echo
        if [ "$against" = gold ]; then
            echo "## Tables 1 and 2: against gold ($table_spp spp)"
        else
            echo "## Tables 1 and 2: against the $ref_spp-spp reference"
        fi
        echo
        awk -F, -v a="$against" 'NR == 1 || $3 != a { next }
            { if (!h++) { print "| scene | mode | MSE | relMSE | VDP % | ꟻLIP | ꟻLIP px % | sq px % | SSIM |"
                          print "|---|---|---:|---:|---:|---:|---:|---:|---:|" }
              printf "| %s | %s | %.3g | %.3g | %.2f | %.4f | %.2f | %.2f | %.4f |\n", $1, $2, $4, $5,
                  100 * $13, $8, 100 * $10, 100 * $11, $7 }' "$out/metrics.csv"
    done
    echo
    echo "## Where the time goes (xs at max $table_spp)"
    echo
    echo "The sample bound is gold's samples over xs's: the speedup xs would reach if time were" \
        "proportional to samples and the prepass free. spp floor is ceil(min XS * $table_spp)," \
        "what the darkest, least salient pixel still gets."
    echo
    awk -F, -v T="$table_spp" '
        FILENAME ~ /timing\.csv$/ && FNR > 1 { w[$1, $2] = $4; pre[$1, $2] = $6; loop[$1, $2] = $7; smp[$1, $2] = $8; sp[$1, $2] = $10 }
        FILENAME ~ /maps\.csv$/ && FNR > 1 { order[++n] = $1; mx[$1] = $5; ms[$1] = $6; mxs[$1] = $7; mn[$1] = $8 }
        END {
            print "| scene | mean X | mean S | mean XS | min XS | spp floor | sample bound | render-loop speedup | prepass share of xs time | speedup |"
            print "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
            for (i = 1; i <= n; i++) {
                s = order[i]
                fl = ""
                if (mn[s] != "") { v = mn[s] * T; fl = int(v); if (fl < v) fl++; if (fl < 1) fl = 1 }
                printf "| %s | %s | %s | %s | %s | %s | %.2fx | %.2fx | %.0f%% | %.2fx |\n", s,
                    (mx[s] == "" ? "-" : sprintf("%.3f", mx[s])), (ms[s] == "" ? "-" : sprintf("%.3f", ms[s])),
                    (mxs[s] == "" ? "-" : sprintf("%.3f", mxs[s])), (mn[s] == "" ? "-" : sprintf("%.3f", mn[s])),
                    (fl == "" ? "-" : fl), smp[s, "gold"] / smp[s, "xs"], loop[s, "gold"] / loop[s, "xs"],
                    100 * pre[s, "xs"] / w[s, "xs"], sp[s, "xs"]
            }
        }' "$out/timing.csv" "$out/maps.csv"
    echo
    echo "## Run time against error (ꟻLIP against the reference; plots in SCENE/curve.png)"
    echo
    awk -F, 'NR == 1 { next }
        { k = $1 SUBSEP $2; if (!($1 in seen)) { seen[$1] = 1; so[++ns] = $1 }
          if (!($3 in pseen)) { pseen[$3] = 1; po[++np] = $3 }
          t[k, $3] = $4; f[k, $3] = $12; r[k, $3] = $9 }
        END {
            printf "| scene | method |"; for (j = 1; j <= np; j++) printf " %s |", po[j]; print ""
            printf "|---|---|"; for (j = 1; j <= np; j++) printf "---:|"; print ""
            split("gold xs xs-adaptive", ms, " ")
            for (i = 1; i <= ns; i++) for (m = 1; m <= 3; m++) {
                k = so[i] SUBSEP ms[m]
                printf "| %s | %s |", so[i], (ms[m] == "gold" ? "uniform" : ms[m])
                for (j = 1; j <= np; j++) printf " %.2f s / %.4f |", t[k, po[j]], f[k, po[j]]
                print ""
            }
        }' "$out/curves.csv"
    echo
    echo "Each cell is wall time / ꟻLIP at that (max) spp. At max 1 every pixel of xs and" \
        "xs-adaptive gets its one sample, and at max 2 xs-adaptive's pilot (2 spp) is the whole" \
        "budget: those points are the uniform image plus the prepass."
    echo
    echo "Equal cost: each selective point against the uniform curve interpolated in log cost at the" \
        "same wall time, CPU time and mean spp (ratio = error / uniform error; < 1: the selective" \
        "method has less error; \"out\": outside the uniform curve's range)."
    echo
    awk -F, 'NR == 1 || $3 != "flip_ldr" { next }
        { k = $1 SUBSEP $2 SUBSEP $5; if (!(k in seen)) { seen[k] = 1; key[++n] = k; sc[n] = $1; me[n] = $2; sp[n] = $5; er[n] = $7 }
          t[k, $4] = $6; r[k, $4] = ($10 == "outside" ? "out" : sprintf("%.3f", $9)) }
        END {
            print "| scene | method | max spp | ꟻLIP | wall s | ratio | cpu s | ratio | mean spp | ratio |"
            print "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"
            for (i = 1; i <= n; i++) {
                k = key[i]
                printf "| %s | %s | %s | %.4f | %.2f | %s | %.2f | %s | %.2f | %s |\n", sc[i], me[i], sp[i], er[i],
                    t[k, "wall"], r[k, "wall"], t[k, "cpu"], r[k, "cpu"], t[k, "spp"], r[k, "spp"]
            }
        }' "$out/equal_time.csv"
    echo
    echo "Summary over the curve points: how many points have less error than uniform at the same" \
        "cost, and the geometric mean of the ratios."
    echo
    awk -F, 'NR == 1 || $10 == "outside" { next }
        { k = $1 SUBSEP $2; if (!(k in seen)) { seen[k] = 1; key[++n] = k; sc[n] = $1; me[n] = $2 }
          q = k SUBSEP $3 SUBSEP $4; cnt[q]++; if ($10 == "better") win[q]++; lr[q] += log($9) }
        END {
            print "| scene | method | ꟻLIP, wall | ꟻLIP, cpu | ꟻLIP, spp | relMSE, wall | relMSE, cpu | relMSE, spp |"
            print "|---|---|---:|---:|---:|---:|---:|---:|"
            split("flip_ldr wall flip_ldr cpu flip_ldr spp relmse wall relmse cpu relmse spp", col, " ")
            for (i = 1; i <= n; i++) {
                printf "| %s | %s |", sc[i], me[i]
                for (j = 1; j <= 12; j += 2) {
                    q = key[i] SUBSEP col[j] SUBSEP col[j + 1]
                    if (cnt[q]) printf " %d/%d, %.3f |", win[q], cnt[q], exp(lr[q] / cnt[q]); else printf " - |"
                }
                print ""
            }
        }' "$out/equal_time.csv"
    echo
    echo "## Targets"
    echo
    awk -F, -v T="$table_spp" '
        FILENAME ~ /timing\.csv$/ && FNR > 1 { sp[$1, $2] = $10; cpu[$1, $2] = $5
            if (!($1 in seen)) { seen[$1] = 1; so[++ns] = $1 } }
        FILENAME ~ /metrics\.csv$/ && FNR > 1 && $3 == "gold" { fg[$1, $2] = $8 }
        FILENAME ~ /equal_time\.csv$/ && FNR > 1 && $2 == "xs-adaptive" && $3 == "flip_ldr" {
            k = $1 SUBSEP $4
            if ($10 == "outside") { outside[k]++; next }
            cmpd[k]++; if ($10 == "worse") { worse[k]++; if ($9 > wr[k]) wr[k] = $9 }
            if (best[k] == "" || $9 < best[k]) best[k] = $9 }
        END {
            all1 = 1; all2w = 1; all2c = 1
            print "1. Speedup >= 10x over gold with mean ꟻLIP against gold < 0.05 (XS-map, max " T " spp; the paper: 5.2-10.3x):"
            for (i = 1; i <= ns; i++) {
                s = so[i]; ok = (sp[s, "xs"] >= 10 && fg[s, "xs"] < 0.05); all1 = (all1 && ok)
                v1 = (ok ? "MET" : "NOT MET"); v2 = (sp[s, "xs"] >= 10 ? "met" : "short")
                v3 = (fg[s, "xs"] < 0.05 ? "met" : "over")
                printf "   - %s: %.2fx (cpu %.2fx), ꟻLIP %.4f: %s (speedup %s, ꟻLIP %s); gold2 against gold: ꟻLIP %.4f\n", s,
                    sp[s, "xs"], cpu[s, "gold"] / cpu[s, "xs"], fg[s, "xs"], v1, v2, v3, fg[s, "gold2"]
            }
            print "   Overall: " (all1 ? "MET" : "NOT MET")
            print "2. xs-adaptive at least as good as uniform at equal time on every ꟻLIP curve:"
            for (i = 1; i <= ns; i++) {
                s = so[i]; line = "   - " s ":"
                for (ci = 1; ci <= 2; ci++) {
                    clock = (ci == 1 ? "wall" : "cpu"); k = s SUBSEP clock
                    ok = (cmpd[k] > 0 && worse[k] == 0)
                    if (clock == "wall") all2w = (all2w && ok); else all2c = (all2c && ok)
                    v1 = (ok ? "MET" : (cmpd[k] > 0 ? "NOT MET" : "NOT MET (no point inside the uniform time range)"))
                    v2 = (outside[k] ? sprintf(", %d outside the uniform range", outside[k]) : "")
                    v3 = (worse[k] ? sprintf(", worst %.3f", wr[k]) : "")
                    line = line sprintf(" %s %s (%d of %d points worse%s; best ratio %.3f%s)%s", clock, v1,
                        worse[k], cmpd[k], v2, best[k], v3, (ci == 1 ? ";" : ""))
                }
                print line
            }
            print "   Overall: wall clock " (all2w ? "MET" : "NOT MET") ", cpu time " (all2c ? "MET" : "NOT MET") \
                "; the summary above also compares at equal samples, without any overhead"
        }' "$out/timing.csv" "$out/metrics.csv" "$out/equal_time.csv"
    echo
    echo "## Files"
    echo
    echo "timing.csv, metrics.csv, curves.csv, equal_time.csv, maps.csv here; per scene: curve.png and" \
        "curve.csv, maps/*.png (prepass maps: x, s, xs, i, c, o, depth, cost, snapshot, estimate)," \
        "previews ref.png gold.png gold2.png xs.png x.png s.png xs-adaptive.png, ꟻLIP and VDP maps" \
        "of xs against gold and the reference (xs-flip-*.png, xs-vdp-*.png); ref1024.txt: the" \
        "estimated seconds of a 1024-spp reference per scene; run.env: this run's options."
} >"$out/results.md"

echo
cat "$out/results.md"
echo
echo "paper: results in $out/results.md; the plots are $out/*/curve.png"
