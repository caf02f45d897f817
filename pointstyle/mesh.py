"""Triangle meshes: what a mesh content goes through, in and out.

A mesh given to :func:`pointstyle.stylize` (a ``trimesh.Trimesh``, an
``open3d.geometry.TriangleMesh``, a :class:`Mesh` or a mesh file) is stylised
on **surface samples** and comes back as a mesh with the input's faces and
vertex order:

1. **Sampling.** ``max(mesh_samples, V)`` samples (``StyleConfig.mesh_samples``,
   default 10 000; ``V`` the vertex count), uniform over the area
   (``trimesh.sample.sample_surface``, seeded). Vertices alone are often far too
   sparse for the style (the ant of pyvista has 486), and they are not evenly
   spread; uniform samples are, and the style's spacing is set from them. Each
   sample keeps its face and barycentric coordinates; its colour is read from
   the mesh's texture (through the UV map), its vertex colours (interpolated) or
   face colours, else mid grey; its normal is its face's.
2. **Colours back to the vertices** (:meth:`MeshSamples.carry_back`):
   barycentric splatting. Each sample adds its colour to its face's three
   vertices with its barycentric weights; a vertex's colour is the weighted
   mean. Samples are uniform in area, so each carries the same area and the
   splat is area-weighted. A vertex that received no weight (only tiny faces
   around it) takes its nearest sample's colour.
3. **Or a texture** (``mesh_colours="texture"``): the mesh is stylised on one
   sample per texel of a UV atlas instead (its own, or one made by xatlas), and
   the colours are baked into it, so the result keeps the style's detail however
   few vertices the mesh has: :mod:`pointstyle.texture`.
4. **Offsets** (``offsets=True``) give each *vertex* a height along its normal
   (libigl ``per_vertex_normals``); that normal displacement is smoothed over
   the vertices within a few sample spacings (a Gaussian), and samples follow
   their face's vertices (barycentrically), so the optimised samples and the
   displaced mesh agree. The samples' displacement is regularised as a cloud's
   (its kNN graph), and a barrier keeps faces from folding
   (:class:`pointstyle.transfer.offsets.MeshOffsets` says why: the cotangent-Laplacian
   energy of :func:`smoothness_operator`, the first regulariser, stalled the
   optimisation on meshes with slivers; it stays as a measure,
   :func:`laplacian_energy`). After the run the displacement is scaled back
   (:func:`back_off`: halved up to 10 times) if it flips a face (:func:`flipped_faces`) or adds a
   self-intersecting pair of faces (:func:`self_intersection_pairs`; a mesh
   may come with some: pyvista's ant has 122, its legs through its body; those
   may slide onto the neighbouring faces, :func:`new_self_intersections`);
   ``result.info["mesh"]`` records both counts before and after, the pairs
   added, the scale kept and watertightness.

Everything here works in float64 numpy; libigl, trimesh and scipy do the
geometry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
import torch

from .cloud import PointCloud, precise_dtype
from .errors import InputError, InputTypeError, NonFiniteError

__all__ = ["Mesh", "MeshSamples", "is_mesh", "as_mesh", "sample_count", "vertex_normals", "smoothness_operator",
           "laplacian_energy", "flipped_faces", "self_intersections", "self_intersection_pairs", "new_self_intersections", "is_watertight", "face_normals", "back_off", "BackOff", "MESH_KINDS"]

#: what ``result.mesh`` is, by what was passed in: a ``trimesh.Trimesh`` for a trimesh mesh or a path,
#: an ``open3d.geometry.TriangleMesh`` for an open3d one, a :class:`Mesh` for a Mesh
MESH_KINDS = ("trimesh", "open3d", "mesh")

def _is_open3d(obj: Any, cls: str) -> bool:
    t = type(obj)
    return t.__module__.startswith("open3d") and t.__name__ == cls


@dataclass(eq=False)
class Mesh:
    """A triangle mesh with optional colours, as pointstyle holds it (float64 numpy).

    Attributes:
        vertices: ``(V, 3)`` positions.
        faces: ``(F, 3)`` vertex indices (int64).
        vertex_rgb: ``(V, 3)`` colours in [0, 1], or ``None``.
        face_rgb: ``(F, 3)`` colours in [0, 1], or ``None``.
        corner_uv: ``(F, 3, 2)`` texture coordinates of each face corner (v up), or ``None``.
        texture: ``(H, W, 3)`` image in [0, 1] (row 0 at the top), or ``None``.
        kind: what to give back (:data:`MESH_KINDS`).
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_rgb: Optional[np.ndarray] = None
    face_rgb: Optional[np.ndarray] = None
    corner_uv: Optional[np.ndarray] = None
    texture: Optional[np.ndarray] = None
    kind: str = "mesh"

    def check(self, name: str = "mesh") -> "Mesh":
        """Raise :class:`~pointstyle.errors.InputError` (naming ``name``) unless the mesh is usable."""
        v, f = self.vertices, self.faces
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
            raise InputError(f"{name}: vertices must have shape (V, 3) with V >= 3, got {tuple(v.shape)}")
        if not np.isfinite(v).all():
            raise NonFiniteError(f"{name}: {int((~np.isfinite(v)).any(1).sum())} vertex position(s) are NaN or "
                                 "infinite")
        if f.ndim != 2 or len(f) == 0:
            raise InputError(f"{name}: the mesh has no faces (a mesh needs triangles; pass a point cloud instead)")
        if f.shape[1] != 3:
            raise InputError(f"{name}: faces must be triangles, shape (F, 3), got {tuple(f.shape)}")
        if f.min() < 0 or f.max() >= len(v):
            raise InputError(f"{name}: a face refers to vertex {int(f.max()) if f.max() >= len(v) else int(f.min())}, "
                             f"outside 0..{len(v) - 1}")
        area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
        if not (area > 0).any():
            raise InputError(f"{name}: every face has zero area")
        for field_, rows in (("vertex_rgb", len(v)), ("face_rgb", len(f))):
            c = getattr(self, field_)
            if c is not None and (c.shape != (rows, 3) or not np.isfinite(c).all()):
                raise InputError(f"{name}: {field_} must be ({rows}, 3) finite colours, got {c.shape}")
        return self

    # ------------------------------------------------------------------ conversion
    @classmethod
    def from_trimesh(cls, tm: Any, kind: str = "mesh") -> "Mesh":
        """From a ``trimesh.Trimesh``: vertex, face or texture (UV + image) colours; ``kind``: what
        :meth:`to_kind` gives back (:func:`as_mesh` sets ``"trimesh"``)."""
        import trimesh

        v = np.asarray(tm.vertices, dtype=np.float64).copy()
        f = np.asarray(tm.faces, dtype=np.int64).reshape(-1, 3).copy() if len(tm.faces) else np.zeros((0, 3), np.int64)
        out = cls(v, f, kind=kind)
        visual = tm.visual
        if isinstance(visual, trimesh.visual.texture.TextureVisuals):
            uv = getattr(visual, "uv", None)
            material = visual.material
            image = getattr(material, "image", None) or getattr(material, "baseColorTexture", None)
            if uv is not None and len(uv) == len(v):
                out.corner_uv = np.asarray(uv, dtype=np.float64)[f] if len(f) else None
                tex = None if image is None else np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0
                if tex is not None and not (tex.shape[0] * tex.shape[1] <= 4 and (tex == tex[:1, :1]).all()):
                    out.texture = tex
                elif tex is not None:  # the one-colour 2 x 2 image trimesh makes for an OBJ with UVs and no
                    # material: a flat colour, not a texture to bake into at its size (issue 25)
                    out.vertex_rgb = np.tile(tex[0, 0], (len(v), 1))
                else:
                    colour = getattr(material, "main_color", None)
                    if colour is not None:  # a UV map with a flat material colour
                        out.vertex_rgb = np.tile(np.asarray(colour[:3], dtype=np.float64) / 255.0, (len(v), 1))
            return out
        if visual.kind == "vertex":
            out.vertex_rgb = np.asarray(visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0
        elif visual.kind == "face":
            out.face_rgb = np.asarray(visual.face_colors, dtype=np.float64)[:, :3] / 255.0
        return out

    @classmethod
    def from_open3d(cls, om: Any, kind: str = "mesh") -> "Mesh":
        """From an ``open3d.geometry.TriangleMesh``: vertex colours, or a texture through its triangle UVs."""
        v = np.asarray(om.vertices, dtype=np.float64).copy()
        f = np.asarray(om.triangles, dtype=np.int64).reshape(-1, 3).copy()
        out = cls(v, f, kind=kind)
        if om.has_vertex_colors():
            out.vertex_rgb = np.asarray(om.vertex_colors, dtype=np.float64).clip(0, 1).copy()
        uvs = np.asarray(om.triangle_uvs, dtype=np.float64)
        if len(f) and len(uvs) == 3 * len(f) and om.has_textures():
            tex = np.asarray(om.textures[0])
            if tex.size:
                out.corner_uv = uvs.reshape(-1, 3, 2).copy()
                out.corner_uv[:, :, 1] = 1.0 - out.corner_uv[:, :, 1]  # open3d's v runs down the image
                tex = tex[:, :, :3].astype(np.float64)
                out.texture = tex / (255.0 if tex.max() > 1.0 else 1.0)
        return out

    def to_trimesh(self) -> Any:
        """A ``trimesh.Trimesh`` (``process=False``: faces and vertex order kept) with vertex colours,
        or with the UV map and :attr:`texture` when it has one and no vertex colours."""
        import trimesh
        from PIL import Image

        if self.texture is not None and self.corner_uv is not None and self.vertex_rgb is None:
            vertices, faces, uv = self.split_at_seams()
            image = Image.fromarray(np.round(self.texture.clip(0, 1) * 255).astype(np.uint8))
            material = trimesh.visual.material.SimpleMaterial(image=image)
            visual = trimesh.visual.TextureVisuals(uv=uv, image=image, material=material)
            return trimesh.Trimesh(vertices, faces, visual=visual, process=False)
        tm = trimesh.Trimesh(self.vertices.copy(), self.faces.copy(), process=False)
        if self.vertex_rgb is not None:
            tm.visual.vertex_colors = _rgba8(self.vertex_rgb)
        elif self.face_rgb is not None:
            tm.visual.face_colors = _rgba8(self.face_rgb)
        return tm

    def to_open3d(self) -> Any:
        """An ``open3d.geometry.TriangleMesh`` with vertex colours (and its texture and triangle UVs)."""
        import open3d as o3d

        om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(self.vertices),
                                       o3d.utility.Vector3iVector(self.faces.astype(np.int32)))
        if self.vertex_rgb is not None:
            om.vertex_colors = o3d.utility.Vector3dVector(self.vertex_rgb.clip(0, 1))
        if self.texture is not None and self.corner_uv is not None:
            uv = self.corner_uv.copy()
            uv[:, :, 1] = 1.0 - uv[:, :, 1]
            om.triangle_uvs = o3d.utility.Vector2dVector(uv.reshape(-1, 2))
            om.triangle_material_ids = o3d.utility.IntVector(np.zeros(len(self.faces), dtype=np.int32))
            om.textures = [o3d.geometry.Image(np.ascontiguousarray(np.round(self.texture.clip(0, 1) * 255)
                                                                   .astype(np.uint8)))]
        om.compute_vertex_normals()
        return om

    def to_kind(self, kind: Optional[str] = None) -> Any:
        """The mesh as ``kind`` (default :attr:`kind`): trimesh, open3d or this :class:`Mesh`."""
        kind = kind or self.kind
        if kind == "open3d":
            return self.to_open3d()
        if kind == "trimesh":
            return self.to_trimesh()
        return self

    def vertex_uv(self) -> Optional[np.ndarray]:
        """``(V, 2)`` UVs when every corner of a vertex has the same UV (else ``None``)."""
        if self.corner_uv is None:
            return None
        uv = np.full((len(self.vertices), 2), np.nan)
        uv[self.faces.ravel()] = self.corner_uv.reshape(-1, 2)
        if not np.allclose(uv[self.faces.ravel()], self.corner_uv.reshape(-1, 2), atol=1e-9, equal_nan=False):
            return None
        return np.nan_to_num(uv)

    def split_at_seams(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(vertices, faces, uv)`` with one UV per vertex, as OBJ, glTF and trimesh hold a UV map:
        a vertex whose corners have several UVs (a seam of the atlas) is copied once per extra UV.
        The first ``V`` vertices are the mesh's own, in order (each with the UV of its first
        corner); the copies follow; the faces keep their order."""
        if self.corner_uv is None:
            raise InputError("mesh: no UV map to split at")
        corner_v = self.faces.ravel()
        corner_uv = self.corner_uv.reshape(-1, 2)
        key = np.concatenate([corner_v[:, None].astype(np.float64), corner_uv], 1)
        _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
        group = group.ravel()
        # each vertex keeps its index for the group holding its first corner; other groups are copies
        order = np.argsort(first, kind="stable")  # groups by first appearance
        gv = corner_v[first]
        is_first = np.zeros(len(first), dtype=bool)
        _, at = np.unique(gv[order], return_index=True)  # the first group met for each vertex
        is_first[order[at]] = True
        index = np.empty(len(first), dtype=np.int64)
        index[is_first] = gv[is_first]
        copies = order[~is_first[order]]
        index[copies] = len(self.vertices) + np.arange(len(copies))
        vertices = np.concatenate([self.vertices, self.vertices[gv[copies]]], 0)
        uv = np.zeros((len(vertices), 2))
        uv[index] = corner_uv[first]
        return vertices, index[group].reshape(-1, 3), uv

    def with_(self, **changes: Any) -> "Mesh":
        """A copy with some fields replaced."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ sampling
    def sample(self, n: int, seed: int = 0) -> "MeshSamples":
        """``n`` surface samples, uniform in area (seeded), with their faces, barycentric
        coordinates, face normals and colours (texture, vertex or face colours, else grey)."""
        import trimesh

        tm = trimesh.Trimesh(self.vertices, self.faces, process=False)
        xyz, face = trimesh.sample.sample_surface(tm, int(n), seed=seed)
        face = np.asarray(face, dtype=np.int64)
        tri = self.vertices[self.faces[face]]
        bary = igl_barycentric(xyz, tri)
        xyz = np.einsum("nk,nkd->nd", bary, tri)  # exactly on the face, from its coordinates
        normals = face_normals(self.vertices, self.faces)[face]
        rgb = self.colours_at(face, bary)
        cloud = PointCloud.create(xyz, normals, rgb, dtype=precise_dtype(xyz))
        return MeshSamples(self, cloud, face, bary)

    def colours_at(self, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Colours of points given by face and barycentric coordinates."""
        if self.texture is not None and self.corner_uv is not None:
            uv = np.einsum("nk,nkd->nd", bary, self.corner_uv[face])
            return _texture_lookup(self.texture, uv)
        if self.vertex_rgb is not None:
            return np.einsum("nk,nkd->nd", bary, self.vertex_rgb[self.faces[face]]).clip(0, 1)
        if self.face_rgb is not None:
            return self.face_rgb[face].clip(0, 1)
        return np.full((len(face), 3), 0.5)

    def __len__(self) -> int:
        return len(self.vertices)

    def __repr__(self) -> str:
        colours = ("texture" if self.texture is not None else "vertex" if self.vertex_rgb is not None
                   else "face" if self.face_rgb is not None else "none")
        return f"Mesh(V={len(self.vertices)}, F={len(self.faces)}, colours={colours}, kind={self.kind!r})"


@dataclass(eq=False)
class MeshSamples:
    """Surface samples of a :class:`Mesh`: the cloud the optimisation runs on, and where each sample lies.

    Attributes:
        mesh: the mesh sampled.
        cloud: the samples as a :class:`~pointstyle.PointCloud`.
        face: ``(N,)`` face of each sample.
        bary: ``(N, 3)`` barycentric coordinates of each sample in its face.
    """

    mesh: Mesh
    cloud: PointCloud
    face: np.ndarray
    bary: np.ndarray

    def matrix(self) -> Any:
        """The ``(N, V)`` sparse (scipy CSR) barycentric matrix: ``matrix() @ vertices`` gives the samples."""
        import scipy.sparse as sp

        n = len(self.face)
        rows = np.repeat(np.arange(n), 3)
        return sp.csr_matrix((self.bary.ravel(), (rows, self.mesh.faces[self.face].ravel())),
                             shape=(n, len(self.mesh.vertices)))

    def carry_back(self, rgb: Any) -> np.ndarray:
        """``(V, 3)`` vertex colours from sample colours ``rgb`` by barycentric splatting
        (see the module docstring); a vertex no sample reached takes its nearest sample's colour."""
        from scipy.spatial import cKDTree

        c = _numpy(rgb)
        bt = self.matrix().T.tocsr()
        weight = np.asarray(bt.sum(1)).ravel()
        out = np.zeros((len(self.mesh.vertices), 3))
        ok = weight > 1e-6 * max(float(weight.mean()), 1e-300)
        out[ok] = (bt @ c)[ok] / weight[ok, None]
        if (~ok).any():
            xyz = self.cloud.xyz.detach().cpu().double().numpy()
            _, j = cKDTree(xyz).query(self.mesh.vertices[~ok], k=1)
            out[~ok] = c[j]
        return out.clip(0, 1)


# ---------------------------------------------------------------------------- recognising meshes
def is_mesh(obj: Any) -> bool:
    """Whether ``obj`` is a mesh object :func:`as_mesh` takes: a :class:`Mesh`, a ``trimesh.Trimesh``
    or an ``open3d.geometry.TriangleMesh`` (mesh *files*: :func:`pointstyle.io.is_mesh_input`)."""
    if isinstance(obj, Mesh) or _is_open3d(obj, "TriangleMesh"):
        return True
    return type(obj).__name__ == "Trimesh" and type(obj).__module__.startswith("trimesh")


def as_mesh(obj: Any, name: str = "mesh") -> Mesh:
    """A checked :class:`Mesh` from a Mesh, a ``trimesh.Trimesh`` or an open3d ``TriangleMesh``
    (a mesh file: :func:`pointstyle.io.as_mesh`). Errors name ``name``."""
    if isinstance(obj, Mesh):
        m = obj
    elif _is_open3d(obj, "TriangleMesh"):
        m = Mesh.from_open3d(obj, kind="open3d")
    elif is_mesh(obj):
        m = Mesh.from_trimesh(obj, kind="trimesh")
    else:
        raise InputTypeError(f"{name} must be a mesh (trimesh.Trimesh, open3d TriangleMesh or pointstyle Mesh), "
                             f"got {type(obj).__name__}")
    return m.check(name)


def sample_count(mesh: Mesh, mesh_samples: int) -> int:
    """Samples a mesh content is stylised on: ``max(mesh_samples, V)`` (never fewer than its vertices)."""
    return max(int(mesh_samples), len(mesh.vertices))


# ---------------------------------------------------------------------------- libigl geometry
def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals (libigl ``per_vertex_normals``, angle-weighted); a vertex in no face gets 0."""
    import igl

    n = igl.per_vertex_normals(np.ascontiguousarray(vertices, dtype=np.float64),
                               np.ascontiguousarray(faces, dtype=np.int64))
    n = np.nan_to_num(np.asarray(n, dtype=np.float64))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 1e-12, n / np.maximum(length, 1e-300), 0.0)


def smoothness_operator(vertices: np.ndarray, faces: np.ndarray) -> tuple[Any, np.ndarray]:
    """``(S, m)``: the dimensionless Laplacian ``S = l^2 M^-1 L`` (``L``: libigl's cotangent
    Laplacian ``igl.cotmatrix``; ``M``: its Voronoi mass matrix ``igl.massmatrix``; ``l``: the
    mean edge length) and the area weights ``m = diag(M) / area``. ``S @ d`` is, roughly, a
    vertex's displacement minus its neighbours' mean (as the cloud term's kNN mean), and
    ``sum(m * |S d|^2)`` the Laplacian energy of ``d`` (:func:`laplacian_energy`). Scale-free."""
    import igl
    import scipy.sparse as sp

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    L = igl.cotmatrix(v, f)
    M = igl.massmatrix(v, f, igl.MASSMATRIX_TYPE_VORONOI)
    mass = np.asarray(M.diagonal()).ravel()
    used = mass > 0
    floor = mass[used].min() if used.any() else 1.0
    mass = np.where(used, np.maximum(mass, floor * 1e-3), floor)
    e = v[f[:, [1, 2, 0]]] - v[f]
    mean_edge = float(np.linalg.norm(e, axis=-1).mean())
    S = sp.diags(mean_edge ** 2 / mass) @ L
    m = np.where(used, mass, 0.0)
    return S.tocsr(), m / m.sum()


def laplacian_energy(vertices: np.ndarray, faces: np.ndarray, displacement: np.ndarray) -> float:
    """Area-weighted mean of ``|S d|^2`` (:func:`smoothness_operator`): 0 for a rigid
    translation, large for a rough displacement; in the squared units of ``displacement``."""
    S, m = smoothness_operator(vertices, faces)
    sd = S @ np.asarray(displacement, dtype=np.float64)
    return float((m * (sd ** 2).sum(1)).sum())


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit face normals (the cross product of two edges); a face of zero area gets +z."""
    c = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    length = np.linalg.norm(c, axis=1, keepdims=True)
    n = np.where(length > 0, c / np.maximum(length, 1e-300), 0.0)
    n[(length[:, 0] == 0)] = (0.0, 0.0, 1.0)
    return n


def flipped_faces(before: np.ndarray, after: np.ndarray, faces: np.ndarray) -> int:
    """Faces of non-zero area whose normal (the cross product of two edges) reverses or vanishes
    between vertex positions ``before`` and ``after``."""
    def cross(v: np.ndarray) -> np.ndarray:
        return np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])

    c0, c1 = cross(np.asarray(before, np.float64)), cross(np.asarray(after, np.float64))
    live = np.linalg.norm(c0, axis=1) > 0
    return int(((c0 * c1).sum(1) <= 0)[live].sum())


