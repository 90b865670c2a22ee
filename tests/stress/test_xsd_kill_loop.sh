#!/usr/bin/env bash
# kill -9 of xsd in a loop: 20 rounds, each starting the daemon on the same state folder,
# streaming submissions (four kinds of small job) and status requests at it while it renders,
# and killing it with SIGKILL after a random time. While the daemon is down, the loop
# sometimes damages a finished tile file of an unfinished job (bytes flipped in its middle,
# or the file cut short). A last daemon then runs everything to the end.
#
# Checked: every job that was answered 201 is listed, exactly once, and ends done with the
# bits of `xsworker render` of the same scene and settings; every listed job is either one of
# them or one whose submission got no answer because the daemon died under it (never one
# that was refused); no two listed jobs carry the same submission name.
# XS_KILL_ROUNDS (20) and XS_KILL_SEED (random) change the run.
. "$(dirname "$0")/stress_lib.sh"

rounds=${XS_KILL_ROUNDS:-20}
seed=${XS_KILL_SEED:-$$}
RANDOM=$seed
echo "kill loop: $rounds rounds, seed $seed"

kinds=(gold4 gold16 xs8 small256)
body_of() {
    case $1 in
    gold4) echo '"render": {"mode": "gold", "max_spp": 4}' ;;
    gold16) echo '"render": {"mode": "gold", "max_spp": 16}' ;;
    xs8) echo '"render": {"mode": "xs", "max_spp": 8}' ;;
    small256) echo '"render": {"mode": "gold", "max_spp": 256}' ;;
    esac
}
scene_of() { [ "$1" = small256 ] && echo small.json || echo tiny.json; }
reference "$ROOT/tiny.json" gold 4 "$TMP/ref-gold4.exr"
reference "$ROOT/tiny.json" gold 16 "$TMP/ref-gold16.exr"
reference "$ROOT/tiny.json" xs 8 "$TMP/ref-xs8.exr"
sed 's/"width": 16, "height": 12/"width": 48, "height": 32/' "$ROOT/tiny.json" >"$ROOT/small.json"
reference "$ROOT/small.json" gold 256 "$TMP/ref-small256.exr"

