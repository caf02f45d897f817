"""The visual hull: the largest shape whose silhouettes fit inside every mask.

Each view contributes the signed distance (pixels) to its mask's boundary,
read at the projection of a point and turned into the unit frame's length by
the point's depth over the focal length; the hull's implicit function is the
minimum over the views (and the unit sphere), so its zero level is the hull
surface, found by marching cubes with sub-voxel accuracy. A view a point
projects outside of (or behind) says nothing about it (a photo may cut the
object off); a point fewer than a fifth of the views (and at least two) show
is outside.

The hull is exact where a silhouette is, and only there: a concavity (a
recessed window) or a facade seen from the front only is bulged out towards
the cameras. It gives the stereo search its depth range and fills what
stereo cannot see.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..capture import Camera

__all__ = ["mask_distance", "hull_field", "hull_mesh"]


def mask_distance(mask: np.ndarray) -> np.ndarray:
    """Signed distance in pixels from each pixel centre to the mask's boundary, positive inside."""
    from scipy.ndimage import distance_transform_edt

    m = np.asarray(mask, dtype=bool)
    if m.all():
        return np.full(m.shape, 1e6)
    inside = distance_transform_edt(m)
    outside = distance_transform_edt(~m)
    return np.where(m, inside - 0.5, 0.5 - outside)


def hull_field(points: np.ndarray, cameras: Sequence[Camera], distances: Sequence[np.ndarray]) -> np.ndarray:
    """The hull's implicit function at ``points: (n, 3)`` (unit frame): positive inside, in unit-frame length.

    Args:
        points: where to evaluate.
        cameras: unit-frame cameras, one per view, at the resolution of ``distances``.
        distances: per view, :func:`mask_distance` of its mask.
    """
    import torch
    import torch.nn.functional as F

    x = torch.from_numpy(np.ascontiguousarray(points, dtype=np.float32))
    f = 1.0 - x.norm(dim=1)  # the unit sphere bounds everything
    seen = torch.zeros(len(x), dtype=torch.int32)
    for cam, dist in zip(cameras, distances):
        P = torch.from_numpy(cam.P.astype(np.float32))
        q = x @ P[:, :3].T + P[:, 3]
        z = q[:, 2]
        zs = torch.where(z > 1e-6, z, torch.ones_like(z))
        u, v = q[:, 0] / zs, q[:, 1] / zs
        h, w = dist.shape
        ok = (z > 1e-6) & (u >= -0.5) & (u <= w - 0.5) & (v >= -0.5) & (v <= h - 0.5)
        grid = torch.stack([(2 * u + 1) / w - 1, (2 * v + 1) / h - 1], -1)[None, None]
        d = F.grid_sample(torch.from_numpy(dist.astype(np.float32))[None, None], grid, mode="bilinear",
                          padding_mode="border", align_corners=False)[0, 0, 0]
        metric = d * zs / float(cam.K[0, 0])
        f = torch.where(ok, torch.minimum(f, metric), f)
        seen += ok.to(torch.int32)
    # a point (almost) no photo shows is not part of the object: nothing says it is
    min_seen = max(2, len(cameras) // 5)
    f = torch.where(seen >= min_seen, f, torch.clamp(f, max=-1e-3))
    return f.numpy().astype(np.float64)


def hull_mesh(cameras: Sequence[Camera], masks: Sequence[np.ndarray], resolution: int = 128,
              chunk: int = 1 << 20) -> tuple[np.ndarray, np.ndarray, float]:
    """The visual hull as a triangle mesh in the unit frame, on a ``resolution``^3 grid over ``[-1, 1]^3``.

    Evaluated coarse to fine: the full grid at a quarter of the resolution, then only the cells
    within two coarse cells of the surface.

    Returns:
        ``(vertices (V, 3), faces (F, 3), voxel)``: faces oriented outwards; ``voxel`` the grid step.
    """
    from skimage.measure import marching_cubes

    dists = [mask_distance(m) for m in masks]
    n = int(resolution)
    step = 2.0 / (n - 1)
    axis = np.linspace(-1.0, 1.0, n)
    coarse = max(8, n // 4)
    ca = np.linspace(-1.0, 1.0, coarse)
    cg = np.stack(np.meshgrid(ca, ca, ca, indexing="ij"), -1).reshape(-1, 3)
    fc = hull_field(cg, cameras, dists).reshape(coarse, coarse, coarse)
    cstep = 2.0 / (coarse - 1)
    # fine values where the coarse field is within two coarse cells of zero; elsewhere its sign is kept
    near = np.abs(fc) < 2.0 * cstep * 1.8
    if not (fc > 0).any():
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), step
    idx = np.clip(np.round((axis + 1.0) / cstep).astype(np.int64), 0, coarse - 1)
    f = np.where(fc[np.ix_(idx, idx, idx)] > 0, 4.0 * cstep, -4.0 * cstep)
    band = near[np.ix_(idx, idx, idx)]
    pts = np.argwhere(band)
    for s in range(0, len(pts), chunk):
        p = pts[s:s + chunk]
        f[p[:, 0], p[:, 1], p[:, 2]] = hull_field(axis[p], cameras, dists)
    if not (f > 0).any():
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), step
    v, faces, _, _ = marching_cubes(f, level=0.0, spacing=(step, step, step))
    v = v - 1.0
    return v, faces[:, ::-1].astype(np.int64), step  # outward: marching cubes orders them inwards here
