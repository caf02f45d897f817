"""Offsets: how the positions move when ``offsets=True``.

Two parametrisations, one interface (``params()``, ``positions(xyz)``, ``fold_term``
and ``to_result(content, scale, dtype)``):

- :class:`PointOffsets` (a cloud content): a free 3-D offset per point, its
  length kept below ``offset_limit`` by :func:`bounded_offsets`;
- :class:`MeshOffsets` (a mesh content): one height per vertex along its
  smoothed normal, the surface samples moved with their face's vertices, with a
  fold barrier.

Both are regularised by the same kNN Laplacian on the displacement of the
points the style sees (:func:`~pointstyle.transfer.objective.laplacian_sq`).
The flip and self-intersection back-off applied after the run is
:func:`pointstyle.mesh.back_off`.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import torch

from ..ops import geometry
from ..ops.determinism import det_mean

__all__ = ["bounded_offsets", "PointOffsets", "MeshOffsets", "offsets_for"]


def bounded_offsets(raw: torch.Tensor, limit: float) -> torch.Tensor:
    """Offsets whose length is ``limit * tanh(|raw| / limit)`` < ``limit``, along ``raw``
    (smooth at 0: ``|raw|`` is computed with a tiny floor)."""
    length = torch.sqrt((raw ** 2).sum(-1, keepdim=True) + (1e-6 * limit) ** 2)
    return raw * (limit * torch.tanh(length / limit) / length)


def _sparse(matrix: Any, dtype: torch.dtype) -> torch.Tensor:
    coo = matrix.tocoo()
    index = torch.from_numpy(np.stack([coo.row, coo.col]).astype(np.int64))
    return torch.sparse_coo_tensor(index, torch.from_numpy(coo.data).to(dtype), coo.shape,
                                   check_invariants=False).coalesce()


class PointOffsets:
    """Free offsets of a cloud's points: one 3-D vector each, shorter than ``limit``
    (:func:`bounded_offsets`), regularised on the kNN graph."""

    def __init__(self, xyz: torch.Tensor, limit: float) -> None:
        self.raw = torch.zeros_like(xyz, requires_grad=True)
        self.limit = limit

    def params(self) -> list[torch.Tensor]:
        return [self.raw]

    def positions(self, xyz: torch.Tensor) -> torch.Tensor:
        return xyz + bounded_offsets(self.raw, self.limit)

    #: no fold barrier for free points (see :meth:`MeshOffsets.fold_term`)
    fold_term = None

    def to_result(self, content: Any, scale: torch.Tensor, dtype: torch.dtype
                  ) -> tuple[torch.Tensor, torch.Tensor, None]:
        """``(xyz, normals, None)`` in the content's coordinates, moved in float64 (large coordinates keep
        their precision), normals estimated anew and turned to the content's side."""
        moved = bounded_offsets(self.raw.detach().cpu(), self.limit).double().cpu() * scale
        xyz = (content.xyz.double() + moved).to(dtype)
        normals = torch.from_numpy(geometry.estimate_normals(xyz.double().numpy())).to(dtype)
        flip = (normals * content.normals.to(dtype)).sum(1) < 0
        normals[flip] = -normals[flip]
        return xyz, normals, None


