"""Meshes in, meshes out, and the objects users hold (pointstyle.mesh, io.as_cloud / as_mesh / save).

Run with ``-s`` to see the input-kind table (what each kind gives back).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import pointstyle as ps
from pointstyle import PointCloud, errors
from pointstyle import mesh as M
from pointstyle.io import MESH_SAVE_EXTS, as_cloud, as_mesh, is_mesh_input, load_mesh, save

trimesh = pytest.importorskip("trimesh")
o3d = pytest.importorskip("open3d")
ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------- fixtures
def _sphere(subdivisions: int = 2):
    """An icosphere whose vertex colours vary with position (red along x, green along y)."""
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(m.vertices)
    rgb = np.stack([(v[:, 0] + 1) / 2, (v[:, 1] + 1) / 2, np.full(len(v), 0.3)], 1)
    rgba = np.full((len(v), 4), 255, dtype=np.uint8)
    rgba[:, :3] = np.round(rgb * 255)
    m.visual.vertex_colors = rgba
    return m


def _textured_plane(n: int = 9):
    """A flat n x n grid with a UV map and a 16 x 16 red / blue checker texture."""
    from PIL import Image

    g = np.linspace(0, 1, n)
    xx, yy = np.meshgrid(g, g)
    v = np.stack([xx.ravel(), yy.ravel(), np.zeros(n * n)], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    check = ((np.arange(16)[:, None] // 4 + np.arange(16)[None, :] // 4) % 2).astype(bool)
    img = np.where(check[..., None], [220, 30, 30], [30, 30, 220]).astype(np.uint8)
    image = Image.fromarray(img)
    visual = trimesh.visual.TextureVisuals(uv=v[:, :2].copy(), image=image)
    return trimesh.Trimesh(v, f, visual=visual, process=False)


def _o3d_mesh(tm):
    om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(tm.vertices)),
                                   o3d.utility.Vector3iVector(np.asarray(tm.faces, dtype=np.int32)))
    om.vertex_colors = o3d.utility.Vector3dVector(np.asarray(tm.visual.vertex_colors)[:, :3] / 255.0)
    return om


def _cloud_array(n: int = 400, seed: int = 0) -> np.ndarray:
    """(n, 9): points on a unit sphere, rgb from position, normals = positions."""
    x = np.random.default_rng(seed).normal(size=(n, 3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.concatenate([x, (x + 1) / 2, x], 1)


# ---------------------------------------------------------------------------- the input-kind table
def _kinds(tmp: Path) -> list[tuple[str, object, int, bool, str]]:
    """``(name, object, expected point count from as_cloud, colours kept, mesh kind back or "")``."""
    sphere = _sphere()
    arr = _cloud_array()
    cloud = PointCloud.create(arr[:, :3], arr[:, 6:], arr[:, 3:6])
    ply = save(cloud, tmp / "cloud.ply")
    mesh_ply = save(sphere, tmp / "mesh.ply")
    mesh_obj = save(sphere, tmp / "mesh.obj")
    o3d_pc = cloud.to_open3d()
    tm_pc = cloud.to_trimesh()
    return [
        ("PointCloud", cloud, 400, True, ""),
        ("path: cloud .ply", str(ply), 400, True, ""),
        ("path: mesh .ply (faces)", str(mesh_ply), 10000, True, "Trimesh"),
        ("path: mesh .obj", mesh_obj, 10000, True, "Trimesh"),
        ("numpy (N, 3) xyz", arr[:, :3], 400, False, ""),
        ("numpy (N, 6) xyz rgb", arr[:, :6], 400, True, ""),
        ("numpy (N, 9) xyz rgb normals", arr, 400, True, ""),
        ("torch (N, 6) xyz rgb", torch.from_numpy(arr[:, :6]).float(), 400, True, ""),
        ("torch (N, 9)", torch.from_numpy(arr), 400, True, ""),
        ("open3d PointCloud", o3d_pc, 400, True, ""),
        ("open3d TriangleMesh", _o3d_mesh(sphere), 10000, True, "TriangleMesh"),
        ("trimesh PointCloud", tm_pc, 400, True, ""),
        ("trimesh Trimesh (vertex colours)", sphere, 10000, True, "Trimesh"),
        ("trimesh Trimesh (texture, UV)", _textured_plane(), 10000, True, "Trimesh"),
        ("pointstyle Mesh", M.Mesh.from_trimesh(sphere), 10000, True, "Mesh"),
    ]


def test_every_input_kind_and_what_comes_back(tmp_path, capsys):
    rows = []
    style = PointCloud.create(*(np.asarray(t) for t in (_cloud_array(300, 1)[:, :3], _cloud_array(300, 1)[:, 6:])),
                              np.tile([0.9, 0.8, 0.1], (300, 1)))
    for name, obj, n, coloured, mesh_kind in _kinds(tmp_path):
        c = as_cloud(obj, "content")
        assert isinstance(c, PointCloud) and len(c) == n, name
        grey = bool(torch.allclose(c.rgb, torch.full_like(c.rgb, 0.5)))
        assert grey != coloured, f"{name}: colours {'lost' if coloured else 'invented'}"
        assert is_mesh_input(obj) == bool(mesh_kind), name
        r = ps.stylize(obj, style, method="reinhard", mesh_samples=2000)  # closed form: fast
        back = type(r.mesh).__name__ if r.mesh is not None else ""
        assert back == mesh_kind, f"{name}: result.mesh is {back or None}, expected {mesh_kind or None}"
        if r.mesh is not None:
            m = as_mesh(r.mesh, "result")
            src = as_mesh(obj, "content")
            assert len(m.vertices) == len(src.vertices) and np.array_equal(m.faces, src.faces), name
            assert m.vertex_rgb is not None and not np.allclose(m.vertex_rgb, 0.5), name
            assert len(r.cloud) == max(2000, len(src.vertices))
        else:
            assert len(r.cloud) == n
        assert isinstance(r.cloud.to_open3d(), o3d.geometry.PointCloud)
        assert isinstance(r.cloud.to_trimesh(), trimesh.PointCloud)
        rows.append(f"| {name} | {type(obj).__name__} | {len(c)} points, {'colours kept' if coloured else 'grey'} | "
                    f"{back or '-'} |")
    with capsys.disabled():
        print("\n| input | type | as_cloud gives | stylize: result.mesh |\n|---|---|---|---|\n" + "\n".join(rows))


# ---------------------------------------------------------------------------- save round trips
@pytest.mark.parametrize("ext", MESH_SAVE_EXTS)
def test_mesh_round_trip_keeps_faces_vertex_order_and_colours(tmp_path, ext):
    m = _sphere()
    p = save(m, tmp_path / f"m{ext}")
    back = load_mesh(p)
    assert np.array_equal(back.faces, m.faces)
    np.testing.assert_allclose(back.vertices, m.vertices, atol=1e-6)  # PLY / GLB hold float32
    assert back.visual.kind == "vertex"
    np.testing.assert_array_equal(back.visual.vertex_colors, m.visual.vertex_colors)
    om = _o3d_mesh(m)  # an open3d mesh saves the same
    save(om, tmp_path / f"o{ext}")
    assert np.array_equal(load_mesh(tmp_path / f"o{ext}").faces, m.faces)
    assert sorted(os.listdir(tmp_path)) == sorted([f"m{ext}", f"o{ext}"]), "no temporary file left"


@pytest.mark.parametrize("ext", [".obj", ".glb"])
def test_textured_mesh_round_trip(tmp_path, ext):
    m = _textured_plane()
    save(m, tmp_path / f"t{ext}")
    if ext == ".obj":
        assert sorted(os.listdir(tmp_path)) == ["t.mtl", "t.obj", "t.png"]
    back = M.Mesh.from_trimesh(load_mesh(tmp_path / f"t{ext}"))
    assert back.texture is not None and back.corner_uv is not None
    assert np.array_equal(back.faces, m.faces)
    src = M.Mesh.from_trimesh(m)
    face = np.arange(len(m.faces))
    bary = np.full((len(face), 3), 1 / 3)
    np.testing.assert_allclose(back.colours_at(face, bary), src.colours_at(face, bary), atol=2 / 255)


def test_save_refuses_what_it_cannot_write(tmp_path):
    cloud = as_cloud(_cloud_array(), "c")
    with pytest.raises(errors.OutputFormatError, match="c.obj"):
        save(cloud, tmp_path / "c.obj")  # a cloud has no faces
    with pytest.raises(errors.OutputFormatError, match="m.pcd"):
        save(_sphere(), tmp_path / "m.pcd")
    save(_sphere(), tmp_path / "m.glb")
    with pytest.raises(errors.OutputExistsError):
        save(_sphere(), tmp_path / "m.glb")
    with pytest.raises(errors.InputTypeError, match="cloud must be a PointCloud or a mesh"):
        save({"not": "a mesh"}, tmp_path / "x.ply")
    assert os.listdir(tmp_path) == ["m.glb"]


# ---------------------------------------------------------------------------- colours carried back
def test_splatting_carries_a_smooth_colour_field_back_to_the_vertices():
    m = M.as_mesh(_sphere(3), "m")
    s = m.sample(8000, seed=1)
    x = s.cloud.xyz.double().numpy()
    rgb = np.stack([(x[:, 0] + 1) / 2, (x[:, 2] + 1) / 2, np.full(len(x), 0.5)], 1)  # a new field on the samples
    back = s.carry_back(rgb)
    v = m.vertices
    want = np.stack([(v[:, 0] + 1) / 2, (v[:, 2] + 1) / 2, np.full(len(v), 0.5)], 1)
    assert np.abs(back - want).max() < 0.06 and np.abs(back - want).mean() < 0.02
    few = m.sample(50, seed=0)  # most vertices get no sample: nearest-sample fallback, nothing left black
    np.testing.assert_allclose(few.carry_back(np.full((50, 3), 0.7)), 0.7, atol=1e-12)


def test_a_textured_result_keeps_the_meshs_own_atlas_at_its_texture_size():
    """A mesh whose UV map is usable keeps it (the texel bake itself: tests/test_texture.py)."""
    r = ps.stylize(_textured_plane(), as_cloud(_cloud_array(), "s"), method="reinhard", mesh_colours="texture")
    assert isinstance(r.mesh.visual, trimesh.visual.texture.TextureVisuals)
    assert r.info["mesh"]["texture"] == [16, 16] and r.info["mesh"]["atlas"] == "mesh"
    np.testing.assert_allclose(np.asarray(r.mesh.visual.uv), np.asarray(_textured_plane().visual.uv))


def test_a_mesh_stylised_keeps_faces_and_vertex_order_and_its_colours_change():
    m = _sphere(2)
    style = as_cloud(np.concatenate([_cloud_array(3000, 2)[:, :3], np.tile([0.1, 0.2, 0.9], (3000, 1))], 1), "s")
    r = ps.stylize(m, style, steps=2, mesh_samples=600, network="patch", progress=False)
    assert isinstance(r.mesh, trimesh.Trimesh)
    assert np.array_equal(r.mesh.faces, m.faces)
    assert np.array_equal(r.mesh.vertices, m.vertices)  # colours only: positions untouched, same order
    before = np.asarray(m.visual.vertex_colors)[:, :3].astype(int)
    after = np.asarray(r.mesh.visual.vertex_colors)[:, :3].astype(int)
    assert np.abs(after - before).mean() > 10
    assert r.info["mesh"]["samples"] == 600 and len(r.cloud) == 600
    score = ps.evaluate_result(m, style, r)  # the same samples are scored
    grey = ps.evaluate_result(m, style, PointCloud(r.cloud.xyz, r.cloud.normals, torch.full_like(r.cloud.rgb, 0.5)))
    assert score["palette"] < grey["palette"]  # the stylised samples are nearer the style's blue than grey


# ---------------------------------------------------------------------------- offsets on a mesh
def test_offsets_move_vertices_along_normals_smoothly_without_flips():
    m = trimesh.creation.icosphere(subdivisions=3)  # watertight, 642 vertices
    style = as_cloud(_cloud_array(3000, 3)[:, :6], "s")
    kw = dict(steps=6, mesh_samples=1500, network="patch", offsets=True, progress=False, seed=0)
    r = ps.stylize(m, style, **kw)
    info = r.info["mesh"]
    assert info["flipped_faces"]["after"] == 0
    assert info["self_intersections"] == {"before": 0, "after": 0, "added": 0}
    assert info["watertight"] == {"before": True, "after": True} and r.mesh.is_watertight
    assert np.array_equal(r.mesh.faces, m.faces)
    d = r.vertex_offsets
    length = np.linalg.norm(d, axis=1)
    assert length.max() > 1e-3 * 2.0  # the diagonal is 2 (a unit sphere): the heights move
    n = M.vertex_normals(m.vertices, m.faces)
    cos = np.abs((d * n).sum(1)) / np.maximum(length, 1e-300)
    assert cos.min() > 0.98, cos.min()  # along the normals (the normal displacement is smoothed, a few degrees)
    np.testing.assert_allclose(np.asarray(r.mesh.vertices), m.vertices + d, atol=1e-12)
    # smooth: relative Laplacian energy far below that of random heights along the normals
    e_reg = M.laplacian_energy(m.vertices, m.faces, d) / float((d ** 2).sum(1).mean())
    noise = np.random.default_rng(0).normal(size=(len(n), 1)) * n
    e_noise = M.laplacian_energy(m.vertices, m.faces, noise) / float((noise ** 2).sum(1).mean())
    assert e_reg < 0.01 * e_noise, (e_reg, e_noise)
    # the samples sit on the displaced mesh
    import igl

    d2 = igl.point_mesh_squared_distance(r.cloud.xyz.double().numpy(), np.asarray(r.mesh.vertices),
                                         np.asarray(r.mesh.faces, dtype=np.int64))[0]
    assert np.sqrt(d2).max() < 1e-6


def _slivered_sphere(every: int = 3, w: float = 0.02):
    """An icosphere (subdivisions 2) with every ``every``-th face split at a point near one of its
    edges: two slivers each (quality ~0.02), as in pyvista's ant; watertight, 269 vertices."""
    m = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    keep, extra_v, extra_f = [], [], []
    for i, (a, b, c) in enumerate(f):
        if i % every:
            keep.append((a, b, c))
            continue
        k = len(v) + len(extra_v)
        extra_v.append((0.5 - w / 2) * v[a] + (0.5 - w / 2) * v[b] + w * v[c])
        extra_f += [(a, b, k), (b, c, k), (c, a, k)]
    return trimesh.Trimesh(np.vstack([v, extra_v]), np.array(keep + extra_f), process=False)


