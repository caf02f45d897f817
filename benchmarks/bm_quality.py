"""Quality: palette and structure of each method on content/style pairs.

    python benchmarks/bm_quality.py            # 6 pairs x 9 methods (about 30 minutes here)
    python benchmarks/bm_quality.py --quick    # 1 pair, 30 steps
    python benchmarks/bm_quality.py --methods vgg19-gram,local --pairs capsule-bricks --tag _x

For each pair the content is a smooth-coloured shape and the style a textured
image or cloud (``pointstyle.data.pairs``). Methods: pointstyle's default
(``vgg19`` on the surface, Gram + palette term), ``vgg19`` with sliced
Wasserstein, the library's trained ``local`` network (sliced Wasserstein: the
default before ``vgg19``; and with Gram), the weight-free oriented ``patch``
pyramid, ``local`` with random weights, the Mazeika-Whitehead ``pointnet-mw``
with random weights, Visser's equirectangular unwrap + Gatys VGG19 (image styles
only) and a plain Lab mean/std (Reinhard) recolour. Metrics (``pointstyle.metrics``, no network):

- ``palette_ratio``: Lab sliced-Wasserstein distance result -> style over
  content -> style (lower is better; the bar is 0.5);
- ``pattern``: mean |variogram(result) - variogram(style)| over lags of 1, 2,
  4, 8, 16 content spacings, both measured in the content's normalised frame
  with the style laid at ``style_scale`` (lower is better). It compares the
  shape of colour variation only, so a pattern in the wrong colours scores as
  well as in the right ones;
- ``texture``: palette-aware multi-scale local colour statistics (Lab mean and
  standard deviation in balls of 1-16 spacings, sliced W2 against the style's),
  Lab units (lower is better); ``texture_ratio`` divides by the content's;
- ``structure``: bidirectional nearest-neighbour distance of rotation-normalised
  Lab patches at 1, 2 and 4 spacings (``pointstyle.metrics.structure``; the
  measure that passed the calibration, ``bm_calibration.py``), Lab units (lower
  is better); ``structure_ratio`` divides by the content's.

Writes ``benchmarks/results/quality.json``, ``quality.md`` and one sheet PNG
per pair (``quality_<pair>.png``) with every method from two views.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, write_json  # noqa: E402


METHODS = {
    "vgg19-gram": {},  # the default: vgg19 on the surface, Gram + palette 16
    "vgg19-swd": {"network": "vgg19", "style_loss": "swd"},
    "local": {"network": "local"},  # the library's trained point network, SWD (the default before vgg19)
    "local-gram": {"network": "local", "style_loss": "gram", "palette_weight": 1.0},
    "patch": {"network": "patch"},
    "local-random": {"network": "local", "weights": "random"},
    "pointnet-mw": {"network": "pointnet-mw", "weights": "random"},
    "unwrap-equirect": {"method": "unwrap-equirect"},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--methods", default=None, help="comma-separated subset of the methods")
    ap.add_argument("--pairs", default=None, help="comma-separated subset of the pairs")
    ap.add_argument("--tag", default="", help="suffix of the output files")
    args = ap.parse_args()
    import pointstyle as ps
    from pointstyle import metrics
    from pointstyle.ops import geometry
    from pointstyle.data.pairs import PAIR_NAMES, pairs
    from pointstyle.baselines import reinhard
    from pointstyle.render import save_png, sheet
    from pointstyle import StyleConfig
    from pointstyle.grid import is_flat
    from pointstyle.prepare import normalise_cloud, prepare_style, sampling_regularity

    steps = args.steps or (30 if args.quick else StyleConfig().steps)
    rows = []
    methods = {k: v for k, v in METHODS.items() if args.methods is None or k in args.methods.split(",")}
    names = args.pairs.split(",") if args.pairs else (PAIR_NAMES[:1] if args.quick else PAIR_NAMES)
    for name, content, style in pairs(names):
        c_n, _, _ = normalise_cloud(content, torch.float64)
        h = geometry.point_spacing(c_n.xyz)
        scale = StyleConfig().style_scale
        s_n = prepare_style(style, h, scale, StyleConfig().max_style_points, 0, sampling_regularity(c_n.xyz))
        columns = [("content", content), ("style", style)]
        results = {}
        for method, kw in methods.items():
            if kw.get("method", "").startswith("unwrap") and not is_flat(style):
                continue  # the unwrap routes need an image style
            t0 = time.perf_counter()
            r = ps.stylize(content, style, steps=steps, progress=False, **kw)
            results[method] = (r.cloud, time.perf_counter() - t0, r)
        t0 = time.perf_counter()
        results["reinhard"] = (reinhard(content, style), time.perf_counter() - t0, None)
        for method, (cloud, seconds, r) in results.items():
            res_n = ps.PointCloud(c_n.xyz, c_n.normals, cloud.rgb.double())
            m = metrics.evaluate(c_n, s_n, res_n, result_unit=h, style_unit=h)
            row = {"pair": name, "method": method, "seconds": seconds,
                   "steps": None if r is None else r.steps - 1,
                   "network_init": None if r is None else r.info["network_init"],
                   **{k: m[k] for k in ("palette", "palette_content", "palette_ratio", "pattern",
                                        "pattern_content", "texture", "texture_content", "texture_ratio",
                                        "structure", "structure_content", "structure_ratio")},
                   "variogram_result": m["variogram_result"], "variogram_style": m["variogram_style"],
                   "lags": m["lags"]}
            rows.append(row)
            print(f"{name:14s} {method:15s} palette_ratio={row['palette_ratio']:.3f} pattern={row['pattern']:.3f} "
                  f"(content {row['pattern_content']:.3f}) texture={row['texture']:.2f} "
                  f"(content {row['texture_content']:.2f}) {seconds:.1f}s", flush=True)
            columns.append((f"{method} ({seconds:.0f} s)", cloud))
        save_png(sheet(columns, size=256), RESULTS / f"quality_{name}{'_quick' if args.quick else ''}{args.tag}.png")
    tag = ("_quick" if args.quick else "") + args.tag
    write_json(f"quality{tag}.json", {"machine": machine(), "steps": steps, "points": 8000, "rows": rows})
    lines = ["| pair | method | palette ratio (<= 0.5 wanted) | structure (content's) | structure ratio "
             "| pattern distance (content's) | texture distance, Lab (content's) | texture ratio | s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['pair']} | {r['method']} | {r['palette_ratio']:.3f} | {r['structure']:.1f} "
                     f"({r['structure_content']:.1f}) | {r['structure_ratio']:.3f} | {r['pattern']:.3f} "
                     f"({r['pattern_content']:.3f}) | {r['texture']:.2f} ({r['texture_content']:.2f}) "
                     f"| {r['texture_ratio']:.3f} | {r['seconds']:.1f} |")
    (RESULTS / f"quality{tag}.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
