#!/usr/bin/env bash
# Brings up a private Slurm cluster of N compute nodes on this one machine, as root, without
# systemd (issue 16). Each node is a slurmd in namespaces of its own:
#
#   network  `ip netns` NS, one end of a veth pair whose other end is on a bridge made here;
#            the bridge has 10.213.X.1/24 (X picked among the /24s no interface uses), node i
#            has 10.213.X.(10+i). Nothing leaves the machine: the addresses exist only on the
#            bridge and inside the namespaces.
#   UTS      its own hostname, the node's name (xsn1, xsn2, ...; XS_CLUSTER_PREFIX).
#   mount    /tmp is the node's own folder DIR/nodes/NAME/tmp, and DIR/node (slurmd's pid
#            file, spool and log, named so in slurm.conf) is DIR/nodes/NAME, so one slurm.conf
#            serves every node. The shared paths (DIR itself, for munge's socket and the
#            configuration, and every path in XS_CLUSTER_SHARED) are bound back at the same
#            paths: they are the "shared filesystem" of deploy/slurm/README.md.
#
# munged (one key) and slurmctld run in the root namespace beside the daemon; munge's socket
# is a path, so every namespace reaches it; the nodes reach slurmctld at the bridge address.
#
#   cluster-up.sh [N] [DIR]  N nodes (3; at least 1, at most 32), DIR (or $XS_SLURM_DIR, else a
#                            new /tmp/xs-cluster-XXXXXX) holds everything. Prints
#                            SLURM_CONF=DIR/slurm.conf, XS_SLURM_DIR=DIR and
#                            XS_CLUSTER_NODES=xsn1,xsn2,... on stdout once every node is idle.
#   cluster-down.sh DIR      stops and removes only what this script made, as DIR/pids lists.
#
# Environment: XS_CLUSTER_SHARED (paths, separated by ':', the nodes see as the host does; the
# job folders must be on one of them, or outside /tmp), XS_CLUSTER_CPUS (CPUs of each node, 2),
# XS_SLURM_MEM_PER_CPU (MiB per task by default, 256), XS_SLURM_TIMEOUT (seconds to wait for
# idle nodes, 60), XS_SLURMD_TIMEOUT (slurm.conf's SlurmdTimeout: seconds without an answer
# before a node is DOWN; 300 as Slurm's default, the tests use less), XS_CLUSTER_PREFIX.
set -euo pipefail

die() { echo "cluster-up: $*" >&2; exit 1; }

here=$(cd "$(dirname "$0")" && pwd)
[ "$(id -u)" -eq 0 ] || die "must run as root (network namespaces, mounts, slurmd)"
export PATH="$PATH:/usr/sbin:/sbin"
for b in munged slurmctld slurmd sinfo scontrol ip nsenter unshare mount hostname; do
    command -v "$b" >/dev/null 2>&1 || die "$b not found: install slurm-wlm, munge, iproute2 and util-linux (deploy/install-deps.sh)"
done

n=${1:-3}
case $n in '' | *[!0-9]*) die "N must be a number of nodes, got '$n'" ;; esac
[ "$n" -ge 1 ] && [ "$n" -le 32 ] || die "N must be 1 to 32, got $n"
dir=${2:-${XS_SLURM_DIR:-}}
if [ -z "$dir" ]; then
    dir=$(mktemp -d /tmp/xs-cluster-XXXXXX)
else
    mkdir -p "$dir"
fi
dir=$(cd "$dir" && pwd)
case $dir in *[[:space:]]*) die "DIR must not contain spaces (slurm.conf cannot quote them): '$dir'" ;; esac
[ ! -s "$dir/pids" ] || die "$dir/pids exists: a cluster may be running there (cluster-down.sh $dir)"
chmod 0700 "$dir"
mkdir -p "$dir/munge" "$dir/state" "$dir/log" "$dir/nodes" "$dir/node"
chmod 0700 "$dir/munge"
: >"$dir/pids"

