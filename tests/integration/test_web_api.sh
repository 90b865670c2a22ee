#!/usr/bin/env bash
# The web page's endpoints against a real xsd (docs/API.md "The web page"), through curl:
# static files (content types, the source tree's web/ as the build tree's default, a custom
# --web-root, no way out of it by .., encoded slashes or symlinks, no token needed for them while
# the API keeps its token rule), the global event stream, map PNGs (film size, cached, 404 for
# gold), /v1/compare (the same metrics as xsworker compare run by hand, zero for a job against
# itself), benchmark CSVs, the user study (answers scored by the rule of each condition, the
# chi-square of a known table: 20 of 24 correct gives 10.667 and p = 0.00109), its CSV export,
# a version-2 database (before the study tables) opening with its jobs kept, and a hung compare
# (a wrapper worker that sleeps) killed after --compare-timeout and answered 504 `timeout`.
. "$(dirname "$0")/xsd_lib.sh"
SRC=${XS_SOURCE_ROOT:?}
TOKEN=web-token-4567
printf '%s\n' "$TOKEN" >"$TMP/token"
chmod 600 "$TMP/token"

# tcp [CURL ARGS...] URL-PATH: over TCP with the token; body in $TMP/body, status in $TMP/status,
# headers in $TMP/head.
tcp() {
    local path=${*: -1}
    curl -s --max-time 60 --path-as-is -H "Authorization: Bearer $TOKEN" -D "$TMP/head" \
        -o "$TMP/body" -w '%{http_code}' "${@:1:$#-1}" "http://127.0.0.1:$PORT$path" >"$TMP/status"
    cat "$TMP/body"
}
# anon URL-PATH: over TCP without a token.
anon() {
    curl -s --max-time 30 --path-as-is -D "$TMP/head" -o "$TMP/body" -w '%{http_code}' \
        "http://127.0.0.1:$PORT$1" >"$TMP/status"
}
ctype() { sed -n 's/^Content-Type: *\([^;\r]*\).*/\1/Ip' "$TMP/head" | tail -1; }
# png_size FILE: "WxH" from the IHDR chunk.
png_size() {
    local w h
    w=$(od -An -tu1 -j16 -N4 "$1" | awk '{ print $1 * 16777216 + $2 * 65536 + $3 * 256 + $4 }')
    h=$(od -An -tu1 -j20 -N4 "$1" | awk '{ print $1 * 16777216 + $2 * 65536 + $3 * 256 + $4 }')
    printf '%sx%s' "$w" "$h"
}
# same_value A B: both present (not empty: jget prints nothing for a missing key) and equal.
same_value() { [ -n "$1" ] && [ -n "$2" ] && [ "$1" = "$2" ]; }
is_png() { [ "$(od -An -tx1 -N8 "$1" | tr -d ' \n')" = 89504e470d0a1a0a ]; }

