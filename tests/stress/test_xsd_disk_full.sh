#!/usr/bin/env bash
# The disk filling up while tiles are written. As root where `mount -t tmpfs` works, the state
# folder lives on a 6 MiB tmpfs that a filler file fills to the last block once the job's
# first tiles are done; elsewhere the workers get a file-size limit (--worker-max-file-size,
# RLIMIT_FSIZE) smaller than a tile. Either way the job must fail with an error that names the
# tile file and the cause (no space left / file too large), the daemon must keep answering,
# and once the space is back a retry of the job and a new job end done, bit-identical to
# `xsworker render`. XS_DISK_NO_TMPFS=1 forces the file-size limit.
# With the tmpfs, the store itself cannot record the failure while the disk is full: the API
# must still tell the truth from memory (daemon/persist_retry.h): the job reads failed (its
# answer and the list, filtered or not) while the database still says rendering, and
# /v1/health says degraded naming the store's error; once space is back, health is ok again,
# the database says failed, and a restarted xsd still answers failed.
. "$(dirname "$0")/stress_lib.sh"

DISK="$TMP/disk"
mounted=false
mkdir -p "$DISK"
if [ -z "${XS_DISK_NO_TMPFS:-}" ] && [ "$(id -u)" = 0 ] && mount -t tmpfs -o size=6m,mode=0700 xs-disk-full "$DISK" 2>/dev/null; then
    mounted=true
fi
cleanup_disk() {
    if [ -n "$XSD_PID" ] && kill -0 "$XSD_PID" 2>/dev/null; then
        kill -KILL "$XSD_PID" 2>/dev/null
        wait "$XSD_PID" 2>/dev/null
    fi
    XSD_PID=
    $mounted && umount "$DISK"
    xsd_cleanup
}
trap cleanup_disk EXIT
STATE="$DISK/state"

sed 's/"width": 16, "height": 12/"width": 48, "height": 32/' "$ROOT/tiny.json" >"$ROOT/small.json"
spp=$(light 256 64)
reference "$ROOT/small.json" gold "$spp" "$TMP/ref.exr"
JOB='{"scene_path": "small.json", "render": {"mode": "gold", "max_spp": '"$spp"'}}'

if $mounted; then
    echo "disk full: a 6 MiB tmpfs"
    start_xsd --workers 1 --tile-attempts 2 --lag-ms 0
    id=$(submit "$JOB")
    one_done() {
        local n
        n=$(api GET "/v1/jobs/$id" | jget tiles.done)
        [ -n "$n" ] && [ "$n" -ge 1 ]
    }
    check "a first tile is written" wait_until 60 one_done
    # Fill the disk to the last block.
    dd if=/dev/zero of="$DISK/filler" bs=4k 2>/dev/null
    check "the disk is full ($(df --output=avail "$DISK" | tail -1) KiB free)" \
        test "$(df --output=avail "$DISK" | tail -1)" -le 4
    want="No space left on device"
    kind=enospc
else
    echo "disk full: no tmpfs here; a file-size limit of 600 bytes on the workers instead"
    start_xsd --workers 1 --tile-attempts 2 --lag-ms 0 --worker-max-file-size 600
    id=$(submit "$JOB")
    want="File too large"
    kind=efbig
