"""PointCloud: validation, colour scaling, normal estimation, conversions, dtypes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from pointstyle import PointCloud
from pointstyle.errors import InputError, InputTypeError, NonFiniteError


def _sphere_xyz(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


# ---------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs, exc, words",
    [
        (dict(xyz=np.zeros((5, 4))), InputError, ["xyz", "(N, 3)", "(5, 4)"]),
        (dict(xyz=np.zeros(6)), InputError, ["xyz", "(N, 3)", "(6,)"]),
        (dict(xyz=np.zeros((0, 3))), InputError, ["xyz", "empty"]),
        (dict(xyz=np.eye(3), rgb=np.zeros((4, 3))), InputError, ["rgb", "(3, 3)", "(4, 3)"]),
        (dict(xyz=np.eye(3), normals=np.ones((2, 3))), InputError, ["normals", "(3, 3)", "(2, 3)"]),
        (dict(xyz=np.eye(3), normals=np.zeros((3, 3))), InputError, ["normals", "zero-length"]),
        (dict(xyz=np.array([["a", "b", "c"]])), InputTypeError, ["xyz", "numeric"]),
        (dict(xyz=np.eye(3), rgb=np.array([["r", "g", "b"]] * 3)), InputTypeError, ["rgb", "numeric"]),
        (dict(xyz=np.eye(3), rgb=np.full((3, 3), -0.5)), InputError, ["rgb", "[0, 1]"]),
        (dict(xyz=np.eye(3), rgb=np.full((3, 3), 300.0)), InputError, ["rgb", "[0, 1]"]),
        (dict(xyz=np.eye(3), rgb=np.full((3, 3), np.nan)), NonFiniteError, ["rgb", "NaN"]),
        (dict(xyz=np.array([[0, 0, 0], [1, np.nan, 0], [0, 1, 0]])), NonFiniteError, ["xyz", "NaN"]),
        (dict(xyz=np.array([[0, 0, 0], [np.inf, 0, 0], [0, 1, 0]])), NonFiniteError, ["xyz", "infinite"]),
        (dict(xyz=np.eye(3), normals=np.full((3, 3), np.nan)), NonFiniteError, ["normals", "NaN"]),
        (dict(xyz=np.eye(3), dtype=torch.int64), InputTypeError, ["dtype", "floating"]),
    ],
)
def test_create_rejects_bad_input_naming_the_argument(kwargs, exc, words):
    kwargs = dict(kwargs)
    xyz = kwargs.pop("xyz")
    with pytest.raises(exc) as info:
        PointCloud.create(xyz, **kwargs)
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_bare_constructor_validates():
    x = torch.zeros(4, 3)
    n = torch.tensor([[0.0, 0.0, 1.0]]).repeat(4, 1)
    c = torch.full((4, 3), 0.5)
    PointCloud(x, n, c)  # fine
    with pytest.raises(InputTypeError, match="xyz must be a float tensor"):
        PointCloud(x.long(), n, c)
    with pytest.raises(InputTypeError, match="rgb must be a float tensor"):
        PointCloud(x, n, np.full((4, 3), 0.5))
    with pytest.raises(InputError, match=r"normals must have the dtype and device of xyz"):
        PointCloud(x, n.double(), c)
    with pytest.raises(InputError, match=r"rgb must lie in \[0, 1\]"):
        PointCloud(x, n, c * 3)
    with pytest.raises(NonFiniteError, match=r"xyz has 1 point\(s\) with NaN"):
        PointCloud(torch.tensor([[0.0, 0, 0], [0, 0, float("nan")], [1, 0, 0], [0, 1, 0]]), n, c)
    with pytest.raises(InputError, match=r"rgb must have shape \(4, 3\)"):
        PointCloud(x, n, c[:3])


def test_nan_xyz_raises_at_construction_before_normal_estimation():
    xyz = _sphere_xyz(50)
    xyz[7, 1] = np.nan
    with pytest.raises(NonFiniteError, match=r"xyz has 1 point\(s\) with NaN"):
        PointCloud.create(xyz)


# ---------------------------------------------------------------------------- colours
def test_0_255_colours_detected_scaled_and_warned():
    xyz = _sphere_xyz(40)
    rgb = np.random.default_rng(0).integers(0, 256, size=(40, 3)).astype(np.uint8)
    rgb[0] = (255, 0, 128)
    with pytest.warns(UserWarning, match="0-255"):
        c = PointCloud.create(xyz, xyz, rgb)
    np.testing.assert_allclose(c.rgb.numpy(), rgb / 255.0, atol=1e-7)
    assert float(c.rgb.max()) == pytest.approx(1.0)


def test_unit_range_colours_are_not_scaled_or_warned():
    xyz = _sphere_xyz(40)
    rgb = np.random.default_rng(1).random((40, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = PointCloud.create(xyz, xyz, rgb)
    np.testing.assert_allclose(c.rgb.numpy(), rgb)


def test_missing_colours_are_mid_grey():
    xyz = _sphere_xyz(30)
    c = PointCloud.create(xyz, xyz)
    assert torch.all(c.rgb == 0.5)


def test_normals_are_normalised():
    xyz = _sphere_xyz(30)
    c = PointCloud.create(xyz, xyz * 7.5)
    np.testing.assert_allclose(c.normals.norm(dim=1).numpy(), 1.0, atol=1e-12)
    np.testing.assert_allclose(c.normals.numpy(), xyz, atol=1e-12)


# ---------------------------------------------------------------------------- normals
@pytest.mark.parametrize("n", [200, 800])
def test_estimated_normals_unit_and_outward_on_a_sphere(n):
    xyz = _sphere_xyz(n, seed=n) * 2.0 + np.array([1.0, -3.0, 0.5])
    c = PointCloud.create(xyz)  # no normals: estimated
    nrm = c.normals.numpy()
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-6)
    radial = (xyz - np.array([1.0, -3.0, 0.5])) / 2.0
    cos = np.sum(nrm * radial, axis=1)
    assert cos.min() > 0.9, "every estimated normal should point outward, along the radius"


def test_estimated_normals_of_a_plane_are_consistent():
    rng = np.random.default_rng(3)
    xyz = np.c_[rng.random((300, 2)), np.zeros(300)]
    nrm = PointCloud.create(xyz).normals.numpy()
    assert np.all(np.abs(nrm[:, 2]) > 0.999)
    assert np.all(np.sign(nrm[:, 2]) == np.sign(nrm[0, 2])), "a plane's normals must share one orientation"


def test_too_few_points_for_normal_estimation():
    with pytest.raises(InputError, match="normals"):
        PointCloud.create(np.zeros((1, 3)))
    c = PointCloud.create(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))
    assert len(c) == 1


# ---------------------------------------------------------------------------- from numpy / torch
def test_from_numpy_and_torch_agree_and_keep_float64():
    xyz = _sphere_xyz(50)
    rgb = np.random.default_rng(0).random((50, 3))
    a = PointCloud.create(xyz, xyz, rgb)
    b = PointCloud.create(torch.from_numpy(xyz), torch.from_numpy(xyz), torch.from_numpy(rgb))
    assert a.xyz.dtype == b.xyz.dtype == torch.float64
    assert a.normals.dtype == a.rgb.dtype == torch.float64
    for s, t in zip(a.numpy(), b.numpy()):
        np.testing.assert_array_equal(s, t)
    np.testing.assert_array_equal(a.xyz.numpy(), xyz)  # float64 positions kept bit for bit


def test_float32_and_explicit_dtype():
    xyz = _sphere_xyz(20).astype(np.float32)
    c = PointCloud.create(xyz, xyz)
    assert c.xyz.dtype == torch.float32
    c64 = PointCloud.create(xyz, xyz, dtype=torch.float64)
    assert c64.xyz.dtype == c64.normals.dtype == c64.rgb.dtype == torch.float64
    ci = PointCloud.create(np.arange(9).reshape(3, 3), np.eye(3))  # integer positions -> default float dtype
    assert ci.xyz.dtype == torch.get_default_dtype()
    assert c.to(torch.float64).xyz.dtype == torch.float64


def test_with_rgb_with_xyz_subsample(sphere):
    new = torch.zeros(len(sphere), 3, dtype=torch.float64)
    c = sphere.with_rgb(new)
    assert c.rgb.dtype == sphere.xyz.dtype and torch.all(c.rgb == 0)
    assert c.xyz is sphere.xyz
    moved = sphere.with_xyz(sphere.xyz + 1)
    assert torch.equal(moved.rgb, sphere.rgb) and torch.allclose(moved.xyz, sphere.xyz + 1)
    with pytest.raises(InputError, match=r"rgb must lie in \[0, 1\]"):
        sphere.with_rgb(new - 1)
    sub = sphere.subsample(100, seed=1)
    assert len(sub) == 100
    assert torch.equal(sub.xyz, sphere.subsample(100, seed=1).xyz)
    assert not torch.equal(sub.xyz, sphere.subsample(100, seed=2).xyz)
    rows = {tuple(r) for r in sphere.xyz.tolist()}
    assert all(tuple(r) in rows for r in sub.xyz.tolist())
    assert sphere.subsample(10_000) is sphere


# ---------------------------------------------------------------------------- open3d
def test_open3d_round_trip_keeps_everything(sphere64):
    pcd = sphere64.to_open3d()
    assert pcd.has_points() and pcd.has_normals() and pcd.has_colors()
    back = PointCloud.from_open3d(pcd, dtype=torch.float64)
    assert back.xyz.dtype == torch.float64
    np.testing.assert_array_equal(back.xyz.numpy(), sphere64.xyz.numpy())
    np.testing.assert_array_equal(back.rgb.numpy(), sphere64.rgb.numpy())
    np.testing.assert_allclose(back.normals.numpy(), sphere64.normals.numpy(), rtol=0, atol=1e-15)
    back32 = PointCloud.from_open3d(pcd)
    assert back32.xyz.dtype == torch.float32


def test_from_open3d_without_normals_or_colours():
    import open3d as o3d

    xyz = _sphere_xyz(300, seed=5)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    c = PointCloud.from_open3d(pcd)
    assert torch.all(c.rgb == 0.5)
    cos = np.sum(c.normals.numpy() * xyz, axis=1)
    assert cos.min() > 0.9


# ---------------------------------------------------------------------------- trimesh
def test_trimesh_pointcloud_round_trip(sphere):
    import trimesh

    pc = sphere.to_trimesh()
    assert isinstance(pc, trimesh.PointCloud)
    colours = np.asarray(pc.colors)
    assert colours.dtype == np.uint8 and colours.shape == (len(sphere), 4)
    np.testing.assert_array_equal(colours[:, :3], np.round(sphere.rgb.numpy() * 255).astype(np.uint8))
    np.testing.assert_allclose(pc.metadata["normals"], sphere.normals.numpy())
    back = PointCloud.from_trimesh(pc)
    np.testing.assert_allclose(back.xyz.numpy(), sphere.xyz.numpy(), atol=1e-6)
    np.testing.assert_allclose(back.rgb.numpy(), sphere.rgb.numpy(), atol=0.5 / 255 + 1e-6)
    # normals are estimated again: outward on the sphere
    assert (back.normals * sphere.normals).sum(1).min() > 0.9


def test_from_trimesh_mesh_vertex_colours_and_face_normals():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=2)
    z = mesh.vertices[:, 2]
    vc = np.zeros((len(mesh.vertices), 4), dtype=np.uint8)
    vc[:, 3] = 255
    vc[:, 0] = np.where(z > 0, 255, 0)  # red on top, blue below
    vc[:, 2] = np.where(z > 0, 0, 255)
    mesh.visual.vertex_colors = vc
    c = PointCloud.from_trimesh(mesh, 500, seed=0)
    assert len(c) == 500 and c.xyz.dtype == torch.float32
    x, n, rgb = c.numpy()
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1.0, atol=0.05)  # on the surface
    assert np.sum(n * x, axis=1).min() > 0.9  # face normals, outward
    top, bottom = x[:, 2] > 0.3, x[:, 2] < -0.3
    assert np.all(rgb[top, 0] > 0.99) and np.all(rgb[top, 2] < 0.01)
    assert np.all(rgb[bottom, 2] > 0.99) and np.all(rgb[bottom, 0] < 0.01)
    again = PointCloud.from_trimesh(mesh, 500, seed=0)
    assert torch.equal(again.xyz, c.xyz)
    c64 = PointCloud.from_trimesh(mesh, 50, dtype=torch.float64)
    assert c64.xyz.dtype == c64.normals.dtype == c64.rgb.dtype == torch.float64


def _quadrant_texture_plane():
    import trimesh
    from PIL import Image

    tex = np.zeros((64, 64, 3), dtype=np.uint8)
    tex[:32, :32] = (255, 0, 0)  # image top-left: red
    tex[:32, 32:] = (0, 255, 0)  # top-right: green
    tex[32:, :32] = (0, 0, 255)  # bottom-left: blue
    tex[32:, 32:] = (255, 255, 0)  # bottom-right: yellow
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    visual = trimesh.visual.TextureVisuals(uv=v[:, :2].copy(), image=Image.fromarray(tex))
    return trimesh.Trimesh(v, f, visual=visual, process=False)


def _check_quadrants(c: PointCloud) -> None:
    x, _, rgb = c.numpy()
    away = (np.abs(x[:, 0] - 0.5) > 0.05) & (np.abs(x[:, 1] - 0.5) > 0.05)
    expect = {(False, True): (1, 0, 0), (True, True): (0, 1, 0), (False, False): (0, 0, 1), (True, False): (1, 1, 0)}
    for (right, top), colour in expect.items():
        sel = away & ((x[:, 0] > 0.5) == right) & ((x[:, 1] > 0.5) == top)
        assert sel.sum() > 20
        np.testing.assert_allclose(rgb[sel], np.broadcast_to(colour, rgb[sel].shape), atol=1e-6,
                                   err_msg=f"quadrant right={right} top={top}")


def test_from_textured_trimesh_reads_uv_colours():
    mesh = _quadrant_texture_plane()
    c = PointCloud.from_trimesh(mesh, 2000, seed=0)
    _check_quadrants(c)
    assert torch.all(c.normals[:, 2] > 0.999)


def test_from_trimesh_errors():
    import trimesh

    with pytest.raises(InputTypeError, match="geom must be a trimesh"):
        PointCloud.from_trimesh(np.zeros((3, 3)))
    with pytest.raises(InputError, match="points"):
        PointCloud.from_trimesh(trimesh.creation.box(), 0)
    with pytest.raises(InputError, match="no faces"):
        PointCloud.from_trimesh(trimesh.Trimesh(np.eye(3), np.zeros((0, 3), dtype=np.int64)))


# ---------------------------------------------------------------------------- properties
@settings(max_examples=20, deadline=None)
@given(n=st.integers(1, 40), seed=st.integers(0, 2**31 - 1), scale255=st.booleans())
def test_create_property_valid_input_always_gives_a_valid_cloud(n, seed, scale255):
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(n, 3)) * rng.uniform(0.01, 100)
    nrm = rng.normal(size=(n, 3)) + 1e-3
    rgb = rng.random((n, 3))
    if scale255:
        rgb = np.round(rgb * 255)
        rgb[0, 0] = 255
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = PointCloud.create(xyz, nrm, rgb)
    assert len(c) == n
    assert torch.all(torch.isfinite(c.xyz))
    assert float(c.rgb.min()) >= 0 and float(c.rgb.max()) <= 1
    np.testing.assert_allclose(c.normals.norm(dim=1).numpy(), 1.0, atol=1e-9)
    np.testing.assert_array_equal(c.xyz.numpy(), xyz)


# ---------------------------------------------------------------------------- error classes, far clouds
def test_errors_are_pointstyle_errors_and_the_builtins():
    from pointstyle import errors

    with pytest.raises(errors.NonFiniteError, match="xyz has 1 point"):
        PointCloud.create([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0]], np.tile([0, 0, 1.0], (3, 1)))
    with pytest.raises(NonFiniteError):  # still a ValueError
        PointCloud.create([[0, 0, 0], [1, 0, 0], [np.inf, 0, 0]], np.tile([0, 0, 1.0], (3, 1)))
    with pytest.raises(NonFiniteError):  # and a NonFiniteError
        PointCloud.create([[0, 0, 0], [1, 0, 0], [np.inf, 0, 0]], np.tile([0, 0, 1.0], (3, 1)))
    with pytest.raises(errors.InputTypeError, match="xyz must be a numeric array"):
        PointCloud.create([["a", "b", "c"]])
    with pytest.raises(InputTypeError):
        PointCloud.create(np.ones((3, 3), dtype=complex))
    with pytest.raises(errors.InputError, match=r"xyz must have shape \(N, 3\), got \(4, 2\)"):
        PointCloud.create(np.zeros((4, 2)))


@pytest.mark.parametrize("n", [1, 2])
def test_too_few_points_to_estimate_normals(n):
    from pointstyle.errors import InputError

    with pytest.raises(InputError, match=rf"xyz has {n} point\(s\): normals cannot be estimated"):
        PointCloud.create(np.random.default_rng(0).normal(size=(n, 3)))
    assert len(PointCloud.create(np.zeros((n, 3)), np.tile([0, 0, 1.0], (n, 1)))) == n  # with normals: fine


def test_precise_dtype():
    from pointstyle.cloud import precise_dtype

    x = np.random.default_rng(0).normal(size=(100, 3))
    assert precise_dtype(x) == torch.float32
    assert precise_dtype(x + 10) == torch.float32  # float32 still within 1e-6 of the size
    assert precise_dtype(x + 1e3) == torch.float64  # 3e-5 of a size-8 cloud: no longer
    assert precise_dtype(x + 1e6) == torch.float64
    assert precise_dtype((x + 1e6).astype(np.float32)) == torch.float32  # already float32: nothing to lose
    assert precise_dtype(torch.from_numpy(x + 1e9)) == torch.float64


@pytest.mark.parametrize("offset", [1e6, 1e9])
def test_far_clouds_from_open3d_and_trimesh_keep_float64(offset):
    import open3d as o3d
    import trimesh

    from pointsets import sphere_points

    x = sphere_points(200) + offset
    c = PointCloud.from_open3d(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(x)))
    assert c.xyz.dtype == torch.float64 and np.array_equal(c.xyz.numpy(), x)
    radial = (x - offset) / np.linalg.norm(x - offset, axis=1, keepdims=True)
    assert np.abs(np.einsum("nd,nd->n", c.normals.numpy(), radial)).min() > 0.95  # PCA on a centred copy
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.vertices = mesh.vertices + offset
    s = PointCloud.from_trimesh(mesh, 300)
    assert s.xyz.dtype == torch.float64
    assert float((s.xyz - offset).norm(dim=1).max()) < 1.01


def test_take_returns_the_points_in_the_order_given_repeats_included():
    import numpy as np
    import torch

    from pointstyle import PointCloud

    c = PointCloud.create(np.arange(15, dtype=np.float64).reshape(5, 3) + [0, 0, 0.5], rgb=np.full((5, 3), 0.5))
    for index in (np.array([3, 0, 3]), torch.tensor([3, 0, 3]), [3, 0, 3]):
        t = c.take(index)
        assert len(t) == 3 and torch.equal(t.xyz, c.xyz[[3, 0, 3]]) and torch.equal(t.normals, c.normals[[3, 0, 3]])
