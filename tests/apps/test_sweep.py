"""pointstyle.apps.sweep: a TOML grid of runs, resumable, failures recorded, the same table from any executor."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import pytest

from pointstyle.apps import sweep
from pointstyle.apps.cli import main
from pointstyle.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]

# two runs that work and one whose tap the network does not have (fails when it runs)
TOML = """
[sweep]
name = "tiny"
rows = "layers"
cols = "style_loss"
metric = "texture_ratio"
render_size = 48

[fixed]
pair = "blob-stripes"
points = 400
steps = 3
network = "local"
palette_weight = 0.0

[grid]
layers = ["conv1", "conv3", "nope"]
style_loss = ["chamfer"]
"""


def _rows(path: Path, drop_timing: bool = True) -> list[dict]:
    rows = list(csv.DictReader(open(path)))
    if drop_timing:
        rows = [{k: v for k, v in r.items() if k not in sweep.TIMING_COLUMNS} for r in rows]
    return rows


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("cfg") / "tiny.toml"
    p.write_text(TOML)
    return p


@pytest.fixture(scope="module")
def done(config, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("sweep") / "out"
    res = sweep.run_sweep(config, out, workers=1, log=None)
    return out, res


def test_sweep_writes_runs_csv_sheet_heatmap(done):
    out, res = done
    assert (res["runs"], res["ran"], res["skipped"], res["failed"]) == (3, 3, 0, 1)
    rows = _rows(out / "runs.csv", drop_timing=False)
    assert [r["key"] for r in rows] == sorted(r["key"] for r in rows)
    ok = [r for r in rows if r["status"] != "error"]
    assert len(ok) == 2 and {r["layers"] for r in ok} == {'["conv1"]', '["conv3"]'}
    for r in ok:
        for ext in ("ply", "png", "json"):
            assert (out / "runs" / f"{r['key']}.{ext}").is_file()
        rec = json.loads((out / "runs" / f"{r['key']}.json").read_text())
        assert rec["config"]["style_loss"] == "chamfer" and rec["config"]["seed"] == 0
        assert rec["steps_run"] == len(rec["history"]) - 1 >= 1 and rec["final_loss"] == rec["history"][-1]
        assert rec["history"][-1] < rec["history"][0]  # each run made progress
        assert rec["peak_rss_gib"] > 0.1 and rec["seconds"] >= rec["run_seconds"] > 0
        assert 0 < rec["texture_ratio"] < 2 and 0 < rec["palette_ratio"] < 2
        assert float(r["final_loss"]) == rec["final_loss"]
    for name in ("sheet.png", "heatmap.png", "sweep.json"):
        assert (out / name).stat().st_size > 0
    assert not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]  # no temporary files left


def test_failed_run_is_recorded_with_its_error(done):
    out, _ = done
    bad, = [r for r in _rows(out / "runs.csv") if r["status"] == "error"]
    assert bad["layers"] == '["nope"]' and bad["error_type"] == "ConfigError" and "nope" in bad["error"]
    rec = json.loads((out / "runs" / f"{bad['key']}.json").read_text())
    assert "Traceback" in rec["traceback"] or "ConfigError" in rec["traceback"]
    assert not (out / "runs" / f"{bad['key']}.ply").exists()


def test_rerun_skips_finished_runs(done, config, monkeypatch):
    out, _ = done
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    calls = []
    monkeypatch.setattr(sweep, "execute_run", lambda task: calls.append(task) or pytest.fail("recomputed"))
    res = sweep.run_sweep(config, out, workers=1, log=None)
    assert (res["ran"], res["skipped"]) == (0, 3) and calls == []
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()} == stamps


def test_retry_failed_reruns_only_the_failure(done, config, tmp_path):
    out, _ = done
    copy = tmp_path / "copy"
    import shutil

    shutil.copytree(out, copy)
    res = sweep.run_sweep(config, copy, workers=1, retry_failed=True, log=None)
    assert (res["ran"], res["skipped"], res["failed"]) == (1, 2, 1)


def test_deleted_run_reruns_alone_and_a_lost_render_is_not_a_failure(done, config, tmp_path, monkeypatch):
    import shutil

    from PIL import ImageDraw

    out, _ = done
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    gone, kept = [r for r in _rows(copy / "runs.csv") if r["status"] != "error"]
    for p in (copy / "runs").glob(f"{gone['key']}.*"):  # the whole run: it is run again
        p.unlink()
    (copy / "runs" / f"{kept['key']}.png").unlink()  # only its render: the JSON (the resume key) keeps it done
    texts = []
    real_text = ImageDraw.ImageDraw.text
    monkeypatch.setattr(ImageDraw.ImageDraw, "text",
                        lambda self, xy, text, *a, **k: texts.append(text) or real_text(self, xy, text, *a, **k))
    res = sweep.run_sweep(config, copy, workers=1, log=None)
    assert (res["ran"], res["skipped"], res["failed"]) == (1, 2, 0)
    assert _rows(copy / "runs.csv") == _rows(out / "runs.csv")  # the rerun gives the same row
    # the sheet marks the lost render as such, not as a failure (only the real failure says "failed")
    assert any(t.startswith("no rend") for t in texts)
    assert sum(t.startswith("failed") for t in texts) == 1


def test_rerun_with_nothing_to_run_starts_no_ray(done, config, monkeypatch):
    out, _ = done
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: object() if name == "ray" else real(name, *a))
    monkeypatch.setattr(sweep, "_ray_results", lambda *a, **k: pytest.fail("started Ray with nothing to run"))
    res = sweep.run_sweep(config, out, workers=1, ray="local", log=None)
    assert (res["ran"], res["skipped"]) == (0, 3)


def test_sheet_caption_fits_its_tile(tmp_path, monkeypatch):
    from PIL import Image, ImageDraw

    (tmp_path / "runs").mkdir()
    Image.new("RGB", (240, 120), (200, 200, 200)).save(tmp_path / "runs" / "k.png")
    cfg = sweep.load_config({"sweep": {"metric": "chamfer_rel", "render_size": 120}})
    layout = [{"title": "", "rows": ["r"], "cols": ["c"], "cells": {("r", "c"): ["k"]}, "row_keys": ["a"],
               "col_keys": ["b"]}]
    drawn = []
    real_text = ImageDraw.ImageDraw.text
    monkeypatch.setattr(ImageDraw.ImageDraw, "text",
                        lambda self, xy, text, *a, **k: drawn.append((self, xy, text)) or real_text(self, xy, text,
                                                                                                    *a, **k))
    sweep.contact_sheet(tmp_path, layout, {"k": {"status": "noise-sphere", "chamfer_rel": 0.0917}}, cfg,
                        tmp_path / "sheet.png")
    (d, _, caption), = [x for x in drawn if "noise-sphere" in x[2]]
    assert "0.0917" in caption and d.textlength(caption) <= 120 - 6

# one run that works and the one that fails, each on its own worker (the in-process rows are the reference)
TWO = {"layers": ["conv3", "nope"]}


def _same_rows(out: Path, other: Path) -> None:
    ref = [r for r in _rows(out / "runs.csv") if r["layers"] in ('["conv3"]', '["nope"]')]
    assert len(ref) == 2 and _rows(other / "runs.csv") == ref


def test_pool_gives_the_same_csv(done, config, tmp_path):
    out, _ = done
    res = sweep.run_sweep(config, tmp_path / "pool", workers=2, only=TWO, log=None)
    assert res["ran"] == 2
    _same_rows(out, tmp_path / "pool")


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed (pip install ray)")
def test_ray_local_gives_the_same_csv(done, config, tmp_path):
    out, _ = done
    res = sweep.run_sweep(config, tmp_path / "ray", workers=2, ray="local", only=TWO, log=None)
    assert res["ran"] == 2
    _same_rows(out, tmp_path / "ray")


def test_ray_missing_is_a_clear_error(config, tmp_path, monkeypatch):
    from pointstyle.errors import MissingDependencyError

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(MissingDependencyError, match="pointstyle\\[ray\\]"):
        sweep.run_sweep(config, tmp_path / "x", ray="local", log=None)
    assert not (tmp_path / "x").exists()


def test_interrupt_leaves_no_half_written_run(config, tmp_path, monkeypatch):
    real = sweep.execute_run
    n = []

    def flaky(task):
        n.append(1)
        if len(n) == 2:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(sweep, "execute_run", flaky)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(config, tmp_path / "o", workers=1, only={"layers": ["conv1", "nope"]}, log=None)
    names = sorted(p.name for p in (tmp_path / "o" / "runs").iterdir())
    assert len([x for x in names if x.endswith(".json")]) == 1 and not [x for x in names if x.startswith(".")]
    # Ctrl-C while a run's files are being written: what was written of it is removed
    from pointstyle.ops import files

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(files, "write_json", boom)
    with pytest.raises(KeyboardInterrupt):
        sweep._commit(tmp_path / "o", {"record": {"key": "k1"}, "ply": b"ply", "png": b"png"})
    assert not list((tmp_path / "o" / "runs").glob("k1*"))


@pytest.mark.parametrize("text, words", [
    ("[fixed]\nsteps = ", ["not valid TOML"]),
    ("[fixed]\nstlye_loss = 'gram'\n[grid]\nseed = [0]", ["stlye_loss"]),
    ("[sweep]\nrowz = 'seed'\n[grid]\nseed = [0]", ["rowz"]),
    ("[grids]\nseed = [0]", ["grids"]),
    ("[grid]\nseed = 0", ["seed", "list"]),
    ("[grid]\nseed = []", ["seed", "list"]),
    ("[sweep]\nrows = 'network'\n[grid]\nseed = [0]", ["rows", "network"]),
    ("[sweep]\nthreads = 0\n[grid]\nseed = [0]", ["threads"]),
    ("[fixed]\npair = 'blob-stripez'", ["blob-stripez"]),
    ("[fixed]\nmethod = 'nope'", ["method", "nope"]),
    ("[fixed]\nmethod = 'mazeika'\nstyle_loss = 'gram'", ["style_loss", "mazeika"]),
    ("[fixed]\nsteps = 3\n[grid]\nsteps = [1]", ["steps", "both"]),
    ("[sweep]\nup = 'w'", ["[sweep] up must be"]),
    ("[sweep]\nup = [0, 0, 0]", ["[sweep] up must be"]),
])
def test_bad_config_names_the_key_and_writes_nothing(tmp_path, text, words):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        sweep.run_sweep(p, tmp_path / "out", workers=1, log=None)
    for w in words:
        assert w in str(e.value)
    assert not (tmp_path / "out").exists()


def test_cli_bad_config_exits_2(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[fixed]\nstlye_loss = 'gram'\n")
    assert main(["sweep", str(p), "--out", str(tmp_path / "out")]) == 2
    assert "stlye_loss" in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_up_reaches_the_run_renders(tmp_path, monkeypatch, capsys):
    """--up (or [sweep] up) is the up of each run's render; a named pair's default is the library's (+z)."""
    import importlib

    R = importlib.import_module("pointstyle.render")  # pointstyle.render is the function
    seen = []
    real = R.render_views
    monkeypatch.setattr(R, "render_views", lambda cloud, *a, **kw: seen.append(kw.get("up")) or real(cloud, *a, **kw))
    p = tmp_path / "one.toml"
    p.write_text("[sweep]\nscore = false\nrender_size = 24\n[fixed]\npair = 'blob-stripes'\npoints = 200\n"
                 "steps = 1\nnetwork = 'local'\n")
    assert main(["sweep", str(p), "--out", str(tmp_path / "a"), "--workers", "1", "--quiet", "--up", "-y"]) == 0
    assert sweep.run_sweep(p, tmp_path / "b", workers=1, log=None)["ran"] == 1
    assert seen == ["-y", None]
    assert sweep.load_config({"sweep": {"up": [0, 2, 0]}}).up == [0.0, 2.0, 0.0]
    assert main(["sweep", str(p), "--out", str(tmp_path / "c"), "--up", "0,0,0"]) == 2
    assert "--up must be" in capsys.readouterr().err and not (tmp_path / "c").exists()


