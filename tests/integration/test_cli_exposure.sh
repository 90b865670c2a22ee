#!/usr/bin/env bash
# xsworker render --png P --exposure E: every 8-bit value of the preview is the EXR's linear
# R, G, B times 2^E, clamped to [0, 1], through the sRGB curve and rounded (README.md,
# proto/png.h), checked by `exrtool preview` with its own sRGB formula; exposures change the
# preview and nothing else; bad exposures are refused naming the flag.
. "$(dirname "$0")/lib.sh"

SRC=${XS_SOURCE_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
"$JSONTOOL" set film.width 64 <"$SRC/scenes/sample.json" | "$JSONTOOL" set film.height 48 \
    >"$TMP/scene.json" || fail "cannot scale scenes/sample.json"
R=("$XSWORKER" render "$TMP/scene.json" --mode gold --max-spp 4 --quiet)

expect_ok "render without --exposure" "${R[@]}" -o "$TMP/e0.exr" --png "$TMP/default.png"
n=0
for e in 0 1 -1.5 2.7 -4; do
    n=$((n + 1))
    expect_ok "render --exposure $e" "${R[@]}" -o "$TMP/e$n.exr" --png "$TMP/e$n.png" --exposure "$e"
    expect_ok "exposure $e: the EXR does not change" "$EXRTOOL" same "$TMP/e0.exr" "$TMP/e$n.exr"
    CHECKS=$((CHECKS + 1))
    if ! "$EXRTOOL" preview "$TMP/e$n.exr" "$TMP/e$n.png" "$e" >"$TMP/pv" 2>&1; then
        fail "exposure $e: PNG is not sRGB(2^$e x linear): $(cat "$TMP/pv")"
        continue
    fi
    # The comparison means something only where the tone map is neither black nor white.
    read -r _ worst _ bad _ mid _ total <"$TMP/pv"
    echo "exposure $e: worst $worst level(s), $mid of $total values neither 0 nor 255"
    CHECKS=$((CHECKS + 1))
    [ "$mid" -gt $((total / 4)) ] || fail "exposure $e: only $mid of $total values in (0, 255)"
done
# The default is exposure 0; each other exposure gives another picture, and the files differ
# from what the neighbouring exposure's rule would give.
expect_ok "no --exposure is exposure 0" cmp "$TMP/default.png" "$TMP/e1.png"
for k in 2 3 4 5; do
    CHECKS=$((CHECKS + 1))
    cmp -s "$TMP/e1.png" "$TMP/e$k.png" && fail "exposure #$k gives the same PNG as exposure 0"
done
CHECKS=$((CHECKS + 1))
"$EXRTOOL" preview "$TMP/e1.exr" "$TMP/e2.png" 0 >/dev/null 2>&1 &&
    fail "exrtool preview accepts the +1 preview as exposure 0 (the check cannot fail)"

for bad in nan inf -inf abc 1x ""; do
    expect_exit 2 "--exposure" "--exposure '$bad' refused" \
        "${R[@]}" -o "$TMP/bad.exr" --png "$TMP/bad.png" --exposure "$bad"
done
expect_exit 2 "--exposure" "--exposure without a value refused" \
    "${R[@]}" -o "$TMP/bad.exr" --png "$TMP/bad.png" --exposure
finish