def test_offsets_on_a_mesh_with_slivers_take_the_style_and_move():
    """Issue 14: with one height per vertex regularised by the cotangent-Laplacian energy, the joint
    L-BFGS stalled on meshes with slivers (pyvista's ant; here 5.91 -> 5.57 in 8 steps, heights
    0.0003 of the diagonal, while colours alone reach 1.19). The offsets run must now lower the
    style loss as much as colours alone, move the heights, and still flip nothing."""
    m = _slivered_sphere()
    assert m.is_watertight
    style = as_cloud(_cloud_array(3000, 3)[:, :6], "s")
    kw = dict(steps=8, mesh_samples=2000, network="patch", progress=False, seed=0)
    r = ps.stylize(m, style, offsets=True, **kw)
    # colours alone on the same single stage over every sample (offsets turn the coarse-to-fine stages off)
    colours = ps.stylize(m, style, detail_sample=False, pyramid=(1,), pyramid_steps=(1.0,), **kw)

    def style_loss(res):
        return sum(v for k, v in res.losses.items() if k.startswith("style/") or k == "palette")

    assert r.history[-1] < 0.4 * r.history[0], r.history
    assert style_loss(r) < 1.1 * style_loss(colours), (style_loss(r), style_loss(colours))
    info = r.info["mesh"]
    assert info["offset_max_over_diagonal"] > 0.005, info["offset_max_over_diagonal"]
    assert info["offset_scale"] == 1.0  # no back-off was needed
    assert info["flipped_faces"]["after"] == 0
    assert info["self_intersections"]["added"] == 0
    assert info["watertight"] == {"before": True, "after": True}


