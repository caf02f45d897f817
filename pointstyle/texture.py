"""Textures for meshes: an atlas when a mesh has none, samples at texel density, and a bake that bleeds.

A low-poly mesh cannot hold a style in its vertex colours: everything finer than
a triangle is lost. With ``mesh_colours="texture"`` a mesh content is stylised
on its **texels** instead:

1. **The atlas** (:func:`atlas_for`). A mesh whose UV map is usable keeps it
   (its own atlas, its own texture size unless ``size`` is given). A mesh with
   none gets one from xatlas (``xatlas.Atlas``: charts cut along creases and
   seams, flattened and packed with a padding of :data:`PADDING` texels). A UV
   map that cannot hold one colour per surface point is replaced by a new
   atlas, and the reason said (``Atlas.note``): UVs outside [0, 1] (a tiling
   texture wraps: one texel would show on several places) or charts that
   overlap in UV (mirrored halves share texels).
2. **The size**: ``size`` (the longer side, in texels), or from the style's
   detail: one texel per style pixel on the surface (``texel``, the length of
   one style pixel, as :func:`pointstyle.pyramid.detail_spacing` gives it),
   within [:data:`MIN_AUTO`, :data:`MAX_AUTO`]; a size the user gives must lie in
   [:data:`MIN_SIZE`, :data:`MAX_SIZE`].
3. **Texel samples** (:func:`texel_samples`): every texel whose centre lies in a
   UV triangle is a surface sample: the 3-D point at the same barycentric
   coordinates, with its face's normal and the mesh's colour there. The
   optimisation runs on these (through its detail-sized working sample), so
   the result has the style's own detail whatever the vertex count.
4. **The bake** (:meth:`TexelSamples.texture`): each sample's colour goes to its
   texel; texels within two texels of a chart (its border, where bilinear
   lookups and mip-maps reach) take the colour of the surface point nearest them
   on their nearest UV triangle (inverse-distance mean of the four nearest
   samples in 3-D), so a chart's edge holds the colour of the surface across
   the seam; every other texel takes its nearest chart texel's colour
   (``scipy.ndimage.distance_transform_edt``), so no background bleeds in at any
   mip level. Colours across a seam agree because they are the colours of the
   same surface, read at two texels that map to neighbouring 3-D points.

xatlas and libigl do the geometry (charts and packing; point-to-triangle
distances in UV space); what is written here is the texel bookkeeping.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from .cloud import PointCloud, precise_dtype
from .errors import ConfigError, InputError, MissingDependencyError
from .mesh import Mesh, MeshSamples, face_normals, igl_barycentric

__all__ = ["Atlas", "TexelSamples", "atlas_for", "make_atlas", "uv_problem", "texel_samples", "samples_like", "auto_size",
           "check_size", "DEFAULT_SIZE", "MIN_SIZE", "MAX_SIZE", "MIN_AUTO", "MAX_AUTO", "PADDING"]

#: the smallest and largest texture side a user may ask for (``texture_size``)
MIN_SIZE, MAX_SIZE = 16, 8192
#: the range of the size chosen from the style's detail (a 2048 x 2048 atlas holds about 2M texel samples)
MIN_AUTO, MAX_AUTO = 128, 2048
#: the longer side when neither a size nor the style's detail is given
DEFAULT_SIZE = 1024
#: texels left between charts by xatlas (room for the bleed and for bilinear lookups)
PADDING = 4
#: texels this close to a UV triangle (in texels) take the colour of the surface point they map to
BORDER = 2.0


@dataclass
class Atlas:
    """A UV map to bake into and the size of its image.

    Attributes:
        corner_uv: ``(F, 3, 2)`` UVs of the face corners in [0, 1] (v up).
        shape: ``(height, width)`` of the texture in texels.
        source: ``"mesh"`` (the mesh's own UV map) or ``"xatlas"`` (made here).
        note: why a new atlas was made over the mesh's own, or ``""``.
        charts: charts of a new atlas (``None`` for the mesh's own).
    """

    corner_uv: np.ndarray
    shape: tuple[int, int]
    source: str
    note: str = ""
    charts: Optional[int] = None

    def summary(self) -> dict[str, Any]:
        return {"atlas": self.source, "texture": list(self.shape), "charts": self.charts,
                **({"atlas_note": self.note} if self.note else {})}


def check_size(size: Any, name: str = "texture_size") -> Optional[int]:
    """``size`` as an int in [:data:`MIN_SIZE`, :data:`MAX_SIZE`] (``None`` stays ``None``), else a ConfigError."""
    if size is None:
        return None
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or not (MIN_SIZE <= size <= MAX_SIZE):
        raise ConfigError(f"{name} must be an integer from {MIN_SIZE} to {MAX_SIZE} (texels on the longer side), "
                          f"got {size!r}")
    return int(size)


def _uv_area(corner_uv: np.ndarray) -> np.ndarray:
    e1 = corner_uv[:, 1] - corner_uv[:, 0]
    e2 = corner_uv[:, 2] - corner_uv[:, 0]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def uv_problem(mesh: Mesh, shape: Optional[tuple[int, int]] = None) -> str:
    """Why the mesh's UV map cannot hold one colour per surface point (``""`` if it can):
    UVs outside [0, 1] (wrapping), faces of non-zero area with zero UV area, or charts that overlap
    (the UV triangles' areas sum to more than 1.1 x the area they cover, counted on a
    ``shape`` grid, 512 x 512 by default)."""
    uv = mesh.corner_uv
    if uv is None:
        return "the mesh has no UV map"
    tol = 1e-3
    outside = ((uv < -tol) | (uv > 1 + tol)).any((1, 2))
    if outside.any():
        return (f"{int(outside.sum())} of {len(uv)} faces have UVs outside [0, 1] (a wrapping or tiling UV map "
                "shows one texel in several places)")
    v, f = mesh.vertices, mesh.faces
    area3 = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    area2 = _uv_area(uv)
    live = area3 > 1e-12 * max(float(area3.max()), 1e-300)
    flat = live & (area2 <= 1e-14)
    if flat.sum() > 0.01 * live.sum():
        return f"{int(flat.sum())} faces of non-zero area have zero area in UV"
    h, w = shape or (512, 512)
    inside, _, _, _ = _cover(uv, h, w)
    covered = inside.sum() / (h * w)
    total = float(area2[live].sum())
    if covered > 0 and total > 1.1 * covered and total > 1.5 / min(h, w):
        return (f"charts overlap in UV (their areas sum to {total / covered:.2f} x the area they cover): "
                "overlapping faces would share texels")
    return ""


def auto_size(mesh: Mesh, texel: float, utilisation: float = 0.5) -> int:
    """The longer texture side for about one texel per ``texel`` length on the surface (``texel`` in the
    mesh's units), within [:data:`MIN_AUTO`, :data:`MAX_AUTO`]; ``utilisation``: the fraction of
    the image the charts cover."""
    v, f = mesh.vertices, mesh.faces
    area = 0.5 * float(np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())
    side = np.sqrt(area / max(utilisation, 1e-3)) / max(float(texel), 1e-300)
    return int(np.clip(np.ceil(side), MIN_AUTO, MAX_AUTO))


def make_atlas(mesh: Mesh, size: int) -> Atlas:
    """A new UV atlas from xatlas, its longer side ``size`` texels (:data:`PADDING` between charts)."""
    try:
        import xatlas
    except ImportError as e:  # a dependency of the package: only a broken install lacks it
        raise MissingDependencyError("mesh_colours='texture' on a mesh without a UV map needs xatlas "
                                     "(pip install xatlas)") from e
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float32)
    f = np.ascontiguousarray(mesh.faces, dtype=np.uint32)

    def generate(texels_per_unit: float) -> Any:
        atlas = xatlas.Atlas()
        try:
            atlas.add_mesh(v, f)
        except Exception as e:  # xatlas refuses some meshes (its AddMesh error), said as the input's fault
            raise InputError(f"content: xatlas cannot make a UV atlas of this mesh ({e}); repair it "
                             "(e.g. trimesh's process/merge_vertices, remove degenerate faces) or give it a UV map") \
                from None
        pack = xatlas.PackOptions()
        pack.padding = PADDING
        pack.bilinear = True
        pack.resolution = 0  # one atlas; its size follows texels_per_unit
        pack.texels_per_unit = float(texels_per_unit)
        atlas.generate(pack_options=pack)
        return atlas

    area = 0.5 * float(np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())
    tpu = size * np.sqrt(0.5) / np.sqrt(max(area, 1e-300))  # a first guess: charts cover half the image
    for _ in range(4):  # a few rescalings: the packed side is near proportional to texels_per_unit
        atlas = generate(tpu)
        side = max(atlas.width, atlas.height)
        if abs(side - size) <= 0.04 * size:
            break
        tpu *= size / max(side, 1)
    if atlas.atlas_count != 1:
        raise InputError(f"content: xatlas packed the mesh into {atlas.atlas_count} atlases; give texture_size "
                         "a larger value")
    vmap, index, uv = atlas[0]
    index = np.asarray(index, dtype=np.int64)
    if len(index) != len(f) or not (np.asarray(vmap, dtype=np.int64)[index] == mesh.faces).all():
        raise InputError("content: xatlas changed the mesh's faces (it drops some degenerate faces); remove the "
                         "mesh's degenerate faces first")
    # the UVs in [0, 1] over the atlas's own width and height; the image keeps that aspect
    scale = size / max(atlas.width, atlas.height)
    shape = (max(1, int(round(atlas.height * scale))), max(1, int(round(atlas.width * scale))))
    corner_uv = np.asarray(uv, dtype=np.float64)[index]
    return Atlas(corner_uv, shape, "xatlas", charts=int(atlas.chart_count))


def atlas_for(mesh: Mesh, size: Optional[int] = None, texel: Optional[float] = None) -> Atlas:
    """The atlas a texture result is baked into: the mesh's own UV map where it is usable (its
    texture's size, or ``size``), else a new one (:func:`make_atlas`, :func:`uv_problem` says why).
    ``size``: the longer side in texels; ``None``: from ``texel`` (:func:`auto_size`), or the
    mesh's own texture's size."""
    size = check_size(size)
    if mesh.corner_uv is not None:
        own = mesh.texture.shape[:2] if mesh.texture is not None else None
        shape = own if size is None and own is not None else None
        if shape is None:
            side = size if size is not None else (auto_size(mesh, texel) if texel else DEFAULT_SIZE)
            shape = (side, side)
        problem = uv_problem(mesh, (min(shape[0], 1024), min(shape[1], 1024)))
        if not problem:
            return Atlas(np.asarray(mesh.corner_uv, dtype=np.float64), (int(shape[0]), int(shape[1])), "mesh")
        note = f"the mesh's UV map was replaced by a new atlas: {problem}"
    else:
        note = ""
    side = size if size is not None else (auto_size(mesh, texel, 0.45) if texel else DEFAULT_SIZE)
    out = make_atlas(mesh, side)
    out.note = note
    return out


def _cover(corner_uv: np.ndarray, h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Texel centres against the UV triangles: ``(inside, d2, face, closest)``, ``d2`` squared distance
    in texels to the nearest triangle, ``closest`` the nearest point (UV, z = 0) of ``face``."""
    import igl

    uv_v = np.concatenate([corner_uv.reshape(-1, 2), np.zeros((corner_uv.shape[0] * 3, 1))], 1)
    uv_v[:, 0] *= w  # texel units, so the distances are in texels on both axes
    uv_v[:, 1] *= h
    uv_f = np.arange(3 * len(corner_uv), dtype=np.int64).reshape(-1, 3)
    yy, xx = np.mgrid[0:h, 0:w]
    centre = np.stack([xx.ravel() + 0.5, h - (yy.ravel() + 0.5), np.zeros(h * w)], 1)
    d2, face, closest = igl.point_mesh_squared_distance(centre, uv_v, uv_f)
    inside = d2 <= 1e-12
    return inside, d2, np.asarray(face, dtype=np.int64), closest


@dataclass(eq=False)
class TexelSamples(MeshSamples):
    """Surface samples at the texels of an atlas (see the module docstring).

    Attributes (beyond :class:`~pointstyle.mesh.MeshSamples`'):
        atlas: the atlas.
        texel: ``(N,)`` flat index (row-major, row 0 at the top) of each sample's texel.
        border: ``(B,)`` flat indices of the texels near a chart but outside it, and
            ``border_xyz`` ``(B, 3)`` the surface points they map to.
    """

    atlas: Optional[Atlas] = None
    texel: Optional[np.ndarray] = None
    border: Optional[np.ndarray] = None
    border_xyz: Optional[np.ndarray] = None

    def texture(self, rgb: Any, xyz: Optional[np.ndarray] = None) -> np.ndarray:
        """The ``(H, W, 3)`` texture holding the sample colours ``rgb``, bled across chart borders
        and into the space between charts. ``xyz``: the samples' positions for the border's
        lookups (default: ``cloud.xyz``)."""
        from scipy import ndimage
        from scipy.spatial import cKDTree

        h, w = self.atlas.shape
        c = np.asarray(rgb.detach().cpu().double().numpy() if hasattr(rgb, "detach") else rgb, dtype=np.float64)
        out = np.zeros((h * w, 3))
        filled = np.zeros(h * w, dtype=bool)
        out[self.texel] = c
        filled[self.texel] = True
        if len(self.border):
            sx = self.cloud.xyz.detach().cpu().double().numpy() if xyz is None else xyz
            dist, j = cKDTree(sx).query(self.border_xyz, k=min(4, len(sx)))
            dist, j = np.atleast_2d(dist), np.atleast_2d(j)
            wgt = 1.0 / np.maximum(dist, 1e-12)
            out[self.border] = (c[j] * wgt[..., None]).sum(1) / wgt.sum(1, keepdims=True)
            filled[self.border] = True
        if not filled.all():  # the rest: the nearest filled texel's colour
            _, (iy, ix) = ndimage.distance_transform_edt(~filled.reshape(h, w), return_indices=True)
            out = out.reshape(h, w, 3)[iy, ix].reshape(-1, 3)
        return out.reshape(h, w, 3).clip(0, 1)


def texel_samples(mesh: Mesh, atlas: Atlas) -> TexelSamples:
    """One surface sample per texel whose centre lies in a UV triangle of ``atlas`` (see the module
    docstring); colours from ``mesh`` (its texture through its own UVs, vertex or face colours)."""
    h, w = atlas.shape
    inside, d2, face, closest = _cover(atlas.corner_uv, h, w)
    live = np.linalg.norm(np.cross(*(mesh.vertices[mesh.faces[:, k]] - mesh.vertices[mesh.faces[:, 0]]
                                     for k in (1, 2))), axis=1) > 0
    inside &= live[face]
    if inside.sum() < 16:
        raise InputError(f"content: the atlas ({h} x {w} texels) holds {int(inside.sum())} texel(s) of the "
                         "surface; give a larger texture_size")
    uv_tex = atlas.corner_uv * np.array([w, h])  # the UV triangles in texel units, as _cover measured

    def on_surface(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = igl_barycentric(closest[idx], np.concatenate([uv_tex[face[idx]], np.zeros((len(idx), 3, 1))], 2))
        b = np.clip(b, 0.0, None)
        b /= np.maximum(b.sum(1, keepdims=True), 1e-300)
        return b, np.einsum("nk,nkd->nd", b, mesh.vertices[mesh.faces[face[idx]]])

    texel = np.flatnonzero(inside)
    bary, xyz = on_surface(texel)
    f = face[texel]
    normals = face_normals(mesh.vertices, mesh.faces)[f]
    cloud = PointCloud.create(xyz, normals, mesh.colours_at(f, bary), dtype=precise_dtype(xyz))
    border = np.flatnonzero(~inside & (d2 <= BORDER ** 2) & live[face])
    _, border_xyz = on_surface(border) if len(border) else (None, np.zeros((0, 3)))
    return TexelSamples(mesh, cloud, f, bary, atlas=atlas, texel=texel, border=border, border_xyz=border_xyz)


def samples_like(mesh: Mesh, info: dict[str, Any]) -> TexelSamples:
    """The texel samples a result was stylised on, from its ``result.info["mesh"]`` (the atlas's
    source and texture shape): the mesh's own UV map, or xatlas again (deterministic)."""
    shape = tuple(int(x) for x in info["texture"])
    if info.get("atlas") == "mesh":
        atlas = Atlas(np.asarray(mesh.corner_uv, dtype=np.float64), shape, "mesh")
    else:
        atlas = make_atlas(mesh, max(shape))
    return texel_samples(mesh, atlas)
