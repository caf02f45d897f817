"""Getting clouds ready for a run: a common frame, and the style laid out like the content.

- :func:`normalise_cloud`: centre on the surface's bounding-box centre and scale
  to its unit diagonal (the box of :func:`~pointstyle.ops.geometry.robust_core`:
  a few stray points far off, a scan's outliers, do not shrink the surface),
  computed in float64 *before* the cast to the run's dtype, so that a cloud far
  from the origin (coordinates of 1e6 or 1e9, as scans have) keeps its shape;
  the returned centre and scale restore it.
- :func:`prepare_style`: the style scaled by ``style_scale`` and resampled to the
  content's spacing and sampling pattern.
"""

from __future__ import annotations

import math
import warnings
from typing import Optional

import numpy as np
import torch

from .cloud import PointCloud
from .errors import InputError
from .grid import flat_cloud_to_image, is_flat
from .ops import geometry

__all__ = ["normalise_cloud", "find_outliers", "sampling_regularity", "prepare_style", "prepare_image_style",
           "image_pitch", "resample_flat"]


def normalise_cloud(cloud: PointCloud, dtype: torch.dtype = torch.float32, core: Optional[np.ndarray] = None
                    ) -> tuple[PointCloud, torch.Tensor, torch.Tensor]:
    """The cloud centred and scaled to the unit bounding-box diagonal of its surface, in ``dtype``.

    The box is that of the surface's own points (``core``, by default
    :func:`geometry.robust_core`), so a few stray points far off (a scan's
    outliers) neither move the centre nor shrink the surface: they keep their
    place and lie beyond the unit extent. A cloud with no strays is normalised by
    its whole bounding box, exactly as before strays were looked for. The
    centring is done in float64 whatever ``dtype`` is, so large coordinates lose
    no precision before the cast.

    Args:
        cloud: the cloud (every point is returned, in order).
        dtype: the returned cloud's dtype.
        core: ``(N,)`` bool mask of the points whose box sets the frame, if known.

    Returns:
        ``(normalised cloud, centre (3,) float64, scale () float64)`` with
        ``xyz = xyz_n * scale + centre`` for every point.

    Raises:
        InputError: all points coincide.
    """
    x64 = cloud.xyz.detach().double()
    core = geometry.robust_core(x64) if core is None else np.asarray(core, dtype=bool)
    box = x64 if core.all() else x64[torch.from_numpy(core).to(x64.device)]
    lo, hi = box.min(0).values, box.max(0).values
    if not core.all() and not float((hi - lo).norm()) > 0:  # the strays surround one point: no surface, the whole box
        lo, hi = x64.min(0).values, x64.max(0).values
    centre = (lo + hi) / 2
    scale = (hi - lo).norm()
    if not float(scale) > 0:
        raise InputError(f"the cloud's {len(cloud)} points all coincide: its extent is zero")
    xyz = ((x64 - centre) / scale).to(dtype)
    return PointCloud(xyz, cloud.normals.to(dtype), cloud.rgb.to(dtype)), centre, scale


def find_outliers(cloud: PointCloud, remove: bool = False) -> tuple[PointCloud, np.ndarray, int]:
    """A content's stray points: those outside :func:`geometry.robust_core` (a scan's outliers, far
    off its surface).

    Returns:
        ``(cloud, core, n)``: the cloud (without its strays when ``remove``, the other points in
        order), the mask of its surface's points for :func:`normalise_cloud` (all ``True`` when
        removed: the frame is the same either way) and ``n``, the strays found.
    """
    core = geometry.robust_core(cloud.xyz)
    n = int(len(core) - np.count_nonzero(core))
    if remove and n:
        cloud = cloud.take(np.flatnonzero(core))
        core = np.ones(len(cloud), dtype=bool)
    return cloud, core, n


def sampling_regularity(xyz: torch.Tensor) -> float:
    """Median nearest-neighbour distance over :func:`geometry.point_spacing`:
    about 1.0 for a regular grid, about 0.5 for a uniform random (Poisson) sample."""
    x = xyz.detach().cpu().double().numpy()
    d, _ = geometry.knn(x, x, 1, exclude_self=True)
    return float(np.median(d) / geometry.point_spacing(x))


def prepare_style(style: PointCloud, spacing: float, style_scale: float, max_points: int, seed: int = 0,
                  regularity: float = 0.5) -> PointCloud:
    """Scale a style to unit diagonal times ``style_scale`` and resample it to the
    content's spacing *and sampling pattern*.

    The network's features depend on how points are laid out, not only on how
    dense they are: a kernel reads a regular pixel grid differently from a
    random surface sample, and matching a grid's statistics on a random sample
    drives the optimiser to per-point speckle. So a style denser than the content
    is first voxel-averaged at a third of the spacing (anti-aliasing), then
    resampled to the content's density: kept as a grid at the spacing when the
    content is regular (``regularity`` above 0.8, see :func:`sampling_regularity`),
    else as a uniform random subset, like the content. A style larger than
    ``max_points`` after that is cropped to the patch of ``max_points`` points
    nearest its centre (style statistics are stationary, so a patch keeps them).
    """
    xyz, _, _ = geometry.normalise(style.xyz.double())
    xyz = xyz * style_scale
    s = PointCloud(xyz, style.normals.double(), style.rgb.double())

    def voxel(cloud: PointCloud, size: float) -> PointCloud:
        pcd = cloud.to_open3d().voxel_down_sample(size)
        return PointCloud.create(np.asarray(pcd.points), np.asarray(pcd.normals), np.asarray(pcd.colors).clip(0, 1),
                                 dtype=torch.float64)

    h_s = geometry.point_spacing(s.xyz) if len(s) > 2 else spacing
    if h_s > 1.1 * spacing and is_flat(s):
        # a coarse image: interpolate it (linearly, on its own plane) at the content's
        # density, on a grid or at uniform random positions like the content
        s = resample_flat(s, spacing, regular=regularity > 0.8, seed=seed)
        h_s = spacing
    elif h_s > 1.1 * spacing:
        warnings.warn(f"the style is sparser than the content ({h_s / spacing:.2f} content spacings between "
                      "points at this style_scale); its pattern is seen through zero padding. Use a denser "
                      "style or a larger style_scale", stacklevel=7)  # the caller of stylize()
    if h_s < 0.9 * spacing:
        if regularity > 0.8:
            s = voxel(s, spacing)
        else:
            if h_s < spacing / 3:
                s = voxel(s, spacing / 3)
                h_s = geometry.point_spacing(s.xyz)
            keep = int(round(len(s) * (h_s / spacing) ** 2))
            s = s.subsample(max(keep, 16), seed=seed)
    if len(s) > max_points:
        centre = s.xyz.mean(0, keepdim=True).numpy()
        _, idx = geometry.knn(centre, s.xyz.numpy(), max_points)
        s = s.take(np.sort(idx[0]))
    return s


