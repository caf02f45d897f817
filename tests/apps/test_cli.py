"""cli: ``pointstyle transfer | render | demo`` through ``pointstyle.apps.cli.main``; exit codes; no partial outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pointstyle import PointCloud, load, networks, save
from pointstyle.apps.cli import main


@pytest.fixture()
def inputs(tmp_path, sphere, style_image):
    """A tiny content cloud and a style image in ``tmp_path/in``."""
    d = tmp_path / "in"
    d.mkdir()
    save(sphere, d / "content.ply")
    Image.fromarray(style_image).save(d / "style.png")
    return d / "content.ply", d / "style.png"


def _files(folder) -> list[str]:
    return sorted(os.listdir(folder))


# ---------------------------------------------------------------------------- transfer
def test_transfer(tmp_path, inputs, sphere, capsys):
    content, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["transfer", str(content), str(style), "--output", str(out / "r.ply"), "--steps", "2", "--quiet"])
    assert rc == 0
    assert _files(out) == ["r.json", "r.ply"]
    res = load(out / "r.ply")
    assert len(res) == len(sphere)
    np.testing.assert_allclose(res.xyz.numpy(), sphere.xyz.numpy(), atol=1e-5)
    assert float(res.rgb.min()) >= 0 and float(res.rgb.max()) <= 1
    summary = json.loads((out / "r.json").read_text())
    assert summary["config"]["steps"] == 2 and summary["config"]["progress"] is False
    assert summary["stop_reason"] in ("steps", "plateau", "non-finite")
    assert len(summary["history"]) >= 1
    assert "r.ply" in capsys.readouterr().out


def test_transfer_with_render_and_options(tmp_path, inputs):
    content, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["transfer", str(content), str(style), "-o", str(out / "r.ply"), "--render", str(out / "sheet.png"),
               "--steps", "2", "--quiet", "--seed", "1", "--network", "local", "--style-loss", "swd",
               "--layers", "conv1,conv2", "--content-weight", "0.5", "--style-scale", "1.5", "--points", "400"])
    assert rc == 0
    assert _files(out) == ["r.json", "r.ply", "sheet.png"]
    cfg = json.loads((out / "r.json").read_text())["config"]
    assert cfg["network"] == "local" and cfg["style_loss"] == "swd" and cfg["layers"] == ["conv1", "conv2"]
    assert cfg["content_weight"] == 0.5 and cfg["style_scale"] == 1.5 and cfg["seed"] == 1
    assert len(load(out / "r.ply")) == 400
    img = np.asarray(Image.open(out / "sheet.png"))
    assert img.shape[1] == 3 * 320 and img.shape[0] > 2 * 320  # content / style / result, two views


@pytest.mark.skipif(not (networks._shipped_weights() / "local.pt").exists(), reason="no shipped local weights")
@pytest.mark.parametrize("flags, init", [(["--weights", "trained"], "trained"), (["--random-weights"], "random")])
def test_transfer_trained_or_random_weights(tmp_path, inputs, flags, init):
    content, style = inputs
    rc = main(["transfer", str(content), str(style), "-o", str(tmp_path / "r.ply"), "--steps", "1", "--quiet",
               "--network", "local", "--points", "300", *flags])
    assert rc == 0
    summary = json.loads((tmp_path / "r.json").read_text())
    assert summary["config"]["weights"] == init and summary["info"]["network_init"] == init


def test_transfer_with_offsets(tmp_path, inputs, sphere):
    content, style = inputs
    rc = main(["transfer", str(content), str(style), "-o", str(tmp_path / "r.ply"), "--steps", "2", "--quiet",
               "--offsets"])
    assert rc == 0
    res = load(tmp_path / "r.ply")
    assert len(res) == len(sphere)
    moved = (res.xyz.double() - load(content).xyz.double()).norm(dim=1)
    assert float(moved.max()) > 0  # --offsets moved the points
    summary = json.loads((tmp_path / "r.json").read_text())
    assert summary["config"]["offsets"] is True and summary["config"]["network"] == "patch"


def test_transfer_refuses_to_overwrite_without_force(tmp_path, inputs, capsys):
    content, style = inputs
    target = tmp_path / "r.ply"
    target.write_bytes(b"precious")
    rc = main(["transfer", str(content), str(style), "-o", str(target), "--steps", "2", "--quiet"])
    assert rc == 2
    assert target.read_bytes() == b"precious"
    err = capsys.readouterr().err
    assert "r.ply" in err and "--force" in err
    assert _files(tmp_path) == ["in", "r.ply"]
    # the json beside it counts as an output too
    target.unlink()
    (tmp_path / "r.json").write_text("{}")
    assert main(["transfer", str(content), str(style), "-o", str(target), "--steps", "2", "--quiet"]) == 2
    assert (tmp_path / "r.json").read_text() == "{}"
    assert not target.exists()
    # --force overwrites
    assert main(["transfer", str(content), str(style), "-o", str(target), "--steps", "2", "--quiet",
                 "--force"]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["config"]["steps"] == 2


@pytest.mark.parametrize("which", ["content", "style"])
def test_transfer_missing_input(tmp_path, inputs, capsys, which):
    content, style = inputs
    missing = tmp_path / "in" / f"missing_{which}.ply"
    args = [str(missing), str(style)] if which == "content" else [str(content), str(missing)]
    rc = main(["transfer", *args, "-o", str(tmp_path / "r.ply"), "--steps", "2", "--quiet"])
    assert rc == 2
    assert f"missing_{which}.ply" in capsys.readouterr().err
    assert _files(tmp_path) == ["in"]


@pytest.mark.parametrize("bad", ["garbage", "truncated", "too_few_points"])
def test_transfer_failure_leaves_no_partial_outputs(tmp_path, inputs, capsys, bad):
    content, style = inputs
    broken = tmp_path / "in" / f"{bad}.ply"
    if bad == "garbage":
        broken.write_bytes(b"this is not a point cloud")
    elif bad == "truncated":
        data = content.read_bytes()
        broken.write_bytes(data[: len(data) // 2])
    else:
        x = np.random.default_rng(0).normal(size=(8, 3))
        save(PointCloud.create(x, x), broken)
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["transfer", str(broken), str(style), "-o", str(out / "r.ply"), "--render", str(out / "s.png"),
               "--steps", "2", "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "error" in err
    if bad != "too_few_points":
        assert f"{bad}.ply" in err
    else:
        assert "8 point(s)" in err
    assert _files(out) == [], "a failed run must not leave outputs behind"


def test_transfer_render_failure_leaves_no_outputs(tmp_path, inputs, capsys, monkeypatch):
    """The sheet is made before anything is written, so a failing render leaves no result behind (a bare
    ValueError is a bug: traceback, exit 1)."""
    import importlib

    render_module = importlib.import_module("pointstyle.render")  # pointstyle.render is the function

    def broken_sheet(*args, **kwargs):
        raise ValueError("renderer exploded")

    monkeypatch.setattr(render_module, "sheet", broken_sheet)
    content, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["transfer", str(content), str(style), "-o", str(out / "r.ply"), "--render", str(out / "s.png"),
               "--steps", "1", "--quiet"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "ValueError: renderer exploded" in err and "Traceback" in err
    assert _files(out) == []


def test_transfer_bad_config_and_missing_folder(tmp_path, inputs, capsys):
    content, style = inputs
    assert main(["transfer", str(content), str(style), "-o", str(tmp_path / "r.ply"), "--steps", "0"]) == 2
    assert "steps" in capsys.readouterr().err
    assert main(["transfer", str(content), str(style), "-o", str(tmp_path / "r.ply"), "--network", "vgg",
                 "--quiet"]) == 2
    assert "network" in capsys.readouterr().err
    assert main(["transfer", str(content), str(style), "-o", str(tmp_path / "nowhere" / "r.ply"),
                 "--quiet"]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert _files(tmp_path) == ["in"]


def test_transfer_remove_outliers(tmp_path, inputs, scan_with_strays, capsys):
    """A scan's strays: reported and kept by default, left out of the saved result with --remove-outliers."""
    _, style = inputs
    cloud, strays = scan_with_strays
    scan = tmp_path / "in" / "scan.ply"
    save(cloud, scan)
    out = tmp_path / "out"
    out.mkdir()
    run = ["transfer", str(scan), str(style), "--steps", "2", "--quiet", "--network", "local"]
    with pytest.warns(UserWarning, match=r"5 of its 5005 points lie outside .* \(--remove-outliers\)"):
        assert main(run + ["-o", str(out / "kept.ply")]) == 0
    assert len(load(out / "kept.ply")) == len(cloud)
    assert json.loads((out / "kept.json").read_text())["info"]["outliers"] == 5
    capsys.readouterr()
    assert main(run + ["-o", str(out / "r.ply"), "--remove-outliers"]) == 0
    assert "5 outliers removed" in capsys.readouterr().out
    res = load(out / "r.ply")
    np.testing.assert_allclose(res.xyz.numpy(), np.delete(cloud.xyz.numpy(), strays, axis=0), atol=1e-6)
    summary = json.loads((out / "r.json").read_text())
    assert summary["config"]["remove_outliers"] is True
    assert summary["info"]["outliers"] == 5 and summary["info"]["outliers_removed"] is True


