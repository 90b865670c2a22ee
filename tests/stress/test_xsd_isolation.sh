#!/usr/bin/env bash
# Isolation of workers (daemon/isolation.h): the limits xsd sets reach the worker before its
# first instruction (a worker script records /proc/self/limits); the CPU limit kills a worker
# that spins past it, and the job fails naming the signal; as root with --worker-user nobody
# the workers run as nobody, the job folder is theirs, the state folder is not listable by
# others, and the job still equals `xsworker render` bit for bit, wherever the checkout lives
# (the worker is copied to a folder nobody can reach: a checkout under a 0700 folder must not
# matter). xsd refuses to start, naming the path, when worker-user cannot execute the worker
# or enter the state folder (a 0700 folder on the way, a worker only its owner may run). Bad
# worker-user values and token files readable by group or others stop xsd at start-up.
. "$(dirname "$0")/stress_lib.sh"

asan=false
ldd "$XSD" 2>/dev/null | grep -q libasan && asan=true

# 1. Limits as the worker sees them.
cat >"$TMP/record.sh" <<SH
#!/bin/sh
cat /proc/self/limits >"$TMP/limits.\$\$"
id -u >"$TMP/uid.\$\$"
exec "$XSWORKER" "\$@"
SH
chmod 755 "$TMP/record.sh"
as_flag=(--worker-max-memory 8G)
$asan && as_flag=()
start_xsd --workers 2 --worker "$TMP/record.sh" --worker-max-files 64 --worker-cpu-seconds 900 \
    --worker-max-file-size 64M "${as_flag[@]}"
id=$(submit '{"scene_path": "tiny.json", "render": {"mode": "gold", "max_spp": 4}}')
wait_state "$id" done 60
lim=$(ls "$TMP"/limits.* | head -1)
check "a worker recorded its limits" test -s "$lim"
lim_of() { awk -v k="$1" 'index($0, k) == 1 { $0 = substr($0, length(k) + 1); print $1, $2 }' "$lim"; }
check "open files 64 ($(lim_of 'Max open files'))" test "$(lim_of 'Max open files')" = "64 64"
check "CPU time 900 s, hard 905 ($(lim_of 'Max cpu time'))" test "$(lim_of 'Max cpu time')" = "900 905"
check "file size 64 MiB ($(lim_of 'Max file size'))" test "$(lim_of 'Max file size')" = "67108864 67108864"
check "no core dumps ($(lim_of 'Max core file size'))" test "$(lim_of 'Max core file size')" = "0 0"
if ! $asan; then
    check "address space 8 GiB ($(lim_of 'Max address space'))" \
        test "$(lim_of 'Max address space')" = "8589934592 8589934592"
fi
stop_xsd
rm -f "$TMP"/limits.* "$TMP"/uid.*

# 2. The CPU limit is enforced: a worker that spins is stopped by SIGXCPU.
cat >"$TMP/spin.sh" <<SH
#!/bin/sh
[ "\$1" = serve ] || exec "$XSWORKER" "\$@"
echo '{"event":"ready","pid":'\$\$',"width":16,"height":12}'
read -r line
exec python3 -c 'while True: pass'
SH
chmod 755 "$TMP/spin.sh"
start_xsd --workers 1 --worker "$TMP/spin.sh" --worker-cpu-seconds 1 --tile-attempts 2
id=$(submit '{"scene_path": "tiny.json", "render": {"mode": "gold", "max_spp": 4}}')
wait_state "$id" failed 60
err=$(api GET "/v1/jobs/$id" | jget error)
check "the CPU limit killed the spinning worker: $err" grep -q "signal 24\|CPU time limit" <<<"$err"
count fault worker_cpu_limit 2
stop_xsd

