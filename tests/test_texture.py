"""Textures (pointstyle.texture): an atlas when a mesh has none, samples at texel density, a bake that bleeds."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import pointstyle as ps
from pointstyle import errors
from pointstyle import mesh as M
from pointstyle import texture as T
from pointstyle.io import as_cloud, load_mesh, save

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("xatlas")


def _box() -> M.Mesh:
    """A unit cube of 12 triangles, no UVs, grey vertex colours."""
    b = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return M.Mesh(np.asarray(b.vertices, np.float64), np.asarray(b.faces, np.int64),
                  vertex_rgb=np.full((len(b.vertices), 3), 0.5))


def _stripes(x: np.ndarray, period: float = 0.125) -> np.ndarray:
    """Red / blue stripes across x + 0.5 y + 0.25 z: far finer than the cube's triangles."""
    phase = np.mod((x[:, 0] + 0.5 * x[:, 1] + 0.25 * x[:, 2]) / period, 1.0)
    return np.where((phase < 0.5)[:, None], [0.9, 0.1, 0.1], [0.1, 0.1, 0.9])


def _smooth(x: np.ndarray) -> np.ndarray:
    return (x + 0.5).clip(0, 1)


def _read_back(mesh: M.Mesh, n: int = 40_000, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Dense samples of a textured mesh: positions and colours read through its UVs (bilinear)."""
    s = mesh.sample(n, seed=seed)
    return s.cloud.xyz.double().numpy(), s.cloud.rgb.double().numpy()


def _baked(mesh: M.Mesh, colour, size: int) -> M.Mesh:
    samples = T.texel_samples(mesh, T.atlas_for(mesh, size))
    tex = samples.texture(colour(samples.cloud.xyz.double().numpy()))
    return mesh.with_(corner_uv=samples.atlas.corner_uv, texture=tex, vertex_rgb=None)


# ---------------------------------------------------------------------------- the atlas
def test_a_mesh_without_uvs_gets_an_xatlas_atlas_at_the_size_asked():
    box = _box()
    a = T.atlas_for(box, 128)
    assert a.source == "xatlas" and a.note == "" and a.charts >= 1
    assert max(a.shape) == 128 and a.corner_uv.shape == (12, 3, 2)
    assert a.corner_uv.min() >= 0 and a.corner_uv.max() <= 1
    assert T.uv_problem(box.with_(corner_uv=a.corner_uv)) == ""  # no chart overlaps another


def test_a_usable_uv_map_is_kept_and_a_wrapping_or_overlapping_one_is_replaced_and_said():
    g = np.linspace(0, 1, 5)
    xx, yy = np.meshgrid(g, g)
    v = np.stack([xx.ravel(), yy.ravel(), np.zeros(25)], 1)
    idx = np.arange(25).reshape(5, 5)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    plane = M.Mesh(v, f, corner_uv=v[:, :2][f])
    own = T.atlas_for(plane, 64)
    assert own.source == "mesh" and own.shape == (64, 64) and np.array_equal(own.corner_uv, plane.corner_uv)
    tiled = plane.with_(corner_uv=3.0 * plane.corner_uv)  # a tiling UV map: one texel in nine places
    new = T.atlas_for(tiled, 64)
    assert new.source == "xatlas" and "outside [0, 1]" in new.note
    mirrored = plane.with_(corner_uv=np.stack([np.abs(2 * plane.corner_uv[..., 0] - 1), plane.corner_uv[..., 1]], -1))
    new = T.atlas_for(mirrored, 64)  # the two halves share their texels
    assert new.source == "xatlas" and "overlap" in new.note
    with pytest.warns(UserWarning, match="outside"):
        r = ps.stylize(tiled, as_cloud(np.random.default_rng(0).random((500, 6)), "s"), method="reinhard",
                       mesh_colours="texture", texture_size=64)
    assert r.info["mesh"]["atlas"] == "xatlas" and "outside" in r.info["mesh"]["atlas_note"]
    assert r.mesh.texture.mean() > 0.05  # coloured, never a black texture


@pytest.mark.parametrize("size", [0, 15, 100_000, 2.5, True, "512"])
def test_a_texture_size_out_of_range_is_a_named_error(size):
    with pytest.raises(errors.ConfigError, match="texture_size must be an integer from 16 to 8192"):
        ps.StyleConfig(mesh_colours="texture", texture_size=size)


# ---------------------------------------------------------------------------- texel samples and the bake
def test_texel_samples_are_one_per_covered_texel_and_lie_on_the_surface():
    box = _box()
    s = T.texel_samples(box, T.atlas_for(box, 96))
    h, w = s.atlas.shape
    assert len(np.unique(s.texel)) == len(s.texel) == len(s.cloud) and s.texel.max() < h * w
    x = s.cloud.xyz.double().numpy()
    assert np.abs(np.abs(x).max(1) - 0.5).max() < 1e-9  # on the cube's faces
    uv_area = T._uv_area(s.atlas.corner_uv).sum() * h * w  # the charts' area in texels
    assert abs(len(s.cloud) - uv_area) < 0.05 * uv_area  # about one sample per texel covered
    np.testing.assert_allclose(s.cloud.normals.double().numpy(), M.face_normals(box.vertices, box.faces)[s.face])


def test_a_texture_holds_a_pattern_finer_than_a_triangle_where_vertex_colours_cannot(tmp_path):
    box = _box()
    baked = _baked(box, _stripes, 256)
    path = save(baked, tmp_path / "box.glb")
    back = M.as_mesh(load_mesh(path), "back")
    assert back.texture is not None and back.texture.shape[:2] == baked.texture.shape[:2]
    x, rgb = _read_back(back)
    want = _stripes(x)
    phase = np.mod((x[:, 0] + 0.5 * x[:, 1] + 0.25 * x[:, 2]) / 0.125, 0.5) / 0.5
    inner = (phase > 0.15) & (phase < 0.85)  # away from the stripes' edges
    assert (np.abs(rgb - want).max(1) < 0.1)[inner].mean() > 0.99
    samples = box.sample(20_000, seed=0)  # the same pattern carried to the cube's 8 (24) vertices
    vertex = box.with_(vertex_rgb=samples.carry_back(_stripes(samples.cloud.xyz.double().numpy())))
    xv, rgbv = _read_back(vertex)
    assert (np.abs(rgbv - _stripes(xv)).max(1) < 0.1)[inner].mean() < 0.3


def test_no_seam_and_no_background_at_chart_borders_even_at_coarser_mip_levels():
    """A smooth colour of the position, baked and read back through the UVs: continuous across every
    seam of the atlas, and still so when the texture is box-filtered by 2 and by 4 (as mip-maps are)."""
    box = _box()
    baked = _baked(box, _smooth, 128)
    x, rgb = _read_back(baked)
    assert np.abs(rgb - _smooth(x)).max() < 0.03
    # at 32 texels a chart's border texels matter: they hold the colour of the surface at the chart's
    # edge (p99 0.093), not the nearest texel inside's (0.165)
    xs, rgbs = _read_back(_baked(box, _smooth, 32), 100_000)
    assert np.percentile(np.abs(rgbs - _smooth(xs)).max(1), 99) < 0.12
    tex = baked.texture
    for k in (2, 4):
        h, w = (tex.shape[0] // k) * k, (tex.shape[1] // k) * k
        mip = tex[:h, :w].reshape(h // k, k, w // k, k, 3).mean((1, 3))
        lookup = M._texture_lookup(mip, np.einsum("nk,nkd->nd", *_uv_of(baked, x)))
        assert np.abs(lookup - _smooth(x)).max() < 0.03 * k  # a coarser level blurs, pulls in no background


def _uv_of(mesh: M.Mesh, x: np.ndarray):
    import igl

    _, face, closest = igl.point_mesh_squared_distance(x, mesh.vertices, mesh.faces)
    bary = M.igl_barycentric(closest, mesh.vertices[mesh.faces[face]])
    return bary, mesh.corner_uv[face]


# ---------------------------------------------------------------------------- through stylize and save
def test_stylize_with_texture_on_a_mesh_without_uvs_writes_textured_glb_and_obj(tmp_path):
    box = _box()
    style = as_cloud(np.concatenate([np.random.default_rng(0).random((800, 3)),
                                     np.tile([0.9, 0.2, 0.1], (800, 1))], 1), "s")
    r = ps.stylize(box, style, method="reinhard", mesh_colours="texture", texture_size=128)
    info = r.info["mesh"]
    assert info["atlas"] == "xatlas" and max(info["texture"]) == 128 and info["samples"] == len(r.cloud)
    assert isinstance(r.mesh, M.Mesh) and r.mesh.texture.shape[:2] == tuple(info["texture"])
    assert np.array_equal(r.mesh.faces, box.faces) and np.array_equal(r.mesh.vertices, box.vertices)
    glb = trimesh.load(save(r.mesh, tmp_path / "box.glb"), force="mesh")
    assert isinstance(glb.visual, trimesh.visual.texture.TextureVisuals)
    image = glb.visual.material.baseColorTexture
    assert image.size == (info["texture"][1], info["texture"][0])
    save(r.mesh, tmp_path / "box.obj")
    assert (tmp_path / "box.mtl").exists() and (tmp_path / "box.png").exists()
    # the colours went into the texture: the result's samples read back through it
    x, rgb = _read_back(M.as_mesh(load_mesh(tmp_path / "box.obj"), "b"), 5000)
    assert np.abs(rgb.mean(0) - r.cloud.rgb.double().numpy().mean(0)).max() < 0.02
    scores = ps.evaluate_result(box, style, r)  # scored on the texel samples it ran on
    assert scores["palette"] >= 0


def test_the_optimiser_stylises_a_low_poly_mesh_at_texel_resolution():
    sphere = trimesh.creation.icosphere(subdivisions=1)  # 42 vertices
    g = np.linspace(0, 1, 48)
    stripes = np.where((np.mod(g * 6, 1) < 0.5)[None, :, None], [0.9, 0.8, 0.1], [0.1, 0.2, 0.7])
    stripes = np.broadcast_to(stripes, (48, 48, 3)).copy()
    r = ps.stylize(sphere, stripes, steps=15, mesh_colours="texture", progress=False, seed=0)
    assert r.info["mesh"]["samples"] >= 10_000 > 42  # texel samples, not the vertices
    assert r.history[-1] < 0.9 * r.history[0]  # the loss fell
    x, rgb = _read_back(M.as_mesh(r.mesh, "r"), 20_000)
    yellow = (rgb[:, 0] > 0.5) & (rgb[:, 2] < 0.5)
    blue = (rgb[:, 2] > 0.45) & (rgb[:, 0] < 0.45)
    assert yellow.mean() > 0.1 and blue.mean() > 0.1  # both of the style's colours, on a 42-vertex sphere


def test_split_at_seams_keeps_the_vertices_first_and_one_uv_per_vertex():
    box = _box()
    m = box.with_(corner_uv=T.atlas_for(box, 64).corner_uv)
    v, f, uv = m.split_at_seams()
    assert np.array_equal(v[:len(box.vertices)], box.vertices) and len(v) > len(box.vertices)
    np.testing.assert_array_equal(uv[f], m.corner_uv)  # every corner keeps its UV
    np.testing.assert_array_equal(v[f], box.vertices[box.faces])  # and its position
    pairs = {(int(a), tuple(b)) for a, b in zip(box.faces.ravel(), m.corner_uv.reshape(-1, 2))}
    assert len(v) == len(pairs)


def test_degenerate_and_non_manifold_faces_still_bake():
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1], [0.2, 0.2, 0]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [0, 1, 5], [2, 2, 5]])  # three faces on edge 0-1; one of area 0
    m = M.Mesh(v, f, vertex_rgb=np.tile([0.2, 0.6, 0.3], (6, 1)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = ps.stylize(m, as_cloud(np.random.default_rng(0).random((500, 6)), "s"), method="reinhard",
                       mesh_colours="texture", texture_size=64)
    assert r.mesh.texture.shape[:2] == tuple(r.info["mesh"]["texture"])
    assert not (r.mesh.texture == 0).all(-1).any()  # no black texel anywhere: the gaps are bled


def test_a_mesh_xatlas_refuses_is_a_named_input_error(monkeypatch):
    import xatlas

    class Refusing:
        def add_mesh(self, *a, **k):
            raise RuntimeError("AddMesh: index out of range")  # what the binding raises on a refused mesh

    monkeypatch.setattr(xatlas, "Atlas", Refusing)
    with pytest.raises(errors.InputError, match="content: xatlas cannot make a UV atlas of this mesh"):
        T.atlas_for(_box(), 64)


def test_an_obj_file_whose_uvs_tile_is_given_a_new_atlas_not_a_black_texture(tmp_path):
    """An OBJ as shared assets come: ``vt`` in [0, 4] (a tiling texture), no material."""
    b = trimesh.creation.box()
    v = np.asarray(b.vertices)
    uv = 2.0 + 2.0 * v[:, :2]  # in [1, 3]
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"vt {a} {c}" for a, c in uv]
    lines += [f"f {i + 1}/{i + 1} {j + 1}/{j + 1} {k + 1}/{k + 1}" for i, j, k in b.faces]
    p = tmp_path / "tiled.obj"
    p.write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning, match="outside \\[0, 1\\]"):
        r = ps.stylize(str(p), as_cloud(np.random.default_rng(0).random((500, 6)), "s"), method="reinhard",
                       mesh_colours="texture", texture_size=64)
    assert r.info["mesh"]["atlas"] == "xatlas"
    back = M.as_mesh(r.mesh, "r")
    assert back.corner_uv.min() >= 0 and back.corner_uv.max() <= 1
    _, rgb = _read_back(back, 3000)
    assert rgb.mean() > 0.05 and not (rgb == 0).all(1).any()  # the reinhard colours, never black
