#!/usr/bin/env bash
# The Slurm backend's overhead against the local one (issue 5, "Benchmarks"), for the same job
# on this machine: a private single-node Slurm brought up with deploy/slurm/slurm-up.sh, then
# the same job (the integration tests' fog scene at 256x192, xs mode, 64 spp, workers 2, so
# 8 tiles) rendered --reps times by `xsd --backend local` and by `xsd --backend slurm` with
# slurm-poll 1 (the default) and 0.2. For every run, from the job's /events stream (each line
# stamped as it arrives):
#
#   submission  the job entering `rendering` (prepass and tiling done) until the first tile is
#               handed out: local, a worker spawned, loaded and assigned; Slurm, the task
#               script and tile table written, the stale-array scancel, sinfo and the sbatch
#   polling     a tile file's mtime (the worker's atomic rename) until the daemon's `done` event
#               for it, mean and max over the job's tiles: local, the worker's pipe; Slurm,
#               the squeue + scandir cycle and the tile check
#   end to end  POST /v1/jobs until the `done` state event
#
# (POST and the /events stream come from one Python client that stamps each line on arrival.)
# and the medians over the runs. Every run has its own state folder; every daemon and the
# cluster are stopped at the end (trap). Needs root and slurm-wlm + munge; exits 77 otherwise.
# The last line is one JSON object with every figure.
#
# With --nodes N the cluster is deploy/slurm/cluster-up.sh's private N-node one instead (each
# slurmd in its own network, UTS and mount namespace; --cpus-per-node CPUs each, 1 by default,
# so tasks spread; workers default to N), and the Slurm runs go through a one-line wrapper
# given as --worker that stamps each task's start and node. Two more figures per Slurm run:
#
#   overhead/tile  per tile, the task's start on its node until the daemon's `done` event,
#                  less the worker's own render time ("tile N done: ... in S s" in the task's
#                  log): starting the worker, loading scene and maps, writing the tile, and
#                  the polling delay; the mean over tiles (Slurm's queueing before the task
#                  starts is not in it: the end-to-end column has that)
#   tasks/node     the share of the job's tasks each node ran, over all runs
#
#   slurm.sh [--reps N] [--size WxH] [--spp N] [--nodes N] [--cpus-per-node N] [--workers N]
#            [--keep]
#
# Through meson: `ninja -C build bench-slurm`.
set -uo pipefail

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
BUILD=${XS_BUILD_ROOT:-$SRC/build}
XSD=${XSD:-$BUILD/daemon/xsd}
XSWORKER=${XSWORKER:-$BUILD/worker/xsworker}
reps=3
size=256x192
spp=64
keep=0
nodes=0
cpus_per_node=1
workers=
while [ $# -gt 0 ]; do
    case "$1" in
    --reps) reps=$2; shift 2 ;;
    --nodes) nodes=$2; shift 2 ;;
    --cpus-per-node) cpus_per_node=$2; shift 2 ;;
    --workers) workers=$2; shift 2 ;;
    --size) size=$2; shift 2 ;;
    --spp) spp=$2; shift 2 ;;
    --keep) keep=1; shift ;;
    -h | --help) sed -n '2,40p' "$0"; exit 0 ;;
    *) echo "slurm.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done
case "$size" in *x*) ;; *) echo "slurm.sh: --size must be WxH" >&2; exit 2 ;; esac
case "$nodes$cpus_per_node$reps$workers" in *[!0-9]*) echo "slurm.sh: --nodes, --cpus-per-node, --reps and --workers take numbers" >&2; exit 2 ;; esac
if [ -z "$workers" ]; then
    [ "$nodes" -gt 0 ] && workers=$nodes || workers=2
fi
tiles=$((4 * workers))
if [ "$(id -u)" -ne 0 ]; then echo "slurm.sh: SKIP: needs root for slurmd"; exit 77; fi
for b in munged slurmctld slurmd sbatch squeue; do
    command -v "$b" >/dev/null 2>&1 || [ -x "/usr/sbin/$b" ] ||
        { echo "slurm.sh: SKIP: $b not found (deploy/install-deps.sh)"; exit 77; }
done
export PATH="$PATH:/usr/sbin"

