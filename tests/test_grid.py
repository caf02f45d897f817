"""pointstyle.grid: images and the flat grid clouds they become, both ways."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pointstyle import PointCloud
from pointstyle.errors import InputError, InputTypeError
from pointstyle.grid import fill_empty, flat_cloud_to_image, image_to_cloud, is_flat


def test_flat_cloud_round_trip():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(7, 11, 3), dtype=np.uint8)
    back = flat_cloud_to_image(image_to_cloud(img))
    assert back.shape == (7, 11, 3)
    np.testing.assert_array_equal(np.round(back * 255).astype(np.uint8), img)
    # any point order
    cloud = image_to_cloud(img)
    perm = torch.from_numpy(rng.permutation(len(cloud)))
    shuffled = PointCloud(cloud.xyz[perm], cloud.normals[perm], cloud.rgb[perm])
    np.testing.assert_array_equal(np.round(flat_cloud_to_image(shuffled) * 255).astype(np.uint8), img)


def test_flat_cloud_rejects_non_grid(sphere, plane):
    with pytest.raises(InputError, match="not a flat image grid"):
        flat_cloud_to_image(sphere)
    with pytest.raises(InputError, match="not a flat image grid"):
        flat_cloud_to_image(plane.subsample(500, seed=0))


def test_is_flat_knows_an_image_from_a_surface(sphere, plane):
    assert is_flat(image_to_cloud(np.zeros((4, 5, 3), np.uint8))) and is_flat(plane)
    assert not is_flat(sphere)
    tilted = PointCloud(plane.xyz, -plane.normals, plane.rgb)  # a grid facing -z is not an image
    assert not is_flat(tilted)


def test_flat_cloud_to_image_wants_a_cloud():
    with pytest.raises(InputTypeError, match="cloud must be a PointCloud, got ndarray"):
        flat_cloud_to_image(np.zeros((4, 3)))


def test_fill_empty_takes_the_nearest_filled_pixel():
    img = np.zeros((3, 4, 3))
    img[0, 0] = (1.0, 0.0, 0.0)
    img[2, 3] = (0.0, 0.0, 1.0)
    mask = np.zeros((3, 4), bool)
    mask[0, 0] = mask[2, 3] = True
    out = fill_empty(img, mask)
    np.testing.assert_array_equal(out[0, 1], (1.0, 0.0, 0.0)) and np.testing.assert_array_equal(out[2, 2], (0, 0, 1))
    np.testing.assert_array_equal(out[mask], img[mask])  # the filled pixels are kept
    assert fill_empty(img, np.ones((3, 4), bool)) is not img  # a full mask: a copy
    with pytest.raises(InputError, match="mask is all False"):
        fill_empty(img, np.zeros((3, 4), bool))
    with pytest.raises(InputError, match=r"mask must have shape \(3, 4\)"):
        fill_empty(img, np.ones((4, 3), bool))

