"""Images and the flat grid clouds they become, both ways.

An image becomes a cloud with one point per pixel on the z = 0 plane
(:func:`image_to_cloud`: pixel pitch ``1 / max(H, W)``, x to the right, y up,
normals +z), and such a cloud (in any point order, resized or not) gives its
image back (:func:`flat_cloud_to_image`); :func:`is_flat` tells a cloud read
from an image. :func:`fill_empty` fills the pixels of a partly covered image.

Everything that reads an image style on its pixel grid uses these: the
pipeline's style layout (:mod:`pointstyle.prepare`, :mod:`pointstyle.pyramid`),
the renderer, the view metrics and the unwrap baseline.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Optional

import numpy as np

from .cloud import PointCloud, numeric_array
from .errors import InputError, InputTypeError, NonFiniteError

__all__ = ["image_to_cloud", "flat_cloud_to_image", "is_flat", "fill_empty", "MAX_IMAGE_PIXELS"]

#: Images with more pixels than this are area-averaged down to it by :func:`pointstyle.load` and
#: :func:`image_to_cloud` (2**20 = 1024 x 1024; see :mod:`pointstyle.io` for why).
MAX_IMAGE_PIXELS = 1 << 20


def target_size(w: int, h: int, pixels: float) -> tuple[int, int]:
    """The largest ``(w', h')`` with about the aspect ratio of ``(w, h)`` and ``w' * h' <= pixels``."""
    f = math.sqrt(pixels / (w * h))
    nw, nh = max(1, int(math.floor(w * f))), max(1, int(math.floor(h * f)))
    return nw, nh


def warn_reduced(what: str, w: int, h: int, nw: int, nh: int, max_pixels: int) -> None:
    warnings.warn(f"{what}: the image has {w}x{h} = {w * h} pixels, more than max_pixels={max_pixels}; "
                  f"reduced by area averaging to {nw}x{nh} before it becomes points", stacklevel=4)


def unit_float(img: np.ndarray, what: str) -> np.ndarray:
    if not np.isfinite(img).all():
        raise NonFiniteError(f"{what}: the image has {int((~np.isfinite(img)).sum())} NaN or infinite value(s)")
    if img.size and img.max() > 1.0:
        img = img / 255.0
    return np.clip(img, 0.0, 1.0)


def image_to_cloud(image: Any, *, points: Optional[int] = None,
                   max_pixels: Optional[int] = MAX_IMAGE_PIXELS) -> PointCloud:
    """A flat coloured cloud from an image: one point per pixel.

    Args:
        image: ``(H, W, 3)``, ``(H, W)`` or ``(H, W, 4)`` array: uint8 (0-255),
            uint16 (0-65535), or float (0-1; 0-255 if some value exceeds 1). A
            fourth channel is alpha, composited over white.
        points: if given, the image is resized (area-averaged) so that it has
            about this many pixels.
        max_pixels: without ``points``, an image of more pixels is
            area-averaged down to at most this many, with a warning
            (``None``: no limit). See the module docstring.

    Returns:
        Cloud on the z = 0 plane with pixel pitch ``1 / max(H, W)``, normals +z.
    """
    from PIL import Image

    img = numeric_array(image, "image", "a numeric array")
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[2] not in (1, 3, 4) or img.shape[0] < 1 or img.shape[1] < 1:
        raise InputError(f"image must have shape (H, W, 3), (H, W) or (H, W, 4), got {np.asarray(image).shape}")
    if points is not None and (isinstance(points, bool) or int(points) < 4):
        raise InputError(f"points must be at least 4 for an image, got {points}")
    check_max_pixels(max_pixels)
    if img.dtype == np.uint8:
        f = img.astype(np.float64) / 255.0 if img.shape[2] == 4 else None
    elif img.dtype == np.uint16:
        f = img.astype(np.float64) / 65535.0
    elif img.dtype == bool:
        f = img.astype(np.float64)
    elif np.issubdtype(img.dtype, np.integer):
        top = float(img.max()) if img.size else 0.0
        if img.min() < 0 or top > 65535:
            raise InputError(f"image: integer values must lie in 0-255 or 0-65535, got range "
                             f"[{int(img.min())}, {int(top)}]")
        f = img.astype(np.float64) / (255.0 if top <= 255 else 65535.0)
    else:
        f = unit_float(img.astype(np.float64), "image")
    if f is not None and f.shape[2] == 4:  # alpha over white
        a = f[:, :, 3:]
        f = f[:, :, :3] * a + (1.0 - a)
    if f is not None and f.shape[2] == 1:
        f = np.repeat(f, 3, axis=2)
    if f is None and img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    h, w = img.shape[:2]
    size = None
    if points is not None:
        r = math.sqrt(int(points) / (h * w))
        size = (max(2, int(round(w * r))), max(2, int(round(h * r))))
    elif max_pixels is not None and h * w > max_pixels:
        size = target_size(w, h, max_pixels)
        warn_reduced("image", w, h, size[0], size[1], max_pixels)
    if f is None:  # 8-bit RGB: resized in 8 bits, as before
        if size is not None:
            img = np.asarray(Image.fromarray(np.ascontiguousarray(img[:, :, :3])).resize(size, Image.BOX))
        rgb = img.reshape(-1, 3).astype(np.float64) / 255.0
        h, w = img.shape[:2]
    else:
        if size is not None:
            f = np.stack([np.asarray(Image.fromarray(np.ascontiguousarray(f[:, :, c], dtype=np.float32))
                                     .resize(size, Image.BOX), dtype=np.float64) for c in range(3)], -1)
        h, w = f.shape[:2]
        rgb = np.clip(f.reshape(-1, 3), 0.0, 1.0)
    pitch = 1.0 / max(h, w)
    yy, xx = np.mgrid[0:h, 0:w]
    xyz = np.stack([xx * pitch, (h - 1 - yy) * pitch, np.zeros_like(xx, dtype=np.float64)], -1).reshape(-1, 3)
    normals = np.tile(np.array([0.0, 0.0, 1.0]), (h * w, 1))
    return PointCloud.create(xyz.astype(np.float32), normals.astype(np.float32), rgb.astype(np.float32))


def check_max_pixels(max_pixels: Optional[int]) -> None:
    if max_pixels is not None and (isinstance(max_pixels, bool) or not isinstance(max_pixels, (int, np.integer))
                                   or max_pixels < 4):
        raise InputError(f"max_pixels must be an integer >= 4 or None, got {max_pixels!r}")


def is_flat(cloud: PointCloud) -> bool:
    """True for a planar cloud at constant z facing +z (an image read as a cloud)."""
    z = cloud.xyz[:, 2]
    extent = float((cloud.xyz.max(0).values - cloud.xyz.min(0).values).max())
    return bool(float(z.max() - z.min()) <= 1e-6 * max(extent, 1e-12) and (cloud.normals[:, 2] > 0.99).all())


def flat_cloud_to_image(cloud: PointCloud) -> np.ndarray:
    """The ``(H, W, 3)`` image behind a flat cloud made by :func:`pointstyle.io.image_to_cloud`.

    The grid is inferred from the cloud: the distinct x positions are the
    columns, the distinct y positions the rows (``y`` grows upwards, so the
    largest y is row 0). Any regular grid on a plane ``z = const`` with one
    point per cell works, in any point order (a resized image read by
    :func:`pointstyle.load` too), up to about 10 000 pixels a side (positions
    closer than 1e-4 of the extent count as one).

    Args:
        cloud: a flat grid cloud.

    Returns:
        ``(H, W, 3)`` float64 image in ``[0, 1]`` (``np.round(img * 255)``
        gives back a uint8 source exactly).

    Raises:
        InputTypeError: ``cloud`` is not a :class:`~pointstyle.PointCloud` (a ``TypeError``).
        InputError: the cloud is not flat, or not a full regular grid (a ``ValueError``).
    """
    if not isinstance(cloud, PointCloud):
        raise InputTypeError(f"cloud must be a PointCloud, got {type(cloud).__name__}")
    xyz, _, rgb = (a.astype(np.float64) for a in cloud.numpy())
    extent = float((xyz.max(0) - xyz.min(0)).max())
    tol = 1e-4 * max(extent, 1e-12)
    if np.ptp(xyz[:, 2]) > tol:
        raise InputError(f"cloud is not a flat image grid: z varies by {np.ptp(xyz[:, 2]):.3g} "
                         "(expected a cloud from pointstyle.io.image_to_cloud, all points at one z)")

    def axis(vals: np.ndarray, name: str) -> tuple[np.ndarray, int]:
        s = np.sort(vals)
        groups = 1 + int((np.diff(s) > tol).sum())
        if groups == 1:
            return np.zeros(len(vals), dtype=np.int64), 1
        pitch = (s[-1] - s[0]) / (groups - 1)
        k = (vals - s[0]) / pitch
        ki = np.rint(k)
        if np.abs(k - ki).max() > 0.01:
            raise InputError(f"cloud is not a flat image grid: its {groups} distinct {name} positions "
                             "are not evenly spaced")
        return ki.astype(np.int64), groups

    col, w = axis(xyz[:, 0], "x")
    row_up, h = axis(xyz[:, 1], "y")
    if h * w != len(xyz):
        raise InputError(f"cloud is not a flat image grid: {w} columns x {h} rows = {w * h} cells, "
                         f"but the cloud has {len(xyz)} points")
    row = h - 1 - row_up
    cell = row * w + col
    if np.bincount(cell, minlength=h * w).max() != 1:
        raise InputError("cloud is not a flat image grid: some grid cells hold more than one point")
    img = np.empty((h * w, 3), dtype=np.float64)
    img[cell] = rgb
    return np.clip(img.reshape(h, w, 3), 0.0, 1.0)


def fill_empty(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Give every pixel outside ``mask`` the colour of its nearest pixel inside it.

    Args:
        image: ``(H, W, C)`` array.
        mask: ``(H, W)`` bool, ``True`` where the pixel carries data (at least one).

    Returns:
        ``(H, W, C)`` array, equal to ``image`` on ``mask``. Ties between equally
        near pixels are broken by ``scipy.ndimage.distance_transform_edt``.
    """
    from scipy.ndimage import distance_transform_edt

    mask = np.asarray(mask, dtype=bool)
    if mask.shape != image.shape[:2]:
        raise InputError(f"mask must have shape {image.shape[:2]}, got {mask.shape}")
    if not mask.any():
        raise InputError("mask is all False: there is no pixel to fill from")
    if mask.all():
        return image.copy()
    _, (ri, ci) = distance_transform_edt(~mask, return_indices=True)
    return image[ri, ci]


