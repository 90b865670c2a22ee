#!/usr/bin/env bash
# Stops a Slurm started by slurm-up.sh: scancels every job it still holds, then sends SIGTERM
# to slurmd, slurmctld and munged by the PIDs in DIR/pids (SIGKILL after 10 s), kills task
# processes of this instance that scancel could not reach, and removes DIR/pids. Leaves DIR (logs, state) in place; `--purge` removes it as well.
#   slurm-down.sh DIR [--purge]
set -uo pipefail
dir=${1:?usage: slurm-down.sh DIR [--purge]}
purge=${2:-}
[ -f "$dir/pids" ] || { echo "slurm-down: no $dir/pids: nothing to stop" >&2; exit 0; }
export PATH="$PATH:/usr/sbin"
if [ -f "$dir/slurm.conf" ] && grep -q '^slurmctld ' "$dir/pids"; then
    SLURM_CONF="$dir/slurm.conf" timeout 10 scancel --full --quiet -M all 2>/dev/null ||
        SLURM_CONF="$dir/slurm.conf" timeout 10 scancel --quiet --user=root 2>/dev/null || true
fi
# Reverse order: slurmd, slurmctld, munged.
tac "$dir/pids" | while read -r name pid; do
    [ -n "$pid" ] || continue
    # Only a process we started: its command name must match.
    comm=$(cat "/proc/$pid/comm" 2>/dev/null || true)
    [ "$comm" = "$name" ] || continue
    kill -TERM "$pid" 2>/dev/null
    for i in $(seq 200); do
        kill -0 "$pid" 2>/dev/null || break
        sleep 0.05
    done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null
done
# Steps or tasks still alive (only when scancel could not reach slurmctld): slurmstepd
# processes holding files under DIR, and task processes started with this SLURM_CONF.
for p in /proc/[0-9]*; do
    pid=${p#/proc/}
    comm=$(cat "$p/comm" 2>/dev/null) || continue
    if [ "$comm" = slurmstepd ]; then
        ls -l "$p/fd" 2>/dev/null | grep -qF -- "$dir/" && kill -KILL "$pid" 2>/dev/null
    elif tr '\0' '\n' 2>/dev/null <"$p/environ" | grep -qxF "SLURM_CONF=$dir/slurm.conf" &&
        tr '\0' '\n' 2>/dev/null <"$p/environ" | grep -q '^SLURM_JOB_ID='; then
        kill -KILL "$pid" 2>/dev/null
    fi
done
rm -f "$dir/pids"
if [ "$purge" = --purge ]; then
    rm -rf "$dir"
fi
echo "slurm-down: stopped the Slurm in $dir" >&2