def test_remove_outliers_refused_for_a_mesh_or_a_baseline_before_any_work(tmp_path, inputs, box_obj, capsys):
    _, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    assert main(["transfer", str(box_obj), str(style), "-o", str(out / "r.ply"), "--remove-outliers",
                 "--quiet"]) == 2
    assert "--remove-outliers" in capsys.readouterr().err
    content = tmp_path / "in" / "content.ply"
    assert main(["transfer", str(content), str(style), "-o", str(out / "r.ply"), "--remove-outliers",
                 "--method", "reinhard", "--quiet"]) == 2
    assert "--remove-outliers is pointstyle's own option; --method reinhard" in capsys.readouterr().err
    assert _files(out) == []


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["transfer"])
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2


# ---------------------------------------------------------------------------- render
def test_render(tmp_path, inputs):
    content, _ = inputs
    out = tmp_path / "r.png"
    assert main(["render", str(content), "-o", str(out), "--size", "48"]) == 0
    img = np.asarray(Image.open(out))
    assert img.shape == (48, 96, 3)  # two views side by side
    assert np.any(img != 255)
    assert _files(tmp_path) == ["in", "r.png"]


def test_render_refuses_to_overwrite_and_reports_missing(tmp_path, inputs, capsys):
    content, _ = inputs
    out = tmp_path / "r.png"
    out.write_bytes(b"keep me")
    assert main(["render", str(content), "-o", str(out), "--size", "32"]) == 2
    assert out.read_bytes() == b"keep me"
    assert "r.png" in capsys.readouterr().err
    assert main(["render", str(content), "-o", str(out), "--size", "32", "--force"]) == 0
    assert np.asarray(Image.open(out)).shape == (32, 64, 3)
    assert main(["render", str(tmp_path / "ghost.ply"), "-o", str(tmp_path / "g.png")]) == 2
    assert "ghost.ply" in capsys.readouterr().err
    assert not (tmp_path / "g.png").exists()


