"""geometry: spacing, kNN against brute force, voxel subsampling, tangent frames, neighbourhoods."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from pointstyle import PointCloud
from pointstyle.ops import geometry as G
from pointstyle.errors import InputError


def _brute_knn(q: np.ndarray, p: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    d = np.sqrt(((q[:, None, :] - p[None, :, :]) ** 2).sum(-1))
    idx = np.argsort(d, axis=1, kind="stable")[:, :k]
    return np.take_along_axis(d, idx, 1), idx


def _sphere(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


# ---------------------------------------------------------------------------- point spacing
@pytest.mark.parametrize("pitch", [0.01, 0.1, 3.0])
def test_point_spacing_of_a_pixel_grid_is_the_pitch(pitch):
    yy, xx = np.mgrid[0:30, 0:40]
    grid = np.stack([xx * pitch, yy * pitch, np.zeros_like(xx)], -1).reshape(-1, 3).astype(np.float64)
    assert G.point_spacing(grid) == pytest.approx(pitch, rel=0.05)
    assert G.point_spacing(torch.from_numpy(grid)) == pytest.approx(pitch, rel=0.05)


@pytest.mark.parametrize("shape, n", [("square", 2000), ("sphere", 1500), ("box", 3000)])
def test_point_spacing_of_a_random_sample_is_sqrt_area_per_point(shape, n):
    import trimesh

    rng = np.random.default_rng(1)
    if shape == "square":
        x = np.c_[rng.random((n, 2)) * 2.0, np.zeros(n)]
        area = 4.0
    elif shape == "sphere":
        x = _sphere(n, seed=2) * 0.5
        area = 4 * np.pi * 0.25
    else:
        mesh = trimesh.creation.box(extents=(1.0, 2.0, 0.5))
        x, _ = trimesh.sample.sample_surface(mesh, n, seed=0)
        area = mesh.area
    expected = np.sqrt(area / n)
    assert G.point_spacing(x) == pytest.approx(expected, rel=0.15)
    # the median nearest-neighbour distance is about half of that (what point_spacing must not be)
    d, _ = G.knn(x, x, 1, exclude_self=True)
    assert np.median(d) < 0.75 * expected


def test_point_spacing_errors():
    with pytest.raises(InputError, match="at least 2 points"):
        G.point_spacing(np.zeros((1, 3)))
    with pytest.raises(InputError, match="coincide"):
        G.point_spacing(np.zeros((5, 3)))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(1e-3, 1e3))
def test_point_spacing_scales_with_the_cloud(seed, scale):
    x = np.random.default_rng(seed).random((200, 3))
    assert G.point_spacing(x * scale) == pytest.approx(G.point_spacing(x) * scale, rel=1e-9)


# ---------------------------------------------------------------------------- knn
@pytest.mark.parametrize("nq, n, k", [(1, 1, 1), (5, 20, 1), (50, 50, 7), (30, 200, 16), (200, 64, 64)])
def test_knn_matches_brute_force(nq, n, k):
    rng = np.random.default_rng(nq * 1000 + n + k)
    p = rng.random((n, 3))
    q = rng.random((nq, 3))
    d, i = G.knn(q, p, k)
    bd, bi = _brute_knn(q, p, k)
    assert d.shape == i.shape == (nq, k) and i.dtype == np.int64
    np.testing.assert_allclose(d, bd, atol=1e-12)
    np.testing.assert_array_equal(i, bi)  # distinct random distances: no ties


@pytest.mark.parametrize("n, k", [(2, 1), (30, 5), (100, 16)])
def test_knn_exclude_self(n, k):
    p = np.random.default_rng(n).random((n, 3))
    d, i = G.knn(p, p, k, exclude_self=True)
    bd, bi = _brute_knn(p, p, k + 1)
    np.testing.assert_array_equal(i, bi[:, 1:])
    np.testing.assert_allclose(d, bd[:, 1:], atol=1e-12)
    assert not np.any(i == np.arange(n)[:, None])


def test_knn_fewer_points_than_k_raises():
    p = np.random.default_rng(0).random((5, 3))
    with pytest.raises(InputError, match=r"k=6.*only 5"):
        G.knn(p, p, 6)
    with pytest.raises(InputError, match=r"k=5.*only 4"):
        G.knn(p, p, 5, exclude_self=True)


# ---------------------------------------------------------------------------- grid_subsample
def _brute_grid(x: np.ndarray, voxel: float) -> np.ndarray:
    keys = np.floor((x - x.min(0)) / voxel).astype(np.int64)
    chosen = []
    for key in {tuple(k) for k in keys}:
        members = np.nonzero(np.all(keys == key, axis=1))[0]
        centroid = x[members].mean(0)
        dist = np.linalg.norm(x[members] - centroid, axis=1)
        chosen.append(members[np.argmin(dist)])  # argmin: lowest index among ties
    return np.sort(np.array(chosen))


@pytest.mark.parametrize("n, voxel", [(1, 0.1), (50, 0.3), (500, 0.1), (2000, 0.05)])
def test_grid_subsample_one_point_per_voxel(n, voxel):
    x = np.random.default_rng(n).random((n, 3))
    sel = G.grid_subsample(x, voxel)
    keys = np.floor((x - x.min(0)) / voxel).astype(np.int64)
    assert len(np.unique(keys[sel], axis=0)) == len(sel), "two representatives in one voxel"
    assert len(sel) == len(np.unique(keys, axis=0)), "an occupied voxel without a representative"
    assert np.all(np.diff(sel) > 0)
    np.testing.assert_array_equal(sel, _brute_grid(x, voxel))


def test_grid_subsample_is_a_subset_and_deterministic():
    x = _sphere(800)
    a = G.grid_subsample(x, 0.2)
    assert np.array_equal(a, G.grid_subsample(x, 0.2))
    assert a.min() >= 0 and a.max() < len(x)
    assert len(G.grid_subsample(x, 100.0)) == 1
    assert len(G.grid_subsample(x, 1e-9)) == len(x)


# ---------------------------------------------------------------------------- normalise
def test_normalise_unit_diagonal_and_inverse():
    x = torch.from_numpy(np.random.default_rng(0).random((100, 3)) * [1, 5, 2] + 7)
    xn, centre, scale = G.normalise(x)
    assert float((xn.max(0).values - xn.min(0).values).norm()) == pytest.approx(1.0)
    np.testing.assert_allclose(((xn.max(0).values + xn.min(0).values) / 2).numpy(), 0, atol=1e-12)
    torch.testing.assert_close(xn * scale + centre, x)
    with pytest.raises(InputError, match="zero extent"):
        G.normalise(torch.ones(4, 3))


# ---------------------------------------------------------------------------- tangent field
def _nbr(x: np.ndarray, k: int = 8) -> np.ndarray:
    return G.knn(x, x, k, exclude_self=True)[1]


def test_tangent_field_unit_and_orthogonal_on_a_sphere():
    x = _sphere(1500)
    t = G.tangent_field(x, x, _nbr(x))
    assert t.dtype == np.float64 and t.shape == x.shape
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(t * x, axis=1), 0.0, atol=1e-12)


def test_tangent_field_smooth_on_a_sphere_away_from_the_poles():
    x = _sphere(1500)
    nbr = _nbr(x)
    t = G.tangent_field(x, x, nbr)
    cos = np.einsum("nd,nkd->nk", t, t[nbr]).mean(1)
    away = np.abs(x[:, 2]) < 0.8  # the two forced singularities are at the poles
    assert cos[away].mean() > 0.97
    assert np.percentile(cos[away], 5) > 0.9
    assert G.frame_smoothness(t, nbr) > 0.9
    # near the equator the field follows the up vector (the meridian direction)
    equator = np.abs(x[:, 2]) < 0.3
    assert np.mean(t[equator, 2]) > 0.9


def test_tangent_field_on_a_cube_top_where_the_naive_frame_is_undefined():
    import trimesh

    mesh = trimesh.creation.box()
    x, face = trimesh.sample.sample_surface(mesh, 3000, seed=0)
    n = mesh.face_normals[face]
    nbr = _nbr(x)
    t = G.tangent_field(x, n, nbr)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(t * n, axis=1), 0.0, atol=1e-12)
    up = np.array([0.0, 0.0, 1.0])
    naive = up - (n @ up)[:, None] * n
    flat = np.abs(n[:, 2]) > 0.999  # top and bottom faces
    assert np.linalg.norm(naive[flat], axis=1).max() < 1e-9, "the naive projection is undefined there"
    same_face = np.einsum("nd,nkd->nk", n, n[nbr]) > 0.999
    cos = np.einsum("nd,nkd->nk", t, t[nbr])
    assert cos[flat][same_face[flat]].mean() > 0.95
    assert cos[flat][same_face[flat]].min() > 0.5
    # the side faces follow up (away from the edges where the top's field is blended in)
    side = (np.abs(n[:, 2]) < 1e-9) & (np.abs(x[:, 2]) < 0.3)
    assert t[side, 2].min() > 0.95


def test_tangent_field_on_a_plane_facing_straight_up():
    rng = np.random.default_rng(4)
    x = np.c_[rng.random((600, 2)), np.zeros(600)]
    n = np.tile([0.0, 0.0, 1.0], (600, 1))
    nbr = _nbr(x)
    t = G.tangent_field(x, n, nbr, up=(0.0, 0.0, 1.0))  # up is the normal everywhere
    assert np.all(np.isfinite(t))
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(t[:, 2], 0.0, atol=1e-12)
    assert G.frame_smoothness(t, nbr) > 0.99


def test_tangent_field_on_a_plane_is_the_projection_and_agrees_with_the_diffusion():
    """A plane (an image read as a cloud) takes the shortcut: up projected on it, as the diffusion gives."""
    rng = np.random.default_rng(5)
    x = np.c_[rng.random((800, 2)), np.zeros(800)]
    n = np.tile(np.array([0.0, 0.6, 0.8]), (800, 1))
    nbr = _nbr(x)
    t = G.tangent_field(x, n, nbr)
    expect = np.array([0.0, -0.48, 0.36]) / 0.6  # (0, 0, 1) minus its normal part, normalised
    np.testing.assert_allclose(t, np.tile(expect, (800, 1)), atol=1e-15)
    noisy = n + rng.normal(scale=1e-13, size=n.shape)  # not exactly equal: the diffusion runs
    np.testing.assert_allclose(G.tangent_field(x, noisy / np.linalg.norm(noisy, axis=1, keepdims=True), nbr), t,
                               atol=1e-9)


def test_default_up():
    assert G.default_up(np.tile([0.0, 0.0, 1.0], (10, 1))) == (0.0, 1.0, 0.0)  # an image: its up is +y
    assert G.default_up(torch.tensor([[0.0, 0.0, -1.0]] * 3)) == (0.0, 1.0, 0.0)
    assert G.default_up(_sphere(50)) == (0.0, 0.0, 1.0)


def test_frame_smoothness_reference():
    rng = np.random.default_rng(0)
    t = rng.normal(size=(30, 3))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    nbr = rng.integers(0, 30, size=(30, 4))
    ref = np.mean([[t[i] @ t[j] for j in nbr[i]] for i in range(30)])
    assert G.frame_smoothness(t, nbr) == pytest.approx(ref)
    assert G.frame_smoothness(np.tile([1.0, 0, 0], (30, 1)), nbr) == pytest.approx(1.0)


# ---------------------------------------------------------------------------- neighbourhoods
def test_build_neighbourhoods_structure(sphere):
    pairs = [(0, 0), (0, 1), (1, 2)]
    nb = G.build_neighbourhoods(sphere.xyz, sphere.normals, pairs, k=16)
    n = len(sphere)
    assert nb.spacing == pytest.approx(G.point_spacing(sphere.xyz))
    assert len(nb.levels) == 3
    assert torch.equal(nb.levels[0], torch.arange(n))
    sizes = [len(lv) for lv in nb.levels]
    assert sizes[0] > sizes[1] > sizes[2] >= 1
    for a, b in zip(nb.levels[:-1], nb.levels[1:]):
        assert set(b.tolist()) <= set(a.tolist()), "a coarser level must be a subset of the finer one"
    x = sphere.xyz.double().numpy()
    for a, b in pairs:
        idx = nb.index[(a, b)]
        assert idx.dtype == torch.int64 and idx.shape == (sizes[b], 16)
        src = x[nb.levels[a].numpy()]
        dst = x[nb.levels[b].numpy()]
        kk = min(16, len(src))
        _, ref = _brute_knn(dst, src, kk)
        np.testing.assert_array_equal(np.sort(idx.numpy()[:, :kk], 1), np.sort(ref, 1))
    f = nb.frames
    assert f.shape == (n, 3, 3) and f.dtype == sphere.xyz.dtype
    eye = torch.eye(3).expand(n, 3, 3)
    torch.testing.assert_close(f @ f.transpose(1, 2), eye, atol=1e-5, rtol=0)
    torch.testing.assert_close(f[:, 2], sphere.normals)
    # right-handed: bitangent = normal x tangent
    torch.testing.assert_close(f[:, 1], torch.cross(f[:, 2], f[:, 0], dim=1), atol=1e-5, rtol=0)


def test_build_neighbourhoods_float64_and_spacing(sphere64):
    nb = G.build_neighbourhoods(sphere64.xyz, sphere64.normals, [(0, 0)], spacing=0.123)
    assert nb.spacing == 0.123
    assert nb.frames.dtype == torch.float64
    assert nb.to(dtype=torch.float32).frames.dtype == torch.float32


def test_build_neighbourhoods_fewer_points_than_k_raises():
    x = torch.from_numpy(_sphere(10))
    with pytest.raises(InputError, match=r"10 point\(s\), fewer than the k=16"):
        G.build_neighbourhoods(x, x, [(0, 0)], k=16)


def test_build_neighbourhoods_image_frame_is_upright():
    """An image read as a cloud: tangent = image up (+y), bitangent = n x t = -x (viewer's left)."""
    yy, xx = np.mgrid[0:20, 0:20]
    x = np.stack([xx * 0.1, yy * 0.1, np.zeros_like(xx)], -1).reshape(-1, 3).astype(np.float64)
    c = PointCloud.create(x, np.tile([0.0, 0.0, 1.0], (400, 1)))
    nb = G.build_neighbourhoods(c.xyz, c.normals, [(0, 0)])
    torch.testing.assert_close(nb.frames[:, 0], torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64).expand(400, 3))
    torch.testing.assert_close(nb.frames[:, 1], torch.tensor([-1.0, 0.0, 0.0], dtype=torch.float64).expand(400, 3))


