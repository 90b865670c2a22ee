# Helpers for the Slurm backend's integration tests (sourced after xsd_lib.sh): a private
# single-node Slurm brought up with deploy/slurm/slurm-up.sh under $TMP, always torn down on
# exit (by the PIDs it started), and the squeue checks the tests share. Skips (exit 77) when
# not root or when Slurm's or munge's binaries are missing.
if [ "$(id -u)" -ne 0 ]; then
    echo "SKIP: the Slurm tests bring up slurmd, which needs root"
    exit 77
fi
for b in munged slurmctld slurmd sbatch squeue scancel sinfo; do
    if ! command -v "$b" >/dev/null 2>&1 && [ ! -x "/usr/sbin/$b" ]; then
        echo "SKIP: $b not found (install slurm-wlm and munge: deploy/install-deps.sh)"
        exit 77
    fi
done

SLURM_DIR="$TMP/slurm"
SLURM_UP="$XS_SOURCE_ROOT/deploy/slurm/slurm-up.sh"
SLURM_DOWN="$XS_SOURCE_ROOT/deploy/slurm/slurm-down.sh"

slurm_cleanup() {
    if [ -n "$XSD_PID" ] && kill -0 "$XSD_PID" 2>/dev/null; then
        kill -KILL "$XSD_PID" 2>/dev/null
        wait "$XSD_PID" 2>/dev/null
    fi
    XSD_PID=
    "$SLURM_DOWN" "$SLURM_DIR" >/dev/null 2>&1
    xsd_cleanup
}
trap slurm_cleanup EXIT
trap 'exit 1' TERM INT HUP

# slurm_up: brings the cluster up and exports SLURM_CONF.
slurm_up() {
    local out
    if ! out=$("$SLURM_UP" "$SLURM_DIR" 2>"$TMP/slurm-up.err"); then
        fail "slurm-up.sh failed: $(cat "$TMP/slurm-up.err")"
        finish
        exit 1
    fi
    SLURM_CONF=$(printf '%s\n' "$out" | sed -n 's/^SLURM_CONF=//p')
    export SLURM_CONF
    export PATH="$PATH:/usr/sbin"
}

# slurm_jobs: every job and array task the private cluster still runs or queues.
slurm_jobs() { squeue -h -t PD,R,CG,CF,S -o '%i %T %j'; }
slurm_empty() { [ -z "$(slurm_jobs)" ]; }

# start_slurm_xsd [FLAGS...]: xsd on the Slurm backend, polling fast, tiles on $TMP/shared.
start_slurm_xsd() {
    start_xsd --backend slurm --slurm-dir "$TMP/shared" --slurm-conf "$SLURM_CONF" \
        --slurm-poll 0.2 "$@"
}

# slurm_gold_ref: the gold reference of the test scene in $TMP/ref-gold.exr, and $GOLD, the job
# that should equal it.
slurm_gold_ref() {
    reference "$ROOT/scene.json" gold 4 "$TMP/ref-gold.exr"
    GOLD='{"scene_path": "scene.json", "render": {"mode": "gold", "max_spp": 4}}'
}

# slurm_wrap BODY: writes $TMP/wrap.sh, a worker wrapper to give xsd as --worker. BODY (shell
# lines, best in single quotes) runs first, with $t the tile the task script exports as XS_TILE
# and $ctl the folder $TMP/ctl where the test leaves its per-tile orders; then the real worker.
slurm_wrap() {
    mkdir -p "$TMP/ctl"
    {
        printf '#!/bin/sh\nt=${XS_TILE:-x}\nctl=%s\n' "'$TMP/ctl'"
        printf '%s\n' "$1"
        printf 'exec %s "$@"\n' "'$XSWORKER'"
    } >"$TMP/wrap.sh"
    chmod +x "$TMP/wrap.sh"
}

# slurm_kill9_resume ID SECONDS WHAT FLAGS...: kill -9 of xsd while job ID runs (its array must
# stay in squeue), the tiles' sleep orders removed, xsd started again with FLAGS: the job must
# end done within SECONDS and equal $TMP/ref-gold.exr bit for bit ($TMP/restart.exr).
slurm_kill9_resume() {
    local id=$1 limit=$2 what=$3
    shift 3
    kill -KILL "$XSD_PID"
    wait "$XSD_PID" 2>/dev/null
    XSD_PID=
    check "the killed daemon left its array behind" test -n "$(slurm_jobs)"
    rm -f "$TMP"/ctl/sleep-*
    start_slurm_xsd "$@"
    wait_state "$id" done "$limit"
    fetch_result "$id" "$TMP/restart.exr"
    same_bits "$TMP/ref-gold.exr" "$TMP/restart.exr" "$what"
}
