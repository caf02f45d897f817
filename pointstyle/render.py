"""A light point-splat renderer: orthographic camera, z-buffer, disc splats.

Each point is drawn as a disc whose radius follows the cloud's point spacing,
so a surface renders closed; the nearest splat wins each pixel. Colours are
shown nearly flat (a mild head-light shading keeps the shape readable), so
what you see is the cloud's colour.

**Which way is up.** Every function takes ``up``: an axis name (``"z"``,
``"+y"``, ``"-x"``, ...), a 3-vector, or ``None`` for +z. The library cannot
know where a cloud came from, so its default is +z; :func:`up_for_file` gives
the convention of a file format (+y for glTF / GLB, whose specification says
+Y up, and for OBJ, +Y up in practice; -y for a COLMAP point list, whose world
is a camera's frame, y down; +z otherwise) and :func:`up_from_cameras` the
"up" of a capture's cameras. The command line uses them unless ``--up`` is
given. Azimuths are measured in the plane normal to ``up``, in the frame the
+z frame is turned into by the smallest rotation that takes +z to ``up`` (for
+y: x stays, y becomes -z, as Blender imports a glTF), so a view means the same
on a Y-up asset with ``up="+y"`` as on the asset turned Z-up with ``up="+z"``.

**Views from the object.** Without explicit views (:func:`auto_views`), the
camera faces the object: a surface whose normals mostly face one way (a
facade scan, an open scan of one side) is seen face-on along its mean
horizontal normal, from the side it faces, then obliquely from the same side;
a closed object is seen in a three-quarter view of its broadest side (30 deg
off the horizontal principal axis of least extent), then from the opposite
side; a closed object with a round footprint keeps the fixed
:data:`DEFAULT_VIEWS`. The elevation is 20 deg, or 60 deg for a surface whose
normals mostly face up or down (a terrain, a floor), from the side they face.
A few stray points far from the object (a sparse reconstruction's outliers)
neither steer the views nor shrink the object in the frame.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from .cloud import PointCloud
from .errors import ConfigError
from .grid import is_flat
from .ops.geometry import point_spacing, robust_core

__all__ = ["render", "render_views", "sheet", "save_png", "is_flat", "auto_views", "parse_up", "up_frame",
           "up_for_file", "up_from_cameras", "DEFAULT_VIEWS", "ELEVATION"]

#: Fixed (azimuth, elevation) pairs in degrees (z up, azimuth from +x towards +y): the views every render used
#: before the views were chosen from the object; pass them for renders that must not depend on the cloud
#: (:func:`pointstyle.metrics.views.view_losses` does), or for a closed object with a round footprint.
DEFAULT_VIEWS: tuple[tuple[float, float], ...] = ((30.0, 20.0), (210.0, 20.0))
#: elevation of the views chosen from the object, in degrees (60 for a surface facing up or down)
ELEVATION = 20.0

UpLike = Union[None, str, Sequence[float], np.ndarray]
View = tuple[float, float]

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: file suffixes whose format says +Y up (glTF 2.0 spec; OBJ by overwhelming practice)
Y_UP_SUFFIXES = (".glb", ".gltf", ".obj")


def parse_up(up: UpLike, what: str = "up") -> np.ndarray:
    """``up`` as a unit 3-vector.

    Args:
        up: ``None`` (+z), an axis name ``"x"``, ``"y"``, ``"z"``, optionally
            signed (``"+y"``, ``"-z"``; any case), a 3-vector, or a string
            ``"X,Y,Z"``. Any finite nonzero vector is normalised.
        what: how the message names it (``"--up"`` on the command line).

    Raises:
        ConfigError: anything else (the message names ``what``).
    """
    if up is None:
        return np.array([0.0, 0.0, 1.0])
    want = f"{what} must be x, y or z (optionally signed: +y, -z) or a nonzero 3-vector X,Y,Z"
    given = up
    if isinstance(up, str):
        key = up.strip().lower()
        if "," in key:
            try:
                up = [float(v) for v in key.split(",")]
            except ValueError:
                raise ConfigError(f"{want}; got {up!r}") from None
        else:
            sign = -1.0 if key.startswith("-") else 1.0
            axis = key[1:] if key[:1] in "+-" and len(key) > 1 else key
            if axis not in _AXES:
                raise ConfigError(f"{want}; got {up!r}")
            return sign * np.asarray(_AXES[axis])
    try:
        vec = np.asarray(up, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        vec = None
    if vec is None or vec.shape != (3,) or not np.isfinite(vec).all():
        raise ConfigError(f"{want}; got {given!r}")
    norm = float(np.linalg.norm(vec))
    if norm < 1e-12:
        raise ConfigError(f"{want}; got the zero vector {given!r}")
    return vec / norm


def up_frame(up: UpLike = None) -> np.ndarray:
    """``(3, 3)`` rotation whose columns are the horizontal axes ``e1``, ``e2`` and ``up``.

    It is the smallest rotation that takes +z to ``up`` (about ``z x up``; a half
    turn about x for -z): the identity for +z; for +y, ``e1 = +x``, ``e2 = -z``.
    Axis-aligned ups give a matrix of exact 0 and +-1, so a cloud turned by it
    renders bit for bit as the original.
    """
    u = parse_up(up)
    z = np.array([0.0, 0.0, 1.0])
    c = float(u @ z)
    if c < -1.0 + 1e-12:  # -z: a half turn about x
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, u)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def up_for_file(path: Union[str, os.PathLike, None]) -> str:
    """The up of a file's convention: ``"+y"`` for ``.glb`` / ``.gltf`` (the glTF
    2.0 specification: +Y up) and ``.obj`` (+Y up in practice: Blender, Maya and
    most OBJ exporters write it so), ``"-y"`` for a COLMAP ``points3D.txt`` /
    ``.bin`` (COLMAP's world is its first camera's frame, image rows along +y, so
    +y points down in the photos; a capture's own cameras say better:
    :func:`up_from_cameras`), ``"+z"`` for anything else (PLY, PCD, STL, OFF,
    images: the convention of scans, CAD and this library). ``None`` gives
    ``"+z"``."""
    if path is None:
        return "+z"
    name = Path(path).name.lower()
    if name in ("points3d.txt", "points3d.bin"):
        return "-y"
    return "+y" if Path(name).suffix in Y_UP_SUFFIXES else "+z"


def up_from_cameras(cameras: Sequence[Any]) -> np.ndarray:
    """The up of a capture, from its cameras (:class:`pointstyle.capture.Camera`: rows of ``R`` are the
    image's right, down and forward directions in the world).

    Photos are taken level (no roll) even when tilted towards the object, so
    the world's up is the direction square to every camera's right: where the
    cameras turn about it (an orbit, an arc in front of a facade) that is the
    least eigenvector of their rights' scatter, signed as the photos' mean up
    (``-R[1]``). Cameras that all face one way fix no such direction; then it is
    the photos' mean up less its part along their common right (their tilt
    towards the object stays in it).

    Raises:
        ConfigError: no cameras, or their ups cancel out (photos upside down as
            often as upright).
    """
    R = np.array([np.asarray(c.R, dtype=np.float64) for c in cameras]).reshape(-1, 3, 3)
    mean = -R[:, 1].mean(0) if len(R) else np.zeros(3)
    if not np.isfinite(mean).all() or np.linalg.norm(mean) < 0.1:
        raise ConfigError(f"the {len(R)} camera(s) agree on no up direction; give up= explicitly")
    right = R[:, 0]
    w, v = np.linalg.eigh(right.T @ right / len(right))
    up = v[:, 0] * np.sign(v[:, 0] @ mean)
    if w[1] < 0.01 or w[0] > 0.1 or up @ mean < 0.5 * np.linalg.norm(mean):  # one way, or rolled: the mean up
        up = mean - (mean @ v[:, 2]) * v[:, 2]
    return up / np.linalg.norm(up)


def _camera(azimuth: float, elevation: float) -> np.ndarray:
    """Rows: screen right, screen up, direction towards the viewer (in the up frame: z up)."""
    az, el = np.radians(azimuth), np.radians(elevation)
    towards = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.array([0.0, 0.0, 1.0])
    if abs(towards @ up) > 0.999:
        up = np.array([0.0, 1.0, 0.0])
    right = np.cross(up, towards)
    right /= np.linalg.norm(right)
    true_up = np.cross(towards, right)
    return np.stack([right, true_up, towards])


def _views_local(q: np.ndarray, n: np.ndarray) -> list[View]:
    """:func:`auto_views` of positions and normals already in the up frame (z up)."""
    core = robust_core(q)
    q, n = q[core], n[core]
    if len(q) < 3:
        return list(DEFAULT_VIEWS)
    vertical = float(n[:, 2].mean())
    el = float(np.copysign(60.0, vertical)) if abs(vertical) > 0.5 else ELEVATION
    m = n[:, :2].mean(0)
    if np.linalg.norm(m) > 0.4:  # one-sided: face it, then obliquely from the same side
        az = float(np.degrees(np.arctan2(m[1], m[0])))
        return [(az, el), (az + 45.0, el + 15.0 if abs(el) < 45 else el)]
    h = q[:, :2] - q[:, :2].mean(0)
    w, vec = np.linalg.eigh(h.T @ h / len(h))
    if w[1] <= 1e-18 or w[0] / w[1] > 0.8:  # a round footprint: no broad side
        return [(DEFAULT_VIEWS[0][0], el), (DEFAULT_VIEWS[1][0], el)]
    d = vec[:, 0]  # the horizontal axis of least extent: the broad side faces along it
    ref = np.array([np.cos(np.radians(DEFAULT_VIEWS[0][0])), np.sin(np.radians(DEFAULT_VIEWS[0][0]))])
    if d @ ref < 0:  # of its two sides, the one nearer the fixed view (a closed object looks alike from both)
        d = -d
    az = float(np.degrees(np.arctan2(d[1], d[0]))) + 30.0  # a three-quarter view of the broad side
    return [(az, el), (az + 180.0, el)]


def _local(cloud: PointCloud, up: UpLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xyz, nrm, rgb = (a.astype(np.float64) for a in cloud.numpy())
    R = up_frame(up)
    return xyz @ R, nrm @ R, rgb


def auto_views(cloud: PointCloud, up: UpLike = None) -> list[View]:
    """Two (azimuth, elevation) views in degrees that show the object, ``up`` up (see the module docstring).

    Azimuths are in :func:`up_frame`'s horizontal frame. A flat cloud (an image)
    is always seen from above, whatever the view.

    Raises:
        ConfigError: a bad ``up`` (:func:`parse_up`).
    """
    q, n, _ = _local(cloud, up)
    return _views_local(q, n)


def render(
    cloud: PointCloud,
    view: Optional[View] = None,
    *,
    up: UpLike = None,
    size: int = 384,
    background: Sequence[float] = (1.0, 1.0, 1.0),
    splat: float = 1.0,
    shading: float = 0.25,
    cull: bool = True,
) -> np.ndarray:
    """Render a cloud to an ``(size, size, 3)`` uint8 image.

    Args:
        cloud: the cloud.
        view: (azimuth, elevation) in degrees about ``up``; ``None`` (the
            default): the first of :func:`auto_views`, a view chosen from the
            object. A flat cloud (see :func:`is_flat`, an image read as a cloud)
            is always seen from straight above, upright, whatever ``view`` and ``up``.
        up: which way is up on the screen: ``None`` (+z), ``"+y"``, ``"-x"``,
            ..., or a 3-vector (:func:`parse_up`; :func:`up_for_file` for a file's
            convention).
        size: image side in pixels.
        background: RGB in [0, 1].
        splat: disc radius as a multiple of the point spacing.
        shading: strength of the head-light shading (0 = flat colours).
        cull: skip points whose (oriented) normal faces away from the camera.

    Raises:
        ConfigError: a bad ``up``.
    """
    q, nrm, rgb = _local(cloud, up)  # the up frame: z up (exact for an axis up)
    if is_flat(cloud):
        q, nrm, _ = _local(cloud, None)
        cam = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    else:
        cam = _camera(*(view if view is not None else _views_local(q, nrm)[0]))
    core = robust_core(q)  # stray points far away do not shrink the object in the frame
    qc = q[core]
    p = (q - (qc.max(0) + qc.min(0)) / 2) @ cam.T
    extent = max(np.abs(p[core, :2]).max(), 1e-12) * 1.05
    scale = (size / 2) / extent
    px = p[:, 0] * scale + size / 2
    py = size / 2 - p[:, 1] * scale
    depth = p[:, 2]
    h = point_spacing(q) if len(q) > 2 else extent / 10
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


def render_views(cloud: PointCloud, views: Optional[Sequence[View]] = None, *, up: UpLike = None,
                 size: int = 384) -> list[np.ndarray]:
    """One render per view: ``views`` (azimuth, elevation) about ``up``, or by default the two of
    :func:`auto_views` (a flat cloud gives the same top view each time)."""
    if views is None:
        views = auto_views(cloud, up)
    return [render(cloud, v, up=up, size=size) for v in views]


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
    columns: Sequence[tuple],
    *,
    views: Optional[Sequence[View]] = None,
    up: UpLike = None,
    size: int = 320,
    caption: Optional[str] = None,
) -> np.ndarray:
    """A contact sheet: one column per labelled cloud, one row per view.

    Args:
        columns: ``[(label, cloud), ...]``, e.g. content / style / result; an
            entry may be ``(label, cloud, up)`` (its own up; ``None``: the
            sheet's) or ``(label, cloud, up, views)`` (its own views too).
        views: the rows, (azimuth, elevation) about each column's up. ``None``
            (the default): the :func:`auto_views` of the first column that is
            not flat, shared by every column with the same up, so a content and
            its results are seen alike; a column with another up takes its own.
        up: which way is up (:func:`parse_up`) for the columns that do not say.
        size: tile side in pixels.
        caption: a line of text under the sheet.

    Raises:
        ConfigError: a bad ``up``, or columns with different numbers of views.
    """
    from PIL import Image, ImageDraw

    plan = []
    for entry in columns:
        label, cloud = entry[0], entry[1]
        col_up = entry[2] if len(entry) > 2 and entry[2] is not None else up
        col_views = entry[3] if len(entry) > 3 and entry[3] is not None else views
        plan.append([label, cloud, col_up, None if col_views is None else list(col_views)])
    shared: dict[tuple, list[View]] = {}  # per up: the views of the first 3-D column with it
    for item in plan:
        key = tuple(parse_up(item[2]))
        if item[3] is None and key not in shared and not is_flat(item[1]):
            shared[key] = auto_views(item[1], item[2])
    for item in plan:
        if item[3] is None:
            item[3] = shared.get(tuple(parse_up(item[2]))) or list(DEFAULT_VIEWS)  # flat beside no 3-D column
    rows = {len(v) for *_, v in plan}
    if len(rows) > 1:
        raise ConfigError(f"sheet: every column needs the same number of views, got {sorted(rows)}")
    nrows = rows.pop() if rows else len(views or DEFAULT_VIEWS)
    label_h = 22
    cap_h = 22 if caption else 0
    w = size * len(columns)
    h = label_h + size * nrows + cap_h
    canvas = Image.new("RGB", (w, h), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for j, (label, cloud, col_up, col_views) in enumerate(plan):
        draw.text((j * size + 6, 5), label, fill=(0, 0, 0))
        for i, v in enumerate(col_views):
            tile = render(cloud, v, up=col_up, size=size)
            canvas.paste(Image.fromarray(tile), (j * size, label_h + i * size))
    if caption:
        draw.text((6, label_h + size * nrows + 5), caption, fill=(0, 0, 0))
    return np.asarray(canvas)
