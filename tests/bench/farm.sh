#!/usr/bin/env bash
# The farm's benchmarks (issue 4, "Benchmarks"), against a real xsd started here with a private
# state folder and socket, its workers and loopback TCP:
#
#  1. Parallel efficiency: one job (balls_a, 384x288 by a film override, xs mode, 16 spp) timed
#     from submit to done with `xsd --workers 1` and `--workers 2`, a fresh daemon and state
#     for each run (so each pays its own prepass); efficiency = T1 / (2 x T2), on the best of
#     --reps runs per W. The rendering phase alone (the job's timings.rendering) is shown too,
#     and, as the yardstick of what the machine gives two threads at that moment, the same
#     frame by `xsworker render --maps --threads 1` and `--threads 2` without the farm.
#  2. Balanced against equal-area tiles on every scene of scenes/ (256x192, xs, 16 spp): xsd
#     has no switch for the equal-area tiler, so bench_tiles (bench_tiles.c) simulates it from
#     the maps `xsworker prepass` makes: both tilings of the daemon's cost map for K = 4 x W,
#     W = 2, 3, 4 and 8 (--tile-workers), each tile rendered by `xsworker render --tile
#     --threads 1` for its real cost (least CPU time of --tile-reps processes, less that of a
#     1-pixel render; CPU time because a shared machine's clock also counts waiting for a
#     core), then greedy largest-first dispatch to W workers simulated: makespan against the
#     ideal total/W and against equal-area tiles. Before and after in the same run: the maps
#     of the base xsworker (--base, or built from --base-commit, the commit before the
#     measured cost model) are tiled and judged beside the current ones on the same rendered
#     tiles: each tile's predicted/actual CPU time relative to the pooled ratio, min and max.
#  3. The API under load while a job renders (xsd --workers 2 on 127.0.0.1 with a token):
#     submit latency (POST /v1/jobs until its 201, curl's time_total, 50 submits) and
#     `wrk -t 2 -c 16 -d 5s` against GET /v1/jobs/{id} (requests per second, p50/p99).
#  4. Daemon memory: VmRSS of xsd idle, with one job rendering (--workers 1), and after 1000
#     more jobs were submitted and sit queued behind it (and how long the 1000 submits took).
#
# Every daemon is stopped with SIGTERM (SIGKILL after 15 s, then its workers by pid) and its
# state removed. All traffic goes to 127.0.0.1 or a Unix socket. The machine's load average is
# printed first: the figures are wall clock and move with whatever else runs. The last line
# of output is one JSON object with every figure. Exit 0, 1 when a step fails, 2 on bad usage.
#
#   farm.sh [--scale F] [--reps N] [--tile-reps N] [--jobs N] [--wrk-seconds S]
#           [--parts 1,2,3,4] [--scenes "road balls_a ..."] [--tile-workers 2,3,4,8]
#           [--base XSWORKER | --base-commit C] [--keep]
#
# Run it through meson: `ninja -C build bench-farm`, or
# `meson test -C build --benchmark --suite bench -v farm`.
set -uo pipefail

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
BUILD=${XS_BUILD_ROOT:-$SRC/build}
XSD=${XSD:-$BUILD/daemon/xsd}
XSWORKER=${XSWORKER:-$BUILD/worker/xsworker}
BENCH_TILES=${BENCH_TILES:-$BUILD/tests/bench/bench_tiles}
JSONTOOL=${JSONTOOL:-$BUILD/tests/integration/jsontool}

scale=1
reps=3
tile_reps=3
n_jobs=1000
wrk_seconds=5
parts=1,2,3,4
keep=0
tile_scenes=
tile_workers=2,3,4,8
base=
base_commit=91e1b6a # the last commit before issue 17's measured cost model

