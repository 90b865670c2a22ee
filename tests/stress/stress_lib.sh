# Shared by the stress scripts: the integration helpers (a real xsd on a Unix socket under
# $TMP, api/submit/wait_state/same_bits), a tiny scene so that many jobs render quickly, and
# the counts file that tests/stress/report.sh collects into the README's table.
#
# Counts: each script appends "KIND NAME VALUE" lines to $STRESS_COUNTS/<script>.txt (the
# folder is build/stress-counts when run by meson), e.g. "fault xsd_sigkill 20".
. "$(dirname "${BASH_SOURCE[0]}")/../integration/xsd_lib.sh"

STRESS_COUNTS=${STRESS_COUNTS:-$TMP/counts}
mkdir -p "$STRESS_COUNTS"
COUNTS_FILE="$STRESS_COUNTS/$(basename "$0" .sh).txt"
: >"$COUNTS_FILE"

# XS_STRESS_LIGHT (set by meson in sanitizer builds, where rendering is ~20x slower): scripts
# use fewer samples per pixel. light N M: N normally, M when light.
light() { if [ -n "${XS_STRESS_LIGHT:-}" ]; then echo "$2"; else echo "$1"; fi; }

# count KIND NAME VALUE: one line of the report.
count() { printf '%s %s %s\n' "$1" "$2" "$3" >>"$COUNTS_FILE"; }

# The tiny scene: 16x12, two shapes in a thin fog; a gold job of 4 spp renders in well under
# a second, so the scripts can run dozens of jobs.
cat >"$ROOT/tiny.json" <<'JSON'
{"film": {"width": 16, "height": 12, "seed": 3},
 "camera": {"eye": [0, 1.3, 5], "look_at": [0, 0.9, 0], "fov_deg": 45},
 "materials": {"floor": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]},
   "red": {"type": "plastic", "albedo": [0.8, 0.1, 0.1], "roughness": 0.3}},
 "shapes": [{"type": "quad", "origin": [-4, 0, -4], "edge_u": [8, 0, 0], "edge_v": [0, 0, 8], "material": "floor"},
   {"type": "sphere", "center": [-0.5, 0.6, 0], "radius": 0.6, "material": "red"}],
 "lights": [{"type": "point", "position": [1, 3, 2], "intensity": [30, 30, 30]},
   {"type": "environment", "radiance": [0.05, 0.05, 0.08]}],
 "media": [{"bounds": {"min": [-4, 0, -3], "max": [4, 3, 4]},
   "sigma_a": [0.01, 0.01, 0.01], "sigma_s": [0.2, 0.2, 0.2], "g": 0.2,
   "density": {"type": "constant", "value": 1}}],
 "integrator": {"max_depth": 3}}
JSON

# rss_kb PID: resident set size of a process in KiB (from /proc).
rss_kb() { awk '$1 == "VmRSS:" { print $2 }' "/proc/$1/status" 2>/dev/null; }

# job_ids_listed: "ID NAME" of every job the daemon lists, one a line.
job_ids_listed() {
    api GET '/v1/jobs?limit=1000000' | python3 -c '
import json, sys
for j in json.load(sys.stdin)["jobs"]:
    print(j["id"], j["name"])'
}
