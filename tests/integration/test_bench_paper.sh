#!/usr/bin/env bash
# The paper's experiment (tests/bench/paper.sh, `ninja bench-paper` in the README) end to end
# on films 1/8 of their size: a reference, gold, gold2, xs, x, s and xs-adaptive per scene and
# the run-time-against-error curves, then the tables, CSV files, plots and prepass maps it
# promises. --max-depth must reach every scene copy (the reference's too), and --tables-only
# must rebuild the same results.md from the CSV files. The figures themselves are the
# benchmark's business; here only their shape and sanity: gold spends 16 spp, xs fewer, every
# metric a finite number.
. "$(dirname "$0")/lib.sh"
PAPER="$XS_SOURCE_ROOT/tests/bench/paper.sh"
OUT="$TMP/paper"
run() { XS_BUILD_ROOT="$TMP" bash "$PAPER" "$@" --out "$OUT"; }

expect_ok "paper.sh, 2 scenes at 1/8 size" run --quick --scale 0.125 --ref-spp 8 --points "1 2 4" \
    --scenes "sample balls_b" --max-depth 1
for f in results.md timing.csv metrics.csv curves.csv equal_time.csv maps.csv run.env; do
    CHECKS=$((CHECKS + 1))
    [ -s "$OUT/$f" ] || fail "no $f written"
done
for s in sample balls_b; do
    for f in curve.png maps/x.png maps/s.png maps/xs.png maps/depth.png ref.png gold.png xs.png \
        xs-adaptive.png xs-flip-gold.png; do
        CHECKS=$((CHECKS + 1))
        head -c 8 "$OUT/$s/$f" 2>/dev/null | od -An -c | grep -q "P   N   G" || fail "$s/$f is not a PNG"
    done
    for f in scene gold2 ref; do
        CHECKS=$((CHECKS + 1))
        grep -q '"max_depth": 1[,}[:space:]]' "$OUT/$s/$f.json" ||
            fail "--max-depth 1 did not reach $s/$f.json: $(grep max_depth "$OUT/$s/$f.json")"
    done
    for t in "## Summary" "## Figure 5" "## Tables 1 and 2: against gold" "## Targets" "| $s |"; do
        CHECKS=$((CHECKS + 1))
        grep -qF -- "$t" "$OUT/results.md" || fail "results.md lacks \"$t\""
    done
done
CHECKS=$((CHECKS + 1))
grep -q "integrator.max_depth of every scene set to 1" "$OUT/results.md" ||
    fail "results.md does not say the depth was overridden"
# Gold spends 16 spp everywhere, xs fewer; every mode has a time.
CHECKS=$((CHECKS + 1))
awk -F, 'NR > 1 && $2 == "gold" && $9 + 0 != 16 { bad = bad " gold:" $1 "=" $9 }
         NR > 1 && $2 == "xs" && !($9 + 0 >= 1 && $9 + 0 < 16) { bad = bad " xs:" $1 "=" $9 }
         NR > 1 && !($4 + 0 > 0) { bad = bad " no time:" $1 "/" $2 }
         END { if (bad) { print bad; exit 1 } }' "$OUT/timing.csv" >"$TMP/bad" ||
    fail "timing.csv:$(cat "$TMP/bad")"
# Every metric of every pair is a finite number; both scenes and both references are there.
CHECKS=$((CHECKS + 1))
awk -F, 'NR > 1 { for (i = 4; i <= NF; i++) if ($i !~ /^-?[0-9.]+(e[-+]?[0-9]+)?$/) bad = bad " " $1 "/" $2 "/" $3 ":" i "=" $i
                  seen[$1 "," $2 "," $3] = 1 }
         END { n = split("sample balls_b", sc, " ")
               for (k = 1; k <= n; k++) { if (!((sc[k] ",xs,gold") in seen)) bad = bad " missing " sc[k] " xs/gold"
                                           if (!((sc[k] ",xs-adaptive,reference") in seen)) bad = bad " missing " sc[k] " xs-adaptive/reference" }
               if (bad) { print bad; exit 1 } }' "$OUT/metrics.csv" >"$TMP/bad" ||
    fail "metrics.csv:$(cat "$TMP/bad")"
cp "$OUT/results.md" "$TMP/results.first"
expect_ok "paper.sh --tables-only" run --tables-only
CHECKS=$((CHECKS + 1))
cmp -s "$TMP/results.first" "$OUT/results.md" || fail "--tables-only rebuilt a different results.md"

[ "$FAILS" -eq 0 ] || { echo "$FAILS of $CHECKS checks failed" >&2; exit 1; }
echo "paper.sh: $CHECKS checks passed"