usage() {
    cat <<'EOF'
usage: farm.sh [--scale F] [--reps N] [--tile-reps N] [--jobs N] [--wrk-seconds S]
               [--parts 1,2,3,4] [--scenes "road balls_a ..."] [--tile-workers 2,3,4,8]
               [--base XSWORKER | --base-commit C] [--keep]

  --scale F        multiply the films' width and height in parts 1 and 2 by F (1)
  --reps N         runs per worker count in part 1; the best counts (3)
  --tile-reps N    renders of each tile in part 2; the best counts (3)
  --jobs N         queued jobs in part 4 (1000)
  --wrk-seconds S  duration of the wrk run in part 3 (5)
  --parts L        which parts to run (1,2,3,4)
  --scenes "A B"   part 2's scenes (every scenes/*.json)
  --tile-workers L part 2's worker counts W, K = 4 x W (2,3,4,8)
  --base X         part 2's before: this xsworker's maps (default: built from --base-commit
                   into BUILD/bench-farm/base-src, once)
  --base-commit C  the commit to build it from (91e1b6a)
  --keep           keep the temporary folder (daemon logs, maps) and print its path

Environment: XSD, XSWORKER, BENCH_TILES, JSONTOOL, XS_SOURCE_ROOT, XS_BUILD_ROOT (meson sets
them); wrk and curl on PATH.
EOF
}

while [ $# -gt 0 ]; do
    case $1 in
    --scale) scale=${2:-}; shift 2 ;;
    --reps) reps=${2:-}; shift 2 ;;
    --tile-reps) tile_reps=${2:-}; shift 2 ;;
    --jobs) n_jobs=${2:-}; shift 2 ;;
    --wrk-seconds) wrk_seconds=${2:-}; shift 2 ;;
    --parts) parts=${2:-}; shift 2 ;;
    --scenes) tile_scenes=${2:-}; shift 2 ;;
    --tile-workers) tile_workers=${2:-}; shift 2 ;;
    --base) base=${2:-}; shift 2 ;;
    --base-commit) base_commit=${2:-}; shift 2 ;;
    --keep) keep=1; shift ;;
    -h | --help) usage; exit 0 ;;
    *) usage >&2; exit 2 ;;
    esac
done
case $scale in '' | *[!0-9.]* | *.*.*) echo "farm.sh: --scale: a positive number" >&2; exit 2 ;; esac
for v in "$reps" "$tile_reps" "$n_jobs" "$wrk_seconds"; do
    case $v in '' | *[!0-9]* | 0) echo "farm.sh: counts and seconds are positive integers" >&2; exit 2 ;; esac
done

die() {
    echo "farm.sh: $*" >&2
    exit 1
}

for tool in "$XSD" "$XSWORKER" "$JSONTOOL"; do
    [ -x "$tool" ] || die "$tool is not built (ninja -C $BUILD)"
done
command -v curl >/dev/null || die "curl is missing (deploy/install-deps.sh)"
has_part() { case ",$parts," in *",$1,"*) return 0 ;; *) return 1 ;; esac; }
if has_part 3; then
    command -v wrk >/dev/null || die "wrk is missing (deploy/install-deps.sh installs it)"
fi
if has_part 1 || has_part 2; then
    command -v python3 >/dev/null || die "python3 is missing (deploy/install-deps.sh)"
fi
if has_part 2; then
    [ -x "$BENCH_TILES" ] || die "$BENCH_TILES is not built"
fi

WORK=$(mktemp -d "${TMPDIR:-/tmp}/xsfarm-bench.XXXXXX") || die "cannot make a temporary folder"
XSD_PID=
XSD_KIDS=
SOCK=
cleanup() {
    [ -n "$XSD_PID" ] && stop_xsd
    if [ "$keep" = 1 ]; then
        echo "farm.sh: kept $WORK" >&2
    else
        rm -rf "$WORK"
    fi
}
trap cleanup EXIT
trap 'exit 1' INT TERM

# Film sizes: multiples of 8 (the tiler's minimum), scaled.
scaled() { awk -v v="$1" -v s="$scale" 'BEGIN { n = int(v * s / 8 + 0.5) * 8; print (n < 8 ? 8 : n) }'; }
p1_w=$(scaled 384) p1_h=$(scaled 288)
p2_w=$(scaled 256) p2_h=$(scaled 192)

