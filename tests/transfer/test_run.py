"""pointstyle.transfer.run: the run's stages, what it records, the threads it uses and gives back."""

from __future__ import annotations

import torch

from pointstyle import StyleConfig, methods
from pointstyle.data.pairs import pairs
from pointstyle.transfer import transfer
from pointsets import record_run_threads


def _pair(points: int = 3000):
    (_, content, style), = pairs(["blob-stripes"], points)
    return content, style


def test_the_run_records_its_stages_and_they_add_up():
    content, style = _pair()
    r = transfer(content, style, StyleConfig(steps=20, progress=False, pyramid=(4, 1), pyramid_steps=(0.5, 0.5)))
    stages = r.info["stages"]
    assert [s["points"] for s in stages] == sorted(s["points"] for s in stages)  # coarse to fine
    assert stages[-1]["points"] == r.info["working_points"] <= r.info["content_points"] == len(content)
    assert sum(s["steps_run"] for s in stages) == len(r.history) - 1  # one history, stage after stage
    assert sum(s["evaluations"] for s in stages) == r.info["evaluations"]
    assert sum(s["seconds"] for s in stages) == r.seconds
    assert r.stop_reason == stages[-1]["stop_reason"] and r.info["network"] == "vgg19"  # resolved for an image
    assert len(r.cloud) == len(content) and torch.equal(r.cloud.xyz, content.xyz)  # every point, unmoved
    assert set(r.losses) >= {"range", "palette"} | {f"style/{t}" for t in r.info["layers"]}


def test_the_registry_runs_the_same_as_transfer_itself():
    content, style = _pair(800)
    cfg = StyleConfig(steps=4, progress=False)
    a = transfer(content, style, cfg)
    b = methods.get("pointstyle").run(content, style, cfg)
    assert torch.equal(a.cloud.rgb, b.cloud.rgb) and a.history == b.history


def test_the_run_takes_its_threads_and_gives_them_back(monkeypatch):
    content, style = _pair(800)
    seen = record_run_threads(monkeypatch)
    before = torch.get_num_threads()
    transfer(content, style, StyleConfig(steps=2, progress=False, threads=2))
    transfer(content, style, StyleConfig(steps=2, progress=False))
    assert seen == [2, before] and torch.get_num_threads() == before
