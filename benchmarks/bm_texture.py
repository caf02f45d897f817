"""Low-poly meshes at texel resolution: vertex colours against a texture (xatlas atlas), side by side.

    python benchmarks/bm_texture.py [--steps 150] [--only airplane-bricks,airplane-coffee,ant-bricks,ant-coffee]

Each case stylises a mesh that pyvista's wheel ships (``airplane.ply``: 1,335
vertices; ``ant.ply``: 486; neither has a UV map) with a regular style (the
calibration corpus's bricks) and a photograph (scikit-image's coffee), twice,
with the library's defaults: ``mesh_colours="vertex"`` and ``"texture"`` (an
xatlas atlas sized from the style's detail). Both results are saved as GLB,
read back, and scored on the same dense samples (``--eval`` per mesh, uniform
in area) of the surface, colours read through what was saved (vertex colours
or the texture): ``pointstyle.metrics.evaluate`` against the style laid at the
run's ``style_scale`` (palette, pattern, texture, structure; lower is nearer
the style). Seams: the atlas's seam edges (where a vertex has two UVs) are
found, their length said, and the neighbour colour difference within a band of
one texel around them against elsewhere (``metrics.seam_ratio``), on the baked
texture read back and, as the control, on the texel samples the optimiser
coloured (no bake, so no seam: the band's own colour change, e.g. at a crease);
a texture ratio at the control's: the bake adds no seam. Sheets (content, style, vertex colours, texture, a close view
of a seam, the same with the seam drawn) go to
``benchmarks/results/texture_<case>.png``; numbers to ``texture.json`` / ``.md``.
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

UP = {"airplane.ply": "z", "ant.ply": "y"}  # the ant stands on +y (benchmarks/results/views_up.png)
CASES = {"airplane-bricks": ("airplane.ply", "bricks"), "airplane-coffee": ("airplane.ply", "coffee"),
         "ant-bricks": ("ant.ply", "bricks"), "ant-coffee": ("ant.ply", "coffee")}


def _style(name: str) -> np.ndarray:
    from pointstyle.data import calibration

    if name == "bricks":
        return calibration.bricks_image().image
    import skimage.data

    return getattr(skimage.data, name)()


def seam_edges(mesh) -> np.ndarray:
    """``(E, 2, 3)`` end points of the edges shared by two faces whose corners there have different UVs."""
    f, uv = mesh.faces, mesh.corner_uv
    rows = []
    for k in range(3):
        a, b = f[:, k], f[:, (k + 1) % 3]
        rows.append(np.stack([np.minimum(a, b), np.maximum(a, b), np.arange(len(f)), np.full(len(f), k)], 1))
    e = np.concatenate(rows)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e = e[order]
    same = (e[1:, 0] == e[:-1, 0]) & (e[1:, 1] == e[:-1, 1])
    out = []
    for i in np.flatnonzero(same):
        (v0, v1, f0, k0), (_, _, f1, k1) = e[i], e[i + 1]
        uv0 = {int(f[f0, k0]): uv[f0, k0], int(f[f0, (k0 + 1) % 3]): uv[f0, (k0 + 1) % 3]}
        uv1 = {int(f[f1, k1]): uv[f1, k1], int(f[f1, (k1 + 1) % 3]): uv[f1, (k1 + 1) % 3]}
        if any(np.abs(uv0[v] - uv1[v]).max() > 1e-9 for v in (int(v0), int(v1))):
            out.append(mesh.vertices[[v0, v1]])
    return np.asarray(out).reshape(-1, 2, 3)


def _near_segments(x: np.ndarray, seg: np.ndarray, radius: float) -> np.ndarray:
    """Points of ``x`` within ``radius`` of any segment."""
    from scipy.spatial import cKDTree

    # the segments as dense points (a tenth of the radius apart), then a ball query
    pts = []
    for a, b in seg:
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.1 * radius))) + 1)
        pts.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    d, _ = cKDTree(np.concatenate(pts)).query(x, k=1)
    return d <= radius


def run_case(name: str, steps: int, n_eval: int, out: Path) -> dict:
    import pyvista
    import torch

    import pointstyle as ps
    from pointstyle import metrics
    from pointstyle import mesh as M
    from pointstyle.cloud import PointCloud
    from pointstyle.io import image_to_cloud, load_mesh
    from pointstyle.metrics.seams import seam_ratio
    from pointstyle.prepare import normalise_cloud, prepare_style, sampling_regularity
    from pointstyle.render import save_png, sheet
    from pointstyle.ops import geometry

    mesh_file, style_name = CASES[name]
    path = Path(os.path.dirname(pyvista.examples.__file__)) / mesh_file
    content = M.as_mesh(load_mesh(path), "content")
    image = _style(style_name)
    style = image_to_cloud(image)
    runs, meshes = {}, {}
    for mode in ("vertex", "texture"):
        t = time.perf_counter()
        r = ps.stylize(str(path), image, steps=steps, mesh_colours=mode, progress=False, seed=0,
                       direction=UP[mesh_file])  # the style stands as the mesh does (the CLI's default)
        wall = time.perf_counter() - t
        glb = ps.save(r.mesh, out / f"texture_{name}_{mode}.glb", force=True)
        back = M.as_mesh(load_mesh(glb), "back")
        meshes[mode] = M.as_mesh(r.mesh, "result")
        runs[mode] = {"wall_seconds": wall, "samples": r.info["mesh"]["samples"],
                      "working_points": r.info["working_points"], "steps": r.steps - 1,
                      "loss_first": r.history[0], "loss_last": r.history[-1],
                      "texture": r.info["mesh"].get("texture"), "charts": r.info["mesh"].get("charts"),
                      "glb": str(glb), "glb_bytes": glb.stat().st_size,
                      "glb_textured": back.texture is not None, "stylize_result": r}
    # one dense evaluation sample of the surface, colours read through what each result holds
    ev = content.sample(n_eval, seed=1)
    c, _, _ = normalise_cloud(ev.cloud, torch.float64)
    h = geometry.point_spacing(c.xyz)
    s = prepare_style(style, h, 2.5, 20_000, 0, sampling_regularity(c.xyz))
    clouds = {}
    for mode, m in meshes.items():
        rgb = torch.from_numpy(m.colours_at(ev.face, ev.bary))
        clouds[mode] = PointCloud(c.xyz, c.normals, rgb)
        scores = metrics.evaluate(c, s, clouds[mode], result_unit=h, style_unit=h)
        runs[mode]["scores"] = {k: scores[k] for k in ("palette", "pattern", "texture", "structure",
                                                       "texture_ratio", "structure_ratio")}
    # the atlas's seams: where they run, and whether the colour jumps across them
    tex_mesh = meshes["texture"]
    seams = seam_edges(content.with_(corner_uv=tex_mesh.corner_uv))  # on the content's own (unsplit) vertices
    x_ev = ev.cloud.xyz.double().numpy()
    diag = float(np.linalg.norm(x_ev.max(0) - x_ev.min(0)))
    hh, ww = runs["texture"]["texture"]
    area = 0.5 * float(np.linalg.norm(np.cross(*(content.vertices[content.faces[:, k]] - content.vertices[content.faces[:, 0]]
                                                for k in (1, 2))), axis=1).sum())
    texel = np.sqrt(area / max(runs["texture"]["samples"], 1))  # one texel's side on the surface
    band = _near_segments(x_ev, seams, texel)
    seam_info = {"edges": len(seams), "length_over_diagonal": float(np.linalg.norm(seams[:, 1] - seams[:, 0], axis=1).sum()) / diag,
                 "texel_over_diagonal": texel / diag, "band_fraction": float(band.mean()),
                 "seam_ratio_texture": seam_ratio(clouds["texture"], band),
                 "seam_ratio_vertex": seam_ratio(clouds["vertex"], band)}
    # the control: the same band on the texel samples themselves (the colours the optimiser gave,
    # before any bake: no seam there by construction); the bake adds a seam where the texture's ratio
    # exceeds this one
    samples = runs["texture"]["stylize_result"].cloud
    seam_info["seam_ratio_samples"] = seam_ratio(samples, _near_segments(samples.xyz.double().numpy(), seams, texel))
    # the close view: round the longest seam edge, seen along the surface's mean normal there
    mid = seams.mean(1)
    centre = mid[np.argmax(np.linalg.norm(seams[:, 1] - seams[:, 0], axis=1))]
    dense = tex_mesh.sample(400_000, seed=2)
    xd = dense.cloud.xyz.double().numpy()
    near = np.linalg.norm(xd - centre, axis=1) < 0.08 * diag
    crop = dense.cloud.take(np.flatnonzero(near))
    drawn = crop.rgb.clone()
    on_seam = _near_segments(xd[near], seams, 0.4 * texel)
    drawn[torch.from_numpy(on_seam)] = torch.tensor([1.0, 0.0, 1.0], dtype=drawn.dtype)
    crop_seam = PointCloud(crop.xyz, crop.normals, drawn)
    n = crop.normals.double().numpy().mean(0)
    az, el = np.degrees(np.arctan2(n[1], n[0])), np.degrees(np.arcsin(np.clip(n[2] / np.linalg.norm(n), -1, 1)))
    close = [(az, float(np.clip(el, -80, 80))), (az + 35.0, float(np.clip(el, -80, 80)))]  # (z up)
    r_v, r_t = runs["vertex"], runs["texture"]
    img = sheet([("content", ev.cloud), ("style", style),
                 (f"vertex colours ({r_v['wall_seconds']:.0f} s)", clouds["vertex"]),
                 (f"texture {ww} x {hh} ({r_t['wall_seconds']:.0f} s)", clouds["texture"]),
                 ("close view at a seam", crop, "z", close), ("seam drawn (magenta)", crop_seam, "z", close)],
                up=UP[mesh_file], size=260,
                caption=f"{mesh_file} (pyvista, {len(content.vertices)} vertices) + {style_name}: "
                        f"{r_v['samples']} vertex-mode samples / {r_t['samples']} texel samples, {steps} steps; "
                        f"seam ratio {seam_info['seam_ratio_texture']:.2f} (texel samples before the bake "
                        f"{seam_info['seam_ratio_samples']:.2f})")
    save_png(img, RESULTS / f"texture_{name}.png", force=True)
    for mode in runs:
        runs[mode].pop("stylize_result")
    return {"mesh": mesh_file, "style": style_name, "vertices": len(content.vertices), "faces": len(content.faces),
            "eval_samples": n_eval, "runs": runs, "seams": seam_info, "sheet": str(RESULTS / f"texture_{name}.png"),
            "torch_threads": torch.get_num_threads()}


def to_markdown(rec: dict) -> str:
    lines = ["# Low-poly meshes: vertex colours against a texture", "",
             f"`{rec['command']}` — commit {rec['machine'].get('commit')}, {rec['machine'].get('cores', '')} cores, torch threads {rec['machine'].get('torch_threads', '')}", "",
             "Scores on the same dense samples of each surface, colours read through what was saved (lower is "
             "nearer the style). Seam ratio: neighbour colour difference within one texel of the atlas's seams over "
             "elsewhere; control: the same on the texel samples before the bake (no seam by construction).", "",
             "| case | V | mode | samples | texture | s | palette | pattern | texture dist. | structure | "
             "seam ratio (control) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in rec["results"].items():
        for mode, x in r["runs"].items():
            sc = x["scores"]
            tex = f"{x['texture'][1]} x {x['texture'][0]}, {x['charts']} charts" if x["texture"] else "-"
            seam = f"{r['seams'][f'seam_ratio_{mode}']:.2f}" + (f" ({r['seams']['seam_ratio_samples']:.2f})"
                                                                 if mode == "texture" else "")
            lines.append(f"| {name} | {r['vertices']} | {mode} | {x['samples']} | {tex} | {x['wall_seconds']:.1f} | "
                         f"{sc['palette']:.2f} | {sc['pattern']:.4f} | {sc['texture']:.2f} | {sc['structure']:.3f} | "
                         f"{seam} |")
    lines += ["", "Sheets: " + ", ".join(f"`benchmarks/results/texture_{n}.png`" for n in rec["results"]), ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--eval", type=int, default=60_000, help="dense evaluation samples per mesh")
    ap.add_argument("--out", default="out/texture", help="where the GLB results go")
    ap.add_argument("--only", default=",".join(CASES))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rec = {"command": "python benchmarks/bm_texture.py " + " ".join(sys.argv[1:]), "machine": machine(),
           "results": {}}
    for n in [x.strip() for x in args.only.split(",") if x.strip()]:
        r = rec["results"][n] = run_case(n, args.steps, args.eval, out)
        for mode, x in r["runs"].items():
            print(f"{n} {mode}: {x['samples']} samples, texture {x['texture']}, {x['wall_seconds']:.1f} s, "
                  f"structure {x['scores']['structure']:.3f} texture {x['scores']['texture']:.2f} "
                  f"palette {x['scores']['palette']:.2f}", flush=True)
        print(f"  seams: {r['seams']}", flush=True)
    write_json("texture.json", rec)
    from pointstyle.ops.files import write_text

    write_text(to_markdown(rec), RESULTS / "texture.md", force=True)
    print(f"wrote {RESULTS / 'texture.json'} and {RESULTS / 'texture.md'}")


if __name__ == "__main__":
    main()