def resample_flat(cloud: PointCloud, pitch: float, *, regular: bool, seed: int = 0) -> PointCloud:
    """A flat (z = const) cloud resampled at ``pitch**2`` area per point, on a grid or at
    uniform random positions, its colours interpolated linearly."""
    from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator

    xy = cloud.xyz[:, :2].double().numpy()
    rgb = cloud.rgb.double().numpy()
    lo, hi = xy.min(0), xy.max(0)
    if regular:
        mx, my = np.meshgrid(np.arange(lo[0], hi[0] + 1e-12, pitch), np.arange(lo[1], hi[1] + 1e-12, pitch))
        q = np.stack([mx.ravel(), my.ravel()], 1)
    else:
        n = max(16, int(round(float(np.prod(hi - lo)) / pitch ** 2)))
        q = lo + np.random.default_rng(seed).random((n, 2)) * (hi - lo)
    col = LinearNDInterpolator(xy, rgb)(q)
    bad = ~np.isfinite(col).all(1)
    if bad.any():
        col[bad] = NearestNDInterpolator(xy, rgb)(q[bad])
    z = np.full((len(q), 1), float(cloud.xyz[0, 2]))
    normals = np.tile(cloud.normals[:1].double().numpy(), (len(q), 1))
    return PointCloud.create(np.concatenate([q, z], 1), normals, col.clip(0, 1), dtype=torch.float64)




def image_pitch(height: int, width: int, style_scale: float) -> float:
    """One pixel's size on the surface when an ``height x width`` image is laid at ``style_scale``
    (its bounding-box diagonal, over the pixel centres, is ``style_scale`` content diagonals)."""
    return float(style_scale) / max(math.hypot(width - 1, height - 1), 1e-12)


def prepare_image_style(style: PointCloud, spacing: float, style_scale: float, max_points: int
                        ) -> tuple[PointCloud, float]:
    """An image style kept on its pixel grid, for a network that reads it there (``vgg19``).

    The rule: one stencil step on the surface is one style pixel at
    ``style_scale`` (:func:`image_pitch`), unless the content's points are
    sparser than that; then the image is first reduced by area averaging (a box
    filter) so that one pixel is one point spacing. A grid larger than
    ``max_points`` pixels is cropped to its centre (texture statistics are
    stationary). The cloud is laid as :func:`pointstyle.grid.image_to_cloud` lays
    an image (columns along +x, rows down -y, normals +z), centred at 0.

    Args:
        style: a flat cloud from an image (:func:`is_flat`).
        spacing: the content's point spacing (after normalising to unit diagonal).
        style_scale: the style's diagonal over the content's.
        max_points: most pixels kept.

    Returns:
        ``(grid cloud (float64), pitch)``: ``pitch`` is the grid step, the level-0
        stencil step for the network.
    """
    from PIL import Image


    img = flat_cloud_to_image(style)
    h, w = img.shape[:2]
    pitch = image_pitch(h, w, style_scale)
    if pitch < spacing:  # the points are sparser than a pixel: reduce the image to the points' spacing
        f = spacing / pitch
        w2, h2 = max(2, int(round(w / f))), max(2, int(round(h / f)))
        img = np.stack([np.asarray(Image.fromarray(img[:, :, c].astype(np.float32), mode="F")
                                   .resize((w2, h2), Image.Resampling.BOX)) for c in range(3)], axis=-1)
        pitch *= w / w2
        h, w = h2, w2
    if h * w > max_points:  # a centred window of the same aspect
        k = math.sqrt(max_points / (h * w))
        hh, ww = max(2, int(h * k)), max(2, int(w * k))
        top, left = (h - hh) // 2, (w - ww) // 2
        img = img[top:top + hh, left:left + ww]
        h, w = hh, ww
    rows, cols = np.mgrid[0:h, 0:w]
    xyz = np.stack([(cols.ravel() - (w - 1) / 2) * pitch, ((h - 1) / 2 - rows.ravel()) * pitch,
                    np.zeros(h * w)], axis=1)
    normals = np.tile([0.0, 0.0, 1.0], (h * w, 1))
    rgb = np.clip(img.reshape(-1, 3), 0.0, 1.0)
    return PointCloud.create(xyz, normals, rgb, dtype=torch.float64), pitch