def test_estimate_normals_needs_three_points():
    with pytest.raises(InputError, match="at least 3"):
        G.estimate_normals(np.zeros((2, 3)))


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (1.0, -3.0, 0.5), (100.0, 0.0, 0.0)])
def test_estimate_normals_outward_on_a_displaced_sphere(offset):
    """open3d's orientation graph fails on exactly cospherical points; the normals must still agree."""
    x = _sphere(400, seed=7)
    n = G.estimate_normals(x * 2.0 + np.asarray(offset))
    assert np.sum(n * x, axis=1).min() > 0.9


@pytest.mark.parametrize("offset", [1e6, 1e9])
def test_normals_far_from_the_origin_are_those_at_the_origin(offset):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(1500, 3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    n = G.estimate_normals(x + offset)
    assert np.abs(np.abs((n * x).sum(1)) - 1).max() < 0.02  # radial, as at the origin


def _torus(n: int, seed: int = 0, R: float = 1.0, r: float = 0.35) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n)
    centre = np.stack([R * np.cos(u), R * np.sin(u), np.zeros(n)], 1)
    out = np.stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)], 1)
    return centre + r * out, out


def test_orientation_on_a_subset_carries_to_every_point(monkeypatch):
    """Above ORIENT_POINTS the tangent-plane orientation runs on a seeded subset and every other point takes
    the sign of its nearest oriented point: on a torus (a hole, two curvatures) every normal still points out,
    as the full orientation's do, and the points of the subset keep the subset's own normals."""
    x, truth = _torus(12_000)
    full = G.estimate_normals(x)
    assert (np.sum(full * truth, 1) > 0.9).mean() > 0.999
    monkeypatch.setattr(G, "ORIENT_POINTS", 1_500)
    calls = []
    orient = G._orient_tangent_plane
    monkeypatch.setattr(G, "_orient_tangent_plane", lambda p, nrm, k: calls.append(len(p)) or orient(p, nrm, k))
    sub = G.estimate_normals(x)
    assert calls == [1_500]  # the costly step saw the subset only
    assert (np.sum(sub * truth, 1) > 0.9).mean() > 0.999
    np.testing.assert_allclose(np.abs(np.sum(sub * full, 1)), 1.0, atol=1e-9)  # the same planes, PCA on every point
    assert np.array_equal(G.estimate_normals(x), sub)  # seeded: the same subset every time


