#!/usr/bin/env bash
# xsd with no --socket, --state or --scene-root, as README.md and deploy/README.md document it:
#   socket  $XDG_RUNTIME_DIR/xsfarm/xsd.sock, else /tmp/xsfarm-$UID/xsd.sock (mode 0600, in a
#           0700 folder)
#   state   $XDG_STATE_HOME/xsfarm, else $HOME/.local/state/xsfarm, else /tmp/xsfarm-$UID/state
#   scenes  the folder xsd starts in; workers: one per core
# and xsclient with no --server finds the daemon at the same default, submits, waits, fetches
# the same bits as `xsworker render`. HOME and the XDG variables point into the test's temp
# folder. The /tmp fallbacks are fixed paths other tests probe (test_client expects nothing on
# /tmp/xsfarm-$UID/xsd.sock), so as root the whole test runs in a private mount namespace with
# its own /tmp; elsewhere those two cases are skipped.
. "$(dirname "$0")/private_tmp.sh"
xs_private_tmp "$0" "$@"
[ "${1:-}" = --private-tmp ] && shift
. "$(dirname "$0")/xsd_lib.sh"

UIDN=$(id -u)
HOME_T="$TMP/home"
RUN_T="$TMP/run"
XSTATE_T="$TMP/xdg-state"
mkdir -p "$HOME_T"
reference "$ROOT/scene.json" xs 4 "$TMP/ref.exr"

# as [-u NAME]... -- CMD...: runs CMD in $ROOT with HOME and the XDG folders of the test, less
# the ones named by -u, never with XSFARM_SERVER or a token file. as_exec replaces the shell
# it runs in by CMD: `as_exec ... &` leaves CMD's own pid in $!.
as() { (as_exec "$@"); }
as_exec() {
    local unset=" " vars=() v
    while [ "$1" != -- ]; do
        [ "$1" = -u ] && unset+="$2 "
        shift 2
    done
    shift
    for v in HOME="$HOME_T" XDG_RUNTIME_DIR="$RUN_T" XDG_STATE_HOME="$XSTATE_T"; do
        [[ $unset == *" ${v%%=*} "* ]] || vars+=("$v")
    done
    cd "$ROOT" && exec env -u XSFARM_SERVER -u XSFARM_TOKEN_FILE -u HOME -u XDG_RUNTIME_DIR \
        -u XDG_STATE_HOME "${vars[@]}" "$@"
}

# start_default [-u NAME]...: xsd with no flags at all, ready when xsclient's default answers.
start_default() {
    : >"$XSD_LOG"
    as_exec "$@" -- "$XSD" >>"$XSD_LOG" 2>&1 &
    XSD_PID=$!
    local i
    for i in $(seq 200); do
        as "$@" -- "$XSCLIENT" list >/dev/null 2>&1 && return 0
        kill -0 "$XSD_PID" 2>/dev/null || break
        sleep 0.05
    done
    fail "xsd with defaults ($*) does not answer xsclient's default server: $(tail -3 "$XSD_LOG")"
    return 1
}

mode_of() { stat -c %a "$1" 2>/dev/null; }

# ---- XDG_RUNTIME_DIR and XDG_STATE_HOME set ----
start_default
sock="$RUN_T/xsfarm/xsd.sock"
check "socket at \$XDG_RUNTIME_DIR/xsfarm/xsd.sock: $(grep listening "$XSD_LOG")" test -S "$sock"
check "socket mode 0600 (is $(mode_of "$sock"))" test "$(mode_of "$sock")" = 600
check "socket folder mode 0700 (is $(mode_of "$RUN_T/xsfarm"))" test "$(mode_of "$RUN_T/xsfarm")" = 700
check "queue at \$XDG_STATE_HOME/xsfarm/xsd.db" test -s "$XSTATE_T/xsfarm/xsd.db"
check "state folder mode 0700 (is $(mode_of "$XSTATE_T/xsfarm"))" test "$(mode_of "$XSTATE_T/xsfarm")" = 700
check "nothing written under \$HOME when XDG_STATE_HOME is set" test -z "$(ls -A "$HOME_T")"
check "scene root is the folder xsd starts in" grep -qF "scene root $ROOT" "$XSD_LOG"
check "one worker per core ($(nproc))" grep -qF "$(nproc) workers per job" "$XSD_LOG"
as -- "$XSCLIENT" --help >"$TMP/help" 2>&1
check "xsclient --help names the same default socket" grep -qF "unix:$sock" "$TMP/help"
expect_exit 1 "another daemon is already listening on $sock" "a second xsd on the default socket refuses" \
    as -- timeout 10 "$XSD"

as -- "$XSCLIENT" submit --scene-path scene.json --mode xs --max-spp 4 -o "$TMP/a.exr" \
    >"$TMP/id" 2>"$TMP/submit.err"
rc=$?
check "xsclient submit through the default socket: exit $rc, $(tail -2 "$TMP/submit.err")" test "$rc" = 0
id=$(cat "$TMP/id")
check "job id printed ($id)" test -n "$id"
same_bits "$TMP/ref.exr" "$TMP/a.exr" "job submitted through the default socket"
check "the job's folder is under the default state ($XSTATE_T/xsfarm/jobs/$id)" \
    test -d "$XSTATE_T/xsfarm/jobs/$id"
