#!/usr/bin/env bash
# Load on xsd while a job renders:
#   1. wrk against two status endpoints (GET /v1/jobs/{id}, GET /v1/jobs?limit=20) over
#      loopback TCP: every answer 2xx, no socket errors; requests/s and p99 go to the report;
#   2. 1000 idle connections held open: a health request on a new one still answers quickly;
#      with --max-connections 200, 300 idle connections make the daemon close the oldest
#      idle ones to admit new clients, and health still answers;
#   3. slow-loris clients trickling a head a byte at a time are cut off near the header
#      timeout (1 s here) with 408, while a normal request answers;
#   4. 1000 quick submissions (8 clients) against --max-queue 40: each answered 201 or 429,
#      and every 201 job is listed once with its name and its stored scene, the count equal.
. "$(dirname "$0")/stress_lib.sh"
NET="$(dirname "$0")/netload.py"
ulimit -n 8192 2>/dev/null || ulimit -n "$(ulimit -Hn)" 2>/dev/null
sed 's/"width": 16, "height": 12/"width": 48, "height": 32/' "$ROOT/tiny.json" >"$ROOT/small.json"
SLOW='{"scene_path": "small.json", "render": {"mode": "gold", "max_spp": 8192}}'

start_xsd --workers 2 --listen 127.0.0.1:0 --max-queue 40 --header-timeout 1 --lag-ms 0
port=$(sed -n 's/.*tcp 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$XSD_LOG" | tail -1)
if [ -z "$port" ]; then
    # --quiet may hide the listening line: ask the kernel.
    port=$(ss -ltnpH 2>/dev/null | awk -v p="pid=$XSD_PID," 'index($0, p) { n = split($4, a, ":"); print a[n] }' | head -1)
fi
check "xsd listens on TCP (port '$port')" test -n "$port"
id=$(submit "$SLOW")
rendering_now() { [ "$(job_state "$id")" = rendering ]; }
check "the job renders" wait_until 30 rendering_now

# 1. wrk.
to_ms='function ms(v) { if (v ~ /us$/) return v / 1000; if (v ~ /ms$/) return v + 0; if (v ~ /s$/) return v * 1000; return v }'
for ep in "jobs_id:/v1/jobs/$id" "jobs_list:/v1/jobs?limit=20"; do
    name=${ep%%:*}
    path=${ep#*:}
    nice -n 5 wrk -t 2 -c 16 -d 4s --latency "http://127.0.0.1:$port$path" >"$TMP/wrk.out" 2>&1
    check "wrk on $path ran: $(tail -2 "$TMP/wrk.out")" grep -q "Requests/sec" "$TMP/wrk.out"
    rps=$(awk '$1 == "Requests/sec:" { printf "%.0f", $2 }' "$TMP/wrk.out")
    p99=$(awk "$to_ms"' $1 == "99%" { printf "%.2f", ms($2) }' "$TMP/wrk.out")
    non2xx=$(awk '/Non-2xx/ { print $NF }' "$TMP/wrk.out")
    echo "wrk $path: $rps requests/s, p99 $p99 ms"
    check "wrk on $path: all answers 2xx (non-2xx: ${non2xx:-0})" test -z "$non2xx"
    check "wrk on $path: no socket errors" test -z "$(grep 'Socket errors' "$TMP/wrk.out")"
    check "wrk on $path: at least 200 requests/s ($rps)" test "${rps:-0}" -ge 200
    count load "${name}_requests_per_s" "$rps"
    count load "${name}_p99_ms" "$p99"
done
check "the job kept rendering under wrk" test "$(job_state "$id")" = rendering

# 2. 1000 idle connections.
python3 "$NET" idle "$SOCK" 1000 3 >"$TMP/idle" 2>&1
read -r _ opened _ closed _ p50 _ maxms <"$TMP/idle"
echo "idle: $(cat "$TMP/idle")"
check "1000 idle connections were opened ($(cat "$TMP/idle"))" test "${opened:-0}" = 1000
check "with 1000 idle connections health still answers within 1 s (max $maxms ms)" \
    python3 -c "import sys; sys.exit(not float('${maxms:-1e9}') < 1000)"
count load idle_connections 1000
count load idle_health_max_ms "$maxms"

# 3. Slow loris: 20 clients, a byte every 0.2 s; header timeout 1 s.
python3 "$NET" loris "$SOCK" 20 0.2 >"$TMP/loris" 2>&1
cut=$(awk '$2 ~ /408/ && $1 > 0.7 && $1 < 3.5' "$TMP/loris" | wc -l)
check "all 20 slow-loris clients were cut off with 408 near the 1 s header timeout ($cut): $(head -3 "$TMP/loris")" \
    test "$cut" = 20
hms=$(awk '$1 == "health_ms" { print $2 }' "$TMP/loris")
check "health answers during the slow loris ($hms ms)" python3 -c "import sys; sys.exit(not float('${hms:-1e9}') < 1000)"
count load slow_loris_cut 20

# 4. 1000 quick submissions against a queue of 40 (the slow job holds the renderer).
python3 "$NET" submit "$SOCK" 1000 8 '{"scene_path": "tiny.json", "render": {"mode": "gold", "max_spp": 1}}' \
    >"$TMP/subs" 2>&1
n201=$(awk '$2 == 201' "$TMP/subs" | wc -l)
n429=$(awk '$2 == 429 && $3 == "queue_full"' "$TMP/subs" | wc -l)
other=$(awk '$2 != 201 && !($2 == 429 && $3 == "queue_full")' "$TMP/subs" | head -3)
echo "submissions: $n201 accepted, $n429 refused with 429"
check "1000 submissions answered ($(wc -l <"$TMP/subs"))" test "$(wc -l <"$TMP/subs")" = 1000
check "each was 201 or 429 queue_full (others: $other)" test -z "$other"
check "some were accepted ($n201) and some refused ($n429)" test "$n201" -ge 1 -a "$n429" -ge 1
api GET '/v1/jobs?limit=1000000' | python3 -c '
import json, sys
for j in json.load(sys.stdin)["jobs"]:
    print(j["id"], j["name"])' | sort >"$TMP/listed"
awk '$2 == 201 { print $3, "q-" $1 }' "$TMP/subs" | sort >"$TMP/accepted"
missing=$(comm -23 "$TMP/accepted" "$TMP/listed" | head -3)
check "every 201 job is listed with its name (missing: $missing)" test -z "$missing"
n_q=$(grep -c ' q-' "$TMP/listed")
check "as many q- jobs are listed as were accepted ($n_q vs $n201)" test "$n_q" = "$n201"
half=0
while read -r jid _; do
    [ -s "$STATE/jobs/$jid/scene.json" ] && [ -s "$STATE/jobs/$jid/job.json" ] || half=$((half + 1))
done <"$TMP/accepted"
check "every accepted job has its scene and job files ($half without)" test "$half" = 0
count load submissions_201 "$n201"
count load submissions_429 "$n429"
count jobs half_stored "$half"
stop_xsd

# 2b. The connection limit: 300 idle connections against 200 allowed.
start_xsd --workers 1 --max-connections 200 --lag-ms 0
python3 "$NET" idle "$SOCK" 300 2 >"$TMP/idle2" 2>&1
read -r _ opened _ closed _ p50 _ maxms <"$TMP/idle2"
echo "idle over the limit: $(cat "$TMP/idle2")"
check "300 connections against a limit of 200: health still answers ($(cat "$TMP/idle2"))" \
    python3 -c "import sys; sys.exit(not float('${maxms:-1e9}') < 1000)"
check "the daemon closed at least 100 idle connections to make room ($closed)" test "${closed:-0}" -ge 100
check "the daemon says it closed idle connections" grep -q "closing the longest idle connection" "$XSD_LOG"
count load idle_evicted_at_limit "$closed"
stop_xsd
finish
