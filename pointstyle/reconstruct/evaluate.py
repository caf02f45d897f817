"""Scores of a reconstruction: against a known surface, and against photos it was not made from.

- :func:`surface_scores`: Chamfer distance to the true surface (as a fraction
  of the true surface's bounding-box diagonal) and normal consistency, both
  over the part of the truth the cameras see (what no camera sees cannot be
  reconstructed, and is not asked for).
- :func:`view_scores`: per view, the silhouette IoU of the reconstruction
  against the mask, and the PSNR of its colours against the photo inside the
  mask (a mask pixel the reconstruction misses counts as black).
- :func:`sparse_scores`: the same two for a sparse cloud (COLMAP's), splatted
  into the views, as a reference.

The reconstruction is rendered as it is saved: its mesh, coloured per pixel
from its dense cloud (the 4 nearest points, inverse-distance weights).
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from ..capture import Camera, Capture
from .views import MeshScene

__all__ = ["sample_surface", "surface_scores", "render_reconstruction", "view_scores", "sparse_scores", "psnr"]


def sample_surface(v: np.ndarray, f: np.ndarray, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-uniform points ``(n, 3)`` on a mesh and their face normals ``(n, 3)``."""
    rng = np.random.default_rng(seed)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = 0.5 * np.linalg.norm(fn, axis=1)
    fi = rng.choice(len(f), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    b = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    p = np.einsum("nk,nkd->nd", b, v[f[fi]])
    nn = fn[fi] / np.maximum(np.linalg.norm(fn[fi], axis=1, keepdims=True), 1e-12)
    return p, nn


def _seen_by(points: np.ndarray, normals: np.ndarray, cams: Sequence[Camera], scene: MeshScene,
             tolerance: float) -> np.ndarray:
    """Points of ``scene``'s surface that at least one camera sees (in frame, facing, not occluded)."""
    seen = np.zeros(len(points), dtype=bool)
    for cam in cams:
        hits = scene.cast(cam)
        uv, z = cam.project(points)
        ui, vi = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
        ok = (z > 0) & (ui >= 0) & (ui < cam.width) & (vi >= 0) & (vi < cam.height)
        idx = np.flatnonzero(ok)
        facing = (normals[idx] * (cam.centre - points[idx])).sum(1) != 0
        vis = facing & (z[idx] <= hits.depth[vi[idx], ui[idx]] + tolerance)
        seen[idx[vis]] = True
    return seen


def surface_scores(rec_v: np.ndarray, rec_f: np.ndarray, true_v: np.ndarray, true_f: np.ndarray,
                   cams: Sequence[Camera], *, samples: int = 200_000) -> dict[str, float]:
    """Chamfer distance and normal consistency of a reconstruction against the truth (one frame, both meshes).

    Returns:
        ``chamfer``: mean of accuracy and completeness, over the truth's bounding-box diagonal;
        ``accuracy``: mean distance of reconstruction samples to the truth (same unit);
        ``completeness``: mean distance of the seen truth's samples to the reconstruction;
        ``normal_consistency``: mean ``|n_rec . n_true|`` at nearest points, both ways;
        ``seen_fraction``: the part of the true surface some camera sees.
    """
    from scipy.spatial import cKDTree

    diag = float(np.linalg.norm(true_v.max(0) - true_v.min(0)))
    pr, nr = sample_surface(rec_v, rec_f, samples, seed=1)
    pt, nt = sample_surface(true_v, true_f, samples, seed=2)
    scene = MeshScene(true_v, true_f)
    seen = _seen_by(pt, nt, cams, scene, tolerance=1e-3 * diag)
    pt, nt = pt[seen], nt[seen]
    d_rt, i_rt = cKDTree(pt).query(pr, workers=-1)
    d_tr, i_tr = cKDTree(pr).query(pt, workers=-1)
    acc, comp = float(d_rt.mean()) / diag, float(d_tr.mean()) / diag
    nc = 0.5 * (np.abs((nr * nt[i_rt]).sum(1)).mean() + np.abs((nt * nr[i_tr]).sum(1)).mean())
    return {"chamfer": 0.5 * (acc + comp), "accuracy": acc, "completeness": comp,
            "normal_consistency": float(nc), "seen_fraction": float(seen.mean())}


def render_reconstruction(scene: MeshScene, points: np.ndarray, rgb: np.ndarray, cam: Camera,
                          tree: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """``(image (H, W, 3), hit mask (H, W))`` of a reconstruction seen by ``cam``: its mesh, each pixel coloured
    from the 4 nearest points of its dense cloud (``points``, ``rgb``; same frame as the mesh)."""
    from scipy.spatial import cKDTree

    tree = tree if tree is not None else cKDTree(points)
    hits = scene.cast(cam)
    img = np.zeros((cam.height, cam.width, 3))
    m = hits.mask
    if m.any():
        tri = scene.faces[hits.face[m]].astype(np.int64)
        x = np.einsum("nk,nkd->nd", hits.bary[m], scene.vertices[tri].astype(np.float64))
        d, i = tree.query(x, k=4, workers=-1)
        w = 1.0 / np.maximum(d, 1e-9)
        img[m] = (rgb[i] * w[..., None]).sum(1) / w.sum(1, keepdims=True)
    return img, m


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """PSNR in dB of two [0, 1] images over ``mask``."""
    mse = float(((a[mask] - b[mask]) ** 2).mean()) if mask.any() else float("nan")
    return float(10 * np.log10(1.0 / max(mse, 1e-12)))


def view_scores(rec: Any, capture: Capture, views: Sequence[int], *, scale: float = 1.0,
                truth: Optional[Sequence[np.ndarray]] = None) -> list[dict[str, float]]:
    """Silhouette IoU and PSNR inside the mask of a :class:`~pointstyle.reconstruct.Reconstruction`
    in ``capture``'s views (``truth``: the photos to compare with, default the capture's own).

    Returns:
        One ``{"view", "iou", "psnr"}`` per view.
    """
    from scipy.spatial import cKDTree

    v = capture.to_unit(rec.vertices)
    pts = capture.to_unit(rec.cloud.xyz.double().numpy())
    rgb = rec.cloud.rgb.double().numpy()
    scene = MeshScene(v, rec.faces)
    tree = cKDTree(pts)
    cams = capture.unit_cameras(scale)
    out = []
    for k, i in enumerate(views):
        m = capture.mask(i, scale)
        photo = truth[k] if truth is not None else capture.image(i, scale)
        img, hit = render_reconstruction(scene, pts, rgb, cams[i], tree)
        iou = float((m & hit).sum() / max(1, (m | hit).sum()))
        out.append({"view": int(i), "iou": iou, "psnr": psnr(img, photo.astype(np.float64), m)})
    return out


def sparse_scores(capture: Capture, views: Sequence[int], *, scale: float = 1.0, radius: float = 3.0
                  ) -> list[dict[str, float]]:
    """The capture's sparse cloud (COLMAP's) splatted into its views as discs of ``radius`` pixels (at full size):
    per view the IoU of the splats against the mask, the fraction of the mask they cover, the fraction of points
    inside the mask, and the PSNR of the points' colours against the photo at their pixels."""
    if capture.points is None:
        return []
    X = capture.points.xyz
    col = capture.points.rgb
    cams = [c.scaled(scale) for c in capture.cameras]
    out = []
    r = max(1, int(round(radius * scale)))
    offs = [(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1) if dx * dx + dy * dy <= r * r]
    for i in views:
        cam = cams[i]
        m = capture.mask(i, scale)
        photo = capture.image(i, scale)
        uv, z = cam.project(X)
        ui, vi = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
        ok = (z > 0) & (ui >= 0) & (ui < cam.width) & (vi >= 0) & (vi < cam.height)
        cover = np.zeros_like(m)
        for dx, dy in offs:
            x, y = np.clip(ui[ok] + dx, 0, cam.width - 1), np.clip(vi[ok] + dy, 0, cam.height - 1)
            cover[y, x] = True
        inside = m[vi[ok], ui[ok]]
        err = photo[vi[ok], ui[ok]].astype(np.float64) - col[ok]
        mse = float((err[inside] ** 2).mean()) if inside.any() else float("nan")
        out.append({"view": int(i), "iou": float((m & cover).sum() / max(1, (m | cover).sum())),
                    "mask_covered": float((m & cover).sum() / max(1, m.sum())),
                    "points_inside": float(inside.mean()) if len(inside) else float("nan"),
                    "psnr_at_points": float(10 * np.log10(1.0 / max(mse, 1e-12)))})
    return out
