"""PSNet-like baseline: the colour stream never sees xyz, colour transfer keeps xyz, formulas, errors."""

from __future__ import annotations

import pytest
import torch

from pointstyle import PointCloud
from pointstyle.baselines import PSNetTwoStream, psnet_transfer
from pointstyle.baselines.psnet import psnet_losses
from pointstyle.losses import content_loss, gram_matrix
from pointstyle.errors import ConfigError

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def clouds(sphere_factory) -> tuple[PointCloud, PointCloud]:
    content = sphere_factory(200, seed=0)
    style = sphere_factory(150, seed=4)
    return content, style.with_rgb(style.rgb * 0.3 + torch.tensor([0.6, 0.1, 0.2]))


def test_colour_stream_never_sees_xyz():
    net = PSNetTwoStream(seed=0)
    g = torch.Generator().manual_seed(0)
    rgb = torch.rand(50, 3, generator=g)
    xyz1, xyz2 = torch.randn(50, 3, generator=g), torch.randn(50, 3, generator=g)
    normals = torch.nn.functional.normalize(torch.randn(50, 3, generator=g), dim=1)
    a, b = net(xyz1, normals, rgb), net(xyz2, -normals, rgb)
    colour_taps = [t for t in net.taps if t.startswith("color/")]
    assert colour_taps and all(torch.equal(a[t], b[t]) for t in colour_taps)
    assert not torch.allclose(a["xyz/fe1"], b["xyz/fe1"])
    assert torch.equal(net.colour_features(rgb)[0], a["color/fe1"])
    assert a["color/fe1"].shape == (50, 32) and a["global"].shape == (1, 2 * 512)


def test_network_is_seeded():
    x = torch.rand(10, 3)
    a = PSNetTwoStream(seed=3)(x, None, x)
    b = PSNetTwoStream(seed=3)(x, None, x)
    c = PSNetTwoStream(seed=4)(x, None, x)
    assert torch.equal(a["color/fe1"], b["color/fe1"])
    assert not torch.allclose(a["color/fe1"], c["color/fe1"])


def test_losses_are_psnets_formulas():
    g = torch.Generator().manual_seed(1)
    f = torch.randn(9, 4, generator=g, dtype=torch.float64)
    fc = torch.randn(9, 4, generator=g, dtype=torch.float64)
    fs = torch.randn(6, 4, generator=g, dtype=torch.float64)
    t = psnet_losses(f, fc, fs)
    n, c = f.shape
    # tf.nn.l2_loss(x) = sum(x^2) / 2; PSNet's Gram is F^T F / (N C)
    assert torch.allclose(t["content"], ((f - fc) ** 2).sum() / 2 / (n * c))
    assert torch.allclose(t["content"], 0.5 * content_loss(f, fc))
    gs = fs.T @ fs / fs.numel()
    assert torch.allclose(t["style"], ((f.T @ f / f.numel() - gs) ** 2).sum() / 2)
    assert torch.allclose(gram_matrix(f) / c, f.T @ f / f.numel())


def test_transfer_runs_and_keeps_xyz(clouds):
    content, style = clouds
    r = psnet_transfer(content, style, steps=5, tol=0.0)
    assert torch.equal(r.cloud.xyz, content.xyz) and torch.equal(r.cloud.normals, content.normals)
    assert not torch.allclose(r.cloud.rgb, content.rgb)
    assert len(r.history) == 6 and r.history[-1] < r.history[0]
    # colours move towards the style's palette: the mean colour gets nearer the style's
    assert float((r.cloud.rgb.mean(0) - style.rgb.mean(0)).norm()) < float((content.rgb.mean(0)
                                                                              - style.rgb.mean(0)).norm())
    assert r.info["network_init"] == "random" and r.stop_reason == "steps"
    assert (r.cloud.rgb >= 0).all() and (r.cloud.rgb <= 1).all()


def test_transfer_is_deterministic(clouds):
    content, style = clouds
    a = psnet_transfer(content, style, steps=3, seed=2)
    b = psnet_transfer(content, style, steps=3, seed=2)
    assert torch.equal(a.cloud.rgb, b.cloud.rgb) and a.history == b.history


@pytest.mark.parametrize(("kwargs", "name"), [({"steps": 0}, "steps"), ({"lr": 0.0}, "lr"),
                                              ({"style_weight": float("nan")}, "style_weight")])
def test_errors_name_the_argument(clouds, kwargs, name):
    content, style = clouds
    with pytest.raises(ConfigError, match=name):
        psnet_transfer(content, style, **kwargs)
