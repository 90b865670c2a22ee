#!/usr/bin/env bash
# The drain on SIGTERM (xsd --drain-seconds N, daemon/daemon.h), with real workers whose tiles
# take as long as the test wants: a wrapper holds each assignment until the file $TMP/go
# exists, then the real worker reads it and renders, so a tile's EXR cannot exist before.
#   1. SIGTERM mid-render with --drain-seconds 60: POST /v1/jobs and /v1/batches answer 503
#      with Retry-After and an error naming the drain, health says draining, reads are
#      served, xsd waits for the tiles under way; once they may go on they finish (their EXR
#      files are written and the store has them done), no other tile starts, and xsd exits 0
#      as soon as they are done, well before the 60 s.
#   2. Restarted, the job resumes with those tiles kept; SIGTERM with --drain-seconds 1: the
#      tiles still running at the deadline are killed and stay queued.
#   3. Again, with --drain-seconds 60: a second SIGTERM ends the drain at once.
#   4. A plain restart finishes the job, bit-identical to `xsworker render`.
. "$(dirname "$0")/stress_lib.sh"

sed 's/"width": 16, "height": 12/"width": 48, "height": 32/' "$ROOT/tiny.json" >"$ROOT/small.json"
spp=$(light 64 16)
reference "$ROOT/small.json" gold "$spp" "$TMP/ref.exr"
JOB='{"scene_path": "small.json", "render": {"mode": "gold", "max_spp": '"$spp"'}}'
cat >"$TMP/slow.sh" <<SH
#!/usr/bin/env bash
[ "\$1" = serve ] || exec "$XSWORKER" "\$@"
# The holding loop ends with the worker (\$\$ is the worker once this script execs it) or
# with the test's folder, so that no poller outlives the test.
exec < <(while IFS= read -r line; do
    while [ ! -e "$TMP/go" ]; do
        kill -0 \$\$ 2>/dev/null && [ -d "$TMP" ] || exit 0
        sleep 0.05
    done
    printf '%s\n' "\$line"
done)
exec "$XSWORKER" "\$@"
SH
chmod 755 "$TMP/slow.sh"

# tiles_in STATE: the job's tiles in that state, by index, space-separated.
tiles_in() {
    api GET "/v1/jobs/$id/tiles" | python3 -c '
import json, sys
print(" ".join(str(t["id"]) for t in json.load(sys.stdin)["tiles"] if t["state"] == sys.argv[1]))' "$1"
}
# stored_tiles STATE: the same from the database itself (xsd is not running).
stored_tiles() {
    python3 -c 'import sqlite3, sys
db = sqlite3.connect("file:" + sys.argv[1] + "?mode=ro", uri=True)
rows = db.execute("select t.idx from tiles t where t.job_id = ? and t.state = ? order by t.idx",
                  (int(sys.argv[2][2:]), sys.argv[3])).fetchall()
print(" ".join(str(r[0]) for r in rows))' "$STATE/xsd.db" "$id" "$1"
}
two_rendering() { [ "$(tiles_in rendering | wc -w)" -ge 2 ]; }
tile_file() { printf "%s/jobs/%s/tiles/tile-%04d.exr" "$STATE" "$id" "$1"; }
# wait_exit SECONDS: waits for xsd to exit by itself; its status in $rc, the seconds in $took.
wait_exit() {
    local t0=$SECONDS i
    rc=timeout
    for i in $(seq $(($1 * 20))); do
        if ! kill -0 "$XSD_PID" 2>/dev/null; then
            wait "$XSD_PID"
            rc=$?
            break
        fi
        sleep 0.05
    done
    took=$((SECONDS - t0))
    [ "$rc" = timeout ] && kill -KILL "$XSD_PID" 2>/dev/null
    XSD_PID=
}