def test_flips_and_self_intersections_are_counted():
    m = trimesh.creation.icosphere(subdivisions=1)
    v = np.asarray(m.vertices)
    assert M.flipped_faces(v, v, m.faces) == 0
    assert M.flipped_faces(v, v * 2.0 + 1.0, m.faces) == 0  # scaling and translation flip nothing
    pushed = v.copy()
    pushed[0] *= -1.0  # one vertex through the sphere: its faces fold over
    assert M.flipped_faces(v, pushed, m.faces) > 0
    a = trimesh.creation.icosphere(subdivisions=1)
    b = a.copy()
    b.apply_translation([1.0, 0, 0])
    two = trimesh.util.concatenate([a, b])
    assert M.self_intersections(two.vertices, two.faces) > 0
    assert M.self_intersections(a.vertices, a.faces) == 0
    b.apply_translation([3.0, 0, 0])
    apart = trimesh.util.concatenate([a, b])
    assert M.self_intersections(apart.vertices, apart.faces) == 0
    assert M.is_watertight(a.vertices, a.faces) and not M.is_watertight(a.vertices, a.faces[1:])
    # the Laplacian energy: zero for a translation, positive for noise
    assert M.laplacian_energy(v, m.faces, np.tile([0.1, 0.2, 0.3], (len(v), 1))) < 1e-20
    assert M.laplacian_energy(v, m.faces, np.random.default_rng(0).normal(size=v.shape)) > 0.1


