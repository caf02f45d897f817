"""Deterministic by default: the same inputs and seed give the same bytes at any thread count.

A short stylisation runs in fresh processes (the thread count of a process is
fixed by ``torch.set_num_threads`` and ``OMP_NUM_THREADS``) at 1 thread and
twice at 2 threads; the result's colours and loss history must agree bit for
bit. The ops that make it so are tested in ``test_determinism_ops.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pointstyle

# the tree under test, also for the subprocesses (an editable install elsewhere must not win)
ROOT = Path(pointstyle.__file__).resolve().parents[1]


def _run_python(code: str, threads: int, *args: str, env: dict | None = None) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), **(env or {})}
    proc = subprocess.run([sys.executable, "-c", code, str(threads), *args], capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return proc.stdout


_STYLIZE = r"""
import sys, json, hashlib
import torch
torch.set_num_threads(int(sys.argv[1]))
from importlib import resources
import pointstyle
data = resources.files("pointstyle") / "data"
content = pointstyle.load(data / "demo_content.ply").subsample(1500, seed=0)
style = pointstyle.load(data / "demo_style.png")
r = pointstyle.stylize(content, style, steps=5, tol=0.0, progress=False, seed=3)
rgb = r.cloud.rgb.numpy()
print(json.dumps({"rgb": hashlib.sha256(rgb.tobytes()).hexdigest(), "dtype": str(rgb.dtype),
                  "history": [float(v).hex() for v in r.history], "threads": torch.get_num_threads()}))
"""


@pytest.mark.parametrize("mkl", [{}, {"MKL_ENABLE_INSTRUCTIONS": "AVX2"}], ids=["mkl-native", "mkl-avx2"])
def test_stylize_same_bytes_at_1_and_2_threads_and_run_to_run(mkl):
    """Also with MKL's AVX2 kernels (an AVX2 CPU's), whose narrow products split differently by thread."""
    runs = [json.loads(_run_python(_STYLIZE, t, env=mkl).strip().splitlines()[-1]) for t in (1, 2, 2)]
    assert [r["threads"] for r in runs] == [1, 2, 2]
    one, two_a, two_b = runs
    assert len(one["history"]) >= 4  # tol=0: no early stop, the comparison covers several steps
    assert two_a["history"] == two_b["history"], "two runs at 2 threads: loss histories differ"
    assert two_a["rgb"] == two_b["rgb"], "two runs at 2 threads: colours differ"
    assert one["history"] == two_a["history"], "1 vs 2 threads: loss histories differ"
    assert one["rgb"] == two_a["rgb"], "1 vs 2 threads: colours differ"


def test_a_thread_dependent_network_runs_on_one_thread_unless_told_otherwise(monkeypatch):
    """A network that declares ``thread_deterministic = False`` runs on one thread in deterministic runs,
    and the thread count is restored (every built-in network is thread-deterministic; the flag is
    patched here on vgg19, the default for an image style)."""
    import torch

    import pointstyle
    from pointsets import record_run_threads, sphere_points
    from pointstyle import networks
    from pointstyle.data.pairs import smooth_colours

    seen = record_run_threads(monkeypatch)

    monkeypatch.setattr(networks, "thread_deterministic", lambda name: name != "vgg19")
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        content = smooth_colours(pointstyle.PointCloud.create(sphere_points(300)))
        image = (np.random.default_rng(0).random((32, 32, 3)) * 255).astype(np.uint8)
        pointstyle.stylize(content, image, steps=1, progress=False)
        pointstyle.stylize(content, image, steps=1, progress=False, deterministic=False)
        pointstyle.stylize(content, image, steps=1, progress=False, network="local")
        assert seen == [1, 2, 2] and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