started_ok=0
cleanup_on_fail() {
    if [ "$started_ok" -eq 0 ]; then
        echo "cluster-up: failed; logs in $dir/log and $dir/nodes/*/slurmd.log" >&2
        "$here/cluster-down.sh" "$dir" >&2 || true
    fi
}
trap cleanup_on_fail EXIT

# Names of our own: a tag from the folder keeps two clusters' namespaces and links apart.
tag=$(printf '%s' "$dir" | cksum | awk '{ printf "%06x", $1 % 16777216 }')
prefix=${XS_CLUSTER_PREFIX:-xsn}
case $prefix in '' | *[!a-z0-9]*) die "XS_CLUSTER_PREFIX must be lower-case letters and digits" ;; esac
bridge="xs${tag}br"
ip link show "$bridge" >/dev/null 2>&1 && die "link $bridge exists already (another cluster in $dir?)"

# A /24 of 10.213.0.0/16 that no interface of this machine uses.
net=
addrs=$(ip -4 -o addr show)
for x in $(shuf -i 0-255 2>/dev/null || seq 0 255); do
    if ! grep -q " 10\.213\.$x\." <<<"$addrs"; then
        net=10.213.$x
        break
    fi
done
[ -n "$net" ] || die "every 10.213.X.0/24 is in use"

ip link add "$bridge" type bridge
echo "link $bridge" >>"$dir/pids"
ip addr add "$net.1/24" dev "$bridge"
ip link set "$bridge" up

nodes=()
for i in $(seq "$n"); do
    node=$prefix$i
    ns="xs-$tag-$node"
    host_if="xs${tag}h$i"
    node_if="xs${tag}n$i"
    ip netns add "$ns"
    echo "netns $ns" >>"$dir/pids"
    ip link add "$host_if" type veth peer name "$node_if"
    echo "link $host_if" >>"$dir/pids"
    ip link set "$node_if" netns "$ns"
    ip link set "$host_if" master "$bridge" up
    ip -n "$ns" link set lo up
    ip -n "$ns" addr add "$net.$((10 + i))/24" dev "$node_if"
    ip -n "$ns" link set "$node_if" up
    mkdir -p "$dir/nodes/$node/tmp" "$dir/nodes/$node/spool"
    chmod 1777 "$dir/nodes/$node/tmp"
    nodes+=("$node")
done

free_port() {
    local p i
    for i in $(seq 200); do
        p=$((20000 + RANDOM % 40000))
        if [ -z "$(ss -Htan "( sport = :$p )" 2>/dev/null || true)" ]; then
            echo "$p"
            return 0
        fi
    done
    die "no free TCP port found"
}

# munge: one key for the cluster, its socket under DIR (shared with every node).
if [ ! -s "$dir/munge/munge.key" ]; then
    mungekey --create --keyfile="$dir/munge/munge.key" >/dev/null 2>&1 ||
        dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
fi
chmod 0400 "$dir/munge/munge.key"
munge_sock="$dir/munge/munge.socket"
munged --force --socket="$munge_sock" --key-file="$dir/munge/munge.key" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
    --seed-file="$dir/munge/munged.seed" --foreground >>"$dir/log/munged.out" 2>&1 &
echo "munged $!" >>"$dir/pids"
for i in $(seq 100); do [ -S "$munge_sock" ] && break; sleep 0.02; done
[ -S "$munge_sock" ] || die "munged did not create $munge_sock"

ctl_host=$(hostname -s)
cpus=${XS_CLUSTER_CPUS:-2}
mem_per_cpu=${XS_SLURM_MEM_PER_CPU:-256}
slurmd_timeout=${XS_SLURMD_TIMEOUT:-300}
case "$cpus$mem_per_cpu$slurmd_timeout" in *[!0-9]*) die "XS_CLUSTER_CPUS, XS_SLURM_MEM_PER_CPU and XS_SLURMD_TIMEOUT must be numbers" ;; esac
# Every node sees the machine's memory: each may claim 90% of it (RealMemory above what a
# node has drains it).
real_mem=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
ctld_port=$(free_port)
slurmd_port=$(free_port)
cluster="xc$tag"