def test_orientation_turns_each_separate_piece_outward():
    """Two spheres too far apart to share a neighbour are two pieces of the graph: each is oriented on its own
    and then turned to face away from the centroid, so both come out facing outward."""
    a, b = _sphere(3000, seed=1), _sphere(2000, seed=2)
    x = np.concatenate([a, b * 0.5 + np.array([5.0, 0.0, 0.0])])
    n = G.estimate_normals(x)
    assert (np.sum(n[:3000] * a, 1) > 0.9).all()
    assert (np.sum(n[3000:] * b, 1) > 0.9).all()


def test_orientation_of_a_flat_open_scan_is_one_side():
    """A facade-like open scan (a plane with a recessed window box): every normal on the plane faces one way."""
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.uniform(-1, 1, 20_000), rng.uniform(-0.5, 0.5, 20_000), np.zeros(20_000)])
    win = (np.abs(p[:, 0]) < 0.2) & (np.abs(p[:, 1]) < 0.2)
    p[win, 2] = 0.1  # the window's back, recessed
    n = G.estimate_normals(p)
    assert np.abs(n[:, 2]).min() > 0.99
    assert len(set(np.sign(n[:, 2]).tolist())) == 1


# ---------------------------------------------------------------------------- large clouds (issue 23, item 2)
def test_point_spacing_of_a_large_cloud_from_a_random_thinning(monkeypatch):
    """Above _SPACING_POINTS the spacing is that of a seeded random thinning, scaled by sqrt(m / n)."""
    rng = np.random.default_rng(3)
    x = np.c_[rng.random((200_000, 2)), np.zeros(200_000)]
    full = G.point_spacing(x)
    assert full == pytest.approx(np.sqrt(1.0 / 200_000), rel=0.05)
    monkeypatch.setattr(G, "_SPACING_POINTS", 20_000)
    assert G.point_spacing(x) == pytest.approx(full, rel=0.03)