class MeshOffsets:
    """Offsets of a mesh content: one height per vertex along its libigl vertex normal (bounded by
    ``limit`` through a tanh), that normal displacement smoothed over the vertices within a few
    sample spacings, samples moved barycentrically with their face's vertices.

    Why this shape (measured on pyvista's ant and nut; ``benchmarks/results/mesh.md`` and ``benchmarks/CHANGELOG.md``): a
    cotangent-Laplacian energy on the heights (:func:`pointstyle.mesh.smoothness_operator`) is
    about ``16 (l / h)^4`` times the cloud's kNN term for the same smooth field (``l`` the mean
    edge, ``h`` the sample spacing) and, on a mesh with slivers, its ``M^-1 L`` reaches 1e5: the
    joint L-BFGS stalled, colours included. So the regulariser is:

    - the cloud's own term on the *samples'* displacement (``laplacian_sq``, the weight and units
      of a cloud with free offsets);
    - the normal displacement smoothed with a Gaussian of radius ``smooth_radius`` sample spacings
      (:attr:`K`, row-normalised, so a length stays below ``limit``): raw vertex normals flip
      sliver faces under a small uniform inflation, the smoothed ones do not, and detail finer
      than the samples is invisible to the style anyway;
    - a fold barrier (:meth:`fold`): zero unless a face's normal shrinks below ``tau`` of its
      rest length along its rest direction.
    """

    smooth_radius = 4.0  # in sample spacings
    fold_weight = 100.0
    #: heights are ``gain`` x the variable: the colour / height balance of the joint L-BFGS (1 slowed
    #: the colours; smaller gains moved the surface less for the same loss)
    gain = 0.3

    def __init__(self, surface: Any, centre: torch.Tensor, scale: torch.Tensor, h: float, dtype: torch.dtype,
                 limit: float) -> None:
        import scipy.sparse as sp
        from scipy.spatial import cKDTree

        from .. import mesh as mesh_

        v = (surface.mesh.vertices - centre.numpy()) / float(scale)  # the normalised frame of the run
        f = np.ascontiguousarray(surface.mesh.faces, dtype=np.int64)
        self.normals = torch.from_numpy(mesh_.vertex_normals(v, f)).to(dtype)
        self.bary = _sparse(surface.matrix(), dtype)
        r = self.smooth_radius * h
        tree = cKDTree(v)
        near = tree.sparse_distance_matrix(tree, 2.0 * r, output_type="coo_matrix")  # no zero distances
        W = sp.coo_matrix((np.exp(-(near.data / r) ** 2), (near.row, near.col)), shape=(len(v), len(v))).tocsr()
        W = W + sp.identity(len(v), format="csr")
        self.K = _sparse(sp.diags(1.0 / np.asarray(W.sum(1)).ravel()) @ W, dtype)
        self.v = torch.from_numpy(np.ascontiguousarray(v)).to(dtype)
        self.faces = torch.from_numpy(f)
        c0 = self._cross(self.v)
        self.rest = c0 / (c0 ** 2).sum(-1, keepdim=True).clamp_min(1e-300)  # c0 / |c0|^2
        self.raw = torch.zeros(len(v), 1, dtype=dtype, requires_grad=True)
        self.surface, self.limit = surface, limit
        self._d: Optional[torch.Tensor] = None

    def _cross(self, v: torch.Tensor) -> torch.Tensor:
        a, b, c = v[self.faces[:, 0]], v[self.faces[:, 1]], v[self.faces[:, 2]]
        return torch.cross(b - a, c - a, dim=-1)

    def vertex_displacement(self, limit: float) -> torch.Tensor:
        heights = limit * torch.tanh(self.raw * self.gain / limit)
        return torch.sparse.mm(self.K, heights * self.normals)

    def sample_displacement(self, d: torch.Tensor) -> torch.Tensor:
        return torch.sparse.mm(self.bary, d)

    def fold(self, d: torch.Tensor, tau: float = 0.5) -> torch.Tensor:
        """Mean over faces of ``relu(tau - c1 . c0 / |c0|^2)^2 / tau^2`` (``c``: the cross product of
        two edges at rest and displaced): 0 until a face shrinks or turns to ``tau``."""
        s = (self._cross(self.v + d) * self.rest).sum(-1)
        return det_mean(torch.relu(tau - s) ** 2) / tau ** 2

    def to(self, device: torch.device) -> "MeshOffsets":
        """Its tensors on ``device`` (prepared on the CPU; ``raw`` stays a leaf)."""
        if device.type != "cpu":
            for name in ("normals", "bary", "K", "v", "faces", "rest"):
                setattr(self, name, getattr(self, name).to(device))
            self.raw = self.raw.detach().to(device).requires_grad_(True)
        return self

    def params(self) -> list[torch.Tensor]:
        return [self.raw]

    def positions(self, xyz: torch.Tensor) -> torch.Tensor:
        """The samples ``xyz`` moved with the displaced vertices (the displacement is kept for :meth:`fold_term`)."""
        self._d = self.vertex_displacement(self.limit)
        return xyz + self.sample_displacement(self._d)

    def fold_term(self) -> torch.Tensor:
        """The weighted fold barrier of the displacement of the last :meth:`positions`."""
        return self.fold_weight * self.fold(self._d)

    def to_result(self, content: Any, scale: torch.Tensor, dtype: torch.dtype
                  ) -> tuple[torch.Tensor, torch.Tensor, np.ndarray]:
        """``(xyz, normals, vertex_offsets)`` in the content's coordinates: the samples follow the displaced
        mesh, their normals are its face normals, ``vertex_offsets`` the ``(V, 3)`` displacement."""
        from ..mesh import face_normals

        surface = self.surface
        with torch.no_grad():
            vertex_offsets = (self.vertex_displacement(self.limit).double().cpu() * scale).numpy()
        moved_v = surface.mesh.vertices + vertex_offsets
        xyz = (content.xyz.double() + torch.from_numpy(surface.matrix() @ vertex_offsets)).to(dtype)
        normals = torch.from_numpy(face_normals(moved_v, surface.mesh.faces)[surface.face]).to(dtype)
        return xyz, normals, vertex_offsets


def offsets_for(cfg: Any, c: Any, xyz: torch.Tensor, surface: Optional[Any], centre: torch.Tensor,
                scale: torch.Tensor, h: float, dtype: torch.dtype, device: torch.device
                ) -> "PointOffsets | MeshOffsets | None":
    """The offsets of a stage: ``None`` without ``cfg.offsets``, a mesh's along its normals when the
    stage's points ``c`` are a mesh's samples (``surface``), else free per-point offsets of ``xyz``
    (the points on ``device``).

    Raises:
        InputError: ``surface`` does not hold one sample per point of ``c``.
    """
    from ..errors import InputError

    if not cfg.offsets:
        return None
    limit = cfg.offset_limit  # content diagonal is 1 after normalising
    if surface is not None:  # a mesh: vertices move along their normals
        if len(surface.face) != len(c):
            raise InputError(f"surface has {len(surface.face)} samples, the content {len(c)} points")
        return MeshOffsets(surface, centre, scale, h, dtype, limit).to(device)
    return PointOffsets(xyz, limit)
