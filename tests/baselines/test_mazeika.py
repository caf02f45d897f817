"""Mazeika & Whitehead baseline: every loss runs, what moves and what stays, determinism, formulas, errors."""

from __future__ import annotations

import pytest
import torch

from pointstyle import PointCloud
from pointstyle.baselines import mazeika_transfer
from pointstyle.baselines.mazeika import LOSSES, layer_features, mazeika_style_loss
from pointstyle.errors import ConfigError, InputTypeError
from pointstyle.losses import chamfer_distance, content_loss, gram_loss, hausdorff_distance

torch.set_num_threads(1)


def _reference():
    """``tests/losses/reference.py`` (brute-force losses), loaded by path as tests/losses/conftest.py does."""
    import importlib.util
    import pathlib
    import sys

    name = "_pointstyle_tests_losses_reference"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, pathlib.Path(__file__).parents[1] / "losses" / "reference.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]

N = 300


@pytest.fixture(scope="module")
def clouds(sphere_factory) -> tuple[PointCloud, PointCloud]:
    import trimesh

    content = sphere_factory(N, seed=0)
    style = PointCloud.from_trimesh(trimesh.creation.box((1.0, 2.0, 0.5)), 280, seed=3)
    g = torch.Generator().manual_seed(5)
    style = style.with_rgb(torch.rand(len(style), 3, generator=g))
    return content, style


@pytest.mark.parametrize("loss", LOSSES)
def test_each_loss_lowers_the_style_term_by_moving_the_points(clouds, loss):
    content, style = clouds
    r = mazeika_transfer(content, style, loss=loss, steps=3)
    assert len(r.cloud) == N and r.stop_reason == "steps" and len(r.history) == 4
    assert r.history[-1] < r.history[0]  # the optimiser made progress on the weighted sum
    moved = (r.cloud.xyz - content.xyz).norm(dim=1)
    assert float(moved.max()) > 0 and torch.equal(r.cloud.rgb, content.rgb)  # positions move, colours stay
    # the style term it reports is the loss's formula at the result (the content term is 0 at the start)
    assert r.losses["style"] == pytest.approx(r.info["raw_losses"]["style"] * r.config.style_weight)
    assert set(r.losses) == {"content", "style"}
    assert r.info["network_init"] == "random" and r.info["loss"] == loss
    assert r.seconds >= 0 and r.setup_seconds >= 0
    assert r.info["network"] == "pointnet-mw"
    assert r.summary()["config"]["loss"] == loss and r.summary()["method"] == "mazeika"


def test_global_layer_and_lbfgs(clouds):
    content, style = clouds
    r = mazeika_transfer(content, style, layer="global", loss="squared", steps=2, optimizer="lbfgs")
    assert r.info["layer_shape"] == [1, 1024] and r.config.lr == 1.0 and r.config.optimizer == "lbfgs"
    assert r.history[-1] < r.history[0] and float((r.cloud.xyz - content.xyz).abs().max()) > 0


def test_position_mode_moves_xyz_keeps_rgb(clouds):
    content, style = clouds
    r = mazeika_transfer(content, style, optimise="xyz", steps=3, style_weight=2.0 ** 8)
    assert not torch.allclose(r.cloud.xyz, content.xyz)
    assert torch.equal(r.cloud.rgb, content.rgb)
    # returned in the content's coordinates: 3 Adam steps of lr 0.01 (in diagonals) move a
    # coordinate by about 0.03 diagonals at most (Adam's step can exceed lr by a hair)
    diag = float((content.xyz.max(0).values - content.xyz.min(0).values).norm())
    moved = float((r.cloud.xyz - content.xyz).abs().max())
    assert 0.02 * diag < moved <= 0.0305 * diag


def test_colour_mode_keeps_xyz(clouds):
    content, style = clouds
    r = mazeika_transfer(content, style, optimise="rgb", steps=3, style_weight=2.0 ** 8)
    assert torch.equal(r.cloud.xyz, content.xyz)
    assert torch.equal(r.cloud.normals, content.normals)
    assert not torch.allclose(r.cloud.rgb, content.rgb)


def test_noise_start_lies_in_the_content_box(clouds):
    content, style = clouds
    r = mazeika_transfer(content, style, init="noise", steps=1, lr=1e-6)
    lo, hi = content.xyz.min(0).values, content.xyz.max(0).values
    assert (r.cloud.xyz >= lo - 1e-4).all() and (r.cloud.xyz <= hi + 1e-4).all()
    assert float((r.cloud.xyz - content.xyz).norm(dim=1).mean()) > 0.1  # not the content


