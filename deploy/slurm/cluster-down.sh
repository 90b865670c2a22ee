#!/usr/bin/env bash
# Stops a cluster started by cluster-up.sh and removes what it made, as DIR/pids lists it:
# scancels every job, kills every process left in the nodes' network namespaces (slurmd, its
# slurmstepd and their tasks: SIGTERM with SIGCONT, so a frozen node goes too, then SIGKILL
# after 5 s), deletes those namespaces and the bridge and veth links, then stops slurmctld and
# munged by their recorded PIDs (only if the PID still runs that program; SIGKILL after 5 s). Leaves DIR (logs,
# state) in place; `--purge` removes it as well. Goes on past anything already gone.
#   cluster-down.sh DIR [--purge]
set -euo pipefail
dir=${1:?usage: cluster-down.sh DIR [--purge]}
purge=${2:-}
[ -f "$dir/pids" ] || { echo "cluster-down: no $dir/pids: nothing to stop" >&2; exit 0; }
export PATH="$PATH:/usr/sbin:/sbin"
if [ -f "$dir/slurm.conf" ] && grep -q '^slurmctld ' "$dir/pids"; then
    SLURM_CONF="$dir/slurm.conf" timeout 10 scancel --quiet --user=root 2>/dev/null || true
fi

ns_pids() { ip netns pids "$1" 2>/dev/null || true; }
signal() { kill "-$1" "$2" 2>/dev/null || true; }
mapfile -t namespaces < <(awk '$1 == "netns" { print $2 }' "$dir/pids")
any_left() {
    local ns
    for ns in "${namespaces[@]}"; do
        [ -z "$(ns_pids "$ns")" ] || return 0
    done
    return 1
}
for ns in "${namespaces[@]}"; do
    for p in $(ns_pids "$ns"); do signal TERM "$p"; signal CONT "$p"; done
done
for i in $(seq 50); do
    any_left || break
    sleep 0.1
done
for ns in "${namespaces[@]}"; do
    for p in $(ns_pids "$ns"); do signal KILL "$p"; done
done
for ns in "${namespaces[@]}"; do
    for i in $(seq 50); do
        [ -n "$(ns_pids "$ns")" ] || break
        sleep 0.1
    done
    ip netns del "$ns" 2>/dev/null || echo "cluster-down: cannot delete netns $ns" >&2
done
while read -r link; do
    if ip link show "$link" >/dev/null 2>&1; then
        ip link del "$link" 2>/dev/null || echo "cluster-down: cannot delete link $link" >&2
    fi
done < <(awk '$1 == "link" { print $2 }' "$dir/pids")

# slurmctld and munged, together; slurmd went with its namespace.
daemons=()
while read -r name pid _; do
    case $name in slurmctld | munged | slurmd) ;; *) continue ;; esac
    comm=$(cat "/proc/$pid/comm" 2>/dev/null || true)
    [ "$comm" = "$name" ] || continue
    signal TERM "$pid"
    signal CONT "$pid"
    daemons+=("$pid")
done <"$dir/pids"
for i in $(seq 100); do
    alive=0
    for pid in "${daemons[@]}"; do
        if kill -0 "$pid" 2>/dev/null; then alive=1; fi
    done
    [ "$alive" -eq 1 ] || break
    sleep 0.05
done
for pid in "${daemons[@]}"; do signal KILL "$pid"; done
rm -f "$dir/pids"
if [ "$purge" = --purge ]; then rm -rf "$dir"; fi
echo "cluster-down: stopped the cluster in $dir" >&2
