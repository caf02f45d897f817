"""The example scripts run end to end on tiny settings and write what they say."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def _run(args, cwd):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return proc


def test_colour_transfer_example(tmp_path):
    _run([str(ROOT / "examples" / "colour_transfer.py"), "--steps", "2", "--points", "1500"], tmp_path)
    # with no arguments: the demo cloud, coffee as the style, into ./out_colour_transfer
    written = list((tmp_path / "out_colour_transfer").iterdir())
    assert any(p.suffix == ".ply" for p in written) and any(p.suffix == ".png" for p in written)
    metrics = json.loads((tmp_path / "out_colour_transfer" / "metrics.json").read_text())
    assert metrics["summary"]["steps"] == 3 and metrics["metrics"]["palette_ratio"] < 1.0


def test_ablation_example(tmp_path):
    _run([str(ROOT / "examples" / "ablation.py"), "--steps", "1", "--networks", "patch", "--losses", "swd",
          "--points", "400", "--workers", "1", "--out", str(tmp_path / "ab")], tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "ab" / "runs.csv")))
    # the loss over the default taps, then each of the patch pyramid's five taps alone
    assert sorted(r["label"] for r in rows) == sorted(
        [f"network=patch, layers={t}, style_loss=swd" for t in ["default"] + [f"patch{i}" for i in range(1, 6)]])
    assert all(r["status"] == "ok" for r in rows)
    assert all(float(r["palette_ratio"]) >= 0 and float(r["texture_ratio"]) >= 0 for r in rows)
    assert (tmp_path / "ab" / "sheet.png").exists() and (tmp_path / "ab" / "heatmap.png").exists()


def test_mixin_example(tmp_path):
    _run([str(ROOT / "examples" / "mixin.py"), "--steps", "2", "--weights=0,8", "--points", "300",
          "--out", str(tmp_path / "mx")], tmp_path)
    assert any((tmp_path / "mx").iterdir())
