"""pointstyle.prepare: the common frame and the style laid out like the content."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from pointstyle import PointCloud
from pointstyle.errors import InputError
from pointstyle.grid import flat_cloud_to_image, image_to_cloud
from pointstyle.ops import geometry
from pointstyle.prepare import (find_outliers, image_pitch, normalise_cloud, prepare_image_style, prepare_style,
                                resample_flat, sampling_regularity)

#: the real COLMAP sparse cloud of issue 23 (not in a user's clone: its test is skipped there)
BK_POINTS = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "bk-scan105" / "points3D.txt"


def test_normalise_cloud_is_unit_diagonal_and_undone_by_centre_and_scale(sphere64):
    far = PointCloud(sphere64.xyz * 3.0 + 1e6, sphere64.normals, sphere64.rgb)
    c, centre, scale = normalise_cloud(far, torch.float32)
    lo, hi = c.xyz.double().min(0).values, c.xyz.double().max(0).values
    assert float((hi - lo).norm()) == pytest.approx(1.0, abs=1e-6) and float((hi + lo).abs().max()) < 1e-6
    assert c.xyz.dtype == torch.float32 and centre.dtype == torch.float64
    torch.testing.assert_close(c.xyz.double() * scale + centre, far.xyz, rtol=0, atol=1e-6 * float(scale))
    with pytest.raises(InputError, match="all coincide"):
        normalise_cloud(PointCloud.create(np.ones((4, 3)), np.tile([0.0, 0, 1], (4, 1))))


def _diagonal(xyz: torch.Tensor) -> float:
    return float((xyz.double().max(0).values - xyz.double().min(0).values).norm())


def test_a_few_strays_do_not_shrink_the_surface(scan_with_strays):
    cloud, strays = scan_with_strays
    surface = np.setdiff1d(np.arange(len(cloud)), strays)
    c, centre, scale = normalise_cloud(cloud, torch.float64)
    assert len(c) == len(cloud)  # every point, in order
    assert _diagonal(c.xyz[surface]) == pytest.approx(1.0, abs=1e-9)  # the whole box would make it about 0.01
    assert float(c.xyz[strays].norm(dim=1).min()) > 40  # the strays keep their place, far beyond unit extent
    torch.testing.assert_close(c.xyz * scale + centre, cloud.xyz.double(), rtol=0, atol=1e-9 * float(scale))
    alone, centre_s, scale_s = normalise_cloud(cloud.take(surface), torch.float64)
    assert torch.equal(centre, centre_s) and torch.equal(scale, scale_s)  # the frame of the surface alone
    assert torch.equal(alone.xyz, c.xyz[surface])


@pytest.mark.parametrize("name", ["sphere", "sphere64", "plane", "far"])
def test_a_cloud_without_strays_is_normalised_by_its_whole_box(request, name, sphere_factory):
    if name == "far":  # 5000 points, far from the origin
        s = sphere_factory(5000, dtype=torch.float64)
        cloud = PointCloud(s.xyz * 1e3 + 1e6, s.normals, s.rgb)
    else:
        cloud = request.getfixturevalue(name)
    for dtype in (torch.float32, torch.float64):
        c, centre, scale = normalise_cloud(cloud, dtype)
        x64 = cloud.xyz.double()
        box, c0, s0 = geometry.normalise(x64)  # the plain bounding box, as before strays were looked for
        assert torch.equal(centre, c0) and torch.equal(scale, s0) and torch.equal(c.xyz, box.to(dtype))
    assert find_outliers(cloud)[2] == 0


def test_find_outliers_counts_and_on_request_drops_exactly_the_strays(scan_with_strays):
    cloud, strays = scan_with_strays
    kept, core, n = find_outliers(cloud)
    assert kept is cloud and n == 5 and np.array_equal(np.flatnonzero(~core), strays)
    dropped, core2, n2 = find_outliers(cloud, remove=True)
    surface = np.setdiff1d(np.arange(len(cloud)), strays)
    assert n2 == 5 and core2.all() and len(dropped) == len(cloud) - 5
    assert torch.equal(dropped.xyz, cloud.xyz[surface]) and torch.equal(dropped.rgb, cloud.rgb[surface])
    # the same frame either way
    a, b = normalise_cloud(cloud, core=core), normalise_cloud(dropped, core=core2)
    assert torch.equal(a[1], b[1]) and torch.equal(a[2], b[2])


@pytest.mark.skipif(not BK_POINTS.is_file(), reason="the shared BK data (../shared/data) is not here")
def test_the_bk_sparse_cloud_is_framed_by_its_facade():
    """COLMAP's sparse cloud of the BK building (issue 23): a few points tens of units off the facade."""
    import pointstyle as ps

    bk = ps.load(BK_POINTS)
    x = bk.xyz.double().numpy()
    core = geometry.robust_core(bk.xyz)
    far = np.linalg.norm(x - np.median(x, 0), axis=1) > 10  # the facade is about 15 units across
    assert far.sum() > 50 and not core[far].any()
    assert core.mean() > 0.99
    c, _, _ = normalise_cloud(bk, torch.float64)
    assert _diagonal(c.xyz[torch.from_numpy(core)]) == pytest.approx(1.0)  # the whole box: 0.095
    assert _diagonal(c.xyz) > 5


