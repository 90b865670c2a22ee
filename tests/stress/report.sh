#!/usr/bin/env bash
# Refreshes the table in tests/stress/README.md from the counts the stress tests wrote and the
# fuzz run's log:
#   bash tests/stress/report.sh [BUILD_DIR] [FUZZ_BUILD_DIR]     (build, build-fuzz)
#   bash tests/stress/report.sh --run [BUILD_DIR]   runs the stress suite first
#                                                   (meson test --suite stress)
# Reads BUILD_DIR/stress-counts/*.txt ("KIND NAME VALUE" lines, see stress_lib.sh) and the
# "fuzz_NAME: E executions in S s (R/s), corpus C inputs" lines in
# FUZZ_BUILD_DIR/meson-logs/testlog.json (written by tests/fuzz/run.sh). Replaces what lies
# between the <!-- report:begin --> and <!-- report:end --> markers of the README, and prints
# the table. Exits 1 when a stress test reported a lost or half-stored job.
set -uo pipefail
cd "$(dirname "$0")/../.."
run=false
if [ "${1:-}" = --run ]; then
    run=true
    shift
fi
build=${1:-build}
fuzz=${2:-build-fuzz}
if $run; then
    meson test -C "$build" --suite stress --print-errorlogs || echo "report: some stress tests failed (the table shows what they counted)" >&2
fi
[ -d "$build/stress-counts" ] || { echo "report: no $build/stress-counts: run the stress suite first (meson test -C $build --suite stress)" >&2; exit 2; }

python3 - "$build/stress-counts" "$fuzz/meson-logs/testlog.json" tests/stress/README.md <<'PY'
import collections, glob, json, os, re, sys, time

counts_dir, fuzz_log, readme = sys.argv[1:4]
rows = collections.defaultdict(lambda: collections.defaultdict(float))
sources = collections.defaultdict(set)
for path in sorted(glob.glob(os.path.join(counts_dir, "*.txt"))):
    test = os.path.basename(path)[:-4]
    for line in open(path):
        parts = line.split()
        if len(parts) != 3:
            continue
        kind, name, value = parts
        try:
            v = float(value)
        except ValueError:
            continue
        if kind == "load":
            rows[kind][name] = v  # a measurement, not a count
        else:
            rows[kind][name] += v
        sources[kind].add(test)

def num(v):
    return ("%d" % v) if v == int(v) else ("%.2f" % v)

out = []
stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
out.append("Refreshed %s by `bash tests/stress/report.sh` from `%s` and `%s`." %
           (stamp, counts_dir, fuzz_log))
out.append("")
load = rows.get("load", {})
out.append("**Load held** (loopback, while a job renders; `test_xsd_load`)")
out.append("")
out.append("| measure | value |")
out.append("|---|---|")
labels = [("jobs_id_requests_per_s", "GET /v1/jobs/{id}: requests/s (wrk -t2 -c16, 4 s)"),
          ("jobs_id_p99_ms", "GET /v1/jobs/{id}: p99 latency, ms"),
          ("jobs_list_requests_per_s", "GET /v1/jobs?limit=20: requests/s"),
          ("jobs_list_p99_ms", "GET /v1/jobs?limit=20: p99 latency, ms"),
          ("idle_connections", "idle connections held open"),
          ("idle_health_max_ms", "slowest health request meanwhile, ms"),
          ("idle_evicted_at_limit", "idle connections closed to admit others (300 vs limit 200)"),
          ("slow_loris_cut", "slow-loris clients cut off with 408 (1 s header timeout)"),
          ("submissions_201", "of 1000 quick submissions: accepted (201)"),
          ("submissions_429", "of 1000 quick submissions: refused, queue full (429)")]
for key, label in labels:
    if key in load:
        out.append("| %s | %s |" % (label, num(load[key])))
if not load:
    out.append("| (no load figures: test_xsd_load did not run) | |")
out.append("")

def table(kind, title, header):
    out.append("**%s** (%s)" % (title, ", ".join("`%s`" % t for t in sorted(sources.get(kind, [])))
                                 or "not run"))
    out.append("")
    out.append("| %s | count |" % header)
    out.append("|---|---|")
    total = 0
    for name, v in sorted(rows.get(kind, {}).items()):
        out.append("| %s | %s |" % (name.replace("_", " "), num(v)))
        total += v
    out.append("| **total** | **%s** |" % num(total))
    out.append("")

table("fault", "Faults survived", "fault")
table("bad_input", "Bad inputs tried, each answered with a clear error", "kind")
table("isolation", "Isolation checks", "check")

out.append("**Fuzzing** (`tests/fuzz/run.sh`, libFuzzer with ASan+UBSan)")
out.append("")
out.append("| target | executions | seconds | executions/s | corpus inputs |")
out.append("|---|---|---|---|---|")
n_fuzz = 0
try:
    for line in open(fuzz_log):
        t = json.loads(line)
        for o in (t.get("stdout") or "").splitlines():
            m = re.match(r"(fuzz_\w+): (\d+) executions in ([\d.]+) s \(([\d.]+)/s\), corpus (\d+)", o)
            if m:
                out.append("| %s | %s | %s | %s | %s |" % m.groups())
                n_fuzz += 1
except OSError:
    pass
if not n_fuzz:
    out.append("| (no fuzz log: run `bash tests/fuzz/run.sh 30`) | | | | |")
out.append("")
jobs = rows.get("jobs", {})
lost = jobs.get("lost", 0) + jobs.get("half_stored", 0)
out.append("**Jobs** (accepted with 201 across the fault tests: %s; unanswered submissions "
           "that were stored anyway, listed and rendered: %s)" %
           (num(jobs.get("accepted", 0)), num(jobs.get("unanswered_but_stored", 0))))
out.append("")
out.append("| jobs lost | half-stored |")
out.append("|---|---|")
out.append("| **%s** | **%s** |" % (num(jobs.get("lost", 0)), num(jobs.get("half_stored", 0))))
text = "\n".join(out)
print(text)
src = open(readme).read()
b, e = "<!-- report:begin -->", "<!-- report:end -->"
if b in src and e in src:
    src = src[:src.index(b) + len(b)] + "\n" + text + "\n" + src[src.index(e):]
    open(readme, "w").write(src)
sys.exit(1 if lost else 0)
PY
