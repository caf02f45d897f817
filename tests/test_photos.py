"""The whole route from photos: stages written as they end, reused when unchanged, previews over the photos."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from PIL import Image

import pointstyle
from pointstyle.capture import read_capture
from pointstyle.errors import InputError, InputFileNotFoundError, OutputError
from pointstyle.photos import photos

RECON = dict(resolution=96, hull_resolution=48, planes=24, refine=6, image_size=160, max_points=20000)
STYLE = dict(steps=10)


@pytest.fixture(scope="module")
def capture(facade_capture):
    return facade_capture


@pytest.fixture(scope="module")
def style_png(checks_png):
    return checks_png


@pytest.fixture(scope="module")
def route(capture, style_png, tmp_path_factory):
    out = tmp_path_factory.mktemp("route") / "out"
    r = photos(capture, style_png, out, reconstruct_settings=RECON, style_settings=STYLE, preview_scale=1.0)
    return out, r


def test_every_stage_writes_its_outputs(route):
    out, r = route
    assert r.reused == []
    for f in ("reconstruction/cloud.ply", "reconstruction/mesh.ply", "stylised/cloud.ply", "stylised/mesh.ply",
              "previews/sheet.png", "previews/000.png", "previews/007.png"):
        assert (out / f).is_file(), f
    meta = json.loads((out / "reconstruction" / "stage.json").read_text())
    assert meta["settings"]["resolution"] == 96 and meta["info"]["points"] > 1000
    rec = pointstyle.load(out / "reconstruction" / "cloud.ply")
    sty = pointstyle.load(out / "stylised" / "cloud.ply")
    assert len(rec) == len(sty) and np.allclose(rec.xyz.numpy(), sty.xyz.numpy())
    # the stylisation moved the colours towards the style's (mean colour (125, 125, 90) / 255)
    target = np.array([125, 125, 90]) / 255
    d_sty = np.linalg.norm(sty.rgb.double().numpy().mean(0) - target)
    d_rec = np.linalg.norm(rec.rgb.double().numpy().mean(0) - target)
    assert d_sty < 0.5 * d_rec


def test_previews_change_the_object_only(route, capture):
    out, _ = route
    cap = read_capture(capture)
    for i in (0, 5):
        photo = np.asarray(Image.open(cap.image_paths[i]).convert("RGB")).astype(int)
        prev = np.asarray(Image.open(out / "previews" / f"{cap.names[i]}.png")).astype(int)
        m = cap.mask(i)
        assert prev.shape == photo.shape
        assert np.abs(prev[~m] - photo[~m]).max() <= 1  # outside the mask: the photo itself
        changed = (np.abs(prev - photo).sum(-1) > 30)[m]
        assert changed.mean() > 0.5  # inside: the stylised object, from this photo's own camera


def test_a_rerun_reuses_every_stage_and_a_new_style_setting_only_redoes_what_follows(route, capture, style_png):
    out, _ = route
    again = photos(capture, style_png, out, reconstruct_settings=RECON, style_settings=STYLE, preview_scale=1.0)
    assert again.reused == ["reconstruction", "stylised", "previews"]
    before = (out / "stylised" / "cloud.ply").read_bytes()
    with pytest.raises(OutputError, match=r"stylised/ holds a result made with other settings"):
        photos(capture, style_png, out, reconstruct_settings=RECON, style_settings={**STYLE, "seed": 5},
               preview_scale=1.0)
    assert (out / "stylised" / "cloud.ply").read_bytes() == before  # refused: nothing replaced
    other = photos(capture, style_png, out, reconstruct_settings=RECON, style_settings={**STYLE, "seed": 5},
                   preview_scale=1.0, force=True)
    assert other.reused == ["reconstruction"]
    assert (out / "stylised" / "cloud.ply").read_bytes() != before


def test_a_failed_stage_keeps_the_earlier_ones(capture, style_png, tmp_path, monkeypatch):
    out = tmp_path / "out"
    import sys

    st = sys.modules["pointstyle.stylize"]  # the module (the package's `stylize` is its function)

    def broken(*a, **k):
        raise RuntimeError("the stylisation broke")

    monkeypatch.setattr(st, "stylize", broken)
    with pytest.raises(RuntimeError, match="the stylisation broke"):
        photos(capture, style_png, out, reconstruct_settings=RECON, style_settings=STYLE)
    assert (out / "reconstruction" / "stage.json").is_file() and (out / "reconstruction" / "cloud.ply").is_file()
    assert not (out / "stylised" / "stage.json").exists() and not list((out / "stylised").glob("*.ply"))
    monkeypatch.undo()
    r = photos(capture, style_png, out, reconstruct_settings=RECON, style_settings=STYLE)
    assert r.reused == ["reconstruction"]


def test_bad_inputs_fail_before_any_work(capture, style_png, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(capture, bad)
    (bad / "mask" / "002.png").unlink()
    out = tmp_path / "never"
    with pytest.raises(InputError, match=r"mask: 7 masks for 8 photos"):
        photos(bad, style_png, out)
    assert not out.exists()
    with pytest.raises(InputFileNotFoundError, match="nope.png"):
        photos(capture, tmp_path / "nope.png", out)
    assert not out.exists()
    from pointstyle.errors import UnknownSettingError

    with pytest.raises(UnknownSettingError):
        photos(capture, style_png, out, style_settings={"stepz": 3})
    assert not out.exists()
