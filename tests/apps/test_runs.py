"""pointstyle.apps.runs: what the sweep and the bench share (classify, score, records, memory, reports)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from pointstyle import PointCloud
from pointstyle.apps.runs import (classify, machine_info, pareto_front, read_record, score, write_csv,
                                  write_record)


def _cloud(n=400, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return PointCloud.create(torch.tensor(x), torch.tensor(x), torch.tensor(rng.random((n, 3))))


def test_classify_names_each_failure():
    c = _cloud()
    assert classify(c, c, [3.0, 2.0, 1.0]) == "ok"
    bad = c.rgb.clone()
    bad[5, 1] = float("nan")  # a PointCloud refuses NaN, so a duck-typed result stands in
    assert classify(c, SimpleNamespace(xyz=c.xyz, normals=c.normals, rgb=bad)) == "nan"
    assert classify(c, c, [1.0, 2.0, 5.0]) == "diverged"
    assert classify(c, c, [1.0, float("inf")]) == "diverged"
    noise = torch.tensor(np.random.default_rng(1).normal(size=(len(c), 3)))  # a fuzzy ball around the shape
    assert classify(c, PointCloud(noise, c.normals, c.rgb)) == "noise-sphere"
    slightly = c.xyz + 1e-3
    assert classify(c, PointCloud(slightly, c.normals, c.rgb)) == "ok"
    flat = torch.full_like(c.rgb, 0.4) + 1e-4 * torch.rand(c.rgb.shape, dtype=c.rgb.dtype)
    assert classify(c, PointCloud(c.xyz, c.normals, flat)) == "collapsed"


def test_pareto_front():
    pts = [(1.0, 5.0), (2.0, 3.0), (3.0, 4.0), (4.0, 1.0), (2.0, 3.0 + 1e-9), (float("nan"), 0.0)]
    assert pareto_front(pts) == [0, 1, 3]
    assert pareto_front([]) == []


def test_a_worker_reports_its_own_peak_memory_not_its_parents():
    import subprocess
    import sys

    from pointstyle.apps.runs import peak_rss_gib

    big = np.ones(60_000_000)  # 480 MB touched in this (parent) process
    parent = peak_rss_gib()
    out = subprocess.run([sys.executable, "-c", "from pointstyle.apps.runs import peak_rss_gib; print(peak_rss_gib())"],
                         capture_output=True, text=True, timeout=120)
    child = float(out.stdout.strip().splitlines()[-1])
    assert 0.01 < child < parent - 0.3, (child, parent)
    del big


def test_records_are_written_whole_and_a_bad_one_reads_as_missing(tmp_path):
    path = tmp_path / "runs" / "a" / "k.json"
    write_record(path, {"status": "ok", "value": np.float64(0.5), "n": np.int64(3)})
    assert read_record(path) == {"status": "ok", "value": 0.5, "n": 3}
    assert [p.name for p in path.parent.iterdir()] == ["k.json"]  # no temporary file left
    path.write_text("{not json")
    assert read_record(path) is None and read_record(tmp_path / "nope.json") is None


def test_csv_has_the_columns_in_order(tmp_path):
    import csv

    write_csv(tmp_path / "t.csv", ["a", "b"], [{"a": 1, "b": "x", "c": 9}], extrasaction="ignore")
    assert list(csv.reader(open(tmp_path / "t.csv"))) == [["a", "b"], ["1", "x"]]
    with pytest.raises(ValueError, match="c"):  # csv's own: a row with a column the table does not have
        write_csv(tmp_path / "u.csv", ["a"], [{"a": 1, "c": 2}])


def test_score_names_the_figures_of_a_result(sphere, stripes_factory):
    from pointstyle.grid import image_to_cloud

    style = image_to_cloud(stripes_factory(32, 8))
    same = score(sphere, style, sphere)
    assert {"palette_ratio", "pattern", "texture", "texture_ratio", "luminance_corr", "chamfer_rel",
            "hausdorff_rel", "normal_consistency"} <= set(same)
    assert same["palette_ratio"] == pytest.approx(1.0) and same["chamfer_rel"] == 0.0  # the content itself
    recoloured = sphere.with_rgb(style.rgb[torch.randperm(len(style.rgb),
                                                          generator=torch.Generator().manual_seed(0))[:len(sphere)]])
    assert score(sphere, style, recoloured)["palette_ratio"] < 0.5  # the style's own colours
    seams = score(sphere, style, sphere, seams=True)
    assert 0.5 < seams["seam_ratio"] < 2 and 0.5 < seams["pole_ratio"] < 2


def test_machine_info_names_versions_and_cores():
    info = machine_info()
    assert set(info) == {"pointstyle", "python", "torch", "cpu", "cores", "torch_threads"}
    assert info["cores"] >= 1 and info["torch_threads"] >= 1 and json.dumps(info)
