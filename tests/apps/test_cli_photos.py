"""``pointstyle reconstruct`` and ``pointstyle photos``: outputs from a capture, bad inputs as exit 2 with nothing written."""

from __future__ import annotations

import json
import shutil

import pytest

import pointstyle as ps
from pointstyle.apps.cli import main

FAST = ["--resolution", "96", "--image-size", "160"]


@pytest.fixture(scope="module")
def capture(facade_capture):
    return facade_capture


@pytest.fixture(scope="module")
def style_png(checks_png):
    return checks_png


def test_reconstruct_writes_a_coloured_cloud_with_normals_a_mesh_and_a_summary(capture, tmp_path, capsys):
    out, mesh = tmp_path / "building.ply", tmp_path / "building.glb"
    assert main(["reconstruct", str(capture), "--output", str(out), "--mesh", str(mesh), "--quiet", *FAST]) == 0
    cloud = ps.load(out)
    assert len(cloud) > 1000 and cloud.normals is not None
    assert float(cloud.rgb.std(0).mean()) > 0.05  # colours from the photos, not a flat grey
    m = ps.io.load_mesh(mesh)
    assert len(m.faces) > 1000
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["views"] == 8 and summary["points"] == len(cloud) and summary["settings"]["resolution"] == 96
    assert "wrote" in capsys.readouterr().out
    before = out.read_bytes()
    assert main(["reconstruct", str(capture), "--output", str(out), "--quiet", *FAST]) == 2  # kept without --force
    assert out.read_bytes() == before


@pytest.mark.parametrize("argv_tail, message", [
    (["--resolution", "8"], "resolution must be an integer from 32"),
    (["--image-size", "0"], "image_size must be an integer from 32"),
])
def test_reconstruct_bad_settings_exit_2_before_any_work(capture, tmp_path, capsys, argv_tail, message):
    out = tmp_path / "x.ply"
    assert main(["reconstruct", str(capture), "--output", str(out), "--quiet", *argv_tail]) == 2
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_reconstruct_bad_capture_and_output_exit_2_naming_them(capture, tmp_path, capsys):
    assert main(["reconstruct", str(tmp_path / "nope"), "--output", str(tmp_path / "x.ply")]) == 2
    assert "nope: capture folder not found" in capsys.readouterr().err
    bad = tmp_path / "bad"
    shutil.copytree(capture, bad)
    (bad / "mask" / "002.png").unlink()
    assert main(["reconstruct", str(bad), "--output", str(tmp_path / "x.ply")]) == 2
    assert "7 masks for 8 photos" in capsys.readouterr().err
    assert main(["reconstruct", str(capture), "--output", str(tmp_path / "x.png")]) == 2
    assert "--output" in capsys.readouterr().err
    assert main(["reconstruct", str(capture), "--output", str(tmp_path / "x.ply"), "--mesh", str(tmp_path / "x.ply")]) == 2
    assert "the same file" in capsys.readouterr().err
    assert not (tmp_path / "x.ply").exists() and not (tmp_path / "x.json").exists()


def test_photos_command_writes_every_stage_then_reuses_them(capture, style_png, tmp_path, capsys):
    out = tmp_path / "route"
    argv = ["photos", str(capture), str(style_png), "--out", str(out), "--steps", "8", "--quiet", *FAST]
    assert main(argv) == 0
    for stage in ("reconstruction", "stylised", "previews"):
        assert (out / stage / "stage.json").is_file()
    assert (out / "previews" / "sheet.png").is_file() and len(list((out / "previews").glob("*.png"))) == 9
    capsys.readouterr()
    assert main(argv) == 0
    assert "reused: reconstruction, stylised, previews" in capsys.readouterr().out
    before = (out / "stylised" / "cloud.ply").read_bytes()
    assert main([*argv, "--seed", "3"]) == 2  # another setting: refused without --force, nothing replaced
    assert "holds a result made with other settings" in capsys.readouterr().err
    assert (out / "stylised" / "cloud.ply").read_bytes() == before
    assert main([*argv, "--seed", "3", "--force"]) == 0
    assert "reused: reconstruction" in capsys.readouterr().out
    assert (out / "stylised" / "cloud.ply").read_bytes() != before


def test_photos_command_bad_style_exits_2_and_makes_no_folder(capture, tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["photos", str(capture), str(tmp_path / "nope.png"), "--out", str(out)]) == 2
    assert "nope.png" in capsys.readouterr().err
    assert not out.exists()
