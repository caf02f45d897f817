"""Layer / loss / network ablation on one content/style pair.

    python examples/ablation.py [--steps N] [--out DIR]

Runs ``stylize`` for each network x style loss (and, for the default
network, each single tap alone, as Mazeika & Whitehead did), scores every
result with the network-free metrics and writes ``ablation.csv`` and a sheet
PNG per network.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import pointstyle as ps
from pointstyle import networks
from pointstyle.stylize import evaluate_result
from pointstyle.data.make_demo import demo_content, demo_style
from pointstyle.io import image_to_cloud
from pointstyle.render import save_png, sheet


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--out", default="out_ablation")
    ap.add_argument("--networks", default="patch,local")
    ap.add_argument("--losses", default="swd,gram")
    ap.add_argument("--points", type=int, default=8000, help="points of the demo content")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    content, style = demo_content(args.points), image_to_cloud(demo_style())
    runs = []
    for net in args.networks.split(","):
        taps = list(getattr(networks.load(net), "default_layers", []))
        variants = [(loss, None) for loss in args.losses.split(",")]
        first = args.losses.split(",")[0]
        variants += [(first, [t]) for t in taps]  # one tap at a time, with the first loss
        columns = [("style", style)]
        for loss, layers in variants:
            t0 = time.perf_counter()
            r = ps.stylize(content, style, network=net, style_loss=loss, layers=layers, steps=args.steps,
                           progress=False)
            m = evaluate_result(content, style, r.cloud, r.config)
            label = f"{net}/{loss}/{'+'.join(layers) if layers else 'all'}"
            runs.append({"run": label, "seconds": round(time.perf_counter() - t0, 2),
                         "palette_ratio": m["palette_ratio"], "pattern": m["pattern"],
                         "texture_ratio": m["texture_ratio"]})
            columns.append((label, r.cloud))
            print(runs[-1], flush=True)
        save_png(sheet(columns, size=224), out / f"ablation_{net}.png")
    with open(out / "ablation.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(runs[0]))
        w.writeheader()
        w.writerows(runs)
    print(f"wrote {out}/ablation.csv")


if __name__ == "__main__":
    main()
