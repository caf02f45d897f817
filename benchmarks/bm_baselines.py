"""Every method through ``stylize(method=...)`` on the benchmark pairs, side by side.

    python benchmarks/bm_baselines.py [--steps N] [--points N] [--pairs blob-stripes ...]
    python benchmarks/bm_baselines.py --tsne-sizes 2000 4000 8000   # also time t-SNE against N

For each pair (``pointstyle.data.pairs``: smooth-coloured shapes, textured images) and
each method: wall time (split by stage for the unwrap routes), the network-free
palette ratio, variogram pattern distance and texture distance
(``pointstyle.stylize.evaluate_result``), the seam ratio (mean colour
difference of neighbours across the equirectangular cut meridian phi = pi
over the mean of that across seven other meridians (phi = k pi / 4), where the
image is continuous:
``pointstyle.metrics.cut_ratio``; about 1 where nothing is cut), the pole
ratio (mean neighbour colour difference within two spacings of the polar axis
over that elsewhere), and the Chamfer / Hausdorff distance of the result to the content
relative to its bounding-box diagonal (the "noise sphere" measure, for methods
that move points).

Writes ``benchmarks/results/baselines.json``, ``baselines.md``, one sheet per
pair ``baselines_<pair>.png``, ``baselines_seams.png`` (pointstyle and the
equirect unwrap seen from the cut's side) and, with ``--tsne-sizes``,
``baselines_tsne.json`` (names suffixed with ``--tag``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, write_json  # noqa: E402

from pointstyle.apps.bench import METHODS  # noqa: E402

# the bench suite's methods, plus the equirect route with its image optimisation started from noise
RUNS = {name: METHODS[name] for name in ("pointstyle", "pointstyle-offsets", "pointstyle-offsets-local", "reinhard",
                                         "psnet", "mazeika-xyz", "mazeika-rgb", "unwrap-equirect")}
RUNS["unwrap-equirect-noise"] = {"method": "unwrap-equirect", "method_options": {"init": "noise"}}
RUNS["unwrap-tsne"] = METHODS["unwrap-tsne"]


def tsne_scaling(sizes, seed: int = 0) -> list[dict]:
    """Seconds of the two projections alone against the number of points (demo blob)."""
    from pointstyle.baselines.unwrap import equirect_project, tsne_project
    from pointstyle.data.make_demo import demo_content

    rows = []
    for n in sizes:
        cloud = demo_content(n, seed=seed)
        t0 = time.perf_counter()
        equirect_project(cloud.xyz)
        t1 = time.perf_counter()
        tsne_project(cloud.xyz, cloud.normals, seed=seed)
        t2 = time.perf_counter()
        rows.append({"points": n, "equirect_s": t1 - t0, "tsne_s": t2 - t1})
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--points", type=int, default=4000)
    ap.add_argument("--pairs", nargs="+", default=["blob-stripes", "blob-coffee", "torus-ihc", "ant-chelsea"])
    ap.add_argument("--methods", nargs="+", default=list(RUNS), choices=list(RUNS))
    ap.add_argument("--tsne-sizes", nargs="*", type=int, default=[])
    ap.add_argument("--tag", default="", help="suffix of the output names (baselines<tag>.json ...)")
    args = ap.parse_args()
    import pointstyle as ps
    from pointstyle import metrics
    from pointstyle.ops import geometry
    from pointstyle.data.pairs import pairs
    from pointstyle.metrics import equirect_cut_sides, equirect_seam_bands
    from pointstyle.losses import chamfer_hausdorff
    from pointstyle.render import save_png, sheet
    from pointstyle.stylize import evaluate_result

    rows, seam_columns = [], []
    for pair, content, style in pairs(args.pairs, args.points):
        diag = float((content.xyz.max(0).values - content.xyz.min(0).values).norm())
        width = 2.0 * geometry.point_spacing(content.xyz.double())
        _, poles = equirect_seam_bands(content.xyz, width)
        cut = equirect_cut_sides(content.xyz, 1.5 * width, np.pi)
        control = [equirect_cut_sides(content.xyz, 1.5 * width, a * np.pi / 4) for a in (-3, -2, -1, 0, 1, 2, 3)]
        columns = [("content", content), ("style", style)]
        for name in args.methods:
            t0 = time.perf_counter()
            r = ps.stylize(content, style, steps=args.steps, seed=0, progress=False, **RUNS[name])
            seconds = time.perf_counter() - t0
            m = evaluate_result(content, style, r.cloud)
            ch, hd = chamfer_hausdorff(r.cloud.xyz.double(), content.xyz.double())
            on_content = ps.PointCloud(content.xyz, content.normals, r.cloud.rgb)  # seams: judged on the surface
            row = {"pair": pair, "method": name, "seconds": seconds,
                   **{k: m[k] for k in ("palette_ratio", "pattern", "texture", "texture_ratio")},
                   "seam_ratio": metrics.cut_ratio(on_content, cut, control),
                   "pole_ratio": metrics.seam_ratio(on_content, poles),
                   "chamfer_rel": float(ch) / diag, "hausdorff_rel": float(hd) / diag,
                   "stages": {k: r.info[k] for k in ("projection", "tsne", "nst", "readback") if k in r.info}}
            rows.append(row)
            print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
            columns.append((f"{name} ({seconds:.0f} s)", r.cloud))
            if name in ("pointstyle", "unwrap-equirect"):
                seam_columns.append((f"{pair}: {name}, seam {row['seam_ratio']:.2f}", r.cloud))
        save_png(sheet(columns, size=224), RESULTS / f"baselines_{pair}{args.tag}.png")
    if seam_columns:  # the cut meridian phi = pi faces the camera at azimuth 180 (x < 0)
        save_png(sheet(seam_columns, views=((180.0, 10.0), (180.0, 60.0)), size=256),
                 RESULTS / f"baselines_seams{args.tag}.png")
    write_json(f"baselines{args.tag}.json", {"machine": machine(), "steps": args.steps, "points": args.points, "rows": rows})
    lines = ["| pair | method | s | stages (s) | palette ratio | pattern | texture ratio | seam ratio | pole ratio "
             "| Chamfer / diag | Hausdorff / diag |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        st = ", ".join(f"{k} {v:.1f}" for k, v in r["stages"].items())
        lines.append(f"| {r['pair']} | {r['method']} | {r['seconds']:.1f} | {st} | {r['palette_ratio']:.3f} "
                     f"| {r['pattern']:.3f} | {r['texture_ratio']:.3f} | {r['seam_ratio']:.2f} | {r['pole_ratio']:.2f} "
                     f"| {r['chamfer_rel']:.4f} | {r['hausdorff_rel']:.4f} |")
    (RESULTS / f"baselines{args.tag}.md").write_text("\n".join(lines) + "\n")
    if args.tsne_sizes:
        write_json(f"baselines_tsne{args.tag}.json", {"machine": machine(), "rows": tsne_scaling(args.tsne_sizes)})


if __name__ == "__main__":
    main()