# ---------------------------------------------------------------------------- bad objects
@pytest.mark.parametrize("bad, kind, words", [
    (np.zeros((10, 4)), errors.InputError, ["content", "(10, 4)", "(N, 3), (N, 6) or (N, 9)"]),
    (np.zeros((10, 3, 2)), errors.InputTypeError, ["content", "(10, 3, 2)"]),
    (np.full((10, 6), np.nan), errors.NonFiniteError, ["content", "NaN"]),
    (torch.full((10, 3), float("nan")), errors.NonFiniteError, ["content", "NaN"]),
    (lambda: trimesh.Trimesh(np.random.default_rng(0).random((8, 3)), np.zeros((0, 3), int), process=False),
     errors.InputError, ["content", "no faces"]),
    (lambda: o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.random.default_rng(0).random((8, 3))),
                                       o3d.utility.Vector3iVector(np.zeros((0, 3), np.int32))),
     errors.InputError, ["content", "no faces"]),
    (lambda: trimesh.Trimesh(np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), [[0, 1, 2]], process=False),
     errors.NonFiniteError, ["content", "NaN"]),
    ({"xyz": 1}, errors.InputTypeError, ["content", "dict"]),
])
def test_bad_objects_are_named(bad, kind, words):
    obj = bad() if callable(bad) else bad
    style = as_cloud(_cloud_array(), "style")
    for call in (lambda: as_cloud(obj, "content"), lambda: ps.stylize(obj, style, method="reinhard")):
        with pytest.raises(kind) as exc:
            call()
        for w in words:
            assert w in str(exc.value), (w, str(exc.value))


