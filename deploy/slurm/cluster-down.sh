#!/usr/bin/env bash
# Stops a cluster started by cluster-up.sh and removes what it made, as DIR/pids lists it:
# scancels every job, kills every process left in the nodes' network namespaces (slurmd, its
# slurmstepd and their tasks: SIGTERM, SIGKILL after 5 s; also when frozen by SIGSTOP),
# deletes those namespaces and the bridge and veth links, then stops slurmctld and munged by
# their recorded PIDs (only if the PID still runs that program). Leaves DIR (logs, state) in
# place; `--purge` removes it as well.
#   cluster-down.sh DIR [--purge]
set -uo pipefail
dir=${1:?usage: cluster-down.sh DIR [--purge]}
purge=${2:-}
[ -f "$dir/pids" ] || { echo "cluster-down: no $dir/pids: nothing to stop" >&2; exit 0; }
export PATH="$PATH:/usr/sbin:/sbin"
if [ -f "$dir/slurm.conf" ] && grep -q '^slurmctld ' "$dir/pids"; then
    SLURM_CONF="$dir/slurm.conf" timeout 10 scancel --quiet --user=root 2>/dev/null || true
fi

ns_pids() { ip netns pids "$1" 2>/dev/null; }
mapfile -t namespaces < <(awk '$1 == "netns" { print $2 }' "$dir/pids")
for ns in "${namespaces[@]}"; do
    for p in $(ns_pids "$ns"); do kill -TERM "$p" 2>/dev/null; kill -CONT "$p" 2>/dev/null; done
done
for i in $(seq 50); do
    left=0
    for ns in "${namespaces[@]}"; do [ -z "$(ns_pids "$ns")" ] || left=1; done
    [ "$left" -eq 0 ] && break
    sleep 0.1
done
for ns in "${namespaces[@]}"; do
    for p in $(ns_pids "$ns"); do kill -KILL "$p" 2>/dev/null; done
done
for ns in "${namespaces[@]}"; do
    for i in $(seq 50); do [ -z "$(ns_pids "$ns")" ] && break; sleep 0.1; done
    ip netns del "$ns" 2>/dev/null || echo "cluster-down: cannot delete netns $ns" >&2
done
awk '$1 == "link" { print $2 }' "$dir/pids" | while read -r link; do
    ! ip link show "$link" >/dev/null 2>&1 || ip link del "$link" 2>/dev/null || true
done

# slurmctld, then munged (reverse order of start); slurmd lines are gone with their namespace.
tac "$dir/pids" | while read -r name pid _; do
    case $name in slurmctld | munged | slurmd) ;; *) continue ;; esac
    comm=$(cat "/proc/$pid/comm" 2>/dev/null || true)
    [ "$comm" = "$name" ] || continue
    kill -TERM "$pid" 2>/dev/null
    kill -CONT "$pid" 2>/dev/null
    for i in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null
done
rm -f "$dir/pids"
[ "$purge" = --purge ] && rm -rf "$dir"
echo "cluster-down: stopped the cluster in $dir" >&2
exit 0
