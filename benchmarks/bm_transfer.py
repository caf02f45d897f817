"""Benchmark: seconds per step, total seconds and peak memory of ``stylize``.

    python benchmarks/bm_transfer.py            # 10k and 100k points, default settings
    python benchmarks/bm_transfer.py --quick    # 10k only, 20 steps

Content: the demo shape (``pointstyle.data.make_demo.demo_mesh``) sampled to N
points with smooth colours; style: the shipped demo image. Each case runs in a
fresh subprocess, so its peak resident memory (``ru_maxrss``) is its own; the
figure includes the Python + torch baseline, reported separately. Seeds are
fixed. Results: ``benchmarks/results/transfer.json`` and ``transfer.md``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, peak_rss_gib, write_json  # noqa: E402


def run_case(n: int, steps: int, network: str, tol: float) -> dict:
    import torch

    import pointstyle as ps
    from pointstyle.data.make_demo import demo_mesh
    from importlib import resources

    base = peak_rss_gib()
    cloud = ps.PointCloud.from_trimesh(demo_mesh(), n, seed=0)
    xyz = cloud.xyz.double()
    t = (xyz - xyz.min(0).values) / (xyz.max(0).values - xyz.min(0).values)
    cloud = cloud.with_rgb(torch.stack([0.35 + 0.45 * t[:, 0], 0.55 + 0.3 * t[:, 2], 0.8 - 0.4 * t[:, 1]], 1).float())
    with resources.as_file(resources.files("pointstyle") / "data" / "demo_style.png") as sp:
        style = ps.load(sp)
    r = ps.stylize(cloud, style, steps=steps, network=network, tol=tol, progress=False, seed=0)
    return {"points": n, "network": network, "steps": r.steps - 1, "stop_reason": r.stop_reason,
            "setup_seconds": r.setup_seconds, "optimise_seconds": r.seconds,
            "total_seconds": r.setup_seconds + r.seconds,
            "seconds_per_step": r.seconds / max(r.steps - 1, 1),
            "seconds_per_step_median": r.info["step_seconds_median"],
            "style_points": r.info["style_points"], "free_colour_variables": r.info["free_colour_variables"],
            "peak_rss_gib": peak_rss_gib(), "baseline_rss_gib": base, "final_loss": r.history[-1]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--case", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        n, steps, network, tol = json.loads(args.case)
        print(json.dumps(run_case(n, steps, network, tol)))
        return
    cases = [(10_000, 20, "local", 0.0)] if args.quick else [
        (10_000, 150, "local", 1e-4), (100_000, 150, "local", 1e-4), (10_000, 150, "patch", 1e-4)]
    rows = []
    for case in cases:
        out = subprocess.run([sys.executable, __file__, "--case", json.dumps(case)], capture_output=True, text=True)
        if out.returncode != 0:
            rows.append({"points": case[0], "network": case[2], "error": out.stderr.strip().splitlines()[-1:]})
        else:
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        print(rows[-1], flush=True)
    name = "transfer_quick" if args.quick else "transfer"
    path = write_json(f"{name}.json", {"machine": machine(), "cases": rows})
    lines = ["| points | network | steps | stop | setup s | s/step (mean / median) | total s | peak RSS GiB |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['points']} | {r['network']} | failed: {r['error']} | | | | | |")
            continue
        lines.append(f"| {r['points']} | {r['network']} | {r['steps']} | {r['stop_reason']} | {r['setup_seconds']:.1f} "
                     f"| {r['seconds_per_step']:.3f} / {r['seconds_per_step_median']:.3f} | {r['total_seconds']:.1f} "
                     f"| {r['peak_rss_gib']:.2f} |")
    (RESULTS / f"{name}.md").write_text("\n".join(lines) + "\n")
    print(path)


if __name__ == "__main__":
    main()
