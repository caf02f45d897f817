"""pointstyle.data: the named pairs, the demo data and the brick wall made from code."""

from __future__ import annotations

import numpy as np
import pytest

from pointstyle.data.pairs import PAIR_NAMES, load_pair, pairs
from pointstyle.errors import ConfigError


def test_pairs_are_smooth_contents_and_textured_styles():
    got = pairs(["blob-stripes", "torus-ihc"], points=500)
    assert [g[0] for g in got] == ["blob-stripes", "torus-ihc"]
    for _, content, style in got:
        assert len(content) == 500 and len(style) > 10_000
    (_, _, cells), = pairs(["torus-cells"], points=500)  # a coloured cloud as the style, not an image
    from pointstyle.grid import is_flat

    assert not is_flat(cells) and len(cells) == 20000 and float(cells.rgb.std(0).sum()) > 0.3
    with pytest.raises(ConfigError, match="unknown pair"):
        pairs(["nope"])


def test_load_pair_reads_a_named_pair_or_two_files(tmp_path):
    from pointstyle import save
    from pointstyle.grid import flat_cloud_to_image

    content, style = load_pair({"name": "blob-stripes"}, 300, seed=0)
    assert len(content) == 300 and flat_cloud_to_image(style).shape == (256, 256, 3)
    save(content, tmp_path / "c.ply")
    again, _ = load_pair({"content": str(tmp_path / "c.ply"), "style": str(tmp_path / "c.ply")}, 300, seed=0)
    np.testing.assert_allclose(again.xyz.numpy(), content.xyz.numpy(), atol=1e-6)
    assert PAIR_NAMES[0] == "blob-stripes" and len(set(PAIR_NAMES)) == len(PAIR_NAMES)


def test_bricks_image_has_courses_and_mortar():
    from pointstyle.data.make_demo import bricks_image

    img = bricks_image(256, brick=(48, 20), mortar=3).astype(float) / 255
    mortar = np.array([0.84, 0.8, 0.72])
    assert np.allclose(img[0, :], mortar, atol=0.01)  # a bed joint on the first rows
    assert np.allclose(img[10, 0:3], mortar, atol=0.01)  # a head joint at the first course's start
    assert np.allclose(img[30, 24:27], mortar, atol=0.01)  # the next course is offset by half a brick
    brick = img[10, 10]
    assert brick[0] > 0.4 and brick[0] > 2 * brick[2]  # red-brown