now() { printf '%s' "$EPOCHREALTIME"; }
calc() { awk "BEGIN { printf \"%.4f\", $1 }"; }
jget() { "$JSONTOOL" get "$1" 2>/dev/null; }
r3() { awk -v v="$1" 'BEGIN { printf "%.3f", v }'; }

# film_copy SCENE W H OUT: the scene with its film's width and height replaced.
film_copy() {
    python3 - "$@" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
doc.setdefault("film", {}).update(width=int(sys.argv[2]), height=int(sys.argv[3]))
json.dump(doc, open(sys.argv[4], "w"))
PY
}

# start_xsd NAME FLAGS...: a daemon with its own state folder and socket under $WORK/NAME;
# waits until /v1/health answers over the socket.
start_xsd() {
    local name=$1 i
    shift
    mkdir -p "$WORK/$name"
    SOCK="$WORK/$name/xsd.sock"
    XSD_LOG="$WORK/$name/xsd.log"
    "$XSD" --socket "$SOCK" --state "$WORK/$name/state" --scene-root "$SRC/scenes" \
        --worker "$XSWORKER" --quiet "$@" >"$XSD_LOG" 2>&1 &
    XSD_PID=$!
    for i in $(seq 300); do
        curl -s --max-time 2 --unix-socket "$SOCK" -o /dev/null http://xsd/v1/health && return 0
        kill -0 "$XSD_PID" 2>/dev/null || break
        sleep 0.05
    done
    kill -KILL "$XSD_PID" 2>/dev/null
    wait "$XSD_PID" 2>/dev/null
    XSD_PID=
    echo "farm.sh: xsd $* did not start: $(tail -3 "$XSD_LOG")" >&2
    return 1
}

# stop_xsd: SIGTERM (xsd halts its jobs and exits), SIGKILL after 15 s, then any worker the
# daemon had started that is still alive, by its pid.
stop_xsd() {
    local i k
    XSD_KIDS="$XSD_KIDS $(ps -o pid= --ppid "$XSD_PID" 2>/dev/null | tr '\n' ' ')"
    kill -TERM "$XSD_PID" 2>/dev/null
    for i in $(seq 150); do
        kill -0 "$XSD_PID" 2>/dev/null || break
        sleep 0.1
    done
    kill -KILL "$XSD_PID" 2>/dev/null
    wait "$XSD_PID" 2>/dev/null
    for k in $XSD_KIDS; do
        if [ -r "/proc/$k/cmdline" ] && tr '\0' ' ' <"/proc/$k/cmdline" | grep -q xsworker; then
            kill -KILL "$k" 2>/dev/null
        fi
    done
    XSD_PID=
    XSD_KIDS=
}

# api METHOD PATH [CURL ARGS...] over the current socket: body on stdout.
api() {
    local method=$1 path=$2
    shift 2
    curl -s --max-time 60 --unix-socket "$SOCK" -X "$method" "$@" "http://xsd$path"
}

post_job() { api POST /v1/jobs -H 'Content-Type: application/json' --data-binary "$1" | jget id; }

job_field() { api GET "/v1/jobs/$1" | jget "$2"; }

# wait_rendering ID: until the job renders (its prepass and tiling done), 120 s at most.
wait_rendering() {
    local i s
    for i in $(seq 1200); do
        s=$(job_field "$1" state)
        case $s in
        rendering) return 0 ;;
        done | failed | cancelled) echo "farm.sh: job $1 ended $s before the measurement" >&2; return 1 ;;
        esac
        sleep 0.1
    done
    echo "farm.sh: job $1 still $s after 120 s" >&2
    return 1
}

rss_kb() { awk '$1 == "VmRSS:" { print $2 }' "/proc/$1/status"; }
hwm_kb() { awk '$1 == "VmHWM:" { print $2 }' "/proc/$1/status"; }