def self_intersections(vertices: np.ndarray, faces: np.ndarray) -> int:
    """Pairs of faces that share no vertex and intersect (:func:`self_intersection_pairs`)."""
    return len(self_intersection_pairs(vertices, faces))


def self_intersection_pairs(vertices: np.ndarray, faces: np.ndarray) -> set[tuple[int, int]]:
    """``{(i, j)}``, ``i < j``: faces that share no vertex and intersect (libigl
    ``tri_tri_intersection_test_3d``, exact for each pair; candidates are the pairs whose
    bounding spheres and boxes overlap, found with a scipy k-d tree). Faces that share a
    vertex or an edge are not tested (a fold there shows as a flipped face)."""
    import igl
    from scipy.spatial import cKDTree

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]
    centre = tri.mean(1)
    radius = np.linalg.norm(tri - centre[:, None], axis=2).max(1)
    pairs = cKDTree(centre).query_pairs(2.0 * float(radius.max()) * (1 + 1e-9), output_type="ndarray")
    if len(pairs) == 0:
        return set()
    i, j = pairs[:, 0], pairs[:, 1]
    keep = np.linalg.norm(centre[i] - centre[j], axis=1) <= (radius[i] + radius[j]) * (1 + 1e-9)
    i, j = i[keep], j[keep]
    shared = (f[i][:, :, None] == f[j][:, None, :]).any((1, 2))
    i, j = i[~shared], j[~shared]
    overlap = ((tri[i].min(1) <= tri[j].max(1)) & (tri[j].min(1) <= tri[i].max(1))).all(1)
    found = set()
    for a, b in zip(i[overlap], j[overlap]):
        t1, t2 = tri[a], tri[b]
        if igl.tri_tri_intersection_test_3d(t1[0:1], t1[1:2], t1[2:3], t2[0:1], t2[1:2], t2[2:3])[0]:
            found.add((int(min(a, b)), int(max(a, b))))
    return found


