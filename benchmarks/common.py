"""Shared helpers of the benchmarks: machine description, JSON output, peak memory."""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"


def git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, timeout=10)
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def machine() -> dict[str, Any]:
    import torch

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = None
    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30
    except (ValueError, OSError):
        pass
    return {"commit": git_commit(), "python": sys.version.split()[0], "torch": torch.__version__,
            "cpu": cpu, "cores": os.cpu_count(), "memory_gib": mem, "torch_threads": torch.get_num_threads(),
            "device": "cpu"}


def peak_rss_gib() -> float:
    """Peak resident memory of this process so far (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20


def write_json(name: str, data: dict[str, Any]) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / name
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    os.replace(tmp, path)
    return path


def smooth_colours(cloud):
    """The cloud with a smooth colour ramp over its bounding box (a content without texture)."""
    import torch

    xyz = cloud.xyz.double()
    t = (xyz - xyz.min(0).values) / (xyz.max(0).values - xyz.min(0).values)
    rgb = torch.stack([0.35 + 0.45 * t[:, 0], 0.55 + 0.3 * t[:, 2], 0.8 - 0.4 * t[:, 1]], 1)
    return cloud.with_rgb(rgb.to(cloud.xyz.dtype))


PAIRS = ("blob-stripes", "blob-coffee", "torus-ihc")


def pairs(names=PAIRS, points: int = 8000):
    """``(name, content, style)`` of the benchmark pairs: smooth-coloured shapes, textured images.

    - ``blob-stripes``: the demo blob and the demo stripes image (both shipped);
    - ``blob-coffee``: the demo blob and ``skimage.data.coffee()``, a photograph;
    - ``torus-ihc``: a trimesh torus with a colour ramp and ``skimage.data.immunohistochemistry()``.
    """
    import skimage.data
    import trimesh

    import pointstyle as ps
    from pointstyle.data.make_demo import demo_content, demo_style
    from pointstyle.io import image_to_cloud

    makers = {
        "blob-stripes": lambda: (demo_content(points), image_to_cloud(demo_style())),
        "blob-coffee": lambda: (demo_content(points), image_to_cloud(skimage.data.coffee())),
        "torus-ihc": lambda: (smooth_colours(ps.PointCloud.from_trimesh(trimesh.creation.torus(1.0, 0.45), points,
                                                                         seed=0)),
                              image_to_cloud(skimage.data.immunohistochemistry())),
    }
    unknown = [n for n in names if n not in makers]
    if unknown:
        raise ValueError(f"unknown pair(s) {unknown}; choose from {list(makers)}")
    return [(n, *makers[n]()) for n in names]
