"""Hash the bytes of a handful of short runs: a refactor that keeps behaviour keeps every hash.

    python benchmarks/hash_results.py [--out hashes.json] [--only NAME ...]

Each case runs one short stylisation through the public API on the shipped demo data
(subsampled) or a small trimesh sphere, and prints the sha256 (first 16 hex digits) of
the result's positions and colours (a mesh: its vertices and vertex colours as well).
A tiny sweep hashes the PLY files it wrote. Run it before and after a change on the same
machine and compare the table; the numbers are not timings (any machine load gives the
same bytes).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import pointstyle as ps

DEMO = Path(ps.__file__).resolve().parent / "data"


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(np.asarray(a))
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _cloud_digest(cloud) -> str:
    return _digest(cloud.xyz.detach().cpu().numpy(), cloud.rgb.detach().cpu().numpy())


def _demo(points: int = 1200):
    content = ps.load(DEMO / "demo_content.ply").subsample(points, seed=0)
    return content, str(DEMO / "demo_style.png")


def case_vgg19():
    content, style = _demo()
    return ps.stylize(content, style, steps=12, progress=False)


def case_vgg19_random():
    content, style = _demo()
    return ps.stylize(content, style, steps=12, progress=False, weights="random")


def case_local():
    content, style = _demo()
    return ps.stylize(content, style, network="local", steps=12, progress=False)


def case_local_terms():
    """Content (mse) and colour-smoothness terms, Gram + sliced Wasserstein at every tap."""
    content, style = _demo()
    return ps.stylize(content, style, network="local", style_loss="gram+swd", content_weight=1.0,
                      smooth_weight=0.5, steps=10, progress=False)


def case_adam_sets():
    """Adam, Chamfer style loss, a Hausdorff content term."""
    content, style = _demo(700)
    return ps.stylize(content, style, network="local", optimizer="adam", style_loss="chamfer",
                      content_loss="hausdorff", content_weight=0.5, steps=10, progress=False)


def case_patch_offsets():
    content, style = _demo(900)
    return ps.stylize(content, style, network="patch", offsets=True, steps=8, progress=False)


def case_mesh_offsets():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=3)
    _, style = _demo()
    return ps.stylize(mesh, style, network="patch", offsets=True, steps=6, mesh_samples=1500, progress=False)


def case_reinhard():
    content, style = _demo()
    return ps.stylize(content, style, method="reinhard")


def case_mazeika():
    content, style = _demo(800)
    return ps.stylize(content, style, method="mazeika", steps=6, progress=False)


def case_psnet():
    content, style = _demo(800)
    return ps.stylize(content, style, method="psnet", steps=6, progress=False)


def case_unwrap_equirect():
    content, style = _demo(800)
    return ps.stylize(content, style, method="unwrap-equirect", steps=4, size=(32, 64), progress=False)


def case_sweep():
    try:  # where it was before the layers of issue 22
        from pointstyle.sweep import run_sweep
    except ImportError:
        from pointstyle.apps.sweep import run_sweep
    cfg = {"sweep": {"name": "hash", "rows": "style_loss", "threads": 1, "render_size": 32, "score": False},
           "fixed": {"pair": "blob-stripes", "points": 400, "steps": 4, "network": "local", "seed": 0},
           "grid": {"style_loss": ["swd", "gram"]}}
    with tempfile.TemporaryDirectory() as tmp:
        run_sweep(cfg, tmp, workers=1, log=None)
        plys = sorted(Path(tmp, "runs").rglob("*.ply"))
        clouds = [ps.load(p) for p in plys]
        return _digest(*[a for c in clouds for a in (c.xyz.numpy(), c.rgb.numpy())]) + f" ({len(plys)} runs)"


CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}


def run_case(name: str) -> dict:
    t0 = time.perf_counter()
    out = CASES[name]()
    if isinstance(out, str):
        return {"hash": out, "seconds": round(time.perf_counter() - t0, 1)}
    row = {"hash": _cloud_digest(out.cloud), "steps": out.steps, "stop": out.stop_reason,
           "seconds": round(time.perf_counter() - t0, 1)}
    if out.mesh is not None:
        m = out.mesh
        row["mesh"] = _digest(np.asarray(m.vertices), np.asarray(m.visual.vertex_colors))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the table as JSON here too")
    ap.add_argument("--only", nargs="*", choices=sorted(CASES), help="run only these cases")
    args = ap.parse_args(argv)
    rows = {}
    for name in args.only or CASES:
        rows[name] = run_case(name)
        print(f"{name:18s} {json.dumps(rows[name])}", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
