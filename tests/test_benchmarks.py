"""The network-size benchmark's selection rule and chart (the runs themselves are benchmarks, not tests)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def bm():
    spec = importlib.util.spec_from_file_location("bm_network_size", ROOT / "benchmarks" / "bm_network_size.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _summary(**sizes):
    out = {}
    for size, (params, tex, pat) in sizes.items():
        out[f"{size}/trained"] = {"size": size, "weights": "trained", "parameters": params, "texture_ratio": tex,
                                  "pattern": pat, "step_seconds": 0.1}
        out[f"{size}/random"] = {"size": size, "weights": "random", "parameters": params, "texture_ratio": 0.01,
                                 "pattern": 0.01, "step_seconds": 0.1}  # random rows never take part
    return out


def test_choose_takes_the_smallest_size_that_holds_quality(bm):
    # c8 is within 5 % on texture and 10 % on pattern of the best (c32): it is chosen
    assert bm.choose(_summary(c8=(25_000, 0.104, 0.108), c16=(100_000, 0.101, 0.1), c32=(400_000, 0.100, 0.1))) \
        == "c8"
    # c8 loses too much texture: the next size up
    assert bm.choose(_summary(c8=(25_000, 0.106, 0.1), c16=(100_000, 0.101, 0.1), c32=(400_000, 0.100, 0.1))) == "c16"
    # c8 holds texture but not pattern
    assert bm.choose(_summary(c8=(25_000, 0.100, 0.111), c16=(100_000, 0.102, 0.1), c32=(400_000, 0.101, 0.1))) \
        == "c16"
    # the best size is always eligible
    assert bm.choose(_summary(c8=(25_000, 0.2, 0.2), c16=(100_000, 0.15, 0.15), c32=(400_000, 0.1, 0.1))) == "c32"


def test_chart_writes_a_png(bm, tmp_path):
    summary = _summary(c8=(25_000, 0.104, 0.108), c16=(100_000, 0.101, 0.1), c32=(400_000, 0.100, 0.1))
    refs = {"patch": {"texture_ratio": 0.12, "pattern": 0.11, "step_seconds": 0.08},
            "reinhard": {"texture_ratio": 0.3, "pattern": 0.3, "step_seconds": None}}
    path = tmp_path / "size.png"
    bm.chart(summary, refs, path, "c8")
    assert path.stat().st_size > 10_000
