"""Coarse to fine on a detail-sized sample (pointstyle.pyramid), the carry over the surface
(geometry.surface_interpolate), and the run options that go with them (device, threads)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import pointstyle as ps
from pointsets import sphere_points
from pointstyle import pyramid
from pointstyle.ops import geometry
from pointstyle.data.pairs import smooth_colours
from pointstyle.errors import ConfigError


def _stripes(size: int = 48, period: int = 8) -> np.ndarray:
    xx = np.arange(size)[None, :].repeat(size, 0)
    on = (xx % period) < period // 2
    return np.where(on[..., None], [240, 140, 40], [25, 40, 100]).astype(np.uint8)


# ---------------------------------------------------------------- the carry over the surface
def test_surface_interpolate_does_not_cross_a_thin_sheet():
    """Two sides of a sheet, nearer each other than their own points: each keeps its own colour,
    where a plain 3-D nearest-neighbour mean mixes them."""
    g = np.stack(np.meshgrid(np.linspace(0, 1, 30), np.linspace(0, 1, 30)), -1).reshape(-1, 2)
    top = np.c_[g, np.full(len(g), 0.01)]
    bottom = np.c_[g, np.zeros(len(g))]
    src = np.r_[top, bottom]
    nrm = np.r_[np.tile([0, 0, 1.0], (len(g), 1)), np.tile([0, 0, -1.0], (len(g), 1))]
    val = np.r_[np.tile([1.0, 0, 0], (len(g), 1)), np.tile([0, 0, 1.0], (len(g), 1))]
    rng = np.random.default_rng(0)
    q = rng.random((200, 2)) * 0.9 + 0.05
    dst = np.r_[np.c_[q, np.full(200, 0.01)], np.c_[q, np.zeros(200)]]
    dn = np.r_[np.tile([0, 0, 1.0], (200, 1)), np.tile([0, 0, -1.0], (200, 1))]
    out = geometry.surface_interpolate(src, nrm, val, dst, dn, k=8)
    np.testing.assert_allclose(out[:200], np.tile([1.0, 0, 0], (200, 1)), atol=1e-12)
    np.testing.assert_allclose(out[200:], np.tile([0, 0, 1.0], (200, 1)), atol=1e-12)
    plain = geometry.surface_interpolate(src, np.ones_like(nrm), val, dst, np.ones_like(dn), k=8)
    assert np.abs(plain[:200, 2]).mean() > 0.2  # without the normals the sides bleed


def test_surface_interpolate_is_exact_at_the_sources_and_between_them_linear_enough():
    x = sphere_points(2000, seed=1)
    val = x[:, :1] * 0.5 + 0.5  # a smooth ramp
    out = geometry.surface_interpolate(x, x, val, x, x)
    assert np.array_equal(out, val)
    q = sphere_points(500, seed=2)
    err = np.abs(geometry.surface_interpolate(x, x, val, q, q) - (q[:, :1] * 0.5 + 0.5))
    step = 0.5 * geometry.point_spacing(x)  # the ramp's change over one point spacing
    assert err.mean() < 0.2 * step and err.max() < step


# ---------------------------------------------------------------- planning
def test_the_working_sample_is_sized_by_the_style_detail():
    x = sphere_points(40_000, seed=0) * 0.3
    h = geometry.point_spacing(x)
    d = 3.0 * h  # the style's pixel is three point spacings: about 1/9 of the points carry its detail
    stages, working, s = pyramid.plan_stages(x, h, d, steps=100, pyramid=(16, 4, 1), pyramid_steps=(0.6, 0.3, 0.1),
                                             min_points=100)
    assert s == d
    expect = pyramid._MARGIN * len(x) / 9
    assert abs(len(working) - expect) < 0.06 * expect
    assert [len(st.index) for st in stages[:-1]] == pytest.approx([expect / 16, expect / 4], rel=0.08)
    assert stages[-1].index is working and np.all(np.diff(working) > 0)
    assert [st.steps for st in stages] == [60, 30, 10]
    assert [st.spacing for st in stages] == pytest.approx([4 * d, 2 * d, d])
    assert geometry.point_spacing(x[working]) == pytest.approx(d, rel=0.15)  # about one point per pixel
    # on a sample, one point is one pixel: the colour field's level 1 is one point spacing
    assert all(st.sample and st.field_spacing == st.spacing / 2 for st in stages)


def test_plan_keeps_every_point_when_the_content_is_not_denser_and_merges_small_stages():
    x = sphere_points(3000, seed=0)
    h = geometry.point_spacing(x)
    stages, working, s = pyramid.plan_stages(x, h, 1.1 * h, steps=150)  # within DENSER: every point
    assert len(working) == 3000 and s == h
    assert not stages[0].sample and stages[0].field_spacing == h  # every point: the levels as given
    # 3000 / 4 and / 16 are under MIN_STAGE_POINTS: one stage, all the steps
    assert len(stages) == 1 and stages[0].steps == 150
    x = sphere_points(5000, seed=0)
    h = geometry.point_spacing(x)
    stages, _, _ = pyramid.plan_stages(x, h, None, steps=150, min_points=1000)  # 1/16 dropped: its steps go
    assert [len(st.index) for st in stages] == [pytest.approx(1250, rel=0.06), 5000]  # to the finest stage
    assert [st.steps for st in stages] == [45, 105]
    stages, _, _ = pyramid.plan_stages(x, h, None, steps=5, min_points=10)  # too few steps to share
    assert len(stages) == 1 and stages[0].steps == 5


@pytest.mark.parametrize("bad, field", [({"pyramid": (4, 16, 1)}, "pyramid"), ({"pyramid": (4, 2)}, "pyramid"),
                                        ({"pyramid_steps": (1.0, 1.0)}, "pyramid_steps"),
                                        ({"pyramid_steps": (1.0, -1.0, 1.0)}, "pyramid_steps"),
                                        ({"detail_sample": "yes"}, "detail_sample"), ({"threads": 0}, "threads"),
                                        ({"device": "tpu"}, "device")])
def test_bad_pyramid_and_run_settings_name_their_field(bad, field):
    with pytest.raises(ConfigError, match=field):
        ps.StyleConfig(**bad)


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_a_cuda_device_without_cuda_is_a_clear_error_and_auto_is_the_cpu():
    with pytest.raises(ConfigError, match="device='cuda'"):
        ps.StyleConfig(device="cuda")
    assert ps.StyleConfig().resolved_device() == torch.device("cpu")


# ---------------------------------------------------------------- a whole run
@pytest.fixture(scope="module")
def dense():
    return smooth_colours(ps.PointCloud.create(sphere_points(12_000, seed=0)))


def test_a_dense_content_is_optimised_on_a_detail_sample_and_every_point_comes_back(dense):
    r = ps.stylize(dense, _stripes(), steps=12, progress=False, tol=0.0)
    info = r.info
    assert info["working_points"] < len(dense) / 4  # a 48-pixel style's detail needs far fewer points
    assert len(r.cloud) == len(dense) and torch.equal(r.cloud.xyz, dense.xyz.to(r.cloud.xyz.dtype))
    assert r.history[-1] < 0.5 * r.history[0]
    # the colours moved everywhere, and the points that were not optimised carry their neighbours' colours
    moved = (r.cloud.rgb.double() - dense.rgb.double()).abs().sum(1)
    assert float(moved.median()) > 0.1
    from pointstyle.metrics import neighbour_difference

    x, rgb = r.cloud.xyz.double().numpy(), r.cloud.rgb.double().numpy()
    sparse = np.random.default_rng(0).permutation(len(x))[: info["working_points"]]
    # carried smoothly: neighbours on the dense cloud differ less than on a sample as sparse as the
    # working one (points left with their own colours, or speckle, would differ more)
    assert np.median(neighbour_difference(x, rgb)) < 0.7 * np.median(neighbour_difference(x[sparse], rgb[sparse]))
    off = ps.stylize(dense, _stripes(), steps=2, progress=False, detail_sample=False)
    assert off.info["working_points"] == len(dense)


def test_coarse_stages_run_first_and_hand_their_colours_on(dense, monkeypatch):
    monkeypatch.setattr(pyramid, "MIN_STAGE_POINTS", 100)
    r = ps.stylize(dense, _stripes(96, 8), steps=20, progress=False, tol=0.0, style_scale=5.0,
                   pyramid=(4, 1), pyramid_steps=(0.75, 0.25))
    st = r.info["stages"]
    assert len(st) == 2 and st[0]["points"] < st[1]["points"] == r.info["working_points"]
    assert [s["steps"] for s in st] == [15, 5] and len(r.history) == 21
    assert st[0]["kernel_step"] == pytest.approx(2 * st[1]["kernel_step"], rel=0.05)
    # the fine stage starts where the coarse one ended: far below the first loss
    fine_start = r.history[st[0]["steps_run"]]
    assert fine_start < 0.6 * r.history[0]


def test_threads_are_set_for_the_run_and_restored(dense, monkeypatch):
    from pointsets import record_run_threads

    seen = record_run_threads(monkeypatch)
    before = torch.get_num_threads()
    small = dense.subsample(800, seed=0)
    r = ps.stylize(small, _stripes(), steps=1, progress=False, threads=1)
    assert seen == [1] and torch.get_num_threads() == before and r.info["threads"] == 1


def test_cli_run_options(tmp_path, capsys):
    from pointstyle.apps.cli import main

    content = tmp_path / "c.ply"
    ps.save(smooth_colours(ps.PointCloud.create(sphere_points(600, seed=0))), content)
    style = tmp_path / "s.png"
    from PIL import Image

    Image.fromarray(_stripes()).save(style)
    out = tmp_path / "out.ply"
    assert main(["transfer", str(content), str(style), "-o", str(out), "--steps", "2", "--quiet", "--threads", "1",
                 "--device", "cpu", "--all-points", "--pyramid", "4,1", "--pyramid-steps", "1,1"]) == 0
    assert out.exists()
    bad = tmp_path / "bad.ply"
    assert main(["transfer", str(content), str(style), "-o", str(bad), "--pyramid", "4,x,1"]) == 2
    assert "--pyramid" in capsys.readouterr().err and not bad.exists()


def test_subsample_of_a_large_cloud_grids_a_random_thinning(monkeypatch):
    """Above THIN_POINTS, subsample_to grids a seeded random thinning: the count is still the target's (5 %)
    and the picks still cover the surface evenly (every point near one)."""
    x = sphere_points(120_000, seed=4)
    monkeypatch.setattr(pyramid, "THIN_POINTS", 30_000)
    sel = pyramid.subsample_to(x, 2_000)
    assert abs(len(sel) - 2_000) <= 100 and np.array_equal(np.unique(sel), sel)
    d, _ = geometry.knn(x, x[sel], 1)
    assert d.max() < 3.0 * geometry.point_spacing(x[sel])
    assert np.array_equal(pyramid.subsample_to(x, 2_000), sel)  # seeded