start_tcp() {
    start_xsd --workers 2 --listen 127.0.0.1:0 --token-file "$TMP/token" "$@"
    PORT=$(sed -n 's/.*tcp 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$XSD_LOG" | tail -1)
}

# --- static files, default root (the build tree's xsd serves the source tree's web/) ---
start_tcp
anon /
check "GET / without a token: 200 (got $(status))" test "$(status)" = 200
check "GET / is text/html ($(ctype))" test "$(ctype)" = text/html
check "GET / is the source tree's web/index.html" cmp -s "$TMP/body" "$SRC/web/index.html"
check "GET / has a Content-Security-Policy" grep -qi "^Content-Security-Policy: default-src 'self'" "$TMP/head"
anon /web/app.css
check "app.css: 200 text/css ($(status) $(ctype))" test "$(status) $(ctype)" = "200 text/css"
anon /web/js/main.js
check "main.js: 200 text/javascript ($(status) $(ctype))" test "$(status) $(ctype)" = "200 text/javascript"
check "main.js is the file" cmp -s "$TMP/body" "$SRC/web/js/main.js"
for bad in /web/../meson.build /web/js/../../meson.build /web/..%2fmeson.build /web/%2e%2e/meson.build \
    /web/js/%2e%2e/%2e%2e/README.md /web/nothing.js /web/ /web/js; do
    anon "$bad"
    check "$bad: 404, nothing outside web/ (got $(status))" test "$(status)" = 404
    check "$bad: no file contents" sh -c "! grep -q project \"$TMP/body\""
done
anon /v1/jobs
check "the API still needs the token over TCP (got $(status))" test "$(status)" = 401
curl -s -o /dev/null -w '%{http_code}' -X POST "http://127.0.0.1:$PORT/" >"$TMP/status"
check "POST / is not a static file: 401 before routing (got $(status))" test "$(status)" = 401

# --- the global event stream stays open across jobs ---
curl -s -N --max-time 30 -H "Authorization: Bearer $TOKEN" "http://127.0.0.1:$PORT/v1/events" \
    >"$TMP/events" 2>/dev/null &
EV_PID=$!
sleep 0.3
gold=$(submit '{"scene_path": "scene.json", "name": "g", "render": {"mode": "gold", "max_spp": 4}}')
xs=$(submit '{"scene_path": "scene.json", "name": "x", "render": {"mode": "xs", "max_spp": 4}}')
wait_state "$gold" done 120
wait_state "$xs" done 120
sleep 0.5
check "the event stream is still open after both jobs ended" kill -0 "$EV_PID"
kill "$EV_PID" 2>/dev/null
wait "$EV_PID" 2>/dev/null
check "the stream starts with a hello line" sh -c "head -1 '$TMP/events' | grep -q '\"event\":\"hello\"'"
check "it has $gold's done state" grep -q "\"event\":\"state\",\"id\":\"$gold\",.*\"state\":\"done\"" "$TMP/events"
check "it has $xs's done state" grep -q "\"event\":\"state\",\"id\":\"$xs\",.*\"state\":\"done\"" "$TMP/events"
check "it has tile lines of both jobs" sh -c "grep -q '\"event\":\"tile\",\"id\":\"$gold\"' '$TMP/events' && grep -q '\"event\":\"tile\",\"id\":\"$xs\"' '$TMP/events'"

# --- maps as PNGs ---
for m in x s xs depth spp; do
    tcp "/v1/jobs/$xs/maps/$m.png" >/dev/null
    check "map $m: 200 image/png ($(status) $(ctype))" test "$(status) $(ctype)" = "200 image/png"
    check "map $m is a PNG" is_png "$TMP/body"
    check "map $m is 32x24 ($(png_size "$TMP/body"))" test "$(png_size "$TMP/body")" = 32x24
    cp "$TMP/body" "$TMP/map-$m.png"
done
check "x and s maps differ" sh -c "! cmp -s '$TMP/map-x.png' '$TMP/map-s.png'"
check "the map is kept in the job's folder" test -f "$STATE/jobs/$xs/map-x.png"
tcp "/v1/jobs/$xs/maps/x.png" >/dev/null
check "a second fetch answers the same bytes" cmp -s "$TMP/body" "$TMP/map-x.png"
tcp "/v1/jobs/$gold/maps/x.png" >/dev/null
check "a gold job has no X map: 404 (got $(status))" test "$(status)" = 404
tcp "/v1/jobs/$gold/maps/spp.png" >/dev/null
check "but a spp map: 200 (got $(status))" test "$(status)" = 200
tcp "/v1/jobs/$xs/maps/bogus.png" >/dev/null
check "an unknown map: 404 naming the maps (got $(status))" sh -c "test $(status) = 404 && grep -q 'depth.png' '$TMP/body'"
tcp "/v1/jobs/j-999999/maps/x.png" >/dev/null
check "an unknown job: 404 (got $(status))" test "$(status)" = 404

# --- compare ---
fetch_result "$gold" "$TMP/gold.exr"
fetch_result "$xs" "$TMP/xs.exr"
"$XSWORKER" compare "$TMP/gold.exr" "$TMP/xs.exr" --json >"$TMP/byhand.json"
r=$(tcp "/v1/compare?a=$gold&b=$xs")
check "compare: 200 (got $(status): $r)" test "$(status)" = 200
# Every metric of docs/API.md: a key missing from both answers must fail, not compare "" = "".
for k in mse rmse relmse psnr ssim flip_ldr flip_hdr flip_pixels_over sq_pixels_over vdp_mean \
    vdp_pixels_over_075 width height; do
    ours=$(printf '%s' "$r" | jget "metrics.$k")
    theirs=$(jget "$k" <"$TMP/byhand.json")
    check "compare's $k is xsworker compare's (${ours:-missing} vs ${theirs:-missing})" same_value "$ours" "$theirs"
done
check "gold against xs differ (flip_ldr > 0)" awk -v f="$(printf '%s' "$r" | jget metrics.flip_ldr)" 'BEGIN { exit !(f > 0) }'
tcp "$(printf '%s' "$r" | jget map)" >/dev/null
check "the ꟻLIP map: 200 PNG 32x24 ($(status) $(png_size "$TMP/body"))" \
    sh -c "test $(status) = 200 && test $(png_size "$TMP/body") = 32x24"
r=$(tcp "/v1/compare?a=$xs&b=$xs")
check "a job against itself: flip_ldr 0 and mse 0 ($r)" \
    test "$(printf '%s' "$r" | jget metrics.flip_ldr) $(printf '%s' "$r" | jget metrics.mse)" = "0 0"
tcp "/v1/compare?a=$gold" >/dev/null
check "compare without b: 400 naming b (got $(status))" sh -c "test $(status) = 400 && grep -q '\"field\":\"b\"' '$TMP/body'"
tcp "/v1/compare?a=$gold&b=j-999999" >/dev/null
check "compare with an unknown job: 404 (got $(status))" test "$(status)" = 404
write_scene wide
sed -i 's/"width": 32/"width": 40/' "$ROOT/wide.json"
wide=$(submit '{"scene_path": "wide.json", "render": {"mode": "gold", "max_spp": 2}}')
wait_state "$wide" done 120
tcp "/v1/compare?a=$gold&b=$wide" >/dev/null
check "compare of different films: 400 saying so (got $(status))" sh -c "test $(status) = 400 && grep -q 'films differ' '$TMP/body'"

# --- the study ---
new_session() { tcp -X POST -H 'Content-Type: application/json' --data-binary "$1" /v1/study/sessions; }
answer() { tcp -X POST -H 'Content-Type: application/json' --data-binary "{\"session\": $1, \"seq\": $2, \"choice\": $3, \"response_ms\": 700}" /v1/study/answers; }
s=$(new_session "{\"participant\": \"p1\", \"condition\": \"no_reference\", \"pairs\": [{\"scene\": \"a\", \"gold\": \"$gold\", \"test\": \"$xs\"}, {\"scene\": \"b\", \"gold\": \"$gold\", \"test\": \"$xs\"}, {\"scene\": \"c\", \"gold\": \"$gold\", \"test\": \"$xs\"}]}")
check "a session: 201 (got $(status): $s)" test "$(status)" = 201
sid=$(printf '%s' "$s" | jget session)
check "no reference image in the no_reference condition" test -z "$(printf '%s' "$s" | jget trials.0.reference)"
for k in 0 1 2; do
    imgs=$(printf '%s' "$s" | jget "trials.$k.images")
    check "trial $k shows the gold and the selective job (${imgs:-missing})" \
        test "$imgs" = "[\"$gold\",\"$xs\"]" -o "$imgs" = "[\"$xs\",\"$gold\"]"
done
# Answer "first" to every trial; correct when the first image is the selective one (worse).
expect=0
for k in 0 1 2; do
    first=$(printf '%s' "$s" | jget "trials.$k.images.0")
    [ "$first" = "$xs" ] && expect=$((expect + 1))
    answer "$sid" "$k" 0 >/dev/null
    check "answer $k: 200 (got $(status))" test "$(status)" = 200
done
answer "$sid" 1 1 >/dev/null
check "a second answer to one trial: 409 (got $(status))" test "$(status)" = 409
stored=$(tcp "/v1/study/sessions/$sid")
got=0
for k in 0 1 2; do
    c=$(printf '%s' "$stored" | jget "trials.$k.correct")
    check "stored trial $k is scored (${c:-missing})" test "$c" = true -o "$c" = false
    [ "$c" = true ] && got=$((got + 1))
    check "stored choice $k is 0" test "$(printf '%s' "$stored" | jget "trials.$k.choice")" = 0
done
check "stored correct answers ($got) = images shown ($expect)" test "$got" = "$expect"
new_session "{\"participant\": \"p2\", \"condition\": \"reference\", \"pairs\": [{\"scene\": \"a\", \"gold\": \"$gold\", \"test\": \"$xs\"}, {\"scene\": \"a\", \"gold\": \"$gold\", \"test\": \"$xs\"}]}" >/dev/null
check "a scene twice: 400 (got $(status))" sh -c "test $(status) = 400 && grep -q 'one trial per scene' '$TMP/body'"
new_session "{\"participant\": \"p1\", \"condition\": \"reference\", \"pairs\": [{\"scene\": \"d\", \"gold\": \"$gold\", \"test\": \"$xs\"}, {\"scene\": \"b\", \"gold\": \"$gold\", \"test\": \"$xs\"}]}" >/dev/null
check "p1 judged b already: 409 naming the pair (got $(status))" sh -c "test $(status) = 409 && grep -q 'pairs\[1\].scene' '$TMP/body' && grep -q 'already judged scene b' '$TMP/body'"
new_session "{\"participant\": \"p2\", \"condition\": \"sideways\", \"pairs\": [{\"scene\": \"a\", \"gold\": \"$gold\", \"test\": \"$xs\"}]}" >/dev/null
check "an unknown condition: 400 naming it (got $(status))" sh -c "test $(status) = 400 && grep -q '\"field\":\"condition\"' '$TMP/body'"
new_session "{\"participant\": \"p2\", \"condition\": \"reference\", \"pairs\": [{\"scene\": \"a\", \"gold\": \"$gold\", \"test\": \"$wide\"}]}" >/dev/null
check "a pair of different films: 400 (got $(status))" test "$(status)" = 400
answer 999999 0 0 >/dev/null
check "an answer to no session: 404 (got $(status))" test "$(status)" = 404

# The known table: 24 participants in the reference condition, 20 choosing the gold image.
for p in $(seq 24); do
    s=$(new_session "{\"participant\": \"t$p\", \"condition\": \"reference\", \"pairs\": [{\"scene\": \"t3\", \"gold\": \"$gold\", \"test\": \"$xs\"}]}")
    sid=$(printf '%s' "$s" | jget session)
    ref=$(printf '%s' "$s" | jget trials.0.reference)
    goldslot=0
    [ "$(printf '%s' "$s" | jget trials.0.images.1)" = "$ref" ] && goldslot=1
    if [ "$p" -le 20 ]; then answer "$sid" 0 "$goldslot" >/dev/null; else answer "$sid" 0 $((1 - goldslot)) >/dev/null; fi
done
res=$(tcp /v1/study/results)
row=$(printf '%s' "$res" | "$JSONTOOL" get rows | tr '}' '\n' | grep '"scene":"t3"')
check "t3: 24 answers, 20 correct ($row)" sh -c "printf '%s' '$row' | grep -q '\"n\":24,\"correct\":20,'"
chi2=$(printf '%s}' "$row" | sed 's/^,//' | jget chi2)
p=$(printf '%s}' "$row" | sed 's/^,//' | jget p)
check "t3 chi2 = 10.667 ($chi2)" awk -v c="$chi2" 'BEGIN { exit !(c > 10.6666 && c < 10.6667) }'
check "t3 p = 0.00109 ($p)" awk -v p="$p" 'BEGIN { exit !(p > 0.001090 && p < 0.001092) }'
check "results count every answer" test "$(printf '%s' "$res" | jget answers)" = 27
tcp /v1/study/results.csv >/dev/null
check "results.csv: text/csv ($(ctype))" test "$(ctype)" = text/csv
check "results.csv has the t3 row" grep -q '^t3,reference,24,20,83.3333,7.6073,10.666667,0.00109' "$TMP/body"
tcp /v1/study/answers.csv >/dev/null
check "answers.csv: a header and 27 answers" test "$(wc -l <"$TMP/body")" = 28
stop_xsd

# --- a version-2 database (before the study) opens: jobs kept, the study tables added ---
sqlite3 "$STATE/xsd.db" "DROP TABLE study_trials; DROP TABLE study_sessions; UPDATE schema_version SET version = 2;"
mkdir -p "$TMP/bench/q" "$TMP/webroot"
printf 'scene,method,max_spp,wall_s,flip_ldr\nballs_a,gold,1,0.5,0.2\n' >"$TMP/bench/q/curves.csv"
printf 'secret\n' >"$TMP/outside.txt"
printf 'secret\n' >"$TMP/outside.csv"
cp -r "$SRC/web/." "$TMP/webroot/"
ln -s "$TMP/outside.txt" "$TMP/webroot/leak.txt"
start_tcp --web-root "$TMP/webroot" --bench-dir "$TMP/bench"
tcp "/v1/jobs/$gold" >/dev/null
check "the old database's job is still there (got $(status))" test "$(status)" = 200
check "schema version 4" test "$(sqlite3 "$STATE/xsd.db" 'SELECT version FROM schema_version')" = 4
tcp /v1/study/results >/dev/null
check "the study tables are new and empty ($(cat "$TMP/body"))" grep -q '"answers":0' "$TMP/body"
anon /web/leak.txt
check "a symlink out of --web-root: 404 (got $(status))" sh -c "test $(status) = 404 && ! grep -q secret '$TMP/body'"
anon /web/app.css
check "--web-root serves its files (got $(status))" test "$(status)" = 200
r=$(tcp /v1/bench)
check "bench lists the CSV ($r)" test "$r" = '{"files":["q/curves.csv"]}'
tcp "/v1/bench/file?path=q/curves.csv" >/dev/null
check "bench file: the CSV ($(status))" cmp -s "$TMP/body" "$TMP/bench/q/curves.csv"
for bad in ../outside.csv ../outside.txt /etc/passwd q/../../outside.csv %2e%2e/outside.csv; do
    tcp "/v1/bench/file?path=$bad" >/dev/null
    check "bench path $bad refused (got $(status))" sh -c "test $(status) -ge 400 && ! grep -q secret '$TMP/body'"
done
stop_xsd

# --- a hung compare is killed after compare-timeout and answered 504 ---
# The wrapper worker sleeps for `compare` (recording its pid) and is the real one otherwise.
cat >"$TMP/slowworker" <<EOF
#!/bin/sh
if [ "\$1" = compare ]; then echo \$\$ >"$TMP/compare.pid"; exec sleep 300; fi
exec "$XSWORKER" "\$@"
EOF
chmod +x "$TMP/slowworker"
start_tcp --worker "$TMP/slowworker" --compare-timeout 1.5
t0=$(date +%s.%N)
tcp "/v1/compare?a=$gold&b=$xs" >/dev/null
t1=$(date +%s.%N)
check "a hung compare: 504 (got $(status): $(cat "$TMP/body"))" test "$(status)" = 504
check "its error code is timeout" grep -q '"code":"timeout"' "$TMP/body"
check "its message names compare-timeout and 1.5 s" grep -q 'within 1.5 s (compare-timeout)' "$TMP/body"
check "answered after 1.5 s and well before the sleep's 300 s ($t0 .. $t1)" \
    awk -v a="$t0" -v b="$t1" 'BEGIN { exit !(b - a >= 1.4 && b - a < 30) }'
check "the slow worker started (its pid was recorded)" test -s "$TMP/compare.pid"
sleep 0.2
check "the slow worker was killed" sh -c "! kill -0 $(cat "$TMP/compare.pid" 2>/dev/null || echo 999999) 2>/dev/null"
tcp "/v1/jobs/$gold" >/dev/null
check "xsd still answers after the timeout (got $(status))" test "$(status)" = 200
stop_xsd

finish
