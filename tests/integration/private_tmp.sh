# Sourced first by tests that probe fixed paths under /tmp (the /tmp/xsfarm-$UID defaults):
#     . "$(dirname "$0")/private_tmp.sh"; xs_private_tmp "$0" "$@"; [ "${1:-}" = --private-tmp ] && shift
# As root with unshare(1), the test re-runs itself in a private mount namespace on an empty
# tmpfs /tmp, so it neither sees nor leaves anything at those paths for other tests. The
# folders under /tmp the test itself needs stay visible at the same paths: a clean clone (and
# its build) may well live under /tmp. Each is opened before the tmpfs hides it and bound back
# from that descriptor (--no-canonicalize: mount would otherwise resolve /proc/self/fd/N to
# the path, which by then names the new, empty /tmp). PRIVATE_TMP is 1 inside such a namespace, empty otherwise (then the
# caller skips its /tmp cases).
xs_private_tmp() {
    local self=$1
    shift
    PRIVATE_TMP=
    if [ "${1:-}" != --private-tmp ]; then
        if [ "$(id -u)" = 0 ] && command -v unshare >/dev/null &&
            unshare --mount --propagation private true 2>/dev/null; then
            exec unshare --mount --propagation private "$self" --private-tmp "$@"
        fi
        return 0
    fi
    # The top-level /tmp entries holding the test, its sources, binaries and working folder.
    local p rest top tops=() fds=() fd seen
    for p in "$self" "${XS_SOURCE_ROOT:-}" "${XSD:-}" "${XSWORKER:-}" "${XSCLIENT:-}" \
        "${EXRTOOL:-}" "${JSONTOOL:-}" "${XS_BUILD_ROOT:-}" "$PWD"; do
        [ -n "$p" ] || continue
        p=$(readlink -f -- "$p" 2>/dev/null) || continue
        case $p in /tmp/?*) ;; *) continue ;; esac
        rest=${p#/tmp/}
        top=/tmp/${rest%%/*}
        seen=
        for t in "${tops[@]}"; do [ "$t" = "$top" ] && seen=1; done
        [ -n "$seen" ] || tops+=("$top")
    done
    for top in "${tops[@]}"; do
        [ -d "$top" ] || continue
        exec {fd}<"$top" || { echo "private_tmp: cannot open $top" >&2; exit 1; }
        fds+=("$fd:$top")
    done
    mount -t tmpfs -o mode=1777 xs-test-tmp /tmp || exit 1
    for p in "${fds[@]}"; do
        fd=${p%%:*}
        top=${p#*:}
        mkdir -p "$top" && mount --no-canonicalize --bind "/proc/self/fd/$fd" "$top" ||
            { echo "private_tmp: cannot keep $top visible" >&2; exit 1; }
        exec {fd}<&-
    done
    PRIVATE_TMP=1
}
