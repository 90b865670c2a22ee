#!/usr/bin/env bash
# Brings up a private single-node Slurm on this machine, as root, without systemd: its own
# munged (own key and socket), slurmctld and slurmd, started directly, with a minimal
# slurm.conf and ports picked at run time, all under one folder. Two instances never share a
# file, a socket or a port, so tests may run side by side.
#
#   slurm-up.sh [DIR]      DIR (or $XS_SLURM_DIR, else a new /tmp/xs-slurm-XXXXXX) holds
#                          everything; prints `SLURM_CONF=DIR/slurm.conf` and
#                          `XS_SLURM_DIR=DIR` on stdout once the node is idle.
#   slurm-down.sh DIR      stops what this script started, by the PIDs in DIR/pids.
#
# Environment: XS_SLURM_CPUS (CPUs of the node, default: nproc), XS_SLURM_MEM_PER_CPU (MiB
# given to each task by default, 256), XS_SLURM_TIMEOUT (seconds to wait for an idle node, 30),
# XS_SLURM_MAX_ARRAY (slurm.conf's MaxArraySize, default Slurm's own, 1001).
set -euo pipefail

die() { echo "slurm-up: $*" >&2; exit 1; }

[ "$(id -u)" -eq 0 ] || die "must run as root (slurmd starts tasks as their submitter)"
for b in munged slurmctld slurmd sinfo scontrol; do
    command -v "$b" >/dev/null 2>&1 || [ -x "/usr/sbin/$b" ] ||
        die "$b not found: install slurm-wlm and munge (deploy/install-deps.sh)"
done
export PATH="$PATH:/usr/sbin"

dir=${1:-${XS_SLURM_DIR:-}}
if [ -z "$dir" ]; then
    dir=$(mktemp -d /tmp/xs-slurm-XXXXXX)
else
    mkdir -p "$dir"
fi
dir=$(cd "$dir" && pwd)
[ ! -s "$dir/pids" ] || die "$dir/pids exists: an instance may be running there (slurm-down.sh $dir)"
chmod 0700 "$dir"
mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log"
chmod 0700 "$dir/munge"
: >"$dir/pids"

# On any failure below, stop whatever was started already.
started_ok=0
cleanup_on_fail() {
    if [ "$started_ok" -eq 0 ]; then
        echo "slurm-up: failed; logs in $dir/log" >&2
        "$(dirname "$0")/slurm-down.sh" "$dir" >&2 || true
    fi
}
trap cleanup_on_fail EXIT

# A free TCP port on this machine, not one the other instance of this script just took.
used_ports=" "
free_port() {
    local p i
    for i in $(seq 200); do
        p=$((20000 + RANDOM % 40000))
        case "$used_ports" in *" $p "*) continue ;; esac
        if ! ss -Htan "( sport = :$p )" 2>/dev/null | grep -q .; then
            used_ports="$used_ports$p "
            echo "$p"
            return 0
        fi
    done
    die "no free TCP port found"
}

# munge: a key of our own, unless one is there already.
if [ ! -s "$dir/munge/munge.key" ]; then
    if command -v mungekey >/dev/null 2>&1 || [ -x /usr/sbin/mungekey ]; then
        mungekey --create --keyfile="$dir/munge/munge.key" >/dev/null 2>&1 ||
            dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
    else
        dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
    fi
fi
chmod 0400 "$dir/munge/munge.key"
munge_sock="$dir/munge/munge.socket"
munged --force --socket="$munge_sock" --key-file="$dir/munge/munge.key" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
    --seed-file="$dir/munge/munged.seed" --foreground >>"$dir/log/munged.out" 2>&1 &
echo "munged $!" >>"$dir/pids"
for i in $(seq 100); do [ -S "$munge_sock" ] && break; sleep 0.02; done
[ -S "$munge_sock" ] || die "munged did not create $munge_sock: $(tail -3 "$dir/log/munged.log" 2>/dev/null)"

node=$(hostname -s)
cpus=${XS_SLURM_CPUS:-$(nproc)}
mem_per_cpu=${XS_SLURM_MEM_PER_CPU:-256}
max_array=${XS_SLURM_MAX_ARRAY:-1001}
case $max_array in '' | *[!0-9]*) die "XS_SLURM_MAX_ARRAY must be a number, got '$max_array'" ;; esac
# RealMemory above what the machine has drains the node: take 90% of MemTotal.
real_mem=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
ctld_port=$(free_port)
slurmd_port=$(free_port)
cluster="xs$(basename "$dir" | tr -cd 'a-zA-Z0-9' | tr 'A-Z' 'a-z' | tail -c 30)"

cat >"$dir/slurm.conf" <<CONF
# Written by deploy/slurm/slurm-up.sh: a private single-node cluster.
ClusterName=$cluster
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$munge_sock
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool/%n
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
# Without a default, each task asks for all the node's memory and tasks run one at a time.
DefMemPerCPU=$mem_per_cpu
ReturnToService=2
# Finished tasks stay visible to scontrol/squeue for this long (no slurmdbd, so no sacct).
MinJobAge=300
SchedulerParameters=sched_interval=1,bf_interval=1
MessageTimeout=10
SlurmdTimeout=60
InactiveLimit=0
KillWait=5
# Array task indices stay below this (sbatch --array refuses more).
MaxArraySize=$max_array
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$real_mem State=UNKNOWN
PartitionName=xs Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"

slurmctld -D -i -f "$SLURM_CONF" >>"$dir/log/slurmctld.out" 2>&1 &
echo "slurmctld $!" >>"$dir/pids"
slurmd -D -f "$SLURM_CONF" -N "$node" >>"$dir/log/slurmd.out" 2>&1 &
echo "slurmd $!" >>"$dir/pids"

timeout=${XS_SLURM_TIMEOUT:-30}
state=
for i in $(seq $((timeout * 20))); do
    state=$(sinfo -h -n "$node" -o '%T' 2>/dev/null | head -1)
    case "$state" in idle) break ;; esac
    while read -r name pid; do
        kill -0 "$pid" 2>/dev/null || die "$name (pid $pid) exited: $(tail -3 "$dir/log/$name.log" "$dir/log/$name.out" 2>/dev/null)"
    done <"$dir/pids"
    sleep 0.05
done
[ "$state" = idle ] || die "node $node is '${state:-unknown}' after ${timeout}s, not idle: $(scontrol show node "$node" 2>&1 | grep -i reason)"
started_ok=1
echo "slurm-up: node $node idle (ctld port $ctld_port, slurmd port $slurmd_port)" >&2
echo "SLURM_CONF=$SLURM_CONF"
echo "XS_SLURM_DIR=$dir"