# 3. worker-user: workers run as nobody.
if [ "$(id -u)" = 0 ] && id nobody >/dev/null 2>&1; then
    chmod 711 "$TMP"
    chmod 755 "$ROOT"
    chmod 644 "$ROOT"/*.json
    # The build's xsworker may sit in a folder nobody cannot enter (a checkout under a 0700
    # folder): the workers run a copy in a folder they can reach.
    mkdir -m 755 "$TMP/bin"
    cp "$XSWORKER" "$TMP/bin/xsworker"
    chmod 755 "$TMP/bin/xsworker"
    sed -i "s|exec \"$XSWORKER\"|exec \"$TMP/bin/xsworker\"|" "$TMP/record.sh"
    check "the worker script runs the copy" grep -q "exec \"$TMP/bin/xsworker\"" "$TMP/record.sh"

    # 3a. Refusals before the loop starts: a worker in a 0700 folder, a worker only root may
    # run, a state folder inside a 0700 folder. Exit 1, the path and the cause named, no
    # daemon left listening.
    mkdir -m 700 "$TMP/private"
    cp "$XSWORKER" "$TMP/private/xsworker"
    cp "$XSWORKER" "$TMP/bin/xsworker-root-only"
    chmod 700 "$TMP/bin/xsworker-root-only"
    refused() { # WHAT NEEDLE FLAGS...: xsd must refuse to start, saying NEEDLE
        local what=$1 needle=$2
        shift 2
        timeout 20 "$XSD" --socket "$SOCK" --state "$STATE" --scene-root "$ROOT" --worker-user nobody \
            "$@" >"$TMP/out" 2>&1
        local rc=$?
        check "$what: xsd exits non-zero (exit $rc): $(cat "$TMP/out")" test "$rc" != 0 -a "$rc" != 124
        check "$what: the message names the path and the cause: $(cat "$TMP/out")" grep -qF -- "$needle" "$TMP/out"
        check "$what: no socket is left" test ! -S "$SOCK"
    }
    refused "a worker inside a 0700 folder" \
        "--worker: worker-user 'nobody' cannot reach $TMP/private/xsworker: it cannot enter the folder $TMP/private (mode 0700, owner root): Permission denied" \
        --worker "$TMP/private/xsworker"
    refused "a worker only root may execute" \
        "--worker: worker-user 'nobody' cannot execute $TMP/bin/xsworker-root-only (mode 0700, owner root): Permission denied" \
        --worker "$TMP/bin/xsworker-root-only"
    timeout 20 "$XSD" --socket "$SOCK" --state "$TMP/private/state" --scene-root "$ROOT" \
        --worker-user nobody --worker "$TMP/bin/xsworker" >"$TMP/out" 2>&1
    rc=$?
    check "a state folder inside a 0700 folder: exit $rc: $(cat "$TMP/out")" test "$rc" != 0 -a "$rc" != 124
    check "... naming it: $(cat "$TMP/out")" grep -qF -- "--state: worker-user 'nobody' cannot reach $TMP/private/state: it cannot enter the folder $TMP/private (mode 0700, owner root)" "$TMP/out"
    mkdir -m 700 "$TMP/scenes-private"
    refused "a scene root nobody cannot read" \
        "--scene-root: worker-user 'nobody' cannot read $TMP/scenes-private (mode 0700, owner root)" \
        --worker "$TMP/bin/xsworker" --scene-root "$TMP/scenes-private"
    count isolation unreachable_paths_refused 4

    # 3b. The job renders as nobody.
    start_xsd --workers 2 --worker "$TMP/record.sh" --worker-user nobody
    chmod 733 "$TMP" # the limits script of workers running as nobody writes here
    reference "$ROOT/tiny.json" xs 8 "$TMP/ref-xs.exr"
    id=$(submit '{"scene_path": "tiny.json", "render": {"mode": "xs", "max_spp": 8}}')
    wait_state "$id" done 60
    fetch_result "$id" "$TMP/user.exr"
    same_bits "$TMP/ref-xs.exr" "$TMP/user.exr" "job rendered by workers running as nobody"
    uids=$(cat "$TMP"/uid.* | sort -u | tr '\n' ' ')
    check "every worker ran as nobody (uids: $uids)" test "$uids" = "$(id -u nobody) "
    check "the job folder belongs to nobody" test "$(stat -c %U "$STATE/jobs/$id")" = nobody
    check "the state folder is not listable by others ($(stat -c %a "$STATE"))" \
        test "$(stat -c %a "$STATE")" = 711
    check "the database stays the daemon's" test "$(stat -c %U "$STATE/xsd.db")" = root
    stop_xsd
    chmod 700 "$TMP"
else
    echo "not root or no user nobody: the worker-user part is skipped"
fi

# 4. Start-up refusals.
"$XSD" --socket "$SOCK" --state "$STATE" --worker-user no-such-user-xs >"$TMP/out" 2>&1
check "an unknown worker-user is refused (exit $?)" grep -q "worker-user: no such user 'no-such-user-xs'" "$TMP/out"
if [ "$(id -u)" = 0 ]; then
    "$XSD" --socket "$SOCK" --state "$STATE" --worker-user root >"$TMP/out" 2>&1
    check "worker-user root is refused" grep -q "worker-user: 'root' is root" "$TMP/out"
fi
printf 'secret-token-123\n' >"$TMP/token"
for mode in 640 604 660 666; do
    chmod "$mode" "$TMP/token"
    "$XSD" --socket "$SOCK" --state "$STATE" --listen 127.0.0.1:0 --token-file "$TMP/token" >"$TMP/out" 2>&1
    rc=$?
    check "a token file of mode $mode is refused (exit $rc)" test "$rc" = 2
    check "... saying why" grep -q "readable or writable by group or others (mode $mode)" "$TMP/out"
done
count isolation token_modes_refused 4
chmod 600 "$TMP/token"
start_xsd --listen 127.0.0.1:0 --token-file "$TMP/token"
check "a token file of mode 600 is accepted" kill -0 "$XSD_PID"
stop_xsd
finish