def _render_module():
    import importlib

    return importlib.import_module("pointstyle.render")  # pointstyle.render is the function


def test_render_up_reaches_the_render(tmp_path, inputs):
    """``--up`` is the up of both views; a PLY is +z by default."""
    R = _render_module()
    content, _ = inputs
    cloud = load(content)
    for i, (flags, up) in enumerate([([], "+z"), (["--up", "y"], "+y"), (["--up", "0,2,0"], "+y"),
                                     (["--up", "-X"], "-x")]):
        out = tmp_path / f"r{i}.png"
        assert main(["render", str(content), "-o", str(out), "--size", "40", *flags]) == 0
        want = np.concatenate(R.render_views(cloud, up=up, size=40), axis=1)
        np.testing.assert_array_equal(np.asarray(Image.open(out)), want)
    assert not np.array_equal(R.render(cloud, up="+y", size=40), R.render(cloud, size=40))


def test_render_a_gltf_is_y_up_unless_told(tmp_path):
    """A .glb is +Y up (the glTF specification): a tall box along +y renders as the same box along +z would."""
    import trimesh

    R = _render_module()
    box = trimesh.creation.box(extents=[0.6, 2.0, 0.3])
    path = tmp_path / "tall.glb"
    box.export(path)
    cloud = load(path)
    for flags, up in ([], "+y"), (["--up", "z"], "+z"):
        out = tmp_path / f"r{len(flags)}.png"
        assert main(["render", str(path), "-o", str(out), "--size", "40", *flags]) == 0
        np.testing.assert_array_equal(np.asarray(Image.open(out)),
                                      np.concatenate(R.render_views(cloud, up=up, size=40), axis=1))
    img = np.asarray(Image.open(tmp_path / "r0.png"))[:, :40]
    rows, cols = np.nonzero(np.any(img != 255, axis=-1))
    assert rows.max() - rows.min() > 1.5 * (cols.max() - cols.min()), "standing: taller than wide"


