"""Depth from photo-consistency: a plane sweep per view, scored by normalised cross-correlation.

For a reference view, fronto-parallel planes at ``D`` depths (uniform in
inverse depth over the range the visual hull leaves open along each ray) are
mapped into each of a few neighbouring views by their homography; the
neighbour's photo, warped onto the reference, is compared window by window
(zero-mean normalised cross-correlation of grey levels). Each pixel's depth is
the plane the best two neighbours agree on most (occlusions spoil one or two
neighbours, not all), refined between planes by a parabola. Depths that the
neighbours' own depth maps do not confirm (a point seen from the neighbour at
the same place, within a pixel and a per cent of depth) are dropped.

All in torch on the working resolution, a few hundred MB per view.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from ..capture import Camera

__all__ = ["neighbours", "sweep", "plane_hypotheses", "local_hypotheses", "upsample_depth", "consistent",
           "fill_depth", "grey"]


def grey(img: np.ndarray) -> np.ndarray:
    """``(H, W)`` luminance of an ``(H, W, 3)`` image."""
    return img @ np.array([0.299, 0.587, 0.114], dtype=img.dtype)


def neighbours(cameras: Sequence[Camera], k: int = 4, *, centre: np.ndarray = np.zeros(3),
               min_angle: float = 3.0, max_angle: float = 30.0) -> list[list[int]]:
    """For each view, up to ``k`` views whose rays to ``centre`` make the smallest angles above ``min_angle``
    degrees (enough baseline) and below ``max_angle`` (enough overlap); nearer views, then views up to
    ``2.5 max_angle`` apart, fill a short list."""
    d = np.stack([(centre - c.centre) / np.linalg.norm(centre - c.centre) for c in cameras])
    ang = np.degrees(np.arccos(np.clip(d @ d.T, -1, 1)))
    out = []
    for i in range(len(cameras)):
        order = [j for j in np.argsort(ang[i]) if j != i]
        good = [j for j in order if min_angle <= ang[i, j] <= max_angle]
        near = [j for j in order if j not in good and ang[i, j] < min_angle]
        # sparse captures: the nearest views beyond max_angle, up to 2.5 times it, rather than none
        far = [j for j in order if max_angle < ang[i, j] <= 2.5 * max_angle]
        out.append((good + near + far)[:k])
    return out


@dataclass
class SweepResult:
    """A view's depth map (``(H, W)``, ``nan`` where unknown) and its best score (mean NCC of the best two)."""

    depth: np.ndarray
    score: np.ndarray


def _pixel_grid(h: int, w: int) -> torch.Tensor:
    jj, ii = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64),
                            indexing="ij")
    return torch.stack([ii.reshape(-1), jj.reshape(-1), torch.ones(h * w, dtype=torch.float64)])  # (3, HW)


def _box1(x: torch.Tensor, r: int, dim: int) -> torch.Tensor:
    """Sum over a window of ``2 r + 1`` along ``dim`` (zeros past the ends): a cumulative sum and a difference."""
    n = x.shape[dim]
    pad = [0, 0] * (x.dim() - (dim % x.dim()) - 1) + [r + 1, r]
    c = torch.cumsum(F.pad(x, pad), dim=dim)  # c[k] = sum of the first k entries of x padded by r (and one zero)
    return c.narrow(dim, 2 * r + 1, n) - c.narrow(dim, 0, n)


def _box(x: torch.Tensor, r: int) -> torch.Tensor:
    """Mean over a ``(2 r + 1)^2`` window of the last two dims, windows clipped at the borders.

    Separable cumulative sums: the cost does not grow with the window (``avg_pool2d`` on the CPU
    loops over the window: 10x slower at ``r = 3``)."""
    s = _box1(_box1(x, r, -1), r, -2)
    h, w = x.shape[-2:]
    ones = torch.ones(1, 1, h, w, dtype=x.dtype, device=x.device)
    count = _box1(_box1(ones, r, -1), r, -2)
    return s / count