stop_xsd
check "socket removed at exit" test ! -e "$sock"

# A socket folder everyone may write is refused whatever the path; a sticky one (as /tmp) is
# not, nor a group-writable one (user private groups, umask 002).
mkdir "$TMP/shared"
chmod 0777 "$TMP/shared"
expect_exit 1 "is writable by everyone (mode 777)" "--socket in a world-writable folder is refused" \
    as -- timeout 10 "$XSD" --socket "$TMP/shared/xsd.sock"
chmod 1777 "$TMP/shared"
start_xsd_sticky() {
    as_exec -- "$XSD" --socket "$TMP/shared/xsd.sock" >>"$XSD_LOG" 2>&1 &
    XSD_PID=$!
    check "xsd accepts a socket in a folder of mode $(mode_of "$TMP/shared")" \
        wait_until 10 test -S "$TMP/shared/xsd.sock"
    stop_xsd
}
start_xsd_sticky
chmod 0775 "$TMP/shared"
start_xsd_sticky

# ---- no XDG_STATE_HOME: $HOME/.local/state/xsfarm, a queue of its own ----
start_default -u XDG_STATE_HOME
check "queue at \$HOME/.local/state/xsfarm/xsd.db" test -s "$HOME_T/.local/state/xsfarm/xsd.db"
as -u XDG_STATE_HOME -- "$XSCLIENT" list --json >"$TMP/list" 2>&1
check "that queue is another one (no $id in it): $(cat "$TMP/list")" test -z "$(grep -F "$id" "$TMP/list")"
stop_xsd

# ---- XDG_STATE_HOME again: the same durable queue after a restart ----
start_default
as -- "$XSCLIENT" status "$id" --json >"$TMP/status" 2>&1
check "job $id still done in the default queue after a restart: $(cat "$TMP/status")" \
    test "$(jget state <"$TMP/status")" = done
as -- "$XSCLIENT" fetch "$id" -o "$TMP/again.exr" >/dev/null 2>&1
same_bits "$TMP/ref.exr" "$TMP/again.exr" "result fetched after a restart on the default state"
stop_xsd

# ---- no XDG_RUNTIME_DIR, XDG_STATE_HOME or HOME: everything under /tmp/xsfarm-$UID ----
if [ -n "$PRIVATE_TMP" ]; then
    tdir="/tmp/xsfarm-$UIDN"
    # Anyone can create /tmp/xsfarm-$UID first: xsd must not put its socket in a folder
    # another user owns or may write (sockdir.h).
    mkdir -m 0777 "$tdir"
    chown 65534 "$tdir"
    expect_exit 1 "belongs to uid 65534" "a /tmp/xsfarm-\$UID of another user is refused" \
        as -u XDG_RUNTIME_DIR -- timeout 10 "$XSD" --state "$TMP/squat-state"
    chown "$UIDN" "$tdir"
    expect_exit 1 "is writable by everyone (mode 777)" "a world-writable /tmp/xsfarm-\$UID is refused" \
        as -u XDG_RUNTIME_DIR -- timeout 10 "$XSD" --state "$TMP/squat-state"
    rmdir "$tdir"
    ln -s "$TMP" "$tdir"
    expect_exit 1 "is not a folder (a symlink?)" "a symlink /tmp/xsfarm-\$UID is refused" \
        as -u XDG_RUNTIME_DIR -- timeout 10 "$XSD" --state "$TMP/squat-state"
    rm "$tdir"
    start_default -u XDG_RUNTIME_DIR -u XDG_STATE_HOME -u HOME
    check "socket at /tmp/xsfarm-\$UID/xsd.sock: $(grep listening "$XSD_LOG")" test -S "$tdir/xsd.sock"
    check "socket mode 0600 (is $(mode_of "$tdir/xsd.sock"))" test "$(mode_of "$tdir/xsd.sock")" = 600
    # Not 0700: the state folder inside must stay reachable for a --worker-user.
    check "/tmp/xsfarm-\$UID is ours and only we write it ($(stat -c '%u %a' "$tdir"))" \
        test "$(stat -c '%u %a' "$tdir")" = "$UIDN 755"
    check "queue at /tmp/xsfarm-\$UID/state/xsd.db" test -s "$tdir/state/xsd.db"
    as -u XDG_RUNTIME_DIR -u XDG_STATE_HOME -u HOME -- "$XSCLIENT" submit --scene-path scene.json \
        --mode xs --max-spp 4 -o "$TMP/b.exr" >/dev/null 2>"$TMP/submit.err"
    rc=$?
    check "xsclient submit through /tmp/xsfarm-\$UID/xsd.sock: exit $rc, $(tail -2 "$TMP/submit.err")" \
        test "$rc" = 0
    same_bits "$TMP/ref.exr" "$TMP/b.exr" "job submitted through the /tmp default socket"
    stop_xsd
else
    echo "skipped: the /tmp/xsfarm-\$UID defaults (needs root and unshare for a private /tmp)"
fi
finish
