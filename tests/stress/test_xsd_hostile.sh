#!/usr/bin/env bash
# Hostile input to xsd: hostile.py's sweep of raw requests (NULs in the request line, headers
# and body, a 1 MB header line and request line, absurd and conflicting Content-Length,
# chunked-encoding errors, stalled bodies, pipelined requests answered in order, path tricks,
# symlinks out of the scene root, /etc/passwd as a scene, mesh or grid, JSON nested 100000
# deep), each answered with its status and a JSON error; then allocation bombs as job assets
# (PLY headers declaring 4 billion vertices in a few bytes, NanoVDB files with absurd sizes
# and counts): refused at submission or failed by the worker with an error naming the file.
# Throughout, the daemon's resident memory stays bounded (/proc/PID/status) and it keeps
# answering.
. "$(dirname "$0")/stress_lib.sh"

start_xsd --workers 1 --max-body 1M --header-timeout 2 --idle-timeout 2 --lag-ms 0
rss0=$(rss_kb "$XSD_PID")
python3 "$(dirname "$0")/hostile.py" "$SOCK" "$ROOT" >"$TMP/hostile" 2>&1
rc=$?
grep -v " ok " "$TMP/hostile" | head -20
check "every hostile request got its clear JSON error ($(tail -1 "$TMP/hostile"))" test "$rc" = 0
rss1=$(rss_kb "$XSD_PID")
echo "xsd RSS: $rss0 kB before, $rss1 kB after the sweep"
check "xsd's memory stayed bounded (RSS $rss0 -> $rss1 kB)" test $((rss1 - rss0)) -lt 65536
check "xsd is alive after the sweep" kill -0 "$XSD_PID"
awk '$3 == "ok" { n[$1]++ } END { for (k in n) print "bad_input", k, n[k] }' "$TMP/hostile" >>"$COUNTS_FILE"

# Allocation bombs.
mkdir -p "$ROOT/bombs"
printf 'ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nelement face 4000000000\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n' \
    >"$ROOT/bombs/ascii.ply"
printf 'ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\0\0\0\0\0\0\0\0\0\0\0\0' \
    >"$ROOT/bombs/binary.ply"
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n4000000000 0 1 2\n' \
    >"$ROOT/bombs/face.ply"
bombs=(bombs/ascii.ply bombs/binary.ply bombs/face.ply)
for f in "$XS_SOURCE_ROOT"/tests/fuzz/corpus/grid/bad_grid_size.nvdb \
    "$XS_SOURCE_ROOT"/tests/fuzz/corpus/grid/bad_tile_count.nvdb \
    "$XS_SOURCE_ROOT"/tests/fuzz/corpus/grid/bad_tile_child.nvdb; do
    [ -f "$f" ] && cp "$f" "$ROOT/bombs/" && bombs+=("bombs/$(basename "$f")")
done
n_bombs=0
for b in "${bombs[@]}"; do
    case $b in
    *.ply) body=$(python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))
s["shapes"].append({"type": "mesh", "file": sys.argv[2], "material": "floor"})
print(json.dumps({"scene": s, "render": {"mode": "gold", "max_spp": 1}}))' "$ROOT/tiny.json" "$b") ;;
    *) body=$(python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))
s["media"][0]["density"] = {"type": "grid", "file": sys.argv[2], "scale": 1}
print(json.dumps({"scene": s, "render": {"mode": "gold", "max_spp": 1}}))' "$ROOT/tiny.json" "$b") ;;
    esac
    resp=$(api POST /v1/jobs --data-binary "$body")
    st=$(status)
    n_bombs=$((n_bombs + 1))
    if [ "$st" = 201 ]; then
        bid=$(printf '%s' "$resp" | jget id)
        wait_state "$bid" failed 60
        err=$(api GET "/v1/jobs/$bid" | jget error)
        check "bomb $b: the job's error names the file: $err" grep -qF "$(basename "$b")" <<<"$err"
    else
        code=$(printf '%s' "$resp" | jget error.code)
        check "bomb $b refused at submission with a JSON error ($st $code)" test -n "$code" -a "${st:0:1}" = 4
    fi
    rss=$(rss_kb "$XSD_PID")
    check "xsd's memory stays bounded after bomb $b ($rss kB)" test $((rss - rss0)) -lt 65536
done
count bad_input allocation_bomb "$n_bombs"
h=$(api GET /v1/health)
check "the daemon still serves: $h" test "$(printf '%s' "$h" | jget status)" = ok
id=$(submit '{"scene_path": "tiny.json", "render": {"mode": "gold", "max_spp": 4}}')
wait_state "$id" done 60
reference "$ROOT/tiny.json" gold 4 "$TMP/ref.exr"
fetch_result "$id" "$TMP/got.exr"
same_bits "$TMP/ref.exr" "$TMP/got.exr" "a normal job after the hostile sweep"
stop_xsd
finish
