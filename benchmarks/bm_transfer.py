"""Benchmark: what a run costs (setup, s/step, total, peak memory) and what it reaches, by point count.

    python benchmarks/bm_transfer.py                      # the table: 10k, 100k, 1M points, default settings
    python benchmarks/bm_transfer.py --before TREE        # the same cases with the code in TREE (a checkout
                                                          # of an older commit; 1M: 3 steps, total projected)
    python benchmarks/bm_transfer.py --chart              # time to quality: default and the unwrap route,
                                                          # several step budgets at each size
    python benchmarks/bm_transfer.py --replot             # redraw the chart from its results file
    python benchmarks/bm_transfer.py --quick              # 10k only, 20 steps

Content: the demo shape (``pointstyle.data.make_demo.demo_mesh``) sampled to N
points with smooth colours; style: the shipped demo image (256 x 256). Each case
runs in a fresh subprocess, so its peak resident memory (``ru_maxrss``) is its
own; the figure includes the Python + torch baseline (reported separately) and
the content's creation. Seeds are fixed.

Quality is scored on one evaluation sample per size: the content's points
nearest the centroids of a voxel grid holding at most 25,000 of them
(:func:`pointstyle.pyramid.subsample_to`, the density of one point per style
pixel here), so 100k and 1M results are compared on the same footing, with
:func:`pointstyle.evaluate_result` (``texture_ratio``, ``pattern``,
``structure``; lower is nearer the style). Scoring time is not in the totals.

Each results file also records a machine probe (seconds of a fixed torch workload, before and
after the cases): this VM's speed drifts by up to 1.4x over an hour. Results:
``benchmarks/results/transfer*.json`` / ``.md``, the chart
``benchmarks/results/time_to_quality.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, peak_rss_gib, write_json  # noqa: E402

EVAL_POINTS = 25_000


def _pair(n: int, pair: str = "demo"):
    """``(content, style)``: the demo shape and image (the table's pair), or a ``pointstyle.data.pairs`` name."""
    import pointstyle as ps

    if pair != "demo":
        from pointstyle.data.pairs import pairs

        (_, content, style), = pairs([pair], n)
        return content, style
    from importlib import resources

    style = ps.load(resources.files("pointstyle") / "data" / "demo_style.png")
    return _content(n), style


def _content(n: int):
    import torch

    import pointstyle as ps
    from pointstyle.data.make_demo import demo_mesh

    cloud = ps.PointCloud.from_trimesh(demo_mesh(), n, seed=0)
    xyz = cloud.xyz.double()
    t = (xyz - xyz.min(0).values) / (xyz.max(0).values - xyz.min(0).values)
    return cloud.with_rgb(torch.stack([0.35 + 0.45 * t[:, 0], 0.55 + 0.3 * t[:, 2], 0.8 - 0.4 * t[:, 1]], 1).float())


def run_case(case: dict) -> dict:
    import time
    from importlib import resources

    import torch

    import pointstyle as ps

    base = peak_rss_gib()
    n, steps, method = case["points"], case["steps"], case.get("method", "pointstyle")
    cloud, style = _pair(n, case.get("pair", "demo"))
    t0 = time.perf_counter()
    r = ps.stylize(cloud, style, method=method, steps=steps, progress=False, seed=0, **case.get("settings", {}))
    wall = time.perf_counter() - t0
    peak = peak_rss_gib()
    taken = max(r.steps - 1, 1)
    out = {**case, "steps_run": r.steps - 1, "stop_reason": r.stop_reason, "wall_seconds": wall,
           "setup_seconds": r.setup_seconds, "optimise_seconds": r.seconds, "seconds_per_step": r.seconds / taken,
           "working_points": r.info.get("working_points", n), "stages": r.info.get("stages"),
           "threads": torch.get_num_threads(), "peak_rss_gib": peak, "baseline_rss_gib": base,
           "final_loss": r.history[-1] if r.history else None}
    if case.get("project_to"):  # a few steps measured, the whole run projected from them
        out["projected_total_seconds"] = r.setup_seconds + case["project_to"] * out["seconds_per_step"]
    if case.get("save"):  # scored by the caller, with this tree's metrics whatever tree ran the case
        ps.save(r.cloud, case["save"])
    return out


def _score(n: int, result_path: str, pair: str = "demo") -> dict:
    import numpy as np
    import torch

    import pointstyle as ps
    from pointstyle.prepare import normalise_cloud
    from pointstyle.pyramid import subsample_to

    content, style = _pair(n, pair)
    result = ps.load(result_path)
    c, _, _ = normalise_cloud(content, torch.float64)
    idx = torch.from_numpy(np.asarray(subsample_to(c.xyz.numpy(), min(len(c), EVAL_POINTS))))
    sub_c, sub_r = content.take(idx), result.take(idx)
    m = ps.evaluate_result(sub_c, style, sub_r)
    return {"eval_points": len(idx), **{k: float(m[k]) for k in ("palette_ratio", "texture_ratio", "pattern",
                                                                   "structure", "structure_ratio")}}


def _probe() -> float:
    """Seconds of a fixed torch workload (2 threads): this VM's speed drifts by up to 1.4x over an
    hour, so each results file records it beside its timings."""
    code = ("import time, torch\ntorch.manual_seed(0)\na = torch.randn(1536, 1536)\nt = time.perf_counter()\n"
            "for _ in range(40):\n    a = torch.tanh(a @ a / 40.0)\nprint(time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


def _run(case: dict, tree: str | None = None, keep: Path | None = None) -> dict:
    import tempfile

    env = dict(os.environ)
    tmp = tempfile.TemporaryDirectory()
    if case.pop("score", True):
        where = keep if keep is not None else Path(tmp.name)
        case = {**case, "save": str(where / f"{case['label']}_{case['points']}.ply")}
    if tree:
        env["PYTHONPATH"] = os.pathsep.join([tree, env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, __file__, "--case", json.dumps(case)], capture_output=True, text=True,
                         env=env)
    if out.returncode != 0:
        row = {**case, "error": out.stderr.strip().splitlines()[-1:]}
    else:
        row = json.loads(out.stdout.strip().splitlines()[-1])
        if row.get("save"):
            path = row.pop("save")
            row.update(_score(row["points"], path, row.get("pair", "demo")))
            if keep is not None:
                row["result_ply"] = path
    tmp.cleanup()
    print(json.dumps({k: v for k, v in row.items() if k != "stages"}), flush=True)
    return row


def _table(rows: list[dict]) -> str:
    lines = ["| code | pair | points | working | steps | setup s | s/step | total s | peak RSS GiB | texture ratio | pattern "
             "| structure |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['label']} | {r.get('pair', 'demo')} | {r['points']:,} | failed: {r['error']} | | | | | | | | |")
            continue
        total = (f"{r['projected_total_seconds']:.0f} (projected from {r['steps_run']} steps)"
                 if r.get("projected_total_seconds") else f"{r['setup_seconds'] + r['optimise_seconds']:.1f}")
        q = (f"{r['texture_ratio']:.3f} | {r['pattern']:.3f} | {r['structure']:.1f}" if "texture_ratio" in r
             else "| |")
        lines.append(f"| {r['label']} | {r.get('pair', 'demo')} | {r['points']:,} | {r['working_points']:,} | {r['steps_run']} "
                     f"| {r['setup_seconds']:.1f} | {r['seconds_per_step']:.3f} | {total} | {r['peak_rss_gib']:.2f} "
                     f"| {q} |")
    return "\n".join(lines) + "\n"


def _chart(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colours = {10_000: "tab:blue", 100_000: "tab:orange", 1_000_000: "tab:green"}
    for key, ax, label in (("texture_ratio", axes[0], "texture ratio (lower: nearer the style)"),
                           ("pattern", axes[1], "pattern: variogram distance (lower: nearer)"),
                           ("structure", axes[2], "structure distance (lower: nearer the style)")):
        for (method, n), marker in [((m, n), "o" if m == "pointstyle" else "s")
                                    for m in ("pointstyle", "unwrap-equirect") for n in colours]:
            pts = sorted((r["wall_seconds"], r[key], r["steps"]) for r in rows
                         if r.get("method", "pointstyle") == method and r["points"] == n and key in r)
            if not pts:
                continue
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=marker, color=colours[n],
                    linestyle="-" if method == "pointstyle" else "--",
                    label=f"{'pointstyle (default)' if method == 'pointstyle' else 'unwrap-equirect'} {n:,}")
            for p in pts:
                ax.annotate(str(p[2]), (p[0], p[1]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_xlabel("wall seconds (setup + optimisation; numbers: steps)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Time to quality: demo shape + demo stripes, 2-core CPU", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _sheet(rows: list[dict], pair: str, path: Path) -> None:
    """The style beside each size's result, at the same scale (two views)."""
    import pointstyle as ps
    from pointstyle.render import save_png, sheet

    _, style = _pair(1000, pair)
    cols = [("style", style)] + [(f"{r['points']:,} points, {r['steps_run']} steps, "
                                  f"{r['setup_seconds'] + r['optimise_seconds']:.0f} s", ps.load(r["result_ply"]))
                                 for r in rows if r.get("result_ply")]
    if len(cols) > 1:
        save_png(sheet(cols, size=300), path, force=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--chart", action="store_true")
    ap.add_argument("--replot", action="store_true", help="redraw the chart from results/transfer_chart.json")
    ap.add_argument("--before", metavar="TREE", help="run the table's cases with the package in TREE")
    ap.add_argument("--settings", default=None, help="JSON of stylize settings for every case (the table)")
    ap.add_argument("--tag", default=None, help="a name for the results files of --settings runs")
    ap.add_argument("--pair", default="demo", help="demo (the table's) or a pointstyle.data.pairs name")
    ap.add_argument("--sizes", default=None, help="comma-separated point counts (default 10000,100000,1000000)")
    ap.add_argument("--case", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        print(json.dumps(run_case(json.loads(args.case))))
        return
    if args.replot:
        _chart(json.loads((RESULTS / "transfer_chart.json").read_text())["cases"], RESULTS / "time_to_quality.png")
        return
    sizes = [int(s) for s in args.sizes.split(",")] if args.sizes else [10_000, 100_000, 1_000_000]
    probe = _probe()
    print(f"machine probe: {probe:.2f} s", flush=True)
    if args.quick:
        rows = [_run({"label": "quick", "points": 10_000, "steps": 20, "score": False})]
        (RESULTS / f"transfer_quick.md").write_text(_table(rows))
        name = "transfer_quick"
    elif args.chart:
        cases = [{"label": "chart", "points": n, "steps": k} for n in sizes for k in (20, 50, 150, 400)]
        cases += [{"label": "chart", "method": "unwrap-equirect", "points": n, "steps": k} for n in sizes
                  for k in (25, 100, 300)]
        rows = [_run(c) for c in cases]
        name = "transfer_chart"
        _chart(rows, RESULTS / "time_to_quality.png")
    else:
        label = "before" if args.before else "after"
        if args.settings:
            label = args.tag or "variant"
        cases = [{"label": label, "points": n, "steps": 150, "settings": json.loads(args.settings or "{}"),
                  "pair": args.pair} for n in sizes]
        if args.before:  # 150 steps on every one of 1M points would take over an hour: 3, projected
            cases = [c if c["points"] < 1_000_000 else {**c, "steps": 3, "project_to": 150, "score": False}
                     for c in cases]
        name = f"transfer_{label}" + ("" if args.pair == "demo" else f"_{args.pair}")
        with tempfile.TemporaryDirectory() as keep:
            rows = [_run(c, args.before, Path(keep)) for c in cases]
            (RESULTS / f"{name}.md").write_text(_table(rows))
            _sheet(rows, args.pair, RESULTS / f"{name}_sheet.png")
        for r in rows:
            r.pop("result_ply", None)
    path = write_json(f"{name}.json", {"machine": machine(), "probe_seconds": [probe, _probe()], "cases": rows,
                                       "tree": args.before})
    print(path)


if __name__ == "__main__":
    main()
