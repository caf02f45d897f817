"""Trained against random features: quality of the local network with the library's own weights.

    python benchmarks/bm_networks.py [--pairs blob-stripes blob-coffee torus-ihc] [--steps N]

For each pair (``pointstyle.data.pairs``), ``stylize`` with the default
settings on: the ``local`` network with the weights shipped in
``networks/weights/local.pt`` (the default; trained by ``pointstyle networks
train local``), the same architecture with seeded random weights, the
weight-free ``patch`` pyramid, and ``pointnet-mw`` with its weights trained on
the same data and with random weights, each scored with the
network-free metrics (palette ratio, variogram pattern distance, texture
distance) and rendered. Writes ``benchmarks/results/networks.json``,
``networks.md`` and ``networks_<pair>.png``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, write_json  # noqa: E402

RUNS = {
    "local, trained (default)": {},
    "local, random": {"network": "local", "weights": "random"},
    "patch (no weights)": {"network": "patch"},
    "pointnet-mw, trained": {"network": "pointnet-mw", "weights": "trained"},
    "pointnet-mw, random": {"network": "pointnet-mw", "weights": "random"},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", nargs="+", default=["blob-stripes", "blob-coffee", "torus-ihc"])
    ap.add_argument("--steps", type=int, default=150)
    args = ap.parse_args()
    import pointstyle as ps
    from pointstyle import networks
    from pointstyle.data.pairs import pairs
    from pointstyle.render import save_png, sheet
    from pointstyle.stylize import evaluate_result

    card = networks.card("local")
    rows = []
    for pair, content, style in pairs(args.pairs):
        columns = [("content", content), ("style", style)]
        for name, kw in RUNS.items():
            t0 = time.perf_counter()
            r = ps.stylize(content, style, steps=args.steps, progress=False, **kw)
            seconds = time.perf_counter() - t0
            m = evaluate_result(content, style, r.cloud)
            row = {"pair": pair, "run": name, "seconds": seconds, "network_init": r.info["network_init"],
                   **{k: m[k] for k in ("palette_ratio", "pattern", "texture", "texture_ratio")}}
            rows.append(row)
            print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
            columns.append((f"{name} ({seconds:.0f} s)", r.cloud))
        save_png(sheet(columns, size=256), RESULTS / f"networks_{pair}.png")
    write_json("networks.json", {"machine": machine(), "steps": args.steps, "card_sha256": card.get("sha256"),
                                 "rows": rows})
    lines = ["| pair | network | palette ratio | pattern | texture (Lab) | texture ratio | s |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['pair']} | {r['run']} | {r['palette_ratio']:.3f} | {r['pattern']:.3f} | "
                     f"{r['texture']:.2f} | {r['texture_ratio']:.3f} | {r['seconds']:.1f} |")
    (RESULTS / "networks.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
