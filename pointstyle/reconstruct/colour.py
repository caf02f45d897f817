"""Colours from the photos: each surface point takes the views that see it best.

A view sees a point when the point projects inside its photo and mask, faces
it, and is not hidden by the surface itself (its depth agrees with the
reconstruction's depth at that pixel: open3d ray casting). Among the views
that see a point, the ``best`` with the largest weight (how squarely the
view sees it, times how many pixels a unit of surface covers there) are
blended by that weight. A point no view sees keeps no colour (``seen = 0``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..capture import Camera
from .views import MeshScene

__all__ = ["project_colours"]


def _bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``(n, C)`` bilinear samples of ``img: (H, W, C)`` at pixel coordinates ``uv: (n, 2)`` (edges clamped)."""
    import torch
    import torch.nn.functional as F

    h, w = img.shape[:2]
    t = torch.from_numpy(np.ascontiguousarray(img, dtype=np.float32)).permute(2, 0, 1)[None]
    g = torch.from_numpy(np.stack([(2 * uv[:, 0] + 1) / w - 1, (2 * uv[:, 1] + 1) / h - 1], -1).astype(np.float32))
    out = F.grid_sample(t, g[None, None], mode="bilinear", padding_mode="border", align_corners=False)
    return out[0, :, 0].T.numpy().astype(np.float64)


def project_colours(points: np.ndarray, normals: np.ndarray, cams: Sequence[Camera], images: Sequence[np.ndarray],
                    masks: Sequence[np.ndarray], scene: MeshScene, *, tolerance: float, best: int = 3,
                    min_cos: float = 0.15, occlusion_size: int = 800) -> tuple[np.ndarray, np.ndarray]:
    """Blend each point's colour from the views that see it best.

    Args:
        points, normals: ``(n, 3)`` surface points and unit normals (unit frame).
        cams, images, masks: the views (same resolution per view).
        scene: the reconstructed surface, for occlusion.
        tolerance: how far behind the surface seen at a pixel a point may lie and still count as seen.
        best: how many views are blended.
        min_cos: a view at a grazing angle (cosine below this) does not count.
        occlusion_size: the occlusion test casts rays at most this many pixels across per view.

    Returns:
        ``(rgb (n, 3), seen (n,))``: colours in [0, 1] (0 where unseen) and the number of views that see each point.
    """
    n = len(points)
    top_w = np.zeros((n, best))
    top_c = np.zeros((n, best, 3))
    seen = np.zeros(n, dtype=np.int64)
    for cam, img, m in zip(cams, images, masks):
        # occlusion from a ray cast of at most occlusion_size pixels across (the tolerance covers the rest)
        s_occ = min(1.0, occlusion_size / max(cam.width, cam.height))
        occ = cam.scaled(s_occ) if s_occ < 1.0 else cam
        hits = scene.cast(occ)
        uv, z = cam.project(points)
        ui, vi = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
        h, w = m.shape
        ok = (z > 0) & (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
        idx = np.flatnonzero(ok)
        ok_idx = idx[m[vi[idx], ui[idx]]]
        to_cam = cam.centre - points[ok_idx]
        dist = np.linalg.norm(to_cam, axis=1)
        cos = (normals[ok_idx] * to_cam).sum(1) / np.maximum(dist, 1e-12)
        ou = np.clip(np.round((uv[ok_idx, 0] + 0.5) * s_occ - 0.5).astype(np.int64), 0, occ.width - 1)
        ov = np.clip(np.round((uv[ok_idx, 1] + 0.5) * s_occ - 0.5).astype(np.int64), 0, occ.height - 1)
        surf = hits.depth[ov, ou]
        vis = (cos > min_cos) & (z[ok_idx] <= surf + tolerance)
        sel = ok_idx[vis]
        if not len(sel):
            continue
        seen[sel] += 1
        wgt = cos[vis] ** 2 * (cam.K[0, 0] / z[sel]) ** 2
        col = _bilinear(img, uv[sel])
        # insert into the running top-k (replace the smallest weight when larger)
        slot = np.argmin(top_w[sel], axis=1)
        better = wgt > top_w[sel, slot]
        s2, k2 = sel[better], slot[better]
        top_w[s2, k2] = wgt[better]
        top_c[s2, k2] = col[better]
    tot = top_w.sum(1)
    rgb = np.where(tot[:, None] > 0, (top_c * top_w[..., None]).sum(1) / np.maximum(tot, 1e-300)[:, None], 0.0)
    return np.clip(rgb, 0, 1), seen