def test_a_mesh_file_without_faces_is_named(tmp_path):
    p = tmp_path / "flat.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(errors.FileFormatError, match="flat.obj"):
        load_mesh(p)


# ---------------------------------------------------------------------------- command line
def test_cli_mesh_in_gives_mesh_out(tmp_path):
    src = save(_sphere(), tmp_path / "in.off")
    style = save(as_cloud(_cloud_array(), "s"), tmp_path / "style.ply")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "out.glb"
    run = subprocess.run([sys.executable, "-m", "pointstyle.apps.cli", "transfer", str(src), str(style), "-o", str(out),
                          "--method", "reinhard", "--points", "1000", "--quiet"], capture_output=True, text=True,
                         env=env)
    assert run.returncode == 0, run.stderr
    back = load_mesh(out)
    assert np.array_equal(back.faces, _sphere().faces) and back.visual.kind == "vertex"
    bad = subprocess.run([sys.executable, "-m", "pointstyle.apps.cli", "transfer", str(style), str(style), "-o",
                          str(tmp_path / "c.obj"), "--quiet"], capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and "point cloud" in bad.stderr and not (tmp_path / "c.obj").exists()


@pytest.mark.slow
def test_mixin_example_on_meshes_keeps_the_surface_watertight(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "mixin.py"), "--mesh", "--steps", "1",
                          "--weights=8", "--out", str(tmp_path / "mx")], capture_output=True, text=True, env=env,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    import json

    rec = json.loads((tmp_path / "mx" / "mixin_mesh.json").read_text())["results"]["2^8"]
    assert rec["watertight"] == {"before": True, "after": True} and rec["flipped_faces"]["after"] == 0
    back = load_mesh(tmp_path / "mx" / "mixin_2^8.ply")
    assert back.is_watertight and len(back.faces) == 5120


