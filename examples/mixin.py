"""The mix-in experiment of Mazeika & Whitehead: one shape takes the style of another.

    python examples/mixin.py [--steps N] [--weights=-4,0,4,8,15] [--out DIR]
                             [--points N] [--layer conv3] [--loss gram] [--init content]

Content: the demo blob shipped in the package (``demo_content``); style: a
trimesh torus coloured with red / blue stripes around its axis. The style
weight is swept over powers of two (exponents from ``--weights``, default every
power from -4 to 15) with content weight 1, for

- ``mazeika``: :func:`pointstyle.baselines.mazeika_transfer`, point positions
  optimised (``pointnet-mw``, one layer);
- ``pointstyle-offsets``: :func:`pointstyle.stylize` with ``offsets=True``
  (colours and bounded per-point offsets).

Writes ``DIR/mixin_sheet.png`` (one block of rows per method: content, style,
then one column per weight, labelled ``2^k``) and ``DIR/mixin.json``: per
method and weight, the Chamfer and Hausdorff distance of the result's points to
the content's, divided by the content's bounding-box diagonal (the "noise
sphere" measure: near 0 keeps the shape, order 0.1 and above has lost it).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch

import pointstyle as ps
from pointstyle import PointCloud
from pointstyle.baselines import mazeika_transfer
from pointstyle.losses import chamfer_hausdorff
from pointstyle.render import save_png, sheet


def striped_torus(points: int, seed: int = 1) -> PointCloud:
    """A torus (radii 1 and 0.3) with 12 alternating red / blue stripes around its axis."""
    import trimesh

    cloud = PointCloud.from_trimesh(trimesh.creation.torus(1.0, 0.3), points, seed=seed)
    xyz = cloud.xyz.double().numpy()
    angle = np.arctan2(xyz[:, 1], xyz[:, 0])
    on = (np.floor(angle / (np.pi / 6)) % 2 == 0)[:, None]
    rgb = np.where(on, [0.9, 0.25, 0.1], [0.1, 0.25, 0.85])
    return cloud.with_rgb(torch.from_numpy(rgb).to(cloud.xyz.dtype))


def shape_distance(result: PointCloud, content: PointCloud) -> dict[str, float]:
    """Chamfer (mean of each direction, summed) and Hausdorff distance of the point sets, over the content's diagonal."""
    x = result.xyz.detach().double()
    y = content.xyz.detach().double()
    diag = float((y.max(0).values - y.min(0).values).norm())
    cd, hd = chamfer_hausdorff(x, y)
    return {"chamfer_rel": float(cd) / diag, "hausdorff_rel": float(hd) / diag}


def parse_weights(text: str) -> list[int]:
    try:
        exps = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise SystemExit(f"--weights must be comma-separated integer exponents (e.g. -4,0,4), got {text!r}") from None
    if not exps:
        raise SystemExit("--weights names no exponent")
    return exps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=200, help="optimiser steps per run (default 200)")
    ap.add_argument("--weights", default=",".join(str(k) for k in range(-4, 16)),
                    help="style-weight exponents k (weight 2^k), comma-separated; write --weights=-4,0,4 "
                         "(with =, since the list starts with a minus) (default -4..15)")
    ap.add_argument("--out", default="out_mixin", help="output folder")
    ap.add_argument("--points", type=int, default=2048, help="points of the content and style clouds")
    ap.add_argument("--layer", default="conv3", help="pointnet-mw layer of the mazeika runs")
    ap.add_argument("--loss", default="gram", help="mazeika style loss: gram, squared, chamfer, hausdorff")
    ap.add_argument("--init", default="content", help="mazeika start: content or noise")
    args = ap.parse_args()
    if args.steps < 1:
        raise SystemExit(f"--steps must be at least 1, got {args.steps}")
    exps = parse_weights(args.weights)
    torch.manual_seed(0)

    from pointstyle.data.make_demo import demo_content

    content = demo_content(args.points)
    style = striped_torus(args.points)
    methods = {
        "mazeika": lambda w: mazeika_transfer(content, style, layer=args.layer, loss=args.loss, init=args.init,
                                              style_weight=w, content_weight=1.0, steps=args.steps),
        "pointstyle-offsets": lambda w: ps.stylize(content, style, offsets=True, network="patch", style_weight=w,
                                                   content_weight=1.0, steps=args.steps, progress=False),
    }
    record: dict = {
        "experiment": "mix-in (Mazeika & Whitehead 2018): style weight swept over powers of two, content weight 1",
        "content": f"pointstyle.data.make_demo.demo_content({args.points})",
        "style": f"trimesh torus(1.0, 0.3), {args.points} points, 12 red/blue stripes",
        "steps": args.steps,
        "mazeika": {"layer": args.layer, "loss": args.loss, "init": args.init},
        "measure": "chamfer_rel / hausdorff_rel: distance of result points to content points over the content's "
                   "bounding-box diagonal (Chamfer: mean of each direction, summed; Euclidean)",
        "pointstyle": ps.__version__, "torch": torch.__version__, "machine": platform.processor() or platform.machine(),
        "results": {},
    }
    blocks = []
    for name, run in methods.items():
        columns = [("content", content), ("style", style)]
        record["results"][name] = {}
        for k in exps:
            w = 2.0 ** k
            t = time.perf_counter()
            res = run(w)
            wall = time.perf_counter() - t
            d = shape_distance(res.cloud, content)
            record["results"][name][f"2^{k}"] = {
                "style_weight": w, **d, "wall_seconds": wall, "steps": res.steps - 1, "stop_reason": res.stop_reason,
                "final_loss": res.history[-1], "losses": res.losses,
            }
            columns.append((f"2^{k}  CD {d['chamfer_rel']:.3f}", res.cloud))
            print(f"{name:20s} w=2^{k:<3d} chamfer/diag {d['chamfer_rel']:.4f}  hausdorff/diag {d['hausdorff_rel']:.4f}"
                  f"  ({res.steps - 1} steps, {wall:.1f} s, {res.stop_reason})", flush=True)
        caption = (f"{name}: " + (f"pointnet-mw {args.layer}, {args.loss} loss, positions optimised, init {args.init}"
                                  if name == "mazeika" else "stylize(offsets=True), patch network")
                   + f"; {args.steps} steps; label: style weight, Chamfer/diagonal to the content")
        blocks.append(sheet(columns, size=220, caption=caption))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    width = max(b.shape[1] for b in blocks)
    padded = [np.pad(b, ((0, 0), (0, width - b.shape[1]), (0, 0)), constant_values=255) for b in blocks]
    save_png(np.concatenate(padded, axis=0), out / "mixin_sheet.png")
    (out / "mixin.json").write_text(json.dumps(record, indent=2, default=str))
    print(f"wrote {out}/mixin_sheet.png and {out}/mixin.json")


if __name__ == "__main__":
    main()
