"""networks: registry, tap shapes, determinism, float64, permutation equivariance, rotation invariance."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from pointstyle import PointCloud, networks
from pointstyle.losses import gram_matrix
from pointstyle.networks import LocalNet, PatchNet, PointNetMW, VGG19Net, kernel_points
from pointstyle.errors import ConfigError, InputError


def _permuted(cloud: PointCloud, perm: torch.Tensor) -> PointCloud:
    return PointCloud(cloud.xyz[perm], cloud.normals[perm], cloud.rgb[perm])


def net_taps_below(out: dict) -> list:
    return [k for k in out if k != "conv1"]


def _rotz(angle: float, dtype=torch.float64) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=dtype)


@pytest.fixture(scope="module")
def local64():
    return untrained("local", seed=0).double()


@pytest.fixture(scope="module")
def pointnet64():
    return untrained("pointnet-mw", seed=0).double()


def untrained(name: str, **kwargs):
    """The network with its seeded random weights (``patch``: none), as most tests here want it."""
    return networks.load(name, weights="none" if name == "patch" else "random", **kwargs)

# ---------------------------------------------------------------------------- registry
def test_registry_names():
    names = networks.available()
    assert names == sorted(names)
    assert {"local", "pointnet-mw", "patch"} <= set(names)
    for name, cls in (("local", LocalNet), ("pointnet-mw", PointNetMW), ("patch", PatchNet), ("vgg19", VGG19Net)):
        assert type(networks.load(name)) is cls


def test_unknown_name_error():
    with pytest.raises(ConfigError, match=r"network must be one of .*'local'.*got 'vgg'"):
        networks.load("vgg")


def test_trained_weights_error_message(monkeypatch, tmp_path):
    """Missing trained weights name the file and say how to make them (the package's weights
    folder is pointed at an empty folder, so weights trained there locally do not matter)."""
    from pointstyle.errors import ConfigError, InputFileNotFoundError

    monkeypatch.setattr(networks, "_shipped_weights", lambda: tmp_path)
    for name in ("local", "pointnet-mw"):
        with pytest.raises(InputFileNotFoundError, match=rf"no trained weights shipped for '{name}' \(.*{name}\.pt not found\)"
                                             rf": train them with `pointstyle networks train {name}`"):
            networks.load(name, weights="trained")
    with pytest.raises(ConfigError, match=r"network 'patch' cannot have weights='trained': it takes 'none'"):
        networks.load("patch", weights="trained")
    with pytest.raises(ConfigError, match=r"weights must be one of 'pretrained', 'trained', 'random', 'none' or "
                                          r"None, got 'imagenet'"):
        networks.load("local", weights="imagenet")


@pytest.mark.parametrize("name", ["local", "pointnet-mw", "patch"])
def test_loaded_networks_are_frozen_eval_modules(name):
    for net in (untrained(name), networks.load(name)):
        assert not net.training
        assert all(not p.requires_grad for p in net.parameters())
        assert list(net.taps)


def test_one_weights_vocabulary_each_value_what_it_says():
    """None is each network's default; a value a network cannot honour is a ConfigError naming what it takes."""
    from pointstyle.errors import ConfigError

    assert {n: networks.default_weights(n) for n in networks.available()} == {
        "local": "trained", "patch": "none", "pointnet-mw": "trained", "vgg19": "pretrained"}
    for name in networks.available():
        net = networks.load(name)
        assert net.init == networks.default_weights(name)
        assert (net.weights_sha256 is None) == (net.init == "none")
        for w in networks.WEIGHTS:
            if w in networks.weights_options(name):
                continue
            with pytest.raises(ConfigError, match=rf"network '{name}' cannot have weights='{w}': it takes"):
                networks.load(name, weights=w)
    random = networks.load("local", weights="random")
    assert random.init == "random" and random.weights_sha256 is None
    assert networks.trainable() == ["local", "pointnet-mw"]


def test_bad_architecture_arguments():
    with pytest.raises(ConfigError, match="activation"):
        LocalNet(activation="tanh")
    with pytest.raises(ConfigError, match="channels"):
        LocalNet(channels=())