# ---------------------------------------------------------------------------- the back-off of offsets
def _dent(scale: float = 1.5):
    """An icosphere and offsets that push one vertex through the middle (its faces flip at full length)."""
    m = trimesh.creation.icosphere(subdivisions=2)
    v = np.asarray(m.vertices, dtype=np.float64)
    offsets = np.zeros_like(v)
    offsets[0] = -scale * v[0]
    return v, np.asarray(m.faces), offsets


def test_back_off_keeps_the_largest_halving_that_flips_nothing():
    v, f, offsets = _dent()
    assert M.flipped_faces(v, v + offsets, f) > 0
    kept = M.back_off(v, f, offsets)
    assert 0 < kept.scale < 1 and np.log2(kept.scale) == int(np.log2(kept.scale))  # a power of two
    assert M.flipped_faces(v, v + kept.scale * offsets, f) == 0  # this one flips nothing
    assert M.flipped_faces(v, v + 2 * kept.scale * offsets, f) > 0  # the one before it did
    np.testing.assert_array_equal(kept.vertices, v + kept.scale * offsets)
    assert kept.flipped == 0 and kept.added == 0 and kept.pairs_before == kept.pairs_after == set()
    info = kept.summary(v, f, kept.scale * offsets)
    assert info["offset_scale"] == kept.scale and info["flipped_faces"] == {"before": 0, "after": 0}
    assert info["watertight"] == {"before": True, "after": True}
    assert info["offset_max_over_diagonal"] == pytest.approx(
        np.linalg.norm(kept.scale * offsets[0]) / np.linalg.norm(v.max(0) - v.min(0)))
    small = 1e-3 * offsets  # an offset that flips nothing is kept whole
    assert M.back_off(v, f, small).scale == 1.0


def test_back_off_keeps_nothing_when_every_halving_flips(monkeypatch):
    v, f, offsets = _dent()
    monkeypatch.setattr(M, "flipped_faces", lambda before, after, faces: 0 if after is before else 1)
    kept = M.back_off(v, f, offsets)
    assert kept.scale == 0.0 and kept.vertices is not None
    np.testing.assert_array_equal(kept.vertices, v)


