#!/usr/bin/env bash
# The web page end to end in headless Debian Chromium (driven by playwright-core from
# tests/web, never a downloaded browser) against a real xsd on loopback TCP with a token:
# tests/web/e2e.mjs says what it checks. Screenshots of every view land in
# $XS_BUILD_DIR/web-screenshots. Skips (77) only when chromium or node is missing, or
# playwright-core is and cannot be installed (deploy/install-deps.sh installs all three).
. "$(dirname "$0")/xsd_lib.sh"
SRC=${XS_SOURCE_ROOT:?}
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}
if [ ! -x "$CHROMIUM" ] || ! command -v node >/dev/null; then
    echo "SKIP: needs $CHROMIUM and node (bash deploy/install-deps.sh)"
    exit 77
fi
if [ ! -d "$SRC/tests/web/node_modules/playwright-core" ]; then
    # What install-deps.sh does: playwright-core at the version package-lock.json pins.
    (cd "$SRC/tests/web" && npm ci --no-audit --no-fund >"$TMP/npm.log" 2>&1) || {
        echo "SKIP: playwright-core is missing and npm ci failed: $(tail -3 "$TMP/npm.log")"
        exit 77
    }
fi
OUT=${XS_BUILD_DIR:-$TMP}/web-screenshots
rm -rf "$OUT"
mkdir -p "$OUT"
TOKEN=browser-token-8910
printf '%s\n' "$TOKEN" >"$TMP/token"
chmod 600 "$TMP/token"

# A small benchmark CSV in the layout of tests/bench/paper.sh's curves.csv.
mkdir -p "$TMP/bench/quick"
{
    echo 'scene,method,max_spp,wall_s,cpu_s,samples,mean_spp,mse,relmse,psnr,ssim,flip_ldr,flip_hdr,flip_px,sq_px,vdp_mean,vdp_px'
    for m in gold:1.0 xs:0.45 xs-adaptive:0.5; do
        name=${m%%:*} f=${m##*:}
        for spp in 1 4 16 64; do
            awk -v n="$name" -v f="$f" -v s="$spp" 'BEGIN { printf "balls_a,%s,%d,%.3f,%.3f,1,%d,%.6f,0.1,20,0.5,%.6f,0.3,0.5,0.2,0.9,0.8\n", n, s, s * f, s * f, s, 0.1 / s, 0.3 / sqrt(s) }'
        done
    done
} >"$TMP/bench/quick/curves.csv"

# The worker: the real xsworker, except in jobs named "doomed..." (DOOMED, and the jobs of a
# batch e2e.mjs submits), where the worker dies whenever it is given tile 0 while $TMP/doom
# exists (so that tile runs out of --tile-attempts and the job fails; e2e.mjs removes the file,
# "fixing" the fault, before it retries the job from the page); every other tile of that job is
# rendered by the real worker behind a filter of its assignments.
touch "$TMP/doom"
cat >"$TMP/worker.sh" <<EOF
#!/bin/bash
if [ "\$1" != serve ] || ! grep -q '"name":[[:space:]]*"doomed' "\$3/job.json" 2>/dev/null; then exec "$XSWORKER" "\$@"; fi
# \$\$ in the filter is this script's pid, which the exec makes the real worker's.
exec "$XSWORKER" "\$@" < <(while IFS= read -r l; do
    case "\$l" in *'"tile":0,'*) if [ -e "$TMP/doom" ]; then echo "doomed: this worker dies on tile 0" >&2; kill -KILL \$\$; exit; fi ;; esac
    printf '%s\n' "\$l"
done)
EOF
chmod +x "$TMP/worker.sh"

start_xsd --worker "$TMP/worker.sh" --tile-attempts 2 --workers 2 --max-jobs 1 --listen 127.0.0.1:0 --token-file "$TMP/token" \
    --bench-dir "$TMP/bench"
PORT=$(sed -n 's/.*tcp 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$XSD_LOG" | tail -1)

# Through the API: a long gold job (the one to cancel), a small xs job and its gold twin.
big=$(submit '{"scene_path": "scene.json", "name": "big-gold", "film": {"width": 192, "height": 144}, "render": {"mode": "gold", "max_spp": 384}}')
small=$(submit '{"scene_path": "scene.json", "name": "small-xs", "film": {"width": 64, "height": 48}, "render": {"mode": "xs", "max_spp": 16}}')
twin=$(submit '{"scene_path": "scene.json", "name": "small-gold", "film": {"width": 64, "height": 48}, "render": {"mode": "gold", "max_spp": 16}}')
doomed=$(submit '{"scene_path": "scene.json", "name": "doomed", "film": {"width": 64, "height": 48}, "render": {"mode": "gold", "max_spp": 16}}')

XS_URL="http://127.0.0.1:$PORT" XS_TOKEN="$TOKEN" XS_OUT="$OUT" XSD_PID="$XSD_PID" \
    XS_BIG="$big" XS_SMALL="$small" XS_TWIN="$twin" XS_DOOMED="$doomed" XS_DOOM_FLAG="$TMP/doom" CHROMIUM="$CHROMIUM" XS_PROFILE="$TMP/profile" \
    timeout 330 node "$SRC/tests/web/e2e.mjs"
rc=$?
# e2e.mjs stops xsd itself (SIGTERM) to see the page's "unreachable" message.
if [ -n "$XSD_PID" ]; then
    if [ "$rc" -ne 0 ]; then
        kill -TERM "$XSD_PID" 2>/dev/null # e2e.mjs may have failed before stopping it
    fi
    wait "$XSD_PID" 2>/dev/null
    code=$?
    XSD_PID=
    CHECKS=$((CHECKS + 1))
    [ "$code" -eq 0 ] || fail "xsd exited $code after the browser test's SIGTERM: $(tail -5 "$XSD_LOG")"
fi
[ "$rc" -eq 0 ] || fail "e2e.mjs failed (exit $rc)"
ls "$OUT"
finish
