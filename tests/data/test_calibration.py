"""The structure measure's known answers, and the calibration corpus it is checked on (small clouds)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pointstyle import PointCloud
from pointstyle.ops import geometry
from pointstyle.io import image_to_cloud
from pointstyle.data import calibration as cal
from pointstyle.metrics import evaluate, structure_distance
from pointstyle.metrics.structure import patch_distance, patch_sets, surface_patches
from pointstyle.prepare import prepare_style, sampling_regularity
from pointstyle.errors import InputError, InputTypeError

POINTS = 4000


@pytest.fixture(scope="module")
def torus_stripes():
    """A 4k-point torus, the stripes laid out as evaluate_result lays them, and the corpus."""
    shape = cal.torus(POINTS)
    style = cal.stripes_image(size=192, period=16)
    corpus = cal.corpus(shape, style)
    h = geometry.point_spacing(shape.cloud.xyz)
    laid = prepare_style(image_to_cloud(style.image), h, 2.5, 120000, 0, sampling_regularity(shape.cloud.xyz))
    return corpus, laid, h


def _flat_stripes(n: int = 60, period: int = 8, rotate: bool = False, seed: int = 0) -> PointCloud:
    rng = np.random.default_rng(seed)
    xy = rng.random((n * n, 2))
    along = xy[:, 1] if rotate else xy[:, 0]
    on = np.floor(along * n / (period / 2)) % 2 == 0
    rgb = np.where(on[:, None], [0.95, 0.55, 0.15], [0.1, 0.15, 0.4])
    return PointCloud.create(np.c_[xy, np.zeros(n * n)], np.tile([0.0, 0.0, 1.0], (n * n, 1)), rgb,
                             dtype=torch.float64)


def test_identical_clouds_score_zero_and_the_measure_is_deterministic(torus_stripes):
    corpus, laid, h = torus_stripes
    ideal = corpus["ideal"]
    kw = dict(result_unit=h, style_unit=h, anchors=500)
    assert structure_distance(ideal, ideal, **kw) == 0.0
    assert structure_distance(laid, laid, **kw) == 0.0
    a = structure_distance(ideal, laid, seed=3, **kw)
    assert a == structure_distance(ideal, laid, seed=3, **kw) > 0


def test_shuffled_blotchy_and_recoloured_results_score_worse_than_the_ideal(torus_stripes):
    corpus, laid, h = torus_stripes
    score = {k: structure_distance(corpus[k], laid, result_unit=h, style_unit=h, anchors=500)
             for k in ("ideal", "noise", "blotchy", "blotchy-coarse", "palette-only")}
    assert score["ideal"] < min(score["noise"], score["blotchy"], score["blotchy-coarse"], score["palette-only"]), \
        score


def test_rotating_the_pattern_in_the_plane_changes_little_noise_changes_much():
    a, b = _flat_stripes(), _flat_stripes(rotate=True, seed=1)
    shuffled = b.with_rgb(b.rgb[torch.randperm(len(b), generator=torch.Generator().manual_seed(0))])
    rotated = structure_distance(b, a, scales=(1.0, 2.0), anchors=400)
    same = structure_distance(_flat_stripes(seed=2), a, scales=(1.0, 2.0), anchors=400)
    noise = structure_distance(shuffled, a, scales=(1.0, 2.0), anchors=400)
    assert rotated < 0.5 * noise and same < 0.5 * noise
    assert rotated == pytest.approx(same, abs=0.25 * noise)


def test_patches_are_canonically_oriented_and_dropped_off_the_border():
    cloud = _flat_stripes()
    x, n, c = (t.numpy() for t in (cloud.xyz, cloud.normals, cloud.rgb))
    from pointstyle.metrics.colour import lab

    p = surface_patches(x, n, lab(c), cell=2 / 60, grid=6, anchors=300, seed=0)
    assert p.shape[1:] == (6, 6, 3) and 0 < len(p) < 300  # anchors near the square's edge are left out
    # stripes vary along x in the canonical frame: L changes along axis 2 (x), hardly along axis 1 (y)
    var_x = np.abs(np.diff(p[..., 0], axis=2)).mean()
    var_y = np.abs(np.diff(p[..., 0], axis=1)).mean()
    assert var_x > 3 * var_y


def test_patch_sets_and_patch_distance_agree_with_structure_distance(torus_stripes):
    corpus, laid, h = torus_stripes
    pa = patch_sets(corpus["ideal"], unit=h, anchors=300)
    pb = patch_sets(laid, unit=h, anchors=300)
    assert len(pa) == 3 and all(p.shape[1:] == (6, 6, 3) for p in pa)
    assert np.mean(patch_distance(pa, pb)) == pytest.approx(
        structure_distance(corpus["ideal"], laid, result_unit=h, style_unit=h, anchors=300))
    with pytest.raises(InputError):
        patch_distance(pa, pb[:2])
    with pytest.raises(InputTypeError):
        structure_distance(corpus["ideal"].rgb, laid)


def test_corpus_blotchy_and_noise_keep_the_ideals_colours(torus_stripes):
    corpus, _, _ = torus_stripes
    assert list(corpus) == ["content", *cal.RESULT_KINDS]
    ideal = np.sort(corpus["ideal"].rgb.numpy(), axis=0)
    for kind in ("blotchy", "blotchy-coarse", "noise"):
        np.testing.assert_array_equal(np.sort(corpus[kind].rgb.numpy(), axis=0), ideal)
        assert not np.array_equal(corpus[kind].rgb.numpy(), corpus["ideal"].rgb.numpy())
    for kind in cal.RESULT_KINDS:
        assert torch.equal(corpus[kind].xyz, corpus["content"].xyz)


def test_the_ideal_is_the_style_at_stylizes_scale():
    """On the cylinder the stripes' period on the surface is the image's period at style_scale."""
    shape = cal.cylinder(3000)
    style = cal.stripes_image(size=192, period=16)
    rgb = cal.lay(shape, style, spacing=1e-9)  # no box filter: pure two colours
    pitch = 2.5 / np.hypot(191, 191)
    # a run of one colour along the circumference (arc length a) lasts half a period, up to the rounding
    # of the period to fit the circumference a whole number of times
    period = 16 * pitch
    turns = shape.period_a / period
    fitted = shape.period_a / round(turns)
    assert abs(fitted / period - 1) < 0.05
    phase = (shape.a / fitted) % 1.0
    orange = rgb[:, 0] > 0.5
    assert orange[phase < 0.45].all() and not orange[(phase > 0.55) & (phase < 0.95)].any()


def test_evaluate_has_the_structure_keys(torus_stripes):
    corpus, laid, h = torus_stripes
    m = evaluate(corpus["content"], laid, corpus["ideal"], result_unit=h, style_unit=h, anchors=300)
    for key in ("structure", "structure_content", "structure_ratio", "structure_scales"):
        assert key in m
    assert m["structure_ratio"] == pytest.approx(m["structure"] / m["structure_content"])
    assert m["structure"] == pytest.approx(np.mean(m["structure_scales"]))
    assert m["structure"] == pytest.approx(structure_distance(corpus["ideal"], laid, result_unit=h, style_unit=h,
                                                              anchors=300))
    assert m["structure_ratio"] < 1


def test_the_tiling_has_three_flat_colours_and_thin_grout_and_repeats():
    style = cal.tiling_image()
    img = style.image.astype(int)
    colours, counts = np.unique(img.reshape(-1, 3), axis=0, return_counts=True)
    assert len(colours) == 4  # three tiles and the grout, nothing else
    grout = np.all(img == np.round(np.array([0.12, 0.11, 0.10]) * 255).astype(int), axis=-1)
    # thin lines: a regular hexagon's border at 3 px wide over a 28 px pitch is about 20 % of the area
    assert 0.12 < grout.mean() < 0.28
    rx, ry = style.repeat
    assert np.array_equal(img[:, :rx], img[:, rx:2 * rx]) and np.array_equal(img[:ry], img[ry:2 * ry])
    # no two neighbouring tiles alike: across every grout line the tile colours on either side differ
    tile = ~grout
    left, right = img[:, :-4], img[:, 4:]
    both = tile[:, :-4] & tile[:, 4:] & grout[:, 2:-2]
    assert both.sum() > 100 and np.all(np.any(left[both] != right[both], axis=-1))


def test_specks_count_isolated_off_palette_points_not_noise_of_the_styles_colours(torus_stripes):
    from pointstyle.metrics import specks

    corpus_, laid, _ = torus_stripes
    xyz, ideal = corpus_["ideal"].xyz.numpy(), corpus_["ideal"].rgb.numpy()
    style = laid.xyz.numpy(), laid.rgb.numpy()  # the style as laid out on the content
    assert specks(xyz, ideal, *style)["off_palette"] < 0.01  # its edges' blends are the style's too
    assert specks(xyz, corpus_["noise"].rgb.numpy(), *style)["specks"] < 0.01  # shuffled, but on the palette
    dotted = ideal.copy()
    rng = np.random.default_rng(0)
    at = rng.choice(len(xyz), size=len(xyz) // 20, replace=False)
    dotted[at] = (1.0, 0.0, 1.0)  # magenta dots, 5 % of the points
    got = specks(xyz, dotted, *style)
    from scipy.spatial import cKDTree

    is_dot = np.zeros(len(xyz), dtype=bool)
    is_dot[at] = True
    nbr = cKDTree(xyz).query(xyz[at], k=9)[1][:, 1:]
    alone = (~is_dot[nbr]).all(1).sum() / len(xyz)  # a dot beside another dot is a blot, not a speck
    assert got["specks"] == pytest.approx(alone, abs=0.002) and alone > 0.025
    assert got["off_palette"] == pytest.approx(0.05, abs=0.005)
    grey = np.full_like(ideal, 0.5)  # a flat mixture: off the palette everywhere, but no specks
    got = specks(xyz, grey, *style)
    assert got["off_palette"] == 1.0 and got["specks"] == 0.0
    with pytest.raises(InputError, match="threshold"):
        specks(xyz, ideal, *style, threshold=0)