def test_normals_of_a_large_cloud_from_the_planes_of_a_subset(monkeypatch):
    """Above PCA_POINTS the planes are fitted on a seeded random subset and every point takes its nearest
    subset point's normal: on a torus every normal still points out, within a few degrees of the truth."""
    x, truth = _torus(40_000)
    monkeypatch.setattr(G, "PCA_POINTS", 8_000)
    est = G.estimate_normals(x)
    cos = np.sum(est * truth, 1)
    assert (cos > 0).mean() == 1.0  # none flipped
    assert np.percentile(np.degrees(np.arccos(np.clip(cos, -1, 1))), 99) < 12
    assert np.array_equal(G.estimate_normals(x), est)  # seeded


def test_surface_interpolate_in_chunks_is_exact(monkeypatch):
    rng = np.random.default_rng(0)
    src, dst = rng.normal(size=(3000, 3)), rng.normal(size=(10_000, 3))
    ns, nd = src / np.linalg.norm(src, axis=1, keepdims=True), dst / np.linalg.norm(dst, axis=1, keepdims=True)
    vals = rng.random((3000, 3))
    whole = G.surface_interpolate(src, ns, vals, dst, nd, k=4)
    monkeypatch.setattr(G, "_CARRY_CHUNK", 777)
    assert np.array_equal(G.surface_interpolate(src, ns, vals, dst, nd, k=4), whole)


