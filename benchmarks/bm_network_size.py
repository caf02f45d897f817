"""Model no more than a scene needs: style-transfer quality against the size of the local network.

    python benchmarks/bm_network_size.py [--pairs ...] [--steps N] [--seeds 0 1]

Each size is the ``local`` network with another channel width, trained with the
same recipe and the same 20-minute budget on this machine::

    pointstyle networks train local --minutes 20 --channels 8,16,16,32,32 \\
        --out benchmarks/results/network_size/local-c8

(``local-c16``: ``16,32,32,64,64``; ``local-c32``: ``32,64,64,128,128``, the
architecture's default width). For every size and pair, ``stylize`` runs with
the default settings on the trained weights (``weights_dir=``) and on seeded
random weights of the same architecture; the weight-free ``patch`` pyramid and
the Reinhard Lab recolour are the references. Each result is scored with the
network-free metrics (palette ratio, variogram pattern distance, texture
distance and its ratio to the content's) and the time per step is recorded.

The rule that picks the default size was fixed before the runs: the smallest
trained size whose mean texture ratio over the pairs is within 5 % of the best
trained size's, and whose mean pattern distance is within 10 % of the best.

Writes ``benchmarks/results/network_size.json``, ``network_size.md``, the chart
``network_size.png`` (quality and time per step against parameters) and one
sheet per pair ``network_size_<pair>.png``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, write_json  # noqa: E402

SIZES = {"c8": "local-c8", "c16": "local-c16", "c32": "local-c32"}
TEXTURE_TOLERANCE = 1.05
PATTERN_TOLERANCE = 1.10
METRICS = ("palette_ratio", "pattern", "texture", "texture_ratio")


def choose(summary: dict[str, dict[str, float]]) -> str:
    """The smallest trained size that holds quality (see the module's rule)."""
    trained = {s: v for s, v in summary.items() if v["weights"] == "trained"}
    best_tex = min(v["texture_ratio"] for v in trained.values())
    best_pat = min(v["pattern"] for v in trained.values())
    ok = [s for s, v in trained.items()
          if v["texture_ratio"] <= TEXTURE_TOLERANCE * best_tex and v["pattern"] <= PATTERN_TOLERANCE * best_pat]
    return trained[min(ok, key=lambda s: trained[s]["parameters"])]["size"]


def chart(summary: dict[str, dict[str, float]], refs: dict[str, dict[str, float]], path: Path, chosen: str,
          note: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    panels = [("texture_ratio", "texture ratio (result / content), mean over pairs"),
              ("pattern", "variogram pattern distance, mean over pairs"),
              ("step_seconds", "seconds per step (median), mean over pairs")]
    for ax, (key, title) in zip(axes, panels):
        for weights, style in (("trained", "o-"), ("random", "s--")):
            rows = sorted((v for v in summary.values() if v["weights"] == weights), key=lambda v: v["parameters"])
            ax.plot([v["parameters"] for v in rows], [v[key] for v in rows], style, label=f"local, {weights}")
            for v in rows:
                ax.annotate(v["size"], (v["parameters"], v[key]), textcoords="offset points", xytext=(4, 4),
                            fontsize=8)
        for name, v in refs.items():
            if v.get(key) is not None:
                ax.axhline(v[key], ls=":", color="grey" if name == "patch" else "tab:red", lw=1)
                ax.text(0.01, v[key], f" {name}", transform=ax.get_yaxis_transform(),
                        fontsize=8, va="bottom", color="grey" if name == "patch" else "tab:red")
        c = summary[f"{chosen}/trained"]
        ax.plot([c["parameters"]], [c[key]], "*", ms=16, color="gold", mec="k", label=f"default ({chosen})")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("parameters")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("pointstyle: quality against the size of the local network (each trained 20 min"
                 + (f"; {note}" if note else "") + ")", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _note(pairs: list, seeds: list) -> str:
    import torch

    return f"{len(pairs)} pairs x {len(seeds)} seed(s); {torch.get_num_threads()} torch thread(s)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", nargs="+", default=["blob-stripes", "blob-coffee", "torus-ihc", "ant-chelsea"])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--root", default=str(RESULTS / "network_size"), help="folder holding local-c8/ ... local-c32/")
    ap.add_argument("--replot", action="store_true", help="only redraw the chart from network_size.json")
    args = ap.parse_args()
    if args.replot:
        import json

        rec = json.loads((RESULTS / "network_size.json").read_text())
        summ = rec["summary"]
        chart({k: v for k, v in summ.items() if v["size"] in SIZES}, {k: summ[k] for k in ("patch", "reinhard")},
              RESULTS / "network_size.png", rec["chosen"], _note(rec["pairs"], rec["seeds"]))
        return
    import pointstyle as ps
    from pointstyle import networks
    from pointstyle.data.pairs import pairs
    from pointstyle.render import save_png, sheet
    from pointstyle.stylize import evaluate_result

    root = Path(args.root)
    cards = {s: networks.card("local", weights_dir=root / d) for s, d in SIZES.items()}
    runs = {"patch": {"network": "patch"}}
    for s, d in SIZES.items():
        runs[f"{s}/trained"] = {"weights_dir": str(root / d)}
        runs[f"{s}/random"] = {"weights": "random",
                               "network_options": {"channels": cards[s]["architecture"]["kwargs"]["channels"]}}
    rows = []
    for pair, content, style in pairs(args.pairs):
        columns = [("content", content), ("style", style)]
        for name, kw in runs.items():
            for seed in args.seeds:
                t0 = time.perf_counter()
                r = ps.stylize(content, style, steps=args.steps, seed=seed, progress=False, **kw)
                seconds = time.perf_counter() - t0
                m = evaluate_result(content, style, r.cloud)
                size = name.split("/")[0]
                row = {"pair": pair, "run": name, "size": size, "seed": seed,
                       "weights": name.split("/")[1] if "/" in name else "none",
                       "parameters": cards[size]["parameters"] if size in cards else 0,
                       "network_init": r.info["network_init"], "seconds": seconds,
                       "step_seconds": r.info["step_seconds_median"], "steps": r.steps,
                       **{k: m[k] for k in METRICS}}
                rows.append(row)
                print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
            if name in ("patch", "c8/trained", "c16/trained", "c32/trained", "c32/random"):
                columns.append((f"{name} ({seconds:.0f} s)", r.cloud))
        t0 = time.perf_counter()
        rr = ps.stylize(content, style, method="reinhard", progress=False)
        m = evaluate_result(content, style, rr.cloud)
        rows.append({"pair": pair, "run": "reinhard", "size": "reinhard", "seed": 0, "weights": "none",
                     "parameters": 0, "network_init": None, "seconds": time.perf_counter() - t0,
                     "step_seconds": None, "steps": 0, **{k: m[k] for k in METRICS}})
        save_png(sheet(columns, size=256), RESULTS / f"network_size_{pair}.png")

    summary: dict[str, dict] = {}
    for name in list(runs) + ["reinhard"]:
        sel = [r for r in rows if r["run"] == name]
        summary[name] = {"size": sel[0]["size"], "weights": sel[0]["weights"], "parameters": sel[0]["parameters"],
                         **{k: float(np.mean([r[k] for r in sel])) for k in METRICS},
                         "step_seconds": (float(np.mean([r["step_seconds"] for r in sel]))
                                          if sel[0]["step_seconds"] is not None else None)}
        if sel[0]["size"] in cards:
            c = cards[sel[0]["size"]]
            summary[name]["flops_per_point"] = c["flops_per_point"]["cumulative"]
            summary[name]["heldout_accuracy"] = c["heldout_accuracy"]
            summary[name]["training_steps"] = c["training"]["steps"]
            summary[name]["bytes"] = c["bytes"]
    sized = {k: v for k, v in summary.items() if v["size"] in cards}
    chosen = choose(sized)
    refs = {"patch": summary["patch"], "reinhard": summary["reinhard"]}
    chart(sized, refs, RESULTS / "network_size.png", chosen, _note(args.pairs, args.seeds))
    write_json("network_size.json", {
        "machine": machine(), "steps": args.steps, "seeds": args.seeds, "pairs": args.pairs,
        "rule": f"smallest trained size with mean texture ratio <= {TEXTURE_TOLERANCE} x best and mean pattern "
                f"<= {PATTERN_TOLERANCE} x best",
        "chosen": chosen, "cards_sha256": {s: c["sha256"] for s, c in cards.items()},
        "summary": summary, "rows": rows})
    lines = [f"Chosen default size: **{chosen}** (rule: smallest trained size with mean texture ratio within "
             f"{TEXTURE_TOLERANCE - 1:.0%} and mean pattern within {PATTERN_TOLERANCE - 1:.0%} of the best).", "",
             "| run | parameters | held-out texture / scale / shape | palette ratio | pattern | texture (Lab) | "
             "texture ratio | s/step |", "|---|---|---|---|---|---|---|---|"]
    for name, v in summary.items():
        acc = v.get("heldout_accuracy")
        acc_s = " / ".join(f"{acc[t]:.2f}" for t in ("texture", "scale", "shape")) if acc and v["weights"] == \
            "trained" else ""
        step = f"{v['step_seconds']:.3f}" if v["step_seconds"] is not None else ""
        lines.append(f"| {name} | {v['parameters']:,} | {acc_s} | {v['palette_ratio']:.3f} | {v['pattern']:.3f} | "
                     f"{v['texture']:.2f} | {v['texture_ratio']:.3f} | {step} |")
    lines += ["", "Per pair:", "", "| pair | run | seed | palette ratio | pattern | texture (Lab) | texture ratio | s |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['pair']} | {r['run']} | {r['seed']} | {r['palette_ratio']:.3f} | {r['pattern']:.3f} | "
                     f"{r['texture']:.2f} | {r['texture_ratio']:.3f} | {r['seconds']:.1f} |")
    (RESULTS / "network_size.md").write_text("\n".join(lines) + "\n")
    print(f"chosen: {chosen}")


if __name__ == "__main__":
    main()
