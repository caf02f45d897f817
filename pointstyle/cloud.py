"""The one data type: a coloured point cloud with normals.

``PointCloud`` holds three ``(N, 3)`` float tensors of one dtype and device:
``xyz`` (positions), ``normals`` (unit length) and ``rgb`` (in ``[0, 1]``). It is
validated on construction, so everything downstream may assume a well-formed
cloud. It converts from numpy / torch arrays, ``open3d.geometry.PointCloud``,
``trimesh.PointCloud`` and ``trimesh.Trimesh`` (surface sampled, with vertex or
texture colours), and back to open3d and trimesh.

Coordinates far from the origin: the ``from_*`` constructors (and
:func:`pointstyle.load`) keep float32 unless float32 would move a point by more
than 1e-6 of the cloud's bounding-box diagonal (see :func:`precise_dtype`): a
unit sphere offset by 1e6 or 1e9 stays float64, so it is neither moved nor
collapsed to one point. Normals are estimated on a centred float64 copy.

Errors are :mod:`pointstyle.errors` classes that also subclass the built-in
they replace: :class:`~pointstyle.errors.InputError` (``ValueError``),
:class:`~pointstyle.errors.InputTypeError` (``TypeError``) and
:class:`~pointstyle.errors.NonFiniteError` (``ValueError`` and
``ArithmeticError``) for NaN or infinite values.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
import torch

from .errors import InputError, InputTypeError, NonFiniteError

__all__ = ["PointCloud", "precise_dtype"]

#: float32 is kept while its rounding moves no coordinate by more than this fraction of the diagonal
_F32_TOLERANCE = 1e-6


def precise_dtype(xyz: Any) -> torch.dtype:
    """``torch.float32``, or ``torch.float64`` where float32 would move a point of ``xyz``
    by more than 1e-6 of the cloud's bounding-box diagonal (a cloud far from the origin
    relative to its size, such as survey coordinates). Float32 input stays float32."""
    if isinstance(xyz, torch.Tensor):
        if xyz.dtype != torch.float64:
            return torch.float32
        x = xyz.detach().cpu().numpy()
    else:
        x = np.asarray(xyz)
        if x.dtype != np.float64:
            return torch.float32
    if x.ndim != 2 or len(x) == 0 or not np.isfinite(x).all():
        return torch.float32  # validation will say what is wrong
    diagonal = float(np.linalg.norm(x.max(0) - x.min(0)))
    error = float(np.abs(x.astype(np.float32).astype(np.float64) - x).max())
    if error == 0.0:
        return torch.float32
    return torch.float64 if error > _F32_TOLERANCE * diagonal else torch.float32


def numeric_array(value: Any, name: str, what: str) -> np.ndarray:
    """``value`` (an array-like, or a tensor on any device) as a numeric numpy array (no copy where
    numpy needs none), or an :class:`InputTypeError` naming ``name`` and saying it must be ``what``."""
    t = value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else value
    try:
        arr = np.asarray(t)
    except Exception as exc:  # pragma: no cover - numpy raises many kinds
        raise InputTypeError(f"{name} must be {what}, got {type(value).__name__}") from exc
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise InputTypeError(f"{name} must be {what}, got dtype {arr.dtype}")
    return arr


def _as_tensor(name: str, value: Any, dtype: Optional[torch.dtype], device: Any) -> torch.Tensor:
    if isinstance(value, torch.Tensor):
        t = value.detach()
    else:
        arr = numeric_array(value, name, "a numeric array")
        if np.iscomplexobj(arr):
            raise InputTypeError(f"{name} must be a real array, got dtype {arr.dtype}")
        t = torch.from_numpy(np.ascontiguousarray(arr))
    if not t.is_floating_point():
        t = t.to(torch.get_default_dtype() if dtype is None else dtype)
    if dtype is not None:
        t = t.to(dtype)
    if device is not None:
        t = t.to(device)
    return t


def _check_shape(name: str, t: torch.Tensor, n: Optional[int]) -> None:
    if t.dim() != 2 or t.shape[1] != 3:
        raise InputError(f"{name} must have shape (N, 3), got {tuple(t.shape)}")
    if n is not None and t.shape[0] != n:
        raise InputError(f"{name} must have shape ({n}, 3) to match xyz, got {tuple(t.shape)}")


@dataclass(frozen=True, eq=False)
class PointCloud:
    """A coloured point cloud with unit normals.

    Attributes:
        xyz: ``(N, 3)`` float tensor of positions.
        normals: ``(N, 3)`` float tensor of unit normals.
        rgb: ``(N, 3)`` float tensor of colours in ``[0, 1]``.

    Construct it with :meth:`PointCloud.create` (validates, converts, scales
    0-255 colours) or one of the ``from_*`` constructors. The bare constructor
    validates too but does not convert.
    """

    xyz: torch.Tensor
    normals: torch.Tensor
    rgb: torch.Tensor

    def __post_init__(self) -> None:
        for name in ("xyz", "normals", "rgb"):
            t = getattr(self, name)
            if not isinstance(t, torch.Tensor) or not t.is_floating_point():
                raise InputTypeError(f"{name} must be a float tensor, got {type(t).__name__}"
                                + (f" of dtype {t.dtype}" if isinstance(t, torch.Tensor) else ""))
        _check_shape("xyz", self.xyz, None)
        n = self.xyz.shape[0]
        if n == 0:
            raise InputError("xyz is empty: a point cloud needs at least one point")
        _check_shape("normals", self.normals, n)
        _check_shape("rgb", self.rgb, n)
        for name in ("normals", "rgb"):
            t = getattr(self, name)
            if t.dtype != self.xyz.dtype or t.device != self.xyz.device:
                raise InputError(f"{name} must have the dtype and device of xyz ({self.xyz.dtype}, "
                                 f"{self.xyz.device}), got ({t.dtype}, {t.device})")
        for name in ("xyz", "normals", "rgb"):
            t = getattr(self, name)
            if not torch.isfinite(t).all():
                bad = int((~torch.isfinite(t)).any(dim=1).sum())
                raise NonFiniteError(f"{name} has {bad} point(s) with NaN or infinite values")
        if self.rgb.min() < 0 or self.rgb.max() > 1:
            raise InputError(f"rgb must lie in [0, 1], got range [{float(self.rgb.min()):.4g}, "
                             f"{float(self.rgb.max()):.4g}] (use PointCloud.create to scale 0-255 colours)")

    # ------------------------------------------------------------------ construction
    @classmethod
    def create(
        cls,
        xyz: Any,
        normals: Any = None,
        rgb: Any = None,
        *,
        dtype: Optional[torch.dtype] = None,
        device: Any = None,
    ) -> "PointCloud":
        """Build a validated cloud from numpy or torch arrays.

        Args:
            xyz: ``(N, 3)`` positions.
            normals: ``(N, 3)`` normals, or ``None`` to estimate them with open3d
                (oriented consistently over the surface). Normalised to unit length.
            rgb: ``(N, 3)`` colours in ``[0, 1]``; values in ``[0, 255]`` with a
                maximum above 1 are detected, scaled by 1/255 and warned about.
                ``None`` gives mid grey.
            dtype: float dtype of the result (default: that of ``xyz`` if it is a
                float tensor/array, else torch's default).
            device: device of the result (default: that of ``xyz``).

        Returns:
            A :class:`PointCloud`.
        """
        if dtype is None and isinstance(xyz, torch.Tensor) and xyz.is_floating_point():
            dtype = xyz.dtype
        if dtype is None and isinstance(xyz, np.ndarray) and xyz.dtype in (np.float32, np.float64):
            dtype = torch.float64 if xyz.dtype == np.float64 else torch.float32
        if dtype is None:
            dtype = torch.get_default_dtype()
        if not dtype.is_floating_point:
            raise InputTypeError(f"dtype must be a floating point dtype, got {dtype}")
        x = _as_tensor("xyz", xyz, dtype, device)
        _check_shape("xyz", x, None)
        if x.shape[0] == 0:
            raise InputError("xyz is empty: a point cloud needs at least one point")
        if not torch.isfinite(x).all():
            bad = int((~torch.isfinite(x)).any(dim=1).sum())
            raise NonFiniteError(f"xyz has {bad} point(s) with NaN or infinite coordinates")
        device = x.device
        if rgb is None:
            c = torch.full_like(x, 0.5)
        else:
            c = _as_tensor("rgb", rgb, dtype, device)
            _check_shape("rgb", c, x.shape[0])
            if torch.isfinite(c).all() and c.numel() and c.max() > 1.0:
                if c.min() >= 0 and c.max() <= 255:
                    warnings.warn("rgb looks like 0-255 colours (max > 1); scaling by 1/255", stacklevel=2)
                    c = c / 255.0
        if normals is None:
            from .ops.geometry import estimate_normals

            if x.shape[0] < 3:
                raise InputError(f"xyz has {x.shape[0]} point(s): normals cannot be estimated from fewer than 3 "
                                 "(pass normals)")
            # centred in float64 first: open3d's PCA sums squares, which far from the origin
            # (offset 1e6 and more) cancels catastrophically and gives wrong normals
            x64 = (xyz.detach().cpu().double().numpy() if isinstance(xyz, torch.Tensor)
                   else np.asarray(xyz, dtype=np.float64))
            nrm = torch.from_numpy(estimate_normals(x64 - x64.mean(0))).to(dtype=dtype, device=device)
        else:
            nrm = _as_tensor("normals", normals, dtype, device)
            _check_shape("normals", nrm, x.shape[0])
            if torch.isfinite(nrm).all():
                length = nrm.norm(dim=1, keepdim=True)
                if (length < 1e-12).any():
                    raise InputError(f"normals has {int((length < 1e-12).sum())} zero-length vector(s)")
                nrm = nrm / length
        return cls(x, nrm, c)

    @classmethod
    def from_open3d(cls, pcd: Any, points: Optional[int] = None, *, seed: int = 0,
                    dtype: Optional[torch.dtype] = None) -> "PointCloud":
        """From an ``open3d.geometry.PointCloud`` (normals estimated if absent), or an
        ``open3d.geometry.TriangleMesh``, sampled as :meth:`from_trimesh` samples a mesh
        (``points`` samples, default 10000; vertex colours; for its texture use
        :func:`pointstyle.io.as_cloud`, which reads it through the triangle UVs)."""
        if type(pcd).__name__ == "TriangleMesh":
            import trimesh

            tm = trimesh.Trimesh(np.asarray(pcd.vertices), np.asarray(pcd.triangles), process=False)
            if pcd.has_vertex_colors():
                rgba = np.full((len(tm.vertices), 4), 255, dtype=np.uint8)
                rgba[:, :3] = np.round(np.asarray(pcd.vertex_colors).clip(0, 1) * 255)
                tm.visual.vertex_colors = rgba
            return cls.from_trimesh(tm, points, seed=seed, dtype=dtype)
        xyz = np.asarray(pcd.points)
        normals = np.asarray(pcd.normals) if pcd.has_normals() else None
        rgb = np.asarray(pcd.colors) if pcd.has_colors() else None
        return cls.create(xyz, normals, rgb, dtype=dtype or precise_dtype(xyz))

    @classmethod
    def from_trimesh(
        cls,
        geom: Any,
        points: Optional[int] = None,
        *,
        seed: int = 0,
        dtype: Optional[torch.dtype] = None,
    ) -> "PointCloud":
        """From a ``trimesh.PointCloud`` or a ``trimesh.Trimesh``.

        A mesh is sampled uniformly over its surface (``points`` samples, default
        10000, fixed by ``seed``); colours come from the texture (UV lookup) when
        the mesh has one, else from barycentric interpolation of vertex colours,
        else mid grey. Normals are the face normals of the sampled faces.
        """
        import trimesh

        if isinstance(geom, trimesh.PointCloud):
            xyz = np.asarray(geom.vertices)
            dtype = dtype or precise_dtype(xyz)
            rgb = None
            colors = getattr(geom, "colors", None)
            if colors is not None and len(colors) == len(xyz):
                rgb = np.asarray(colors)[:, :3].astype(np.float64) / 255.0
            return cls.create(xyz, None, rgb, dtype=dtype)
        if not isinstance(geom, trimesh.Trimesh):
            raise InputTypeError(f"geom must be a trimesh.Trimesh or trimesh.PointCloud, got {type(geom).__name__}")
        if len(geom.faces) == 0:
            raise InputError("mesh has no faces to sample (pass a trimesh.PointCloud for a cloud)")
        n = 10000 if points is None else int(points)
        if n < 1:
            raise InputError(f"points must be a positive integer, got {points}")
        dtype = dtype or precise_dtype(np.asarray(geom.vertices, dtype=np.float64))
        xyz, face_idx = trimesh.sample.sample_surface(geom, n, seed=seed)
        normals = np.asarray(geom.face_normals)[face_idx]
        rgb = _mesh_colours(geom, xyz, face_idx)
        return cls.create(xyz, normals, rgb, dtype=dtype)

    # ------------------------------------------------------------------ conversion
    def to_open3d(self) -> Any:
        """An ``open3d.geometry.PointCloud`` with points, normals and colours (float64)."""
        import open3d as o3d

        pcd = o3d.geometry.PointCloud()
        pcd.points = o3d.utility.Vector3dVector(self.xyz.detach().cpu().double().numpy())
        pcd.normals = o3d.utility.Vector3dVector(self.normals.detach().cpu().double().numpy())
        pcd.colors = o3d.utility.Vector3dVector(self.rgb.detach().cpu().double().numpy())
        return pcd

    def to_trimesh(self) -> Any:
        """A ``trimesh.PointCloud`` with 8-bit RGBA colours (normals kept in metadata)."""
        import trimesh

        rgba = np.concatenate([np.round(self.rgb.detach().cpu().numpy() * 255), np.full((len(self), 1), 255)], 1)
        pc = trimesh.PointCloud(self.xyz.detach().cpu().numpy(), colors=rgba.astype(np.uint8))
        pc.metadata["normals"] = self.normals.detach().cpu().numpy()
        return pc

    def numpy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(xyz, normals, rgb)`` as numpy arrays."""
        return tuple(t.detach().cpu().numpy() for t in (self.xyz, self.normals, self.rgb))  # type: ignore[return-value]

    def to(self, dtype: Optional[torch.dtype] = None, device: Any = None) -> "PointCloud":
        """A copy with another dtype and/or device."""
        return PointCloud(*(t.to(dtype=dtype, device=device) for t in (self.xyz, self.normals, self.rgb)))

    def with_rgb(self, rgb: torch.Tensor) -> "PointCloud":
        """The same points with new colours (validated)."""
        return PointCloud(self.xyz, self.normals, rgb.detach().to(self.xyz))

    def with_xyz(self, xyz: torch.Tensor, normals: Optional[torch.Tensor] = None) -> "PointCloud":
        """The same colours at new positions (and optionally new normals)."""
        return PointCloud(xyz.detach().to(self.xyz), self.normals if normals is None else normals.detach().to(self.xyz),
                          self.rgb)

    def take(self, index: Any) -> "PointCloud":
        """The points at ``index`` (a 1-D integer tensor or array, in that order; repeats allowed)."""
        idx = torch.as_tensor(index, dtype=torch.long).to(self.xyz.device)
        return PointCloud(self.xyz[idx], self.normals[idx], self.rgb[idx])

    def subsample(self, n: int, seed: int = 0) -> "PointCloud":
        """A random subset of ``n`` points (all of them if ``n >= len(self)``), fixed by ``seed``."""
        if n >= len(self):
            return self
        g = torch.Generator().manual_seed(seed)
        return self.take(torch.randperm(len(self), generator=g)[:n])

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    def __repr__(self) -> str:
        return f"PointCloud(N={len(self)}, dtype={self.xyz.dtype}, device={self.xyz.device})"


def _mesh_colours(mesh: Any, xyz: np.ndarray, face_idx: np.ndarray) -> Optional[np.ndarray]:
    """Colours of surface samples of a trimesh mesh: texture, vertex colours, or None."""
    import trimesh

    visual = mesh.visual
    tri = mesh.triangles[face_idx]
    bary = trimesh.triangles.points_to_barycentric(tri, xyz)
    if isinstance(visual, trimesh.visual.texture.TextureVisuals) and visual.uv is not None:
        material = visual.material
        image = getattr(material, "image", None) or getattr(material, "baseColorTexture", None)
        if image is not None:
            uv = np.einsum("nk,nkd->nd", bary, np.asarray(visual.uv)[mesh.faces[face_idx]])
            img = np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0
            h, w = img.shape[:2]
            u = np.clip(np.mod(uv[:, 0], 1.0) * (w - 1), 0, w - 1)
            v = np.clip((1.0 - np.mod(uv[:, 1], 1.0)) * (h - 1), 0, h - 1)
            return _bilinear(img, u, v)
        visual = visual.to_color()
    if visual.kind == "vertex":
        vc = np.asarray(visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0
        return np.einsum("nk,nkd->nd", bary, vc[mesh.faces[face_idx]]).clip(0, 1)
    if visual.kind == "face":
        return np.asarray(visual.face_colors, dtype=np.float64)[face_idx, :3] / 255.0
    return None


def _bilinear(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    u0 = np.floor(u).astype(int)
    v0 = np.floor(v).astype(int)
    u1 = np.minimum(u0 + 1, w - 1)
    v1 = np.minimum(v0 + 1, h - 1)
    fu = (u - u0)[:, None]
    fv = (v - v0)[:, None]
    top = img[v0, u0] * (1 - fu) + img[v0, u1] * fu
    bot = img[v1, u0] * (1 - fu) + img[v1, u1] * fu
    return (top * (1 - fv) + bot * fv).clip(0, 1)