# ---------------------------------------------------------------------------- robust core (strays)
def test_robust_core_keeps_every_point_of_a_surface():
    import trimesh

    box, _ = trimesh.sample.sample_surface(trimesh.creation.box(extents=(4.0, 1.0, 0.2)), 3000, seed=0)
    yy, xx = np.mgrid[0:80, 0:80]
    plane = np.stack([xx * 0.1, yy * 0.1, np.zeros_like(xx)], -1).reshape(-1, 3).astype(np.float64)
    for xyz in (_sphere(5000), _sphere(20_000, seed=1) * 1e3 + 1e6, plane, box):
        assert G.robust_core(xyz).all()
    assert G.robust_core(np.array([[0.0, 0, 0]] * 40 + [[1e6, 0, 0]] * 9)).all()  # under 50 points: all kept


def test_robust_core_leaves_out_exactly_the_far_strays():
    rng = np.random.default_rng(3)
    surface = _sphere(5000)
    d = rng.normal(size=(5, 3))
    far = 50 * 2 * np.sqrt(3) * d / np.linalg.norm(d, axis=1, keepdims=True)  # 50 of the sphere's diagonals off
    xyz = np.concatenate([surface[:2000], far, surface[2000:]])
    core = G.robust_core(xyz)
    assert core.dtype == bool and core.shape == (5005,)
    np.testing.assert_array_equal(np.flatnonzero(~core), np.arange(2000, 2005))
    np.testing.assert_array_equal(G.robust_core(torch.from_numpy(xyz).float()), core)  # a tensor: the same mask
    big = np.concatenate([_sphere(60_000, seed=2), far])  # a seeded sample of a larger cloud: the same rule
    np.testing.assert_array_equal(np.flatnonzero(~G.robust_core(big)), np.arange(60_000, 60_005))
