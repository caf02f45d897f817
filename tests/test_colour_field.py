"""colour_field: base colours at zero nodes, gradients to every level, free-variable count."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pointstyle.colour_field import ColourField
from pointstyle.ops.geometry import grid_subsample, point_spacing
from pointstyle.errors import ConfigError


def _field(cloud, levels=(0, 1, 2, 3), k=4):
    h = point_spacing(cloud.xyz)
    return ColourField(cloud.xyz, cloud.rgb, h, levels, k=k), h


@pytest.mark.parametrize("levels", [(0,), (1, 2, 3), (0, 1, 2, 3), (2,)])
def test_zero_nodes_give_the_base_colours(sphere, levels):
    f, _ = _field(sphere, levels)
    out = f()
    assert out.shape == sphere.rgb.shape and out.dtype == sphere.rgb.dtype
    torch.testing.assert_close(out, sphere.rgb, atol=0, rtol=0)
    torch.testing.assert_close(f.values(), out)


def test_float64(sphere64):
    f, _ = _field(sphere64)
    assert f().dtype == torch.float64
    assert all(p.dtype == torch.float64 for p in f.parameters())


def test_gradient_reaches_each_level(sphere):
    f, _ = _field(sphere, (0, 1, 2, 3))
    target = torch.full_like(sphere.rgb, 0.9)
    loss = ((f() - target) ** 2).sum()
    loss.backward()
    assert len(list(f.nodes)) == 4
    for lv, p in zip(f.levels, f.nodes):
        assert p.grad is not None, f"level {lv} got no gradient"
        assert float(p.grad.abs().sum()) > 0, f"level {lv} got a zero gradient"
        assert torch.isfinite(p.grad).all()


def test_level_interpolation_reference(sphere64):
    """A coarse level is an inverse-distance blend of its k nearest nodes (brute-force check)."""
    f, h = _field(sphere64, (2,), k=4)
    x = sphere64.xyz.numpy()
    sel = grid_subsample(x, h * 4)
    assert f.nodes[0].shape == (len(sel), 3)
    node_values = torch.randn(len(sel), 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        f.nodes[0].copy_(node_values)
    got = f() - sphere64.rgb
    d = np.linalg.norm(x[:, None, :] - x[sel][None, :, :], axis=-1)
    nearest = np.argsort(d, axis=1)[:, :4]
    w = 1.0 / np.take_along_axis(d, nearest, 1).clip(min=1e-9 * h)
    w /= w.sum(1, keepdims=True)
    ref = (node_values.numpy()[nearest] * w[..., None]).sum(1)
    np.testing.assert_allclose(got.detach().numpy(), ref, atol=1e-10)
    # a node's own point gets (almost) exactly its value
    np.testing.assert_allclose(got.detach().numpy()[sel], node_values.numpy(), atol=1e-6)


def test_level0_is_per_point(sphere):
    f, _ = _field(sphere, (0,))
    with torch.no_grad():
        f.nodes[0][5] = torch.tensor([0.1, -0.2, 0.3])
    diff = f() - sphere.rgb
    assert torch.count_nonzero(diff.abs().sum(1)) == 1
    torch.testing.assert_close(diff[5], torch.tensor([0.1, -0.2, 0.3]))


def test_n_free_count(sphere):
    h = point_spacing(sphere.xyz)
    x = sphere.xyz.double().numpy()
    for levels in [(0,), (1, 2, 3), (0, 1, 2, 3), (3, 1, 1)]:
        f = ColourField(sphere.xyz, sphere.rgb, h, levels)
        expect = sum(3 * (len(x) if lv == 0 else len(grid_subsample(x, h * 2 ** lv))) for lv in set(levels))
        assert f.n_free == expect == sum(p.numel() for p in f.parameters() if p.requires_grad)
    assert ColourField(sphere.xyz, sphere.rgb, h, (0,)).n_free == 3 * len(sphere)
    coarse = ColourField(sphere.xyz, sphere.rgb, h, (3,)).n_free
    fine = ColourField(sphere.xyz, sphere.rgb, h, (1,)).n_free
    assert coarse < fine < 3 * len(sphere)


def test_levels_validation(sphere):
    with pytest.raises(ConfigError, match="levels"):
        ColourField(sphere.xyz, sphere.rgb, 0.1, ())
    with pytest.raises(ConfigError, match="non-negative"):
        ColourField(sphere.xyz, sphere.rgb, 0.1, (0, -1))


def test_range_penalty():
    x = torch.tensor([[0.5, 0.0, 1.0], [-0.5, 1.5, 0.2]], dtype=torch.float64, requires_grad=True)
    p = ColourField.range_penalty(x)
    assert float(p.detach()) == pytest.approx((0.25 + 0.25) / 2)
    p.backward()
    torch.testing.assert_close(x.grad, torch.tensor([[0, 0, 0], [-0.5, 0.5, 0]], dtype=torch.float64))
    inside = torch.rand(50, 3)
    assert float(ColourField.range_penalty(inside)) == 0.0

