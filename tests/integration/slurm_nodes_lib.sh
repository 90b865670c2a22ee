# Helpers for the multi-node Slurm tests (sourced after xsd_lib.sh and slurm_lib.sh): a private
# cluster of $NODES compute nodes (deploy/slurm/cluster-up.sh: each slurmd in its own network,
# UTS and mount namespace), with $TMP (and the worker's folder) as the shared filesystem every
# node mounts, one CPU per node (so a job's tasks spread over the nodes) and a short
# SlurmdTimeout, torn down on exit by slurm_lib.sh's trap (SLURM_DOWN is cluster-down.sh here). Skips (exit 77) where network
# namespaces, bridges or mount namespaces cannot be made.
export PATH="$PATH:/usr/sbin:/sbin"
for b in ip nsenter unshare mount; do
    if ! command -v "$b" >/dev/null 2>&1; then
        echo "SKIP: $b not found (iproute2, util-linux)"
        exit 77
    fi
done
if ! unshare --net --uts --mount true 2>/dev/null; then
    echo "SKIP: cannot make network, UTS and mount namespaces here (unshare --net --uts --mount failed)"
    exit 77
fi
probe="xsp$$"
if ! ip link add "${probe}b" type bridge 2>/dev/null; then
    echo "SKIP: cannot make a bridge (ip link add type bridge failed)"
    exit 77
fi
ip link del "${probe}b" 2>/dev/null

SLURM_UP="$XS_SOURCE_ROOT/deploy/slurm/cluster-up.sh"
SLURM_DOWN="$XS_SOURCE_ROOT/deploy/slurm/cluster-down.sh"
NODES=${NODES:-3}

# cluster_up [N]: brings the cluster up (N nodes, default $NODES) and exports SLURM_CONF.
cluster_up() {
    local out t0=$SECONDS
    # $TMP (job folders, scene root, wrappers) and the worker's folder, should the build be
    # under /tmp, which each node has of its own.
    if ! out=$(XS_CLUSTER_SHARED="$TMP:$(dirname "$XSWORKER")" XS_CLUSTER_CPUS=1 XS_SLURMD_TIMEOUT=${XS_SLURMD_TIMEOUT:-10} \
        "$SLURM_UP" "${1:-$NODES}" "$SLURM_DIR" 2>"$TMP/cluster-up.err"); then
        fail "cluster-up.sh failed: $(cat "$TMP/cluster-up.err")"
        finish
        exit 1
    fi
    SLURM_CONF=$(printf '%s\n' "$out" | sed -n 's/^SLURM_CONF=//p')
    CLUSTER_NODES=$(printf '%s\n' "$out" | sed -n 's/^XS_CLUSTER_NODES=//p')
    export SLURM_CONF
    echo "cluster of ${1:-$NODES} nodes ($CLUSTER_NODES) up in $((SECONDS - t0)) s"
}

# node_ns NODE: the node's network namespace; node_pids NODE: every process in it (its slurmd,
# slurmstepd and tasks).
node_ns() { awk -v n="$1" '$1 == "netns" && $2 ~ "-" n "$" { print $2 }' "$SLURM_DIR/pids"; }
node_pids() { ip netns pids "$(node_ns "$1")" 2>/dev/null; }

# node_state NODE: the node's state as sinfo prints it (idle, mixed, down*, drained, ...).
node_state() { sinfo -h -N -n "$1" -o '%T' 2>/dev/null | head -1; }

# running_on NODE: some task of ours runs on NODE.
running_on() { squeue -h -t R -o '%N' | grep -qx "$1"; }

# tasks_on_nodes: the number of distinct nodes running tasks now.
tasks_on_nodes() { squeue -h -t R -o '%N' | sort -u | grep -c .; }

# A worker wrapper line that records every task's run: "JOBNAME TILE NODE START" in
# $ctl/runs (not the prepass, which runs the same --worker on the daemon's machine, no XS_TILE).
RECORD_RUN='[ -z "${XS_TILE:-}" ] || echo "${SLURM_JOB_NAME:-?} $t $(hostname) $(date +%s.%N)" >>"$ctl/runs"'

# nodes_start WRAP_BODY: the usual start of a test here: a 3-node cluster, the gold reference
# ($TMP/ref-gold.exr, slurm_gold_ref), and the worker wrapper ($TMP/wrap.sh, slurm_wrap) that
# records every run ($RECORD_RUN) and then runs WRAP_BODY; t0 is when the cluster was up.
nodes_start() {
    cluster_up 3
    t0=$SECONDS
    slurm_gold_ref
    slurm_wrap "$RECORD_RUN
$1"
}
