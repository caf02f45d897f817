"""Layer / loss / network ablation on one content/style pair: a thin caller of ``pointstyle.apps.sweep``.

    python examples/ablation.py [--steps N] [--out DIR] [--networks patch,local] [--losses swd,gram]
                                [--points N] [--workers N]

For each network x style loss: the network's default taps together, then each
tap alone (as Mazeika & Whitehead did). Every run is scored with the
network-free metrics; the sweep writes ``DIR/runs.csv``, ``DIR/sheet.png``
(rows: taps, columns: losses, one panel per network), ``DIR/heatmap.png``
(texture ratio) and each run's PLY / PNG / JSON under ``DIR/runs/``. A rerun
skips the runs already done. The same grid as a file: ``examples/sweeps/seed_layers.toml``
(``pointstyle sweep CONFIG --out DIR``).
"""

from __future__ import annotations

import argparse

from pointstyle import networks
from pointstyle.apps.sweep import run_sweep


def config(nets: list[str], losses: list[str], steps: int, points: int) -> dict:
    """The sweep: one [[grid]] table per network (each has its own tap names)."""
    grids = []
    for net in nets:
        model = networks.load(net)
        taps = list(model.default_layers or model.per_point_taps())
        grids.append({"network": [net], "layers": ["default"] + taps, "style_loss": losses})
    return {"sweep": {"name": "ablation", "rows": "layers", "cols": "style_loss", "metric": "texture_ratio",
                      "render_size": 160},
            "fixed": {"pair": "blob-stripes", "points": points, "steps": steps},
            "grid": grids}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--out", default="out_ablation")
    ap.add_argument("--networks", default="patch,local")
    ap.add_argument("--losses", default="swd,gram")
    ap.add_argument("--points", type=int, default=8000, help="points of the demo content")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: one per core); 1: this process")
    args = ap.parse_args()
    cfg = config([n for n in args.networks.split(",") if n], [x for x in args.losses.split(",") if x], args.steps,
                 args.points)
    res = run_sweep(cfg, args.out, workers=args.workers)
    print(f"wrote {res['csv']}, {res['sheet']} and {res['heatmap']}")


if __name__ == "__main__":
    main()