# The machine.
load=$(cut -d' ' -f1-3 /proc/loadavg)
cores=$(nproc)
echo "farm benchmark: $cores cores, load average $load (wall-clock figures move with other load)"
echo "  xsd $XSD, scale $scale"
bench_t0=$(now)
json_parallel=null json_tiles=null json_api=null json_memory=null

# ---------------------------------------------------------------------------------------------
# 1. Parallel efficiency.
if has_part 1; then
    echo
    echo "1. parallel efficiency: balls_a ${p1_w}x${p1_h}, xs, 16 spp, submit to done (best of $reps)"
    body="{\"name\":\"bench-parallel\",\"scene_path\":\"balls_a.json\",\"film\":{\"width\":$p1_w,\"height\":$p1_h},\"render\":{\"mode\":\"xs\",\"max_spp\":16}}"
    declare -A best_wall best_render
    runs_json=
    for rep in $(seq "$reps"); do
        for w in 1 2; do
            start_xsd "p1-w$w-r$rep" --workers "$w" || exit 1
            t0=$(now)
            id=$(post_job "$body")
            [ -n "$id" ] || die "part 1: the submit failed: $(tail -3 "$XSD_LOG")"
            # The events stream ends after the job's final state.
            api GET "/v1/jobs/$id/events" --max-time 600 -o /dev/null
            t1=$(now)
            job=$(api GET "/v1/jobs/$id")
            stop_xsd
            state=$(printf '%s' "$job" | jget state)
            [ "$state" = done ] || die "part 1: job ended $state: $(printf '%s' "$job" | jget error)"
            wall=$(calc "$t1 - $t0")
            tp=$(r3 "$(printf '%s' "$job" | jget timings.prepass)")
            tr=$(r3 "$(printf '%s' "$job" | jget timings.rendering)")
            ts=$(r3 "$(printf '%s' "$job" | jget timings.stitching)")
            ntiles=$(printf '%s' "$job" | jget tiles.total)
            printf '   W = %d run %d: %7.3f s wall (prepass %s s, rendering %s s, stitching %s s; %s tiles)\n' \
                "$w" "$rep" "$wall" "$tp" "$tr" "$ts" "$ntiles"
            runs_json="$runs_json${runs_json:+,}{\"workers\":$w,\"run\":$rep,\"wall_s\":$wall,\"prepass_s\":$tp,\"rendering_s\":$tr,\"stitching_s\":$ts,\"tiles\":$ntiles}"
            if [ -z "${best_wall[$w]:-}" ] || awk "BEGIN { exit !($wall < ${best_wall[$w]}) }"; then
                best_wall[$w]=$wall
            fi
            if [ -z "${best_render[$w]:-}" ] || awk "BEGIN { exit !($tr < ${best_render[$w]}) }"; then
                best_render[$w]=$tr
            fi
        done
    done
    eff=$(calc "${best_wall[1]} / (2 * ${best_wall[2]})")
    eff_r=$(calc "${best_render[1]} / (2 * ${best_render[2]})")
    printf '   T1 = %.3f s, T2 = %.3f s: efficiency T1 / (2 T2) = %.3f (rendering phase alone: %.3f)\n' \
        "${best_wall[1]}" "${best_wall[2]}" "$eff" "$eff_r"
    # The yardstick: the renderer alone on one and two threads, same frame, same maps.
    film_copy "$SRC/scenes/balls_a.json" "$p1_w" "$p1_h" "$WORK/p1.json" ||
        die "part 1: cannot write $WORK/p1.json"
    "$XSWORKER" prepass "$WORK/p1.json" -o "$WORK/p1_maps.exr" >/dev/null 2>&1 ||
        die "part 1: xsworker prepass failed"
    declare -A raw
    for rep in $(seq "$reps"); do
        for t in 1 2; do
            t0=$(now)
            "$XSWORKER" render "$WORK/p1.json" --mode xs --max-spp 16 --maps "$WORK/p1_maps.exr" \
                --threads "$t" -o "$WORK/p1.exr" --quiet || die "part 1: xsworker render failed"
            d=$(calc "$(now) - $t0")
            if [ -z "${raw[$t]:-}" ] || awk "BEGIN { exit !($d < ${raw[$t]}) }"; then
                raw[$t]=$d
            fi
        done
    done
    eff_raw=$(calc "${raw[1]} / (2 * ${raw[2]})")
    printf '   yardstick, xsworker render --threads 1 / 2 of the same frame (no farm): %.3f s / %.3f s = efficiency %.3f\n' \
        "${raw[1]}" "${raw[2]}" "$eff_raw"
    printf '   farm efficiency relative to the yardstick: %.3f\n' "$(calc "$eff / $eff_raw")"
    json_parallel="{\"scene\":\"balls_a\",\"width\":$p1_w,\"height\":$p1_h,\"mode\":\"xs\",\"max_spp\":16,\"t1_s\":${best_wall[1]},\"t2_s\":${best_wall[2]},\"efficiency\":$eff,\"rendering_efficiency\":$eff_r,\"xsworker_threads1_s\":${raw[1]},\"xsworker_threads2_s\":${raw[2]},\"xsworker_efficiency\":$eff_raw,\"runs\":[$runs_json]}"