TMP=$(mktemp -d /tmp/xs_bench_slurm_XXXXXX)
XSD_PID=
cleanup() {
    if [ -n "$XSD_PID" ] && kill -0 "$XSD_PID" 2>/dev/null; then
        kill -TERM "$XSD_PID"
        wait "$XSD_PID" 2>/dev/null
    fi
    if [ "$nodes" -gt 0 ]; then
        "$SRC/deploy/slurm/cluster-down.sh" "$TMP/slurm" >/dev/null 2>&1
    else
        "$SRC/deploy/slurm/slurm-down.sh" "$TMP/slurm" >/dev/null 2>&1
    fi
    [ "$keep" = 1 ] && echo "slurm.sh: kept $TMP" >&2 || rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 1' TERM INT HUP

t0=$(date +%s.%N)
if [ "$nodes" -gt 0 ]; then
    # The nodes' shared filesystem: $TMP (job folders, the scene root, the wrapper) and the
    # worker's folder, should the build be under /tmp, which each node has of its own.
    out=$(XS_CLUSTER_SHARED="$TMP:$(dirname "$XSWORKER")" XS_CLUSTER_CPUS=$cpus_per_node \
        "$SRC/deploy/slurm/cluster-up.sh" "$nodes" "$TMP/slurm" 2>"$TMP/slurm-up.err") ||
        { echo "slurm.sh: cluster-up.sh failed: $(cat "$TMP/slurm-up.err")" >&2; exit 1; }
    cluster="cluster of $nodes nodes ($cpus_per_node CPU each)"
else
    out=$("$SRC/deploy/slurm/slurm-up.sh" "$TMP/slurm" 2>"$TMP/slurm-up.err") ||
        { echo "slurm.sh: slurm-up.sh failed: $(cat "$TMP/slurm-up.err")" >&2; exit 1; }
    cluster="single-node Slurm"
fi
# The wrapper of the Slurm runs: each task's tile, node and start, then the real worker.
printf '#!/bin/sh\n[ -z "${XS_TILE:-}" ] || echo "$XS_TILE $(hostname) $(date +%%s.%%N)" >>"$XS_BENCH_RUNS"\nexec %s "$@"\n' \
    "'$XSWORKER'" >"$TMP/wrap.sh"
chmod +x "$TMP/wrap.sh"
t1=$(date +%s.%N)
export SLURM_CONF=$(printf '%s\n' "$out" | sed -n 's/^SLURM_CONF=//p')
bringup=$(echo "$t1 - $t0" | bc -l)

mkdir -p "$TMP/root"
python3 - "$(dirname "$0")/../data/fog_sphere.json" "$TMP/root/scene.json" "${size%x*}" "${size#*x}" <<'PY'
import json, sys
scene = json.load(open(sys.argv[1]))
scene["film"].update(width=int(sys.argv[3]), height=int(sys.argv[4]))
json.dump(scene, open(sys.argv[2], "w"))
PY

# The job's client: POSTs the job and follows its /events over the Unix socket, stamping every
# line as it arrives (one process, so nothing is buffered unread), then the figures of one run.
cat >"$TMP/events.py" <<'PY'
import http.client, json, os, socket, sys, time
sock, spp, out, jobs = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
runs = sys.argv[5] if len(sys.argv) > 5 else None
class Unix(http.client.HTTPConnection):
    def __init__(self):
        super().__init__("xsd", timeout=600)
    def connect(self):
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.connect(sock)
body = json.dumps({"scene_path": "scene.json", "render": {"mode": "xs", "max_spp": spp}})
c = Unix()
t_post = time.time()
c.request("POST", "/v1/jobs", body, {"Content-Type": "application/json"})
job = json.loads(c.getresponse().read())
jid = job["id"]
e = Unix()
e.request("GET", "/v1/jobs/%s/events" % jid)
r = e.getresponse()
t_rendering = t_first = t_done = None
state = None
done_at = {}
while True:
    raw = r.readline()
    if not raw:
        break
    now = time.time()
    try:
        ev = json.loads(raw)
    except ValueError:
        continue
    if ev.get("event") == "state":
        if ev.get("state") == "rendering" and t_rendering is None:
            t_rendering = now
        if ev.get("state") in ("done", "failed", "cancelled"):
            t_done, state = now, ev["state"]
            break
    elif ev.get("event") == "tile":
        if ev.get("state") == "rendering" and t_first is None:
            t_first = now
        if ev.get("state") == "done":
            done_at[ev["tile"]] = now
lat = [when - os.stat(os.path.join(jobs, jid, "tiles", "tile-%04d.exr" % t)).st_mtime
       for t, when in done_at.items()]
res = {"id": jid, "state": state, "submission_ms": 1000 * (t_first - t_rendering),
       "poll_mean_ms": 1000 * sum(lat) / len(lat), "poll_max_ms": 1000 * max(lat),
       "end_to_end_s": t_done - t_post, "tiles": len(lat)}
if runs and os.path.exists(runs):
    import glob, re
    start, node, render = {}, {}, {}
    for line in open(runs):
        t, n, when = line.split()
        start[int(t)], node[int(t)] = float(when), n  # the last attempt's
    res["tasks_per_node"] = {}
    for line in open(runs):
        n = line.split()[1]
        res["tasks_per_node"][n] = res["tasks_per_node"].get(n, 0) + 1
    for log in glob.glob(os.path.join(jobs, jid, "slurm", "logs", "*.log")):
        for m in re.finditer(r"tile (\d+) done: \d+ samples in ([0-9.]+) s", open(log).read()):
            render[int(m.group(1))] = float(m.group(2))
    over = [done_at[t] - start[t] - render[t] for t in done_at if t in start and t in render]
    if over:
        res["overhead_ms"] = 1000 * sum(over) / len(over)
json.dump(res, open(out, "w"))
PY

# run NAME FLAGS...: one job on a fresh daemon; the figures in $TMP/NAME.json.
run() {
    local name=$1
    shift
    local sock="$TMP/$name.sock" state="$TMP/$name.state"
    XS_BENCH_RUNS="$TMP/$name.runs" "$XSD" --socket "$sock" --state "$state" --scene-root "$TMP/root" \
        --workers "$workers" --lag-ms 0 --slurm-dir "$TMP/$name.shared" "$@" >"$TMP/$name.log" 2>&1 &
    XSD_PID=$!
    for i in $(seq 200); do
        curl -s --unix-socket "$sock" http://xsd/v1/health >/dev/null 2>&1 && break
        sleep 0.05
    done
    local jobs id
    case " $* " in *" slurm "*) jobs="$TMP/$name.shared/jobs" ;; *) jobs="$state/jobs" ;; esac
    python3 "$TMP/events.py" "$sock" "$spp" "$TMP/$name.json" "$jobs" "$TMP/$name.runs" ||
        { echo "slurm.sh: $name: the job's client failed" >&2; return 1; }
    id=$(sed -n 's/.*"id": "\([^"]*\)".*/\1/p' "$TMP/$name.json")
    curl -s --unix-socket "$sock" -o "$TMP/$name.exr" "http://xsd/v1/jobs/$id/result"
    kill -TERM "$XSD_PID"
    wait "$XSD_PID" 2>/dev/null
    XSD_PID=
}