# 1. A drain that completes.
start_xsd --workers 2 --worker "$TMP/slow.sh" --drain-seconds 60 --lag-ms 0
id=$(submit "$JOB")
check "two tiles are under way" wait_until 60 two_rendering
running=$(tiles_in rendering)
kill -TERM "$XSD_PID"
missing=0
for t in $running; do [ -e "$(tile_file "$t")" ] || missing=$((missing + 1)); done
check "at SIGTERM the running tiles ($running) have no EXR yet" test "$missing" = "$(wc -w <<<"$running")"
draining() { [ "$(api GET /v1/health | jget status)" = draining ]; }
check "health says draining: $(api GET /v1/health)" wait_until 5 draining
api POST /v1/jobs -H 'Content-Type: application/json' --data-binary "$JOB" -D "$TMP/headers" >"$TMP/post"
check "a POST /v1/jobs during the drain answers 503: $(status) $(cat "$TMP/post")" test "$(status)" = 503
check "... with a Retry-After: $(grep -i retry-after "$TMP/headers")" grep -qiE '^Retry-After: [0-9]+' "$TMP/headers"
after=$(sed -n 's/^[Rr]etry-[Aa]fter: \([0-9]*\).*/\1/p' "$TMP/headers")
check "... of at most the drain's 60 s and more ($after)" test "${after:-0}" -ge 1 -a "${after:-99}" -le 61
check "... and a JSON error naming the drain: $(cat "$TMP/post")" grep -q '"code":"shutting_down".*draining' "$TMP/post"
api POST /v1/batches -H 'Content-Type: application/json' --data-binary '{"jobs": []}' -D "$TMP/headers" >"$TMP/post"
check "a POST /v1/batches during the drain answers 503 with Retry-After: $(status)" test "$(status)" = 503
check "... Retry-After" grep -qi '^Retry-After: ' "$TMP/headers"
api GET "/v1/jobs/$id" >/dev/null
check "reads are still served during the drain: $(status)" test "$(status)" = 200
sleep 1
check "xsd waits for the tiles under way" kill -0 "$XSD_PID"
check "... which are still rendering ($(tiles_in rendering))" test "$(tiles_in rendering)" = "$running"
touch "$TMP/go"
wait_exit 60
check "xsd exits 0 after the drain (rc $rc)" test "$rc" = 0
check "... once the running tiles are done, not at the deadline (${took}s after they went on)" test "$took" -lt 30
check "the log says the drain completed" grep -q "xsd: drained: nothing is under way any more" "$XSD_LOG"
for t in $running; do
    check "tile $t, running at SIGTERM, has its EXR" test -s "$(tile_file "$t")"
done
done_tiles=$(stored_tiles done)
check "the store has exactly the running tiles done (done: $done_tiles, running: $running)" \
    test "$(tr ' ' '\n' <<<"$done_tiles" | sort -n | xargs)" = "$(tr ' ' '\n' <<<"$running" | sort -n | xargs)"
check "no tile is left rendering in the store ($(stored_tiles rendering))" test -z "$(stored_tiles rendering)"
count drain tiles_finished "$(wc -w <<<"$running")"
kept=$(wc -w <<<"$done_tiles")

# 2. The deadline: tiles still running after 1 s are killed and stay queued.
rm -f "$TMP/go"
: >"$XSD_LOG"
start_xsd --workers 2 --worker "$TMP/slow.sh" --drain-seconds 1 --lag-ms 0
check "the job resumes with the drained tiles kept" wait_until 30 grep -q "job $id: resuming with $kept of" "$XSD_LOG"
check "two tiles are under way again" wait_until 60 two_rendering
running2=$(tiles_in rendering)
kill -TERM "$XSD_PID"
wait_exit 30
check "xsd exits 0 at the drain's deadline (rc $rc, ${took}s)" test "$rc" = 0 -a "$took" -lt 10
check "the log says the time was up" grep -q "the drain's 1 s are up" "$XSD_LOG"
left=0
for t in $running2; do [ -e "$(tile_file "$t")" ] && left=$((left + 1)); done
check "the tiles killed at the deadline ($running2) wrote nothing" test "$left" = 0
check "... and are queued in the store, not done ($(stored_tiles done))" \
    test "$(stored_tiles done | wc -w)" = "$kept"

# 3. A second SIGTERM gives the drain up.
: >"$XSD_LOG"
start_xsd --workers 2 --worker "$TMP/slow.sh" --drain-seconds 60 --lag-ms 0
check "two tiles are under way a third time" wait_until 60 two_rendering
kill -TERM "$XSD_PID"
check "draining" wait_until 5 draining
kill -TERM "$XSD_PID"
wait_exit 30
check "a second SIGTERM stops xsd at once (rc $rc, ${took}s)" test "$rc" = 0 -a "$took" -lt 10
check "the log says the drain was given up" grep -q "a second signal: the drain is given up" "$XSD_LOG"
check "... and no tile finished meanwhile ($(stored_tiles done))" test "$(stored_tiles done | wc -w)" = "$kept"
count drain second_sigterm 1

# 4. The job completes after a plain restart, bit for bit.
start_xsd --workers 2 --lag-ms 0
wait_state "$id" done 120
fetch_result "$id" "$TMP/drained.exr"
same_bits "$TMP/ref.exr" "$TMP/drained.exr" "job drained twice and stopped once"
stop_xsd
[ "$FAILS" = 0 ] || { echo "--- the last xsd log:" >&2; cat "$XSD_LOG" >&2; }
finish