fi

# ---------------------------------------------------------------------------------------------
# 2. Balanced against equal-area tiles (simulation from measured tile times), before and after.
if has_part 2; then
    if [ -z "$base" ]; then
        wt=$BUILD/bench-farm/base-src
        if [ ! -x "$wt/build/worker/xsworker" ]; then
            mkdir -p "$BUILD/bench-farm"
            git -C "$SRC" rev-parse --verify -q "$base_commit^{commit}" >/dev/null ||
                die "part 2: no commit $base_commit in $SRC (give --base XSWORKER)"
            rm -rf "$wt"
            git -C "$SRC" worktree add --detach "$wt" "$base_commit" >"$BUILD/bench-farm/base-build.log" 2>&1 ||
                die "part 2: git worktree failed: $(tail -3 "$BUILD/bench-farm/base-build.log")"
            { meson setup "$wt/build" "$wt" --buildtype=release && ninja -C "$wt/build" worker/xsworker; } \
                >>"$BUILD/bench-farm/base-build.log" 2>&1 ||
                die "part 2: building $base_commit failed: see $BUILD/bench-farm/base-build.log"
        fi
        base=$wt/build/worker/xsworker
    fi
    [ -x "$base" ] || die "part 2: no base xsworker at $base"
    if [ -z "$tile_scenes" ]; then
        tile_scenes=$(cd "$SRC/scenes" && ls *.json | sed 's/\.json$//' | tr '\n' ' ')
    fi
    echo
    echo "2. balanced vs equal-area tiles: ${p2_w}x${p2_h}, xs, 16 spp, K = 4 x W, W = $tile_workers; method: SIMULATION --"
    echo "   each tile rendered $tile_reps times by xsworker render --tile --threads 1, its time the least CPU"
    echo "   time of those processes minus a 1-pixel render's, then greedy largest-first dispatch to W"
    echo "   workers simulated (xsd cannot dispatch equal-area tiles); before = the maps of $base"
    # Scenes with asset files (statue's mesh) find them beside the copies.
    cp -r "$SRC/scenes/assets" "$WORK/" 2>/dev/null
    tiles_json=
    summary=
    for s in $tile_scenes; do
        scene="$WORK/${s}_${p2_w}x${p2_h}.json"
        film_copy "$SRC/scenes/$s.json" "$p2_w" "$p2_h" "$scene" || die "part 2: cannot write $scene"
        "$XSWORKER" prepass "$scene" -o "$WORK/${s}_maps.exr" >"$WORK/${s}_prepass.log" 2>&1 ||
            die "part 2: xsworker prepass $s failed: $(tail -3 "$WORK/${s}_prepass.log")"
        "$base" prepass "$scene" -o "$WORK/${s}_base_maps.exr" >"$WORK/${s}_base_prepass.log" 2>&1 ||
            die "part 2: base xsworker prepass $s failed: $(tail -3 "$WORK/${s}_base_prepass.log")"
        out=$("$BENCH_TILES" --worker "$XSWORKER" --scene "$scene" --maps "$WORK/${s}_maps.exr" \
            --base-maps "$WORK/${s}_base_maps.exr" \
            --name "$s" --mode xs --max-spp 16 --workers "$tile_workers" --tiles-per-worker 4 \
            --tile-reps "$tile_reps" --tmp "$WORK") ||
            die "part 2: bench_tiles $s failed"
        printf '%s\n' "$out" | sed '$d' | sed 's/^/   /'
        j=$(printf '%s\n' "$out" | tail -1)
        tiles_json="$tiles_json${tiles_json:+,}$j"
        summary="$summary$(printf '%s' "$j" | python3 -c '