# ---------------------------------------------------------------------------- shapes
def test_local_tap_shapes(sphere):
    net = untrained("local")
    nb = net.prepare(sphere)
    out = net(sphere.xyz, sphere.normals, sphere.rgb, nb)
    assert list(out) == list(net.taps) == ["conv1", "conv2", "conv3", "conv4", "conv5"]
    levels = net.tap_levels()
    assert levels == {"conv1": 0, "conv2": 1, "conv3": 2, "conv4": 3, "conv5": 4}
    for (name, f), c in zip(out.items(), net.channels):
        assert f.shape == (len(nb.levels[levels[name]]), c), name
        assert f.dtype == torch.float32 and torch.isfinite(f).all()
    assert out["conv1"].shape[0] == len(sphere)
    sizes = [out[t].shape[0] for t in net.taps]
    assert all(a > b for a, b in zip(sizes[:-1], sizes[1:])), sizes


def test_local_custom_channels(sphere):
    net = untrained("local", channels=(8, 4))
    out = net(sphere.xyz, sphere.normals, sphere.rgb, net.prepare(sphere))
    assert out["conv1"].shape == (len(sphere), 8) and out["conv2"].shape[1] == 4
    assert net.default_layers == ("conv1", "conv2")


def test_local_needs_neighbourhoods(sphere):
    net = untrained("local")
    with pytest.raises(InputError, match="nbh is required"):
        net(sphere.xyz, sphere.normals, sphere.rgb)


def test_pointnet_tap_shapes(sphere):
    net = untrained("pointnet-mw")
    out = net(sphere.xyz, sphere.normals, sphere.rgb)
    expect = {"conv1": 64, "conv2": 64, "conv3": 64, "conv4": 128, "conv5": 1024}
    assert list(out) == ["conv1", "conv2", "conv3", "conv4", "conv5", "global"]
    for name, c in expect.items():
        assert out[name].shape == (len(sphere), c)
    assert out["global"].shape == (1, 1024)
    torch.testing.assert_close(out["global"], out["conv5"].max(0, keepdim=True).values)


def test_patch_tap_shapes(sphere):
    net = untrained("patch")
    nb = net.prepare(sphere)
    out = net(sphere.xyz, sphere.normals, sphere.rgb, nb)
    p = kernel_points().shape[0]
    assert p == 13
    for i, name in enumerate(net.taps):
        assert out[name].shape == (len(nb.levels[i]), 3 * p)


def test_kernel_points_layout():
    k = kernel_points(rings=2, per_ring=6, step=0.8)
    assert k.shape == (13, 2) and k.dtype == torch.float64
    r = k.norm(dim=1)
    torch.testing.assert_close(r, torch.tensor([0.0] + [0.8] * 6 + [1.6] * 6, dtype=torch.float64))


def test_tangent_conv_reference(sphere64):
    """A TangentConv layer against a per-point loop over its definition."""
    net = untrained("local", channels=(5,)).double()
    layer = net.layers[0]
    nb = net.prepare(sphere64)
    w = layer.kernel_weights(sphere64.xyz, nb)
    f = (sphere64.rgb - 0.5) * 2
    got = layer(f, w, nb)
    idx = nb.index[(0, 0)]
    kern = layer.kernel.double()
    for i in [0, 17, 333]:
        frame = nb.frames[i]
        rows = []
        for p in range(kern.shape[0]):
            acc = torch.zeros(3, dtype=torch.float64)
            total = 0.0
            for j in idx[i].tolist():
                uv = frame[:2] @ ((sphere64.xyz[j] - sphere64.xyz[i]) / nb.spacing)
                h = max(0.0, 1.0 - float((uv - kern[p]).norm()) / layer.sigma)
                acc += h * f[j]
                total += h
            rows.append(acc / (total + 0.1))
        ref = torch.cat(rows) @ layer.weight.double() + layer.bias.double()
        torch.testing.assert_close(got[i], ref)


# ---------------------------------------------------------------------------- determinism, dtypes
@pytest.mark.parametrize("name", ["local", "pointnet-mw"])
def test_determinism_by_seed(name):
    a, b, c = untrained(name, seed=3), untrained(name, seed=3), untrained(name, seed=4)
    sa, sb, sc = a.state_dict(), b.state_dict(), c.state_dict()
    weights = [k for k in sa if k.endswith("weight")]
    assert weights
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k
    assert any(not torch.equal(sa[k], sc[k]) for k in weights)


