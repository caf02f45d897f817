"""Showcase: meshes in, meshes out, with offsets, on meshes a pip package ships (pyvista's examples).

    python benchmarks/bm_mesh.py [--steps 40] [--samples 8000] [--out out/mesh] [--only ant,airplane,nut-offsets,ant-patch,ant-offsets]

For each case (pyvista's ``ant.ply``, ``airplane.ply``, ``nut.ply``, inside the
wheel's ``examples`` folder; see ``CASES``) ``pointstyle.stylize(mesh, style)``
(colours, the default network) or ``pointstyle.stylize(mesh, style, offsets=True,
network="patch")`` runs on ``max(samples, V)`` surface samples; the result mesh
(the input's faces and vertex order, vertex colours splatted back, vertices
moved along their normals) is saved as PLY and GLB under ``--out`` and read
back. Measured per mesh: Chamfer and Hausdorff distance of the result's samples
to the content's over the content's bounding-box diagonal; flipped faces and
self-intersecting face pairs (libigl ``tri_tri_intersection_test_3d``) before
and after; watertightness (trimesh) before and after; the largest offset; how
far the vertex colours are from the samples' (the carry-back's loss: the
mesh's colours read back at the samples, mean absolute difference, 0-1).
Sheets (content, style, result samples, the result mesh resampled from its
vertex colours) go to ``benchmarks/results/mesh_<name>.png``; numbers to
``benchmarks/results/mesh.json`` and ``mesh.md``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, write_json  # noqa: E402

SINGLE_STAGE = {"detail_sample": False, "pyramid": (1,), "pyramid_steps": (1.0,)}  # as offsets run: every sample
CASES = {  # name -> (mesh, style, offsets, options): colours with the library's defaults (network vgg19 for an
    # image style, coarse to fine: what a user gets); offsets with "patch"; ant-patch: colours only with "patch"
    # on one stage over every sample, the like-for-like reference for ant-offsets' style loss
    "ant": ("ant.ply", "demo_style.png", False, {}),
    "airplane": ("airplane.ply", "skimage:coffee", False, {}),
    "nut-offsets": ("nut.ply", "skimage:chelsea", True, {"network": "patch"}),
    "ant-patch": ("ant.ply", "demo_style.png", False, {"network": "patch", **SINGLE_STAGE}),
    "ant-offsets": ("ant.ply", "demo_style.png", True, {"network": "patch"}),
}


def _style(spec: str):
    from importlib import resources

    import pointstyle as ps

    if spec.startswith("skimage:"):
        import skimage.data

        from pointstyle.io import image_to_cloud

        return image_to_cloud(getattr(skimage.data, spec.split(":")[1])())
    with resources.as_file(resources.files("pointstyle") / "data" / spec) as p:
        return ps.load(p)


def run_case(name: str, steps: int, samples: int, out: Path) -> dict:
    import pyvista
    import torch

    import pointstyle as ps
    from pointstyle import mesh as M
    from pointstyle.io import as_cloud, load_mesh
    from pointstyle.losses import chamfer_hausdorff
    from pointstyle.render import save_png, sheet

    mesh_file, style_spec, offsets, options = CASES[name]
    path = Path(os.path.dirname(pyvista.examples.__file__)) / mesh_file
    content = load_mesh(path)
    style = _style(style_spec)
    t = time.perf_counter()
    kw = {"offsets": True, **options} if offsets else dict(options)
    r = ps.stylize(str(path), style, steps=steps, mesh_samples=samples, progress=False, seed=0, **kw)
    wall = time.perf_counter() - t
    mode = f"{'offsets' if offsets else 'colours'}, {r.info['network']}" + (", one stage" if options.get("pyramid") else "")
    style_loss = sum(v for k, v in r.losses.items() if k.startswith("style/") or k == "palette")
    info = r.info["mesh"]
    src = M.as_mesh(content, "content")
    content_samples = src.sample(info["samples"], seed=0)
    x, y = r.cloud.xyz.double(), content_samples.cloud.xyz.double()
    diag = float((y.max(0).values - y.min(0).values).norm())
    cd, hd = chamfer_hausdorff(x, y)
    res_mesh = M.as_mesh(r.mesh, "result")
    at_samples = res_mesh.colours_at(content_samples.face, content_samples.bary)
    carry_loss = float(np.abs(at_samples - r.cloud.rgb.double().numpy()).mean())
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for ext in (".ply", ".glb"):
        p = ps.save(r.mesh, out / f"mesh_{name}{ext}", force=True)
        back = load_mesh(p)
        written[ext] = {"path": str(p), "vertices": len(back.vertices), "faces": len(back.faces),
                        "faces_equal": bool(np.array_equal(back.faces, content.faces)),
                        "colours": back.visual.kind}
    mesh_view = as_cloud(r.mesh, "result", 20000)
    img = sheet([("content", as_cloud(content, "content", 20000)), ("style", style), ("result samples", r.cloud),
                 ("result mesh (vertex colours)", mesh_view)], size=200,
                caption=f"{mesh_file} (pyvista): {len(content.vertices)} vertices, {info['samples']} samples, "
                        f"{mode}, {r.steps - 1} steps, {wall:.0f} s")
    save_png(img, RESULTS / f"mesh_{name}.png", force=True)
    save_png(img, out / f"mesh_{name}.png", force=True)
    if not offsets:  # colours only: the vertices do not move
        wt = M.is_watertight(src.vertices, src.faces)
        si = M.self_intersections(src.vertices, src.faces)
        info = {**info, "flipped_faces": {"before": 0, "after": M.flipped_faces(src.vertices, res_mesh.vertices,
                                                                                src.faces)},
                "self_intersections": {"before": si, "after": M.self_intersections(res_mesh.vertices, src.faces),
                                       "added": 0},
                "watertight": {"before": wt, "after": M.is_watertight(res_mesh.vertices, res_mesh.faces)},
                "offset_scale": None, "offset_max_over_diagonal": 0.0}
    return {"mesh": mesh_file, "mode": mode,
            "style": style_spec, "vertices": len(content.vertices), "faces": len(content.faces),
            "samples": info["samples"], "steps": r.steps - 1, "stop_reason": r.stop_reason, "wall_seconds": wall,
            "loss_first": r.history[0], "loss_last": r.history[-1], "style_loss_last": style_loss,
            "losses": r.losses,
            "chamfer_rel": float(cd) / diag, "hausdorff_rel": float(hd) / diag,
            "flipped_faces": info["flipped_faces"], "self_intersections": info["self_intersections"],
            "watertight": info["watertight"], "offset_scale": info["offset_scale"],
            "offset_max_over_diagonal": info["offset_max_over_diagonal"],
            "carry_back_mean_abs": carry_loss, "written": written, "sheet": str(RESULTS / f"mesh_{name}.png"),
            "torch_threads": torch.get_num_threads()}


def to_markdown(rec: dict) -> str:
    lines = ["# Meshes in, meshes out (offsets)", "",
             f"`{rec['command']}` — {rec['machine'].get('processor') or ''} CPU, commit {rec['machine'].get('commit')}",
             "", "pointstyle.stylize(mesh path, style[, offsets=True, network='patch']); CD / HD: the result's samples "
             "to the content's over the diagonal; self-intersections: pairs of faces sharing no vertex that "
             "intersect (libigl tri_tri_intersection_test_3d); carry-back: mean |vertex-interpolated colour - "
             "sample colour| (0-1); loss: the total before the first step and after the last; style: its "
             "style and palette terms at the end (comparable between runs of one network only).", "",
             "| case | mode | V / F | samples | steps | s | loss | style | CD/diag | HD/diag | max offset/diag | "
             "flipped (before→after) | self-int. (before→after, added) | watertight | carry-back | PLY/GLB faces kept |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in rec["results"].items():
        si = r["self_intersections"]
        lines.append(
            f"| {name} ({r['mesh']}, {r['style']}) | {r['mode']} | {r['vertices']} / {r['faces']} | {r['samples']} | {r['steps']} | {r['wall_seconds']:.0f} "
            f"| {r['loss_first']:.3f}→{r['loss_last']:.3f} | {r['style_loss_last']:.3f} "
            f"| {r['chamfer_rel']:.4f} | {r['hausdorff_rel']:.4f} | {r['offset_max_over_diagonal']:.4f} | "
            f"{r['flipped_faces']['before']}→{r['flipped_faces']['after']} | {si['before']}→{si['after']}, "
            f"{si['added']} | {r['watertight']['before']}→{r['watertight']['after']} | "
            f"{r['carry_back_mean_abs']:.3f} | "
            f"{all(w['faces_equal'] for w in r['written'].values())} |")
    lines += ["", "Sheets (content, style, result samples, result mesh resampled from its vertex colours): " + ", ".join(f"`benchmarks/results/mesh_{n}.png`" for n in rec["results"]), ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--samples", type=int, default=8000)
    ap.add_argument("--out", default="out/mesh", help="where the PLY / GLB meshes and full-size sheets go")
    ap.add_argument("--only", default=",".join(CASES))
    args = ap.parse_args()
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    rec = {"command": "python benchmarks/bm_mesh.py " + " ".join(sys.argv[1:]), "machine": machine(),
           "results": {}}
    for n in names:
        rec["results"][n] = run_case(n, args.steps, args.samples, Path(args.out))
        r = rec["results"][n]
        print(f"{n} ({r['mode']}): loss {r['loss_first']:.3f} -> {r['loss_last']:.3f}, style {r['style_loss_last']:.3f}, "
              f"max offset/diag {r['offset_max_over_diagonal']:.4f}; CD/diag {r['chamfer_rel']:.4f} HD/diag {r['hausdorff_rel']:.4f} flipped {r['flipped_faces']} "
              f"self-int {r['self_intersections']} watertight {r['watertight']} ({r['wall_seconds']:.0f} s)",
              flush=True)
    write_json("mesh.json", rec)
    from pointstyle.ops.files import write_text

    write_text(to_markdown(rec), RESULTS / "mesh.md", force=True)
    print(f"wrote {RESULTS / 'mesh.json'} and {RESULTS / 'mesh.md'}")


if __name__ == "__main__":
    main()