def test_render_colmap_points_take_their_capture_up(tmp_path, facade_capture):
    """A COLMAP points3D.txt in a capture folder: up is the mean up of the capture's photos (the synthetic
    facade's world is y down, so -y)."""
    import shutil

    from pointstyle.capture import read_capture
    from pointstyle.reconstruct.synthetic import make_scene

    R = _render_module()
    cap_dir = tmp_path / "cap"
    shutil.copytree(facade_capture, cap_dir)
    cap = read_capture(cap_dir)
    scene = make_scene("facade", resolution=0.04)
    xyz = cap.from_unit(np.asarray(scene.vertices))
    rows = [f"{i + 1} {x:.6f} {y:.6f} {z:.6f} 200 120 {40 + 200 * (x > xyz[:, 0].mean()):d} 0.5 1 {i}"
            for i, (x, y, z) in enumerate(xyz)]
    (cap_dir / "points3D.txt").write_text("# 3D point list\n" + "\n".join(rows) + "\n")
    up = R.up_from_cameras(cap.cameras)
    np.testing.assert_allclose(up, [0, -1, 0], atol=0.05)
    out = tmp_path / "r.png"
    assert main(["render", str(cap_dir / "points3D.txt"), "-o", str(out), "--size", "48"]) == 0
    cloud = load(cap_dir / "points3D.txt")
    np.testing.assert_array_equal(np.asarray(Image.open(out)),
                                  np.concatenate(R.render_views(cloud, up=up, size=48), axis=1))
    # a point list outside any capture: COLMAP's convention, -y
    lone = tmp_path / "lone"
    lone.mkdir()
    shutil.copy(cap_dir / "points3D.txt", lone / "points3D.txt")
    assert main(["render", str(lone / "points3D.txt"), "-o", str(tmp_path / "l.png"), "--size", "48"]) == 0
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "l.png")),
                                  np.concatenate(R.render_views(cloud, up="-y", size=48), axis=1))


def test_transfer_up_reaches_the_sheet(tmp_path, inputs, monkeypatch):
    """--up is the up of every column (the sheet gives the result its content's views)."""
    R = _render_module()
    seen = []
    real = R.sheet

    def spy(columns, **kw):
        seen.append((list(columns), kw))
        return real(columns, **kw)

    monkeypatch.setattr(R, "sheet", spy)
    content, style = inputs
    for flags in ([], ["--up", "-y"]):
        out = tmp_path / f"o{len(flags)}"
        out.mkdir()
        assert main(["transfer", str(content), str(style), "-o", str(out / "r.ply"), "--render", str(out / "s.png"),
                     "--steps", "1", "--quiet", *flags]) == 0
    (plain, _), (given, _) = seen
    assert [c[2] for c in plain] == ["+z", "+z", "+z"]  # a .ply content, a .png style
    assert all(np.allclose(R.parse_up(c[2]), [0, -1, 0]) for c in given)


