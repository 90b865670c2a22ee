#!/usr/bin/env bash
# Crash test of xsd's atomic writes: the daemon is killed (SIGKILL, by the test hook
# XS_TEST_KILL_AFTER_WRITE of proto/fsutil.h) right after each file it writes for a job, one
# kill per restart, in the order a job writes them: scene.json, render.json and job.json of the
# job folder (at submission, then rebuilt on resume), the prepass cache entry, result.exr and
# preview.png (the stitch). After each kill the file must be there, complete and parseable,
# with no temporary file beside it; after the last restart the job must finish with the same
# bits as `xsworker render`. A kill is a process crash only: the page cache survives it, so
# this shows what the daemon does with files written just before it died; that the write
# order also survives a power cut is tests/unit/test_fsutil.c's part.
. "$(dirname "$0")/xsd_lib.sh"

reference "$ROOT/scene.json" xs 4 "$TMP/ref.exr"

# launch_xsd TARGET: xsd in the background with the hook armed for paths containing TARGET.
launch_xsd() {
    XS_TEST_KILL_AFTER_WRITE=$1 "$XSD" --socket "$SOCK" --state "$STATE" --scene-root "$ROOT" \
        --workers 2 >>"$XSD_LOG" 2>&1 &
    XSD_PID=$!
}

# killed_after TARGET: waits for the daemon to die by SIGKILL after writing TARGET.
killed_after() {
    local target=$1 i rc
    CHECKS=$((CHECKS + 1))
    for i in $(seq 1200); do
        kill -0 "$XSD_PID" 2>/dev/null || break
        sleep 0.05
    done
    if kill -0 "$XSD_PID" 2>/dev/null; then
        fail "xsd is still running 60 s after it was armed for $target: $(tail -5 "$XSD_LOG")"
        kill -KILL "$XSD_PID"
    fi
    wait "$XSD_PID"
    rc=$?
    XSD_PID=
    [ "$rc" = 137 ] || fail "xsd exited $rc, wanted a SIGKILL after $target: $(tail -5 "$XSD_LOG")"
    local said
    said=$(grep "XS_TEST_KILL_AFTER_WRITE: " "$XSD_LOG" | tail -1)
    check "xsd was killed right after writing $target: $said" \
        grep -qF -- "$target" <<<"$said"
}

# no_temporaries DIR: no temporary file of an atomic write is left in DIR.
no_temporaries() {
    local left
    left=$(find "$1" -maxdepth 1 -name '*.tmp.*' | head -3)
    check "no temporary file left in $1: $left" test -z "$left"
}

# The first kill comes while the daemon answers the submission: the job is committed to the
# store before its folder is written, so it is there after the restart although the client
# heard no answer.
launch_xsd scene.json
for i in $(seq 200); do
    curl -s --max-time 2 --unix-socket "$SOCK" http://xsd/v1/health >/dev/null 2>&1 && break
    sleep 0.05
done
api POST /v1/jobs -H 'Content-Type: application/json' \
    --data-binary '{"scene_path": "scene.json", "render": {"mode": "xs", "max_spp": 4}}' >/dev/null
killed_after scene.json
dir=$(find "$STATE/jobs" -mindepth 1 -maxdepth 1 -type d | head -1)
check "the job folder exists" test -n "$dir"
check "scene.json is complete: $(head -c 200 "$dir/scene.json")" \
    test "$("$JSONTOOL" get film.width <"$dir/scene.json")" = 32
no_temporaries "$dir"

# On restart the daemon finds the folder incomplete and writes it again, file by file.
launch_xsd render.json
killed_after render.json
check "render.json is complete: $(cat "$dir/render.json")" \
    test "$("$JSONTOOL" get max_spp <"$dir/render.json")" = 4
no_temporaries "$dir"

launch_xsd job.json
killed_after job.json
check "job.json is complete: $(head -c 200 "$dir/job.json")" \
    test "$("$JSONTOOL" get render.max_spp <"$dir/job.json")" = 4
no_temporaries "$dir"

# The prepass runs in a worker, which writes maps.exr; the daemon then copies it into its
# cache.
launch_xsd /cache/
killed_after /cache/
entry=$(find "$STATE/cache" -name '*.exr' | head -1)
check "the cache entry is there" test -n "$entry"
check "the cache entry is a whole maps image" "$EXRTOOL" stat "$entry"
check "the cache entry has the X-map" grep -q "channel xs.X " <("$EXRTOOL" stat "$entry")
no_temporaries "$STATE/cache"

# The stitch writes result.exr, then preview.png; a kill after the first leaves the job
# stitching, and the restart stitches again.
launch_xsd result.exr
killed_after result.exr
check "result.exr is a whole image" "$EXRTOOL" image "$dir/result.exr"
same_bits "$TMP/ref.exr" "$dir/result.exr" "result.exr written just before the kill"
no_temporaries "$dir"

launch_xsd preview.png
killed_after preview.png
check "preview.png is the whole preview of result.exr" \
    "$EXRTOOL" preview "$dir/result.exr" "$dir/preview.png" 0
no_temporaries "$dir"

# Unarmed, the daemon finishes the job.
start_xsd --workers 2
id=$(api GET /v1/jobs | jget jobs.0.id)
check "the job submitted before the first kill is listed" test -n "$id"
wait_state "$id" done 120
fetch_result "$id" "$TMP/result.exr"
same_bits "$TMP/ref.exr" "$TMP/result.exr" "job killed after each of its writes"
stop_xsd
finish