def test_forward_is_deterministic(sphere):
    net = untrained("local")
    nb = net.prepare(sphere)
    a = net(sphere.xyz, sphere.normals, sphere.rgb, nb)
    b = net(sphere.xyz, sphere.normals, sphere.rgb, net.prepare(sphere))
    for k in a:
        assert torch.equal(a[k], b[k])


@pytest.mark.parametrize("name", ["local", "pointnet-mw", "patch"])
def test_float64_forward(name, sphere, sphere64):
    net = untrained(name)
    net64 = untrained(name).double()
    nb64 = net64.prepare(sphere64)
    out64 = net64(sphere64.xyz, sphere64.normals, sphere64.rgb, nb64)
    out32 = net(sphere.xyz, sphere.normals, sphere.rgb, net.prepare(sphere))
    level0 = [k for k in out64 if out64[k].shape[0] == len(sphere64)]
    assert level0
    for k, f in out64.items():
        assert f.dtype == torch.float64, k
        assert torch.isfinite(f).all()
        if k in level0:  # coarser levels may pick other representatives in voxels with ties
            torch.testing.assert_close(f.float(), out32[k], atol=1e-4, rtol=1e-4)


def test_local_gradcheck_through_colours(sphere64):
    net = untrained("local", channels=(4, 3)).double()
    cloud = PointCloud(sphere64.xyz[:60], sphere64.normals[:60], sphere64.rgb[:60])
    nb = net.prepare(cloud)
    w = net.kernel_weights_all(cloud.xyz, nb)
    rgb = cloud.rgb.clone().requires_grad_(True)

    def f(c):
        out = net(cloud.xyz, cloud.normals, c, nb, weights=w)
        return out["conv1"].sum() + out["conv2"].pow(2).sum()

    assert torch.autograd.gradcheck(f, (rgb,), eps=1e-6, atol=1e-5)


