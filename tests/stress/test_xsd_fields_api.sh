#!/usr/bin/env bash
# The golden corpus of the daemon's JSON readers (issue 15): the status and body xsd answers
# to each request of hostile.py's sweep and of tests/data/fields/api_cases.txt (the bodies of
# PATCH priority, the study's sessions and answers, jobs and batches with note, duplicate and
# unknown keys), compared line for line with tests/data/fields/api.golden. 2xx answers other
# than 201 are compared by status only (they carry times); $TMP is written as $TMP.
#
# XS_GOLDEN_RECORD=FILE writes the answers to FILE instead (how api.golden is made).
. "$(dirname "$0")/stress_lib.sh"

DATA="$XS_SOURCE_ROOT/tests/data/fields"
start_xsd --workers 1 --max-body 1M --header-timeout 2 --idle-timeout 2 --lag-ms 0
# j-000001, done before the cases run, so that what they meet does not depend on timing.
id=$(submit '{"scene_path": "tiny.json", "render": {"mode": "gold", "max_spp": 1}}')
wait_state "$id" done 60

HOSTILE_DUMP="$TMP/hostile.dump" python3 "$(dirname "$0")/hostile.py" "$SOCK" "$ROOT" \
    >"$TMP/hostile" 2>&1
check "hostile.py ran ($(tail -1 "$TMP/hostile"))" test -s "$TMP/hostile.dump"

answers="$TMP/answers"
sed 's/^/hostile /' "$TMP/hostile.dump" >"$answers"
n=0
while IFS= read -r line; do
    case $line in '#'* | '') continue ;; esac
    n=$((n + 1))
    method=${line%% *}
    rest=${line#* }
    path=${rest%% *}
    body=${rest#* }
    printf '%b' "$body" >"$TMP/req"
    curl -s --max-time 30 --unix-socket "$SOCK" -X "$method" -H 'Content-Type: application/json' \
        --data-binary "@$TMP/req" -o "$TMP/resp" -w '%{http_code}' "http://xsd$path" >"$TMP/st"
    st=$(cat "$TMP/st")
    if [ "${st:0:1}" = 2 ] && [ "$st" != 201 ]; then
        printf 'case %d %s %s %s\n  %s\n' "$n" "$method" "$path" "$body" "$st" >>"$answers"
    else
        printf 'case %d %s %s %s\n  %s %s\n' "$n" "$method" "$path" "$body" "$st" \
            "$(tr '\n' ' ' <"$TMP/resp")" >>"$answers"
    fi
done <"$DATA/api_cases.txt"
stop_xsd

# The paths of this run's folders are not part of an answer.
sed -i "s|$TMP|\$TMP|g" "$answers"
if [ -n "${XS_GOLDEN_RECORD:-}" ]; then
    cp "$answers" "$XS_GOLDEN_RECORD"
    echo "recorded $(wc -l <"$answers") lines in $XS_GOLDEN_RECORD"
else
    CHECKS=$((CHECKS + 1))
    if ! diff -u "$DATA/api.golden" "$answers" >"$TMP/diff"; then
        fail "the answers differ from tests/data/fields/api.golden: $(head -60 "$TMP/diff")"
    fi
fi
finish
