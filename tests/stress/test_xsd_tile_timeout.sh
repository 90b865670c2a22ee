#!/usr/bin/env bash
# Per-tile timeouts (daemon/tile_timeout.h): a worker that hangs on the job's smallest tile
# (a wrapper swallows that tile's first assignment, so the worker waits for a line that never
# comes, like a hung render) is found within seconds, although the fixed tile-timeout (the
# ceiling) is left at its 600 s: the tile's own timeout comes from the finished tiles' speed,
# with --tile-timeout-floor 2. The tile is retried, the job ends done, bit-identical to
# `xsworker render`, and the tile logs give each attempt's timeout and how it was reached
# (the first tiles the ceiling: nothing had finished yet).
. "$(dirname "$0")/stress_lib.sh"

sed 's/"width": 16, "height": 12/"width": 48, "height": 32/' "$ROOT/tiny.json" >"$ROOT/small.json"
spp=$(light 64 16)
reference "$ROOT/small.json" gold "$spp" "$TMP/ref.exr"
cat >"$TMP/hang.sh" <<SH
#!/usr/bin/env bash
[ "\$1" = serve ] || exec "$XSWORKER" "\$@"
# The first attempt of the tile named in hang_tile never reaches the worker.
exec < <(while IFS= read -r line; do
    hang=\$(cat "$TMP/hang_tile" 2>/dev/null)
    case "\$line" in
    *'"tile":'"\$hang"','*'"attempt":1}'*) echo "hang.sh: swallowed \$line" >&2 ;;
    *) printf '%s\n' "\$line" ;;
    esac
done)
exec "$XSWORKER" "\$@"
SH
chmod 755 "$TMP/hang.sh"
echo 999999 >"$TMP/hang_tile"

start_xsd --workers 2 --worker "$TMP/hang.sh" --tile-timeout-floor 2 --lag-ms 0
t0=$SECONDS
id=$(submit '{"scene_path": "small.json", "render": {"mode": "gold", "max_spp": '"$spp"'}}')
tiled() { n=$(api GET "/v1/jobs/$id" | jget tiles.total); [ "${n:-0}" -gt 2 ]; }
check "the job is tiled" wait_until 30 tiled
last=$((n - 1))
echo "$last" >"$TMP/hang_tile"
wait_state "$id" done 60
took=$((SECONDS - t0))
check "the job with a hung tile ended within 60 s (${took}s), not at the 600 s ceiling" test "$took" -lt 60
fetch_result "$id" "$TMP/out.exr"
same_bits "$TMP/ref.exr" "$TMP/out.exr" "job whose smallest tile hung once"
api GET "/v1/jobs/$id/log?tile=$last" >"$TMP/log-last"
check "the hung tile was swallowed by the wrapper" grep -q "hang.sh: swallowed.*\"tile\":$last," "$TMP/log-last"
check "its first attempt was given a measured timeout: $(grep timeout "$TMP/log-last" | head -1)" \
    grep -qE "== tile $last \(attempt 1\) ==" "$TMP/log-last"
t1=$(sed -n '/(attempt 1)/,/(attempt 2)/p' "$TMP/log-last" | sed -n 's/.*, timeout \([0-9.e+]*\) s (\([0-9.]*\) x .*predicted from the slowest finished tile.*/\1/p' | head -1)
check "... of the floor or a few seconds ($t1 s)" awk -v t="${t1:-1e9}" 'BEGIN { exit !(t >= 2 && t < 20) }'
check "the worker was killed at that timeout: $(grep 'did not finish' "$TMP/log-last")" \
    grep -q "tile $last did not finish within the tile timeout of $t1 s" "$TMP/log-last"
check "the tile's second attempt finished" grep -q "== tile $last (attempt 2) ==" "$TMP/log-last"
check "... with a doubled factor" grep -q "timeout .* (8 x .* predicted" "$TMP/log-last"
api GET "/v1/jobs/$id/log?tile=0" >"$TMP/log-0"
check "the first tile got the ceiling: $(grep timeout "$TMP/log-0")" \
    grep -q "timeout 600 s (tile-timeout: no tile of this job has finished yet)" "$TMP/log-0"
attempts=$(api GET "/v1/jobs/$id/tiles" | python3 -c '
import json, sys
print(json.load(sys.stdin)["tiles"][int(sys.argv[1])]["attempts"])' "$last")
check "the hung tile took 2 attempts ($attempts)" test "$attempts" = 2
count fault tile_hang_found_by_own_timeout 1
stop_xsd
finish
