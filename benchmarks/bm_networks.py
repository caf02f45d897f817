"""The weights ablation: every network with its own weights against the same architecture with random ones.

    python benchmarks/bm_networks.py [--pairs blob-stripes blob-coffee torus-ihc] [--steps N] [--points N]

For each pair (``pointstyle.data.pairs``), ``stylize`` with default settings
otherwise on: ``vgg19`` with VGG19's pretrained weights (the default for an
image style) and with seeded random He-normal weights (two network seeds), the
``local`` network with the weights the library trained (``networks/weights/local.pt``)
and with random ones, the weight-free ``patch`` pyramid, and ``pointnet-mw``
trained and random; each scored with the network-free metrics (palette ratio,
structure, variogram pattern distance, texture ratio) and rendered. Writes
``benchmarks/results/networks.json``, ``networks.md`` and ``networks_<pair>.png``.
Quality only: the seconds are recorded but not a timing (the machine may be shared).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, write_json  # noqa: E402

#: label -> stylize settings; each network's own weights first, then random ones
RUNS = {
    "vgg19, pretrained (default)": {"network": "vgg19"},
    "vgg19, random": {"network": "vgg19", "weights": "random"},
    "vgg19, random (seed 1)": {"network": "vgg19", "weights": "random", "network_seed": 1},
    "local, trained": {"network": "local"},
    "local, random": {"network": "local", "weights": "random"},
    "patch (no weights)": {"network": "patch"},
    "pointnet-mw, trained": {"network": "pointnet-mw"},
    "pointnet-mw, random": {"network": "pointnet-mw", "weights": "random"},
}
MEASURES = ("palette_ratio", "structure", "pattern", "texture_ratio")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", nargs="+", default=["blob-stripes", "blob-coffee", "torus-ihc"])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--points", type=int, default=8000)
    ap.add_argument("--runs", nargs="+", default=list(RUNS), choices=list(RUNS), metavar="LABEL")
    args = ap.parse_args()
    import pointstyle as ps
    from pointstyle import networks
    from pointstyle.data.pairs import pairs
    from pointstyle.render import save_png, sheet
    from pointstyle.stylize import evaluate_result

    rows = []
    t_all = time.perf_counter()
    for pair, content, style in pairs(args.pairs, args.points):
        columns = [("content", content), ("style", style)]
        for name in args.runs:
            kw = RUNS[name]
            t0 = time.perf_counter()
            r = ps.stylize(content, style, steps=args.steps, progress=False, **kw)
            seconds = time.perf_counter() - t0
            m = evaluate_result(content, style, r)
            row = {"pair": pair, "run": name, "settings": kw, "seconds": seconds,
                   "network_init": r.info["network_init"], "weights_sha256": r.info["weights_sha256"],
                   "steps_run": r.steps - 1, "stop_reason": r.stop_reason, **{k: m[k] for k in MEASURES}}
            rows.append(row)
            print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items() if k != "settings"},
                  flush=True)
            columns.append((f"{name} ({seconds:.0f} s)", r.cloud))
        save_png(sheet(columns, size=224), RESULTS / f"networks_{pair}.png")
    write_json("networks.json", {"machine": machine(), "steps": args.steps, "points": args.points,
                                 "cards": {n: networks.card(n).get("sha256") for n in networks.trainable()},
                                 "seconds": time.perf_counter() - t_all, "rows": rows})
    lines = ["| pair | network, weights | network_init | palette ratio | structure | pattern | texture ratio |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['pair']} | {r['run']} | {r['network_init']} | {r['palette_ratio']:.3f} | "
                     f"{r['structure']:.1f} | {r['pattern']:.3f} | {r['texture_ratio']:.3f} |")
    (RESULTS / "networks.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
