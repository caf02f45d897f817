"""render: shapes and dtypes, colours that reach the pixels, the flat top view, contact sheets."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch
from PIL import Image

from pointstyle import PointCloud, render, sheet
from pointstyle.io import image_to_cloud
from pointstyle.grid import is_flat
from pointstyle.render import DEFAULT_VIEWS, render_views, save_png
from pointstyle.errors import OutputExistsError


def _solid(cloud: PointCloud, rgb) -> PointCloud:
    return cloud.with_rgb(torch.tensor(rgb, dtype=cloud.xyz.dtype).expand(len(cloud), 3).contiguous())


def _foreground(img: np.ndarray, background=(255, 255, 255)) -> np.ndarray:
    return np.any(img != np.asarray(background, dtype=np.uint8), axis=-1)


@pytest.mark.parametrize("size", [16, 64, 101])
def test_output_shape_and_dtype(sphere, size):
    img = render(sphere, size=size)
    assert img.shape == (size, size, 3) and img.dtype == np.uint8


def test_float64_cloud_renders(sphere64):
    img = render(sphere64, size=48)
    assert img.shape == (48, 48, 3) and _foreground(img).mean() > 0.2


def test_red_cloud_renders_red_pixels(sphere):
    img = render(_solid(sphere, (1.0, 0.0, 0.0)), size=96, shading=0.25)
    fg = _foreground(img)
    assert fg.mean() > 0.3, "the sphere should cover a good part of the image"
    px = img[fg].astype(int)
    assert np.all(px[:, 1] == 0) and np.all(px[:, 2] == 0)
    assert px[:, 0].min() >= int(0.75 * 255) - 1  # head-light shading darkens by at most `shading`
    # a surface renders closed: no background holes in the middle of the disc
    c = img.shape[0] // 2
    assert fg[c - 10:c + 10, c - 10:c + 10].all()
    # the corners are background
    for y, x in [(0, 0), (0, -1), (-1, 0), (-1, -1)]:
        assert tuple(img[y, x]) == (255, 255, 255)


def test_flat_shading_and_background(sphere):
    img = render(_solid(sphere, (0.2, 0.4, 0.6)), size=64, shading=0.0, background=(0.0, 0.0, 0.0))
    fg = _foreground(img, (0, 0, 0))
    assert fg.mean() > 0.3
    np.testing.assert_array_equal(np.unique(img[fg], axis=0), [[51, 102, 153]])
    assert tuple(img[0, 0]) == (0, 0, 0)


def test_nearest_surface_wins(sphere):
    """Top half red, bottom half blue, seen from above: only red is visible."""
    z = sphere.xyz[:, 2:3]
    rgb = torch.where(z > 0, torch.tensor([1.0, 0, 0]), torch.tensor([0, 0, 1.0]))
    img = render(sphere.with_rgb(rgb), (0.0, 90.0), size=64, shading=0.0)
    fg = _foreground(img)
    px = img[fg]
    assert (px[:, 0] == 255).mean() > 0.97
    from_below = render(sphere.with_rgb(rgb), (0.0, -90.0), size=64, shading=0.0)
    assert (from_below[_foreground(from_below)][:, 2] == 255).mean() > 0.97


def _quadrant_image(n: int = 16) -> np.ndarray:
    img = np.zeros((n, n, 3), dtype=np.uint8)
    h = n // 2
    img[:h, :h] = (255, 0, 0)  # top-left red
    img[:h, h:] = (0, 255, 0)  # top-right green
    img[h:, :h] = (0, 0, 255)  # bottom-left blue
    img[h:, h:] = (255, 255, 0)  # bottom-right yellow
    return img


@pytest.mark.parametrize("view", [DEFAULT_VIEWS[0], DEFAULT_VIEWS[1], (90.0, -30.0)])
def test_flat_cloud_is_seen_from_above(view):
    cloud = image_to_cloud(_quadrant_image())
    assert is_flat(cloud)
    img = render(cloud, view, size=64, shading=0.0)
    assert np.array_equal(img, render(cloud, (0.0, 90.0), size=64, shading=0.0)), "any view is the top view"
    q = 64 // 4
    # upright and not mirrored: the image appears as it is
    assert tuple(img[q, q]) == (255, 0, 0)
    assert tuple(img[q, 3 * q]) == (0, 255, 0)
    assert tuple(img[3 * q, q]) == (0, 0, 255)
    assert tuple(img[3 * q, 3 * q]) == (255, 255, 0)
    assert _foreground(img).mean() > 0.8


def test_is_flat():
    assert is_flat(image_to_cloud(_quadrant_image()))
    yy, xx = np.mgrid[0:5, 0:5]
    tilted = np.stack([xx, yy, xx * 0.5], -1).reshape(-1, 3).astype(np.float64)
    assert not is_flat(PointCloud.create(tilted, np.tile([0, 0, 1.0], (25, 1))))


def test_render_views(sphere):
    views = render_views(sphere, size=32)
    assert len(views) == len(DEFAULT_VIEWS)
    assert all(v.shape == (32, 32, 3) for v in views)
    assert not np.array_equal(views[0], views[1])  # opposite sides of a randomly coloured sphere


def test_tiny_clouds_render():
    one = PointCloud.create(np.zeros((1, 3)), np.array([[0.0, 0, 1]]), np.array([[1.0, 0, 0]]))
    img = render(one, size=16)
    assert img.shape == (16, 16, 3) and _foreground(img).any()
    two = PointCloud.create(np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.array([[0.0, 0, 1]] * 2))
    assert render(two, size=16).shape == (16, 16, 3)


@pytest.mark.parametrize("ncols, views, caption", [(3, DEFAULT_VIEWS, "hello"), (1, ((0.0, 0.0),), None),
                                                   (2, DEFAULT_VIEWS, None)])
def test_sheet_size(sphere, plane, ncols, views, caption):
    clouds = [("a", sphere), ("b", plane), ("c", sphere)][:ncols]
    img = sheet(clouds, views=views, size=40, caption=caption)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[1] == 40 * ncols
    assert img.shape[0] == 22 + 40 * len(views) + (22 if caption else 0)
    # each tile is the render of its cloud
    tile = img[22:62, 0:40]
    np.testing.assert_array_equal(tile, render(clouds[0][1], views[0], size=40))


def test_save_png_atomic(tmp_path, sphere):
    img = render(sphere, size=24)
    p = save_png(img, tmp_path / "r.png")
    np.testing.assert_array_equal(np.asarray(Image.open(p)), img)
    before = p.read_bytes()
    with pytest.raises(OutputExistsError, match="r.png"):
        save_png(np.zeros_like(img), p, force=False)
    assert p.read_bytes() == before
    assert os.listdir(tmp_path) == ["r.png"]


def test_a_dense_random_cloud_renders_without_holes():
    """Random points several to a pixel (the 1M-point results): no background pixel inside the disc
    (a splat of one pixel left about e^-density of them empty, white specks on the sheets)."""
    g = torch.Generator().manual_seed(0)
    xyz = torch.randn(60_000, 3, generator=g, dtype=torch.float64)
    xyz = xyz / xyz.norm(dim=1, keepdim=True)
    dense = PointCloud(xyz, xyz.clone(), torch.tensor([0.2, 0.4, 0.6], dtype=xyz.dtype).expand(60_000, 3))
    img = render(dense, (0.0, 90.0), size=96, shading=0.0, background=(0.0, 0.0, 0.0))
    yy, xx = np.mgrid[:96, :96]
    inside = (xx - 47.5) ** 2 + (yy - 47.5) ** 2 < (0.9 * 48 / 1.05) ** 2
    assert not (~_foreground(img, (0, 0, 0)))[inside].any()