# ---------------------------------------------------------------------------- permutations
@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_local_conv1_is_permutation_equivariant(local64, sphere64, seed):
    perm = torch.randperm(len(sphere64), generator=torch.Generator().manual_seed(seed))
    c2 = _permuted(sphere64, perm)
    a = local64(sphere64.xyz, sphere64.normals, sphere64.rgb, local64.prepare(sphere64))
    b = local64(c2.xyz, c2.normals, c2.rgb, local64.prepare(c2))
    torch.testing.assert_close(b["conv1"], a["conv1"][perm], atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(gram_matrix(b["conv1"]), gram_matrix(a["conv1"]), atol=1e-10, rtol=1e-10)
    # coarser levels: a voxel holding two points is a tie (both are equally near its centroid),
    # broken by index, so the representatives and conv2.. may change with the order
    for k in net_taps_below(a):
        assert b[k].shape == a[k].shape


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_pointnet_per_point_taps_equivariant_and_global_invariant(pointnet64, sphere64, seed):
    perm = torch.randperm(len(sphere64), generator=torch.Generator().manual_seed(seed))
    c2 = _permuted(sphere64, perm)
    a = pointnet64(sphere64.xyz, sphere64.normals, sphere64.rgb)
    b = pointnet64(c2.xyz, c2.normals, c2.rgb)
    for k in a:
        if k == "global":
            torch.testing.assert_close(b[k], a[k], atol=1e-12, rtol=1e-12)
        else:
            torch.testing.assert_close(b[k], a[k][perm], atol=1e-12, rtol=1e-12)
        torch.testing.assert_close(gram_matrix(b[k]), gram_matrix(a[k]), atol=1e-9, rtol=1e-9)


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_patch_level0_permutation_equivariant(sphere64, seed):
    net = untrained("patch").double()
    perm = torch.randperm(len(sphere64), generator=torch.Generator().manual_seed(seed))
    c2 = _permuted(sphere64, perm)
    a = net(sphere64.xyz, sphere64.normals, sphere64.rgb, net.prepare(sphere64))
    b = net(c2.xyz, c2.normals, c2.rgb, net.prepare(c2))
    torch.testing.assert_close(b["patch1"], a["patch1"][perm], atol=1e-10, rtol=1e-10)


# ---------------------------------------------------------------------------- rotation
@pytest.mark.parametrize("angle", [0.7, math.pi / 2, 2.5])
def test_local_level0_invariant_to_rotation_about_z(local64, sphere64, angle):
    R = _rotz(angle)
    rot = PointCloud(sphere64.xyz @ R.T, sphere64.normals @ R.T, sphere64.rgb)
    nb_a, nb_b = local64.prepare(sphere64), local64.prepare(rot)
    # the tangent frame follows the surface
    torch.testing.assert_close(nb_b.frames, nb_a.frames @ R.T, atol=1e-10, rtol=0)
    a = local64(sphere64.xyz, sphere64.normals, sphere64.rgb, nb_a)
    b = local64(rot.xyz, rot.normals, rot.rgb, nb_b)
    torch.testing.assert_close(b["conv1"], a["conv1"], atol=1e-10, rtol=1e-10)
    assert float(a["conv1"].abs().max()) > 0.1  # not trivially zero


def test_local_features_see_orientation(plane_factory):
    """Rotating a stripe pattern *on* the surface (not the whole cloud) changes conv1: a
    per-point network could not tell, an oriented stencil can."""
    c = plane_factory(20, dtype=torch.float64)
    x = c.xyz[:, 0] / c.xyz[:, 0].max()
    y = c.xyz[:, 1] / c.xyz[:, 1].max()
    vertical = (torch.sin(x * 30) > 0).double()[:, None].expand(-1, 3).contiguous()
    horizontal = (torch.sin(y * 30) > 0).double()[:, None].expand(-1, 3).contiguous()
    net = untrained("local").double()
    nb = net.prepare(c)
    fa = net(c.xyz, c.normals, vertical, nb)["conv1"]
    fb = net(c.xyz, c.normals, horizontal, nb)["conv1"]
    ga, gb = gram_matrix(fa), gram_matrix(fb)
    assert float((ga - gb).norm() / ga.norm()) > 0.01


# ---------------------------------------------------------------------------- shipped weights
SHIPPED = networks._shipped_weights()


@pytest.mark.skipif(not (SHIPPED / "local.pt").exists(), reason="no shipped local weights in this checkout")
def test_shipped_local_weights_match_their_card_and_beat_chance(sphere):
    import hashlib

    card = networks.card("local")
    blob = (SHIPPED / "local.pt").read_bytes()
    assert hashlib.sha256(blob).hexdigest() == card["sha256"] and len(blob) <= 5_000_000
    net = networks.load("local", weights="trained")
    assert net.init == "trained"
    rand = networks.load("local", weights="random", seed=card["init_seed"])
    assert any(not torch.equal(a, b) for a, b in zip(net.state_dict().values(), rand.state_dict().values()))
    # the card records held-out accuracy well above chance on every task
    for task, acc in card["heldout_accuracy"].items():
        assert acc > 1.5 * card["chance"]["majority"][task], (task, acc)
    # and stylize runs on them
    from pointstyle import stylize

    res = stylize(sphere, np.zeros((16, 16, 3), np.uint8) + 100, steps=2, progress=False, network="local",
                  weights="trained")
    assert res.info["network_init"] == "trained"


@pytest.mark.skipif(not (SHIPPED / "local.pt").exists(), reason="no shipped local weights")
def test_random_ablation_has_the_shipped_architecture():
    """weights="random" must give the same architecture as the shipped trained default (the size study's pick)."""
    card = networks.card("local")
    trained = networks.load("local", weights="trained")
    random = networks.load("local", weights="random")
    assert list(random.channels) == card["architecture"]["kwargs"]["channels"] == list(trained.channels)
    assert sum(p.numel() for p in random.parameters()) == card["parameters"]
    assert set(card["flops_per_point"]["per_tap"]) == set(trained.taps)


@pytest.mark.skipif(not (SHIPPED / "pointnet-mw.pt").exists(), reason="no shipped pointnet-mw weights")
def test_shipped_pointnet_weights_match_their_card():
    import hashlib

    card = networks.card("pointnet-mw")
    blob = (SHIPPED / "pointnet-mw.pt").read_bytes()
    assert hashlib.sha256(blob).hexdigest() == card["sha256"] and len(blob) <= 5_000_000
    net = networks.load("pointnet-mw", weights="trained")
    assert net.init == "trained" and sum(p.numel() for p in net.parameters()) == card["parameters"]
    for task, acc in card["heldout_accuracy"].items():
        assert acc > card["chance"]["majority"][task], (task, acc)
