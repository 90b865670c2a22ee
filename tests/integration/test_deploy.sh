#!/usr/bin/env bash
# Deployment: `systemd-analyze verify` accepts deploy/xsd.service (a copy whose ExecStart is
# the built xsd, since PID 1 here is not systemd and nothing is installed) with no error and
# no warning, and the check itself fails on a broken unit; deploy/xsd.conf.example documents
# every option xsd has; a config file drives a real xsd (max-batch-jobs included);
# `meson install` into a DESTDIR lays out the binaries, the unit and the example config.
. "$(dirname "$0")/xsd_lib.sh"

SRC="$XS_SOURCE_ROOT"
UNIT="$SRC/deploy/xsd.service"

# verify FILE: systemd-analyze verify, which must exit 0 and say nothing (it exits 0 after
# unknown keys and unparsable values, so its output is what shows those).
verify() {
    systemd-analyze verify --man=no "$1" >"$TMP/verify.out" 2>&1
    local rc=$?
    [ "$rc" -eq 0 ] && [ ! -s "$TMP/verify.out" ]
}

if command -v systemd-analyze >/dev/null; then
    mkdir -p "$TMP/unit" "$TMP/broken"
    # The path in quotes, as systemd allows, so that a checkout whose path has spaces works.
    sed "s|^ExecStart=/usr/local/bin/xsd |ExecStart=\"$XSD\" |" "$UNIT" >"$TMP/unit/xsd.service"
    check "the copy runs the built xsd" grep -qxF "ExecStart=\"$XSD\" --config /etc/xsfarm/xsd.conf" \
        "$TMP/unit/xsd.service"
    verify "$TMP/unit/xsd.service"
    rc=$? # kept before the message's $(cat ...) runs and resets $?
    check "systemd-analyze verify xsd.service: $(cat "$TMP/verify.out")" test "$rc" -eq 0
    for want in 'User=xsfarm' 'ProtectSystem=strict' 'ProtectHome=yes' 'PrivateTmp=yes' \
        'NoNewPrivileges=yes' 'StateDirectory=xsfarm' 'RuntimeDirectory=xsfarm' \
        'Restart=on-failure' 'WantedBy=multi-user.target'; do
        check "the unit has $want" grep -qx "$want" "$UNIT"
    done
    # The check can fail: a misspelt key, a bad value, a missing binary.
    sed 's/^ProtectHome=yes/ProtectHom=yes/' "$TMP/unit/xsd.service" >"$TMP/broken/xsd.service"
    verify "$TMP/broken/xsd.service"
    check "a misspelt key is caught" test $? -ne 0
    sed 's/^Restart=on-failure/Restart=sometimes/' "$TMP/unit/xsd.service" >"$TMP/broken/xsd.service"
    verify "$TMP/broken/xsd.service"
    check "a bad value is caught" test $? -ne 0
    sed "s|^ExecStart=\"$XSD\" |ExecStart=$TMP/nope/xsd |" "$TMP/unit/xsd.service" >"$TMP/broken/xsd.service"
    check "the broken copy names the missing binary" grep -q "^ExecStart=$TMP/nope/xsd " "$TMP/broken/xsd.service"
    verify "$TMP/broken/xsd.service"
    check "a missing binary is caught" test $? -ne 0
else
    fail "systemd-analyze is missing (Debian package systemd, in deploy/install-deps.sh): the unit cannot be verified"
fi

# Every option of xsd is in the example config, as "key =" (commented or not).
"$XSD" --help >"$TMP/help" 2>&1
n=0
for key in $(sed -n 's/^  --\([a-z-]*\).*/\1/p' "$TMP/help"); do
    [ "$key" = config ] && continue
    n=$((n + 1))
    check "xsd.conf.example documents $key" grep -qE "^#? ?$key =" "$SRC/deploy/xsd.conf.example"
done
check "xsd --help lists options ($n)" test "$n" -ge 20

# A config file drives the daemon; flags still win.
cat >"$TMP/xsd.conf" <<CONF
# test config
socket = $SOCK
state = $STATE
scene-root = $ROOT
workers = 1
max-batch-jobs = 2
quiet = true
CONF
"$XSD" --config "$TMP/xsd.conf" >>"$XSD_LOG" 2>&1 &
XSD_PID=$!
wait_until 10 curl -s --unix-socket "$SOCK" http://xsd/v1/health -o /dev/null
api POST /v1/batches --data-binary '{"base": {"scene_path": "scene.json"}, "sweep": {"field": "film.seed", "values": [1, 2, 3]}}' >"$TMP/b.json"
check "max-batch-jobs from the config file: 413 $(cat "$TMP/b.json")" test "$(status)" = 413
stop_xsd
printf 'max-batch-jobs = 0\n' >"$TMP/bad.conf"
"$XSD" --config "$TMP/bad.conf" --socket "$SOCK" --state "$STATE" >"$TMP/bad.out" 2>&1
check "a bad value stops xsd with the file and line: $(cat "$TMP/bad.out")" \
    grep -q "bad.conf:1" "$TMP/bad.out"

# meson install into a DESTDIR.
if [ -n "${XS_BUILD_ROOT:-}" ] && command -v meson >/dev/null; then
    meson install -C "$XS_BUILD_ROOT" --no-rebuild --quiet --destdir "$TMP/dest" >"$TMP/inst" 2>&1
    rc=$?
    check "meson install: $(tail -3 "$TMP/inst")" test "$rc" -eq 0
    prefix=$(meson introspect --buildoptions "$XS_BUILD_ROOT" |
        sed -n 's/.*"name": "prefix", "value": "\([^"]*\)".*/\1/p')
    [ -n "$prefix" ] || prefix=/usr/local
    for f in bin/xsd bin/xsworker bin/xsclient; do
        check "installed $prefix/$f" test -x "$TMP/dest$prefix/$f"
    done
    check "installed the unit" test -f "$TMP/dest$prefix/lib/systemd/system/xsd.service"
    check "the installed unit runs $prefix/bin/xsd" grep -q "^ExecStart=$prefix/bin/xsd " \
        "$TMP/dest$prefix/lib/systemd/system/xsd.service"
    check "installed the example config" \
        test -f "$TMP/dest$prefix/share/doc/xsfarm/xsd.conf.example"
fi
finish
