"""The mix-in experiment of Mazeika & Whitehead: one shape takes the style of another.

    python examples/mixin.py [--steps N] [--weights=-4,0,4,8,15] [--out DIR]
                             [--points N] [--layer conv3] [--loss gram] [--init content] [--mesh]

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

``--mesh``: the same sweep on meshes, pointstyle's offset mode only. Content: a
watertight icosphere (2562 vertices); style: the striped torus as a mesh (vertex
colours). The mesh's vertices move along their normals under the cotangent-
Laplacian regulariser (:mod:`pointstyle.mesh`); each result is a mesh with the
content's faces, and ``mixin.json`` records per weight its flipped faces,
self-intersections and watertightness before and after (the content is
watertight, so is every result) and writes ``DIR/mixin_2^k.ply``.
``mazeika`` is left out there: it moves points freely, which a mesh cannot follow.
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
from pointstyle.io import as_cloud
from pointstyle.losses import chamfer_hausdorff
from pointstyle.mesh import Mesh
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


def striped_torus_mesh():
    """The striped torus of :func:`striped_torus` as a trimesh mesh with vertex colours."""
    import trimesh

    mesh = trimesh.creation.torus(1.0, 0.3)
    v = np.asarray(mesh.vertices)
    on = (np.floor(np.arctan2(v[:, 1], v[:, 0]) / (np.pi / 6)) % 2 == 0)[:, None]
    rgb = np.where(on, [0.9, 0.25, 0.1], [0.1, 0.25, 0.85])
    rgba = np.full((len(v), 4), 255, dtype=np.uint8)
    rgba[:, :3] = np.round(rgb * 255)
    mesh.visual.vertex_colors = rgba
    return mesh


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
    ap.add_argument("--mesh", action="store_true",
                    help="meshes in, meshes out: an icosphere takes the torus's style, pointstyle offsets only")
    args = ap.parse_args()
    if args.steps < 1:
        raise SystemExit(f"--steps must be at least 1, got {args.steps}")
    exps = parse_weights(args.weights)
    torch.manual_seed(0)

    if args.mesh:
        return main_mesh(args, exps)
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


def main_mesh(args: argparse.Namespace, exps: list[int]) -> None:
    """The sweep on meshes (``--mesh``)."""
    import trimesh

    from pointstyle.ops.files import write_json

    content_mesh = trimesh.creation.icosphere(subdivisions=4)
    content_mesh.visual.vertex_colors = np.tile([200, 200, 200, 255], (len(content_mesh.vertices), 1)).astype(np.uint8)
    style_mesh = striped_torus_mesh()
    samples = max(args.points, len(content_mesh.vertices))
    content = Mesh.from_trimesh(content_mesh).sample(samples, seed=0).cloud
    style = as_cloud(style_mesh, "style", samples)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record: dict = {
        "experiment": "mix-in on meshes: pointstyle offsets (vertices along their normals, cotangent-Laplacian "
                      "regulariser), style weight swept over powers of two, content weight 1",
        "content": f"trimesh icosphere(4): {len(content_mesh.vertices)} vertices, {len(content_mesh.faces)} faces, "
                   f"watertight {content_mesh.is_watertight}; {samples} surface samples",
        "style": "trimesh torus(1.0, 0.3) with 12 red/blue vertex-colour stripes",
        "steps": args.steps, "pointstyle": ps.__version__, "torch": torch.__version__,
        "measure": "chamfer_rel / hausdorff_rel: the result's samples to the content's, over the diagonal",
        "results": {},
    }
    columns = [("content", content), ("style", style)]
    for k in exps:
        w = 2.0 ** k
        t = time.perf_counter()
        res = ps.stylize(content_mesh, style, offsets=True, network="patch", style_weight=w, content_weight=1.0,
                         steps=args.steps, mesh_samples=samples, progress=False)
        wall = time.perf_counter() - t
        d = shape_distance(res.cloud, content)
        info = res.info["mesh"]
        record["results"][f"2^{k}"] = {"style_weight": w, **d, "wall_seconds": wall, "steps": res.steps - 1,
                                       "stop_reason": res.stop_reason, **{key: info[key] for key in (
                                           "offset_scale", "flipped_faces", "self_intersections", "watertight",
                                           "offset_max_over_diagonal")}}
        ps.save(res.mesh, out / f"mixin_2^{k}.ply", force=True)
        columns.append((f"2^{k}  CD {d['chamfer_rel']:.4f}", res.cloud))
        print(f"mesh w=2^{k:<3d} chamfer/diag {d['chamfer_rel']:.4f}  hausdorff/diag {d['hausdorff_rel']:.4f}  "
              f"flipped {info['flipped_faces']['after']}  self-intersections {info['self_intersections']['after']}  "
              f"watertight {info['watertight']['after']}  ({res.steps - 1} steps, {wall:.1f} s)", flush=True)
    save_png(sheet(columns, size=220, caption=f"meshes: stylize(icosphere mesh, offsets=True), patch network; "
                                               f"{args.steps} steps; label: style weight, Chamfer/diagonal"),
             out / "mixin_mesh_sheet.png")
    write_json(record, out / "mixin_mesh.json", force=True)
    print(f"wrote {out}/mixin_mesh_sheet.png, {out}/mixin_mesh.json and {out}/mixin_2^k.ply")


if __name__ == "__main__":
    main()
