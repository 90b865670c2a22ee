#!/usr/bin/env bash
# xsclient refuses to talk to a Unix socket whose folder someone else could have put it in
# (proto/sockdir_rule.h, the rule xsd applies before it listens): a squatter's fake daemon
# must get neither the job nor the token. The squatter is fake_xsd.py, which records every
# request: a refusal must leave its record empty, and a positive control in a safe folder
# shows the fake does answer.
#   default address ($XDG_RUNTIME_DIR/xsfarm, else /tmp/xsfarm-$UID): xsd's rule, i.e. no
#     symlink, owned by this user or root, not writable by everyone unless sticky
#   an address the user gave: any owner and symlinks pass; refused when everyone may write
#     the folder without the sticky bit, or, in a sticky one, when the socket is another's
# Another user's folder or socket needs root (chown); /tmp/xsfarm-$UID is a fixed path that
# test_client expects empty, so as root the test runs in a private mount namespace with its
# own /tmp (as test_xsd_defaults does); elsewhere those cases are skipped.
. "$(dirname "$0")/private_tmp.sh"
xs_private_tmp "$0" "$@"
[ "${1:-}" = --private-tmp ] && shift
. "$(dirname "$0")/lib.sh"

command -v python3 >/dev/null || { echo "SKIP: python3 is needed for the fake daemon"; exit 77; }
FAKE="$(cd "$(dirname "$0")" && pwd)/fake_xsd.py"
FAKE_PID=
trap '[ -n "$FAKE_PID" ] && kill "$FAKE_PID" 2>/dev/null; rm -rf "$TMP"' EXIT
UIDN=$(id -u)
echo "secret-token-123" >"$TMP/token"
chmod 600 "$TMP/token"

# squat SOCKET: a fake daemon on SOCKET recording into $TMP/rec (emptied first).
squat() {
    stop_squat
    rm -f "$1"
    : >"$TMP/rec"
    python3 "$FAKE" --record "$TMP/rec" --socket "$1" &
    FAKE_PID=$!
    local i
    for i in $(seq 200); do
        [ -S "$1" ] && return 0
        sleep 0.05
    done
    fail "the fake daemon did not start on $1"
}
stop_squat() {
    if [ -n "$FAKE_PID" ]; then
        kill "$FAKE_PID" 2>/dev/null
        wait "$FAKE_PID" 2>/dev/null
        FAKE_PID=
    fi
}
# nothing_sent WHAT: the squatter got no request at all.
nothing_sent() {
    CHECKS=$((CHECKS + 1))
    [ ! -s "$TMP/rec" ] || fail "$1: the squatter got a request: $(head -c 300 "$TMP/rec")"
}
# got_request WHAT: the positive control, the fake did get the request.
got_request() {
    CHECKS=$((CHECKS + 1))
    grep -q '"path": *"/v1/jobs' "$TMP/rec" || fail "$1: the fake daemon got no request"
}
# C [ENV...] -- ARGS: xsclient with no server nor token in the environment.
C() {
    local vars=()
    while [ "$1" != -- ]; do vars+=("$1"); shift; done
    shift
    env -u XSFARM_SERVER -u XSFARM_TOKEN_FILE -u XDG_RUNTIME_DIR "${vars[@]}" "$XSCLIENT" "$@"
}
printf '{"film": {"width": 8, "height": 8}, "camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "fov_deg": 40}}\n' \
    >"$TMP/scene.json"

# ---- the default address under XDG_RUNTIME_DIR: xsd's own rule ----
XDG="$TMP/xdg"
mkdir -p "$XDG" "$TMP/elsewhere"
chmod 0755 "$TMP/elsewhere"
ln -s "$TMP/elsewhere" "$XDG/xsfarm"
squat "$TMP/elsewhere/xsd.sock"
expect_exit 3 "$XDG/xsfarm, the socket's folder, is not a folder (a symlink?)" \
    "default socket in a symlinked folder is refused" \
    C XDG_RUNTIME_DIR="$XDG" -- --token-file "$TMP/token" submit "$TMP/scene.json"
nothing_sent "default socket in a symlinked folder"
CHECKS=$((CHECKS + 1))
grep -qF "refusing to talk to the daemon at unix:$XDG/xsfarm/xsd.sock, nothing sent" "$TMP/err" ||
    fail "the refusal names the address: $(cat "$TMP/err")"
# The same socket named explicitly through the symlink: the user chose that path.
expect_ok "--server through a symlinked folder is the user's choice" \
    C -- --server "unix:$XDG/xsfarm/xsd.sock" list
