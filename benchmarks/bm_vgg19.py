"""Cost of the ``vgg19`` surface network: s/step and peak memory at 10k and 100k points.

    python benchmarks/bm_vgg19.py [--sizes 10000 100000] [--threads 1] [--no-local]

For each size, in a fresh process (so peak memory is that size's own): a unit
sphere sampled uniformly (seeded), ``net.prepare`` timed apart, then one step
= forward + backward of a Gram loss (``pointstyle.losses.GramLoss``, as
``stylize(style_loss="gram")`` uses it) at the network's ``default_layers``
against fixed random-colour targets, in float32, timed with
``torch.utils.benchmark`` (median and IQR). Both poolings (``avg``, the
default, and ``max``), and the previous default network (``local``, trained
weights, its default layers) beside them. A ``torch.profiler`` pass splits an
``avg`` step into dense matmuls, sparse stencil products, pooling and the
rest. Peak memory is the process's ``VmHWM`` (resident high-water mark) after
the default's steps (it runs first), beside the resident size just before its
first step (mostly torch and the VGG19 weights).

Writes ``benchmarks/results/vgg19_speed.json`` and ``vgg19_speed.md``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, peak_rss_gib, write_json  # noqa: E402


def _rss_gib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 2 ** 20
    return float("nan")


def _sphere(n: int, seed: int = 0):
    import numpy as np

    from pointstyle import PointCloud

    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return PointCloud.create(x.astype(np.float32), x.astype(np.float32), rng.random((n, 3)).astype(np.float32))


def _category(name: str, shapes: list) -> str:
    if name in ("aten::mm", "aten::addmm", "aten::add"):
        if shapes and len(shapes) >= 2 and shapes[1] and len(shapes[1]) == 2 and len(shapes[0]) == 2:
            # a CSR stencil product has a (N, 9N) or (9N, N) left operand
            a = shapes[1] if name == "aten::addmm" else shapes[0]
            if len(a) == 2 and max(a) >= 8 * min(a) and max(a) % 9 == 0 and max(a) // 9 == min(a):
                return "sparse stencil products"
        return "dense matmuls (conv kernels, Gram)"
    if name in ("aten::segment_reduce", "aten::_segment_reduce_backward", "aten::index", "aten::index_put_",
                "aten::_index_put_impl_", "aten::new_zeros"):
        return "pooling (gather + segment mean/max)"
    return "other (relu, copies, loss, autograd)"


def worker(n: int, threads: int, with_local: bool) -> dict:
    import torch
    import torch.utils.benchmark as tb

    from pointstyle import networks
    from pointstyle.ops.geometry import point_spacing
    from pointstyle.losses import GramLoss

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    cloud = _sphere(n)
    h = point_spacing(cloud.xyz)
    out: dict = {"points": n, "threads": threads, "spacing": h}
    target_rgb = torch.rand(n, 3, generator=torch.Generator().manual_seed(1))
    for pooling in ("avg", "max"):
        net = networks.load("vgg19", pooling=pooling)
        t0 = time.perf_counter()
        nb = net.prepare(cloud, spacing=h)
        prep = time.perf_counter() - t0
        with torch.no_grad():
            tgt = net(cloud.xyz, cloud.normals, target_rgb, nb)
        losses = {t: GramLoss(tgt[t]) for t in net.default_layers}
        del tgt
        rgb = cloud.rgb.clone().requires_grad_(True)

        def step() -> None:
            rgb.grad = None
            f = net(cloud.xyz, cloud.normals, rgb, nb)
            sum(losses[t](f[t]) for t in losses).backward()

        rss0 = _rss_gib()
        step()  # warm-up
        m = tb.Timer("step()", globals={"step": step}, num_threads=threads).blocked_autorange(min_run_time=3.0)
        row = {"prepare_s": prep, "step_s_median": m.median, "step_s_iqr": m.iqr, "step_runs": len(m.times),
               "levels": nb.sizes, "rss_before_steps_gib": rss0}
        if pooling == "avg":
            from torch.profiler import ProfilerActivity, profile

            with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
                step()
            split: dict[str, float] = {}
            for ev in prof.key_averages(group_by_input_shape=True):
                cat = _category(ev.key, ev.input_shapes)
                split[cat] = split.get(cat, 0.0) + ev.self_cpu_time_total / 1e6
            total = sum(split.values())
            row["profile_share"] = {k: v / total for k, v in sorted(split.items(), key=lambda kv: -kv[1])}
            row["profile_total_s"] = total
            row["peak_rss_gib"] = peak_rss_gib()  # the default runs first: its own peak
        out[pooling] = row
        del net, nb, losses, rgb
    if with_local:
        net = networks.load("local", weights="trained")
        t0 = time.perf_counter()
        nb = net.prepare(cloud, spacing=h)
        kw = net.kernel_weights_all(cloud.xyz, nb)
        prep = time.perf_counter() - t0
        with torch.no_grad():
            tgt = net(cloud.xyz, cloud.normals, target_rgb, nb, weights=kw)
        losses = {t: GramLoss(tgt[t]) for t in net.default_layers}
        rgb = cloud.rgb.clone().requires_grad_(True)

        def step_local() -> None:
            rgb.grad = None
            f = net(cloud.xyz, cloud.normals, rgb, nb, weights=kw)
            sum(losses[t](f[t]) for t in losses).backward()

        step_local()
        m = tb.Timer("step()", globals={"step": step_local}, num_threads=threads).blocked_autorange(min_run_time=3.0)
        out["local"] = {"prepare_s": prep, "step_s_median": m.median, "step_s_iqr": m.iqr, "step_runs": len(m.times),
                        "peak_rss_gib_process": peak_rss_gib()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--no-local", action="store_true", help="skip the local network")
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker is not None:
        print(json.dumps(worker(args.worker, args.threads, not args.no_local)))
        return
    import os

    rows = []
    load_before = os.getloadavg()
    for n in args.sizes:
        cmd = [sys.executable, __file__, "--worker", str(n), "--threads", str(args.threads)]
        if args.no_local:
            cmd.append("--no-local")
        res = subprocess.run(cmd, capture_output=True, text=True, check=True)
        row = json.loads(res.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(json.dumps({"points": n, "max": row["max"]["step_s_median"], "avg": row["avg"]["step_s_median"],
                          "local": row.get("local", {}).get("step_s_median")}), flush=True)
    import torch

    load_after = os.getloadavg()
    write_json("vgg19_speed.json", {"machine": machine(), "torch": torch.__version__, "dtype": "float32",
                                    "loadavg_1min_before_after": [load_before[0], load_after[0]],
                                    "loss": "gram at default_layers (relu1_1, relu2_1, relu3_1, relu4_1)",
                                    "rows": rows})
    lines = ["# vgg19 on the surface: cost", "",
             f"Unit sphere, float32, {args.threads} thread(s), one step = forward + backward of a Gram loss at "
             "relu1_1, relu2_1, relu3_1, relu4_1 (`benchmarks/bm_vgg19.py`). Median (IQR) of "
             "`torch.utils.benchmark`; peak = the process's resident high-water mark. Load average "
             f"{load_before[0]:.1f} before, {load_after[0]:.1f} after (a 2-core machine shared with other jobs: "
             "times are upper bounds).", "",
             "| points | levels | prepare s | s/step avg pool (default) | s/step max pool | peak GiB (before steps) | "
             "s/step `local` (the previous default) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        mx, av, lo = r["max"], r["avg"], r.get("local")
        loc = f"{lo['step_s_median']:.3f} ({lo['step_s_iqr']:.3f})" if lo else "-"
        lines.append(f"| {r['points']} | {' / '.join(map(str, av['levels']))} | {av['prepare_s']:.2f} | "
                     f"{av['step_s_median']:.3f} ({av['step_s_iqr']:.3f}) | "
                     f"{mx['step_s_median']:.3f} ({mx['step_s_iqr']:.3f}) | "
                     f"{av['peak_rss_gib']:.2f} ({av['rss_before_steps_gib']:.2f}) | {loc} |")
    lines += ["", "Where an avg-pool step's time goes (torch.profiler self CPU time):", ""]
    for r in rows:
        share = ", ".join(f"{k} {v:.0%}" for k, v in r["avg"]["profile_share"].items())
        lines.append(f"- {r['points']} points: {share}")
    (RESULTS / "vgg19_speed.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
