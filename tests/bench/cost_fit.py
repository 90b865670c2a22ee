#!/usr/bin/env python3
"""Fits the cost model's weights (worker/cost.c) on measured tile times.

    cost_fit.py TERMS.csv [TERMS.csv ...]

Each row of the CSV files (bench_tiles --terms, with maps from `xsworker prepass --cost-terms`)
is one rendered tile: its least CPU time over a few processes, less a 1-pixel process, and the
work its pixels' samples and light paths do, summed from the cost pilot's counts (camera
samples, pixels, closest-hit rays, shadow rays, majorant cells, density ns, light paths, the
film pixels of the light shares it traces, and the camera rays times the lights each weighs for
equiangular sampling).

The fit is the least-squares solution of cpu_s = sum_k w_k term_k in relative error (each row
divided by its time), with non-negative weights (a term whose weight comes out negative is
dropped and the rest refitted). It prints the weights in ns per unit, and for each scene the
range of predicted / actual CPU time relative to the scene's pooled ratio, which is what the
tiler needs (a scene-wide scale does not move any cut).

No numpy: the normal equations are small and solved by Gaussian elimination.
"""
import csv
import sys

TERMS = ["samples", "pixels", "isect", "occl", "dda", "density_ns", "light_paths",
         "share_pixels", "isect_lights"]


def solve(a, b):
    n = len(b)
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(m[r][c]))
        if abs(m[p][c]) < 1e-300:
            return None
        m[c], m[p] = m[p], m[c]
        for r in range(n):
            if r != c:
                f = m[r][c] / m[c][c]
                for k in range(c, n + 1):
                    m[r][k] -= f * m[c][k]
    return [m[i][n] / m[i][i] for i in range(n)]


def fit(rows, use):
    while True:
        cols = [k for k in TERMS if k in use]
        ata = [[0.0] * len(cols) for _ in cols]
        atb = [0.0] * len(cols)
        for r in rows:
            t = r["cpu_s"]
            x = [r[k] / t for k in cols]
            for i in range(len(cols)):
                atb[i] += x[i]
                for j in range(len(cols)):
                    ata[i][j] += x[i] * x[j]
        w = solve(ata, atb)
        if w is None:
            sys.exit("cost_fit.py: singular normal equations (too few tiles or terms)")
        neg = [c for c, v in zip(cols, w) if v < 0]
        if not neg:
            return dict(zip(cols, w))
        use = [k for k in use if k != neg[0]]


def report(rows, w):
    by = {}
    for r in rows:
        by.setdefault(r["scene"], []).append(r)
    for s, rs in by.items():
        pred = [sum(w.get(k, 0) * r[k] for k in TERMS) for r in rs]
        ps, ts = sum(pred), sum(r["cpu_s"] for r in rs)
        q = [(p / r["cpu_s"]) / (ps / ts) for p, r in zip(pred, rs)]
        print(f"  {s:10s} {len(rs):3d} tiles: predicted/actual {min(q):.3f} .. {max(q):.3f}"
              f"  (scene time/prediction {ts / ps:.3f})")


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    rows = []
    for path in sys.argv[1:]:
        with open(path) as f:
            for r in csv.DictReader(f):
                d = {k: float(r[k]) for k in ["cpu_s"] + TERMS}
                d["scene"] = r["scene"]
                if d["cpu_s"] > 0:
                    rows.append(d)
    w = fit(rows, list(TERMS))
    print("weights (CPU ns per unit):")
    for k in TERMS:
        print(f"  {k:12s} {w.get(k, 0.0) * 1e9:10.2f}")
    report(rows, w)


if __name__ == "__main__":
    main()