def test_plan_union_powers_labels_and_only():
    cfg = sweep.load_config({
        "sweep": {"rows": "layers", "cols": "style_weight"},
        "fixed": {"points": 500},
        "grid": [{"network": ["local"], "layers": ["conv1", ["conv1", "conv2"]], "style_weight": ["2^-4", "2^3"]},
                 {"network": ["patch"], "layers": ["patch1"], "style_weight": [1.0]}]})
    runs = sweep.plan(cfg)
    assert len(runs) == 5 and len({r.key for r in runs}) == 5
    assert runs[0].settings["style_weight"] == 2.0 ** -4 and runs[0].labels["style_weight"] == "2^-4"
    assert runs[2].settings["layers"] == ["conv1", "conv2"] and runs[2].labels["layers"] == "conv1+conv2"
    assert runs[0].config["style_weight"] == 0.0625  # the resolved StyleConfig
    # the key depends on the settings only: the same run from another spelling has the same key
    same = sweep.plan(sweep.load_config({"fixed": {"points": 500, "network": "local", "layers": ["conv1"],
                                                   "style_weight": 0.0625}}))
    assert same[0].key == runs[0].key
    assert [r.labels["network"] for r in sweep.select(runs, {"network": ["patch"]})] == ["patch"]
    assert len(sweep.select(runs, limit=2)) == 2
    with pytest.raises(ConfigError, match="netwrk"):
        sweep.select(runs, {"netwrk": ["local"]})
    assert sweep.parse_only(["network=local", "layers=conv1,conv2"]) == {"network": ["local"],
                                                                         "layers": ["conv1", "conv2"]}


def test_shipped_configs_parse():
    sizes = {}
    for p in sorted((ROOT / "examples" / "sweeps").glob("*.toml")):
        sizes[p.stem] = len(sweep.plan(sweep.load_config(p)))
    assert {"smoke", "seed_layers", "mixin"} <= set(sizes)
    assert sizes["smoke"] <= 4
