"""Ad-hoc check of the mix-in sweep (needs the per-run PLYs, which are not committed: rerun the sweep).

    python benchmarks/results/sweep_mixin/shape_check.py OUT_DIR

For some style weights of each method: the Chamfer distance (sum of both directions) of the result
to the content in the content's frame (unit diagonal), of the result's *shape* to the style sphere's
(each centred and scaled to unit bounding-box diagonal), and the result's bounding-box diagonal over
the content's. Does the baseline become the style's sphere, or just noise?
"""

import csv
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from pointstyle.data.pairs import pairs
from pointstyle.io import load


def chamfer(a, b):
    return cKDTree(b).query(a)[0].mean() + cKDTree(a).query(b)[0].mean()


def unit(x):
    x = x - (x.max(0) + x.min(0)) / 2
    return x / np.linalg.norm(x.max(0) - x.min(0))


out = Path(sys.argv[1])
(_, content, style), = pairs(["torus-cells"], 2048, seed=0)
C, S = (p.xyz.numpy().astype(float) for p in (content, style))
diag, centre = np.linalg.norm(C.max(0) - C.min(0)), (C.max(0) + C.min(0)) / 2
print(f"content vs style, shapes: {chamfer(unit(C), unit(S)):.4f}")
keys = {(r["method"], float(r["style_weight"])): r["key"] for r in csv.DictReader(open(out / "runs.csv"))}
for method in ("mazeika", "pointstyle"):
    for e in (-4, 0, 2, 3, 5, 8, 15):
        X = load(out / "runs" / f"{keys[(method, 2.0 ** e)]}.ply").xyz.numpy().astype(float)
        print(f"{method:10s} 2^{e:<3d} to content {chamfer((X - centre) / diag, (C - centre) / diag):.4f}"
              f" | shape vs style {chamfer(unit(X), unit(S)):.4f}"
              f" | bbox diagonal / content's {np.linalg.norm(X.max(0) - X.min(0)) / diag:.2f}")
