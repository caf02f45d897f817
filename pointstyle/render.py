"""A light point-splat renderer: orthographic camera, z-buffer, disc splats.

Each point is drawn as a disc whose radius follows the cloud's point spacing,
so a surface renders closed; the nearest splat wins each pixel. Colours are
shown nearly flat (a mild head-light shading keeps the shape readable), so
what you see is the cloud's colour.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

from .cloud import PointCloud
from .grid import is_flat
from .ops.geometry import point_spacing

__all__ = ["render", "render_views", "sheet", "save_png", "is_flat", "DEFAULT_VIEWS"]

#: (azimuth, elevation) in degrees; z is up.
DEFAULT_VIEWS: tuple[tuple[float, float], ...] = ((30.0, 20.0), (210.0, 20.0))


def _camera(azimuth: float, elevation: float) -> np.ndarray:
    """Rows: screen right, screen up, direction towards the viewer."""
    az, el = np.radians(azimuth), np.radians(elevation)
    towards = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.array([0.0, 0.0, 1.0])
    if abs(towards @ up) > 0.999:
        up = np.array([0.0, 1.0, 0.0])
    right = np.cross(up, towards)
    right /= np.linalg.norm(right)
    true_up = np.cross(towards, right)
    return np.stack([right, true_up, towards])


def render(
    cloud: PointCloud,
    view: tuple[float, float] = DEFAULT_VIEWS[0],
    *,
    size: int = 384,
    background: Sequence[float] = (1.0, 1.0, 1.0),
    splat: float = 1.0,
    shading: float = 0.25,
    cull: bool = True,
) -> np.ndarray:
    """Render a cloud to an ``(size, size, 3)`` uint8 image.

    Args:
        cloud: the cloud.
        view: (azimuth, elevation) in degrees, z up; a flat cloud (see
            :func:`is_flat`) is always seen from straight above.
        size: image side in pixels.
        background: RGB in [0, 1].
        splat: disc radius as a multiple of the point spacing.
        shading: strength of the head-light shading (0 = flat colours).
        cull: skip points whose (oriented) normal faces away from the camera.
    """
    xyz, nrm, rgb = (a.astype(np.float64) for a in cloud.numpy())
    if is_flat(cloud):
        cam = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    else:
        cam = _camera(*view)
    p = (xyz - (xyz.max(0) + xyz.min(0)) / 2) @ cam.T
    extent = max(np.abs(p[:, :2]).max(), 1e-12) * 1.05
    scale = (size / 2) / extent
    px = p[:, 0] * scale + size / 2
    py = size / 2 - p[:, 1] * scale
    depth = p[:, 2]
    h = point_spacing(xyz) if len(xyz) > 2 else extent / 10
    # at least the pixel and its four neighbours: random points a few to a pixel leave no hole
    radius = max(1.0, splat * 1.5 * h * scale)
    r = int(np.ceil(radius))
    offs = [(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1) if dx * dx + dy * dy <= radius * radius]
    facing = np.abs(nrm @ cam[2])
    if cull:  # oriented normals: points facing away cannot be seen (and would leak through gaps)
        keep = nrm @ cam[2] > -0.2
        if keep.any():
            px, py, depth, rgb, facing = px[keep], py[keep], depth[keep], rgb[keep], facing[keep]
    colour = rgb * ((1.0 - shading) + shading * facing)[:, None]
    cx = np.round(px).astype(np.int64)
    cy = np.round(py).astype(np.int64)
    pix_all, depth_all, src_all, d2_all = [], [], [], []
    fx, fy = px - cx, py - cy
    for dx, dy in offs:
        x = cx + dx
        y = cy + dy
        ok = (x >= 0) & (x < size) & (y >= 0) & (y < size)
        pix_all.append(y[ok] * size + x[ok])
        # slightly behind the centre for off-centre samples, so centres win ties
        depth_all.append(depth[ok])
        src_all.append(np.nonzero(ok)[0])
        d2_all.append((dx - fx[ok]) ** 2 + (dy - fy[ok]) ** 2)
    pix = np.concatenate(pix_all)
    dep = np.concatenate(depth_all)
    src = np.concatenate(src_all)
    d2 = np.concatenate(d2_all)
    # pass 1: the front-most depth per pixel; pass 2: among the splats within a
    # couple of spacings of that front, the one whose centre is nearest wins
    # (a Voronoi split of the visible surface, not the discs' painter order)
    front = np.full(size * size, -np.inf)
    np.maximum.at(front, pix, dep)
    visible = dep >= front[pix] - 2.0 * h
    pix, src, d2 = pix[visible], src[visible], d2[visible]
    order = np.lexsort((d2, pix))
    pix, src = pix[order], src[order]
    first = np.ones(len(pix), dtype=bool)
    first[1:] = pix[1:] != pix[:-1]
    img = np.tile(np.asarray(background, dtype=np.float64), (size * size, 1))
    img[pix[first]] = colour[src[first]]
    return np.round(img.reshape(size, size, 3).clip(0, 1) * 255).astype(np.uint8)


def render_views(cloud: PointCloud, views: Sequence[tuple[float, float]] = DEFAULT_VIEWS, *, size: int = 384
                 ) -> list[np.ndarray]:
    """One render per view (a flat cloud gives the same top view each time)."""
    return [render(cloud, v, size=size) for v in views]


def save_png(image: np.ndarray, path: Union[str, os.PathLike], *, force: bool = True, what: str = "path") -> Path:
    """Write an ``(H, W, 3)`` (or ``(H, W)`` / ``(H, W, 4)``) uint8 image as PNG, atomically.

    The path is checked first (``.png``, not a folder, a writable folder, an
    existing file only replaced with ``force``; ``what`` names it in the
    message), then the image goes to a temporary file that is renamed.

    Raises:
        OutputError: see :func:`pointstyle.ops.files.check_output`.
        InputError: ``image`` is not an uint8 image array.
    """
    from PIL import Image

    from .errors import InputError
    from .ops.files import write_with

    img = np.asarray(image)
    if img.dtype != np.uint8 or not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] in (3, 4))):
        raise InputError(f"image must be an (H, W, 3) uint8 array, got {img.dtype} of shape {img.shape}")
    return write_with(lambda tmp: Image.fromarray(img).save(tmp, format="PNG"), path, force=force, exts=(".png",),
                      what=what)


def sheet(
    columns: Sequence[tuple[str, PointCloud]],
    *,
    views: Sequence[tuple[float, float]] = DEFAULT_VIEWS,
    size: int = 320,
    caption: Optional[str] = None,
) -> np.ndarray:
    """A contact sheet: one column per labelled cloud, one row per view.

    Args:
        columns: ``[(label, cloud), ...]``, e.g. content / style / result.
        views: the rows.
        size: tile side in pixels.
        caption: a line of text under the sheet.
    """
    from PIL import Image, ImageDraw

    label_h = 22
    cap_h = 22 if caption else 0
    w = size * len(columns)
    h = label_h + size * len(views) + cap_h
    canvas = Image.new("RGB", (w, h), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for j, (label, cloud) in enumerate(columns):
        draw.text((j * size + 6, 5), label, fill=(0, 0, 0))
        for i, v in enumerate(views):
            tile = render(cloud, v, size=size)
            canvas.paste(Image.fromarray(tile), (j * size, label_h + i * size))
    if caption:
        draw.text((6, label_h + size * len(views) + 5), caption, fill=(0, 0, 0))
    return np.asarray(canvas)