echo "slurm.sh: load average $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores; job: ${size} xs ${spp} spp, $tiles tiles, workers $workers"
echo "slurm.sh: $cluster up in $(printf '%.2f' "$bringup") s"
configs="local slurm1 slurm02"
for r in $(seq "$reps"); do
    run "local-$r" --backend local || exit 1
    run "slurm1-$r" --backend slurm --slurm-conf "$SLURM_CONF" --slurm-poll 1 --worker "$TMP/wrap.sh" || exit 1
    run "slurm02-$r" --backend slurm --slurm-conf "$SLURM_CONF" --slurm-poll 0.2 --worker "$TMP/wrap.sh" || exit 1
done
python3 - "$TMP" "$reps" "$bringup" $configs <<'PY'
import json, statistics, subprocess, sys, os
tmp, reps, bringup, configs = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4:]
label = {"local": "local", "slurm1": "slurm, poll 1 s", "slurm02": "slurm, poll 0.2 s"}
summary = {"bringup_s": bringup}
print("%-18s %13s %15s %14s %13s %16s  %s" % ("backend", "submission ms", "poll mean ms",
      "poll max ms", "end to end s", "overhead/tile ms", "tasks/node"))
for c in configs:
    runs = [json.load(open(os.path.join(tmp, "%s-%d.json" % (c, r + 1)))) for r in range(reps)]
    assert all(x["state"] == "done" for x in runs), runs
    med = {k: statistics.median(x[k] for x in runs)
           for k in ("submission_ms", "poll_mean_ms", "poll_max_ms", "end_to_end_s")}
    over = [x["overhead_ms"] for x in runs if "overhead_ms" in x]
    med["overhead_ms"] = statistics.median(over) if over else None
    per = {}
    for x in runs:
        for n, k in x.get("tasks_per_node", {}).items():
            per[n] = per.get(n, 0) + k
    total = sum(per.values())
    med["tasks_per_node"] = per
    share = " ".join("%s %.0f%%" % (n, 100 * k / total) for n, k in sorted(per.items())) or "-"
    print("%-18s %13.1f %15.1f %14.1f %13.2f %16s  %s" % (label[c], med["submission_ms"],
          med["poll_mean_ms"], med["poll_max_ms"], med["end_to_end_s"],
          "%.1f" % med["overhead_ms"] if over else "-", share))
    summary[c] = med
same = all(subprocess.run([os.environ.get("EXRTOOL", "true"), "same",
                           os.path.join(tmp, "local-1.exr"), os.path.join(tmp, "%s-1.exr" % c)],
                          capture_output=True).returncode == 0 for c in configs[1:])
summary["same_bits"] = same if os.environ.get("EXRTOOL") else None
print("results bit-identical across backends:", summary["same_bits"])
print(json.dumps(summary))
PY