@pytest.mark.parametrize("bad", ["w", "0,0,0", "1,2", "up", "nan,0,1"])
def test_a_bad_up_is_refused_before_any_work(tmp_path, inputs, capsys, bad):
    content, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    for argv in (["render", str(content), "-o", str(out / "r.png"), "--up", bad],
                 ["transfer", str(content), str(style), "-o", str(out / "r.ply"), "--render", str(out / "s.png"),
                  "--steps", "1", "--quiet", "--up", bad]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("pointstyle: error: --up must be"), err
        assert _files(out) == []


# ---------------------------------------------------------------------------- demo
def test_demo(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--steps", "1", "--quiet"]) == 0
    assert _files(out) == ["demo_result.json", "demo_result.ply", "demo_sheet.png"]
    res = load(out / "demo_result.ply")
    assert len(res) == 8000
    summary = json.loads((out / "demo_result.json").read_text())
    assert summary["config"]["steps"] == 1
    # a second run without --force keeps everything
    before = {p: (out / p).read_bytes() for p in _files(out)}
    assert main(["demo", "--out", str(out), "--steps", "1", "--quiet"]) == 2
    assert "exists already" in capsys.readouterr().err
    assert {p: (out / p).read_bytes() for p in _files(out)} == before


def test_demo_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["demo", "--out", str(f), "--steps", "1", "--quiet"]) == 2
    assert "afile" in capsys.readouterr().err
    assert f.read_text() == "x"


# ---------------------------------------------------------------------------- entry point
def test_module_entry_point_version():
    import pointstyle

    proc = subprocess.run([sys.executable, "-m", "pointstyle.apps.cli", "--version"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0
    assert pointstyle.__version__ in proc.stdout


# ---------------------------------------------------------------------------- outputs checked before any work
def _unwritable_folder(tmp_path):
    """A folder this process cannot write into (root ignores permission bits: use /sys there)."""
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        if not os.path.isdir("/sys"):
            pytest.skip("running as root without /sys: no unwritable folder to test with")
        return Path("/sys")
    d = tmp_path / "readonly"
    d.mkdir()
    d.chmod(0o555)
    return d


@pytest.fixture()
def no_work(monkeypatch):
    """Fail the test if the command reads an input or starts the optimisation."""
    import importlib

    import pointstyle.io

    def boom(*args, **kwargs):
        raise AssertionError("the work started before the outputs were checked")

    monkeypatch.setattr(importlib.import_module("pointstyle.stylize"), "stylize", boom)
    monkeypatch.setattr(pointstyle.io, "load", boom)


@pytest.mark.parametrize("case", ["dir", "dir_force", "file_as_folder", "txt", "no_ext", "render_jpg", "unwritable",
                                  "missing_folder", "render_is_output"])
def test_transfer_outputs_refused_before_any_work(tmp_path, inputs, capsys, no_work, case):
    content, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    (out / "afile").write_text("x")
    (out / "adir.ply").mkdir()
    args = ["transfer", str(content), str(style), "--steps", "1", "--quiet"]
    output, option, extra = out / "r.ply", "--output", []
    if case in ("dir", "dir_force"):
        output = out / "adir.ply"
        extra = ["--force"] if case == "dir_force" else []
    elif case == "file_as_folder":
        output = out / "afile" / "r.ply"
    elif case == "txt":
        output = out / "r.txt"
    elif case == "no_ext":
        output = out / "r"
    elif case == "render_jpg":
        extra, option = ["--render", str(out / "sheet.jpg")], "--render"
    elif case == "unwritable":
        output = _unwritable_folder(tmp_path) / "r.ply"
    elif case == "missing_folder":
        output = out / "nowhere" / "r.ply"
    elif case == "render_is_output":
        output, extra, option = out / "r.png", ["--render", str(out / "r.png")], "--output"
    before = {p: (p.stat().st_mtime_ns, p.is_file() and p.read_bytes()) for p in out.rglob("*")}
    rc = main([*args, "--output", str(output), *extra])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pointstyle: error: ")
    assert option in err
    assert (str(output) if option == "--output" else "sheet.jpg") in err
    assert {p: (p.stat().st_mtime_ns, p.is_file() and p.read_bytes()) for p in out.rglob("*")} == before


def test_render_and_demo_outputs_refused_before_any_work(tmp_path, inputs, capsys, no_work):
    content, _ = inputs
    assert main(["render", str(content), "-o", str(tmp_path / "r.jpg")]) == 2
    assert "--output" in capsys.readouterr().err
    (tmp_path / "d.png").mkdir()
    assert main(["render", str(content), "-o", str(tmp_path / "d.png"), "--force"]) == 2
    assert "is a folder" in capsys.readouterr().err
    (tmp_path / "afile").write_text("x")
    assert main(["demo", "--out", str(tmp_path / "afile" / "sub"), "--steps", "1"]) == 2
    assert "afile is a file" in capsys.readouterr().err
    assert main(["demo", "--out", str(_unwritable_folder(tmp_path) / "demo"), "--steps", "1"]) == 2
    assert "not writable" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["in", "d.png", "afile"] + (
        ["readonly"] if (tmp_path / "readonly").exists() else []))


def test_demo_makes_no_folder_when_refused(tmp_path, capsys):
    out = tmp_path / "new" / "demo"
    assert main(["demo", "--out", str(out), "--steps", "0", "--quiet"]) == 2
    assert "steps" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_networks_eval_json_checked_before_the_evaluation(tmp_path, capsys, monkeypatch):
    import importlib

    evaluate = importlib.import_module("pointstyle.networks.evaluate")
    monkeypatch.setattr(evaluate, "evaluate", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    for bad, needle in ((tmp_path / "r.txt", "--json"), (tmp_path / "nowhere" / "r.json", "nowhere")):
        assert main(["networks", "eval", "local", "--json", str(bad), "--quiet"]) == 2
        assert needle in capsys.readouterr().err
    (tmp_path / "r.json").write_text("{}")
    assert main(["networks", "eval", "local", "--json", str(tmp_path / "r.json"), "--quiet"]) == 2
    assert "exists already" in capsys.readouterr().err
    assert (tmp_path / "r.json").read_text() == "{}"


# ---------------------------------------------------------------------------- user errors vs bugs
@pytest.mark.parametrize("exc", [RuntimeError, ValueError, TypeError, OSError, KeyError, AttributeError])
def test_a_bug_prints_its_traceback_and_exits_1(tmp_path, inputs, capsys, monkeypatch, exc):
    """Anything but a PointstyleError is a bug, the built-ins the dependencies raise included: pointstyle
    raises none of them on purpose, so one reaching the CLI gets its traceback and exit 1."""
    from pointstyle.apps import cli

    def broken(args):
        raise exc("internal invariant broken")

    monkeypatch.setattr(cli, "_cmd_render", broken)
    content, _ = inputs
    assert main(["render", str(content), "-o", str(tmp_path / "r.png")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and f"{exc.__name__}: " in err and "internal invariant broken" in err
    assert err.strip().endswith("this is a bug in pointstyle; please report it")


def test_out_of_memory_prints_its_traceback_and_a_hint(tmp_path, inputs, capsys, monkeypatch):
    from pointstyle.apps import cli

    monkeypatch.setattr(cli, "_cmd_render", lambda args: (_ for _ in ()).throw(MemoryError()))
    content, _ = inputs
    assert main(["render", str(content), "-o", str(tmp_path / "r.png")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().endswith("out of memory (try fewer --points or a smaller style)")


@pytest.mark.parametrize("name", ["InputError", "InputTypeError", "ConfigError", "UnknownSettingError",
                                  "FileFormatError", "InputFileNotFoundError", "OutputError", "OutputExistsError",
                                  "NonFiniteError", "MissingDependencyError"])
def test_user_errors_print_one_line_and_exit_2(tmp_path, inputs, capsys, monkeypatch, name):
    """Every PointstyleError (and only those) is one line on stderr and exit 2."""
    from pointstyle import errors
    from pointstyle.apps import cli

    cls = getattr(errors, name)
    assert issubclass(cls, errors.PointstyleError)

    def broken(args):
        raise cls("bad.ply: cannot read\nsecond line")

    monkeypatch.setattr(cli, "_cmd_render", broken)
    content, _ = inputs
    assert main(["render", str(content), "-o", str(tmp_path / "r.png")]) == 2
    err = capsys.readouterr().err
    assert err == "pointstyle: error: bad.ply: cannot read second line\n"
    monkeypatch.setenv("POINTSTYLE_TRACEBACK", "1")
    assert main(["render", str(content), "-o", str(tmp_path / "r.png")]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_cli_direction_and_palette_weight_reach_the_config(tmp_path):
    from pointstyle.apps.cli import _config_from_args, build_parser

    args = build_parser().parse_args(["transfer", "c.ply", "s.png", "-o", str(tmp_path / "o.ply"),
                                      "--direction", "x", "--palette-weight", "2", "--network", "vgg19"])
    cfg = _config_from_args(args)
    assert cfg.direction == "x" and cfg.palette_weight == 2.0 and cfg.network == "vgg19"
    args = build_parser().parse_args(["transfer", "c.ply", "s.png", "-o", str(tmp_path / "o.ply"),
                                      "--direction", "0,1,1"])
    assert _config_from_args(args).direction == (0.0, 1.0, 1.0)
    assert main(["transfer", "c.ply", "s.png", "-o", str(tmp_path / "o.ply"), "--direction", "up"]) == 2
    assert not (tmp_path / "o.ply").exists()


def test_cli_help_lists_the_registered_methods_and_losses(capsys):
    from pointstyle import methods
    from pointstyle.config import LOSSES

    with pytest.raises(SystemExit):
        main(["transfer", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert all(m in out for m in methods.available()) and all(loss in out for loss in LOSSES)


# ---------------------------------------------------------------------------- textured meshes
@pytest.fixture()
def box_obj(tmp_path):
    """A cube as users' tools write it: an OBJ with no UVs and no colours."""
    import trimesh

    p = tmp_path / "in" / "box.obj"
    p.parent.mkdir(exist_ok=True)
    p.write_text(trimesh.exchange.obj.export_obj(trimesh.creation.box(), include_normals=False))
    return p


def test_transfer_texture_on_a_mesh_without_uvs_writes_a_textured_glb_and_its_sheet(tmp_path, inputs, box_obj):
    import trimesh

    _, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["transfer", str(box_obj), str(style), "-o", str(out / "r.glb"), "--render", str(out / "sheet.png"),
               "--texture-size", "64", "--method", "reinhard", "--quiet"])
    assert rc == 0 and _files(out) == ["r.glb", "r.json", "sheet.png"]
    info = json.loads((out / "r.json").read_text())["info"]["mesh"]
    assert info["atlas"] == "xatlas" and max(info["texture"]) == 64
    glb = trimesh.load(out / "r.glb", force="mesh")
    assert glb.visual.material.baseColorTexture.size == (info["texture"][1], info["texture"][0])


@pytest.mark.parametrize("flags, option", [(["--texture-size", "0"], "texture_size"),
                                           (["--texture-size", "100000"], "texture_size"),
                                           (["--texture"], "holds no texture")])
def test_transfer_texture_bad_size_or_format_refused_before_any_work(tmp_path, inputs, box_obj, capsys, no_work,
                                                                     flags, option):
    _, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    output = out / ("r.ply" if option == "holds no texture" else "r.glb")
    rc = main(["transfer", str(box_obj), str(style), "-o", str(output), *flags, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and option in err and _files(out) == []


@pytest.mark.parametrize("flags, want", [([], [0.0, 1.0, 0.0]), (["--up", "x"], [1.0, 0.0, 0.0]),
                                         (["--direction", "z"], "z"), (["--up", "z"], None)])
def test_transfer_of_a_y_up_obj_lays_the_style_upright_by_default(tmp_path, inputs, box_obj, flags, want):
    """An OBJ is +y up by convention: the style's up (--direction) follows the content's up unless given."""
    _, style = inputs
    out = tmp_path / "out"
    out.mkdir()
    assert main(["transfer", str(box_obj), str(style), "-o", str(out / "r.glb"), "--steps", "1", "--points", "300",
                 "--network", "local", "--quiet", *flags]) == 0
    assert json.loads((out / "r.json").read_text())["config"]["direction"] == want