def test_back_off_refuses_a_self_intersection_the_offsets_add():
    """Two separate sheets: pushing one through the other adds intersecting face pairs; the back-off halves
    until it adds none (the sheets stay apart)."""
    a = trimesh.creation.box(extents=(1.0, 1.0, 0.1))
    b = a.copy()
    b.apply_translation((0.0, 0.0, 0.4))
    both = trimesh.util.concatenate([a, b])
    v, f = np.asarray(both.vertices), np.asarray(both.faces)
    offsets = np.zeros_like(v)
    offsets[len(a.vertices):, 2] = -0.4  # the upper box down onto the lower one
    assert M.new_self_intersections(set(), M.self_intersection_pairs(v + offsets, f), f)
    kept = M.back_off(v, f, offsets)
    assert 0 < kept.scale < 1 and kept.added == 0
    assert not M.new_self_intersections(set(), M.self_intersection_pairs(kept.vertices, f), f)


def test_stylize_backs_off_offsets_that_flip_faces(monkeypatch, stripes_factory):
    """A method that hands back flipping vertex offsets: stylize scales them back, moves the mesh and its
    samples by what it kept and records it."""
    from pointstyle import methods
    from pointstyle.config import StyleResult

    v, f, offsets = _dent()
    mesh = trimesh.Trimesh(v, f, process=False)

    def flipping(content, style, **_):
        return StyleResult(content, [], {}, 0.0, 0.0, "closed-form", vertex_offsets=offsets.copy())

    monkeypatch.setitem(methods._REGISTRY, "flipping", methods.Method("flipping", flipping, "test", settings=(),
                                                                      iterative=False))
    r = ps.stylize(mesh, stripes_factory(32, 8), method="flipping", mesh_samples=500)
    want = M.back_off(v, f, offsets)
    assert r.info["mesh"]["offset_scale"] == want.scale < 1
    np.testing.assert_allclose(r.vertex_offsets, want.scale * offsets)
    np.testing.assert_allclose(np.asarray(r.mesh.vertices), v + want.scale * offsets)
    samples = M.Mesh.from_trimesh(mesh, kind="trimesh").sample(500, seed=0)
    np.testing.assert_allclose(r.cloud.xyz.double().numpy(),
                               samples.cloud.xyz.double().numpy() + samples.matrix() @ (want.scale * offsets),
                               atol=1e-6)
    assert M.flipped_faces(v, np.asarray(r.mesh.vertices), f) == 0


def test_an_obj_with_uvs_and_no_material_bakes_at_full_size_not_into_trimeshs_placeholder(tmp_path):
    """trimesh gives an OBJ with ``vt`` lines and no material a 2 x 2 one-colour image; that is a flat colour,
    so the bake takes a size of its own, not 2 x 2 (four texels for the whole result)."""
    sph = trimesh.creation.icosphere(subdivisions=2)
    v = sph.vertices
    uv = np.stack([0.5 + np.arctan2(v[:, 1], v[:, 0]) / (2 * np.pi), 0.5 + np.arcsin(np.clip(v[:, 2], -1, 1)) / np.pi], 1)
    lines = [f"v {a} {b} {c}" for a, b, c in v] + [f"vt {a} {b}" for a, b in uv]
    lines += [f"f {i + 1}/{i + 1} {j + 1}/{j + 1} {k + 1}/{k + 1}" for i, j, k in sph.faces]
    p = tmp_path / "uv_only.obj"
    p.write_text("\n".join(lines) + "\n")
    raw = load_mesh(p)
    assert np.asarray(raw.visual.material.image).shape[:2] == (2, 2)  # what trimesh makes of it
    m = M.Mesh.from_trimesh(raw)
    assert m.texture is None and m.corner_uv is not None
    from pointstyle import texture as T

    atlas = T.atlas_for(m.check("m"))
    assert max(atlas.shape) == T.DEFAULT_SIZE  # (a new atlas: the sphere's UVs overlap where they wrap)
    assert atlas.source == "xatlas" and "overlap" in atlas.note, atlas.note
    r = ps.stylize(p, as_cloud(_cloud_array(), "s"), method="reinhard", mesh_colours="texture")
    assert min(r.info["mesh"]["texture"]) >= T.MIN_AUTO
    real = M.Mesh.from_trimesh(_textured_plane())  # a texture with content is still a texture, at its own size
    assert real.texture is not None and real.texture.shape[:2] == (16, 16)