fi
if $mounted; then
    # With the state folder full the store may not take the failure yet: the daemon's log
    # says it first, and the daemon must keep answering meanwhile.
    failed_logged() { grep -q "job $id failed:" "$XSD_LOG"; }
    check "the job fails while the disk is full" wait_until 120 failed_logged
    # stored_state ID: the state in the database itself (a read works on a full disk).
    stored_state() {
        python3 -c 'import sqlite3, sys
db = sqlite3.connect("file:" + sys.argv[1] + "?mode=ro", uri=True)
print(db.execute("select state from jobs where id = ?", (int(sys.argv[2][2:]),)).fetchone()[0])' \
            "$STATE/xsd.db" "$1"
    }
    unstored() { grep -q "job $id: will keep trying to store it as failed" "$XSD_LOG"; }
    check "the store could not record the failure" unstored
    check "the database still says rendering ($(stored_state "$id"))" test "$(stored_state "$id")" = rendering
    h=$(api GET /v1/health)
    check "health answers with the disk full: $(status)" test "$(status)" = 200
    check "health says degraded while the store cannot keep up: $h" \
        test "$(printf '%s' "$h" | jget status)" = degraded
    check "... with the store's error as the reason: $h" grep -q "disk is full" <<<"$(printf '%s' "$h" | jget reason)"
    check "... naming the job: $h" grep -q "$id" <<<"$(printf '%s' "$h" | jget reason)"
    api GET "/v1/jobs/$id" >"$TMP/job-full"
    check "job status still answers with the disk full: $(status)" test "$(status)" = 200
    check "the job reads failed from memory with the disk full: $(cat "$TMP/job-full")" \
        test "$(jget state <"$TMP/job-full")" = failed
    check "... with its error" grep -q "No space left on device" <<<"$(jget error <"$TMP/job-full")"
    check "... and a finish time" test "$(jget finished <"$TMP/job-full")" != null
    listed() { api GET "/v1/jobs$1" | python3 -c '
import json, sys
print(" ".join(j["state"] for j in json.load(sys.stdin)["jobs"] if j["id"] == sys.argv[1]))' "$id"; }
    check "the list says failed ($(listed ''))" test "$(listed '')" = failed
    check "the list of failed jobs has it ($(listed '?state=failed'))" test "$(listed '?state=failed')" = failed
    check "the list of rendering jobs has not ($(listed '?state=rendering'))" test -z "$(listed '?state=rendering')"
    api POST "/v1/jobs/$id/retry" >"$TMP/retry-full"
    check "a retry before the failure is stored is refused: $(status) $(cat "$TMP/retry-full")" test "$(status)" = 409
    rm -f "$DISK/filler"
    # Space is back: the failure reaches the store (daemon/persist_retry.h; its waits are at
    # most 30 s) and health is ok again.
    health_ok() { [ "$(api GET /v1/health | jget status)" = ok ]; }
    check "health is ok again once the space is back: $(api GET /v1/health)" wait_until 60 health_ok
    check "the database now says failed ($(stored_state "$id"))" test "$(stored_state "$id")" = failed
    check "the job still reads failed" test "$(job_state "$id")" = failed
    stop_xsd
    start_xsd --workers 1 --tile-attempts 2 --lag-ms 0
    check "after a restart the job is still failed (stored): $(job_state "$id")" test "$(job_state "$id")" = failed
else
    wait_state "$id" failed 120
    h=$(api GET /v1/health)
    check "the daemon keeps serving: $h" test "$(printf '%s' "$h" | jget status)" = ok
fi
err=$(api GET "/v1/jobs/$id" | jget error)
check "the job's error names a tile file: $err" grep -q "tiles/tile-[0-9]*\.exr" <<<"$err"
check "the job's error gives the cause ($want): $err" grep -q "$want" <<<"$err"
count fault "disk_full_$kind" 1

# The space comes back (for the file-size limit: a daemon without it).
if ! $mounted; then
    stop_xsd
    start_xsd --workers 1 --tile-attempts 2 --lag-ms 0
    check "after the restart the job is still failed" test "$(job_state "$id")" = failed
fi
api POST "/v1/jobs/$id/retry" >"$TMP/retry"
check "retry once the space is back: 200 ($(cat "$TMP/retry"))" test "$(status)" = 200
wait_state "$id" done 120
fetch_result "$id" "$TMP/retried.exr"
same_bits "$TMP/ref.exr" "$TMP/retried.exr" "job retried after the disk was full"
id2=$(submit "$JOB")
wait_state "$id2" done 120
fetch_result "$id2" "$TMP/new.exr"
same_bits "$TMP/ref.exr" "$TMP/new.exr" "new job after the disk was full"
count jobs accepted 2
lost=0
for j in "$id" "$id2"; do [ "$(job_state "$j")" = done ] || lost=$((lost + 1)); done
count jobs lost "$lost"
stop_xsd
finish