def test_deterministic_for_a_seed(clouds):
    content, style = clouds
    kw = dict(loss="chamfer", init="noise", optimise="both", steps=3)
    a = mazeika_transfer(content, style, seed=1, **kw)
    b = mazeika_transfer(content, style, seed=1, **kw)
    c = mazeika_transfer(content, style, seed=2, **kw)
    assert torch.equal(a.cloud.xyz, b.cloud.xyz) and torch.equal(a.cloud.rgb, b.cloud.rgb)
    assert a.history == b.history
    assert not torch.allclose(a.cloud.xyz, c.cloud.xyz)


def test_loss_formulas_match_the_references():
    ref = _reference()
    g = torch.Generator().manual_seed(0)
    x = torch.randn(7, 5, generator=g, dtype=torch.float64)
    y = torch.randn(7, 5, generator=g, dtype=torch.float64)
    z = torch.randn(4, 5, generator=g, dtype=torch.float64)
    assert torch.allclose(mazeika_style_loss("squared", x, y), ((x - y) ** 2).mean())
    assert torch.allclose(mazeika_style_loss("squared", x, y), content_loss(x, y))
    assert torch.allclose(mazeika_style_loss("gram", x, z), gram_loss(x, z))
    assert torch.allclose(mazeika_style_loss("gram", x, z), ref.ref_gram_loss(x, z))
    assert torch.allclose(mazeika_style_loss("chamfer", x, z), chamfer_distance(x, z))
    assert torch.allclose(mazeika_style_loss("chamfer", x, z), ref.ref_chamfer(x, z))
    d = torch.cdist(x, z)
    assert torch.allclose(mazeika_style_loss("chamfer", x, z), d.min(1).values.mean() + d.min(0).values.mean())
    assert torch.allclose(mazeika_style_loss("hausdorff", x, z), hausdorff_distance(x, z))
    assert torch.allclose(mazeika_style_loss("hausdorff", x, z), ref.ref_hausdorff(x, z))
    assert torch.allclose(mazeika_style_loss("hausdorff", x, z), torch.maximum(d.min(1).values.max(),
                                                                                d.min(0).values.max()))


def test_layer_features_equal_the_network_taps(clouds):
    from pointstyle import networks

    content, _ = clouds
    net = networks.load("pointnet-mw", weights="random", seed=0)
    full = net(content.xyz, content.normals, content.rgb)
    for tap in net.taps:
        assert torch.equal(layer_features(net, content.xyz, content.normals, content.rgb, tap), full[tap]), tap


def test_run_losses_are_the_weighted_formulas(clouds):
    """``losses`` of a 1-step run equal the formulas recomputed on the returned cloud."""
    from pointstyle import networks
    from pointstyle.ops import geometry

    content, style = clouds
    r = mazeika_transfer(content, style, loss="gram", optimise="rgb", steps=1, style_weight=4.0, content_weight=0.5)
    net = networks.load("pointnet-mw", weights="random", seed=0)
    xyz = geometry.normalise(content.xyz)[0]
    f = net(xyz, content.normals, r.cloud.rgb)["conv3"]
    fc = net(xyz, content.normals, content.rgb)["conv3"]
    assert r.losses["content"] == pytest.approx(0.5 * float(content_loss(f, fc)), rel=1e-4)
    assert r.info["raw_losses"]["style"] * 4.0 == pytest.approx(r.losses["style"], rel=1e-6)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"loss": "cosine"}, "loss"),
    ({"layer": "conv9"}, "layer"),
    ({"init": "zeros"}, "init"),
    ({"optimise": "normals"}, "optimise"),
    ({"optimizer": "sgd"}, "optimizer"),
    ({"steps": 0}, "steps"),
    ({"style_weight": -1.0}, "style_weight"),
    ({"init": "noise", "optimise": "rgb"}, "optimise"),
])
def test_errors_name_the_argument(clouds, kwargs, name):
    content, style = clouds
    with pytest.raises(ConfigError, match=name):
        mazeika_transfer(content, style, **kwargs)


def test_bad_input_types(clouds):
    content, _ = clouds
    with pytest.raises(InputTypeError, match="style"):
        mazeika_transfer(content, content.xyz)