got_request "--server through a symlinked folder"
rm "$XDG/xsfarm"
mkdir -m 0755 "$XDG/xsfarm"
squat "$XDG/xsfarm/xsd.sock"
chmod 0777 "$XDG/xsfarm"
expect_exit 3 "$XDG/xsfarm, the socket's folder, is writable by everyone (mode 777)" \
    "default socket in a world-writable folder is refused" \
    C XDG_RUNTIME_DIR="$XDG" -- --token-file "$TMP/token" list
nothing_sent "default socket in a world-writable folder"
chmod 0775 "$XDG/xsfarm"
expect_ok "default socket in a group-writable folder of ours" C XDG_RUNTIME_DIR="$XDG" -- list
got_request "default socket in a group-writable folder of ours"

# ---- an explicit address ----
mkdir "$TMP/shared"
chmod 0777 "$TMP/shared"
squat "$TMP/shared/xsd.sock"
expect_exit 3 "$TMP/shared, the socket's folder, is writable by everyone (mode 777): anyone could replace the socket; run chmod o-w $TMP/shared" \
    "--server in a world-writable folder is refused" \
    C -- --server "unix:$TMP/shared/xsd.sock" --token-file "$TMP/token" list
nothing_sent "--server in a world-writable folder"
expect_exit 3 "is writable by everyone (mode 777)" "XSFARM_SERVER in a world-writable folder is refused" \
    C XSFARM_SERVER="$TMP/shared/xsd.sock" -- list
nothing_sent "XSFARM_SERVER in a world-writable folder"
# submit --wait follows the job through the same check on every connection: refused at once.
expect_exit 3 "is writable by everyone" "submit --wait in a world-writable folder is refused" \
    timeout 20 "$XSCLIENT" --server "unix:$TMP/shared/xsd.sock" submit "$TMP/scene.json" --wait
nothing_sent "submit --wait in a world-writable folder"
chmod 1777 "$TMP/shared"
expect_ok "--server in a sticky folder, our own socket" C -- --server "unix:$TMP/shared/xsd.sock" list
got_request "--server in a sticky folder, our own socket"

# ---- another user's folder or socket (root: chown) ----
if [ "$UIDN" = 0 ]; then
    chown 65534 "$TMP/shared/xsd.sock"
    : >"$TMP/rec"
    expect_exit 3 "$TMP/shared/xsd.sock belongs to uid 65534, not to this user 0, in $TMP/shared, a folder everyone may write" \
        "--server: another user's socket in a sticky folder is refused" \
        C -- --server "unix:$TMP/shared/xsd.sock" --token-file "$TMP/token" list
    nothing_sent "another user's socket in a sticky folder"
    chmod 0755 "$TMP/shared"
    chown 65534 "$TMP/shared"
    expect_ok "--server in another user's folder (a shared daemon's, as /run/xsfarm)" \
        C -- --server "unix:$TMP/shared/xsd.sock" list
    got_request "--server in another user's folder"
    squat "$XDG/xsfarm/xsd.sock"
    chown 65534 "$XDG/xsfarm"
    expect_exit 3 "$XDG/xsfarm, the socket's folder, belongs to uid 65534, not to this user 0" \
        "default socket in another user's folder is refused" \
        C XDG_RUNTIME_DIR="$XDG" -- --token-file "$TMP/token" list
    nothing_sent "default socket in another user's folder"
else
    echo "skipped: another user's folder or socket (needs root)"
fi

# ---- the squatter's case: /tmp/xsfarm-$UID made by someone else, the real daemon not running ----
if [ -n "$PRIVATE_TMP" ]; then
    tdir="/tmp/xsfarm-$UIDN"
    mkdir -m 0755 "$tdir"
    squat "$tdir/xsd.sock"
    chown 65534 "$tdir" "$tdir/xsd.sock"
    expect_exit 3 "$tdir, the socket's folder, belongs to uid 65534, not to this user $UIDN" \
        "a squatted /tmp/xsfarm-\$UID is refused" \
        C -- --token-file "$TMP/token" submit "$TMP/scene.json" --wait
    nothing_sent "a squatted /tmp/xsfarm-\$UID"
    chown "$UIDN" "$tdir"
    expect_ok "/tmp/xsfarm-\$UID of our own" C -- list
    got_request "/tmp/xsfarm-\$UID of our own"
else
    echo "skipped: a squatted /tmp/xsfarm-\$UID (needs root and unshare for a private /tmp)"
fi
stop_squat
finish
