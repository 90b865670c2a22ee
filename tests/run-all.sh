#!/usr/bin/env bash
# The whole test suite, as README.md documents it and .ci/run calls it:
#   1. installs missing Debian packages (deploy/install-deps.sh),
#   2. builds with warnings as errors and runs the unit, integration and stress suites,
#   3. builds again with AddressSanitizer + UndefinedBehaviorSanitizer and runs the unit and
#      stress suites there,
#   4. builds the libFuzzer targets with clang and runs each for 30 s (tests/fuzz/run.sh).
# Ends with one line "tests: N passed, N failed" summing all three builds.
set -uo pipefail
cd "$(dirname "$0")/.."

bash deploy/install-deps.sh || { echo "tests: dependency installation failed"; exit 1; }

# The path in quotes, which the sanitizers' option parser allows: a checkout whose path has
# spaces would otherwise make every sanitized program stop with "expected '=' in LSAN_OPTIONS".
export LSAN_OPTIONS="suppressions='$PWD/tests/lsan.supp':print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0"

passed=0
failed=0
skipped=0
status=0

# run_suite BUILD_DIR MESON_SETUP_ARGS... -- SUITES...
run_suite() {
    local dir=$1; shift
    local setup=()
    while [ "$1" != "--" ]; do setup+=("$1"); shift; done
    shift
    if [ ! -f "$dir/build.ninja" ]; then
        meson setup "$dir" "${setup[@]}" || { failed=$((failed + 1)); status=1; return; }
    fi
    ninja -C "$dir" || { failed=$((failed + 1)); status=1; return; }
    local suites=()
    for s in "$@"; do suites+=(--suite "$s"); done
    meson test -C "$dir" "${suites[@]}" --print-errorlogs --num-processes 2
    local rc=$?
    [ $rc -eq 0 ] || status=1
    # meson writes a JSON line per test; count outcomes from it.
    local log="$dir/meson-logs/testlog.json"
    if [ -f "$log" ]; then
        local ok bad
        ok=$(grep -c '"result": "OK"' "$log" || true)
        bad=$(grep -c -E '"result": "(FAIL|TIMEOUT|ERROR|UNEXPECTEDPASS)"' "$log" || true)
        skip=$(grep -c '"result": "SKIP"' "$log" || true)
        skipped=$((skipped + skip))
        [ "$skip" -eq 0 ] || python3 -c 'import json, sys
for line in open(sys.argv[1]):
    t = json.loads(line)
    if t.get("result") == "SKIP":
        print("tests: skipped in " + sys.argv[2] + ": " + t["name"])' "$log" "$dir"
        passed=$((passed + ok))
        failed=$((failed + bad))
    fi
}

run_suite build-test -Dwerror=true --buildtype=debugoptimized -- unit integration stress
run_suite build-asan -Db_sanitize=address,undefined -Db_lundef=false --buildtype=debug \
    -- unit stress

# The fuzz targets (their own clang build); run.sh's last line is "fuzz: N passed, N failed".
fuzz_log=$(mktemp)
bash tests/fuzz/run.sh 30 | tee "$fuzz_log"
[ "${PIPESTATUS[0]}" -eq 0 ] || status=1
fuzz_summary=$(tail -n 1 "$fuzz_log")
rm -f "$fuzz_log"
if [[ $fuzz_summary =~ ^fuzz:\ ([0-9]+)\ passed,\ ([0-9]+)\ failed$ ]]; then
    passed=$((passed + BASH_REMATCH[1]))
    failed=$((failed + BASH_REMATCH[2]))
else
    failed=$((failed + 1))
    status=1
fi

# Skipped tests (exit 77: Slurm, Chromium or root missing) are named above and counted here, so
# a machine that silently lacks a dependency shows it.
echo "tests: $skipped skipped"
echo "tests: $passed passed, $failed failed"
exit $status