import json, sys
d = json.load(sys.stdin)
p = d["pred_over_actual"]
runs = " ".join("W=%d %.3f/%.3f/%.3f" % (r["workers"], r["makespan_over_ideal"],
                r["makespan_ratio"], r["balanced_base"]["makespan_s"] / r["equal_area"]["makespan_s"])
                for r in d["runs"])
print("   %-8s predicted/actual before %.2f..%.2f, after %.2f..%.2f | makespan/ideal, /equal-area, base/equal-area: %s"
      % (d["scene"], p["base_cost"][0], p["base_cost"][1], p["cost"][0], p["cost"][1], runs))')
"
    done
    echo
    echo "   summary (CPU time per tile, predicted/actual relative to the pooled ratio; makespans simulated):"
    printf '%s' "$summary"
    json_tiles="[$tiles_json]"
fi

# ---------------------------------------------------------------------------------------------
# 3. Submit latency and status requests under wrk, over loopback TCP, while a job renders.
if has_part 3; then
    echo
    echo "3. API on 127.0.0.1 (bearer token) while a job renders (xsd --workers 2)"
    token_file="$WORK/token"
    (umask 077 && head -c 24 /dev/urandom | od -An -tx1 | tr -d ' \n' >"$token_file")
    token=$(cat "$token_file")
    port=
    for attempt in 1 2 3 4 5; do
        try=$((20000 + RANDOM % 30000))
        if start_xsd "p3-$attempt" --workers 2 --listen "127.0.0.1:$try" --token-file "$token_file"; then
            port=$try
            break
        fi
    done
    [ -n "$port" ] || die "part 3: xsd would not listen on a loopback port"
    url="http://127.0.0.1:$port"
    auth="Authorization: Bearer $token"
    # A job far longer than the measurement (cancelled after it): balls_a at its own size, 256 spp.
    id=$(post_job '{"name":"bench-busy","scene_path":"balls_a.json","render":{"mode":"xs","max_spp":256}}')
    [ -n "$id" ] || die "part 3: the submit failed"
    wait_rendering "$id" || exit 1
    small='{"name":"bench-small","scene_path":"sample.json","film":{"width":32,"height":24},"render":{"mode":"xs","max_spp":1}}'
    printf '%s' "$small" >"$WORK/small.json"
    lat_file="$WORK/submit_latency"
    : >"$lat_file"
    for i in $(seq 50); do
        r=$(curl -s --max-time 30 -o /dev/null -w '%{http_code} %{time_total}' -H "$auth" \
            -H 'Content-Type: application/json' --data-binary "@$WORK/small.json" "$url/v1/jobs")
        [ "${r%% *}" = 201 ] || die "part 3: submit answered ${r%% *}"
        echo "${r#* }" >>"$lat_file"
    done
    read -r sub_p50 sub_p99 sub_max sub_mean < <(sort -g "$lat_file" | awk '
        { v[NR] = $1 * 1000; s += v[NR] }
        END { i50 = int(NR * 0.50 + 0.999); i99 = int(NR * 0.99 + 0.999)
              printf "%.3f %.3f %.3f %.3f\n", v[i50], v[i99], v[NR], s / NR }')
    printf '   submit -> 201 (50 POST /v1/jobs, one connection each): p50 %s ms, p99 %s ms, max %s ms, mean %s ms\n' \
        "$sub_p50" "$sub_p99" "$sub_max" "$sub_mean"
    wrk -t 2 -c 16 -d "${wrk_seconds}s" --latency -H "$auth" "$url/v1/jobs/$id" >"$WORK/wrk.out" 2>&1 ||
        die "part 3: wrk failed: $(tail -3 "$WORK/wrk.out")"
    state_after=$(job_field "$id" state)
    tiles_after=$(job_field "$id" tiles.done)
    sed 's/^/   | /' "$WORK/wrk.out"
    # wrk prints latencies as 812.00us, 1.23ms or 1.01s.
    to_ms='function ms(x) { if (x ~ /us$/) return x / 1000; if (x ~ /ms$/) return x + 0; if (x ~ /s$/) return x * 1000; if (x ~ /m$/) return x * 60000; return x }'
    rps=$(awk '$1 == "Requests/sec:" { print $2 }' "$WORK/wrk.out")
    p50=$(awk "$to_ms"' $1 == "50%" { printf "%.3f", ms($2) }' "$WORK/wrk.out")
    p99=$(awk "$to_ms"' $1 == "99%" { printf "%.3f", ms($2) }' "$WORK/wrk.out")
    nreq=$(awk '/requests in/ { print $1 }' "$WORK/wrk.out")
    non2xx=$(awk '/Non-2xx/ { print $NF }' "$WORK/wrk.out")
    sockerr=$(grep -c 'Socket errors' "$WORK/wrk.out")
    printf '   GET /v1/jobs/{id} under wrk -t 2 -c 16 -d %ss: %s requests/s, p50 %s ms, p99 %s ms (%s requests, %s non-2xx%s); the job was %s with %s tiles done afterwards\n' \
        "$wrk_seconds" "$rps" "$p50" "$p99" "$nreq" "${non2xx:-0}" \
        "$([ "$sockerr" -gt 0 ] && echo ', socket errors: see above')" "$state_after" "$tiles_after"
    api DELETE "/v1/jobs/$id" -o /dev/null
    stop_xsd
    json_api="{\"transport\":\"tcp 127.0.0.1\",\"submit_latency_ms\":{\"n\":50,\"p50\":$sub_p50,\"p99\":$sub_p99,\"max\":$sub_max,\"mean\":$sub_mean},\"status_wrk\":{\"threads\":2,\"connections\":16,\"seconds\":$wrk_seconds,\"requests\":${nreq:-0},\"requests_per_s\":${rps:-0},\"p50_ms\":${p50:-null},\"p99_ms\":${p99:-null},\"non_2xx\":${non2xx:-0}},\"job_state_after\":\"$state_after\"}"
fi

# ---------------------------------------------------------------------------------------------
# 4. Daemon memory with N queued jobs.
# write_cfg COUNT FILE: a curl config that submits the queued job COUNT times (one curl, one
# keep-alive connection over the socket).
write_cfg() {
    local i
    : >"$2"
    for i in $(seq "$1"); do
        [ "$i" -gt 1 ] && echo next >>"$2"
        printf 'url = "http://xsd/v1/jobs"\nunix-socket = "%s"\nheader = "Content-Type: application/json"\ndata-binary = "@%s"\noutput = "/dev/null"\nwrite-out = "%%{http_code}\\n"\nsilent\n' \
            "$SOCK" "$WORK/queued.json" >>"$2"
    done
}

if has_part 4; then
    echo
    echo "4. xsd memory with $n_jobs queued jobs (xsd --workers 1; one job renders, the rest queue)"
    start_xsd p4 --workers 1 || exit 1
    rss_idle=$(rss_kb "$XSD_PID")
    id=$(post_job '{"name":"bench-busy","scene_path":"balls_a.json","render":{"mode":"xs","max_spp":256}}')
    [ -n "$id" ] || die "part 4: the submit failed"
    wait_rendering "$id" || exit 1
    sleep 1 # the tiler's buffers are freed by now
    rss_one=$(rss_kb "$XSD_PID")
    hwm_one=$(hwm_kb "$XSD_PID")
    printf '%s' '{"name":"bench-queued","scene_path":"balls_a.json","film":{"width":64,"height":48},"render":{"mode":"xs","max_spp":4}}' \
        >"$WORK/queued.json"
    half=$((n_jobs / 2))
    rest=$((n_jobs - half))
    write_cfg "$half" "$WORK/curl1.cfg"
    write_cfg "$rest" "$WORK/curl2.cfg"
    t0=$(now)
    codes=$([ "$half" -gt 0 ] && curl -K "$WORK/curl1.cfg")
    rss_half=$(rss_kb "$XSD_PID")
    codes="$codes
$(curl -K "$WORK/curl2.cfg")"
    t1=$(now)
    rss_full=$(rss_kb "$XSD_PID")
    hwm_full=$(hwm_kb "$XSD_PID")
    n201=$(printf '%s\n' "$codes" | grep -c '^201$')
    submit_s=$(calc "$t1 - $t0")
    queued=$(api GET "/v1/jobs?state=queued&limit=100000" | grep -o '"id":"' | wc -l)
    state_busy=$(job_field "$id" state)
    rss_list=$(rss_kb "$XSD_PID")
    hwm=$(hwm_kb "$XSD_PID")
    st="$WORK/p4/state"
    db_kb=$(du -sk "$st" | cut -f1)
    dbfiles_kb=$(du -skc "$st"/xsd.db* | tail -1 | cut -f1)
    jobs_kb=$(du -sk "$st/jobs" | cut -f1)
    per_job=$(calc "($rss_full - $rss_one) / $n_jobs")
    slope=$(calc "($rss_full - $rss_half) / $rest")
    printf '   %s submits in %.2f s (%s answered 201; %.0f submits/s, one keep-alive connection); %s jobs queued, the first %s\n' \
        "$n_jobs" "$submit_s" "$n201" "$(calc "$n_jobs / $submit_s")" "$queued" "$state_busy"
    printf '   VmRSS: idle %s KiB; one job rendering %s KiB; +%s queued %s KiB; +%s queued %s KiB; after listing all %s KiB\n' \
        "$rss_idle" "$rss_one" "$half" "$rss_half" "$n_jobs" "$rss_full" "$rss_list"
    printf '   per queued job: %.2f KiB (from one job to %s queued), %.2f KiB (second half)\n' \
        "$per_job" "$n_jobs" "$slope"
    printf '   VmHWM (peak): %s KiB before the submits, %s KiB after them, %s KiB after the listing\n' \
        "$hwm_one" "$hwm_full" "$hwm"
    printf '   state folder %s KiB (xsd.db with WAL %s KiB, jobs/ %s KiB)\n' "$db_kb" "$dbfiles_kb" "$jobs_kb"
    api DELETE "/v1/jobs/$id" -o /dev/null
    stop_xsd
    json_memory="{\"queued_jobs\":$queued,\"submits\":$n_jobs,\"submits_201\":$n201,\"submit_seconds\":$submit_s,\"vmrss_idle_kib\":$rss_idle,\"vmrss_one_job_kib\":$rss_one,\"vmrss_half_kib\":$rss_half,\"vmrss_queued_kib\":$rss_full,\"vmrss_after_list_kib\":$rss_list,\"kib_per_queued_job\":$per_job,\"kib_per_queued_job_second_half\":$slope,\"vmhwm_one_job_kib\":$hwm_one,\"vmhwm_queued_kib\":$hwm_full,\"vmhwm_kib\":$hwm,\"state_dir_kib\":$db_kb,\"db_kib\":$dbfiles_kb,\"jobs_dir_kib\":$jobs_kb}"
fi

total=$(calc "$(now) - $bench_t0")
echo
echo "farm benchmark done in $total s"
echo "{\"bench\":\"farm\",\"cores\":$cores,\"loadavg\":\"$load\",\"seconds\":$total,\"parallel\":$json_parallel,\"tiles\":$json_tiles,\"api\":$json_api,\"memory\":$json_memory}"
