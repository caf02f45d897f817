"""Renders that show the object: the fixed +z views against ``up`` and the views chosen from the object.

    python benchmarks/bm_views.py [--bk /work/shared/data/bk-scan105] [--before 0a9bc5d]

One row per object, the renderer of commit ``--before`` (fixed azimuths 30 and
210 deg, +z up, the frame spanning every point) on the left, today's default on
the right (``up`` from the file's convention or the capture's cameras, the
views from :func:`pointstyle.render.auto_views`, stray points out of the
frame). The objects: a +Y-up glTF asset (a cone on a box, written here as
``.glb``), pyvista's ``ant.ply`` (+Y up in a PLY: what ``--up y`` is for), a
facade slab whose normals face -y, and, with ``--bk``, the COLMAP sparse cloud
of a building scan (``points3D.txt`` in a capture folder). Writes
``results/views_up.png``.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def old_renderer(commit: str):
    """``pointstyle/render.py`` as it was at ``commit``, imported beside today's (same package)."""
    src = subprocess.run(["git", "show", f"{commit}:pointstyle/render.py"], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout
    spec = importlib.util.spec_from_loader("pointstyle._render_before", loader=None)
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = "pointstyle"
    exec(compile(src, f"{commit}:pointstyle/render.py", "exec"), mod.__dict__)
    return mod


def objects(tmp: Path, bk: Path | None):
    """``[(label, cloud, up), ...]``: up as the command line would choose it (``--up y`` for the ant)."""
    import numpy as np
    import trimesh

    import pointstyle as ps
    from pointstyle.render import up_for_file, up_from_cameras

    cone = trimesh.creation.cone(radius=0.5, height=1.5, sections=48)
    cone.apply_translation([0, 0, 0.4])
    box = trimesh.creation.box(extents=[1.4, 0.8, 0.4])
    box.apply_translation([0, 0, 0.2])
    asset = trimesh.util.concatenate([cone, box])
    z = asset.vertices[:, 2]
    colours = np.where(z[:, None] > 1.2, [220, 30, 30, 255], [200, 200, 200, 255]).astype(np.uint8)
    asset.visual.vertex_colors = colours
    asset.apply_transform([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1.0]])  # Z-up -> Y-up
    glb = tmp / "cone.glb"
    asset.export(glb)
    out = [("glTF asset (+Y up by the spec)", ps.load(glb, 20000), up_for_file(glb))]
    try:
        import pyvista.examples

        ant = Path(pyvista.examples.__file__).parent / "ant.ply"
        out.append(("pyvista ant.ply, --up y", ps.load(ant, 20000), "+y"))
    except ImportError:
        pass
    rng = np.random.default_rng(0)
    n = 30000
    x, h, d = rng.uniform(-4, 4, n), rng.uniform(0, 3, n), rng.uniform(0, 0.05, n)
    rgb = np.tile([0.8, 0.7, 0.5], (n, 1))
    rgb[(np.mod(x, 1) > 0.3) & (np.mod(x, 1) < 0.7) & (np.mod(h, 1) > 0.3) & (np.mod(h, 1) < 0.8)] = [0.2, 0.3, 0.7]
    rgb[(x > 3.2) & (h > 2.2)] = [0.8, 0.1, 0.1]  # a red corner: a mirrored view shows it on the left
    facade = ps.PointCloud.create(np.stack([x, d, h], 1), np.tile([0, -1.0, 0], (n, 1)), rgb)
    out.append(("facade slab, normals -y", facade, None))
    if bk is not None:
        from pointstyle.capture import read_capture

        out.append(("BK scan, COLMAP points3D.txt", ps.load(bk / "points3D.txt"),
                    up_from_cameras(read_capture(bk).cameras)))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bk", type=Path, default=None, help="a capture folder with points3D.txt (the BK scan)")
    p.add_argument("--before", default="0a9bc5d", help="the commit whose renderer is 'before'")
    p.add_argument("--size", type=int, default=220)
    args = p.parse_args()

    import numpy as np
    from PIL import Image, ImageDraw

    from pointstyle.render import render_views, save_png

    old = old_renderer(args.before)
    s = args.size
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, cloud, up in objects(Path(tmp), args.bk):
            tiles = old.render_views(cloud, size=s) + render_views(cloud, up=up, size=s)
            rows.append((label, np.concatenate(tiles, axis=1)))
    head, lab = 22, 18
    canvas = Image.new("RGB", (4 * s, head + len(rows) * (lab + s)), (255, 255, 255))
    d = ImageDraw.Draw(canvas)
    d.text((6, 5), f"before ({args.before}): fixed views, +z up", fill=(0, 0, 0))
    d.text((2 * s + 6, 5), "after: up from the file / cameras, views from the object", fill=(0, 0, 0))
    for i, (label, img) in enumerate(rows):
        y = head + i * (lab + s)
        d.text((6, y + 3), label, fill=(0, 0, 0))
        canvas.paste(Image.fromarray(img), (0, y + lab))
    d.line([(2 * s, head), (2 * s, canvas.height)], fill=(160, 160, 160))
    path = save_png(np.asarray(canvas), RESULTS / "views_up.png")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
