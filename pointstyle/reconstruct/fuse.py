"""Depth maps to one surface: a truncated signed distance volume (open3d's scalable TSDF), marching cubes.

Two passes: the depths the neighbours confirmed first; then, for the mask
pixels the first surface does not cover when seen from their own view (what
stereo could not resolve: a uniform wall, repeated bricks along the epipolar
line), a smooth fill of that view's depth, clipped to the visual hull's range.
Pieces of surface that no view's mask contains, or that are small and
detached, are removed.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..capture import Camera
from .views import MeshScene

__all__ = ["TSDF", "clean_mesh"]


class TSDF:
    """A sparse TSDF volume over the unit frame (open3d's tensor ``VoxelBlockGrid``).

    Args:
        voxel: voxel edge (unit frame).
        trunc: truncation distance, in voxels.
        blocks: capacity of the block hash map (8^3 voxels a block; it grows when full).
    """

    def __init__(self, voxel: float, trunc: float = 4.0, blocks: int = 40_000) -> None:
        import open3d as o3d

        self.voxel = float(voxel)
        self.trunc = float(trunc)
        self._any = False
        self._o3d = o3d
        self._grid = o3d.t.geometry.VoxelBlockGrid(
            attr_names=("tsdf", "weight"), attr_dtypes=(o3d.core.float32, o3d.core.float32),
            attr_channels=((1), (1)), voxel_size=self.voxel, block_resolution=8, block_count=blocks,
            device=o3d.core.Device("CPU:0"))

    def integrate(self, cam: Camera, depth: np.ndarray) -> None:
        """Add one view's ``(H, W)`` depth along the optical axis (``nan``: none)."""
        o3d = self._o3d
        d = np.ascontiguousarray(np.where(np.isfinite(depth) & (depth < 1e6), depth, 0.0).astype(np.float32))
        if not (d > 0).any():
            return
        img = o3d.t.geometry.Image(o3d.core.Tensor(d))
        K = o3d.core.Tensor(np.ascontiguousarray(cam.K, dtype=np.float64))
        E = o3d.core.Tensor(np.ascontiguousarray(cam.extrinsic, dtype=np.float64))
        far = float(d.max()) * 1.01 + 1.0
        blocks = self._grid.compute_unique_block_coordinates(img, K, E, 1.0, far, self.trunc)
        self._grid.integrate(blocks, img, K, E, 1.0, far, self.trunc)
        self._any = True

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """``(vertices, faces)`` of the zero level (every voxel seen at least once)."""
        if not self._any:
            return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
        m = self._grid.extract_triangle_mesh(weight_threshold=0.5)
        if m.is_empty():
            return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
        return m.vertex.positions.numpy().astype(np.float64), m.triangle.indices.numpy().astype(np.int64)


def clean_mesh(v: np.ndarray, f: np.ndarray, cams: Sequence[Camera], masks: Sequence[np.ndarray], *,
               min_fraction: float = 0.02, outside_views: int = 1) -> np.ndarray:
    """Faces to keep: those inside every view's mask that sees them (at most ``outside_views`` views
    may disagree, for masks a pixel off), in connected pieces of at least ``min_fraction`` of the faces.

    Returns:
        ``(F,)`` bool.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    if not len(f):
        return np.zeros(0, dtype=bool)
    centre = v[f].mean(axis=1)
    outside = np.zeros(len(f), dtype=np.int64)
    for cam, m in zip(cams, masks):
        uv, z = cam.project(centre)
        ui, vi = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
        inside = (z > 0) & (ui >= 0) & (ui < m.shape[1]) & (vi >= 0) & (vi < m.shape[0])
        bad = np.zeros(len(f), dtype=bool)
        bad[inside] = ~m[vi[inside], ui[inside]]
        outside += bad
    keep = outside <= outside_views
    # connected pieces over shared vertices
    fk = np.flatnonzero(keep)
    if not len(fk):
        return keep
    rows = np.repeat(fk, 3)
    cols = f[fk].ravel()
    g = sp.coo_matrix((np.ones(len(rows)), (rows, cols + len(f))), shape=(len(f) + len(v), len(f) + len(v)))
    n, lab = connected_components(g, directed=False)
    lab_f = lab[fk]
    size = np.bincount(lab_f, minlength=n)
    big = size[lab_f] >= min_fraction * len(fk)
    out = np.zeros(len(f), dtype=bool)
    out[fk[big]] = True
    return out


def coverage_holes(v: np.ndarray, f: np.ndarray, cam: Camera, mask: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: mask pixels whose ray misses the surface ``(v, f)``."""
    hits = MeshScene(v, f).cast(cam)
    return mask & ~hits.mask