def test_sampling_regularity_tells_a_grid_from_a_random_sample(plane):
    assert sampling_regularity(plane.xyz) == pytest.approx(1.0, abs=0.1)
    random = torch.rand(2000, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    random[:, 2] = 0
    assert 0.35 < sampling_regularity(random) < 0.65


def test_image_pitch_is_the_diagonal_rule():
    assert image_pitch(64, 96, 2.5) == pytest.approx(2.5 / np.hypot(95, 63))
    assert image_pitch(1, 1, 1.0) > 0  # a one-pixel image has no diagonal: no division by zero


def test_image_style_grid_rule():
    """One stencil step is one style pixel at style_scale, unless the points are sparser: then the
    image is box-reduced to the point spacing; a large grid is cropped to its centre."""
    img = (np.random.default_rng(0).random((64, 96, 3)) * 255).astype(np.uint8)
    flat = image_to_cloud(img)
    pitch = image_pitch(64, 96, 2.5)
    s, step = prepare_image_style(flat, pitch / 10, 2.5, 10 ** 6)  # dense points: the image as it is
    assert step == pytest.approx(pitch) and len(s) == 64 * 96
    assert np.abs(flat_cloud_to_image(s) * 255 - img).max() < 1e-3
    s, step = prepare_image_style(flat, 4 * pitch, 2.5, 10 ** 6)  # sparse points: reduced 4x by area
    assert step == pytest.approx(4 * pitch) and len(s) == 16 * 24
    reduced = flat_cloud_to_image(s)
    np.testing.assert_allclose(reduced[0, 0], img[:4, :4].reshape(-1, 3).mean(0) / 255, atol=1e-4)
    s, step = prepare_image_style(flat, pitch, 2.5, 1000)  # cropped to a centred window, pitch kept
    h, w = flat_cloud_to_image(s).shape[:2]
    assert h * w <= 1000 and w / h == pytest.approx(96 / 64, rel=0.1) and step == pytest.approx(pitch)


def test_a_style_is_laid_at_the_contents_spacing_and_scale():
    """Scaled to style_scale content diagonals, then resampled to about the content's spacing."""
    img = (np.random.default_rng(1).random((80, 80, 3)) * 255).astype(np.uint8)
    style = image_to_cloud(img)
    for spacing in (0.02, 0.05):
        s = prepare_style(style, spacing, 2.5, 10 ** 6, seed=0, regularity=0.5)
        x = s.xyz.numpy()
        assert float(np.linalg.norm(x.max(0) - x.min(0))) == pytest.approx(2.5, rel=0.05)
        assert geometry.point_spacing(x) == pytest.approx(spacing, rel=0.25)
    cropped = prepare_style(style, 0.02, 2.5, 500, seed=0)
    assert len(cropped) == 500  # the patch nearest the centre


def test_resample_flat_on_a_grid_or_at_random():
    img = np.zeros((20, 20, 3))
    img[:, 10:] = 1.0  # half black, half white
    flat = image_to_cloud(img).to(torch.float64)
    pitch = 0.5 / 20
    grid = resample_flat(flat, pitch, regular=True)
    rnd = resample_flat(flat, pitch, regular=False, seed=0)
    area = float(np.prod(np.ptp(flat.xyz[:, :2].numpy(), axis=0)))
    assert len(rnd) == round(area / pitch ** 2) and abs(len(grid) - len(rnd)) < 0.15 * len(rnd)
    assert sampling_regularity(grid.xyz) > 0.9 > 0.7 > sampling_regularity(rnd.xyz)
    right = grid.xyz[:, 0] > 0.6
    assert float(grid.rgb[right].min()) == 1.0  # colours interpolated, not invented