{
    cat <<CONF
# Written by deploy/slurm/cluster-up.sh: a private cluster of $n nodes in network namespaces.
ClusterName=$cluster
SlurmctldHost=$ctl_host($net.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$munge_sock
StateSaveLocation=$dir/state
# DIR/node is each node's own folder (a bind mount in the node's mount namespace).
SlurmdSpoolDir=$dir/node/spool
SlurmdPidFile=$dir/node/slurmd.pid
SlurmdLogFile=$dir/node/slurmd.log
SlurmctldPidFile=$dir/slurmctld.pid
SlurmctldLogFile=$dir/log/slurmctld.log
TmpFS=/tmp
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=$mem_per_cpu
ReturnToService=2
MinJobAge=300
SchedulerParameters=sched_interval=1,bf_interval=1
MessageTimeout=10
SlurmdTimeout=$slurmd_timeout
InactiveLimit=0
KillWait=5
# slurmctld talks to every node itself (no forwarding through other nodes).
TreeWidth=65533
CONF
    for i in $(seq "$n"); do
        echo "NodeName=$prefix$i NodeAddr=$net.$((10 + i)) NodeHostname=$prefix$i CPUs=$cpus RealMemory=$real_mem State=UNKNOWN"
    done
    echo "PartitionName=xs Nodes=${prefix}[1-$n] Default=YES MaxTime=INFINITE State=UP"
} >"$dir/slurm.conf"
export SLURM_CONF="$dir/slurm.conf"

slurmctld -D -i -f "$SLURM_CONF" >>"$dir/log/slurmctld.out" 2>&1 &
echo "slurmctld $!" >>"$dir/pids"

shared="$dir${XS_CLUSTER_SHARED:+:$XS_CLUSTER_SHARED}"
for i in $(seq "$n"); do
    node=$prefix$i
    # nsenter and unshare exec in turn, and cluster-node.sh execs slurmd: $! is slurmd. Not
    # `ip netns exec`: it mounts a /sys of its own, without the cgroup mounts slurmd wants.
    nsenter --net="/run/netns/xs-$tag-$node" unshare --uts --mount --propagation private -- \
        bash "$here/cluster-node.sh" "$node" "$dir" "$shared" "$SLURM_CONF" \
        >>"$dir/log/slurmd-$node.out" 2>&1 &
    echo "slurmd $! $node" >>"$dir/pids"
done

timeout=${XS_SLURM_TIMEOUT:-60}
idle=0
for i in $(seq $((timeout * 10))); do
    idle=$( (sinfo -h -N -o '%N %T' 2>/dev/null || true) | awk '$2 == "idle"' | sort -u | wc -l)
    [ "$idle" -eq "$n" ] && break
    while read -r name pid _; do
        case $name in munged | slurmctld | slurmd)
            kill -0 "$pid" 2>/dev/null || die "$name (pid $pid) exited: $(tail -3 "$dir"/log/*.out 2>/dev/null)" ;;
        esac
    done <"$dir/pids"
    sleep 0.1
done
[ "$idle" -eq "$n" ] || die "$idle of $n nodes idle after ${timeout}s: $(sinfo -N 2>&1 | tail -n +2 || true)"
started_ok=1
list=$(IFS=,; echo "${nodes[*]}")
echo "cluster-up: $n nodes idle ($list on $net.0/24, bridge $bridge; ctld port $ctld_port, slurmd port $slurmd_port)" >&2
echo "SLURM_CONF=$SLURM_CONF"
echo "XS_SLURM_DIR=$dir"
echo "XS_CLUSTER_NODES=$list"