def sweep(ref: np.ndarray, ref_mask: np.ndarray, ref_cam: Camera, others: Sequence[tuple[np.ndarray, np.ndarray, Camera]],
          inv_depths: np.ndarray, *, window: int = 3, best: int = 2, min_texture: float = 0.01) -> SweepResult:
    """Plane-sweep depth of one view over given depth hypotheses.

    Args:
        ref: ``(H, W)`` grey reference photo in [0, 1].
        ref_mask: ``(H, W)`` bool: where to estimate depth.
        ref_cam: its camera (unit frame, this resolution).
        others: ``(grey photo, mask, camera)`` of each neighbour, same resolution.
        inv_depths: ``(D, H, W)`` inverse depths to try at each pixel, evenly spaced along ``D``
            (``(D, 1, 1)``: the same fronto-parallel planes everywhere); ``nan``: not to be tried.
        window: NCC window half-size ``r`` (a ``2 r + 1`` square).
        best: how many neighbours' scores are averaged (the best ones at each hypothesis).
        min_texture: pixels whose window's grey-level standard deviation is below this are left unknown.
    """
    h, w = ref.shape
    inv = torch.from_numpy(np.broadcast_to(inv_depths, (inv_depths.shape[0], h, w)).astype(np.float32))
    n_hyp = inv.shape[0]
    tried = torch.isfinite(inv)
    ok = ref_mask & tried.any(0).numpy()
    if not ok.any() or not others:
        return SweepResult(np.full((h, w), np.nan), np.full((h, w), -1.0))
    depth_h = 1.0 / torch.where(tried, inv, torch.ones_like(inv))  # (D, H, W)
    p = _pixel_grid(h, w)
    Kr_inv = torch.from_numpy(np.linalg.inv(ref_cam.K))
    r = torch.from_numpy(ref.astype(np.float32))[None, None]
    rad = window
    mu_r = _box(r, rad)
    var_r = (_box(r * r, rad) - mu_r * mu_r).clamp_min(0)
    d32 = depth_h.reshape(n_hyp, h * w)
    scores = []
    for img, msk, cam in others:
        R_rel = cam.R @ ref_cam.R.T
        t_rel = cam.t - R_rel @ ref_cam.t
        A = torch.from_numpy(cam.K @ R_rel) @ Kr_inv
        b = torch.from_numpy(cam.K @ t_rel).to(torch.float32)
        a = (A @ p).to(torch.float32)  # (3, HW)
        z = d32 * a[2] + b[2]  # (D, HW)
        front = z > 1e-9
        zs = torch.where(front, z, torch.ones_like(z))
        hn, wn = img.shape
        gx = (d32 * a[0] + b[0]).div_(zs).mul_(2.0 / wn).add_(1.0 / wn - 1.0)
        gy = (d32 * a[1] + b[1]).div_(zs).mul_(2.0 / hn).add_(1.0 / hn - 1.0)
        grid = torch.stack([gx, gy], -1).reshape(1, n_hyp * h, w, 2)
        src = torch.from_numpy(np.stack([img, msk.astype(np.float32)]).astype(np.float32))[None]  # (1, 2, H, W)
        warped = F.grid_sample(src, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
        warped = warped.reshape(2, n_hyp, h, w).permute(1, 0, 2, 3)  # (D, 2, H, W)
        wi = warped[:, :1]
        inside = (warped[:, 1:] > 0.5) & front.reshape(n_hyp, 1, h, w)
        mu_w = _box(wi, rad)
        var_w = (_box(wi * wi, rad) - mu_w * mu_w).clamp_min(0)
        cov = _box(wi * r, rad) - mu_w * mu_r
        ncc = cov / torch.sqrt((var_w * var_r).clamp_min(1e-10))
        valid = _box(inside.to(torch.float32), rad) > 0.9
        scores.append(torch.where(valid, ncc, torch.full_like(ncc, -1.0))[:, 0])  # (D, H, W)
    s = torch.stack(scores)  # (N, D, H, W)
    k = min(best, s.shape[0])
    agg = s.topk(k, dim=0).values.mean(0) if k < s.shape[0] else s.mean(0)  # (D, H, W)
    agg = torch.where(tried, agg, torch.full_like(agg, -2.0))
    sc, idx = agg.max(0)
    # parabola through the best hypothesis and its neighbours (evenly spaced in inverse depth)
    i0 = idx.clamp(1, max(1, n_hyp - 2))
    if n_hyp >= 3:
        c_m = agg.gather(0, (i0 - 1)[None])[0]
        c_0 = agg.gather(0, i0[None])[0]
        c_p = agg.gather(0, (i0 + 1)[None])[0]
        denom = c_m - 2 * c_0 + c_p
        off = torch.where((denom < -1e-6) & (idx == i0) & (c_m > -1.5) & (c_p > -1.5),
                          0.5 * (c_m - c_p) / denom, torch.zeros_like(denom)).clamp(-0.5, 0.5)
        step = (inv.gather(0, (i0 + 1)[None])[0] - inv.gather(0, (i0 - 1)[None])[0]) / 2
        inv_best = torch.where(idx == i0, inv.gather(0, i0[None])[0] + off * step, inv.gather(0, idx[None])[0])
    else:
        inv_best = inv.gather(0, idx[None])[0]
    depth = (1.0 / inv_best).numpy().astype(np.float64)
    sc = sc.numpy()
    texture = torch.sqrt(var_r[0, 0]).numpy()
    good = ok & (sc > -1.0) & (texture >= min_texture) & np.isfinite(depth)
    return SweepResult(np.where(good, depth, np.nan), np.where(good, sc, -1.0))


def plane_hypotheses(near: np.ndarray, far: np.ndarray, planes: int) -> np.ndarray:
    """``(planes, H, W)`` inverse depths: global fronto-parallel planes over the range of every pixel,
    ``nan`` outside each pixel's own ``[near, far]``."""
    ok = np.isfinite(near) & np.isfinite(far) & (far > near)
    if not ok.any():
        return np.full((planes,) + near.shape, np.nan)
    lo, hi = float(near[ok].min()), float(far[ok].max())
    inv = np.linspace(1.0 / lo, 1.0 / hi, planes)[:, None, None]
    d = 1.0 / inv
    allowed = ok[None] & (d >= np.where(ok, near, np.inf)[None] - 1e-9) & (d <= np.where(ok, far, -np.inf)[None] + 1e-9)
    # keep one plane on each side of a pixel's range, so its parabola has both neighbours
    grow = allowed.copy()
    grow[1:] |= allowed[:-1]
    grow[:-1] |= allowed[1:]
    return np.where(grow, np.broadcast_to(inv, grow.shape), np.nan)


def local_hypotheses(depth: np.ndarray, spread: float, count: int) -> np.ndarray:
    """``(count, H, W)`` inverse depths around a depth map: ``1/depth`` +- ``spread`` (inverse-depth units),
    evenly spaced; ``nan`` where the depth is unknown."""
    inv0 = 1.0 / depth
    off = np.linspace(-spread, spread, count)[:, None, None]
    return inv0[None] + off


def upsample_depth(depth: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A depth map at another resolution (bilinear in inverse depth; unknown stays unknown)."""
    t = torch.from_numpy(np.nan_to_num(1.0 / depth, nan=0.0).astype(np.float32))[None, None]
    m = torch.from_numpy(np.isfinite(depth).astype(np.float32))[None, None]
    num = F.interpolate(t * m, size=shape, mode="bilinear", align_corners=False)
    den = F.interpolate(m, size=shape, mode="bilinear", align_corners=False)
    inv = (num / den.clamp_min(1e-6))[0, 0].numpy()
    return np.where(den[0, 0].numpy() > 0.5, 1.0 / np.maximum(inv, 1e-9), np.nan)


def _backproject(cam: Camera, depth: np.ndarray, pix: np.ndarray) -> np.ndarray:
    """World points of pixels ``(n, 2)`` at depths ``(n,)`` (along the optical axis)."""
    uv1 = np.concatenate([pix, np.ones((len(pix), 1))], axis=1)
    xc = np.linalg.solve(cam.K, uv1.T).T * depth[:, None]
    return (xc - cam.t) @ cam.R


def consistent(depths: Sequence[np.ndarray], cams: Sequence[Camera], nbrs: Sequence[Sequence[int]], *,
               pixel: float = 1.0, relative: float = 0.01, min_agree: int = 2) -> list[np.ndarray]:
    """Each depth map with the depths that at least ``min_agree`` neighbours confirm (else ``nan``).

    A depth is confirmed by a neighbour when its point, seen in the neighbour at the neighbour's own
    depth there and projected back, lands within ``pixel`` pixels and ``relative`` of the depth.
    """
    out = []
    for i, (d, cam) in enumerate(zip(depths, cams)):
        h, w = d.shape
        valid = np.isfinite(d)
        jj, ii = np.nonzero(valid)
        pix = np.stack([ii, jj], axis=1).astype(np.float64)
        X = _backproject(cam, d[valid], pix)
        agree = np.zeros(len(pix), dtype=np.int64)
        for j in nbrs[i]:
            cj, dj = cams[j], depths[j]
            uv, z = cj.project(X)
            ui = np.round(uv[:, 0]).astype(np.int64)
            vi = np.round(uv[:, 1]).astype(np.int64)
            inside = (ui >= 0) & (ui < dj.shape[1]) & (vi >= 0) & (vi < dj.shape[0]) & (z > 0)
            dz = np.full(len(pix), np.nan)
            dz[inside] = dj[vi[inside], ui[inside]]
            has = np.isfinite(dz)
            if not has.any():
                continue
            Xj = _backproject(cj, dz[has], uv[has])
            back, zb = cam.project(Xj)
            err = np.linalg.norm(back - pix[has], axis=1)
            rel = np.abs(zb - d[valid][has]) / d[valid][has]
            agree[np.flatnonzero(has)[(err < pixel) & (rel < relative)]] += 1
        keep = np.full((h, w), np.nan)
        sel = agree >= min_agree
        keep[jj[sel], ii[sel]] = d[jj[sel], ii[sel]]
        out.append(keep)
    return out


def fill_depth(depth: np.ndarray, mask: np.ndarray, near: Optional[np.ndarray] = None,
               far: Optional[np.ndarray] = None, *, iterations: int = 200) -> np.ndarray:
    """Depth at every mask pixel: unknown pixels take a smooth fill from the known ones around them
    (normalised convolution, widening until every pixel is reached), clipped to ``[near, far]``."""
    from scipy.ndimage import distance_transform_edt, gaussian_filter

    known = np.isfinite(depth) & mask
    out = depth.copy()
    if known.all() or not known.any():
        return np.where(mask, out, np.nan)
    # nearest known depth first (reaches everywhere), then smoothed over the unknown part only
    _, (iy, ix) = distance_transform_edt(~known, return_indices=True)
    filled = depth[iy, ix]
    w = known.astype(np.float64)
    for sigma in (2.0, 6.0):
        num = gaussian_filter(np.where(known, depth, 0.0), sigma)
        den = gaussian_filter(w, sigma)
        smooth = np.where(den > 1e-3, num / np.maximum(den, 1e-12), filled)
        filled = np.where(known, depth, np.where(den > 0.05, smooth, filled))
    if near is not None:
        filled = np.maximum(filled, np.nan_to_num(near, nan=-np.inf))
    if far is not None:
        filled = np.minimum(filled, np.nan_to_num(far, nan=np.inf))
    return np.where(mask, np.where(known, depth, filled), np.nan)