# submitter ROUND: submits a job every ~0.4 s and asks for the list and one job's status in
# between. Writes "try NAME" before each submission and "NAME KIND CODE ID" after it.
submitter() {
    local round=$1 k=0 name kind code id
    while :; do
        k=$((k + 1))
        name="r$round-$k"
        kind=${kinds[$((RANDOM % 4))]}
        echo "try $name" >>"$TMP/tries"
        code=$(curl -s --max-time 5 --unix-socket "$SOCK" -X POST -o "$TMP/sub.$round" \
            -w '%{http_code}' --data-binary \
            "{\"scene_path\": \"$(scene_of "$kind")\", \"name\": \"$name\", $(body_of "$kind")}" \
            http://xsd/v1/jobs 2>/dev/null)
        id=$(sed -n 's/.*"id":"\([^"]*\)".*/\1/p' "$TMP/sub.$round" 2>/dev/null)
        echo "$name $kind ${code:-000} ${id:--}" >>"$TMP/answers"
        curl -s --max-time 5 --unix-socket "$SOCK" -o /dev/null "http://xsd/v1/jobs?limit=5" 2>/dev/null
        [ -n "$id" ] && curl -s --max-time 5 --unix-socket "$SOCK" -o /dev/null "http://xsd/v1/jobs/$id" 2>/dev/null
        sleep 0.$((3 + RANDOM % 3))
    done
}

# damage_a_tile: while the daemon is down, damages one finished tile of a job that is not
# done, if there is one. Prints what it did.
damage_a_tile() {
    local f
    f=$(python3 - "$STATE" <<'EOF'
import glob, os, random, sqlite3, sys
state = sys.argv[1]
cands = []
for d in sorted(glob.glob(state + "/jobs/*/")):
    if os.path.exists(d + "result.exr"):
        continue
    cands += sorted(glob.glob(d + "tiles/tile-*.exr"))
if cands:
    print(random.choice(cands))
EOF
)
    [ -n "$f" ] || return 1
    local size
    size=$(stat -c %s "$f")
    if [ $((RANDOM % 2)) = 0 ]; then
        # Flip 8 bytes in the middle (pixel data or the offset table).
        python3 -c '
import sys
p = sys.argv[1]
b = bytearray(open(p, "rb").read())
m = len(b) // 2
for i in range(m, min(m + 8, len(b))):
    b[i] ^= 0x5A
open(p, "wb").write(b)' "$f"
        echo "flipped 8 bytes in the middle of $f ($size bytes)"
        count fault tile_bytes_flipped 1
    else
        head -c $((size / 2)) "$f" >"$TMP/cut" && cp "$TMP/cut" "$f"
        echo "cut $f to $((size / 2)) of $size bytes"
        count fault tile_truncated 1
    fi
}

: >"$TMP/tries"
: >"$TMP/answers"
kills=0
for round in $(seq "$rounds"); do
    start_xsd --workers 2 --max-jobs 2 --max-queue 1000 --lag-ms 0 --quiet
    submitter "$round" &
    sub=$!
    # A random moment: 0.3 .. 2.2 s into the round.
    sleep "$((RANDOM % 2)).$((3 + RANDOM % 7))"
    kill -KILL "$XSD_PID"
    wait "$XSD_PID" 2>/dev/null
    XSD_PID=
    kills=$((kills + 1))
    kill "$sub" 2>/dev/null
    wait "$sub" 2>/dev/null
    if [ $((round % 3)) = 0 ]; then
        damage_a_tile || true
    fi
done
count fault xsd_sigkill "$kills"

# The last daemon runs everything left.
start_xsd --workers 2 --max-jobs 2 --max-queue 1000 --lag-ms 0 --quiet
awk '$3 == 201 { print $4, $1, $2 }' "$TMP/answers" | sort >"$TMP/accepted"
n_acc=$(wc -l <"$TMP/accepted")
refused=$(awk '$3 != 201 && $3 != "000"' "$TMP/answers" | wc -l)
echo "accepted $n_acc, refused $refused, unanswered $(awk '$3 == "000"' "$TMP/answers" | wc -l)"
check "some jobs were accepted ($n_acc)" test "$n_acc" -ge 10
check "nothing was refused with a status (got $refused): $(awk '$3 != 201 && $3 != "000"' "$TMP/answers" | head -3)" \
    test "$refused" = 0

all_finished() {
    local n
    n=$(api GET '/v1/jobs?state=queued&state=prepass&state=rendering&state=stitching&state=paused&limit=1000000' |
        grep -o '"id":"' | wc -l)
    [ "$n" = 0 ]
}
check "every job finishes after the last restart" wait_until 240 all_finished

job_ids_listed | sort >"$TMP/listed"
n_listed=$(wc -l <"$TMP/listed")
dups=$(awk '{ print $2 }' "$TMP/listed" | sort | uniq -d | head -3)
check "no submission name is listed twice (duplicates: $dups)" test -z "$dups"
dup_ids=$(awk '{ print $1 }' "$TMP/listed" | sort | uniq -d | head -3)
check "no job id is listed twice ($dup_ids)" test -z "$dup_ids"
lost=0
while read -r id name kind; do
    if ! grep -q "^$id $name\$" "$TMP/listed"; then
        fail "accepted job $id ($name) is not listed as such"
        lost=$((lost + 1))
        continue
    fi
    st=$(job_state "$id")
    if [ "$st" != done ]; then
        fail "accepted job $id ($name, $kind) ended $st: $(api GET "/v1/jobs/$id")"
        lost=$((lost + 1))
        continue
    fi
    api GET "/v1/jobs/$id/result" >/dev/null
    if [ "$(status)" != 200 ]; then
        fail "result of $id answered $(status)"
        lost=$((lost + 1))
        continue
    fi
    cp "$TMP/body" "$TMP/got.exr"
    if ! "$EXRTOOL" same "$TMP/ref-$kind.exr" "$TMP/got.exr" >"$TMP/same.out" 2>&1 ||
        ! "$EXRTOOL" same "$TMP/got.exr" "$TMP/ref-$kind.exr" >>"$TMP/same.out" 2>&1; then
        fail "job $id ($name, $kind): not bit-identical to xsworker render: $(cat "$TMP/same.out")"
        lost=$((lost + 1))
    fi
done <"$TMP/accepted"
CHECKS=$((CHECKS + n_acc))
# Jobs listed but never answered 201: only submissions that died with the daemon.
extra=0
while read -r id name; do
    grep -q "^$id $name " "$TMP/accepted" && continue
    extra=$((extra + 1))
    CHECKS=$((CHECKS + 1))
    if ! grep -qx "try $name" "$TMP/tries" || grep -q "^$name [a-z0-9]* [1-9]" "$TMP/answers"; then
        fail "job $id ($name) is listed, but its submission was answered or never made"
    fi
done <"$TMP/listed"
echo "listed $n_listed: $n_acc accepted, $extra stored while the daemon died before answering"
count jobs accepted "$n_acc"
count jobs lost "$lost"
count jobs unanswered_but_stored "$extra"
stop_xsd
finish