def new_self_intersections(before: set[tuple[int, int]], after: set[tuple[int, int]], faces: np.ndarray
                            ) -> set[tuple[int, int]]:
    """The pairs of ``after`` that are new: not in ``before``, and not a pre-existing intersection
    sliding on: a pair whose two faces both lie within one vertex ring of a face that was
    intersecting already counts as the old intersection moved (a leg through a body moves its
    intersection curve onto the next faces), anything else as added."""
    fresh = after - before
    if not fresh or not before:
        return fresh
    f = np.asarray(faces, dtype=np.int64)
    touched = np.zeros(f.max() + 1, dtype=bool)
    old = np.fromiter((k for pair in before for k in pair), dtype=np.int64)
    touched[f[old].ravel()] = True
    near = touched[f].any(1)  # faces sharing a vertex with an intersecting face
    return {(a, b) for a, b in fresh if not (near[a] and near[b])}


def is_watertight(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Every edge shared by exactly two faces, consistently wound (``trimesh.Trimesh.is_watertight``,
    on the mesh as given: ``process=False``, so vertices split at UV seams count as apart)."""
    import trimesh

    return bool(trimesh.Trimesh(vertices, faces, process=False).is_watertight)


# ---------------------------------------------------------------------------- the back-off of offsets
@dataclass
class BackOff:
    """What :func:`back_off` kept: the offsets' scale and the mesh it gives, and what it checked."""

    scale: float
    """The factor the offsets were scaled by: 1, 1/2, ... 1/1024, or 0 (none kept)."""
    vertices: np.ndarray
    """``(V, 3)`` vertices moved by ``scale`` times the offsets."""
    flipped: int
    """Faces the kept displacement flips: 0 by construction, recorded so the result says so."""
    pairs_before: set
    """Self-intersecting face pairs of the mesh as given."""
    pairs_after: set
    """Self-intersecting face pairs of the displaced mesh."""
    added: int
    """Pairs the kept displacement adds (:func:`new_self_intersections`): 0 by construction."""

    def summary(self, vertices: np.ndarray, faces: np.ndarray, offsets: np.ndarray) -> dict[str, Any]:
        """The keys ``result.info["mesh"]`` records for offsets (``offsets``: the kept, scaled ones)."""
        length = np.linalg.norm(offsets, axis=1)
        diag = float(np.linalg.norm(vertices.max(0) - vertices.min(0)))
        return {"offset_scale": self.scale, "flipped_faces": {"before": 0, "after": self.flipped},
                "self_intersections": {"before": len(self.pairs_before), "after": len(self.pairs_after),
                                       "added": self.added},
                "watertight": {"before": is_watertight(vertices, faces),
                               "after": is_watertight(self.vertices, faces)},
                "offset_max_over_diagonal": float(length.max()) / diag,
                "offset_mean_over_diagonal": float(length.mean()) / diag,
                "laplacian_energy_over_diagonal_sq": laplacian_energy(vertices, faces, offsets) / diag ** 2}


def back_off(vertices: np.ndarray, faces: np.ndarray, offsets: np.ndarray, halvings: int = 10) -> BackOff:
    """Scale ``offsets`` back until the displaced mesh flips no face and adds no self-intersection.

    Tries ``1, 1/2, ..., 2**-halvings`` times the offsets, keeps the first that flips no face
    (:func:`flipped_faces`) and adds no intersecting pair of faces
    (:func:`new_self_intersections`: a pre-existing intersection may slide onto its neighbours),
    and keeps none (scale 0, the mesh as given) when every one does.

    Args:
        vertices: ``(V, 3)`` the mesh's vertices.
        faces: ``(F, 3)`` its faces.
        offsets: ``(V, 3)`` the vertices' displacement.
        halvings: how many times to halve.
    """
    v0 = np.asarray(vertices, dtype=np.float64)
    pairs0 = self_intersection_pairs(v0, faces)
    scale = 1.0
    for _ in range(halvings + 1):
        v1 = v0 + scale * offsets
        pairs1 = self_intersection_pairs(v1, faces)
        flips = flipped_faces(v0, v1, faces)
        added = len(new_self_intersections(pairs0, pairs1, faces))
        if flips == 0 and added == 0:
            return BackOff(scale, v1, flips, pairs0, pairs1, added)
        scale /= 2
    return BackOff(0.0, v0, 0, pairs0, pairs0, 0)


# ---------------------------------------------------------------------------- small helpers
def igl_barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Barycentric coordinates of points ``p`` ``(N, 3)`` (or ``(N, 2)``) in triangles ``tri``
    ``(N, 3, 3)`` (libigl ``barycentric_coordinates``), clipped to the triangle and renormalised."""
    import igl

    if p.shape[1] == 2:
        p = np.concatenate([p, np.zeros((len(p), 1))], 1)
        tri = np.concatenate([tri, np.zeros(tri.shape[:2] + (1,))], 2)
    c = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    b = np.asarray(igl.barycentric_coordinates(c(p), c(tri[:, 0]), c(tri[:, 1]), c(tri[:, 2])), dtype=np.float64)
    b = np.nan_to_num(b, nan=1.0 / 3.0).clip(0, 1)
    s = b.sum(1, keepdims=True)
    return np.where(s > 0, b / np.maximum(s, 1e-300), 1.0 / 3.0)


def _numpy(rgb: Any) -> np.ndarray:
    if isinstance(rgb, PointCloud):
        rgb = rgb.rgb
    if isinstance(rgb, torch.Tensor):
        return rgb.detach().cpu().double().numpy()
    return np.asarray(rgb, dtype=np.float64)


def _rgba8(rgb: np.ndarray) -> np.ndarray:
    out = np.full((len(rgb), 4), 255, dtype=np.uint8)
    out[:, :3] = np.round(np.asarray(rgb, np.float64).clip(0, 1) * 255).astype(np.uint8)
    return out


def _texture_lookup(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    from .cloud import _bilinear

    h, w = img.shape[:2]
    u = np.clip(np.mod(uv[:, 0], 1.0) * w - 0.5, 0, w - 1)
    v = np.clip((1.0 - np.mod(uv[:, 1], 1.0)) * h - 0.5, 0, h - 1)
    return _bilinear(img, u, v)
